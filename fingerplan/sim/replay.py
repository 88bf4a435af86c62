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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation, Slerp

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.timing import resample
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.contacts import stratum_fingers, stratum_name
from fingerplan.sim.control import Controller, TickPlan, Trace, servo_gains, set_state
from fingerplan.sim.forces import PlannedForces, planned_forces
from fingerplan.sim.model import SimModel, SimOptions, _mujoco, build_model
from fingerplan.sim.report import SimulationReport, contact_events, phase_names

__all__ = ["SimSettings", "simulate", "simulate_hold", "simulate_plan"]


@dataclass(frozen=True)
class SimSettings:
    r"""How a plan is replayed.

    Attributes:
        control_rate: Servo update rate [Hz] (the plan is resampled at it).
        stiffness: Servo gain $k_p$ [N m/rad]: a number for every joint, or None for
            each joint's effort limit over ``tracking_error`` (full effort at that error),
            capped where the servo's natural frequency $\sqrt{k_p / M_{jj}}$ would
            exceed 0.5 / timestep (the integrator would not resolve it).
        tracking_error: The joint error [rad] at which the default servo gain reaches the
            effort limit.
        damping_ratio: Servo damping $k_v = 2\zeta\sqrt{k_p M_{jj}}$ (``M_jj`` the
            joint's inertia at the start).
        cone_fraction: Share of the friction coefficient the feed-forward forces use where
            they can hold the object so (else the narrowest wider cone that holds).
        squeeze: Smallest normal force of every touching finger, as a share of the
            object's weight (so that no finger the plan has touching is left unloaded).
        settle: Seconds the object is held at its start pose while the fingers press.
        tolerance_deg: Final orientation error [deg] a replay may have (the report's verdict).
        drop_distance: Position error [m] that counts as a drop (default: half the object's
            bounding radius).
        event_gap: A finger that touches in simulation while its planned fingertip is
            farther than this [m] from the object gained a contact (default: 1 mm at the
            thesis hand's size, scaled to the hand).
        grace: Seconds after a phase starts in which contact events are not counted.
        regulation_speed: Force regulation: a finger the plan has touching moves its servo target
            along the contact normal at up to this speed [m/s] (default: 10 cm/s at the
            thesis hand's size, scaled to the hand), inward while its simulated normal force
            is below the asked one, outward while above; a finger that does not touch
            presses on until it does (a guarded touch-down).
        regulation_depth: The farthest [m] the regulation moves a target from the planned
            contact, either way (default 5 mm at the thesis hand's size, scaled).
        dwell: Seconds the replay pauses at every stratum switch (the plan is at rest
            there): after a touch-down, so that the landed finger takes up its load, and
            before a lift-off, so that the fingers that stay take over the lifting one's.
        model: How the MuJoCo model is made.
    """

    control_rate: float = 500.0
    stiffness: float | None = None
    tracking_error: float = 0.1
    damping_ratio: float = 1.0
    cone_fraction: float = 0.5
    squeeze: float = 0.25
    settle: float = 0.3
    tolerance_deg: float = 3.0
    drop_distance: float | None = None
    event_gap: float | None = None
    grace: float = 0.05
    regulation_speed: float | None = None
    regulation_depth: float | None = None
    dwell: float = 0.2
    model: SimOptions = field(default_factory=SimOptions)

    def __post_init__(self) -> None:
        for name in ("control_rate", "tracking_error", "damping_ratio", "tolerance_deg"):
            as_positive(name, getattr(self, name))
        if self.stiffness is not None:
            as_positive("stiffness", self.stiffness)
        for name in ("drop_distance", "event_gap", "regulation_speed", "regulation_depth"):
            if getattr(self, name) is not None:
                as_positive(name, getattr(self, name))
        if not 0.0 < self.cone_fraction <= 1.0:
            raise InvalidInputError(f"cone_fraction must be in (0, 1], got {self.cone_fraction!r}", self.cone_fraction)
        for name in ("settle", "grace", "squeeze", "dwell"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}", value)
        if self.control_rate < 10.0:
            raise InvalidInputError(
                f"control_rate must be at least 10 Hz (a servo update every 0.1 s), got {self.control_rate!r}",
                self.control_rate,
            )
        if self.control_rate * self.model.timestep > 1.0 + 1e-9:
            raise InvalidInputError(
                f"control_rate {self.control_rate!r} Hz is faster than the simulation's timestep "
                f"{self.model.timestep!r} s allows (at most {1.0 / self.model.timestep:g} Hz)",
                self.control_rate,
            )


