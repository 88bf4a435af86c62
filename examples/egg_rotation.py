"""The thesis' egg rotation (Section 4.3) with the three fitted planners, every plan verified.

The egg turns about (1, 1, 1) with its position fixed, in subsegments; at the end of every
subsegment the contacts are back on the lines x = +-y of the palm plane. Each planner's
plan is replayed through Pinocchio and coal by the verifier, whose report is printed. The
same job as `fingerplan demo`; it writes into --out, per planner: Figures 4.7, 4.10 (or
4.18 for Algorithm 9) and 4.11 as PNG, the meshcat playback as HTML, the plan as JSON,
and summary.json.

Run: python examples/egg_rotation.py [--angle 30] [--axis 1,1,1] [--out out/egg]
"""

import argparse
import math
from pathlib import Path

from fingerplan.demo import run_demo
from fingerplan.manipulation.settings import PlannerSettings

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--angle", type=float, default=30.0, help="rotation angle [deg]")
parser.add_argument("--axis", default="1,1,1", help="rotation axis in the palm frame")
parser.add_argument("--step", type=float, default=2.0, help="largest rotation of a subsegment [deg]")
parser.add_argument("--out", type=Path, default=Path("out/egg"), help="output folder")
args = parser.parse_args()

summary = run_demo(
    args.out,
    args.angle,
    [float(a) for a in args.axis.split(",")],
    settings=PlannerSettings(max_step=math.radians(args.step)),
)
print(f"task: {summary['task']}")
for s in summary["plans"].values():
    print(f"\n== {s['planner']}: {s['subsegments']} subsegments, phases {s['phases']}, {s['planning_time_s']:.1f} s")
    print(s["report"])
    print("stability per phase (force-closure margin of the contacts; * = three fingers), by subsegment:")
    by_sub: dict[int, list[str]] = {}
    for st in s["stability"]:
        mark = "*" if len(st["fingers"]) == 3 else ""
        by_sub.setdefault(st["subsegment"], []).append(f"{st['margin']:.3f}{mark}" if st["holds"] else "FAILS")
    for sub, margins in sorted(by_sub.items()):
        print(f"  {sub:3d}: " + " ".join(margins))
    print("files: " + ", ".join(s["files"]))
