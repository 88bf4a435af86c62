"""Exact planning on nilpotent systems: the Brockett integrator and chained forms.

With mode="exact" the extended input follows the straight line, the forward P. Hall
coordinates solve the Chen-Fliess-Sussmann equation exactly, and the group element is
realised exactly by flows of the original fields. With mode="thesis" (fields frozen at
x_I, recursion 2.15) the plan is exact only when nothing varies along the way.

Run: python examples/nilpotent_exact_planning.py
"""

import numpy as np

from fingerplan.core.smooth import plan_smooth
from fingerplan.systems import brockett_integrator, chained_form

rng = np.random.default_rng(0)
print(f"{'system':28s} {'degree':>6s} {'mode':>7s} {'flows':>5s} {'error':>10s}")
for system in (brockett_integrator(), chained_form(4), chained_form(5)):
    x_i, x_f = rng.uniform(-1, 1, (2, system.dim))
    for mode in ("thesis", "exact"):
        plan = plan_smooth(system, x_i, x_f, T=1.0, mode=mode)
        print(f"{system.name:28s} {plan.degree:6d} {mode:>7s} {len(plan.flows):5d} {plan.error:10.2e}")
