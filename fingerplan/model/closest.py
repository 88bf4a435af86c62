r"""Exact closest points on a triangle mesh, with the feature (face, edge or vertex) each lies on.

`TriangleMesh.closest()` gives, for every query point, the nearest point of the mesh
(to round-off: Ericson's closest point on a triangle, *Real-Time Collision
Detection* 5.1.5, evaluated on every candidate triangle), the distance, and the feature
it lies in: the inside of a face, an edge (its unit direction) or a vertex. The feature
fixes how the normal of the surface at distance $r$ from the mesh turns,
$dn = W\, dx$ with $W = (I - n n^\top - E) / r$ on its tangent plane, $E = 0$ at a
vertex, $e e^\top$ along an edge of direction $e$ and $I - n n^\top$ over a face: the
second derivatives of [`MeshOffset`][fingerplan.model.mesh_offset.MeshOffset]'s chart.

Candidate triangles come from a k-d tree of the triangles' centres: a triangle whose
centre is farther from the point than the nearest centre's triangle's distance plus the
largest triangle radius cannot hold the nearest point, nor can one whose bounding box is
farther than that triangle (which keeps a box's long edge strips from making every
triangle a candidate). On meshes of at most `BRUTE_FORCE` triangles every triangle is a
candidate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from fingerplan._batched import cross
from fingerplan._validation import FloatArray

__all__ = ["BRUTE_FORCE", "EDGE", "FACE", "VERTEX", "Closest", "TriangleMesh", "enclosed_volume", "rowdot"]

#: Meshes with at most this many triangles test every triangle for every point.
BRUTE_FORCE = 96
FACE, EDGE, VERTEX = 0, 1, 2


@dataclass(frozen=True)
class Closest:
    """The nearest mesh points of ``N`` query points.

    Attributes:
        point: ``(N, 3)`` nearest points on the mesh.
        distance: ``(N,)`` unsigned distances.
        triangle: ``(N,)`` the triangle each nearest point lies on.
        feature: ``(N,)`` `FACE`, `EDGE` or `VERTEX`.
        edge: ``(N, 3)`` the unit direction of the edge (zero for the other features).
    """

    point: FloatArray
    distance: FloatArray
    triangle: np.ndarray
    feature: np.ndarray
    edge: FloatArray


def enclosed_volume(vertices: Any, faces: Any) -> float:
    """The volume [m^3] a closed triangle mesh wound outward encloses (the divergence theorem over its triangles)."""
    abc = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    return float(np.sum(np.einsum("ij,ij->i", abc[:, 0], np.cross(abc[:, 1], abc[:, 2]))) / 6.0)


class TriangleMesh:
    """A triangle mesh prepared for closest-point queries.

    Args:
        vertices: ``(V, 3)`` points.
        faces: ``(F, 3)`` vertex indices, wound outward (triangles of zero area are left out).
    """

    def __init__(self, vertices: Any, faces: Any) -> None:
        self.vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64)
        abc = self.vertices[faces]
        normal = cross(abc[:, 1] - abc[:, 0], abc[:, 2] - abc[:, 0])
        scale = float(np.max(np.abs(self.vertices))) if len(self.vertices) else 1.0
        keep = np.linalg.norm(normal, axis=1) > 1e-24 * max(scale, 1e-300) ** 2  # no zero-area triangle
        self.faces, self._abc, normal = faces[keep], abc[keep], normal[keep]
        self.face_normals = normal / np.linalg.norm(normal, axis=1, keepdims=True)
        self.face_offsets = rowdot(self.face_normals, self._abc[:, 0])
        centres = self._abc.mean(axis=1)
        self._reach = float(np.max(np.linalg.norm(self._abc - centres[:, None], axis=2)))
        self._lo, self._hi = self._abc.min(axis=1), self._abc.max(axis=1)
        self._tree = cKDTree(centres) if len(self.faces) > BRUTE_FORCE else None

    def _pairs(self, points: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate (point, triangle) index pairs: every triangle that may hold a point's nearest point.

        From the tree, those whose centre is within reach; of them, those whose bounding box
        is no farther than the nearest centre's triangle.
        """
        n, f = len(points), len(self.faces)
        if self._tree is None:
            return np.repeat(np.arange(n), f), np.tile(np.arange(f), n)
        _, first = self._tree.query(points)
        upper = _closest_on(points, self._abc[first])[1] + 1e-12
        lists = self._tree.query_ball_point(points, upper + self._reach)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=n)
        qi, ti = np.repeat(np.arange(n), counts), np.concatenate(lists).astype(np.int64)
        x = points[qi]
        gap = np.maximum(np.maximum(self._lo[ti] - x, x - self._hi[ti]), 0.0)
        keep = np.einsum("ij,ij->i", gap, gap) <= upper[qi] ** 2
        return qi[keep], ti[keep]

    def closest(self, points: Any) -> Closest:
        """The nearest mesh point of each of ``(N, 3)`` points, with its feature."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        out_point = np.empty((len(p), 3))
        out_dist = np.empty(len(p))
        out_tri = np.empty(len(p), dtype=np.int64)
        out_code = np.empty(len(p), dtype=np.int64)
        rows = max(1, 2**18 // max(1, len(self.faces)))  # a block's pairs bounded even if every triangle is a candidate
        for start in range(0, len(p), rows):
            block = p[start : start + rows]
            qi, ti = self._pairs(block)
            near, dist, code = _closest_on(block[qi], self._abc[ti])
            order = np.lexsort((dist, qi))  # by point, nearest first
            first = order[np.r_[True, qi[order][1:] != qi[order][:-1]]]
            sl = slice(start, start + len(block))
            out_point[sl], out_dist[sl], out_tri[sl], out_code[sl] = near[first], dist[first], ti[first], code[first]
        return self._features(p, out_point, out_dist, out_tri, out_code)

    def _features(
        self, p: FloatArray, near: FloatArray, dist: FloatArray, tri: np.ndarray, code: np.ndarray
    ) -> Closest:
        """Name each nearest point's feature (off an edge or vertex straight along its face's normal: the face).

        ``code``: 0 inside the triangle, 1-3 on the edges ab, bc, ca, 4-6 at the vertices a, b, c.
        """
        feature = np.where(code == 0, FACE, np.where(code <= 3, EDGE, VERTEX))
        with np.errstate(invalid="ignore", divide="ignore"):
            along = rowdot(self.face_normals[tri], p - near) / dist
        flat = (feature != FACE) & (along >= 1.0 - 1e-12)  # e.g. an edge inside a flat facet
        feature = np.where(flat, FACE, feature)
        edge = np.zeros_like(near)
        on_edge = feature == EDGE
        if on_edge.any():
            abc = self._abc[tri[on_edge]]
            k = code[on_edge] - 1
            e = abc[np.arange(len(k)), (k + 1) % 3] - abc[np.arange(len(k)), k]
            edge[on_edge] = e / np.linalg.norm(e, axis=1, keepdims=True)
        return Closest(near, dist, tri, feature, edge)

    def inside(self, points: Any) -> np.ndarray:
        """Whether each point is strictly inside the mesh (a convex mesh: behind every face plane)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.max(p @ self.face_normals.T - self.face_offsets, axis=1) < 0.0


