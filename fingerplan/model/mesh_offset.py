r"""The exact fingertip-centre surface of a convex mesh: the points at distance $r$ from it.

A sphere of radius $r$ touches a closed convex mesh $P$ when its centre is on
$\{x : \operatorname{dist}(x, P) = r\}$, the Minkowski sum of $P$ with the sphere: flat
faces, cylinders about the edges and sphere caps at the vertices; C1 and convex. A
`MeshOffset` is that surface, planned on exactly (no fitted chart): its chart is the
radial one about the mesh's centre of volume $o$,
$c(u, v) = o + \rho(d)\, d$ with the latitude-longitude direction $d(u, v)$ of
[`fingerplan.model.radial`][fingerplan.model.radial], and

- $\rho$ solves $\operatorname{dist}(o + \rho d, P) = r$ by Newton's method from
  $\rho_{\mathrm{exit}} + r$, where the ray leaves the mesh plus the radius (the distance
  is convex and increasing along the ray outside the mesh: the first step lands beyond the
  root, and from there Newton descends to it monotonically) on exact closest points
  ([`TriangleMesh`][fingerplan.model.closest.TriangleMesh]);
- the normal is $n = (x - p) / r$, $p$ the nearest mesh point, so
  $\rho_a = -\rho\, (n \cdot d_a) / (n \cdot d)$ from $n \cdot c_a = 0$;
- the second derivatives follow from $n_b = W c_b$ with the closest feature's
  $W = (I - n n^\top - E) / r$ (zero on a face): $\rho_{ab} = -(c_a^\top W c_b +
  n \cdot (\rho_a d_b + \rho_b d_a + \rho\, d_{ab})) / (n \cdot d)$.

The surface is C1: its curvature jumps where a face meets an edge's cylinder or a
vertex's cap, and the second derivatives are those of the piece the point lies on (on a
seam, either side's). Projection (`points_to_fitted()`) is exact: the nearest mesh point
$p$ gives $z = \pm\operatorname{dist} - r$ and the foot $p + r n$ directly, no Newton
iteration. Point fingertips ($r = 0$) are planned on the mesh rounded by `SMOOTHING`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_matrix, as_positive, as_vector
from fingerplan.errors import ConvergenceError, NonFiniteError
from fingerplan.model.closest import EDGE, FACE, TriangleMesh, enclosed_volume, rowdot
from fingerplan.model.radial import _FACTORIAL, _rotation_to, direction_jets
from fingerplan.model.surfaces import ChartSurface, Tessellation

__all__ = ["CACHE_POINTS", "SMOOTHING", "MeshOffset"]

#: How many chart points a surface keeps solved (`MeshOffset.funcs_many()`).
CACHE_POINTS = 50_000

#: The radius [m] by which a mesh object's own chart rounds its edges and vertices
#: (the surface point fingertips are planned on; fingertip spheres get their exact offset).
SMOOTHING = 5e-5


class MeshOffset(ChartSurface):
    """The surface at distance ``radius`` outside a closed convex mesh (see the module documentation).

    Args:
        name: A label.
        vertices: ``(V, 3)`` mesh vertices [m] in the object frame.
        faces: ``(F, 3)`` triangles wound outward.
        radius: The distance [m] (a fingertip's radius, or `SMOOTHING`).
        centre: The chart's centre, inside the mesh (`mesh_surface()` takes its centre of volume).
        spec: Plain data that rebuilds the object's surface (None for a fingertip surface).
        pole_axis: The chart's pole direction (default ``z``).
        mesh: The prepared mesh to share (then ``vertices`` and ``faces`` are not read).
    """

    def __init__(
        self,
        name: str,
        vertices: Any,
        faces: Any,
        radius: float,
        centre: Any,
        spec: dict[str, Any] | None = None,
        pole_axis: Any = (0.0, 0.0, 1.0),
        mesh: TriangleMesh | None = None,
    ) -> None:
        self.mesh = mesh if mesh is not None else TriangleMesh(vertices, faces)
        self.vertices, self.faces = self.mesh.vertices, self.mesh.faces
        self.radius = as_positive("radius", radius)
        self.centre = as_vector("centre", centre, 3)
        axis = as_vector("pole_axis", pole_axis, 3)
        self.pole_axis = axis / np.linalg.norm(axis)
        self._rot = _rotation_to(self.pole_axis)
        self._cache: dict[bytes, FloatArray] = {}
        super().__init__(name, self._direction_uv, spec=spec)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (e.g. to a Dask worker) without the solved points."""
        return {**self.__dict__, "_cache": {}}

    # -- what makes it an object ------------------------------------------------------
    def fingertip_surface(self, tip_radius: float) -> MeshOffset:
        """The exact surface of the centres of fingertip spheres of ``tip_radius`` [m] touching the mesh."""
        return MeshOffset(
            f"{self.name} offset {tip_radius:g}",
            None,
            None,
            tip_radius,
            self.centre,
            None,
            self.pole_axis,
            self.mesh,
        )

    def offset_by(self, distance: float) -> MeshOffset:
        """The surface ``distance`` [m] farther out (`offset_surface()`).

        From the object's own chart (one with a spec), the fingertip surface at ``distance``
        from the mesh (the rounding left out); from a fingertip surface, at its radius plus
        ``distance``.
        """
        return self.fingertip_surface(distance if self.spec is not None else self.radius + distance)

    def tessellate(self, n_u: int = 64, n_v: int = 128) -> Tessellation:
        """For the object's own chart (one with a spec): the mesh itself, ``radius`` inside it.

        ``n_u`` and ``n_v`` are then ignored; a fingertip surface (`fingertip_surface()`) is
        tessellated on its chart.
        """
        if self.spec is None:
            return super().tessellate(n_u, n_v)
        return Tessellation(self.vertices, self.faces, self.radius)

    @property
    def volume(self) -> float:
        """The mesh's volume [m^3] (`enclosed_volume()`)."""
        return enclosed_volume(self.vertices, self.faces)

    # -- the chart ----------------------------------------------------------------------
    def _direction_uv(self, p: FloatArray) -> tuple[float, float]:
        d = self._rot.T @ (np.asarray(p, dtype=float) - self.centre)
        n = float(np.linalg.norm(d))
        return (float(np.arcsin(np.clip(d[2] / n, -1.0, 1.0))) if n > 0 else 0.0), float(np.arctan2(d[1], d[0]))

    def _funcs(self, u: float, v: float) -> FloatArray:
        return self.funcs_many(np.array([u]), np.array([v]))[:, 0]

    def radii(self, d: FloatArray, tol: float = 4e-15, max_iter: int = 60) -> tuple[FloatArray, Any]:
        r"""The distance $\rho$ along unit directions ``d`` ``(N, 3)`` from the centre to the surface.

        Returned with the nearest mesh points there (a `Closest`).

        Raises:
            ConvergenceError: Newton did not reach round-off (does not happen on a convex mesh).
        """
        mesh = self.mesh
        nd = d @ mesh.face_normals.T
        with np.errstate(divide="ignore", invalid="ignore"):
            exit_ = np.where(nd > 1e-12, (mesh.face_offsets - mesh.face_normals @ self.centre) / nd, np.inf)
        rho = exit_.min(axis=1) + self.radius  # the distance there is at most the radius
        active = np.arange(len(d))
        near = None
        for _ in range(max_iter):
            x = self.centre + rho[active, None] * d[active]
            hit = mesh.closest(x)
            near = hit if near is None else _merge(near, hit, active)
            g = hit.distance - self.radius
            slope = rowdot((x - hit.point) / hit.distance[:, None], d[active])
            going = np.abs(g) > tol * np.maximum(1.0, rho[active])
            rho[active[going]] -= g[going] / slope[going]
            active, g = active[going], g[going]
            if not len(active):
                return rho, near
        where = d[active[0]].tolist()
        raise ConvergenceError(f"radius of {self.name!r} along {where}", float(abs(g[0])), tol, max_iter)

    def funcs_many(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """``[c, c_u, c_v, c_uu, c_uv, c_vv]`` at many ``(u, v)``: ``(6, N, 3)`` (see the module documentation).

        Each ``(u, v)`` is solved once: the planners ask for the same fingertips again
        (about three times each on a 30 degree turn); the answers are kept, up to
        `CACHE_POINTS` of them.
        """
        uv = np.column_stack([np.atleast_1d(np.asarray(u, dtype=float)), np.atleast_1d(np.asarray(v, dtype=float))])
        if not len(uv):
            return np.empty((6, 0, 3))
        keys = [row.tobytes() for row in uv]
        cache = self._cache
        if len(cache) + len(keys) > CACHE_POINTS:  # full: start again (before looking anything up)
            cache.clear()
        missing = [i for i, k in enumerate(keys) if k not in cache]
        if missing:
            solved = self._solve(uv[missing, 0], uv[missing, 1])
            for j, i in enumerate(missing):
                cache[keys[i]] = solved[:, j]
        return np.stack([cache[k] for k in keys], axis=1)

    def _solve(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """`funcs_many()` computed anew."""
        jets = np.einsum("ij,njk->nik", self._rot, direction_jets(np.asarray(u, float), np.asarray(v, float)))
        dd = np.moveaxis(jets * _FACTORIAL, -1, 0)  # d, d_u, d_v, d_uu, d_uv, d_vv, ...
        d = dd[0]
        rho, near = self.radii(d)
        c = self.centre + rho[:, None] * d
        n = (c - near.point) / self.radius
        s = rowdot(n, d)
        rho_a = [-rho * rowdot(n, dd[1]) / s, -rho * rowdot(n, dd[2]) / s]
        ca = [rho_a[k][:, None] * d + rho[:, None] * dd[1 + k] for k in (0, 1)]
        # c_a^T W c_b: W = (I - n n^T - E) / r with E = 0 at a vertex, e e^T on an edge, all on a face.
        scale = np.where(near.feature == FACE, 0.0, 1.0 / self.radius)
        on_edge = near.feature == EDGE
        e = near.edge
        second = []
        for a, b, k in ((0, 0, 3), (0, 1, 4), (1, 1, 5)):
            wab = scale * (rowdot(ca[a], ca[b]) - np.where(on_edge, rowdot(e, ca[a]) * rowdot(e, ca[b]), 0.0))
            rest = rho_a[a][:, None] * dd[1 + b] + rho_a[b][:, None] * dd[1 + a] + rho[:, None] * dd[k]
            rho_ab = -(wab + rowdot(n, rest)) / s
            second.append(rho_ab[:, None] * d + rest)
        return np.stack([c, *ca, *second])

    # -- exact projection ---------------------------------------------------------------
    def point_to_fitted(
        self, point: Any, seed: tuple[float, float] | None = None, tol: float = 0.0, max_iter: int = 0
    ) -> FloatArray:
        """Fitted coordinates ``(u, v, z)`` of a point, exactly from its nearest mesh point.

        ``seed``, ``tol`` and ``max_iter`` are not needed (no iteration) and ignored.

        Raises:
            DomainError: the point projects onto (or too near) a pole.
        """
        return self.points_to_fitted(as_vector("point", point, 3)[None])[0]

    def points_to_fitted(
        self, points: Any, seeds: Any = None, tol: float = 0.0, max_iter: int = 0, strict: bool = True
    ) -> FloatArray:
        """`point_to_fitted()` of ``(N, 3)`` points (with ``strict`` False, NaN rows near a pole)."""
        p = as_matrix("points", points, (None, 3))
        x = self._fitted(p)
        x[self._polar(x, strict)] = np.nan
        return x

    def _fitted(self, p: FloatArray) -> FloatArray:
        if not np.all(np.isfinite(p)):
            raise NonFiniteError("points", p)
        hit = self.mesh.closest(p)
        inside = self.mesh.inside(p)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = (p - hit.point) / hit.distance[:, None]
        # Nearest to a face's inside, from within the mesh, or on it to round-off: the face's
        # own normal (exact; the difference's direction is noise there).
        tiny = hit.distance <= 1e-12 * np.maximum(1.0, np.linalg.norm(p, axis=1))
        flat = inside | tiny | (hit.feature == FACE)
        n[flat] = self.mesh.face_normals[hit.triangle[flat]]
        z = np.where(inside, -hit.distance, hit.distance) - self.radius
        foot = self._rot.T @ (hit.point + self.radius * n - self.centre).T
        u = np.arcsin(np.clip(foot[2] / np.linalg.norm(foot, axis=0), -1.0, 1.0))
        return np.column_stack([u, np.arctan2(foot[1], foot[0]), z])


def _merge(old: Any, new: Any, rows: np.ndarray) -> Any:
    """``old`` (a `Closest` of all points) with the ``rows`` replaced by ``new``."""
    for name in ("point", "distance", "triangle", "feature", "edge"):
        getattr(old, name)[rows] = getattr(new, name)
    return old
