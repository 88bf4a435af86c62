"""The egg rotation under physics: each planner's plan replayed in MuJoCo (docs/simulation.md).

Plans the thesis' egg rotation (30 degrees about (1, 1, 1), thesis contacts) with the
three fitted planners, replays each plan in MuJoCo (servos following the time law, the
planned contact forces as feed-forward torques) and prints what the object did: final and
largest orientation error, position error, slip, contact events, and where it departs
from the plan. Writes each report, figure, MJCF model and the playback with the simulated
object into ``--out``.

``--tip-radius R`` plans and replays with the thesis hand's fingertip spheres of radius R
(and link capsules of at most 0.8 R) instead of 30 mm and 20 mm: the fingertips' rolling,
which the plan's point-contact model does not have, shrinks with R (docs/simulation.md).

Needs the ``sim`` extra: ``pip install "fingerplan[sim]"``.
Run: python examples/simulate_egg.py [--out out/sim] [--quick] [--tip-radius 0.005]
(--quick: 10 degrees, one planner)
"""

import argparse
import math
import time
from pathlib import Path

import fingerplan as fp
from fingerplan.model.hand import load_thesis_hand
from fingerplan.sim import build_model, simulate_plan
from fingerplan.sim.outputs import write_simulation

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/sim"))
parser.add_argument("--quick", action="store_true", help="10 degrees with the decomposed planner only (CI)")
parser.add_argument("--tip-radius", type=float, default=None, help="fingertip sphere radius [m] (default 0.03)")
args = parser.parse_args()


angle = 10.0 if args.quick else 30.0
planners = ["decomposed"] if args.quick else ["stratified", "semi", "decomposed"]
setup = fp.ManipulationSetup(load_thesis_hand(tip_radius=args.tip_radius))
task = fp.rotation_task((1, 1, 1), math.radians(angle))
model = build_model(setup)
rows = []
for name in planners:
    try:
        plan = fp.plan(task, setup, planner=name)
    except fp.PlanningError as exc:  # e.g. thinner links: a planner may find no verified plan
        print(f"== {name}: no verified plan ({exc})")
        continue
    t0 = time.perf_counter()
    report = simulate_plan(plan, setup, model=model)
    seconds = time.perf_counter() - t0
    write_simulation(args.out / name, report, model, plan, setup)
    rows.append((name, report, seconds))
    print(f"== {name}: {angle:g} degrees, {plan.trajectory.t[-1]:.1f} s of motion, replayed in {seconds:.1f} s")
    print(report.summary())

print()
print("planner     verdict  final [deg]  max [deg]  max slip [mm]  dropped")
for name, rep, _ in rows:
    verdict = "holds" if rep.ok else ("dropped" if rep.dropped else "departs")
    print(
        f"{name:<11} {verdict:<8} {rep.final_orientation_error_deg:>11.2f} {rep.max_orientation_error_deg:>10.2f} "
        f"{1e3 * max(rep.max_slip):>14.1f}  {rep.dropped}"
    )
print(f"wrote {args.out}/<planner>/ (simulation.json, simulation.png, model.xml, playback.html)")
