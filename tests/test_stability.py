"""Contact forces with friction (daqp) and force closure: analytic cases on the egg."""

from __future__ import annotations

import numpy as np
import pytest

from fingerplan.errors import DomainError, InvalidInputError, NonFiniteError, ShapeError
from fingerplan.model.closure import MARGIN_CAP, check_grasp, disturbance_wrenches
from fingerplan.model.shapes import egg
from fingerplan.model.stability import ContactForceQP, StabilitySpec, TorqueBounds, cone_generators, grasp_matrix

EGG = egg()
V4 = np.radians([45.0, -45.0, 135.0, -135.0])
# On the equator the egg's normal tilts by atan((1/pi) / 1.5) out of the palm plane: the
# inward normals point up, so holding a pull along +z needs friction above this value.
MU_CRITICAL = (1.0 / np.pi) / 1.5


def equator(vs):
    pts = np.array([EGG.point(0.0, v) for v in vs])
    normals = -np.array([EGG.normal(0.0, v) for v in vs])
    tangents = np.array([EGG.derivatives(0.0, v)[0] for v in vs])
    return pts, normals, tangents


def test_generators_lie_on_the_cone_boundary():
    _, n, t = equator(V4)
    mu = 0.4
    d = cone_generators(n, mu, 6, t)
    assert d.shape == (4, 6, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=2), 1.0, atol=1e-15)
    normal_part = np.einsum("kmi,ki->km", d, n)
    tangential = np.linalg.norm(d - normal_part[..., None] * n[:, None, :], axis=2)
    np.testing.assert_allclose(tangential / normal_part, mu, atol=1e-14)


def test_four_equator_contacts_hold_against_gravity_in_any_direction():
    pts, n, t = equator(V4)
    qp = ContactForceQP(4, mu=0.5, facets=8)
    rng = np.random.default_rng(3)
    for _ in range(40):
        g = rng.normal(size=3)
        wrench = np.concatenate([9.81 * g / np.linalg.norm(g), np.zeros(3)])
        sol = qp.solve(pts, n, wrench, tangents=t)
        assert sol.feasible, sol.status
        # Balance, independently of the QP: forces and torques of the contacts cancel the weight.
        total_force = sol.forces.sum(axis=0)
        total_torque = np.cross(pts, sol.forces).sum(axis=0)
        assert np.linalg.norm(total_force + wrench[:3]) <= 1e-9
        assert np.linalg.norm(total_torque + wrench[3:]) <= 1e-9
        # Every force lies in its (true) friction cone.
        fn = np.einsum("ki,ki->k", sol.forces, n)
        ft = np.linalg.norm(sol.forces - fn[:, None] * n, axis=1)
        assert np.all(fn >= -1e-12) and np.all(ft <= 0.5 * fn + 1e-9)
    assert check_grasp(pts, n, StabilitySpec(mu=0.5).resolved(1.5), tangents=t).margin > 1.0


def test_three_equator_contacts_need_friction_above_the_normal_tilt():
    pts, n, t = equator(V4[1:])
    pull_up = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    weight_down = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    low = ContactForceQP(3, mu=0.999 * MU_CRITICAL)
    assert not low.solve(pts, n, pull_up, tangents=t).feasible
    assert low.solve(pts, n, weight_down, tangents=t).feasible  # the normals themselves push up
    # They support the weight and resist small pushes on top of it, but not a pull
    # upward on their own: no force closure, margin 0.
    low_check = check_grasp(pts, n, StabilitySpec(mu=0.999 * MU_CRITICAL).resolved(1.5), tangents=t)
    assert low_check.margin == pytest.approx(0.0, abs=1e-9) and not low_check.holds
    high = ContactForceQP(3, mu=1.1 * MU_CRITICAL)
    sol = high.solve(pts, n, pull_up, tangents=t)
    assert sol.feasible and sol.residual <= 1e-9
    assert check_grasp(pts, n, StabilitySpec(mu=1.1 * MU_CRITICAL).resolved(1.5), tangents=t).margin > 0.0


def test_the_qp_is_set_up_once_and_updated():
    pts, n, t = equator(V4)
    qp = ContactForceQP(4, mu=0.5)
    first = qp.solve(pts, n, [0, 0, -9.81, 0, 0, 0], tangents=t).forces
    qp.solve(pts * 0.9, n, [1, 2, 3, 0.1, 0.2, 0.3], tangents=t)
    again = qp.solve(pts, n, [0, 0, -9.81, 0, 0, 0], tangents=t).forces
    np.testing.assert_allclose(again, first, atol=1e-7)
    g = grasp_matrix(pts, cone_generators(n, 0.5, 8, t))
    assert g.shape == (6, 32)


