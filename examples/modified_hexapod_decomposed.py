"""Thesis Section 5.5: Algorithm 12 on the modified (holonomic) hexapod, with Figures 5.2-5.4.

From x(0) = (0, 0, 0.5, 0, 0) to x(T) = (0.4, 0.5, 0.2, 0.3, 0.1): the six CIRs of (5.46)
with Theorem 5's conditions, Algorithm 10's optimum, the basic flow sequence with the
generators of ((1,2),(1,2),(1)) (Figure 5.2, its states in Figure 5.4), the thesis' flat
coordinates (5.47)-(5.49), and the decomposed plan (Figure 5.3): straight on the S12 slice,
straight in the Algorithm 11 chart on the S1 and S2 slices, moving-off flows at the basis
points, replayed on the full 7-D system; then the same with an obstacle on the S1 slice.

Run: python examples/modified_hexapod_decomposed.py [--out out/modified_hexapod]
"""

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp

from fingerplan.core.holonomic import plan_decomposed_holonomic
from fingerplan.core.involutive import complete_involutive_representations
from fingerplan.core.smooth import DriftlessSystem, plan_smooth
from fingerplan.core.theorem5 import optimal_cir, theorem5_conditions
from fingerplan.plots import new_figure, plot_series, save_figure
from fingerplan.systems.hexapod import HEXAPOD_SYMBOLS, modified_hexapod, slice_coordinates_5_47

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/modified_hexapod"))
args = parser.parse_args()

x0 = np.array([0, 0, 0.5, 0, 0])
xT = np.array([0.4, 0.5, 0.2, 0.3, 0.1])
system = modified_hexapod()
bss = system.bss
fields: dict = {}
for name, f in zip(bss.origins, bss.system.fields):
    fields.setdefault(name, []).append(f)

cirs = complete_involutive_representations(fields, x0)
print("CIRs of (5.46) and Theorem 5 (AS1 span, AS2 nonsingular, AS3 nilpotent generators):")
for c in cirs:
    r = theorem5_conditions(c, x0, max_degree=4)
    print(f"  {c.label:22s} m = {c.dimension}, AS1 {r.as1}, AS2 {r.as2}, AS3 {r.as3}; generators {r.generator_names()}")
print(f"Algorithm 10's optimum: {optimal_cir(cirs).label}  (thesis: ((1,2),(1,2),(1,2)))")

# Figure 5.2 / 5.4: the basic flow sequence with gen(((1,2),(1,2),(1))).
gens = [*fields["S12"], *fields["S1"], fields["S2"][0]]
basic = plan_smooth(DriftlessSystem(gens), x0, xT, T=1.0)
states = basic.flows.states(x0)
for k, b in enumerate(states[1:], 1):
    print(f"bp{k} = {np.round(b, 3).tolist()}")
print(f"the flows end {np.linalg.norm(states[-1] - xT):.4f} from x(T) (generators not nilpotent)")

syms = HEXAPOD_SYMBOLS[:5]
psi = sp.lambdify(syms, list(slice_coordinates_5_47()))
printed_5_49 = (("b^z_1", 2, "(-0.38, 0, -0.78, -0.33, 0.5)"), ("b^z_2", 4, "(-0.15, -0.5, -0.78, -0.33, 0.5)"))
for label, k, printed in printed_5_49:
    print(f"(5.49) {label} = Psi_2(bp{k}) = {np.round(psi(*states[k]), 3).tolist()}  (printed {printed})")

plan = plan_decomposed_holonomic(system, [*x0, 0, 0], [*xT, 0, 0])
print(f"\nAlgorithm 12 along {plan.cir.label} with generators {plan.generators}:")
for k, b in enumerate(plan.basis_points):
    print(f"  b{k} = {np.round(b, 4).tolist()}")
print(
    f"  {len(plan.slices)} slices, {plan.num_moving_off} moving-off flows; replay misses the basis points by at most "
    f"{plan.basis_errors.max():.2e}, the planned path by {plan.path_error:.2e}"
)
s1 = plan.slices[1]
obstacle = [*s1.x[len(s1.x) // 2], 0, 0]
detour = plan_decomposed_holonomic(system, [*x0, 0, 0], [*xT, 0, 0], obstacles=[obstacle], radius=0.05)
print(
    f"with an obstacle on the S1 slice: {len(detour.slices[1].waypoints) - 2} detour corners, replay error "
    f"{detour.basis_errors.max():.2e}"
)

t, x = basic.flows.trajectory(x0, samples_per_flow=40)
fig, ax = new_figure()
ax.plot(x[:, 0], x[:, 1], label="flow sequence")
ax.plot(states[:, 0], states[:, 1], "o", ms=4, label="breakpoints bp1..bp5")
ax.plot(*xT[:2], "k*", label="x(T)")
ax.set_xlabel("x")
ax.set_ylabel("y")
ax.legend(fontsize=8)
ax.set_title("Figure 5.2: basic stratified planning (gen of ((1,2),(1,2),(1)))")
print(f"wrote {save_figure(fig, args.out / 'figure_5_2.png')}")

fig, (ax, az) = plt.subplots(1, 2, figsize=(11, 4.5))
for p, style, label in ((plan, "-", "decomposed (Algorithm 12)"), (detour, "--", "around an obstacle on S1")):
    xy = np.concatenate([s.x[:, :2] for s in p.slices])
    ax.plot(xy[:, 0], xy[:, 1], style, label=label)
    az.plot(p.slices[1].z[:, 0], p.slices[1].z[:, 1], style, label=label)
ax.plot(*plan.basis_points[:, :2].T, "o", ms=4, label="basis points")
ax.set_xlabel("x")
ax.set_ylabel("y")
ax.legend(fontsize=8)
ax.set_title("Figure 5.3: holonomic stratified planning")
z_obs = s1.z[len(s1.z) // 2]
az.add_patch(plt.Circle((z_obs[0], z_obs[1]), 0.05, color="r", alpha=0.3, label="obstacle, radius 0.05"))
az.set_xlabel("z1 (flow of g1,1)")
az.set_ylabel("z2 (flow of g1,2 = alpha2)")
az.set_aspect("equal", adjustable="datalim")
az.legend(fontsize=8)
az.set_title("the S1 slice in the chart of Algorithm 11")
print(f"wrote {save_figure(fig, args.out / 'figure_5_3.png')}")

fig, ax = new_figure(8, 4.5)
plot_series(ax, t, x, ["x", "y", "theta", "alpha1", "alpha2"], "Figure 5.4: configuration evolution from x0 to bp5")
print(f"wrote {save_figure(fig, args.out / 'figure_5_4.png')}")
