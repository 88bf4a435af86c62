"""Random rotation axes and angles: how often the planners find a verified plan, and why not.

For each trial (seeded) a random axis and an angle, planned with the decomposed planner
(Algorithm 9) under the thesis contact rule and with contact selection. Prints each
outcome and the success rate per contact rule; failures are the planners' named errors
(which finger, which subsegment, what went wrong).

Run: python examples/sweep_random_axes.py [--trials 6] [--seed 1]
"""

import argparse
import math
from collections import Counter

import numpy as np

from fingerplan.errors import PlanningError
from fingerplan.manipulation.planners import ManipulationSetup, PlannerSettings, plan_decomposed
from fingerplan.manipulation.tasks import rotation_task

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--trials", type=int, default=6)
parser.add_argument("--seed", type=int, default=1)
args = parser.parse_args()

rng = np.random.default_rng(args.seed)
setup = ManipulationSetup()
wins: Counter[str] = Counter()
reasons: dict[str, Counter[str]] = {"thesis": Counter(), "selected": Counter()}
for trial in range(args.trials):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = float(rng.choice([15.0, 30.0, 45.0]))
    for rule in ("thesis", "selected"):
        settings = PlannerSettings(dt=0.05, contacts=rule)
        try:
            plan = plan_decomposed(rotation_task(axis, math.radians(angle)), setup, settings)
            wins[rule] += 1
            outcome = f"verified, drift {plan.report.max_contact_drift:.1e} m"
        except PlanningError as exc:
            kind = type(exc).__name__
            reasons[rule][kind] += 1
            outcome = f"{kind}: {str(exc)[:110]}"
        print(f"trial {trial}: {angle:4.0f} deg about {np.round(axis, 3).tolist()}, {rule:8s} -> {outcome}")
for rule in ("thesis", "selected"):
    print(f"{rule:8s} contacts: {wins[rule]}/{args.trials} verified; failures {dict(reasons[rule])}")