def test_bad_input_is_refused():
    pts, n, _ = equator(V4)
    with pytest.raises(DomainError, match="friction coefficient must be >= 0"):
        ContactForceQP(4, mu=-0.1)
    with pytest.raises(NonFiniteError):
        ContactForceQP(4, mu=float("nan"))
    qp = ContactForceQP(4, mu=0.5)
    with pytest.raises(ShapeError):
        qp.solve(pts, n, [0, 0, -9.81])
    with pytest.raises(InvalidInputError, match="at least three contacts"):
        check_grasp(pts[:2], n[:2], StabilitySpec().resolved(1.0))
    with pytest.raises(InvalidInputError, match="resolved"):
        check_grasp(pts, n, StabilitySpec())
    with pytest.raises(DomainError, match="disturbance"):
        StabilitySpec(mass=0.0).resolved(1.0)
    with pytest.raises(DomainError, match="max_force"):
        StabilitySpec(max_force=-1.0)
    with pytest.raises(InvalidInputError, match="set up for 4 contacts"):
        qp.solve(pts[:3], n[:3], np.zeros(6))
    with pytest.raises(DomainError):
        StabilitySpec(mass=-1.0)


def sphere_equator(mu):
    """Four contacts on the equator of a unit sphere, inward normals, tangents along the meridian (up)."""
    pts = np.array([[np.cos(v), np.sin(v), 0.0] for v in V4])
    return pts, -pts, np.tile([0.0, 0.0, 1.0], (4, 1))


def test_the_force_bound_has_its_closed_form_threshold():
    # Weight W straight down, four contacts on a sphere's equator: each carries W / 4 by
    # friction, so its force is at least W sqrt(1 + mu^2) / (4 mu) (the pyramid has a
    # generator straight up the meridian, so it reaches the true cone there).
    mu, weight = 0.5, 9.81
    pts, n, t = sphere_equator(mu)
    need = weight * np.sqrt(1 + mu**2) / (4 * mu)
    loose = StabilitySpec(mu=mu, max_force=1.001 * need, require_closure=False).resolved(1.0)
    tight = StabilitySpec(mu=mu, max_force=0.999 * need, require_closure=False).resolved(1.0)
    ok = check_grasp(pts, n, loose, tangents=t)
    assert ok.holds and ok.max_force <= 1.001 * need + 1e-9
    assert ok.max_force == pytest.approx(need, rel=2e-3)
    bad = check_grasp(pts, n, tight, tangents=t)
    assert not bad.holds and bad.margin == -1.0


def test_the_margin_is_the_largest_disturbance_multiple_the_qp_can_balance():
    # Independent of the LP: at s = margin every wrench (weight + s d_k, and s d_k alone)
    # is balanced by the least-effort QP within the force bound; at 1.02 s one is not.
    pts, n, t = equator(V4)
    spec = StabilitySpec(mu=0.5, max_force=20.0, disturbance_force=3.0, disturbance_torque=2.0).resolved(1.5)
    check = check_grasp(pts, n, spec, tangents=t)
    s = check.margin
    assert 0.0 < s < MARGIN_CAP
    qp = ContactForceQP(4, mu=0.5)
    d = disturbance_wrenches(spec)
    w = spec.weight()

    def feasible(scale):
        wrenches = [w + scale * dk for dk in d] + [scale * dk for dk in d]
        return all(qp.solve(pts, n, wr, tangents=t, max_force=20.0).feasible for wr in wrenches)

    assert feasible(0.999 * s)
    assert not feasible(1.02 * s)
    # Doubling the disturbance halves the margin (the definition scales exactly).
    double = StabilitySpec(mu=0.5, max_force=20.0, disturbance_force=6.0, disturbance_torque=4.0).resolved(1.5)
    assert check_grasp(pts, n, double, tangents=t).margin == pytest.approx(s / 2, rel=1e-6)


