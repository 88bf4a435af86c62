"""How to: rotate the object about any axis, check the plan, save and play it back.

Plans a 10-degree turn of the egg about the palm's y axis with the decomposed planner
(Algorithm 9), prints the verifier's report, writes the plan (JSON) and a self-contained
playback page that starts playing when opened.

Run: python examples/howto_rotate_any_axis.py [--out out/howto]
"""

import argparse
import math
from pathlib import Path

import fingerplan as fp
from fingerplan.viz.playback import save_html

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/howto"))
args = parser.parse_args()

setup = fp.ManipulationSetup()  # the thesis hand and the egg; any Hand and GraspedObject work
task = fp.rotation_task(axis=(0.0, 1.0, 0.0), angle=math.radians(10.0))  # any axis, any angle
plan = fp.plan(task, setup, planner="decomposed", settings=fp.PlannerSettings(dt=0.05))
print(plan.report.summary())  # a plan is returned only if it passed the verifier

fp.export_plan(plan, args.out / "rotate_y_10.json")  # re-verify later: fingerplan verify rotate_y_10.json
save_html(plan, setup, args.out / "rotate_y_10.html", play=True)  # open it in a browser
# Live instead, in a local meshcat server:
#     with PlaybackScene(plan, setup) as scene: print(scene.play()); input("Enter to stop")
print(f"wrote {args.out}/rotate_y_10.json and .html")
