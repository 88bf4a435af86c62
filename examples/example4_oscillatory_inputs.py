"""Thesis Example 4 (eq. 2.31-2.32): highly oscillatory inputs produce the bracket motion.

u_j(t) = sqrt(j) (cos jt, sin jt) drives x1' = u1, x2' = u2, x3' = u2 x1 toward
x(t) = (0, 0, t/2), the flow of [f1, f2]/2. The largest distance to that limit over
[0, 1] is printed for several j, with the fitted convergence rate (theory: j^-1/2).

Run: python examples/example4_oscillatory_inputs.py
"""

import numpy as np

from fingerplan.core.oscillatory import simulate_oscillatory_bracket
from fingerplan.systems import thesis_example4

f1, f2 = thesis_example4().fields
js = np.array([10.0, 50.0, 100.0, 500.0, 1000.0])
errors = []
for j in js:
    run = simulate_oscillatory_bracket(f1, f2, [0.0, 0.0, 0.0], 1.0, j)
    errors.append(run.max_error)
    print(f"j = {j:6.0f}: x(1) = {np.array2string(run.x[-1], precision=4)}, max distance to limit {run.max_error:.4f}")
slope = np.polyfit(np.log(js), np.log(errors), 1)[0]
print(f"measured rate: error ~ j^{slope:.3f}")
