r"""The multi-fingered hand on Pinocchio: fingertip kinematics, Jacobians and limits.

`Hand` loads a URDF (its text, or a path with the package directories its meshes
live in) whose fingers are serial chains of three or more revolute joints ending in a
named fingertip frame (``f1_tip`` .. ``f4_tip`` for the thesis hand, which
`load_thesis_hand()` loads from the package data). It gives, for every finger, the
fingertip position in the palm frame, the 3 x n linear Jacobian
$\partial p_i / \partial q_i$ (Pinocchio's ``LOCAL_WORLD_ALIGNED`` rows), inverse
kinematics (damped Newton within the joint limits, warm-started or from several seeds;
for a finger with more than three joints the spare motion keeps the joints near the
middle of their limits: [`fingerplan.model.ik`][fingerplan.model.ik]), and joint-limit
and singularity measures.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_names, as_nonnegative, as_positive, as_vector
from fingerplan.errors import InvalidInputError, JointLimitError, ModelError
from fingerplan.model import ik
from fingerplan.model._description import Description, check_confined, is_revolute, read_description, shipped_urdf
from fingerplan.model.chains import FingerChains
from fingerplan.model.ik import IKResult
from fingerplan.model.thesis_finger import thesis_finger_ik

__all__ = ["Finger", "Hand", "IKSeed", "load_thesis_hand", "thesis_hand_urdf"]

#: A hand's own first guess of the IK: ``(finger, target) -> q_finger``, None for a target out of reach.
IKSeed = Callable[["Finger", FloatArray], "FloatArray | None"]

THESIS_TIP_FRAMES = ("f1_tip", "f2_tip", "f3_tip", "f4_tip")
THESIS_QUADRANTS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # (sign x, sign y) of fingers 1..4' quadrants


def thesis_hand_urdf() -> str:
    """The URDF text of the thesis' four-finger hand (package data)."""
    return shipped_urdf("fingerplan_hand.urdf")


@dataclass(frozen=True)
class Finger:
    """One finger of a `Hand`.

    Attributes:
        index: 1-based finger number.
        tip_frame: Name of the fingertip frame.
        joint_names: The joint names, base to tip (three or more).
        q_indices: Positions of these joints in the hand's configuration vector.
        lower: Lower joint limits [rad].
        upper: Upper joint limits [rad].
        base: Placement of the first joint in the palm frame.
        quadrant: Signs (x, y) of the palm quadrant the finger owns, or None.
        effort: Joint torque limits [N m] (the URDF's ``effort``).
        velocity: Joint speed limits [rad/s] (the URDF's ``velocity``).
    """

    index: int
    tip_frame: str
    joint_names: tuple[str, ...]
    q_indices: tuple[int, ...]
    lower: FloatArray
    upper: FloatArray
    base: pin.SE3
    quadrant: tuple[int, int] | None
    effort: FloatArray
    velocity: FloatArray

    @property
    def num_joints(self) -> int:
        """Number of joints of the finger."""
        return len(self.q_indices)


