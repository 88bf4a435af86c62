r"""The shipped analytic object surfaces: symbolic charts, the egg, sphere and ellipsoid, and offsets.

A `ParametricSurface` is a [`ChartSurface`][fingerplan.model.surfaces.ChartSurface]
whose chart $c(u, v)$ is a sympy expression, so its derivatives are exact. `egg()` is
eq. (4.1), with a sphere and an ellipsoid beside it. `OffsetSurface` is a chart moved
along its normals, $c + d\, n$ (the fingertip centres' surface), and `offset_surface()`
makes one (a sphere's offset is a sphere).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp

from fingerplan._batched import cross, dot
from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.model.surfaces import ChartSurface, Surface

__all__ = ["OffsetSurface", "ParametricSurface", "egg", "ellipsoid", "offset_surface", "sphere"]


class ParametricSurface(ChartSurface):
    r"""A closed convex surface given symbolically by a latitude-longitude chart.

    The chart is a sympy expression, so its derivatives are exact.

    Args:
        name: A label.
        components: The three components of $c(u, v)$ as sympy expressions in the
            symbols ``u`` and ``v``.
        u: The latitude symbol.
        v: The longitude symbol.
        seed: A rough inverse of the chart, point -> (u, v), used to start Newton.
        pole_margin: Fitted coordinates with $|u| > \pi/2 -$ ``pole_margin``
            are refused: the chart degenerates at the poles.
        spec: Plain data that rebuilds the surface
            ([`surface_from_spec()`][fingerplan.model.objects.surface_from_spec]).
    """

    def __init__(
        self,
        name: str,
        components: tuple[sp.Expr, sp.Expr, sp.Expr],
        u: sp.Symbol,
        v: sp.Symbol,
        seed: Callable[[FloatArray], tuple[float, float]],
        pole_margin: float = 1e-3,
        spec: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(name, seed, pole_margin, spec)
        self._c = sp.Matrix(components)
        self._u, self._v = u, v
        self._functions: dict[tuple[int, str], Callable[[Any, Any], Any]] = {}

    def _lambdify(self, count: int, module: str) -> Callable[[Any, Any], Any]:
        """The first ``count`` of ``c, c_u, c_v, c_uu, c_uv, c_vv, c_uuu, c_uuv, c_uvv, c_vvv`` as one function."""
        c, u, v = self._c, self._u, self._v
        cu, cv = c.diff(u), c.diff(v)
        derivs = [c, cu, cv, cu.diff(u), cu.diff(v), cv.diff(v)]
        derivs += [cu.diff(u, u), cu.diff(u, v), cu.diff(v, v), cv.diff(v, v)]
        return sp.lambdify((u, v), [list(e) for e in derivs[:count]], modules=module, cse=True)

    def _compiled(self, count: int, module: str) -> Callable[[Any, Any], Any]:
        """`_lambdify()`, once per ``(count, module)``: 6 or 10 derivatives, ``math`` (one point) or ``numpy``."""
        key = (count, module)
        if key not in self._functions:
            self._functions[key] = self._lambdify(count, module)
        return self._functions[key]

    def _funcs(self, u: float, v: float) -> Any:
        return self._compiled(6, "math")(u, v)

    def _jets(self, u: float, v: float) -> Any:
        return self._compiled(10, "math")(u, v)

    def funcs_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at many ``(u, v)``: ``(6, N, 3)``."""
        return _rows(self._compiled(6, "numpy")(np.asarray(u, dtype=float), np.asarray(v, dtype=float)), len(u))

    def jets_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """The chart and its derivatives up to the third at many ``(u, v)``: ``(10, N, 3)``."""
        return _rows(self._compiled(10, "numpy")(np.asarray(u, dtype=float), np.asarray(v, dtype=float)), len(u))

    def scaled(self, scale: float) -> ParametricSurface:
        """The surface scaled by ``scale`` about the object origin."""
        k = as_positive("scale", scale)
        spec = None if self.spec is None else {**self.spec, "scale": k * float(self.spec.get("scale", 1.0))}
        if spec is not None and spec["scale"] == 1.0:
            del spec["scale"]
        seed = self._seed
        return ParametricSurface(
            f"{self.name} x{k:g}",
            tuple(k * e for e in self._c),
            self._u,
            self._v,
            lambda p: seed(np.asarray(p) / k),
            self.pole_margin,
            spec,
        )


def _rows(rows: Any, n: int) -> FloatArray:
    """A lambdified list of 3-vectors of arrays (constants left scalar) as ``(K, n, 3)``."""
    out = np.empty((len(rows), n, 3))
    for k, row in enumerate(rows):
        for j, x in enumerate(row):
            out[k, :, j] = x  # an array of n, or a constant broadcast
    return out


def _latlong_seed(sx: float, sy: float, sz: float, z_offset: Callable[[float], float] | None = None):
    def seed(p: FloatArray) -> tuple[float, float]:
        v = float(np.arctan2(p[1] / sy, p[0] / sx))
        r = float(np.linalg.norm(p / np.array([sx, sy, sz])))
        u = float(np.arcsin(np.clip(p[2] / (sz * r) if r > 0 else 0.0, -1.0, 1.0)))
        return u, v

    return seed


def egg(scale: float = 1.0) -> ParametricSurface:
    r"""The egg of eq. (4.1): blunt end up, radius 1 at the equator, height 3 (times ``scale``).

    $$
    c(u, v) = ((1 + u/\pi) \cos u \cos v,\ (1 + u/\pi) \cos u \sin v,\ 1.5 \sin u).
    $$
    """
    u, v = sp.symbols("u v", real=True)
    a = 1 + u / sp.pi
    base = ParametricSurface(
        "egg",
        (a * sp.cos(u) * sp.cos(v), a * sp.cos(u) * sp.sin(v), sp.Rational(3, 2) * sp.sin(u)),
        u,
        v,
        _latlong_seed(1.0, 1.0, 1.5),
        spec={"kind": "egg"},
    )
    return base if scale == 1.0 else base.scaled(scale)


