"""The contact forces a replay asks of the fingers: the planner's force QP at every sample, with a squeeze."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import stratum_fingers
from fingerplan.model.stability import shared_qp

__all__ = ["PlannedForces", "planned_forces"]


@dataclass(frozen=True)
class PlannedForces:
    """The contact forces the replay asks of the fingers, at the plan's samples.

    Attributes:
        forces: Force [N] each finger applies to the object (palm frame), ``(N, F, 3)``; zero when lifted.
        normals: Inward unit contact normals in the object's frame, ``(N, F, 3)``; NaN when lifted.
        torques: Feed-forward joint torques [N m], ``(N, nv)``.
        squeezed: Samples where no forces in the friction cone hold the weight within the
            bounds: there every touching finger presses along its normal at the force bound.
    """

    forces: FloatArray
    normals: FloatArray
    torques: FloatArray
    squeezed: tuple[int, ...]


def planned_forces(
    setup: ManipulationSetup,
    q: FloatArray,
    rotation: FloatArray,
    position: FloatArray,
    labels: Any,
    cone_fraction: float = 0.5,
    squeeze: float = 0.25,
) -> PlannedForces:
    """The feed-forward contact forces of every sample (module documentation).

    Every touching finger presses with at least ``squeeze`` times the weight along its
    normal. Samples with the same touching fingers, contacts and pose (a relocation's lift,
    move and land) share one force QP; a fingertip that keeps its place on the object
    keeps its fitted coordinates (one projection).
    """
    hand, obj, spec = setup.hand, setup.obj, setup.stability
    n, nf = len(q), hand.num_fingers
    forces = np.zeros((n, nf, 3))
    normals = np.full((n, nf, 3), np.nan)
    torques = np.zeros((n, hand.model.nv))
    squeezed = []
    seeds: dict[int, tuple[float, float]] = {}
    fitted_of: dict[tuple[Any, ...], FloatArray] = {}
    cache: dict[tuple[Any, ...], tuple[FloatArray, bool]] = {}
    weight = spec.weight()
    max_force = float(spec.max_force if spec.max_force is not None else np.inf)
    min_force = squeeze * float(np.linalg.norm(weight[:3]))
    for k in range(n):
        fingers = stratum_fingers(labels[k])
        if not fingers:
            continue
        pose = pin.SE3(rotation[k], position[k])
        tips = hand.fingertip_positions(q[k])
        uv = []
        for i in fingers:
            local = (i, *np.round(pose.actInv(tips[i - 1]), 9))
            if local not in fitted_of:
                fitted_of[local] = obj.point_to_fitted(tips[i - 1], pose, seeds.get(i))
            fitted = fitted_of[local]
            seeds[i] = (float(fitted[0]), float(fitted[1]))
            uv.append(fitted[:2])
        points, inward, tangents = obj.contact_frames(np.array(uv), pose)
        key = (labels[k], *np.round(points, 9).ravel(), *np.round(position[k], 9), *np.round(rotation[k], 9).ravel())
        bounds = setup.torque_bounds(q[k], fingers, points)
        if key not in cache:
            center = obj.center_of_mass_at(pose)
            cache[key] = _forces(
                points, inward, tangents, center, weight, spec, cone_fraction, (min_force, max_force), bounds
            )
        f, squeeze = cache[key]
        if squeeze:
            squeezed.append(k)
        for c, i in enumerate(fingers):
            forces[k, i - 1] = f[c]
            normals[k, i - 1] = rotation[k].T @ inward[c]
            tau = bounds.maps[c] @ f[c]
            torques[k, list(hand.finger(i).q_indices)] += tau
    return PlannedForces(forces, normals, torques, tuple(squeezed))


def _forces(
    points: FloatArray,
    inward: FloatArray,
    tangents: FloatArray,
    center: FloatArray,
    weight: FloatArray,
    spec: Any,
    cone_fraction: float,
    force_range: tuple[float, float],
    bounds: Any,
) -> tuple[FloatArray, bool]:
    """Least-effort forces in the narrowest friction cone that holds; else the bound.

    The cones tried widen from ``cone_fraction`` of the friction coefficient to all of it
    in steps of an eighth of the difference, first every cone with the squeeze, then every
    cone without it: the forces keep as much friction in reserve as the grasp allows, since
    a contact whose force leans to the cone's edge slides at the smallest error (and a
    finger left unloaded slides at once). The weight acts at ``center`` (the centre of
    mass, palm frame).
    """
    min_force, max_force = force_range
    if len(points) >= 3:
        fractions = np.unique(np.linspace(min(cone_fraction, 1.0), 1.0, 9))
        for floor, fraction in itertools.product((min_force, 0.0), fractions):
            qp = shared_qp(len(points), float(fraction) * spec.mu, spec.facets, bounds.joints)
            sol = qp.solve(points, inward, weight, center, tangents, max_force, bounds, min_force=floor)
            if sol.feasible:
                return sol.forces, False
    bound = max_force if np.isfinite(max_force) else float(np.linalg.norm(weight))
    return bound * inward, True
