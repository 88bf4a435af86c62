"""Planner settings: the knobs the three fitted planners share, and the typed choices among them.

`PlannerSettings` holds numbers (steps, timing, heights) and three choices, each an
object with one job: the contact rule
([`fingerplan.manipulation.contact_rules`][fingerplan.manipulation.contact_rules]), the
relocation path ([`fingerplan.manipulation.relocation`][fingerplan.manipulation.relocation]) and the
order in which fingers relocate (`RelocationOrder`). The command line's names (``"thesis"``, ``"selected"``,
``"constant"``, ``"straight"``, ``"stable"``) are accepted and turned into those objects.
`CostWeights` makes explicit how Algorithm 9's strata-order cost weighs metres,
radians and chart parameters against each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any, cast

import numpy as np

from fingerplan._validation import FloatArray, as_nonnegative, as_positive, as_positive_int
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.contact_rules import ContactRule, contact_rule
from fingerplan.manipulation.relocation import FingerPath, PathParams, relocation_strategy
from fingerplan.manipulation.timing import TimeLaw

__all__ = ["CostWeights", "PlannerSettings", "RelocationOrder"]

_PATH = PathParams()
#: The lengths whose defaults scale with the hand: the thesis hand's values [m, m/s].
_SCALED = {
    "max_translation": 0.02,
    "lift_height": _PATH.lift_height,
    "finger_speed": _PATH.finger_speed,
    "snapshot_margin": 0.05,
}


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


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs shared by the planners.

    Attributes:
        max_step: Largest rotation of one subsegment [rad] (Algorithms 7 and 9). With
            the thesis hand's 0.02 m link capsules, steps much above 2 degrees about
            (1, 1, 1) make finger 3's last link cut into the egg while the contacts are held.
        max_translation: Largest translation of one subsegment [m] (default: 0.02 m times
            the hand's length scale, see `resolved()`).
        dt: Sample spacing of the trajectories [s].
        lift_height: Height of a lifted fingertip above the surface [m] (default 0.05 m
            times the hand's length scale).
        lift_time: Duration of a lift or a landing (moving-off flow) [s].
        finger_speed: Speed of a free fingertip across the surface [m/s] (default 0.5
            m/s times the hand's length scale).
        relocation: The relocation path of Algorithms 8 and 9 (a
            `FingerPath`, or ``"constant"`` /
            ``"straight"``).
        snapshot_margin: Algorithm 8 snapshots before a fingertip comes this close [m]
            to its quadrant's border (default 0.05 m times the hand's length scale).
        snapshot_max_step: Algorithm 8's largest rotation between snapshots [rad]: the
            object turns with the contacts held until a fingertip nears its quadrant's
            border, a finger can no longer hold its contact (reach, joint limits, links
            clear of the object), or this step is reached.
        contacts: The contacts at the subsegment ends: a
            [`ContactRule`][fingerplan.manipulation.contact_rules.ContactRule], or ``"thesis"``
            (x = +-y, z = 0) / ``"selected"`` (contact selection).
        relocation_order: `RelocationOrder` (or its name). In Algorithm 7 the
            order is that of the finger fields in the fitted system's BSS
            ([`fitted_for()`][fingerplan.manipulation.setup.ManipulationSetup.fitted_for]).
        cost_weights: How Algorithm 9's strata-order cost weighs metres, radians and
            chart parameters (`CostWeights`).
        time_law: The joint acceleration limit and the share of the limits the time law
            may use ([`TimeLaw`][fingerplan.manipulation.timing.TimeLaw]).
        max_subsegments: The most subsegments a task may need (a bound on the work,
            checked before planning).
        max_samples: The most samples a plan may need, estimated before planning from
            the subsegments, the relocations and ``dt`` (a bound on time and memory).
        time_budget: Seconds a planner may spend before it stops with a
            [`PlanningTimeoutError`][fingerplan.errors.PlanningTimeoutError] (checked at every subsegment
            end; None: no limit).
    """

    max_step: float = math.radians(2.0)
    max_translation: float | None = None
    dt: float = 0.02
    lift_height: float | None = None
    lift_time: float = _PATH.lift_time
    finger_speed: float | None = None
    relocation: FingerPath | str = "constant"
    snapshot_margin: float | None = None
    snapshot_max_step: float = math.radians(30.0)
    contacts: ContactRule | str = "thesis"
    relocation_order: RelocationOrder | str = RelocationOrder.STABLE
    cost_weights: CostWeights = field(default_factory=CostWeights)
    time_law: TimeLaw = field(default_factory=TimeLaw)
    max_subsegments: int = 100_000
    max_samples: int = 5_000_000
    time_budget: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "max_step",
            "max_translation",
            "dt",
            "lift_height",
            "lift_time",
            "finger_speed",
            "snapshot_margin",
            "snapshot_max_step",
        ):
            if getattr(self, name) is not None or name not in _SCALED:
                object.__setattr__(self, name, as_positive(name, getattr(self, name)))
        object.__setattr__(self, "relocation", relocation_strategy(self.relocation))
        object.__setattr__(self, "contacts", contact_rule(self.contacts))
        try:
            object.__setattr__(self, "relocation_order", RelocationOrder(self.relocation_order))
        except ValueError as exc:
            raise InvalidInputError(
                f"relocation_order must be one of {[o.value for o in RelocationOrder]}, got {self.relocation_order!r}",
                self.relocation_order,
            ) from exc
        if not isinstance(self.cost_weights, CostWeights):
            raise InvalidInputError(f"cost_weights must be CostWeights, got {self.cost_weights!r}", self.cost_weights)
        if self.time_budget is not None:
            object.__setattr__(self, "time_budget", as_positive("time_budget", self.time_budget))
        for name in ("max_subsegments", "max_samples"):
            object.__setattr__(self, name, as_positive_int(name, getattr(self, name)))
        if not isinstance(self.time_law, TimeLaw):
            raise InvalidInputError(f"time_law must be a TimeLaw, got {self.time_law!r}", self.time_law)

    def resolved(self, length_scale: float) -> PlannerSettings:
        """These settings with every length left to its default set to the thesis hand's times ``length_scale``.

        The thesis hand's defaults: ``max_translation`` 0.02 m, ``lift_height`` 0.05 m,
        ``finger_speed`` 0.5 m/s, ``snapshot_margin`` 0.05 m. The planners call this with
        their set-up's [`length_scale`][fingerplan.manipulation.setup.ManipulationSetup.length_scale].
        """
        scale = as_positive("length_scale", length_scale)
        fill = {k: v * scale for k, v in _SCALED.items() if getattr(self, k) is None}
        return replace(self, **fill) if fill else self

    @property
    def path_params(self) -> PathParams:
        """Lift height, lift time, finger speed and sample spacing for relocation paths (resolved settings)."""
        if self.lift_height is None or self.finger_speed is None:
            raise InvalidInputError("settings with default lengths must be resolved for a hand first (resolved())")
        return PathParams(self.lift_height, self.lift_time, self.finger_speed, self.dt)

    @property
    def contact_rule(self) -> ContactRule:
        """The contact rule (``contacts`` as an object)."""
        return cast(ContactRule, self.contacts)  # converted in __post_init__

    @property
    def relocation_path(self) -> FingerPath:
        """The relocation path (``relocation`` as a callable)."""
        return cast(FingerPath, self.relocation)  # converted in __post_init__

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports: numbers as they are, choices by name."""
        out: dict[str, Any] = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, CostWeights):
                value = {"position": value.position, "angle": value.angle, "chart": value.chart}
            elif isinstance(value, TimeLaw):
                value = value.to_dict()
            elif isinstance(value, Enum):
                value = value.value
            elif not isinstance(value, (int, float)):
                value = getattr(value, "name", type(value).__name__)
            out[name] = value
        return out
