r"""Phases and the sampled object-and-fingertip trajectory of a plan.

Every planner describes its plan as a list of `Phase` objects of two kinds:

* an object phase (`PhaseKind.OBJECT`): the object moves (rotation ``R(s)``,
  position ``p(s)``, ``s`` in [0, 1]) and every finger is glued, $p_i = p_o + R_o c_i$;
* a finger phase (lift, move, land, relocate): the object holds still and one free
  fingertip follows a path in the object frame.

`sample_phases()` samples them at a chosen step of their (unit-input) flow time into
a `FittedTrajectory`, the input of the fitted-to-joint transform
([`fingerplan.manipulation.transform`][fingerplan.manipulation.transform]); the time law
([`fingerplan.manipulation.timing`][fingerplan.manipulation.timing]) then follows each phase with the rest-to-rest
profile `rest_to_rest()`.
The path primitives (`constant()`, `segment()`, `fitted_segment()`,
`about_axis()`, `along()`) are the curves the planners build phases from.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import Curve, FloatArray, as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.model.surfaces import Surface

__all__ = [
    "MIN_PHASE_SAMPLES",
    "FittedTrajectory",
    "Phase",
    "PhaseKind",
    "about_axis",
    "along",
    "axis_rotation",
    "constant",
    "curve_points",
    "fitted_segment",
    "rest_to_rest",
    "sample_phases",
    "segment",
]


#: The fewest sample intervals a phase gets (a phase of one sample would be checked only at its ends).
MIN_PHASE_SAMPLES = 8


class PhaseKind(str, Enum):
    """What moves in a phase: the object, or one free fingertip (lift, move, land, relocate)."""

    OBJECT = "object"
    LIFT = "lift"
    MOVE = "move"
    LAND = "land"
    RELOCATE = "relocate"

    def __str__(self) -> str:
        return self.value

    def __format__(self, format_spec: str) -> str:
        return format(self.value, format_spec)

    @classmethod
    def of(cls, value: Any) -> PhaseKind:
        """The kind named ``value`` (a kind or its name).

        Raises:
            InvalidInputError: an unknown name (the valid ones are listed).
        """
        try:
            return cls(value)
        except ValueError as exc:
            raise InvalidInputError(
                f"unknown phase kind {value!r}; choose from {[k.value for k in cls]}", value
            ) from exc


@dataclass(frozen=True)
class Phase:
    """One phase of a manipulation plan.

    Attributes:
        kind: What moves (`PhaseKind`; a name is converted).
        stratum: The stratum it runs in (the bottom stratum, e.g. ``S1234``, for object phases).
        duration: Its duration [s]: its flow time (at unit input) until the time law
            ([`time_parametrise()`][fingerplan.manipulation.timing.time_parametrise]) sets the time it
            takes within the joint limits.
        inputs: The fictitious inputs active in it (e.g. ``("wx",)``, ``("du1",)``).
        subsegment: 1-based subsegment number.
        finger: The free finger of a finger phase, else None.
        rotation: ``s -> R`` (object phases).
        position: ``s -> p`` [m] (object phases).
        path: ``s -> point`` [m] of the free fingertip in the object frame (finger phases).
        touching_start: The free fingertip is on the surface at ``s = 0``.
        touching_end: The free fingertip is on the surface at ``s = 1``.
        flow_time: Its flow time at unit input (the thesis' Hall coordinates and path
            lengths), which the sampling follows; the duration until timed (default).
    """

    kind: PhaseKind
    stratum: str
    duration: float
    inputs: tuple[str, ...]
    subsegment: int
    finger: int | None = None
    rotation: Curve | None = None
    position: Curve | None = None
    path: Curve | None = None
    touching_start: bool = False
    touching_end: bool = False
    flow_time: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", PhaseKind.of(self.kind))
        if self.flow_time is None:
            object.__setattr__(self, "flow_time", self.duration)

    def describe(self) -> dict[str, Any]:
        """The phase's data without its functions (for reports and exports)."""
        return {
            "kind": self.kind.value,
            "stratum": self.stratum,
            "duration": self.duration,
            "flow_time": self.flow_time,
            "inputs": list(self.inputs),
            "subsegment": self.subsegment,
            "finger": self.finger,
        }


# -- path primitives ------------------------------------------------------------------------
def constant(value: FloatArray) -> Curve:
    """The curve that stays at ``value``."""
    return lambda s: value.copy()


