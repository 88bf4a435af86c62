r"""Forward P. Hall coordinates from an extended input.

The formal solution of $\dot S = S (v_1 B_1 + \dots + v_z B_z)$ is written
$S(t) = e^{h_1(t) B_1} \cdots e^{h_z(t) B_z}$ (thesis eq. 2.12): the flows of
$B_1, B_2, \dots$ are applied in that order (eq. 2.13). Two ways to get the
coordinates $h_i$ are offered.

``method="recursion"`` is the thesis' recursion (2.14)-(2.15): for a generator
$\dot h_i = v_i$, and for $B_i = [B_j, B_k]$

$$
\dot h_i = -v_j h_k + v_i .
$$

It is exact up to degree 2. From degree 3 on it drops terms: for two generators the exact
equation of $B_5 = [X_2, [X_1, X_2]]$ is
$\dot h_5 = v_5 - v_2 h_3 + \tfrac12 v_1 h_2^2$, where (2.15) (and Example 2)
gives $v_5 - v_2 h_3$.

``method="exact"`` solves the Chen-Fliess-Sussmann equation in the free nilpotent Lie
algebra of step ``k``: differentiating the product gives

$$
\sum_i \dot h_i \, \mathrm{Ad}_{\exp(-h_z B_z)} \cdots \mathrm{Ad}_{\exp(-h_{i+1} B_{i+1})} B_i
= \sum_i v_i B_i,
$$

a unit lower-triangular linear system for $\dot h$ built from the structure
constants of [`HallBasis`][fingerplan.core.hall.HallBasis].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_triangular

from fingerplan._validation import FloatArray, as_positive, as_vector
from fingerplan.core.hall import HallBasis
from fingerplan.errors import InvalidInputError, PlanningError

__all__ = ["CoordinateMethod", "coordinate_rates", "forward_hall_coordinates"]

CoordinateMethod = Literal["recursion", "exact"]
InputLike = FloatArray | Callable[[float], FloatArray]


def _ad_exponentials(basis: HallBasis, h: FloatArray) -> list[FloatArray]:
    return [expm(-h[a] * basis.ad_matrix(a)) if h[a] != 0.0 else np.eye(len(basis)) for a in range(len(basis))]


def coordinate_rates(basis: HallBasis, h: FloatArray, v: FloatArray, method: CoordinateMethod) -> FloatArray:
    r"""Return $\\dot h$ at coordinates ``h`` for the extended input ``v``."""
    z = len(basis)
    if method == "recursion":
        hdot = np.array(v, dtype=float, copy=True)
        for e in basis.elements:
            if e.left is not None and e.right is not None:
                hdot[e.index] -= v[e.left] * h[e.right]
        return hdot
    if method == "exact":
        mats = _ad_exponentials(basis, h)
        cols = np.zeros((z, z))
        acc = np.eye(z)
        for i in range(z - 1, -1, -1):
            cols[:, i] = acc[:, i]
            acc = acc @ mats[i]
        # Ad adds only higher-degree terms and the basis is ordered by degree, so the
        # matrix is unit lower triangular.
        return solve_triangular(cols, v, lower=True, unit_diagonal=True, check_finite=False)
    raise InvalidInputError(f"method must be 'recursion' or 'exact', got {method!r}", method)


def forward_hall_coordinates(
    basis: HallBasis,
    v: InputLike,
    T: float,
    method: CoordinateMethod = "recursion",
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> FloatArray:
    """Integrate the forward P. Hall coordinates over ``[0, T]``.

    Args:
        basis: The P. Hall basis (``z`` elements).
        v: The extended input, a constant vector of length ``z`` or a function of time
            returning one. Entries of elements not in the extended system are zero.
        T: Final time [s], > 0.
        method: ``"recursion"`` (thesis eq. 2.14-2.15) or ``"exact"`` (see module doc).
        rtol: Relative tolerance of the integrator.
        atol: Absolute tolerance of the integrator.

    Returns:
        The coordinates ``h(T)``, shape ``(z,)``.
    """
    T = as_positive("T", T)
    z = len(basis)
    if method not in ("recursion", "exact"):
        raise InvalidInputError(f"method must be 'recursion' or 'exact', got {method!r}", method)
    if callable(v):
        v_of_t: Callable[[float], FloatArray] = lambda t: as_vector("v(t)", v(t), z)  # noqa: E731
    else:
        v_const = as_vector("v", v, z)
        v_of_t = lambda t: v_const  # noqa: E731
    sol = solve_ivp(
        lambda t, h: coordinate_rates(basis, h, v_of_t(t), method),
        (0.0, T),
        np.zeros(z),
        method="DOP853",
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:  # pragma: no cover - the right-hand side is polynomial
        raise PlanningError(f"P. Hall coordinate integration failed: {sol.message}")
    return np.asarray(sol.y[:, -1], dtype=float)
