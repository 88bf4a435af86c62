"""Fitted semi-stratified manipulation (thesis Algorithm 8): large object steps, then relocations.

The object moves with the contacts held, by fitted stratified object flows (Algorithm 6's
object flows: translations, then fixed-axis rotations x, y, z), as far as it can: to a
snapshot taken before a fingertip would leave its quadrant (within ``snapshot_margin``),
before a finger could no longer hold its contact (out of reach, a joint at its limit, a
singular finger, a link within 2 mm of the object), or at ``snapshot_max_step`` of
rotation. Then the fingers relocate one at a time in free space (each in its own higher
stratum), along the settings' relocation path, to the contact rule's contacts at the
snapshot's pose. Where the contacts allow it, the steps are much larger than Algorithm 7's
subsegments, and the fingers relocate less often.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import GraspUnreachableError, JointLimitError, SingularConfigurationError, UnreachableError
from fingerplan.manipulation.holding import stable_relocation_order
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_grasp, prepare, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import FingerPath, finger_phases
from fingerplan.manipulation.settings import PlannerSettings, RelocationOrder
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import stratified_phases
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import Phase
from fingerplan.model.contacts import stratum_name

__all__ = ["SNAPSHOT_LINK_CLEARANCE", "plan_semi_stratified", "snapshot_fraction"]

#: Smallest link-object distance [m] at which a held contact still counts as holdable (times the length scale).
SNAPSHOT_LINK_CLEARANCE = 2e-3
#: Largest rotation [rad] / translation [m] between two poses checked along an object step.
_CHECK_ANGLE, _CHECK_SHIFT = math.radians(1.0), 0.005


def _contacts_holdable(
    setup: ManipulationSetup, pose: pin.SE3, local: FloatArray, q: FloatArray, settings: PlannerSettings
) -> tuple[FloatArray | None, int | None, str]:
    """The joints that hold the object-frame contacts ``local`` at ``pose`` (warm-started at ``q``).

    Returns:
        The joints (None if the contacts cannot be held), the finger to blame and why.
    """
    hand = setup.hand
    q = q.copy()
    for f, c in zip(hand.fingers, local):
        tip = pose.act(c)
        qx, qy = f.quadrant or (0, 0)
        if f.quadrant is not None and min(tip[0] * qx, tip[1] * qy) < settings.snapshot_margin:
            return (
                None,
                f"finger {f.index}'s contact comes within {settings.snapshot_margin} m of its quadrant's border",
            )
        idx = list(f.q_indices)
        try:
            q[idx] = hand.inverse_kinematics(f.index, tip, q_init=q[idx], check_limits=True).q
        except (UnreachableError, SingularConfigurationError, JointLimitError) as exc:
            return None, f.index, str(exc)
    link, d = setup.link_clearance(q, pose)
    if d < SNAPSHOT_LINK_CLEARANCE * setup.length_scale:
        return None, setup.model.finger_of_geometry(link), f"link {link} comes within {d:.4f} m of the object"
    return q, None, ""


def snapshot_fraction(
    setup: ManipulationSetup,
    task: ObjectTask,
    start: float,
    r0: FloatArray,
    p0: FloatArray,
    contacts: FloatArray,
    q0: FloatArray,
    settings: PlannerSettings,
    sub: int,
) -> tuple[float, int | None, str]:
    """Algorithm 8's snapshot: the furthest path parameter the object flows reach with the contacts held.

    Candidates are taken every degree (and 5 mm) of the task from ``start`` up to
    ``snapshot_max_step``; for each, the object flows from ``(r0, p0)`` to the candidate's
    pose are checked every degree (and 5 mm) with `_contacts_holdable()`. The first
    candidate whose flows fail ends the search.

    Returns:
        The snapshot's path parameter (``start`` if not even the first candidate can be
        reached), the finger that stopped the search there and why (None and "" if nothing did).
    """
    step = min(
        settings.snapshot_max_step / task.rotation_length if task.rotation_length > 0 else 1.0,
        settings.max_translation / task.translation_length if task.translation_length > 0 else 1.0,
    )
    limit = min(1.0, start + step)
    per = max(task.rotation_length / _CHECK_ANGLE, task.translation_length / _CHECK_SHIFT, 1.0)
    count = max(1, math.ceil((limit - start) * per - 1e-9))
    local = np.array([setup.surface.fitted_to_point(c) for c in contacts])
    best = start
    for frac in np.linspace(start, limit, count + 1)[1:]:
        r1, p1 = task.rotation_at(frac), task.position_at(frac)
        phases, _, _ = stratified_phases(setup, r0, p0, contacts, r1, p1, contacts, settings, sub)
        q = q0
        for ph in phases:
            if ph.rotation is None or ph.position is None:  # pragma: no cover - object phases only
                continue
            turn = float(np.linalg.norm(pin.log3(ph.rotation(1.0) @ ph.rotation(0.0).T)))
            shift = float(np.linalg.norm(ph.position(1.0) - ph.position(0.0)))
            n = max(1, math.ceil(max(turn / _CHECK_ANGLE, shift / _CHECK_SHIFT)))
            for s in np.linspace(0.0, 1.0, n + 1)[1:]:
                held, finger, why = _contacts_holdable(
                    setup, pin.SE3(ph.rotation(s), ph.position(s)), local, q, settings
                )
                if held is None:
                    return best, finger, why
                q = held
        best = float(frac)
    return best, None, ""


def _snapshot_contacts(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: PlannerSettings,
    start: float,
    snapshot: float,
    sub: int,
    held: FloatArray,
    path: FingerPath,
    orders: list[tuple[int, ...]] | None,
) -> tuple[float, FloatArray]:
    """The snapshot's path parameter and the contact rule's contacts there, backing off toward ``start``.

    Held to the last degree, a finger may be unable to lift off (a joint at its limit): the
    snapshot is then moved back by halves, down to one ``max_step`` of rotation from
    ``start``, and the rule asked again.

    Raises:
        GraspUnreachableError: the rule has no contacts even there (the last refusal).
    """
    smallest = start + min(snapshot - start, subsegment_ends(task, settings)[1])
    frac = 1.0 if snapshot > 1.0 - 1e-12 else snapshot
    while True:
        try:
            target = contact_targets(setup, task, settings, frac, sub, path, held, orders, axis_flows=True)
            return frac, target
        except GraspUnreachableError:
            if frac <= smallest + 1e-12:
                raise
            frac = max(smallest, start + 0.5 * (frac - start))


def plan_semi_stratified(
    task: ObjectTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 8 (see the module documentation).

    Raises:
        GraspUnreachableError: no grasp under the contact rule at a snapshot (even backed
            off to ``max_step``), or a snapshot cannot advance (a finger cannot hold its
            contact even one degree further; the finger is named where one is to blame).
        DomainError, TransformError, VerificationError: as for
            [`plan_fitted_stratified()`][fingerplan.manipulation.stratified_planner.plan_fitted_stratified].
        PathError: a relocation path cannot clear the object.
    """
    setup, settings = prepare(task, setup, settings)
    path = settings.relocation_path
    uvz0, q0 = initial_grasp(setup, task, settings, path, axis_flows=True)
    phases: list[Phase] = []
    r, p, uvz, q = task.rotation0, task.position0, uvz0.copy(), q0
    fingers = setup.finger_indices
    stable = settings.relocation_order is RelocationOrder.STABLE
    frac, sub = 0.0, 0
    while frac < 1.0 - 1e-12:
        sub += 1
        nxt, finger, why = snapshot_fraction(setup, task, frac, r, p, uvz, q, settings, sub)
        if nxt <= frac:
            raise GraspUnreachableError(
                finger, sub - 1, f"the contacts cannot be held while the object turns one degree further: {why}"
            )
        nxt, target = _snapshot_contacts(
            setup, task, settings, frac, nxt, sub, uvz, path, None if stable else [fingers]
        )
        r1, p1 = task.rotation_at(nxt), task.position_at(nxt)
        ph, r, uvz = stratified_phases(setup, r, p, uvz, r1, p1, uvz, settings, sub)
        p = p1
        phases.extend(ph)
        order = stable_relocation_order(setup, r1, p1, uvz, target, sub) if stable else fingers
        for i in order:
            others = stratum_name(f for f in fingers if f != i)
            phases.extend(
                finger_phases(
                    i, uvz[i - 1, :2], target[i - 1, :2], setup.surface, settings.path_params, sub, others, path
                )
            )
            uvz[i - 1] = target[i - 1]
        pose = pin.SE3(r1, p1)
        q = q.copy()
        for f in setup.hand.fingers:
            point = pose.act(setup.surface.fitted_to_point(uvz[f.index - 1]))
            q[list(f.q_indices)] = setup.hand.inverse_kinematics(f.index, point).q
        frac = nxt
    return finish("fitted semi-stratified (Algorithm 8)", setup, task, settings, phases, uvz0, q0, sub)
