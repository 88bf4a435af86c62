"""The full turn of issue 17: 360 degrees about (1, 1, 1), the egg raised to (0, 0, 0.7), contacts selected, 20 Hz.

The set-up of ``examples/egg_full_turns.py`` (a 1 kg egg, rubber fingertips, mu 1.0),
planned with the decomposed planner (Algorithm 9) and verified. Prints and writes (JSON)
the wall time (and the CPU time) split into contact selection and the other planning, sampling, the joint
transform and verification, with the verifier's figures, so that two versions run side by
side (e.g. ``PYTHONPATH=/path/to/old/checkout python benchmarks/bench_full_turn.py``)
can be compared on time and on what they verified.

Run: python benchmarks/bench_full_turn.py [--degrees 360] [--out benchmarks/full_turn.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

import fingerplan as fp
from fingerplan.model.stability import StabilitySpec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--degrees", type=float, default=360.0)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/bench/full_turn.json"),
        help="the committed one: benchmarks/full_turn.json",
    )
    args = parser.parse_args()

    setup = fp.ManipulationSetup(stability=StabilitySpec(mu=1.0, mass=1.0))
    settings = fp.PlannerSettings(contacts=fp.SelectedContacts(), dt=0.05)
    task = fp.rotation_task(np.ones(3), math.radians(args.degrees), position=[0.0, 0.0, 0.7])

    # Time spent choosing contacts: the contact rule's grasp() wrapped (the outermost call
    # only, should a rule ask another). It once wrapped select_contacts, which the rule no
    # longer calls: that stage read 0 s.
    selecting, depth = [0.0], [0]
    inner = fp.SelectedContacts.grasp

    def timed(self, *a, **k):
        t0 = time.perf_counter()
        depth[0] += 1
        try:
            return inner(self, *a, **k)
        finally:
            depth[0] -= 1
            if depth[0] == 0:
                selecting[0] += time.perf_counter() - t0

    fp.SelectedContacts.grasp = timed  # type: ignore[method-assign]
    c0 = time.process_time()
    t0 = time.perf_counter()
    plan = fp.plan(task, setup, "decomposed", settings)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    rep = plan.report
    stages = {k: float(v) for k, v in plan.timing.items()}
    result = {
        "machine": {"python": sys.version.split()[0], "platform": platform.platform()},
        "fingerplan": str(Path(fp.__file__).parent),
        "degrees": args.degrees,
        "total_s": total,
        "cpu_s": cpu,
        "stages_s": {"contact_selection": selecting[0], "other_planning": total - selecting[0] - sum(stages.values())}
        | stages,
        "samples": len(plan.trajectory),
        "subsegments": plan.subsegments,
        "verified": rep.ok,
        "max_contact_slip_m": rep.max_contact_slip,
        "min_stability_margin": rep.min_stability_margin,
        "max_contact_force_n": rep.max_contact_force,
        "min_link_object_m": rep.min_link_object,
        "final_rotation_error_rad": rep.final_rotation_error,
    }
    print(json.dumps(result, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
