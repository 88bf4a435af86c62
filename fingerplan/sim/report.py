"""What a replay found: the object against the plan over time, slip, contact events, the verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray

__all__ = ["SimulationReport", "contact_events", "phase_names"]


@dataclass(frozen=True)
class SimulationReport:
    """What a replay found (module documentation). Arrays are per control tick.

    Attributes:
        t: Times [s] (0 when the object is released).
        plan_t: The plan's own time [s] at each tick (it stands still while the replay dwells).
        orientation_error: Angle [rad] between the simulated and the planned orientation.
        position_error: Distance [m] between the simulated and the planned position.
        slip: Tangential slip [m] of each fingertip the plan has touching since it was put
            down, ``(T, F)`` (NaN while the plan has it lifted).
        touching: Fingers touching in simulation, ``(T, F)``.
        planned_touching: Fingers touching in the plan, ``(T, F)``.
        normal_force: Simulated normal force [N] of each fingertip, ``(T, F)``.
        planned_force: Norm of the feed-forward force [N] asked of each finger, ``(T, F)``.
        link_contacts: Number of links (not fingertips) touching the object, ``(T,)``.
        saturation: Largest ``|actuator torque| / effort`` at each tick, ``(T,)``.
        rotation: Simulated orientations, ``(T, 3, 3)``.
        position: Simulated positions [m], ``(T, 3)``.
        phase: Plan phase of each tick, ``(T,)``.
        events: Contact events: ``{"phase", "kind", "finger", "event", "t"}`` per phase, finger and event.
        dropped: The object was dropped (the replay stopped there).
        departure: The first tick whose orientation error exceeds the tolerance (None if none).
        squeezed: Samples of the plan where the force QP found no holding forces.
        tolerance_deg: The verdict's orientation tolerance [deg].
        phase_names: Each phase's description (kind, finger, subsegment).
        settings: The settings of the replay (plain data).
        force_bound: The plan's contact force bound [N] (its stability spec's ``max_force``).
        hand_q: The simulated hand's joint angles (Pinocchio's configuration order), ``(T, nq)``.
    """

    t: FloatArray
    plan_t: FloatArray
    orientation_error: FloatArray
    position_error: FloatArray
    slip: FloatArray
    touching: np.ndarray
    planned_touching: np.ndarray
    normal_force: FloatArray
    planned_force: FloatArray
    link_contacts: np.ndarray
    saturation: FloatArray
    rotation: FloatArray
    position: FloatArray
    phase: np.ndarray
    events: tuple[dict[str, Any], ...]
    dropped: bool
    departure: int | None
    squeezed: tuple[int, ...]
    tolerance_deg: float
    phase_names: tuple[str, ...]
    settings: dict[str, Any]
    force_bound: float = float("inf")
    hand_q: FloatArray | None = None

    @property
    def final_orientation_error_deg(self) -> float:
        """Orientation error [deg] at the end."""
        return math.degrees(float(self.orientation_error[-1]))

    @property
    def max_orientation_error_deg(self) -> float:
        """Largest orientation error [deg]."""
        return math.degrees(float(np.max(self.orientation_error)))

    @property
    def max_slip(self) -> FloatArray:
        """Largest slip [m] of each finger (0 for a finger that never touches)."""
        return np.nan_to_num(np.nanmax(np.where(np.isnan(self.slip), -np.inf, self.slip), axis=0), neginf=0.0)

    @property
    def max_force_ratio(self) -> float:
        """The largest simulated normal force over the plan's force bound."""
        return float(np.max(self.normal_force, initial=0.0) / self.force_bound)

    @property
    def ok(self) -> bool:
        """Not dropped, and within the tolerance of the planned final orientation."""
        return (not self.dropped) and self.final_orientation_error_deg <= self.tolerance_deg

    def departure_text(self) -> str:
        """Where the object first departs from the plan by more than the tolerance."""
        if self.departure is None:
            return f"never (orientation within {self.tolerance_deg:g} deg throughout)"
        k = self.departure
        return f"t = {self.t[k]:.3f} s, phase {int(self.phase[k])} ({self.phase_names[int(self.phase[k])]})"

    def to_dict(self) -> dict[str, Any]:
        """The summary as plain data (JSON)."""
        return {
            "ok": self.ok,
            "dropped": self.dropped,
            "final_orientation_error_deg": self.final_orientation_error_deg,
            "max_orientation_error_deg": self.max_orientation_error_deg,
            "final_position_error_m": float(self.position_error[-1]),
            "max_position_error_m": float(np.max(self.position_error)),
            "max_slip_m": [float(s) for s in self.max_slip],
            "max_normal_force_n": [float(f) for f in np.max(self.normal_force, axis=0)],
            "force_bound_n": self.force_bound,
            "max_force_over_bound": self.max_force_ratio,
            "max_link_contacts": int(np.max(self.link_contacts)),
            "max_saturation": float(np.max(self.saturation)),
            "departure": self.departure_text(),
            "events": list(self.events),
            "squeezed_samples": len(self.squeezed),
            "duration_s": float(self.t[-1]),
            "tolerance_deg": self.tolerance_deg,
            "settings": self.settings,
        }

    def summary(self) -> str:
        """A short table for people."""
        lost = sum(1 for e in self.events if e["event"] == "lost")
        gained = len(self.events) - lost
        rows = [
            ("verdict", "HOLDS" if self.ok else ("DROPPED" if self.dropped else "DEPARTS")),
            ("final orientation error", f"{self.final_orientation_error_deg:.3f} deg"),
            ("max orientation error", f"{self.max_orientation_error_deg:.3f} deg"),
            ("max position error", f"{float(np.max(self.position_error)):.2e} m"),
            ("max slip per finger", " ".join(f"{s:.2e}" for s in self.max_slip) + " m"),
            (
                "max normal force",
                f"{float(np.max(self.normal_force, initial=0.0)):.3g} N ({self.max_force_ratio:.2f} x the plan's "
                f"bound {self.force_bound:.3g} N)",
            ),
            ("contact events", f"{lost} lost, {gained} gained"),
            ("max actuator saturation", f"{float(np.max(self.saturation)):.2f}"),
            ("departs from the plan", self.departure_text()),
        ]
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def contact_events(
    t: FloatArray,
    phase: np.ndarray,
    names: tuple[str, ...],
    touching: np.ndarray,
    separation: FloatArray,
    planned_clearance: Any,
    gap: float,
    grace: float,
    plan_time: FloatArray | None = None,
) -> tuple[dict[str, Any], ...]:
    """The first contact lost and gained per phase and finger (the module documentation says which count).

    Lost: the plan has the finger touching and the simulated fingertip is more than
    ``gap`` from the object. Gained: it touches in simulation while the planned fingertip
    (the plan's joints at the tick) is more than ``gap`` from the object where the replay
    has it (an object that drifted toward a landing finger is the orientation and position
    error's to report, not a contact event's).
    Ticks within ``grace`` of a phase's start are not counted, the phase's start being
    where the plan starts to move in it (``plan_time``: the plan's own time at each tick,
    which stands still while the replay dwells at a stratum switch; default ``t``).
    """
    out: list[dict[str, Any]] = []
    seen: set[tuple[int, int, str]] = set()
    clock = t if plan_time is None else plan_time
    starts: dict[int, float] = {}
    for k, p in enumerate(phase):
        starts.setdefault(int(p), float(clock[k]))
    for k in range(len(t)):
        p = int(phase[k])
        if clock[k] - starts[p] < grace:
            continue
        for i in range(touching.shape[1]):
            if separation[k, i] > gap:
                kind = "lost"
            elif touching[k, i] and np.isnan(separation[k, i]) and planned_clearance(k)[i] > gap:
                kind = "gained"
            else:
                continue
            if (p, i + 1, kind) in seen:
                continue
            seen.add((p, i + 1, kind))
            out.append({"phase": p, "kind": names[p], "finger": i + 1, "event": kind, "t": float(t[k] - t[0])})
    return tuple(out)


def phase_names(phases: Any) -> tuple[str, ...]:
    """Each phase described for the report: ``"move of finger 2, subsegment 5"``."""
    out = []
    for ph in phases:
        kind = getattr(ph.kind, "value", ph.kind)
        who = f" of finger {ph.finger}" if ph.finger else ""
        out.append(f"{kind}{who}, subsegment {ph.subsegment}")
    return tuple(out)
