r"""A benchmark set of everyday shapes as closed triangle meshes (issue 34's list), at any size.

`everyday_objects()` makes 15 meshes people pick up, each centred on its centre of mass
and about ``size`` across its waist: a ball, the thesis' egg (eq. 4.1), a box with
rounded edges, a cube with sharp edges, a can, a capsule, a cone frustum, a bottle with a
neck, a pear, a peanut, a lemon, a noisy scan of a sphere (2.9 % of its radius of noise,
500 faces, its hull 310; 1 mm on a 7 cm ball), the convex hull of 400 points on a bumpy ellipsoid, a
20-face polyhedron and a flat box (1:3:5). ``size=2`` is the thesis hand's scale (the egg
is 2 m across its waist), ``size=0.07`` the Allegro's (its default ball).

Which of them are convex is measured, not assumed (`ObjectShape.convex`): the bottle,
the pear, the peanut and the noisy scan are not, and mesh objects are planned on a
convex mesh (their convex hull, ``convex_hull=True``, until star-shaped non-convex
objects are supported).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fingerplan._imports import trimesh_module
from fingerplan._validation import FloatArray, as_positive
from fingerplan.model.meshes import fibonacci_directions

__all__ = ["ObjectShape", "everyday_objects"]


@dataclass(frozen=True)
class ObjectShape:
    """One shape of the set.

    Attributes:
        name: Its name (a file stem).
        mesh: The closed mesh (``trimesh.Trimesh``), centred on its centre of mass.
        convex: Whether its convex hull is within 0.1 % of its volume.
    """

    name: str
    mesh: Any
    convex: bool


def _revolved(profile: Any, sections: int = 48) -> Any:
    """The solid of revolution about z of a profile ``(r, z)`` from the bottom of the axis to its top."""
    return trimesh_module().creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def _profile(radius: Any, z0: float, z1: float, n: int = 48) -> FloatArray:
    """The profile ``(r(z), z)`` for ``z`` from ``z0`` to ``z1``, closed on the axis at both ends."""
    z = np.linspace(z0, z1, n)
    r = np.sqrt(np.maximum(np.asarray(radius(z), dtype=float), 0.0))
    r[0] = r[-1] = 0.0
    return np.column_stack([r, z])


def _bulbs(*bulbs: tuple[float, float], softness: float = 0.12) -> Any:
    """Squared radius of spheres ``(radius, z)`` on the axis, blended smoothly (a concave waist between them)."""

    def squared(z: FloatArray) -> FloatArray:
        each = np.array([r * r - (z - zc) ** 2 for r, zc in bulbs])
        top = each.max(axis=0)
        return top + softness * np.log(np.exp((each - top) / softness).sum(axis=0))

    return squared


def _shapes() -> dict[str, Any]:
    """The meshes at waist size about 2 (before centring and scaling)."""
    trimesh = trimesh_module()
    rng = np.random.default_rng(34)
    egg_u = np.linspace(-np.pi / 2, np.pi / 2, 49)
    egg = np.column_stack([(1 + egg_u / np.pi) * np.cos(egg_u), 1.5 * np.sin(egg_u)])
    egg[0, 0] = egg[-1, 0] = 0.0
    corners = np.array([[x, y, z] for x in (-0.65, 0.65) for y in (-0.55, 0.55) for z in (-0.45, 0.45)])
    ball = trimesh.creation.icosphere(2, 0.2)
    rounded = trimesh.convex.convex_hull(np.vstack([ball.vertices + c for c in corners]))
    scan = trimesh.convex.convex_hull(fibonacci_directions(252))
    scan = trimesh.Trimesh(scan.vertices * (1 + 0.029 * rng.standard_normal(len(scan.vertices)))[:, None], scan.faces)
    d = rng.standard_normal((400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    bumpy = 1.0 / np.sqrt(d[:, 0] ** 2 + (d[:, 1] / 0.85) ** 2 + (d[:, 2] / 0.8) ** 2)
    bumpy *= 1 + 0.03 * np.sin(3 * d[:, 0]) * np.cos(2 * d[:, 1])
    neck = lambda z: np.where(  # noqa: E731 - a can whose shoulder narrows to a neck
        z < 0.4, 1.0, (0.42 + 0.58 * np.cos(np.clip((z - 0.4) / 0.5, 0.0, 1.0) * np.pi / 2) ** 2) ** 2
    )
    return {
        "ball": trimesh.creation.icosphere(3, 1.0),
        "egg": _revolved(egg),
        "rounded_box": rounded,
        "cube": trimesh.creation.box([1.6, 1.6, 1.6]),
        "can": trimesh.creation.cylinder(radius=1.0, height=2.2, sections=64),
        "capsule": trimesh.creation.capsule(height=1.4, radius=0.9, count=[32, 32]),
        "frustum": _revolved(np.array([[0, -0.9], [1.0, -0.9], [0.65, 0.9], [0, 0.9]])),
        "bottle": _revolved(_profile(neck, -1.2, 1.6)),
        "pear": _revolved(_profile(_bulbs((1.0, -0.35), (0.6, 0.85)), -1.35, 1.45)),
        "peanut": _revolved(_profile(_bulbs((0.85, -0.75), (0.85, 0.75)), -1.6, 1.6)),
        "lemon": _revolved(_profile(lambda z: (1 - (z / 1.35) ** 2) ** 1.2, -1.35, 1.35)),
        "noisy_scan": scan,
        "bumpy_hull": trimesh.convex.convex_hull(d * bumpy[:, None]),
        "icosahedron": trimesh.creation.icosahedron(),
        "flat_box": trimesh.creation.box([2.0, 1.2, 0.4]),
    }


def everyday_objects(size: float = 2.0) -> dict[str, ObjectShape]:
    """The 15 shapes (see the module documentation), about ``size`` [m] across their waists.

    Raises:
        InvalidInputError: ``size`` is not positive.
    """
    k = as_positive("size", size) / 2.0
    out = {}
    for name, mesh in _shapes().items():
        mesh = mesh.copy()
        if mesh.volume < 0:
            mesh.invert()
        mesh.apply_translation(-mesh.center_mass)
        mesh.apply_scale(k)
        convex = bool(mesh.convex_hull.volume <= 1.001 * mesh.volume)
        out[name] = ObjectShape(name, mesh, convex)
    return out
