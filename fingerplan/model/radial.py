r"""Star-shaped surfaces $c(u, v) = o + \rho(d)\, d$: a radius for every direction.

A `RadialSurface` is the surface whose point in the unit direction $d$ from
its centre $o$ is at distance $\rho(d)$. Its chart is the latitude-longitude
chart of the directions, $d(u, v) = R_p (\cos u \cos v, \cos u \sin v, \sin u)$,
with the rotation $R_p$ taking the chart's pole axis to ``pole_axis``: the poles
can be put where no finger goes. The radius is any smooth function of the direction with
its first three derivatives (`PolynomialRadius`, fitted to meshes in
[`fingerplan.model.meshes`][fingerplan.model.meshes]; `SuperquadricRadius`), and the chart's derivatives
follow by the chain rule, numerically, exactly (no finite differences).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from fingerplan._validation import FloatArray, as_positive, as_vector
from fingerplan.errors import InvalidInputError
from fingerplan.model.surfaces import ChartSurface

__all__ = [
    "MAX_EXPONENT",
    "PolynomialRadius",
    "RadialSurface",
    "Radius",
    "SuperquadricRadius",
    "direction_jets",
    "jet_function",
    "jet_product",
    "superquadric",
]

# Truncated Taylor series in (u, v) to the third order ("jets"): coefficients of
# 1, u, v, u^2, uv, v^2, u^3, u^2 v, u v^2, v^3 (the order of ChartSurface._jets), so that
# products, powers and smooth functions of jets give every derivative at once.
_POWERS = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)]
_FACTORIAL = np.array([float(np.prod(range(1, i + 1)) * np.prod(range(1, j + 1))) for i, j in _POWERS])
_PRODUCT = np.zeros((10, 10, 10))
for _i, (_a, _b) in enumerate(_POWERS):
    for _j, (_c, _d) in enumerate(_POWERS):
        if (_a + _c, _b + _d) in _POWERS:
            _PRODUCT[_i, _j, _POWERS.index((_a + _c, _b + _d))] = 1.0
_LEFT, _RIGHT, _TO = np.nonzero(_PRODUCT)
_SCATTER = np.zeros((len(_TO), 10))
_SCATTER[np.arange(len(_TO)), _TO] = 1.0


def jet_product(a: FloatArray, b: FloatArray) -> FloatArray:
    """The product of two jets (last axis: the 10 Taylor coefficients), broadcast over the others."""
    return (a[..., _LEFT] * b[..., _RIGHT]) @ _SCATTER


def jet_function(x: FloatArray, derivatives: Any) -> FloatArray:
    """``f(x)`` for a jet ``x``, from ``f`` and its first three derivatives at ``x``'s value."""
    f0, f1, f2, f3 = derivatives
    delta = x.copy()
    delta[..., 0] = 0.0
    d2 = jet_product(delta, delta)
    d3 = jet_product(d2, delta)
    out = f1[..., None] * delta + (0.5 * f2)[..., None] * d2 + (f3 / 6.0)[..., None] * d3
    out[..., 0] += f0
    return out


class Radius(Protocol):
    """A radius function of the direction, evaluated on jets."""

    def jet(self, d: FloatArray) -> FloatArray:
        """The radius as a jet, from the direction's jets ``(N, 3, 10)``: ``(N, 10)``."""
        ...


def direction_jets(u: FloatArray, v: FloatArray) -> FloatArray:
    r"""The unit direction $(\cos u \cos v, \cos u \sin v, \sin u)$ as jets at ``(u, v)``, ``(N, 3, 10)``."""
    cu, su, cv, sv = np.cos(u), np.sin(u), np.cos(v), np.sin(v)
    zero = np.zeros_like(u)
    d = np.stack([cu * cv, cu * sv, su], -1)
    du = np.stack([-su * cv, -su * sv, cu], -1)
    dv = np.stack([-cu * sv, cu * cv, zero], -1)
    duv = np.stack([su * sv, -su * cv, zero], -1)
    dvv = np.stack([-cu * cv, -cu * sv, zero], -1)
    duvv = np.stack([su * cv, su * sv, zero], -1)
    derivs = np.stack([d, du, dv, -d, duv, dvv, -du, -dv, duvv, -dv], -1)  # (N, 3, 10)
    return derivs / _FACTORIAL


