"""The thesis' egg rotation (Section 4.3) with the three fitted planners, every plan verified.

The egg turns about (1, 1, 1) with its position fixed, in subsegments; at the end of every
subsegment the contacts are back on the lines x = +-y of the palm plane. Each planner's
plan is replayed through Pinocchio and coal by the verifier, whose report is printed.
Writes, per planner, into --out:

* figure_4_7_<planner>.png: fingertip paths around the egg, contacts at subsegment ends;
* figure_4_10_<planner>.png (Algorithms 7, 8) / figure_4_18_decomposed.png (Algorithm 9):
  object angles and u1, v1 against time;
* figure_4_11_<planner>.png: finger 1's joints against time;
* plan_<planner>.json / .npz / .csv: the plan (joint trajectory, object pose, strata).

Run: python examples/egg_rotation.py [--angle 30] [--axis 1,1,1] [--planner all] [--out out/egg]
"""

import argparse
import math
import time
from pathlib import Path

import numpy as np

from fingerplan.manipulation.planners import (
    ManipulationSetup,
    PlannerSettings,
    plan_decomposed,
    plan_fitted_stratified,
    plan_semi_stratified,
)
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.plots import new_figure, plot_angles_and_contact, plot_contact_evolution, plot_joints, save_figure

PLANNERS = {
    "stratified": (plan_fitted_stratified, "figure_4_10"),
    "semi": (plan_semi_stratified, "figure_4_10"),
    "decomposed": (plan_decomposed, "figure_4_18"),
}

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--angle", type=float, default=30.0, help="rotation angle [deg]")
parser.add_argument("--axis", default="1,1,1", help="rotation axis in the palm frame, e.g. 1,1,1")
parser.add_argument("--planner", choices=[*PLANNERS, "all"], default="all")
parser.add_argument("--step", type=float, default=2.0, help="largest rotation of a subsegment [deg]")
parser.add_argument("--relocation", choices=["constant", "straight"], default="constant")
parser.add_argument("--out", type=Path, default=Path("out/egg"), help="output folder")
args = parser.parse_args()

axis = [float(a) for a in args.axis.split(",")]
task = rotation_task(axis, math.radians(args.angle))
settings = PlannerSettings(max_step=math.radians(args.step), relocation=args.relocation)
setup = ManipulationSetup()
print(f"task: rotate the egg by {args.angle} deg about {axis}, subsegments of at most {args.step} deg")

chosen = list(PLANNERS) if args.planner == "all" else [args.planner]
for name in chosen:
    planner, angles_figure = PLANNERS[name]
    t0 = time.perf_counter()
    plan = planner(task, setup, settings)
    took = time.perf_counter() - t0
    traj = plan.trajectory
    print(f"\n== {plan.planner}: {plan.subsegments} subsegments, {len(plan.phases)} phases {plan.phase_counts()}")
    print(f"planned, transformed and verified in {took:.1f} s; {len(traj)} samples over {traj.t[-1]:.2f} s")
    print(f"IK residual {plan.joints.residual:.2e} m, rate-formula check {plan.joints.rate_error:.2e} rad/s")
    print(plan.report.summary())
    if "strata_orders" in plan.extra:
        orders = {tuple(o) for o in plan.extra["strata_orders"]}
        print(f"strata orders chosen by eq. (4.32) (0 = object, i = finger i's stratum): {sorted(orders)}")

    ends = [
        n
        for n in range(1, len(traj))
        if traj.phases[traj.phase[n]].subsegment != traj.phases[traj.phase[n - 1]].subsegment
    ]
    marks = traj.tips_palm()[[0, *ends, len(traj) - 1]]
    fig = new_figure(7, 6)[0]
    fig.clf()
    plot_contact_evolution(fig, setup.obj.tessellation.vertices, traj.tips_palm(), marks, f"Figure 4.7 ({name})")
    print(f"wrote {save_figure(fig, args.out / f'figure_4_7_{name}.png')}")
    fig, ax = new_figure(8, 4.5)
    plot_angles_and_contact(ax, traj.t, traj.rotation, plan.fitted_coordinates(1), f"{plan.planner}")
    print(f"wrote {save_figure(fig, args.out / f'{angles_figure}_{name}.png')}")
    fig, ax = new_figure(8, 4.5)
    names = plan.setup_joint_names[0]
    plot_joints(ax, traj.t, plan.joints.q[:, :3], names, f"Figure 4.11: finger 1 ({name})")
    print(f"wrote {save_figure(fig, args.out / f'figure_4_11_{name}.png')}")
    for suffix in ("json", "npz", "csv"):
        print(f"wrote {plan.export(args.out / f'plan_{name}.{suffix}')}")
    assert np.all(np.isfinite(plan.joints.q))
