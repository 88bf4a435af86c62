r"""The verifier's checks of a plan's samples as data: times, phases, joint continuity and limits.

They read only the samples (times, joint angles, phase indices, labels and, when the plan
has a time law, its joint velocities and accelerations) and the hand's limits, so that a
plan file edited by hand fails them:

* structure (`check_structure()`): times finite and strictly increasing, phase indices
  within the phase list and never decreasing, every label the phase's stratum or the
  bottom stratum, joint angles finite. A plan that fails here is not checked further.
* motion (`check_motion()`): between consecutive samples no joint moves more than
  ``max_joint_step`` and no fingertip more than ``max_tip_step`` (the resolution at
  which the other checks see the path); the mean speed over each interval,
  $|\Delta q| / \Delta t$, and the second divided difference of the samples, which
  equals $\ddot q$ somewhere in the interval (mean value theorem), within the
  velocity and acceleration limits; the stored velocities and accelerations within the
  limits, zero at every phase boundary (a stratum switch is a rest point) and consistent
  with the angles as any motion within the acceleration limit $a$ must be:
  $|\dot q_{n+1} - \dot q_n| \le a\,\Delta t$ and
  $|\Delta q - \tfrac{\Delta t}{2}(\dot q_n + \dot q_{n+1})| \le a\,\Delta t^2 / 4$
  (the mean of $\dot q$ over an interval differs from the mean of its end values
  by at most that when $\dot q$ is $a$-Lipschitz).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.manipulation.timing import phase_runs
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.model.hand import Hand

__all__ = ["MotionFigures", "MotionLimits", "check_motion", "check_structure"]


@dataclass(frozen=True)
class MotionLimits:
    """The limits `check_motion()` holds a plan to.

    Attributes:
        max_acceleration: Joint acceleration limit [rad/s^2].
        max_joint_step: Largest joint change between samples [rad].
        max_tip_step: Largest fingertip displacement between samples [m].
        slack: Relative slack on the velocity and acceleration limits (rounding).
    """

    max_acceleration: float = 5.0
    max_joint_step: float = 0.35
    max_tip_step: float = 0.03
    slack: float = 1e-6


@dataclass(frozen=True)
class MotionFigures:
    """What `check_motion()` measured.

    Attributes:
        max_joint_step: Largest joint change between samples [rad].
        max_tip_step: Largest fingertip displacement between samples [m].
        max_speed_ratio: Largest joint speed over its limit (mean over an interval, or stored).
        max_acceleration_ratio: Largest joint acceleration over its limit.
        max_boundary_speed: Largest stored joint speed at a phase boundary [rad/s].
        max_continuity_ratio: Largest gap between the angles and the stored velocities over
            what the acceleration limit allows (0 without a time law; above 1 fails).
        speed_ratio: Per sample, the largest joint speed over its limit.
    """

    max_joint_step: float = 0.0
    max_tip_step: float = 0.0
    max_speed_ratio: float = 0.0
    max_acceleration_ratio: float = 0.0
    max_boundary_speed: float = 0.0
    max_continuity_ratio: float = 0.0
    speed_ratio: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)


def check_structure(traj: FittedTrajectory, q: FloatArray) -> list[str]:
    """Failures of the samples' structure (empty: sound); see the module documentation."""
    out = []
    t, phase = traj.t, np.asarray(traj.phase)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        out.append(f"time stamp of sample {bad[0]} is {float(t[bad[0]])!r} (not finite)")
    else:
        back = np.flatnonzero(np.diff(t) <= 0.0)
        if back.size:
            n = int(back[0])
            out.append(
                f"time stamps not strictly increasing: sample {n + 1} at {float(t[n + 1])!r} s after {float(t[n])!r} s"
            )
    bad_q = np.argwhere(~np.isfinite(q))
    if bad_q.size:
        out.append(f"joint {bad_q[0][1]} of sample {bad_q[0][0]} is not finite")
    count = len(traj.phases)
    wrong = np.flatnonzero((phase < 0) | (phase >= max(count, 1)))
    if wrong.size:
        out.append(f"sample {wrong[0]} has phase index {phase[wrong[0]]}, not in 0..{count - 1}")
    elif np.any(np.diff(phase) < 0):
        n = int(np.flatnonzero(np.diff(phase) < 0)[0]) + 1
        out.append(f"sample {n} goes back from phase {phase[n - 1]} to phase {phase[n]}")
    elif count:
        for n, (k, label) in enumerate(zip(phase, traj.label)):
            if label not in (traj.phases[k].stratum, traj.bottom):
                out.append(f"sample {n} is labelled {label} in phase {k} of stratum {traj.phases[k].stratum}")
                break
    return out


