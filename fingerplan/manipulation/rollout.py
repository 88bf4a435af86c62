"""A plan as it is made: each batch of phases sampled from where the plan stands and solved to joints at once.

With rolling fingertips the contacts move while the object turns, so a planner cannot
know where its next relocation starts until the object phase before it has been solved.
A `Rollout` keeps the plan's samples and joints so far and its current
[`GraspState`][fingerplan.manipulation.state.GraspState]; `Rollout.run()` takes the next
phases and returns the state at their end:

* object phases: sampled ([`sample_phases()`][fingerplan.manipulation.trajectory.sample_phases])
  and rolled ([`roll()`][fingerplan.manipulation.rolling.roll]): the held fingertips follow
  the object without slipping, and the state's fitted coordinates are where the contacts
  rolled to;
* finger phases (lift, move, land, relocate): sampled and turned into joints by the
  fitted-to-joint transform ([`joint_trajectory()`][fingerplan.manipulation.transform.joint_trajectory]),
  the free fingertip on its path, the others where they are; a free finger with spare
  joints keeps its links half contact selection's clearance (`SCALED_KNOBS`) from the
  object, the palm and the other fingers where its path allows (the relocation paths
  were checked at that clearance, from other joints).

`Rollout.result()` gives the whole sampled trajectory and its joints, for the time law
and the verifier.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from itertools import groupby

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.manipulation.contact_selection import SCALED_KNOBS
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.rolling import roll
from fingerplan.manipulation.settings import ResolvedSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.trajectory import FittedTrajectory, Phase, PhaseKind, sample_phases
from fingerplan.manipulation.transform import JointTrajectory, joint_trajectory
from fingerplan.model.contacts import stratum_fingers
from fingerplan.model.link_clearance import LinkClearance

__all__ = ["Rollout"]


class Rollout:
    """The samples and joints of a plan so far, and its state (module documentation).

    Args:
        setup: The hand and the object.
        settings: The planner's resolved settings (sample spacing, the contact model).
        start: The grasp at the start (its joints solved).
        context: The planning context (checked in every stage).
    """

    def __init__(
        self, setup: ManipulationSetup, settings: ResolvedSettings, start: GraspState, context: PlanningContext
    ) -> None:
        self.setup, self.settings, self.context = setup, settings, context
        self.limits = setup.limits(settings)
        self.start = self.state = start
        self.phases: list[Phase] = []
        tips0 = setup.surface.fitted_to_points(np.asarray(start.contacts))
        self._t: list[FloatArray] = [np.zeros(1)]
        self._rotation: list[FloatArray] = [np.asarray(start.rotation)[None]]
        self._position: list[FloatArray] = [np.asarray(start.position)[None]]
        self._tips: list[FloatArray] = [tips0[None]]
        self._labels: list[str] = [setup.bottom]
        self._phase: list[np.ndarray] = [np.zeros(1, dtype=int)]
        self._q: list[FloatArray] = [start.joints()[None]]
        self.residual = self.rate_error = 0.0
        self.sigma_min = np.inf
        #: Seconds spent sampling and solving joints (rolling and the transform).
        self.seconds = {"sample": 0.0, "transform": 0.0}

    @property
    def time(self) -> float:
        """The flow time [s] the plan has reached."""
        return float(self._t[-1][-1])

    def run(self, phases: Sequence[Phase]) -> GraspState:
        """Sample and solve ``phases`` from the current state; the state at their end (module documentation).

        Raises:
            TransformError: the joints cannot follow (reach, singularity, limits, a branch
                jump, a contact the fingertip cannot roll with); finger, subsegment and time named.
            PlanningTimeoutError: the context's time budget is spent.
        """
        for is_object, group in groupby(phases, key=lambda ph: ph.kind is PhaseKind.OBJECT):
            batch = list(group)
            if is_object:
                self._roll(batch)
            else:
                self._move(batch)
        return self.state

    def preview(self, phases: Sequence[Phase]) -> GraspState:
        """The state at the end of object ``phases`` run from the current state, the plan left as it is.

        What a planner asks before it decides (e.g. where the contacts will have rolled to).
        """
        saved = (self.state, list(self.phases), self.residual, self.rate_error, self.sigma_min, dict(self.seconds))
        arrays = [list(a) for a in (self._t, self._rotation, self._position, self._tips, self._phase, self._q)]
        labels = list(self._labels)
        try:
            return self.run(phases)
        finally:
            self.state, self.phases, self.residual, self.rate_error, self.sigma_min, self.seconds = saved
            self._t, self._rotation, self._position, self._tips, self._phase, self._q = arrays
            self._labels = labels

    def _sample(self, batch: list[Phase]) -> FittedTrajectory:
        started = time.perf_counter()
        state, surf = self.state, self.setup.surface
        tips = surf.fitted_to_points(np.asarray(state.contacts))
        piece = sample_phases(
            batch,
            state.rotation,
            state.position,
            tips,
            self.setup.bottom,
            self.settings.dt,
            self.setup.sample_resolution,
            self.context,
        )
        self.seconds["sample"] += time.perf_counter() - started
        return replace(piece, t=piece.t + self.time)

    def _roll(self, batch: list[Phase]) -> None:
        """Object phases: the held fingertips roll with the object."""
        piece = self._sample(batch)
        started = time.perf_counter()
        hand, obj = self.setup.hand, self.setup.obj
        held = self.state.touching or ()
        rolled = roll(
            hand,
            obj,
            self.state.joints(),
            piece.rotation,
            piece.position,
            held,
            rolling=self.settings.rolling,
            context=self.context,
            subsegment=batch[0].subsegment,
            times=piece.t,
        )
        fitted = rolled.fitted.copy()
        free = [i - 1 for i in range(1, hand.num_fingers + 1) if i not in held]
        fitted[:, free] = np.asarray(self.state.contacts)[free]
        tips = np.stack([self.setup.surface.fitted_to_points(f) for f in fitted])
        self.seconds["transform"] += time.perf_counter() - started
        self.residual = max(self.residual, rolled.residual)
        self._append(batch, piece, rolled.q, tips)
        self.state = GraspState(piece.rotation[-1], piece.position[-1], fitted[-1], rolled.q[-1], held)

    def _move(self, batch: list[Phase]) -> None:
        """Finger phases: the transform puts the free fingertip on its path, the others stay."""
        piece = self._sample(batch)
        started = time.perf_counter()
        limits = self.limits
        joints = joint_trajectory(
            self.setup.hand,
            piece,
            self.state.joints(),
            singular_threshold=limits.singularity.threshold,
            max_joint_step=limits.branch_jump.max_joint_step,
            context=self.context,
            clearance=LinkClearance(self.setup.model, self.state.pose),
            margin=0.5 * SCALED_KNOBS["clearance"] * self.setup.length_scale,
        )
        self.seconds["transform"] += time.perf_counter() - started
        self.residual = max(self.residual, joints.residual)
        self.rate_error = max(self.rate_error, joints.rate_error)
        self.sigma_min = min(self.sigma_min, joints.sigma_min)
        self._append(batch, piece, joints.q, piece.tips)
        contacts = self.setup.surface.points_to_fitted(piece.tips[-1])
        touching = stratum_fingers(piece.label[-1])
        contacts[[i - 1 for i in touching], 2] = 0.0
        self.state = GraspState(piece.rotation[-1], piece.position[-1], contacts, joints.q[-1], touching)

    def _append(self, batch: list[Phase], piece: FittedTrajectory, q: FloatArray, tips: FloatArray) -> None:
        """The piece's samples after its first (the current end), its phases numbered on from the plan's."""
        offset = len(self.phases)
        self.phases.extend(batch)
        self._t.append(piece.t[1:])
        self._rotation.append(piece.rotation[1:])
        self._position.append(piece.position[1:])
        self._tips.append(tips[1:])
        self._labels.extend(piece.label[1:])
        self._phase.append(np.asarray(piece.phase[1:]) + offset)
        self._q.append(q[1:])

    def result(self) -> tuple[FittedTrajectory, JointTrajectory]:
        """The whole trajectory so far and its joints (before the time law)."""
        traj = FittedTrajectory(
            np.concatenate(self._t),
            np.concatenate(self._rotation),
            np.concatenate(self._position),
            np.concatenate(self._tips),
            tuple(self._labels),
            np.concatenate(self._phase),
            tuple(self.phases),
            self.setup.bottom,
        )
        sigma = float(self.sigma_min) if np.isfinite(self.sigma_min) else float("nan")
        return traj, JointTrajectory(traj.t.copy(), np.concatenate(self._q), self.residual, self.rate_error, sigma)
