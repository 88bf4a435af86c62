r"""Nonholonomic stratified planning along an approximated decomposed trajectory (thesis Algorithm 13).

`plan_decomposed_hos()` runs the algorithm end to end on a
[`StratifiedSystem`][fingerplan.core.strata.StratifiedSystem]:

1-2. the BSS and the flows of Algorithm 1 on it from ``x_I`` to ``x_F`` in time ``T``,
   each flow labelled with the stratum its field comes from;
3-5. the decomposition of those flows by stratum (a DNR) and its decoupled LARC
   ([`check_dlarc()`][fingerplan.core.involutive.check_dlarc], Proposition 12);
6. the basis points $b_0, \dots, b_l$ (Theorem 8, [`decompose()`][fingerplan.core.decomposed.decompose]);
7-8. between two basis points, a group of two fields follows the straight line with highly
   oscillatory inputs ([`track_line_with_hos()`][fingerplan.core.oscillatory.track_line_with_hos], Theorem 9),
   with that group's fields and their bracket only; a group of one field (or one whose
   straight line leaves its slice) keeps its flows, as Section 6.3 does from $b_1$ on;
9. moving-off flows inserted at the basis points as Algorithm 3 inserts them
   ([`moving_off_flows()`][fingerplan.core.stratified.moving_off_flows], the one used by every planner
   here): land the levels the next group needs, lift those it frees, and land all at the end.

The plan is then replayed on the full state with the full (tangency-corrected) fields,
step by step, so the stratum at the start of each group and the state at every basis point
are checked; `DecomposedHosPlan.steps` are inputs a robot model can replay itself
(``fingerplan.systems.hexapod.replay_on_hexapod`` does, on eq. 2.37 with its switches).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_nonnegative, as_positive, as_vector
from fingerplan.core.decomposed import decompose
from fingerplan.core.fields import VectorField
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.involutive import check_dlarc
from fingerplan.core.oscillatory import HosTracking, track_line_with_hos
from fingerplan.core.smooth import plan_smooth
from fingerplan.core.strata import StratifiedSystem
from fingerplan.core.stratified import moving_off_flows
from fingerplan.errors import DomainError, PlanningError

__all__ = ["DecomposedHosPlan", "HosSegment", "plan_decomposed_hos"]


@dataclass(frozen=True)
class HosSegment:
    """A group's motion between two basis points by highly oscillatory inputs.

    Attributes:
        stratum: The stratum whose two fields drive it.
        fields: The two fields on the full state (the inputs' order).
        tracking: The oscillatory tracking on the BSS (inputs, reference line, errors).
    """

    stratum: str
    fields: tuple[VectorField, VectorField]
    tracking: HosTracking

    @property
    def time(self) -> float:
        """Its duration [s]."""
        return float(self.tracking.t[-1] - self.tracking.t[0])

    def integrate(
        self, x: FloatArray, velocity: Callable[[FloatArray, FloatArray], FloatArray] | None = None
    ) -> FloatArray:
        """The state after the segment's oscillatory inputs from ``x``, 16 integration steps a period.

        ``velocity(x, u)`` is the model driven by the two inputs ``u``; default
        $u_1 f_1(x) + u_2 f_2(x)$ with the segment's own fields (a robot model, e.g.
        the hexapod's eq. 2.37 with its switches, can stand in for it).

        Raises:
            PlanningError: the integration fails.
        """
        f1, f2 = self.fields
        rhs = velocity or (lambda y, u: u[0] * f1.evaluate_unchecked(y) + u[1] * f2.evaluate_unchecked(y))
        sol = solve_ivp(
            lambda t, y: rhs(y, self.tracking.input_at(t)),
            (0.0, self.time),
            x,
            method="DOP853",
            rtol=1e-9,
            atol=1e-11,
            max_step=2.0 * np.pi / self.tracking.j / 16.0,
        )
        if not sol.success:
            raise PlanningError(f"the replay of the oscillatory inputs in {self.stratum} failed: {sol.message}")
        return np.asarray(sol.y[:, -1], dtype=float)


@dataclass(frozen=True)
class DecomposedHosPlan:
    r"""The result of `plan_decomposed_hos()`.

    Attributes:
        system: The stratified system.
        x_initial: Full start state.
        groups: The strata of the groups, in order.
        basis_points: $b_0, \dots, b_l$ in the bottom coordinates.
        steps: Moving-off flows, group flows and `HosSegment` s, in order.
        times: Full-replay sample times [s].
        states: Full-replay states, one row per time.
        basis_errors: Distance of the replayed state from each basis point (bottom coordinates).
    """

    system: StratifiedSystem
    x_initial: FloatArray
    groups: tuple[str, ...]
    basis_points: FloatArray
    steps: tuple[Flow | HosSegment, ...]
    times: FloatArray
    states: FloatArray
    basis_errors: FloatArray

    @property
    def reached(self) -> FloatArray:
        """The full state at the end of the replay."""
        return self.states[-1]

    @property
    def num_moving_off(self) -> int:
        """Number of moving-off flows inserted (step 9)."""
        return sum(1 for s in self.steps if isinstance(s, Flow) and s.moving_off)


def plan_decomposed_hos(
    system: StratifiedSystem,
    x_initial: object,
    x_goal: object,
    T: float,
    j: float = 500.0,
    t_f: float = 0.1,
    off_input: float = 1.0,
) -> DecomposedHosPlan:
    """Algorithm 13 from ``x_initial`` to ``x_goal`` (full states on the bottom stratum) in ``T`` (see the module).

    Args:
        system: The stratified system (its BSS must be nonholonomic or holonomic, any).
        x_initial: Full start state (on the bottom stratum).
        x_goal: Full goal state (on the bottom stratum).
        T: Time of the moving-on motion [s] (Algorithm 1's flows scaled to it).
        j: Frequency of the oscillatory inputs.
        t_f: Duration of each moving-off flow [s] (added to ``T``).
        off_input: Input of the moving-off flows (a lift moves its level by ``off_input * t_f``).

    Raises:
        DomainError: a state off the bottom stratum.
        NotControllableError: the decomposition fails the decoupled LARC.
        PlanningError: the replay leaves a group's stratum.
    """
    x0 = system.check_in_bottom("x_initial", x_initial)
    x1 = system.check_in_bottom("x_goal", x_goal)
    T = as_positive("T", T)
    t_f = as_nonnegative("t_f", t_f)
    off_input = as_positive("off_input", off_input)
    bss = system.bss
    keep = list(bss.coordinates)
    names = [f.name for f in bss.system.fields]
    smooth = plan_smooth(bss.system, x0[keep], x1[keep], T=T)
    flows = FlowSequence(
        tuple(
            Flow(f.field, f.time, f.amplitude, bss.origins[names.index(f.field.name)])
            for f in smooth.flows.scaled_to(T)
        )
    )
    d = decompose(flows, x0[keep])
    check_dlarc([[f for f, o in zip(bss.system.fields, bss.origins) if o == g] for g in d.groups], x0[keep])
    steps: list[Flow | HosSegment] = []
    lifted: list[str] = []
    for k, (g, seq) in enumerate(zip(d.groups, d.flows)):
        steps.extend(moving_off_flows(system, lifted, system.free_levels(system.strata[g]), t_f, off_input))
        used = list(dict.fromkeys(f.field.name for f in seq))
        segment: HosSegment | None = None
        if len(used) == 2 and seq.total_time > 0.0:
            g1, g2 = (bss.system.fields[names.index(n)] for n in used)
            try:
                tracking = track_line_with_hos(g1, g2, d.basis_points[k], d.basis_points[k + 1], seq.total_time, j)
            except DomainError:  # the line leaves the slice: keep the group's flows
                tracking = None
            if tracking is not None:
                full = tuple(bss.full_fields[names.index(n)] for n in used)
                segment = HosSegment(g, (full[0], full[1]), tracking)
        if segment is not None:
            steps.append(segment)
        else:
            steps.extend(Flow(bss.full_fields[names.index(f.field.name)], f.time, f.amplitude, g) for f in seq)
    steps.extend(moving_off_flows(system, lifted, [], t_f, off_input))
    times, states, errors = _replay(system, steps, x0, d.basis_points, keep)
    return DecomposedHosPlan(system, x0, d.groups, d.basis_points, tuple(steps), times, states, errors)


def _replay(
    system: StratifiedSystem,
    steps: list[Flow | HosSegment],
    x0: FloatArray,
    basis: FloatArray,
    keep: list[int],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Integrate the steps on the full state; distances to the basis points where each group ends."""
    x, t = x0.copy(), 0.0
    ts, xs, errors = [t], [x], [0.0]
    # Each stratum's group is one run of steps (decompose groups them); its last step ends at a basis point.
    last_of = {str(s.stratum): k for k, s in enumerate(steps) if not (isinstance(s, Flow) and s.moving_off)}
    current = None
    for k, s in enumerate(steps):
        if isinstance(s, HosSegment):
            _check_stratum(system, x, s.stratum)
            x = s.integrate(x)
            t += s.time
        else:
            if not s.moving_off and s.stratum != current:
                _check_stratum(system, x, s.stratum or "")
            x = s.apply(x)
            t += s.time
        ts.append(t)
        xs.append(x)
        if not (isinstance(s, Flow) and s.moving_off):
            current = s.stratum
            if last_of[str(s.stratum)] == k:
                errors.append(float(np.linalg.norm(x[keep] - basis[len(errors)])))
    return np.array(ts), np.array(xs), np.array(errors)


def _check_stratum(system: StratifiedSystem, x: FloatArray, stratum: str) -> None:
    """The replay must be in ``stratum`` when that stratum's group starts."""
    found = system.stratum_of(as_vector("x", x, system.dim)).name
    if found != stratum:
        raise PlanningError(f"the replay is in stratum {found}, not {stratum}, when that stratum's group starts")
