"""How a plan is run in MuJoCo: the replay's settings (`SimSettings`), shared by the replay and the executor."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fingerplan._validation import as_positive
from fingerplan.errors import InvalidInputError
from fingerplan.sim.model import SimOptions

__all__ = ["SimSettings"]


@dataclass(frozen=True)
class SimSettings:
    r"""How a plan is replayed.

    Attributes:
        control_rate: Servo update rate [Hz] (the plan is resampled at it).
        stiffness: Servo gain $k_p$ [N m/rad]: a number for every joint, or None for
            each joint's effort limit over ``tracking_error`` (full effort at that error),
            capped where the servo's natural frequency $\sqrt{k_p / M_{jj}}$ would
            exceed 0.5 / timestep (the integrator would not resolve it).
        tracking_error: The joint error [rad] at which the default servo gain reaches the
            effort limit.
        damping_ratio: Servo damping $k_v = 2\zeta\sqrt{k_p M_{jj}}$ (``M_jj`` the
            joint's inertia at the start).
        cone_fraction: Share of the friction coefficient the feed-forward forces use where
            they can hold the object so (else the narrowest wider cone that holds).
        squeeze: Smallest normal force of every touching finger, as a share of the
            object's weight (so that no finger the plan has touching is left unloaded).
        settle: Seconds the object is held at its start pose while the fingers press.
        tolerance_deg: Final orientation error [deg] a replay may have (the report's verdict).
        drop_distance: Position error [m] that counts as a drop (default: half the object's
            bounding radius).
        event_gap: A finger that touches in simulation while its planned fingertip is
            farther than this [m] from the object gained a contact (default: 1 mm at the
            thesis hand's size, scaled to the hand).
        grace: Seconds after a phase starts in which contact events are not counted.
        regulation_speed: Force regulation: a finger the plan has touching moves its servo target
            along the contact normal at up to this speed [m/s] (default: 10 cm/s at the
            thesis hand's size, scaled to the hand), inward while its simulated normal force
            is below the asked one, outward while above; a finger that does not touch
            presses on until it does (a guarded touch-down).
        regulation_depth: The farthest [m] the regulation moves a target from the planned
            contact, either way (default 5 mm at the thesis hand's size, scaled).
        dwell: Seconds the replay pauses at every stratum switch (the plan is at rest
            there): after a touch-down, so that the landed finger takes up its load, and
            before a lift-off, so that the fingers that stay take over the lifting one's.
        model: How the MuJoCo model is made.
    """

    control_rate: float = 500.0
    stiffness: float | None = None
    tracking_error: float = 0.1
    damping_ratio: float = 1.0
    cone_fraction: float = 0.5
    squeeze: float = 0.25
    settle: float = 0.3
    tolerance_deg: float = 3.0
    drop_distance: float | None = None
    event_gap: float | None = None
    grace: float = 0.05
    regulation_speed: float | None = None
    regulation_depth: float | None = None
    dwell: float = 0.2
    model: SimOptions = field(default_factory=SimOptions)

    def __post_init__(self) -> None:
        for name in ("control_rate", "tracking_error", "damping_ratio", "tolerance_deg"):
            as_positive(name, getattr(self, name))
        if self.stiffness is not None:
            as_positive("stiffness", self.stiffness)
        for name in ("drop_distance", "event_gap", "regulation_speed", "regulation_depth"):
            if getattr(self, name) is not None:
                as_positive(name, getattr(self, name))
        if not 0.0 < self.cone_fraction <= 1.0:
            raise InvalidInputError(f"cone_fraction must be in (0, 1], got {self.cone_fraction!r}", self.cone_fraction)
        for name in ("settle", "grace", "squeeze", "dwell"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}", value)
        if self.control_rate < 10.0:
            raise InvalidInputError(
                f"control_rate must be at least 10 Hz (a servo update every 0.1 s), got {self.control_rate!r}",
                self.control_rate,
            )
        if self.control_rate * self.model.timestep > 1.0 + 1e-9:
            raise InvalidInputError(
                f"control_rate {self.control_rate!r} Hz is faster than the simulation's timestep "
                f"{self.model.timestep!r} s allows (at most {1.0 / self.model.timestep:g} Hz)",
                self.control_rate,
            )
