r"""Flows and flow sequences, as data, and their simulation.

A `Flow` runs one vector field with a constant input ``amplitude`` for a duration
``time`` [s]; its flow parameter is ``time * amplitude`` (the thesis' signed flow time at
unit input). A `FlowSequence` applies its flows in order, first to last: the
thesis writes the same sequence right to left,
$\Phi(B_z, t_z) \circ \dots \circ \Phi(B_1, t_1)(x_I)$ (eq. 2.13).

Bracket flows are replaced by flows of the generators with the Campbell-Baker-Hausdorff
sequence (eq. 2.16), recursively for nested brackets (`bracket_word()`), and a group
element of the free nilpotent Lie group can be realised exactly by such words
(`realize_group_element()`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_finite, as_nonnegative, as_positive, as_vector
from fingerplan.core.fields import VectorField
from fingerplan.core.hall import HallBasis, WordPolynomial
from fingerplan.errors import DimensionMismatchError, InvalidInputError, PlanningError

__all__ = [
    "Flow",
    "FlowSequence",
    "Word",
    "bracket_word",
    "flow_map",
    "realize_group_element",
    "word_to_group",
]

# A word: (generator index, flow parameter) pairs, applied first to last.
Word = list[tuple[int, float]]


@dataclass(frozen=True)
class Flow:
    """One flow: ``field`` driven by the constant input ``amplitude`` for ``time`` seconds.

    Attributes:
        field: The vector field.
        time: Duration [s], >= 0.
        amplitude: The constant input (signed).
        stratum: Name of the stratum the flow runs in, if any (for a moving-off flow,
            the higher of the two strata it joins: the one it is in after it starts).
        moving_off: True for a flow that switches strata (Definition 17).
    """

    field: VectorField
    time: float
    amplitude: float = 1.0
    stratum: str | None = None
    moving_off: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.field, VectorField):
            raise InvalidInputError(f"Flow.field must be a VectorField, got {self.field!r}", self.field)
        object.__setattr__(self, "time", as_nonnegative("Flow.time", self.time))
        object.__setattr__(self, "amplitude", as_finite("Flow.amplitude", self.amplitude))

    @classmethod
    def signed(cls, field: VectorField, parameter: float, stratum: str | None = None) -> Flow:
        """Flow of ``field`` with unit input for the signed time ``parameter``."""
        p = as_finite("parameter", parameter)
        return cls(field, abs(p), 1.0 if p >= 0 else -1.0, stratum)

    @property
    def parameter(self) -> float:
        """Signed flow time at unit input, ``time * amplitude``."""
        return self.time * self.amplitude

    def apply(self, x: Any, rtol: float = 1e-12, atol: float = 1e-12) -> FloatArray:
        """The state reached from ``x`` at the end of the flow."""
        return flow_map(self.field, x, self.parameter, rtol, atol)

    def describe(self) -> str:
        """Short text such as ``Phi(g1, 0.5, -4)``."""
        where = f" in {self.stratum}" if self.stratum else ""
        kind = " (moving off)" if self.moving_off else ""
        return f"Phi({self.field.name}, {self.time:.6g}, {self.amplitude:+.6g}){where}{kind}"


def flow_map(field: VectorField, x: Any, parameter: float, rtol: float = 1e-12, atol: float = 1e-12) -> FloatArray:
    """The flow of ``field`` for the signed time ``parameter`` from ``x``.

    Constant fields are moved in closed form; other fields are integrated with an 8th
    order Runge-Kutta method (DOP853) to the given tolerances.
    """
    x0 = as_vector("x", x, field.dim)
    p = as_finite("parameter", parameter)
    if p == 0.0:
        return x0
    if field.is_constant:
        return x0 + p * field.evaluate_unchecked(x0)
    sign = 1.0 if p > 0 else -1.0
    sol = solve_ivp(
        lambda _t, y: sign * field.evaluate_unchecked(y),
        (0.0, abs(p)),
        x0,
        method="DOP853",
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise PlanningError(f"integration of {field.name!r} from {x0.tolist()} failed: {sol.message}")
    return np.asarray(sol.y[:, -1], dtype=float)


@dataclass(frozen=True)
class FlowSequence:
    """Flows applied in order, first to last.

    Attributes:
        flows: The flows.
    """

    flows: tuple[Flow, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        flows = tuple(self.flows)
        dims = {f.field.dim for f in flows}
        if len(dims) > 1:
            raise DimensionMismatchError(
                "flows of a sequence must share the state dimension", flows, min(dims), max(dims)
            )
        object.__setattr__(self, "flows", flows)

    def __iter__(self) -> Iterator[Flow]:
        return iter(self.flows)

    def __len__(self) -> int:
        return len(self.flows)

    def __getitem__(self, i: int) -> Flow:
        return self.flows[i]

    def __add__(self, other: FlowSequence) -> FlowSequence:
        return FlowSequence(self.flows + tuple(other.flows))

    @property
    def total_time(self) -> float:
        """Sum of the durations [s]."""
        return float(sum(f.time for f in self.flows))

    def simulate(self, x0: Any, rtol: float = 1e-12, atol: float = 1e-12) -> FloatArray:
        """The state reached from ``x0`` after all the flows."""
        x = np.array(x0, dtype=float)
        for f in self.flows:
            x = f.apply(x, rtol, atol)
        return x

    def states(self, x0: Any, rtol: float = 1e-12, atol: float = 1e-12) -> FloatArray:
        """The states at the start and after each flow, shape ``(len + 1, n)``."""
        out = [as_vector("x0", x0)]
        for f in self.flows:
            out.append(f.apply(out[-1], rtol, atol))
        return np.array(out)

    def trajectory(
        self, x0: Any, samples_per_flow: int = 20, rtol: float = 1e-10, atol: float = 1e-12
    ) -> tuple[FloatArray, FloatArray]:
        """Times and states sampled along the sequence (for plots).

        Returns:
            ``(t, x)`` with ``t`` of shape ``(N,)`` and ``x`` of shape ``(N, n)``.
        """
        ts, xs = [0.0], [as_vector("x0", x0)]
        t0 = 0.0
        for f in self.flows:
            if f.time == 0.0:
                continue
            grid = np.linspace(0.0, f.time, samples_per_flow + 1)[1:]
            x_start = xs[-1]
            if f.field.is_constant:
                seg = [x_start + s * f.amplitude * f.field.evaluate_unchecked(x_start) for s in grid]
            else:
                sol = solve_ivp(
                    lambda _t, y, f=f: f.amplitude * f.field.evaluate_unchecked(y),
                    (0.0, f.time),
                    x_start,
                    method="DOP853",
                    rtol=rtol,
                    atol=atol,
                    t_eval=grid,
                )
                if not sol.success:
                    raise PlanningError(f"integration of {f.field.name!r} failed: {sol.message}")
                seg = list(sol.y.T)
            ts.extend(t0 + grid)
            xs.extend(seg)
            t0 += f.time
        return np.array(ts), np.array(xs)

    def scaled_to(self, T: float) -> FlowSequence:
        r"""Time scaling (thesis Proposition 3): reach the same state at time ``T``.

        Every duration is multiplied by $T / T_s$ and every input by
        $T_s / T$, with $T_s$ the current total time; flow parameters, hence
        the reached state, are unchanged.
        """
        T = as_positive("T", T)
        ts = self.total_time
        if ts == 0.0:
            raise InvalidInputError("cannot time-scale a sequence of total time 0", self)
        k = T / ts
        return FlowSequence(tuple(replace(f, time=f.time * k, amplitude=f.amplitude / k) for f in self.flows))

    def merged(self) -> FlowSequence:
        """Merge consecutive flows of the same field and stratum; drop zero flows."""
        out: list[Flow] = []
        for f in self.flows:
            if f.parameter == 0.0:
                continue
            if out and out[-1].field is f.field and (out[-1].stratum, out[-1].moving_off) == (f.stratum, f.moving_off):
                p = out[-1].parameter + f.parameter
                out.pop()
                if p != 0.0:
                    out.append(replace(Flow.signed(f.field, p, f.stratum), moving_off=f.moving_off))
            else:
                out.append(f)
        return FlowSequence(tuple(out))

    @classmethod
    def from_word(
        cls, word: Iterable[tuple[int, float]], generators: Sequence[VectorField], stratum: str | None = None
    ) -> FlowSequence:
        """Flows of ``generators[i]`` with signed times, one per letter of ``word``."""
        gens = list(generators)
        flows = []
        for i, p in word:
            if not 0 <= i < len(gens):
                raise InvalidInputError(f"word letter {i} has no generator among {len(gens)}", i)
            flows.append(Flow.signed(gens[i], p, stratum))
        return cls(tuple(flows))

    def describe(self) -> str:
        """One line per flow."""
        return "\n".join(f.describe() for f in self.flows)


def _inverse(word: Word) -> Word:
    return [(i, -p) for i, p in reversed(word)]


def bracket_word(basis: HallBasis, index: int, t: float) -> Word:
    r"""Flows of the generators that approximate the flow of Hall element ``index`` for time ``t``.

    For a generator this is the flow itself. For $B = [X, Y]$ of degree ``d`` and
    $s = |t|^{1/d}$, it is the group commutator of the words of ``X`` (time
    $s^{\deg X}$) and ``Y`` (time $s^{\deg Y}$): first ``X``, then ``Y``,
    then their inverses (eq. 2.16). For ``t < 0`` the left factor is reversed, as the
    thesis writes $[-g_{1,1}, g_{2,2}]$ in eq. (3.22): first ``X`` backwards, then
    ``Y``, then ``X`` forwards and ``Y`` backwards. The logarithm of the product is
    $t B$ plus terms of degree above ``d``.
    """
    e = basis[index]
    tt = as_finite("t", t)
    if e.generator is not None:
        return [(e.generator, tt)]
    if e.left is None or e.right is None:  # pragma: no cover - construction guarantees it
        raise InvalidInputError("malformed Hall element", e)
    s = abs(tt) ** (1.0 / e.degree)
    sign = 1.0 if tt > 0 else -1.0
    p = bracket_word(basis, e.left, sign * s ** basis[e.left].degree)
    q = bracket_word(basis, e.right, s ** basis[e.right].degree)
    return p + q + _inverse(p) + _inverse(q)


def word_to_group(basis: HallBasis, word: Word) -> WordPolynomial:
    """The element of the truncated free group that ``word`` realises."""
    g: WordPolynomial = {(): 1.0}
    for i, p in word:
        g = basis.multiply(g, basis.exp_generator(i, p))
    return g


def realize_group_element(
    basis: HallBasis, target: WordPolynomial, skip: Sequence[int] = (), tol: float = 1e-13
) -> Word:
    """A word of generator flows equal to ``target`` in the free nilpotent group of step ``k``.

    Degree by degree: the remainder ``W^-1 target`` has no part below degree ``d``; its
    degree-``d`` part is ``sum c_i B_i``, realised by `bracket_word()` for each
    element, whose error terms are all of higher degree. After degree ``k`` the word is
    exact in the truncated group, hence exact for any system whose Lie algebra is
    nilpotent of step ``k``.

    Args:
        basis: The Hall basis (defines the generators and the step ``k``).
        target: A group element (polynomial with constant term 1).
        skip: Hall indices whose component need not be realised (elements that vanish as
            vector fields of the system at hand; they span part of the kernel of the map
            to vector fields, so skipping them changes no flow).
        tol: Components below this size are taken as zero.
    """
    skipped = set(skip)
    word: Word = []
    for d in range(1, basis.degree + 1):
        rest = basis.multiply(word_to_group(basis, _inverse(word)), target)
        coords = basis.to_hall(basis.log(rest))
        for e in basis.of_degree(d):
            c = float(coords[e.index])
            if abs(c) > tol and e.index not in skipped:
                word.extend(bracket_word(basis, e.index, c))
    return word
