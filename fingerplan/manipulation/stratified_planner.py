"""Fitted stratified manipulation (thesis Algorithm 7): Algorithm 6 on the fitted system, subsegment by subsegment.

For every subsegment the stratified planner runs on the fitted system from the contacts
held now to the contacts at the subsegment's end
([`stratified_phases()`][fingerplan.manipulation.fitted_flows.stratified_phases]): one
fictitious input at a time, the object flows (translations, then the fixed-axis rotations
x, y, z) first, then for each finger, in the order of the BSS fields, lift, move along
``u``, then ``v`` at constant height, land. Its finger paths are those flows
([`ALGORITHM7_PATH`][fingerplan.manipulation.fitted_flows.ALGORITHM7_PATH]); it has no
options of its own. The held fingertips roll while the object turns
([`fingerplan.manipulation.rolling`][fingerplan.manipulation.rolling]), so the finger flows
start from where the contacts rolled to: Algorithm 6 again, from the rolled state (the
object flows then have nothing left to do).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.fitted_flows import ALGORITHM7_PATH, stratified_phases
from fingerplan.manipulation.holding import stable_relocation_order
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_state, prepare, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.rollout import Rollout
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import Subsegment
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import PhaseKind

__all__ = ["StratifiedPlanner"]


class StratifiedPlanner:
    """Algorithm 7 (see the module documentation)."""

    name = "stratified"
    title = "fitted stratified (Algorithm 7)"

    def options_dict(self) -> dict[str, Any]:
        """The planner's own options (none) as plain data."""
        return {}

    def plan(
        self,
        task: ObjectTask,
        setup: ManipulationSetup | None = None,
        settings: PlannerSettings | None = None,
        context: PlanningContext | None = None,
    ) -> ManipulationPlan:
        """Plan ``task``: a verified plan or a named error.

        Raises:
            GraspUnreachableError: no grasp under the contact rule at a subsegment end.
            DomainError: final contacts outside the surface chart (at a pole).
            TransformError: the joints cannot follow (reach, singularity, limits).
            VerificationError: the replay fails a check.
            PlanningTimeoutError: the context's time budget is spent.
            InvalidInputError: a regrasp that keeps fingers (`ObjectTask.keep`).
        """
        if task.keep:
            raise InvalidInputError(
                f"the stratified planner (Algorithm 7) lifts every finger each subsegment: it does not plan a "
                f"regrasp that keeps fingers {list(task.keep)}; the decomposed and semi-stratified planners do",
                task.keep,
            )
        setup, resolved, ctx = prepare(task, setup, settings, context)
        start, start_by = initial_state(setup, task, resolved, ALGORITHM7_PATH, axis_flows=True)
        rollout = Rollout(setup, resolved, start, ctx)
        fr = subsegment_ends(task, resolved)
        default = setup.finger_indices
        done: list[Subsegment] = []
        state = start
        for j in range(1, len(fr)):
            r1, p1 = task.rotation_at(fr[j]), task.position_at(fr[j])
            # Algorithm 6's object flows first (they are the same whatever the contacts); the
            # contacts roll meanwhile, so the contact rule is asked from where they rolled to,
            # and the finger flows are Algorithm 6 again from there (the object now still),
            # the fingers in the order of the BSS fields: 1, 2, ..., n, or (relocation order
            # STABLE) the BSS ordered so that every grasp holds.
            moving, _ = stratified_phases(setup, state, r1, p1, np.asarray(state.contacts), resolved, j)
            turn = [ph for ph in moving if ph.kind is PhaseKind.OBJECT]
            turned = rollout.run(turn)
            targets = contact_targets(
                setup,
                task,
                resolved,
                turned,
                end=fr[j],
                subsegment=j,
                relocation=ALGORITHM7_PATH,
                context=ctx,
                orders=None if resolved.stable else [default],
                axis_flows=True,
            )
            target = targets.fitted
            order = (
                stable_relocation_order(setup, r1, p1, turned.contacts, target, j, clear=targets.clear)
                if resolved.stable
                else default
            )
            relocations, _ = stratified_phases(setup, turned, r1, p1, target, resolved, j, order)
            after = rollout.run(relocations)
            phases = tuple(turn) + tuple(relocations)
            done.append(
                Subsegment(
                    index=j,
                    start=fr[j - 1],
                    end=fr[j],
                    phases=phases,
                    before=state,
                    after=after,
                    order=order,
                    facts={"contacts_by": targets.chosen_by},
                )
            )
            state = after
        return finish(self.title, setup, task, resolved, done, rollout, ctx, self.options_dict(), start_by=start_by)
