"""Parts of contact selection: the candidate grid, each finger's candidates drawn lazily, and the rejection counts."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.model.contacts import ContactModel, GraspedObject

__all__ = ["Candidates", "PairClearance", "PreferredPoints", "Rejections", "candidate_grid"]


@lru_cache(maxsize=8)
def candidate_grid(obj: GraspedObject, pole_margin: float, n_u: int, n_v: int) -> tuple[FloatArray, FloatArray]:
    """The candidate grid of an object's fingertip surface: fitted ``(u, v)`` and the points (object frame)."""
    us = np.linspace(-(np.pi / 2 - pole_margin), np.pi / 2 - pole_margin, n_u)
    vs = np.linspace(-np.pi, np.pi, n_v, endpoint=False)
    uv = np.array([(u, v) for u in us for v in vs])
    return uv, obj.surface.fitted_to_points(np.column_stack([uv, np.zeros(len(uv))]))


class PreferredPoints:
    """The point (palm frame) each finger's candidates are ranked by nearness to, at one object pose.

    A finger with a quadrant (the thesis hand): the diagonal of its quadrant, level with the
    object's centre. A hand without quadrants: the fingertip with its joints in the middle
    of their limits (the Allegro's fingers curl over the object there); but when all those
    fingertips are inside the object's fingertip surface (a hand that closes around the
    object, whose mid-range tips say nothing of where to touch it), the point level with
    the object's centre in the direction of the finger's base, seen from above the palm.
    """

    def __init__(self, setup: Any, pose: pin.SE3) -> None:
        self.centre, self.reach = pose.translation, 2.0 * setup.obj.bounding_radius
        self.mid_tips = setup.hand.fingertip_positions(setup.hand.neutral())
        inside = setup.obj.coal_distances(self.mid_tips, pose) < setup.obj.tip_radius
        self.closes_inside = bool(np.all(inside))

    def __call__(self, f: Any) -> FloatArray:
        """Finger ``f``'s preferred point (``f`` a `FingerChain`)."""
        if f.quadrant is not None:
            qx, qy = f.quadrant
            return np.array([qx, qy, 0.0]) / np.sqrt(2.0) + self.centre
        if not self.closes_inside:
            return np.asarray(self.mid_tips[f.index - 1], dtype=float)
        toward = f.base.translation - self.centre
        toward[2] = 0.0
        norm = float(np.linalg.norm(toward))
        return self.centre + (self.reach / norm if norm > 0.0 else 0.0) * toward


@dataclass
class Rejections:
    """Why a finger's grid points were not taken, counted by check; and each point tried, with its outcome."""

    counts: dict[str, int] = field(default_factory=dict)
    tried: list[tuple[int, str]] = field(default_factory=list)

    def add(self, why: str, k: int | None = None) -> None:
        """One grid point (index ``k``) failed the check ``why``."""
        self.counts[why] = self.counts.get(why, 0) + 1
        if k is not None:
            self.tried.append((k, why))

    def __str__(self) -> str:
        return ", ".join(f"{n} {why}" for why, n in sorted(self.counts.items(), key=lambda kv: -kv[1])) or "none"


class Candidates:
    """A finger's admissible candidates ``(grid index, joints)``, drawn from its source only as deep as asked."""

    def __init__(self, source: Iterator[tuple[int, FloatArray]]) -> None:
        self._source = source
        self.found: list[tuple[int, FloatArray]] = []

    def get(self, rank: int) -> tuple[int, FloatArray] | None:
        """The candidate of this rank (0: the preferred one), or None if the finger has fewer."""
        while len(self.found) <= rank:
            nxt = next(self._source, None)
            if nxt is None:
                return None
            self.found.append(nxt)
        return self.found[rank]


class PairClearance:
    """Whether two fingers' links clear each other at two candidates' joints, each pair computed once.

    A combination of candidates whose fingers collide fails the link-link limit whatever
    else holds; two fingers' links depend on their own joints alone (each candidate's are
    its own inverse kinematics), so the answer per pair of candidates is kept.
    """

    def __init__(self, model: ContactModel, min_distance: float) -> None:
        self.model, self.min_distance = model, float(min_distance)
        self._clear: dict[tuple[int, int, int, int], bool] = {}

    def collide(self, keys: list[int], q: FloatArray) -> tuple[int, int] | None:
        """Two fingers whose links, at ``q`` (finger ``f`` at candidate ``keys[f - 1]``), are too near; None if none."""
        pairs = [(i, j) for i in range(len(keys)) for j in range(i + 1, len(keys))]
        new = [(i, j) for i, j in pairs if (i, keys[i], j, keys[j]) not in self._clear]
        if new:  # the links placed once for the pairs not seen yet
            gaps = self.model.finger_pair_distances(q, [(i + 1, j + 1) for i, j in new])
            for (i, j), gap in zip(new, gaps):
                self._clear[(i, keys[i], j, keys[j])] = gap >= self.min_distance
        for i, j in pairs:
            if not self._clear[(i, keys[i], j, keys[j])]:
                return i + 1, j + 1
        return None
