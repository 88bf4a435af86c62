"""The manipulation set-up: a hand, an object and their contact model, built once and shared by plans.

`ManipulationSetup` also owns the fitted stratified systems of its hand (one per
relocation order of the fingers, built on first use) and the checks that depend on the
set-up alone: whether the object comes too near a finger's base along a task
(`ManipulationSetup.check_bases_clear()`), and the limits every plan keeps
(`ManipulationSetup.limits()`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import as_positive
from fingerplan.core.strata import StratifiedSystem
from fingerplan.errors import InvalidInputError, OutOfReachError
from fingerplan.manipulation.fitted import fitted_system
from fingerplan.manipulation.limits import Limits, LimitSettings, StateSettings, build_limits
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.model.contacts import ContactModel, GraspedObject
from fingerplan.model.hand import Hand, load_thesis_hand
from fingerplan.model.named_hands import hand_from_spec
from fingerplan.model.shapes import egg
from fingerplan.model.stability import StabilitySpec, TorqueBounds
from fingerplan.model.surfaces import Surface

__all__ = ["ManipulationSetup"]


class ManipulationSetup:
    """The hand, the object and their contact model (built once, shared by plans).

    Args:
        hand: The hand (default: the thesis hand).
        obj: The object (default: the egg of eq. 4.1).
        contact_tolerance: A fingertip within this distance [m] touches.
        stability: The object's mass, the friction coefficient, gravity in the palm frame,
            the contact force bound and the disturbance every grasp must resist (default
            [`StabilitySpec`][fingerplan.model.stability.StabilitySpec]: 1 kg, mu 0.5, gravity
            along -z, forces up to 5 x the weight, force closure against 0.1 x the weight
            and that force times the object's bounding radius): what every grasp must do,
            in the planners and the verifier alike. Its defaults are filled in
            ([`resolved()`][fingerplan.model.stability.StabilitySpec.resolved]) for this object.
    """

    def __init__(
        self,
        hand: Hand | None = None,
        obj: GraspedObject | None = None,
        contact_tolerance: float = 1e-6,
        stability: StabilitySpec | None = None,
    ):
        self.hand = hand if hand is not None else load_thesis_hand()
        radii = {self.hand.tip_radius(f.index) for f in self.hand.fingers}
        if len(radii) != 1:
            raise InvalidInputError(
                f"the fingertips have different radii {sorted(radii)}: one radius is supported", radii
            )
        obj = obj if obj is not None else GraspedObject(egg())
        # The fingertip centres ride the object's surface offset by the tips' radius.
        self.obj = obj.with_tip_radius(radii.pop())
        self.model = ContactModel(self.hand, self.obj, contact_tolerance)
        self.stability = self.resolve_stability(stability if stability is not None else StabilitySpec())
        self._fitted: dict[tuple[int, ...], StratifiedSystem] = {}
        self._state_limits: Limits | None = None
        self._limits: dict[tuple[float, float], Limits] = {}

    def spec(self, local_paths: bool = False) -> dict[str, Any]:
        """Plain data that rebuilds this set-up (`from_spec()`): hand, object, contact tolerance.

        ``local_paths``: with the hand's mesh folders, for this machine's own use (`Hand.spec()`).
        """
        st = self.stability
        return {
            "hand": self.hand.spec(local_paths),
            "object": self.obj.spec(),
            "contact_tolerance": self.model.contact_tolerance,
            "stability": st.to_dict(),
        }

    @classmethod
    def from_spec(
        cls, spec: Any, package_dirs: Sequence[str | os.PathLike[str]] | None = None, local_paths: bool = False
    ) -> ManipulationSetup:
        """The set-up that `spec()` described.

        The hand's meshes are found as [`hand_from_spec()`][fingerplan.model.named_hands.hand_from_spec] finds them.

        Raises:
            ModelError: the hand's URDF does not match its hash, or the spec is not a hand's.
            InvalidInputError: the spec is malformed, or its object cannot be rebuilt (an
                object made by code alone: pass the set-up yourself).
        """
        if not isinstance(spec, dict) or "hand" not in spec:
            raise InvalidInputError(f"not a set-up spec: {str(spec)[:200]!r}", spec)
        if "object" not in spec or "contact_tolerance" not in spec:
            missing = [k for k in ("hand", "object", "contact_tolerance") if k not in spec]
            raise InvalidInputError(f"not a set-up spec: it lacks {missing}", spec)
        if spec["object"] is None:
            raise InvalidInputError("the plan's object was made by code and cannot be rebuilt; pass its set-up", spec)
        stability = StabilitySpec.from_dict(spec.get("stability") or {})
        hand = hand_from_spec(spec["hand"], package_dirs, local_paths)
        obj = GraspedObject.from_spec(spec["object"])
        return cls(hand, obj, as_positive("contact_tolerance", spec["contact_tolerance"]), stability)

    @property
    def object_radius(self) -> float:
        """The object's bounding radius [m] about its origin (the default disturbance torque's lever)."""
        return self.obj.bounding_radius

    def resolve_stability(self, stability: StabilitySpec) -> StabilitySpec:
        """``stability`` with its defaults filled in for this object.

        Raises:
            InvalidInputError: not a StabilitySpec.
        """
        if not isinstance(stability, StabilitySpec):
            raise InvalidInputError(f"stability must be a StabilitySpec, got {stability!r}", stability)
        return stability.resolved(self.object_radius)

    def torque_bounds(self, q: Any, fingers: Sequence[int], points: Any) -> TorqueBounds:
        """The joint torques of ``fingers`` as maps of their contact forces at ``points`` (palm frame).

        Joints whose URDF effort limit is 0 (unspecified) are not bounded.
        """
        return TorqueBounds.of_hand(self.hand, q, fingers, points, self.stability.gravity)

    def limits(self, settings: LimitSettings) -> Limits:
        """The limits every plan of this set-up keeps, at ``settings`` (the one list; see `Limits`).

        Lengths are the thesis hand's times `length_scale`; the free fingertip's clearance
        and the acceleration limit come from ``settings`` (e.g.
        [`ResolvedSettings`][fingerplan.manipulation.settings.ResolvedSettings]); the force
        limits from the set-up's stability spec.
        """
        key = (float(settings.free_clearance), float(settings.max_acceleration))
        if key not in self._limits:
            self._limits[key] = build_limits(
                self.model, self.stability, self.length_scale, settings, self.sample_resolution
            )
        return self._limits[key]

    def state_limits(self) -> Limits:
        """The limits of a single grasp state (no free fingertip, no time law): what a contact rule checks alone."""
        if self._state_limits is None:
            self._state_limits = self.limits(StateSettings())
        return self._state_limits

    @property
    def sample_resolution(self) -> float:
        """How far [m] a fingertip moves between samples at most (about): 0.02 m x the length scale."""
        return 0.02 * self.length_scale

    @property
    def length_scale(self) -> float:
        """The hand's size against the thesis hand's: mean finger reach (sum of link lengths) / 2 m.

        Lengths that the settings leave to their defaults (lift height, step, clearances,
        contact spacing) and the singularity thresholds are that many times the thesis
        hand's, so a hand with 5 cm links works without retuning.
        """
        return float(np.mean([self.hand.reach(f.index) for f in self.hand.fingers])) / 2.0

    @property
    def finger_indices(self) -> tuple[int, ...]:
        """The fingers' numbers, 1, 2, ..., n."""
        return tuple(f.index for f in self.hand.fingers)

    @property
    def fitted(self) -> StratifiedSystem:
        """The fitted stratified system of this hand, fingers relocated 1, 2, ..., n (built on first use)."""
        return self.fitted_for(self.finger_indices)

    def fitted_for(self, finger_order: Sequence[int]) -> StratifiedSystem:
        """The fitted system whose BSS relocates the fingers in ``finger_order`` (cached)."""
        key = tuple(int(i) for i in finger_order)
        if key not in self._fitted:
            self._fitted[key] = fitted_system(self.hand.num_fingers, key)
        return self._fitted[key]

    @property
    def surface(self) -> Surface:
        """The object's surface."""
        return self.obj.surface

    @property
    def bottom(self) -> str:
        """Name of the bottom stratum (every finger in contact)."""
        return self.fitted.bottom.name

    #: The smallest object a hand is asked to hold: its bounding radius against the hand's
    #: length scale (the thesis hand: 1 m; its egg: 1.5).
    MIN_OBJECT_SCALE = 0.05

    def check_size(self) -> None:
        """Refuse an object far too small for the hand (e.g. a 60 mm part on the thesis' 1 m hand).

        Raises:
            InvalidInputError: the object's bounding radius is below `MIN_OBJECT_SCALE` times
                the hand's length scale; the message says how many times smaller and what to do.
        """
        radius, scale = self.object_radius, self.length_scale
        if radius < self.MIN_OBJECT_SCALE * scale:
            raise InvalidInputError(
                f"the object (bounding radius {radius:.3g} m) is {scale / radius:.0f} times smaller than this hand "
                f"(fingers of {2 * scale:.3g} m reach; objects from {self.MIN_OBJECT_SCALE * scale:.3g} m radius): "
                "scale the object (--scale) or use a hand of its size (--hand, e.g. allegro-right)",
                radius,
            )

    def check_bases_clear(self, task: ObjectTask, ends: Sequence[float]) -> None:
        """Refuse a task whose object comes nearer a finger's base than its link radius, or beyond its reach.

        Checked at the subsegment ends ``ends`` (path parameters) and their midpoints. A
        fingertip touches with its centre a tip radius off the surface, so an object whose
        nearest point is farther from a finger's base than its reach plus that radius
        cannot be touched by the finger at all (e.g. the egg raised to 3 m).

        A base inside (or against) the object leaves no joint angles with the links clear,
        whatever the contacts: e.g. a half turn about (1, 1, 1) with the egg centred at the
        palm origin puts finger 1's base 0.15 m inside it.

        Raises:
            OutOfReachError: names the finger, the path parameter, the distance and the limit.
        """
        samples = [(0, ends[0])] + [(k, s) for k in range(1, len(ends)) for s in ((ends[k - 1] + ends[k]) / 2, ends[k])]
        for f in self.hand.fingers:
            radius = self.model.link_radius(f.index)
            base = f.base.translation
            reach = self.hand.reach(f.index) + self.hand.tip_radius(f.index)
            for k, s in samples:
                pose = pin.SE3(task.rotation_at(s), task.position_at(s))
                d, _ = self.obj.coal_distance(base, pose)
                if d > reach:
                    where = ", ".join(f"{c:.3g}" for c in pose.translation)
                    raise OutOfReachError(
                        f.index,
                        k,
                        f"the object at ({where}) m is out of the finger's reach: at s = {s:.4g} of the task its "
                        f"nearest point is {d:.3f} m from the finger's base, and the finger reaches {reach:.3f} m "
                        "(links and fingertip); move the object nearer the hand",
                    )
                if d < radius:
                    raise OutOfReachError(
                        f.index,
                        k,
                        f"at s = {s:.4g} of the task the object is {d:.3f} m from the finger's base (its links are "
                        f"{radius} m thick): no grasp exists there; move the object away from the base (e.g. raise it)",
                    )
