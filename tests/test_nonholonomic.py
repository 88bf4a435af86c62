"""Algorithm 13 end to end on the hexapod (thesis Section 6.3): HOS between basis points, moving-off flows, replay."""

import numpy as np
import pytest

from fingerplan.core.flows import Flow
from fingerplan.core.nonholonomic import HosSegment, plan_decomposed_hos
from fingerplan.core.oscillatory import track_line_with_hos
from fingerplan.errors import DomainError
from fingerplan.systems.hexapod import hexapod, replay_on_hexapod

X_I = np.zeros(7)
X_F = np.array([0.4, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def plan():
    return plan_decomposed_hos(hexapod(bss_order=None), X_I, X_F, 2.0, j=200, t_f=0.1)


def test_basis_points_are_the_printed_ones_6_20(plan):
    assert plan.groups == ("S12", "S1", "S2")
    printed = [[0, 0, 0, 0, 0], [0.3973, 0.3945, 0, 0.2, 0.2], [0.3973, 0.3945, 0, 0.2, 0], [0.3973, 0.3945, 0, 0, 0]]
    np.testing.assert_allclose(plan.basis_points, printed, atol=5e-5)


def test_steps_are_hos_then_flows_with_moving_off_flows_at_the_basis_points(plan):
    kinds = ["hos" if isinstance(s, HosSegment) else ("off" if s.moving_off else "on") for s in plan.steps]
    # S12 by HOS; S1: lift group 2, swing it, land; S2: lift group 1, swing it, land.
    assert kinds == ["hos", "off", "on", "off", "off", "on", "off"]
    assert plan.num_moving_off == 4
    offs = [s for s in plan.steps if isinstance(s, Flow) and s.moving_off]
    assert [(s.field.name, s.amplitude) for s in offs] == [("e_h2", 1.0), ("e_h2", -1.0), ("e_h1", 1.0), ("e_h1", -1.0)]


def test_the_replay_reaches_the_basis_points_within_the_hos_error(plan):
    hos = plan.steps[0]
    bss = hexapod(bss_order=None).bss.system
    alone = track_line_with_hos(bss.fields[0], bss.fields[1], plan.basis_points[0], plan.basis_points[1], hos.time, 200)
    # On the full state the paddling fields are the BSS fields (heights 0): the same error at b1.
    assert plan.basis_errors[1] == pytest.approx(alone.end_error, abs=1e-6)
    assert 0.05 < plan.basis_errors[1] < 0.2
    # The later groups are exact flows: the error is carried, not grown.
    assert plan.basis_errors[3] == pytest.approx(plan.basis_errors[1], abs=1e-9)
    assert plan.reached[5:] == pytest.approx([0.0, 0.0], abs=1e-14)


def test_the_robots_own_hybrid_model_follows_the_plan(plan):
    _, x = replay_on_hexapod(X_I, plan.steps)
    # Eq. (2.37) with its switches, step by step: the same states as the full-field replay.
    np.testing.assert_allclose(x, plan.states, atol=1e-9)
    heights = np.round(x[:, 5:], 12).tolist()
    assert heights == [[0, 0], [0, 0], [0, 0.1], [0, 0.1], [0, 0], [0.1, 0], [0.1, 0], [0, 0]]
    # Without the moving-off flows the lifted group's swing drags the body along: the
    # plan's switching is what makes the hybrid model reach the goal.
    no_off = [s for s in plan.steps if not (isinstance(s, Flow) and s.moving_off)]
    _, x_bad = replay_on_hexapod(X_I, no_off)
    assert np.linalg.norm(x_bad[-1, :3] - x[-1, :3]) > 0.1


def test_bad_requests_are_refused():
    with pytest.raises(DomainError, match="not in the bottom stratum"):
        plan_decomposed_hos(hexapod(bss_order=None), [0, 0, 0, 0, 0, 0.1, 0], X_F, 2.0)
