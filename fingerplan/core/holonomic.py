r"""Decomposed holonomic stratified planning (thesis Chapter 5: Theorem 5, Algorithms 10-12).

A completely involutive representation (CIR, :class:`~fingerplan.core.decomposed.CIR`)
takes one involutive interior of each stratum's distribution; a decomposed trajectory runs
on one slice (integral manifold) of each interior in turn, passing basis points between
them. This module adds what it takes to plan along one:

* :func:`theorem5_conditions`: the sufficient conditions AS1-AS3 of Theorem 5 at a point,
  with the generator set (Definition 27) and structure vector (Definition 28);
* :func:`optimal_basis_representations`, :func:`optimal_dimension_representations`,
  :func:`optimal_cir`: Propositions 10-11 and the heuristic optimum of Algorithm 10
  (the largest number of fields per interior, eq. 5.19);
* :func:`exact_flow_times`: flow times of the generators that reach the goal exactly
  (Newton on the composition of flows), where the thesis accepts the smooth planner's
  approximation for generators that are not nilpotent;
* :func:`avoiding_path`: a shortest path in a slice's flat coordinates around obstacle
  points mapped into them (Remark 23);
* :func:`plan_decomposed_holonomic`: Algorithm 12 end to end: CIR, basis points, a path on
  every slice through the Frobenius chart of Algorithm 11
  (:class:`~fingerplan.core.decomposed.SliceChart`) with its inputs, moving-off flows at
  the basis points (as Algorithm 6 inserts them), and a replay of those inputs on the full
  system that must reach every basis point.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.sparse.csgraph import dijkstra

from fingerplan._validation import FloatArray, as_matrix, as_positive, as_positive_int, as_vector
from fingerplan.core.decomposed import CIR, SliceChart, complete_involutive_representations
from fingerplan.core.fields import VectorField, lie_bracket, rank_at
from fingerplan.core.flows import Flow, flow_map
from fingerplan.core.smooth import DriftlessSystem, plan_smooth
from fingerplan.core.stratified import StratifiedSystem, moving_off_flows
from fingerplan.errors import ConvergenceError, DomainError, PathError, PlanningError

__all__ = [
    "DecomposedHolonomicPlan",
    "SliceSegment",
    "Theorem5Report",
    "avoiding_path",
    "exact_flow_times",
    "nilpotency_step",
    "optimal_basis_representations",
    "optimal_cir",
    "optimal_dimension_representations",
    "plan_decomposed_holonomic",
    "theorem5_conditions",
]


def _interior_of(cir: CIR) -> list[int]:
    """For each field of the CIR, the position of its interior."""
    return [j for j, it in enumerate(cir.interiors) for _ in it]


def nilpotency_step(fields: Sequence[VectorField], max_degree: int = 5) -> int | None:
    r"""The step of the Lie algebra the fields generate, or None if brackets of ``max_degree`` remain.

    Left-normed brackets :math:`[g_{i_1}, [g_{i_2}, \dots]]` of degree ``d`` span the
    degree-``d`` part; the algebra is nilpotent of step ``d - 1`` when they all vanish.
    """
    gens = list(fields)
    level = list(gens)
    for d in range(2, as_positive_int("max_degree", max_degree, 2) + 1):
        nxt: list[VectorField] = []
        for g in gens:
            for b in level:
                br = lie_bracket(g, b)
                if br.is_zero or any(br.equals(o) for o in nxt):
                    continue
                nxt.append(br)
        if not nxt:
            return d - 1
        level = nxt
    return None


@dataclass(frozen=True)
class Theorem5Report:
    """The conditions of Theorem 5 for one CIR at one point.

    Attributes:
        cir: The sequence of involutive interiors checked.
        rank: Rank of all its fields at the point (AS1 needs ``n``).
        dimension: ``n``.
        nonsingular: Per interior, whether its rank at the point is its rank nearby (AS2).
        generators: Indices (into ``cir.fields``) of ``n`` independent fields, one or more
            in each interior's independent core, that generate a nilpotent Lie algebra
            (AS3, Definition 27), or None.
        candidate: The first ``n`` fields that satisfy AS3 (i)-(ii) but not (iii): the set
            Algorithm 10 "assumes" nilpotent (an approximation), or None.
        step: Nilpotency step of ``generators`` (None without them).
        reasons: Why a condition fails, one line each.
    """

    cir: CIR
    rank: int
    dimension: int
    nonsingular: tuple[bool, ...]
    generators: tuple[int, ...] | None
    candidate: tuple[int, ...] | None
    step: int | None
    reasons: tuple[str, ...]

    @property
    def as1(self) -> bool:
        """AS1: the interiors span the state space."""
        return self.rank == self.dimension

    @property
    def as2(self) -> bool:
        """AS2: every interior is nonsingular."""
        return all(self.nonsingular)

    @property
    def as3(self) -> bool:
        """AS3: a nilpotent generator set exists."""
        return self.generators is not None

    @property
    def holds(self) -> bool:
        """All of AS1-AS3 (the sequence is a CIR by Theorem 5)."""
        return self.as1 and self.as2 and self.as3

    @property
    def generator_set(self) -> tuple[int, ...] | None:
        """The generators to plan with: the nilpotent set, else the approximate candidate."""
        return self.generators if self.generators is not None else self.candidate

    def generator_names(self) -> tuple[str, ...]:
        """Names of :attr:`generator_set`'s fields."""
        return tuple(self.cir.fields[i].name for i in self.generator_set or ())

    def structure_vector(self) -> tuple[int, ...]:
        """Definition 28: how many generators each interior holds."""
        where = _interior_of(self.cir)
        return tuple(sum(1 for i in self.generator_set or () if where[i] == j) for j in range(len(self.cir.interiors)))


