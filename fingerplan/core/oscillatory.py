r"""Highly oscillatory inputs (Sussmann and Liu; thesis Section 2.1.3, Example 4).

The inputs :math:`u^j(t) = \sqrt{j}\,(\cos jt, \sin jt)` converge to zero in the sense
of their integrals, while the trajectories of :math:`\dot x = u_1 f_1(x) + u_2 f_2(x)`
converge to those of :math:`\dot x = \tfrac12 [f_1, f_2](x)` as :math:`j \to \infty`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_positive, as_vector
from fingerplan.core.fields import VectorField, lie_bracket
from fingerplan.core.flows import flow_map
from fingerplan.errors import InvalidInputError, PlanningError

__all__ = ["OscillatoryRun", "oscillatory_input", "simulate_inputs", "simulate_oscillatory_bracket"]


def oscillatory_input(j: float, scale: float = 1.0) -> Callable[[float], FloatArray]:
    r"""The input :math:`t \mapsto \sqrt{j\,s}\,(\cos jt, \sin jt)` of Example 4.

    With ``scale`` :math:`s` the limit motion is :math:`\tfrac{s}{2}[f_1, f_2]`.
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
    r"""Integrate :math:`\\dot x = \\sum_i u_i(t) f_i(x)` on ``[0, T]``.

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
    r"""One run of :func:`simulate_oscillatory_bracket`.

    Attributes:
        j: Frequency of the input.
        t: Sample times [s].
        x: States driven by the oscillatory input, ``(N, n)``.
        x_limit: States of the limit system :math:`\\dot x = \\tfrac12[f_1, f_2]`.
        final_error: :math:`\\|x(T) - x_{limit}(T)\\|`.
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
    """Drive ``f1, f2`` with :func:`oscillatory_input` and compare with the bracket flow."""
    T = as_positive("T", T)
    t_eval = np.linspace(0.0, T, samples)
    t, x = simulate_inputs([f1, f2], x0, oscillatory_input(j), T, t_eval=t_eval)
    half = lie_bracket(f1, f2).scaled(0.5, "[f1,f2]/2")
    x_lim = np.array([flow_map(half, x[0], ti) for ti in t])
    dist = np.linalg.norm(x - x_lim, axis=1)
    return OscillatoryRun(float(j), t, x, x_lim, float(dist[-1]), float(dist.max()))
