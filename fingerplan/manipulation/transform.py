r"""The fitted-to-joint transform (thesis eq. 4.21, 4.23): joint angles along a fitted trajectory.

:func:`joint_trajectory` turns a :class:`~fingerplan.manipulation.trajectory.FittedTrajectory`
into joint angles, the position-level form of (4.21), (4.23): at every sample each
fingertip's palm target is solved by Newton on Pinocchio's forward kinematics,
warm-started from the previous sample, so the joints never drift. The rate formula
:math:`\dot q_i = J_i^{-1} \dot p_i` is evaluated beside it as a check
(:attr:`JointTrajectory.rate_error`). Singular Jacobians, joint limits and jumps between
IK branches stop the transform with a named error instead of producing a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import (
    JointLimitError,
    SingularConfigurationError,
    TransformError,
    UnreachableError,
)
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.model.hand import Hand

__all__ = ["JointTrajectory", "joint_trajectory"]


@dataclass(frozen=True)
class JointTrajectory:
    r"""Joint angles along a :class:`FittedTrajectory`.

    Attributes:
        t: Times [s].
        q: Configurations [rad], ``(N, nq)``.
        residual: Largest IK residual [m] over all samples and fingers.
        rate_error: Largest difference [rad/s] between the finite-difference joint
            rates and :math:`J^{-1} \dot p` (central differences inside phases).
        sigma_min: Smallest singular value of a finger Jacobian along the trajectory.
    """

    t: FloatArray
    q: FloatArray
    residual: float
    rate_error: float
    sigma_min: float


def joint_trajectory(
    hand: Hand,
    traj: FittedTrajectory,
    q0: Any,
    singular_threshold: float = 1e-3,
    max_joint_step: float = 0.35,
) -> JointTrajectory:
    """Solve the joints of every sample (position-level fitted-to-joint transform).

    Args:
        hand: The hand.
        traj: The sampled trajectory.
        q0: Configuration at the first sample (it must reach the first targets).
        singular_threshold: Smallest admissible singular value of a finger Jacobian.
        max_joint_step: Largest admissible joint change [rad] between samples (a bigger
            one means the IK jumped to another branch).

    Raises:
        TransformError: at the first sample where a target is out of reach, a finger
            passes near a singularity, a joint leaves its limits or jumps by more than
            ``max_joint_step``; it names the finger, the subsegment and the time.
    """
    targets = traj.tips_palm()
    q_start = hand.check_q(q0).copy()
    n_samples = len(traj)
    out = np.repeat(q_start[None, :], n_samples, axis=0)
    # Fast path: the closed form of the thesis finger for all samples at once, checked
    # below with Pinocchio's forward kinematics at every sample.
    fast = True
    for f in hand.fingers:
        path = hand.analytic_ik_path(f.index, targets[:, f.index - 1], q_start[list(f.q_indices)])
        if path is None:
            fast = False
            break
        out[:, list(f.q_indices)] = path
    if fast:
        tips, jac = _tips_and_jacobians(hand, out)
        residual = np.linalg.norm(tips - targets, axis=2)
        fast = bool(np.max(residual) <= 1e-11)
    if not fast:
        out = _newton_path(hand, traj, targets, q_start, max_joint_step)
        tips, jac = _tips_and_jacobians(hand, out)
        residual = np.linalg.norm(tips - targets, axis=2)
    sigma = np.linalg.svd(jac, compute_uv=False)[..., -1]  # (N, F)
    # Find the first sample that breaks a rule (vectorised); _check_sample names it.
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    bad = np.any(sigma < singular_threshold, axis=1) | np.any((out < lo - 1e-12) | (out > hi + 1e-12), axis=1)
    bad[1:] |= np.any(np.abs(np.diff(out, axis=0)) > max_joint_step, axis=1)
    for n in np.flatnonzero(bad)[:1]:
        _check_sample(hand, traj, out, int(n), sigma[n], singular_threshold, max_joint_step)
    rate = _rate_error(traj, out, targets, jac, hand)
    return JointTrajectory(traj.t.copy(), out, float(np.max(residual)), rate, float(np.min(sigma)))


def _tips_and_jacobians(hand: Hand, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Fingertips ``(N, F, 3)`` and 3x3 fingertip Jacobians ``(N, F, 3, 3)`` at every configuration."""
    model, data = hand.model, hand.data
    fids = [model.getFrameId(f.tip_frame) for f in hand.fingers]
    cols = [
        slice(f.q_indices[0], f.q_indices[0] + 3)
        if list(f.q_indices) == list(range(f.q_indices[0], f.q_indices[0] + 3))
        else list(f.q_indices)
        for f in hand.fingers
    ]
    tips = np.empty((q.shape[0], len(fids), 3))
    jac = np.empty((q.shape[0], len(fids), 3, 3))
    frame = pin.LOCAL_WORLD_ALIGNED
    for n, qn in enumerate(q):
        pin.computeJointJacobians(model, data, qn)
        pin.updateFramePlacements(model, data)
        for k, fid in enumerate(fids):
            tips[n, k] = data.oMf[fid].translation
            jac[n, k] = pin.getFrameJacobian(model, data, fid, frame)[:3, cols[k]]
    return tips, jac


