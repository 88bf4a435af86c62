"""What every limit shares: the violation it reports, the row it measures, and the numerical contract.

A `Limit` has its parameters (dataclass fields, already in metres, radians or newtons for
its set-up) and one method, `Limit.check_many()`, that measures a
[`Replay`][fingerplan.manipulation.replay.Replay] (a trajectory, or one state) and returns a
`LimitRow`: the worst value found, the bound it is held to and every `Violation`
(finger, sample, kind, value, limit, message). `Limit.check()` is the same for one
[`GraspState`][fingerplan.manipulation.state.GraspState]. `Limit.stricter()` gives the same limit
held to a tighter bound (contact selection keeps margins over the verifier's limits).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.state import GraspState

__all__ = ["Limit", "LimitRow", "Violation", "finite_or", "first_violations"]


@dataclass(frozen=True)
class Violation:
    """One sample (or grasp) where a limit is not kept.

    Attributes:
        kind: The limit's kind (e.g. ``"joint_position"``).
        value: The value measured (a distance [m], an angle [rad], a ratio...).
        limit: The bound it breaks.
        message: What is wrong, where (finger, joint, time, subsegment, phase).
        finger: The finger to blame (None: the whole grasp).
        sample: The sample (None: a whole phase or the state).
    """

    kind: str
    value: float
    limit: float
    message: str
    finger: int | None = None
    sample: int | None = None


@dataclass(frozen=True)
class LimitRow:
    """What one limit measured over a replay.

    Attributes:
        kind: The limit's kind.
        value: The worst value (the smallest distance or margin, the largest ratio).
        limit: The bound.
        violations: Where it is not kept (empty: kept everywhere).
        count: How many (finger, sample) pairs break it.
        series: Per-sample values where the report plots them (empty otherwise).
    """

    kind: str
    value: float
    limit: float
    violations: tuple[Violation, ...] = ()
    count: int = 0
    series: FloatArray | None = None

    @property
    def ok(self) -> bool:
        """True when the limit is kept everywhere."""
        return not self.violations


class Limit(ABC):
    """A limit a plan must keep (module documentation); subclasses are frozen dataclasses.

    Their fields are the limit's parameters; a field named ``model`` (or ``spec``) that
    is not a number is the set-up it checks and is left out of `parameters()`.
    """

    kind: ClassVar[str]
    #: The field `stricter()` sets.
    bound_field: ClassVar[str] = ""

    @abstractmethod
    def check_many(self, replay: Replay) -> LimitRow:
        """Measure every sample of ``replay`` against this limit."""

    def check(self, state: GraspState, fingers: Sequence[int] | None = None) -> list[Violation]:
        """The violations of one grasp state (its joints solved); ``fingers`` restricts the link checks."""
        model = getattr(self, "model", None)
        if model is None:
            raise InvalidInputError(f"the {self.kind} limit checks trajectories only", self)
        return list(self.check_many(Replay.of_state(model, state, fingers)).violations)

    def parameters(self) -> dict[str, float]:
        """The limit's numbers by name (what a plan file records)."""
        out: dict[str, float] = {}
        for f in fields(self):  # type: ignore[arg-type]  # subclasses are dataclasses
            value = getattr(self, f.name)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out[f.name] = float(value)
        return out

    def stricter(self, bound: float) -> Limit:
        """This limit held to ``bound`` where that is stricter than its own (contact selection's margins)."""
        if not self.bound_field:
            raise InvalidInputError(f"the {self.kind} limit has no bound to tighten", self)
        own = float(getattr(self, self.bound_field))
        tighter = max(own, bound) if self.lower_bound else min(own, bound)
        return replace(self, **{self.bound_field: tighter})  # type: ignore[type-var]  # a dataclass

    #: True when the bound is a floor (distances, margins); False for a ceiling (speeds).
    lower_bound: ClassVar[bool] = True


def first_violations(
    kind: str,
    bad: np.ndarray,
    values: FloatArray,
    limit: float,
    message: Any,
    finger_of: Any = None,
    keep: int = 1,
) -> tuple[tuple[Violation, ...], int]:
    """The first ``keep`` violations of a ``(N,)`` or ``(N, F)`` mask, and how many there are.

    ``message(index)`` writes a violation's text; ``finger_of(index)`` names its finger.
    """
    where = np.argwhere(bad)
    out = []
    for idx in where[:keep]:
        index = tuple(int(i) for i in idx)
        value = float(values[index])
        finger = finger_of(index) if finger_of is not None else (index[1] + 1 if len(index) > 1 else None)
        out.append(Violation(kind, value, limit, message(index), finger, index[0]))
    return tuple(out), len(where)


def finite_or(value: float, default: float) -> float:
    """``value``, or ``default`` where it is not finite (an empty minimum)."""
    return float(value) if math.isfinite(value) else float(default)
