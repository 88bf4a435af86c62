r"""Objects from triangle meshes (STL, OBJ, PLY): planned on exactly, or on a smooth chart fitted to them.

`mesh_surface()` loads a closed convex mesh with `trimesh`. By default the object is the
mesh itself, and the fingertip spheres are planned on the exact surface at their radius
from it ([`MeshOffset`][fingerplan.model.mesh_offset.MeshOffset]). With ``fit=True`` (the
earlier model, which plan files made before it still name) it fits the radius
$\rho(d)$ of the mesh seen from its centre of volume with a polynomial in the
direction (a spherical-harmonic expansion, [`PolynomialRadius`][fingerplan.model.radial.PolynomialRadius])
by least squares. The result is a `MeshSurface`: the smooth chart
$(u, v, z)$ the planners and the exact contact checks use, and the mesh itself as
the object's collision geometry (coal's distances, the stratum identification, the
link-object checks). How far the two are apart is measured, not assumed: the largest
radial gap between the chart and the mesh over directions through every mesh vertex (up
to 5000 of them, evenly spread, on finer meshes) and a dense spiral of others
(`MeshSurface.fit_error`), and the fit must be convex at every probed point. The
radius, or its inverse square or fourth power (flat-sided shapes fit better so), is the
polynomial fitted.

Supported: closed (watertight) convex meshes, or any closed mesh with
``convex_hull=True`` (the planners then grasp its convex hull). Others are refused with
[`UnsupportedShapeError`][fingerplan.errors.UnsupportedShapeError], as is a mesh that no convex fit of
degree up to 12 follows within ``max_error``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fingerplan._imports import trimesh_module
from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError, UnsupportedShapeError
from fingerplan.model.closest import enclosed_volume
from fingerplan.model.mesh_offset import SMOOTHING, MeshOffset
from fingerplan.model.radial import PolynomialRadius, RadialSurface
from fingerplan.model.surfaces import Tessellation

__all__ = [
    "MAX_FACES",
    "MeshSurface",
    "example_meshes",
    "fibonacci_directions",
    "mesh_from_spec",
    "mesh_surface",
    "min_curvature",
]

DEGREES = (4, 6, 8, 10, 12)
POWERS = (0.0, 2.0, 4.0)
GOOD_FIT = 0.003  # of the radius: the search stops at a convex fit this close


class MeshSurface(RadialSurface):
    """A convex mesh and the smooth radial chart fitted to it (`mesh_surface()`).

    Attributes:
        vertices: The mesh's vertices [m] in the object frame, ``(V, 3)``.
        faces: Its triangles, wound outward, ``(F, 3)``.
        fit_error: The largest radial distance [m] between the chart and the mesh.
    """

    def __init__(
        self,
        name: str,
        vertices: FloatArray,
        faces: np.ndarray,
        radius: PolynomialRadius,
        centre: FloatArray,
        fit_error: float,
        spec: dict[str, Any],
    ) -> None:
        super().__init__(name, radius, centre, spec=spec)
        self.vertices = vertices
        self.faces = faces
        self.fit_error = float(fit_error)

    def tessellate(self, n_u: int = 64, n_v: int = 128) -> Tessellation:
        """The mesh itself: the object is the mesh (``n_u``, ``n_v`` are ignored).

        Its ``inset`` is the fit error: coal's distance to the mesh and the exact distance
        to the chart differ by about that much at most, either way.
        """
        return Tessellation(self.vertices, self.faces, self.fit_error)

    @property
    def volume(self) -> float:
        """The mesh's volume [m^3] (`enclosed_volume()`)."""
        return enclosed_volume(self.vertices, self.faces)


