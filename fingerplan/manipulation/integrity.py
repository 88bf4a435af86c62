r"""The verifier's checks of a plan's samples as data: times, phases, joint continuity and limits.

They read only the samples (times, joint angles, phase indices, labels and, when the plan
has a time law, its joint velocities and accelerations) and the hand's limits, so that a
plan file edited by hand fails them:

* structure (`check_structure()`): times finite and strictly increasing, phase indices
  within the phase list and never decreasing, every label the phase's stratum or the
  bottom stratum, joint angles finite. A plan that fails here is not checked further.
* the time law (`check_time_law()`): the stored velocities zero at every phase boundary
  (a stratum switch is a rest point) and consistent with the angles as any motion within
  the acceleration limit $a$ must be:
  $|\dot q_{n+1} - \dot q_n| \le a\,\Delta t$ and
  $|\Delta q - \tfrac{\Delta t}{2}(\dot q_n + \dot q_{n+1})| \le a\,\Delta t^2 / 4$
  (the mean of $\dot q$ over an interval differs from the mean of its end values
  by at most that when $\dot q$ is $a$-Lipschitz).

The joint limits themselves (position, speed, acceleration, branch jumps) are limits
([`fingerplan.manipulation.limits`][fingerplan.manipulation.limits]).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.manipulation.timing import phase_runs
from fingerplan.manipulation.trajectory import FittedTrajectory

__all__ = ["MotionFigures", "check_structure", "check_time_law"]


@dataclass(frozen=True)
class MotionFigures:
    """What the joint motion checks measured.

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


def check_structure(
    traj: FittedTrajectory, q: FloatArray, qd: FloatArray | None = None, qdd: FloatArray | None = None
) -> list[str]:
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
    if (qd is None) != (qdd is None) or (
        qd is not None
        and qdd is not None
        and (qd.shape != q.shape or qdd.shape != q.shape or not (np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))))
    ):
        shapes = (getattr(qd, "shape", None), getattr(qdd, "shape", None))
        out.append(f"stored velocities / accelerations {shapes} do not fit the angles {q.shape} or are not finite")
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


def check_time_law(
    t: FloatArray,
    phase: np.ndarray,
    q: FloatArray,
    qd: FloatArray | None,
    max_acceleration: float,
    slack: float,
    where: Callable[[int, int], str],
) -> tuple[float, float, list[str]]:
    """Rest at the phase boundaries and angles consistent with the stored velocities (module documentation).

    ``where(sample, column)`` describes a joint at a sample for the messages.

    Returns:
        The largest stored speed at a boundary [rad/s], the largest continuity gap over
        what the acceleration limit allows, and one message per failed check.
    """
    if qd is None or len(t) < 2:
        return 0.0, 0.0, []
    out = []
    amax, grow = float(max_acceleration), 1.0 + slack
    ends = np.unique([n for run in phase_runs(np.asarray(phase)) for n in run])
    moving = np.abs(qd[ends]) > 1e-12
    if np.any(moving):
        k, j = (int(i) for i in np.argwhere(moving)[0])
        out.append(f"not at rest at a phase boundary: {qd[ends[k], j]:.3g} rad/s {where(int(ends[k]), j)}")
    dt = np.diff(t)[:, None]
    trapezoid = np.abs(np.diff(q, axis=0) - dt / 2 * (qd[1:] + qd[:-1])) / (amax * dt**2 / 4)
    change = np.abs(np.diff(qd, axis=0)) / (amax * dt)
    gap = np.maximum(trapezoid, change)
    if np.any(gap > grow):
        n, j = (int(i) for i in np.argwhere(gap > grow)[0])
        out.append(
            f"joint angles and velocities disagree: no motion within {amax:g} rad/s^2 joins samples "
            f"{n} and {n + 1} ({gap[n, j]:.3g} x the limit) {where(n + 1, j)}"
        )
    return float(np.abs(qd[ends]).max()), float(gap.max()), out
