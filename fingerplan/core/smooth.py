r"""Smooth motion planning along sequences of flows (Lafferriere and Sussmann).

`DriftlessSystem` is $\dot x = \sum_i u_i g_i(x)$. `plan_smooth()`
is the thesis' Algorithm 1:

1. extend the fields by P. Hall brackets until ``n`` of them span $\mathbb{R}^n$
   at $x_I$ (the first independent ones in basis order);
2. choose the extended input $v$ for the straight line from $x_I$ to
   $x_F$ in time ``T``;
3. integrate the forward P. Hall coordinates ([`fingerplan.core.coordinates`][fingerplan.core.coordinates]);
4. replace each bracket flow by flows of the original fields.

Two conventions are offered, chosen by ``mode``:

``"thesis"``
    as the thesis computes Example 3: the fields frozen at $x_I$,
    $v = B(x_I)^{-1} (x_F - x_I)/T$, the recursion (2.15) and the CBH substitution
    (2.16). The plan is approximate whenever the fields vary along the path.
``"exact"``
    $v(t) = B(x(t))^{-1} (x_F - x_I)/T$ along the straight line, the exact forward
    coordinates, and the exact realisation of the resulting group element by generator
    flows. For a system whose Lie algebra is nilpotent of step ``degree`` the plan reaches
    $x_F$ up to integration round-off.

`plan_smooth_iterated()` is Algorithm 2 (steps of length at most ``max_step`` until the
error is below ``tolerance``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal

import numpy as np

from fingerplan._validation import FloatArray, as_positive, as_positive_int, as_vector
from fingerplan.core.adaptive import AdaptiveEvent, SegmentResult, adaptive_segments
from fingerplan.core.coordinates import forward_hall_coordinates
from fingerplan.core.fields import VectorField, lie_bracket
from fingerplan.core.flows import FlowSequence, bracket_word, realize_group_element
from fingerplan.core.hall import HallBasis, WordPolynomial
from fingerplan.errors import ConvergenceError, InvalidInputError, RankDeficientError

__all__ = [
    "AdaptivePlan",
    "DriftlessSystem",
    "IteratedPlan",
    "PlanningMode",
    "SmoothPlan",
    "plan_smooth",
    "plan_smooth_adaptive",
    "plan_smooth_iterated",
]

PlanningMode = Literal["thesis", "exact"]

MAX_DEGREE = 8
ROUNDOFF = 1e-12


class DriftlessSystem:
    r"""A driftless control system $\\dot x = \\sum_i u_i g_i(x)$.

    Args:
        fields: The control vector fields ``g_1 .. g_m``, on the same state symbols.
        name: A label.

    Raises:
        InvalidInputError: no fields, or duplicate field names.
        DimensionMismatchError: the fields live on different state spaces.
    """

    def __init__(self, fields: Sequence[VectorField], name: str = "system") -> None:
        fs = tuple(fields)
        if not fs:
            raise InvalidInputError("a system needs at least one vector field", fields)
        for f in fs[1:]:
            fs[0]._check_compatible(f)
        names = [f.name for f in fs]
        if len(set(names)) != len(names):
            raise InvalidInputError(f"field names must be distinct, got {names}", names)
        self.fields = fs
        self.name = name
        self._hall_fields: dict[int, tuple[VectorField, ...]] = {}

    @property
    def dim(self) -> int:
        """State dimension ``n``."""
        return self.fields[0].dim

    @property
    def num_inputs(self) -> int:
        """Number of inputs ``m``."""
        return len(self.fields)

    def hall_basis(self, degree: int) -> HallBasis:
        """The P. Hall basis of this system's fields up to ``degree``."""
        return _basis(self.num_inputs, degree)

    def hall_fields(self, degree: int) -> tuple[VectorField, ...]:
        """The vector field of every P. Hall basis element up to ``degree`` (exact brackets)."""
        degree = as_positive_int("degree", degree)
        if degree not in self._hall_fields:
            basis = self.hall_basis(degree)
            out: list[VectorField] = []
            for e in basis.elements:
                if e.generator is not None:
                    out.append(self.fields[e.generator])
                else:
                    left, right = out[e.left], out[e.right]  # type: ignore[index]
                    label = "[" + left.name + "," + right.name + "]"
                    out.append(lie_bracket(left, right, label))
            self._hall_fields[degree] = tuple(out)
        return self._hall_fields[degree]

    def extension(self, x: Any, degree: int | None = None, rank_tol: float = 1e-9) -> tuple[int, list[int]]:
        """Degree and indices of the first ``n`` Hall fields independent at ``x``.

        With ``degree`` None, the smallest degree that spans is used (up to 8).

        Raises:
            RankDeficientError: the Hall fields up to the degree do not span at ``x``.
        """
        xv = as_vector("x", x, self.dim)
        degrees = [as_positive_int("degree", degree)] if degree is not None else list(range(1, MAX_DEGREE + 1))
        rank = 0
        for d in degrees:
            chosen: list[int] = []
            cols: list[FloatArray] = []
            for i, f in enumerate(self.hall_fields(d)):
                if f.is_zero:
                    continue
                trial = np.column_stack([*cols, f(xv)])
                if np.linalg.matrix_rank(trial, tol=rank_tol) > len(cols):
                    cols.append(trial[:, -1])
                    chosen.append(i)
                if len(chosen) == self.dim:
                    return d, chosen
            rank = len(chosen)
        raise RankDeficientError(
            f"the P. Hall fields of {self.name!r} up to degree {degrees[-1]} do not span R^{self.dim}",
            rank,
            self.dim,
            xv.tolist(),
        )

    def extended_matrix(self, x: Any, degree: int, indices: Sequence[int]) -> FloatArray:
        """Columns ``B_i(x)`` for the chosen Hall indices (the matrix ``G_e(x)`` of eq. 2.11)."""
        xv = as_vector("x", x, self.dim)
        fs = self.hall_fields(degree)
        return np.column_stack([fs[i](xv) for i in indices])