def fibonacci_directions(n: int, offset: float = 0.5) -> FloatArray:
    """``n`` unit vectors spread evenly over the sphere (a Fibonacci spiral), ``(n, 3)``."""
    k = np.arange(n) + offset
    z = 1.0 - 2.0 * k / n
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _load(source: Any) -> Any:
    trimesh = trimesh_module()
    if isinstance(source, trimesh.Trimesh):
        return _bounded(source, "the mesh given").copy()
    if isinstance(source, tuple) and len(source) == 2:
        vertices, faces = _arrays(*source)
        return _bounded(trimesh.Trimesh(vertices, faces, process=True), "the mesh given")
    path = Path(str(source))
    if not path.is_file():
        raise InvalidInputError(f"no mesh file at {str(path)!r}", str(path))
    _check_file_size(path)
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds on a bad file
        raise InvalidInputError(f"cannot read a triangle mesh from {str(path)!r}: {exc}", str(path)) from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InvalidInputError(f"{str(path)!r} holds no triangles", str(path))
    return _bounded(mesh, repr(str(path)))


#: The most triangles a mesh may have (a finer one is simplified first, e.g. with trimesh's
#: ``simplify_quadric_decimation``): the fit's memory grows with them.
MAX_FACES = 500_000


def _check_file_size(path: Path) -> None:
    """Refuse a mesh file before reading it: over 256 MiB, or a binary STL of over `MAX_FACES` triangles.

    A binary STL states its triangle count in its header (50 bytes a triangle follow).
    """
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(84)
    except OSError as exc:
        raise InvalidInputError(f"cannot read the mesh file {str(path)!r}: {exc.strerror or exc}", str(path)) from exc
    count = int.from_bytes(head[80:84], "little") if len(head) == 84 else 0
    if path.suffix.lower() == ".stl" and count and size == 84 + 50 * count:
        _check_faces(count, repr(str(path)))
    if size > 256 * 2**20:
        raise InvalidInputError(f"{str(path)!r} is {size / 2**20:.0f} MiB; mesh files up to 256 MiB are read", size)


def _bounded(mesh: Any, label: str) -> Any:
    _check_faces(len(mesh.faces), label)
    return mesh


def _check_faces(count: int, label: str) -> None:
    if count > MAX_FACES:
        raise InvalidInputError(
            f"{label} has {count:,} triangles; at most {MAX_FACES:,} are taken (simplify it first, e.g. "
            "trimesh's simplify_quadric_decimation)",
            count,
        )


def _arrays(vertices: Any, faces: Any) -> tuple[FloatArray, np.ndarray]:
    """``(vertices, faces)`` checked: finite numbers ``(N, 3)``, and triangles of vertex indices ``(M, 3)``."""
    try:
        v = np.asarray(vertices, dtype=float)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"mesh vertices must be numbers ({exc})", None) from exc
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"mesh vertices must be finite numbers of shape (N, 3), got shape {v.shape}", None)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise InvalidInputError(f"mesh faces must be integer triangles of shape (M, 3), got {f.dtype} {f.shape}", None)
    _check_faces(len(f), "the mesh given")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        bad = int(f.max()) if f.max() >= len(v) else int(f.min())
        raise InvalidInputError(f"mesh face index {bad} is outside the {len(v)} vertices (0..{len(v) - 1})", bad)
    return v, f.astype(np.int64)


