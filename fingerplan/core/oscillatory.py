r"""Highly oscillatory inputs (Sussmann and Liu; thesis Section 2.1.3, Example 4).

The inputs $u^j(t) = \sqrt{j}\,(\cos jt, \sin jt)$ converge to zero in the sense
of their integrals, while the trajectories of $\dot x = u_1 f_1(x) + u_2 f_2(x)$
converge to those of $\dot x = \tfrac12 [f_1, f_2](x)$ as $j \to \infty$.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_positive, as_positive_int, as_vector
from fingerplan.core.fields import VectorField, lie_bracket
from fingerplan.core.flows import flow_map
from fingerplan.errors import DomainError, InvalidInputError, PlanningError

__all__ = [
    "HosTracking",
    "OscillatoryRun",
    "oscillatory_input",
    "simulate_inputs",
    "simulate_oscillatory_bracket",
    "track_line_with_hos",
]


def oscillatory_input(j: float, scale: float = 1.0) -> Callable[[float], FloatArray]:
    r"""The input $t \mapsto \sqrt{j\,s}\,(\cos jt, \sin jt)$ of Example 4.

    With ``scale`` $s$ the limit motion is $\tfrac{s}{2}[f_1, f_2]$.
    """
    jj = as_positive("j", j)
    amp = np.sqrt(jj * as_positive("scale", scale))
    return lambda t: amp * np.array([np.cos(jj * t), np.sin(jj * t)])


def simulate_inputs(
    fields: Sequence[VectorField],
    x0: Any,
    inputs: Callable[[float], FloatArray],
    T: float,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_eval: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    r"""Integrate $\\dot x = \\sum_i u_i(t) f_i(x)$ on ``[0, T]``.

    Returns:
        ``(t, x)``: the times (``t_eval`` or the integrator's steps) and states ``(N, n)``.
    """
    fs = list(fields)
    if not fs:
        raise InvalidInputError("at least one field is needed", fields)
    xv = as_vector("x0", x0, fs[0].dim)
    T = as_positive("T", T)

    def rhs(t: float, x: FloatArray) -> FloatArray:
        u = inputs(t)
        return sum((ui * f.evaluate_unchecked(x) for ui, f in zip(u, fs)), np.zeros_like(x))

    sol = solve_ivp(rhs, (0.0, T), xv, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval, max_step=0.05 * T)
    if not sol.success:
        raise PlanningError(f"integration failed: {sol.message}")
    return np.asarray(sol.t), np.asarray(sol.y.T)


@dataclass(frozen=True)
class OscillatoryRun:
    r"""One run of `simulate_oscillatory_bracket()`.

    Attributes:
        j: Frequency of the input.
        t: Sample times [s].
        x: States driven by the oscillatory input, ``(N, n)``.
        x_limit: States of the limit system $\\dot x = \\tfrac12[f_1, f_2]$.
        final_error: $\\|x(T) - x_{limit}(T)\\|$.
        max_error: Largest distance over the samples.
    """

    j: float
    t: FloatArray
    x: FloatArray
    x_limit: FloatArray
    final_error: float
    max_error: float


def simulate_oscillatory_bracket(
    f1: VectorField, f2: VectorField, x0: Any, T: float, j: float, samples: int = 201
) -> OscillatoryRun:
    """Drive ``f1, f2`` with `oscillatory_input()` and compare with the bracket flow."""
    T = as_positive("T", T)
    t_eval = np.linspace(0.0, T, samples)
    t, x = simulate_inputs([f1, f2], x0, oscillatory_input(j), T, t_eval=t_eval)
    half = lie_bracket(f1, f2).scaled(0.5, "[f1,f2]/2")
    x_lim = np.array([flow_map(half, x[0], ti) for ti in t])
    dist = np.linalg.norm(x - x_lim, axis=1)
    return OscillatoryRun(float(j), t, x, x_lim, float(dist[-1]), float(dist.max()))


@dataclass(frozen=True)
class HosTracking:
    """The result of `track_line_with_hos()`.

    Attributes:
        j: Oscillation frequency.
        t: Times [s].
        x: States along the oscillatory trajectory.
        reference: The straight line at the same times.
        max_error: Largest distance to the reference.
        end_error: Distance to the goal at ``T``.
        span_residual: Part of the line's velocity outside the span of
            $g_1, g_2, [g_1, g_2]$ (the least-squares residual, relative).
        input_at: ``t -> (u1, u2)``, the inputs that were applied.
    """

    j: float
    t: FloatArray
    x: FloatArray
    reference: FloatArray
    max_error: float
    end_error: float
    span_residual: float
    input_at: Callable[[float], FloatArray] = field(repr=False, compare=False, default=lambda t: np.zeros(2))


def track_line_with_hos(
    g1: VectorField,
    g2: VectorField,
    x_start: Any,
    x_goal: Any,
    T: float,
    j: float,
    max_residual: float = 0.01,
    samples: int = 400,
) -> HosTracking:
    r"""Follow the straight line from ``x_start`` to ``x_goal`` in time ``T`` with two inputs.

    At each time the line's velocity is written $a_1 g_1 + a_2 g_2 + a_3 [g_1, g_2]$
    at the reference point (least squares); the inputs
    $u_1 = a_1 + \sqrt{2|a_3| j} \cos jt$, $u_2 = a_2 \pm \sqrt{2|a_3| j} \sin jt$
    then produce, on average, $a_3 [g_1, g_2]$ besides $a_1 g_1 + a_2 g_2$.

    Raises:
        DomainError: the line leaves the slice: its velocity is more than
            ``max_residual`` (relative) outside that span somewhere.
    """
    x0 = as_vector("x_start", x_start, g1.dim)
    x1 = as_vector("x_goal", x_goal, g1.dim)
    T = as_positive("T", T)
    j = as_positive("j", j)
    g3 = lie_bracket(g1, g2)
    vel = (x1 - x0) / T
    worst = 0.0

    def coefficients(t: float) -> FloatArray:
        nonlocal worst
        xd = x0 + (t / T) * (x1 - x0)
        basis = np.column_stack([g1(xd), g2(xd), g3(xd)])
        a, *_ = np.linalg.lstsq(basis, vel, rcond=None)
        res = float(np.linalg.norm(basis @ a - vel)) / max(float(np.linalg.norm(vel)), 1e-300)
        worst = max(worst, res)
        return np.asarray(a, dtype=float)

    for t in np.linspace(0.0, T, 21):
        coefficients(float(t))
    if worst > max_residual:
        raise DomainError(
            f"the straight line leaves the slice: {worst:.3g} of its velocity is outside span(g1, g2, [g1, g2])",
            worst,
        )

    def inputs(t: float) -> FloatArray:
        a = coefficients(t)
        amp = np.sqrt(2.0 * abs(a[2]) * j)
        return np.array([a[0] + amp * np.cos(j * t), a[1] + np.sign(a[2]) * amp * np.sin(j * t)])

    def rhs(t: float, x: FloatArray) -> FloatArray:
        u1, u2 = inputs(t)
        return u1 * g1.evaluate_unchecked(x) + u2 * g2.evaluate_unchecked(x)

    t_eval = np.linspace(0.0, T, as_positive_int("samples", samples, 2))
    sol = solve_ivp(
        rhs, (0.0, T), x0, method="DOP853", t_eval=t_eval, rtol=1e-9, atol=1e-11, max_step=2.0 * np.pi / j / 16.0
    )
    if not sol.success:
        raise PlanningError(f"integration of the oscillatory inputs failed: {sol.message}")
    xs = sol.y.T
    ref = x0 + (t_eval[:, None] / T) * (x1 - x0)
    err = np.linalg.norm(xs - ref, axis=1)
    return HosTracking(j, t_eval, xs, ref, float(err.max()), float(err[-1]), worst, inputs)