def _basis_cache() -> dict[tuple[int, int], HallBasis]:
    return {}


_BASES: dict[tuple[int, int], HallBasis] = _basis_cache()


def _basis(m: int, k: int) -> HallBasis:
    key = (m, k)
    if key not in _BASES:
        _BASES[key] = HallBasis(m, k)
    return _BASES[key]


@dataclass(frozen=True)
class SmoothPlan:
    """The result of `plan_smooth()`.

    Attributes:
        system: The system planned for.
        x_initial: Start state.
        x_goal: Goal state.
        T: Time of the straight-line reference [s].
        mode: ``"thesis"`` or ``"exact"``.
        degree: Degree of the P. Hall basis used.
        extended: Hall indices of the extended system's fields.
        hall_coordinates: Forward P. Hall coordinates ``h(T)`` over the whole basis.
        flows: Flows of the original fields, first to last.
        reached: The state the flows reach when simulated from ``x_initial``.
    """

    system: DriftlessSystem
    x_initial: FloatArray
    x_goal: FloatArray
    T: float
    mode: str
    degree: int
    extended: tuple[int, ...]
    hall_coordinates: FloatArray
    flows: FlowSequence
    reached: FloatArray

    @property
    def basis(self) -> HallBasis:
        """The P. Hall basis used."""
        return self.system.hall_basis(self.degree)

    @cached_property
    def error(self) -> float:
        """Euclidean distance between the reached state and the goal."""
        return float(np.linalg.norm(self.reached - self.x_goal))

    def extended_flows(self) -> list[tuple[str, float]]:
        """The flows of the extended system before substitution: (Hall label, time)."""
        labels = self.basis.labels()
        return [(labels[i], float(h)) for i, h in enumerate(self.hall_coordinates) if h != 0.0]


def _check_mode(mode: str) -> None:
    if mode not in ("thesis", "exact"):
        raise InvalidInputError(f"mode must be 'thesis' or 'exact', got {mode!r}", mode)


