"""Contact selection's search over combinations: the candidates of every finger together, best-ranked first.

`Combinations` is the part of a selection (``contact_selection._Search``) that puts the
fingers' admissible candidates together: per combination, in order of summed rank, the
fingers' links clear of each other, every grasp the relocations pass through holding the
weight (three-finger subsets, remembered), and a relocation order that keeps it so.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation._candidates import Candidates
from fingerplan.manipulation._reach import FingerReach
from fingerplan.manipulation.explain import COMBINATION_FAILURES
from fingerplan.manipulation.holding import grasp_holds, stable_relocation_order
from fingerplan.manipulation.state import GraspState
from fingerplan.model.grasp import Grasp

__all__ = ["Combinations"]


class Combinations(FingerReach):
    """The combination search, on a selection's candidates (`FingerReach`'s attributes and these)."""

    rule: Any
    stays: bool
    weakest: tuple[tuple[int, ...], FloatArray, list[int], tuple[int, ...]] | None
    failed_combinations: dict[str, int]

    first: dict[int, int]

    def chosen_by(self, k: int) -> str:
        """Who chose candidate ``k``: the preferred rule (its name), ``"kept"`` (held on to) or ``"selected"``."""
        if k in self.first.values() and self.rule.prefer is not None:
            return self.rule.prefer.name
        return "kept" if k in self.kept.values() else "selected"

    def _best_combination(
        self, options: list[Candidates], count: int, tried: int, holds: dict[tuple[int, ...], bool]
    ) -> Grasp | str:
        """The combination of candidates of smallest summed rank that holds, or why none does ("": all tried before).

        Of the first ``count`` candidates a finger, those not all ranked below ``tried``;
        ``holds`` remembers which three-contact grasps (grid indices) hold the weight.
        """
        hand, setup, pose, reason, context = self.setup.hand, self.setup, self.pose, "", self.request.context
        combos = sorted(itertools.product(range(count), repeat=len(options)), key=lambda r: (sum(r), r))
        neutral, columns = hand.neutral(), [list(f.q_indices) for f in hand.fingers]
        for n, ranks in enumerate(combos):
            if context is not None and n % 16 == 0:
                context.check("contacts")  # a long search stops at the time budget
            if max(ranks) < tried:
                continue
            picks = [found.get(r) for found, r in zip(options, ranks)]
            if any(p is None for p in picks):  # a finger has fewer candidates
                continue
            ks = [k for k, _ in picks]  # type: ignore[misc]  # checked above
            q = neutral.copy()
            if (pair := self.pairs.known_collision(ks)) is None:  # before the LPs: fingers' links, per pair
                for cols, (_, qf) in zip(columns, picks):  # type: ignore[misc]  # each candidate's own IK joints
                    q[cols] = qf
                pair = self.pairs.collide(ks, q)
            if pair is not None:
                self.failed_combinations[COMBINATION_FAILURES[1]] += 1
                reason = f"the fingers collide (the last tried: fingers {pair[0]} and {pair[1]})"
                continue
            movers = [f.index for f in hand.fingers if ks[f.index - 1] != self.kept.get(f.index)]
            weak = self._weak_subset(ks, q, holds, movers)
            if weak is not None:
                self.failed_combinations[COMBINATION_FAILURES[0]] += 1
                reason = (
                    f"fingers {weak} cannot hold the object with the stated force bound and disturbance "
                    "(StabilitySpec: mu, max_force, disturbance_force, disturbance_torque)"
                )
                continue
            fitted = np.column_stack([self.uv[ks], np.zeros(hand.num_fingers)])
            if self.limits.check(GraspState(pose.rotation, pose.translation, fitted, q), kinds=("link_link",)):
                self.failed_combinations[COMBINATION_FAILURES[1]] += 1
                reason = "the fingers collide"
                continue
            clear = None if self.previous is None else self.pairs.orders_clear(ks, q)
            if clear is not None and (why := self._no_relocation_order(ks, clear, movers)) is not None:
                reason = why
                continue
            points = np.array([setup.obj.fitted_to_point(c, pose) for c in fitted])
            staying = tuple(f.index for f in hand.fingers if f.index not in movers)
            return Grasp(points, fitted, q, tuple(self.chosen_by(k) for k in ks), staying, clear)
        return reason

    def _no_relocation_order(self, ks: list[int], clear: Any, movers: list[int]) -> str | None:
        """Why no order of relocating the fingers ``movers`` from their contacts to candidates ``ks`` will do, or None.

        The order must keep every grasp stable and pass ``clear`` (the links clear of each other).
        """
        pose = self.pose
        try:
            stable_relocation_order(
                self.setup, pose.rotation, pose.translation, self.previous, self.uv[ks],
                self.request.subsegment, None, self.request.orders, clear, movers,
            )  # fmt: skip
        except GraspUnreachableError:
            if (blocked := self.pairs.last_blocked) is not None:
                f, j, moved = blocked
                self.failed_combinations[COMBINATION_FAILURES[1]] += 1
                where = "new contact" if moved else "contact it holds"
                return (
                    f"the fingers collide while they relocate (the last tried: finger {f} on its way "
                    f"beside finger {j} at its {where})"
                )
            self.failed_combinations[COMBINATION_FAILURES[2]] += 1
            return "no relocation order from the current contacts keeps a stable grasp"
        return None

    def _weak_subset(
        self, ks: list[int], q: FloatArray, holds: dict[tuple[int, ...], bool], movers: list[int]
    ) -> tuple[int, ...] | None:
        """The first grasp the fingers may have to hold the object with that cannot (its fingers), or None.

        Those are the three-finger subsets (of grid indices ``ks``) without a finger of
        ``movers``, the fingers that relocate now (at the start, all: which will relocate
        next is not known yet). With ``stays``, one of them may fail at the start (the
        finger left out of it must then keep its contact until another grasp holds
        without it); then, and when no finger relocates, the full grasp must hold.
        """
        n = self.setup.hand.num_fingers
        spare, failed = (1 if self.stays and self.previous is None else 0), 0
        for leave in range(n, 0, -1):
            idx = [i for i in range(n) if i != leave - 1]
            if leave not in movers or self._holds(ks, q, idx, holds):
                continue
            failed += 1
            if failed > spare:
                if self.weakest is None:
                    self.weakest = (tuple(ks[i] for i in idx), q, [i + 1 for i in idx], tuple(ks))
                return tuple(i + 1 for i in idx)
        if (failed or not movers) and not self._holds(ks, q, list(range(n)), holds):
            return tuple(range(1, n + 1))
        return None

    def _holds(self, ks: list[int], q: FloatArray, idx: list[int], holds: dict[tuple[int, ...], bool]) -> bool:
        """Whether the fingers ``idx`` (0-based) at candidates ``ks`` hold the object (remembered in ``holds``)."""
        key = tuple(idx) + tuple(ks[i] for i in idx)  # the fingers too: one grid point, other fingers' joints
        if key not in holds:
            # A candidate's joints are its own IK solution, so the key fixes the torques too.
            fitted = np.column_stack([self.uv[[ks[i] for i in idx]], np.zeros(len(idx))])
            pose, fingers = self.pose, [i + 1 for i in idx]
            holds[key] = grasp_holds(self.setup, pose.rotation, pose.translation, fitted, None, q, fingers)
        return holds[key]
