r"""Theorem 5's sufficient conditions and the optimal CIR (thesis Ch. 5: Theorem 5, Algorithm 10).

* `theorem5_conditions()`: the conditions AS1-AS3 of Theorem 5 at a point, with the
  generator set (Definition 27) and structure vector (Definition 28);
* `nilpotency_step()`: the step of the Lie algebra a set of fields generates;
* `optimal_basis_representations()`, `optimal_dimension_representations()`,
  `optimal_cir()`: Propositions 10-11 and the heuristic optimum of Algorithm 10
  (the largest number of fields per interior, eq. 5.19).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from fingerplan._validation import as_positive_int, as_vector
from fingerplan.core.fields import VectorField, lie_bracket, rank_at
from fingerplan.core.involutive import CIR
from fingerplan.errors import PlanningError

__all__ = [
    "Theorem5Report",
    "interior_positions",
    "nilpotency_step",
    "optimal_basis_representations",
    "optimal_cir",
    "optimal_dimension_representations",
    "theorem5_conditions",
]


def interior_positions(cir: CIR) -> list[int]:
    """For each field of the CIR, the position of its interior."""
    return [j for j, it in enumerate(cir.interiors) for _ in it]


def nilpotency_step(fields: Sequence[VectorField], max_degree: int = 5) -> int | None:
    r"""The step of the Lie algebra the fields generate, or None if brackets of ``max_degree`` remain.

    Left-normed brackets $[g_{i_1}, [g_{i_2}, \dots]]$ of degree ``d`` span the
    degree-``d`` part; the algebra is nilpotent of step ``d - 1`` when they all vanish.
    """
    gens = list(fields)
    level = list(gens)
    for d in range(2, as_positive_int("max_degree", max_degree, 2) + 1):
        nxt: list[VectorField] = []
        for g in gens:
            for b in level:
                br = lie_bracket(g, b)
                if br.is_zero or any(br.equals(o) for o in nxt):
                    continue
                nxt.append(br)
        if not nxt:
            return d - 1
        level = nxt
    return None


@dataclass(frozen=True)
class Theorem5Report:
    """The conditions of Theorem 5 for one CIR at one point.

    Attributes:
        cir: The sequence of involutive interiors checked.
        rank: Rank of all its fields at the point (AS1 needs ``n``).
        dimension: ``n``.
        nonsingular: Per interior, whether its rank at the point is its rank nearby (AS2).
        generators: Indices (into ``cir.fields``) of ``n`` independent fields, one or more
            in each interior's independent core, that generate a nilpotent Lie algebra
            (AS3, Definition 27), or None.
        candidate: The first ``n`` fields that satisfy AS3 (i)-(ii) but not (iii): the set
            Algorithm 10 "assumes" nilpotent (an approximation), or None.
        step: Nilpotency step of ``generators`` (None without them).
        reasons: Why a condition fails, one line each.
    """

    cir: CIR
    rank: int
    dimension: int
    nonsingular: tuple[bool, ...]
    generators: tuple[int, ...] | None
    candidate: tuple[int, ...] | None
    step: int | None
    reasons: tuple[str, ...]

    @property
    def as1(self) -> bool:
        """AS1: the interiors span the state space."""
        return self.rank == self.dimension

    @property
    def as2(self) -> bool:
        """AS2: every interior is nonsingular."""
        return all(self.nonsingular)

    @property
    def as3(self) -> bool:
        """AS3: a nilpotent generator set exists."""
        return self.generators is not None

    @property
    def holds(self) -> bool:
        """All of AS1-AS3 (the sequence is a CIR by Theorem 5)."""
        return self.as1 and self.as2 and self.as3

    @property
    def generator_set(self) -> tuple[int, ...] | None:
        """The generators to plan with: the nilpotent set, else the approximate candidate."""
        return self.generators if self.generators is not None else self.candidate

    def generator_names(self) -> tuple[str, ...]:
        """Names of `generator_set`'s fields."""
        return tuple(self.cir.fields[i].name for i in self.generator_set or ())

    def structure_vector(self) -> tuple[int, ...]:
        """Definition 28: how many generators each interior holds."""
        where = interior_positions(self.cir)
        return tuple(sum(1 for i in self.generator_set or () if where[i] == j) for j in range(len(self.cir.interiors)))


