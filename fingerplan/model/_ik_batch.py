r"""Cold-started inverse kinematics of many targets at once, in rounds on the batched kinematics.

`inverse_kinematics_each()` answers, for every target, what
[`inverse_kinematics()`][fingerplan.model.ik.inverse_kinematics] (``check_limits`` False)
answers for it alone: each target's starts in that order, its answer the first that
converges. The starts run in rounds over all targets together, each round one damped
Newton run (`_newton_many()`: the same bounded steps, active set and centring as
`ik._newton()`, on the hand's batched kinematics): the first ``ik.SEQUENTIAL_STARTS``
starts a round each; then the screen of the later starts of every target still open, all
at once (`_nears_many()`, as `ik._any_start_nears()`); then those later starts of the
targets some start came near, 8, 16, 32 ... of them a round. Contact selection screens
hundreds of candidate contacts a finger this way (a Newton step of one target costs about
as much as one of fifty together).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_matrix
from fingerplan.errors import PlanningError, SingularConfigurationError, UnreachableError
from fingerplan.model import ik
from fingerplan.model.chains import FingerChains

__all__ = ["inverse_kinematics_each"]


def inverse_kinematics_each(
    hand: ik.KinematicHand[Any], i: int, targets: Any, tol: float = 1e-13, max_iter: int = 200
) -> list[ik.IKResult | PlanningError]:
    """Finger ``i``'s joints at each of ``targets`` ``(M, 3)`` (palm frame), or the error saying why not.

    Each entry is what ``inverse_kinematics(hand, i, target, check_limits=False)``
    returns, or the `UnreachableError` / `SingularConfigurationError` it raises (the
    joints agree to the solver's tolerance: the batched and the per-point kinematics
    differ in rounding).
    """
    f = hand.finger(i)
    targets = as_matrix("targets", targets, (None, 3))
    seeds = [ik._seeds(hand, f, t) for t in targets]  # made as asked for (the first usually converges)
    chains = hand._chains
    if chains is None:
        found = [ik._search(hand, f, t, list(s), tol, max_iter, True) for t, s in zip(targets, seeds)]
    else:
        found = _search_many(hand, chains, f, targets, seeds, tol, max_iter)
    out: list[ik.IKResult | PlanningError] = []
    for target, best in zip(targets, found):
        try:
            out.append(ik._finish(hand, i, target, best, tol, check_limits=False))
        except (UnreachableError, SingularConfigurationError) as exc:
            out.append(exc)
    return out


def _search_many(
    hand: ik.KinematicHand[Any],
    chains: FingerChains,
    f: ik.FingerJoints,
    targets: FloatArray,
    seeds: list[Iterator[FloatArray]],
    tol: float,
    max_iter: int,
) -> list[ik.Best]:
    """`ik._search()` of every target, in rounds over all targets at once.

    Each target's starts run in its order, and the first that converges is its answer (as
    one by one): its first ``ik.SEQUENTIAL_STARTS`` starts a round each, then the screen of
    the rest (`_nears_many()`), then the rest of those that some start comes near, 8, 16,
    32 ... of them a round.
    """
    converged = max(tol, 1e-10)
    best: list[ik.Best] = [(np.inf, 0.5 * (f.lower + f.upper), 0, None)] * len(targets)

    def run(pairs: list[tuple[int, FloatArray]]) -> bool:
        if not pairs:
            return False
        ms = [m for m, _ in pairs]
        q, err, its, jac = _newton_many(hand, chains, f, targets[ms], np.array([s for _, s in pairs]), tol, max_iter)
        for n, m in enumerate(ms):  # in each target's order: its first converged start, else its nearest
            if best[m][0] > converged and err[n] < best[m][0]:
                best[m] = (float(err[n]), q[n], int(its[n]), jac[n])
        return True

    def open_(m: int) -> bool:
        return best[m][0] > converged

    for _ in range(ik.SEQUENTIAL_STARTS):  # until every target has converged or run out of starts
        if not run([(m, s) for m in range(len(targets)) if open_(m) and (s := next(seeds[m], None)) is not None]):
            break
    rest = {m: starts for m in range(len(targets)) if open_(m) and (starts := list(seeds[m]))}
    near = _nears_many(hand, chains, f, targets, rest)
    queue, size = {m: starts for m, starts in rest.items() if near[m]}, 8
    while queue:
        run([(m, s) for m, starts in queue.items() for s in starts[:size]])
        queue = {m: starts[size:] for m, starts in queue.items() if open_(m) and len(starts) > size}
        size *= 2
    return best


def _nears_many(
    hand: ik.KinematicHand[Any],
    chains: FingerChains,
    f: ik.FingerJoints,
    targets: FloatArray,
    starts: dict[int, list[FloatArray]],
    iterations: int = 40,
) -> dict[int, bool]:
    """`ik._any_start_nears()` of every target in ``starts`` (target -> its starts), all at once, on ``chains``."""
    answer = dict.fromkeys(starts, False)
    if not starts:
        return answer
    owner = np.array([m for m, ss in starts.items() for _ in ss])
    cols = list(f.q_indices)
    q = np.zeros((len(owner), hand.nq))
    q[:, cols] = np.clip(np.array([s for ss in starts.values() for s in ss]), f.lower, f.upper)
    lam2, near = ik._damping(hand, f), 1e-4 * hand.reach(f.index)
    closest = np.full((iterations, len(targets)), np.inf)
    live = np.arange(len(owner))
    for it in range(iterations):
        tips, jac = chains.tip_and_jacobian(f.index - 1, q[live])
        r = targets[owner[live]] - tips
        d2 = np.full(len(targets), np.inf)
        np.minimum.at(d2, owner[live], np.einsum("ij,ij->i", r, r))
        closest[it] = np.sqrt(d2)
        decided = closest[it] <= near
        for m in np.flatnonzero(decided):
            answer[int(m)] = True
        if it >= 8:
            decided |= closest[it] > 0.99 * closest[it - 8]  # stalled: not near
        keep = ~decided[owner[live]]
        live, jac, r = live[keep], jac[keep], r[keep]
        if not len(live):
            break
        q[np.ix_(live, cols)] = np.clip(q[np.ix_(live, cols)] + ik._damped_steps(jac, r, lam2), f.lower, f.upper)
    return answer


def _newton_many(
    hand: ik.KinematicHand[Any],
    chains: FingerChains,
    f: ik.FingerJoints,
    targets: FloatArray,
    starts: FloatArray,
    tol: float,
    max_iter: int,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """`ik._newton()` from a cold start (clipped, bounded steps) for every target at once.

    Returns each target's joints ``(M, n)``, residual, iterations and Jacobian ``(M, 3, n)``
    there: its last iterate on the target if it reached it, else where it stopped.
    """
    m, n, cols, k = len(targets), f.num_joints, list(f.q_indices), f.index - 1
    q = np.zeros((m, hand.nq))
    q[:, cols] = np.clip(starts, f.lower, f.upper)
    centring = ik._centring(f) if n > 3 else None
    settled = np.full(m, centring is None)
    lam2 = ik._damping(hand, f)
    out_q, out_err, out_it, out_jac = np.empty((m, n)), np.full(m, np.inf), np.zeros(m, dtype=int), np.empty((m, 3, n))
    reached = np.zeros(m, dtype=bool)
    history = np.full((max_iter + 1, m), np.inf)
    live = np.arange(m)
    for it in range(max_iter + 1):
        tips, jac = chains.tip_and_jacobian(k, q[live])
        r = targets[live] - tips
        err = np.sqrt(np.einsum("ij,ij->i", r, r))
        on = err <= tol
        hit = live[on]  # the last iterate on the target
        out_q[hit], out_err[hit], out_it[hit], out_jac[hit] = q[hit][:, cols], err[on], it, jac[on]
        reached[hit] = True
        done = (on & settled[live]) | (it == max_iter)
        history[it, live] = err
        stalled = ~done & ~reached[live] & (err > 1e-6)
        if it >= 12:
            stalled &= err > 0.9 * history[it - 11, live]
        else:
            stalled[:] = False
        stop = done | stalled
        left = stop & ~reached[live]  # where it stopped, off the target
        gone = live[left]
        out_q[gone], out_err[gone], out_it[gone], out_jac[gone] = q[gone][:, cols], err[left], it, jac[left]
        keep = ~stop
        live, jac, r, err = live[keep], jac[keep], r[keep], err[keep]
        if not len(live):
            break
        qf = q[live][:, cols]
        dq, spare = _bounded_steps(f, qf, jac, r, err, lam2, centring)
        has = ~np.isnan(spare)
        settled[live[has]] = spare[has] < 1e-10
        q[np.ix_(live, cols)] = np.clip(qf + dq, f.lower, f.upper)
    return out_q, out_err, out_it, out_jac


def _bounded_steps(
    f: ik.FingerJoints,
    qf: FloatArray,
    jac: FloatArray,
    r: FloatArray,
    err: FloatArray,
    lam2: float,
    centring: tuple[FloatArray, FloatArray] | None,
) -> tuple[FloatArray, FloatArray]:
    """`ik._bounded_step()` for many targets: the steps ``(M, n)`` and each centring motion's size (NaN: none).

    A joint held at its limit is a zero column of the Jacobian: the damped step then leaves
    it still and the null-space projector is the reduced one's, padded.
    """
    m, n = qf.shape
    free = np.ones((m, n), dtype=bool)
    dq, spare_size = np.zeros((m, n)), np.full(m, np.nan)
    pending = np.arange(m)
    eye = np.eye(3)
    for _ in range(n):
        fr = free[pending]
        jf = jac[pending] * fr[:, None, :]
        solved = np.linalg.solve(jf @ jf.transpose(0, 2, 1) + lam2 * eye, r[pending][..., None])[..., 0]
        step = np.einsum("mji,mj->mi", jf, solved)
        if centring is not None:
            cen = (fr.sum(axis=1) > 3) & (err[pending] <= 1e-8)
            if cen.any():
                mid, weight = centring
                jc = jf[cen]
                proj = np.eye(n) - np.linalg.pinv(jc) @ jc
                spare = np.einsum("mij,mj->mi", proj, 0.5 * weight * (mid - qf[pending[cen]]) * fr[cen])
                size = np.sqrt(np.einsum("ij,ij->i", spare, spare))
                spare *= np.minimum(1.0, 0.05 / np.maximum(size, 1e-300))[:, None]
                step[cen] += spare
                spare_size[pending[cen]] = size
        dq[pending] = step
        moved = qf[pending] + step
        out = fr & ((moved < f.lower - 1e-12) | (moved > f.upper + 1e-12))
        stop = ~out.any(axis=1) | (fr.sum(axis=1) - out.sum(axis=1) < 3)
        go = pending[~stop]
        free[go] &= ~out[~stop]
        pending = go
        if not len(pending):
            break
    size = np.sqrt(np.einsum("ij,ij->i", dq, dq))
    return dq * np.minimum(1.0, 0.5 / np.maximum(size, 1e-300))[:, None], spare_size
