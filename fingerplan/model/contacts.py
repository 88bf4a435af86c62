r"""Contact geometry with coal: fingertip distances, strata, link collisions.

`GraspedObject` puts a surface ([`ChartSurface`][fingerplan.model.surfaces.ChartSurface])
at a pose in the palm frame, with a coal ``Convex`` of its tessellation (the surfaces are
convex; for a mesh object, the mesh itself). coal answers the broad questions (distance
of a fingertip or a link capsule to the mesh, which fingers touch); the exact fitted
coordinates $(u, v, z)$ of a point come from the surface's Newton projection seeded
by coal's nearest point, and $z$ is the exact signed distance.

`ContactModel` joins a [`Hand`][fingerplan.model.hand.Hand] and an object: signed
fingertip distances, the stratum (which fingers touch, e.g. ``S1234`` or ``S234``),
link-object and link-link distances through Pinocchio's ``GeometryModel``, and a
clearance report.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from fingerplan._imports import trimesh_module
from fingerplan._validation import FloatArray, as_matrix, as_positive, as_rotation, as_vector
from fingerplan.errors import ConvergenceError, InvalidInputError
from fingerplan.model.hand import Hand
from fingerplan.model.objects import surface_from_spec
from fingerplan.model.shapes import offset_surface
from fingerplan.model.surfaces import Surface

__all__ = ["ClearanceReport", "ContactModel", "GraspedObject", "pose_from", "stratum_fingers", "stratum_name"]


def pose_from(rotation: Any = None, translation: Any = None) -> pin.SE3:
    """An SE(3) pose from a rotation matrix and a translation (defaults: identity, 0).

    Raises:
        DomainError: the rotation is not orthonormal with determinant +1.
    """
    rot = np.eye(3) if rotation is None else as_rotation("rotation", rotation)
    trans = np.zeros(3) if translation is None else as_vector("translation", translation, 3)
    return pin.SE3(rot, trans)


def stratum_name(touching: Any) -> str:
    """Name of the stratum where exactly the fingers ``touching`` are in contact.

    ``S1234`` for fingers 1-4, ``S234`` with finger 1 lifted, ``S0`` with none; with a
    finger numbered 10 or more the numbers are separated by commas (``S1,2,10``) so that
    `stratum_fingers()` reads every name back.
    """
    fingers = sorted(int(i) for i in touching)
    if not fingers:
        return "S0"
    sep = "," if fingers[-1] >= 10 else ""
    return "S" + sep.join(str(i) for i in fingers)


def stratum_fingers(name: str) -> tuple[int, ...]:
    """The fingers in contact in the stratum ``name`` (the inverse of `stratum_name()`).

    Raises:
        InvalidInputError: not a stratum name.
    """
    body = str(name)[1:]
    if not str(name).startswith("S") or not body.replace(",", "").isdigit():
        raise InvalidInputError(f"{name!r} is not a stratum name like 'S1234'", name)
    if body == "0":
        return ()
    return tuple(int(c) for c in (body.split(",") if "," in body else body))


class GraspedObject:
    r"""A convex surface at a pose, with its coal collision geometry.

    With a ``tip_radius`` (fingertips that are spheres of that radius), the surface the
    planners and the verifier put the fingertip *centres* on is the object's surface
    offset outward by the radius, $c(u, v) + r\, n(u, v)$ (same normals; for a
    sphere, a sphere of radius $R + r$; for a mesh, the exact surface at $r$ from the mesh,
    with a radial chart of its own): a fingertip touches when its centre is on it. The
    contact points (`contact_frames()`) and the collision mesh stay on the true object.

    Args:
        surface: The object's surface (object frame).
        n_u: Latitude bands of the tessellation.
        n_v: Longitude sectors of the tessellation.
        tip_radius: Radius [m] of the fingertip spheres (0: point fingertips).
        center_of_mass: The centre of mass [m] in the object frame, where gravity acts
            (default: a uniform solid's, from the tessellation by trimesh's polyhedral
            integrals; the solid egg of eq. 4.1 has it 0.206 m above its origin).
    """

    def __init__(
        self,
        surface: Surface,
        n_u: int = 96,
        n_v: int = 192,
        tip_radius: float = 0.0,
        center_of_mass: Any | None = None,
    ) -> None:
        self.object_surface = surface
        self.tip_radius = float(tip_radius)
        if not self.tip_radius >= 0.0:
            raise InvalidInputError(f"tip_radius must be >= 0, got {tip_radius!r}", tip_radius)
        self.surface = offset_surface(surface, self.tip_radius) if self.tip_radius > 0 else surface
        self.resolution = (int(n_u), int(n_v))
        self.tessellation = surface.tessellate(n_u, n_v)
        if self.tip_radius > 0 and hasattr(surface, "fingertip_surface"):
            # A mesh object: the fingertips' surface is exactly their radius from the mesh.
            self.tessellation = replace(self.tessellation, inset=0.0)
        verts = coal.StdVec_Vec3s()
        verts.extend([np.asarray(v, dtype=float) for v in self.tessellation.vertices])
        tris = coal.StdVec_Triangle()
        tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in self.tessellation.triangles])
        self.geometry = coal.Convex(verts, tris)
        self._probe = coal.Sphere(1e-9)
        self._request = coal.DistanceRequest()
        self._request.epa_max_iterations = 1000
        self._result = coal.DistanceResult()
        given = None if center_of_mass is None else as_vector("center_of_mass", center_of_mass, 3)
        self.center_of_mass: FloatArray = given if given is not None else self.mass_properties(1.0)[1]

    def center_of_mass_at(self, pose: pin.SE3) -> FloatArray:
        """The centre of mass [m] in the palm frame, with the object at ``pose``."""
        return np.asarray(pose.act(self.center_of_mass), dtype=float)

    def spec(self) -> dict[str, Any] | None:
        """Plain data that rebuilds this object (`from_spec()`), or None if its surface has none."""
        surface = getattr(self.object_surface, "spec", None)
        if surface is None:
            return None
        return {
            "surface": surface,
            "tessellation": list(self.resolution),
            "tip_radius": self.tip_radius,
            "center_of_mass": self.center_of_mass.tolist(),
        }

    @classmethod
    def from_spec(cls, spec: Any) -> GraspedObject:
        """The object that `spec()` described.

        Raises:
            InvalidInputError: the spec is not an object's.
        """
        if not isinstance(spec, dict) or "surface" not in spec:
            raise InvalidInputError(f"not an object spec: {spec!r}", spec)
        n_u, n_v = spec.get("tessellation", (96, 192))
        return cls(
            surface_from_spec(spec["surface"]),
            int(n_u),
            int(n_v),
            float(spec.get("tip_radius", 0.0)),
            spec.get("center_of_mass"),
        )

    def with_tip_radius(self, tip_radius: float) -> GraspedObject:
        """The same object for fingertips of another radius [m]."""
        if tip_radius == self.tip_radius:
            return self
        return GraspedObject(
            self.object_surface, *self.resolution, tip_radius=tip_radius, center_of_mass=self.center_of_mass
        )

    @property
    def bounding_radius(self) -> float:
        """The object's bounding radius [m] about its origin (its tessellation's farthest vertex)."""
        return float(np.max(np.linalg.norm(self.tessellation.vertices, axis=1)))

    def mass_properties(self, density: float) -> tuple[float, FloatArray, FloatArray]:
        """Mass [kg], centre of mass [m] and inertia about it [kg m^2] (object frame) of a uniform solid.

        From the tessellation (the mesh, for a mesh object) by trimesh's exact polyhedral
        integrals, with ``density`` [kg/m^3].
        """
        trimesh = trimesh_module()
        rho = as_positive("density", density)
        mesh = trimesh.Trimesh(self.tessellation.vertices, self.tessellation.triangles, process=False)
        mesh.density = rho
        return float(mesh.mass), np.asarray(mesh.center_mass, dtype=float), np.asarray(mesh.moment_inertia, dtype=float)

    @property
    def mesh_inset(self) -> float:
        """How far the mesh lies inside the true surface [m], measured on samples.

        coal's distances to the mesh agree with the exact signed distance within
        1.5 times this value, inside and outside (checked in the tests).
        """
        return self.tessellation.inset

    def coal_distance(self, point: Any, pose: pin.SE3) -> tuple[float, FloatArray]:
        """The coal signed distance [m] from a palm-frame point to the mesh, and the nearest mesh point."""
        p = as_vector("point", point, 3)
        self._result.clear()
        d = coal.distance(
            self._probe,
            coal.Transform3s(np.eye(3), p),
            self.geometry,
            coal.Transform3s(pose.rotation, pose.translation),
            self._request,
            self._result,
        )
        return float(d), np.array(self._result.getNearestPoint2())

    def coal_distances(self, points: Any, pose: pin.SE3) -> FloatArray:
        """`coal_distance()` of many palm-frame points ``(N, 3)`` at one object pose: the distances only."""
        p = as_matrix("points", points, (None, 3))
        placed = coal.Transform3s(pose.rotation, pose.translation)
        out = np.empty(len(p))
        for k, point in enumerate(p):
            self._result.clear()
            out[k] = coal.distance(
                self._probe, coal.Transform3s(np.eye(3), point), self.geometry, placed, self._request, self._result
            )
        return out

    def point_to_fitted(self, point: Any, pose: pin.SE3, seed: tuple[float, float] | None = None) -> FloatArray:
        """Exact fitted coordinates ``(u, v, z)`` of a palm-frame point.

        Newton on the surface, started from ``seed`` (e.g. the answer for a nearby point)
        or, without one or if that fails, from coal's nearest point on the mesh.
        """
        p = as_vector("point", point, 3)
        local = pose.actInv(p)
        if seed is not None:
            try:
                return self.surface.point_to_fitted(local, seed=seed)
            except ConvergenceError:
                pass
        _, nearest = self.coal_distance(p, pose)
        return self.surface.point_to_fitted(local, seed=self.surface.seed(pose.actInv(nearest)))

    def local_points_to_fitted(self, local: Any) -> FloatArray:
        """Exact fitted coordinates of many object-frame points, ``(N, 3)`` -> ``(N, 3)``.

        One batched Newton from the surface's rough inverse; a point it misses is projected
        on its own from coal's nearest point (as `point_to_fitted()`).
        """
        p = np.asarray(local, dtype=float).reshape(-1, 3)
        x = self.surface.points_to_fitted(p, strict=False)
        here = pin.SE3.Identity()
        for k in np.flatnonzero(np.isnan(x[:, 0])):
            x[k] = self.point_to_fitted(p[k], here)
        return x

    def fitted_to_point(self, uvz: Any, pose: pin.SE3) -> FloatArray:
        """The palm-frame point of fitted coordinates ``(u, v, z)``."""
        return pose.act(self.surface.fitted_to_point(uvz))

    def contact_frames(self, uv: Any, pose: pin.SE3) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Palm-frame contact points, inward unit normals and ``c_u`` tangents at fitted ``(u, v)``.

        ``uv`` is ``(k, 2)`` (or ``(k, 3)``, the third column ignored); each output is
        ``(k, 3)``, the points on the object itself (with a tip radius, a radius inside the
        fingertip centres): what the friction-cone force model
        ([`ContactForceQP`][fingerplan.model.stability.ContactForceQP]) takes.
        """
        rot = pose.rotation
        centres, cu, outward = self.surface.frames_many(uv)
        normals = -outward @ rot.T
        # On the true surface: the fingertip centre less its radius along the outward normal.
        points = centres @ rot.T + pose.translation + self.tip_radius * normals
        return points, normals, cu @ rot.T


