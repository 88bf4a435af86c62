r"""Slices (integral manifolds) of an involutive distribution and paths on them (Alg. 11, Remark 23).

* `follow_line_on_slice()`: a straight line on a slice, followed with the slice's own
  fields;
* `SliceChart`: Algorithm 11's Frobenius chart of a slice (a map by flows, its
  inverse, paths straight in slice coordinates);
* `avoiding_path()`: a shortest path in a slice's flat coordinates around obstacle
  points mapped into them (Remark 23).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse.csgraph import dijkstra

from fingerplan._validation import FloatArray, as_matrix, as_positive, as_positive_int, as_vector
from fingerplan.core.fields import VectorField
from fingerplan.core.flows import flow_map
from fingerplan.errors import ConvergenceError, DomainError, PathError, PlanningError, RankDeficientError

__all__ = [
    "SliceChart",
    "avoiding_path",
    "follow_line_on_slice",
]


def follow_line_on_slice(
    fields: Sequence[VectorField], x_start: Any, x_goal: Any, T: float, samples: int = 200, tol: float = 1e-9
) -> tuple[FloatArray, FloatArray, float]:
    """Follow the straight line between two points of one slice with the slice's own fields.

    At every point the line's velocity is written in the fields (least squares) and
    integrated; on a slice that contains the line this follows it exactly (the thesis'
    Figure 5.3), otherwise the line leaves the slice.

    Returns:
        ``(t, x, max_deviation)``.

    Raises:
        DomainError: the line's velocity is not in the span of the fields somewhere.
    """
    x0 = as_vector("x_start", x_start)
    x1 = as_vector("x_goal", x_goal, x0.shape[0])
    T = as_positive("T", T)
    vel = (x1 - x0) / T
    fs = list(fields)

    def rhs(_t: float, x: FloatArray) -> FloatArray:
        basis = np.column_stack([f.evaluate_unchecked(x) for f in fs])
        a, *_ = np.linalg.lstsq(basis, vel, rcond=None)
        if np.linalg.norm(basis @ a - vel) > tol * max(1.0, float(np.linalg.norm(vel))):
            raise DomainError(f"the straight line leaves the slice of {[f.name for f in fs]} at x = {x.tolist()}", x)
        return basis @ a

    t_eval = np.linspace(0.0, T, as_positive_int("samples", samples, 2))
    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-13)
    if not sol.success:
        raise PlanningError(f"integration on the slice failed: {sol.message}")
    ref = x0 + (t_eval[:, None] / T) * (x1 - x0)
    return t_eval, sol.y.T, float(np.max(np.linalg.norm(sol.y.T - ref, axis=1)))


class SliceChart:
    r"""Flat coordinates of the slices of an involutive distribution (proof of Frobenius; Algorithm 11).

    With the distribution's fields $g_1, \dots, g_d$ and an ``extension``
    $g_{d+1}, \dots, g_n$ that spans the rest at ``x0``,

    $$
    \Psi(z) = \Phi(g_1, z_1) \circ \cdots \circ \Phi(g_n, z_n)(x_0)
    $$

    (eq. 5.33) maps coordinates to states; the flows are integrated numerically instead of
    the thesis' Taylor series (5.34). A slice is where $z_{d+1}, \dots, z_n$ are
    constant, so a path between two points of one slice is any path of
    $(z_1, \dots, z_d)$, mapped back by $\Psi$.

    Raises:
        RankDeficientError: the fields and the extension do not span at ``x0``.
    """

    def __init__(self, fields: Sequence[VectorField], extension: Sequence[VectorField], x0: Any) -> None:
        self.fields = tuple(fields)
        self.extension = tuple(extension)
        self.x0 = as_vector("x0", x0)
        allf = self.fields + self.extension
        rank = int(np.linalg.matrix_rank(np.column_stack([f(self.x0) for f in allf]), tol=1e-9))
        if len(allf) != self.x0.shape[0] or rank < self.x0.shape[0]:
            raise RankDeficientError(
                "the slice's fields and the extension do not span", rank, self.x0.shape[0], self.x0
            )

    @property
    def d(self) -> int:
        """Dimension of the slices."""
        return len(self.fields)

    def to_point(self, z: Any) -> FloatArray:
        r"""$\Psi(z)$: the flows of $g_n, \dots, g_1$ for $z_n, \dots, z_1$, in that order."""
        zz = as_vector("z", z, self.x0.shape[0])
        x = self.x0.copy()
        for f, t in zip(reversed(self.fields + self.extension), reversed(zz)):
            x = flow_map(f, x, float(t), 1e-12, 1e-13)
        return x

    def to_coordinates(self, x: Any, guess: Any | None = None, tol: float = 1e-11) -> FloatArray:
        r"""$\Psi^{-1}(x)$ by Newton with finite-difference Jacobians.

        Raises:
            ConvergenceError: Newton does not reach ``tol`` (``x`` is far from ``x0``).
        """
        target = as_vector("x", x, self.x0.shape[0])
        z = np.zeros_like(target) if guess is None else as_vector("guess", guess, target.shape[0])
        err = np.inf
        for _ in range(50):
            r = self.to_point(z) - target
            err = float(np.linalg.norm(r))
            if err <= tol:
                return z
            h = 1e-7
            jac = np.column_stack(
                [(self.to_point(z + h * e) - self.to_point(z - h * e)) / (2 * h) for e in np.eye(len(z))]
            )
            z = z - np.linalg.solve(jac, r)
        raise ConvergenceError("the slice chart's inverse", err, tol, 50)

    def line(self, x_start: Any, x_goal: Any, samples: int = 50, tol: float = 1e-7) -> tuple[FloatArray, FloatArray]:
        """Points of the path between two points of one slice that is straight in flat coordinates.

        Returns:
            ``(z, x)``: coordinates and states along the path, ``(samples, n)`` each.

        Raises:
            DomainError: the two points are not on one slice (their last ``n - d``
                coordinates differ by more than ``tol``).
        """
        za = self.to_coordinates(x_start)
        zb = self.to_coordinates(x_goal, za)
        gap = float(np.max(np.abs(za[self.d :] - zb[self.d :]))) if self.d < len(za) else 0.0
        if gap > tol:
            raise DomainError(f"the points are not on one slice: their transverse coordinates differ by {gap:.3g}", gap)
        s = np.linspace(0.0, 1.0, as_positive_int("samples", samples, 2))
        zs = np.array([za + si * (zb - za) for si in s])
        zs[:, self.d :] = za[self.d :]
        return zs, np.array([self.to_point(z) for z in zs])


# -- Remark 23: obstacles on a slice -----------------------------------------------------
def _segment_clear(a: FloatArray, b: FloatArray, obstacles: FloatArray, radius: float) -> bool:
    if obstacles.size == 0:
        return True
    ab = b - a
    length2 = float(ab @ ab)
    t = np.clip(((obstacles - a) @ ab) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(obstacles))
    closest = a + t[:, None] * ab
    return bool(np.all(np.linalg.norm(obstacles - closest, axis=1) >= radius * (1 - 1e-9)))


def avoiding_path(start: Any, goal: Any, obstacles: Any, radius: float, ring: int = 12) -> FloatArray:
    """The shortest polyline from ``start`` to ``goal`` keeping ``radius`` from every obstacle point.

    A visibility graph on the start, the goal and ``ring`` points on a circle of
    ``1.1 * radius / cos(pi / ring)`` around each obstacle (in the plane of the
    start-goal line and the obstacle), searched with Dijkstra's algorithm. All points
    live in one space (a slice's flat coordinates, Remark 23).

    Raises:
        DomainError: the start or the goal is within ``radius`` of an obstacle.
        PathError: no polyline through those points stays clear.
    """
    a = as_vector("start", start)
    b = as_vector("goal", goal, a.shape[0])
    obs = (
        np.zeros((0, a.shape[0]))
        if obstacles is None or len(obstacles) == 0
        else as_matrix("obstacles", obstacles, (None, a.shape[0]))
    )
    r = as_positive("radius", radius)
    for name, p in (("start", a), ("goal", b)):
        if obs.size and np.min(np.linalg.norm(obs - p, axis=1)) < r:
            raise DomainError(f"the {name} {p.tolist()} is within {r} of an obstacle", p)
    if _segment_clear(a, b, obs, r):
        return np.array([a, b])
    if a.shape[0] < 2:
        raise PathError(0, 0, "an obstacle blocks a one-dimensional slice; there is no way around it")
    u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-300)
    nodes = [a, b]
    big = 1.1 * r / np.cos(np.pi / ring)
    for o in obs:
        w = o - a - ((o - a) @ u) * u
        if np.linalg.norm(w) < 1e-12:  # on the line: any direction across it
            w = np.eye(a.shape[0])[int(np.argmin(np.abs(u)))]
            w = w - (w @ u) * u
        w /= np.linalg.norm(w)
        for k in range(ring):
            ang = 2 * np.pi * k / ring
            nodes.append(o + big * (np.cos(ang) * u + np.sin(ang) * w))
    pts = np.array(nodes)
    m = len(pts)
    graph = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1, m):
            if _segment_clear(pts[i], pts[j], obs, r):
                graph[i, j] = graph[j, i] = np.linalg.norm(pts[i] - pts[j])
    dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        raise PathError(0, 0, f"no polyline around the {len(obs)} obstacles keeps {r} from them")
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return pts[path[::-1]]