class Hand:
    """A hand of serial fingers (three or more revolute joints each) on a fixed palm, modelled by Pinocchio.

    Args:
        urdf: The hand's description, URDF or MJCF: its text, or a ``.urdf`` or ``.xml`` file's
            path (an MJCF's collision geoms, joint ranges and actuator force ranges count).
        tip_frames: Names of the fingertip frames, one per finger, in finger order.
        quadrants: Optional palm quadrant signs per finger (the thesis hand's rule).
        singular_threshold: Smallest singular value below which a Jacobian counts as singular.
        package_dirs: Folders ``package://`` meshes are found in (default: the file's folder and parents).
        ik_seed: A hand-specific first guess for the inverse kinematics (e.g. a closed
            form); the numerical solver refines it and falls back to its own seeds.

    Raises:
        InvalidInputError: no fingertip frames, or a threshold that is no finite number >= 0.
        ModelError: the description cannot be read or parsed, lacks a fingertip frame, or a
            finger is not a chain of three or more revolute joints of its own.
    """

    def __init__(
        self,
        urdf: str | os.PathLike[str] | Description,
        tip_frames: Sequence[str],
        quadrants: Sequence[tuple[int, int]] | None = None,
        singular_threshold: float = 1e-6,
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        ik_seed: IKSeed | None = None,
    ) -> None:
        tip_frames, threshold = (
            as_names("tip_frames", tip_frames),
            as_nonnegative("singular_threshold", singular_threshold),
        )
        described = read_description(urdf, package_dirs)
        self.model, self.collision_model, self.visual_model = described.model, described.collision, described.visual
        self.urdf, self.format, self.urdf_path = described.text, described.format, described.path
        self.package_dirs = described.package_dirs
        self.name: str | None = None  #: The named hand this is (`fingerplan.model.named_hands`), or None.
        self.tip_frames = tuple(str(t) for t in tip_frames)
        self.quadrants = None if quadrants is None else tuple(tuple(int(c) for c in qd) for qd in quadrants)
        self.data = self.model.createData()
        self.singular_threshold = threshold
        self._ik_seed = ik_seed
        if quadrants is not None and len(quadrants) != len(tip_frames):
            raise ModelError(f"{len(quadrants)} quadrants given for {len(tip_frames)} fingers")
        frames = [f.name for f in self.model.frames]
        fingers = []
        used: set[int] = set()
        for k, name in enumerate(tip_frames):
            if not self.model.existFrame(name):
                raise ModelError(f"the URDF has no fingertip frame {name!r}; frames are {frames}")
            fid = self.model.getFrameId(name)
            chain = []
            jid = self.model.frames[fid].parentJoint
            while jid > 0:
                chain.append(jid)
                jid = self.model.parents[jid]
            chain.reverse()
            if len(chain) < 3:
                raise ModelError(f"finger {k + 1} ({name!r}) has {len(chain)} joints, at least 3 needed")
            if used & set(chain):
                raise ModelError(f"finger {k + 1} ({name!r}) shares joints with another finger")
            used |= set(chain)
            for j in chain:
                if not is_revolute(self.model, j):
                    raise ModelError(f"joint {self.model.names[j]!r} of finger {k + 1} is not a revolute joint")
            idx = tuple(self.model.joints[j].idx_q for j in chain)
            base = self._placement_in_palm(chain[0])
            fingers.append(
                Finger(
                    k + 1,
                    name,
                    tuple(self.model.names[j] for j in chain),
                    idx,
                    self.model.lowerPositionLimit[list(idx)].copy(),
                    self.model.upperPositionLimit[list(idx)].copy(),
                    pin.SE3(base),
                    (quadrants[k][0], quadrants[k][1]) if quadrants is not None else None,
                    self.model.effortLimit[list(idx)].copy(),
                    self.model.velocityLimit[list(idx)].copy(),
                )
            )
        self.fingers: tuple[Finger, ...] = tuple(fingers)
        self._tip_ids = [self.model.getFrameId(n) for n in tip_frames]
        self._reach = [self._chain_length(f) for f in self.fingers]
        self._cols = [list(f.q_indices) for f in self.fingers]
        self._chains = FingerChains.of_model(self.model, self._tip_ids, self._cols)

    def reach(self, i: int) -> float:
        """Finger ``i``'s reach [m] from its first joint at most: the sum of its link lengths."""
        return self._reach[self.finger(i).index - 1]

    def tip_geometry_ids(self, i: int) -> list[int]:
        """Collision geometries of finger ``i``'s fingertip: those attached to its tip frame."""
        fid = self._tip_ids[self.finger(i).index - 1]
        return [k for k, g in enumerate(self.collision_model.geometryObjects) if g.parentFrame == fid]

    def tip_radius(self, i: int) -> float:
        """Radius [m] of finger ``i``'s fingertip sphere (a sphere centred on its tip frame), 0 for a point.

        Raises:
            ModelError: the tip frame carries a collision shape that is not a sphere centred on it.
        """
        fid = self._tip_ids[self.finger(i).index - 1]
        frame = self.model.frames[fid]
        radii = []
        for k in self.tip_geometry_ids(i):
            g = self.collision_model.geometryObjects[k]
            centred = np.allclose(g.placement.translation, frame.placement.translation, atol=1e-9)
            if type(g.geometry).__name__ != "Sphere" or not centred:
                raise ModelError(f"finger {i}'s tip {frame.name!r} carries {g.name!r}, not a sphere centred on it")
            radii.append(float(g.geometry.radius))
        return max(radii, default=0.0)

    @property
    def urdf_sha256(self) -> str:
        """SHA-256 of the description's text (what a plan file checks its stored hand against)."""
        return hashlib.sha256(self.urdf.encode("utf-8")).hexdigest()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joint each entry of the configuration holds: Pinocchio's tree order, not always per finger."""
        names = [""] * self.nq
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            for k in range(joint.nq):
                names[joint.idx_q + k] = self.model.names[j] if joint.nq == 1 else f"{self.model.names[j]}[{k}]"
        return tuple(names)

    def spec(self, local_paths: bool = False) -> dict[str, Any]:
        """Plain data that rebuilds this hand (`from_spec()`): its description, hash, tips, name; no local path.

        ``local_paths`` adds the folders its meshes were found in, for this machine's own use
        (a sweep's workers); plan files never carry them.
        """
        folders = {"package_dirs": list(self.package_dirs)} if local_paths else {}
        return folders | {
            "format": self.format,
            "urdf": self.urdf,
            "urdf_sha256": self.urdf_sha256,
            "urdf_path": None if self.urdf_path is None else os.path.basename(self.urdf_path),
            "named": self.name,
            "tip_frames": list(self.tip_frames),
            "quadrants": None if self.quadrants is None else [list(q) for q in self.quadrants],
            "singular_threshold": self.singular_threshold,
        }

    @classmethod
    def from_spec(cls, spec: Any, package_dirs: Sequence[str | os.PathLike[str]] | None = None) -> Hand:
        """The hand that `spec()` described (the thesis hand gets its closed-form IK seed back).

        Its meshes are looked for in ``package_dirs`` only (not in folders an older spec stored;
        [`hand_from_spec()`][fingerplan.model.named_hands.hand_from_spec] finds a named hand's).

        Raises:
            ModelError: not a hand's spec, a text that does not match its hash, meshes not found.
        """
        try:
            text, digest, tips = spec["urdf"], spec["urdf_sha256"], spec["tip_frames"]
        except (KeyError, TypeError) as exc:
            raise ModelError(f"not a hand spec (needs urdf, urdf_sha256, tip_frames): {exc!r}") from exc
        if not isinstance(text, str) or hashlib.sha256(text.encode("utf-8")).hexdigest() != digest:
            raise ModelError("the stored hand's description does not match its SHA-256: it was changed after export")
        check_confined(text, package_dirs or ())
        quadrants = spec.get("quadrants")
        options: dict[str, Any] = {"singular_threshold": spec.get("singular_threshold", 1e-6)}
        options["package_dirs"] = [str(d) for d in package_dirs or ()]
        if text == thesis_hand_urdf() and list(tips) == list(THESIS_TIP_FRAMES):
            options["ik_seed"] = _thesis_seed
        return cls(text, list(tips), None if quadrants is None else [tuple(q) for q in quadrants], **options)

    def _chain_length(self, f: Finger) -> float:
        """An upper bound [m] of finger ``f``'s reach from its first joint: the sum of its link lengths."""
        ids = [self.model.getJointId(n) for n in f.joint_names]
        tip = self.model.frames[self._tip_ids[f.index - 1]]
        lengths = [float(np.linalg.norm(self.model.jointPlacements[j].translation)) for j in ids[1:]]
        return float(sum(lengths) + np.linalg.norm(tip.placement.translation))

    def _placement_in_palm(self, joint_id: int) -> pin.SE3:
        """Placement of a joint frame in the palm frame at q = 0 (fixed joints included)."""
        placement = pin.SE3.Identity()
        jid = joint_id
        while jid > 0:
            placement = self.model.jointPlacements[jid] * placement
            jid = self.model.parents[jid]
        return placement

    @property
    def nq(self) -> int:
        """Size of the hand's configuration vector."""
        return int(self.model.nq)

    @property
    def num_fingers(self) -> int:
        """Number of fingers."""
        return len(self.fingers)

    def finger(self, i: int) -> Finger:
        """Finger ``i`` (1-based)."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 1 <= i <= self.num_fingers:
            raise InvalidInputError(f"finger must be an integer in 1..{self.num_fingers}, got {i!r}", i)
        return self.fingers[int(i) - 1]

    # -- configuration helpers ---------------------------------------------------------
    def check_q(self, q: Any) -> FloatArray:
        """Validate a full configuration (finite, right size)."""
        return as_vector("q", q, self.nq)

    def finger_q(self, q: FloatArray, i: int) -> FloatArray:
        """The joint angles of finger ``i`` inside ``q``."""
        return np.asarray(q)[list(self.finger(i).q_indices)].copy()

    def set_finger_q(self, q: FloatArray, i: int, qi: Any) -> FloatArray:
        """A copy of ``q`` with finger ``i``'s joints set to ``qi``."""
        out = self.check_q(q).copy()
        f = self.finger(i)
        out[list(f.q_indices)] = as_vector("qi", qi, f.num_joints)
        return out

    def neutral(self) -> FloatArray:
        """The configuration with every joint at the middle of its limits."""
        return 0.5 * (self.model.lowerPositionLimit + self.model.upperPositionLimit)

    # -- kinematics --------------------------------------------------------------------
    def fingertip_positions(self, q: Any) -> FloatArray:
        """All fingertip positions [m] in the palm frame, shape ``(num_fingers, 3)``."""
        qv = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, qv)
        return np.array([self.data.oMf[f].translation for f in self._tip_ids])

    def fingertips_and_jacobians(self, q: Any) -> tuple[FloatArray, list[FloatArray]]:
        """All fingertip positions ``(num_fingers, 3)`` and each finger's 3 x n Jacobian, from one FK pass."""
        qv = self.check_q(q)
        pin.computeJointJacobians(self.model, self.data, qv)
        pin.updateFramePlacements(self.model, self.data)
        tips = np.array([self.data.oMf[f].translation for f in self._tip_ids])
        jacs = [
            pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
            for fid, cols in zip(self._tip_ids, self._cols)
        ]
        return tips, jacs

    def tip_frame_kinematics(self, q: Any) -> tuple[FloatArray, FloatArray, list[FloatArray]]:
        """Every fingertip frame at ``q``: origins ``(F, 3)``, rotations ``(F, 3, 3)`` and 6 x n Jacobians.

        The Jacobians are Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobians of each tip
        frame with respect to its finger's joints: linear rows (the origin's velocity) over
        angular rows (the distal link's angular velocity), palm axes. From one FK pass.
        """
        qv = self.check_q(q)
        pin.computeJointJacobians(self.model, self.data, qv)
        pin.updateFramePlacements(self.model, self.data)
        tips = np.array([self.data.oMf[f].translation for f in self._tip_ids])
        rotations = np.array([self.data.oMf[f].rotation for f in self._tip_ids])
        jacs = [
            pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[:, cols].copy()
            for fid, cols in zip(self._tip_ids, self._cols)
        ]
        return tips, rotations, jacs

    def fingertips_and_jacobians_many(self, q: FloatArray) -> tuple[FloatArray, list[FloatArray]] | None:
        """`fingertips_and_jacobians()` at many configurations ``(N, nq)``: ``(N, F, 3)`` and ``(N, 3, n)`` each.

        Batched numpy kinematics of the fingers' chains
        ([`FingerChains`][fingerplan.model.chains.FingerChains]); None for a hand with a joint
        they do not cover (then call `fingertips_and_jacobians()` per configuration).
        """
        if self._chains is None:
            return None
        return self._chains.tips_and_jacobians(np.asarray(q, dtype=float))

    def _tip_and_jacobian(self, qv: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        fid = self._tip_ids[i - 1]
        jac = pin.computeFrameJacobian(self.model, self.data, qv, fid, pin.LOCAL_WORLD_ALIGNED)
        return self.data.oMf[fid].translation.copy(), jac[:3, self._cols[i - 1]]

    def fingertip_position(self, q: Any, i: int) -> FloatArray:
        """Fingertip ``i`` [m] in the palm frame."""
        self.finger(i)
        return self._tip_and_jacobian(self.check_q(q), i)[0]

    def fingertip_jacobian(self, q: Any, i: int) -> FloatArray:
        """The 3 x n linear Jacobian of fingertip ``i`` w.r.t. its own joints (palm axes)."""
        self.finger(i)
        return self._tip_and_jacobian(self.check_q(q), i)[1]

    def contact_jacobian(self, q: Any, i: int, point: Any) -> FloatArray:
        """The 3 x n Jacobian of the point of finger ``i``'s distal link at ``point`` [m] (palm frame).

        A contact force ``f`` there needs the joint torques ``J^T f`` (plus
        `gravity_torques()`); at the fingertip frame's origin it is
        `fingertip_jacobian()`.
        """
        f = self.finger(i)
        qv = self.check_q(q)
        fid = self._tip_ids[f.index - 1]
        jac = pin.computeFrameJacobian(self.model, self.data, qv, fid, pin.LOCAL_WORLD_ALIGNED)[:, list(f.q_indices)]
        arm = as_vector("point", point, 3) - self.data.oMf[fid].translation
        return jac[:3] - pin.skew(arm) @ jac[3:]

    def gravity_torques(self, q: Any, gravity: Any = (0.0, 0.0, -9.81)) -> FloatArray:
        """The joint torques [N m] that hold the hand's own links still under ``gravity`` (palm frame).

        Zero for a URDF without inertias (the thesis hand).
        """
        self.model.gravity.linear = as_vector("gravity", gravity, 3)
        return np.asarray(pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)), dtype=float).copy()

    def sigma_min(self, q: Any, i: int) -> float:
        """Smallest singular value of finger ``i``'s Jacobian (0 at a singularity)."""
        return float(np.linalg.svd(self.fingertip_jacobian(q, i), compute_uv=False)[-1])

    def joint_limit_margin(self, q: Any, i: int | None = None) -> float:
        """Smallest distance [rad] of a joint (of finger ``i``, or all) to its limits."""
        qv = self.check_q(q)
        idx = list(self.finger(i).q_indices) if i is not None else list(range(self.nq))
        lo, hi = self.model.lowerPositionLimit[idx], self.model.upperPositionLimit[idx]
        return float(np.min(np.minimum(qv[idx] - lo, hi - qv[idx])))

    def check_limits(self, q: Any, i: int | None = None) -> None:
        """Raise `JointLimitError` if a joint (of finger ``i``, or any) is out of limits."""
        qv = self.check_q(q)
        for f in [self.finger(i)] if i is not None else self.fingers:
            for name, k, lo, hi in zip(f.joint_names, f.q_indices, f.lower, f.upper):
                if not lo - 1e-12 <= qv[k] <= hi + 1e-12:
                    raise JointLimitError(f.index, name, float(qv[k]), float(lo), float(hi))

    def quadrant_of(self, point: Any) -> int | None:
        """The finger that owns the palm quadrant of ``point`` (None on an axis)."""
        owner = int(self.quadrants_of(as_vector("point", point, 3)[None])[0])
        return owner or None

    def quadrants_of(self, points: FloatArray) -> np.ndarray:
        """`quadrant_of()` for points ``(N, 3)``: the owning fingers, 0 where none."""
        owner = np.zeros(len(points), dtype=int)
        for f in reversed(self.fingers):  # the first finger whose quadrant holds the point
            if f.quadrant is not None:
                owner[(points[:, 0] * f.quadrant[0] > 0) & (points[:, 1] * f.quadrant[1] > 0)] = f.index
        return owner

    # -- inverse kinematics ([`fingerplan.model.ik`][fingerplan.model.ik]) ---------------
    def inverse_kinematics(
        self,
        i: int,
        target: Any,
        q_init: Any | None = None,
        tol: float = 1e-13,
        max_iter: int = 200,
        check_limits: bool = True,
    ) -> IKResult:
        r"""Joint angles that put fingertip ``i`` at ``target`` (palm frame).

        Damped Newton on Pinocchio's forward kinematics, each iterate kept within the
        joint limits: $\Delta q = J^T (J J^T + \lambda^2 I)^{-1} r$ ($\lambda$
        grows near singularities), plus, for a finger with more than three joints, a step
        toward the middle of the limits in the Jacobian's null space. Started from
        ``q_init`` (a warm start) or, without one, from the hand's own seed (the thesis
        hand: its closed form), the middle of the limits and a grid around it, until one
        converges (the grid screened all at once first: `fingerplan.model.ik`).

        Raises:
            UnreachableError: no start converges (out of reach).
            SingularConfigurationError: the answer is at a singular configuration.
            JointLimitError: with ``check_limits``, the answer is outside the limits
                (only possible from a ``q_init`` outside them).
        """
        return ik.inverse_kinematics(self, i, target, q_init, tol, max_iter, check_limits)

    def inverse_kinematics_many(
        self, i: int, targets: Any, q_init: Any, tol: float = 1e-13, max_iter: int = 60
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Warm-started IK of finger ``i`` for many targets ``(M, 3)`` at once, every one from ``q_init``.

        The warm start of `inverse_kinematics()` (damped Newton, steps of at most 0.5 rad)
        on the batched kinematics, all targets together. Returns the joints ``(M, n)``,
        whether each converged (within ``tol``, its Jacobian's smallest singular value at
        least ``singular_threshold``; joint limits are not checked) and those singular
        values; None for a hand the batched kinematics do not cover.
        """
        return ik.inverse_kinematics_many(self, i, targets, q_init, tol, max_iter)


def _thesis_seed(f: Finger, target: FloatArray) -> FloatArray | None:
    """The thesis finger's closed form (elbow down) as the IK's first guess."""
    return thesis_finger_ik(f.base, target, f.lower, f.upper, "down")


#: The thesis hand's fingertip sphere and link capsule radii [m] in the shipped URDF.
THESIS_TIP_RADIUS, THESIS_LINK_RADIUS = 0.03, 0.02


def load_thesis_hand(
    singular_threshold: float = 1e-6, urdf: str | None = None, tip_radius: float | None = None
) -> Hand:
    """The thesis' four-finger hand from the shipped URDF (elbow-down joint limits).

    Its inverse kinematics starts from the thesis finger's closed form
    ([`fingerplan.model.thesis_finger`][fingerplan.model.thesis_finger]). ``urdf`` is a variant of the shipped text
    (`thesis_hand_urdf()`) with the same joints and frames, e.g. other collision
    shapes; the closed form assumes the thesis' kinematics. ``tip_radius`` [m] replaces
    the fingertip spheres' 0.03 m; the link capsules then get at most 0.8 of it (their
    0.02 m otherwise), so that each distal capsule still ends inside its fingertip sphere.

    Raises:
        InvalidInputError: a ``tip_radius`` that is not a positive number, or one given
            with a ``urdf`` of its own.
    """
    text = thesis_hand_urdf() if urdf is None else urdf
    if tip_radius is not None:
        if urdf is not None:
            raise InvalidInputError("give tip_radius or a URDF of your own, not both", tip_radius)
        if isinstance(tip_radius, (bool, str)):
            raise InvalidInputError(f"tip_radius must be a positive number [m], got {tip_radius!r}", tip_radius)
        radius = as_positive("tip_radius [m]", tip_radius)
        link = min(THESIS_LINK_RADIUS, 0.8 * radius)
        text = text.replace(f'<sphere radius="{THESIS_TIP_RADIUS}"/>', f'<sphere radius="{radius!r}"/>')
        text = text.replace(f'<cylinder radius="{THESIS_LINK_RADIUS}"', f'<cylinder radius="{link!r}"')
    return Hand(text, THESIS_TIP_FRAMES, THESIS_QUADRANTS, singular_threshold, ik_seed=_thesis_seed)