def _radii(normals: FloatArray, offsets: FloatArray, directions: FloatArray) -> FloatArray:
    """The distance from the centre to a convex mesh along each direction (its face planes)."""
    out = np.empty(len(directions))
    rows = max(1, 2**22 // max(1, len(normals)))  # about 32 MB a block, whatever the mesh
    for start in range(0, len(directions), rows):
        nd = directions[start : start + rows] @ normals.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(nd > 1e-12, offsets / nd, np.inf)
        out[start : start + rows] = t.min(axis=1)
    return out


def min_curvature(surface: RadialSurface, directions: FloatArray) -> float:
    """The smallest principal curvature [1/m] of the chart over the directions (> 0: strictly convex).

    Each direction is evaluated in a chart whose pole is at least 45 degrees away from it.
    """
    lowest = np.inf
    near_z = np.abs(directions[:, 2]) < np.sqrt(0.5)
    for mask, axis in ((near_z, (0.0, 0.0, 1.0)), (~near_z, (1.0, 0.0, 0.0))):
        chart = RadialSurface("check", surface.radius, surface.centre, axis)
        d = directions[mask] @ chart._rot  # in the chart's own axes
        u, v = np.arcsin(np.clip(d[:, 2], -1, 1)), np.arctan2(d[:, 1], d[:, 0])
        for start in range(0, len(u), 256):
            j = chart.jets_many(u[start : start + 256], v[start : start + 256])
            n = np.cross(j[2], j[1])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            e, f, g = (np.einsum("ni,ni->n", j[a], j[b]) for a, b in ((1, 1), (1, 2), (2, 2)))
            ll, mm, nn = (-np.einsum("ni,ni->n", j[k], n) for k in (3, 4, 5))
            # The shape operator's eigenvalues: the roots of (EG - F^2) k^2 - (EN - 2FM + GL) k + (LN - M^2).
            a2, a1, a0 = e * g - f * f, e * nn - 2 * f * mm + g * ll, ll * nn - mm * mm
            disc = np.sqrt(np.maximum(a1 * a1 - 4 * a2 * a0, 0.0))
            lowest = min(lowest, float(np.min((a1 - disc) / (2 * a2))))
    return lowest


def mesh_surface(
    source: Any,
    scale: float = 1.0,
    degree: int | None = None,
    power: float | None = None,
    max_error: float = 0.01,
    convex_hull: bool = False,
    name: str | None = None,
    fit: bool = False,
) -> MeshOffset | MeshSurface:
    r"""A mesh object: the closed convex mesh ``source``, planned on exactly, or a smooth chart fitted to it.

    By default the object is the mesh itself: a [`MeshOffset`][fingerplan.model.mesh_offset.MeshOffset]
    whose fingertip spheres are planned on the exact surface at their radius from the
    mesh (no fit, no fit error; any closed convex mesh, sharp edges included). With
    ``fit`` (or a ``degree`` or ``power``), the earlier model: a smooth radial chart fitted
    to the mesh (`MeshSurface`), kept so that plan files made with it still verify.

    Args:
        source: A path to an STL, OBJ or PLY file, a ``trimesh.Trimesh``, or
            ``(vertices, faces)``. Vertices in metres (after ``scale``) in the object frame.
        scale: Factor applied to the vertices (e.g. 0.001 for a file in millimetres).
        degree: The polynomial degree of the radius (default: the convex fit of degree
            4-12 closest to the mesh).
        power: Fit $\rho$ (0) or $\rho^{-p}$ (``p``) by the polynomial
            (default: whichever of 0, 2, 4 fits closest).
        max_error: With a fit, the largest admissible radial gap between the chart and the
            mesh, as a fraction of the mesh's bounding radius.
        convex_hull: Plan on the mesh's convex hull when the mesh is not convex.
        name: A label (default: the file name).
        fit: Fit a smooth chart to the mesh instead of planning on it exactly.

    Raises:
        InvalidInputError: no such file, not a mesh, or bad arguments.
        UnsupportedShapeError: the mesh is not closed, not convex (without
            ``convex_hull``), or (with a fit) no convex chart fits it within ``max_error``.
    """
    k = as_positive("scale", scale)
    max_error = as_positive("max_error", max_error)
    hull, label = _convex_solid(source, k, convex_hull, name)
    vertices = np.asarray(hull.vertices, dtype=float)
    faces = np.asarray(hull.faces, dtype=np.int64)
    centre = np.asarray(hull.center_mass, dtype=float)
    if not (fit or degree is not None or power is not None):
        exact = {"kind": "mesh", "name": label, "vertices": vertices.tolist(), "faces": faces.tolist()}
        return MeshOffset(f"mesh {label}", vertices, faces, SMOOTHING, centre, exact)
    normals = np.asarray(hull.face_normals, dtype=float)
    bound = float(np.max(np.linalg.norm(vertices - centre, axis=1)))
    limit = max_error * bound
    candidates = (int(degree),) if degree is not None else DEGREES
    powers = POWERS if power is None else (float(power),)
    best, tried = _fit_radius(vertices, faces, normals, centre, [(d, p) for d in candidates for p in powers], limit)
    if best is None or best[0] > limit:
        raise UnsupportedShapeError(
            f"no convex smooth chart fits mesh {label!r} within {limit:.3g} m ({max_error:g} of its radius "
            f"{bound:.3g} m): {'; '.join(tried)}",
            best[0] if best else float("inf"),
            limit,
        )
    err, radius = best
    spec = {
        "kind": "mesh",
        "name": label,
        "vertices": vertices.tolist(),
        "faces": faces.tolist(),
        "degree": radius.degree,
        "power": radius.power,
        "max_error": max_error,
    }
    return MeshSurface(f"mesh {label}", vertices, faces, radius, centre, err, spec)


def _convex_solid(source: Any, scale: float, convex_hull: bool, name: str | None) -> tuple[Any, str]:
    """The convex hull (a ``trimesh.Trimesh``) of the closed mesh ``source`` scaled by ``scale``, and its label.

    Raises:
        InvalidInputError: no such file, not a mesh, or non-finite vertices.
        UnsupportedShapeError: the mesh is not closed, encloses no volume, or is not
            convex (without ``convex_hull``).
    """
    mesh = _load(source)
    label = name or (Path(str(source)).name if isinstance(source, (str, Path)) else "mesh")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InvalidInputError(f"mesh {label!r} has non-finite vertices", label)
    mesh.apply_scale(scale)
    if not mesh.is_watertight:
        raise UnsupportedShapeError(f"mesh {label!r} is not closed (watertight): it bounds no solid", 0.0, 0.0)
    hull = mesh.convex_hull
    if hull.volume <= 0.0:
        raise UnsupportedShapeError(f"mesh {label!r} encloses no volume", float(hull.volume), 0.0)
    deficit = float((hull.volume - abs(mesh.volume)) / hull.volume)
    if deficit > 1e-3 and not convex_hull:
        raise UnsupportedShapeError(
            f"mesh {label!r} is not convex: its convex hull is {100 * deficit:.2f}% larger than it (limit 0.1%); "
            "pass convex_hull=True (--convex-hull) to plan on the hull",
            deficit,
            1e-3,
        )
    return hull, label


def _fit_radius(
    vertices: FloatArray,
    faces: np.ndarray,
    normals: FloatArray,
    centre: FloatArray,
    candidates: list[tuple[int, float]],
    limit: float,
) -> tuple[tuple[float, PolynomialRadius] | None, list[str]]:
    """The closest convex fit of the candidate ``(degree, power)`` pairs (its error [m]), and a line per try.

    Each is a least-squares fit on a spiral of directions, measured on another spiral and
    on the directions of every vertex (where the mesh's radius has its kinks); the search
    stops at a convex fit within `GOOD_FIT` of the mesh's bounding radius. None when no
    fit is convex within ``limit``.

    Raises:
        InvalidInputError: a degree outside 0..16.
    """
    offsets = np.einsum("fi,fi->f", normals, vertices[faces[:, 0]] - centre)
    bound = float(np.max(np.linalg.norm(vertices - centre, axis=1)))
    fit_dirs = fibonacci_directions(6000)
    spokes = (vertices - centre) / np.linalg.norm(vertices - centre, axis=1, keepdims=True)
    spokes = spokes[:: max(1, len(spokes) // 5000)]  # at most about 5000 of them (a fine scan's hull)
    probe_dirs = np.vstack([fibonacci_directions(9001, 0.25), spokes])
    fit_r, probe_r = _radii(normals, offsets, fit_dirs), _radii(normals, offsets, probe_dirs)
    check_dirs = fibonacci_directions(2000, 0.75)
    best: tuple[float, PolynomialRadius] | None = None
    tried = []
    for deg, pw in candidates:
        if deg < 0 or deg > 16:
            raise InvalidInputError(f"degree must be in 0..16, got {deg}", deg)
        target = fit_r if pw == 0 else fit_r**-pw
        coef = np.linalg.lstsq(PolynomialRadius.design(deg, fit_dirs), target, rcond=None)[0]
        radius = PolynomialRadius(deg, coef, pw)
        with np.errstate(invalid="ignore"):
            err = float(np.max(np.abs(radius.values(probe_dirs) - probe_r)))
        # Convex: no principal curvature below -1% of the inverse radius (nowhere more
        # concave than a sphere a hundred times the object's size).
        convex = err < limit and min_curvature(RadialSurface("fit", radius, centre), check_dirs) >= -0.01 / bound
        tried.append(f"degree {deg} power {pw:g}: {err:.3g} m{'' if convex else ' (not convex)'}")
        if convex and (best is None or err < best[0]):
            best = (err, radius)
        if best is not None and best[0] <= GOOD_FIT * bound:
            break
    return best, tried


def mesh_from_spec(spec: dict[str, Any]) -> MeshOffset | MeshSurface:
    """The mesh object a mesh surface's spec describes: the exact mesh, or (a spec with a ``degree``) the same fit.

    Raises:
        InvalidInputError: the spec's mesh is malformed.
    """
    try:
        vertices = np.asarray(spec["vertices"], dtype=float)
        faces = np.asarray(spec["faces"], dtype=np.int64)
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"not a mesh object spec: {exc}", None) from exc
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InvalidInputError(f"mesh spec with vertices {vertices.shape} and faces {faces.shape}", None)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InvalidInputError("mesh spec whose faces index missing vertices", None)
    if "degree" not in spec:
        return mesh_surface((vertices, faces), name=str(spec.get("name", "mesh")))
    return mesh_surface(
        (vertices, faces),
        degree=int(spec["degree"]),
        power=float(spec.get("power", 0.0)),
        max_error=float(spec.get("max_error", 0.01)),
        name=str(spec.get("name", "mesh")),
    )


def example_meshes(size: float = 1.0) -> dict[str, Any]:
    """Three closed convex meshes to try the planners on (``trimesh.Trimesh``, about ``size`` [m] across the waist).

    ``icosphere``: a unit sphere subdivided three times (642 vertices); ``rounded_box``: the
    superellipsoid $|x/0.7|^4 + |y/0.6|^4 + |z/0.5|^4 = 1$, tessellated;
    ``pebble``: a scanned-looking convex pebble, an ellipsoid (1, 0.85, 0.75) with low
    bumps of 4% and 0.1% noise on 800 points, their convex hull.
    """
    from fingerplan.model.radial import superquadric

    trimesh = trimesh_module()
    k = as_positive("size", size)
    box = superquadric(0.7, 0.6, 0.5, 4).tessellate(40, 80)
    rng = np.random.default_rng(3)
    d = fibonacci_directions(800)
    r = 1.0 / np.sqrt(d[:, 0] ** 2 + (d[:, 1] / 0.85) ** 2 + (d[:, 2] / 0.75) ** 2)
    r *= 1 + 0.04 * np.sin(2 * d[:, 0] + 1) * np.cos(3 * d[:, 1]) + 0.001 * rng.standard_normal(len(d))
    meshes = {
        "icosphere": trimesh.creation.icosphere(3, 1.0),
        "rounded_box": trimesh.Trimesh(box.vertices, box.triangles),
        "pebble": trimesh.convex.convex_hull(d * r[:, None]),
    }
    for mesh in meshes.values():
        mesh.apply_scale(k)
    return meshes
