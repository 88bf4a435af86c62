r"""Decomposed trajectories with highly oscillatory inputs (thesis Chapter 6, Algorithm 13).

The BSS flows of a stratified plan are regrouped by stratum: first every flow of one
stratum's distribution, then the next stratum's, and so on. Between groups the system
passes basis points :math:`b_0, \dots, b_l` (Theorem 8); inside a group it may follow
any path in that distribution's integral manifold, e.g. a straight line, which the highly
oscillatory inputs of Section 2.1.3 (Theorem 9) track with the group's own fields and
their bracket only (no coupled brackets between strata).

* :func:`involutive_generators`: the P. Hall generators of one distribution's
  involutive closure at a point (Definition 34's ``pgen``);
* :func:`dlarc`: the decoupled LARC of Proposition 12 (the closures of the chosen
  distributions, each built from its own fields, span the bottom stratum);
* :func:`decompose`: regroup a flow sequence by stratum (only across flows whose fields
  commute, so the end point is unchanged) and return the basis points;
* :func:`track_line_with_hos`: inputs :math:`u = a + \sqrt{2|a_3| j}\,(\cos jt, \pm\sin jt)`
  whose trajectories converge, as ``j`` grows, to a straight line that the fields
  :math:`g_1, g_2, [g_1, g_2]` span.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_positive, as_positive_int, as_vector
from fingerplan.core.fields import VectorField, _vanishes, lie_bracket, rank_at
from fingerplan.core.flows import FlowSequence, flow_map
from fingerplan.core.smooth import DriftlessSystem
from fingerplan.errors import DomainError, InvalidInputError, NonCommutingError, NotControllableError, PlanningError

__all__ = [
    "CIR",
    "Decomposition",
    "HosTracking",
    "SliceChart",
    "best_strata_order",
    "check_dlarc",
    "complete_involutive_representations",
    "decompose",
    "dlarc",
    "extended_generators",
    "follow_line_on_slice",
    "fundamental_generators",
    "involutive_generators",
    "involutive_interiors",
    "track_line_with_hos",
]


def involutive_generators(fields: Sequence[VectorField], x: Any, degree: int = 3) -> list[VectorField]:
    """The P. Hall fields of ``fields`` up to ``degree`` that are independent at ``x``, in basis order."""
    xv = as_vector("x", x)
    out: list[VectorField] = []
    cols: list[FloatArray] = []
    for f in DriftlessSystem(list(fields)).hall_fields(as_positive_int("degree", degree)):
        if f.is_zero:
            continue
        trial = np.column_stack([*cols, f(xv)])
        if np.linalg.matrix_rank(trial, tol=1e-9) > len(cols):
            cols.append(trial[:, -1])
            out.append(f)
    return out


def involutive_interiors(fields: Sequence[VectorField], x: Any) -> list[tuple[int, ...]]:
    """The nonempty subsets of ``fields`` (as index tuples) whose brackets stay in their span.

    The bracket of every pair must vanish or lie in the subset's span at ``x`` (the
    subset's distribution is involutive there); each single field is involutive.
    """
    xv = as_vector("x", x)
    fs = list(fields)
    out = []
    for size in range(1, len(fs) + 1):
        for subset in itertools.combinations(range(len(fs)), size):
            span = np.column_stack([fs[i](xv) for i in subset])
            rank = np.linalg.matrix_rank(span, tol=1e-9)
            ok = True
            for a, b in itertools.combinations(subset, 2):
                br = lie_bracket(fs[a], fs[b])
                if br.is_zero:
                    continue
                if np.linalg.matrix_rank(np.column_stack([span, br(xv)]), tol=1e-9) > rank:
                    ok = False
                    break
            if ok:
                out.append(subset)
    return out


@dataclass(frozen=True)
class CIR:
    """A completely involutive representation: one involutive interior per stratum.

    Attributes:
        strata: The strata, in order.
        interiors: For each stratum, the indices of its fields used.
        fields: The fields, in order (stratum by stratum).
    """

    strata: tuple[str, ...]
    interiors: tuple[tuple[int, ...], ...]
    fields: tuple[VectorField, ...]

    @property
    def dimension(self) -> int:
        """Total number of fields (the optimal dimension representation maximises it)."""
        return len(self.fields)

    @property
    def label(self) -> str:
        """The thesis' notation, e.g. ``((1,2),(1,2),(1))`` (1-based field numbers)."""
        return "(" + ",".join("(" + ",".join(str(i + 1) for i in it) + ")" for it in self.interiors) + ")"


