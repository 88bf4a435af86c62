"""Smooth driftless systems used by the examples and tests of the core."""

from __future__ import annotations

import sympy as sp

from fingerplan._validation import as_positive_int
from fingerplan.core.fields import VectorField, state_symbols
from fingerplan.core.smooth import DriftlessSystem

__all__ = ["brockett_integrator", "chained_form", "thesis_example3", "thesis_example4"]


def thesis_example3() -> DriftlessSystem:
    r"""Thesis Example 3 (eq. 2.22): a smooth nonlinear system that is not nilpotent.

    $$
    g_1 = (\cos x_1, \sin(x_1 + x_3), \sin^2 x_2), \quad g_2 = (1, \cos x_3, \cos x_1).
    $$
    """
    x = state_symbols(3)
    x1, x2, x3 = x
    g1 = VectorField([sp.cos(x1), sp.sin(x1 + x3), sp.sin(x2) ** 2], x, "g1")
    g2 = VectorField([1, sp.cos(x3), sp.cos(x1)], x, "g2")
    return DriftlessSystem([g1, g2], "thesis example 3")


def thesis_example4() -> DriftlessSystem:
    r"""Thesis Example 4 (eq. 2.31): $\dot x_1 = u_1, \dot x_2 = u_2, \dot x_3 = u_2 x_1$.

    Nilpotent of step 2, with $[f_1, f_2] = (0, 0, 1)$.
    """
    x = state_symbols(3)
    return DriftlessSystem([VectorField([1, 0, 0], x, "f1"), VectorField([0, 1, x[0]], x, "f2")], "thesis example 4")


def brockett_integrator() -> DriftlessSystem:
    r"""The Heisenberg (Brockett) integrator, nilpotent of step 2.

    $$
    g_1 = (1, 0, -x_2/2), \quad g_2 = (0, 1, x_1/2), \quad [g_1, g_2] = (0, 0, 1).
    $$
    """
    x = state_symbols(3)
    x1, x2 = x[0], x[1]
    half = sp.Rational(1, 2)
    g1 = VectorField([1, 0, -half * x2], x, "g1")
    g2 = VectorField([0, 1, half * x1], x, "g2")
    return DriftlessSystem([g1, g2], "Brockett integrator")


def chained_form(n: int = 4) -> DriftlessSystem:
    r"""The chained form with ``n`` states, nilpotent of step ``n - 1``.

    $$
    g_1 = (1, 0, x_2, x_3, \dots, x_{n-1}), \quad g_2 = (0, 1, 0, \dots, 0).
    $$
    """
    n = as_positive_int("n", n, minimum=3)
    x = state_symbols(n)
    g1 = VectorField([1, 0, *x[1 : n - 1]], x, "g1")
    g2 = VectorField([0, 1] + [0] * (n - 2), x, "g2")
    return DriftlessSystem([g1, g2], f"chained form ({n} states)")
