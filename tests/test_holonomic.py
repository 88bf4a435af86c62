"""Decomposed holonomic stratified planning: Theorem 5, Algorithms 10-12 (thesis Section 5.5)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from fingerplan.core.fields import VectorField, lie_bracket
from fingerplan.core.holonomic import exact_flow_times, plan_decomposed_holonomic
from fingerplan.core.involutive import CIR, check_dlarc, complete_involutive_representations
from fingerplan.core.slices import avoiding_path
from fingerplan.core.smooth import DriftlessSystem, plan_smooth
from fingerplan.core.theorem5 import (
    nilpotency_step,
    optimal_basis_representations,
    optimal_cir,
    optimal_dimension_representations,
    theorem5_conditions,
)
from fingerplan.errors import DomainError, NotControllableError, PathError, PlanningError
from fingerplan.systems.hexapod import HEXAPOD_SYMBOLS, modified_hexapod, slice_coordinates_5_47

X0 = np.array([0, 0, 0.5, 0, 0])
XT = np.array([0.4, 0.5, 0.2, 0.3, 0.1])


@pytest.fixture(scope="module")
def hexapod5():
    system = modified_hexapod()
    bss = system.bss
    fields: dict[str, list[VectorField]] = {}
    for name, f in zip(bss.origins, bss.system.fields):
        fields.setdefault(name, []).append(f)
    return system, fields, complete_involutive_representations(fields, X0)


@pytest.fixture(scope="module")
def plan(hexapod5):
    system, _, _ = hexapod5
    return plan_decomposed_holonomic(system, [*X0, 0, 0], [*XT, 0, 0])


def test_theorem5_on_the_modified_hexapod(hexapod5):
    _, fields, cirs = hexapod5
    for cir in cirs:
        rep = theorem5_conditions(cir, X0, max_degree=4)
        # AS1 and AS2 hold; no generator set is nilpotent (the thesis: "it is not checked
        # now whether ... its vector fields generate a nilpotent Lie algebra").
        assert rep.as1 and rep.as2 and not rep.as3 and not rep.holds
        assert any("AS3 (iii)" in r for r in rep.reasons)
    odr = cirs[0]
    rep = theorem5_conditions(odr, X0, max_degree=4)
    # The thesis takes gen(((1,2),(1,2),(1))) as the generators of the ODR: the same five fields.
    assert rep.generator_names() == ("g12,1", "g12,2", "g1,1", "g1,2", "g2,1")
    assert rep.structure_vector() == (2, 2, 1)
    # Independent fact: ad(g1,1)^2 g12,1 = -g12,1, so ad(g1,1) is not nilpotent (a rotation).
    g121, g11 = fields["S12"][0], fields["S1"][0]
    twice = lie_bracket(g11, lie_bracket(g11, g121))
    assert twice.equals(-g121)
    assert nilpotency_step([g121, g11], 6) is None


def test_theorem5_holds_for_a_nilpotent_cir():
    x, y, z = sp.symbols("x y z", real=True)
    ex = VectorField([1, 0, 0], (x, y, z), "ex")
    ey = VectorField([0, 1, 0], (x, y, z), "ey")
    gz = VectorField([0, x, 1], (x, y, z), "gz")  # [ex, gz] = ey: a Heisenberg algebra
    cirs = complete_involutive_representations({"A": [ex, ey], "B": [gz]}, [0.3, 0, 0])
    assert [c.label for c in cirs] == ["((1,2),(1))"]
    rep = theorem5_conditions(cirs[0], [0.3, 0, 0])
    assert rep.holds and rep.step == 2 and rep.structure_vector() == (2, 1)
    # A field that vanishes at the point: singular interior (AS2) and no span (AS1).
    sing = CIR(("A", "B"), ((0,), (0,)), (VectorField([x, 0, 0], (x, y, z), "xex"), ey))
    rep = theorem5_conditions(sing, [0, 0, 0])
    assert not rep.as1 and not rep.as2
    assert any("AS2: the interior of A has rank 0 at x but 1 nearby" in r for r in rep.reasons)


def test_algorithm_10_picks_the_odr(hexapod5):
    _, _, cirs = hexapod5
    assert {c.label for c in optimal_basis_representations(cirs)} == {c.label for c in cirs}  # all need 3 points
    odr = optimal_dimension_representations(cirs)
    assert list(odr) == [3] and [c.label for c in odr[3]] == ["((1,2),(1,2),(1,2))"]
    assert optimal_cir(cirs).label == "((1,2),(1,2),(1,2))"  # m / l = 6 / 3, as the thesis concludes


def test_no_cir_is_said_with_the_rank():
    x, y, z = sp.symbols("x y z", real=True)
    ex = VectorField([1, 0, 0], (x, y, z), "ex")
    ey = VectorField([0, 1, 0], (x, y, z), "ey")
    with pytest.raises(PlanningError, match="reach rank 2 of 3"):
        complete_involutive_representations({"A": [ex], "B": [ey]}, [0, 0, 0])
    with pytest.raises(NotControllableError, match=r"fails the decoupled LARC.*rank 2 of 3"):
        check_dlarc([[ex], [ey]], [0, 0, 0])
    gz = VectorField([0, x, 1], (x, y, z), "gz")
    with pytest.raises(NotControllableError, match="rank 2 of 3"):
        check_dlarc([[ex], [gz]], [0, 0, 0])  # [ex, gz] = ey couples two groups: not counted
    check_dlarc([[ex, gz]], [0, 0, 0])  # one group's own closure holds ey


def test_exact_flow_times_reach_the_goal(hexapod5):
    _, fields, _ = hexapod5
    gens = [*fields["S12"], *fields["S1"], fields["S2"][0]]
    smooth = plan_smooth(DriftlessSystem(gens), X0, XT, T=1.0)
    assert np.linalg.norm(smooth.reached - XT) > 0.03  # the thesis' approximation (b5 = (0.36, 0.53, ...))
    guess = [f.parameter for f in smooth.flows]
    s = exact_flow_times(gens, X0, XT, guess)
    x = X0.copy()
    from fingerplan.core.flows import flow_map

    for f, t in zip(gens, s):
        x = flow_map(f, x, t)
    np.testing.assert_allclose(x, XT, atol=1e-10)


def test_algorithm_12_end_to_end(plan):
    assert plan.cir.label == "((1,2),(1,2),(1,2))"
    assert plan.generators == ("g12,1", "g12,2", "g1,1", "g1,2", "g2,1")
    np.testing.assert_allclose(plan.smooth_reached[:2], [0.36, 0.53], atol=0.01)  # the printed b5
    assert [s.stratum for s in plan.slices] == ["S12", "S1", "S2"]
    # Moving-off flows at b1 and b2 (lift group 2, then swap) and the last landing.
    assert plan.num_moving_off == 4
    np.testing.assert_allclose(plan.basis_points[-1], XT, atol=1e-12)
    assert plan.basis_errors.max() < 1e-6 and plan.path_error < 1e-5
    np.testing.assert_allclose(plan.replay_x[-1], [*XT, 0, 0], atol=1e-6)
    # Figure 5.3: on the S12 slice the path is the straight line from x(0) to b1.
    xs = plan.slices[0].x
    chord = xs[0] + np.linspace(0, 1, len(xs))[:, None] * (xs[-1] - xs[0])
    np.testing.assert_allclose(xs, chord, atol=1e-9)
    # The replay is on the right stratum on every slice (heights 0 exactly where constrained).
    for seg in plan.slices:
        rows = np.isin(plan.replay_t, seg.t[1:-1])
        heights = plan.replay_x[rows][:, 5:]
        assert np.all((np.abs(heights) < 1e-12) == [seg.stratum in ("S12", "S1"), seg.stratum in ("S12", "S2")])


def test_obstacle_on_a_slice_is_avoided(hexapod5, plan):
    system, _, _ = hexapod5
    s1 = plan.slices[1]
    mid = s1.x[len(s1.x) // 2]
    obstacle = [*mid, 0, 0]
    detour = plan_decomposed_holonomic(system, [*X0, 0, 0], [*XT, 0, 0], obstacles=[obstacle], radius=0.05)
    d1 = detour.slices[1]
    assert len(d1.waypoints) > 2  # a detour in the slice's flat coordinates
    z_obs = s1.z[len(s1.z) // 2]
    assert np.min(np.linalg.norm(d1.z - z_obs, axis=1)) >= 0.05 - 1e-9
    assert np.min(np.linalg.norm(s1.z - z_obs, axis=1)) < 1e-12  # the straight path hits it
    np.testing.assert_allclose(detour.replay_x[-1], [*XT, 0, 0], atol=1e-6)
    # The other slices keep their straight paths (the obstacle is not on them).
    assert len(detour.slices[0].waypoints) == 2


def test_avoiding_path_errors():
    with pytest.raises(DomainError, match="start"):
        avoiding_path([0, 0], [1, 0], [[0.01, 0]], 0.05)
    with pytest.raises(PathError, match="one-dimensional"):
        avoiding_path([0.0], [1.0], [[0.5]], 0.05)
    path = avoiding_path([0, 0], [1, 0], [[0.5, 0]], 0.1)
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [1, 0]
    assert 1.0 < np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)) < 1.1


def test_plan_refuses_bad_states(hexapod5):
    system, _, _ = hexapod5
    with pytest.raises(DomainError, match="not in the bottom stratum"):
        plan_decomposed_holonomic(system, [*X0, 0.1, 0], [*XT, 0, 0])


def test_thesis_chart_5_47_to_5_49(hexapod5):
    _, fields, _ = hexapod5
    syms = HEXAPOD_SYMBOLS[:5]
    psi = sp.Matrix(slice_coordinates_5_47())
    g = sp.Matrix.hstack(*[sp.Matrix(f.expressions) for f in fields["S1"]])
    carried = sp.simplify(psi.jacobian(syms) * g)
    th = syms[2]
    assert carried == sp.Matrix([[sp.cos(th), 0], [0, 1], [0, 0], [0, 0], [0, 0]])  # eq. (5.48)
    # (5.49) at the thesis' basis points b1 = bp2 and b2 = bp4 (smooth planning with the
    # generators of ((1,2),(1,2),(1))); the printed values carry its 0.01 integration error.
    gens = [*fields["S12"], *fields["S1"], fields["S2"][0]]
    states = plan_smooth(DriftlessSystem(gens), X0, XT, T=1.0).flows.states(X0)
    f = sp.lambdify(syms, list(psi))
    bz1, bz2 = np.array(f(*states[2])), np.array(f(*states[4]))
    np.testing.assert_allclose(bz1, [-0.38, 0, -0.78, -0.33, 0.5], atol=0.015)
    np.testing.assert_allclose(bz2, [-0.15, -0.5, -0.78, -0.33, 0.5], atol=0.015)
    np.testing.assert_allclose(bz1[2:], bz2[2:], atol=1e-9)  # one slice of S1
    # The printed Taylor form agrees with the closed form to O(alpha1^4).
    taylor = np.array(sp.lambdify(syms, list(slice_coordinates_5_47(taylor=True)))(*states[4]))
    assert np.max(np.abs(taylor - bz2)) < 0.3**4 / 24
