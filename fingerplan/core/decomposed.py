r"""Decomposed trajectories: flows regrouped by stratum, basis points, the best strata order.

The BSS flows of a stratified plan are regrouped by stratum: first every flow of one
stratum's distribution, then the next stratum's, and so on (thesis eq. 4.31, 6.20).
Between groups the system passes basis points $b_0, \dots, b_l$ (Theorem 8); inside
a group it may follow any path in that distribution's integral manifold (a straight line
tracked by oscillatory inputs, [`track_line_with_hos()`][fingerplan.core.oscillatory.track_line_with_hos];
a slice path, [`fingerplan.core.slices`][fingerplan.core.slices]; the object's desired motion in Algorithm 9).

* `decompose()`: regroup a flow sequence by stratum (only across flows whose fields
  commute, so the end point is unchanged) and return the basis points;
* `best_strata_order()`: eq. (4.30)-(4.32) and (5.28)-(5.29), the order of the strata
  whose basis points lie closest to a desired trajectory.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_vector
from fingerplan.core.fields import _vanishes, lie_bracket
from fingerplan.core.flows import FlowSequence
from fingerplan.errors import InvalidInputError, NonCommutingError, PlanningError

__all__ = [
    "Decomposition",
    "best_strata_order",
    "decompose",
]


@dataclass(frozen=True)
class Decomposition:
    r"""Flows regrouped by stratum, with the basis points between the groups.

    Attributes:
        groups: The stratum of each group, in order.
        flows: One flow sequence per group.
        basis_points: $b_0, \dots, b_l$, shape ``(l + 1, n)``.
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
                if fa.field.is_constant and fb.field.is_constant:
                    continue  # constant fields commute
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
    weights: Any | None = None,
    admissible: Callable[[tuple[str, ...]], bool] | None = None,
) -> tuple[Decomposition, float, dict[tuple[str, ...], float]]:
    r"""Eq. (4.30)-(4.32), (5.28)-(5.29): the order of the strata whose basis points lie closest to ``desired``.

    For each order (default: every permutation of the strata in ``flows``) the flows are
    regrouped (`decompose()`; orders that would swap non-commuting flows are skipped)
    and the basis points $b_i$ are compared with the desired trajectory at the
    times they are reached, $D = \sum_i \|W (b_i - x_d(\sum_{j \le i} t_j))\|$,
    $W$ the diagonal of ``weights`` (default: the identity). Running Algorithm 6
    for each permutation in the form (4.31) gives these same groups when the flows
    commute, which `decompose()` checks.

    Args:
        flows: The flows, each with its stratum.
        x0: The start state.
        desired: ``t -> x_d(t)``, the desired trajectory.
        orders: The orders to try (default: every permutation).
        weights: Per-coordinate weights of the distance (default: all 1).
        admissible: Orders for which it returns False are costed but never chosen
            (e.g. orders whose grasps would not hold).

    Returns:
        The best admissible decomposition, its cost, and the cost of every order tried.

    Raises:
        PlanningError: no order can be decomposed, or none is admissible.
    """
    strata = list(dict.fromkeys(str(f.stratum) for f in flows))
    candidates = [tuple(o) for o in orders] if orders is not None else list(itertools.permutations(strata))
    start = as_vector("x0", x0)
    w = np.ones(start.shape[0]) if weights is None else as_vector("weights", weights, start.shape[0])
    costs: dict[tuple[str, ...], float] = {}
    best: tuple[Decomposition, float] | None = None
    for order in candidates:
        try:
            d = decompose(flows, start, order)
        except NonCommutingError:
            continue
        t, cost = 0.0, 0.0
        for seq, b in zip(d.flows, d.basis_points[1:]):
            t += seq.total_time
            cost += float(np.linalg.norm(w * (b - np.asarray(desired(t), dtype=float))))
        costs[tuple(order)] = cost
        if (best is None or cost < best[1]) and (admissible is None or admissible(tuple(order))):
            best = (d, cost)
    if best is None:
        why = "they do not commute" if not costs else "no order is admissible"
        raise PlanningError(f"no order of the strata {strata} can regroup these flows ({why})")
    return best[0], best[1], costs
