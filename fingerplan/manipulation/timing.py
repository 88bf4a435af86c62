r"""The time law: every phase time-scaled from rest to rest within the joints' speed and acceleration limits.

A planner's phases are flows at unit input: their durations are Hall coordinates and
finger path lengths, not times a hand can keep (a 10 degree plan has object phases of
0.2 ms). The system is driftless, so a flow followed with its input scaled by
$\dot s(t)$ traces the same path (the thesis' Proposition 3 scales the input by a
constant; here the scale varies): each phase's path $q(s)$, $s \in [0, 1]$, is
followed with

$$
s = \sigma(t / T), \quad \sigma(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5,
$$

which starts and ends at rest ($\dot s = \ddot s = 0$): a stratum switch is a rest
point and velocities and accelerations are continuous inside a phase and across its ends.
The duration ``T`` of each phase is the shortest for which

$$
|q'(s)|\,\sigma'(\tau)/T \le \eta\, v_{max}, \quad
(|q''(s)|\,\sigma'(\tau)^2 + |q'(s)|\,|\sigma''(\tau)|)/T^2 \le \eta\, a_{max}
$$

on a fine grid of the phase, with $q(s)$ the cubic spline through the transform's
samples, $v_{max}$ the URDF's velocity limits, $a_{max}$ the stated
acceleration limit and $\eta$ the share of the limits a plan may use (headroom for a
controller). The samples keep their joint angles (exact solutions of the fingertip targets) and get
their times, velocities and accelerations from the law;
`resample()` gives uniform samples for a controller (a quintic Hermite interpolant of
``q``, ``qd``, ``qdd``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.interpolate import BPoly, CubicSpline

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import DomainError, InvalidInputError
from fingerplan.manipulation.trajectory import FittedTrajectory, rest_to_rest
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.hand import Hand

__all__ = ["JointSamples", "TimeLaw", "phase_runs", "resample", "time_parametrise"]

#: Grid points per sample interval on which the limits are imposed.
_GRID = 8
#: The shortest phase [s] (a phase whose joints do not move).
_MIN_DURATION = 1e-3


@dataclass(frozen=True)
class TimeLaw:
    """What the time law may ask of the joints.

    Attributes:
        max_acceleration: Joint acceleration limit [rad/s^2] (the URDF has none).
        limit_fraction: Share of the velocity and acceleration limits a plan may use
            (the verifier checks against the full limits).
    """

    max_acceleration: float = 5.0
    limit_fraction: float = 0.9

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_acceleration", as_positive("max_acceleration", self.max_acceleration))
        object.__setattr__(self, "limit_fraction", as_positive("limit_fraction", self.limit_fraction))
        if not 0.0 < self.limit_fraction <= 1.0:
            raise DomainError(f"limit_fraction must be in (0, 1], got {self.limit_fraction!r}", self.limit_fraction)

    def to_dict(self) -> dict[str, float]:
        """Plain data."""
        return {"max_acceleration": self.max_acceleration, "limit_fraction": self.limit_fraction}


_TAU = np.linspace(0.0, 1.0, 4001)
_SIGMA_TABLE = rest_to_rest(_TAU)[0]


def _tau_of(s: FloatArray) -> FloatArray:
    """The inverse of the profile, ``tau(s)`` (monotone: interpolated, then two Newton steps)."""
    tau = np.interp(s, _SIGMA_TABLE, _TAU)
    for _ in range(2):
        value, slope, _ = rest_to_rest(tau)
        inner = slope > 1e-12
        tau = np.where(inner, tau - (value - s) / np.where(inner, slope, 1.0), tau)
    return np.clip(tau, 0.0, 1.0)


def phase_runs(phase: np.ndarray) -> list[tuple[int, int]]:
    """Each phase's sample range ``(first, last)``, its start sample included (the previous phase's last).

    The first phase starts at sample 0; every later phase starts where the one before ended.
    """
    runs = []
    n = len(phase)
    start = 0
    for k in range(1, n + 1):
        if k == n or phase[k] != phase[k - 1]:
            runs.append((start, k - 1))
            start = k - 1
    if runs and runs[0][0] == runs[0][1] and len(runs) > 1:
        runs = runs[1:]  # sample 0 alone: it is the start of the next run
    return runs


def time_parametrise(
    hand: Hand, traj: FittedTrajectory, joints: JointTrajectory, law: TimeLaw | None = None
) -> tuple[FittedTrajectory, JointTrajectory]:
    """The same samples with the time law's times, velocities and accelerations (module documentation).

    Returns the trajectory with new times and phase durations, and the joints with ``t``,
    ``qd`` and ``qdd`` filled in.
    """
    law = law or TimeLaw()
    q = joints.q
    vmax = law.limit_fraction * np.where(hand.model.velocityLimit > 0, hand.model.velocityLimit, np.inf)
    amax = law.limit_fraction * law.max_acceleration
    t = np.zeros(len(traj))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    durations = {}
    for a, b in phase_runs(traj.phase):
        if b == a:
            continue
        flow = traj.t[a : b + 1]
        s = (flow - flow[0]) / (flow[-1] - flow[0])
        path = CubicSpline(s, q[a : b + 1], axis=0) if b - a >= 2 else None
        fine = np.linspace(0.0, 1.0, _GRID * (b - a) + 1)
        d1, d2 = _derivatives(path, q[b] - q[a], fine)
        _, s1, s2 = rest_to_rest(_tau_of(fine))
        speed = np.max(np.abs(d1) * s1[:, None] / vmax)
        accel = np.max((np.abs(d2) * s1[:, None] ** 2 + np.abs(d1) * np.abs(s2)[:, None]) / amax)
        T = max(float(speed), float(np.sqrt(accel)), _MIN_DURATION)
        tau = _tau_of(s)
        _, s1, s2 = rest_to_rest(tau)
        d1, d2 = _derivatives(path, q[b] - q[a], s)
        t[a : b + 1] = t[a] + T * tau
        qd[a : b + 1] = d1 * (s1 / T)[:, None]
        qdd[a : b + 1] = d2 * (s1**2 / T**2)[:, None] + d1 * (s2 / T**2)[:, None]
        qd[[a, b]] = 0.0  # rest at both ends, exactly
        qdd[[a, b]] = 0.0
        durations[int(traj.phase[b])] = T
    phases = tuple(replace(ph, duration=durations.get(k, 0.0)) for k, ph in enumerate(traj.phases))
    timed = replace(traj, t=t, phases=phases)
    return timed, replace(joints, t=t, qd=qd, qdd=qdd)


def _derivatives(path: CubicSpline | None, change: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``q'(s)`` and ``q''(s)`` of a phase's joint path (None: one interval, the straight ``change``)."""
    if path is None:
        d1 = np.broadcast_to(change, (s.size, change.size))
        return d1, np.zeros_like(d1)
    return path(s, 1), path(s, 2)


