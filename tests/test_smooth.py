"""Lafferriere-Sussmann planning: Example 3, exactness on nilpotent systems, Algorithm 2."""

import numpy as np
import pytest

from fingerplan.core.fields import VectorField, state_symbols
from fingerplan.core.smooth import DriftlessSystem, plan_smooth, plan_smooth_iterated
from fingerplan.errors import (
    ConvergenceError,
    DimensionMismatchError,
    DomainError,
    NonFiniteError,
    RankDeficientError,
    ShapeError,
)
from fingerplan.systems import brockett_integrator, chained_form, thesis_example3, thesis_example4


@pytest.fixture(scope="module")
def example3():
    return thesis_example3()


def test_example3_thesis_numbers(example3):
    plan = plan_smooth(example3, [0, 0, 0], [0.5, 1, 2], T=2.0, mode="thesis")
    np.testing.assert_allclose(plan.hall_coordinates, [-1.5, 2.0, 2.0], atol=1e-10)
    # (2.27): Phi(-g1, 1.5), Phi(g2, 2), then g1, g2, -g1, -g2 for sqrt(2) each.
    r2 = np.sqrt(2.0)
    assert [(f.field.name, f.parameter) for f in plan.flows] == [
        ("g1", pytest.approx(-1.5)),
        ("g2", pytest.approx(2.0)),
        ("g1", pytest.approx(r2)),
        ("g2", pytest.approx(r2)),
        ("g1", pytest.approx(-r2)),
        ("g2", pytest.approx(-r2)),
    ]
    # The reached state is the simulation of that sequence (the thesis gives none);
    # simulate it again independently, flow by flow, with another integrator tolerance.
    x = np.zeros(3)
    for f in plan.flows:
        x = f.apply(x, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(plan.reached, x, atol=1e-9)
    assert plan.error > 1.0  # one shot is far off: the system is not nilpotent (Remark 1)


@pytest.mark.parametrize(
    "system, degree",
    [(brockett_integrator(), 2), (thesis_example4(), 2), (chained_form(4), 3), (chained_form(5), 4)],
    ids=["brockett", "example4", "chained4", "chained5"],
)
def test_exact_mode_reaches_goal_on_nilpotent_systems(system, degree):
    rng = np.random.default_rng(7)
    for _ in range(3):
        xi, xf = rng.uniform(-1.5, 1.5, (2, system.dim))
        plan = plan_smooth(system, xi, xf, T=1.0, mode="exact")
        assert plan.degree == degree
        assert plan.error < 1e-8
        # Only original fields appear in the plan.
        assert {f.field.name for f in plan.flows} <= {"g1", "g2", "f1", "f2"}


def test_thesis_mode_is_exact_on_brockett_but_not_chained_form():
    xi, xf = np.array([0.2, -0.4, 0.1]), np.array([1.0, 0.5, -0.7])
    assert plan_smooth(brockett_integrator(), xi, xf, mode="thesis").error < 1e-12
    xi4, xf4 = np.array([0.2, -0.4, 0.1, 0.3]), np.array([1.0, 0.5, -0.7, 1.1])
    assert plan_smooth(chained_form(4), xi4, xf4, mode="thesis").error > 1e-3


def test_algorithm2_reaches_1e6_on_example3(example3):
    result = plan_smooth_iterated(example3, [0, 0, 0], [0.5, 1, 2], tolerance=1e-6, max_step=1.0)
    assert result.error < 1e-6
    np.testing.assert_allclose(result.flows.simulate([0, 0, 0]), [0.5, 1, 2], atol=2e-6)


def test_algorithm2_short_steps_near_start(example3):
    result = plan_smooth_iterated(example3, [0, 0, 0], [0.1, 0.2, 0.3], tolerance=1e-7, max_step=0.1, mode="exact")
    assert result.error < 1e-7


def test_time_scaled_plan_reaches_same_state(example3):
    plan = plan_smooth(example3, [0, 0, 0], [0.05, 0.1, 0.2])
    scaled = plan.flows.scaled_to(3.0)
    assert scaled.total_time == pytest.approx(3.0)
    np.testing.assert_allclose(scaled.simulate([0, 0, 0]), plan.reached, atol=1e-10)


def test_bad_input(example3):
    with pytest.raises(ShapeError):
        plan_smooth(example3, [0, 0], [1, 1, 1])
    with pytest.raises(NonFiniteError):
        plan_smooth(example3, [0, 0, 0], [np.inf, 1, 1])
    with pytest.raises(DomainError):
        plan_smooth(example3, [0, 0, 0], [1, 1, 1], T=-1.0)
    with pytest.raises(DomainError):
        plan_smooth(example3, [0, 0, 0], [1, 1, 1], T=0.0)
    x = state_symbols(3)
    flat = DriftlessSystem([VectorField([1, 0, 0], x, "a"), VectorField([0, 1, 0], x, "b")])
    with pytest.raises(RankDeficientError) as err:
        plan_smooth(flat, [0, 0, 0], [1, 1, 1])
    assert err.value.rank == 2 and err.value.dimension == 3
    with pytest.raises(DimensionMismatchError):
        DriftlessSystem([VectorField([1, 0, 0], x, "a"), VectorField([0, 1], state_symbols(2), "b")])
    with pytest.raises(ConvergenceError):
        plan_smooth_iterated(example3, [0, 0, 0], [0.5, 1, 2], tolerance=1e-9, max_step=1.0, max_iterations=2)
