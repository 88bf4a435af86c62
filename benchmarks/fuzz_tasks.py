"""Random tasks: how many verify, how the others fail (by error class), and how long each takes.

Each task (seeded): a random axis, an angle drawn uniformly from ``--angles``, the planners
in turn, the egg's centre ``--height`` above the palm, contacts selected, friction
``--mu``, a time budget of ``--budget`` seconds. Every outcome is a verified plan or a
named error; anything else is counted as a traceback (there should be none). Prints the
table and writes it as JSON.

Run: python benchmarks/fuzz_tasks.py [--tasks 40] [--seed 1] [--angles 10 120] [--height 0.7]
     [--mu 1.0] [--budget 120] [--out benchmarks/fuzz.json]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--angles", type=float, nargs=2, default=[10.0, 120.0], help="angle range [deg]")
    parser.add_argument("--height", type=float, default=0.7)
    parser.add_argument("--mu", type=float, default=1.0)
    parser.add_argument("--budget", type=float, default=120.0, help="time budget per task [s]")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/fuzz.json"))
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    setup = fp.ManipulationSetup(stability=fp.StabilitySpec(mu=args.mu))
    settings = fp.PlannerSettings(contacts=fp.SelectedContacts(), dt=0.05)
    planners = sorted(fp.PLANNERS)
    outcomes: Counter[str] = Counter()
    rows = []
    for k in range(args.tasks):
        axis = rng.normal(size=3)
        angle = float(rng.uniform(*args.angles))
        planner = planners[k % len(planners)]
        task = fp.rotation_task(axis, math.radians(angle), position=[0.0, 0.0, args.height])
        start = time.perf_counter()
        try:
            plan = fp.plan(task, setup, planner, settings, fp.PlanningContext(time_budget=args.budget))
            outcome = "verified" if plan.report.ok else "returned unverified"
        except fp.FingerplanError as exc:
            outcome = type(exc).__name__
        except Exception:  # a traceback: counted, shown, and the sweep goes on
            outcome = "traceback"
            traceback.print_exc()
        seconds = time.perf_counter() - start
        outcomes[outcome] += 1
        rows.append({"axis": axis.tolist(), "angle_deg": angle, "planner": planner, "outcome": outcome, "s": seconds})
        print(f"{k + 1:3d} {planner:10s} {angle:6.1f} deg  {outcome:24s} {seconds:7.1f} s", flush=True)
    times = [r["s"] for r in rows]
    summary = {
        "tasks": args.tasks,
        "settings": {"height": args.height, "mu": args.mu, "budget_s": args.budget, "angles_deg": args.angles},
        "outcomes": dict(outcomes),
        "verified_share": outcomes["verified"] / max(1, args.tasks),
        "time_s": {
            "median": statistics.median(times) if times else 0.0,
            "p90": float(np.percentile(times, 90)) if times else 0.0,
            "max": max(times, default=0.0),
        },
        "over_budget": sum(t > args.budget for t in times),
        "rows": rows,
    }
    print(json.dumps({k: v for k, v in summary.items() if k != "rows"}, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
