"""The limits a plan must keep, as one list that planning and verification share.

[`ManipulationSetup.limits()`][fingerplan.manipulation.setup.ManipulationSetup.limits] builds
the `Limits` of a set-up and its settings once, every length scaled by the hand's size.
The joint transform, contact selection, Algorithm 8's snapshot search and the verifier
all read their thresholds from it (contact selection and the snapshot search hold some
of them to stricter bounds, `Limits.stricter()`), so no two of them can disagree, and a
plan file records its parameters (`Limits.to_dict()`).

The limits, each a module's class:

* joints ([`fingerplan.manipulation.limits.joints`][fingerplan.manipulation.limits.joints]):
  position, speed, acceleration, branch jump, singularity;
* clearances ([`fingerplan.manipulation.limits.clearance`][fingerplan.manipulation.limits.clearance]):
  link-object, link-link, free fingertip, quadrant, pole margin;
* the grasp ([`fingerplan.manipulation.limits.grasp`][fingerplan.manipulation.limits.grasp]):
  force and torque bounds, force closure.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, Protocol

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.limits.base import Limit, LimitRow, Violation
from fingerplan.manipulation.limits.clearance import (
    FreeFingertipClearance,
    LinkLinkClearance,
    LinkObjectClearance,
    PoleMargin,
    QuadrantLimit,
)
from fingerplan.manipulation.limits.grasp import ForceClosure, ForceLimits, PhaseStability, grasp_stability
from fingerplan.manipulation.limits.joints import (
    BranchJumpLimit,
    JointAccelerationLimit,
    JointPositionLimit,
    JointSpeedLimit,
    SingularityLimit,
)
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.state import GraspState
from fingerplan.model.contacts import ContactModel
from fingerplan.model.stability import StabilitySpec

__all__ = [
    "SINGULAR_THRESHOLD",
    "BranchJumpLimit",
    "ForceClosure",
    "ForceLimits",
    "FreeFingertipClearance",
    "JointAccelerationLimit",
    "JointPositionLimit",
    "JointSpeedLimit",
    "Limit",
    "LimitRow",
    "LimitSettings",
    "Limits",
    "LinkLinkClearance",
    "LinkObjectClearance",
    "PhaseStability",
    "PoleMargin",
    "QuadrantLimit",
    "SingularityLimit",
    "StateSettings",
    "Violation",
    "build_limits",
    "grasp_stability",
]

#: Smallest admissible singular value [m] of a finger Jacobian for the thesis hand (times the length scale).
SINGULAR_THRESHOLD = 1e-3
#: Largest joint change [rad] between samples: a larger one is a jump to another IK branch.
BRANCH_JUMP = 0.35
#: Largest fingertip step between samples, in units of the set-up's sample resolution.
TIP_STEP_RESOLUTIONS = 1.5


class LimitSettings(Protocol):
    """What the limits take from a plan's settings."""

    @property
    def free_clearance(self) -> float:
        """Smallest height [m] of a lifted fingertip above the surface."""
        ...

    @property
    def max_acceleration(self) -> float:
        """The joint acceleration limit [rad/s^2]."""
        ...


@dataclass(frozen=True)
class StateSettings:
    """`LimitSettings` for single grasp states: no lifted fingertip and no time law to check."""

    free_clearance: float = 0.0
    max_acceleration: float = float("inf")


@dataclass(frozen=True)
class Limits:
    """The one list of limits of a set-up (module documentation); iterating it gives every limit."""

    joint_position: JointPositionLimit
    joint_speed: JointSpeedLimit
    joint_acceleration: JointAccelerationLimit
    branch_jump: BranchJumpLimit
    singularity: SingularityLimit
    link_object: LinkObjectClearance
    link_link: LinkLinkClearance
    free_fingertip: FreeFingertipClearance
    quadrant: QuadrantLimit
    pole: PoleMargin
    force: ForceLimits
    force_closure: ForceClosure

    def __iter__(self) -> Iterator[Limit]:
        return iter(getattr(self, f.name) for f in fields(self))

    def stricter(self, **bounds: float) -> Limits:
        """The same limits with some held to stricter bounds, e.g. ``stricter(link_object=0.005)``.

        Raises:
            InvalidInputError: an unknown limit, or one without a bound.
        """
        changed: dict[str, Limit] = {}
        for name, bound in bounds.items():
            if name not in {f.name for f in fields(self)}:
                raise InvalidInputError(f"no limit named {name!r}; the limits are {[f.name for f in fields(self)]}")
            changed[name] = getattr(self, name).stricter(float(bound))
        return replace(self, **changed)  # type: ignore[arg-type]  # each is its field's own class

    def check(
        self, state: GraspState, fingers: Sequence[int] | None = None, kinds: Sequence[str] = ()
    ) -> list[Violation]:
        """The violations of one grasp state by the limits named ``kinds`` (their field names), in that order.

        All checks read one replay of the state, so its forward kinematics and coal
        distances are computed once; the first limit that fails ends the check.
        """
        replay = Replay.of_state(self.joint_position.model, state, fingers)
        for name in kinds:
            found = getattr(self, name).check_many(replay).violations
            if found:
                return list(found)
        return []

    def check_many(self, replay: Replay) -> list[LimitRow]:
        """Every limit's row for ``replay``."""
        return [limit.check_many(replay) for limit in self]

    def to_dict(self) -> dict[str, dict[str, float]]:
        """Every limit's parameters by the limit's name (what a plan file records)."""
        return {f.name: getattr(self, f.name).parameters() for f in fields(self)}

    def differences(self, stored: Any) -> list[str]:
        """How ``stored`` (a plan file's `to_dict()`) differs from these limits, one line per parameter.

        A parameter either side lacks counts as a difference.
        """
        mine = self.to_dict()
        if not isinstance(stored, dict):
            return [f"the file records no limits (found {type(stored).__name__})"]
        out = []
        for name in sorted(set(mine) | set(stored)):
            ours, theirs = mine.get(name, {}), stored.get(name)
            theirs = theirs if isinstance(theirs, dict) else {}
            for key in sorted(set(ours) | set(theirs)):
                value, other = ours.get(key), theirs.get(key)
                if not isinstance(other, (int, float)) or value is None or not _same(float(other), value):
                    out.append(f"{name}.{key}: the file says {other!r}, the set-up {value!r}")
        return out


def _same(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


def build_limits(
    model: ContactModel,
    stability: StabilitySpec,
    length_scale: float,
    settings: LimitSettings,
    sample_resolution: float,
) -> Limits:
    """The limits of a set-up: its hand, object and stability spec (resolved), at the given settings."""
    pole = float(getattr(model.obj.surface, "pole_margin", 0.0))
    return Limits(
        joint_position=JointPositionLimit(model),
        joint_speed=JointSpeedLimit(model),
        joint_acceleration=JointAccelerationLimit(float(settings.max_acceleration), model=model),
        branch_jump=BranchJumpLimit(BRANCH_JUMP, TIP_STEP_RESOLUTIONS * sample_resolution, model=model),
        singularity=SingularityLimit(model, SINGULAR_THRESHOLD * length_scale),
        link_object=LinkObjectClearance(model),
        link_link=LinkLinkClearance(model),
        free_fingertip=FreeFingertipClearance(model, float(settings.free_clearance)),
        quadrant=QuadrantLimit(model),
        pole=PoleMargin(model, pole),
        force=ForceLimits(model, stability, float(stability.max_force or float("inf"))),
        force_closure=ForceClosure(model, stability),
    )
