r"""Inverse kinematics of a hand's fingers: damped Newton within the joint limits.

The solver behind [`Hand.inverse_kinematics()`][fingerplan.model.hand.Hand.inverse_kinematics]
and [`Hand.inverse_kinematics_many()`][fingerplan.model.hand.Hand.inverse_kinematics_many]:
$\Delta q = J^T (J J^T + \lambda^2 I)^{-1} r$ on the hand's forward kinematics, each
iterate kept within the joint limits (an active set), warm-started or from several seeds
(the hand's own first guess, the middle of the limits, a grid about it: when the first
two fail, the grid's starts are screened all at once on the batched kinematics, and a
target none of them comes near is out of reach without a Newton run each); for a finger
with more than three joints the spare motion keeps the joints near the middle of their limits.
The functions take the hand as a `KinematicHand`: what they read of it, so that this
module needs nothing of [`fingerplan.model.hand`][fingerplan.model.hand] (which calls it).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np
import pinocchio as pin

from fingerplan._batched import smallest_singular_values
from fingerplan._validation import FloatArray, as_vector
from fingerplan.errors import SingularConfigurationError, UnreachableError
from fingerplan.model.chains import FingerChains

__all__ = ["FingerJoints", "IKResult", "KinematicHand", "inverse_kinematics", "inverse_kinematics_many"]


@dataclass(frozen=True)
class IKResult:
    """Result of `Hand.inverse_kinematics()`.

    Attributes:
        q: The finger's joint angles [rad].
        residual: Fingertip position error [m].
        iterations: Newton iterations used.
        sigma_min: Smallest singular value of the Jacobian at ``q``.
    """

    q: FloatArray
    residual: float
    iterations: int
    sigma_min: float


class FingerJoints(Protocol):
    """What the inverse kinematics reads of a finger ([`Finger`][fingerplan.model.hand.Finger] is one)."""

    @property
    def index(self) -> int:
        """1-based finger number."""
        ...

    @property
    def q_indices(self) -> tuple[int, ...]:
        """Positions of the finger's joints in the hand's configuration vector."""
        ...

    @property
    def lower(self) -> FloatArray:
        """Lower joint limits [rad]."""
        ...

    @property
    def upper(self) -> FloatArray:
        """Upper joint limits [rad]."""
        ...

    @property
    def base(self) -> pin.SE3:
        """Placement of the first joint in the palm frame."""
        ...

    @property
    def num_joints(self) -> int:
        """Number of joints of the finger."""
        ...


FingerT = TypeVar("FingerT", bound=FingerJoints)


class KinematicHand(Protocol[FingerT]):
    """What the inverse kinematics reads of a hand ([`Hand`][fingerplan.model.hand.Hand] is one).

    The solver is the hand's own, moved out of its class: it reads the hand's internals
    (the hand's first guess, its batched chains, its unvalidated fingertip kinematics) as
    the hand's methods did.
    """

    singular_threshold: float
    _ik_seed: Callable[[FingerT, FloatArray], FloatArray | None] | None
    _chains: FingerChains | None

    @property
    def nq(self) -> int:
        """Size of the hand's configuration vector."""
        ...

    def finger(self, i: int) -> FingerT:
        """Finger ``i`` (1-based)."""
        ...

    def reach(self, i: int) -> float:
        """Finger ``i``'s reach [m] from its first joint at most."""
        ...

    def neutral(self) -> FloatArray:
        """The configuration with every joint at the middle of its limits."""
        ...

    def set_finger_q(self, q: FloatArray, i: int, qi: Any) -> FloatArray:
        """A copy of ``q`` with finger ``i``'s joints set to ``qi``."""
        ...

    def check_limits(self, q: Any, i: int | None = None) -> None:
        """Raise `JointLimitError` if a joint (of finger ``i``, or any) is out of limits."""
        ...

    def _tip_and_jacobian(self, qv: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        """Fingertip ``i`` and its 3 x n Jacobian at a validated configuration."""
        ...


def inverse_kinematics(
    hand: KinematicHand[FingerT],
    i: int,
    target: Any,
    q_init: Any | None = None,
    tol: float = 1e-13,
    max_iter: int = 200,
    check_limits: bool = True,
) -> IKResult:
    """Joint angles that put fingertip ``i`` at ``target`` (palm frame): `Hand.inverse_kinematics()`.

    Raises:
        UnreachableError: no start converges (out of reach).
        SingularConfigurationError: the answer is at a singular configuration.
        JointLimitError: with ``check_limits``, the answer is outside the limits
            (only possible from a ``q_init`` outside them).
    """
    f = hand.finger(i)
    p_target = as_vector("target", target, 3)
    starts = [as_vector("q_init", q_init, f.num_joints)] if q_init is not None else list(_seeds(hand, f, p_target))
    best = _search(hand, f, p_target, starts, tol, max_iter, clip=q_init is None)
    return _finish(hand, i, p_target, best, tol, check_limits)


#: The best start of a search: its residual, joints, iterations and Jacobian (None: none converged or ran).
Best = tuple[float, FloatArray, int, FloatArray | None]


def _search(
    hand: KinematicHand[FingerT],
    f: FingerT,
    target: FloatArray,
    starts: list[FloatArray],
    tol: float,
    max_iter: int,
    clip: bool,
) -> Best:
    """Damped Newton from each of ``starts`` in turn until one converges: the best found."""
    best: Best = (np.inf, 0.5 * (f.lower + f.upper), 0, None)
    for n, start in enumerate(starts):
        if n == SEQUENTIAL_STARTS and not _any_start_nears(hand, f, target, starts[n:]):
            break  # no later start gets near it, all tried at once: out of reach
        qf, err, it, jac = _newton(hand, f, target, start, tol, max_iter, clip=clip)
        if err < best[0]:
            best = (err, qf, it, jac)
        if err <= max(tol, 1e-10):
            break
    return best


def _finish(
    hand: KinematicHand[FingerT], i: int, target: FloatArray, best: Best, tol: float, check_limits: bool
) -> IKResult:
    """The search's answer, or the error that says why there is none."""
    err, qf, it, best_jac = best
    if err > max(tol, 1e-10) or best_jac is None:  # no start converged (a converged one has its Jacobian)
        reach = float(np.linalg.norm(hand.finger(i).base.actInv(target)))
        raise UnreachableError(
            f"inverse kinematics did not converge (target {reach:.4f} m from the base)", i, target.tolist(), err
        )
    smin = float(np.linalg.svd(best_jac, compute_uv=False)[-1])  # at qf, from Newton's last step
    if smin < hand.singular_threshold:
        raise SingularConfigurationError(i, qf.tolist(), smin, hand.singular_threshold)
    f = hand.finger(i)
    if check_limits and (np.any(qf < f.lower - 1e-12) or np.any(qf > f.upper + 1e-12)):
        hand.check_limits(hand.set_finger_q(hand.neutral(), i, qf), i)  # raises, naming the joint
    return IKResult(qf, err, it, smin)


def inverse_kinematics_many(
    hand: KinematicHand[FingerT], i: int, targets: Any, q_init: Any, tol: float = 1e-13, max_iter: int = 60
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Warm-started IK of finger ``i`` for many targets ``(M, 3)`` at once: `Hand.inverse_kinematics_many()`."""
    if hand._chains is None:
        return None
    f = hand.finger(i)
    targets = np.asarray(targets, dtype=float).reshape(-1, 3)
    m, cols = len(targets), list(f.q_indices)
    q = np.zeros((m, hand.nq))
    q[:, cols] = as_vector("q_init", q_init, f.num_joints)
    lam2 = _damping(hand, f)
    for _ in range(max_iter + 1):
        tips, jac = hand._chains.tip_and_jacobian(f.index - 1, q)
        r = targets - tips
        err = np.sqrt(np.einsum("ij,ij->i", r, r))
        if not float(np.max(err, initial=0.0)) > tol:  # every target reached (or NaN: stop)
            break
        q[:, cols] += _damped_steps(jac, r, lam2)
    sigma = smallest_singular_values(jac)
    ok = (err <= max(tol, 1e-10)) & (sigma >= hand.singular_threshold)
    return q[:, cols], ok, sigma


#: Cold starts tried one by one before the rest are screened together (`_any_start_nears()`).
SEQUENTIAL_STARTS = 2


def _any_start_nears(
    hand: KinematicHand[FingerT], f: FingerT, target: FloatArray, starts: list[FloatArray], iterations: int = 40
) -> bool:
    """Whether damped Newton, clipped to the limits, from any of ``starts`` (all at once) comes near ``target``.

    Near: within 1e-4 of the finger's reach at some step of at most ``iterations``; not
    near once the nearest start has come less than 1 % nearer in 8 steps. A cheap screen of
    the 3^n grid of starts (80 for a four-joint finger) that a target out of reach inside
    the reach sphere would otherwise cost a Newton run each. True for a hand without
    batched kinematics (no screen).
    """
    if hand._chains is None or not starts:
        return True
    cols = list(f.q_indices)
    q = np.zeros((len(starts), hand.nq))
    q[:, cols] = np.clip(np.array(starts), f.lower, f.upper)
    lam2, near = _damping(hand, f), 1e-4 * hand.reach(f.index)
    closest: list[float] = []
    for _ in range(iterations):
        tips, jac = hand._chains.tip_and_jacobian(f.index - 1, q)
        r = target - tips
        closest.append(math.sqrt(float(np.min(np.einsum("ij,ij->i", r, r)))))
        if closest[-1] <= near:
            return True
        if len(closest) > 8 and closest[-1] > 0.99 * closest[-9]:
            return False  # the nearest start has stalled (at a limit, or as near as it gets)
        q[:, cols] = np.clip(q[:, cols] + _damped_steps(jac, r, lam2), f.lower, f.upper)
    return False


def _damped_steps(jac: FloatArray, r: FloatArray, lam2: float) -> FloatArray:
    """Damped Newton steps ``J^T (J J^T + lambda^2 I)^{-1} r`` of many fingers ``(m, 3, n)``, each at most 0.5 rad."""
    dq = np.einsum(
        "mji,mj->mi", jac, np.linalg.solve(jac @ jac.transpose(0, 2, 1) + lam2 * np.eye(3), r[..., None])[..., 0]
    )
    step = np.sqrt(np.einsum("ij,ij->i", dq, dq))
    return dq * np.minimum(1.0, 0.5 / np.maximum(step, 1e-300))[:, None]


def _seeds(hand: KinematicHand[FingerT], f: FingerT, target: FloatArray) -> Iterator[FloatArray]:
    """Starting points of the IK: the hand's own seed, the middle of the limits, then a 3^n grid about it.

    Made one at a time, as the IK asks for the next (the first usually converges). None
    when the target is beyond the finger's reach (the sum of its link lengths) or the
    hand's own seed says it is out of reach.
    """
    if float(np.linalg.norm(target - f.base.translation)) > hand.reach(f.index) + 1e-9:
        return
    if hand._ik_seed is not None:
        seed = hand._ik_seed(f, target)
        if seed is None:
            return
        yield np.asarray(seed, dtype=float)
    lo, hi = f.lower, f.upper
    mid = 0.5 * (lo + hi)
    yield mid
    for signs in itertools.product((-1, 0, 1), repeat=f.num_joints):
        if any(signs):
            yield mid + 0.3 * np.array(signs) * (hi - lo)


def _damping(hand: KinematicHand[FingerT], f: FingerJoints) -> float:
    """The IK's damping lambda^2, on the scale of the finger's reach (bounded steps near a singularity)."""
    return (5e-4 * hand.reach(f.index)) ** 2


def _newton(
    hand: KinematicHand[FingerT],
    f: FingerJoints,
    target: FloatArray,
    start: FloatArray,
    tol: float,
    max_iter: int,
    clip: bool,
) -> tuple[FloatArray, float, int, FloatArray]:
    """Damped Newton from ``start``: the finger's joints, the residual, the iterations and the Jacobian there.

    With ``clip`` (a cold start) each step is a bounded least-squares step
    (`_bounded_step()`); a warm start (``clip`` False) takes plain damped Newton steps.
    """
    q = hand.neutral()
    cols = list(f.q_indices)
    q[cols] = np.clip(start, f.lower, f.upper) if clip else start
    centring = _centring(f) if clip and f.num_joints > 3 else None
    settled = centring is None
    err, it = np.inf, 0
    # Damping on the scale of the finger's reach: it keeps steps near a singularity
    # bounded and costs a factor (lambda / sigma)^2 ~ 1e-5 of convergence elsewhere.
    lam2, eye = _damping(hand, f), np.eye(3)
    reached: tuple[FloatArray, float, int, FloatArray] | None = None  # the last iterate on the target
    history: list[float] = []
    for it in range(max_iter + 1):
        p, jac = hand._tip_and_jacobian(q, f.index)
        r = target - p
        err = math.sqrt(r @ r)
        if err <= tol:
            reached = (q[cols].copy(), err, it, jac)
        if (err <= tol and settled) or it == max_iter:
            break
        history.append(err)
        if reached is None and len(history) > 12 and err > 0.9 * history[-12] and err > 1e-6:
            break  # stalled far from the target (a limit, or out of reach): give this start up
        qf = q[cols]
        if not clip:  # a warm start: a plain damped Newton step
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * eye, r)
            step = math.sqrt(dq @ dq)
            q[cols] = qf + (dq * (0.5 / step) if step > 0.5 else dq)
            continue
        dq, spare_size = _bounded_step(f, qf, jac, r, err, lam2, centring)
        if spare_size is not None:
            settled = spare_size < 1e-10
        q[cols] = np.clip(qf + dq, f.lower, f.upper)
    if err > tol and reached is not None:
        return reached
    return q[cols].copy(), err, it, jac


def _centring(f: FingerJoints) -> tuple[FloatArray, FloatArray]:
    """The middle of finger ``f``'s limits and the weights of its joints' motion toward it (by their ranges)."""
    span2 = np.maximum(f.upper - f.lower, 1e-6) ** 2
    return 0.5 * (f.lower + f.upper), float(np.mean(span2)) / span2


def _bounded_step(
    f: FingerJoints,
    qf: FloatArray,
    jac: FloatArray,
    r: FloatArray,
    err: float,
    lam2: float,
    centring: tuple[FloatArray, FloatArray] | None,
) -> tuple[FloatArray, float | None]:
    """A cold start's Newton step (at most 0.5 rad) and the size of its centring motion (None: none taken).

    A bounded least-squares step: a joint that the step would take past a limit is held
    there and the others move instead (an active set); with ``centring`` (`_centring()`,
    for a finger with spare joints), once on the target it also moves, in the Jacobian's
    null space, toward the middle of its limits (each joint weighed by its range).
    """
    eye = np.eye(3)
    spare_size: float | None = None
    free = np.ones(f.num_joints, dtype=bool)
    for _ in range(f.num_joints):
        jf = jac[:, free]
        dq = np.zeros(f.num_joints)
        dq[free] = jf.T @ np.linalg.solve(jf @ jf.T + lam2 * eye, r)
        if centring is not None and free.sum() > 3 and err <= 1e-8:
            # Converged: a small step toward the middle of the limits in the null
            # space (at most 0.05 rad); the next steps correct its second-order error.
            mid, weight = centring
            spare = (np.eye(int(free.sum())) - np.linalg.pinv(jf) @ jf) @ (0.5 * (weight * (mid - qf))[free])
            size = float(np.linalg.norm(spare))
            if size > 0.05:
                spare *= 0.05 / size
            dq[free] += spare
            spare_size = size
        out = free & ((qf + dq < f.lower - 1e-12) | (qf + dq > f.upper + 1e-12))
        if not out.any() or free.sum() - out.sum() < 3:
            break
        free &= ~out
    step = float(np.linalg.norm(dq))
    if step > 0.5:
        dq *= 0.5 / step
    return dq, spare_size
