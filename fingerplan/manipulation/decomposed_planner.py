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
   end pose) are never chosen;
4. a path inside each stratum between its basis points: the object follows the task's own
   path (the prescribed motion itself), each free fingertip a relocation path of the
   options' choice above the surface, each group lasting as long as its flows do;
5. the moving-off flows of Algorithm 6 around each finger group (the lift and the landing
   of the relocation path).

Its options are [`DecomposedOptions`][fingerplan.manipulation.settings.DecomposedOptions].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.core.decomposed import Decomposition, best_strata_order
from fingerplan.core.flows import FlowSequence
from fingerplan.errors import GraspUnreachableError, InvalidInputError, PlanningError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.fitted_flows import fitted_flows
from fingerplan.manipulation.holding import relocations_hold
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_state, prepare, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import finger_phases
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
        state: GraspState,
        ends: tuple[float, float],
        j: int,
        context: PlanningContext,
    ) -> Subsegment:
        """Steps 1-5 for subsegment ``j`` between the path parameters ``ends``, from ``state``."""
        f0, f1 = ends
        r0, r1 = task.rotation_at(f0), task.rotation_at(f1)
        p0, p1 = task.position_at(f0), task.position_at(f1)
        bottom, everyone = setup.bottom, set(setup.finger_indices)
        path = self.options.relocation
        # Fingers may relocate before the object moves (at the start pose) or after it.
        target = contact_targets(
            setup,
            task,
            settings,
            state,
            end=f1,
            subsegment=j,
            relocation=path,
            context=context,
            relocation_poses=[(r0, p0)],
        )
        x0, plan = fitted_flows(setup, state, r1, p1, target, settings)
        on = FlowSequence(tuple(f for f in plan.flows if not f.moving_off and f.time > 0.0))
        x1, total = on.simulate(x0), on.total_time

        def desired(t: float) -> np.ndarray:
            return x0 + min(t / total, 1.0) * (x1 - x0) if total > 0 else x1

        def lifted(stratum: str) -> int:
            (finger,) = everyone - set(stratum_fingers(stratum))
            return finger

        known: dict[bytes, bool] = {}  # the grasps the orders share, each checked once

        def holds(order: tuple[str, ...]) -> bool:
            k = order.index(bottom) if bottom in order else len(order)
            before = [lifted(s) for s in order[:k]]
            after = [lifted(s) for s in order[k + 1 :]]
            return relocations_hold(setup, [(r0, p0, before), (r1, p1, after)], state.contacts, target, known=known)

        weights = self.options.cost_weights.diagonal(setup.hand.num_fingers)
        try:
            best, _, tried = best_strata_order(
                on, x0, desired, weights=weights, admissible=holds if settings.stable else None
            )
        except PlanningError as exc:
            raise GraspUnreachableError(
                None, j, f"no order of the strata keeps a stable three-finger grasp ({exc})"
            ) from exc
        phases, uvz = self._phases(setup, task, settings, state, best, target, ends, j)
        order = tuple(0 if s == bottom else lifted(s) for s in best.groups)
        costs = {" -> ".join(o): c for o, c in tried.items()}
        after = GraspState(r1, p1, uvz, state.q, state.touching)
        return Subsegment(
            index=j,
            start=f0,
            end=f1,
            phases=tuple(phases),
            before=state,
            after=after,
            order=order,
            facts={"strata_costs": costs},
        )

    def _phases(
        self,
        setup: ManipulationSetup,
        task: ObjectTask,
        settings: ResolvedSettings,
        state: GraspState,
        best: Decomposition,
        target: FloatArray,
        ends: tuple[float, float],
        j: int,
    ) -> tuple[list[Phase], FloatArray]:
        """Steps 4 and 5: the phases of each stratum group in ``best``'s order, and the contacts at their end."""
        f0, f1 = ends
        bottom, everyone = setup.bottom, set(setup.finger_indices)
        path = self.options.relocation
        phases: list[Phase] = []
        uvz = np.array(state.contacts)
        for stratum, flows in zip(best.groups, best.flows):
            if stratum == bottom:
                phases.append(
                    Phase(
                        PhaseKind.OBJECT,
                        bottom,
                        flows.total_time,
                        tuple(f.field.name for f in flows),
                        j,
                        rotation=along(task.rotation_at, f0, f1),
                        position=along(task.position_at, f0, f1),
                    )
                )
                continue
            (i,) = everyone - set(stratum_fingers(stratum))
            duration = flows.total_time + 2.0 * settings.lift_time
            phases.extend(
                finger_phases(
                    i,
                    uvz[i - 1, :2],
                    target[i - 1, :2],
                    setup.surface,
                    settings.path_params,
                    j,
                    stratum,
                    path,
                    duration,
                )
            )
            uvz[i - 1] = target[i - 1]
        return phases, uvz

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
        start = initial_state(setup, task, resolved, self.options.relocation)
        fr = subsegment_ends(task, resolved)
        done: list[Subsegment] = []
        state = start
        for j in range(1, len(fr)):
            sub = self._subsegment(setup, task, resolved, state, (fr[j - 1], fr[j]), j, ctx)
            done.append(sub)
            state = sub.after
        extra = {"strata_orders": [s.order for s in done], "strata_costs": [s.facts["strata_costs"] for s in done]}
        return finish(self.title, setup, task, resolved, done, start, ctx, self.options_dict(), extra)
