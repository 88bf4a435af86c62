"""Algorithm 6 on the fitted system: the flows of one subsegment and the phases that follow them.

The three planners ([`fingerplan.manipulation.stratified_planner`][fingerplan.manipulation.stratified_planner],
[`fingerplan.manipulation.semi_stratified`][fingerplan.manipulation.semi_stratified],
[`fingerplan.manipulation.decomposed_planner`][fingerplan.manipulation.decomposed_planner]) build
on this module, never on each other:

* `fitted_flows()`: the stratified planner ([`plan_stratified()`][fingerplan.core.stratified.plan_stratified],
  Algorithm 6) on the fitted system (4.19), (4.22) from a grasp state to an object pose
  and contacts: one fictitious input at a time, the object flows (translations, then the
  fixed-axis rotations x, y, z) first, then for each finger, in the order of the BSS
  fields, lift (moving-off flow), move along ``u``, then ``v`` at constant height, land;
* `flows_to_phases()`: phases that follow those flows exactly, one flow a phase;
* `stratified_phases()`: both, for one subsegment, checked against the target pose.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, nearest_angle
from fingerplan.core.flows import Flow
from fingerplan.core.stratified import StratifiedPlan, plan_stratified
from fingerplan.errors import PlanningError
from fingerplan.manipulation.fitted import fitted_state, rotation_angles
from fingerplan.manipulation.relocation import AxisAligned
from fingerplan.manipulation.settings import ResolvedSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.trajectory import (
    Phase,
    PhaseKind,
    about_axis,
    axis_rotation,
    constant,
    fitted_segment,
    segment,
)

__all__ = ["ALGORITHM7_PATH", "fitted_flows", "flows_to_phases", "stratified_phases"]

#: The path Algorithm 6's finger flows trace (lift, u, v, land): what contact selection checks for them.
ALGORITHM7_PATH = AxisAligned()
_LINEAR, _ANGULAR = ("vx", "vy", "vz"), ("wx", "wy", "wz")
#: A flow this short [s at unit input: rad, m] is round-off (e.g. an object already at its pose): no phase.
_ZERO_FLOW = 1e-12


def fitted_flows(
    setup: ManipulationSetup,
    state: GraspState,
    rotation: FloatArray,
    position: FloatArray,
    contacts: FloatArray,
    settings: ResolvedSettings,
    finger_order: Sequence[int] | None = None,
) -> tuple[FloatArray, StratifiedPlan]:
    """Algorithm 6 on the fitted system from ``state`` to the pose ``(rotation, position)`` with ``contacts``.

    The state's rotation coordinates start at 0 and end at the fixed-axis angles of
    $R_1 R_0^T$; each target ``v`` is taken within pi of the current one. Moving-off
    flows last ``lift_time`` and lift by ``lift_height``. ``finger_order`` is the BSS order
    of the finger fields (default 1, 2, ..., n).

    Returns:
        The start state and the stratified plan.
    """
    uvz0 = np.array(state.contacts)
    target = uvz0.copy()
    target[:, 0] = contacts[:, 0]
    target[:, 1] = [nearest_angle(v, v0) for v, v0 in zip(contacts[:, 1], uvz0[:, 1])]
    target[:, 2] = 0.0
    x_i = fitted_state(state.position, np.zeros(3), uvz0)
    x_f = fitted_state(position, rotation_angles(rotation @ np.asarray(state.rotation).T), target)
    system = setup.fitted if finger_order is None else setup.fitted_for(finger_order)
    plan = plan_stratified(
        system,
        np.array([x_i, x_f]),
        t_f=settings.lift_time,
        off_input=settings.lift_height / settings.lift_time,
        adaptive=False,
    )
    return x_i, plan


def _object_phase(
    name: str, parameter: float, time: float, r: FloatArray, p: FloatArray, stratum: str, sub: int
) -> tuple[Phase, FloatArray, FloatArray]:
    """The phase of one object flow from ``(r, p)``, and the pose after it."""
    if name in _LINEAR:
        step = np.eye(3)[_LINEAR.index(name)] * parameter
        phase = Phase(
            PhaseKind.OBJECT, stratum, time, (name,), sub, rotation=constant(r.copy()), position=segment(p, p + step)
        )
        return phase, r, p + step
    k = _ANGULAR.index(name)
    phase = Phase(
        PhaseKind.OBJECT, stratum, time, (name,), sub, rotation=about_axis(k, parameter, r.copy()), position=constant(p)
    )
    return phase, axis_rotation(k, parameter) @ r, p


def flows_to_phases(
    setup: ManipulationSetup, flows: Iterable[Flow], state: GraspState, sub: int
) -> tuple[list[Phase], GraspState]:
    """Phases that follow fitted-system flows exactly, one flow a phase, and the state at their end.

    The joints of the returned state are those of ``state`` (they are solved later).
    """
    surf, bottom = setup.surface, setup.bottom
    phases: list[Phase] = []
    r, p, uvz = np.array(state.rotation), np.array(state.position), np.array(state.contacts)
    for f in flows:
        if abs(f.time) <= _ZERO_FLOW:
            continue
        name, par = f.field.name, f.parameter
        if name in _LINEAR or name in _ANGULAR:
            phase, r, p = _object_phase(name, par, f.time, r, p, bottom, sub)
            phases.append(phase)
            continue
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
    return phases, GraspState(r, p, uvz, state.q, state.touching)


def stratified_phases(
    setup: ManipulationSetup,
    state: GraspState,
    rotation: FloatArray,
    position: FloatArray,
    contacts: FloatArray,
    settings: ResolvedSettings,
    sub: int,
    finger_order: Sequence[int] | None = None,
) -> tuple[list[Phase], GraspState]:
    """Algorithm 6 for one subsegment on the fitted system, turned into phases; the state at their end.

    Raises:
        PlanningError: the flows miss the target pose (they are exact to round-off).
    """
    _, plan = fitted_flows(setup, state, rotation, position, contacts, settings, finger_order)
    phases, end = flows_to_phases(setup, plan.flows, state, sub)
    err = float(np.linalg.norm(pin.log3(np.asarray(end.rotation) @ np.asarray(rotation).T)))
    err += float(np.linalg.norm(np.asarray(end.position) - position))
    if err > 1e-12:
        raise PlanningError(f"subsegment {sub}: the object flows miss the target pose by {err:.2e}")
    return phases, end
