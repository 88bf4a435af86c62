r"""The grasp state every planning step reads and returns, and the record of a planned subsegment.

A `GraspState` is what the hand and the object are at one instant: the object's pose
in the palm frame, each fingertip's fitted coordinates $(u, v, z)$ on the fingertip
centres' surface (``z = 0`` for a finger in contact), which fingers touch, and the hand's
joint angles. The planners step from state to state: an object phase moves the pose (and,
with rolling contacts, the contacts), a relocation moves one finger's contact. A
`Subsegment` records one planned subsegment: where on the task it starts and ends, the
phases that run it, the states at both ends and the order in which its fingers relocated.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_matrix, as_rotation, as_vector
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.trajectory import Phase

__all__ = ["GraspState", "Subsegment"]


def _frozen(array: Any) -> FloatArray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class GraspState:
    """The object's pose, the contacts and the joints at one instant (arrays are read-only copies).

    Attributes:
        rotation: The object's orientation in the palm frame, ``(3, 3)``.
        position: The object's position in the palm frame [m], ``(3,)``.
        contacts: Fitted coordinates ``(u, v, z)`` of every fingertip centre, ``(F, 3)``
            (``z = 0`` on the surface).
        q: The hand's joint angles [rad], ``(nq,)`` (None before they are solved).
        touching: The fingers in contact (default: every finger).
    """

    rotation: FloatArray
    position: FloatArray
    contacts: FloatArray
    q: FloatArray | None = None
    touching: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", _frozen(as_rotation("rotation", self.rotation)))
        object.__setattr__(self, "position", _frozen(as_vector("position", self.position, 3)))
        object.__setattr__(self, "contacts", _frozen(as_matrix("contacts", self.contacts, (None, 3))))
        if self.q is not None:
            object.__setattr__(self, "q", _frozen(as_vector("q", self.q)))
        fingers = len(self.contacts)
        touching = tuple(range(1, fingers + 1)) if self.touching is None else tuple(int(i) for i in self.touching)
        if any(not 1 <= i <= fingers for i in touching):
            raise InvalidInputError(f"touching fingers {touching} are not in 1..{fingers}", touching)
        object.__setattr__(self, "touching", tuple(sorted(set(touching))))

    @property
    def pose(self) -> pin.SE3:
        """The object's pose as a Pinocchio SE(3)."""
        return pin.SE3(np.array(self.rotation), np.array(self.position))

    @property
    def num_fingers(self) -> int:
        """Number of fingers."""
        return len(self.contacts)

    def joints(self) -> FloatArray:
        """The joint angles, a writable copy.

        Raises:
            InvalidInputError: the state's joints are not solved yet.
        """
        if self.q is None:
            raise InvalidInputError("this grasp state has no joint angles yet", None)
        return np.array(self.q)

    def with_joints(self, q: Any) -> GraspState:
        """The same state with other joint angles."""
        return replace(self, q=q)


@dataclass(frozen=True)
class Subsegment:
    """One planned subsegment of a task.

    Attributes:
        index: Its number (1-based).
        start: The task's path parameter where it starts.
        end: The task's path parameter where it ends.
        phases: The phases that run it, in order.
        before: The grasp state at its start.
        after: The grasp state at its end (the contacts the rule chose there).
        order: The order in which its fingers relocated (Algorithm 9: 0 stands for the
            object's group).
        facts: Planner-specific facts (e.g. the strata costs of Algorithm 9).
    """

    index: int
    start: float
    end: float
    phases: tuple[Phase, ...]
    before: GraspState
    after: GraspState
    order: tuple[int, ...] = ()
    facts: dict[str, Any] = field(default_factory=dict)
