r"""A hand and object live in MuJoCo, on which timed joint trajectories run one after another.

[`simulate()`][fingerplan.sim.replay.simulate] runs one plan on a `SimSession`; the
closed-loop executor ([`fingerplan.execute.loop`][fingerplan.execute.loop]) runs a plan's first
subsegment, observes, and runs the next (re-)plan on the same session, the physics state
carried over. A run puts its trajectory on the control ticks (`TickPlan`: the plan with a
pause at every stratum switch, resampled at the control rate, with the planned contact
forces' feed-forward torques), and the session's one
[`Controller`][fingerplan.sim.control.Controller] follows it: the first run holds the object
at its start pose for `SimSettings.settle` seconds while the fingers press, then releases it;
later runs go on from wherever the object is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.timing import resample
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.contacts import stratum_fingers
from fingerplan.sim.control import Controller, TickPlan, Trace, servo_gains, set_state
from fingerplan.sim.forces import PlannedForces, planned_forces
from fingerplan.sim.model import SimModel, _mujoco, build_model
from fingerplan.sim.settings import SimSettings

__all__ = ["Run", "SimSession"]


@dataclass(frozen=True)
class Run:
    """One trajectory run on a session.

    Attributes:
        plan: The trajectory at the control ticks.
        trace: What was measured at every tick (``trace.ticks`` of them: fewer if the object dropped).
        planned: The contact forces asked at the (dwelled) samples.
        joints: The trajectory with its pauses at the stratum switches.
        plan_time: Each (dwelled) sample's time in the plan as given (pauses left out).
        phase: Each (dwelled) sample's phase.
        start_time: The session's clock [s] when the run began (after the settling, on the first run).
        gains: The servos' stiffness and damping it ran with, per joint.
    """

    plan: TickPlan
    trace: Trace
    planned: PlannedForces
    joints: JointTrajectory
    plan_time: FloatArray
    phase: np.ndarray
    start_time: float
    gains: tuple[FloatArray, FloatArray]


class SimSession:
    """A MuJoCo model of a set-up and its live state, on which trajectories run one after another.

    Args:
        setup: The hand and object the trajectories were planned for (their forces are asked for it).
        settings: Replay settings.
        model: A model already built (default: built for ``setup`` with ``settings.model``); the
            executor's perturbations change its object's mass, centre of mass and friction.

    Attributes:
        on_tick: Called with the session at every control tick before the physics steps (the
            executor's push), or None; not while the first run settles.
    """

    def __init__(self, setup: ManipulationSetup, settings: SimSettings | None = None, model: SimModel | None = None):
        self.mujoco = _mujoco()
        self.setup = setup
        self.settings = st = settings or SimSettings()
        self.sm = model or build_model(setup, st.model)
        self.controller: Controller | None = None
        self.on_tick: Callable[[SimSession], None] | None = None
        #: The simulated time [s] the object was released at (after the first run's settling), or None before.
        self.released: float | None = None
        length = setup.length_scale
        self.gap = st.event_gap if st.event_gap is not None else 1e-3 * length
        self.drop = st.drop_distance if st.drop_distance is not None else 0.5 * setup.object_radius

    @property
    def data(self) -> Any:
        """The MuJoCo data (None before the first run)."""
        return None if self.controller is None else self.controller.data

    @property
    def time(self) -> float:
        """The simulated time [s] so far (settling included)."""
        return 0.0 if self.controller is None else float(self.controller.data.time)

    def run(
        self,
        joints: JointTrajectory,
        rotation: FloatArray,
        position: FloatArray,
        labels: Any,
        phase: Any,
        planned_for: ManipulationSetup | None = None,
    ) -> Run:
        """Run a timed joint trajectory from the session's state (the first run: from its first sample, settled).

        ``rotation``, ``position``, ``labels`` and ``phase`` are the planned object pose,
        stratum and phase index of every sample; ``planned_for`` is the set-up the forces are
        asked for (default the session's: a closed loop that assumes less friction than it
        planned with asks for forces in narrower cones).
        """
        st = self.settings
        phase = np.asarray(phase, dtype=int)
        joints, rotation, position, labels, phase, plan_time = _with_dwell(
            joints, rotation, position, list(labels), phase, st.dwell
        )
        asked_for = planned_for if planned_for is not None else self.setup
        planned = planned_forces(asked_for, joints.q, rotation, position, labels, st.cone_fraction, st.squeeze)
        plan = _tick_plan(joints, rotation, position, labels, planned, self.setup.hand.num_fingers, st.control_rate)
        if self.controller is None:
            self.controller = _controller(
                self.mujoco, self.setup, self.sm, plan, joints.q[0], rotation[0], position[0], st
            )
            # Settle: the object held at its start pose while the fingers press; then released.
            self.controller.settle(round(st.settle * st.control_rate), rotation[0], position[0])
            self.released = self.time
        else:
            self.controller.plan = plan
        start = self.time
        self.controller.on_tick = None if self.on_tick is None else (lambda: self.on_tick(self))  # type: ignore[misc]
        trace = self.controller.run(self.gap, self.drop)
        gains = (self.controller.kp, self.controller.kv)
        return Run(plan, trace, planned, joints, plan_time, phase, start, gains)


def _planned_poses(t: FloatArray, rotation: FloatArray, position: FloatArray, ticks: FloatArray) -> tuple[Any, Any]:
    """The planned orientation (slerp) and position (linear) at ``ticks``."""
    times = np.asarray(t, dtype=float)
    keep = np.concatenate([[True], np.diff(times) > 0])  # slerp needs increasing times
    slerp = Slerp(times[keep], Rotation.from_matrix(rotation[keep]))
    clipped = np.clip(ticks, times[0], times[-1])
    pos = np.column_stack([np.interp(clipped, times[keep], position[keep, c]) for c in range(3)])
    return slerp(clipped).as_matrix(), pos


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
