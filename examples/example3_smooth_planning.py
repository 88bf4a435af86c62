"""Thesis Example 3 (eq. 2.22-2.27): Lafferriere-Sussmann planning on a non-nilpotent system.

Reproduces the forward P. Hall coordinates h = (-1.5, 2, 2) of eq. (2.25), the flow
sequence (2.27) with the bracket replaced by four flows of time sqrt(2), and the state
that sequence reaches when simulated (the thesis prints none). Then the iterated
Algorithm 2 reaches the goal within 1e-6.

Run: python examples/example3_smooth_planning.py
"""

import numpy as np

from fingerplan.core.smooth import plan_smooth, plan_smooth_iterated
from fingerplan.systems import thesis_example3

system = thesis_example3()
x_i, x_f = np.zeros(3), np.array([0.5, 1.0, 2.0])

plan = plan_smooth(system, x_i, x_f, T=2.0, mode="thesis")
print("Example 3: x_I = (0, 0, 0), x_F = (0.5, 1, 2), T = 2")
print("forward P. Hall coordinates (eq. 2.25):")
for label, h in plan.extended_flows():
    print(f"  {label:10s} h = {h:+.6f}")
print("flow sequence (eq. 2.27), first flow first:")
print("  " + plan.flows.describe().replace("\n", "\n  "))
print(f"reached state: {np.array2string(plan.reached, precision=6)}")
print(f"distance to x_F: {plan.error:.6f}  (one shot of Algorithm 1; the system is not nilpotent)")

iterated = plan_smooth_iterated(system, x_i, x_f, tolerance=1e-6, max_step=1.0)
print(
    f"Algorithm 2 (D_a = 1): {len(iterated.steps)} steps, {len(iterated.flows)} flows, final error {iterated.error:.3e}"
)
