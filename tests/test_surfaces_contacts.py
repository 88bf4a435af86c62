"""Surfaces, fitted coordinates, coal distances, strata and the thesis' initial grasp."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fingerplan.errors import DomainError, InvalidInputError
from fingerplan.model.contacts import ContactModel, GraspedObject, pose_from
from fingerplan.model.grasp import thesis_grasp
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.shapes import egg, ellipsoid, sphere


@pytest.fixture(scope="module")
def egg_object():
    return GraspedObject(egg())


@pytest.fixture(scope="module")
def tip_object():
    """The egg for the thesis hand's fingertips, spheres of radius 0.03 m."""
    return GraspedObject(egg(), tip_radius=0.03)


@pytest.fixture(scope="module")
def contact_model(tip_object):
    return ContactModel(load_thesis_hand(), tip_object)


def test_the_contact_model_refuses_an_object_set_up_for_other_fingertips(egg_object):
    with pytest.raises(InvalidInputError, match=r"radius 0\.03 m, the object is set up for 0 m"):
        ContactModel(load_thesis_hand(), egg_object)


def test_egg_eq_4_1_and_normal():
    s = egg()
    u, v = 0.4, -1.1
    a = 1 + u / np.pi
    np.testing.assert_allclose(s.point(u, v), [a * np.cos(u) * np.cos(v), a * np.cos(u) * np.sin(v), 1.5 * np.sin(u)])
    cu, cv = s.derivatives(u, v)
    n = s.normal(u, v)
    assert abs(n @ cu) < 1e-14 and abs(n @ cv) < 1e-14 and n @ s.point(u, v) > 0
    np.testing.assert_allclose(s.point(np.pi / 2 - 0.01, 0)[2], 1.5 * np.cos(0.01), atol=1e-12)


@pytest.mark.parametrize("surface", [egg(), sphere(1.3), ellipsoid(1.0, 0.7, 1.4)], ids=lambda s: s.name)
def test_fitted_round_trip(surface):
    rng = np.random.default_rng(20)
    for _ in range(100):
        uvz = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi), rng.uniform(-0.2, 0.5)])
        back = surface.point_to_fitted(surface.fitted_to_point(uvz))
        np.testing.assert_allclose(back, uvz, atol=1e-12)


def _charts():
    from fingerplan.model.radial import superquadric
    from fingerplan.model.shapes import offset_surface

    offsets = [offset_surface(egg(), 0.03), offset_surface(superquadric(), 0.02)]
    return [egg(), ellipsoid(1.0, 0.7, 1.4), superquadric(), *offsets]


@pytest.mark.parametrize("surface", _charts(), ids=lambda s: s.name)
def test_batched_charts_and_projection_agree_with_the_scalar_ones(surface):
    rng = np.random.default_rng(21)
    uvz = np.column_stack([rng.uniform(-1.2, 1.2, 60), rng.uniform(-np.pi, np.pi, 60), rng.uniform(-0.2, 0.5, 60)])
    one_by_one = np.array([np.array(surface._funcs(u, v), dtype=float) for u, v, _ in uvz]).swapaxes(0, 1)
    np.testing.assert_allclose(surface.funcs_many(uvz[:, 0], uvz[:, 1]), one_by_one, atol=1e-14)
    points = np.array([surface.fitted_to_point(x) for x in uvz])
    # the batched Newton recovers the coordinates the points were made from (a round trip)
    np.testing.assert_allclose(surface.points_to_fitted(points), uvz, atol=1e-12)
    seeds = uvz[:, :2] + 0.05
    np.testing.assert_allclose(surface.points_to_fitted(points, seeds), uvz, atol=1e-12)


def test_batched_object_projection_matches_the_scalar_one_and_falls_back_for_misses(egg_object):
    rng = np.random.default_rng(3)
    surf = egg_object.surface
    uvz = np.column_stack([rng.uniform(-1.2, 1.2, 40), rng.uniform(-np.pi, np.pi, 40), rng.uniform(-0.1, 0.3, 40)])
    local = np.array([surf.fitted_to_point(x) for x in uvz])
    np.testing.assert_allclose(egg_object.local_points_to_fitted(local), uvz, atol=1e-12)
    # a point over the pole: the batched Newton leaves it (NaN), the one-point path names it
    assert np.isnan(surf.points_to_fitted(np.vstack([local, [[0.0, 0.0, 2.0]]]), strict=False)[-1]).all()
    with pytest.raises(DomainError):
        egg_object.local_points_to_fitted(np.vstack([local, [[0.0, 0.0, 2.0]]]))


