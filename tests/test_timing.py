"""The time law against its closed forms, and uniform resampling."""

from __future__ import annotations

import numpy as np
import pytest

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.timing import TimeLaw, phase_runs, resample, time_parametrise
from fingerplan.manipulation.trajectory import FittedTrajectory, Phase, rest_to_rest
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.hand import load_thesis_hand

HAND = load_thesis_hand()
# The quintic's largest first and second derivatives: 15/8 at 1/2, 10/sqrt(3) at (3 -+ sqrt 3)/6.
SIGMA1_MAX, SIGMA2_MAX = 15.0 / 8.0, 10.0 / np.sqrt(3.0)


def straight(length, samples=41, phases=1):
    """One joint moving ``length`` rad along a straight line in each of ``phases`` phases (unit flow time each)."""
    s = np.linspace(0.0, 1.0, samples)[1:]
    t = np.concatenate([[0.0], *[k + s for k in range(phases)]])
    phase = np.concatenate([[0], *[np.full(s.size, k) for k in range(phases)]])
    n = t.size
    q = np.tile(HAND.neutral(), (n, 1))
    q[:, 0] += length * t
    kinds = tuple(Phase("object", "S1234", 1.0, ("wx",), k + 1) for k in range(phases))
    traj = FittedTrajectory(
        t, np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 4, 3)), ("S1234",) * n, phase, kinds, "S1234"
    )
    return traj, JointTrajectory(t, q, 0.0, 0.0, 1.0)


def test_the_profile_rests_at_both_ends():
    s, s1, s2 = rest_to_rest(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s, [0.0, 1.0])
    np.testing.assert_allclose(s1, 0.0)
    np.testing.assert_allclose(s2, 0.0)
    tau = np.linspace(0, 1, 100001)
    assert rest_to_rest(tau)[1].max() == pytest.approx(SIGMA1_MAX, rel=1e-9)
    assert np.abs(rest_to_rest(tau)[2]).max() == pytest.approx(SIGMA2_MAX, rel=1e-8)


@pytest.mark.parametrize("length", [0.05, 2.0])
def test_a_straight_joint_move_takes_its_closed_form_time(length):
    # Speed-limited: T = sigma1_max L / (eta v); acceleration-limited: sqrt(sigma2_max L / (eta a)).
    law = TimeLaw(max_acceleration=5.0, limit_fraction=0.9)
    traj, joints = straight(length)
    timed, out = time_parametrise(HAND, traj, joints, law)
    v = HAND.model.velocityLimit[0]
    expect = max(SIGMA1_MAX * length / (0.9 * v), np.sqrt(SIGMA2_MAX * length / (0.9 * 5.0)))
    assert timed.t[-1] == pytest.approx(expect, rel=2e-3)
    assert timed.phases[0].duration == pytest.approx(timed.t[-1], rel=1e-12)
    assert timed.phases[0].flow_time == 1.0
    # The joints keep their angles; velocities and accelerations within the limits, zero at the ends.
    np.testing.assert_array_equal(out.q, joints.q)
    assert np.abs(out.qd[:, 0]).max() <= 0.9 * v * (1 + 1e-9)
    assert np.abs(out.qdd[:, 0]).max() <= 0.9 * 5.0 * (1 + 1e-9)
    assert out.qd[0, 0] == out.qd[-1, 0] == 0.0
    # The velocities are the derivative of the angles (central differences of the timed samples).
    mid = slice(5, -5)
    fd = np.gradient(out.q[:, 0], out.t)
    np.testing.assert_allclose(fd[mid], out.qd[mid, 0], rtol=2e-2, atol=1e-3 * length)


def test_every_phase_starts_and_ends_at_rest():
    traj, joints = straight(0.3, phases=3)
    _, out = time_parametrise(HAND, traj, joints)
    assert phase_runs(traj.phase) == [(0, 40), (40, 80), (80, 120)]
    for a, b in phase_runs(traj.phase):
        assert np.all(out.qd[[a, b]] == 0.0) and np.all(out.qdd[[a, b]] == 0.0)
    assert np.all(np.diff(out.t) > 0)


def test_resampling_matches_the_samples_and_their_derivatives():
    traj, joints = straight(0.8, phases=2)
    _, out = time_parametrise(HAND, traj, joints)
    rate = 500.0
    js = resample(out, rate)
    assert js.t[0] == out.t[0] and js.t[-1] <= out.t[-1] and np.allclose(np.diff(js.t), 1 / rate)
    # Each phase is q0 + L sigma((t - t_start) / T) exactly (a straight joint path).
    starts = [out.t[a] for a, _ in phase_runs(traj.phase)] + [out.t[-1]]
    k = np.searchsorted(starts, js.t, side="right") - 1
    k = np.minimum(k, 1)
    tau = (js.t - np.take(starts, k)) / (np.take(starts, k + 1) - np.take(starts, k))
    exact = HAND.neutral()[0] + 0.8 * (k + rest_to_rest(tau)[0])
    np.testing.assert_allclose(js.q[:, 0], exact, atol=1e-5)
    np.testing.assert_allclose(np.gradient(js.q[:, 0], js.t)[2:-2], js.qd[2:-2, 0], atol=2e-3)
    np.testing.assert_allclose(np.gradient(js.qd[:, 0], js.t)[2:-2], js.qdd[2:-2, 0], atol=5e-2)
    with pytest.raises(InvalidInputError, match="no time law"):
        resample(joints, rate)
    with pytest.raises(InvalidInputError, match="10,000,000"):
        resample(out, 1e12)
