"""Full turns of the egg about (1, 1, 1): 360 and 720 degrees, every phase verified.

At the thesis position (the egg centred at the palm origin) no hand of this layout can turn
the egg all the way: past about 130 degrees the egg reaches finger 1's base (at 180
degrees the base is 0.15 m inside it), and the planners refuse such a task up front with
the finger, the path parameter and the distance. With the centre raised 0.7 above the palm
every base stays clear; contact selection (``PlannerSettings(contacts=SelectedContacts())``)
re-chooses the contacts at every 2-degree subsegment end, so that each three-finger grasp
is in force closure against the stated disturbance with its forces within 5 x the weight
(rubber fingertips, mu 1.0: with 0.5 the reachable contacts on the tilted egg lie below
its centre past about 40 degrees, where a grasp only supports it; with 0.8 the selection
finds no grasp at 214 degrees), every finger can reach its next contact
within its joint limits, and the links stay clear. Prints the verifier's figures and the
per-phase stability, and writes the figures, the plan (JSON) and, with ``--html``, a
playback page.

Run: python examples/egg_full_turns.py [--turns 1 2] [--planner decomposed] [--out out/full_turns] [--html]
(CI runs the short mode, 36 degrees: --turns 0.1; the test suite turns the raised egg 120 degrees.)
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from fingerplan.demo import plan_summary, write_plan_outputs
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.contact_selection import SelectedContacts
from fingerplan.manipulation.planners import PLANNERS
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.model.stability import StabilitySpec

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument(
    "--turns", type=float, nargs="+", default=[1, 2], help="turns to plan (default 1 2; CI's short mode: 0.1)"
)
parser.add_argument("--planner", choices=sorted(PLANNERS), default="decomposed")
parser.add_argument("--height", type=float, default=0.7, help="height of the egg's centre above the palm [m]")
parser.add_argument("--out", type=Path, default=Path("out/full_turns"))
parser.add_argument("--html", action="store_true", help="also write a playback page (at most 60 s long)")
parser.add_argument("--mu", type=float, default=1.0, help="friction coefficient of the fingertips on the egg")
args = parser.parse_args()

axis = np.ones(3) / np.sqrt(3.0)
# A 1 kg egg, rubber fingertips (mu 1.0): every grasp must resist 0.1 x its weight (and
# that force x the egg's radius as a torque) along every axis with at most 5 x its weight
# at a contact and the joints within their 150 N m.
setup = ManipulationSetup(stability=StabilitySpec(mu=args.mu, mass=1.0))
settings = PlannerSettings(contacts=SelectedContacts(), dt=0.05)
try:
    PLANNERS[args.planner].plan(rotation_task(axis, 2 * math.pi), setup, settings)
except GraspUnreachableError as exc:
    print(f"at the palm origin: refused: {exc}")

args.out.mkdir(parents=True, exist_ok=True)
summary = {}
for turns in args.turns:
    task = rotation_task(axis, 2 * math.pi * turns, position=[0.0, 0.0, args.height])
    t0 = time.perf_counter()
    plan = PLANNERS[args.planner].plan(task, setup, settings)
    seconds = time.perf_counter() - t0
    rep = plan.report
    holding = [s for s in rep.stability if len(s.fingers) == 3]
    margins = np.array([s.margin for s in holding])
    print(f"\n{task.description} with {plan.planner}, centre {args.height} m above the palm: verified")
    print(rep.summary())
    print(
        f"three-finger phases: {len(holding)}, all hold as required: {all(s.holds for s in holding)}; force-closure "
        f"margin min {margins.min():.3f}, median {np.median(margins):.3f}; planning {seconds:.0f} s"
    )
    name = f"{args.planner}_{round(360 * turns)}"
    files = write_plan_outputs(plan, setup, name, args.out, html=args.html)
    summary[name] = plan_summary(plan, seconds) | {"files": [f.name for f in files]}
    print("wrote " + ", ".join(str(f) for f in files))
(args.out / "summary.json").write_text(json.dumps(summary, indent=2))
