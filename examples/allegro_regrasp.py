"""The Allegro hand (right, 16 joints, from example-robot-data): a regrasp and two rotations of a ball.

The hand is loaded from the URDF and STL meshes that the ``example-robot-data`` wheel
ships (offline); its fingers are named by their tip frames, its fingertips are the URDF's
12 mm spheres. A ball of radius 35 mm is held in front of the palm, at (0.10, 0, 0.03) m
in the palm frame, with the hand turned so that gravity (0.05 kg ball) presses the ball
onto the fingertips: in the palm frame it points along (-0.49, 0, 0.87). The Allegro has
no thesis contact rule: contact selection chooses every grasp (reach, link clearance,
joint margins, every three-finger grasp holding the weight), with the lengths of its
defaults scaled to the hand.

Tasks, each planned and verified (the verifier's figures are printed):

* a regrasp: the ball held still, every finger moved to a new contact;
* a rotation of 15 degrees about the palm's z axis, and one of 15 degrees about x.

Writes the plans (JSON) and, with ``--html``, a meshcat playback with the Allegro's meshes.
A task that is geometrically impossible ends with the planner's named error (finger, why).

Needs the ``hands`` extra: ``pip install "fingerplan[hands]"``.
Run: python examples/allegro_regrasp.py [--out out/allegro] [--html] [--planner semi] [--quick]
(CI runs the short mode, --quick: the regrasp and a 6-degree turn about z.)
"""

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import fingerplan as fp
from fingerplan.manipulation.contact_selection import select_contacts
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.state import GraspState
from fingerplan.model.named_hands import load_hand
from fingerplan.model.stability import StabilitySpec
from fingerplan.viz.playback import save_html

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/allegro"))
parser.add_argument("--html", action="store_true", help="also write playback pages")
parser.add_argument("--planner", choices=sorted(fp.PLANNERS), default="decomposed")
parser.add_argument("--quick", action="store_true", help="CI's short mode: the regrasp and a 6-degree turn about z")
args = parser.parse_args()

try:
    hand = load_hand("allegro-right")  # example-robot-data's URDF and meshes, fingers named by their tip frames
except fp.FingerplanError as exc:
    raise SystemExit(str(exc)) from None
gravity = 9.81 * np.array([-0.49, 0.0, 0.87]) / np.linalg.norm([-0.49, 0.0, 0.87])
setup = fp.ManipulationSetup(
    hand, fp.GraspedObject(fp.sphere(0.035)), stability=StabilitySpec(mu=0.8, mass=0.05, gravity=tuple(gravity))
)
centre = np.array([0.10, 0.0, 0.03])
settings = fp.PlannerSettings(contacts=fp.SelectedContacts(), dt=0.02, max_step=math.radians(3.0))
print(
    f"Allegro: {hand.nq} joints, {hand.num_fingers} fingers, tip radius {hand.tip_radius(1)} m, "
    f"length scale {setup.length_scale:.3f} of the thesis hand"
)

start = select_contacts(setup, np.eye(3), centre)
print("initial contacts (palm frame):", np.round(start.points, 4).tolist())


def new_contact(finger: int, fitted: np.ndarray) -> np.ndarray:
    """The contact 0.25-0.4 rad of latitude and longitude away that leaves the finger's links the most room."""
    pose = pin.SE3(np.eye(3), centre)
    best, room = None, 0.002  # at least 2 mm from the ball and the palm
    for du in np.linspace(-0.4, 0.4, 9):
        for dv in np.linspace(-0.4, 0.4, 9):
            if math.hypot(du, dv) < 0.25:
                continue
            uv = fitted + np.array([du, dv])
            try:
                point = setup.obj.fitted_to_point([uv[0], uv[1], 0.0], pose)
                ik = hand.inverse_kinematics(finger, point)
            except fp.FingerplanError:
                continue
            state = GraspState(pose.rotation, pose.translation, start.fitted, hand.set_finger_q(start.q, finger, ik.q))
            links = Replay.of_state(setup.model, state, (finger,)).links  # coal: its links, the ball, the palm
            clearance = min(links.link_object[0], links.link_link[0])
            if clearance > room:
                best, room = uv, clearance
    if best is None:
        raise SystemExit(f"finger {finger}: no new contact within reach")
    return best


new = np.array([new_contact(f.index, start.fitted[f.index - 1, :2]) for f in hand.fingers])
tasks = {
    "regrasp": fp.regrasp_task(new, position=centre),
    "rotate_z_15": fp.rotation_task([0, 0, 1], math.radians(15.0), position=centre),
    "rotate_x_15": fp.rotation_task([1, 0, 0], math.radians(15.0), position=centre),
}
if args.quick:
    tasks = {"regrasp": tasks["regrasp"], "rotate_z_6": fp.rotation_task([0, 0, 1], math.radians(6.0), position=centre)}
args.out.mkdir(parents=True, exist_ok=True)
for name, task in tasks.items():
    t0 = time.perf_counter()
    try:
        plan = fp.plan(task, setup, args.planner, settings)
    except fp.PlanningError as exc:
        print(f"\n{name}: no verified plan: {exc}")
        continue
    seconds = time.perf_counter() - t0
    print(f"\n{name} ({task.description}) with {plan.planner}: {plan.subsegments} subsegments, {seconds:.1f} s")
    print(plan.report.summary())
    path = fp.export_plan(plan, args.out / f"plan_{name}.json")
    loaded = fp.load_plan(path)
    again = fp.verify(loaded, loaded.setup())  # the hand, ball and gravity rebuilt from the file alone
    print(f"wrote {path}; verified again from the file: {'PASS' if again.ok else 'FAIL'}")
    if args.html:
        print(f"wrote {save_html(plan, setup, args.out / f'playback_{name}.html')}")