def _planned_poses(t: FloatArray, rotation: FloatArray, position: FloatArray, ticks: FloatArray) -> tuple[Any, Any]:
    """The planned orientation (slerp) and position (linear) at ``ticks``."""
    times = np.asarray(t, dtype=float)
    keep = np.concatenate([[True], np.diff(times) > 0])  # slerp needs increasing times
    slerp = Slerp(times[keep], Rotation.from_matrix(rotation[keep]))
    clipped = np.clip(ticks, times[0], times[-1])
    pos = np.column_stack([np.interp(clipped, times[keep], position[keep, c]) for c in range(3)])
    return slerp(clipped).as_matrix(), pos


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
    mujoco = _mujoco()
    st = settings or SimSettings()
    rotation, position, phase, names = _checked(joints, rotation, position, labels, phase, phase_names)
    joints, rotation, position, labels, phase, plan_time = _with_dwell(
        joints, rotation, position, list(labels), phase, st.dwell
    )
    sm = model or build_model(setup, st.model)
    planned = planned_forces(setup, joints.q, rotation, position, labels, st.cone_fraction, st.squeeze)
    plan = _tick_plan(joints, rotation, position, labels, planned, setup.hand.num_fingers, st.control_rate)
    length = setup.length_scale
    gap = st.event_gap if st.event_gap is not None else 1e-3 * length
    drop = st.drop_distance if st.drop_distance is not None else 0.5 * setup.object_radius
    controller = _controller(mujoco, setup, sm, plan, joints.q[0], rotation[0], position[0], st)
    # Settle: the object held at its start pose while the fingers press; then released.
    controller.settle(round(st.settle * st.control_rate), rotation[0], position[0])
    trace = controller.run(gap, drop)
    tick_phase = phase[plan.sample[: trace.ticks]]
    clearance: dict[int, FloatArray] = {}

    def planned_clearance(k: int) -> FloatArray:
        """The planned fingertips' exact distances at tick ``k`` from the object where it is (when asked)."""
        if k not in clearance:
            where = pin.SE3(trace.rotation[k], trace.position[k])
            clearance[k] = setup.model.fingertip_distances(plan.q[k], where)
        return clearance[k]

    last = slice(0, trace.ticks)
    plan_t = np.interp(plan.t, joints.t, plan_time) - plan_time[0]
    events = contact_events(
        plan.t[last],
        tick_phase,
        names,
        trace.touching[last],
        trace.separation[last],
        planned_clearance,
        gap,
        st.grace,
        plan_t[last],
    )
    settings_used = _settings_dict(st, controller.kp, controller.kv, sm)
    report = _report(plan, trace, planned, plan_t, tick_phase, events, names, st.tolerance_deg, settings_used)
    return replace(report, force_bound=float(setup.stability.max_force or np.inf))


def _controller(
    mujoco: Any,
    setup: ManipulationSetup,
    sm: SimModel,
    plan: TickPlan,
    q: FloatArray,
    rotation: FloatArray,
    position: FloatArray,
    st: SimSettings,
) -> Controller:
    """The replay's controller, its data at the start state (``q``, the object at its pose), its gains set.

    Raises:
        InvalidInputError: a joint has no effort limit and ``st`` no stiffness.
    """
    data = mujoco.MjData(sm.model)
    set_state(data, sm, q, rotation, position)
    mujoco.mj_forward(sm.model, data)
    kp, kv, effort = servo_gains(mujoco, sm, data, setup.hand, st.stiffness, st.tracking_error, st.damping_ratio)
    length = setup.length_scale
    return Controller(
        mujoco,
        sm,
        data,
        setup.hand,
        plan,
        kp,
        kv,
        effort,
        substeps=max(1, round(1.0 / (st.control_rate * sm.model.opt.timestep))),
        regulation_step=(st.regulation_speed if st.regulation_speed is not None else 0.1 * length) / st.control_rate,
        regulation_max=st.regulation_depth if st.regulation_depth is not None else 5e-3 * length,
        tip_radius=setup.obj.tip_radius,
    )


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


