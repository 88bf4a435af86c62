r"""The fitted-to-joint transform (thesis eq. 4.21, 4.23): joint angles along a fitted trajectory.

`joint_trajectory()` turns a [`FittedTrajectory`][fingerplan.manipulation.trajectory.FittedTrajectory]
into joint angles through the fingers' Pinocchio Jacobians, for any hand. At every sample
each finger starts from its joints at the previous sample and takes Newton steps on
Pinocchio's forward kinematics toward its fingertip target:

* the first step is (4.21)'s rate formula, $\Delta q_i = J_i^{-1} \Delta p_i$, with
  the previous sample's position error added (closed-loop correction), so that the joints
  never drift;
* for a finger with more than three joints the step is a small QP (osqp): the least joint
  motion with a gentle pull toward the middle of the limits (joint centring), subject to
  $J \Delta q = r$, the joint limits as bounds and at most ``max_joint_step`` from
  the previous sample: the spare motion is spent away from the limits, not walking into one
  (a finger already on its target, e.g. one holding the object while another relocates,
  keeps its joints: spare motion there would spin its fingertip about the contact); given
  a ``clearance`` (`Clearance`), its nearest link pairs are kept ``margin`` apart too, or
  no closer than they are, where the target leaves a step that does so;
* near a singularity (smallest singular value below ``singular_threshold``) the step is
  damped least squares;
* further steps (minimum-norm Newton, tiny) refine the position until the fingertip is
  within ``tol`` of its target.

For a hand whose fingers all have three joints, the samples are first solved 4096 at a
time, coarse to fine: Newton's method on batched forward kinematics
([`Hand.fingertips_and_jacobians_many()`][fingerplan.model.hand.Hand.fingertips_and_jacobians_many]),
every 32nd sample from the last joints solved, then every 4th and then all, each from the
cubic Hermite interpolation of the coarser level's joints (their slopes from its
Jacobians), each step shortened to ``max_joint_step``, only the samples not yet within
``tol`` stepping on. Its result is taken only if every fingertip is within ``tol`` and the
joints move continuously from the first configuration (no joint changes by more than
``max_joint_step`` between samples): then it is the solution the sample-by-sample
continuation reaches, to round-off (the tests compare the two), at a fraction of the
cost. Otherwise, and for any other hand, the samples are solved one after the other as above.

A target that cannot be reached, a singular finger, a joint beyond its limits or a jump of
more than ``max_joint_step`` between samples stops the transform with a named error
(finger, subsegment, time, phase) instead of producing a trajectory. The rate formula is
evaluated beside it as a check (`JointTrajectory.rate_error`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sparse
from scipy.interpolate import CubicHermiteSpline

from fingerplan._batched import smallest_singular_values, solve3
from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import InvalidInputError, JointLimitError, SingularConfigurationError, TransformError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.model.hand import Finger, Hand

__all__ = ["CLEARANCE_ROWS", "Clearance", "JointTrajectory", "RedundantStep", "joint_trajectory"]

#: How many link pairs, the nearest, a redundant finger's step keeps clear at once.
CLEARANCE_ROWS = 4

_INFINITY = 1e30  # osqp's bound for "none"

#: ``clearance(finger, q)``: the distances [m] of the finger's link pairs nearer than the
#: margin (times 4) and their gradients in all joints ``(m, nq)``; with the margin, the
#: ``clearance`` argument of `joint_trajectory()`.
Clearance = Callable[[int, FloatArray, float], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class JointTrajectory:
    r"""Joint angles along a [`FittedTrajectory`][fingerplan.manipulation.trajectory.FittedTrajectory].

    Attributes:
        t: Times [s].
        q: Configurations [rad], ``(N, nq)``.
        residual: Largest fingertip position error [m] over all samples and fingers.
        rate_error: Largest gap [m/s] between the fingertip velocity that the joints'
            central-difference rates produce, $J \dot q$, and the planned one
            $\dot p$ (inside phases): the rate formula (4.21) as a check.
        sigma_min: Smallest singular value of a finger Jacobian along the trajectory.
        qd: Joint velocities [rad/s] of the time law
            ([`time_parametrise()`][fingerplan.manipulation.timing.time_parametrise]), None before it.
        qdd: Joint accelerations [rad/s^2] of the time law, None before it.
    """

    t: FloatArray
    q: FloatArray
    residual: float
    rate_error: float
    sigma_min: float
    qd: FloatArray | None = None
    qdd: FloatArray | None = None

    def timed_rows(self, rows: Any) -> JointTrajectory:
        """The samples ``rows`` of this trajectory with its time law (its error figures kept).

        Raises:
            InvalidInputError: it has no time law yet (time-parametrise it first).
        """
        if self.qd is None or self.qdd is None:
            raise InvalidInputError("the joint trajectory has no time law (qd, qdd): time-parametrise it first", None)
        return JointTrajectory(
            self.t[rows], self.q[rows], self.residual, self.rate_error, self.sigma_min, self.qd[rows], self.qdd[rows]
        )


class RedundantStep:
    r"""The step QP of one finger with more than three joints (set up once, updated per step).

    $\min \tfrac12 \Delta q^T (W_c + I) \Delta q + (W_c (q - \bar q))^T \Delta q$
    subject to $J \Delta q = r$ and the bounds: the least joint motion, with a gentle
    pull toward the middle of the limits $\bar q$ ($W_c$ = ``weight`` over each
    joint's range squared). Up to `CLEARANCE_ROWS` clearance rows
    $d_k + g_k^T \Delta q \ge \min(m, d_k)$ keep the nearest link pairs at least the
    margin $m$ apart, or no closer than they are (distances $d_k$, joint gradients $g_k$).
    """

    def __init__(self, f: Finger, weight: float = 1e-2) -> None:
        n = f.num_joints
        self.n = n
        self.mid = 0.5 * (f.lower + f.upper)
        self.lower, self.upper = f.lower, f.upper
        span = np.maximum(f.upper - f.lower, 1e-6)
        self.w = weight / span**2
        P = sparse.diags(self.w + 1.0, format="csc")
        A = sparse.csc_matrix(np.vstack([np.ones((3, n)), np.eye(n), np.ones((CLEARANCE_ROWS, n))]))
        rows = 3 + n + CLEARANCE_ROWS
        self.prob = osqp.OSQP()
        self.prob.setup(
            P,
            np.zeros(n),
            A,
            -np.ones(rows),
            np.ones(rows),
            verbose=False,
            eps_abs=1e-12,
            eps_rel=1e-12,
            polishing=True,
            max_iter=20000,
        )

    def __call__(
        self,
        q: FloatArray,
        jac: FloatArray,
        r: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        clear: tuple[FloatArray, FloatArray, float] | None = None,
    ) -> FloatArray | None:
        """The step that reaches ``q + dq`` within ``[lower, upper]``, or None if none exists.

        ``clear``: distances, their gradients in the finger's joints ``(m, n)`` and the
        margin; the `CLEARANCE_ROWS` nearest pairs are kept clear.
        """
        g = np.zeros((CLEARANCE_ROWS, self.n))
        lo_c = np.full(CLEARANCE_ROWS, -_INFINITY)
        if clear is not None and len(clear[0]):
            d, grad, margin = clear
            near = np.argsort(d)[:CLEARANCE_ROWS]
            g[: len(near)] = grad[near]
            lo_c[: len(near)] = np.minimum(margin, d[near]) - d[near]
        values = np.column_stack([jac.T, np.ones(self.n), g.T]).ravel()  # per column: J's 3 rows, 1, clearances
        lo = np.concatenate([r, lower - q, lo_c])
        hi = np.concatenate([r, upper - q, np.full(CLEARANCE_ROWS, _INFINITY)])
        if np.any(lo[3 : 3 + self.n] > hi[3 : 3 + self.n]):
            return None
        self.prob.update(q=self.w * (q - self.mid), l=lo, u=hi, Ax=values)
        res = self.prob.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return None
        return np.asarray(res.x, dtype=float)


def joint_trajectory(
    hand: Hand,
    traj: FittedTrajectory,
    q0: Any,
    singular_threshold: float = 1e-3,
    max_joint_step: float = 0.35,
    tol: float = 1e-13,
    max_iter: int = 12,
    context: PlanningContext | None = None,
    clearance: Clearance | None = None,
    margin: float = 0.0,
) -> JointTrajectory:
    """Solve the joints of every sample through the finger Jacobians (see the module documentation).

    Args:
        hand: The hand.
        traj: The sampled trajectory.
        q0: Configuration at the first sample (it must reach the first targets).
        singular_threshold: Smallest admissible singular value of a finger Jacobian.
        max_joint_step: Largest admissible joint change [rad] between samples.
        tol: Fingertip position tolerance [m] of the Newton refinement.
        max_iter: Newton steps per sample at most.
        context: A [`PlanningContext`][fingerplan.manipulation.context.PlanningContext]
            checked (progress, time budget) at every chunk of samples, or None.
        clearance: The link distances of a finger and their gradients (`Clearance`, e.g. a
            [`LinkClearance`][fingerplan.model.link_clearance.LinkClearance]): a redundant
            finger's steps keep its nearest link pairs ``margin`` [m] apart where they can
            (where the fingertip target leaves no such step, the step without them is taken
            and the verifier judges the result). None: no clearance rows.
        margin: The clearance [m] those steps keep.

    Raises:
        TransformError: at the first sample where a target is out of reach, a finger
            passes near a singularity, a joint leaves its limits or jumps by more than
            ``max_joint_step``; it names the finger, the subsegment, the time and the phase.
    """
    max_joint_step = as_positive("max_joint_step", max_joint_step)
    targets = traj.tips_palm()
    q = hand.check_q(q0).copy()
    solved = None
    if all(f.num_joints == 3 for f in hand.fingers):
        solved = _solve_at_once(hand, targets, q, max_joint_step, tol, context=context)
    if solved is None:
        kept = None if clearance is None else (clearance, float(margin))
        solved = _solve_in_turn(hand, traj, targets, q, max_joint_step, tol, max_iter, context, kept)
    out, tips_out, jac_out = solved
    residual = float(np.max(np.linalg.norm(tips_out - targets, axis=2)))
    sigma = np.column_stack([smallest_singular_values(j) for j in jac_out])  # (N, F)
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    bad = np.any(sigma < singular_threshold, axis=1) | np.any((out < lo - 1e-12) | (out > hi + 1e-12), axis=1)
    bad[1:] |= np.any(np.abs(np.diff(out, axis=0)) > max_joint_step, axis=1)
    for n in np.flatnonzero(bad)[:1]:
        _check_sample(hand, traj, out, int(n), sigma[n], singular_threshold, max_joint_step)
    rate = _rate_error(traj, out, targets, jac_out, hand)
    return JointTrajectory(traj.t.copy(), out, residual, rate, float(np.min(sigma)))


def _solve_in_turn(
    hand: Hand,
    traj: FittedTrajectory,
    targets: FloatArray,
    q: FloatArray,
    max_joint_step: float,
    tol: float,
    max_iter: int,
    context: PlanningContext | None = None,
    kept: tuple[Clearance, float] | None = None,
) -> tuple[FloatArray, FloatArray, list[FloatArray]]:
    """Sample by sample, each from the previous one's joints: the joints, fingertips and Jacobians.

    ``kept``: the clearance function and margin of `joint_trajectory()`.
    """
    fingers = hand.fingers
    cols = [list(f.q_indices) for f in fingers]
    square = [k for k, f in enumerate(fingers) if f.num_joints == 3]
    square_cols = [c for k in square for c in cols[k]]
    qps = {k: RedundantStep(f) for k, f in enumerate(fingers) if f.num_joints > 3}
    kinematics = hand.fingertips_and_jacobians  # one FK pass: every fingertip and Jacobian
    n_samples = len(traj)
    out = np.empty((n_samples, hand.nq))
    jac_out = [np.empty((n_samples, 3, f.num_joints)) for f in fingers]
    tips_out = np.empty((n_samples, len(fingers), 3))
    tips, jacs = kinematics(q)
    for n in range(n_samples):
        if context is not None and n % 256 == 0:
            context.check("transform", n, n_samples)
        # Every joint stays within max_joint_step of its previous sample (and within its limits).
        lower = np.maximum(hand.model.lowerPositionLimit, q - max_joint_step)
        upper = np.minimum(hand.model.upperPositionLimit, q + max_joint_step)
        for it in range(max_iter + 1):
            # The first step uses the previous sample's FK and Jacobians: (4.21) with the
            # position error fed back; the next ones are Newton's refinement.
            r = targets[n] - tips
            err = np.linalg.norm(r, axis=1)
            if float(err.max()) <= tol:
                break
            if it == max_iter:
                k = int(np.argmax(err))
                reason = f"the fingertip target is out of reach (off by {err[k]:.2e} m after {max_iter} Newton steps)"
                raise TransformError(k + 1, traj.subsegment_at(n), float(traj.t[n]), f"{traj.where(n)}: {reason}")
            if square:
                q[square_cols] += _square_steps(np.array([jacs[k] for k in square]), r[square], max_joint_step)
            for k, qp in qps.items():
                if err[k] <= tol:
                    continue  # on its target: a held finger keeps its joints (no spin about its contact)
                step = None
                if it == 0 and kept is not None:
                    d, grad = kept[0](fingers[k].index, q, 4.0 * kept[1])
                    step = qp(q[cols[k]], jacs[k], r[k], lower[cols[k]], upper[cols[k]], (d, grad[:, cols[k]], kept[1]))
                if step is None:
                    step = _step(jacs[k], r[k], q[cols[k]], qp if it == 0 else None, lower[cols[k]], upper[cols[k]])
                if step is None:
                    reason = "no joint step within the limits reaches the fingertip target"
                    raise TransformError(k + 1, traj.subsegment_at(n), float(traj.t[n]), f"{traj.where(n)}: {reason}")
                q[cols[k]] += step
            tips, jacs = kinematics(q)
        # The loop ends with FK at the sample's final joints: keep it for the checks.
        out[n], tips_out[n] = q, tips
        for k in range(len(fingers)):
            jac_out[k][n] = jacs[k]
    return out, tips_out, jac_out


def _solve_at_once(
    hand: Hand,
    targets: FloatArray,
    q0: FloatArray,
    max_joint_step: float,
    tol: float,
    chunk: int = 4096,
    strides: tuple[int, ...] = (32, 4, 1),
    context: PlanningContext | None = None,
) -> tuple[FloatArray, FloatArray, list[FloatArray]] | None:
    """The samples ``chunk`` at a time (three-joint fingers): Newton on the batched kinematics, coarse to fine.

    In each chunk every ``strides[0]``-th sample (and the last) is solved first, each from
    the joints of the previous chunk's last sample (``q0`` for the first); then every
    ``strides[1]``-th and so on, each level starting from the cubic Hermite interpolation
    of the coarser one's joints and slopes ``dq/dn = J^-1 dp/dn`` (central differences of
    the targets over the samples). Each Newton step is shortened to at most
    ``max_joint_step`` a joint. The result is taken only if every fingertip is within
    ``tol`` of its target and the joints move continuously from ``q0`` (no joint changes
    by more than ``max_joint_step`` between neighbouring samples): then it is the solution
    `_solve_in_turn()` continues to, sample by sample (the same to round-off). None
    otherwise, or for a hand the batched kinematics do not cover.
    """
    cols = [c for f in hand.fingers for c in f.q_indices]
    q = np.empty((len(targets), len(q0)))
    tips = np.empty(targets.shape)
    jacs = np.empty((*targets.shape, 3))  # (N, F, 3, 3)
    last = q0
    for start in range(0, len(targets), chunk):
        if context is not None:
            context.check("transform", start, len(targets))
        part = slice(start, start + chunk)
        goal = targets[part]
        slope = np.gradient(goal, axis=0) if len(goal) > 1 else np.zeros_like(goal)
        levels = [np.unique(np.append(np.arange(0, len(goal), s), len(goal) - 1)) for s in strides]
        guess = np.tile(last, (len(levels[0]), 1))
        for at, finer in zip(levels, [*levels[1:], None]):
            solved = _newton_at_once(hand, goal[at], guess, cols, max_joint_step, tol)
            if solved is None:
                return None
            qc, tc, jc = solved
            if finer is not None:
                rates = solve3(jc, slope[at]).reshape(len(at), -1)  # dq/dn of the fingers' joints
                guess = np.tile(last, (len(finer), 1))
                guess[:, cols] = CubicHermiteSpline(at, qc[:, cols], rates)(finer) if len(at) > 1 else qc[:, cols]
        if not float(np.max(np.abs(np.diff(np.vstack([last, qc]), axis=0)))) <= max_joint_step:
            return None
        q[part], tips[part], jacs[part], last = qc, tc, jc, qc[-1]
    return q, tips, [jacs[:, k] for k in range(len(hand.fingers))]


def _newton_at_once(
    hand: Hand,
    goal: FloatArray,
    q: FloatArray,
    cols: list[int],
    max_joint_step: float,
    tol: float,
    max_iter: int = 40,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Newton from the joints ``q`` (``(M, nq)``, changed in place) to the fingertip targets ``goal``, all at once.

    Only the samples not yet within ``tol`` take a step (and their kinematics anew). The
    joints, fingertips ``(M, F, 3)`` and Jacobians ``(M, F, 3, 3)`` at the end, or None if
    some sample does not get within ``tol`` in ``max_iter`` steps (or a Jacobian is singular).
    """
    tips, jacs = np.empty(goal.shape), np.empty((*goal.shape, 3))
    active = np.arange(len(goal))
    for _ in range(max_iter + 1):
        got = hand.fingertips_and_jacobians_many(q[active])
        if got is None:
            return None
        tips[active], jacs[active] = got[0], np.stack(got[1], axis=1)
        r = goal[active] - tips[active]
        err = np.sqrt(np.einsum("mfi,mfi->mf", r, r)).max(axis=1)
        going = ~(err <= tol)
        if not going.any():
            return q, tips, jacs
        active, r = active[going], r[going]
        steps = solve3(jacs[active], r)  # (M', F, 3)
        if not np.all(np.isfinite(steps)):  # a singular Jacobian, or NaN
            return None
        longest = np.max(np.abs(steps), axis=(1, 2))
        shorten = max_joint_step / np.maximum(longest, max_joint_step)
        q[np.ix_(active, cols)] += (steps * shorten[:, None, None]).reshape(len(active), -1)
    return None


