r"""Decomposed holonomic stratified planning end to end (thesis Chapter 5, Algorithm 12).

A completely involutive representation (CIR, [`CIR`][fingerplan.core.involutive.CIR])
takes one involutive interior of each stratum's distribution; a decomposed trajectory runs
on one slice (integral manifold) of each interior in turn, passing basis points between
them. `plan_decomposed_holonomic()` is Algorithm 12: the optimal CIR
([`optimal_cir()`][fingerplan.core.theorem5.optimal_cir]), basis points with exact flow times
(`exact_flow_times()`: Newton on the composition of flows, where the thesis accepts the
smooth planner's approximation for generators that are not nilpotent), a path on every
slice through the Frobenius chart of Algorithm 11
([`SliceChart`][fingerplan.core.slices.SliceChart]) with its inputs, moving-off flows at the
basis points (as Algorithm 6 inserts them), and a replay of those inputs on the full
system that must reach every basis point.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from fingerplan._validation import FloatArray, as_matrix, as_positive, as_positive_int, as_vector
from fingerplan.core.fields import VectorField, rank_at
from fingerplan.core.flows import Flow, flow_map
from fingerplan.core.involutive import CIR, complete_involutive_representations
from fingerplan.core.slices import SliceChart, avoiding_path
from fingerplan.core.smooth import DriftlessSystem, plan_smooth
from fingerplan.core.strata import StratifiedSystem
from fingerplan.core.stratified import moving_off_flows
from fingerplan.core.theorem5 import Theorem5Report, interior_positions, optimal_cir, theorem5_conditions
from fingerplan.errors import ConvergenceError, DomainError, PlanningError

__all__ = [
    "DecomposedHolonomicPlan",
    "SliceSegment",
    "exact_flow_times",
    "plan_decomposed_holonomic",
]


# -- exact basis points ------------------------------------------------------------------
def _compose(fields: Sequence[VectorField], x0: FloatArray, times: FloatArray) -> list[FloatArray]:
    pts = [x0]
    for f, s in zip(fields, times):
        pts.append(flow_map(f, pts[-1], float(s), 1e-12, 1e-13))
    return pts


def exact_flow_times(
    fields: Sequence[VectorField], x0: Any, x_goal: Any, guess: Any, tol: float = 1e-11, max_iter: int = 30
) -> FloatArray:
    r"""Signed times $s$ with $\Phi(g_n, s_n) \circ \cdots \circ \Phi(g_1, s_1)(x_0) = x_{goal}$.

    Damped Newton from ``guess`` (e.g. the smooth planner's times) with finite-difference
    Jacobians; the ``n`` fields must be independent along the way.

    Raises:
        ConvergenceError: the residual stays above ``tol``.
    """
    fs = list(fields)
    xs = as_vector("x0", x0)
    xg = as_vector("x_goal", x_goal, xs.shape[0])
    s = as_vector("guess", guess, len(fs)).copy()

    def residual(t: FloatArray) -> FloatArray:
        return _compose(fs, xs, t)[-1] - xg

    r = residual(s)
    err = float(np.linalg.norm(r))
    for _ in range(max_iter):
        if err <= tol:
            return s
        h = 1e-7
        jac = np.column_stack([(residual(s + h * e) - residual(s - h * e)) / (2 * h) for e in np.eye(len(s))])
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        lam = 1.0
        while lam > 1e-4:
            trial = s + lam * step
            r_trial = residual(trial)
            if np.linalg.norm(r_trial) < err:
                s, r, err = trial, r_trial, float(np.linalg.norm(r_trial))
                break
            lam *= 0.5
        else:
            break
    if err <= tol:
        return s
    raise ConvergenceError("the flow times that reach the goal exactly", err, tol, max_iter)


# -- Algorithm 12 --------------------------------------------------------------------------
@dataclass(frozen=True)
class SliceSegment:
    """Motion on one slice of a decomposed trajectory.

    Attributes:
        stratum: The stratum whose interior spans the slice.
        fields: Names of the interior's fields (the inputs' order).
        t: Sample times [s] (from the plan's start).
        x: Planned bottom states at those times.
        z: The path in the slice chart's coordinates.
        u: Inputs at those times, one column per field.
        waypoints: Corners of the path in flat coordinates.
        edges: Index of the first sample of each straight piece (the inputs jump at the
            corners, whose samples appear once for each side).
        end_point: Index of the basis point the segment ends at.
    """

    stratum: str
    fields: tuple[str, ...]
    t: FloatArray
    x: FloatArray
    z: FloatArray
    u: FloatArray
    waypoints: FloatArray
    edges: tuple[int, ...] = (0,)
    end_point: int = 1

    def pieces(self) -> list[slice]:
        """Sample ranges of the straight pieces."""
        bounds = [*self.edges, len(self.t)]
        return [slice(a, b) for a, b in itertools.pairwise(bounds)]


@dataclass(frozen=True)
class DecomposedHolonomicPlan:
    r"""The result of `plan_decomposed_holonomic()`.

    Attributes:
        cir: The CIR planned along.
        conditions: Theorem 5's report for it.
        generators: Names of the generator fields used for the basis points.
        basis_points: $x(0), b_1, \dots, b_l$ (bottom coordinates).
        flow_times: Signed times of the generator flows.
        smooth_reached: Where the smooth planner's flows end (the thesis' approximation).
        steps: The plan in order: `SliceSegment` and moving-off `Flow`.
        replay_t: Times of the full-state replay.
        replay_x: Full states of the replay.
        basis_errors: Distance of the replay from ``x(0)`` at the start and from each
            slice's end basis point where the slice ends.
        path_error: Largest distance of the replay from the planned path.
    """

    cir: CIR
    conditions: Theorem5Report
    generators: tuple[str, ...]
    basis_points: FloatArray
    flow_times: FloatArray
    smooth_reached: FloatArray
    steps: tuple[SliceSegment | Flow, ...]
    replay_t: FloatArray
    replay_x: FloatArray
    basis_errors: FloatArray
    path_error: float

    @property
    def slices(self) -> list[SliceSegment]:
        """The slice segments in order."""
        return [s for s in self.steps if isinstance(s, SliceSegment)]

    @property
    def num_moving_off(self) -> int:
        """Number of moving-off flows."""
        return sum(1 for s in self.steps if isinstance(s, Flow))


def _slice_motion(
    chart: SliceChart,
    fields: Sequence[VectorField],
    waypoints: FloatArray,
    t0: float,
    duration: float,
    samples: int,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[int, ...]]:
    """Sample the path through ``waypoints`` (flat coordinates): times, states, z, inputs, piece starts."""
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    total = float(lengths.sum())
    ts: list[float] = []
    xs, zs, us = [], [], []
    edges = []
    t_edge = t0
    for k, ell in enumerate(lengths):
        if ell == 0.0:
            continue
        edges.append(len(ts))
        dt = duration * ell / total
        zdot = (waypoints[k + 1] - waypoints[k]) / dt
        for s in np.linspace(0.0, 1.0, samples):
            z = waypoints[k] + s * (waypoints[k + 1] - waypoints[k])
            x = chart.to_point(z)
            h = 1e-6
            xdot = (chart.to_point(z + h * zdot) - chart.to_point(z - h * zdot)) / (2 * h)
            basis = np.column_stack([f(x) for f in fields])
            u, *_ = np.linalg.lstsq(basis, xdot, rcond=None)
            off = float(np.linalg.norm(basis @ u - xdot))
            if off > 1e-5 * max(1.0, float(np.linalg.norm(xdot))):
                raise DomainError(f"the path leaves the slice of {[f.name for f in fields]} at x = {x.tolist()}", x)
            ts.append(t_edge + s * dt)
            xs.append(x)
            zs.append(z)
            us.append(u)
        t_edge += dt
    return np.array(ts), np.array(xs), np.array(zs), np.array(us), tuple(edges)


def plan_decomposed_holonomic(
    system: StratifiedSystem,
    x0: Any,
    x_goal: Any,
    T: float = 1.0,
    cir: CIR | None = None,
    obstacles: Any | None = None,
    radius: float = 0.05,
    t_f: float = 0.1,
    off_input: float = 1.0,
    samples: int = 41,
    exact: bool = True,
    tol: float = 1e-6,
) -> DecomposedHolonomicPlan:
    r"""Algorithm 12: plan from ``x0`` to ``x_goal`` (full states on the bottom stratum) along slices.

    Steps: (1) the BSS of ``system`` (all its moving-on fields); (2) its CIRs and the
    optimum of Algorithm 10, or the given ``cir``; (3) basis points from the smooth
    planner with the CIR's generators (Theorem 5's set, else the approximate candidate),
    made exact by `exact_flow_times()` unless ``exact`` is False; (4) on every slice a
    path straight in the chart of Algorithm 11 between its basis points, or around the
    ``obstacles`` (bottom states, mapped into the chart, kept ``radius`` away there), and
    its inputs $u = G^{+}\dot x$; (5) moving-off flows of ``t_f`` at the basis
    points. The inputs are replayed on the full system; the plan is returned only if the
    replay passes every basis point within ``tol``.

    Raises:
        DomainError: a state off the bottom stratum, a path that leaves its slice.
        PlanningError: no CIR (with the reason), no generator set, or a replay that misses.
        PathError: obstacles block a slice.
    """
    xs_full = system.check_in_bottom("x0", x0)
    xg_full = system.check_in_bottom("x_goal", x_goal)
    T = as_positive("T", T)
    t_f = as_positive("t_f", t_f)
    off_input = as_positive("off_input", off_input)
    samples = as_positive_int("samples", samples, 3)
    bss = system.bss
    xb0, xbg = bss.restrict(xs_full), bss.restrict(xg_full)
    n = xb0.shape[0]
    strata_fields: dict[str, list[VectorField]] = {}
    for name, f in zip(bss.origins, bss.system.fields):
        strata_fields.setdefault(name, []).append(f)
    full_of = {f.name: g for f, g in zip(bss.system.fields, bss.full_fields)}
    chosen = cir or optimal_cir(complete_involutive_representations(strata_fields, xb0))
    report = theorem5_conditions(chosen, xb0)
    if not (report.as1 and report.as2) or report.generator_set is None:
        raise PlanningError(f"the CIR {chosen.label} cannot be planned along: " + "; ".join(report.reasons))
    gens = [chosen.fields[i] for i in report.generator_set]
    where = interior_positions(chosen)
    smooth = plan_smooth(DriftlessSystem(gens), xb0, xbg, T)
    by_name = {f.name: k for k, f in enumerate(gens)}
    guess = np.zeros(n)
    for fl in smooth.flows:
        guess[by_name[fl.field.name]] += fl.parameter
    times = exact_flow_times(gens, xb0, xbg, guess) if exact else guess
    states = _compose(gens, xb0, times)
    # Basis points: where the generators pass from one interior to the next.
    group = [where[i] for i in report.generator_set]
    ends = [k + 1 for k in range(n) if k == n - 1 or group[k + 1] != group[k]]
    basis = np.array([xb0, *(states[k] for k in ends)])
    obs = None if obstacles is None else as_matrix("obstacles", obstacles, (None, system.dim))
    steps: list[SliceSegment | Flow] = []
    lifted: list[str] = []
    t = 0.0
    start = 0
    for b_index, end in enumerate(ends):
        j = group[start]
        stratum = chosen.strata[j]
        own = [f for f, w in zip(chosen.fields, where) if w == j]
        independent: list[VectorField] = []
        for f in own:
            if rank_at([*independent, f], basis[b_index]) > len(independent):
                independent.append(f)
        extension: list[VectorField] = []
        for f in [f for f, w in zip(chosen.fields, where) if w != j]:
            if rank_at([*independent, *extension, f], basis[b_index]) > len(independent) + len(extension):
                extension.append(f)
        chart = SliceChart(independent, extension, basis[b_index])
        z_guess = np.zeros(n)
        slot = {f.name: i for i, f in enumerate(independent)}
        for k in range(start, end):
            if gens[k].name in slot:
                z_guess[slot[gens[k].name]] += times[k]
        za = np.zeros(n)
        zb = chart.to_coordinates(basis[b_index + 1], z_guess)
        d = chart.d
        if obs is not None:
            oz = np.array([chart.to_coordinates(bss.restrict(o), zb) for o in obs])
            near = oz[np.linalg.norm(oz[:, d:] - za[d:], axis=1) < radius] if d < n else oz
            free = avoiding_path(za[:d], zb[:d], near[:, :d] if len(near) else None, radius)
        else:
            free = np.array([za[:d], zb[:d]])
        waypoints = np.column_stack([free, np.repeat(za[None, d:], len(free), axis=0)])
        duration = float(np.sum(np.abs(times[start:end])))
        if duration == 0.0 or np.linalg.norm(zb[:d]) <= 1e-12:
            start = end  # the basis point repeats: nothing to do on this slice
            continue
        for fl in moving_off_flows(system, lifted, system.free_levels(system.strata[stratum]), t_f, off_input):
            steps.append(fl)
            t += fl.time
        tt, xx, zz, uu, edges = _slice_motion(chart, independent, waypoints, t, duration, samples)
        names = tuple(f.name for f in independent)
        steps.append(SliceSegment(stratum, names, tt, xx, zz, uu, waypoints, edges, b_index + 1))
        t += duration
        start = end
    for fl in moving_off_flows(system, lifted, [], t_f, off_input):
        steps.append(fl)
        t += fl.time
    replay_t, replay_x, errors, path_error = _replay(system, full_of, steps, xs_full, basis, bss.coordinates)
    worst = float(np.max(errors))
    if worst > tol or path_error > 10 * tol:
        raise PlanningError(
            f"the replayed inputs miss a basis point by {worst:.3g} (path error {path_error:.3g}, tolerance {tol})"
        )
    return DecomposedHolonomicPlan(
        chosen,
        report,
        report.generator_names(),
        basis,
        times,
        smooth.reached,
        tuple(steps),
        replay_t,
        replay_x,
        errors,
        path_error,
    )


def _replay(
    system: StratifiedSystem,
    full_of: dict[str, VectorField],
    steps: Sequence[SliceSegment | Flow],
    x0: FloatArray,
    basis: FloatArray,
    keep: Sequence[int],
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Integrate the plan's inputs on the full system; errors at the basis points and along the path."""
    x = x0.copy()
    t = 0.0
    ts, xs = [t], [x]
    errors = [0.0]
    path_error = 0.0
    k = list(keep)
    for st in steps:
        if isinstance(st, Flow):
            x = st.apply(x)
            t += st.time
            ts.append(t)
            xs.append(x)
            continue
        on = system.strata[st.stratum]
        level = system.level_values(x)
        wrong = {lv: v for lv, v in level.items() if (abs(v) <= 1e-9) != (lv in on.constrained)}
        if wrong:
            raise PlanningError(f"the replay is not in stratum {st.stratum} when its slice starts: levels {wrong}")
        fs = [full_of[name] for name in st.fields]
        for piece in st.pieces():
            spline = CubicSpline(st.t[piece], st.u[piece], axis=0)

            def rhs(tau: float, y: FloatArray, fs: list[VectorField] = fs, spline: CubicSpline = spline) -> FloatArray:
                u = spline(tau)
                return sum((ui * f.evaluate_unchecked(y) for ui, f in zip(u, fs)), np.zeros_like(y))

            tp = st.t[piece]
            sol = solve_ivp(rhs, (tp[0], tp[-1]), x, method="DOP853", t_eval=tp, rtol=1e-11, atol=1e-12)
            if not sol.success:
                raise PlanningError(f"the replay on stratum {st.stratum} failed: {sol.message}")
            path_error = max(path_error, float(np.max(np.linalg.norm(sol.y.T[:, k] - st.x[piece], axis=1))))
            x = np.asarray(sol.y[:, -1], dtype=float)
            t = float(tp[-1])
            ts.extend(sol.t[1:].tolist())
            xs.extend(sol.y.T[1:])
        errors.append(float(np.linalg.norm(x[k] - basis[st.end_point])))
    return np.array(ts), np.array(xs), np.array(errors), path_error
