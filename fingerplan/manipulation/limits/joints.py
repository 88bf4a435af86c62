r"""Limits on the joints: position, speed, acceleration, branch jumps between samples, singular fingers.

* `JointPositionLimit`: every joint at least ``margin`` inside its URDF limits;
* `JointSpeedLimit`: the mean speed over each interval, $|\Delta q| / \Delta t$, and the
  time law's stored speeds within the URDF velocity limits (0 there means none);
* `JointAccelerationLimit`: the second divided difference of the samples (it equals
  $\ddot q$ somewhere in the interval) and the stored accelerations within the stated
  acceleration limit;
* `BranchJumpLimit`: no joint moves more than ``max_joint_step`` between samples (a jump to
  another inverse-kinematics branch) and no fingertip more than ``max_tip_step`` (the
  resolution at which the other checks see the path);
* `SingularityLimit`: each finger Jacobian's smallest singular value at least ``threshold``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from fingerplan.manipulation.limits.base import Limit, LimitRow, finite_or, first_violations
from fingerplan.manipulation.replay import Replay
from fingerplan.model.contacts import ContactModel

__all__ = [
    "BranchJumpLimit",
    "JointAccelerationLimit",
    "JointPositionLimit",
    "JointSpeedLimit",
    "SingularityLimit",
    "describe_column",
    "finger_of_column",
    "joint_columns",
]

#: Rounding slack [rad] on the joint position limits.
POSITION_SLACK = 1e-12


def joint_columns(model: ContactModel, fingers: tuple[int, ...]) -> list[int]:
    """The configuration columns of ``fingers``' joints."""
    return [k for i in fingers for k in model.hand.finger(i).q_indices]


def describe_column(model: ContactModel, column: int) -> str:
    """``joint NAME of finger I`` for a configuration column (the joint that column holds)."""
    for f in model.hand.fingers:
        if column in f.q_indices:
            return f"joint {f.joint_names[f.q_indices.index(column)]} of finger {f.index}"
    return f"joint column {column}"


def finger_of_column(model: ContactModel, column: int) -> int | None:
    """The finger whose joint a configuration column holds."""
    for f in model.hand.fingers:
        if column in f.q_indices:
            return f.index
    return None


