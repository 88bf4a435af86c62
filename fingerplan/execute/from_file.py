"""A plan file as the closed loop's first plan: its task, planner and settings read back (``simulate --closed-loop``).

The loop re-plans with the planner that made the file (by its title; its relocation path
from the file's options, its other options at their defaults) at the file's settings (all of
them: step, sample spacing, lengths, contact rule, relocation order, time law, bounds). A
rotation task keeps its axis and angle (a turn of more than 180 degrees its way round).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan.errors import InvalidInputError, PlanFileError
from fingerplan.manipulation.export import LoadedPlan
from fingerplan.manipulation.planners import PLANNERS, Planner, planner_named
from fingerplan.manipulation.relocation import RELOCATIONS
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask, pose_task, rotation_task
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.manipulation.transform import JointTrajectory

__all__ = ["FilePlan", "from_file", "plan_file_bytes"]


@dataclass(frozen=True)
class FilePlan:
    """A loaded plan with what the loop reads of a plan: its task, trajectory (fingertips recomputed), joints.

    Attributes:
        loaded: The plan file as read.
        task: Its task (a pose task from its start to its goal, with its final contacts).
        trajectory: Its samples, the fingertips (object frame) from its joints.
        joints: Its joints with their time law.
        subsegments: Its number of subsegments.
        planner: Its planner's title.
    """

    loaded: LoadedPlan
    task: ObjectTask
    trajectory: FittedTrajectory
    joints: JointTrajectory
    subsegments: int
    planner: str
    data: bytes = b""

    def file_bytes(self) -> bytes:
        """The plan file's own bytes, as read when it was loaded (the execution writes them as its first plan)."""
        return self.data


def from_file(loaded: LoadedPlan, setup: ManipulationSetup) -> tuple[FilePlan, Planner, PlannerSettings]:
    """The first plan, the planner and the settings of a loaded plan file.

    Raises:
        PlanFileError: the file names a planner, rule or relocation path fingerplan does not know,
            or lacks its task or settings.
    """
    data = loaded.data
    try:
        task_data, stored = data["task"], data["settings"]
        titles = {p.title: name for name, p in PLANNERS.items()}
        name = titles[data["planner"]]
        path = (data.get("options") or {}).get("relocation")
        planner = planner_named(name, RELOCATIONS[path] if path is not None and name != "stratified" else None)
        settings = PlannerSettings.from_dict(stored)
        if task_data.get("axis") is not None and task_data.get("angle") is not None:  # a rotation keeps its way round
            task = rotation_task(
                task_data["axis"],
                float(task_data["angle"]),
                task_data["rotation0"],
                task_data["position0"],
                task_data.get("final_contacts"),
            )
        else:
            task = pose_task(
                task_data["goal_rotation"],
                task_data["goal_position"],
                task_data["rotation0"],
                task_data["position0"],
                task_data.get("final_contacts"),
            )
        task = replace(task, keep=tuple(task_data.get("keep") or ()))  # a regrasp's kept fingers (checked)
    except (KeyError, TypeError, ValueError, InvalidInputError) as exc:
        raise PlanFileError(loaded.path, f"cannot re-plan from it: {type(exc).__name__} {exc}") from exc
    tr = loaded.trajectory
    tips_palm = np.array([setup.hand.fingertip_positions(q) for q in loaded.joints.q])
    tips = np.einsum("nji,nfj->nfi", tr.rotation, tips_palm - tr.position[:, None, :])
    trajectory = replace(tr, tips=tips)
    subsegments = int(max((p.subsegment for p in tr.phases), default=0))
    try:
        raw = Path(loaded.path).read_bytes()
    except OSError as exc:
        raise PlanFileError(loaded.path, f"cannot read it again: {exc}") from exc
    first = FilePlan(loaded, task, trajectory, loaded.joints, subsegments, str(data["planner"]), raw)
    return first, planner, settings


def plan_file_bytes(plan: Any) -> bytes | None:
    """A `FilePlan`'s own file bytes, else None."""
    return plan.file_bytes() if isinstance(plan, FilePlan) else None