def plan_smooth(
    system: DriftlessSystem,
    x_initial: Any,
    x_goal: Any,
    T: float = 1.0,
    mode: PlanningMode = "thesis",
    degree: int | None = None,
    rtol: float = 1e-12,
    atol: float = 1e-12,
) -> SmoothPlan:
    """Plan a flow sequence from ``x_initial`` to ``x_goal`` (thesis Algorithm 1).

    Args:
        system: The driftless system.
        x_initial: Start state, shape ``(n,)``.
        x_goal: Goal state, shape ``(n,)``.
        T: Duration of the straight-line reference [s], > 0.
        mode: ``"thesis"`` or ``"exact"`` (see the module documentation).
        degree: Degree of the P. Hall basis; None picks the smallest that spans at
            ``x_initial``. In ``"exact"`` mode it must be at least the nilpotency step of
            the system for the result to be exact.
        rtol: Relative tolerance of the integrators.
        atol: Absolute tolerance of the integrators.

    Raises:
        ShapeError, NonFiniteError: bad states.
        DomainError: ``T <= 0``.
        RankDeficientError: the extended fields do not span at ``x_initial`` (or, in
            ``"exact"`` mode, somewhere on the straight line).
    """
    _check_mode(mode)
    xi = as_vector("x_initial", x_initial, system.dim)
    xf = as_vector("x_goal", x_goal, system.dim)
    T = as_positive("T", T)
    deg, chosen = system.extension(xi, degree)
    basis = system.hall_basis(deg)
    z = len(basis)
    rate = (xf - xi) / T

    def extended_input(x: FloatArray) -> FloatArray:
        mat = system.extended_matrix(x, deg, chosen)
        if np.linalg.matrix_rank(mat, tol=1e-9) < system.dim:
            raise RankDeficientError(
                "the extended fields lose rank on the straight line",
                int(np.linalg.matrix_rank(mat)),
                system.dim,
                x.tolist(),
            )
        v = np.zeros(z)
        v[chosen] = np.linalg.solve(mat, rate)
        return v

    if mode == "thesis":
        h = forward_hall_coordinates(basis, extended_input(xi), T, "recursion", rtol=rtol, atol=1e-14)
    else:
        h = forward_hall_coordinates(
            basis, lambda t: extended_input(xi + (t / T) * (xf - xi)), T, "exact", rtol=rtol, atol=1e-14
        )

    # Coordinates that are zero up to round-off (a cancelling bracket term, say) would
    # otherwise become flows of times ~1e-8 after the square roots of the CBH words.
    h = np.where(np.abs(h) <= ROUNDOFF * max(1.0, float(np.max(np.abs(h)))), 0.0, h)
    fields = system.hall_fields(deg)
    zero = [i for i, f in enumerate(fields) if f.is_zero]
    if mode == "thesis":
        word = [
            letter for i, hi in enumerate(h) if hi != 0.0 and i not in zero for letter in bracket_word(basis, i, hi)
        ]
        flows = FlowSequence.from_word(word, system.fields)
    else:
        target: WordPolynomial = {(): 1.0}
        for i, hi in enumerate(h):
            if hi != 0.0:
                target = basis.multiply(target, basis.exp(basis.from_hall(np.eye(z)[i] * hi)))
        word = realize_group_element(basis, target, skip=zero)
        flows = FlowSequence.from_word(word, system.fields).merged()
    reached = flows.simulate(xi, rtol, atol)
    return SmoothPlan(system, xi, xf, T, mode, deg, tuple(chosen), h, flows, reached)


@dataclass(frozen=True)
class IteratedPlan:
    """The result of `plan_smooth_iterated()`.

    Attributes:
        steps: One `SmoothPlan` per iteration.
        reached: The final state.
        error: Distance from the final state to the goal.
    """

    steps: tuple[SmoothPlan, ...]
    reached: FloatArray
    error: float

    @property
    def flows(self) -> FlowSequence:
        """All flows, in order."""
        out = FlowSequence()
        for s in self.steps:
            out = out + s.flows
        return out


