"""Contact forces with friction (osqp) and force closure: analytic cases on the egg."""

from __future__ import annotations

import numpy as np
import pytest

from fingerplan.errors import DomainError, InvalidInputError, NonFiniteError, ShapeError
from fingerplan.model.stability import (
    ContactForceQP,
    StabilitySpec,
    cone_generators,
    force_closure_margin,
    grasp_matrix,
)
from fingerplan.model.surfaces import egg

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
    assert force_closure_margin(pts, n, 0.5, tangents=t) > 0.3


def test_three_equator_contacts_need_friction_above_the_normal_tilt():
    pts, n, t = equator(V4[1:])
    pull_up = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    weight_down = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    low = ContactForceQP(3, mu=0.999 * MU_CRITICAL)
    assert not low.solve(pts, n, pull_up, tangents=t).feasible
    assert low.solve(pts, n, weight_down, tangents=t).feasible  # the normals themselves push up
    assert force_closure_margin(pts, n, 0.999 * MU_CRITICAL, tangents=t) == -1.0
    high = ContactForceQP(3, mu=1.1 * MU_CRITICAL)
    sol = high.solve(pts, n, pull_up, tangents=t)
    assert sol.feasible and sol.residual <= 1e-9
    assert force_closure_margin(pts, n, 1.1 * MU_CRITICAL, tangents=t) > 0.0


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
        force_closure_margin(pts[:2], n[:2], 0.5)
    with pytest.raises(InvalidInputError, match="set up for 4 contacts"):
        qp.solve(pts[:3], n[:3], np.zeros(6))
    with pytest.raises(DomainError):
        StabilitySpec(mass=-1.0)
