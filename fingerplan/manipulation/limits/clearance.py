"""Limits on where the hand may be: link clearances, the free fingertip's height, quadrants and chart poles.

* `LinkObjectClearance`: every link shape (coal) at least ``min_distance`` from the
  object (its mesh less 1.5 x the mesh's inset, never more than the true distance);
* `LinkLinkClearance`: links of different fingers, and a finger's links and the palm,
  at least ``min_distance`` apart;
* `FreeFingertipClearance`: a fingertip the plan has lifted at least ``min_distance``
  above the surface (the exact projection);
* `QuadrantLimit`: a finger that owns a palm quadrant keeps its fingertip at least
  ``margin`` inside it (hands without quadrants are not checked);
* `PoleMargin`: touching fingertips at least ``margin`` [rad] of latitude from the
  chart's poles.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.manipulation.limits.base import Limit, LimitRow, Violation, finite_or, first_violations
from fingerplan.manipulation.replay import Replay
from fingerplan.model.contacts import ContactModel

__all__ = ["FreeFingertipClearance", "LinkLinkClearance", "LinkObjectClearance", "PoleMargin", "QuadrantLimit"]


def _distance_row(
    limit: LinkObjectClearance | LinkLinkClearance,
    replay: Replay,
    d: FloatArray,
    names: list[Any],
    message: Any,
    finger_of: Any,
) -> LimitRow:
    """The row of a distance limit over the replay's checked samples (``d``: the distance at each).

    ``message(value, name, where)`` and ``finger_of(name)`` say what a violation is and whose.
    """
    links = replay.links
    bound = float(limit.min_distance)
    found, count = first_violations(
        limit.kind,
        d < bound,
        d,
        bound,
        lambda i: message(float(d[i]), names[i[0]], replay.where(int(links.checked[i[0]]))),
        lambda i: finger_of(names[i[0]]),
    )
    series = np.full(len(replay), np.nan)
    series[links.checked] = d
    worst = finite_or(float(d.min(initial=np.inf)), np.inf)
    return LimitRow(limit.kind, worst, bound, tuple(_at_sample(v, links.checked) for v in found), count, series)


@dataclass(frozen=True)
class LinkObjectClearance(Limit):
    """Every link at least ``min_distance`` [m] from the object (coal)."""

    model: ContactModel = field(repr=False, compare=False)
    min_distance: float = 0.0
    kind: ClassVar[str] = "link_object"
    bound_field: ClassVar[str] = "min_distance"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest link-object distance over the checked samples."""

        def message(d: float, name: str, where: str) -> str:
            what = "hits the object" if d <= 0 else f"is {d:.4f} m from the object (at least {self.min_distance:g})"
            return f"link {name} {what} ({d:.4f} m) {where}"

        links = replay.links
        return _distance_row(
            self, replay, links.link_object, links.link_object_name, message, self.model.finger_of_geometry
        )


@dataclass(frozen=True)
class LinkLinkClearance(Limit):
    """Links of different fingers (and a finger and the palm) at least ``min_distance`` [m] apart (coal)."""

    model: ContactModel = field(repr=False, compare=False)
    min_distance: float = 0.0
    kind: ClassVar[str] = "link_link"
    bound_field: ClassVar[str] = "min_distance"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest link-link distance over the checked samples."""

        def message(d: float, pair: tuple[str, str], where: str) -> str:
            return f"links {pair[0]} and {pair[1]} collide ({d:.4f} m) {where}"

        def finger_of(pair: tuple[str, str]) -> int | None:
            return self.model.finger_of_geometry(pair[0]) or self.model.finger_of_geometry(pair[1])

        links = replay.links
        return _distance_row(self, replay, links.link_link, links.link_link_pair, message, finger_of)


def _at_sample(v: Violation, checked: np.ndarray) -> Violation:
    """A violation found at the ``k``-th checked sample, renumbered to the trajectory's sample."""
    sample = int(checked[v.sample]) if v.sample is not None else None
    return Violation(v.kind, v.value, v.limit, v.message, v.finger, sample)


