r"""Fitted manipulation with decomposed path planning (thesis Algorithm 9).

For every subsegment, as the thesis' steps say:

1. Algorithm 6 on the fitted system ([`fitted_flows()`][fingerplan.manipulation.fitted_flows.fitted_flows])
   from the contacts held now to the contact rule's contacts at the subsegment's end. The
   fitted fields are constant and commute, so the plan in the form (4.31) for any
   permutation of the strata is the same flows regrouped;
2. the basis points of every permutation, and
3. the permutation of least cost (4.30)-(4.32), both by
   [`best_strata_order()`][fingerplan.core.decomposed.best_strata_order]: the weighted distance
   ([`CostWeights`][fingerplan.manipulation.settings.CostWeights]) of each basis point from the
   desired trajectory, the straight line in fitted coordinates from start to goal, at the
   time the flows reach it. With ``relocation_order`` STABLE, orders whose grasps would not
   hold (fingers before the object group relocate at the start pose, the others at the
   end pose) are never chosen. With rolling fingertips (the default) the object's group
   comes first, the fingers relocating after it from where their contacts rolled to: a
   finger that landed before it would roll away from the contact the rule chose and checked
   (the fixed-centre model, ``rolling`` False, keeps the thesis' freedom of any order);
4. a path inside each stratum between its basis points: the object follows the task's own
   path (the prescribed motion itself), each free fingertip a relocation path of the
   options' choice above the surface, each group lasting as long as its flows do;
5. the moving-off flows of Algorithm 6 around each finger group (the lift and the landing
   of the relocation path).

Its options are [`DecomposedOptions`][fingerplan.manipulation.settings.DecomposedOptions].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.core.decomposed import Decomposition, best_strata_order
from fingerplan.core.flows import FlowSequence
from fingerplan.errors import GraspUnreachableError, InvalidInputError, PlanningError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.fitted import rotation_angles
from fingerplan.manipulation.fitted_flows import fitted_flows
from fingerplan.manipulation.holding import relocations_hold
from fingerplan.manipulation.pipeline import (
    backed_up,
    contact_targets,
    finish,
    prepare,
    subsegment_ends,
)
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import finger_phases
from fingerplan.manipulation.rollout import Rollout
from fingerplan.manipulation.settings import DecomposedOptions, PlannerSettings, ResolvedSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState, Subsegment
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import Phase, PhaseKind, along
from fingerplan.model.contacts import stratum_fingers

__all__ = ["DecomposedPlanner"]


class DecomposedPlanner:
    """Algorithm 9 (see the module documentation), with its options.

    The plan's ``extra["strata_orders"]`` holds each subsegment's chosen order (0 for the
    object's group, ``i`` for finger ``i``'s stratum) and ``extra["strata_costs"]`` the
    cost (4.30) of every order tried.
    """

    name = "decomposed"
    title = "fitted decomposed (Algorithm 9)"

    def __init__(self, options: DecomposedOptions | None = None) -> None:
        if options is not None and not isinstance(options, DecomposedOptions):
            raise InvalidInputError(f"options must be DecomposedOptions, got {options!r}", options)
        self.options = options or DecomposedOptions()

    def options_dict(self) -> dict[str, Any]:
        """The planner's options as plain data."""
        return self.options.to_dict()

    def _subsegment(
        self,
        setup: ManipulationSetup,
        task: ObjectTask,
        settings: ResolvedSettings,
        rollout: Rollout,
        ends: tuple[float, float],
        j: int,
        context: PlanningContext,
    ) -> Subsegment:
        """Steps 1-5 for subsegment ``j`` between the path parameters ``ends``, from where ``rollout`` stands.

        The held contacts roll while the object moves; where they roll to (a preview of the
        object's path) is where the contact rule is asked from and where the fingers start,
        all of them after the object's group (with the fixed-centre model, ``rolling``
        False, any order, as the thesis has it).
        """
        state = rollout.state
        f0, f1 = ends
        r0, p0 = task.rotation_at(f0), task.position_at(f0)
        r1, p1 = task.rotation_at(f1), task.position_at(f1)
        sweep = float(np.sum(np.abs(rotation_angles(r1 @ r0.T))) + np.sum(np.abs(p1 - p0)))
        turn = self._object_phase(task, sweep, ("path",), setup.bottom, ends, j)
        rolled = rollout.preview(turn) if turn else state
        # Fingers may relocate before the object moves (at the start pose) or after it.
        targets = contact_targets(
            setup,
            task,
            settings,
            rolled,
            end=f1,
            subsegment=j,
            relocation=self.options.relocation,
            context=context,
            relocation_poses=[] if settings.rolling else [(r0, p0)],
            may_stay=True,
        )
        target, chosen_by = targets.fitted, targets.chosen_by
        # The fingers' flows run from where their contacts will have rolled to (rolling
        # fingertips relocate after the object's group), the object's from its pose now.
        moved_from = GraspState(state.rotation, state.position, rolled.contacts, state.q) if settings.rolling else state
        if targets.staying:  # a finger keeping its contact has no flows (its target is where it starts from)
            target = np.array(target)
            kept = [f - 1 for f in targets.staying]
            target[kept] = np.asarray(moved_from.contacts)[kept]
        x0, plan = fitted_flows(setup, moved_from, r1, p1, target, settings)
        on = FlowSequence(tuple(f for f in plan.flows if not f.moving_off and f.time > 0.0))
        best, tried = self._best_order(setup, settings, on, x0, (state, rolled), target, ends, j, targets.clear)
        phases, after = self._phases(setup, task, settings, rollout, best, target, ends, j)
        order = tuple(0 if g == setup.bottom else self._lifted(setup, g) for g in best.groups)
        return Subsegment(
            index=j,
            start=f0,
            end=f1,
            phases=tuple(phases),
            before=state,
            after=after,
            order=order,
            facts={"strata_costs": {" -> ".join(o): c for o, c in tried.items()}, "contacts_by": chosen_by},
        )

    @staticmethod
    def _lifted(setup: ManipulationSetup, stratum: str) -> int:
        """The finger that is off the object in ``stratum``."""
        (finger,) = set(setup.finger_indices) - set(stratum_fingers(stratum))
        return finger

    def _best_order(
        self,
        setup: ManipulationSetup,
        settings: ResolvedSettings,
        on: FlowSequence,
        x0: FloatArray,
        states: tuple[GraspState, GraspState],
        target: FloatArray,
        ends: tuple[float, float],
        j: int,
        clear: Callable[[tuple[int, ...]], bool] | None = None,
    ) -> tuple[Decomposition, dict[tuple[str, ...], float]]:
        """Steps 2 and 3: the strata order of least cost among those whose grasps hold (``states``: now, rolled).

        Raises:
            GraspUnreachableError: no admissible order.
        """
        state, rolled = states
        bottom = setup.bottom
        x1, total = on.simulate(x0), on.total_time
        r0, r1 = np.asarray(state.rotation), np.asarray(rolled.rotation)
        p0, p1 = np.asarray(state.position), np.asarray(rolled.position)
        known: dict[bytes, bool] = {}  # the grasps the orders share, each checked once
        # Rolling fingertips: the object's group comes first, since a finger that landed
        # before it would roll away from the contact the rule chose and checked (and, in the
        # task's last subsegment, from where the task ends).
        first = settings.rolling

        def desired(t: float) -> np.ndarray:
            return x0 + min(t / total, 1.0) * (x1 - x0) if total > 0 else x1

        blocked: list[tuple[str, ...]] = []  # the orders whose fingers' links meet on the way

        def admissible(order: tuple[str, ...]) -> bool:
            k = order.index(bottom) if bottom in order else len(order)
            if first and k > 0 and bottom in order:
                return False
            before = [self._lifted(setup, g) for g in order[:k]]
            after = [self._lifted(setup, g) for g in order[k + 1 :]]
            if clear is not None and not clear(tuple(before + after)):
                blocked.append(order)
                return False
            if not settings.stable:
                return True
            if not relocations_hold(setup, [(r0, p0, before)], state.contacts, target, known=known):
                return False
            mid = np.array(rolled.contacts)
            mid[[i - 1 for i in before]] = target[[i - 1 for i in before]]
            return relocations_hold(setup, [(r1, p1, after)], mid, target, known=known)

        weights = self.options.cost_weights.diagonal(setup.hand.num_fingers)
        try:
            best, _, tried = best_strata_order(on, x0, desired, weights=weights, admissible=admissible)
        except PlanningError as exc:
            links = f"; {len(blocked)} orders had a finger's links meet another's on the way" if blocked else ""
            raise GraspUnreachableError(
                None, j, f"no order of the strata keeps a stable three-finger grasp ({exc}{links})"
            ) from exc
        return best, tried

    @staticmethod
    def _object_phase(
        task: ObjectTask, duration: float, inputs: tuple[str, ...], bottom: str, ends: tuple[float, float], j: int
    ) -> list[Phase]:
        """The object's group of subsegment ``j``: the task's own path between ``ends``, lasting ``duration``."""
        if duration <= 0.0:
            return []
        f0, f1 = ends
        return [
            Phase(
                PhaseKind.OBJECT,
                bottom,
                duration,
                inputs,
                j,
                rotation=along(task.rotation_at, f0, f1),
                position=along(task.position_at, f0, f1),
            )
        ]

    def _phases(
        self,
        setup: ManipulationSetup,
        task: ObjectTask,
        settings: ResolvedSettings,
        rollout: Rollout,
        best: Decomposition,
        target: FloatArray,
        ends: tuple[float, float],
        j: int,
    ) -> tuple[list[Phase], GraspState]:
        """Steps 4 and 5: each stratum group in ``best``'s order, rolled out; its phases and the state at the end.

        A finger relocating after the object's group starts where its contact rolled to.
        """
        bottom = setup.bottom
        path = self.options.relocation
        phases: list[Phase] = []
        state = rollout.state
        for stratum, flows in zip(best.groups, best.flows):
            if stratum == bottom:
                inputs = tuple(f.field.name for f in flows)
                group = self._object_phase(task, flows.total_time, inputs, bottom, ends, j)
                state = rollout.run(group)
                phases.extend(group)
                continue
            i = self._lifted(setup, stratum)
            duration = flows.total_time + 2.0 * settings.lift_time
            group = finger_phases(
                i,
                np.asarray(state.contacts)[i - 1, :2],
                target[i - 1, :2],
                setup.surface,
                settings.path_params,
                j,
                stratum,
                path,
                duration,
            )
            state = rollout.run(group)
            phases.extend(group)
        return phases, state

    def plan(
        self,
        task: ObjectTask,
        setup: ManipulationSetup | None = None,
        settings: PlannerSettings | None = None,
        context: PlanningContext | None = None,
    ) -> ManipulationPlan:
        """Plan ``task``; its path is followed exactly in the object phases.

        Raises:
            PathError: a fingertip path that does not join its contacts or comes too close
                to the object (finger and subsegment named).
            GraspUnreachableError: no grasp at a subsegment end, or no strata order keeps a
                stable grasp (the subsegment is named).
            DomainError, TransformError, VerificationError, PlanningTimeoutError: as for
                [`StratifiedPlanner.plan()`][fingerplan.manipulation.stratified_planner.StratifiedPlanner.plan].
        """
        setup, resolved, ctx = prepare(task, setup, settings, context)
        fr = subsegment_ends(task, resolved)

        def run(rollout: Rollout, start: GraspState) -> list[Subsegment]:
            return [
                self._subsegment(setup, task, resolved, rollout, (fr[j - 1], fr[j]), j, ctx) for j in range(1, len(fr))
            ]

        rollout, done, start_by = backed_up(setup, task, resolved, ctx, run, self.options.relocation)
        extra = {"strata_orders": [s.order for s in done], "strata_costs": [s.facts["strata_costs"] for s in done]}
        return finish(self.title, setup, task, resolved, done, rollout, ctx, self.options_dict(), extra, start_by)
