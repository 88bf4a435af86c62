r"""The multi-fingered hand on Pinocchio: fingertip kinematics, Jacobians and IK.

:class:`Hand` loads a URDF whose fingers are serial chains of three revolute joints ending
in a named fingertip frame (``f1_tip`` .. ``f4_tip`` for the thesis hand, which
:func:`load_thesis_hand` loads from the package data). It gives, for every finger, the
fingertip position in the palm frame, the 3x3 linear Jacobian
:math:`\partial p_i / \partial q_i` (Pinocchio's ``LOCAL_WORLD_ALIGNED`` rows), inverse
kinematics by Newton's method (warm start, explicit elbow branch, reachability), and
joint-limit and singularity measures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_vector
from fingerplan.errors import (
    InvalidInputError,
    JointLimitError,
    ModelError,
    SingularConfigurationError,
    UnreachableError,
)

__all__ = ["Branch", "Finger", "Hand", "IKResult", "load_thesis_hand", "thesis_hand_urdf"]

Branch = Literal["down", "up"]

THESIS_TIP_FRAMES = ("f1_tip", "f2_tip", "f3_tip", "f4_tip")
# Quadrant signs (sign x, sign y) owned by fingers 1..4 of the thesis hand.
THESIS_QUADRANTS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def thesis_hand_urdf() -> str:
    """The URDF text of the thesis' four-finger hand (package data)."""
    return resources.files("fingerplan.robots").joinpath("fingerplan_hand.urdf").read_text()


@dataclass(frozen=True)
class Finger:
    """One finger of a :class:`Hand`.

    Attributes:
        index: 1-based finger number.
        tip_frame: Name of the fingertip frame.
        joint_names: The three joint names, base to tip.
        q_indices: Positions of these joints in the hand's configuration vector.
        lower: Lower joint limits [rad].
        upper: Upper joint limits [rad].
        base: Placement of the first joint in the palm frame.
        quadrant: Signs (x, y) of the palm quadrant the finger owns, or None.
    """

    index: int
    tip_frame: str
    joint_names: tuple[str, str, str]
    q_indices: tuple[int, int, int]
    lower: FloatArray
    upper: FloatArray
    base: pin.SE3
    quadrant: tuple[int, int] | None


@dataclass(frozen=True)
class IKResult:
    """Result of :meth:`Hand.inverse_kinematics`.

    Attributes:
        q: The finger's joint angles [rad].
        residual: Fingertip position error [m].
        iterations: Newton iterations used.
        sigma_min: Smallest singular value of the Jacobian at ``q``.
    """

    q: FloatArray
    residual: float
    iterations: int
    sigma_min: float


