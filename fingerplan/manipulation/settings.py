"""Planner settings: what the three fitted planners share, and the options each planner alone reads.

`PlannerSettings` holds the numbers every planner uses (steps, timing, heights, bounds on
the work) and two choices, each an object with one job: the contact rule
([`fingerplan.manipulation.contact_rules`][fingerplan.manipulation.contact_rules]) and the
order in which fingers relocate (`RelocationOrder`). Lengths left at None scale with the
hand; `PlannerSettings.resolve()` fills them in for a set-up and gives the one type the
planners work with, `ResolvedSettings`. Names (``"thesis"``, ``"constant"``...) are
parsed where users type them (the command line, sweep task files), not here.

Options of one planner go to that planner
([`fingerplan.manipulation.planners`][fingerplan.manipulation.planners]): `SemiStratifiedOptions`
(Algorithm 8's snapshots and relocation path) and `DecomposedOptions` (Algorithm 9's
relocation path and the `CostWeights` of its strata-order cost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_nonnegative, as_positive, as_positive_int
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.contact_rules import AUTO_CONTACTS, ContactRule, contact_rule
from fingerplan.manipulation.relocation import ConstantDistance, FingerPath, PathParams, free_clearance
from fingerplan.manipulation.timing import TimeLaw

__all__ = [
    "CostWeights",
    "DecomposedOptions",
    "PlannerSettings",
    "RelocationOrder",
    "ResolvedSettings",
    "SemiStratifiedOptions",
]

_PATH = PathParams()
#: The lengths whose defaults scale with the hand: the thesis hand's values [m, m/s].
_SCALED = {"max_translation": 0.02, "lift_height": _PATH.lift_height, "finger_speed": _PATH.finger_speed}


class RelocationOrder(str, Enum):
    """In which order the fingers relocate within a subsegment.

    ``STABLE``: the first order (1, 2, ..., n first) whose grasps all hold the weight
    ([`stable_relocation_order()`][fingerplan.manipulation.holding.stable_relocation_order]); in Algorithm 9,
    the cheapest strata order whose grasps hold. ``THESIS``: 1, 2, ..., n (Algorithm 9:
    the cheapest strata order), the check left to the verifier.
    """

    STABLE = "stable"
    THESIS = "thesis"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class CostWeights:
    r"""How Algorithm 9's cost (eq. 4.30) weighs the parts of the fitted state.

    The distance of a basis point $b$ to the desired trajectory point $x_d$ is
    $\|W (b - x_d)\|$ with $W$ diagonal: ``position`` [1/m] on the object
    position and the fingertip heights $z_i$, ``angle`` [1/rad] on the object's
    rotation coordinates (the fixed-axis flow angles), ``chart`` on the fingertips' chart
    parameters $(u_i, v_i)$ [rad of latitude and longitude]. The defaults (all 1)
    weigh one metre, one radian and one chart radian alike, as the thesis' state-space
    distance does; on the unit egg a chart radian is about a metre of surface.
    """

    position: float = 1.0
    angle: float = 1.0
    chart: float = 1.0

    def __post_init__(self) -> None:
        for name in ("position", "angle", "chart"):
            as_nonnegative(f"cost_weights.{name}", getattr(self, name))

    def diagonal(self, num_fingers: int) -> FloatArray:
        """The weights of the fitted state ``(p, angles, u1, v1, z1, ...)``, ``(6 + 3F,)``."""
        finger = [self.chart, self.chart, self.position]
        return np.array([self.position] * 3 + [self.angle] * 3 + finger * num_fingers)


def _check_path(path: Any, owner: str) -> FingerPath:
    if not callable(path):
        raise InvalidInputError(
            f"{owner}.relocation must be a relocation path (e.g. ConstantDistance() or Straight()), got {path!r}", path
        )
    return path


def _name_of(value: Any) -> Any:
    """A choice by name for exports (numbers as they are)."""
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, (int, float)) or value is None:
        return value
    if isinstance(value, (CostWeights, TimeLaw)):
        return {f.name: getattr(value, f.name) for f in fields(value)}
    return getattr(value, "name", type(value).__name__)


@dataclass(frozen=True)
class SemiStratifiedOptions:
    """Algorithm 8's own options.

    Attributes:
        relocation: The relocation path (a `FingerPath`: ``ConstantDistance()`` or
            ``Straight()``, the thesis' two strategies).
        snapshot_margin: Snapshot before a fingertip comes this close [m] to its
            quadrant's border (None: 0.05 m times the hand's length scale).
        snapshot_max_step: The largest rotation between snapshots [rad].
    """

    relocation: FingerPath = field(default_factory=ConstantDistance)
    snapshot_margin: float | None = None
    snapshot_max_step: float = math.radians(30.0)

    def __post_init__(self) -> None:
        _check_path(self.relocation, "SemiStratifiedOptions")
        if self.snapshot_margin is not None:
            as_positive("snapshot_margin", self.snapshot_margin)
        as_positive("snapshot_max_step", self.snapshot_max_step)

    def margin(self, length_scale: float) -> float:
        """The snapshot margin [m] for a hand of ``length_scale``."""
        return 0.05 * length_scale if self.snapshot_margin is None else float(self.snapshot_margin)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports."""
        return {f.name: _name_of(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class DecomposedOptions:
    """Algorithm 9's own options.

    Attributes:
        relocation: The free fingertip's path between two contacts (a `FingerPath`); its
            pieces' durations give each piece's share of the group's time.
        cost_weights: How the strata-order cost weighs metres, radians and chart
            parameters (`CostWeights`).
    """

    relocation: FingerPath = field(default_factory=ConstantDistance)
    cost_weights: CostWeights = field(default_factory=CostWeights)

    def __post_init__(self) -> None:
        _check_path(self.relocation, "DecomposedOptions")
        if not isinstance(self.cost_weights, CostWeights):
            raise InvalidInputError(f"cost_weights must be CostWeights, got {self.cost_weights!r}", self.cost_weights)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports."""
        return {f.name: _name_of(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class PlannerSettings:
    """What the planners share.

    Attributes:
        max_step: Largest rotation of one subsegment [rad] (Algorithms 7 and 9). With
            the thesis hand's 0.02 m link capsules, steps much above 2 degrees about
            (1, 1, 1) make finger 3's last link cut into the egg while the contacts are held.
        max_translation: Largest translation of one subsegment [m] (None: 0.02 m times
            the hand's length scale).
        dt: Sample spacing of the trajectories [s].
        lift_height: Height of a lifted fingertip above the surface [m] (None: 0.05 m
            times the hand's length scale).
        lift_time: Duration of a lift or a landing (moving-off flow) [s].
        finger_speed: Speed of a free fingertip across the surface [m/s] (None: 0.5 m/s
            times the hand's length scale).
        contacts: The contacts at the subsegment ends: a
            [`ContactRule`][fingerplan.manipulation.contact_rules.ContactRule]
            (default ``AUTO_CONTACTS``, the ``"auto"`` rule: the thesis rule's contacts where they
            keep contact selection's checks, selection's elsewhere; ``ThesisContacts()``:
            x = +-y, z = 0 always; ``SelectedContacts()``: contact selection).
        relocation_order: `RelocationOrder`. In Algorithm 7 the order is that of the finger
            fields in the fitted system's BSS
            ([`fitted_for()`][fingerplan.manipulation.setup.ManipulationSetup.fitted_for]).
        time_law: The joint acceleration limit and the share of the limits the time law
            may use ([`TimeLaw`][fingerplan.manipulation.timing.TimeLaw]).
        max_subsegments: The most subsegments a task may need (a bound on the work,
            checked before planning).
        max_samples: The most samples a plan may need, estimated before planning from
            the subsegments, the relocations and ``dt`` (a bound on time and memory).
        rolling: Sphere fingertips roll on the object without slipping while it moves
            ([`fingerplan.manipulation.rolling`][fingerplan.manipulation.rolling]); False: the
            thesis' fitted model read literally, each fingertip centre fixed on the object,
            which a rigid sphere can only follow by sliding (the verifier refuses such plans
            with sphere tips; kept for comparisons). Point fingertips are the same either way.
    """

    max_step: float = math.radians(2.0)
    max_translation: float | None = None
    dt: float = 0.02
    lift_height: float | None = None
    lift_time: float = _PATH.lift_time
    finger_speed: float | None = None
    contacts: ContactRule = AUTO_CONTACTS
    relocation_order: RelocationOrder = RelocationOrder.STABLE
    time_law: TimeLaw = field(default_factory=TimeLaw)
    max_subsegments: int = 100_000
    max_samples: int = 5_000_000
    rolling: bool = True

    def __post_init__(self) -> None:
        for name in ("max_step", "max_translation", "dt", "lift_height", "lift_time", "finger_speed"):
            if getattr(self, name) is not None or name not in _SCALED:
                as_positive(name, getattr(self, name))
        if self.dt > 1.0:
            raise InvalidInputError(f"dt must be at most 1 (a sample a unit of flow time), got {self.dt!r}", self.dt)
        if not isinstance(self.contacts, ContactRule):
            raise InvalidInputError(
                f"contacts must be a ContactRule (e.g. ThesisContacts() or SelectedContacts()), got {self.contacts!r}",
                self.contacts,
            )
        if not isinstance(self.relocation_order, RelocationOrder):
            raise InvalidInputError(
                f"relocation_order must be a RelocationOrder, got {self.relocation_order!r}", self.relocation_order
            )
        if not isinstance(self.time_law, TimeLaw):
            raise InvalidInputError(f"time_law must be a TimeLaw, got {self.time_law!r}", self.time_law)
        for name in ("max_subsegments", "max_samples"):
            as_positive_int(name, getattr(self, name))
        if not isinstance(self.rolling, bool):
            raise InvalidInputError(f"rolling must be True or False, got {self.rolling!r}", self.rolling)

    def resolve(self, length_scale: float) -> ResolvedSettings:
        """These settings for a hand ``length_scale`` times the thesis hand's size: every length set.

        The lengths left at None are the thesis hand's ``max_translation`` 0.02 m,
        ``lift_height`` 0.05 m and ``finger_speed`` 0.5 m/s times ``length_scale`` (the
        set-up's [`length_scale`][fingerplan.manipulation.setup.ManipulationSetup.length_scale]).
        """
        scale = as_positive("length_scale", length_scale)
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        for name, value in _SCALED.items():
            if values[name] is None:
                values[name] = value * scale
        return ResolvedSettings(length_scale=scale, **values)

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports: numbers as they are, choices by name."""
        return {f.name: _name_of(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Any) -> PlannerSettings:
        """The settings `to_dict()` wrote (a plan file's ``settings``: resolved, its lengths set).

        Raises:
            InvalidInputError: not a mapping, an unknown field, or a value out of its domain (named).
        """
        if not isinstance(data, dict):
            raise InvalidInputError(f"settings must be a mapping, got {str(data)[:80]!r}", data)
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise InvalidInputError(f"unknown planner settings {unknown}", unknown)
        values = dict(data)
        if "contacts" in values:
            values["contacts"] = contact_rule(values["contacts"])
        if "relocation_order" in values:
            try:
                values["relocation_order"] = RelocationOrder(values["relocation_order"])
            except ValueError as exc:
                choices = [r.value for r in RelocationOrder]
                raise InvalidInputError(
                    f"unknown relocation_order {values['relocation_order']!r}; {choices}", data
                ) from exc
        if isinstance(values.get("time_law"), dict):
            try:
                values["time_law"] = TimeLaw(**values["time_law"])
            except TypeError as exc:
                raise InvalidInputError(f"malformed time_law {values['time_law']!r}: {exc}", data) from exc
        return cls(**values)


@dataclass(frozen=True)
class ResolvedSettings:
    """`PlannerSettings` for one set-up: every length in metres (see `PlannerSettings`)."""

    length_scale: float
    max_step: float
    max_translation: float
    dt: float
    lift_height: float
    lift_time: float
    finger_speed: float
    contacts: ContactRule
    relocation_order: RelocationOrder
    time_law: TimeLaw
    max_subsegments: int
    max_samples: int
    rolling: bool

    @property
    def path_params(self) -> PathParams:
        """Lift height, lift time, finger speed and sample spacing for relocation paths."""
        return PathParams(self.lift_height, self.lift_time, self.finger_speed, self.dt)

    @property
    def free_clearance(self) -> float:
        """Smallest height [m] of a lifted fingertip above the surface (a limit)."""
        return free_clearance(self.path_params)

    @property
    def max_acceleration(self) -> float:
        """The joint acceleration limit [rad/s^2] of the time law (a limit)."""
        return self.time_law.max_acceleration

    @property
    def stable(self) -> bool:
        """The relocation order keeps every grasp stable (`RelocationOrder.STABLE`)."""
        return self.relocation_order is RelocationOrder.STABLE

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports: numbers as they are, choices by name."""
        return {f.name: _name_of(getattr(self, f.name)) for f in fields(self) if f.name != "length_scale"}
