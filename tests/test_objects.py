"""Objects beyond the egg: spheres anywhere, ellipsoids, superquadrics, meshes."""

import numpy as np
import pytest

from fingerplan.model.contacts import GraspedObject, pose_from
from fingerplan.model.grasp import thesis_grasp
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.surfaces import ellipsoid, sphere


@pytest.mark.parametrize("centre_z", [0.0, 0.1, -0.1, 0.3])
def test_thesis_grasp_on_a_sphere_anywhere_closed_form(centre_z):
    # The ray s (+-1, +-1, 0)/sqrt(2) from the palm origin meets the sphere |p - c| = R,
    # c = (0, 0, h), where s^2 + h^2 = R^2 (the palm origin at the centre included, where
    # an exact projection is undefined).
    hand = load_thesis_hand()
    radius = 1.0
    obj = GraspedObject(sphere(radius), tip_radius=hand.tip_radius(1))
    pose = pose_from(translation=[0.0, 0.0, centre_z])
    grasp = thesis_grasp(hand, obj, pose)
    s = np.sqrt(radius**2 - centre_z**2)
    centre = np.array([0.0, 0.0, centre_z])
    for f, point in zip(hand.fingers, grasp.points):
        contact = s * np.array([f.quadrant[0], f.quadrant[1], 0.0]) / np.sqrt(2)
        normal = (contact - centre) / radius
        np.testing.assert_allclose(point, contact + hand.tip_radius(1) * normal, atol=1e-12)


def test_thesis_grasp_on_the_flat_ellipsoid():
    # (1.2, 0.9, 0.8) at the origin: the diagonal meets x^2/a^2 + y^2/b^2 = 1 at
    # s^2 (1/a^2 + 1/b^2) / 2 = 1.
    hand = load_thesis_hand()
    obj = GraspedObject(ellipsoid(1.2, 0.9, 0.8), tip_radius=hand.tip_radius(1))
    grasp = thesis_grasp(hand, obj, pose_from())
    s = np.sqrt(2.0 / (1 / 1.2**2 + 1 / 0.9**2))
    contacts = np.array([obj.object_surface.fitted_to_point(c) for c in grasp.fitted])
    np.testing.assert_allclose(np.linalg.norm(contacts, axis=1), s, atol=1e-12)