@dataclass(frozen=True)
class ClearanceReport:
    """Distances between the hand and the object at one configuration.

    Attributes:
        fingertip: Exact signed fingertip-object distance [m] per finger.
        fingertip_coal: coal's fingertip-mesh distance [m] per finger.
        stratum: Name of the stratum (fingers within the contact tolerance).
        link_object: Signed distance [m] of every link capsule to the object, by name.
        link_link: Signed distance [m] of every pair of links of different fingers.
        tolerance: The contact tolerance [m]: a fingertip deeper than this penetrates.
    """

    fingertip: FloatArray
    fingertip_coal: FloatArray
    stratum: str
    link_object: dict[str, float]
    link_link: dict[tuple[str, str], float]
    tolerance: float

    @property
    def min_link_object(self) -> float:
        """Smallest link-object distance [m]."""
        return min(self.link_object.values()) if self.link_object else float("inf")

    @property
    def min_link_link(self) -> float:
        """Smallest link-link distance [m]."""
        return min(self.link_link.values()) if self.link_link else float("inf")

    @property
    def penetrating(self) -> bool:
        """True when a fingertip or a link is inside the object."""
        return bool(np.min(self.fingertip) < -self.tolerance or self.min_link_object < 0.0)


class ContactModel:
    """The hand and one object: fingertip distances, strata and collisions.

    Args:
        hand: The hand.
        obj: The object.
        contact_tolerance: A fingertip within this distance [m] of the surface touches.
    """

    def __init__(self, hand: Hand, obj: GraspedObject, contact_tolerance: float = 1e-6) -> None:
        self.hand = hand
        self.obj = obj
        self.contact_tolerance = as_positive("contact_tolerance", contact_tolerance)
        for f in hand.fingers:
            if abs(hand.tip_radius(f.index) - obj.tip_radius) > 1e-12:
                raise InvalidInputError(
                    f"finger {f.index}'s fingertip has radius {hand.tip_radius(f.index):g} m, the object is "
                    f"set up for {obj.tip_radius:g} m (GraspedObject.with_tip_radius)",
                    obj.tip_radius,
                )
        self.geom_model = pin.GeometryModel()
        for g in hand.collision_model.geometryObjects:
            self.geom_model.addGeometryObject(g.copy())
        self._link_ids = list(range(self.geom_model.ngeoms))
        obj_geom = pin.GeometryObject("object", 0, 0, pin.SE3.Identity(), obj.geometry)
        self._obj_id = self.geom_model.addGeometryObject(obj_geom)
        self._finger_of = {k: self._finger_of_geom(k) for k in self._link_ids}
        self._pairs: list[tuple[str, int, int]] = []
        # A fingertip's own shape is checked exactly (its fitted distance), not against the mesh.
        tips = {k for f in hand.fingers for k in hand.tip_geometry_ids(f.index)}
        for k in self._link_ids:
            if k not in tips:
                self._pairs.append(("object", k, self._obj_id))
        geoms = self.geom_model.geometryObjects
        parents = hand.model.parents
        for a in self._link_ids:
            for b in self._link_ids:
                ja, jb = geoms[a].parentJoint, geoms[b].parentJoint
                adjacent = ja == jb or parents[ja] == jb or parents[jb] == ja  # e.g. the palm and a finger's base link
                if a < b and self._finger_of[a] != self._finger_of[b] and not adjacent:
                    self._pairs.append(("link", a, b))
        for _, a, b in self._pairs:
            self.geom_model.addCollisionPair(pin.CollisionPair(a, b))
        own = self._finger_of
        # Each finger's pairs: its links against the object and against the palm (no finger's).
        self._finger_pairs = {
            f.index: [
                k
                for k, (kind, a, b) in enumerate(self._pairs)
                if (own[a] == f.index and (kind == "object" or own[b] is None))
                or (kind == "link" and own[b] == f.index and own[a] is None)
            ]
            for f in hand.fingers
        }
        self._between: dict[tuple[int, int], list[int]] = {}  # two fingers' link pairs
        for k, (kind, a, b) in enumerate(self._pairs):
            fa, fb = (own[a], own[b]) if kind == "link" else (None, None)
            if fa is not None and fb is not None:
                self._between.setdefault((min(fa, fb), max(fa, fb)), []).append(k)
        #: Each finger's pairs against everything else (the object, the palm, the other fingers).
        self.moving_pairs = {
            f.index: [
                (k, kind == "object")
                for k, (kind, a, b) in enumerate(self._pairs)
                if f.index in (own.get(a), own.get(b))
            ]
            for f in hand.fingers
        }
        self._names = [g.name for g in self.geom_model.geometryObjects]
        self.geom_data = pin.GeometryData(self.geom_model)
        for req in self.geom_data.distanceRequests:
            req.epa_max_iterations = 1000

    def _finger_of_geom(self, k: int) -> int | None:
        jid = self.geom_model.geometryObjects[k].parentJoint
        for f in self.hand.fingers:
            if self.hand.model.names[jid] in f.joint_names:
                return f.index
        return None

    def finger_of_geometry(self, name: str) -> int | None:
        """The finger that carries the collision geometry ``name`` (None: the palm or the object).

        Raises:
            InvalidInputError: no geometry has that name.
        """
        if not self.geom_model.existGeometryName(name):
            raise InvalidInputError(f"no collision geometry named {name!r}", name)
        return self._finger_of.get(self.geom_model.getGeometryId(name))

    def link_radius(self, finger: int) -> float:
        """The largest radius of finger ``finger``'s collision shapes that have one (capsules) [m], else 0."""
        radii = [
            float(g.geometry.radius)
            for k, g in enumerate(self.geom_model.geometryObjects)
            if self._finger_of.get(k) == finger and hasattr(g.geometry, "radius")
        ]
        return max(radii, default=0.0)

    def fingertip_distances(self, q: Any, pose: pin.SE3) -> FloatArray:
        """Exact signed distance [m] of every fingertip to the object surface."""
        return self._tip_heights(self.hand.fingertip_positions(q), pose)

    def _tip_heights(self, tips: FloatArray, pose: pin.SE3) -> FloatArray:
        """The exact signed distances of palm-frame fingertip centres to the surface [m]."""
        return self.obj.local_points_to_fitted((tips - pose.translation) @ pose.rotation)[:, 2]

    @property
    def identification_band(self) -> float:
        """How near [m] coal must find a fingertip to the object's mesh to call it touching.

        The contact tolerance plus 1.5 x the mesh's inset (how far the mesh may lie from
        the exact surface, the chart of a mesh object): coal's distance to the mesh is
        within that of the exact distance (checked in the tests).
        """
        return self.contact_tolerance + 1.5 * self.obj.mesh_inset

    def coal_fingertip_distances(self, tips: Any, pose: pin.SE3) -> FloatArray:
        """Coal's signed distance [m] from each fingertip (centre less its radius) to the object's mesh.

        ``tips`` are the fingertip centres in the palm frame, ``(F, 3)``.
        """
        return self.obj.coal_distances(tips, pose) - self.obj.tip_radius

    def touching(self, q: Any, pose: pin.SE3) -> tuple[int, ...]:
        """The fingers whose tips are within the contact tolerance of the surface."""
        d = self.fingertip_distances(q, pose)
        return tuple(int(i + 1) for i in np.flatnonzero(np.abs(d) <= self.contact_tolerance))

    def stratum(self, q: Any, pose: pin.SE3) -> str:
        """The stratum at ``(q, pose)``, e.g. ``S1234`` (all touch) or ``S234``."""
        return stratum_name(self.touching(q, pose))

    def link_distances(
        self, q: Any, pose: pin.SE3, finger: int | None = None
    ) -> tuple[dict[str, float], dict[tuple[str, str], float]]:
        """Signed link-object and link-link distances [m] from coal at ``(q, pose)``, by geometry name.

        The link-object distances are to the object's mesh less 1.5 x its
        `GraspedObject.mesh_inset` (the mesh lies up to that much inside the exact
        surface, or off a mesh object's chart): never more than the true distance, in
        the planners and the verifier alike. With ``finger``, only that finger's links
        against the object and against the palm (the bodies of no finger) are computed.
        """
        inset = 1.5 * self.obj.mesh_inset
        qv = self.hand.check_q(q)
        self.geom_model.geometryObjects[self._obj_id].placement = pose
        ks: Sequence[int]
        if finger is None:
            pin.computeDistances(self.hand.model, self.hand.data, self.geom_model, self.geom_data, qv)
            ks = range(len(self._pairs))
        else:
            ks = self._finger_pairs[finger]
            pin.updateGeometryPlacements(self.hand.model, self.hand.data, self.geom_model, self.geom_data, qv)
            for k in ks:
                pin.computeDistance(self.geom_model, self.geom_data, k)
        names = self._names
        link_obj: dict[str, float] = {}
        link_link: dict[tuple[str, str], float] = {}
        for k in ks:
            kind, a, b = self._pairs[k]
            d = float(self.geom_data.distanceResults[k].min_distance)
            if kind == "object":
                link_obj[names[a]] = d - inset
            else:
                link_link[(names[a], names[b])] = d
        return link_obj, link_link

    def finger_pair_distances(self, q: Any, pairs: Sequence[tuple[int, int]]) -> list[float]:
        """The smallest coal distance [m] between the links of each pair of fingers ``(i, j)`` at ``q`` (inf: none).

        The pairs of `link_distances()`' link-link ones that join the two fingers: each
        depends on their joints alone. The links are placed once for all the pairs.
        """
        pin.updateGeometryPlacements(self.hand.model, self.hand.data, self.geom_model, self.geom_data, q)
        out = []
        for i, j in pairs:
            ks = self._between.get((min(i, j), max(i, j)), [])
            for k in ks:
                pin.computeDistance(self.geom_model, self.geom_data, k)
            out.append(min((float(self.geom_data.distanceResults[k].min_distance) for k in ks), default=float("inf")))
        return out

    def clearances(self, q: Any, pose: pin.SE3) -> ClearanceReport:
        """Fingertip, link-object and link-link distances at ``(q, pose)``."""
        link_obj, link_link = self.link_distances(q, pose)
        tips = self.hand.fingertip_positions(q)
        exact = self._tip_heights(tips, pose)
        coal_d = np.array([self.obj.coal_distance(p, pose)[0] for p in tips])
        touching = [i + 1 for i in np.flatnonzero(np.abs(exact) <= self.contact_tolerance)]
        return ClearanceReport(exact, coal_d, stratum_name(touching), link_obj, link_link, self.contact_tolerance)
