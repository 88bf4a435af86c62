"""The demo (the README's main job): the egg rotation and a real-size hand's turn, planned, verified, plotted, exported.

`run_demo()` plans the thesis task with the chosen planners, and writes into one
output folder, per planner: Figures 4.7, 4.10 (or 4.18) and 4.11 as PNG, the meshcat
playback as a self-contained HTML page, the plan as JSON, and one ``summary.json``.
With ``real_size`` it also turns a ball in a real-size hand (`REAL_SIZE`: the LEAP
hand, 20 degrees about the palm's z at the default friction), written the same way under
the hand's name, ``leap``. All files are written into a temporary folder first and moved into place
only when every plan has passed the verifier, so a failed run leaves no partial output.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan.errors import ModelError, PlanningError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.export import export_plan
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.planners import Planner, get_planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.plots import (
    new_figure,
    plot_angles_and_contact,
    plot_clearances_and_stability,
    plot_contact_evolution,
    plot_joints,
    plot_phase_physics,
    save_figure,
    shade_phases,
)
from fingerplan.viz.playback import save_html

__all__ = ["REAL_SIZE", "contacts_chosen_by", "plan_summary", "run_demo", "write_plan_outputs"]

#: Largest number of frames in a playback page (60 s at 30 frames per second).
MAX_FRAMES = 1800

ANGLES_FIGURE = {"stratified": "figure_4_10", "semi": "figure_4_10", "decomposed": "figure_4_18"}

#: The demo's real-size turn: the LEAP hand (shipped) turns its default ball (35 mm radius,
#: 90 g, the palm facing up) 20 degrees about the palm's z with the decomposed planner, at
#: the default physics (friction 0.5). Its fingertips keep their contacts, rolling.
REAL_SIZE: dict[str, Any] = {"hand": "leap", "angle_deg": 20.0, "axis": (0.0, 0.0, 1.0)}


def contacts_chosen_by(plan: ManipulationPlan) -> dict[str, int]:
    """How many of the plan's contacts (the start's and every subsegment end's) each rule chose."""
    counts: dict[str, int] = {}
    for end in plan.extra.get("contacts_by", ()):
        for name in end:
            counts[name] = counts.get(name, 0) + 1
    return counts


def plan_summary(plan: ManipulationPlan, seconds: float | None = None) -> dict[str, Any]:
    """The facts a user checks first: counts, verifier figures, timing."""
    rep = plan.report
    out: dict[str, Any] = {
        "planner": plan.planner,
        "task": plan.task.description,
        "subsegments": plan.subsegments,
        "phases": plan.phase_counts(),
        "samples": len(plan.trajectory),
        "duration_s": float(plan.trajectory.t[-1]),
        "verified": rep.ok,
        "max_contact_slip_m": rep.max_contact_slip,
        "min_fingertip_distance_m": rep.min_fingertip_distance,
        "min_free_clearance_m": rep.min_free_clearance,
        "min_link_object_m": rep.min_link_object,
        "min_link_link_m": rep.min_link_link,
        "final_orientation_error_rad": rep.final_rotation_error,
        "final_position_error_m": rep.final_position_error,
        "min_force_closure_margin": rep.min_stability_margin,
        "max_contact_force_N": rep.max_contact_force,
        "max_torque_over_effort": rep.max_torque_ratio,
        "max_speed_over_limit": rep.motion.max_speed_ratio,
        "max_acceleration_over_limit": rep.motion.max_acceleration_ratio,
        "max_speed_at_phase_boundaries_rad_s": rep.motion.max_boundary_speed,
        "contacts_by": contacts_chosen_by(plan),
        "stability": [
            {
                "phase": st.phase,
                "subsegment": plan.trajectory.phases[st.phase].subsegment,
                "kind": st.kind,
                "fingers": list(st.fingers),
                "holds": st.holds,
                "margin": st.margin,
                "max_force_N": st.max_force,
                "max_torque_over_effort": st.max_torque_ratio,
                "max_speed_over_limit": st.max_speed_ratio,
            }
            for st in rep.stability
        ],
    }
    if seconds is not None:
        out["planning_time_s"] = seconds
    return out