def plan_smooth_iterated(
    system: DriftlessSystem,
    x_initial: Any,
    x_goal: Any,
    tolerance: float = 1e-6,
    max_step: float = 0.5,
    T: float = 1.0,
    mode: PlanningMode = "thesis",
    degree: int | None = None,
    max_iterations: int = 100,
) -> IteratedPlan:
    r"""Reach ``x_goal`` within ``tolerance`` by repeated Algorithm 1 (thesis Algorithm 2).

    Each iteration aims at $y_i = x_i + \\min(1, D_a / \\|x_F - x_i\\|)(x_F - x_i)$
    (eq. 2.28) with $D_a$ = ``max_step``, and continues from the state actually
    reached. The thesis leaves the critical step length to experiment; here a step that
    does not end closer to its sub-goal $y_i$ than it started (Lafferriere and
    Sussmann's convergence condition) is discarded and $D_a$ is halved.

    Raises:
        ConvergenceError: the error is still above ``tolerance`` after ``max_iterations``
            attempted steps (discarded ones included).
    """
    xi = as_vector("x_initial", x_initial, system.dim)
    xf = as_vector("x_goal", x_goal, system.dim)
    tol = as_positive("tolerance", tolerance)
    da = as_positive("max_step", max_step)
    max_iterations = as_positive_int("max_iterations", max_iterations)
    x = xi
    err = float(np.linalg.norm(xf - x))
    steps: list[SmoothPlan] = []
    tries = 0
    while err > tol:
        if tries >= max_iterations:
            raise ConvergenceError("iterated smooth planning did not converge", err, tol, tries)
        tries += 1
        y = x + min(1.0, da / err) * (xf - x)
        step = plan_smooth(system, x, y, T, mode, degree)
        if step.error >= float(np.linalg.norm(y - x)):
            # Beyond the critical distance here (the reached state is not closer to the
            # sub-goal than the start): shrink the admissible step and retry.
            da *= 0.5
            continue
        steps.append(step)
        x = step.reached
        err = float(np.linalg.norm(xf - x))
    return IteratedPlan(tuple(steps), x, err)


@dataclass(frozen=True)
class AdaptivePlan:
    """The result of `plan_smooth_adaptive()`: one time-scaled plan per segment.

    Attributes:
        segments: The segments; ``segment.plan`` is the `SmoothPlan`.
        events: Points inserted or deleted by Algorithm 4.
    """

    segments: tuple[SegmentResult[SmoothPlan], ...]
    events: tuple[AdaptiveEvent, ...]

    @property
    def reached(self) -> FloatArray:
        """The final state."""
        return self.segments[-1].reached

    @property
    def flows(self) -> FlowSequence:
        """All flows, each segment scaled to its prescribed duration (Proposition 3)."""
        out = FlowSequence()
        for s in self.segments:
            if len(s.plan.flows):
                out = out + s.plan.flows.scaled_to(s.duration)
        return out


def plan_smooth_adaptive(
    system: DriftlessSystem,
    points: Any,
    times: Any,
    adaptive: bool = True,
    mode: PlanningMode = "thesis",
    degree: int | None = None,
    F: float = 1.0 / 3.0,
    S: float = 0.5,
    k: int = 3,
) -> AdaptivePlan:
    """Pass representative points at prescribed times (thesis Algorithm 4 with Algorithm 1).

    Each segment is planned by `plan_smooth()` from the state reached so far and then
    time-scaled (Proposition 3) to end at its prescribed time. See
    [`fingerplan.core.adaptive`][fingerplan.core.adaptive] for the insertion and deletion rules.

    Args:
        system: The driftless system.
        points: Representative points, shape ``(r + 1, n)``.
        times: Prescribed times, strictly increasing.
        adaptive: False plans the segments as given.
        mode: Convention of `plan_smooth()`.
        degree: P. Hall degree (None: smallest that spans).
        F: Insertion threshold fraction.
        S: Deletion safety factor.
        k: Points inserted at a time.
    """

    def segment(start: FloatArray, target: FloatArray, _i: int) -> tuple[FloatArray, SmoothPlan]:
        p = plan_smooth(system, start, target, 1.0, mode, degree)
        return p.reached, p

    segs, events = adaptive_segments(points, times, segment, adaptive, F, S, k)
    return AdaptivePlan(tuple(segs), tuple(events))