def curve_points(curve: Curve, ss: Any) -> FloatArray:
    """A curve's points at the parameters ``ss``, ``(N, 3)``: at once where it can (its ``many``)."""
    ss = np.asarray(ss, dtype=float)
    many = getattr(curve, "many", None)
    if many is not None:
        return np.asarray(many(ss), dtype=float)
    return np.array([curve(float(s)) for s in ss], dtype=float).reshape(len(ss), -1)


class _Segment:
    """The straight line from ``a`` to ``b``: a curve, also at many parameters (``many``)."""

    def __init__(self, a: FloatArray, b: FloatArray) -> None:
        self.a, self.b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)

    def __call__(self, s: float) -> FloatArray:
        return self.a + s * (self.b - self.a)

    def many(self, ss: FloatArray) -> FloatArray:
        return self.a + np.asarray(ss, dtype=float)[:, None] * (self.b - self.a)


class _FittedSegment(_Segment):
    """The point whose fitted coordinates run linearly from ``a`` to ``b`` on ``surface``."""

    def __init__(self, surface: Surface, a: FloatArray, b: FloatArray) -> None:
        super().__init__(a, b)
        self.surface = surface

    def __call__(self, s: float) -> FloatArray:
        return self.surface.fitted_to_point(super().__call__(s))

    def many(self, ss: FloatArray) -> FloatArray:
        return self.surface.fitted_to_points(super().many(ss))


def segment(a: FloatArray, b: FloatArray) -> Curve:
    """The straight line from ``a`` to ``b``."""
    return _Segment(a, b)


def fitted_segment(surface: Surface, a: FloatArray, b: FloatArray) -> Curve:
    """The point whose fitted coordinates move linearly from ``a`` to ``b`` (object frame)."""
    return _FittedSegment(surface, a, b)


def axis_rotation(k: int, angle: float) -> FloatArray:
    """The rotation by ``angle`` [rad] about palm axis ``k`` (0, 1, 2 for x, y, z)."""
    e = np.zeros(3)
    e[k] = angle
    return np.asarray(pin.exp3(e), dtype=float)


def about_axis(k: int, angle: float, r0: FloatArray) -> Curve:
    """A flow of omega_k: rotation about palm axis ``k`` by ``s * angle``, applied to ``r0``."""
    return lambda s: axis_rotation(k, s * angle) @ r0


def along(path: Callable[[float], FloatArray], f0: float, f1: float) -> Curve:
    """The piece of ``path`` between its parameters ``f0`` and ``f1``."""
    return lambda s: path(f0 + s * (f1 - f0))


