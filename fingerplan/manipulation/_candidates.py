"""Parts of contact selection: the candidate grid, each finger's candidates drawn lazily, and the rejection counts."""

from __future__ import annotations

from collections.abc import Callable, Iterator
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

    With ``held`` (the joints holding the contacts held now, at the same pose, and the
    distances kept at a contact and along the way), `order_blocked()` checks an order of
    relocating the fingers one at a time: each finger's path (``paths``: its joints from
    the contact it holds to its new candidate) beside every other finger where that one is
    meanwhile, at its new candidate if it relocated before, at its held contact if not. The
    answer per pair (finger and candidate on its way, other finger and where it is) is kept,
    so that trying every order costs little more than trying one.
    """

    def __init__(
        self, model: ContactModel, min_distance: float, held: tuple[FloatArray, float, float] | None = None
    ) -> None:
        self.model, self.min_distance, self.held = model, float(min_distance), held
        self._clear: dict[tuple[int, int, int, int], bool] = {}
        #: (finger, grid index) -> the finger's joints along its relocation path, ``(m, n_f)``.
        self.paths: dict[tuple[int, int], FloatArray] = {}
        self._beside_held: dict[tuple[int, int], dict[int, bool]] = {}
        self._beside_new: dict[tuple[int, int, int, int], bool] = {}
        #: What the last order `orders_clear()` checked ran into (`order_blocked()`), or None.
        self.last_blocked: tuple[int, int, bool] | None = None

    @classmethod
    def beside_held(
        cls, setup: Any, pose: pin.SE3, request: Any, limits: Any, margins: tuple[Any, Any]
    ) -> PairClearance:
        """The check of a selection at ``pose`` for a `GraspRequest` (the contacts held now and their joints).

        Pairs keep the link-link distance of ``limits``; a relocating finger beside the
        others, that of the first of ``margins`` (the rule's stricter limits) where it lands
        and of the second (the margins along the way) on its way there.
        """
        held = request.previous
        joints = None if held is None else held_joints(setup, pose, np.asarray(held, dtype=float), request.joints)
        at_contact, along = (m.link_link.min_distance for m in margins)
        return cls(setup.model, limits.link_link.min_distance, None if joints is None else (joints, at_contact, along))

    def held_finger(self, finger: int) -> FloatArray | None:
        """Finger ``finger``'s joints at the contact it holds now (None at the start)."""
        cols = list(self.model.hand.finger(finger).q_indices)
        return None if self.held is None else np.asarray(self.held[0][cols], dtype=float)

    def known_collision(self, keys: list[int]) -> tuple[int, int] | None:
        """Two fingers already found too near at candidates ``keys`` (as for `collide()`), without placing a link."""
        clear = self._clear
        for i in range(len(keys)):
            for j in range(i + 1, len(keys)):
                if clear.get((i, keys[i], j, keys[j])) is False:
                    return i + 1, j + 1
        return None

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

    def orders_clear(self, keys: list[int], q: FloatArray) -> Callable[[tuple[int, ...]], bool]:
        """The candidates' `Grasp.relocations_clear`: `order_blocked()` finds nothing (what it found: last_blocked)."""
        keys, q = list(keys), np.array(q, dtype=float)

        def clear(order: tuple[int, ...]) -> bool:
            self.last_blocked = self.order_blocked(keys, q, order)
            return self.last_blocked is None

        self.last_blocked = None
        return clear

    def order_blocked(self, keys: list[int], q: FloatArray, order: Any) -> tuple[int, int, bool] | None:
        """The first finger of ``order`` whose way to its new candidate comes too near another finger, or None.

        ``keys`` and ``q`` are the candidates (grid indices) and their joints, as for
        `collide()`. Returns ``(finger, other, moved)``: ``moved`` whether the other was at
        its new candidate then (it relocated before) or at its held contact.
        """
        if self.held is None:
            return None
        moved: set[int] = set()
        for f in order:
            beside_held = self._path_beside_held(f, keys[f - 1])
            for j in range(1, len(keys) + 1):
                if j == f:
                    continue
                clear = self._path_beside_new(f, keys[f - 1], j, keys[j - 1], q) if j in moved else beside_held[j]
                if not clear:
                    return f, j, j in moved
            moved.add(f)
        return None

    def _mixed(self, finger: int, path: FloatArray, base: FloatArray) -> FloatArray:
        """Configurations ``base`` with finger ``finger`` along ``path`` (its first row, the held contact, left out)."""
        rows = np.tile(base, (len(path) - 1, 1))
        rows[:, list(self.model.hand.finger(finger).q_indices)] = path[1:]
        return rows

    def _clear_along(self, gaps: FloatArray) -> bool:
        """Distances along a path (its last, where it lands) kept: along the way, and at the contact."""
        _, at_contact, along = self.held  # type: ignore[misc]  # only called with held contacts
        return bool(np.all(gaps[:-1] >= along) and gaps[-1] >= at_contact)

    def _path_beside_held(self, finger: int, key: int) -> dict[int, bool]:
        if (finger, key) not in self._beside_held:
            others = [j for j in range(1, self.model.hand.num_fingers + 1) if j != finger]
            clear = self._path_clear(finger, key, others, self.held[0])  # type: ignore[index]
            self._beside_held[(finger, key)] = dict(zip(others, clear))
        return self._beside_held[(finger, key)]

    def _path_beside_new(self, finger: int, key: int, other: int, other_key: int, q: FloatArray) -> bool:
        index = (finger, key, other, other_key)
        if index not in self._beside_new:
            base = np.array(self.held[0], dtype=float)  # type: ignore[index]
            cols = list(self.model.hand.finger(other).q_indices)
            base[cols] = q[cols]
            self._beside_new[index] = self._path_clear(finger, key, [other], base)[0]
        return self._beside_new[index]

    def _path_clear(self, finger: int, key: int, others: list[int], base: FloatArray) -> list[bool]:
        """Whether finger ``finger`` on its path to candidate ``key`` clears each of ``others``, at ``base``'s joints.

        A finger without a stored path (one that keeps its contact) clears them all.
        """
        path = self.paths.get((finger, key))
        if path is None or len(path) < 2:
            return [True] * len(others)
        rows = self._mixed(finger, path, base)
        gaps = np.array([self.model.finger_pair_distances(r, [(finger, j) for j in others]) for r in rows])
        return [self._clear_along(gaps[:, c]) for c in range(len(others))]
