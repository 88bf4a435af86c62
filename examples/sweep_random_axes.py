"""Random rotation axes and angles: how often the planners find a verified plan, and why not.

For each trial (seeded) a random axis and an angle drawn from ``--angles``, planned with
the chosen planner under each contact rule of ``--rules`` (the thesis rule and contact
selection), the egg's centre ``--height`` above the palm. Prints each outcome and the
success rate per rule; failures are the planners' named errors (which finger, which
subsegment, what went wrong), tallied by kind and finger.

Run: python examples/sweep_random_axes.py [--trials 6] [--seed 1] [--angles 15 30 45] [--height 0]
     [--rules thesis selected] [--planner decomposed]
"""

import argparse
import math
import time
from collections import Counter

import numpy as np

from fingerplan.errors import PlanningError
from fingerplan.manipulation.planners import PLANNERS
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--trials", type=int, default=6)
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--angles", type=float, nargs="+", default=[15.0, 30.0, 45.0], help="angles to draw from [deg]")
parser.add_argument("--height", type=float, default=0.0, help="height of the egg's centre above the palm [m]")
parser.add_argument("--rules", nargs="+", choices=["thesis", "selected"], default=["thesis", "selected"])
parser.add_argument("--planner", choices=sorted(PLANNERS), default="decomposed")
args = parser.parse_args()

rng = np.random.default_rng(args.seed)
setup = ManipulationSetup()
wins: Counter[str] = Counter()
reasons: dict[str, Counter[str]] = {rule: Counter() for rule in args.rules}
for trial in range(args.trials):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = float(rng.choice(args.angles))
    task = rotation_task(axis, math.radians(angle), position=[0.0, 0.0, args.height])
    for rule in args.rules:
        settings = PlannerSettings(dt=0.05, contacts=rule)
        t0 = time.perf_counter()
        try:
            plan = PLANNERS[args.planner](task, setup, settings)
            wins[rule] += 1
            outcome = f"verified, drift {plan.report.max_contact_drift:.1e} m"
        except PlanningError as exc:
            finger = getattr(exc, "finger", None)
            kind = type(exc).__name__ + (f" (finger {finger})" if finger else "")
            reasons[rule][kind] += 1
            outcome = f"{kind}: {str(exc)[:150]}"
        seconds = time.perf_counter() - t0
        about = np.round(axis, 3).tolist()
        print(f"trial {trial}: {angle:4.0f} deg about {about}, {rule:8s} -> {outcome} ({seconds:.0f} s)", flush=True)
for rule in args.rules:
    print(f"{rule:8s} contacts: {wins[rule]}/{args.trials} verified; failures {dict(reasons[rule])}")
