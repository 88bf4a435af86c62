"""Sweep throughput: tasks per minute with 1 worker (in-process) and with a local Dask cluster of 2.

The same seeded tasks (random axes, angles drawn from ``--angles``, the decomposed planner,
the thesis contacts, the egg at the palm origin) run ``--repeats`` times per worker count,
each into a fresh folder; the JSON gives the median and the spread of the wall times and
tasks per minute, side by side. BLAS runs one thread per process (the workers' default
too), so two workers on two cores is a fair doubling.

Run: python benchmarks/bench_sweep.py [--tasks 8] [--angles 5 10] [--repeats 3] [--out benchmarks/sweep.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

from fingerplan.batch import plan_many, random_tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--angles", type=float, nargs="+", default=[5.0, 10.0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/sweep.json"), help="the committed one: benchmarks/sweep.json"
    )
    args = parser.parse_args()
    specs = random_tasks(args.tasks, seed=7, angles=args.angles, rate_hz=20.0)
    rows = {}
    for workers in args.workers:
        walls, verified = [], []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                results = plan_many(specs, tmp, workers=workers, progress=False)
                walls.append(time.perf_counter() - t0)
                verified.append(sum(r.verified for r in results))
        per_min = [60.0 * len(specs) / w for w in walls]
        rows[str(workers)] = {
            "wall_s": {"median": statistics.median(walls), "min": min(walls), "max": max(walls)},
            "tasks_per_minute": {
                "median": statistics.median(per_min),
                "p10": float(np.percentile(per_min, 10)),
                "p90": float(np.percentile(per_min, 90)),
            },
            "verified": verified,
        }
        print(f"{workers} worker(s): {statistics.median(per_min):.1f} tasks/min (median of {args.repeats})", flush=True)
    base = rows[str(args.workers[0])]["tasks_per_minute"]["median"]
    for workers in args.workers:
        rows[str(workers)]["speedup"] = rows[str(workers)]["tasks_per_minute"]["median"] / base
    out = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "blas_threads": 1},
        "tasks": len(specs),
        "angles_deg": args.angles,
        "repeats": args.repeats,
        "workers": rows,
    }
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":  # the local cluster's workers import this file again
    main()
