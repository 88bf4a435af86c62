"""Stratified systems, Goodwine's planner with Algorithm 4 and time scaling: thesis Section 3.3."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp

from fingerplan.core.adaptive import adaptive_segments
from fingerplan.core.fields import VectorField
from fingerplan.core.strata import StratifiedSystem, Stratum
from fingerplan.core.stratified import plan_stratified
from fingerplan.errors import (
    DimensionMismatchError,
    DomainError,
    ModelError,
    NonCommutingError,
    NotControllableError,
    TimeBudgetError,
)
from fingerplan.systems.hexapod import (
    BSS_ORDER,
    HEXAPOD_SYMBOLS,
    THESIS_NAMES,
    hexapod,
    hexapod_inputs,
    simulate_hexapod,
)

SYMS = HEXAPOD_SYMBOLS
TH = SYMS[2]


def thesis_points() -> np.ndarray:
    """Eq. (3.19): x_I, x_F1 = (4, 4, ...), x_F2 = (8, 10, ...)."""
    pts = np.zeros((3, 7))
    pts[1, :2] = (4, 4)
    pts[2, :2] = (8, 10)
    return pts


@pytest.fixture(scope="module")
def hx() -> StratifiedSystem:
    return hexapod()


@pytest.fixture(scope="module")
def plain(hx):
    return plan_stratified(hx, thesis_points(), [0, 2, 4], adaptive=False)


@pytest.fixture(scope="module")
def adapted(hx):
    return plan_stratified(hx, thesis_points(), [0, 2, 4], adaptive=True)


def _printed_matrix(theta: float) -> np.ndarray:
    """The 5x4 matrix printed in eq. (3.20) and, with the same entries, in eq. (6.13)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, c, 0, 0], [s, s, 0, 0], [1, -1, 0, 0], [1, 0, 0, 1], [0, 1, 1, 0]])


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.1])
def test_bss_matches_eq_3_20_and_6_13(hx, theta):
    x = np.array([0.3, -0.2, theta, 0.1, 0.4])
    bss = hx.bss
    assert [f.name for f in bss.system.fields] == [name for _, name in BSS_ORDER]
    assert bss.origins == ("S1", "S2", "S1", "S2")
    np.testing.assert_allclose(bss.system.extended_matrix(x, 1, range(4)), _printed_matrix(theta), atol=1e-15)
    # Eq. (6.13): the paddling fields of S12 and the two free swings, under the names of Chapter 6.
    ch6 = hexapod(bss_order=None).bss
    assert [f.name for f in ch6.system.fields] == ["g12,1", "g12,2", "g1,2", "g2,1"]
    assert [THESIS_NAMES[f.name][3] for f in ch6.system.fields] == ["g12,1", "g12,2", "g1,2", "g2,2"]
    np.testing.assert_allclose(ch6.system.extended_matrix(x, 1, range(4)), _printed_matrix(theta), atol=1e-15)


def test_bss_satisfies_larc_with_one_bracket(hx):
    deg, chosen = hx.bss.system.extension(np.zeros(5))
    labels = hx.bss.system.hall_basis(deg).labels()
    assert deg == 2
    assert [labels[i] for i in chosen] == ["X1", "X2", "X3", "X4", "[X1,X2]"]
    br = hx.bss.system.hall_fields(2)[chosen[-1]]
    for th in (0.0, 1.3):
        # [g1,1, g2,2] = (-2 sin th, 2 cos th, 0, 0, 0).
        np.testing.assert_allclose(br([0, 0, th, 0, 0]), [-2 * np.sin(th), 2 * np.cos(th), 0, 0, 0], atol=1e-15)


def test_commutation_and_controllability_hold_for_the_hexapod(hx):
    assert hx.commutation_failures() == []
    x0 = np.zeros(7)
    for top in ("S1", "S2"):
        rep = hx.check_controllable(x0, ["S12", top])
        assert rep.holds and rep.rank == rep.dimension == 6
        # The bottom's own closure is 4-dimensional (the paddling fields and their
        # brackets): S12 alone is not controllable, the switch is what adds a direction.
        assert rep.ranks[0] == 4
    assert not hx.controllability(x0, ["S12"]).holds