def sphere(radius: float = 1.0, scale: float = 1.0) -> ParametricSurface:
    """A sphere of the given radius [m] (times ``scale``) about the object origin."""
    r = as_positive("radius", radius) * as_positive("scale", scale)
    u, v = sp.symbols("u v", real=True)
    return ParametricSurface(
        f"sphere({r:g})",
        (r * sp.cos(u) * sp.cos(v), r * sp.cos(u) * sp.sin(v), r * sp.sin(u)),
        u,
        v,
        _latlong_seed(r, r, r),
        spec={"kind": "sphere", "radius": r},
    )


def ellipsoid(a: float = 1.0, b: float = 0.8, c: float = 1.3, scale: float = 1.0) -> ParametricSurface:
    """An ellipsoid with semi-axes ``a, b, c`` [m] (times ``scale``) along the object axes."""
    k = as_positive("scale", scale)
    aa, bb, cc = k * as_positive("a", a), k * as_positive("b", b), k * as_positive("c", c)
    u, v = sp.symbols("u v", real=True)
    return ParametricSurface(
        f"ellipsoid({aa:g},{bb:g},{cc:g})",
        (aa * sp.cos(u) * sp.cos(v), bb * sp.cos(u) * sp.sin(v), cc * sp.sin(u)),
        u,
        v,
        _latlong_seed(aa, bb, cc),
        spec={"kind": "ellipsoid", "a": aa, "b": bb, "c": cc},
    )


def offset_surface(surface: Surface, distance: float) -> Surface:
    r"""The surface moved ``distance`` [m] outward along its normals, $c + d\, n$ (same normals).

    A sphere's offset is the sphere of radius $R + d$; a mesh object's, the exact surface at
    ``distance`` from its mesh ([`MeshOffset`][fingerplan.model.mesh_offset.MeshOffset], a radial
    chart of its own); other charts get `OffsetSurface` (the same chart).

    Raises:
        InvalidInputError: a surface that is not a `ChartSurface` (nothing to offset).
    """
    d = as_positive("distance", distance)
    exact = getattr(surface, "offset_by", None)  # a mesh: its exact offset, not its chart's
    if exact is not None:
        return exact(d)
    spec = getattr(surface, "spec", None)
    if spec is not None and spec.get("kind") == "sphere":
        return sphere(float(spec["radius"]) + d)
    if not isinstance(surface, ChartSurface):
        raise InvalidInputError(f"cannot offset {surface!r}: not a ChartSurface", surface)
    return OffsetSurface(surface, d)


class OffsetSurface(ChartSurface):
    r"""A chart moved ``distance`` outward along its normals: $c + d\, n$, same normals.

    Its point and derivatives come from the base chart's first three derivatives: with
    $m = c_v \times c_u$ and $n = m / |m|$,
    $n_a = (m_a - n (n \cdot m_a)) / |m|$ and
    $n_{ab} = (m_{ab} - n_b (n \cdot m_a) - n_a (n \cdot m_b) - n (n_b \cdot m_a + n \cdot m_{ab})) / |m|$.
    """

    def __init__(self, base: ChartSurface, distance: float) -> None:
        super().__init__(f"{base.name} offset {distance:g}", base._seed, base.pole_margin)
        self.base = base
        self.distance = float(distance)

    def _funcs(self, uu: float, vv: float) -> FloatArray:
        return _offset_funcs(np.array(self.base._jets(uu, vv), dtype=float), self.distance)

    def funcs_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at many ``(u, v)``: ``(6, N, 3)``."""
        return _offset_funcs(self.base.jets_many(u, v), self.distance)


def _offset_funcs(jets: FloatArray, d: float) -> FloatArray:
    """The offset chart's ``[c, c_u, c_v, c_uu, c_uv, c_vv]`` from the base's jets ``(10, ..., 3)``."""
    p, pu, pv, puu, puv, pvv, puuu, puuv, puvv, pvvv = jets
    # m = c_v x c_u, m_a = c_va x c_u + c_v x c_ua and
    # m_ab = c_vab x c_u + c_va x c_ub + c_vb x c_ua + c_v x c_uab: all 17 cross products at once.
    left = np.stack([pv, puv, pv, pvv, pv, puuv, puv, puv, pv, puvv, puv, pvv, pv, pvvv, pvv, pvv, pv])
    right = np.stack([pu, pu, puu, pu, puv, pu, puu, puu, puuu, pu, puv, puu, puuv, pu, puv, puv, puvv])
    x = cross(left, right)
    m, ma, mab = x[0], (x[1] + x[2], x[3] + x[4]), (x[5:9].sum(axis=0), x[9:13].sum(axis=0), x[13:17].sum(axis=0))
    norm = np.sqrt(dot(m, m))
    n = m / norm
    n_ma = (dot(n, ma[0]), dot(n, ma[1]))
    na = ((ma[0] - n * n_ma[0]) / norm, (ma[1] - n * n_ma[1]) / norm)

    def nab(a: int, b: int, k: int) -> FloatArray:
        """n_ab from m_ab (``mab[k]``)."""
        return (mab[k] - na[b] * n_ma[a] - na[a] * n_ma[b] - n * (dot(na[b], ma[a]) + dot(n, mab[k]))) / norm

    first = [p + d * n, pu + d * na[0], pv + d * na[1]]
    return np.stack([*first, puu + d * nab(0, 0, 0), puv + d * nab(0, 1, 1), pvv + d * nab(1, 1, 2)])
