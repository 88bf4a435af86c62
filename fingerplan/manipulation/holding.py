"""Do the contacts hold the object while fingers relocate one at a time?

A relocation leaves three (of four) fingers holding the object; these checks ask the
friction-cone force model (:class:`~fingerplan.model.stability.ContactForceQP`) whether
those contacts balance the object's weight:

* :func:`grasp_holds`: one grasp at one pose;
* :func:`relocations_hold`: every grasp while fingers move from old to new contacts in a
  given order, at given poses;
* :func:`stable_relocation_order`: the first order of the fingers for which they all hold.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import as_rotation, as_vector
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.stability import StabilitySpec, shared_qp

__all__ = ["grasp_holds", "relocations_hold", "stable_relocation_order"]


def grasp_holds(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    fitted: Any,
    stability: StabilitySpec | None = None,
) -> bool:
    """Do these fitted contacts ``(k, 2 or 3)`` hold the object's weight at the pose (friction cones)?

    ``stability`` (default: the set-up's) gives the mass, friction and gravity.
    """
    spec = stability or setup.stability
    pose = pin.SE3(as_rotation("rotation", rotation), as_vector("position", position, 3))
    points, normals, tangents = setup.obj.contact_frames(fitted, pose)
    qp = shared_qp(len(points), spec.mu, spec.facets)
    return qp.solve(points, normals, spec.weight(), center=pose.translation, tangents=tangents).feasible


def relocations_hold(
    setup: ManipulationSetup,
    groups: Sequence[tuple[Any, Any, Sequence[int]]],
    old: Any,
    new: Any,
    stability: StabilitySpec | None = None,
) -> bool:
    """Do the grasps hold while fingers move from ``old`` to ``new`` contacts one at a time?

    ``groups`` lists ``(rotation, position, fingers)``: at each object pose the named
    fingers relocate in that order. The full grasp at each pose and every grasp during a
    relocation (moved fingers at ``new``, the others at ``old``) must hold the weight.
    """
    fingers_all = setup.finger_indices
    state = np.asarray(old, dtype=float)[:, :2].copy()
    target = np.asarray(new, dtype=float)[:, :2]
    for rotation, position, fingers in groups:
        if not grasp_holds(setup, rotation, position, state, stability):
            return False
        for f in fingers:
            holding = [g - 1 for g in fingers_all if g != f]
            if not grasp_holds(setup, rotation, position, state[holding], stability):
                return False
            state[f - 1] = target[f - 1]
    return True


def stable_relocation_order(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    old: Any,
    new: Any,
    subsegment: int,
    stability: StabilitySpec | None = None,
    orders: Sequence[Sequence[int]] | None = None,
) -> tuple[int, ...]:
    """The first order (1-based fingers) in which relocating one finger at a time keeps a stable grasp.

    While finger ``k`` moves, the fingers before it in the order hold at their ``new``
    contacts and the ones after it at their ``old`` contacts; those must hold the
    object's weight (:func:`relocations_hold`). ``orders`` are tried in turn (default:
    1, 2, ..., n first, then every other permutation).

    Raises:
        GraspUnreachableError: no order keeps every grasp stable.
    """
    fingers = setup.finger_indices
    candidates = [tuple(c) for c in orders] if orders is not None else list(itertools.permutations(fingers))
    for order in candidates:
        if relocations_hold(setup, [(rotation, position, order)], old, new, stability):
            return tuple(int(f) for f in order)
    raise GraspUnreachableError(
        None, subsegment, "no order of relocating the fingers one at a time keeps a stable three-finger grasp"
    )
