"""An execution's outputs: its report, every plan it ran, a figure and (optionally) the playback, written together.

* ``execution.json``: [`Execution.to_dict()`][fingerplan.execute.loop.Execution.to_dict] (the
  outcome, every step, every observation: a
  [`RecordedHand`][fingerplan.execute.hands.RecordedHand] replays them), with the open loop's
  outcome beside it when it was run;
* ``plan_00.json``, ``plan_01.json``, ...: the first plan and every re-plan, each a verified plan
  in the plan-file format (``fingerplan verify plan_01.json`` re-checks it);
* ``execution.png``: the object's orientation error from the goal over time, closed loop (and
  open loop), the pieces and the re-plans marked;
* ``playback.html`` (asked for): the pieces as they were run, one after another, with the
  object as MuJoCo moved it beside the planned one.
"""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from fingerplan._io import write_checked
from fingerplan.execute.from_file import FilePlan, plan_file_bytes
from fingerplan.execute.loop import Execution, piece_rows
from fingerplan.execute.replan import angle_between
from fingerplan.manipulation.export import plan_bytes
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.manipulation.transform import JointTrajectory

__all__ = ["executed_plan", "execution_files", "write_execution"]


def executed_plan(execution: Execution) -> tuple[Any, list[float]]:
    """The pieces the loop ran, one after another, as one plan (for the playback), and each piece's time shift.

    Not a verified plan: where a re-plan starts, its first joints are those that put the
    observed fingertips on the object, not where the last piece ended. Each piece's samples
    are its plan's; their times run on, piece after piece.
    """
    t, rot, pos, tips, phase, parts = [], [], [], [], [], []
    labels: list[str] = []
    phases: list[Any] = []
    offsets: list[float] = []
    clock = 0.0
    for k, step in enumerate(execution.steps):
        plan = execution.plans[step.plan]
        rows = piece_rows(plan, step.subsegment)
        tr, joints = plan.trajectory, plan.joints
        keep = rows if k == 0 else rows[1:]  # the first sample of a piece is the last of the one before
        shift = clock - float(tr.t[rows[0]])
        offsets.append(shift)
        t.append(tr.t[keep] + shift)
        rot.append(tr.rotation[keep])
        pos.append(tr.position[keep])
        tips.append(tr.tips[keep])
        labels.extend(tr.label[n] for n in keep)
        first = int(tr.phase[keep].min())
        phase.append(tr.phase[keep] - first + len(phases))
        phases.extend(tr.phases[first : int(tr.phase[keep].max()) + 1])
        parts.append(joints.timed_rows(keep))
        clock = float(tr.t[rows[-1]] + shift)
    first_plan = execution.plans[0]
    traj = FittedTrajectory(
        np.concatenate(t),
        np.concatenate(rot),
        np.concatenate(pos),
        np.concatenate(tips),
        tuple(labels),
        np.concatenate(phase),
        tuple(phases),
        first_plan.trajectory.bottom,
    )
    jt = JointTrajectory(
        traj.t,
        np.concatenate([p.q for p in parts]),
        0.0,
        0.0,
        0.0,
        np.concatenate([p.qd for p in parts]),
        np.concatenate([p.qdd for p in parts]),
    )
    if isinstance(first_plan, FilePlan):  # a plan file's: the loaded plan carries what the playback reads
        return replace(first_plan.loaded, trajectory=traj, joints=jt), offsets
    spliced = replace(first_plan, trajectory=traj, joints=jt, subsegments=len(execution.steps), task=execution.task)
    return spliced, offsets


def _simulated(hand: Any, offsets: list[float], final_error: float, dropped: bool) -> Any:
    """The MuJoCo object and hand at every tick on the executed plan's clock (what the playback shows beside it)."""
    plan_t, t, rot, pos, q = [], [], [], [], []
    for run, shift in zip(hand.runs, offsets):
        n = run.trace.ticks
        own = np.interp(run.plan.t[:n], run.joints.t, run.plan_time)
        plan_t.append(own + shift)
        t.append(run.start_time + run.plan.t[:n] - run.plan.t[0])
        rot.append(run.trace.rotation[:n])
        pos.append(run.trace.position[:n])
        q.append(run.trace.q[:n])
    return SimpleNamespace(
        plan_t=np.concatenate(plan_t),
        t=np.concatenate(t),
        rotation=np.concatenate(rot),
        position=np.concatenate(pos),
        hand_q=np.concatenate(q),
        final_orientation_error_deg=final_error,
        dropped=dropped,
    )


