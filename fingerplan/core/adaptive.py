r"""Adaptive reference points (thesis Algorithm 4) and time-scaled multi-segment plans.

A desired trajectory is given by representative points $x_0, \dots, x_r$ with
prescribed times. Segment ``i`` plans from the point actually reached, $y_{i-1}$,
to $x_i$ and reaches $y_i$. With $D_i = \|x_i - y_{i-1}\|$:

* if $\|x_i - y_i\| \ge F D_i$ (and ``i < r``), ``k`` points are inserted on the
  straight line from $y_i$ to $x_{i+1}$,
  $c_j = y_i + \frac{j}{k+1} (x_{i+1} - y_i)$, with times spread uniformly
  between those of $x_i$ and $x_{i+1}$. (Eq. 3.2 prints a further division
  by $\|x_{i+1} - y_i\|$; that is a stray normalisation: without it one gets the
  points the thesis prints, $c_1 = (3.36, 4.62, \dots)$ in Section 3.3.)
* else, if ``i >= nextmod``, ``i < r - 1`` and $\|x_i - y_i\| < S F D_i$, the next
  representative point is deleted.

Defaults are the thesis' ``F = 1/3``, ``S = 1/2``, ``k = 3``. The segment planner is a
callable, so the same loop serves smooth planning (Algorithm 4 with Algorithm 1) and
stratified planning (Algorithm 6, where it runs on the bottom stratified system).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, Literal, TypeVar

import numpy as np

from fingerplan._validation import FloatArray, as_matrix, as_positive, as_positive_int, as_vector
from fingerplan.errors import DomainError, InvalidInputError

__all__ = ["AdaptiveEvent", "SegmentResult", "adaptive_segments", "check_times"]

P = TypeVar("P")


@dataclass(frozen=True)
class AdaptiveEvent:
    r"""A change Algorithm 4 made to the representative points.

    Attributes:
        kind: ``"insert"`` or ``"delete"``.
        segment: Index ``i`` of the segment whose result triggered it (1-based, as in
            the thesis).
        error: $\|x_i - y_i\|$.
        threshold: $F D_i$ (insert) or $S F D_i$ (delete).
        points: The inserted points, or the deleted one, shape ``(j, n)``.
        times: Their prescribed times.
    """

    kind: Literal["insert", "delete"]
    segment: int
    error: float
    threshold: float
    points: FloatArray
    times: FloatArray


@dataclass(frozen=True)
class SegmentResult(Generic[P]):
    """One planned segment: from the reached start to a representative point.

    Attributes:
        index: 1-based segment number.
        start: The state it starts from (reached by the segment before).
        target: The representative point it aims at.
        reached: The state its plan reaches.
        t_start: Prescribed time at ``start`` [s].
        t_end: Prescribed time at ``target`` [s].
        plan: What the segment planner returned.
    """

    index: int
    start: FloatArray
    target: FloatArray
    reached: FloatArray
    t_start: float
    t_end: float
    plan: P

    @property
    def error(self) -> float:
        """Distance between the reached state and the target."""
        return float(np.linalg.norm(self.reached - self.target))

    @property
    def duration(self) -> float:
        """Prescribed duration [s]."""
        return self.t_end - self.t_start


def check_times(times: Any, count: int) -> FloatArray:
    """Validate prescribed times: ``count`` finite, strictly increasing values."""
    t = as_vector("times", times, count)
    if np.any(np.diff(t) <= 0.0):
        raise DomainError(f"prescribed times must increase strictly, got {t.tolist()}", times)
    return t


def adaptive_segments(
    points: Any,
    times: Any,
    plan_segment: Callable[[FloatArray, FloatArray, int], tuple[FloatArray, P]],
    adaptive: bool = True,
    F: float = 1.0 / 3.0,
    S: float = 0.5,
    k: int = 3,
) -> tuple[list[SegmentResult[P]], list[AdaptiveEvent]]:
    """Run the segments of a trajectory, with Algorithm 4's point insertion and deletion.

    Args:
        points: Representative points, shape ``(r + 1, n)``, ``r >= 1``.
        times: Their prescribed times, strictly increasing.
        plan_segment: ``(start, target, index) -> (reached, plan)``.
        adaptive: False plans every segment as given (no insertion or deletion).
        F: Error fraction that triggers insertion.
        S: Safety factor for deletion.
        k: Number of points inserted.

    Returns:
        The segments, in order, and the changes made to the points.
    """
    pts = [row.copy() for row in as_matrix("points", points, (None, None))]
    if len(pts) < 2:
        raise InvalidInputError(f"need at least 2 representative points, got {len(pts)}", points)
    ts = list(check_times(times, len(pts)))
    F = as_positive("F", F)
    S = as_positive("S", S)
    k = as_positive_int("k", k)
    segments: list[SegmentResult[P]] = []
    events: list[AdaptiveEvent] = []
    y = pts[0]
    i, nextmod = 1, 1
    while True:
        r = len(pts) - 1
        d_i = float(np.linalg.norm(pts[i] - y))
        reached, plan = plan_segment(y, pts[i], i)
        seg = SegmentResult(i, y, pts[i], np.asarray(reached, dtype=float), ts[i - 1], ts[i], plan)
        segments.append(seg)
        err = seg.error
        if adaptive and i < r and err >= F * d_i:
            nxt = pts[i + 1]
            cs = [seg.reached + (j / (k + 1)) * (nxt - seg.reached) for j in range(1, k + 1)]
            tc = [ts[i] + (j / (k + 1)) * (ts[i + 1] - ts[i]) for j in range(1, k + 1)]
            pts[i + 1 : i + 1] = cs
            ts[i + 1 : i + 1] = tc
            nextmod = i + k
            events.append(AdaptiveEvent("insert", i, err, F * d_i, np.array(cs), np.array(tc)))
        elif adaptive and i >= nextmod and i < r - 1 and err < S * F * d_i:
            events.append(AdaptiveEvent("delete", i, err, S * F * d_i, np.array([pts[i + 1]]), np.array([ts[i + 1]])))
            del pts[i + 1]
            del ts[i + 1]
        if i == len(pts) - 1:
            return segments, events
        y = seg.reached
        i += 1