def complete_involutive_representations(strata_fields: dict[str, Sequence[VectorField]], x: Any) -> list[CIR]:
    """Every choice of involutive interiors, at most one a stratum, that is a CIR at ``x``.

    Each stratum contributes a nonempty involutive subset of its own fields (no coupled
    brackets) or nothing; the union must have full rank (AS1), and every interior must
    have an independent core: a field outside the span of the other interiors' fields
    (CIR2, Definition 23). Sorted by decreasing dimension, so the first is an optimal
    dimension representation (Section 5.2). Sequences that split an interior into
    several (the thesis' "degenerated" CIRs) are not listed.

    Raises:
        PlanningError: no CIR exists (the reason is the best rank reached).
    """
    xv = as_vector("x", x)
    n = xv.shape[0]
    names = list(strata_fields)
    choices = [[(), *involutive_interiors(strata_fields[name], xv)] for name in names]
    out = []
    best = 0
    for combo in itertools.product(*choices):
        used = [(name, sub) for name, sub in zip(names, combo) if sub]
        if not used:
            continue
        groups = [[strata_fields[name][i] for i in sub] for name, sub in used]
        fs = tuple(f for g in groups for f in g)
        rank = rank_at(fs, xv)
        best = max(best, rank)
        if rank < n:
            continue
        cores = True
        for j, g in enumerate(groups):
            others = [f for k, h in enumerate(groups) if k != j for f in h]
            base = rank_at(others, xv)
            if not any(rank_at([*others, f], xv) > base for f in g):
                cores = False
                break
        if cores:
            out.append(CIR(tuple(name for name, _ in used), tuple(sub for _, sub in used), fs))
    if not out:
        raise PlanningError(
            f"no completely involutive representation: the strata's involutive interiors reach rank {best} "
            f"of {n} without coupled brackets"
        )
    return sorted(out, key=lambda c: -c.dimension)


def follow_line_on_slice(
    fields: Sequence[VectorField], x_start: Any, x_goal: Any, T: float, samples: int = 200, tol: float = 1e-9
) -> tuple[FloatArray, FloatArray, float]:
    """Follow the straight line between two points of one slice with the slice's own fields.

    At every point the line's velocity is written in the fields (least squares) and
    integrated; on a slice that contains the line this follows it exactly (the thesis'
    Figure 5.3), otherwise the line leaves the slice.

    Returns:
        ``(t, x, max_deviation)``.

    Raises:
        DomainError: the line's velocity is not in the span of the fields somewhere.
    """
    x0 = as_vector("x_start", x_start)
    x1 = as_vector("x_goal", x_goal, x0.shape[0])
    T = as_positive("T", T)
    vel = (x1 - x0) / T
    fs = list(fields)

    def rhs(_t: float, x: FloatArray) -> FloatArray:
        basis = np.column_stack([f.evaluate_unchecked(x) for f in fs])
        a, *_ = np.linalg.lstsq(basis, vel, rcond=None)
        if np.linalg.norm(basis @ a - vel) > tol * max(1.0, float(np.linalg.norm(vel))):
            raise DomainError(f"the straight line leaves the slice of {[f.name for f in fs]} at x = {x.tolist()}", x)
        return basis @ a

    t_eval = np.linspace(0.0, T, as_positive_int("samples", samples, 2))
    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-13)
    if not sol.success:
        raise PlanningError(f"integration on the slice failed: {sol.message}")
    ref = x0 + (t_eval[:, None] / T) * (x1 - x0)
    return t_eval, sol.y.T, float(np.max(np.linalg.norm(sol.y.T - ref, axis=1)))


