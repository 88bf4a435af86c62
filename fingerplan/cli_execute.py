"""``fingerplan execute``: a task run in a closed loop in MuJoCo, perturbed, beside the open loop (`run()`).

Each trial builds a [`MujocoHand`][fingerplan.execute.mujoco_hand.MujocoHand] in a world
changed by ``--perturb`` (its noise and push direction drawn from the trial's seed), runs
[`execute()`][fingerplan.execute.loop.execute] from one first plan (planned once for all trials)
and, with ``--open-loop``, that plan without feedback in the same world; it writes the
trial's outputs ([`fingerplan.execute.outputs`][fingerplan.execute.outputs]) into ``--out``
(``--trials`` above 1: ``trial_000/``, ... and ``trials.json``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan._io import atomic_write_all, check_writable
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.planners import Planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask

__all__ = ["run", "run_file"]


def _outputs(out: Path, trials: int, html: bool) -> list[Path]:
    """Every file the command may write (checked before any work)."""
    names = ["execution.json", "execution.png"] + (["playback.html"] if html else [])
    folders = [out] if trials == 1 else [out / f"trial_{k:03d}" for k in range(trials)]
    return [f / n for f in folders for n in names] + ([out / "trials.json"] if trials > 1 else [])


def _progress(args: argparse.Namespace) -> Callable[[Any], None] | None:
    """A step's line on standard error as it is taken (not with --json or --quiet)."""
    if args.json or getattr(args, "quiet", False):
        return None
    return lambda step: print("  " + step.line(), file=sys.stderr, flush=True)


def run(
    args: argparse.Namespace,
    setup: ManipulationSetup,
    task: ObjectTask,
    planner: Planner,
    settings: PlannerSettings,
    context: PlanningContext,
) -> tuple[int, str]:
    """Run ``args.trials`` executions of ``task``; the exit code (0: every trial within the tolerance) and a summary."""
    from fingerplan.execute import ExecuteSettings, Perturbation, execute, first_plan
    from fingerplan.execute.mujoco_hand import MujocoHand, open_loop
    from fingerplan.execute.outputs import execution_files, write_execution
    from fingerplan.sim import SimSettings

    if args.trials < 1 or args.trials > 1000:
        raise InvalidInputError(f"--trials must be between 1 and 1000, got {args.trials}", args.trials)
    for path in _outputs(args.out, args.trials, args.html):
        check_writable(path, "execution output (--out)")
    base = Perturbation.parse(args.perturb or "", args.seed)  # a malformed --perturb fails before any work
    options = ExecuteSettings(tolerance_deg=args.tolerance, horizon=args.horizon)
    sim = SimSettings(control_rate=args.sim_rate)
    t0 = time.process_time()
    first = first_plan(task, setup, planner, settings, options, context)
    first_cpu = time.process_time() - t0
    rows: list[dict[str, Any]] = []
    lines: list[str] = []
    for k in range(args.trials):
        seed = args.seed + k
        pert = Perturbation.parse(args.perturb or "", seed) if k else base
        hand = MujocoHand(setup, sim, pert)
        done = execute(task, hand, setup, planner, settings, options, first=first, on_step=_progress(args))
        beside = open_loop(setup, first, sim, pert) if args.open_loop else None
        folder = args.out if args.trials == 1 else args.out / f"trial_{k:03d}"
        extra = {"perturbation": pert.to_dict()}
        write_execution(folder, execution_files(folder, done, setup, hand, beside, args.html, extra))
        rtf = done.realtime_factors()
        row = {
            "trial": k,
            "seed": seed,
            "perturbation": pert.to_dict(),
            "ok": done.ok,
            "final_error_deg": done.final_error_deg,
            "dropped": done.dropped,
            "replans": done.replans,
            "realtime_factor_median": float(np.median(rtf)) if rtf else None,
            "realtime_factor_worst": max(rtf) if rtf else None,
            "stopped": done.stopped,
        }
        if beside is not None:
            row |= {"open_loop_final_error_deg": beside["final_error_deg"], "open_loop_dropped": beside["dropped"]}
        rows.append(row)
        open_text = (
            ""
            if beside is None
            else f"; open loop {beside['final_error_deg']:.3f} deg" + (" (dropped)" if beside["dropped"] else "")
        )
        lines.append(f"trial {k} (seed {seed}): " + done.summary().replace("\n", "; ") + open_text)
    ok = sum(r["ok"] for r in rows)
    head = f"first plan: {first.subsegments} subsegments in {first_cpu:.1f} s CPU ({first.planner})"
    tail = f"{ok} of {len(rows)} trials within {args.tolerance:g} deg; wrote {args.out}/"
    if args.trials > 1:
        summary = {"trials": rows, "within_tolerance": ok, "tolerance_deg": args.tolerance}
        atomic_write_all({args.out / "trials.json": (json.dumps(summary, indent=2, default=float) + "\n").encode()})
    if args.json:
        return (0 if ok == len(rows) else 1), json.dumps({"first_plan_cpu_s": first_cpu, "trials": rows}, default=float)
    return (0 if ok == len(rows) else 1), "\n".join([head, *lines, tail])


def run_file(args: argparse.Namespace, loaded: Any, setup: ManipulationSetup, sim: Any) -> tuple[int, str]:
    """``simulate PLAN --closed-loop``: the plan file as the first plan, re-planned as its own planner would."""
    from fingerplan.execute import ExecuteSettings, Perturbation, execute
    from fingerplan.execute.from_file import from_file
    from fingerplan.execute.mujoco_hand import MujocoHand, open_loop
    from fingerplan.execute.outputs import execution_files, write_execution

    for path in _outputs(args.out, 1, args.html):
        check_writable(path, "execution output (--out)")
    pert = Perturbation.parse(args.perturb or "", args.seed)
    first, planner, settings = from_file(loaded, setup)
    hand = MujocoHand(setup, sim, pert)
    options = ExecuteSettings(tolerance_deg=1.0 if args.tolerance is None else args.tolerance)
    done = execute(first.task, hand, setup, planner, settings, options, first, _progress(args))
    beside = open_loop(setup, first, sim, pert) if args.open_loop else None
    extra = {"perturbation": pert.to_dict()}
    write_execution(args.out, execution_files(args.out, done, setup, hand, beside, args.html, extra))
    text = done.summary()
    if beside is not None:
        text += f"\nopen loop: {beside['final_error_deg']:.3f} deg" + (" (dropped)" if beside["dropped"] else "")
    if args.json:
        text = json.dumps({k: v for k, v in done.to_dict().items() if k != "observations"}, default=float)
    return (0 if done.ok else 1), text + ("" if args.json else f"\nwrote {args.out}/")
