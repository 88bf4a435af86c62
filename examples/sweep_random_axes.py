"""Random rotation axes and angles: how often the planners find a verified plan, and why not.

For each trial (seeded) a random axis and an angle drawn from ``--angles``, planned with
the chosen planner under each contact rule of ``--rules`` (the thesis rule and contact
selection), the egg's centre ``--height`` above the palm, all through
`fingerplan.batch.plan_many` on a local Dask cluster (``--workers``, default the
cores; ``--scheduler tcp://host:8786`` for a running one). Prints each outcome and the
success rate per rule; failures are the planners' named errors (which finger, which
subsegment, what went wrong), tallied by kind. The plans, the results and a summary are
in ``--out``; running it again resumes (finished tasks are skipped).

Run: python examples/sweep_random_axes.py [--trials 6] [--seed 1] [--angles 15 30 45] [--height 0]
     [--rules thesis selected] [--planner decomposed] [--workers 2] [--out out/sweep]
(CI runs three trials: --trials 3.)
"""

import argparse
from collections import Counter
from pathlib import Path

from fingerplan.batch import plan_many, random_tasks
from fingerplan.manipulation.planners import PLANNERS

if __name__ == "__main__":  # the local cluster's workers import this file again
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--angles", type=float, nargs="+", default=[15.0, 30.0, 45.0], help="angles to draw [deg]")
    parser.add_argument("--height", type=float, default=0.0, help="height of the egg's centre above the palm [m]")
    parser.add_argument("--rules", nargs="+", choices=["thesis", "selected"], default=["thesis", "selected"])
    parser.add_argument("--planner", choices=sorted(PLANNERS), default="decomposed")
    parser.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    parser.add_argument("--scheduler", default=None, help="a running Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--out", type=Path, default=Path("out/sweep"))
    args = parser.parse_args()

    specs = random_tasks(
        args.trials, args.seed, args.angles, [args.planner], args.rules, (0.0, 0.0, args.height), rate_hz=20.0
    )
    results = plan_many(specs, args.out, client=args.scheduler, workers=args.workers, progress=False)
    wins: Counter[str] = Counter()
    reasons: dict[str, Counter[str]] = {rule: Counter() for rule in args.rules}
    for r in results:
        t = r.task
        rule = t["contacts"]
        about = [round(a, 3) for a in t["axis"]]
        if r.verified:
            wins[rule] += 1
            outcome = f"verified, slip {r.figures.get('max_contact_slip_m', float('nan')):.1e} m"
        else:
            reasons[rule][r.status] += 1
            outcome = f"{r.status}: {r.message[:150]}"
        print(f"{r.name}: {t['angle_deg']:4.0f} deg about {about}, {rule:8s} -> {outcome} ({r.seconds:.0f} s)")
    for rule in args.rules:
        print(f"{rule:8s} contacts: {wins[rule]}/{args.trials} verified; failures {dict(reasons[rule])}")
    print(f"wrote {args.out}/ (results/, plans/, summary.csv, summary.png)")
