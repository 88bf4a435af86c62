"""What the executor runs a plan on: the `ExecutedHand` protocol, its `Observation`, and a `RecordedHand`.

An executed hand takes one `Piece` at a time (a timed joint trajectory: one subsegment of a
verified plan), runs it, and answers with what it sees afterwards: the object's pose, the
hand's joints and which fingertips touch. Two implementations come with fingerplan: the
MuJoCo hand ([`MujocoHand`][fingerplan.execute.mujoco_hand.MujocoHand], the ``[sim]`` extra) and
`RecordedHand`, which answers with observations recorded before (a test needs no physics).
A real robot's driver implements the same two calls.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from fingerplan._validation import FloatArray, as_rotation, as_vector
from fingerplan.errors import InvalidInputError, PlanFileError
from fingerplan.manipulation.transform import JointTrajectory

__all__ = ["ExecutedHand", "Observation", "Piece", "RecordedHand"]


@dataclass(frozen=True)
class Piece:
    """One subsegment of a verified plan, as the hand runs it.

    Attributes:
        joints: The joints with their time law (``qd``, ``qdd``), times from the plan.
        rotation: The planned object orientations at the samples, ``(N, 3, 3)``.
        position: The planned object positions [m], ``(N, 3)``.
        labels: The planned stratum at every sample.
        phase: The phase index (in the piece) of every sample.
        phase_names: The phases' descriptions.
        plan: Which of the execution's plans it comes from (0: the first).
        subsegment: Its subsegment in that plan (1-based).
        setup: The set-up it was planned for (its friction: what the forces are asked for), or
            None for the hand's own.
    """

    joints: JointTrajectory
    rotation: FloatArray
    position: FloatArray
    labels: tuple[str, ...]
    phase: np.ndarray
    phase_names: tuple[str, ...]
    plan: int
    subsegment: int
    setup: Any = None

    @property
    def duration(self) -> float:
        """The piece's planned duration [s]."""
        return float(self.joints.t[-1] - self.joints.t[0])


@dataclass(frozen=True)
class Observation:
    """What the hand sees after a piece.

    Attributes:
        time: The hand's clock [s].
        rotation: The observed object orientation (with the observation's noise).
        position: The observed object position [m].
        q: The hand's joints [rad].
        touching: Whether each fingertip touches the object.
        dropped: Whether the object was lost (the execution stops).
        true_rotation: The object's true orientation where known (a simulator), else None.
        true_position: Its true position [m] where known, else None.
    """

    time: float
    rotation: FloatArray
    position: FloatArray
    q: FloatArray
    touching: tuple[bool, ...]
    dropped: bool = False
    true_rotation: FloatArray | None = None
    true_position: FloatArray | None = None

    @property
    def pose(self) -> tuple[FloatArray, FloatArray]:
        """The pose the error is measured on: the true one where known, else the observed one."""
        if self.true_rotation is not None and self.true_position is not None:
            return self.true_rotation, self.true_position
        return self.rotation, self.position

    def to_dict(self) -> dict[str, Any]:
        """Plain data (`from_dict()` reads it back)."""
        out: dict[str, Any] = {
            "time": self.time,
            "rotation": np.asarray(self.rotation).tolist(),
            "position": np.asarray(self.position).tolist(),
            "q": np.asarray(self.q).tolist(),
            "touching": list(self.touching),
            "dropped": self.dropped,
        }
        if self.true_rotation is not None and self.true_position is not None:
            out["true_rotation"] = np.asarray(self.true_rotation).tolist()
            out["true_position"] = np.asarray(self.true_position).tolist()
        return out

    @classmethod
    def from_dict(cls, data: Any) -> Observation:
        """The observation `to_dict()` wrote.

        Raises:
            InvalidInputError: a field missing or malformed (named).
        """
        if not isinstance(data, dict):
            raise InvalidInputError(f"an observation must be a mapping, got {str(data)[:80]!r}", data)
        try:
            true_r, true_p = data.get("true_rotation"), data.get("true_position")
            return cls(
                time=float(data["time"]),
                rotation=as_rotation("rotation", data["rotation"]),
                position=as_vector("position", data["position"], 3),
                q=np.asarray(data["q"], dtype=float),
                touching=tuple(bool(t) for t in data["touching"]),
                dropped=bool(data.get("dropped", False)),
                true_rotation=None if true_r is None else as_rotation("true_rotation", true_r),
                true_position=None if true_p is None else as_vector("true_position", true_p, 3),
            )
        except KeyError as exc:
            raise InvalidInputError(f"an observation lacks its field {exc.args[0]!r}", data) from exc
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"a malformed observation: {exc}", data) from exc


@runtime_checkable
class ExecutedHand(Protocol):
    """A hand the executor runs pieces on (MuJoCo, a recording, a robot's driver)."""

    def execute(self, piece: Piece) -> Observation:
        """Run ``piece`` (from the state the last one left; the first from the piece's start) and observe."""
        ...


@dataclass
class RecordedHand:
    """A hand that answers every piece with the next recorded observation (and keeps the pieces it was given).

    Args:
        observations: The observations, in the order they were made.

    Raises:
        InvalidInputError: (on `execute()`) more pieces than observations.
    """

    observations: Sequence[Observation]
    pieces: list[Piece] = field(default_factory=list)

    def execute(self, piece: Piece) -> Observation:
        """The next recorded observation (``piece`` is kept in `pieces`)."""
        if len(self.pieces) >= len(self.observations):
            raise InvalidInputError(
                f"the recording has {len(self.observations)} observations; piece {len(self.pieces) + 1} has none",
                len(self.pieces),
            )
        self.pieces.append(piece)
        return self.observations[len(self.pieces) - 1]

    @classmethod
    def load(cls, path: str | Path) -> RecordedHand:
        """The recording of an execution report (`Execution.to_dict()`'s ``observations``) in a JSON file.

        Raises:
            PlanFileError: the file cannot be read or is not JSON with observations.
        """
        p = Path(path)
        try:
            data = json.loads(p.read_text())
            return cls([Observation.from_dict(o) for o in data["observations"]])
        except (OSError, ValueError, KeyError, TypeError, InvalidInputError) as exc:
            raise PlanFileError(str(p), f"cannot read its recorded observations: {exc}") from exc