@dataclass(frozen=True)
class JointSamples:
    """Joint samples at a uniform rate, for a controller.

    Attributes:
        t: Times [s].
        q: Joint angles [rad], ``(N, nq)``.
        qd: Joint velocities [rad/s].
        qdd: Joint accelerations [rad/s^2].
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray


def resample(joints: JointTrajectory, rate_hz: Any) -> JointSamples:
    """Uniform samples at ``rate_hz`` of the timed joint trajectory (quintic Hermite through q, qd, qdd).

    Raises:
        InvalidInputError: the trajectory has no time law (no velocities), or the rate
            would give more than 10 million samples.
    """
    rate = as_positive("rate_hz", rate_hz)
    if joints.qd is None or joints.qdd is None:
        raise InvalidInputError("the joint trajectory has no time law (no velocities) to resample", None)
    span = float(joints.t[-1] - joints.t[0])
    count = int(np.floor(span * rate + 1e-9)) + 1
    if count > 10_000_000:
        raise InvalidInputError(f"{count} samples at {rate:g} Hz over {span:.3g} s; the limit is 10,000,000", rate)
    ts = joints.t[0] + np.arange(count) / rate
    out = [np.empty((count, joints.q.shape[1])) for _ in range(3)]
    for j in range(joints.q.shape[1]):
        poly = BPoly.from_derivatives(joints.t, np.column_stack([joints.q[:, j], joints.qd[:, j], joints.qdd[:, j]]))
        for d in range(3):
            out[d][:, j] = poly(ts, d)
    return JointSamples(ts, *out)