def theorem5_conditions(
    cir: CIR, x: Any, max_degree: int = 5, samples: int = 8, radius: float = 1e-3, seed: int = 0
) -> Theorem5Report:
    """Check AS1-AS3 of Theorem 5 for ``cir`` at ``x``.

    AS2 (nonsingular interiors) compares each interior's rank at ``x`` with its rank at
    ``samples`` random points within ``radius``: a rank that rises nearby is singular at
    ``x``. AS3 searches the ``n``-subsets of the CIR's fields for one that is independent
    at ``x``, holds a field of every interior that is independent of the other interiors
    (its independent core, Definition 23), and generates a nilpotent Lie algebra (all
    brackets of some degree up to ``max_degree`` vanish).
    """
    xv = as_vector("x", x)
    n = xv.shape[0]
    fields = list(cir.fields)
    where = interior_positions(cir)
    reasons: list[str] = []
    rank = rank_at(fields, xv)
    if rank < n:
        reasons.append(f"AS1: the interiors span rank {rank} of {n}")
    rng = np.random.default_rng(seed)
    nearby = xv + radius * rng.standard_normal((as_positive_int("samples", samples), n))
    nonsingular = []
    for j, name in enumerate(cir.strata):
        own = [f for f, w in zip(fields, where) if w == j]
        r0 = rank_at(own, xv)
        r_near = max(rank_at(own, p) for p in nearby)
        nonsingular.append(r0 == r_near)
        if r0 != r_near:
            reasons.append(f"AS2: the interior of {name} has rank {r0} at x but {r_near} nearby (singular)")
    generators = candidate = None
    step = None
    # A subalgebra of a nilpotent algebra is nilpotent: a pair that is not rules out
    # every set that holds it, before the (costlier) check of whole sets.
    bad_pairs = {
        pair for pair in itertools.combinations(range(len(fields)), 2) if _step(fields, pair, max_degree) is None
    }
    for subset in itertools.combinations(range(len(fields)), n):
        chosen = [fields[i] for i in subset]
        if rank_at(chosen, xv) < n:
            continue
        cores = True
        for j in range(len(cir.interiors)):
            others = [f for f, w in zip(fields, where) if w != j]
            base = rank_at(others, xv)
            if not any(where[i] == j and rank_at([*others, fields[i]], xv) == base + 1 for i in subset):
                cores = False
                break
        if not cores:
            continue
        if candidate is None:
            candidate = tuple(subset)
        if any(pair in bad_pairs for pair in itertools.combinations(subset, 2)):
            continue
        s = _step(fields, subset, max_degree)
        if s is not None:
            generators, step = tuple(subset), s
            break
    if generators is None:
        if candidate is None:
            reasons.append("AS3: no n independent fields with one in every interior's independent core (AS3 i-ii)")
        else:
            names = [fields[i].name for i in candidate]
            reasons.append(f"AS3 (iii): no generator set is nilpotent up to degree {max_degree} (e.g. {names} is not)")
    if generators is not None:
        candidate = None
    return Theorem5Report(cir, rank, n, tuple(nonsingular), generators, candidate, step, tuple(reasons))


@lru_cache(maxsize=4096)
def _step_of(fields: frozenset[VectorField], max_degree: int) -> int | None:
    return nilpotency_step(sorted(fields, key=lambda f: f.name), max_degree)


def _step(fields: Sequence[VectorField], subset: Sequence[int], max_degree: int) -> int | None:
    return _step_of(frozenset(fields[i] for i in subset), max_degree)


# -- Algorithm 10 ----------------------------------------------------------------------
def optimal_basis_representations(cirs: Sequence[CIR]) -> list[CIR]:
    """Proposition 10: the CIRs with the fewest interiors (fewest basis points)."""
    if not cirs:
        raise PlanningError("no completely involutive representation to choose from")
    fewest = min(len(c.interiors) for c in cirs)
    return [c for c in cirs if len(c.interiors) == fewest]


def optimal_dimension_representations(cirs: Sequence[CIR]) -> dict[int, list[CIR]]:
    """Proposition 11: for each length ``l``, the CIRs of that length with the most fields."""
    if not cirs:
        raise PlanningError("no completely involutive representation to choose from")
    out: dict[int, list[CIR]] = {}
    for length in sorted({len(c.interiors) for c in cirs}):
        same = [c for c in cirs if len(c.interiors) == length]
        most = max(c.dimension for c in same)
        out[length] = [c for c in same if c.dimension == most]
    return out


def optimal_cir(cirs: Sequence[CIR]) -> CIR:
    """Algorithm 10's heuristic optimum (eq. 5.19): of the OBRs and ODRs, the most fields per interior.

    Ties go to the larger CIR, then to the first listed.
    """
    pool = [*optimal_basis_representations(cirs)]
    for group in optimal_dimension_representations(cirs).values():
        pool.extend(c for c in group if c not in pool)
    return max(pool, key=lambda c: (c.dimension / len(c.interiors), c.dimension))