def test_contact_frames_are_the_points_normals_and_tangents_of_the_chart(tip_object):
    import pinocchio as pin

    rng = np.random.default_rng(8)
    uv = np.column_stack([rng.uniform(-1.2, 1.2, 7), rng.uniform(-np.pi, np.pi, 7)])
    pose = pin.SE3(Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix(), np.array([0.1, -0.2, 0.3]))
    points, normals, tangents = tip_object.contact_frames(uv, pose)
    surf, rot = tip_object.surface, pose.rotation
    for k, (u, v) in enumerate(uv):
        n = -(rot @ surf.normal(u, v))
        np.testing.assert_allclose(normals[k], n, atol=1e-14)
        np.testing.assert_allclose(points[k], pose.act(surf.point(u, v)) + tip_object.tip_radius * n, atol=1e-14)
        np.testing.assert_allclose(tangents[k], rot @ surf.derivatives(u, v)[0], atol=1e-14)
        # on the object itself: a tip radius inside the fingertip centres' surface
        assert abs(tip_object.object_surface.point_to_fitted(pose.actInv(points[k]))[2]) < 1e-12
    with pytest.raises(DomainError):
        tip_object.contact_frames([[1.6, 0.0]], pose)


def test_curves_evaluate_at_many_parameters_as_one_by_one():
    from fingerplan.manipulation.trajectory import curve_points, fitted_segment, segment

    s = egg()
    a, b = np.array([0.2, -1.0, 0.05]), np.array([-0.4, 2.0, 0.05])
    grid = np.linspace(0.0, 1.0, 9)
    for curve in (fitted_segment(s, a, b), segment(a, b), lambda t: s.fitted_to_point(a + t * (b - a))):
        np.testing.assert_allclose(curve_points(curve, grid), np.array([curve(t) for t in grid]), atol=1e-14)


def test_batched_projection_refuses_a_polar_point_and_bad_input():
    s = egg()
    with pytest.raises(DomainError, match="outside the chart"):
        s.points_to_fitted([[0.3, 0.2, 0.0], [0.0, 0.0, 2.0]])
    with pytest.raises(InvalidInputError):
        s.points_to_fitted([[0.3, float("nan"), 0.0]])
    with pytest.raises(InvalidInputError):
        s.points_to_fitted([[0.3, 0.2]])


def test_fitted_jacobian_finite_differences():
    s = egg()
    uvz = np.array([0.3, 0.9, 0.2])
    eps = 1e-6
    fd = np.column_stack(
        [(s.fitted_to_point(uvz + eps * e) - s.fitted_to_point(uvz - eps * e)) / (2 * eps) for e in np.eye(3)]
    )
    np.testing.assert_allclose(s.fitted_jacobian(uvz), fd, atol=1e-8)


def test_sphere_distance_closed_form():
    s = sphere(1.3)
    p = np.array([0.4, -1.0, 1.1])
    assert s.point_to_fitted(p)[2] == pytest.approx(np.linalg.norm(p) - 1.3, abs=1e-13)


def test_coal_distance_within_tessellation_error(egg_object):
    rng = np.random.default_rng(21)
    pose = pose_from(Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix(), [0.05, -0.02, 0.1])
    inset = egg_object.mesh_inset
    assert 0 < inset < 3e-3
    for _ in range(60):
        uvz = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.4)])
        p = egg_object.fitted_to_point(uvz, pose)
        d_coal, _ = egg_object.coal_distance(p, pose)
        exact = egg_object.point_to_fitted(p, pose)
        np.testing.assert_allclose(exact, uvz, atol=1e-12)
        assert abs(d_coal - uvz[2]) <= 1.5 * inset


