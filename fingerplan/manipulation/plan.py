"""The plan record: what a planner returns once its plan has passed the verifier."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray
from fingerplan.manipulation.limits import Limits
from fingerplan.manipulation.report import VerificationReport
from fingerplan.manipulation.settings import ResolvedSettings
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.timing import JointSamples, resample
from fingerplan.manipulation.trajectory import FittedTrajectory, Phase
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.surfaces import Surface

__all__ = ["ManipulationPlan"]


@dataclass(frozen=True)
class ManipulationPlan:
    """A verified manipulation plan.

    Attributes:
        planner: Which algorithm made it.
        task: The task.
        settings: The settings used (resolved for the set-up).
        trajectory: Object poses, fingertips and stratum labels at every sample.
        joints: The joint trajectory.
        report: The verifier's report (it passed).
        subsegments: Number of subsegments.
        surface: The object's surface (for fitted coordinates of the samples).
        joint_names: The joint each column of ``joints.q`` holds (the configuration
            vector's order, [`Hand.joint_names`][fingerplan.model.hand.Hand.joint_names]).
        setup_spec: The hand and object the plan was made for, as plain data
            ([`spec()`][fingerplan.manipulation.setup.ManipulationSetup.spec]): exports carry
            it, so that a plan file is verified against its own hand and object.
        limits: The limits it was verified against (a plan file records their parameters).
        options: The planner's own options (as plain data).
        extra: Planner-specific facts (e.g. the chosen strata orders and their costs).
        timing: Seconds spent sampling, transforming and verifying (not exported: a plan
            file depends on its input alone).
    """

    planner: str
    task: ObjectTask
    settings: ResolvedSettings
    trajectory: FittedTrajectory
    joints: JointTrajectory
    report: VerificationReport
    subsegments: int
    surface: Surface
    joint_names: tuple[str, ...] = ()
    setup_spec: dict[str, Any] = field(default_factory=dict, repr=False)
    limits: Limits | None = field(default=None, repr=False, compare=False)
    options: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict, compare=False)

    @property
    def phases(self) -> tuple[Phase, ...]:
        """The phases, in order."""
        return self.trajectory.phases

    @property
    def goal_rotation(self) -> FloatArray:
        """The task's goal orientation."""
        return self.task.goal_rotation

    @property
    def goal_position(self) -> FloatArray:
        """The task's goal position [m]."""
        return self.task.goal_position

    @property
    def limit_settings(self) -> ResolvedSettings:
        """The settings its limits depend on (free clearance, acceleration limit)."""
        return self.settings

    def resample(self, rate_hz: float) -> JointSamples:
        """Uniform joint samples (angles, velocities, accelerations) at ``rate_hz`` for a controller.

        See [`resample()`][fingerplan.manipulation.timing.resample].
        """
        return resample(self.joints, rate_hz)

    def phase_counts(self) -> dict[str, int]:
        """Number of phases of each kind (by the kind's name)."""
        out: dict[str, int] = {}
        for ph in self.phases:
            out[ph.kind.value] = out.get(ph.kind.value, 0) + 1
        return out

    def fitted_coordinates(self, finger: int) -> FloatArray:
        """``(u, v, z)`` of a fingertip at every sample (exact projection, ``v`` unwrapped), ``(N, 3)``."""
        out = self.surface.points_to_fitted(self.trajectory.tips[:, finger - 1])
        out[:, 1] = np.unwrap(out[:, 1])
        return out