def rowdot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise dot products of ``(..., 3)`` arrays: ``(...)``."""
    return np.einsum("...i,...i->...", a, b)


def _closest_on(p: FloatArray, abc: FloatArray) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Nearest points of ``p`` ``(M, 3)`` on triangles ``abc`` ``(M, 3, 3)``, their distances and region codes."""
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2, d3 = rowdot(ab, ap), rowdot(ac, ap), rowdot(ab, bp)
    d4, d5, d6 = rowdot(ac, bp), rowdot(ab, cp), rowdot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(invalid="ignore", divide="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = 1.0 / (va + vb + vc)
    conditions = [
        (d1 <= 0) & (d2 <= 0),  # vertex a
        (d3 >= 0) & (d4 <= d3),  # vertex b
        (d6 >= 0) & (d5 <= d6),  # vertex c
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),  # edge ab
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),  # edge ca
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),  # edge bc
    ]
    code = np.select(conditions, [4, 5, 6, 1, 3, 2], 0)
    near = np.select(
        [cnd[:, None] for cnd in conditions],
        [a, b, c, a + t_ab[:, None] * ab, a + t_ac[:, None] * ac, b + t_bc[:, None] * (c - b)],
        a + (vb * denom)[:, None] * ab + (vc * denom)[:, None] * ac,
    )
    dist = np.linalg.norm(p - near, axis=1)
    return near, dist, code
