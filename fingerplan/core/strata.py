r"""Stratified systems: strata, level functions, moving-on and moving-off fields (thesis 2.2).

A `StratifiedSystem` is a state space $\mathbb{R}^n$ with level functions
$H_l$ (the admissible side is $H_l \ge 0$; a foot height, a fingertip's
distance to the object), strata $S_I = \{H_l = 0,\ l \in I\}$ each with its own
moving-on fields (Definition 18), and one moving-off field per level function
(Definition 17), the field that breaks or makes constraint ``l``.

The bottom stratum is the one with every constraint. Its bottom stratified system (BSS,
eq. 2.55) collects the moving-on fields of all strata, corrected to be tangent to the
bottom stratum with the moving-off fields (eq. 2.53) and cut to the bottom stratum's
coordinates; extending it by brackets gives the bottom stratified extended system
(eq. 2.56) that Algorithm 1 plans on. The commutation test of Corollary 1 and the
controllability test of Theorem 4 live here too; the planner that uses them is
[`fingerplan.core.stratified`][fingerplan.core.stratified].
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp

from fingerplan._validation import FloatArray, as_positive_int, as_vector
from fingerplan.core.fields import VectorField, _vanishes, lie_bracket
from fingerplan.core.smooth import DriftlessSystem
from fingerplan.errors import (
    DimensionMismatchError,
    DomainError,
    InvalidInputError,
    ModelError,
    NonCommutingError,
    NotControllableError,
)

__all__ = [
    "BottomStratifiedSystem",
    "ControllabilityReport",
    "StratifiedSystem",
    "Stratum",
]


@dataclass(frozen=True)
class Stratum:
    """A stratum: the level functions that vanish on it and its moving-on fields.

    Attributes:
        name: Label, e.g. ``"S12"``.
        constrained: Names of the level functions that vanish on the stratum.
        fields: Moving-on fields, on the full state.
    """

    name: str
    constrained: frozenset[str]
    fields: tuple[VectorField, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "constrained", frozenset(self.constrained))
        object.__setattr__(self, "fields", tuple(self.fields))

    def field(self, name: str) -> VectorField:
        """The moving-on field called ``name``."""
        for f in self.fields:
            if f.name == name:
                return f
        raise InvalidInputError(
            f"stratum {self.name!r} has no field {name!r}; it has {[f.name for f in self.fields]}", name
        )


@dataclass(frozen=True)
class ControllabilityReport:
    """The test of Theorem 4 along a nested sequence of strata at a point.

    Attributes:
        sequence: Stratum names, bottom first.
        point: The point tested.
        degree: Bracket degree of the involutive closures.
        ranks: Rank of each stratum's involutive closure at the point.
        rank: Rank of their sum.
        dimension: Dimension of the top stratum of the sequence.
    """

    sequence: tuple[str, ...]
    point: FloatArray
    degree: int
    ranks: tuple[int, ...]
    rank: int
    dimension: int

    @property
    def holds(self) -> bool:
        """True when the sum of the closures spans the top stratum's tangent space."""
        return self.rank == self.dimension


@dataclass(frozen=True)
class BottomStratifiedSystem:
    """The bottom stratified system (eq. 2.55) of a `StratifiedSystem`.

    Attributes:
        system: The BSS as a driftless system on the bottom stratum's coordinates.
        origins: For each BSS field, the stratum it comes from.
        full_fields: Each BSS field on the full state (tangency-corrected, eq. 2.53);
            the field that actually flows.
        coordinates: Indices of the bottom coordinates in the full state.
    """

    system: DriftlessSystem
    origins: tuple[str, ...]
    full_fields: tuple[VectorField, ...]
    coordinates: tuple[int, ...]

    def restrict(self, x: FloatArray) -> FloatArray:
        """Bottom coordinates of a full state."""
        return np.asarray(x, dtype=float)[list(self.coordinates)]


