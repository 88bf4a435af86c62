r"""Fitted manipulation with decomposed path planning (thesis Algorithm 9).

For every subsegment, as the thesis' steps say:

1. Algorithm 6 on the fitted system ([`fitted_flows()`][fingerplan.manipulation.stratified_planner.fitted_flows])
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
   caller's choice above the surface, each group lasting as long as its flows do;
5. the moving-off flows of Algorithm 6 around each finger group (the lift and the landing
   of the relocation path).
"""

from __future__ import annotations

import numpy as np

from fingerplan.core.decomposed import best_strata_order
from fingerplan.core.flows import FlowSequence
from fingerplan.errors import GraspUnreachableError, PlanningError
from fingerplan.manipulation.holding import relocations_hold
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_grasp, prepare, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import FingerPath, finger_phases
from fingerplan.manipulation.settings import PlannerSettings, RelocationOrder
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import fitted_flows
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import Phase, PhaseKind, along
from fingerplan.model.contacts import stratum_fingers

__all__ = ["plan_decomposed"]


def plan_decomposed(
    task: ObjectTask,
    setup: ManipulationSetup | None = None,
    settings: PlannerSettings | None = None,
    finger_path: FingerPath | None = None,
) -> ManipulationPlan:
    """Algorithm 9 (see the module documentation).

    Args:
        task: The object task; its path is followed exactly in the object phases.
        setup: Hand and object.
        settings: Planner settings.
        finger_path: The free fingertip path between two contacts, a
            `FingerPath`
            ``(surface, a_uv, b_uv, params) -> [(kind, duration, s -> point), ...]`` in the
            object frame (default: ``settings.relocation``). Its durations give each
            piece's share of the group's time.

    Returns:
        The verified plan; ``extra["strata_orders"]`` holds each subsegment's chosen order
        (0 for the object's group, ``i`` for finger ``i``'s stratum) and
        ``extra["strata_costs"]`` the cost (4.30) of every order tried.

    Raises:
        PathError: a fingertip path that does not join its contacts or comes too close
            to the object (finger and subsegment named).
        GraspUnreachableError: no grasp at a subsegment end, or no strata order keeps a
            stable grasp (the subsegment is named).
        DomainError, TransformError, VerificationError: as for
            [`plan_fitted_stratified()`][fingerplan.manipulation.stratified_planner.plan_fitted_stratified].
    """
    setup, settings = prepare(task, setup, settings)
    path = finger_path if finger_path is not None else settings.relocation_path
    uvz0, q0 = initial_grasp(setup, task, settings, path)
    fr = subsegment_ends(task, settings)
    bottom = setup.bottom
    everyone = set(setup.finger_indices)
    weights = settings.cost_weights.diagonal(setup.hand.num_fingers)
    stable = settings.relocation_order is RelocationOrder.STABLE
    phases: list[Phase] = []
    uvz = uvz0.copy()
    orders: list[tuple[int, ...]] = []
    costs: list[dict[str, float]] = []

    def lifted(stratum: str) -> int:
        (finger,) = everyone - set(stratum_fingers(stratum))
        return finger

    for j in range(1, len(fr)):
        f0, f1 = fr[j - 1], fr[j]
        r0, r1 = task.rotation_at(f0), task.rotation_at(f1)
        p0, p1 = task.position_at(f0), task.position_at(f1)
        # Fingers may relocate before the object moves (at the start pose) or after it.
        target = contact_targets(setup, task, settings, f1, j, path, uvz, None, [(r0, p0)])
        x0, plan = fitted_flows(setup, r0, p0, uvz, r1, p1, target, settings)
        on = FlowSequence(tuple(f for f in plan.flows if not f.moving_off and f.time > 0.0))
        x1, total = on.simulate(x0), on.total_time

        def desired(t: float, x0=x0, x1=x1, total=total) -> np.ndarray:
            return x0 + min(t / total, 1.0) * (x1 - x0) if total > 0 else x1

        old = uvz.copy()
        known: dict[bytes, bool] = {}  # the grasps the orders share, each checked once

        def holds(order: tuple[str, ...], r0=r0, p0=p0, r1=r1, p1=p1, old=old, new=target, known=known) -> bool:
            k = order.index(bottom) if bottom in order else len(order)
            before = [lifted(s) for s in order[:k]]
            after = [lifted(s) for s in order[k + 1 :]]
            return relocations_hold(setup, [(r0, p0, before), (r1, p1, after)], old, new, known=known)

        try:
            best, _, tried = best_strata_order(on, x0, desired, weights=weights, admissible=holds if stable else None)
        except PlanningError as exc:
            raise GraspUnreachableError(
                None, j, f"no order of the strata keeps a stable three-finger grasp ({exc})"
            ) from exc
        orders.append(tuple(0 if s == bottom else lifted(s) for s in best.groups))
        costs.append({" -> ".join(order): cost for order, cost in tried.items()})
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
            i = lifted(stratum)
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
    extra = {"strata_orders": orders, "strata_costs": costs}
    return finish("fitted decomposed (Algorithm 9)", setup, task, settings, phases, uvz0, q0, len(fr) - 1, extra)