class SliceChart:
    r"""Flat coordinates of the slices of an involutive distribution (proof of Frobenius; Algorithm 11).

    With the distribution's fields :math:`g_1, \dots, g_d` and an ``extension``
    :math:`g_{d+1}, \dots, g_n` that spans the rest at ``x0``,

    .. math:: \Psi(z) = \Phi(g_1, z_1) \circ \cdots \circ \Phi(g_n, z_n)(x_0)

    (eq. 5.33) maps coordinates to states; the flows are integrated numerically instead of
    the thesis' Taylor series (5.34). A slice is where :math:`z_{d+1}, \dots, z_n` are
    constant, so a path between two points of one slice is any path of
    :math:`(z_1, \dots, z_d)`, mapped back by :math:`\Psi`.

    Raises:
        RankDeficientError: the fields and the extension do not span at ``x0``.
    """

    def __init__(self, fields: Sequence[VectorField], extension: Sequence[VectorField], x0: Any) -> None:
        self.fields = tuple(fields)
        self.extension = tuple(extension)
        self.x0 = as_vector("x0", x0)
        allf = self.fields + self.extension
        rank = int(np.linalg.matrix_rank(np.column_stack([f(self.x0) for f in allf]), tol=1e-9))
        if len(allf) != self.x0.shape[0] or rank < self.x0.shape[0]:
            from fingerplan.errors import RankDeficientError

            raise RankDeficientError(
                "the slice's fields and the extension do not span", rank, self.x0.shape[0], self.x0
            )

    @property
    def d(self) -> int:
        """Dimension of the slices."""
        return len(self.fields)

    def to_point(self, z: Any) -> FloatArray:
        r""":math:`\Psi(z)`: the flows of :math:`g_n, \dots, g_1` for :math:`z_n, \dots, z_1`, in that order."""
        zz = as_vector("z", z, self.x0.shape[0])
        x = self.x0.copy()
        for f, t in zip(reversed(self.fields + self.extension), reversed(zz)):
            x = flow_map(f, x, float(t), 1e-12, 1e-13)
        return x

    def to_coordinates(self, x: Any, guess: Any | None = None, tol: float = 1e-11) -> FloatArray:
        r""":math:`\Psi^{-1}(x)` by Newton with finite-difference Jacobians.

        Raises:
            ConvergenceError: Newton does not reach ``tol`` (``x`` is far from ``x0``).
        """
        target = as_vector("x", x, self.x0.shape[0])
        z = np.zeros_like(target) if guess is None else as_vector("guess", guess, target.shape[0])
        err = np.inf
        for _ in range(50):
            r = self.to_point(z) - target
            err = float(np.linalg.norm(r))
            if err <= tol:
                return z
            h = 1e-7
            jac = np.column_stack(
                [(self.to_point(z + h * e) - self.to_point(z - h * e)) / (2 * h) for e in np.eye(len(z))]
            )
            z = z - np.linalg.solve(jac, r)
        from fingerplan.errors import ConvergenceError

        raise ConvergenceError("the slice chart's inverse", err, tol, 50)

    def line(self, x_start: Any, x_goal: Any, samples: int = 50, tol: float = 1e-7) -> tuple[FloatArray, FloatArray]:
        """Points of the path between two points of one slice that is straight in flat coordinates.

        Returns:
            ``(z, x)``: coordinates and states along the path, ``(samples, n)`` each.

        Raises:
            DomainError: the two points are not on one slice (their last ``n - d``
                coordinates differ by more than ``tol``).
        """
        za = self.to_coordinates(x_start)
        zb = self.to_coordinates(x_goal, za)
        gap = float(np.max(np.abs(za[self.d :] - zb[self.d :]))) if self.d < len(za) else 0.0
        if gap > tol:
            raise DomainError(f"the points are not on one slice: their transverse coordinates differ by {gap:.3g}", gap)
        s = np.linspace(0.0, 1.0, as_positive_int("samples", samples, 2))
        zs = np.array([za + si * (zb - za) for si in s])
        zs[:, self.d :] = za[self.d :]
        return zs, np.array([self.to_point(z) for z in zs])


def dlarc(groups: Sequence[Sequence[VectorField]], x: Any, degree: int = 3) -> tuple[bool, int, int]:
    """Proposition 12: do the groups' own involutive closures span the state space at ``x``?

    Returns:
        ``(holds, rank, dimension)``.
    """
    xv = as_vector("x", x)
    cols = [f(xv) for g in groups for f in involutive_generators(g, xv, degree)]
    rank = int(np.linalg.matrix_rank(np.column_stack(cols), tol=1e-9)) if cols else 0
    return rank == xv.shape[0], rank, int(xv.shape[0])


def fundamental_generators(groups: Sequence[Sequence[VectorField]]) -> tuple[VectorField, ...]:
    """Definition 36: the fields of a DNR's distributions, group by group (eq. 6.3)."""
    return tuple(f for g in groups for f in g)


def extended_generators(groups: Sequence[Sequence[VectorField]], x: Any, degree: int = 3) -> tuple[VectorField, ...]:
    """Definition 37: the P. Hall generators of each group's involutive closure at ``x``, group by group (eq. 6.4).

    No bracket couples two groups (Remark 24).
    """
    xv = as_vector("x", x)
    return tuple(f for g in groups for f in involutive_generators(g, xv, degree))


