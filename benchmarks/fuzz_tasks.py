"""Random tasks at the defaults a user gets: how many verify, how many are refused up front, how the rest fail.

Each task (seeded): an object drawn from ``--objects`` (the egg, a sphere, an ellipsoid at
their default sizes), a random axis, an angle drawn uniformly from ``--angles``, the
object's centre at a height drawn from ``--heights`` and off the palm's z axis by up to
``--off-centre``, the planners in turn; every setting at its default (friction 0.5, the
auto contact rule, the default steps), a time budget of ``--budget`` seconds.

Outcomes:

* ``verified``: a plan that passed the verifier;
* ``refused``: refused before any planning with a reason that is a proof of
  infeasibility (the object out of a finger's reach, or a finger's base inside it:
  `ManipulationSetup.check_bases_clear()`); the reason is kept;
* ``failed``: a named planning error after planning started (its class is kept);
* ``traceback``: anything else (there should be none).

Prints a line per task and the table (shares, and median and 90th percentile planning
time per planner) and writes it as JSON.

Run: python benchmarks/fuzz_tasks.py [--tasks 30] [--seed 1] [--angles 10 120]
     [--heights 0.3 0.7] [--off-centre 0.1] [--objects egg sphere ellipsoid]
     [--budget 300] [--out benchmarks/fuzz.json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
import traceback
from collections import Counter
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

import fingerplan as fp
from fingerplan.errors import OutOfReachError
from fingerplan.manipulation.pipeline import subsegment_ends
from fingerplan.model.objects import named_surface


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--angles", type=float, nargs=2, default=[10.0, 120.0], help="angle range [deg]")
    parser.add_argument("--heights", type=float, nargs=2, default=[0.3, 0.7], help="centre height range [m]")
    parser.add_argument("--off-centre", type=float, default=0.1, help="largest distance off the z axis [m]")
    parser.add_argument("--objects", nargs="+", default=["egg", "sphere", "ellipsoid"])
    parser.add_argument("--budget", type=float, default=300.0, help="time budget per task [s]")
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/fuzz.json"), help="the committed one: benchmarks/fuzz.json"
    )
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    setups = {name: fp.ManipulationSetup(obj=fp.GraspedObject(named_surface(name))) for name in args.objects}
    settings = fp.PlannerSettings()  # the defaults: the auto contact rule, 2-degree steps
    planners = sorted(fp.PLANNERS)
    rows = []
    for k in range(args.tasks):
        name = args.objects[int(rng.integers(len(args.objects)))]
        axis = rng.normal(size=3)
        angle = float(rng.uniform(*args.angles))
        off, heading = rng.uniform(0.0, args.off_centre), rng.uniform(0.0, 2 * math.pi)
        position = [off * math.cos(heading), off * math.sin(heading), float(rng.uniform(*args.heights))]
        planner = planners[k % len(planners)]
        setup = setups[name]
        task = fp.rotation_task(axis, math.radians(angle), position=position)
        start = time.perf_counter()
        reason = ""
        try:
            setup.check_bases_clear(task, subsegment_ends(task, settings.resolve(setup.length_scale)))
        except OutOfReachError as exc:
            outcome, reason = "refused", str(exc)
        else:
            try:
                plan = fp.plan(task, setup, planner, settings, fp.PlanningContext(time_budget=args.budget))
                outcome = "verified" if plan.report.ok else "returned unverified"
            except fp.FingerplanError as exc:
                outcome, reason = f"failed: {type(exc).__name__}", str(exc)
            except Exception:  # a traceback: counted, shown, and the sweep goes on
                outcome = "traceback"
                traceback.print_exc()
        seconds = time.perf_counter() - start
        rows.append(
            {
                "object": name,
                "axis": axis.tolist(),
                "angle_deg": angle,
                "position": position,
                "planner": planner,
                "outcome": outcome,
                "reason": reason,
                "s": seconds,
            }
        )
        print(f"{k + 1:3d} {name:9s} {planner:10s} {angle:6.1f} deg  {outcome:34s} {seconds:7.1f} s", flush=True)
    outcomes = Counter(r["outcome"] for r in rows)
    failed = sum(n for o, n in outcomes.items() if o.startswith("failed") or o in ("traceback", "returned unverified"))
    per_planner = {
        p: {
            "tasks": sum(r["planner"] == p for r in rows),
            "verified": sum(r["planner"] == p and r["outcome"] == "verified" for r in rows),
            "median_s": statistics.median([r["s"] for r in rows if r["planner"] == p] or [0.0]),
            "p90_s": _percentile([r["s"] for r in rows if r["planner"] == p], 90),
            "median_verified_s": statistics.median(
                [r["s"] for r in rows if r["planner"] == p and r["outcome"] == "verified"] or [0.0]
            ),
        }
        for p in planners
    }
    summary = {
        "tasks": args.tasks,
        "settings": {
            "heights_m": args.heights,
            "off_centre_m": args.off_centre,
            "angles_deg": args.angles,
            "objects": args.objects,
            "budget_s": args.budget,
            "mu": fp.StabilitySpec().mu,
            "contacts": settings.contacts.name,
            "seed": args.seed,
        },
        "outcomes": dict(outcomes),
        "verified_or_refused_share": (outcomes["verified"] + outcomes["refused"]) / max(1, args.tasks),
        "failed_share": failed / max(1, args.tasks),
        "per_planner": per_planner,
        "rows": rows,
    }
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
