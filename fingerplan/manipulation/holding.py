"""Do the contacts hold the object while fingers relocate one at a time?

A relocation leaves three (of four) fingers holding the object; these checks ask the
friction-cone force model ([`check_grasp()`][fingerplan.model.closure.check_grasp]) whether those
contacts do what the set-up's [`StabilitySpec`][fingerplan.model.stability.StabilitySpec] asks:
hold the weight and resist the stated disturbance, every contact force within its bound
and, where the fingers' joints are known, every joint torque within its effort limit:

* `grasp_check()` and `grasp_holds()`: one grasp at one pose;
* `relocations_hold()`: every grasp while fingers move from old to new contacts in a
  given order, at given poses;
* `stable_relocation_order()`: the first order of the fingers for which they all hold;
* `why_not_held()`: what a grasp that does not hold lacks, and the friction it would need
  (`friction_needed()`; for a whole grasp's subsets of all fingers but one, `subsets_friction()`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_rotation, as_vector
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.closure import GraspCheck, check_grasp, grasp_resists
from fingerplan.model.stability import StabilitySpec

__all__ = [
    "friction_advice",
    "friction_needed",
    "grasp_check",
    "grasp_holds",
    "relocations_hold",
    "stable_relocation_order",
    "subsets_friction",
    "why_not_held",
]


def grasp_check(
    setup: ManipulationSetup,
    pose: pin.SE3,
    fitted: Any,
    stability: StabilitySpec | None = None,
    q: Any | None = None,
    fingers: Sequence[int] | None = None,
) -> GraspCheck:
    """How the fitted contacts ``(k, 2 or 3)`` hold the object at ``pose``.

    Args:
        setup: The hand and object.
        pose: The object pose.
        fitted: The contacts' fitted coordinates.
        stability: What the grasp must do (default: the set-up's; its defaults are filled in).
        q: The hand's joints: with them the joint torques are bounded too.
        fingers: The fingers of the contacts (default 1, 2, ..., k).
    """
    return check_grasp(*_grasp_problem(setup, pose, fitted, stability, q, fingers))


def grasp_holds(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    fitted: Any,
    stability: StabilitySpec | None = None,
    q: Any | None = None,
    fingers: Sequence[int] | None = None,
) -> bool:
    """Do these fitted contacts ``(k, 2 or 3)`` hold the object at the pose (`grasp_check()`'s ``holds``)?

    Decided by [`grasp_resists()`][fingerplan.model.closure.grasp_resists] (the same definition,
    faster); ``q`` and ``fingers`` as for `grasp_check()`.
    """
    pose = pin.SE3(as_rotation("rotation", rotation), as_vector("position", position, 3))
    return grasp_resists(*_grasp_problem(setup, pose, fitted, stability, q, fingers))


def _grasp_problem(
    setup: ManipulationSetup,
    pose: pin.SE3,
    fitted: Any,
    stability: StabilitySpec | None,
    q: Any | None,
    fingers: Sequence[int] | None,
) -> tuple[Any, ...]:
    """The arguments of the stability checks: points, normals, resolved spec, centre, tangents, torques."""
    spec = setup.stability if stability is None else setup.resolve_stability(stability)
    points, normals, tangents = setup.obj.contact_frames(fitted, pose)
    torques = None
    if q is not None:
        who = list(fingers) if fingers is not None else list(range(1, len(points) + 1))
        torques = setup.torque_bounds(q, who, points)
    return points, normals, spec, setup.obj.center_of_mass_at(pose), tangents, torques


def relocations_hold(
    setup: ManipulationSetup,
    groups: Sequence[tuple[Any, Any, Sequence[int]]],
    old: Any,
    new: Any,
    stability: StabilitySpec | None = None,
    known: dict[bytes, bool] | None = None,
) -> bool:
    """Do the grasps hold while fingers move from ``old`` to ``new`` contacts one at a time?

    ``groups`` lists ``(rotation, position, fingers)``: at each object pose the named
    fingers relocate in that order. The full grasp at each pose and every grasp during a
    relocation (moved fingers at ``new``, the others at ``old``) must hold the weight.
    ``known`` remembers the answer for each grasp (pose and holding contacts) across calls
    that try other orders of the same relocations with the same ``stability``: most of
    their grasps are the same.
    """
    fingers_all = setup.finger_indices
    state = np.asarray(old, dtype=float)[:, :2].copy()
    target = np.asarray(new, dtype=float)[:, :2]
    known = {} if known is None else known

    def holds(rotation: Any, position: Any, contacts: FloatArray) -> bool:
        key = np.concatenate([np.ravel(rotation), np.ravel(position), contacts.ravel()]).tobytes()
        if key not in known:
            known[key] = grasp_holds(setup, rotation, position, contacts, stability)
        return known[key]

    for rotation, position, fingers in groups:
        if not holds(rotation, position, state):
            return False
        for f in fingers:
            holding = [g - 1 for g in fingers_all if g != f]
            if not holds(rotation, position, state[holding]):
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
    clear: Callable[[tuple[int, ...]], bool] | None = None,
    fingers: Sequence[int] | None = None,
) -> tuple[int, ...]:
    """The first order (1-based fingers) in which relocating one finger at a time keeps a stable grasp.

    While finger ``k`` moves, the fingers before it in the order hold at their ``new``
    contacts and the ones after it at their ``old`` contacts; those must hold the
    object's weight (`relocations_hold()`). ``orders`` are tried in turn (default:
    1, 2, ..., n first, then every other permutation). ``clear``, where given (a contact
    rule's `Grasp.relocations_clear`), must pass the order too: the fingers' links clear of
    each other while they relocate in it. ``fingers`` are the ones that relocate (default:
    all; the others keep their contacts throughout, `Grasp.staying`); ``orders`` are then
    taken with the others left out, and one that leaves out a finger that moves is not taken.

    Raises:
        GraspUnreachableError: no order keeps every grasp stable (and, with ``clear``, the
            links clear).
    """
    moving = tuple(setup.finger_indices if fingers is None else fingers)
    if orders is None:
        candidates = list(itertools.permutations(moving))
    else:
        taken = dict.fromkeys(tuple(f for f in c if f in moving) for c in orders)
        candidates = [c for c in taken if sorted(c) == sorted(moving)]  # each relocates every finger that moves
    known: dict[bytes, bool] = {}
    held_any = False
    for order in candidates:
        if relocations_hold(setup, [(rotation, position, order)], old, new, stability, known):
            held_any = True
            if clear is None or clear(order):
                return tuple(int(f) for f in order)
    why = (
        "keeps the fingers' links clear of each other (every order that holds has a finger meet another on its way)"
        if held_any
        else "keeps a stable three-finger grasp"
    )
    raise GraspUnreachableError(None, subsegment, f"no order of relocating the fingers one at a time {why}")


def why_not_held(
    setup: ManipulationSetup,
    pose: pin.SE3,
    fitted: Any,
    q: Any | None = None,
    fingers: Sequence[int] | None = None,
    friction: bool = True,
) -> str:
    """What the grasp lacks (its margin against the 1 needed, the check's reason) and the friction it would need.

    The friction (`friction_needed()`; left out without ``friction``) is the smallest
    ``mu`` (to 0.01, up to 2) at which these contacts hold, the rest of the set-up's
    stability spec kept; past 2, the force and torque bounds are named instead.
    """
    check = grasp_check(setup, pose, fitted, None, q, fingers)
    if check.holds:
        return "it holds"
    if check.margin <= -0.5:  # the sentinel -1: not even the weight, no margin to speak of
        text = check.reason
    else:
        text = f"its force-closure margin is {max(check.margin, 0.0):.2f} of the 1 needed ({check.reason})"
    if not friction:
        return text
    return text + friction_advice(friction_needed(setup, pose, fitted, q, fingers), "these contacts hold")


def friction_advice(mu: float | None, what: str) -> str:
    """``"; <what> from mu 0.34 (--mu)"``, or, without a friction (None), that the bounds stop it."""
    if mu is None:
        return "; not even mu 2 holds it: the force bound or the joint torques stop it (--max-force)"
    return f"; {what} from mu {mu:.2f} (--mu)"


def friction_needed(
    setup: ManipulationSetup, pose: pin.SE3, fitted: Any, q: Any | None = None, fingers: Sequence[int] | None = None
) -> float | None:
    """The smallest friction (to 0.005, from the set-up's own) at which these contacts hold; None if not even mu 2."""
    spec = setup.stability
    if grasp_holds(setup, pose.rotation, pose.translation, fitted, spec, q, fingers):
        return float(spec.mu)
    if not grasp_holds(setup, pose.rotation, pose.translation, fitted, replace(spec, mu=2.0), q, fingers):
        return None
    low, high = spec.mu, 2.0
    while high - low > 0.005:
        mid = 0.5 * (low + high)
        holds = grasp_holds(setup, pose.rotation, pose.translation, fitted, replace(spec, mu=mid), q, fingers)
        low, high = (low, mid) if holds else (mid, high)
    return float(high)


def subsets_friction(setup: ManipulationSetup, pose: pin.SE3, contacts_uv: Any, q: Any) -> float | None:
    """The friction at which every subset of all fingers but one holds (what contact selection asks); None past mu 2.

    ``contacts_uv`` has a fitted contact a finger, ``(F, 2)``; ``q`` the hand's joints there.
    """
    uv = np.asarray(contacts_uv, dtype=float)
    n = len(uv)
    needed = 0.0
    for subset in itertools.combinations(range(n), n - 1):
        fitted = np.column_stack([uv[list(subset)], np.zeros(n - 1)])
        mu = friction_needed(setup, pose, fitted, q, [i + 1 for i in subset])
        if mu is None:
            return None
        needed = max(needed, mu)
    return needed
