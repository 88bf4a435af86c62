r"""The object surface's interface and its numerical charts with fitted coordinates $(u, v, z)$.

A surface is a latitude-longitude chart $c(u, v)$ of a closed convex surface in the
object frame, $u \in (-\pi/2, \pi/2)$ (from the lower to the upper pole),
$v \in (-\pi, \pi]$. The outward unit normal is
$n = (c_v \times c_u) / \|c_v \times c_u\|$. A point with fitted coordinates
$(u, v, z)$ is $c(u, v) + z\, n(u, v)$ (thesis Section 4.1):
$z = 0$ on the surface, $z > 0$ outside.

`Surface` is what the planners need of one; `ChartSurface` holds what every chart
shares (the Newton projection, normals, the fitted Jacobian, the tessellation) on its
derivatives. The charts themselves: symbolic ones and offsets in
[`fingerplan.model.shapes`][fingerplan.model.shapes] (the egg of eq. (4.1), a sphere, an
ellipsoid), superquadrics and meshes as radial charts
([`fingerplan.model.radial`][fingerplan.model.radial], [`fingerplan.model.meshes`][fingerplan.model.meshes]).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from fingerplan._batched import cross, dot, solve3
from fingerplan._validation import FloatArray, as_finite, as_matrix, as_positive, as_positive_int, as_vector
from fingerplan.errors import ConvergenceError, DomainError, InvalidInputError, NonFiniteError

__all__ = ["ChartSurface", "Surface", "Tessellation"]

HALF_PI = 0.5 * np.pi


@dataclass(frozen=True)
class Tessellation:
    """A closed triangle mesh of a surface, with triangles wound outward.

    Attributes:
        vertices: ``(V, 3)`` points in the object frame.
        triangles: ``(F, 3)`` vertex indices.
        inset: Largest distance by which the mesh lies inside the true surface,
            measured at face centres and edge midpoints (a spread-out sample of at most
            1500 of them).
    """

    vertices: FloatArray
    triangles: np.ndarray
    inset: float


@runtime_checkable
class Surface(Protocol):
    r"""What the planners, contact selection and the verifier need of an object's surface.

    A chart $c(u, v)$ in the object frame with its outward unit normal and the fitted
    coordinates $(u, v, z)$: the point $c(u, v) + z\, n(u, v)$.
    `ChartSurface` is the implementation shipped here: symbolic
    (`ParametricSurface`), radial ([`RadialSurface`][fingerplan.model.radial.RadialSurface],
    meshes) and offset (`OffsetSurface`) charts.
    """

    name: str

    def check_uv(self, u: float, v: float) -> tuple[float, float]:
        """Validate ``(u, v)`` and return it with ``v`` wrapped (raises DomainError off the chart)."""
        ...

    def point(self, u: float, v: float) -> FloatArray:
        """$c(u, v)$ [m]."""
        ...

    def derivatives(self, u: float, v: float) -> tuple[FloatArray, FloatArray]:
        """$(c_u, c_v)$."""
        ...

    def normal(self, u: float, v: float) -> FloatArray:
        """The outward unit normal."""
        ...

    def fitted_to_point(self, uvz: Any) -> FloatArray:
        """The point of fitted coordinates ``(u, v, z)`` [m]."""
        ...

    def point_to_fitted(self, point: Any, seed: tuple[float, float] | None = None) -> FloatArray:
        """Fitted coordinates ``(u, v, z)`` of a point (projection along the normal)."""
        ...

    def fitted_to_points(self, uvz: Any) -> FloatArray:
        """`fitted_to_point()` of ``(N, 3)`` fitted coordinates at once."""
        ...

    def points_to_fitted(self, points: Any, seeds: Any = None, *, strict: bool = True) -> FloatArray:
        """`point_to_fitted()` of ``(N, 3)`` points at once (with ``strict`` False, NaN rows where it fails)."""
        ...

    def frames_many(self, uv: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Points, ``c_u`` tangents and outward unit normals at ``(N, 2)`` ``(u, v)``."""
        ...

    def seed(self, point: Any) -> tuple[float, float]:
        """A rough ``(u, v)`` for a point near the surface."""
        ...

    def tessellate(self, n_u: int = 64, n_v: int = 128) -> Tessellation:
        """A closed triangle mesh of the surface."""
        ...