def _figure(execution: Execution, hand: Any, open_loop: Any | None) -> bytes:
    """The orientation error from the goal over time: the closed loop, the open loop beside it."""
    import matplotlib.pyplot as plt

    goal = execution.task.goal_rotation
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    try:
        if hand is not None and getattr(hand, "runs", None):
            arrays = hand.trace_arrays()
            err = [math.degrees(angle_between(goal, r)) for r in arrays["rotation"]]
            ax.plot(arrays["t"], err, color="tab:blue", label="closed loop")
        ends = np.cumsum([s.duration for s in execution.steps])
        replans = [e for e, s in zip(ends, execution.steps) if s.replan_seconds > 0]
        ax.plot(ends, [s.goal_error_deg for s in execution.steps], "o", color="tab:blue", ms=3, label="piece ends")
        for x in replans:
            ax.axvline(x, color="tab:blue", alpha=0.15)
        if open_loop is not None:
            ax.plot(open_loop["t"], open_loop["goal_error_deg"], color="tab:red", label="open loop")
        ax.axhline(execution.tolerance_deg, color="grey", ls="--", lw=0.8, label="tolerance")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("orientation error from the goal [deg]")
        ax.set_yscale("symlog", linthresh=0.1)
        ax.set_ylim(bottom=0.0)
        ax.set_title(
            f"closed loop: {execution.final_error_deg:.2f} deg at the end, {execution.replans} re-plans"
            + ("" if open_loop is None else f"; open loop: {open_loop['final_error_deg']:.2f} deg")
        )
        ax.legend(loc="best", fontsize=8)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()


def execution_files(
    out: str | os.PathLike[str],
    execution: Execution,
    setup: Any,
    hand: Any = None,
    open_loop: dict[str, Any] | None = None,
    html: bool = False,
    extra: dict[str, Any] | None = None,
) -> dict[Path, bytes]:
    """The contents of an execution's files in folder ``out`` (the module documentation), made in memory.

    ``hand`` is the [`MujocoHand`][fingerplan.execute.mujoco_hand.MujocoHand] it ran on (for the
    figure's and the playback's simulated object), ``open_loop`` the open loop's outcome
    (``t``, ``goal_error_deg``, ``final_error_deg``, ``dropped``), ``extra`` more facts for the
    report (e.g. the perturbation).
    """
    folder = Path(out)
    report = execution.to_dict() | dict(extra or {})
    if open_loop is not None:
        report["open_loop"] = {k: v for k, v in open_loop.items() if k not in ("t", "goal_error_deg")}
    files = {folder / "execution.json": (json.dumps(report, indent=2, default=float) + "\n").encode()}
    for k, plan in enumerate(execution.plans):
        own = plan_file_bytes(plan)  # a plan file the loop started from: written as it was read
        files[folder / f"plan_{k:02d}.json"] = own if own is not None else plan_bytes(plan, ".json")
    files[folder / "execution.png"] = _figure(execution, hand, open_loop)
    if html and execution.steps:
        from fingerplan.viz.playback import playback_html

        spliced, offsets = executed_plan(execution)
        sim = None
        if hand is not None and getattr(hand, "runs", None):
            sim = _simulated(hand, offsets, execution.final_error_deg, execution.dropped)
        heading = (
            f"{execution.task.description}: the {len(execution.steps)} pieces a closed loop ran, from "
            f"{len(execution.plans)} plans ({execution.replans} re-plans), each plan verified"
        )
        files[folder / "playback.html"] = playback_html(spliced, setup, simulated=sim, heading=heading).encode()
    return files


def write_execution(out: str | os.PathLike[str], files: dict[Path, bytes]) -> list[Path]:
    """Write `execution_files()`' ``files`` into ``out``: all of them, or (on a failure) none new.

    ``plan_NN.json`` files of an earlier execution beyond this one's plans are removed (they
    would pass for its re-plans).
    """
    written = write_checked(files, "execution output")
    for stale in Path(out).glob("plan_[0-9][0-9].json"):
        if stale not in files:
            stale.unlink()
    return written
