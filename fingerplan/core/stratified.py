r"""Goodwine's stratified planner with the thesis' improvements (Algorithms 3 and 6).

`plan_stratified()` is Algorithm 3, and with ``adaptive`` and prescribed times it is
Algorithm 6: Algorithm 4 on the BSS of a [`StratifiedSystem`][fingerplan.core.strata.StratifiedSystem],
moving-off flows inserted wherever two neighbouring flows run in different strata, and the
time scaling of Proposition 4.

Switching between strata: a flow in stratum ``S`` starts with every level that is free in
``S`` lifted (moving-off flow, input +1, for ``t_f``) and the others landed (input -1 for
``t_f``). Landing comes before lifting, so the system passes through the lower stratum and
never holds fewer constraints than the two strata it switches between. Every segment
ends in the bottom stratum, where the representative points are. So a segment of flows in
``N`` runs of distinct higher strata needs ``2 N`` moving-off flows
(`moving_off_flows()`, shared by every planner that switches strata).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_matrix, as_nonnegative, as_positive
from fingerplan.core.adaptive import AdaptiveEvent, SegmentResult, adaptive_segments, check_times
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.smooth import PlanningMode, SmoothPlan, plan_smooth
from fingerplan.core.strata import StratifiedSystem
from fingerplan.errors import (
    NotControllableError,
    RankDeficientError,
    TimeBudgetError,
)

__all__ = [
    "StratifiedPlan",
    "StratifiedSegment",
    "moving_off_flows",
    "plan_stratified",
]


@dataclass(frozen=True)
class StratifiedSegment:
    """One segment of a stratified plan.

    Attributes:
        smooth: The segment's plan on the BSS (Algorithm 1).
        flows: The full-state flows: moving-on flows time-scaled and moving-off flows
            inserted (Proposition 4); the flows end on the bottom stratum.
        moving_off: Number of moving-off flows.
        smooth_time: Time left to the moving-on flows [s].
    """

    smooth: SmoothPlan
    flows: FlowSequence
    moving_off: int
    smooth_time: float


@dataclass(frozen=True)
class StratifiedPlan:
    """The result of `plan_stratified()`.

    Attributes:
        system: The stratified system.
        x_initial: Full start state.
        segments: Segments with their prescribed times; ``segment.plan`` is a
            `StratifiedSegment`. States are bottom coordinates.
        events: Changes made by Algorithm 4.
        t_f: Duration of each moving-off flow [s].
    """

    system: StratifiedSystem
    x_initial: FloatArray
    segments: tuple[SegmentResult[StratifiedSegment], ...]
    events: tuple[AdaptiveEvent, ...] = field(default=())
    t_f: float = 0.0

    @property
    def flows(self) -> FlowSequence:
        """All full-state flows in order."""
        out = FlowSequence()
        for s in self.segments:
            out = out + s.plan.flows
        return out

    @property
    def num_moving_on(self) -> int:
        """Number of moving-on flows."""
        return sum(1 for f in self.flows if not f.moving_off)

    @property
    def num_moving_off(self) -> int:
        """Number of moving-off flows."""
        return sum(s.plan.moving_off for s in self.segments)

    @property
    def times(self) -> FloatArray:
        """Prescribed times of the representative points (start included)."""
        return np.array([self.segments[0].t_start, *(s.t_end for s in self.segments)])

    def simulate(self, rtol: float = 1e-12, atol: float = 1e-12) -> tuple[FloatArray, FloatArray]:
        """Replay the full-state flows; return the times and states at every segment end."""
        x = self.x_initial.copy()
        t = self.segments[0].t_start
        ts, xs = [t], [x]
        for s in self.segments:
            for f in s.plan.flows:
                x = f.apply(x, rtol, atol)
                t += f.time
            ts.append(t)
            xs.append(x)
        return np.array(ts), np.array(xs)

    @property
    def reached(self) -> FloatArray:
        """The full state at the end of the plan."""
        return self.simulate()[1][-1]

    def describe(self) -> str:
        """A readable account: each segment's target, reached point and flows."""
        lines = []
        for s in self.segments:
            lines.append(
                f"segment {s.index}: t {s.t_start:.4g} -> {s.t_end:.4g}, target {np.round(s.target, 4).tolist()}, "
                f"reached {np.round(s.reached, 4).tolist()}, error {s.error:.4g}, "
                f"{len(s.plan.flows) - s.plan.moving_off} moving-on + {s.plan.moving_off} moving-off flows"
            )
            lines.extend("  " + f.describe() for f in s.plan.flows)
        return "\n".join(lines)


def moving_off_flows(
    system: StratifiedSystem, lifted: list[str], free: Sequence[str], t_f: float, off_input: float
) -> list[Flow]:
    """The moving-off flows that take the lifted levels to ``free`` (``lifted`` is updated in place).

    Land first, then lift: the system never holds fewer constraints than the two strata
    it switches between.
    """
    out = []
    for lv in [lv for lv in lifted if lv not in free]:
        out.append(Flow(system.moving_off[lv], t_f, -off_input, system.name_of(lifted), moving_off=True))
        lifted.remove(lv)
    for lv in [lv for lv in free if lv not in lifted]:
        lifted.append(lv)
        out.append(Flow(system.moving_off[lv], t_f, off_input, system.name_of(lifted), moving_off=True))
    return out


