r"""The replay's controller in MuJoCo: servo gains, force regulation, the contact measurement, the control loop.

[`simulate()`][fingerplan.sim.replay.simulate] puts the plan on the control ticks (a
`TickPlan`); a `Controller` then commands, at every tick, joint servos
$\tau = k_p (q^* - q) + k_v (\dot q^* - \dot q)$ toward the plan's joints and
feed-forward motors with the planned contact forces' torques, moving each touching
finger's servo target along its contact normal until the finger presses with the asked
force (an integral loop). `Controller.settle()` holds the object at its start pose while
the fingers press; `Controller.run()` releases it and measures, tick by tick, the object's
pose, the fingertips' contacts, forces, slip and distances, link contacts and actuator
saturation (a `Trace`), until the plan ends or the object drops.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError
from fingerplan.model.hand import Hand
from fingerplan.sim.model import SimModel

__all__ = ["Controller", "TickPlan", "Trace", "servo_gains", "set_object", "set_state"]


@dataclass(frozen=True)
class TickPlan:
    """The plan at the control ticks: what the controller follows.

    Attributes:
        t: The ticks' times [s] (the plan's clock, dwells included).
        q: Servo targets [rad] at the ticks, ``(T, nq)``.
        qd: Joint velocities [rad/s] at the ticks, ``(T, nv)``.
        qdd: Joint accelerations [rad/s^2] at the ticks, ``(T, nv)``.
        feedforward: Feed-forward torques [N m] at the ticks, ``(T, nv)``.
        rotation: Planned object orientations at the ticks, ``(T, 3, 3)``.
        position: Planned object positions [m] at the ticks, ``(T, 3)``.
        sample: The plan sample of each tick (the first at or after it), ``(T,)``.
        touching: Whether the plan has each finger touching at each tick, ``(T, F)``.
        normals: The planned inward contact normals (object frame) at the samples, ``(N, F, 3)``.
        asked: The normal force [N] asked of each finger at the samples, ``(N, F)``.
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    feedforward: FloatArray
    rotation: FloatArray
    position: FloatArray
    sample: np.ndarray
    touching: np.ndarray
    normals: FloatArray
    asked: FloatArray


@dataclass
class Trace:
    """What the replay measured at every tick (rows past ``ticks`` are unused: the object dropped).

    Attributes:
        rotation: The simulated object's orientations, ``(T, 3, 3)``.
        position: Its positions [m], ``(T, 3)``.
        slip: How far each fingertip the plan has touching has moved tangentially over the
            object since the plan put it down [m] (NaN where the plan has it off), ``(T, F)``.
        separation: The distance [m] of each such fingertip to the object (0 touching,
            at most twice the event gap measured), ``(T, F)``.
        touching: Whether each fingertip touches the object, ``(T, F)``.
        normal: Each fingertip's normal force [N], ``(T, F)``.
        links: How many links (not fingertips) touch the object, ``(T,)``.
        saturation: The largest actuator torque over its effort limit, ``(T,)``.
        q: The hand's joint angles (Pinocchio's configuration order), ``(T, nq)``.
        ticks: The ticks replayed (all of them unless the object dropped).
        dropped: Whether the object dropped.
    """

    rotation: FloatArray
    position: FloatArray
    slip: FloatArray
    separation: FloatArray
    touching: np.ndarray
    normal: FloatArray
    links: np.ndarray
    saturation: FloatArray
    q: FloatArray
    ticks: int
    dropped: bool = False

    @classmethod
    def empty(cls, nt: int, nf: int, nq: int) -> Trace:
        """A trace of ``nt`` ticks of ``nf`` fingers and ``nq`` joint angles, nothing measured yet."""
        return cls(
            rotation=np.zeros((nt, 3, 3)),
            position=np.zeros((nt, 3)),
            slip=np.full((nt, nf), np.nan),
            separation=np.full((nt, nf), np.nan),
            touching=np.zeros((nt, nf), dtype=bool),
            normal=np.zeros((nt, nf)),
            links=np.zeros(nt, dtype=int),
            saturation=np.zeros(nt),
            q=np.zeros((nt, nq)),
            ticks=nt,
        )