class ChartSurface:
    r"""A closed convex surface given by a latitude-longitude chart, evaluated numerically.

    Subclasses provide `_funcs()` (the point and its first and second derivatives at
    ``(u, v)``) and, for offsets, `_jets()` (up to the third derivatives); the Newton
    projection, the normals, the fitted Jacobian and the tessellation are shared.

    Args:
        name: A label.
        seed: A rough inverse of the chart, point -> (u, v), used to start Newton.
        pole_margin: Fitted coordinates with $|u| > \pi/2 -$ ``pole_margin``
            are refused: the chart degenerates at the poles.
        spec: Plain data that rebuilds the surface
            ([`surface_from_spec()`][fingerplan.model.objects.surface_from_spec]), e.g.
            ``{"kind": "sphere", "radius": 0.5}``; None for a surface only code can make.
    """

    def __init__(
        self,
        name: str,
        seed: Callable[[FloatArray], tuple[float, float]],
        pole_margin: float = 1e-3,
        spec: dict[str, Any] | None = None,
    ) -> None:
        self.name = name
        self._seed = seed
        self.pole_margin = as_positive("pole_margin", pole_margin)
        self.spec = dict(spec) if spec is not None else None

    def _funcs(self, u: float, v: float) -> Any:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at ``(u, v)``."""
        return self._jets(u, v)[:6]

    def _jets(self, u: float, v: float) -> Any:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv, c_uuu, c_uuv, c_uvv, c_vvv]`` at ``(u, v)``."""
        raise InvalidInputError(f"{self.name!r} has no third derivatives (an offset of an offset)", self.name)

    # -- domain ----------------------------------------------------------------------
    def check_uv(self, u: float, v: float) -> tuple[float, float]:
        """Validate and return ``(u, v)``; ``v`` is wrapped into ``(-pi, pi]``.

        Raises:
            DomainError: ``u`` outside ``(-pi/2, pi/2)`` less the pole margin.
        """
        uu = as_finite("u", u)
        vv = as_finite("v", v)
        if abs(uu) > HALF_PI - self.pole_margin:
            raise DomainError(
                f"u = {uu!r} is outside the chart of {self.name!r}: |u| must be <= pi/2 - {self.pole_margin}",
                u,
            )
        vv = float(np.pi - np.mod(np.pi - vv, 2.0 * np.pi))
        return uu, vv

    # -- geometry --------------------------------------------------------------------
    def point(self, u: float, v: float) -> FloatArray:
        """$c(u, v)$ in the object frame."""
        uu, vv = self.check_uv(u, v)
        return np.array(self._funcs(uu, vv)[0], dtype=float)

    def derivatives(self, u: float, v: float) -> tuple[FloatArray, FloatArray]:
        """The partial derivatives $(c_u, c_v)$."""
        uu, vv = self.check_uv(u, v)
        out = self._funcs(uu, vv)
        return np.array(out[1], dtype=float), np.array(out[2], dtype=float)

    def _frame(self, u: float, v: float) -> tuple[FloatArray, ...]:
        return _frame_of(np.array(self._funcs(u, v), dtype=float))

    def funcs_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at many ``(u, v)``: ``(6, N, 3)``."""
        return np.array([self._funcs(a, b) for a, b in zip(u, v)], dtype=float).reshape(-1, 6, 3).swapaxes(0, 1)

    def jets_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """The chart and its derivatives up to the third at many ``(u, v)``: ``(10, N, 3)``."""
        return np.array([self._jets(a, b) for a, b in zip(u, v)], dtype=float).reshape(-1, 10, 3).swapaxes(0, 1)

    def normal(self, u: float, v: float) -> FloatArray:
        """The outward unit normal $n(u, v)$."""
        uu, vv = self.check_uv(u, v)
        return self._frame(uu, vv)[3]

    def fitted_to_point(self, uvz: Any) -> FloatArray:
        """The point $c(u, v) + z n(u, v)$ of fitted coordinates ``(u, v, z)``."""
        u, v, z = as_vector("uvz", uvz, 3)
        uu, vv = self.check_uv(u, v)
        c, _, _, n, _, _ = self._frame(uu, vv)
        return c + z * n

    def fitted_to_points(self, uvz: Any) -> FloatArray:
        """`fitted_to_point()` of many fitted coordinates at once, ``(N, 3)`` -> ``(N, 3)``.

        Raises:
            DomainError: a ``u`` outside the chart (as `check_uv()`).
        """
        x = self._check_many(as_matrix("uvz", uvz, (None, 3)))
        c, _, _, n, _, _ = _frame_of(self.funcs_many(x[:, 0], x[:, 1]))
        return c + x[:, 2:] * n

    def frames_many(self, uv: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The points $c$, the tangents $c_u$ and the outward unit normals $n$ at many ``(u, v)``, each ``(N, 3)``.

        Raises:
            DomainError: a ``u`` outside the chart (as `check_uv()`).
        """
        c = self._check_many(np.atleast_2d(np.asarray(uv, dtype=float))[:, :2])
        point, cu, _, n, _, _ = _frame_of(self.funcs_many(c[:, 0], c[:, 1]))
        return point, cu, n

    def _check_many(self, x: FloatArray) -> FloatArray:
        """``x`` (rows starting with ``u, v``) if every ``u`` is on the chart; else `check_uv()`'s error."""
        if not np.all(np.isfinite(x)):
            raise NonFiniteError("uv", x)
        polar = np.abs(x[:, 0]) > HALF_PI - self.pole_margin
        if polar.any():
            self.check_uv(float(x[np.argmax(polar), 0]), 0.0)
        return x

    def fitted_jacobian(self, uvz: Any) -> FloatArray:
        r"""The Jacobian $\partial p / \partial (u, v, z)$.

        Columns $c_u + z n_u$, $c_v + z n_v$, $n$ (3 x 3).
        """
        u, v, z = as_vector("uvz", uvz, 3)
        uu, vv = self.check_uv(u, v)
        _, cu, cv, n, nu, nv = self._frame(uu, vv)
        return np.column_stack([cu + z * nu, cv + z * nv, n])

    def seed(self, point: Any) -> tuple[float, float]:
        """A rough ``(u, v)`` for a point near the surface (start of the projection)."""
        return self._seed(as_vector("point", point, 3))

    def point_to_fitted(
        self, point: Any, seed: tuple[float, float] | None = None, tol: float = 1e-13, max_iter: int = 50
    ) -> FloatArray:
        """Fitted coordinates ``(u, v, z)`` of a point (projection along the normal).

        Newton on $c(u, v) + z n(u, v) = p$, started from ``seed`` (default: the
        surface's rough inverse at the point). ``z`` is the signed distance to the
        surface for convex surfaces.

        Raises:
            DomainError: the point projects onto (or too near) a pole.
            ConvergenceError: Newton did not converge (point far inside the object).
        """
        p = as_vector("point", point, 3)
        u, v = seed if seed is not None else self._seed(p)
        u = float(np.clip(u, -HALF_PI + 2 * self.pole_margin, HALF_PI - 2 * self.pole_margin))
        x = np.array([u, v, 0.0])
        c, cu, cv, n, nu, nv = self._frame(x[0], x[1])
        x[2] = float(n @ (p - c))
        err = np.inf
        for _ in range(max_iter):
            c, cu, cv, n, nu, nv = self._frame(x[0], x[1])
            r = c + x[2] * n - p
            err = float(np.linalg.norm(r))
            if err <= tol * max(1.0, float(np.linalg.norm(p))):
                break
            jac = np.column_stack([cu + x[2] * nu, cv + x[2] * nv, n])
            step = np.linalg.solve(jac, -r)
            # Keep the latitude step inside the chart.
            scale = 1.0
            while abs(x[0] + scale * step[0]) >= HALF_PI and scale > 1e-6:
                scale *= 0.5
            x = x + scale * step
        else:
            raise ConvergenceError(f"projection of {p.tolist()} onto {self.name!r}", err, tol, max_iter)
        uu, vv = self.check_uv(x[0], x[1])
        return np.array([uu, vv, x[2]])

    def points_to_fitted(
        self, points: Any, seeds: Any = None, tol: float = 1e-13, max_iter: int = 50, strict: bool = True
    ) -> FloatArray:
        """`point_to_fitted()` of many points at once, ``(N, 3)`` -> ``(N, 3)`` (one batched Newton).

        Args:
            points: ``(N, 3)`` points in the object frame.
            seeds: ``(N, 2)`` starting ``(u, v)``, or None for the surface's rough inverse.
            tol: Residual tolerance, relative to ``max(1, |p|)``.
            max_iter: Newton iterations at most.
            strict: Raise for a point that fails (True), or give it a row of NaN (False).

        Raises:
            DomainError: with ``strict``, a point projects onto (or too near) a pole.
            ConvergenceError: with ``strict``, Newton did not converge for a point.
        """
        p = as_matrix("points", points, (None, 3))
        x, err = self._project(p, seeds, tol, max_iter)
        bad = ~(err <= tol * np.maximum(1.0, np.linalg.norm(p, axis=1)))
        if bad.any() and strict:
            i = int(np.argmax(bad))
            raise ConvergenceError(f"projection of {p[i].tolist()} onto {self.name!r}", float(err[i]), tol, max_iter)
        polar = self._polar(x, strict)
        x[:, 1] = np.pi - np.mod(np.pi - x[:, 1], 2.0 * np.pi)
        x[bad | polar] = np.nan
        return x

    def _polar(self, x: FloatArray, strict: bool) -> np.ndarray:
        """Which rows of fitted coordinates ``x`` lie within the pole margin (``strict``: none may, DomainError)."""
        polar = np.abs(x[:, 0]) > HALF_PI - self.pole_margin
        if polar.any() and strict:
            i = int(np.argmax(polar))
            raise DomainError(
                f"u = {x[i, 0]!r} is outside the chart of {self.name!r}: |u| must be <= pi/2 - {self.pole_margin}",
                x[i, 0],
            )
        return polar

    def _project(self, p: FloatArray, seeds: Any, tol: float, max_iter: int) -> tuple[FloatArray, FloatArray]:
        """Batched Newton for `points_to_fitted()`: the iterates and each point's last residual (no raising)."""
        uv = np.array([self._seed(q) for q in p] if seeds is None else seeds, dtype=float).reshape(-1, 2)
        x = np.empty((len(p), 3))
        x[:, 0] = np.clip(uv[:, 0], -HALF_PI + 2 * self.pole_margin, HALF_PI - 2 * self.pole_margin)
        x[:, 1] = uv[:, 1]
        c, _, _, n, _, _ = _frame_of(self.funcs_many(x[:, 0], x[:, 1]))
        x[:, 2] = np.sum(n * (p - c), axis=1)
        bound = tol * np.maximum(1.0, np.linalg.norm(p, axis=1))
        active = np.arange(len(p))
        err = np.full(len(p), np.inf)
        for _ in range(max_iter):
            xa = x[active]
            c, cu, cv, n, nu, nv = _frame_of(self.funcs_many(xa[:, 0], xa[:, 1]))
            z = xa[:, 2:]
            r = c + z * n - p[active]
            err[active] = np.linalg.norm(r, axis=1)
            going = err[active] > bound[active]
            active = active[going]
            if not len(active):
                break
            jac = np.stack([cu + z * nu, cv + z * nv, n], axis=-1)[going]
            step = solve3(jac, -r[going])
            singular = ~np.isfinite(step).all(axis=1)
            if singular.any():  # e.g. a sphere's centre: no normal through it; those points fail
                err[active[singular]] = np.inf
                active, step = active[~singular], step[~singular]
            # Keep the latitude step inside the chart.
            scale = np.ones(len(active))
            out = np.abs(x[active, 0] + step[:, 0]) >= HALF_PI
            while out.any():
                scale[out] *= 0.5
                out &= (np.abs(x[active, 0] + scale * step[:, 0]) >= HALF_PI) & (scale > 1e-6)
            x[active] += scale[:, None] * step
        return x, err

    # -- meshes ------------------------------------------------------------------------
    def tessellate(self, n_u: int = 64, n_v: int = 128) -> Tessellation:
        """A latitude-longitude mesh with the two poles as vertices."""
        n_u = as_positive_int("n_u", n_u, 2)
        n_v = as_positive_int("n_v", n_v, 3)
        us = np.linspace(-HALF_PI, HALF_PI, n_u + 1)[1:-1]
        vs = np.linspace(-np.pi, np.pi, n_v, endpoint=False)
        grid_u = np.concatenate([[-HALF_PI], np.repeat(us, n_v), [HALF_PI]])
        grid_v = np.concatenate([[0.0], np.tile(vs, len(us)), [0.0]])
        vertices = self.funcs_many(grid_u, grid_v)[0]
        tris = []
        ring = lambda i, j: 1 + i * n_v + (j % n_v)  # noqa: E731
        for j in range(n_v):
            tris.append((0, ring(0, j + 1), ring(0, j)))
        for i in range(len(us) - 1):
            for j in range(n_v):
                a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
                tris.extend([(a, b, d), (a, d, c)])
        top = len(vertices) - 1
        for j in range(n_v):
            tris.append((top, ring(len(us) - 1, j), ring(len(us) - 1, j + 1)))
        triangles = np.array(tris, dtype=np.int64)
        inset = self._mesh_inset(vertices, triangles)
        return Tessellation(vertices, triangles, inset)

    def _mesh_inset(self, vertices: FloatArray, triangles: np.ndarray, max_probes: int = 1500) -> float:
        # Face centres and edge midpoints are where a mesh of a convex surface lies
        # deepest inside it; probe a spread-out sample of them (every face on meshes
        # with few faces).
        stride = max(1, (2 * len(triangles)) // max_probes)
        sel = triangles[::stride]
        probes = np.vstack([vertices[sel].mean(axis=1), 0.5 * (vertices[sel[:, 0]] + vertices[sel[:, 1]])])
        return max(0.0, float(-np.min(self.points_to_fitted(probes)[:, 2])))


def _frame_of(funcs: FloatArray) -> tuple[FloatArray, ...]:
    """``c, c_u, c_v, n, n_u, n_v`` from ``[c, c_u, c_v, c_uu, c_uv, c_vv]`` (``(6, ..., 3)``)."""
    c, cu, cv, cuu, cuv, cvv = funcs
    if funcs.ndim == 2:  # one point: scalar cross products are the fastest
        m, mu, mv = cross(cv, cu), cross(cuv, cu) + cross(cv, cuu), cross(cvv, cu) + cross(cv, cuv)
    else:  # many: all five cross products at once
        x = cross(np.stack([cv, cuv, cv, cvv, cv]), np.stack([cu, cu, cuu, cu, cuv]))
        m, mu, mv = x[0], x[1] + x[2], x[3] + x[4]
    norm = np.sqrt(dot(m, m))
    n = m / norm
    nu = (mu - n * dot(n, mu)) / norm
    nv = (mv - n * dot(n, mv)) / norm
    return c, cu, cv, n, nu, nv