def rest_to_rest(tau: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""The profile $\sigma(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5$ and its first two derivatives.

    It goes from 0 to 1 on $[0, 1]$ with zero first and second derivatives at both ends.
    """
    t = np.asarray(tau, dtype=float)
    return (
        t**3 * (10.0 - 15.0 * t + 6.0 * t**2),
        30.0 * t**2 * (1.0 - t) ** 2,
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )


@dataclass(frozen=True)
class FittedTrajectory:
    """Samples of the object pose and the fingertips (object frame).

    Attributes:
        t: Times [s], shape ``(N,)``.
        rotation: Object rotations, ``(N, 3, 3)``.
        position: Object positions [m], ``(N, 3)``.
        tips: Fingertips in the object frame [m], ``(N, F, 3)``.
        label: The planned stratum at every sample (the bottom stratum where the free
            fingertip is planned on the surface).
        phase: Index of the phase of every sample.
        phases: The phases.
        bottom: Name of the bottom stratum.
    """

    t: FloatArray
    rotation: FloatArray
    position: FloatArray
    tips: FloatArray
    label: tuple[str, ...]
    phase: np.ndarray
    phases: tuple[Phase, ...]
    bottom: str

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def tips_palm(self) -> FloatArray:
        """Fingertip targets in the palm frame, ``(N, F, 3)``."""
        return np.einsum("nij,nfj->nfi", self.rotation, self.tips) + self.position[:, None, :]

    def subsegment_at(self, n: int) -> int:
        """The subsegment of sample ``n`` (0 without phases)."""
        return self.phases[self.phase[n]].subsegment if self.phases else 0

    def where(self, n: int) -> str:
        """Where sample ``n`` is, for messages: time, subsegment, phase kind and free finger."""
        if not self.phases:
            return f"at t = {self.t[n]:.4f} s"
        ph = self.phases[self.phase[n]]
        who = f" of finger {ph.finger}" if ph.finger else ""
        return f"at t = {self.t[n]:.4f} s (subsegment {ph.subsegment}, {ph.kind} phase{who}, stratum {ph.stratum})"


def _fastest_pace_length(ph: Phase, tips: FloatArray) -> float:
    """How far [m] a phase's fastest fingertip would go at its fastest pace (estimated: 16 x the longest of 16 steps).

    Measured at 17 points (palm-frame lengths). Not the path's length: a path whose pace
    varies along it (a straight line in a chart that stretches, e.g. across a box's
    faces) needs its samples where it is fastest.
    """
    grid = np.linspace(0.0, 1.0, 17)
    if ph.kind is PhaseKind.OBJECT:
        points = np.array([ph.rotation(s) @ tips.T + ph.position(s)[:, None] for s in grid])  # type: ignore[misc]
    else:
        points = curve_points(ph.path, grid)  # type: ignore[arg-type]
    return float(16.0 * np.max(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def sample_phases(
    phases: Sequence[Phase],
    rotation0: Any,
    position0: Any,
    tips0: Any,
    bottom: str,
    dt: float = 0.02,
    resolution: float | None = None,
    context: PlanningContext | None = None,
    min_samples: int = MIN_PHASE_SAMPLES,
) -> FittedTrajectory:
    """Sample phases at (at most) ``dt`` apart in flow time, phase boundaries included once.

    Args:
        phases: The phases, in order.
        rotation0: Object rotation at the start.
        position0: Object position at the start [m].
        tips0: Fingertips in the object frame at the start, ``(F, 3)``.
        bottom: Name of the bottom stratum (label where every fingertip touches).
        dt: Largest time step [s].
        resolution: With it, each phase gets enough samples that no fingertip moves much
            more than this [m] between two (its path is measured at 17 points).
        context: A [`PlanningContext`][fingerplan.manipulation.context.PlanningContext]
            checked (progress, time budget) at every 64th phase, or None.
        min_samples: Every phase gets at least this many sample intervals (so that the
            motion inside it is checked).
    """
    dt = as_positive("dt", dt)
    res = None if resolution is None else as_positive("resolution", resolution)
    r = np.array(rotation0, dtype=float)
    p = np.array(position0, dtype=float)
    tips = np.array(tips0, dtype=float)
    ts, rs, ps, tp, labels, idx = [0.0], [r], [p], [tips.copy()], [bottom], [0]
    t = 0.0
    for k, ph in enumerate(phases):
        if context is not None and k % 64 == 0:
            context.check("sampling", k, len(phases))
        flow = float(ph.flow_time if ph.flow_time is not None else ph.duration)
        if flow <= 0.0:
            continue
        n = max(int(min_samples), int(np.ceil(flow / dt - 1e-9)))
        if ph.kind is PhaseKind.OBJECT and (ph.rotation is None or ph.position is None):
            raise InvalidInputError(f"object phase {k} needs a rotation and a position path", ph)
        if ph.kind is not PhaseKind.OBJECT and (ph.path is None or ph.finger is None):
            raise InvalidInputError(f"finger phase {k} ({ph.kind}) needs a finger and a path", ph)
        if res is not None:
            n = max(n, int(np.ceil(_fastest_pace_length(ph, tips) / res - 1e-9)))
        if ph.kind is not PhaseKind.OBJECT and ph.touching_start:
            labels[-1] = bottom
        if ph.kind is not PhaseKind.OBJECT:
            moved = curve_points(ph.path, np.arange(1, n + 1) / n)  # type: ignore[arg-type]
        for j in range(1, n + 1):
            s = j / n
            if ph.kind is PhaseKind.OBJECT:
                r, p = ph.rotation(s), ph.position(s)  # type: ignore[misc]
                label = ph.stratum
            else:
                tips = tips.copy()
                tips[int(ph.finger or 0) - 1] = moved[j - 1]
                label = bottom if (j == n and ph.touching_end) else ph.stratum
            ts.append(t + s * flow)
            rs.append(np.asarray(r, dtype=float))
            ps.append(np.asarray(p, dtype=float))
            tp.append(tips.copy())
            labels.append(label)
            idx.append(k)
        t += flow
    return FittedTrajectory(
        np.array(ts), np.array(rs), np.array(ps), np.array(tp), tuple(labels), np.array(idx), tuple(phases), bottom
    )
