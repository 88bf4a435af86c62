r"""Replay a plan in MuJoCo: does a hand that follows the joints really turn the object?

The plan's joint trajectory (its time law, resampled at `SimSettings.control_rate`)
drives joint servos, $\tau = k_p (q^* - q) + k_v (\dot q^* - \dot q) + \tau_{ff}$,
clamped at the URDF's effort limits. The planned contact forces are realised by the
feed-forward torques $\tau_{ff} = \sum_i J_{c,i}^T f_i + M(q)\,\ddot q^*$ (the second
term, the hand's own inertia along the plan, from MuJoCo's mass matrix): at every sample the
fingers the plan has touching press with the least-effort forces that hold the object's
weight (the planner's force QP, [`ContactForceQP`][fingerplan.model.stability.ContactForceQP], with
the contact force and joint torque bounds) inside the narrowest friction cone that
holds, from `SimSettings.cone_fraction` of the plan's up to all of it (a margin against
slip), every touching finger pressing at least `SimSettings.squeeze` times the weight
where such forces exist (see `fingerplan.sim.forces`). A servo alone would not squeeze: the fingertips are
planned *on* the surface, so a position target presses only as deep as it is missed.
Feed-forward torques are sound where the servo tracks well (the fingertips stay where
planned, so the Jacobians are right); they are interpolated linearly between samples.
Two controller habits make them stick: each finger the plan has touching is
force-controlled along its contact normal and position-controlled across it (its servo
target follows the fingertip along the normal, so the servo does not fight the contact's
compliance, and moves on by the force error toward the asked force; a finger that landed
short presses on until it touches), and the replay pauses `SimSettings.dwell` seconds at
every stratum switch, after a touch-down and before a lift-off, so that the load moves
between fingers while the plan is at rest
(the controller and its measurements: [`fingerplan.sim.control`][fingerplan.sim.control]).

The object starts at its planned pose, held there for `SimSettings.settle` seconds
while the fingers press, then released under gravity. The hand's own weight is
compensated (see [`fingerplan.sim.model`][fingerplan.sim.model]). What is measured, against the plan:

* the object's orientation and position error over time;
* slip at the contacts' material points: from tick to tick, the fingertip's and the
  object's material points that touched are carried by the simulated bodies' motions and
  their tangential separations added up since the plan put the finger down (rolling does
  not count; the plan's contacts roll, they do not slide);
* the largest simulated normal force against the plan's force bound;
* contact events: a finger that lost a contact the plan keeps, or gained one the plan does
  not have (its planned fingertip more than `SimSettings.event_gap` away), per phase;
* a link (not a fingertip) touching the object; actuator saturation;
* a drop: the object farther than `SimSettings.drop_distance` from its planned position.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.contacts import stratum_name
from fingerplan.sim.control import TickPlan, Trace
from fingerplan.sim.forces import PlannedForces
from fingerplan.sim.model import SimModel
from fingerplan.sim.report import SimulationReport, contact_events, phase_names
from fingerplan.sim.session import Run, SimSession
from fingerplan.sim.settings import SimSettings

__all__ = ["SimSettings", "run_report", "simulate", "simulate_hold", "simulate_plan"]


def simulate(
    setup: ManipulationSetup,
    joints: JointTrajectory,
    rotation: FloatArray,
    position: FloatArray,
    labels: Any,
    phase: Any | None = None,
    phase_names: Any = (),
    settings: SimSettings | None = None,
    model: SimModel | None = None,
) -> SimulationReport:
    """Replay a timed joint trajectory in MuJoCo against its planned object poses and strata.

    Args:
        setup: The hand and object.
        joints: The joint trajectory with its time law (``qd``, ``qdd``).
        rotation: Planned object orientations at the samples, ``(N, 3, 3)``.
        position: Planned object positions [m], ``(N, 3)``.
        labels: Planned stratum of each sample (``"S1234"``).
        phase: Phase index of each sample (default all 0).
        phase_names: A description of each phase, for the report.
        settings: Replay settings.
        model: A model already built for ``setup`` (default: built here).

    Raises:
        InvalidInputError: the arrays do not match or the trajectory has no time law.
        ModelError: MuJoCo is missing or refuses the model.
    """
    st = settings or SimSettings()
    rotation, position, phase, names = _checked(joints, rotation, position, labels, phase, phase_names)
    session = SimSession(setup, st, model)
    return run_report(session, session.run(joints, rotation, position, labels, phase), names)


def run_report(session: SimSession, run: Run, names: tuple[str, ...]) -> SimulationReport:
    """The report of one run on ``session`` against its plan (``names``: its phases' descriptions)."""
    setup, st, plan, trace = session.setup, session.settings, run.plan, run.trace
    tick_phase = run.phase[plan.sample[: trace.ticks]]
    clearance: dict[int, FloatArray] = {}

    def planned_clearance(k: int) -> FloatArray:
        """The planned fingertips' exact distances at tick ``k`` from the object where it is (when asked)."""
        if k not in clearance:
            where = pin.SE3(trace.rotation[k], trace.position[k])
            clearance[k] = setup.model.fingertip_distances(plan.q[k], where)
        return clearance[k]

    last = slice(0, trace.ticks)
    plan_t = np.interp(plan.t, run.joints.t, run.plan_time) - run.plan_time[0]
    events = contact_events(
        plan.t[last],
        tick_phase,
        names,
        trace.touching[last],
        trace.separation[last],
        planned_clearance,
        session.gap,
        st.grace,
        plan_t[last],
    )
    settings_used = _settings_dict(st, *run.gains, session.sm)
    report = _report(plan, trace, run.planned, plan_t, tick_phase, events, names, st.tolerance_deg, settings_used)
    return replace(report, force_bound=float(setup.stability.max_force or np.inf))


def _checked(
    joints: JointTrajectory, rotation: Any, position: Any, labels: Any, phase: Any | None, phase_names: Any
) -> tuple[FloatArray, FloatArray, np.ndarray, tuple[str, ...]]:
    """`simulate()`'s arrays checked: the rotations, positions, phase of each sample and the phases' names.

    Raises:
        InvalidInputError: the arrays do not match or the trajectory has no time law.
    """
    n = len(joints.t)
    rotation, position = np.asarray(rotation, dtype=float), np.asarray(position, dtype=float)
    if joints.qd is None or joints.qdd is None:
        raise InvalidInputError("the joint trajectory has no time law (qd, qdd): time-parametrise it first", None)
    if rotation.shape != (n, 3, 3) or position.shape != (n, 3) or len(labels) != n:
        raise InvalidInputError(
            f"{n} samples but rotations {rotation.shape}, positions {position.shape}, {len(labels)} labels", n
        )
    phase = np.zeros(n, dtype=int) if phase is None else np.asarray(phase, dtype=int)
    names = tuple(phase_names) or tuple(f"phase {k}" for k in range(int(phase.max()) + 1))
    return rotation, position, phase, names


def _report(
    plan: TickPlan,
    trace: Trace,
    planned: PlannedForces,
    plan_t: FloatArray,
    tick_phase: np.ndarray,
    events: Any,
    names: tuple[str, ...],
    tolerance_deg: float,
    settings: dict[str, Any],
) -> SimulationReport:
    """The report of a replay: its trace against the plan over the ticks replayed.

    ``plan_t`` is each tick's time in the plan (dwells left out), ``tick_phase`` the phase
    of each tick replayed, ``settings`` the replay's settings as plain data.
    """
    sl = slice(0, trace.ticks)
    rot_err = np.array([np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(plan.rotation[sl], trace.rotation[sl])])
    over = np.nonzero(rot_err > math.radians(tolerance_deg))[0]
    return SimulationReport(
        t=plan.t[sl] - plan.t[0],
        plan_t=plan_t[sl],
        orientation_error=rot_err,
        position_error=np.linalg.norm(trace.position[sl] - plan.position[sl], axis=1),
        slip=trace.slip[sl],
        touching=trace.touching[sl],
        planned_touching=plan.touching[sl],
        normal_force=trace.normal[sl],
        planned_force=np.linalg.norm(planned.forces[plan.sample[sl]], axis=2),
        link_contacts=trace.links[sl],
        saturation=trace.saturation[sl],
        rotation=trace.rotation[sl],
        position=trace.position[sl],
        hand_q=trace.q[sl],
        phase=tick_phase,
        events=events,
        dropped=trace.dropped,
        departure=int(over[0]) if len(over) else None,
        squeezed=planned.squeezed,
        tolerance_deg=tolerance_deg,
        phase_names=names,
        settings=settings,
    )


def _settings_dict(st: SimSettings, kp: FloatArray, kv: FloatArray, sm: SimModel) -> dict[str, Any]:
    return {
        "control_rate_hz": st.control_rate,
        "timestep_s": float(sm.model.opt.timestep),
        "stiffness": [float(x) for x in kp],
        "damping": [float(x) for x in kv],
        "cone_fraction": st.cone_fraction,
        "settle_s": st.settle,
        "dwell_s": st.dwell,
        "friction": sm.friction,
        "mass_kg": sm.mass,
        "impratio": st.model.impratio,
        "solref": list(st.model.solref),
    }


def simulate_hold(
    setup: ManipulationSetup,
    q: Any,
    rotation: Any,
    position: Any,
    fingers: Any,
    duration: float = 1.0,
    settings: SimSettings | None = None,
) -> SimulationReport:
    """Hold the object still with ``fingers`` at configuration ``q`` for ``duration`` seconds.

    The same replay as `simulate()`, of a plan that does not move: does this grasp hold
    under physics?
    """
    duration = as_positive("duration", duration)
    qv = setup.hand.check_q(q)
    rot = np.asarray(rotation, dtype=float)
    pos = np.asarray(position, dtype=float)
    t = np.array([0.0, duration])
    zeros = np.zeros((2, len(qv)))
    joints = JointTrajectory(t, np.array([qv, qv]), 0.0, 0.0, 0.0, zeros, zeros)
    label = stratum_name(fingers)
    return simulate(setup, joints, np.array([rot, rot]), np.array([pos, pos]), [label, label], settings=settings)


def simulate_plan(
    plan: Any,
    setup: ManipulationSetup | None = None,
    settings: SimSettings | None = None,
    model: SimModel | None = None,
) -> SimulationReport:
    """Replay a plan (a planner's or a loaded plan file) in MuJoCo.

    The plan is a [`ManipulationPlan`][fingerplan.manipulation.plan.ManipulationPlan] or a loaded file.

    Args:
        plan: The plan, or a [`LoadedPlan`][fingerplan.manipulation.export.LoadedPlan].
        setup: Its hand and object (default: rebuilt from the plan's own set-up spec).
        settings: Replay settings.
        model: A model already built for the set-up.

    Raises:
        PlanFileError: the plan's set-up cannot be rebuilt (pass ``setup``).
        ModelError: MuJoCo is missing or refuses the model.
    """
    if setup is None:
        setup = plan.setup() if callable(getattr(plan, "setup", None)) else ManipulationSetup.from_spec(plan.setup_spec)
    tr = plan.trajectory
    return simulate(
        setup, plan.joints, tr.rotation, tr.position, tr.label, tr.phase, phase_names(tr.phases), settings, model
    )
