"""Thesis Section 6.3: the hexapod along a decomposed trajectory, tracked with oscillatory inputs.

From x_I = 0 to x_F = (0.4, 0.4, 0, 0, 0) in 2 s on the BSS of eq. (6.13): the flow
sequence (amplitude 1.2485, times 0.1602 / 0.3398), the state it reaches, the basis points
b0..b3 of eq. (6.20) after regrouping the flows by stratum, and highly oscillatory inputs
that follow the straight line b0 -> b1 with the paddling fields and their bracket only.
Writes Figures 6.1 (states along the flows), 6.2 (the path in the plane, flows against
HOS) and 6.3 (the inputs over a short interval). Then Algorithm 13 end to end: the same HOS
between b0 and b1, moving-off flows at the basis points (step 9), replayed on the full
state and on the hexapod's own hybrid model (eq. 2.37 with its switches).

Run: python examples/hexapod_decomposed_hos.py [--out out/hexapod]
"""

import argparse
from pathlib import Path

import numpy as np

from fingerplan.core.decomposed import best_strata_order, decompose
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.involutive import dlarc
from fingerplan.core.nonholonomic import plan_decomposed_hos
from fingerplan.core.oscillatory import track_line_with_hos
from fingerplan.core.smooth import plan_smooth
from fingerplan.plots import new_figure, plot_series, save_figure
from fingerplan.systems.hexapod import hexapod, replay_on_hexapod

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/hexapod"))
args = parser.parse_args()

bss = hexapod(bss_order=None).bss
g = bss.system.fields
names = [f.name for f in g]
plan = plan_smooth(bss.system, np.zeros(5), [0.4, 0.4, 0, 0, 0], T=2.0)
flows = FlowSequence(
    tuple(Flow(f.field, f.time, f.amplitude, bss.origins[names.index(f.field.name)]) for f in plan.flows.scaled_to(2.0))
)
print("flow sequence, first flow first:")
print(flows.describe())
print(f"x(T) = {np.round(plan.reached, 4).tolist()}  (printed: (0.3973, 0.3945, 0, 0, 0))")
holds, rank, dim = dlarc([[g[0], g[1]], [g[2]], [g[3]]], np.zeros(5))
print(f"DLARC for (S12, S1, S2): rank {rank} of {dim} -> {'holds' if holds else 'fails'}")
d = decompose(flows, np.zeros(5))
for k, b in enumerate(d.basis_points):
    print(f"b{k} = {np.round(b, 4).tolist()}")
# Eq. (5.29): which order of the strata keeps the basis points nearest a straight line?
total = flows.total_time
_, _, costs = best_strata_order(flows, np.zeros(5), lambda t: (t / total) * plan.reached)
for order, cost in sorted(costs.items(), key=lambda kv: kv[1]):
    print(f"strata order {' -> '.join(order)}: summed distance to the straight line {cost:.4f}")

t, x = flows.trajectory(np.zeros(5), samples_per_flow=40)
fig, ax = new_figure(8, 4.5)
plot_series(ax, t, x, ["x", "y", "theta", "alpha1", "alpha2"], "Figure 6.1: BSS states along the flow sequence")
print(f"wrote {save_figure(fig, args.out / 'figure_6_1.png')}")

T1 = float(sum(f.time for f in d.flows[0]))
print(f"\nHOS tracking of the straight line b0 -> b1 in {T1:.4f} s:")
runs = {}
for j in (50, 100, 200, 500, 1000):
    r = track_line_with_hos(g[0], g[1], d.basis_points[0], d.basis_points[1], T1, j)
    runs[j] = r
    print(f"j = {j:5d}: largest distance to the line {r.max_error:.4f}, at b1 {r.end_error:.4f}")
print(f"(the line's velocity is {runs[500].span_residual:.2%} outside span(g1,1, g1,2, g1,3); the thesis neglects it)")
slope = np.polyfit(np.log(list(runs)), np.log([r.max_error for r in runs.values()]), 1)[0]
print(f"tracking error ~ j^{slope:.2f}")

fig, ax = new_figure()
ax.plot(x[:, 0], x[:, 1], label="flow sequence (earlier stratified method)")
ax.plot(runs[500].x[:, 0], runs[500].x[:, 1], label="HOS, j = 500")
ax.plot(runs[500].reference[:, 0], runs[500].reference[:, 1], "--", color="0.5", label="straight-line reference")
ax.set_xlabel("x")
ax.set_ylabel("y")
ax.set_aspect("equal", adjustable="datalim")
ax.legend(fontsize=8)
ax.set_title("Figure 6.2: the path in the plane")
print(f"wrote {save_figure(fig, args.out / 'figure_6_2.png')}")

ts = np.linspace(0.0, 0.1, 2000)
u = np.array([runs[500].input_at(t) for t in ts])
fig, ax = new_figure(8, 4)
ax.plot(ts, u[:, 0], label="u1")
ax.plot(ts, u[:, 1], label="u2")
ax.set_xlabel("t [s]")
ax.legend(fontsize=8)
ax.set_title("Figure 6.3: the oscillatory inputs (j = 500), first 0.1 s")
print(f"wrote {save_figure(fig, args.out / 'figure_6_3.png')}")

# Algorithm 13 end to end: HOS on S12 from b0 to b1, the S1 and S2 groups as flows, moving-off
# flows at the basis points (step 9), replayed on the full state and on eq. (2.37) itself.
full = plan_decomposed_hos(hexapod(bss_order=None), np.zeros(7), [0.4, 0.4, 0, 0, 0, 0, 0], 2.0, j=500, t_f=0.1)
_, x_robot = replay_on_hexapod(np.zeros(7), full.steps)
groups = " -> ".join(full.groups)
print(f"\nAlgorithm 13 (j = 500, t_f = 0.1 s): groups {groups}, {full.num_moving_off} moving-off flows")
for k, e in enumerate(full.basis_errors):
    print(f"  replay at b{k}: distance {e:.4f}")
print(f"  end state {np.round(x_robot[-1], 4).tolist()} (hybrid model of eq. 2.37; leg heights back at 0)")
print(f"  hybrid model against the full-field replay: {np.abs(x_robot - full.states).max():.1e}")