def check_dlarc(groups: Sequence[Sequence[VectorField]], x: Any, degree: int = 3) -> None:
    """Raise :class:`~fingerplan.errors.NotControllableError` if :func:`dlarc` fails at ``x``.

    A decomposed nonholonomic representation (DNR) whose groups' closures do not span
    cannot be planned along: the error names the rank reached and the groups.
    """
    holds, rank, dim = dlarc(groups, x, degree)
    if not holds:
        names = [[f.name for f in g] for g in groups]
        raise NotControllableError(
            f"the DNR {names} fails the decoupled LARC (Proposition 12): its closures span rank {rank} of {dim}",
            rank,
            dim,
            as_vector("x", x),
        )


@dataclass(frozen=True)
class Decomposition:
    r"""Flows regrouped by stratum, with the basis points between the groups.

    Attributes:
        groups: The stratum of each group, in order.
        flows: One flow sequence per group.
        basis_points: :math:`b_0, \dots, b_l`, shape ``(l + 1, n)``.
    """

    groups: tuple[str, ...]
    flows: tuple[FlowSequence, ...]
    basis_points: FloatArray


def decompose(flows: FlowSequence, x0: Any, order: Sequence[str] | None = None) -> Decomposition:
    """Regroup ``flows`` by their strata (``order``, default: first appearance) and give the basis points.

    A flow may move past another only if their fields commute (then the composition, and
    so the end point, is unchanged).

    Raises:
        InvalidInputError: a flow without a stratum, or a stratum missing from ``order``.
        NonCommutingError: two flows that must swap places do not commute.
    """
    items = list(flows)
    if any(f.stratum is None for f in items):
        raise InvalidInputError("every flow needs its stratum to be decomposed", flows)
    seen = list(dict.fromkeys(str(f.stratum) for f in items))
    groups = list(order) if order is not None else seen
    missing = set(seen) - set(groups)
    if missing:
        raise InvalidInputError(f"strata {sorted(missing)} are not in the order {groups}", order)
    rank = {g: k for k, g in enumerate(groups)}
    # A stable sort by group, checking every pair it reverses.
    bad = []
    for a in range(len(items)):
        for b in range(a + 1, len(items)):
            fa, fb = items[a], items[b]
            if rank[str(fa.stratum)] > rank[str(fb.stratum)]:
                br = lie_bracket(fa.field, fb.field)
                if not all(_vanishes(e, br.symbols) for e in br.expressions):
                    bad.append((str(fb.stratum), fb.field.name, fa.field.name, str(list(br.expressions))))
    if bad:
        raise NonCommutingError("the flows cannot be regrouped by stratum", bad)
    ordered = sorted(range(len(items)), key=lambda k: rank[str(items[k].stratum)])
    seqs = [FlowSequence(tuple(items[k] for k in ordered if items[k].stratum == g)) for g in groups]
    pts = [as_vector("x0", x0)]
    for s in seqs:
        pts.append(s.simulate(pts[-1]))
    return Decomposition(tuple(groups), tuple(seqs), np.array(pts))


def best_strata_order(
    flows: FlowSequence,
    x0: Any,
    desired: Callable[[float], Any],
    orders: Sequence[Sequence[str]] | None = None,
) -> tuple[Decomposition, float, dict[tuple[str, ...], float]]:
    r"""Eq. (5.28)-(5.29): the order of the strata whose basis points lie closest to ``desired``.

    For each order (default: every permutation of the strata in ``flows``) the flows are
    regrouped (:func:`decompose`; orders that would swap non-commuting flows are skipped)
    and the basis points :math:`b_i` are compared with the desired trajectory at the
    times they are reached, :math:`D = \sum_i \|b_i - x_d(\sum_{j \le i} t_j)\|`.

    Returns:
        The best decomposition, its cost, and the cost of every order tried.

    Raises:
        PlanningError: no order can be decomposed.
    """
    strata = list(dict.fromkeys(str(f.stratum) for f in flows))
    candidates = [tuple(o) for o in orders] if orders is not None else list(itertools.permutations(strata))
    costs: dict[tuple[str, ...], float] = {}
    best: tuple[Decomposition, float] | None = None
    for order in candidates:
        try:
            d = decompose(flows, x0, order)
        except NonCommutingError:
            continue
        t, cost = 0.0, 0.0
        for seq, b in zip(d.flows, d.basis_points[1:]):
            t += seq.total_time
            cost += float(np.linalg.norm(b - np.asarray(desired(t), dtype=float)))
        costs[tuple(order)] = cost
        if best is None or cost < best[1]:
            best = (d, cost)
    if best is None:
        raise PlanningError(f"no order of the strata {strata} can regroup these flows (they do not commute)")
    return best[0], best[1], costs