def _square_steps(jac: FloatArray, r: FloatArray, max_step: float) -> FloatArray:
    """Newton steps of every three-joint finger at once, ``(F, 3, 3)`` Jacobians; damped where near singular."""
    try:
        steps = np.linalg.solve(jac, r[..., None])[..., 0]
    except np.linalg.LinAlgError:
        steps = np.full(r.shape, np.inf)
    for k in np.flatnonzero(~np.all(np.abs(steps) <= max_step, axis=1)):
        # Near a singularity the exact step explodes: damped least squares instead.
        steps[k] = jac[k].T @ np.linalg.solve(jac[k] @ jac[k].T + 1e-6 * np.eye(3), r[k])
    return np.asarray(steps, dtype=float).ravel()


def _step(
    jac: FloatArray,
    r: FloatArray,
    q: FloatArray,
    redundant: RedundantStep | None,
    lower: FloatArray,
    upper: FloatArray,
) -> FloatArray | None:
    """One step of a finger with spare joints: the QP's (first step of a sample) or minimum-norm Newton."""
    if redundant is not None:
        return redundant(q, jac, r, lower, upper)
    return jac.T @ np.linalg.solve(jac @ jac.T + 1e-18 * np.eye(3), r)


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
            raise TransformError(f.index, sub, t, f"{traj.where(n)}: {exc}")
        try:
            hand.check_limits(q[n], f.index)
        except JointLimitError as exc:
            raise TransformError(f.index, sub, t, f"{traj.where(n)}: {exc}") from exc
        if n > 0:
            jump = float(np.max(np.abs(q[n, idx] - q[n - 1, idx])))
            if jump > max_joint_step:
                reason = f"joints jump by {jump:.3f} rad between samples (at most {max_joint_step} allowed)"
                raise TransformError(f.index, sub, t, f"{traj.where(n)}: {reason}")


def _rate_error(traj: FittedTrajectory, q: FloatArray, targets: FloatArray, jac: list[FloatArray], hand: Hand) -> float:
    """Largest gap [m/s] between J q_dot (central differences) and p_dot, inside phases."""
    n = len(traj)
    if n < 3:
        return 0.0
    inner = np.flatnonzero((traj.phase[:-2] == traj.phase[1:-1]) & (traj.phase[2:] == traj.phase[1:-1])) + 1
    if inner.size == 0:
        return 0.0
    h = traj.t[inner + 1] - traj.t[inner - 1]
    worst = 0.0
    for k, f in enumerate(hand.fingers):
        idx = list(f.q_indices)
        q_dot = (q[inner + 1][:, idx] - q[inner - 1][:, idx]) / h[:, None]
        p_dot = (targets[inner + 1, k] - targets[inner - 1, k]) / h[:, None]
        produced = np.einsum("nij,nj->ni", jac[k][inner], q_dot)
        worst = max(worst, float(np.max(np.linalg.norm(produced - p_dot, axis=1))))
    return worst
