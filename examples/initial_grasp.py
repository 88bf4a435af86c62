"""The thesis' initial grasp (Section 4.1): the hand on Pinocchio, the egg (4.1) with coal.

Loads the shipped four-finger hand, places the egg at the palm origin, finds the contacts
where the lines x = +-y of the palm plane z = 0 meet the egg, puts the fingertip spheres'
centres on them along the normals, solves the elbow-down IK and prints the joint angles,
the stratum and the clearances.

Run: python examples/initial_grasp.py
"""

import numpy as np

from fingerplan.model.contacts import ContactModel, GraspedObject, pose_from
from fingerplan.model.grasp import thesis_grasp
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.shapes import egg

hand = load_thesis_hand()
obj = GraspedObject(egg(), tip_radius=hand.tip_radius(1))  # fingertip spheres of radius 0.03 m
contacts = ContactModel(hand, obj)
pose = pose_from()
grasp = thesis_grasp(hand, obj, pose)
print(f"egg mesh: {len(obj.tessellation.vertices)} vertices, lies inside the surface by <= {obj.mesh_inset:.2e} m")
for f in hand.fingers:
    q = hand.finger_q(grasp.q, f.index)
    u, v, _ = grasp.fitted[f.index - 1]
    print(
        f"finger {f.index}: fingertip centre {np.array2string(grasp.points[f.index - 1], precision=6)}"
        f"  (u, v) = ({u:+.4f}, {v:+.4f})  q = {np.array2string(q, precision=5)}"
        f"  sigma_min = {hand.sigma_min(grasp.q, f.index):.4f}"
    )
report = contacts.clearances(grasp.q, pose)
print(f"stratum: {report.stratum}")
print(f"fingertip distances (exact): {np.array2string(report.fingertip, precision=2)}")
print(f"smallest link-object distance: {report.min_link_object:.4f} m (capsule radius 0.02 m)")
print(f"smallest link-link distance:   {report.min_link_link:.4f} m")