def test_strata_membership(hx):
    assert hx.stratum_of(np.zeros(7)).name == "S12"
    assert hx.stratum_of([0, 0, 0, 0, 0, 0, 0.2]).name == "S1"
    assert hx.stratum_of([0, 0, 0, 0, 0, 0.2, 0]).name == "S2"
    assert hx.stratum_of([0, 0, 0, 0, 0, 0.2, 0.2]).name == "S0"
    with pytest.raises(DomainError, match="forbidden"):
        hx.stratum_of([0, 0, 0, 0, 0, -0.1, 0])


def test_first_subsegment_eq_3_21(plain):
    seg = plain.segments[0]
    on = [f for f in seg.plan.flows if not f.moving_off]
    assert [f.field.name for f in on] == ["g1,1", "g2,2", "g1,2", "g2,1"]
    np.testing.assert_allclose([f.time for f in on], [0.5] * 4, atol=1e-12)
    np.testing.assert_allclose([f.amplitude for f in on], [4, 4, -4, -4], atol=1e-12)
    np.testing.assert_allclose(np.round(seg.reached, 2), [1.82, 2.83, 0, 0, 0], atol=1e-12)


def test_second_subsegment_without_adaptation_eq_3_22(plain):
    seg = plain.segments[1]
    on = [f for f in seg.plan.flows if not f.moving_off]
    assert [f.field.name for f in on] == ["g1,1", "g2,2", "g1,2", "g2,1", "g1,1", "g2,2", "g1,1", "g2,2"]
    np.testing.assert_allclose(np.round([f.time for f in on], 4), [0.3695] * 4 + [0.1305] * 4, atol=1e-12)
    # Printed in time order: +, +, -, -, then the bracket [-g1,1, g2,2]: -, +, +, -.
    np.testing.assert_allclose(
        np.round([f.amplitude for f in on], 2), np.array([1, 1, -1, -1, -1, 1, 1, -1]) * 8.37, atol=1e-12
    )
    np.testing.assert_allclose(np.round(seg.reached, 2), [0.01, 5.84, 0, 0, 0], atol=1e-12)


def test_algorithm_4_reproduces_section_3_3(adapted):
    (ev,) = adapted.events
    assert ev.kind == "insert" and ev.segment == 1
    # The thesis prints ||x_F1 - x^r_F1|| = 2.43; its own x^r_F1 = (1.82, 2.83) gives 2.47.
    assert round(ev.error, 2) == 2.47
    assert round(ev.threshold * 3, 2) == 5.66  # D_1
    # c_j = y_1 + j/4 (x_F2 - y_1); the printed digits are within 0.01 (truncated, not rounded).
    np.testing.assert_allclose(ev.points[:, :2], [[3.36, 4.62], [4.91, 6.41], [6.45, 8.20]], atol=0.0095)
    np.testing.assert_allclose(
        ev.points[:, :2],
        0.25 * np.arange(1, 4)[:, None] * ([8, 10] - adapted.segments[0].reached[:2]) + adapted.segments[0].reached[:2],
        atol=1e-14,
    )
    np.testing.assert_allclose(ev.times, [2.5, 3.0, 3.5])
    reached = np.array([s.reached[:2] for s in adapted.segments])
    np.testing.assert_allclose(
        reached, [[1.82, 2.83], [3.21, 4.54], [4.71, 6.32], [6.25, 8.10], [7.78, 9.90]], atol=0.0095
    )
    # Flow times and amplitudes as printed for subsegments 2-5 (bracket part first).
    printed = [(0.0625, 0.0625, 12.36), (0.0592, 0.0658, 12.87), (0.0579, 0.0671, 12.98), (0.0575, 0.0675, 13.01)]
    for seg, (t_br, t_lin, amp) in zip(adapted.segments[1:], printed):
        on = [f for f in seg.plan.flows if not f.moving_off]
        np.testing.assert_allclose([f.time for f in on[:4]], [t_lin] * 4, atol=5e-5)
        np.testing.assert_allclose([f.time for f in on[4:]], [t_br] * 4, atol=5e-5)
        np.testing.assert_allclose([abs(f.amplitude) for f in on], [amp] * 8, atol=6e-3)
    assert round(float(np.linalg.norm(adapted.segments[-1].reached - thesis_points()[2, :5])), 2) == 0.24


