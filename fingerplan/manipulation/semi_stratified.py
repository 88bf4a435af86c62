"""Fitted semi-stratified manipulation (thesis Algorithm 8): large object steps, then relocations.

The object moves with the contacts held, by fitted stratified object flows (Algorithm 6's
object flows: translations, then fixed-axis rotations x, y, z), as far as it can: to a
snapshot taken before a fingertip would leave its quadrant (within ``snapshot_margin``),
before a finger could no longer hold its contact (out of reach, a joint at its limit, a
singular finger, a link within `SNAPSHOT_LINK_CLEARANCE` of the object), or at
``snapshot_max_step`` of rotation. Then the fingers relocate one at a time in free space
(each in its own higher stratum), along the options' relocation path, to the contact
rule's contacts at the snapshot's pose. Where the contacts allow it, the steps are much
larger than Algorithm 7's subsegments, and the fingers relocate less often. Its options are
[`SemiStratifiedOptions`][fingerplan.manipulation.settings.SemiStratifiedOptions].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import (
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.fitted_flows import stratified_phases
from fingerplan.manipulation.holding import stable_relocation_order
from fingerplan.manipulation.limits import Limits
from fingerplan.manipulation.pipeline import (
    Targets,
    backed_up,
    contact_targets,
    finish,
    prepare,
    subsegment_ends,
)
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import finger_phases
from fingerplan.manipulation.rollout import Rollout
from fingerplan.manipulation.settings import PlannerSettings, ResolvedSettings, SemiStratifiedOptions
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState, Subsegment
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import Phase
from fingerplan.model.contacts import stratum_name

__all__ = ["SNAPSHOT_LINK_CLEARANCE", "SemiStratifiedPlanner", "holdable", "snapshot_fraction", "snapshot_limits"]

#: Smallest link-object distance [m] at which a held contact still counts as holdable (times the length scale).
SNAPSHOT_LINK_CLEARANCE = 2e-3
#: Largest rotation [rad] / translation [m] between two poses checked along an object step.
_CHECK_ANGLE, _CHECK_SHIFT = math.radians(1.0), 0.005


def snapshot_limits(setup: ManipulationSetup, limits: Limits, options: SemiStratifiedOptions) -> Limits:
    """The limits a held grasp keeps until the snapshot: the quadrant margin and the link clearance of the options."""
    scale = setup.length_scale
    return limits.stricter(quadrant=options.margin(scale), link_object=SNAPSHOT_LINK_CLEARANCE * scale)


def holdable(
    setup: ManipulationSetup, limits: Limits, pose: pin.SE3, local: FloatArray, q: FloatArray
) -> tuple[FloatArray | None, int | None, str]:
    """The joints that hold the object-frame fingertips ``local`` at ``pose`` (warm-started at ``q``) within ``limits``.

    Returns:
        The joints (None if the contacts cannot be held), the finger to blame (None:
        none in particular) and why.
    """
    hand = setup.hand
    q = q.copy()
    for f, c in zip(hand.fingers, local):
        tip = pose.act(c)
        if not limits.quadrant.admits(f.index, tip[None])[0]:
            return (
                None,
                f.index,
                f"finger {f.index}'s contact comes within {limits.quadrant.margin:g} m of its quadrant's border",
            )
        idx = list(f.q_indices)
        try:
            q[idx] = hand.inverse_kinematics(f.index, tip, q_init=q[idx], check_limits=True).q
        except (UnreachableError, SingularConfigurationError, JointLimitError) as exc:
            return None, f.index, str(exc)
    state = GraspState(pose.rotation, pose.translation, np.zeros((hand.num_fingers, 3)), q)
    found = limits.check(state, kinds=("link_object",))
    if found:
        return None, found[0].finger, found[0].message
    return q, None, ""


def snapshot_fraction(
    setup: ManipulationSetup,
    task: ObjectTask,
    start: float,
    state: GraspState,
    settings: ResolvedSettings,
    options: SemiStratifiedOptions,
    sub: int,
    limits: Limits,
) -> tuple[float, int | None, str]:
    """Algorithm 8's snapshot: the furthest path parameter the object flows reach with the contacts of ``state`` held.

    Candidates are taken every degree (and 5 mm) of the task from ``start`` up to
    ``snapshot_max_step``; for each, the object flows from the state's pose to the
    candidate's pose are checked every degree (and 5 mm) with `holdable()` within the
    snapshot's limits (`snapshot_limits()`). The first candidate whose flows fail ends
    the search.

    Returns:
        The snapshot's path parameter (``start`` if not even the first candidate can be
        reached), the finger that stopped the search there and why (None and "" if nothing did).
    """
    step = min(
        options.snapshot_max_step / task.rotation_length if task.rotation_length > 0 else 1.0,
        settings.max_translation / task.translation_length if task.translation_length > 0 else 1.0,
    )
    limit = min(1.0, start + step)
    per = max(task.rotation_length / _CHECK_ANGLE, task.translation_length / _CHECK_SHIFT, 1.0)
    count = max(1, math.ceil((limit - start) * per - 1e-9))
    contacts = np.array(state.contacts)
    local = np.array([setup.surface.fitted_to_point(c) for c in contacts])
    best = start
    for frac in np.linspace(start, limit, count + 1)[1:]:
        r1, p1 = task.rotation_at(frac), task.position_at(frac)
        phases, _ = stratified_phases(setup, state, r1, p1, contacts, settings, sub)
        q = state.joints()
        for ph in phases:
            if ph.rotation is None or ph.position is None:
                raise InvalidInputError(f"subsegment {sub}: an object flow without a pose path", ph)
            turn = float(np.linalg.norm(pin.log3(ph.rotation(1.0) @ ph.rotation(0.0).T)))
            shift = float(np.linalg.norm(ph.position(1.0) - ph.position(0.0)))
            n = max(1, math.ceil(max(turn / _CHECK_ANGLE, shift / _CHECK_SHIFT)))
            for s in np.linspace(0.0, 1.0, n + 1)[1:]:
                held, finger, why = holdable(setup, limits, pin.SE3(ph.rotation(s), ph.position(s)), local, q)
                if held is None:
                    return best, finger, why
                q = held
        best = float(frac)
    return best, None, ""


class SemiStratifiedPlanner:
    """Algorithm 8 (see the module documentation), with its options."""

    name = "semi"
    title = "fitted semi-stratified (Algorithm 8)"

    def __init__(self, options: SemiStratifiedOptions | None = None) -> None:
        if options is not None and not isinstance(options, SemiStratifiedOptions):
            raise InvalidInputError(f"options must be SemiStratifiedOptions, got {options!r}", options)
        self.options = options or SemiStratifiedOptions()

    def _snapshot_contacts(
        self,
        setup: ManipulationSetup,
        task: ObjectTask,
        settings: ResolvedSettings,
        rollout: Rollout,
        start: float,
        snapshot: float,
        sub: int,
        context: PlanningContext,
    ) -> tuple[float, Targets, list[Phase]]:
        """The snapshot's path parameter, the contact rule's contacts there and the object flows to it.

        The rule is asked from where the held contacts roll to on the way (a preview of the
        object flows). Held to the last degree, a finger may be unable to lift off (a joint
        at its limit): the snapshot is then moved back by halves, down to one ``max_step`` of
        rotation from ``start``, and the rule asked again.

        Raises:
            GraspUnreachableError: the rule has no contacts even there (the last refusal).
        """
        smallest = start + min(snapshot - start, subsegment_ends(task, settings)[1])
        frac = 1.0 if snapshot > 1.0 - 1e-12 else snapshot
        orders = None if settings.stable else [setup.finger_indices]
        state = rollout.state
        while True:
            r1, p1 = task.rotation_at(frac), task.position_at(frac)
            moved, _ = stratified_phases(setup, state, r1, p1, np.asarray(state.contacts), settings, sub)
            try:
                target = contact_targets(
                    setup,
                    task,
                    settings,
                    rollout.preview(moved),
                    end=frac,
                    subsegment=sub,
                    relocation=self.options.relocation,
                    context=context,
                    orders=orders,
                    axis_flows=True,
                    may_stay=True,
                )
                return frac, target, moved
            except GraspUnreachableError:
                if frac <= smallest + 1e-12:
                    raise
                frac = max(smallest, start + 0.5 * (frac - start))

    def _relocations(
        self, setup: ManipulationSetup, settings: ResolvedSettings, state: GraspState, targets: Targets, sub: int
    ) -> tuple[list[Phase], tuple[int, ...]]:
        """The fingers' relocations from the state's contacts to the targets at its pose, in a stable order.

        The fingers the rule let keep their contacts (``targets.staying``) do not relocate.
        """
        fingers, target = setup.finger_indices, targets.fitted
        movers = targets.relocating(fingers)
        rotation, position = np.asarray(state.rotation), np.asarray(state.position)
        order = (
            stable_relocation_order(
                setup, rotation, position, state.contacts, target, sub, clear=targets.clear, fingers=movers
            )
            if settings.stable
            else movers
        )
        phases: list[Phase] = []
        uvz = np.array(state.contacts)
        for i in order:
            others = stratum_name(f for f in fingers if f != i)
            phases.extend(
                finger_phases(
                    i,
                    uvz[i - 1, :2],
                    target[i - 1, :2],
                    setup.surface,
                    settings.path_params,
                    sub,
                    others,
                    self.options.relocation,
                )
            )
            uvz[i - 1] = target[i - 1]
        return phases, tuple(order)

    def plan(
        self,
        task: ObjectTask,
        setup: ManipulationSetup | None = None,
        settings: PlannerSettings | None = None,
        context: PlanningContext | None = None,
    ) -> ManipulationPlan:
        """Plan ``task``: a verified plan or a named error.

        Raises:
            GraspUnreachableError: no grasp under the contact rule at a snapshot (even backed
                off to ``max_step``), or a snapshot cannot advance (a finger cannot hold its
                contact even one degree further; the finger is named where one is to blame).
            DomainError, TransformError, VerificationError, PlanningTimeoutError: as for
                [`StratifiedPlanner.plan()`][fingerplan.manipulation.stratified_planner.StratifiedPlanner.plan].
            PathError: a relocation path cannot clear the object.
        """
        setup, resolved, ctx = prepare(task, setup, settings, context)
        limits = snapshot_limits(setup, setup.limits(resolved), self.options)

        def run(rollout: Rollout, start: GraspState) -> list[Subsegment]:
            return self._snapshots(setup, task, resolved, rollout, start, limits, ctx)

        rollout, done, start_by = backed_up(setup, task, resolved, ctx, run, self.options.relocation, axis_flows=True)
        return finish(self.title, setup, task, resolved, done, rollout, ctx, self.options_dict(), start_by=start_by)

    def _snapshots(
        self,
        setup: ManipulationSetup,
        task: ObjectTask,
        resolved: ResolvedSettings,
        rollout: Rollout,
        start: GraspState,
        limits: Limits,
        ctx: PlanningContext,
    ) -> list[Subsegment]:
        """The snapshots from ``start`` to the task's end."""
        done: list[Subsegment] = []
        state, frac, sub = start, 0.0, 0
        while frac < 1.0 - 1e-12:
            sub += 1
            nxt, finger, why = snapshot_fraction(setup, task, frac, state, resolved, self.options, sub, limits)
            if nxt <= frac:
                stuck = GraspUnreachableError(
                    finger, sub - 1, f"the contacts cannot be held while the object turns one degree further: {why}"
                )
                stuck.at = frac
                raise stuck
            nxt, target, moved = self._snapshot_contacts(setup, task, resolved, rollout, frac, nxt, sub, ctx)
            held = rollout.run(moved)  # the contacts roll while the object turns
            relocations, order = self._relocations(setup, resolved, held, target, sub)
            after = rollout.run(relocations)
            phases = tuple(moved + relocations)
            done.append(
                Subsegment(
                    index=sub,
                    start=frac,
                    end=nxt,
                    phases=phases,
                    before=state,
                    after=after,
                    order=order,
                    facts={"contacts_by": target.chosen_by},
                )
            )
            state, frac = after, nxt
        return done

    def options_dict(self) -> dict[str, Any]:
        """The planner's options as plain data."""
        return self.options.to_dict()