def theorem5_conditions(
    cir: CIR, x: Any, max_degree: int = 5, samples: int = 8, radius: float = 1e-3, seed: int = 0
) -> Theorem5Report:
    """Check AS1-AS3 of Theorem 5 for ``cir`` at ``x``.

    AS2 (nonsingular interiors) compares each interior's rank at ``x`` with its rank at
    ``samples`` random points within ``radius``: a rank that rises nearby is singular at
    ``x``. AS3 searches the ``n``-subsets of the CIR's fields for one that is independent
    at ``x``, holds a field of every interior that is independent of the other interiors
    (its independent core, Definition 23), and generates a nilpotent Lie algebra (all
    brackets of some degree up to ``max_degree`` vanish).
    """
    xv = as_vector("x", x)
    n = xv.shape[0]
    fields = list(cir.fields)
    where = _interior_of(cir)
    reasons: list[str] = []
    rank = rank_at(fields, xv)
    if rank < n:
        reasons.append(f"AS1: the interiors span rank {rank} of {n}")
    rng = np.random.default_rng(seed)
    nearby = xv + radius * rng.standard_normal((as_positive_int("samples", samples), n))
    nonsingular = []
    for j, name in enumerate(cir.strata):
        own = [f for f, w in zip(fields, where) if w == j]
        r0 = rank_at(own, xv)
        r_near = max(rank_at(own, p) for p in nearby)
        nonsingular.append(r0 == r_near)
        if r0 != r_near:
            reasons.append(f"AS2: the interior of {name} has rank {r0} at x but {r_near} nearby (singular)")
    generators = candidate = None
    step = None
    # A subalgebra of a nilpotent algebra is nilpotent: a pair that is not rules out
    # every set that holds it, before the (costlier) check of whole sets.
    bad_pairs = {
        pair for pair in itertools.combinations(range(len(fields)), 2) if _step(fields, pair, max_degree) is None
    }
    for subset in itertools.combinations(range(len(fields)), n):
        chosen = [fields[i] for i in subset]
        if rank_at(chosen, xv) < n:
            continue
        cores = True
        for j in range(len(cir.interiors)):
            others = [f for f, w in zip(fields, where) if w != j]
            base = rank_at(others, xv)
            if not any(where[i] == j and rank_at([*others, fields[i]], xv) == base + 1 for i in subset):
                cores = False
                break
        if not cores:
            continue
        if candidate is None:
            candidate = tuple(subset)
        if any(pair in bad_pairs for pair in itertools.combinations(subset, 2)):
            continue
        s = _step(fields, subset, max_degree)
        if s is not None:
            generators, step = tuple(subset), s
            break
    if generators is None:
        if candidate is None:
            reasons.append("AS3: no n independent fields with one in every interior's independent core (AS3 i-ii)")
        else:
            names = [fields[i].name for i in candidate]
            reasons.append(f"AS3 (iii): no generator set is nilpotent up to degree {max_degree} (e.g. {names} is not)")
    if generators is not None:
        candidate = None
    return Theorem5Report(cir, rank, n, tuple(nonsingular), generators, candidate, step, tuple(reasons))


@lru_cache(maxsize=4096)
def _step_of(fields: frozenset[VectorField], max_degree: int) -> int | None:
    return nilpotency_step(sorted(fields, key=lambda f: f.name), max_degree)


def _step(fields: Sequence[VectorField], subset: Sequence[int], max_degree: int) -> int | None:
    return _step_of(frozenset(fields[i] for i in subset), max_degree)


# -- Algorithm 10 ----------------------------------------------------------------------
def optimal_basis_representations(cirs: Sequence[CIR]) -> list[CIR]:
    """Proposition 10: the CIRs with the fewest interiors (fewest basis points)."""
    if not cirs:
        raise PlanningError("no completely involutive representation to choose from")
    fewest = min(len(c.interiors) for c in cirs)
    return [c for c in cirs if len(c.interiors) == fewest]


def optimal_dimension_representations(cirs: Sequence[CIR]) -> dict[int, list[CIR]]:
    """Proposition 11: for each length ``l``, the CIRs of that length with the most fields."""
    if not cirs:
        raise PlanningError("no completely involutive representation to choose from")
    out: dict[int, list[CIR]] = {}
    for length in sorted({len(c.interiors) for c in cirs}):
        same = [c for c in cirs if len(c.interiors) == length]
        most = max(c.dimension for c in same)
        out[length] = [c for c in same if c.dimension == most]
    return out


