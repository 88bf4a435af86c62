"""A joint trajectory (or one grasp state) replayed through Pinocchio and coal, measured once for every check.

`Replay` holds the samples a check reads (times, object poses, joints, which fingers the
plan has touching) and computes on first use, once, what the checks share: the
fingertips and finger Jacobians from Pinocchio's forward kinematics, their exact fitted
coordinates on the object, the Jacobians' smallest singular values, the link-object and
link-link distances from coal. The limits
([`fingerplan.manipulation.limits`][fingerplan.manipulation.limits]) and the verifier
([`fingerplan.manipulation.verify`][fingerplan.manipulation.verify]) read the same replay, so a
plan's forward kinematics runs once however many limits check it; contact selection and
Algorithm 8 check a single state the same way (`Replay.of_state()`).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._batched import smallest_singular_values
from fingerplan._validation import FloatArray
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.contacts import ContactModel, stratum_fingers

__all__ = ["LinkDistances", "Replay"]


class LinkDistances:
    """The nearest link to the object and the nearest pair of links at every checked sample.

    Attributes:
        checked: The samples whose distances were computed.
        link_object: The smallest link-object distance [m] at each checked sample.
        link_object_name: The link it belongs to.
        link_link: The smallest link-link distance [m] at each checked sample (inf: no pair).
        link_link_pair: The two links.
    """

    def __init__(self, checked: np.ndarray) -> None:
        self.checked = checked
        self.link_object = np.full(len(checked), np.inf)
        self.link_object_name: list[str] = [""] * len(checked)
        self.link_link = np.full(len(checked), np.inf)
        self.link_link_pair: list[tuple[str, str]] = [("", "")] * len(checked)


class Replay:
    """Samples of a plan (or one state) and what Pinocchio and coal measure of them (module documentation).

    Args:
        model: The hand, the object and the contact tolerance.
        t: Times [s], ``(N,)``.
        rotation: Object orientations, ``(N, 3, 3)``.
        position: Object positions [m], ``(N, 3)``.
        q: Joint angles [rad], ``(N, nq)``.
        touching: Which fingers the plan has touching, ``(N, F)`` booleans.
        qd: Joint velocities [rad/s] of the time law, or None.
        qdd: Joint accelerations [rad/s^2] of the time law, or None.
        trajectory: The planned trajectory (phases and labels, for messages), or None.
        fingers: The fingers whose links the link distances cover (default all): one
            finger's links against the object and the palm only.
        stride: Link distances every this many samples (and the last).
    """

    def __init__(
        self,
        model: ContactModel,
        t: FloatArray,
        rotation: FloatArray,
        position: FloatArray,
        q: FloatArray,
        touching: np.ndarray,
        qd: FloatArray | None = None,
        qdd: FloatArray | None = None,
        trajectory: FittedTrajectory | None = None,
        fingers: Sequence[int] | None = None,
        stride: int = 1,
    ) -> None:
        self.model = model
        self.hand = model.hand
        self.t = np.asarray(t, dtype=float)
        self.rotation = np.asarray(rotation, dtype=float)
        self.position = np.asarray(position, dtype=float)
        self.q = np.asarray(q, dtype=float)
        self.touching = np.asarray(touching, dtype=bool)
        self.qd, self.qdd = qd, qdd
        self.trajectory = trajectory
        self.fingers = tuple(f.index for f in self.hand.fingers) if fingers is None else tuple(fingers)
        self.stride = int(stride)
        #: What checks computed of this replay and share (e.g. the grasp checks per phase).
        self.cache: dict[str, Any] = {}

    @classmethod
    def of_plan(cls, model: ContactModel, traj: FittedTrajectory, joints: JointTrajectory, stride: int = 1) -> Replay:
        """The replay of a planned trajectory and its joints (the plan's labels say who touches)."""
        nf = model.hand.num_fingers
        touching = np.zeros((len(traj), nf), dtype=bool)
        for n, label in enumerate(traj.label):
            for i in stratum_fingers(label):
                touching[n, i - 1] = True
        return cls(
            model, traj.t, traj.rotation, traj.position, joints.q, touching, joints.qd, joints.qdd, traj, stride=stride
        )

    @classmethod
    def of_state(cls, model: ContactModel, state: GraspState, fingers: Sequence[int] | None = None) -> Replay:
        """A replay of one sample: the state (its joints must be solved)."""
        touching = np.zeros((1, state.num_fingers), dtype=bool)
        for i in state.touching or ():
            touching[0, i - 1] = True
        return cls(
            model,
            np.zeros(1),
            np.asarray(state.rotation)[None],
            np.asarray(state.position)[None],
            state.joints()[None],
            touching,
            fingers=fingers,
        )

    @classmethod
    def of_path(cls, model: ContactModel, pose: pin.SE3, q: FloatArray, fingers: Sequence[int] | None = None) -> Replay:
        """A replay of configurations ``q`` ``(M, nq)`` at one object pose, no finger touching (a path to check)."""
        m = len(q)
        return cls(
            model,
            np.arange(m, dtype=float),
            np.broadcast_to(pose.rotation, (m, 3, 3)),
            np.broadcast_to(pose.translation, (m, 3)),
            q,
            np.zeros((m, model.hand.num_fingers), dtype=bool),
            fingers=fingers,
        )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def where(self, n: int) -> str:
        """Where sample ``n`` is, for messages (time, subsegment, phase and finger when the plan is known)."""
        if self.trajectory is not None:
            return self.trajectory.where(n)
        return f"at sample {n}" if len(self) > 1 else "at this grasp"

    def pose(self, n: int) -> pin.SE3:
        """The object's pose at sample ``n``."""
        return pin.SE3(self.rotation[n], self.position[n])

    # -- forward kinematics ---------------------------------------------------------------
    @cached_property
    def _kinematics(self) -> tuple[FloatArray, FloatArray, list[FloatArray]]:
        """Fingertips ``(N, F, 3)``, tip frame rotations ``(N, F, 3, 3)`` and each finger's linear Jacobians.

        Pinocchio's own forward kinematics, sample by sample, not the batched chains the
        joint transform solves with, so that the checks do not share the planner's kinematics.
        """
        kin = [self.hand.tip_frame_kinematics(qn) for qn in self.q]
        n, nf = len(self), self.hand.num_fingers
        tips = np.array([k[0] for k in kin]).reshape(n, nf, 3)
        rotations = np.array([k[1] for k in kin]).reshape(n, nf, 3, 3)
        jacs = [np.array([k[2][i][:3] for k in kin]) for i in range(nf)]
        return tips, rotations, jacs

    @property
    def tips(self) -> FloatArray:
        """Fingertip centres in the palm frame [m], ``(N, F, 3)``."""
        return self._kinematics[0]

    @property
    def tip_rotations(self) -> FloatArray:
        """The fingertip frames' rotations (the distal links') in the palm frame, ``(N, F, 3, 3)``."""
        return self._kinematics[1]

    @property
    def jacobians(self) -> list[FloatArray]:
        """Each finger's 3 x n linear Jacobian at every sample, ``(N, 3, n)`` per finger."""
        return self._kinematics[2]

    @cached_property
    def sigma(self) -> FloatArray:
        """The smallest singular value of each finger's Jacobian, ``(N, F)``."""
        return np.column_stack([smallest_singular_values(j) for j in self.jacobians])

    @cached_property
    def fitted(self) -> FloatArray:
        """Exact fitted coordinates ``(u, v, z)`` of every fingertip on the object, ``(N, F, 3)``."""
        local = np.einsum("nji,nfj->nfi", self.rotation, self.tips - self.position[:, None, :])
        nf = self.hand.num_fingers
        return self.model.obj.local_points_to_fitted(local.reshape(-1, 3)).reshape(len(self), nf, 3)

    @cached_property
    def normals(self) -> FloatArray:
        """The object's outward unit normal at every fingertip's projection, palm frame, ``(N, F, 3)``."""
        n, nf = len(self), self.hand.num_fingers
        uv = self.fitted[:, :, :2].reshape(-1, 2)
        ok = np.all(np.isfinite(uv), axis=1)
        out = np.full((n * nf, 3), np.nan)
        if ok.any():
            out[ok] = self.model.obj.surface.frames_many(uv[ok])[2]
        return np.einsum("nij,nfj->nfi", self.rotation, out.reshape(n, nf, 3))

    @property
    def contact_points(self) -> FloatArray:
        """Where each fingertip sphere would touch the object: its centre less its radius along the normal."""
        return self.tips - self.model.obj.tip_radius * self.normals

    @property
    def heights(self) -> FloatArray:
        """Exact signed distance [m] of every fingertip centre from the fingertip surface, ``(N, F)``."""
        return self.fitted[:, :, 2]

    # -- coal ---------------------------------------------------------------------------
    @cached_property
    def links(self) -> LinkDistances:
        """Link-object and link-link distances (coal) every ``stride`` samples and at the last."""
        n = len(self)
        checked = np.unique(np.append(np.arange(0, n, max(self.stride, 1)), n - 1))
        out = LinkDistances(checked)
        one = len(self.fingers) == 1 and self.hand.num_fingers > 1
        for k, s in enumerate(checked):
            finger = self.fingers[0] if one else None
            link_obj, link_link = self.model.link_distances(self.q[s], self.pose(int(s)), finger)
            if finger is not None:
                own = self.model.finger_of_geometry
                link_obj = {a: d for a, d in link_obj.items() if own(a) == finger}
            if link_obj:
                name = min(link_obj, key=link_obj.__getitem__)
                out.link_object[k], out.link_object_name[k] = link_obj[name], name
            if link_link:
                pair = min(link_link, key=link_link.__getitem__)
                out.link_link[k], out.link_link_pair[k] = link_link[pair], pair
        return out

    def coal_tip_distances(self, n: int) -> FloatArray:
        """Coal's distance [m] of every fingertip sphere from the object's mesh at sample ``n``."""
        return self.model.coal_fingertip_distances(self.tips[n], self.pose(n))

    def state(self, n: int) -> GraspState:
        """The grasp state at sample ``n`` (the measured fitted coordinates)."""
        touching = tuple(int(i) + 1 for i in np.flatnonzero(self.touching[n]))
        return GraspState(self.rotation[n], self.position[n], self.fitted[n], self.q[n], touching)

    def phase_samples(self) -> list[tuple[int, np.ndarray]]:
        """Each phase index of the plan and its samples (one phase of all samples without a plan)."""
        if self.trajectory is None:
            return [(0, np.arange(len(self)))]
        phase = np.asarray(self.trajectory.phase)
        return [(int(k), np.flatnonzero(phase == k)) for k in sorted(set(int(p) for p in phase))]

    def touching_fingers(self, n: int) -> tuple[int, ...]:
        """The fingers the plan has touching at sample ``n``."""
        return tuple(int(i) + 1 for i in np.flatnonzero(self.touching[n]))
