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
from fingerplan.errors import JointLimitError, PlanningError, SingularConfigurationError, UnreachableError
from fingerplan.manipulation.holding import stable_relocation_order
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_grasp
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import finger_phases
from fingerplan.manipulation.settings import PlannerSettings, RelocationOrder
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import stratified_phases
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import Phase
from fingerplan.model.contacts import stratum_name

__all__ = ["SNAPSHOT_LINK_CLEARANCE", "plan_semi_stratified", "snapshot_fraction"]

#: Smallest link-object distance [m] at which a held contact still counts as holdable.
SNAPSHOT_LINK_CLEARANCE = 2e-3
#: Largest rotation [rad] / translation [m] between two poses checked along an object step.
_CHECK_ANGLE, _CHECK_SHIFT = math.radians(1.0), 0.005


def _contacts_holdable(
    setup: ManipulationSetup, pose: pin.SE3, local: FloatArray, q: FloatArray, settings: PlannerSettings
) -> FloatArray | None:
    """The joints that hold the object-frame contacts ``local`` at ``pose`` (warm-started at ``q``), or None."""
    hand = setup.hand
    q = q.copy()
    for f, c in zip(hand.fingers, local):
        tip = pose.act(c)
        qx, qy = f.quadrant or (0, 0)
        if f.quadrant is not None and min(tip[0] * qx, tip[1] * qy) < settings.snapshot_margin:
            return None
        idx = list(f.q_indices)
        try:
            q[idx] = hand.inverse_kinematics(f.index, tip, q_init=q[idx], check_limits=True).q
        except (UnreachableError, SingularConfigurationError, JointLimitError):
            return None
    if setup.link_clearance(q, pose)[1] < SNAPSHOT_LINK_CLEARANCE:
        return None
    return q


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
) -> float:
    """Algorithm 8's snapshot: the furthest path parameter the object flows reach with the contacts held.

    Candidates are taken every degree (and 5 mm) of the task from ``start`` up to
    ``snapshot_max_step``; for each, the object flows from ``(r0, p0)`` to the candidate's
    pose are checked every degree (and 5 mm) with :func:`_contacts_holdable`. The first
    candidate whose flows fail ends the search.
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
                held = _contacts_holdable(setup, pin.SE3(ph.rotation(s), ph.position(s)), local, q, settings)
                if held is None:
                    return best
                q = held
        best = float(frac)
    return best


def plan_semi_stratified(
    task: ObjectTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 8 (see the module documentation).

    Raises:
        GraspUnreachableError, DomainError, TransformError, VerificationError: as for
            :func:`~fingerplan.manipulation.stratified_planner.plan_fitted_stratified`.
        PathError: a relocation path cannot clear the object.
        PlanningError: a snapshot cannot advance (a finger cannot hold its contact even
            one degree further).
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    path = settings.relocation_path
    uvz0, q0 = initial_grasp(setup, task, settings, path)
    phases: list[Phase] = []
    r, p, uvz, q = task.rotation0, task.position0, uvz0.copy(), q0
    fingers = setup.finger_indices
    stable = settings.relocation_order is RelocationOrder.STABLE
    frac, sub = 0.0, 0
    while frac < 1.0 - 1e-12:
        sub += 1
        nxt = snapshot_fraction(setup, task, frac, r, p, uvz, q, settings, sub)
        if nxt <= frac:
            raise PlanningError(
                f"subsegment {sub}: the contacts cannot be held one degree further (a fingertip at its quadrant "
                "border, a joint at its limit or a link against the object); no snapshot can advance"
            )
        if nxt > 1.0 - 1e-12:
            nxt = 1.0
        r1, p1 = task.rotation_at(nxt), task.position_at(nxt)
        ph, r, uvz = stratified_phases(setup, r, p, uvz, r1, p1, uvz, settings, sub)
        p = p1
        phases.extend(ph)
        target = contact_targets(setup, task, settings, nxt, sub, path, uvz, None if stable else [fingers])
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
            q[list(f.q_indices)] = setup.hand.inverse_kinematics(f.index, point, branch="down").q
        frac = nxt
    return finish("fitted semi-stratified (Algorithm 8)", setup, task, settings, phases, uvz0, q0, sub)