def check_motion(
    hand: Hand,
    traj: FittedTrajectory,
    q: FloatArray,
    qd: FloatArray | None,
    qdd: FloatArray | None,
    limits: MotionLimits,
    tips: FloatArray,
) -> tuple[MotionFigures, list[str]]:
    """Joint continuity and limits of the samples (module documentation).

    Args:
        hand: The hand (its velocity limits; 0 in the URDF means none).
        traj: Times and phases.
        q: Joint angles ``(N, nq)``.
        qd: Stored joint velocities, or None (a plan without a time law).
        qdd: Stored joint accelerations, or None.
        limits: The limits.
        tips: Fingertip positions ``(N, F, 3)`` from the verifier's forward kinematics.

    Returns:
        The figures and one message per failed check, naming the sample, finger and joint.
    """
    t = traj.t
    out: list[str] = []
    if len(t) < 2:
        return MotionFigures(), out
    names = [name for f in hand.fingers for name in f.joint_names]
    finger_of = {k: f.index for f in hand.fingers for k in f.q_indices}
    vmax = np.where(hand.model.velocityLimit > 0, hand.model.velocityLimit, np.inf)
    amax = float(limits.max_acceleration)
    grow = 1.0 + limits.slack
    dt = np.diff(t)
    dq = np.diff(q, axis=0)

    def where(n: int, j: int | None = None) -> str:
        joint = "" if j is None else f" joint {names[j]} of finger {finger_of.get(j, '?')}"
        return f"at sample {n}{joint} {traj.where(n)}"

    def first(mask: np.ndarray) -> tuple[int, int]:
        n, j = np.argwhere(mask)[0]
        return int(n), int(j)

    step = np.abs(dq)
    if np.any(step > limits.max_joint_step):
        n, j = first(step > limits.max_joint_step)
        out.append(f"joint step {step[n, j]:.3f} rad > {limits.max_joint_step:g} rad {where(n + 1, j)}")
    tip_step = np.linalg.norm(np.diff(tips, axis=0), axis=2)
    if np.any(tip_step > limits.max_tip_step):
        n, i = first(tip_step > limits.max_tip_step)
        out.append(f"finger {i + 1}'s tip jumps {tip_step[n, i]:.4f} m > {limits.max_tip_step:.4g} m {where(n + 1)}")
    mean_speed = step / dt[:, None]
    ratio = mean_speed / vmax
    if np.any(ratio > grow):
        n, j = first(ratio > grow)
        out.append(f"joint speed {mean_speed[n, j]:.3g} rad/s > limit {vmax[j]:.3g} rad/s {where(n + 1, j)}")
    velocity = dq / dt[:, None]
    accel = 2.0 * np.diff(velocity, axis=0) / (dt[1:] + dt[:-1])[:, None] if len(t) > 2 else np.zeros((0, q.shape[1]))
    accel_ratio = np.abs(accel) / amax
    if accel_ratio.size and np.any(accel_ratio > grow):
        n, j = first(accel_ratio > grow)
        out.append(f"joint acceleration {abs(accel[n, j]):.3g} rad/s^2 > limit {amax:g} rad/s^2 {where(n + 1, j)}")
    speed_per_sample = np.concatenate([[0.0], ratio.max(axis=1)])
    figures: dict[str, Any] = {
        "max_joint_step": float(step.max()),
        "max_tip_step": float(tip_step.max()),
        "max_speed_ratio": float(ratio.max()),
        "max_acceleration_ratio": float(accel_ratio.max(initial=0.0)),
    }
    if qd is not None and qdd is not None:
        if qd.shape != q.shape or qdd.shape != q.shape or not (np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
            out.append(f"stored velocities {qd.shape} / accelerations {qdd.shape} do not fit the angles {q.shape}")
            return MotionFigures(**figures, speed_ratio=speed_per_sample), out
        stored = np.abs(qd) / vmax
        if np.any(stored > grow):
            n, j = first(stored > grow)
            out.append(f"stored joint speed {abs(qd[n, j]):.3g} rad/s > limit {vmax[j]:.3g} rad/s {where(n, j)}")
        if np.any(np.abs(qdd) > amax * grow):
            n, j = first(np.abs(qdd) > amax * grow)
            out.append(f"stored joint acceleration {abs(qdd[n, j]):.3g} rad/s^2 > limit {amax:g} {where(n, j)}")
        ends = np.unique([n for run in phase_runs(np.asarray(traj.phase)) for n in run])
        moving = np.abs(qd[ends]) > 1e-12
        if np.any(moving):
            k, j = first(moving)
            out.append(f"not at rest at a phase boundary: {qd[ends[k], j]:.3g} rad/s {where(int(ends[k]), j)}")
        trapezoid = np.abs(dq - dt[:, None] / 2 * (qd[1:] + qd[:-1])) / (amax * dt[:, None] ** 2 / 4)
        change = np.abs(np.diff(qd, axis=0)) / (amax * dt[:, None])
        gap = np.maximum(trapezoid, change)
        if np.any(gap > grow):
            n, j = first(gap > grow)
            out.append(
                f"joint angles and velocities disagree: no motion within {amax:g} rad/s^2 joins samples "
                f"{n} and {n + 1} ({gap[n, j]:.3g} x the limit) {where(n + 1, j)}"
            )
        figures["max_speed_ratio"] = max(figures["max_speed_ratio"], float(stored.max()))
        figures["max_acceleration_ratio"] = max(figures["max_acceleration_ratio"], float(np.abs(qdd).max() / amax))
        figures["max_boundary_speed"] = float(np.abs(qd[ends]).max())
        figures["max_continuity_ratio"] = float(gap.max())
        speed_per_sample = np.maximum(speed_per_sample, stored.max(axis=1))
    return MotionFigures(**figures, speed_ratio=speed_per_sample), out