class Hand:
    """A hand of three-joint fingers on a fixed palm, modelled by Pinocchio.

    Args:
        urdf: The URDF text (not a path).
        tip_frames: Names of the fingertip frames, one per finger, in finger order.
        quadrants: Optional palm quadrant signs per finger.
        singular_threshold: Smallest singular value below which a Jacobian counts as
            singular.

    Raises:
        ModelError: the URDF cannot be parsed, lacks a fingertip frame, or a finger is
            not a chain of exactly three revolute joints of its own.
    """

    def __init__(
        self,
        urdf: str,
        tip_frames: Sequence[str],
        quadrants: Sequence[tuple[int, int]] | None = None,
        singular_threshold: float = 1e-6,
    ) -> None:
        if not isinstance(urdf, str) or "<robot" not in urdf:
            raise ModelError("urdf must be the text of a URDF file with a <robot> element")
        try:
            self.model = pin.buildModelFromXML(urdf)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio could not parse the URDF: {exc}") from exc
        try:
            self.collision_model = pin.buildGeomFromUrdfString(self.model, urdf, pin.GeometryType.COLLISION)
            self.visual_model = pin.buildGeomFromUrdfString(self.model, urdf, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio could not build the geometry of the URDF: {exc}") from exc
        self.urdf = urdf
        self.data = self.model.createData()
        self.singular_threshold = singular_threshold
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
            if len(chain) != 3:
                raise ModelError(f"finger {k + 1} ({name!r}) has {len(chain)} joints, expected 3")
            if used & set(chain):
                raise ModelError(f"finger {k + 1} ({name!r}) shares joints with another finger")
            used |= set(chain)
            for j in chain:
                if self.model.joints[j].nq != 1 or not self.model.joints[j].shortname().startswith("JointModelR"):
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
                    tuple(quadrants[k]) if quadrants is not None else None,  # type: ignore[arg-type]
                )
            )
        self.fingers: tuple[Finger, ...] = tuple(fingers)
        self._tip_ids = [self.model.getFrameId(n) for n in tip_frames]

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
        """The three joint angles of finger ``i`` inside ``q``."""
        return np.asarray(q)[list(self.finger(i).q_indices)].copy()

    def set_finger_q(self, q: FloatArray, i: int, qi: Any) -> FloatArray:
        """A copy of ``q`` with finger ``i``'s joints set to ``qi``."""
        out = self.check_q(q).copy()
        out[list(self.finger(i).q_indices)] = as_vector("qi", qi, 3)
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

    def _tip_and_jacobian(self, qv: FloatArray, i: int) -> tuple[FloatArray, FloatArray]:
        fid = self._tip_ids[i - 1]
        jac = pin.computeFrameJacobian(self.model, self.data, qv, fid, pin.LOCAL_WORLD_ALIGNED)
        cols = list(self.fingers[i - 1].q_indices)
        return self.data.oMf[fid].translation.copy(), jac[:3, cols].copy()

    def fingertip_position(self, q: Any, i: int) -> FloatArray:
        """Fingertip ``i`` [m] in the palm frame."""
        self.finger(i)
        return self._tip_and_jacobian(self.check_q(q), i)[0]

    def fingertip_jacobian(self, q: Any, i: int) -> FloatArray:
        """The 3x3 linear Jacobian of fingertip ``i`` w.r.t. its own joints (palm axes)."""
        self.finger(i)
        return self._tip_and_jacobian(self.check_q(q), i)[1]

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
        """Raise :class:`JointLimitError` if a joint (of finger ``i``, or any) is out of limits."""
        qv = self.check_q(q)
        for f in [self.finger(i)] if i is not None else self.fingers:
            for name, k, lo, hi in zip(f.joint_names, f.q_indices, f.lower, f.upper):
                if not lo - 1e-12 <= qv[k] <= hi + 1e-12:
                    raise JointLimitError(f.index, name, float(qv[k]), float(lo), float(hi))

    def quadrant_of(self, point: Any) -> int | None:
        """The finger that owns the palm quadrant of ``point`` (None on an axis)."""
        p = as_vector("point", point, 3)
        for f in self.fingers:
            if f.quadrant is not None and p[0] * f.quadrant[0] > 0 and p[1] * f.quadrant[1] > 0:
                return f.index
        return None

    # -- inverse kinematics ------------------------------------------------------------
    def analytic_seed(self, i: int, target: Any, branch: Branch = "down") -> FloatArray | None:
        r"""Closed-form IK of the thesis finger (None if the target is out of its reach).

        In the finger's base frame the tip is :math:`(\rho \cos q_1, \rho \sin q_1, h)`
        with :math:`\rho = \sin q_2 + \sin(q_2 - q_3)`, :math:`h = \cos q_2 + \cos(q_2 -
        q_3)`: :math:`\cos q_3 = (\rho^2 + h^2 - 2)/2`, :math:`q_2 = \mathrm{atan2}(\rho,
        h) + q_3/2`. ``branch="down"`` takes :math:`q_3 > 0` (middle joint below the line
        from base to tip), ``"up"`` takes :math:`q_3 < 0`.
        """
        f = self.finger(i)
        p = f.base.actInv(as_vector("target", target, 3))
        rho, h = math.hypot(p[0], p[1]), p[2]
        c3 = (rho * rho + h * h - 2.0) / 2.0
        if not -1.0 <= c3 <= 1.0:
            return None
        q3 = math.acos(c3) * (1.0 if branch == "down" else -1.0)
        # Two yaw representations, (q1, rho) and (q1 + pi, -rho), each angle up to 2 pi:
        # take one within the limits.
        two_pi = 2.0 * math.pi
        candidates = [
            np.array(
                [math.atan2(s * p[1], s * p[0]) + two_pi * k1, math.atan2(s * rho, h) + q3 / 2.0 + two_pi * k2, q3]
            )
            for s in (1.0, -1.0)
            for k1 in (0, -1, 1)
            for k2 in (0, -1, 1)
        ]
        for cand in candidates:
            if np.all(cand >= f.lower - 1e-12) and np.all(cand <= f.upper + 1e-12):
                return cand
        return candidates[0]

    def analytic_ik_path(self, i: int, targets: Any, q_start: Any, branch: Branch = "down") -> FloatArray | None:
        """Closed-form IK of the thesis finger along a sequence of targets, continuous from ``q_start``.

        The formula of :meth:`analytic_seed`, vectorised over the targets; of the two yaw
        representations the one nearest ``q_start`` is kept, and the angles are unwrapped
        along the sequence. Returns None if a target is out of reach. The caller must
        check the answer with the forward kinematics (the formula assumes the thesis
        finger's geometry).
        """
        f = self.finger(i)
        pts = np.asarray(targets, dtype=float)
        rot, trans = f.base.rotation, f.base.translation
        local = (pts - trans) @ rot  # base frame
        rho = np.hypot(local[:, 0], local[:, 1])
        h = local[:, 2]
        c3 = (rho * rho + h * h - 2.0) / 2.0
        if np.any(np.abs(c3) > 1.0):
            return None
        q3 = np.arccos(c3) * (1.0 if branch == "down" else -1.0)
        ref = as_vector("q_start", q_start, 3)
        best: tuple[float, FloatArray] = (np.inf, np.empty((0, 3)))
        for s in (1.0, -1.0):
            q = np.column_stack([np.arctan2(s * local[:, 1], s * local[:, 0]), np.arctan2(s * rho, h) + q3 / 2.0, q3])
            for k in (0, 1):
                shift = ref[k] - q[0, k]
                q[:, k] += 2.0 * np.pi * np.round(shift / (2.0 * np.pi))
                q[:, k] = np.unwrap(q[:, k])
            gap = float(np.max(np.abs(q[0] - ref)))
            if gap < best[0]:
                best = (gap, q)
        return best[1]

    def inverse_kinematics(
        self,
        i: int,
        target: Any,
        q_init: Any | None = None,
        branch: Branch | None = "down",
        tol: float = 1e-13,
        max_iter: int = 50,
        check_limits: bool = True,
    ) -> IKResult:
        """Joint angles that put fingertip ``i`` at ``target`` (palm frame).

        Newton's method on Pinocchio's forward kinematics with the 3x3 Jacobian, started
        from ``q_init`` (a warm start, three angles) or, without one, from the closed-form
        solution of the thesis finger in the given ``branch`` (or the middle of the joint
        limits when that does not apply).

        Raises:
            UnreachableError: Newton does not reach the target (out of reach).
            SingularConfigurationError: the answer is at a singular configuration.
            JointLimitError: with ``check_limits``, the answer is outside the limits.
        """
        f = self.finger(i)
        p_target = as_vector("target", target, 3)
        if branch not in ("down", "up", None):
            raise InvalidInputError(f"branch must be 'down', 'up' or None, got {branch!r}", branch)
        if q_init is not None:
            qi = as_vector("q_init", q_init, 3)
        else:
            seed = self.analytic_seed(i, p_target, branch or "down")
            if seed is None:
                reach = float(np.linalg.norm(f.base.actInv(p_target)))
                raise UnreachableError(
                    f"target at {reach:.4f} m from the base, beyond reach", i, p_target.tolist(), reach
                )
            qi = seed
        q = self.neutral()
        q[list(f.q_indices)] = qi
        err = np.inf
        it = 0
        for it in range(max_iter + 1):
            p, jac = self._tip_and_jacobian(q, i)
            r = p_target - p
            err = float(np.linalg.norm(r))
            if err <= tol:
                break
            if it == max_iter:
                break
            dq, *_ = np.linalg.lstsq(jac, r, rcond=None)
            step = float(np.linalg.norm(dq))
            if step > 0.5:
                dq *= 0.5 / step
            q[list(f.q_indices)] += dq
        if err > max(tol, 1e-10):
            raise UnreachableError("inverse kinematics did not converge", i, p_target.tolist(), err)
        qf = q[list(f.q_indices)].copy()
        smin = float(np.linalg.svd(self._tip_and_jacobian(q, i)[1], compute_uv=False)[-1])
        if smin < self.singular_threshold:
            raise SingularConfigurationError(i, qf.tolist(), smin, self.singular_threshold)
        if check_limits:
            self.check_limits(q, i)
        return IKResult(qf, err, it, smin)


def load_thesis_hand(singular_threshold: float = 1e-6) -> Hand:
    """The thesis' four-finger hand from the shipped URDF (elbow-down joint limits)."""
    return Hand(thesis_hand_urdf(), THESIS_TIP_FRAMES, THESIS_QUADRANTS, singular_threshold)
