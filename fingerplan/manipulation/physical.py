"""The physical settings a user states: friction, mass, force bound, disturbance, fingertip radius.

The command line (``--mu``, ``--mass``, ``--max-force``, ``--disturbance``,
``--tip-radius``) and sweep task specs take the same five values; a `PhysicalSettings`
turns them into the set-up they describe. Values left at None keep the defaults of
[`StabilitySpec`][fingerplan.model.stability.StabilitySpec] (friction 0.5, 1 kg, forces
up to 5 x the weight, a disturbance of 0.1 x the weight) and of the thesis hand
(30 mm fingertip spheres).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.stability import StabilitySpec

__all__ = ["PHYSICAL_FIELDS", "PhysicalSettings"]


@dataclass(frozen=True)
class PhysicalSettings:
    """What the fingertips, the object and the grasp are physically (None: the default).

    Attributes:
        mu: Friction coefficient at the fingertips (default 0.5).
        mass: The object's mass [kg] (default 1).
        max_force: Largest force [N] a contact may transmit (default 5 x the weight).
        disturbance: Force [N] every grasp must resist along each palm axis on top of the
            weight (default 0.1 x the weight; the torque: that force x the object's
            bounding radius).
        tip_radius: The thesis hand's fingertip sphere radius [m] (default 0.03; its link
            capsules then get at most 0.8 of it).
    """

    mu: float | None = None
    mass: float | None = None
    max_force: float | None = None
    disturbance: float | None = None
    tip_radius: float | None = None

    def __post_init__(self) -> None:
        # The values are checked where they are used (StabilitySpec, load_thesis_hand);
        # building both here refuses a bad one before any work starts.
        self.stability()
        if self.tip_radius is not None:
            load_thesis_hand(tip_radius=self.tip_radius)

    def stability(self, base: StabilitySpec | None = None) -> StabilitySpec:
        """``base`` (default `StabilitySpec()`) with the values that are set.

        Raises:
            InvalidInputError: a value out of its domain (named, with the value).
        """
        changes: dict[str, Any] = {
            "mu": self.mu,
            "mass": self.mass,
            "max_force": self.max_force,
            "disturbance_force": self.disturbance,
        }
        return replace(base or StabilitySpec(), **{k: v for k, v in changes.items() if v is not None})

    def setup(self, obj: GraspedObject | None = None, base: ManipulationSetup | None = None) -> ManipulationSetup:
        """``base``'s hand, object and stability spec (default: the thesis hand and ``obj``) with these values.

        A fingertip radius needs the thesis hand (a hand of one's own has its radius in
        its URDF). A ``base`` set-up's stability spec has its defaults filled in for its
        own mass: its force bound and disturbance stay as they are unless given here.

        Raises:
            InvalidInputError: a value out of its domain, or a ``tip_radius`` for a
                ``base`` set-up with a hand of its own.
        """
        if base is None:
            hand = load_thesis_hand(tip_radius=self.tip_radius)
            return ManipulationSetup(hand, obj, stability=self.stability())
        if self.tip_radius is not None:
            raise InvalidInputError(
                "tip_radius sets the thesis hand's fingertips; a set-up's own hand has its radius in its URDF",
                self.tip_radius,
            )
        if self == PhysicalSettings():
            return base
        stated = StabilitySpec.from_dict(base.stability.to_dict())
        return ManipulationSetup(base.hand, obj or base.obj, base.model.contact_tolerance, self.stability(stated))

    def to_dict(self) -> dict[str, Any]:
        """The values that are set, as plain data."""
        return {k: v for k, v in asdict(self).items() if v is not None}

    @classmethod
    def from_dict(cls, data: Any) -> PhysicalSettings:
        """The settings of a dict with some of the fields (`PHYSICAL_FIELDS`), each a number or None.

        Raises:
            InvalidInputError: not a dict, an unknown field or a value that is not a number.
        """
        names = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) - names:
            raise InvalidInputError(f"physical settings are some of {sorted(names)}, got {str(data)[:200]!r}", data)
        return cls(**{key: _number(key, value) for key, value in data.items()})


#: The names of `PhysicalSettings`' fields (also a sweep task's fields).
PHYSICAL_FIELDS = tuple(f.name for f in fields(PhysicalSettings))


def _number(name: str, value: Any) -> float | None:
    """A physical setting read from plain data: a number (as a float) or None.

    Raises:
        InvalidInputError: anything else (a string, a bool, a list).
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"{name} must be a number, got {value!r}", value)
    return float(value)