class RadialSurface(ChartSurface):
    r"""The star-shaped surface $o + \rho(d)\, d$ (see the module documentation).

    Args:
        name: A label.
        radius: The radius function (`PolynomialRadius`, `SuperquadricRadius`).
        centre: The centre $o$ [m] in the object frame (inside the object).
        pole_axis: The chart's pole direction in the object frame (default ``z``).
        spec: Plain data that rebuilds it ([`surface_from_spec()`][fingerplan.model.objects.surface_from_spec]).
        pole_margin: As [`ChartSurface`][fingerplan.model.surfaces.ChartSurface].
    """

    def __init__(
        self,
        name: str,
        radius: Radius,
        centre: Any = (0.0, 0.0, 0.0),
        pole_axis: Any = (0.0, 0.0, 1.0),
        spec: dict[str, Any] | None = None,
        pole_margin: float = 1e-3,
    ) -> None:
        self.radius = radius
        self.centre = as_vector("centre", centre, 3)
        axis = as_vector("pole_axis", pole_axis, 3)
        if not np.linalg.norm(axis) > 0:
            raise InvalidInputError(f"pole_axis must be nonzero, got {axis.tolist()}", axis)
        self.pole_axis = axis / np.linalg.norm(axis)
        self._rot = _rotation_to(self.pole_axis)
        super().__init__(name, self._seed_of, pole_margin, spec)

    def _seed_of(self, p: FloatArray) -> tuple[float, float]:
        d = self._rot.T @ (np.asarray(p, dtype=float) - self.centre)
        n = float(np.linalg.norm(d))
        u = float(np.arcsin(np.clip(d[2] / n, -1.0, 1.0))) if n > 0 else 0.0
        return u, float(np.arctan2(d[1], d[0]))

    def jets_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """The chart and its derivatives up to the third at many ``(u, v)``, ``(10, N, 3)``."""
        dj = np.einsum("ij,njk->nik", self._rot, direction_jets(np.asarray(u, dtype=float), np.asarray(v, dtype=float)))
        rho = self.radius.jet(dj)  # (N, 10)
        c = jet_product(rho[:, None, :], dj)  # (N, 3, 10)
        c[:, :, 0] += self.centre
        return np.moveaxis(c * _FACTORIAL, -1, 0)

    def _jets(self, u: float, v: float) -> FloatArray:
        return self.jets_many(np.array([u]), np.array([v]))[:, 0]

    def funcs_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at many ``(u, v)``: ``(6, N, 3)``."""
        return self.jets_many(u, v)[:6]

    def values(self, d: FloatArray) -> FloatArray:
        """The radius at unit directions ``d`` ``(N, 3)`` (object frame)."""
        jets = np.zeros((len(d), 3, 10))
        jets[:, :, 0] = d
        return self.radius.jet(jets)[:, 0]


def _rotation_to(axis: FloatArray) -> FloatArray:
    """A rotation taking ``z`` to the unit vector ``axis`` (the identity for ``z``)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(axis @ z)
    if c > 1.0 - 1e-15:
        return np.eye(3)
    if c < -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(z, axis)
    s = float(np.linalg.norm(k))
    k /= s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1.0 - c) * kx @ kx