def _tick_plan(
    joints: JointTrajectory,
    rotation: FloatArray,
    position: FloatArray,
    labels: list[str],
    planned: PlannedForces,
    nf: int,
    control_rate: float,
) -> TickPlan:
    """The plan resampled at the control rate: the controller's targets, torques, poses and touching fingers."""
    n = len(joints.t)
    samples = resample(joints, control_rate)
    ticks = samples.t
    ff = np.column_stack([np.interp(ticks, joints.t, planned.torques[:, c]) for c in range(planned.torques.shape[1])])
    plan_rot, plan_pos = _planned_poses(joints.t, rotation, position, ticks)
    sample_of = np.clip(np.searchsorted(joints.t, ticks, side="left"), 0, n - 1)
    before = np.clip(np.searchsorted(joints.t, ticks, side="right") - 1, 0, n - 1)
    plan_touch = np.zeros((n, nf), dtype=bool)
    for k, lab in enumerate(labels):
        for i in stratum_fingers(lab):
            plan_touch[k, i - 1] = True
    # A finger touches in the plan between two samples where it touches at both (not while
    # it comes down to its touch-down sample or leaves its lift-off sample).
    touch_tick = plan_touch[before] & plan_touch[sample_of]
    # The normal force asked of each finger at the samples.
    asked = np.einsum("nfi,nij,nfj->nf", planned.forces, rotation, np.nan_to_num(planned.normals))
    return TickPlan(
        ticks, samples.q, samples.qd, samples.qdd, ff, plan_rot, plan_pos, sample_of, touch_tick, planned.normals, asked
    )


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
        phase=tick_phase,
        events=events,
        dropped=trace.dropped,
        departure=int(over[0]) if len(over) else None,
        squeezed=planned.squeezed,
        tolerance_deg=tolerance_deg,
        phase_names=names,
        settings=settings,
    )


def _with_dwell(
    joints: JointTrajectory,
    rotation: FloatArray,
    position: FloatArray,
    labels: list[str],
    phase: np.ndarray,
    dwell: float,
) -> tuple[JointTrajectory, FloatArray, FloatArray, list[str], np.ndarray, FloatArray]:
    """The plan with a pause of ``dwell`` seconds at every stratum switch, and each sample's time in the plan.

    At a touch-down the landing sample is held (the landed finger takes up its load); at a
    lift-off the last sample before it is held with the next stratum (the load moves to
    the fingers that stay, the lifting one still on the surface, asked for no force). The
    plan is at rest at every switch (each phase ends at rest), so a pause changes no path.
    """
    t = np.asarray(joints.t, dtype=float)
    if dwell <= 0:
        return joints, rotation, position, labels, phase, t
    if joints.qd is None or joints.qdd is None:
        raise InvalidInputError("the joint trajectory has no time law (qd, qdd): time-parametrise it first", None)
    touched = [set(stratum_fingers(lab)) for lab in labels]
    # (sample whose pose is taken, sample whose stratum and phase are taken, pause before it)
    rows: list[tuple[int, int, bool]] = []
    for k in range(len(t)):
        if k > 0 and touched[k - 1] - touched[k]:  # a lift-off: hold the pose before it with the new stratum
            rows.append((k - 1, k, True))
        rows.append((k, k, False))
        if k > 0 and touched[k] - touched[k - 1]:  # a touch-down: hold it
            rows.append((k, k, True))
    pose = np.array([r[0] for r in rows])
    tag = np.array([r[1] for r in rows])
    paused = np.array([r[2] for r in rows])
    new_t = t[pose] + np.cumsum(paused) * dwell
    qd, qdd = joints.qd[pose].copy(), joints.qdd[pose].copy()
    qd[paused] = 0.0
    qdd[paused] = 0.0
    timed = JointTrajectory(new_t, joints.q[pose], joints.residual, joints.rate_error, joints.sigma_min, qd, qdd)
    return timed, rotation[pose], position[pose], [labels[k] for k in tag], phase[tag], t[pose]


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
