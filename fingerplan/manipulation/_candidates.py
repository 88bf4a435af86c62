"""Parts of contact selection: the candidate grid, each finger's candidates drawn lazily, and the rejection counts."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import SingularConfigurationError, UnreachableError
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
        """Finger ``f``'s preferred point (``f`` a `Hand`'s `Finger`)."""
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


def held_joints(setup: Any, pose: pin.SE3, held: FloatArray, joints: FloatArray | None) -> FloatArray | None:
    """Joints holding the fitted contacts ``held`` at ``pose``, or None if one is out of reach.

    Each finger's IK, started from ``joints`` (the hand's joints now: their continuation,
    for a redundant finger the configuration it is in) or, without them, cold.
    """
    hand, q = setup.hand, setup.hand.neutral()
    for f in hand.fingers:
        point = setup.obj.fitted_to_point(held[f.index - 1], pose)
        start = None if joints is None else np.asarray(joints, dtype=float)[list(f.q_indices)]
        try:
            found = hand.inverse_kinematics(f.index, point, q_init=start, check_limits=False)
        except (UnreachableError, SingularConfigurationError):
            if start is None:
                return None  # the relocation path check says why
            found = hand.inverse_kinematics(f.index, point, check_limits=False)
        q = hand.set_finger_q(q, f.index, found.q)
    return np.asarray(q, dtype=float)


class PairClearance:
    """Whether two fingers' links clear each other at two candidates' joints, each pair computed once.

    A combination of candidates whose fingers collide fails the link-link limit whatever
    else holds; two fingers' links depend on their own joints alone (each candidate's are
    its own inverse kinematics), so the answer per pair of candidates is kept.

    With ``held`` (the joints holding the contacts held now, at the same pose, and a
    distance), `collide_held()` checks the states while the fingers relocate one at a
    time: each finger at its new candidate beside every other at its held contact, the
    finger about to lift or just landed.
    """

    def __init__(self, model: ContactModel, min_distance: float, held: tuple[FloatArray, float] | None = None) -> None:
        self.model, self.min_distance, self.held = model, float(min_distance), held
        self._clear: dict[tuple[int, int, int, int], bool] = {}
        self._clear_held: dict[tuple[int, int], tuple[int, int] | None] = {}

    @classmethod
    def beside_held(cls, setup: Any, pose: pin.SE3, request: Any, limits: Any, strict: Any) -> PairClearance:
        """The check of a selection at ``pose`` for a `GraspRequest` (the contacts held now and their joints).

        Pairs keep the link-link distance of ``limits``; beside a held contact, of ``strict``.
        """
        held = request.previous
        joints = None if held is None else held_joints(setup, pose, np.asarray(held, dtype=float), request.joints)
        beside = None if joints is None else (joints, strict.link_link.min_distance)
        return cls(setup.model, limits.link_link.min_distance, beside)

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

    def why_collide(self, keys: list[int], q: FloatArray) -> str | None:
        """`collide()`, then `collide_held()`: which fingers collide (``"fingers 1 and 2"``), or None."""
        if (pair := self.collide(keys, q)) is not None:
            return f"fingers {pair[0]} and {pair[1]}"
        if (pair := self.collide_held(keys, q)) is not None:
            return f"finger {pair[0]} at its new contact, {pair[1]} at the one it holds"
        return None

    def collide_held(self, keys: list[int], q: FloatArray) -> tuple[int, int] | None:
        """A finger at its new candidate (``q``) and another at its held contact too near: ``(new, held)``, or None."""
        if self.held is None:
            return None
        held, min_distance = self.held
        hand = self.model.hand
        for i, key in enumerate(keys):
            if (i, key) not in self._clear_held:
                mixed = held.copy()
                cols = list(hand.finger(i + 1).q_indices)
                mixed[cols] = q[cols]
                others = [j + 1 for j in range(len(keys)) if j != i]
                gaps = self.model.finger_pair_distances(mixed, [(i + 1, j) for j in others])
                near = [j for j, gap in zip(others, gaps) if gap < min_distance]
                self._clear_held[(i, key)] = (i + 1, near[0]) if near else None
            if (found := self._clear_held[(i, key)]) is not None:
                return found
        return None
