"""Limits on the grasp: the weight held within the force and torque bounds, and force closure against a disturbance.

Both read one evaluation of the plan's grasps (`grasp_stability()`): at every sample, the
fingers the plan has touching, their contact points and normals from the replay's forward
kinematics and exact projection, checked by
[`check_grasp()`][fingerplan.model.closure.check_grasp] (samples with the same pose and
fingertips once), gathered per phase as `PhaseStability` rows.

* `ForceLimits`: the weight is held with every contact force at most ``max_force`` [N]
  and every joint torque within its URDF effort limit;
* `ForceClosure`: on top of that, the grasp resists the stated disturbance (its margin,
  the multiple of the disturbance it resists within the bounds, at least 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pinocchio as pin

from fingerplan.manipulation.limits.base import Limit, LimitRow, Violation
from fingerplan.manipulation.replay import Replay
from fingerplan.model.closure import GraspCheck, check_grasp
from fingerplan.model.contacts import ContactModel, stratum_fingers
from fingerplan.model.stability import StabilitySpec, TorqueBounds

__all__ = ["ForceClosure", "ForceLimits", "PhaseStability", "grasp_stability"]


@dataclass(frozen=True)
class PhaseStability:
    """How well one phase's contacts hold the object.

    Attributes:
        phase: Phase index.
        kind: Phase kind.
        fingers: The fingers in contact.
        holds: True when the grasp does what the stability spec asks at every sample.
        margin: Smallest force-closure margin over its samples: the multiple of the stated
            disturbance the grasp resists within the bounds (> 0: force closure; -1: the
            weight cannot be held).
        max_force: Largest least-effort contact force norm [N].
        max_torque_ratio: Largest joint torque of those forces over its effort limit.
        first_failure: The first sample where the grasp does not hold (-1: none).
        max_speed_ratio: Largest joint speed in the phase over its velocity limit (the
            verifier fills it in).
    """

    phase: int
    kind: str
    fingers: tuple[int, ...]
    holds: bool
    margin: float
    max_force: float
    max_torque_ratio: float = 0.0
    first_failure: int = -1
    max_speed_ratio: float = 0.0


def _check_sample(
    model: ContactModel, replay: Replay, n: int, fingers: tuple[int, ...], spec: StabilitySpec, cache: dict
) -> GraspCheck:
    """`check_grasp()` of the touching ``fingers`` at sample ``n`` (the same pose and fingertips once)."""
    cols = [f - 1 for f in fingers]
    tips = replay.tips[n][cols]
    key = np.concatenate([replay.rotation[n].ravel(), replay.position[n], tips.ravel()]).round(12).tobytes()
    key += bytes(fingers)
    check = cache.get(key)
    if check is None:
        pose = pin.SE3(replay.rotation[n], replay.position[n])
        points, normals, tangents = model.obj.contact_frames(replay.fitted[n][cols, :2], pose)
        torques = TorqueBounds.of_hand(model.hand, replay.q[n], fingers, points, spec.gravity)
        check = check_grasp(points, normals, spec, model.obj.center_of_mass_at(pose), tangents, torques)
        cache[key] = check
    return check


def grasp_stability(model: ContactModel, replay: Replay, spec: StabilitySpec) -> list[PhaseStability]:
    """The grasp check at every sample, gathered per phase (cached on the replay for ``spec``)."""
    memo = replay.cache.setdefault("grasp_stability", {})
    key = repr(spec)
    if key in memo:
        return memo[key]
    cache: dict[bytes, GraspCheck] = {}
    out = []
    traj = replay.trajectory
    for k, idx in replay.phase_samples():
        holds, margin, force, ratio, first_bad = True, np.inf, 0.0, 0.0, -1
        fingers: tuple[int, ...] = ()
        for n in idx:
            fingers = replay.touching_fingers(int(n))
            if len(fingers) < 3:
                holds, margin, first_bad = False, -1.0, first_bad if first_bad >= 0 else int(n)
                continue
            check = _check_sample(model, replay, int(n), fingers, spec, cache)
            if not check.holds and first_bad < 0:
                first_bad = int(n)
            holds = holds and check.holds
            margin = min(margin, check.margin)
            if check.margin >= 0:
                force, ratio = max(force, check.max_force), max(ratio, check.torque_ratio)
        ph = traj.phases[k] if traj is not None and traj.phases else None
        fingers = stratum_fingers(ph.stratum) if ph is not None else fingers
        out.append(
            PhaseStability(k, ph.kind.value if ph else "", fingers, holds, float(margin), force, ratio, first_bad)
        )
    memo[key] = out
    return out


@dataclass(frozen=True)
class ForceLimits(Limit):
    """The weight held with contact forces at most ``max_force`` [N] and joint torques within their efforts."""

    model: ContactModel = field(repr=False, compare=False)
    spec: StabilitySpec = field(repr=False, compare=False, default_factory=StabilitySpec)
    max_force: float = float("inf")
    kind: ClassVar[str] = "force"

    def check_many(self, replay: Replay) -> LimitRow:
        """The largest least-effort contact force; a phase whose grasp cannot hold the weight fails."""
        phases = grasp_stability(self.model, replay, self.spec)
        found = tuple(
            Violation(
                self.kind,
                ps.margin,
                self.max_force,
                f"fingers {ps.fingers} cannot hold the object's weight ({self.spec.weight_norm:.3g} N) with contact "
                f"forces within {self.max_force:.3g} N and joint torques within their efforts "
                f"{replay.where(ps.first_failure)}",
                None,
                ps.first_failure,
            )
            for ps in phases
            if ps.margin < 0
        )
        worst = max((ps.max_force for ps in phases), default=0.0)
        return LimitRow(self.kind, worst, self.max_force, found[:1], len(found))


@dataclass(frozen=True)
class ForceClosure(Limit):
    """Force closure: every grasp resists the stated disturbance within the bounds (margin at least ``margin``)."""

    model: ContactModel = field(repr=False, compare=False)
    spec: StabilitySpec = field(repr=False, compare=False, default_factory=StabilitySpec)
    margin: float = 1.0
    kind: ClassVar[str] = "force_closure"

    def check_many(self, replay: Replay) -> LimitRow:
        """The smallest force-closure margin; every phase whose grasp fails is named."""
        phases = grasp_stability(self.model, replay, self.spec)
        found = tuple(
            Violation(
                self.kind,
                ps.margin,
                self.margin,
                f"fingers {ps.fingers} do not hold the object as required (margin {ps.margin:.3f} < 1: weight, "
                f"disturbance, force bound {self.spec.max_force:.3g} N, joint efforts) "
                f"{replay.where(ps.first_failure)}",
                None,
                ps.first_failure,
            )
            for ps in phases
            if not ps.holds
        )
        worst = min((ps.margin for ps in phases), default=np.inf)
        return LimitRow(self.kind, float(worst), self.margin, found, len(found))
