"""Fitted stratified manipulation (thesis Algorithm 7): Algorithm 6 on the fitted system.

For every subsegment the stratified planner ([`plan_stratified()`][fingerplan.core.stratified.plan_stratified],
Algorithm 6) runs on the fitted system (4.19), (4.22) from the contacts held now to the
contacts at the subsegment's end: one fictitious input at a time, the object flows
(translations, then the fixed-axis rotations x, y, z) first, then for each finger, in the
order of the BSS fields: lift (moving-off flow), move along ``u``, then ``v`` at constant
height, land. `fitted_flows()` is that step and `flows_to_phases()` turns its flows
into phases; the semi-stratified and decomposed planners use both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, nearest_angle
from fingerplan.core.flows import Flow
from fingerplan.core.stratified import StratifiedPlan, plan_stratified
from fingerplan.errors import PlanningError
from fingerplan.manipulation.fitted import fitted_state, rotation_angles
from fingerplan.manipulation.holding import stable_relocation_order
from fingerplan.manipulation.pipeline import contact_targets, finish, initial_grasp, prepare, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import AxisAligned
from fingerplan.manipulation.settings import PlannerSettings, RelocationOrder
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import (
    Phase,
    PhaseKind,
    about_axis,
    axis_rotation,
    constant,
    fitted_segment,
    segment,
)

__all__ = ["fitted_flows", "flows_to_phases", "plan_fitted_stratified"]

#: The path Algorithm 7's finger flows trace (lift, u, v, land): what contact selection checks.
ALGORITHM7_PATH = AxisAligned()


def fitted_flows(
    setup: ManipulationSetup,
    r0: FloatArray,
    p0: FloatArray,
    uvz0: FloatArray,
    r1: FloatArray,
    p1: FloatArray,
    uv1: FloatArray,
    settings: PlannerSettings,
    finger_order: Sequence[int] | None = None,
) -> tuple[FloatArray, StratifiedPlan]:
    """Algorithm 6 on the fitted system from ``(r0, p0, uvz0)`` to ``(r1, p1)`` with contacts ``uv1``.

    The state's rotation coordinates start at 0 and end at the fixed-axis angles of
    $R_1 R_0^T$; each target ``v`` is taken within pi of the current one. Moving-off
    flows last ``lift_time`` and lift by ``lift_height``. ``finger_order`` is the BSS order
    of the finger fields (default 1, 2, ..., n).

    Returns:
        The start state and the stratified plan.
    """
    target = uvz0.copy()
    target[:, 0] = uv1[:, 0]
    target[:, 1] = [nearest_angle(v, v0) for v, v0 in zip(uv1[:, 1], uvz0[:, 1])]
    target[:, 2] = 0.0
    x_i = fitted_state(p0, np.zeros(3), uvz0)
    x_f = fitted_state(p1, rotation_angles(r1 @ r0.T), target)
    system = setup.fitted if finger_order is None else setup.fitted_for(finger_order)
    plan = plan_stratified(
        system,
        np.array([x_i, x_f]),
        t_f=settings.lift_time,
        off_input=settings.lift_height / settings.lift_time,
        adaptive=False,
    )
    return x_i, plan


def flows_to_phases(
    setup: ManipulationSetup,
    flows: Sequence[Flow],
    r0: FloatArray,
    p0: FloatArray,
    uvz0: FloatArray,
    sub: int,
) -> tuple[list[Phase], FloatArray, FloatArray, FloatArray]:
    """Phases that follow fitted-system flows exactly, one flow a phase.

    Returns:
        The phases and the object rotation, position and fitted contacts at their end.
    """
    surf, bottom = setup.surface, setup.bottom
    phases: list[Phase] = []
    r, p, uvz = r0.copy(), p0.copy(), uvz0.copy()
    for f in flows:
        if f.time == 0.0:
            continue
        name, par = f.field.name, f.parameter
        if name in ("vx", "vy", "vz"):
            step = np.eye(3)[("vx", "vy", "vz").index(name)] * par
            phases.append(
                Phase(
                    PhaseKind.OBJECT,
                    bottom,
                    f.time,
                    (name,),
                    sub,
                    rotation=constant(r.copy()),
                    position=segment(p, p + step),
                )
            )
            p = p + step
        elif name in ("wx", "wy", "wz"):
            k = ("wx", "wy", "wz").index(name)
            rr = r.copy()
            phases.append(
                Phase(
                    PhaseKind.OBJECT,
                    bottom,
                    f.time,
                    (name,),
                    sub,
                    rotation=about_axis(k, par, rr),
                    position=constant(p),
                )
            )
            r = axis_rotation(k, par) @ rr
        else:
            i = int(name[2:])
            coord = "uvz".index(name[1])
            start = uvz[i - 1].copy()
            end = start.copy()
            end[coord] += par
            kind = PhaseKind.MOVE if coord < 2 else (PhaseKind.LIFT if par > 0 else PhaseKind.LAND)
            phases.append(
                Phase(
                    kind,
                    f.stratum or "",
                    f.time,
                    (name,),
                    sub,
                    finger=i,
                    path=fitted_segment(surf, start, end),
                    touching_start=kind is PhaseKind.LIFT,
                    touching_end=kind is PhaseKind.LAND,
                )
            )
            uvz[i - 1] = end
    return phases, r, p, uvz


def stratified_phases(
    setup: ManipulationSetup,
    r0: FloatArray,
    p0: FloatArray,
    uvz0: FloatArray,
    r1: FloatArray,
    p1: FloatArray,
    uv1: FloatArray,
    settings: PlannerSettings,
    sub: int,
    finger_order: Sequence[int] | None = None,
) -> tuple[list[Phase], FloatArray, FloatArray]:
    """Algorithm 7 for one subsegment: Algorithm 6 on the fitted system, turned into phases.

    Raises:
        PlanningError: the flows miss the target pose (they are exact to round-off).
    """
    _, plan = fitted_flows(setup, r0, p0, uvz0, r1, p1, uv1, settings, finger_order)
    phases, r, p, uvz = flows_to_phases(setup, plan.flows, r0, p0, uvz0, sub)
    err = float(np.linalg.norm(pin.log3(r @ r1.T))) + float(np.linalg.norm(p - p1))
    if err > 1e-12:
        raise PlanningError(f"subsegment {sub}: the object flows miss the target pose by {err:.2e}")
    return phases, r, uvz


def plan_fitted_stratified(
    task: ObjectTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 7 (see the module documentation).

    Raises:
        GraspUnreachableError: no grasp under the contact rule at a subsegment end.
        DomainError: final contacts outside the surface chart (at a pole).
        TransformError: the joints cannot follow (reach, singularity, limits).
        VerificationError: the replay fails a check.
    """
    setup, settings = prepare(task, setup, settings)
    uvz0, q0 = initial_grasp(setup, task, settings, ALGORITHM7_PATH, axis_flows=True)
    fr = subsegment_ends(task, settings)
    phases: list[Phase] = []
    r, p, uvz = task.rotation0, task.position0, uvz0.copy()
    default = setup.finger_indices
    stable = settings.relocation_order is RelocationOrder.STABLE
    for j in range(1, len(fr)):
        # Algorithm 7 relocates the fingers in the order of the BSS fields: 1, 2, 3, 4, or
        # (relocation_order STABLE) the BSS ordered so that every grasp holds.
        orders = None if stable else [default]
        target = contact_targets(setup, task, settings, fr[j], j, ALGORITHM7_PATH, uvz, orders, axis_flows=True)
        r1, p1 = task.rotation_at(fr[j]), task.position_at(fr[j])
        order = stable_relocation_order(setup, r1, p1, uvz, target, j) if stable else default
        ph, r, uvz = stratified_phases(setup, r, p, uvz, r1, p1, target, settings, j, order)
        p = p1
        phases.extend(ph)
    return finish("fitted stratified (Algorithm 7)", setup, task, settings, phases, uvz0, q0, len(fr) - 1)