def optimal_cir(cirs: Sequence[CIR]) -> CIR:
    """Algorithm 10's heuristic optimum (eq. 5.19): of the OBRs and ODRs, the most fields per interior.

    Ties go to the larger CIR, then to the first listed.
    """
    pool = [*optimal_basis_representations(cirs)]
    for group in optimal_dimension_representations(cirs).values():
        pool.extend(c for c in group if c not in pool)
    return max(pool, key=lambda c: (c.dimension / len(c.interiors), c.dimension))


# -- exact basis points ------------------------------------------------------------------
def _compose(fields: Sequence[VectorField], x0: FloatArray, times: FloatArray) -> list[FloatArray]:
    pts = [x0]
    for f, s in zip(fields, times):
        pts.append(flow_map(f, pts[-1], float(s), 1e-12, 1e-13))
    return pts


def exact_flow_times(
    fields: Sequence[VectorField], x0: Any, x_goal: Any, guess: Any, tol: float = 1e-11, max_iter: int = 30
) -> FloatArray:
    r"""Signed times :math:`s` with :math:`\Phi(g_n, s_n) \circ \cdots \circ \Phi(g_1, s_1)(x_0) = x_{goal}`.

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


# -- Remark 23: obstacles on a slice -----------------------------------------------------
def _segment_clear(a: FloatArray, b: FloatArray, obstacles: FloatArray, radius: float) -> bool:
    if obstacles.size == 0:
        return True
    ab = b - a
    length2 = float(ab @ ab)
    t = np.clip(((obstacles - a) @ ab) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(obstacles))
    closest = a + t[:, None] * ab
    return bool(np.all(np.linalg.norm(obstacles - closest, axis=1) >= radius * (1 - 1e-9)))


def avoiding_path(start: Any, goal: Any, obstacles: Any, radius: float, ring: int = 12) -> FloatArray:
    """The shortest polyline from ``start`` to ``goal`` keeping ``radius`` from every obstacle point.

    A visibility graph on the start, the goal and ``ring`` points on a circle of
    ``1.1 * radius / cos(pi / ring)`` around each obstacle (in the plane of the
    start-goal line and the obstacle), searched with Dijkstra's algorithm. All points
    live in one space (a slice's flat coordinates, Remark 23).

    Raises:
        DomainError: the start or the goal is within ``radius`` of an obstacle.
        PathError: no polyline through those points stays clear.
    """
    a = as_vector("start", start)
    b = as_vector("goal", goal, a.shape[0])
    obs = (
        np.zeros((0, a.shape[0]))
        if obstacles is None or len(obstacles) == 0
        else as_matrix("obstacles", obstacles, (None, a.shape[0]))
    )
    r = as_positive("radius", radius)
    for name, p in (("start", a), ("goal", b)):
        if obs.size and np.min(np.linalg.norm(obs - p, axis=1)) < r:
            raise DomainError(f"the {name} {p.tolist()} is within {r} of an obstacle", p)
    if _segment_clear(a, b, obs, r):
        return np.array([a, b])
    if a.shape[0] < 2:
        raise PathError(0, 0, "an obstacle blocks a one-dimensional slice; there is no way around it")
    u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-300)
    nodes = [a, b]
    big = 1.1 * r / np.cos(np.pi / ring)
    for o in obs:
        w = o - a - ((o - a) @ u) * u
        if np.linalg.norm(w) < 1e-12:  # on the line: any direction across it
            w = np.eye(a.shape[0])[int(np.argmin(np.abs(u)))]
            w = w - (w @ u) * u
        w /= np.linalg.norm(w)
        for k in range(ring):
            ang = 2 * np.pi * k / ring
            nodes.append(o + big * (np.cos(ang) * u + np.sin(ang) * w))
    pts = np.array(nodes)
    m = len(pts)
    graph = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1, m):
            if _segment_clear(pts[i], pts[j], obs, r):
                graph[i, j] = graph[j, i] = np.linalg.norm(pts[i] - pts[j])
    dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        raise PathError(0, 0, f"no polyline around the {len(obs)} obstacles keeps {r} from them")
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return pts[path[::-1]]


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
    r"""The result of :func:`plan_decomposed_holonomic`.

    Attributes:
        cir: The CIR planned along.
        conditions: Theorem 5's report for it.
        generators: Names of the generator fields used for the basis points.
        basis_points: :math:`x(0), b_1, \dots, b_l` (bottom coordinates).
        flow_times: Signed times of the generator flows.
        smooth_reached: Where the smooth planner's flows end (the thesis' approximation).
        steps: The plan in order: :class:`SliceSegment` and moving-off :class:`Flow`.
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
    made exact by :func:`exact_flow_times` unless ``exact`` is False; (4) on every slice a
    path straight in the chart of Algorithm 11 between its basis points, or around the
    ``obstacles`` (bottom states, mapped into the chart, kept ``radius`` away there), and
    its inputs :math:`u = G^{+}\dot x`; (5) moving-off flows of ``t_f`` at the basis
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
    where = _interior_of(chosen)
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