def _full_flows(
    system: StratifiedSystem, smooth: SmoothPlan, duration: float | None, t_f: float, off_input: float, index: int
) -> StratifiedSegment:
    """Turn a BSS plan into full-state flows with moving-off flows, scaled to ``duration``.

    ``duration`` None keeps unit inputs (the segment lasts as long as its flows).
    """
    bss = system.bss
    by_name = {f.name: i for i, f in enumerate(bss.system.fields)}
    plan: list[tuple[str, Flow]] = []
    for f in smooth.flows:
        i = by_name[f.field.name]
        plan.append((bss.origins[i], replace(f, field=bss.full_fields[i], stratum=bss.origins[i])))
    lifted: list[str] = []
    out: list[Flow] = []
    for sname, f in plan:
        out.extend(moving_off_flows(system, lifted, system.free_levels(system.strata[sname]), t_f, off_input))
        out.append(f)
    out.extend(moving_off_flows(system, lifted, [], t_f, off_input))
    count = sum(1 for f in out if f.moving_off)
    on_time = sum(f.time for _, f in plan)
    if duration is None:
        return StratifiedSegment(smooth, FlowSequence(tuple(out)), count, on_time)
    smooth_time = duration - count * t_f
    if smooth_time <= 0.0 and on_time > 0.0:
        raise TimeBudgetError(index, duration, count * t_f)
    if on_time > 0.0:
        scale = smooth_time / on_time
        out = [f if f.moving_off else replace(f, time=f.time * scale, amplitude=f.amplitude / scale) for f in out]
    else:
        # Already at the target: hold still for the prescribed time.
        out.append(Flow(bss.full_fields[0], duration, 0.0, system.bottom.name))
    return StratifiedSegment(smooth, FlowSequence(tuple(out)), count, smooth_time)


def plan_stratified(
    system: StratifiedSystem,
    points: Any,
    times: Any | None = None,
    t_f: float = 0.0,
    off_input: float = 1.0,
    adaptive: bool = True,
    mode: PlanningMode = "thesis",
    degree: int | None = None,
    F: float = 1.0 / 3.0,
    S: float = 0.5,
    k: int = 3,
) -> StratifiedPlan:
    """Stratified motion planning (Goodwine's Algorithm 3; with the defaults, Algorithm 6).

    Args:
        system: The stratified system; the commutation test (Corollary 1) must pass.
        points: Representative points on the bottom stratum, full states, shape
            ``(r + 1, n)``; two rows make a point-to-point problem.
        times: Prescribed times of the points (stratified time, moving-off flows
            included). None keeps unit inputs: each segment then lasts as long as its
            flows, and the times follow.
        t_f: Duration of every moving-off flow [s], >= 0 (Proposition 4).
        off_input: Input of the moving-off flows (> 0): a lift moves its level by
            ``off_input * t_f``.
        adaptive: Apply Algorithm 4 (insert and delete representative points).
        mode: Convention of [`fingerplan.core.smooth.plan_smooth()`][fingerplan.core.smooth.plan_smooth] on the BSS.
        degree: P. Hall degree for the bottom stratified extended system.
        F: Algorithm 4 insertion threshold.
        S: Algorithm 4 deletion safety factor.
        k: Algorithm 4 points inserted.

    Raises:
        NonCommutingError: Corollary 1 fails (the failing pairs are named).
        DomainError: a point is not on the bottom stratum.
        NotControllableError: the bottom stratified extended system does not span the
            bottom stratum at a segment's start.
        TimeBudgetError: a segment's prescribed time cannot hold its moving-off flows.
    """
    system.check_commutation()
    pts = as_matrix("points", points, (None, system.dim))
    for j, p in enumerate(pts):
        system.check_in_bottom(f"points[{j}]", p)
    ts = check_times(np.arange(len(pts), dtype=float) if times is None else times, len(pts))
    t_f = as_nonnegative("t_f", t_f)
    off_input = as_positive("off_input", off_input)
    bss = system.bss
    keep = list(bss.coordinates)
    x0 = pts[0].copy()

    def segment(start: FloatArray, target: FloatArray, index: int) -> tuple[FloatArray, SmoothPlan]:
        try:
            p = plan_smooth(bss.system, start, target, 1.0, mode, degree)
        except RankDeficientError as exc:
            raise NotControllableError(
                f"segment {index}: the bottom stratified extended system of {system.name!r} does not span",
                exc.rank,
                exc.dimension,
                exc.point,
            ) from exc
        return p.reached, p

    segs, events = adaptive_segments(pts[:, keep], ts, segment, adaptive, F, S, k)
    out: list[SegmentResult[StratifiedSegment]] = []
    t = float(ts[0])
    for s in segs:
        st = _full_flows(system, s.plan, None if times is None else s.duration, t_f, off_input, s.index)
        t_end = t + st.flows.total_time if times is None else s.t_end
        out.append(SegmentResult(s.index, s.start, s.target, s.reached, t, t_end, st))
        t = t_end
    return StratifiedPlan(system, x0, tuple(out), tuple(events), t_f)
