r"""The thesis' initial grasp (Section 4.1).

The contacts are where the lines $x = \pm y$ of the palm plane $z = 0$ meet
the object, one in each finger's quadrant. With sphere fingertips the contact points are
there, on the true surface, and the fingertip centres on the offset surface at the same
fitted coordinates (along the normal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from fingerplan._validation import FloatArray
from fingerplan.errors import ConvergenceError, DomainError, PlanningError
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.hand import Hand

__all__ = ["Grasp", "diagonal_contact", "thesis_grasp"]


@dataclass(frozen=True)
class Grasp:
    """One contact per finger.

    Attributes:
        points: Fingertip centres [m] in the palm frame, ``(F, 3)`` (the contact points for
            point fingertips; with spheres, the contact points offset along the normal).
        fitted: Fitted coordinates ``(u, v, 0)`` of the contacts, ``(F, 3)``.
        q: The hand configuration that reaches them [rad].
        chosen_by: The name of the contact rule that chose each finger's contact (empty:
            not recorded).
        staying: The fingers that keep the contacts they held (1-based; they do not relocate).
        relocations_clear: Where the rule checked the fingers' relocations to these
            contacts, whether an order of relocating them one at a time (1-based fingers)
            keeps their links clear of each other; None: not checked.
    """

    points: FloatArray
    fitted: FloatArray
    q: FloatArray
    chosen_by: tuple[str, ...] = ()
    staying: tuple[int, ...] = ()
    relocations_clear: Callable[[tuple[int, ...]], bool] | None = field(default=None, compare=False, repr=False)


def diagonal_contact(obj: GraspedObject, pose: pin.SE3, direction: FloatArray, s_max: float = 10.0) -> FloatArray:
    """The point where the ray ``s * direction`` (``s > 0``, from the palm origin) leaves the object.

    A root of the exact signed distance to the object's true surface along the ray (Brent's
    method). The palm origin must lie inside the object.

    Raises:
        PlanningError: the palm origin is outside the object, or the ray never leaves it
            within ``s_max``.
    """
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)

    def coal_signed(s: float) -> float:
        # coal's distance to the object's mesh, signed (the mesh is convex): reliable far
        # from the surface, where an exact projection may be undefined (a sphere's centre).
        return obj.coal_distance(s * d, pose)[0]

    def signed(s: float) -> float:
        # The offset surface's signed distance plus the radius: the true surface's (convex).
        return float(obj.point_to_fitted(s * d, pose)[2]) + obj.tip_radius

    if coal_signed(0.0) >= 0.0:
        raise PlanningError(
            "the palm origin is not inside the object: the thesis rule's contacts lie on rays from it "
            "(contact selection, PlannerSettings(contacts='selected'), has no such need)"
        )
    if coal_signed(s_max) <= 0.0:
        raise PlanningError(f"the ray along {d.tolist()} does not leave the object within {s_max} m")
    # Where the ray leaves the mesh (bisection on coal's distance), then the exact point:
    # Newton on c(u, v) = s d from there, or (if that fails) the root of the exact signed
    # distance in a bracket a few mesh insets wide about it.
    s_mesh = brentq(coal_signed, 0.0, s_max, xtol=1e-9)
    exact = _ray_exit(obj, pose, d, s_mesh)
    if exact is not None:
        return exact * d
    width = 4.0 * obj.mesh_inset + 1e-6 * max(1.0, s_mesh)
    lo, hi = max(0.5 * s_mesh, s_mesh - width), s_mesh + width
    while signed(lo) >= 0.0 and lo > 0.5 * s_mesh:
        lo = max(0.5 * s_mesh, s_mesh - 4.0 * (s_mesh - lo))
    while signed(hi) <= 0.0 and hi < s_max:
        hi = min(s_max, s_mesh + 4.0 * (hi - s_mesh))
    s = brentq(signed, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    return s * d


def _ray_exit(obj: GraspedObject, pose: pin.SE3, d: FloatArray, s0: float, max_iter: int = 20) -> float | None:
    r"""The ``s`` where the ray ``s d`` (palm frame, from the origin) meets the object's surface, near ``s0``.

    Newton on the three equations $c(u, v) = o + s\,d_o$ (object frame) from ``s0`` and
    the projection of its point; None if it does not converge to round-off, leaves the
    chart or turns back along the ray.
    """
    surf = obj.object_surface
    origin = pose.actInv(np.zeros(3))
    ray = pose.rotation.T @ d
    try:
        u, v = surf.point_to_fitted(origin + s0 * ray)[:2]
        s = s0
        for _ in range(max_iter):
            at = origin + s * ray
            r = surf.point(u, v) - at
            if float(np.linalg.norm(r)) <= 4.0 * np.finfo(float).eps * max(1.0, float(np.linalg.norm(at))):
                return float(s) if s > 0.0 else None
            cu, cv = surf.derivatives(u, v)
            du, dv, ds = np.linalg.solve(np.column_stack([cu, cv, -ray]), -r)
            u, v, s = u + du, v + dv, s + ds
    except (DomainError, ConvergenceError, np.linalg.LinAlgError):
        return None
    return None


def thesis_grasp(hand: Hand, obj: GraspedObject, pose: pin.SE3) -> Grasp:
    r"""Contacts on the lines $x = \pm y$, $z = 0$, and the joints that reach them (within the limits)."""
    points, fitted = [], []
    q = hand.neutral()
    for f in hand.fingers:
        if f.quadrant is None:
            raise PlanningError(f"finger {f.index} owns no quadrant: the thesis grasp needs one")
        p = diagonal_contact(obj, pose, np.array([f.quadrant[0], f.quadrant[1], 0.0]))
        # The fingertip centre over the contact, along its normal (a mesh object's fingertip
        # surface has a chart of its own, not the object's offset point by point).
        uvz = obj.surface.point_to_fitted(pose.actInv(p))
        uvz[2] = 0.0
        exact = obj.fitted_to_point(uvz, pose)
        points.append(exact)
        fitted.append(uvz)
        ik = hand.inverse_kinematics(f.index, exact)
        q = hand.set_finger_q(q, f.index, ik.q)
    return Grasp(np.array(points), np.array(fitted), q)
