"""Object surfaces by name or by spec: an analytic kind or a mesh.

By name, as the CLI and a user's script give them:
``"egg"``, ``"sphere"``, ``"ellipsoid"``, ``"superquadric"`` (their default sizes), the same
with parameters after a colon (``"sphere:0.8"``, ``"ellipsoid:1.2,0.9,0.8"``,
``"superquadric:0.9,0.8,1.0,4"``), or the path of an STL, OBJ or PLY file
([`mesh_surface()`][fingerplan.model.meshes.mesh_surface]); every one times ``scale``. By spec
(`surface_from_spec()`), as plan files store them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from fingerplan._validation import as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.model.meshes import mesh_from_spec, mesh_surface
from fingerplan.model.radial import superquadric
from fingerplan.model.shapes import egg, ellipsoid, sphere
from fingerplan.model.surfaces import ChartSurface

__all__ = ["ANALYTIC_KINDS", "named_surface", "surface_from_spec"]

#: The analytic objects by name, with their parameters in order.
ANALYTIC_KINDS: dict[str, tuple[Callable[..., ChartSurface], tuple[str, ...]]] = {
    "egg": (egg, ()),
    "sphere": (sphere, ("radius",)),
    "ellipsoid": (ellipsoid, ("a", "b", "c")),
    "superquadric": (superquadric, ("a", "b", "c", "exponent")),
}

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".glb")


def named_surface(name: str, scale: float = 1.0, convex_hull: bool = False) -> ChartSurface:
    """The surface ``name`` describes (see the module documentation), times ``scale``.

    Raises:
        InvalidInputError: an unknown kind, wrong parameters, or a mesh file that cannot
            be read; [`UnsupportedShapeError`][fingerplan.errors.UnsupportedShapeError] for a mesh that
            is not closed and convex.
    """
    k = as_positive("scale", scale)
    text = str(name).strip()
    if Path(text).suffix.lower() in MESH_SUFFIXES:
        return mesh_surface(text, scale=k, convex_hull=convex_hull)
    kind, _, params = text.partition(":")
    if kind not in ANALYTIC_KINDS:
        raise InvalidInputError(
            f"unknown object {text!r}: one of {sorted(ANALYTIC_KINDS)} (with parameters after ':'), "
            f"or a mesh file ending in {', '.join(MESH_SUFFIXES)}",
            text,
        )
    make, names = ANALYTIC_KINDS[kind]
    try:
        values = [float(x) for x in params.split(",")] if params else []
    except ValueError as exc:
        raise InvalidInputError(f"object parameters must be numbers, got {params!r}", params) from exc
    if values and len(values) != len(names):  # all or none: a missing one would silently be its default
        raise InvalidInputError(
            f"{kind} takes {len(names)} parameters ({', '.join(names) or 'none'}) or none (its default size), "
            f"got {len(values)}: {params!r}",
            params,
        )
    return make(*values, scale=k)


def surface_from_spec(spec: Any) -> ChartSurface:
    """The surface that ``spec`` (a surface's `ChartSurface.spec`) describes.

    Kinds: ``egg``, ``sphere``, ``ellipsoid``, ``superquadric`` (their parameters, and
    ``scale``), ``mesh`` (its vertices and faces, the fit's degree and power).

    Raises:
        InvalidInputError: not a known kind, or its parameters are wrong (the kinds are listed).
    """
    kinds = {kind: make for kind, (make, _) in ANALYTIC_KINDS.items()}
    if isinstance(spec, dict) and spec.get("kind") == "mesh":
        return mesh_from_spec(spec)
    if not isinstance(spec, dict) or spec.get("kind") not in kinds:
        raise InvalidInputError(f"unknown object surface {spec!r}; kinds are {[*sorted(kinds), 'mesh']}", spec)
    params = {k: v for k, v in spec.items() if k != "kind"}
    try:
        return kinds[spec["kind"]](**params)
    except TypeError as exc:
        raise InvalidInputError(f"bad parameters for a {spec['kind']} surface: {params!r} ({exc})", spec) from exc
