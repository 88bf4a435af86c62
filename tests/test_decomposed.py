"""Decomposed trajectories with oscillatory inputs on the hexapod: thesis Section 6.3."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from fingerplan.core.decomposed import decompose
from fingerplan.core.fields import VectorField
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.involutive import dlarc, extended_generators, fundamental_generators, involutive_generators
from fingerplan.core.oscillatory import track_line_with_hos
from fingerplan.core.smooth import plan_smooth
from fingerplan.errors import DomainError, NonCommutingError
from fingerplan.systems.hexapod import hexapod


@pytest.fixture(scope="module")
def section_6_3():
    hx = hexapod(bss_order=None)  # the BSS of eq. (6.13)
    bss = hx.bss
    plan = plan_smooth(bss.system, np.zeros(5), [0.4, 0.4, 0, 0, 0], T=2.0)
    names = [f.name for f in bss.system.fields]
    flows = FlowSequence(
        tuple(
            Flow(f.field, f.time, f.amplitude, bss.origins[names.index(f.field.name)])
            for f in plan.flows.scaled_to(2.0)
        )
    )
    return bss, plan, flows


def test_flows_and_reached_state_as_printed(section_6_3):
    _, plan, flows = section_6_3
    np.testing.assert_allclose(np.round([abs(f.amplitude) for f in flows], 4), 1.2485, atol=1e-12)
    times = sorted({round(f.time, 4) for f in flows})
    assert times == [0.1602, 0.3398]
    np.testing.assert_allclose(np.round(plan.reached, 4), [0.3973, 0.3945, 0, 0, 0], atol=1e-12)


def test_basis_points_eq_6_20(section_6_3):
    _, _, flows = section_6_3
    d = decompose(flows, np.zeros(5))
    assert d.groups == ("S12", "S1", "S2")
    printed = [[0, 0, 0, 0, 0], [0.3973, 0.3945, 0, 0.2, 0.2], [0.3973, 0.3945, 0, 0.2, 0], [0.3973, 0.3945, 0, 0, 0]]
    np.testing.assert_allclose(np.round(d.basis_points, 4), printed, atol=1e-12)
    # Regrouping only swaps commuting flows: the end point is the plan's own.
    np.testing.assert_allclose(d.basis_points[-1], flows.simulate(np.zeros(5)), atol=1e-13)


def test_dlarc_and_generators(section_6_3):
    bss, _, _ = section_6_3
    g = bss.system.fields
    pgen = involutive_generators([g[0], g[1]], np.zeros(5))
    # pgen of the S12 closure (6.16): g1,1, g1,2, g1,3 = [g1,1, g1,2] and a degree-3 bracket.
    # The thesis takes [g1,2, g1,3] = (2 cos, 2 sin, 0, 0, 0); the first one in P. Hall order
    # is [g1,1, g1,3] = -(2 cos, 2 sin, 0, 0, 0): the same direction.
    assert len(pgen) == 4
    assert pgen[3].name == "[g12,1,[g12,1,g12,2]]"
    th = 0.7
    x = np.array([0.0, 0.0, th, 0.0, 0.0])
    np.testing.assert_allclose(pgen[2](x), [-2 * np.sin(th), 2 * np.cos(th), 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(pgen[3](x), [-2 * np.cos(th), -2 * np.sin(th), 0, 0, 0], atol=1e-15)
    assert dlarc([[g[0], g[1]], [g[2]], [g[3]]], np.zeros(5)) == (True, 5, 5)
    # Definitions 36-37 for the CDNR (6.17): fgen lists the strata's fields (6.18), egen
    # replaces S12's by the P. Hall generators of its closure (6.19; the thesis lists the
    # fields of S1 and S2 twice, they are equal on the bottom).
    groups = [[g[0], g[1]], [g[2]], [g[3]]]
    assert [f.name for f in fundamental_generators(groups)] == [f.name for f in g]
    egen = extended_generators(groups, np.zeros(5))
    assert [f.name for f in egen] == [*(f.name for f in pgen), g[2].name, g[3].name]
    assert np.linalg.matrix_rank(np.column_stack([f(np.zeros(5)) for f in egen])) == 5
    assert dlarc([[g[2]], [g[3]]], np.zeros(5)) == (False, 2, 5)


def test_hos_tracks_the_straight_line_better_as_j_grows(section_6_3):
    bss, _, flows = section_6_3
    g = bss.system.fields
    b = decompose(flows, np.zeros(5)).basis_points
    errs = [track_line_with_hos(g[0], g[1], b[0], b[1], 1.66, j).max_error for j in (50, 200, 800)]
    assert errs[0] > errs[1] > errs[2]
    slope = np.polyfit(np.log([50, 200, 800]), np.log(errs), 1)[0]
    assert -0.7 < slope < -0.3  # the HOS rate j^(-1/2) of Example 4


def test_bad_decompositions_are_refused():
    x, y = sp.symbols("x y", real=True)
    f = VectorField([1, 0], (x, y), "f")
    g = VectorField([0, x], (x, y), "g")
    seq = FlowSequence((Flow(g, 1.0, 1.0, "A"), Flow(f, 1.0, 1.0, "B")))
    with pytest.raises(NonCommutingError, match=r"\[g, f\]|\[f, g\]|cannot be regrouped"):
        decompose(seq, [0, 0], order=["B", "A"])
    # Two inputs on R^3 with f = e_x, g = e_y: their bracket is zero, the line along z leaves the slice.
    z = sp.symbols("z", real=True)
    e1 = VectorField([1, 0, 0], (x, y, z), "e1")
    e2 = VectorField([0, 1, 0], (x, y, z), "e2")
    with pytest.raises(DomainError, match="leaves the slice"):
        track_line_with_hos(e1, e2, [0, 0, 0], [0, 0, 1], 1.0, 100.0)


# -- Chapter 5: the modified (holonomic) hexapod of Section 5.5 --------------------------
def _bss_fields(system):
    bss = system.bss
    out: dict[str, list] = {}
    for name, f in zip(bss.origins, bss.system.fields):
        out.setdefault(name, []).append(f)
    return out


def test_six_cirs_of_eq_5_46():
    from fingerplan.core.involutive import complete_involutive_representations
    from fingerplan.systems.hexapod import modified_hexapod

    fields = _bss_fields(modified_hexapod())
    cirs = complete_involutive_representations(fields, [0, 0, 0.5, 0, 0])
    labels = {c.label for c in cirs}
    assert labels == {
        "((1,2),(1,2),(1))",
        "((1,2),(1,2),(2))",
        "((1,2),(1,2),(1,2))",
        "((1),(1,2),(1,2))",
        "((1,2),(1),(1,2))",
        "((1,2),(2),(1,2))",
    }
    # ((2),(1,2),(1,2)) is not one: g12,2, g1,1 and g2,1 move the body only along its heading.
    assert "((2),(1,2),(1,2))" not in labels
    assert cirs[0].label == "((1,2),(1,2),(1,2))" and cirs[0].dimension == 6  # the ODR


def test_basis_points_of_section_5_5_and_a_straight_line_on_the_first_slice():
    from fingerplan.core.involutive import complete_involutive_representations
    from fingerplan.core.slices import follow_line_on_slice
    from fingerplan.core.smooth import DriftlessSystem
    from fingerplan.systems.hexapod import modified_hexapod

    fields = _bss_fields(modified_hexapod())
    x0 = np.array([0, 0, 0.5, 0, 0])
    cir = next(c for c in complete_involutive_representations(fields, x0) if c.label == "((1,2),(1,2),(1))")
    plan = plan_smooth(DriftlessSystem(list(cir.fields)), x0, [0.4, 0.5, 0.2, 0.3, 0.1], T=1.0)
    states = plan.flows.states(x0)
    printed = [  # the paper's b1..b5 (the thesis' own integration error is about 0.01)
        [-0.11, 0.21, 0.5, 0, 0],
        [-0.38, 0.06, 0.5, 0, 0],
        [-0.15, 0.24, 0.8, 0.3, 0],
        [-0.15, 0.24, 0.8, 0.3, -0.5],
        [0.36, 0.53, 0.2, 0.3, 0.1],
    ]
    np.testing.assert_allclose(states[1:], printed, atol=0.015)
    # Figure 5.3: on the slice of S12 (theta and the leg angles fixed) the straight line
    # from x(0) to the end of the S12 flows is followed exactly.
    _, _, dev = follow_line_on_slice(fields["S12"], x0, states[2], 1.0)
    assert dev < 1e-9
    with pytest.raises(DomainError, match="leaves the slice"):
        follow_line_on_slice(fields["S12"], x0, states[3], 1.0)


def test_best_strata_order_eq_5_29():
    from fingerplan.core.decomposed import best_strata_order

    x, y = sp.symbols("x y", real=True)
    ex = VectorField([1, 0], (x, y), "ex")
    ey = VectorField([0, 1], (x, y), "ey")
    flows = FlowSequence((Flow(ey, 1.0, 1.0, "B"), Flow(ex, 2.0, 1.0, "A")))

    def along_x_then_y(t):
        return [min(t, 2.0), max(0.0, t - 2.0)]

    d, cost, costs = best_strata_order(flows, [0, 0], along_x_then_y)
    assert d.groups == ("A", "B") and cost == 0.0
    # B first reaches (0, 1) at t = 1, where the desired point is (1, 0): cost sqrt(2).
    assert costs[("B", "A")] == pytest.approx(np.sqrt(2.0), rel=1e-12)
    # Orders that would swap non-commuting flows are not candidates.
    g = VectorField([0, x], (x, y), "g")
    stuck = FlowSequence((Flow(g, 1.0, 1.0, "B"), Flow(ex, 1.0, 1.0, "A")))
    _, _, costs = best_strata_order(stuck, [0, 0], along_x_then_y)
    assert list(costs) == [("B", "A")]


def test_slice_chart_algorithm_11():
    from fingerplan.core.slices import SliceChart, follow_line_on_slice
    from fingerplan.core.smooth import DriftlessSystem
    from fingerplan.systems.hexapod import modified_hexapod

    fields = _bss_fields(modified_hexapod())
    x0 = np.array([0, 0, 0.5, 0, 0])
    order = [*fields["S12"], *fields["S1"], fields["S2"][0]]
    plan = plan_smooth(DriftlessSystem(order), x0, [0.4, 0.5, 0.2, 0.3, 0.1], T=1.0)
    states = plan.flows.states(x0)
    b1, b2 = states[2], states[4]  # the ends of the S12 and S1 flows (the thesis' b1, b2)
    chart = SliceChart(fields["S1"], [*fields["S12"], fields["S2"][0]], b1)
    # Psi^-1 round trip, and both points on one slice of S1's distribution.
    z2 = chart.to_coordinates(b2, [0.3, -0.5, 0, 0, 0])
    np.testing.assert_allclose(chart.to_point(z2), b2, atol=1e-10)
    np.testing.assert_allclose(z2[2:], 0.0, atol=1e-9)
    _, xs = chart.line(b1, b2, samples=201)
    np.testing.assert_allclose(xs[0], b1, atol=1e-10)
    np.testing.assert_allclose(xs[-1], b2, atol=1e-10)

    def off_slice(path):
        # Largest part of the path's tangent outside span(g1,1, g1,2) (central differences).
        worst = 0.0
        for k in range(1, len(path) - 1):
            tangent = path[k + 1] - path[k - 1]
            basis = np.column_stack([f(path[k]) for f in fields["S1"]])
            a, *_ = np.linalg.lstsq(basis, tangent, rcond=None)
            worst = max(worst, np.linalg.norm(basis @ a - tangent) / np.linalg.norm(tangent))
        return worst

    assert off_slice(xs) < 1e-4  # the mapped path stays on the slice (to O(h^2))
    chord = np.linspace(b1, b2, 201)
    assert off_slice(chord) > 1e-2  # the straight chord in x does not
    with pytest.raises(DomainError, match="leaves the slice"):
        follow_line_on_slice(fields["S1"], b1, b2, 1.0)
    with pytest.raises(DomainError, match="not on one slice"):
        chart.line(b1, states[5])