def servo_gains(
    mujoco: Any,
    sm: SimModel,
    data: Any,
    hand: Hand,
    stiffness: float | None,
    tracking_error: float,
    damping_ratio: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""The servos' gains ``kp``, ``kv`` (written into the model's actuators) and the joints' effort limits.

    ``kp`` is ``stiffness`` for every joint, or each joint's effort limit over
    ``tracking_error`` capped where the servo's natural frequency $\sqrt{k_p / M_{jj}}$
    would exceed 0.5 / timestep; $k_v = 2\zeta\sqrt{k_p M_{jj}}$. ``M_jj`` is each joint's
    inertia in ``data`` (the start state, after ``mj_forward``).

    Raises:
        InvalidInputError: a joint has no effort limit and no ``stiffness`` is given.
    """
    m = sm.model
    effort = np.where(hand.model.effortLimit > 0, hand.model.effortLimit, np.inf)
    kp = np.full(hand.model.nv, stiffness) if stiffness is not None else effort / tracking_error
    if not np.all(np.isfinite(kp)):
        raise InvalidInputError("a joint has no effort limit: give SimSettings.stiffness", hand.model.effortLimit)
    inertia = np.diag(_mass_matrix(mujoco, m, data))[sm.dof_of]
    if stiffness is None:
        # A servo faster than the integrator resolves is unstable: its natural frequency
        # sqrt(kp / M_jj) is kept at most 0.5 / timestep (light links, e.g. the Allegro's).
        kp = np.minimum(kp, inertia * (0.5 / m.opt.timestep) ** 2)
    kv = 2.0 * damping_ratio * np.sqrt(kp * inertia)
    for c in range(hand.model.nv):
        a = sm.servo[c]
        m.actuator_gainprm[a, 0] = kp[c]
        m.actuator_biasprm[a, :3] = (0.0, -kp[c], -kv[c])
    return kp, kv, effort


class Controller:
    """Servo targets and feed-forward torques tick by tick, with the force regulation along the contact normals.

    Args:
        mujoco: The ``mujoco`` module.
        sm: The model (its actuators carry the gains: `servo_gains()`).
        data: Its ``MjData``, at the start state.
        hand: The planned hand.
        plan: The plan at the control ticks.
        kp: The servos' stiffness, per joint.
        kv: Their damping, per joint.
        effort: The joints' effort limits [N m] (infinite: none).
        substeps: Simulation steps per control tick.
        regulation_step: How far [m] the regulation moves a target along its normal per tick at most.
        regulation_max: How far [m] it moves a target from the planned contact at most, either way.
        tip_radius: The fingertip spheres' radius [m] (for the contact points of the slip measure).
    """

    def __init__(
        self,
        mujoco: Any,
        sm: SimModel,
        data: Any,
        hand: Hand,
        plan: TickPlan,
        kp: FloatArray,
        kv: FloatArray,
        effort: FloatArray,
        substeps: int,
        regulation_step: float,
        regulation_max: float,
        tip_radius: float = 0.0,
    ) -> None:
        self.mujoco, self.sm, self.data, self.hand, self.plan = mujoco, sm, data, hand, plan
        self.kp, self.kv, self.effort, self.substeps = kp, kv, effort, substeps
        self.regulation_step, self.regulation_max = regulation_step, regulation_max
        self.tip_radius = float(tip_radius)
        self.nf = hand.num_fingers
        self.depth = np.zeros(self.nf)
        self.offset = np.zeros(hand.model.nq)
        self._tip_finger = {g: f for f, gs in sm.tip_geoms.items() for g in gs}
        self._force6 = np.zeros(6)
        self._acc = np.zeros(sm.model.nv)
        self._inertial = np.zeros(sm.model.nv)
        #: Called at every tick of `run()` before the physics steps (e.g. an external push), or None.
        self.on_tick: Callable[[], None] | None = None

    def command(self, k: int) -> None:
        """Set the servo targets and the feed-forward torques of tick ``k``.

        The feed-forward is the planned contact forces' torques plus the hand's inertial
        torques ``M(q) qdd`` along the plan (MuJoCo's own mass matrix at the current state),
        so that a moving finger tracks its path, and a landing finger meets the surface
        when the plan does rather than overshooting it.
        """
        plan, data, sm = self.plan, self.data, self.sm
        self._acc[sm.dof_of] = plan.qdd[k]
        self.mujoco.mj_mulM(sm.model, data, self._inertial, self._acc)
        data.ctrl[sm.servo] = plan.q[k] + self.offset + self.kv / self.kp * plan.qd[k]
        data.ctrl[sm.motor] = plan.feedforward[k] + self._inertial[sm.dof_of]

    def measure(self) -> tuple[np.ndarray, FloatArray, int]:
        """Which fingertips touch the object, their normal forces [N], and how many links touch it."""
        data, sm = self.data, self.sm
        touch, force, links_now = np.zeros(self.nf, dtype=bool), np.zeros(self.nf), set()
        for c in range(data.ncon):
            con = data.contact[c]
            g1, g2 = int(con.geom1), int(con.geom2)
            other = g2 if g1 == sm.object_geom else (g1 if g2 == sm.object_geom else None)
            if other is None:
                continue
            finger = self._tip_finger.get(other)
            if finger is None:
                links_now.add(other)
                continue
            self.mujoco.mj_contactForce(sm.model, data, c, self._force6)
            touch[finger - 1] = True
            force[finger - 1] += abs(self._force6[0])
        return touch, force, len(links_now)

    def regulate(self, k: int, force_now: FloatArray) -> None:
        """Each finger the plan has touching: force control along its contact normal, position control across.

        Its servo target follows the fingertip along the normal (so the servo does not fight
        the contact's compliance there: the feed-forward force is what presses), moved on
        by the force error (toward the asked normal force, at most `regulation_step` a tick
        and `regulation_max` from the planned contact); across the normal it tracks the plan.
        A finger that does not touch yet presses on until it does (a guarded touch-down).
        """
        plan, depth, offset = self.plan, self.depth, self.offset
        s = plan.sample[k]
        planned_tips = self.hand.fingertip_positions(plan.q[k])
        for i in range(self.nf):
            idx = list(self.hand.finger(i + 1).q_indices)
            if not plan.touching[k, i]:
                depth[i] = 0.0
                offset[idx] = 0.0
                continue
            inward = plan.rotation[k] @ plan.normals[s, i]
            if force_now[i] > 0:  # touching: the target's normal part where the fingertip is
                depth[i] = float(inward @ (self.data.geom_xpos[self.sm.tip_geoms[i + 1][0]] - planned_tips[i]))
            want = max(float(plan.asked[s, i]), 1e-9)
            step = self.regulation_step * np.clip((want - force_now[i]) / want, -1.0, 1.0)
            depth[i] = float(np.clip(depth[i] + step, -self.regulation_max, self.regulation_max))
            jac = self.hand.fingertip_jacobian(plan.q[k], i + 1)
            offset[idx] = np.linalg.lstsq(jac, depth[i] * inward, rcond=None)[0]

    def settle(self, ticks: int, rotation: FloatArray, position: FloatArray) -> None:
        """``ticks`` control ticks of the first sample with the object held at ``rotation``, ``position``."""
        m = self.sm.model
        for _ in range(ticks):
            self.regulate(0, self.measure()[1])
            self.command(0)
            for _ in range(self.substeps):
                self.mujoco.mj_step(m, self.data)
                set_object(self.data, self.sm, rotation, position)

    def run(self, gap: float, drop: float) -> Trace:
        """Replay every tick with the object free, measuring as it goes; stop when it drops.

        ``gap`` is the event gap [m] (fingertip distances are measured up to twice it);
        ``drop`` the position error [m] that counts as a drop.
        """
        plan, data, sm = self.plan, self.data, self.sm
        nt = len(plan.t)
        trace = Trace.empty(nt, self.nf, len(sm.qpos_of))
        anchor: dict[int, Any] = {}
        for k in range(nt):
            self.regulate(k, trace.normal[k - 1] if k > 0 else self.measure()[1])
            self.command(k)
            if self.on_tick is not None:
                self.on_tick()
            for _ in range(self.substeps):
                self.mujoco.mj_step(sm.model, data)
            adr = sm.object_qpos
            w, x, y, z = data.qpos[adr + 3 : adr + 7]
            trace.rotation[k] = pin.Quaternion(w, x, y, z).normalized().matrix()
            trace.position[k] = data.qpos[adr : adr + 3]
            trace.q[k] = data.qpos[sm.qpos_of]
            trace.touching[k], trace.normal[k], trace.links[k] = self.measure()
            torque = data.actuator_force[sm.servo] + data.actuator_force[sm.motor]
            trace.saturation[k] = float(np.max(np.abs(torque) / self.effort))
            self._slip(k, trace, anchor, gap)
            if np.linalg.norm(trace.position[k] - plan.position[k]) > drop:
                trace.dropped, trace.ticks = True, k + 1
                break
        return trace

    def _slip(self, k: int, trace: Trace, anchor: dict[int, Any], gap: float) -> None:
        """Tick ``k``'s slip and separation of each fingertip the plan has touching.

        Slip at the contact's material points, as the verifier measures it
        ([`slip_steps()`][fingerplan.manipulation.verify.slip_steps]): from tick to tick, the
        fingertip's and the object's material points that touched are carried by their own
        bodies' simulated motions, and their tangential separations are added up (as vectors in
        the object's frame, so that the contact's tick-to-tick jitter cancels and a steady slide
        does not) since the plan put the finger down (``anchor``: the last tick's bodies and
        contact point, and the sum). Rolling does not count; sliding does.
        """
        plan, data, sm = self.plan, self.data, self.sm
        s = plan.sample[k]
        rot, pos = trace.rotation[k], trace.position[k]
        for i in range(self.nf):
            if not plan.touching[k, i]:
                anchor.pop(i, None)
                continue
            tip = sm.tip_geoms[i + 1][0]
            trace.separation[k, i] = (
                0.0
                if trace.touching[k, i]
                else self.mujoco.mj_geomDistance(sm.model, data, tip, sm.object_geom, 2 * gap, None)
            )
            p = data.geom_xpos[tip].copy()
            rf = data.geom_xmat[tip].reshape(3, 3).copy()
            outward = -(rot @ plan.normals[s, i])
            c = p - self.tip_radius * outward
            total = np.zeros(3)
            if i in anchor:
                p0, rf0, c0, rot0, pos0, total = anchor[i]
                d = (p + rf @ rf0.T @ (c0 - p0)) - (pos + rot @ rot0.T @ (c0 - pos0))
                total = total + rot.T @ (d - np.dot(d, outward) * outward)
            anchor[i] = (p, rf, c, rot.copy(), pos.copy(), total)
            trace.slip[k, i] = float(np.linalg.norm(total))


def _mass_matrix(mujoco: Any, m: Any, data: Any) -> FloatArray:
    """The dense joint-space inertia matrix (MuJoCo 4 takes the data, MuJoCo 3 its sparse ``qM``)."""
    out = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, data, out)
    except TypeError:
        mujoco.mj_fullM(m, out, data.qM)
    return out


def set_object(data: Any, sm: SimModel, rotation: FloatArray, position: FloatArray) -> None:
    """Put the object at ``rotation``, ``position`` in ``data``, at rest."""
    adr, dof = sm.object_qpos, sm.object_dof
    quat = pin.Quaternion(np.asarray(rotation, dtype=float))
    data.qpos[adr : adr + 3] = position
    data.qpos[adr + 3 : adr + 7] = (quat.w, quat.x, quat.y, quat.z)
    data.qvel[dof : dof + 6] = 0.0


def set_state(data: Any, sm: SimModel, q: FloatArray, rotation: FloatArray, position: FloatArray) -> None:
    """Put the hand at configuration ``q`` and the object at ``rotation``, ``position`` in ``data``, all at rest."""
    data.qpos[sm.qpos_of] = q
    data.qvel[:] = 0.0
    set_object(data, sm, rotation, position)
