r"""Involutive interiors, completely involutive representations and the DLARC (thesis Ch. 5, 6).

* `involutive_generators()`: the P. Hall generators of one distribution's
  involutive closure at a point (Definition 34's ``pgen``);
* `involutive_interiors()`, `CIR`, `complete_involutive_representations()`:
  the involutive interiors of each stratum's distribution and the CIRs of a BSS
  (Definitions 22-24, the conditions CIR1-CIR2);
* `dlarc()`, `check_dlarc()`: the decoupled LARC of Proposition 12 (the closures
  of the chosen distributions, each built from its own fields, span the bottom stratum);
* `fundamental_generators()`, `extended_generators()`: Definitions 36-37.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_positive_int, as_vector
from fingerplan.core.fields import VectorField, lie_bracket, rank_at
from fingerplan.core.smooth import DriftlessSystem
from fingerplan.errors import NotControllableError, PlanningError

__all__ = [
    "CIR",
    "check_dlarc",
    "complete_involutive_representations",
    "dlarc",
    "extended_generators",
    "fundamental_generators",
    "involutive_generators",
    "involutive_interiors",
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


def complete_involutive_representations(strata_fields: Mapping[str, Sequence[VectorField]], x: Any) -> list[CIR]:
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
    """Raise [`NotControllableError`][fingerplan.errors.NotControllableError] if `dlarc()` fails at ``x``.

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
