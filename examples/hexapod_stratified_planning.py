"""Thesis Section 3.3: the hexapod planned by Goodwine's method, Algorithm 4 and time scaling.

Prints every number of the section (flows, inserted points, reached points, errors), the
flow and moving-off counts a real switch needs, the t_f = 0.1 run replayed on the
robot's own model (eq. 2.37), and writes Figures 3.1-3.4 as PNGs.

Figures 3.3 and 3.4 need a reference path the thesis does not print; here it is a
quarter circle of radius 5 with 25 representative points (Algorithm 4 deletes about
half), the heading at the points held at 0 (Figure 3.3) or along the path's tangent
(Figure 3.4).

Run: python examples/hexapod_stratified_planning.py [--out out/hexapod]
"""

import argparse
from pathlib import Path

import numpy as np

from fingerplan.core.stratified import StratifiedPlan, plan_stratified
from fingerplan.plots import new_figure, plot_planar_run, save_figure
from fingerplan.systems.hexapod import hexapod, hexapod_inputs, simulate_hexapod

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/hexapod"), help="folder for the PNG files")
args = parser.parse_args()

hx = hexapod()
print(f"commutation test (Corollary 1): {'passes' if not hx.commutation_failures() else 'FAILS'}")
for top in ("S1", "S2"):
    rep = hx.controllability(np.zeros(7), ["S12", top])
    print(f"Theorem 4 on S12 < {top}: rank {rep.rank} of {rep.dimension} -> {'holds' if rep.holds else 'fails'}")

points = np.zeros((3, 7))
points[1, :2] = (4, 4)
points[2, :2] = (8, 10)
times = [0.0, 2.0, 4.0]


def xy_path(plan: StratifiedPlan) -> np.ndarray:
    _, states = plan.flows.trajectory(plan.x_initial, samples_per_flow=25)
    return states[:, :2]


def report(title: str, plan: StratifiedPlan) -> None:
    print(f"\n== {title}")
    for ev in plan.events:
        print(
            f"Algorithm 4, segment {ev.segment}: error {ev.error:.2f} >= F D = {ev.threshold:.2f}, "
            f"{ev.kind} {np.round(ev.points[:, :2], 2).tolist()} at t = {ev.times.tolist()}"
        )
    for s in plan.segments:
        on = [f for f in s.plan.flows if not f.moving_off]
        flows = " o ".join(f"Phi({f.field.name}, {f.time:.4f}, {f.amplitude:+.2f})" for f in reversed(on))
        print(f"segment {s.index}: x({s.t_end:g}) = {np.round(s.reached[:2], 2).tolist()} = {flows} (start)")
    print(
        f"final error {plan.segments[-1].error:.2f}; {plan.num_moving_on} moving-on flows, "
        f"{plan.num_moving_off} moving-off flows"
    )


plain = plan_stratified(hx, points, times, adaptive=False)
report("without adaptation (Figure 3.1, eq. 3.21-3.22)", plain)
adapted = plan_stratified(hx, points, times, adaptive=True)
report("with Algorithm 4 (Figure 3.2)", adapted)

for fig_name, plan, label in (("figure_3_1.png", plain, "3.1"), ("figure_3_2.png", adapted, "3.2")):
    fig, ax = new_figure()
    reps = np.array([plan.segments[0].start, *(s.target for s in plan.segments)])
    got = np.array([plan.segments[0].start, *(s.reached for s in plan.segments)])
    plot_planar_run(ax, xy_path(plan), reps[:, :2], got[:, :2], title=f"Figure {label}")
    print(f"wrote {save_figure(fig, args.out / fig_name)}")

# Proposition 4 with t_f = 0.1: every switch S1 <-> S2 lands one group and lifts the
# other, so each moving-on flow costs two moving-off flows; the prescribed times leave
# the moving-on flows the same 2 s and 4 x 0.5 s as above.
t_f = 0.1
n1 = plain.segments[0].plan.moving_off
n_rest = sum(s.plan.moving_off for s in adapted.segments[1:])
timed = plan_stratified(hx, points, [0.0, 2.0 + n1 * t_f, 4.0 + (n1 + n_rest) * t_f], t_f=t_f)
t, x = simulate_hexapod(np.zeros(7), hexapod_inputs(timed.flows))
ends = np.cumsum([0] + [len(s.plan.flows) for s in timed.segments])
print(f"\n== t_f = {t_f}: prescribed times {timed.times.round(6).tolist()}")
print(f"replayed on eq. (2.37): reached at t = {t[ends].round(12).tolist()}")
dev = max(float(np.linalg.norm(x[e, :5] - s.reached)) for e, s in zip(ends[1:], timed.segments))
print(f"largest distance to the planned points {dev:.2e}, heights at the points {np.abs(x[ends, 5:]).max():.1e}")

# Figures 3.3 and 3.4: a reference path, heading off the tangent or along it.
phi = np.linspace(0.0, np.pi / 2, 25)
ref = np.column_stack([5 * np.sin(phi), 5 - 5 * np.cos(phi)])
fine = np.linspace(0.0, np.pi / 2, 200)
ref_curve = np.column_stack([5 * np.sin(fine), 5 - 5 * np.cos(fine)])
for fig_name, heading, label in (("figure_3_3.png", 0.0 * phi, "3.3"), ("figure_3_4.png", phi, "3.4")):
    pts = np.zeros((len(phi), 7))
    pts[:, :2] = ref
    pts[:, 2] = heading
    plan = plan_stratified(hx, pts, np.linspace(0.0, 6.0, len(phi)))
    path = xy_path(plan)
    deviation = np.abs(np.linalg.norm(path - [0.0, 5.0], axis=1) - 5.0)
    fig, ax = new_figure()
    got = np.array([plan.segments[0].start, *(s.reached for s in plan.segments)])
    reps = np.array([plan.segments[0].start, *(s.target for s in plan.segments)])
    what = "heading along the tangent" if label == "3.4" else "heading 0"
    plot_planar_run(ax, path, reps[:, :2], got[:, :2], ref_curve, title=f"Figure {label}: {what}")
    print(
        f"Figure {label} ({what}): {len(plan.segments)} segments, distance from the reference path "
        f"max {deviation.max():.2f}, mean {deviation.mean():.2f}; final error {plan.segments[-1].error:.3f}"
    )
    print(f"wrote {save_figure(fig, args.out / fig_name)}")
