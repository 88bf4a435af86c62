r"""What the simulated world gets wrong about the plan: friction, mass, centre of mass, a push, observation noise.

A `Perturbation` is what [`MujocoHand`][fingerplan.execute.mujoco_hand.MujocoHand] changes
in the model the plan was made for: the friction coefficient and the object's mass scaled,
its centre of mass moved, an external force on the object for a while, and noise on the
pose the executor observes. `Perturbation.parse()` reads the command line's
``--perturb friction=0.7,mass=1.3,com=0.005/0/0,push=2N@3s,noise=0.2deg/0.5mm``;
`Perturbation.sample()` draws one from ranges, from a seed (the benchmark's trials).
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError

__all__ = ["Perturbation"]

_PUSH = re.compile(r"^(?P<force>[0-9.eE+-]+)N@(?P<time>[0-9.eE+-]+)s(?:/(?P<duration>[0-9.eE+-]+)s)?$")
_NOISE = re.compile(r"^(?P<angle>[0-9.eE+-]+)deg(?:/(?P<distance>[0-9.eE+-]+)mm)?$")


def _finite(name: str, value: Any, low: float, high: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"perturbation {name} must be a number, got {value!r}", value) from exc
    if not (math.isfinite(v) and low <= v <= high):
        raise InvalidInputError(f"perturbation {name} must be in [{low:g}, {high:g}], got {value!r}", value)
    return v


@dataclass(frozen=True)
class Perturbation:
    """How the simulated world differs from the planned one (the defaults: not at all).

    Attributes:
        friction: The friction coefficient's scale (0.7: 30 % less friction than planned).
        mass: The object's mass scale (its inertia scales with it).
        com_offset: The centre of mass moved by this [m], in the object's frame.
        push: An external force [N] on the object's centre of mass, palm frame (zero: none).
        push_time: When the push starts [s], from the start of the execution (after the settling).
        push_duration: How long it lasts [s].
        noise_angle: Standard deviation [deg] of the observed orientation's error (about a random axis).
        noise_distance: Standard deviation [m] of the observed position's error, per axis.
        seed: The seed of the observation noise (and of a push's direction drawn by `parse()`).
    """

    friction: float = 1.0
    mass: float = 1.0
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    push: tuple[float, float, float] = (0.0, 0.0, 0.0)
    push_time: float = 0.0
    push_duration: float = 0.2
    noise_angle: float = 0.0
    noise_distance: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _finite("friction", self.friction, 0.0, 100.0)
        _finite("mass", self.mass, 1e-6, 1e6)
        for name in ("push_time", "push_duration", "noise_angle", "noise_distance"):
            _finite(name, getattr(self, name), 0.0, 1e6)
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise InvalidInputError(f"the perturbation's seed must be an integer >= 0, got {self.seed!r}", self.seed)
        for name in ("com_offset", "push"):
            try:
                value = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    f"perturbation {name} must be three numbers, got {getattr(self, name)!r}", None
                ) from exc
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise InvalidInputError(f"perturbation {name} must be three finite numbers, got {value!r}", value)
            object.__setattr__(self, name, tuple(float(x) for x in value))

    @property
    def none(self) -> bool:
        """Whether nothing is perturbed."""
        return self == Perturbation(seed=self.seed)

    def push_at(self, t: float) -> FloatArray:
        """The push force [N] at time ``t`` [s] of the execution."""
        on = self.push_time <= t < self.push_time + self.push_duration
        return np.asarray(self.push, dtype=float) if on else np.zeros(3)

    def noisy(self, rng: np.random.Generator, rotation: FloatArray, position: FloatArray) -> tuple[Any, Any]:
        """The pose as observed: ``rotation`` turned by a random small rotation, ``position`` moved by noise."""
        import pinocchio as pin

        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = math.radians(self.noise_angle) * rng.normal()
        moved = position + self.noise_distance * rng.normal(size=3)
        return np.asarray(pin.exp3(angle * axis) @ rotation, dtype=float), moved

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return asdict(self)

    @classmethod
    def parse(cls, text: str, seed: int = 0) -> Perturbation:
        """The perturbation of ``friction=0.7,mass=1.3,com=X/Y/Z,push=2N@3s[/0.2s],noise=0.2deg[/0.5mm]``.

        A push's direction is horizontal (in the palm's x-y plane), drawn from ``seed``.

        Raises:
            InvalidInputError: an unknown key or a malformed value (said which, with the forms that work).
        """
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise InvalidInputError(f"the perturbation's seed must be an integer >= 0, got {seed!r}", seed)
        values: dict[str, Any] = {"seed": int(seed)}
        for item in filter(None, (part.strip() for part in str(text).split(","))):
            key, sep, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not sep:
                raise InvalidInputError(f"--perturb item {item!r} is not key=value (e.g. friction=0.7)", item)
            if key in ("friction", "mass"):
                values[key] = _finite(key, value, 0.0, 1e6)
            elif key == "com":
                parts = value.split("/")
                if len(parts) != 3:
                    raise InvalidInputError(f"--perturb com must be X/Y/Z in metres, got {value!r}", value)
                values["com_offset"] = tuple(_finite("com", v, -1e3, 1e3) for v in parts)
            elif key == "push":
                m = _PUSH.match(value)
                if m is None:
                    raise InvalidInputError(f"--perturb push must be like 2N@3s or 2N@3s/0.2s, got {value!r}", value)
                force = _finite("push force", m["force"], 0.0, 1e6)
                angle = np.random.default_rng(seed).uniform(0.0, 2 * math.pi)
                values["push"] = (force * math.cos(angle), force * math.sin(angle), 0.0)
                values["push_time"] = _finite("push time", m["time"], 0.0, 1e6)
                if m["duration"] is not None:
                    values["push_duration"] = _finite("push duration", m["duration"], 0.0, 1e6)
            elif key == "noise":
                m = _NOISE.match(value)
                if m is None:
                    raise InvalidInputError(
                        f"--perturb noise must be like 0.2deg or 0.2deg/0.5mm, got {value!r}", value
                    )
                values["noise_angle"] = _finite("noise angle", m["angle"], 0.0, 180.0)
                if m["distance"] is not None:
                    values["noise_distance"] = 1e-3 * _finite("noise distance", m["distance"], 0.0, 1e6)
            else:
                raise InvalidInputError(
                    f"unknown --perturb key {key!r}; choose from friction, mass, com, push, noise", key
                )
        return cls(**values)

    @classmethod
    def sample(
        cls,
        seed: int,
        friction: tuple[float, float] = (0.6, 1.4),
        mass: tuple[float, float] = (0.7, 1.3),
        push_chance: float = 1.0 / 3.0,
        push_force: float = 0.0,
        push_window: tuple[float, float] = (0.0, 0.0),
        noise: Perturbation | None = None,
    ) -> Perturbation:
        """A perturbation drawn from ``seed``: friction and mass scales uniform in their ranges, a push sometimes.

        The push (with probability ``push_chance``; ``push_force`` [N], horizontal, a random
        direction) starts uniformly within ``push_window`` [s]; ``noise`` carries the
        observation noise (its ``noise_angle`` and ``noise_distance``).
        """
        rng = np.random.default_rng(seed)
        f = float(rng.uniform(*friction))
        m = float(rng.uniform(*mass))
        pushed = rng.uniform() < push_chance and push_force > 0
        angle = float(rng.uniform(0.0, 2 * math.pi))
        start = float(rng.uniform(*push_window))
        out = cls(friction=f, mass=m, seed=seed)
        if pushed:
            out = replace(out, push=(push_force * math.cos(angle), push_force * math.sin(angle), 0.0), push_time=start)
        if noise is not None:
            out = replace(out, noise_angle=noise.noise_angle, noise_distance=noise.noise_distance)
        return out
