"""Highly oscillatory inputs (Example 4): convergence to the bracket direction."""

import numpy as np
import pytest

from fingerplan.core.oscillatory import oscillatory_input, simulate_oscillatory_bracket
from fingerplan.errors import DomainError
from fingerplan.systems import thesis_example4


def test_example4_closed_form():
    """x1 = sin(jt)/sqrt(j), x2 = (1 - cos jt)/sqrt(j), x3 = t/2 - sin(2jt)/(4j)."""
    f1, f2 = thesis_example4().fields
    j = 50.0
    run = simulate_oscillatory_bracket(f1, f2, [0, 0, 0], 1.0, j)
    t = run.t
    exact = np.column_stack(
        [np.sin(j * t) / np.sqrt(j), (1 - np.cos(j * t)) / np.sqrt(j), t / 2 - np.sin(2 * j * t) / (4 * j)]
    )
    np.testing.assert_allclose(run.x, exact, atol=1e-8)
    np.testing.assert_allclose(run.x_limit[:, 2], t / 2, atol=1e-12)


def test_error_shrinks_like_one_over_sqrt_j():
    f1, f2 = thesis_example4().fields
    js = np.array([10.0, 40.0, 160.0, 640.0])
    errs = np.array([simulate_oscillatory_bracket(f1, f2, [0, 0, 0], 1.0, j).max_error for j in js])
    assert np.all(np.diff(errs) < 0)
    slope = np.polyfit(np.log(js), np.log(errs), 1)[0]
    assert slope == pytest.approx(-0.5, abs=0.05)


def test_bad_frequency():
    with pytest.raises(DomainError):
        oscillatory_input(0.0)