def write_plan_outputs(
    plan: ManipulationPlan, setup: ManipulationSetup, name: str, folder: Path, html: bool
) -> list[Path]:
    """Figures, playback and JSON of one plan into ``folder``."""
    traj = plan.trajectory
    subs = np.array([traj.phases[k].subsegment for k in traj.phase])
    ends = [0, *np.flatnonzero(np.diff(subs)).tolist(), len(traj) - 1]
    written = []
    kinds = [p.kind.value if hasattr(p.kind, "value") else p.kind for p in traj.phases]
    what = f"{plan.planner}: {plan.task.description}"  # each figure's second line, with the thesis figure it matches
    shading = (traj.phase, kinds)
    fitted = np.stack([plan.fitted_coordinates(f.index)[:, :2] for f in setup.hand.fingers], axis=1)
    fig = new_figure(12, 5.5)[0]
    fig.clf()
    start = setup.obj.tessellation.vertices @ traj.rotation[0].T + traj.position[0]  # at the initial pose
    title = f"Fingertip paths around the object\n{what} (as the thesis' Figure 4.7)"
    plot_contact_evolution(fig, start, traj.tips_palm(), traj.tips_palm()[ends], title, fitted)
    written.append(save_figure(fig, folder / f"figure_4_7_{name}.png"))
    fig = new_figure(8, 7)[0]
    fig.clf()
    figure = ANGLES_FIGURE.get(name.split("_")[0], "figure_4_10")
    label = figure.replace("figure_", "Figure ").replace("_", ".")
    title = f"The object's angles and finger 1's contact coordinates\n{what} (as the thesis' {label})"
    plot_angles_and_contact(fig, traj.t, traj.rotation, fitted[:, 0], title, shading)
    written.append(save_figure(fig, folder / f"{figure}_{name}.png"))
    fig, ax = new_figure(8, 4.5)
    shade_phases(ax, traj.t, *shading)
    cols = list(setup.hand.finger(1).q_indices)
    names = [plan.joint_names[k] for k in cols]
    plot_joints(
        ax, traj.t, plan.joints.q[:, cols], names, f"Finger 1's joint angles\n{what} (as the thesis' Figure 4.11)"
    )
    written.append(save_figure(fig, folder / f"figure_4_11_{name}.png"))
    rep = plan.report
    mids = [float(np.mean(traj.t[traj.phase == s.phase])) for s in rep.stability]
    fig = new_figure(8, 6)[0]
    fig.clf()
    title = f"Clearances and the grasp's force-closure margin\n{what}"
    plot_clearances_and_stability(fig, rep.series, rep.stability, mids, title, shading)
    written.append(save_figure(fig, folder / f"clearances_{name}.png"))
    fig = new_figure(8, 7)[0]
    fig.clf()
    title = f"Each phase's margin, force, torque and speed against their limits\n{what}"
    plot_phase_physics(fig, rep.stability, float(setup.stability.max_force or np.inf), title, kinds)
    written.append(save_figure(fig, folder / f"physics_{name}.png"))
    written.append(export_plan(plan, folder / f"plan_{name}.json"))
    if html:
        # Long plans play faster: at most MAX_FRAMES frames at 30 per second.
        speed = max(2.0, float(traj.t[-1] - traj.t[0]) * 30.0 / MAX_FRAMES)
        written.append(save_html(plan, setup, folder / f"playback_{name}.html", fps=30.0, speed=speed))
    return written


def run_demo(
    out: str | os.PathLike[str] = "out/demo",
    angle_deg: float = 30.0,
    axis: Sequence[float] = (1.0, 1.0, 1.0),
    planners: Sequence[str | Planner] = ("stratified", "semi", "decomposed"),
    settings: PlannerSettings | None = None,
    html: bool = True,
    progress: Callable[[str], None] | None = None,
    position: Sequence[float] = (0.0, 0.0, 0.0),
    context: PlanningContext | None = None,
    setup: ManipulationSetup | None = None,
    real_size: bool = False,
) -> dict[str, Any]:
    """Plan the egg rotation with each planner (and with ``real_size`` the `REAL_SIZE` turn) into ``out``.

    ``position`` is the object's centre [m] (the thesis: the palm origin). A full turn
    about (1, 1, 1) needs it raised (e.g. 0.7 above the palm) with
    ``PlannerSettings(contacts=SelectedContacts())``: at the origin the egg reaches finger 1's
    base. ``progress(name)`` is told which planner runs; ``context`` (progress callback, time
    budget) goes to every planner. ``setup`` is the hand, the egg and the physical settings
    (default: the thesis hand and the egg at the defaults). The summary's ``real_size``
    entry is that plan's summary, or why it was skipped (no verified plan, e.g. within the time budget).

    Returns:
        The summary (also written as ``summary.json``).

    Raises:
        InvalidInputError: an unknown planner name.
        PlanningError: a planner fails (nothing is written).
        OSError: the output folder cannot be written (nothing is left half-written).
    """
    chosen = {p.name: p for p in (get_planner(p) if isinstance(p, str) else p for p in planners)}
    context = context if context is not None else PlanningContext()
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    task = rotation_task(axis, math.radians(angle_deg), position=position)
    settings = settings or PlannerSettings()
    setup = setup if setup is not None else ManipulationSetup()
    summary: dict[str, Any] = {"task": task.description, "plans": {}}
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        for name in chosen:
            if progress:
                progress(name)
            t0 = time.perf_counter()
            plan = chosen[name].plan(task, setup, settings, context)
            seconds = time.perf_counter() - t0
            files = write_plan_outputs(plan, setup, name, tmp, html)
            summary["plans"][name] = plan_summary(plan, seconds) | {
                "files": [f.name for f in files],
                "report": plan.report.summary(),
            }
        if real_size:
            if progress:
                progress(REAL_SIZE["hand"])
            summary["real_size"] = _real_size_turn(tmp, html, context)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
        target.mkdir(parents=True, exist_ok=True)
        for f in sorted(tmp.iterdir()):
            os.replace(f, target / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return summary


def _real_size_turn(folder: Path, html: bool, context: PlanningContext) -> dict[str, Any]:
    """The `REAL_SIZE` turn, planned and written into ``folder`` under the hand's name, or why it was skipped.

    Skipped when its hand is not installed or it finds no verified plan (e.g. within the
    time budget): the egg's plans are written either way.
    """
    try:
        setup, centre = hand_scene(REAL_SIZE["hand"], PhysicalSettings())
    except ModelError as exc:  # a hand from a package that is not installed
        return {"skipped": str(exc)}
    task = rotation_task(REAL_SIZE["axis"], math.radians(REAL_SIZE["angle_deg"]), position=centre)
    t0 = time.perf_counter()
    try:
        plan = get_planner("decomposed").plan(task, setup, PlannerSettings(), context)
    except PlanningError as exc:  # e.g. the time budget: the egg's verified plans are still written
        return {"skipped": f"no verified plan: {exc}"}
    seconds = time.perf_counter() - t0
    files = write_plan_outputs(plan, setup, REAL_SIZE["hand"], folder, html)
    return plan_summary(plan, seconds) | {
        "hand": REAL_SIZE["hand"],
        "object": setup.obj.spec(),
        "mu": setup.stability.mu,
        "files": [f.name for f in files],
        "report": plan.report.summary(),
    }
