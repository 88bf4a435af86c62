"""Closed loop beside open loop in perturbed MuJoCo worlds: how often each ends within 1 degree; re-plan speed.

Set-ups (``--setup``):

* ``egg``: the thesis hand and egg at the defaults (friction 0.5, 1 kg, gravity along -z),
  30 degrees about a random axis per trial (planned per trial);
* ``allegro``: the right Allegro hand and its ball of 35 mm radius (90 g at 500 kg/m^3), friction
  0.8 (the set-up of the first measurements, when its turns planned from 0.8 only; its turn
  about z now plans at the default 0.5 too: docs/hands.md), 15 degrees about z.

Each trial (seeded) draws a friction scale uniform in 0.6-1.4, a mass scale uniform in
0.7-1.3 and, in a third of the trials, a horizontal push of ``--push`` times the object's
weight for 0.2 s at a time uniform within the plan's duration
([`Perturbation.sample()`][fingerplan.execute.perturb.Perturbation.sample]). The first plan
is the loop's own ([`first_plan()`][fingerplan.execute.loop.first_plan]: at the loop's
friction margin, 0.7 of the stated coefficient); it runs open loop (nothing corrected) and
closed loop ([`execute()`][fingerplan.execute.loop.execute], every setting at its default)
in the same perturbed world. Success: the final orientation error within 1 degree and no drop. Re-plans'
real-time factor: CPU time of the re-plan over the execution time of the subsegment it follows.

Prints a line per trial and the summary; writes every trial and the summary as JSON.

Run: python benchmarks/bench_closed_loop.py --setup egg [--trials 50] [--seed 0] [--push 2]
     [--out benchmarks/closed_loop_egg.json]
     (one run a core, e.g. ``--seed 0 --trials 25`` and ``--seed 25 --trials 25``; then
     ``--setup egg --merge A.json B.json --out C.json`` makes one result of them)
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

import fingerplan as fp
from fingerplan.execute import Perturbation, execute, first_plan
from fingerplan.execute.mujoco_hand import MujocoHand, open_loop
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene


def _setup(name: str) -> tuple[fp.ManipulationSetup, list[float], float]:
    """The set-up, the object's centre and the turn [deg]."""
    if name == "egg":
        return fp.ManipulationSetup(), [0.0, 0.0, 0.0], 30.0
    setup, centre = hand_scene("allegro-right", PhysicalSettings(mu=0.8))
    return setup, list(centre), 15.0


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p90": None, "worst": None}
    return {
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "worst": float(np.max(values)),
    }


def summarise(rows: list[dict], setup: str, angle: float, tolerance: float, push: float) -> dict:
    """The result: the set-up, each loop's successes, drops and final errors, the re-plans' speed, every row."""
    ran = [r for r in rows if r.get("planned")]
    summary = {
        "setup": setup,
        "angle_deg": angle,
        "trials": len(rows),
        "planned": len(ran),
        "tolerance_deg": tolerance,
        "push_weights": push,
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
    }
    for loop in ("open", "closed"):
        errors = [r[loop]["final_error_deg"] for r in ran]
        summary[loop] = {
            "success": sum(r[loop]["ok"] for r in ran),
            "success_share": (sum(r[loop]["ok"] for r in ran) / len(ran)) if ran else None,
            "drops": sum(r[loop]["dropped"] for r in ran),
            "final_error_deg": _stats(errors),
        }
    factors = [f for r in ran for f in r["closed"]["realtime_factors"]]
    summary["closed"]["realtime_factor"] = _stats(factors) | {"replans": len(factors)}
    summary["closed"]["over_quarter"] = sum(f > 0.25 for f in factors)
    summary["rows"] = rows
    return summary