def test_initial_grasp(contact_model, tip_object):
    hand = contact_model.hand
    grasp = thesis_grasp(hand, tip_object, pose_from())
    # The contacts where x = +-y, z = 0 meet the true egg (radius 1 there), the fingertip
    # centres 0.03 m out along the normals.
    expect = np.array([[1, 1, 0], [1, -1, 0], [-1, 1, 0], [-1, -1, 0]]) / np.sqrt(2)
    true_egg = egg()
    contacts = np.array([true_egg.fitted_to_point(c) for c in grasp.fitted])
    np.testing.assert_allclose(contacts, expect, atol=1e-12)
    normals = np.array([true_egg.normal(*c[:2]) for c in grasp.fitted])
    np.testing.assert_allclose(grasp.points, expect + 0.03 * normals, atol=1e-12)
    np.testing.assert_allclose(hand.fingertip_positions(grasp.q), grasp.points, atol=1e-12)
    report = contact_model.clearances(grasp.q, pose_from())
    assert report.stratum == "S1234"
    assert not report.penetrating
    assert np.max(np.abs(report.fingertip)) < 1e-12
    # Elbow down: the capsules stay clear of the egg; their ends sit inside the fingertip
    # spheres, so near the contact they keep (0.03 - 0.005 - 0.02) m at least.
    assert 0.004 < report.min_link_object < 0.1
    assert report.min_link_link > 1.0


def test_initial_grasp_rotated_pose(contact_model, tip_object):
    pose = pose_from(Rotation.from_rotvec(np.array([1, 1, 1]) / np.sqrt(3) * 0.4).as_matrix())
    grasp = thesis_grasp(contact_model.hand, tip_object, pose)
    points, _, _ = tip_object.contact_frames(grasp.fitted[:, :2], pose)
    for p, c, uvz in zip(points, grasp.points, grasp.fitted):
        assert abs(p[0]) == pytest.approx(abs(p[1]), abs=1e-12) and abs(p[2]) < 1e-12
        np.testing.assert_allclose(tip_object.fitted_to_point(uvz, pose), c, atol=1e-12)
    assert contact_model.stratum(grasp.q, pose) == "S1234"


def _lift(contact_model, q, pose, fingers, height=0.05):
    hand, obj = contact_model.hand, contact_model.obj
    for i in fingers:
        uvz = obj.point_to_fitted(hand.fingertip_position(q, i), pose)
        target = obj.fitted_to_point([uvz[0], uvz[1], height], pose)
        q = hand.set_finger_q(q, i, hand.inverse_kinematics(i, target, q_init=hand.finger_q(q, i)).q)
    return q


def test_stratum_identification(contact_model, tip_object):
    pose = pose_from()
    q0 = thesis_grasp(contact_model.hand, tip_object, pose).q
    for k in range(1, 5):
        q = _lift(contact_model, q0, pose, [k])
        others = "".join(str(i) for i in range(1, 5) if i != k)
        assert contact_model.stratum(q, pose) == "S" + others
        assert contact_model.fingertip_distances(q, pose)[k - 1] == pytest.approx(0.05, abs=1e-12)
    assert contact_model.stratum(_lift(contact_model, q0, pose, [1, 2]), pose) == "S34"
    assert contact_model.stratum(_lift(contact_model, q0, pose, [1, 2, 3, 4]), pose) == "S0"


def test_bad_surface_input():
    s = egg()
    with pytest.raises(DomainError):
        s.point(1.6, 0.0)
    with pytest.raises(DomainError):
        s.fitted_to_point([np.pi / 2, 0.0, 0.0])
    with pytest.raises(InvalidInputError):
        s.point(float("nan"), 0.0)
    with pytest.raises(InvalidInputError):
        pose_from(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DomainError):
        sphere(-1.0)


def test_offset_chart_derivatives_agree_with_the_symbolic_offset():
    import sympy as sp

    from fingerplan.model.shapes import ParametricSurface, offset_surface

    base = egg()
    fast = offset_surface(base, 0.03)
    c, u, v = base._c, base._u, base._v
    m = c.diff(v).cross(c.diff(u))
    n = m / sp.sqrt(m.dot(m))
    exact = ParametricSurface("symbolic", tuple(c[k] + 0.03 * n[k] for k in range(3)), u, v, base._seed)
    rng = np.random.default_rng(5)
    for _ in range(20):
        uv = (rng.uniform(-1.3, 1.3), rng.uniform(-np.pi, np.pi))
        np.testing.assert_allclose(np.array(fast._funcs(*uv)), np.array(exact._funcs(*uv), dtype=float), atol=1e-13)