def test_flow_and_switch_counts(plain, adapted):
    # Every flow runs in S1 or S2, never next to one of its own stratum, and every
    # representative point is in S12: each flow needs a lift before and a landing after.
    assert (plain.num_moving_on, plain.num_moving_off) == (12, 24)
    assert (adapted.num_moving_on, adapted.num_moving_off) == (36, 72)
    strata = [f.stratum for f in adapted.flows if not f.moving_off]
    assert all(a != b for a, b in itertools.pairwise(strata))


def test_time_scaling_with_moving_off_flows_reaches_every_point_on_time(hx, adapted):
    t_f = 0.1
    # 8 moving-off flows in the first subsegment, 16 in each of the other four.
    times = [0.0, 2.0 + 8 * t_f, 2.0 + 8 * t_f + 2.0 + 4 * 16 * t_f]
    plan = plan_stratified(hx, thesis_points(), times, t_f=t_f)
    np.testing.assert_allclose(plan.times, [0, 2.8, 4.9, 7.0, 9.1, 11.2], atol=1e-12)
    np.testing.assert_allclose([s.plan.smooth_time for s in plan.segments], [2.0, 0.5, 0.5, 0.5, 0.5], atol=1e-12)
    # Replay the plan's inputs on the robot's own model, eq. (2.37) with its sigma switches.
    t, x = simulate_hexapod(np.zeros(7), hexapod_inputs(plan.flows))
    ends = np.cumsum([0] + [len(s.plan.flows) for s in plan.segments])
    np.testing.assert_allclose(t[ends], plan.times, atol=1e-12)
    full = np.zeros((len(adapted.segments) + 1, 7))
    full[1:, :5] = [s.reached for s in adapted.segments]
    np.testing.assert_allclose(x[ends], full, atol=1e-10)
    # Between points the lifted group really is in the air and lands exactly.
    assert np.max(x[:, 5:]) == pytest.approx(t_f)
    assert np.all(np.abs(x[ends, 5:]) <= 1e-12)


def test_thesis_time_budget_is_refused():
    # The thesis' T1 = 5.1, T2 = 7.1 assume 31 moving-off flows; with the flows a switch
    # really needs, the inserted subsegments get 0.5 s each for 1.6 s of moving off.
    with pytest.raises(TimeBudgetError, match=r"segment 2 is given 0\.5 s but its moving-off flows alone take 1\.6 s"):
        plan_stratified(hexapod(), thesis_points(), [0, 5.1, 7.1], t_f=0.1)


def test_adaptive_deletes_a_point_when_far_ahead_of_need():
    # A "planner" that lands exactly: no insertion ever, and with nextmod = 1 the point
    # after each reached one is deleted while i < r - 1 (r shrinks by one each time).
    pts = np.linspace(0.0, 1.0, 7)[:, None] * np.ones((1, 2))
    segs, events = adaptive_segments(pts, np.arange(7.0), lambda a, b, i: (b, None))
    assert [e.kind for e in events] == ["delete", "delete"]
    np.testing.assert_allclose([e.points[0, 0] for e in events], [2 / 6, 4 / 6])
    np.testing.assert_allclose([s.target[0] for s in segs], [1 / 6, 3 / 6, 5 / 6, 1.0])
    np.testing.assert_allclose([s.t_end for s in segs], [1, 3, 5, 6])


def test_tangency_correction_eq_2_53():
    s12 = Stratum("S12", {"h1", "h2"}, ())
    # A field of S1 that also raises the (free) height h2: eq. (2.53) removes that part.
    g = VectorField([sp.cos(TH), sp.sin(TH), 1, 1, 0, 0, sp.Rational(1, 2) + SYMS[0] ** 2], SYMS, "g")
    s1 = Stratum("S1", {"h1"}, (g,))
    e = sp.eye(7)
    off = {"h1": VectorField(list(e[:, 5]), SYMS, "e_h1"), "h2": VectorField(list(2 * e[:, 6]), SYMS, "e_h2")}
    sys = StratifiedSystem(SYMS, {"h1": SYMS[5], "h2": SYMS[6]}, off, [s12, s1])
    gt = sys.tangent_to_bottom(g, s1)
    x = np.array([0.7, 0.1, 0.4, 0, 0, 0, 0])
    assert gt(x)[6] == 0.0
    diff = g(x) - gt(x)
    np.testing.assert_allclose(diff, (0.5 + 0.7**2) / 2 * off["h2"](x), atol=1e-15)
    assert sys.bss.system.fields[0].dim == 5