@dataclass(frozen=True)
class FreeFingertipClearance(Limit):
    """A lifted fingertip at least ``min_distance`` [m] above the surface (exact distances)."""

    model: ContactModel = field(repr=False, compare=False)
    min_distance: float = 0.0
    kind: ClassVar[str] = "free_fingertip"
    bound_field: ClassVar[str] = "min_distance"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest height of a fingertip the plan has lifted."""
        cols = [i - 1 for i in replay.fingers]
        heights = np.where(replay.touching[:, cols], np.inf, replay.heights[:, cols])
        bad = heights < self.min_distance

        def message(i: tuple[int, int]) -> str:
            return (
                f"a free fingertip (finger {cols[i[1]] + 1}) comes within {heights[i]:.2e} m of the object "
                f"(at least {self.min_distance:.2e} m) {replay.where(i[0])}"
            )

        found, count = first_violations(self.kind, bad, heights, self.min_distance, message, lambda i: cols[i[1]] + 1)
        return LimitRow(self.kind, float(heights.min(initial=np.inf)), self.min_distance, found, count)


@dataclass(frozen=True)
class QuadrantLimit(Limit):
    """A finger that owns a palm quadrant keeps its fingertip ``margin`` [m] inside it (x and y)."""

    model: ContactModel = field(repr=False, compare=False)
    margin: float = 0.0
    kind: ClassVar[str] = "quadrant"
    bound_field: ClassVar[str] = "margin"

    def depth(self, finger: int, points: FloatArray) -> FloatArray:
        """How far [m] palm-frame ``points`` ``(N, 3)`` lie inside ``finger``'s quadrant (inf: it owns none)."""
        quadrant = self.model.hand.finger(finger).quadrant
        if quadrant is None:
            return np.full(len(points), np.inf)
        return np.minimum(points[:, 0] * quadrant[0], points[:, 1] * quadrant[1])

    def admits(self, finger: int, points: FloatArray) -> np.ndarray:
        """Which palm-frame ``points`` ``(N, 3)`` lie more than ``margin`` inside ``finger``'s quadrant."""
        return self.depth(finger, points) > self.margin

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest depth of a fingertip inside its finger's quadrant."""
        fingers = [i for i in replay.fingers if self.model.hand.finger(i).quadrant is not None]
        if not fingers:
            return LimitRow(self.kind, np.inf, self.margin)
        depth = np.column_stack([self.depth(i, replay.tips[:, i - 1]) for i in fingers])
        bad = depth <= self.margin
        found: list[Violation] = []
        for k, i in enumerate(fingers):  # the first sample of each finger
            rows = np.flatnonzero(bad[:, k])
            if rows.size:
                n = int(rows[0])
                text = (
                    "leaves its quadrant"
                    if depth[n, k] <= 0
                    else f"comes within {depth[n, k]:.4f} m of its quadrant's border"
                )
                found.append(
                    Violation(self.kind, float(depth[n, k]), self.margin, f"finger {i} {text} {replay.where(n)}", i, n)
                )
        return LimitRow(self.kind, float(depth.min()), self.margin, tuple(found), int(bad.sum()))


@dataclass(frozen=True)
class PoleMargin(Limit):
    """Touching fingertips at least ``margin`` [rad] of latitude ``u`` from the chart's poles."""

    model: ContactModel = field(repr=False, compare=False)
    margin: float = 0.0
    kind: ClassVar[str] = "pole"
    bound_field: ClassVar[str] = "margin"

    def admits(self, u: FloatArray) -> np.ndarray:
        """Which latitudes ``u`` keep the margin."""
        return np.abs(np.asarray(u, dtype=float)) <= 0.5 * np.pi - self.margin

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest distance of a touching fingertip's latitude from a pole."""
        cols = [i - 1 for i in replay.fingers]
        room = np.where(replay.touching[:, cols], 0.5 * np.pi - np.abs(replay.fitted[:, cols, 0]), np.inf)
        bad = room < self.margin

        def message(i: tuple[int, int]) -> str:
            return (
                f"finger {cols[i[1]] + 1}'s contact is {room[i]:.3g} rad from a pole of the chart "
                f"(at least {self.margin:g} rad) {replay.where(i[0])}"
            )

        found, count = first_violations(self.kind, bad, room, self.margin, message, lambda i: cols[i[1]] + 1)
        return LimitRow(self.kind, float(room.min(initial=np.inf)), self.margin, found, count)