def merged(parts: list[Path], setup: str) -> dict:
    """One result of runs of consecutive seeds (``--seed`` and ``--trials`` apart, e.g. one a core), by seed.

    The parts must be of ``setup`` and agree in their settings; their commits (where they
    name one) are kept, as one or as a list where they differ.
    """
    results = [json.loads(part.read_text()) for part in parts]
    first = results[0]
    keys = ("setup", "angle_deg", "tolerance_deg", "push_weights")
    if any(tuple(r[k] for k in keys) != tuple(first[k] for k in keys) for r in results) or first["setup"] != setup:
        raise SystemExit(f"--merge: the parts differ in {keys}, or are not of --setup {setup}")
    rows = sorted((row for r in results for row in r["rows"]), key=lambda row: row["seed"])
    if len({row["seed"] for row in rows}) != len(rows):
        raise SystemExit("--merge: the parts share seeds")
    rows = [row | {"trial": k} for k, row in enumerate(rows)]
    commits = sorted({r["commit"] for r in results if "commit" in r})
    commit = {} if not commits else {"commit": commits[0] if len(commits) == 1 else commits}
    return summarise(rows, *(first[k] for k in keys)) | commit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setup", choices=["egg", "allegro"], required=True)
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--push", type=float, default=2.0, help="push force as a multiple of the object's weight")
    parser.add_argument("--tolerance", type=float, default=1.0, help="success: final error within this [deg]")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument(
        "--merge", type=Path, nargs="+", default=None, help="result files to merge into --out, and stop"
    )
    args = parser.parse_args()
    out = args.out or Path(f"out/bench/closed_loop_{args.setup}.json")  # the committed one: benchmarks/...
    if args.merge:
        result = merged(args.merge, args.setup)
        print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=2))
        out.write_text(json.dumps(result, indent=2) + "\n")
        return

    setup, centre, angle = _setup(args.setup)
    weight = setup.stability.mass * float(np.linalg.norm(setup.stability.gravity))
    rows = []
    for k in range(args.trials):
        seed = args.seed + k
        rng = np.random.default_rng(10_000 + seed)
        axis = rng.normal(size=3) if args.setup == "egg" else np.array([0.0, 0.0, 1.0])
        task = fp.rotation_task(axis, math.radians(angle), position=centre)
        row: dict = {"trial": k, "seed": seed, "axis": (axis / np.linalg.norm(axis)).tolist()}
        t0 = time.process_time()
        try:
            plan = first_plan(task, setup, "decomposed")  # at the loop's friction margin, as execute() plans
        except fp.PlanningError as exc:
            row |= {"planned": False, "reason": f"{type(exc).__name__}: {exc}"[:300]}
            rows.append(row)
            print(f"trial {k}: no first plan: {row['reason'][:120]}", flush=True)
            continue
        row["plan_cpu_s"] = time.process_time() - t0
        pert = Perturbation.sample(
            seed, push_force=args.push * weight, push_window=(0.0, float(plan.joints.t[-1] - plan.joints.t[0]))
        )
        w0 = time.perf_counter()
        lost = open_loop(setup, plan, perturbation=pert)
        row["open_wall_s"] = time.perf_counter() - w0
        w0, c0 = time.perf_counter(), time.process_time()
        done = execute(task, MujocoHand(setup, perturbation=pert), setup, "decomposed", first=plan)
        row["closed_wall_s"], row["closed_cpu_s"] = time.perf_counter() - w0, time.process_time() - c0
        rtf = done.realtime_factors()
        row |= {
            "planned": True,
            "perturbation": {"friction": pert.friction, "mass": pert.mass, "push_N": float(np.linalg.norm(pert.push))},
            "open": {
                "final_error_deg": lost["final_error_deg"],
                "dropped": lost["dropped"],
                "ok": (not lost["dropped"]) and lost["final_error_deg"] <= args.tolerance,
            },
            "closed": {
                "final_error_deg": done.final_error_deg,
                "dropped": done.dropped,
                "ok": done.ok,
                "replans": done.replans,
                "pieces": len(done.steps),
                "stopped": done.stopped,
                "realtime_factors": rtf,
            },
        }
        rows.append(row)
        print(
            f"trial {k}: friction x{pert.friction:.2f}, mass x{pert.mass:.2f}, push {np.linalg.norm(pert.push):.1f} N: "
            f"open {lost['final_error_deg']:.3f} deg{' DROPPED' if lost['dropped'] else ''}, closed "
            f"{done.final_error_deg:.3f} deg{' DROPPED' if done.dropped else ''} ({done.replans} re-plans, "
            f"worst RTF {max(rtf) if rtf else 0:.3f}); {row['closed_wall_s']:.0f} s",
            flush=True,
        )
    summary = summarise(rows, args.setup, angle, args.tolerance, args.push)
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}, indent=2))
    out.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
