"""Vector fields and Lie brackets: closed forms, finite differences, algebraic identities."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerplan.core.fields import VectorField, lie_bracket, state_symbols
from fingerplan.errors import DimensionMismatchError, FingerplanError, InvalidInputError, NonFiniteError, ShapeError
from fingerplan.systems import thesis_example3

X = state_symbols(3)


def test_example3_bracket_matches_eq_2_23():
    g1, g2 = thesis_example3().fields
    x1, x2, x3 = X
    printed = [
        sp.sin(x1),
        -sp.sin(x3) * sp.sin(x2) ** 2 - sp.cos(x1 + x3) - sp.cos(x1 + x3) * sp.cos(x1),
        -sp.sin(x1) * sp.cos(x1) - 2 * sp.sin(x2) * sp.cos(x2) * sp.cos(x3),
    ]
    assert lie_bracket(g1, g2).equals(VectorField(printed, X))


def test_bracket_equals_finite_difference_of_flows():
    """[f, g](x) = d/dt at 0 of (Dg f - Df g), checked with central differences of the fields."""
    g1, g2 = thesis_example3().fields
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.uniform(-1, 1, 3)
        eps = 1e-6
        dg2_f1 = (g2(x + eps * g1(x)) - g2(x - eps * g1(x))) / (2 * eps)
        dg1_f2 = (g1(x + eps * g2(x)) - g1(x - eps * g2(x))) / (2 * eps)
        np.testing.assert_allclose(lie_bracket(g1, g2)(x), dg2_f1 - dg1_f2, atol=1e-8)


def test_jacobian_against_finite_differences():
    g1, _ = thesis_example3().fields
    x = np.array([0.3, -0.4, 0.9])
    eps = 1e-6
    fd = np.column_stack([(g1(x + eps * e) - g1(x - eps * e)) / (2 * eps) for e in np.eye(3)])
    np.testing.assert_allclose(g1.jacobian(x), fd, atol=1e-8)


def test_constant_fields_fast_path():
    a = VectorField.constant([1.0, 2.0, 0.5], X, "a")
    b = VectorField.constant([0.0, -1.0, 3.0], X, "b")
    assert a.is_constant and b.is_constant
    assert lie_bracket(a, b).is_zero
    np.testing.assert_array_equal(a([5, 6, 7]), [1.0, 2.0, 0.5])


def _poly_field(coeffs, name):
    x1, x2, x3 = X
    monos = [1, x1, x2, x3, x1 * x2, x2 * x3, x1**2]
    comps = [sum(int(c) * m for c, m in zip(row, monos)) for row in coeffs]
    return VectorField(comps, X, name)


poly_coeffs = st.lists(st.lists(st.integers(-3, 3), min_size=7, max_size=7), min_size=3, max_size=3)


@settings(max_examples=10, deadline=None)
@given(poly_coeffs, poly_coeffs, poly_coeffs)
def test_antisymmetry_and_jacobi_identity(ca, cb, cc):
    f, g, h = _poly_field(ca, "f"), _poly_field(cb, "g"), _poly_field(cc, "h")
    assert (lie_bracket(f, g) + lie_bracket(g, f)).is_zero
    jacobi = lie_bracket(f, lie_bracket(g, h)) + lie_bracket(g, lie_bracket(h, f)) + lie_bracket(h, lie_bracket(f, g))
    assert jacobi.is_zero


def test_bad_input_errors():
    with pytest.raises(DimensionMismatchError) as err:
        VectorField([1, 2], X)
    assert err.value.expected == 3 and err.value.got == 2
    with pytest.raises(InvalidInputError, match="y"):
        VectorField([1, sp.Symbol("y"), 0], X)
    g1, _ = thesis_example3().fields
    with pytest.raises(ShapeError):
        g1([1.0, 2.0])
    with pytest.raises(NonFiniteError):
        g1([np.nan, 0, 0])
    other = VectorField([1, 0], state_symbols(2))
    with pytest.raises(DimensionMismatchError):
        lie_bracket(g1, other)
    assert issubclass(DimensionMismatchError, FingerplanError)
