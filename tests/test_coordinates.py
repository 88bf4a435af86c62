"""Forward P. Hall coordinates: closed forms, the thesis' numbers, recursion versus exact."""

import numpy as np
import pytest

from fingerplan.core.coordinates import forward_hall_coordinates
from fingerplan.core.hall import HallBasis
from fingerplan.errors import DomainError, InvalidInputError, ShapeError


def test_degree_two_closed_form_both_methods():
    """For constant v: h3 = v3 T - v1 v2 T^2 / 2."""
    basis = HallBasis(2, 2)
    v = np.array([-0.75, 1.0, 0.25])
    T = 2.0
    for method in ("recursion", "exact"):
        h = forward_hall_coordinates(basis, v, T, method)
        np.testing.assert_allclose(h, [v[0] * T, v[1] * T, v[2] * T - v[0] * v[1] * T**2 / 2], atol=1e-12)


def test_example3_coordinates_eq_2_25():
    """Example 3: v = Ge(0)^-1 (0.5, 1, 2)/2 gives h = (-1.5, 2, 2)."""
    ge = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, -2.0], [0.0, 1.0, 0.0]])
    v = np.linalg.solve(ge, np.array([0.5, 1.0, 2.0]) / 2.0)
    h = forward_hall_coordinates(HallBasis(2, 2), v, 2.0)
    np.testing.assert_allclose(h, [-1.5, 2.0, 2.0], atol=1e-12)


def test_recursion_drops_the_h2_squared_term_of_b5():
    """Exact: h5' = v5 - v2 h3 + v1 h2^2 / 2; the thesis' (2.15) has no last term."""
    basis = HallBasis(2, 3)
    v = np.array([0.7, -1.3, 0.4, 0.0, 0.0])
    T = 1.5
    rec = forward_hall_coordinates(basis, v, T, "recursion")
    ex = forward_hall_coordinates(basis, v, T, "exact")
    v1, v2, v3 = v[:3]
    # Closed forms: h2 = v2 t, h3 = v3 t - v1 v2 t^2/2.
    h5_rec = -v2 * (v3 * T**2 / 2 - v1 * v2 * T**3 / 6)
    h5_ex = h5_rec + v1 * v2**2 * T**3 / 6
    h4 = -v1 * (v3 * T**2 / 2 - v1 * v2 * T**3 / 6)
    np.testing.assert_allclose(rec[3:], [h4, h5_rec], atol=1e-12)
    np.testing.assert_allclose(ex[3:], [h4, h5_ex], atol=1e-12)


def test_exact_coordinates_reproduce_the_group_element():
    """exp-product of the exact coordinates equals the solution of S' = S sum v_i B_i."""
    basis = HallBasis(2, 4)
    z = len(basis)
    rng = np.random.default_rng(3)
    v = np.zeros(z)
    v[:5] = rng.normal(size=5)
    T = 1.0
    h = forward_hall_coordinates(basis, v, T, "exact")
    prod = {(): 1.0}
    for i in range(z):
        prod = basis.multiply(prod, basis.exp(basis.from_hall(np.eye(z)[i] * h[i])))
    # Constant v: S(T) = exp(T sum v_i B_i).
    direct = basis.exp(basis.from_hall(v * T))
    words = set(prod) | set(direct)
    assert max(abs(prod.get(w, 0.0) - direct.get(w, 0.0)) for w in words) < 1e-11


def test_time_varying_input():
    basis = HallBasis(2, 2)
    h = forward_hall_coordinates(basis, lambda t: np.array([1.0, t, 0.0]), 1.0)
    # h2 = t^2/2, h3 = -int_0^1 s^2/2 ds = -1/6.
    np.testing.assert_allclose(h, [1.0, 0.5, -1.0 / 6.0], atol=1e-12)


def test_bad_input():
    basis = HallBasis(2, 2)
    with pytest.raises(ShapeError):
        forward_hall_coordinates(basis, np.ones(4), 1.0)
    with pytest.raises(DomainError):
        forward_hall_coordinates(basis, np.ones(3), 0.0)
    with pytest.raises(InvalidInputError):
        forward_hall_coordinates(basis, np.ones(3), 1.0, "magic")