def test_bad_stratified_models_are_refused():
    e = sp.eye(7)
    off = {"h1": VectorField(list(e[:, 5]), SYMS, "e_h1"), "h2": VectorField(list(e[:, 6]), SYMS, "e_h2")}
    levels = {"h1": SYMS[5], "h2": SYMS[6]}
    good = VectorField([sp.cos(TH), sp.sin(TH), 1, 1, 0, 0, 0], SYMS, "g1,1")
    bottom = Stratum("S12", {"h1", "h2"}, ())
    short = sp.symbols("a b c d e", real=True)
    with pytest.raises(DimensionMismatchError, match="stratum 'S1' has 5 components, the state has 7"):
        StratifiedSystem(SYMS, levels, off, [bottom, Stratum("S1", {"h1"}, (VectorField(list(short), short, "g"),))])
    with pytest.raises(ModelError, match="not tangent"):
        lifting = VectorField([0, 0, 0, 0, 0, 1, 0], SYMS, "bad")
        StratifiedSystem(SYMS, levels, off, [bottom, Stratum("S1", {"h1"}, (lifting,))])
    with pytest.raises(ModelError, match="exactly one bottom stratum"):
        StratifiedSystem(SYMS, levels, off, [Stratum("S1", {"h1"}, (good,))])
    with pytest.raises(ModelError, match="does not change level"):
        StratifiedSystem(SYMS, levels, {"h1": off["h1"], "h2": off["h1"]}, [bottom])


def test_planner_refuses_non_commuting_strata():
    # The body field of S1 depends on the height of the lifted group 2: lowering that
    # group does not commute with walking, so switching is impossible (Corollary 1).
    e = sp.eye(7)
    off = {"h1": VectorField(list(e[:, 5]), SYMS, "e_h1"), "h2": VectorField(list(e[:, 6]), SYMS, "e_h2")}
    walk = VectorField([(1 + SYMS[6]) * sp.cos(TH), sp.sin(TH), 1, 1, 0, 0, 0], SYMS, "walk")
    swing = VectorField([0, 0, 0, 0, 1, 0, 0], SYMS, "swing")
    s2 = hexapod().strata["S2"]
    sys = StratifiedSystem(
        SYMS,
        {"h1": SYMS[5], "h2": SYMS[6]},
        off,
        [Stratum("S12", {"h1", "h2"}, ()), Stratum("S1", {"h1"}, (walk, swing)), s2],
    )
    with pytest.raises(NonCommutingError, match=r"\[e_h2, walk\]") as info:
        plan_stratified(sys, thesis_points())
    assert [(st, on, off_) for st, on, off_, _ in info.value.pairs] == [("S1", "walk", "e_h2")]


def test_planner_refuses_uncontrollable_systems_and_points_off_the_bottom(hx):
    e = sp.eye(7)
    off = {"h1": VectorField(list(e[:, 5]), SYMS, "e_h1"), "h2": VectorField(list(e[:, 6]), SYMS, "e_h2")}
    s1_only = hx.strata["S1"]
    crippled = StratifiedSystem(SYMS, {"h1": SYMS[5], "h2": SYMS[6]}, off, [Stratum("S12", {"h1", "h2"}, ()), s1_only])
    with pytest.raises(NotControllableError):
        crippled.check_controllable(np.zeros(7), ["S12", "S1"])
    with pytest.raises(NotControllableError, match="segment 1"):
        plan_stratified(crippled, thesis_points())
    pts = thesis_points()
    pts[0, 5] = 0.3
    with pytest.raises(DomainError, match=r"points\[0\].*lies in stratum 'S2'"):
        plan_stratified(hx, pts)


def test_smooth_algorithm_4_on_the_bss_with_time_scaling(hx):
    from fingerplan.core.smooth import plan_smooth_adaptive

    pts = thesis_points()[:, :5]
    plan = plan_smooth_adaptive(hx.bss.system, pts, [0, 2, 4])
    np.testing.assert_allclose([s.t_end for s in plan.segments], [2, 2.5, 3, 3.5, 4])
    assert round(float(plan.reached[0]), 2) == 7.78 and round(float(plan.reached[1]), 2) == 9.90
    # Proposition 3: the scaled flows take exactly the prescribed 4 s and reach the same state.
    assert plan.flows.total_time == pytest.approx(4.0, abs=1e-12)
    np.testing.assert_allclose(plan.flows.simulate(pts[0]), plan.reached, atol=1e-10)