class PolynomialRadius:
    r"""A radius that is a polynomial of degree ``degree`` in the direction's components.

    The basis is the monomials $x^i y^j z^k$ with $k \le 1$,
    $i + j + k \le L$: on the unit sphere ($z^2 = 1 - x^2 - y^2$) they span
    the spherical harmonics of degree up to $L$, $(L + 1)^2$ of them.

    With ``power`` $p > 0$ the polynomial is $\rho^{-p}$ instead, so
    $\rho = P(d)^{-1/p}$: an ellipsoid is $p = 2$, degree 2, exactly, and
    flat-sided convex shapes fit without ripples.

    Args:
        degree: The degree $L$.
        coefficients: One per monomial, in the order of `basis()`.
        power: 0 ($\rho = P$) or $p > 0$ ($\rho = P^{-1/p}$).
    """

    def __init__(self, degree: int, coefficients: Any, power: float = 0.0) -> None:
        self.degree = int(degree)
        self.power = float(power)
        self.exponents = self.basis(self.degree)
        self.coefficients = np.asarray(coefficients, dtype=float).reshape(-1)
        if self.coefficients.shape != (len(self.exponents),):
            raise InvalidInputError(
                f"a degree-{self.degree} radius has {len(self.exponents)} coefficients, got {self.coefficients.size}",
                self.coefficients.size,
            )

    @staticmethod
    def basis(degree: int) -> np.ndarray:
        """The exponents ``(i, j, k)`` of the basis monomials, ``(M, 3)``."""
        rows = [(i, n - i - k, k) for n in range(degree + 1) for k in (0, 1) if k <= n for i in range(n - k + 1)]
        return np.array(rows, dtype=int).reshape(-1, 3)

    @classmethod
    def design(cls, degree: int, d: FloatArray) -> FloatArray:
        """The basis monomials at the directions ``d`` ``(N, 3)``: the least-squares matrix ``(N, M)``."""
        e = cls.basis(degree)
        return np.prod(np.asarray(d, dtype=float)[:, None, :] ** e[None, :, :], axis=2)

    def jet(self, d: FloatArray) -> FloatArray:
        """The radius as a jet, from the direction's jets ``(N, 3, 10)``: ``(N, 10)``."""
        powers = [np.zeros_like(d)]
        powers[0][..., 0] = 1.0
        for _ in range(self.degree):
            powers.append(jet_product(powers[-1], d))
        p = np.stack(powers, axis=1)  # (N, L + 1, 3, 10)
        e = self.exponents
        mono = jet_product(jet_product(p[:, e[:, 0], 0], p[:, e[:, 1], 1]), p[:, e[:, 2], 2])  # (N, M, 10)
        poly = np.einsum("m,nmk->nk", self.coefficients, mono)
        if self.power == 0.0:
            return poly
        return _inverse_root(poly, self.power)

    def values(self, d: FloatArray) -> FloatArray:
        """The radius at unit directions ``d`` ``(N, 3)``."""
        poly = self.design(self.degree, d) @ self.coefficients
        return poly if self.power == 0.0 else poly ** (-1.0 / self.power)


def _inverse_root(f: FloatArray, p: float) -> FloatArray:
    """The jet of $f^{-1/p}$ from the jet of $f > 0$."""
    k, f0 = 1.0 / p, f[:, 0]
    derivs = (f0**-k, -k * f0 ** (-k - 1), k * (k + 1) * f0 ** (-k - 2), -k * (k + 1) * (k + 2) * f0 ** (-k - 3))
    return jet_function(f, derivs)


#: The largest superquadric exponent (its radius takes exponent - 1 products a point; 100 is
#: already a box with edges rounded to 1 % of its size).
MAX_EXPONENT = 100


class SuperquadricRadius:
    r"""The radius of the superellipsoid $|x/a|^n + |y/b|^n + |z/c|^n = 1$, ``n`` even.

    $\rho(d) = F(d)^{-1/n}$ with $F = \sum_i (d_i / s_i)^n$.
    """

    def __init__(self, a: float, b: float, c: float, exponent: int = 4) -> None:
        self.semi_axes = np.array([as_positive("a", a), as_positive("b", b), as_positive("c", c)])
        n = int(exponent) if float(exponent) == int(exponent) else -1
        if n < 2 or n % 2 or n > MAX_EXPONENT:
            raise InvalidInputError(
                f"the superquadric exponent must be an even integer in 2..{MAX_EXPONENT}, got {exponent!r}", exponent
            )
        self.exponent = n

    def jet(self, d: FloatArray) -> FloatArray:
        """The radius as a jet, from the direction's jets ``(N, 3, 10)``: ``(N, 10)``."""
        x = d / self.semi_axes[:, None]
        power = x
        for _ in range(self.exponent - 1):
            power = jet_product(power, x)
        return _inverse_root(power.sum(axis=1), self.exponent)


def superquadric(
    a: float = 0.9, b: float = 0.8, c: float = 1.0, exponent: int = 4, scale: float = 1.0
) -> RadialSurface:
    """The superellipsoid $|x/a|^n + |y/b|^n + |z/c|^n = 1$ [m] about the object origin (a rounded box for n = 4).

    Raises:
        DomainError: a semi-axis or the scale not positive.
        InvalidInputError: an exponent that is not an even integer >= 2.
    """
    k = as_positive("scale", scale)
    radius = SuperquadricRadius(k * a, k * b, k * c, exponent)
    aa, bb, cc = radius.semi_axes.tolist()
    spec: dict[str, Any] = {"kind": "superquadric", "a": a, "b": b, "c": c, "exponent": radius.exponent}
    if k != 1.0:
        spec["scale"] = k
    return RadialSurface(f"superquadric({aa:g},{bb:g},{cc:g},{radius.exponent})", radius, spec=spec)