@dataclass(frozen=True)
class JointPositionLimit(Limit):
    """Every joint at least ``margin`` [rad] inside its URDF limits."""

    model: ContactModel = field(repr=False, compare=False)
    margin: float = 0.0
    kind: ClassVar[str] = "joint_position"
    bound_field: ClassVar[str] = "margin"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest distance of a joint to its limits (< 0: beyond them)."""
        cols = joint_columns(self.model, replay.fingers)
        lo, hi = self.model.hand.model.lowerPositionLimit[cols], self.model.hand.model.upperPositionLimit[cols]
        q = replay.q[:, cols]
        margin = np.minimum(q - lo, hi - q)
        bad = margin < self.margin - POSITION_SLACK

        def message(index: tuple[int, int]) -> str:
            n, j = index
            name = describe_column(self.model, cols[j])
            if margin[n, j] < 0:
                what = f"is {-margin[n, j]:.2e} rad beyond its limits [{lo[j]:.4g}, {hi[j]:.4g}]"
            else:
                what = f"is {margin[n, j]:.3g} rad inside its limits (at least {self.margin:g} rad asked)"
            return f"{name} {what} {replay.where(n)}"

        found, count = first_violations(
            self.kind, bad, margin, self.margin, message, lambda i: finger_of_column(self.model, cols[i[1]])
        )
        return LimitRow(self.kind, finite_or(float(margin.min(initial=np.inf)), np.inf), self.margin, found, count)


@dataclass(frozen=True)
class JointSpeedLimit(Limit):
    """Joint speeds within the URDF velocity limits, with a relative ``slack`` for rounding."""

    model: ContactModel = field(repr=False, compare=False)
    slack: float = 1e-6
    kind: ClassVar[str] = "joint_speed"

    def velocity_limits(self) -> np.ndarray:
        """The URDF velocity limits [rad/s] (inf where the URDF says 0: none)."""
        v = self.model.hand.model.velocityLimit
        return np.where(v > 0, v, np.inf)

    def check_many(self, replay: Replay) -> LimitRow:
        """The largest speed over its limit: mean speeds between samples and stored speeds."""
        vmax = self.velocity_limits()
        n = len(replay)
        ratio = np.zeros((n, len(vmax)))
        if n >= 2:
            ratio[1:] = np.abs(np.diff(replay.q, axis=0)) / np.diff(replay.t)[:, None] / vmax
        mean_bad = ratio > 1.0 + self.slack
        stored = np.zeros_like(ratio) if replay.qd is None else np.abs(replay.qd) / vmax
        stored_bad = stored > 1.0 + self.slack

        def message(speed: np.ndarray, what: str) -> Any:
            return lambda i: (
                f"{what} {speed[i] * vmax[i[1]]:.3g} rad/s > limit {vmax[i[1]]:.3g} rad/s at sample {i[0]} "
                f"{describe_column(self.model, i[1])} {replay.where(i[0])}"
            )

        finger = lambda i: finger_of_column(self.model, i[1])  # noqa: E731
        a, count_a = first_violations(self.kind, mean_bad, ratio, 1.0, message(ratio, "joint speed"), finger)
        b, count_b = first_violations(self.kind, stored_bad, stored, 1.0, message(stored, "stored joint speed"), finger)
        worst = np.maximum(ratio, stored)
        return LimitRow(self.kind, float(worst.max(initial=0.0)), 1.0, a + b, count_a + count_b, worst.max(axis=1))


@dataclass(frozen=True)
class JointAccelerationLimit(Limit):
    """Joint accelerations within ``max_acceleration`` [rad/s^2] (the URDF has none), with a relative ``slack``."""

    max_acceleration: float = 5.0
    slack: float = 1e-6
    model: ContactModel | None = field(default=None, repr=False, compare=False)
    kind: ClassVar[str] = "joint_acceleration"
    bound_field: ClassVar[str] = "max_acceleration"
    lower_bound: ClassVar[bool] = False

    def check_many(self, replay: Replay) -> LimitRow:
        """The largest acceleration over the limit: second divided differences and stored accelerations."""
        amax, grow = float(self.max_acceleration), 1.0 + self.slack
        t, q = replay.t, replay.q
        if len(t) > 2:
            velocity = np.diff(q, axis=0) / np.diff(t)[:, None]
            accel = 2.0 * np.diff(velocity, axis=0) / (t[2:] - t[:-2])[:, None]
        else:
            accel = np.zeros((0, q.shape[1]))
        ratio = np.abs(accel) / amax
        stored = np.zeros_like(q) if replay.qdd is None else np.abs(replay.qdd) / amax
        where = replay.where

        def message(values: np.ndarray, what: str, shift: int) -> Any:
            return lambda i: (
                f"{what} {values[i] * amax:.3g} rad/s^2 > limit {amax:g} rad/s^2 at sample {i[0] + shift} "
                f"{describe_column(replay.model, i[1])} {where(i[0] + shift)}"
            )

        a, count_a = first_violations(self.kind, ratio > grow, ratio, amax, message(ratio, "joint acceleration", 1))
        b, count_b = first_violations(
            self.kind, stored > grow, stored, amax, message(stored, "stored joint acceleration", 0)
        )
        worst = max(float(ratio.max(initial=0.0)), float(stored.max(initial=0.0)))
        return LimitRow(self.kind, worst, 1.0, a + b, count_a + count_b)


@dataclass(frozen=True)
class BranchJumpLimit(Limit):
    """Between samples no joint moves over ``max_joint_step`` [rad], no fingertip over ``max_tip_step`` [m]."""

    max_joint_step: float = 0.35
    max_tip_step: float = float("inf")
    model: ContactModel | None = field(default=None, repr=False, compare=False)
    kind: ClassVar[str] = "branch_jump"
    bound_field: ClassVar[str] = "max_joint_step"
    lower_bound: ClassVar[bool] = False

    def check_many(self, replay: Replay) -> LimitRow:
        """The largest joint step (the row's value) and fingertip step between consecutive samples."""
        if len(replay) < 2:
            return LimitRow(self.kind, 0.0, self.max_joint_step)
        step = np.abs(np.diff(replay.q, axis=0))
        tip_step = np.linalg.norm(np.diff(replay.tips, axis=0), axis=2)

        def joint_message(i: tuple[int, int]) -> str:
            n, j = i
            return (
                f"joint step {step[i]:.3f} rad > {self.max_joint_step:g} rad at sample {n + 1} "
                f"{describe_column(replay.model, j)} {replay.where(n + 1)}"
            )

        def tip_message(i: tuple[int, int]) -> str:
            n, f = i
            return (
                f"finger {f + 1}'s tip jumps {tip_step[i]:.4f} m > {self.max_tip_step:.4g} m at sample {n + 1} "
                f"{replay.where(n + 1)}"
            )

        a, count_a = first_violations(
            self.kind,
            step > self.max_joint_step,
            step,
            self.max_joint_step,
            joint_message,
            lambda i: finger_of_column(replay.model, i[1]),
        )
        b, count_b = first_violations(self.kind, tip_step > self.max_tip_step, tip_step, self.max_tip_step, tip_message)
        return LimitRow(self.kind, float(step.max()), self.max_joint_step, a + b, count_a + count_b, tip_step)


@dataclass(frozen=True)
class SingularityLimit(Limit):
    """Each finger Jacobian's smallest singular value at least ``threshold`` [m]."""

    model: ContactModel = field(repr=False, compare=False)
    threshold: float = 1e-3
    kind: ClassVar[str] = "singularity"
    bound_field: ClassVar[str] = "threshold"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest singular value over the fingers and samples."""
        cols = [i - 1 for i in replay.fingers]
        sigma = replay.sigma[:, cols]
        bad = sigma < self.threshold

        def message(i: tuple[int, int]) -> str:
            return (
                f"finger {cols[i[1]] + 1}'s Jacobian reaches sigma_min = {sigma[i]:.2e} "
                f"(at least {self.threshold:.2e} asked) {replay.where(i[0])}"
            )

        found, count = first_violations(self.kind, bad, sigma, self.threshold, message, lambda i: cols[i[1]] + 1)
        return LimitRow(self.kind, float(sigma.min(initial=np.inf)), self.threshold, found, count)