def _check_sample(
    hand: Hand,
    traj: FittedTrajectory,
    q: FloatArray,
    n: int,
    sigma: FloatArray,
    singular_threshold: float,
    max_joint_step: float,
) -> None:
    sub, t = traj.subsegment_at(n), float(traj.t[n])
    for k, f in enumerate(hand.fingers):
        idx = list(f.q_indices)
        if sigma[k] < singular_threshold:
            exc = SingularConfigurationError(f.index, q[n, idx].tolist(), float(sigma[k]), singular_threshold)
            raise TransformError(f.index, sub, t, f"{traj.where(n)}: " + str(exc))
        try:
            hand.check_limits(q[n], f.index)
        except JointLimitError as exc:
            raise TransformError(f.index, sub, t, f"{traj.where(n)}: " + str(exc)) from exc
        if n > 0:
            jump = float(np.max(np.abs(q[n, idx] - q[n - 1, idx])))
            if jump > max_joint_step:
                reason = f"joints jump by {jump:.3f} rad: the inverse kinematics changed branch"
                raise TransformError(f.index, sub, t, f"{traj.where(n)}: " + reason)


def _newton_path(
    hand: Hand, traj: FittedTrajectory, targets: FloatArray, q_start: FloatArray, max_joint_step: float
) -> FloatArray:
    """Newton on Pinocchio FK at every sample, warm-started from the previous one (any hand)."""
    q = q_start.copy()
    out = np.empty((len(traj), hand.nq))
    for n in range(len(traj)):
        for f in hand.fingers:
            idx = list(f.q_indices)
            try:
                ik = hand.inverse_kinematics(f.index, targets[n, f.index - 1], q_init=q[idx], check_limits=False)
            except (UnreachableError, SingularConfigurationError) as exc:
                sub, t = traj.subsegment_at(n), float(traj.t[n])
                raise TransformError(f.index, sub, t, f"{traj.where(n)}: " + str(exc)) from exc
            q[idx] = ik.q
        out[n] = q
    return out


def _rate_error(traj: FittedTrajectory, q: FloatArray, targets: FloatArray, jac: FloatArray, hand: Hand) -> float:
    """Largest gap between central-difference joint rates and J^-1 p_dot, inside phases."""
    n = len(traj)
    if n < 3:
        return 0.0
    inner = np.flatnonzero((traj.phase[:-2] == traj.phase[1:-1]) & (traj.phase[2:] == traj.phase[1:-1])) + 1
    if inner.size == 0:
        return 0.0
    h = (traj.t[inner + 1] - traj.t[inner - 1])[:, None, None]
    p_dot = (targets[inner + 1] - targets[inner - 1]) / h  # (M, F, 3)
    worst = 0.0
    for k, f in enumerate(hand.fingers):
        idx = list(f.q_indices)
        q_dot = (q[inner + 1][:, idx] - q[inner - 1][:, idx]) / h[:, :, 0]
        formula = np.linalg.solve(jac[inner, k], p_dot[:, k, :, None])[..., 0]
        worst = max(worst, float(np.max(np.abs(q_dot - formula))))
    return worst