class StratifiedSystem:
    r"""A stratified control system (thesis Definitions 13-18).

    Args:
        symbols: State symbols, in state order.
        levels: Level function of each constraint, by name (sympy expressions or
            strings in ``symbols``); the admissible side is ``H >= 0``.
        moving_off: One moving-off field per level function, by level name: the field
            whose flow with input +1 lifts ``H`` off 0 (it must have
            $\langle dH, f\rangle > 0$ on the bottom stratum).
        strata: The strata with their moving-on fields. Exactly one stratum must hold
            every constraint (the bottom stratum).
        bss_order: The BSS fields as ``(stratum, field)`` names, in the order of the
            P. Hall generators. Default: every stratum's fields in declaration order.
            Fields equal (on the bottom) to an earlier one are dropped, so a field shared
            by the bottom and a higher stratum runs in whichever comes first.
        name: A label.

    Raises:
        DimensionMismatchError: a field's dimension differs from the state's.
        InvalidInputError: unknown level names, duplicate strata.
        ModelError: no single bottom stratum, a moving-off field that does not lift its
            level, or a moving-on field that is not tangent to its stratum.
    """

    def __init__(
        self,
        symbols: Sequence[sp.Symbol],
        levels: Mapping[str, Any],
        moving_off: Mapping[str, VectorField],
        strata: Sequence[Stratum],
        bss_order: Sequence[tuple[str, str]] | None = None,
        name: str = "stratified system",
    ) -> None:
        self.symbols = tuple(symbols)
        self.name = name
        n = len(self.symbols)
        local = {s.name: s for s in self.symbols}
        self.levels: dict[str, sp.Expr] = {}
        for lname, expr in levels.items():
            e = sp.sympify(expr, locals=local)
            if not e.free_symbols <= set(self.symbols):
                raise InvalidInputError(f"level function {lname!r} = {e} uses symbols outside the state", expr)
            self.levels[lname] = e
        self.strata: dict[str, Stratum] = {}
        for st in strata:
            if st.name in self.strata:
                raise InvalidInputError(f"stratum {st.name!r} is declared twice", st.name)
            unknown = set(st.constrained) - set(self.levels)
            if unknown:
                raise InvalidInputError(
                    f"stratum {st.name!r} names unknown level functions {sorted(unknown)}; "
                    f"declared: {sorted(self.levels)}",
                    sorted(unknown),
                )
            for f in st.fields:
                _check_dim(f, n, f"moving-on field {f.name!r} of stratum {st.name!r}")
                if f.symbols != self.symbols:
                    raise InvalidInputError(f"field {f.name!r} of {st.name!r} is not on the system's symbols", f)
            self.strata[st.name] = st
        full = frozenset(self.levels)
        bottoms = [s for s in self.strata.values() if s.constrained == full]
        if len(bottoms) != 1:
            raise ModelError(
                f"{name!r} needs exactly one bottom stratum holding all constraints {sorted(full)}, "
                f"found {[s.name for s in bottoms]}"
            )
        self.bottom = bottoms[0]
        missing = full - set(moving_off)
        if missing:
            raise ModelError(f"no moving-off field for level functions {sorted(missing)}")
        self.moving_off: dict[str, VectorField] = {}
        for lname in self.levels:
            f = moving_off[lname]
            _check_dim(f, n, f"moving-off field {f.name!r} of level {lname!r}")
            rate = self._on_stratum(self.level_rate(lname, f), self.bottom)
            if _vanishes(rate, self.symbols):
                raise ModelError(f"moving-off field {f.name!r} does not change level {lname!r} on the bottom stratum")
            self.moving_off[lname] = f
        for st in self.strata.values():
            for f in st.fields:
                for lname in st.constrained:
                    rate = self._on_stratum(self.level_rate(lname, f), st)
                    if not _vanishes(rate, self.symbols):
                        raise ModelError(
                            f"moving-on field {f.name!r} of stratum {st.name!r} is not tangent to it: "
                            f"dH_{lname} . {f.name} = {rate}"
                        )
        self._bss_order = tuple(bss_order) if bss_order is not None else None

    # -- geometry -----------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """State dimension ``n``."""
        return len(self.symbols)

    def level_rate(self, level: str, f: VectorField) -> sp.Expr:
        r"""$\langle dH, f \rangle$ as an expression."""
        h = self.levels[level]
        return sp.expand(sum(sp.diff(h, s) * e for s, e in zip(self.symbols, f.expressions)))

    def _on_stratum(self, expr: sp.Expr, st: Stratum) -> sp.Expr:
        """Substitute the constraints of ``st`` where a level function is a state coordinate."""
        subs = {h: 0 for lname, h in self.levels.items() if lname in st.constrained and h in self.symbols}
        return sp.expand(expr.subs(subs)) if subs else expr

    @cached_property
    def _level_functions(self) -> dict[str, Any]:
        """Every level function compiled once (``math``)."""
        return {k: sp.lambdify(self.symbols, h, "math") for k, h in self.levels.items()}

    def level_values(self, x: Any) -> dict[str, float]:
        """Value of every level function at ``x``."""
        xv = as_vector("x", x, self.dim)
        return {k: float(fn(*xv)) for k, fn in self._level_functions.items()}

    def stratum_of(self, x: Any, tol: float = 1e-9) -> Stratum:
        """The stratum that contains ``x`` (the levels within ``tol`` of 0 are its constraints).

        Raises:
            DomainError: a level function is below ``-tol`` (a forbidden state), or no
                declared stratum has exactly those constraints.
        """
        values = self.level_values(x)
        bad = {k: v for k, v in values.items() if v < -tol}
        if bad:
            raise DomainError(f"state {list(np.asarray(x, dtype=float))} is on the forbidden side of {bad}", x)
        on = frozenset(k for k, v in values.items() if abs(v) <= tol)
        for st in self.strata.values():
            if st.constrained == on:
                return st
        raise DomainError(f"no declared stratum has exactly the constraints {sorted(on)} that hold at x", x)

    def check_in_bottom(self, name: str, x: Any, tol: float = 1e-9) -> FloatArray:
        """Return ``x`` as a vector, or raise `DomainError` if it is not on the bottom stratum."""
        xv = as_vector(name, x, self.dim)
        st = self.stratum_of(xv, tol)
        if st is not self.bottom:
            raise DomainError(
                f"{name} = {xv.tolist()} lies in stratum {st.name!r}, not in the bottom stratum {self.bottom.name!r}",
                x,
            )
        return xv

    # -- Proposition 1 / Corollary 1 ----------------------------------------------------
    def free_levels(self, stratum: Stratum) -> list[str]:
        """Levels free in ``stratum`` (constrained on the bottom), in declaration order."""
        return [k for k in self.levels if k not in stratum.constrained]

    def commutation_failures(self) -> list[tuple[str, str, str, str]]:
        """Pairs that violate Corollary 1: moving-on fields that do not commute with a moving-off field.

        A switch between two declared strata that differ in one level ``l`` uses the
        moving-off field of ``l``; Goodwine's reordering (eq. 2.49-2.52) needs it to
        commute with the moving-on fields of both strata (on each stratum).

        Returns:
            ``(stratum, moving-on field, moving-off field, bracket)`` for each failure.
        """
        out = []
        declared = {st.constrained for st in self.strata.values()}
        for st in self.strata.values():
            for lname in self.levels:
                if st.constrained ^ {lname} not in declared:
                    continue
                off = self.moving_off[lname]
                for g in st.fields:
                    br = lie_bracket(off, g)
                    comps = [self._on_stratum(e, st) for e in br.expressions]
                    if not all(_vanishes(c, self.symbols) for c in comps):
                        out.append((st.name, g.name, off.name, str([sp.simplify(c) for c in comps])))
        return out

    @cached_property
    def _commutation_verdict(self) -> list[tuple[str, str, str, str]]:
        return self.commutation_failures()

    def check_commutation(self) -> None:
        """Raise `NonCommutingError`, naming the pairs, if Corollary 1 fails.

        The symbolic check depends on the system alone: it runs once, and later calls
        repeat its verdict.
        """
        bad = self._commutation_verdict
        if bad:
            raise NonCommutingError(f"{self.name!r}: moving-off fields do not commute with moving-on fields", bad)

    # -- Theorem 4 ----------------------------------------------------------------------
    def distribution(self, stratum: Stratum) -> list[VectorField]:
        """The fields of a stratum: its moving-on fields and the moving-off fields of its free levels."""
        return [*stratum.fields, *(self.moving_off[k] for k in self.free_levels(stratum))]

    def controllability(self, x0: Any, sequence: Sequence[str], degree: int = 3) -> ControllabilityReport:
        """Theorem 4 (Goodwine) along a nested sequence of strata, bottom first.

        The involutive closure of each stratum's distribution is approximated by its
        P. Hall brackets up to ``degree``; their sum must span the tangent space of the top
        stratum of the sequence (``n`` minus its number of constraints).

        Raises:
            InvalidInputError: unknown strata, or a sequence that is not nested.
            DomainError: ``x0`` is not in the first stratum of the sequence.
        """
        seq = [self._stratum(s) for s in sequence]
        if not seq:
            raise InvalidInputError("the sequence of strata is empty", sequence)
        for a, b in itertools.pairwise(seq):
            if not b.constrained < a.constrained:
                raise InvalidInputError(
                    f"strata {a.name!r} and {b.name!r} are not nested ({b.name} must contain {a.name})", sequence
                )
        xv = as_vector("x0", x0, self.dim)
        where = self.stratum_of(xv)
        if where is not seq[0]:
            raise DomainError(f"x0 lies in {where.name!r}, not in {seq[0].name!r}", x0)
        degree = as_positive_int("degree", degree)
        cols: list[FloatArray] = []
        ranks = []
        for st in seq:
            fs = self.distribution(st)
            if not fs:
                ranks.append(0)
                continue
            vecs = [f(xv) for f in DriftlessSystem(fs, st.name).hall_fields(degree)]
            ranks.append(int(np.linalg.matrix_rank(np.column_stack(vecs), tol=1e-9)))
            cols.extend(vecs)
        rank = int(np.linalg.matrix_rank(np.column_stack(cols), tol=1e-9)) if cols else 0
        return ControllabilityReport(
            tuple(s.name for s in seq), xv, degree, tuple(ranks), rank, self.dim - len(seq[-1].constrained)
        )

    def check_controllable(self, x0: Any, sequence: Sequence[str], degree: int = 3) -> ControllabilityReport:
        """Like `controllability()`, raising `NotControllableError` if the test fails."""
        rep = self.controllability(x0, sequence, degree)
        if not rep.holds:
            raise NotControllableError(
                f"{self.name!r} fails Theorem 4 along {' < '.join(rep.sequence)}", rep.rank, rep.dimension, x0
            )
        return rep

    def name_of(self, free: Sequence[str]) -> str:
        """Name of the stratum in which exactly the levels ``free`` are lifted."""
        con = frozenset(self.levels) - set(free)
        for st in self.strata.values():
            if st.constrained == con:
                return st.name
        return "{" + ",".join(sorted(con)) + "}"

    def _stratum(self, name: str) -> Stratum:
        if name not in self.strata:
            raise InvalidInputError(f"unknown stratum {name!r}; declared: {sorted(self.strata)}", name)
        return self.strata[name]

    # -- eq. 2.53, 2.55 ------------------------------------------------------------------
    def tangent_to_bottom(self, f: VectorField, stratum: Stratum) -> VectorField:
        r"""Eq. (2.53): $\tilde g = g - F (dH\,F)^{-1} dH\,g$ over the levels free in ``stratum``.

        ``F`` holds the moving-off fields of those levels; the result has no component
        along them (it is tangent to the bottom stratum) and differs from ``g`` by a
        combination of moving-off fields, which commute with it.
        """
        free = self.free_levels(stratum)
        if not free:
            return f
        dh_g = sp.Matrix([self.level_rate(k, f) for k in free])
        if all(_vanishes(e, self.symbols) for e in dh_g):
            return f
        dh_f = sp.Matrix([[self.level_rate(k, self.moving_off[j]) for j in free] for k in free])
        coeff = dh_f.LUsolve(dh_g)
        comps = sp.Matrix(f.expressions)
        for c, j in zip(coeff, free):
            comps -= c * sp.Matrix(self.moving_off[j].expressions)
        return VectorField([sp.simplify(e) for e in comps], self.symbols, f.name)

    @cached_property
    def bottom_coordinates(self) -> tuple[int, ...]:
        """Indices of the state coordinates that chart the bottom stratum.

        Raises:
            ModelError: a level function is not a plain state coordinate (the BSS needs
                the constraint coordinates to cut; change coordinates first).
        """
        cut = []
        for lname, h in self.levels.items():
            if h not in self.symbols:
                raise ModelError(
                    f"level function {lname!r} = {h} is not a state coordinate; the bottom stratified system "
                    "needs coordinates in which each constraint is a coordinate (e.g. fitted coordinates)"
                )
            cut.append(self.symbols.index(h))
        return tuple(i for i in range(self.dim) if i not in cut)

    @cached_property
    def bss(self) -> BottomStratifiedSystem:
        """The bottom stratified system (eq. 2.55), fields cut to the bottom's coordinates."""
        keep = self.bottom_coordinates
        syms = tuple(self.symbols[i] for i in keep)
        zero = {h: 0 for h in self.levels.values()}
        order = self._bss_order or [(s.name, f.name) for s in self.strata.values() for f in s.fields]
        fields: list[VectorField] = []
        origins: list[str] = []
        full: list[VectorField] = []
        for sname, fname in order:
            st = self._stratum(sname)
            g = self.tangent_to_bottom(st.field(fname), st)
            cut = VectorField([sp.expand(g.expressions[i].subs(zero)) for i in keep], syms, fname)
            if cut.is_zero or any(cut.equals(other) for other in fields):
                continue
            fields.append(cut)
            origins.append(sname)
            full.append(g)
        if not fields:
            raise ModelError(f"{self.name!r} has no moving-on fields for its bottom stratified system")
        return BottomStratifiedSystem(DriftlessSystem(fields, f"BSS of {self.name}"), tuple(origins), tuple(full), keep)

    def __repr__(self) -> str:
        return f"StratifiedSystem({self.name!r}, n={self.dim}, strata={list(self.strata)})"


def _check_dim(f: VectorField, n: int, what: str) -> None:
    if not isinstance(f, VectorField):
        raise InvalidInputError(f"{what} must be a VectorField, got {f!r}", f)
    if f.dim != n:
        raise DimensionMismatchError(f"{what} has {f.dim} components, the state has {n}", f, expected=n, got=f.dim)
