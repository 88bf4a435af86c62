"""The verifier's report: what it measured of a plan, and whether every check passed."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from fingerplan._validation import FloatArray
from fingerplan.errors import VerificationError
from fingerplan.manipulation.integrity import MotionFigures
from fingerplan.manipulation.limits import PhaseStability

__all__ = ["PhaseStability", "VerificationReport"]


@dataclass(frozen=True)
class VerificationReport:
    """What the verifier measured (distances [m], angles [rad]).

    Attributes:
        samples: Number of samples checked.
        max_contact_slip: Largest slip [m] of a held contact's material points, summed over
            a hold (a point fingertip: its drift from its object point; a sphere: the
            tangential separation of the tip's and the object's material points that touched,
            step by step).
        max_contact_gap: Largest exact distance of a touching fingertip from the surface.
        min_fingertip_distance: Smallest signed fingertip-surface distance (< 0 inside).
        min_free_clearance: Smallest distance of a free fingertip between lift-off and
            landing (at samples labelled free).
        min_link_object: Smallest link-object distance (coal).
        min_link_link: Smallest distance between links of different fingers (coal).
        min_joint_margin: Smallest distance of a joint to its limits.
        min_sigma: Smallest singular value of a finger Jacobian.
        quadrant_violations: Samples with a fingertip outside its quadrant.
        stratum_mismatches: Samples whose measured stratum differs from the label.
        coal_stratum_mismatches: Samples whose coal-identified stratum differs from the label.
        coal_unresolved: Finger-samples too near the surface for coal to tell (lift-off
            and touch-down).
        identification_band: The band [m] within which coal calls a fingertip touching.
        final_rotation_error: Angle of $R_{final} R_{goal}^T$.
        final_position_error: Distance of the final object position from the goal.
        strata: Count of samples per measured stratum.
        stability: Per phase, how the contacts hold the object (empty if not checked).
        motion: Joint steps, speeds and accelerations against their limits.
        failures: One message per failed check (empty: the plan passes).
        limits: The parameters of the limits it checked against
            ([`Limits.to_dict()`][fingerplan.manipulation.limits.Limits.to_dict]).
        max_contact_roll: Farthest a held contact rolled over the object in one hold [m].
        max_contact_spin: Largest rotation of a held fingertip about its contact normal,
            relative to the object, in one hold [rad] (free for a point contact with friction).
        series: Per-sample measurements for plots: ``t``, ``fingertip_distance``
            ``(N, F)``, ``min_link_object`` and ``min_link_link`` (NaN where not checked).
    """

    samples: int
    max_contact_slip: float
    max_contact_gap: float
    min_fingertip_distance: float
    min_free_clearance: float
    min_link_object: float
    min_link_link: float
    min_joint_margin: float
    min_sigma: float
    quadrant_violations: int
    stratum_mismatches: int
    final_rotation_error: float
    final_position_error: float
    strata: dict[str, int] = field(default_factory=dict)
    coal_stratum_mismatches: int = 0
    coal_unresolved: int = 0
    identification_band: float = 0.0
    stability: tuple[PhaseStability, ...] = ()
    motion: MotionFigures = field(default_factory=MotionFigures)
    failures: tuple[str, ...] = ()
    limits: dict[str, dict[str, float]] = field(default_factory=dict)
    max_contact_roll: float = 0.0
    max_contact_spin: float = 0.0
    series: dict[str, FloatArray] = field(default_factory=dict, repr=False, compare=False)

    @property
    def min_stability_margin(self) -> float:
        """Smallest force-closure margin over the phases (inf if not checked)."""
        return min((s.margin for s in self.stability), default=float("inf"))

    @property
    def max_contact_force(self) -> float:
        """Largest least-effort contact force norm over the phases [N]."""
        return max((s.max_force for s in self.stability), default=0.0)

    @property
    def max_torque_ratio(self) -> float:
        """Largest joint torque over its effort limit over the phases."""
        return max((s.max_torque_ratio for s in self.stability), default=0.0)

    @property
    def ok(self) -> bool:
        """True when every check passed."""
        return not self.failures

    def summary(self) -> str:
        """A short multi-line account."""
        lines = [
            f"samples checked          {self.samples}",
            f"max contact slip         {self.max_contact_slip:.3e} m",
            f"max contact roll / spin  {self.max_contact_roll:.4f} m, {self.max_contact_spin:.4f} rad",
            f"max contact gap          {self.max_contact_gap:.3e} m",
            f"min fingertip distance   {self.min_fingertip_distance:.3e} m",
            f"min free clearance       {self.min_free_clearance:.4f} m",
            f"min link-object distance {self.min_link_object:.4f} m",
            f"min link-link distance   {self.min_link_link:.4f} m",
            f"min joint-limit margin   {self.min_joint_margin:.4f} rad",
            f"min Jacobian sigma       {self.min_sigma:.4f}",
            f"quadrant violations      {self.quadrant_violations}",
            f"stratum mismatches       {self.stratum_mismatches}",
            f"coal stratum mismatches  {self.coal_stratum_mismatches} (band {self.identification_band:.2e} m, "
            f"{self.coal_unresolved} unresolved)",
            f"final orientation error  {self.final_rotation_error:.3e} rad",
            f"final position error     {self.final_position_error:.3e} m",
            f"samples per stratum      {self.strata}",
            f"grasps that hold         {sum(s.holds for s in self.stability)} of {len(self.stability)} phases",
            f"min force-closure margin {self.min_stability_margin:.4f}",
            f"max contact force        {self.max_contact_force:.3f} N",
            f"max torque / effort      {self.max_torque_ratio:.3f}",
            f"max speed / limit        {self.motion.max_speed_ratio:.3f}",
            f"max accel. / limit       {self.motion.max_acceleration_ratio:.3f}",
            f"max joint step           {self.motion.max_joint_step:.4f} rad",
            f"max fingertip step       {self.motion.max_tip_step:.4f} m",
            f"max speed at boundaries  {self.motion.max_boundary_speed:.2e} rad/s",
            "verdict                  " + ("PASS" if self.ok else "FAIL: " + "; ".join(self.failures)),
        ]
        return "\n".join(lines)

    def raise_if_failed(self) -> None:
        """Raise `VerificationError` unless every check passed."""
        if self.failures:
            raise VerificationError(list(self.failures), self)

    @classmethod
    def broken(cls, samples: int, failures: list[str]) -> VerificationReport:
        """The report of samples that are not sound as data (nothing else was measured)."""
        nan = float("nan")
        return cls(
            samples,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            0,
            0,
            nan,
            nan,
            failures=tuple(failures),
            max_contact_roll=nan,
            max_contact_spin=nan,
        )

    def to_dict(self) -> dict[str, Any]:
        """The report as plain data (JSON-ready): every figure, ``ok``, without the per-sample series."""
        out = dataclasses.asdict(self)
        out.pop("series", None)
        out["motion"].pop("speed_ratio", None)
        out["failures"] = list(self.failures)
        out["ok"] = self.ok
        return out
