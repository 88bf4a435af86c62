"""The physical settings a user states: friction, mass, force bound, disturbance, fingertip radius, gravity.

The command line (``--mu``, ``--mass``, ``--max-force``, ``--disturbance``,
``--tip-radius``, ``--gravity``) and sweep task specs take the same six values; a `PhysicalSettings`
turns them into the set-up they describe. Values left at None keep the defaults of
[`StabilitySpec`][fingerplan.model.stability.StabilitySpec] (friction 0.5, 1 kg, forces
up to 5 x the weight, a disturbance of 0.1 x the weight) and of the thesis hand
(30 mm fingertip spheres), and gravity along the palm's -z (a named hand may state
another: [`fingerplan.model.named_hands`][fingerplan.model.named_hands]).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.hand import load_thesis_hand
from fingerplan.model.named_hands import NAMED_HANDS, auto_defaults, load_hand
from fingerplan.model.objects import named_surface
from fingerplan.model.stability import StabilitySpec

__all__ = ["PHYSICAL_FIELDS", "PhysicalSettings", "hand_scene"]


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
        gravity: Gravity [m/s^2] in the palm frame, i.e. which way the hand is turned
            (default (0, 0, -9.81)).
    """

    mu: float | None = None
    mass: float | None = None
    max_force: float | None = None
    disturbance: float | None = None
    tip_radius: float | None = None
    gravity: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        # The values are checked where they are used (StabilitySpec, load_thesis_hand);
        # building both here refuses a bad one before any work starts.
        if self.gravity is not None:
            object.__setattr__(self, "gravity", self.stability().gravity)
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
            "gravity": self.gravity,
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
        values: dict[str, Any] = {key: _number(key, value) for key, value in data.items() if key != "gravity"}
        g = data.get("gravity")
        if g is not None:
            if not isinstance(g, (list, tuple)) or len(g) != 3:
                raise InvalidInputError(f"gravity must be 3 numbers [m/s^2], got {g!r}", g)
            values["gravity"] = tuple(_number("gravity", c) for c in g)
        return cls(**values)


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


def hand_scene(
    hand: str | os.PathLike[str] = "thesis",
    physics: PhysicalSettings | None = None,
    object: str | None = None,
    scale: float = 1.0,
    convex_hull: bool = False,
    tips: Sequence[str] | None = None,
    package_dirs: Sequence[str | os.PathLike[str]] | None = None,
) -> tuple[ManipulationSetup, tuple[float, float, float]]:
    """The set-up a command line names, and the object's centre [m] (palm frame).

    ``hand`` is a named hand or a URDF or MJCF file
    ([`load_hand()`][fingerplan.model.named_hands.load_hand]); what is not given comes from
    it: a named hand's defaults, or for a hand file a sphere where its fingertips meet
    ([`auto_defaults()`][fingerplan.model.named_hands.auto_defaults]). The object
    (``object`` by name, times ``scale``) weighs its default density times its volume
    (the thesis hand's egg: 1 kg) unless ``physics`` states a mass.

    Raises:
        InvalidInputError: an unknown hand or object, or a tip radius for a hand other than
            the thesis' (checked before the hand is loaded).
        ModelError: the hand file cannot be read, parsed, or its fingertips found.
    """
    physics = physics if physics is not None else PhysicalSettings()
    name = str(hand)
    if name == "thesis" and not tips and not package_dirs:
        defaults = NAMED_HANDS["thesis"].defaults
        obj = GraspedObject(named_surface(object or defaults.object, scale, convex_hull))
        return physics.setup(obj), defaults.position
    if physics.tip_radius is not None:
        raise InvalidInputError(
            f"tip_radius sets the thesis hand's fingertips; {name!r} has its radius in its description",
            physics.tip_radius,
        )
    loaded = load_hand(name, tips, package_dirs)
    defaults = NAMED_HANDS[name].defaults if name in NAMED_HANDS else auto_defaults(loaded)
    obj = GraspedObject(named_surface(object or defaults.object, scale, convex_hull))
    mass = StabilitySpec().mass if defaults.density is None else obj.mass_properties(defaults.density)[0]
    stated = replace(StabilitySpec(), gravity=defaults.gravity, mass=mass)
    return ManipulationSetup(loaded, obj, stability=physics.stability(stated)), defaults.position