@dataclass(frozen=True)
class HosTracking:
    """The result of :func:`track_line_with_hos`.

    Attributes:
        j: Oscillation frequency.
        t: Times [s].
        x: States along the oscillatory trajectory.
        reference: The straight line at the same times.
        max_error: Largest distance to the reference.
        end_error: Distance to the goal at ``T``.
        span_residual: Part of the line's velocity outside the span of
            :math:`g_1, g_2, [g_1, g_2]` (the least-squares residual, relative).
        input_at: ``t -> (u1, u2)``, the inputs that were applied.
    """

    j: float
    t: FloatArray
    x: FloatArray
    reference: FloatArray
    max_error: float
    end_error: float
    span_residual: float
    input_at: Callable[[float], FloatArray] = field(repr=False, compare=False, default=lambda t: np.zeros(2))


def track_line_with_hos(
    g1: VectorField,
    g2: VectorField,
    x_start: Any,
    x_goal: Any,
    T: float,
    j: float,
    max_residual: float = 0.01,
    samples: int = 400,
) -> HosTracking:
    r"""Follow the straight line from ``x_start`` to ``x_goal`` in time ``T`` with two inputs.

    At each time the line's velocity is written :math:`a_1 g_1 + a_2 g_2 + a_3 [g_1, g_2]`
    at the reference point (least squares); the inputs
    :math:`u_1 = a_1 + \sqrt{2|a_3| j} \cos jt`, :math:`u_2 = a_2 \pm \sqrt{2|a_3| j} \sin jt`
    then produce, on average, :math:`a_3 [g_1, g_2]` besides :math:`a_1 g_1 + a_2 g_2`.

    Raises:
        DomainError: the line leaves the slice: its velocity is more than
            ``max_residual`` (relative) outside that span somewhere.
    """
    x0 = as_vector("x_start", x_start, g1.dim)
    x1 = as_vector("x_goal", x_goal, g1.dim)
    T = as_positive("T", T)
    j = as_positive("j", j)
    g3 = lie_bracket(g1, g2)
    vel = (x1 - x0) / T
    worst = 0.0

    def coefficients(t: float) -> FloatArray:
        nonlocal worst
        xd = x0 + (t / T) * (x1 - x0)
        basis = np.column_stack([g1(xd), g2(xd), g3(xd)])
        a, *_ = np.linalg.lstsq(basis, vel, rcond=None)
        res = float(np.linalg.norm(basis @ a - vel)) / max(float(np.linalg.norm(vel)), 1e-300)
        worst = max(worst, res)
        return np.asarray(a, dtype=float)

    for t in np.linspace(0.0, T, 21):
        coefficients(float(t))
    if worst > max_residual:
        raise DomainError(
            f"the straight line leaves the slice: {worst:.3g} of its velocity is outside span(g1, g2, [g1, g2])",
            worst,
        )

    def inputs(t: float) -> FloatArray:
        a = coefficients(t)
        amp = np.sqrt(2.0 * abs(a[2]) * j)
        return np.array([a[0] + amp * np.cos(j * t), a[1] + np.sign(a[2]) * amp * np.sin(j * t)])

    def rhs(t: float, x: FloatArray) -> FloatArray:
        u1, u2 = inputs(t)
        return u1 * g1.evaluate_unchecked(x) + u2 * g2.evaluate_unchecked(x)

    t_eval = np.linspace(0.0, T, as_positive_int("samples", samples, 2))
    sol = solve_ivp(
        rhs, (0.0, T), x0, method="DOP853", t_eval=t_eval, rtol=1e-9, atol=1e-11, max_step=2.0 * np.pi / j / 16.0
    )
    if not sol.success:
        raise PlanningError(f"integration of the oscillatory inputs failed: {sol.message}")
    xs = sol.y.T
    ref = x0 + (t_eval[:, None] / T) * (x1 - x0)
    err = np.linalg.norm(xs - ref, axis=1)
    return HosTracking(j, t_eval, xs, ref, float(err.max()), float(err[-1]), worst, inputs)