def test_joint_torques_are_bounded_and_reported():
    # A made-up torque map tau_i = L f_i (three joints per contact): the vertical components
    # sum to the weight, so some joint needs at least L W / 4.
    mu, weight, lever = 0.8, 9.81, 0.3
    pts, n, t = sphere_equator(mu)
    spec = StabilitySpec(mu=mu, require_closure=False).resolved(1.0)

    def bounds(effort):
        maps = tuple(lever * np.eye(3) for _ in range(4))
        return TorqueBounds(maps, tuple(np.zeros(3) for _ in range(4)), tuple(np.full(3, effort) for _ in range(4)))

    assert not check_grasp(pts, n, spec, tangents=t, torques=bounds(0.99 * lever * weight / 4)).holds
    free = check_grasp(pts, n, spec, tangents=t, torques=bounds(100.0))
    assert free.holds
    assert free.torque_ratio == pytest.approx(np.max(np.abs(lever * free.forces)) / 100.0, rel=1e-12)


def test_spec_round_trip_and_defaults():
    spec = StabilitySpec(mu=0.7, mass=0.2).resolved(0.05)
    assert spec.max_force == pytest.approx(5 * 0.2 * 9.81)
    assert spec.disturbance_force == pytest.approx(0.1 * 0.2 * 9.81)
    assert spec.disturbance_torque == pytest.approx(0.1 * 0.2 * 9.81 * 0.05)
    assert StabilitySpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(InvalidInputError):
        StabilitySpec.from_dict({"mu": 0.5, "bogus": 1})


def random_egg_grasps(seed, count):
    """Three or four contacts anywhere on the egg's middle, random friction and force bounds."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        k = int(rng.integers(3, 5))
        vs = rng.uniform(-np.pi, np.pi, k)
        us = rng.uniform(-0.6, 0.6, k)
        pts = np.array([EGG.point(u, v) for u, v in zip(us, vs)])
        n = -np.array([EGG.normal(u, v) for u, v in zip(us, vs)])
        yield pts, n, StabilitySpec(mu=rng.uniform(0.3, 1.0), max_force=rng.uniform(5.0, 60.0)).resolved(1.5)


def test_the_fast_decision_agrees_with_the_margin():
    # grasp_resists splits the margin's LP by wrench: on random grasps (near the threshold
    # too) it must say "holds" exactly when check_grasp's margin is at least 1.
    from fingerplan.model.closure import grasp_resists

    agree = {True: 0, False: 0}
    for pts, n, spec in random_egg_grasps(7, 60):
        check = check_grasp(pts, n, spec)
        if abs(check.margin - 1.0) < 1e-6:
            continue
        fast = grasp_resists(pts, n, spec)
        assert fast == check.holds, (check.margin, spec)
        agree[fast] += 1
    assert agree[True] >= 5 and agree[False] >= 5


def test_the_margin_equals_the_coupled_linear_program():
    # check_grasp solves one LP per disturbance wrench; the margin's definition is one LP
    # over all wrenches at once, sharing s. Built here from the definition (scipy's
    # linprog, the coupled form) on random grasps, the two optima agree.
    from scipy.optimize import linprog

    from fingerplan.model.closure import _grasp_rows

    compared = 0
    for pts, n, spec in random_egg_grasps(8, 25):
        check = check_grasp(pts, n, spec)
        _, _, _, g, a_ub, b_ub = _grasp_rows(pts, n, spec, None, None, None)
        w, d = spec.weight(), disturbance_wrenches(spec)
        loads = [w] + [w] * len(d) + [np.zeros(6)] * len(d)
        scaled = [np.zeros(6), *d, *d]
        nv, blocks = g.shape[1], len(loads)
        a_eq = np.zeros((6 * blocks, nv * blocks + 1))
        a_in = np.zeros((len(b_ub) * blocks, nv * blocks + 1))
        for b in range(blocks):
            a_eq[6 * b : 6 * b + 6, nv * b : nv * b + nv] = g
            a_eq[6 * b : 6 * b + 6, -1] = scaled[b]
            a_in[len(b_ub) * b : len(b_ub) * (b + 1), nv * b : nv * b + nv] = a_ub
        cost = np.zeros(nv * blocks + 1)
        cost[-1] = -1.0
        res = linprog(
            cost, a_in, np.tile(b_ub, blocks), a_eq, -np.concatenate(loads),
            bounds=[(0, None)] * (nv * blocks) + [(0, MARGIN_CAP)], method="highs",
        )  # fmt: skip
        if not res.success:
            assert check.margin == -1.0 and not check.holds
            continue
        assert check.margin == pytest.approx(res.x[-1], abs=1e-7)
        compared += 1
    assert compared >= 10
