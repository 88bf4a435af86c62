"""Link clearance in the transform: coal distances' joint gradients, and a redundant finger's steps that keep them."""

import numpy as np
import pytest
from hands import hand_urdf

from fingerplan.manipulation.trajectory import Phase, sample_phases
from fingerplan.manipulation.transform import joint_trajectory
from fingerplan.model.contacts import pose_from
from fingerplan.model.hand import Hand
from fingerplan.model.link_clearance import LinkClearance


def test_link_distance_gradients_agree_with_finite_differences(small):
    setup, centre = small
    hand, model = setup.hand, setup.model
    for request in model.geom_data.distanceRequests:
        request.gjk_tolerance = 1e-12  # coal's default 1e-6 m would drown a difference of 1e-5 rad
    clearance = LinkClearance(model, pose_from(np.eye(3), centre))
    rng = np.random.default_rng(35)
    lower, upper = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    h, kinds, worst = 1e-5, set(), 0.0
    for _ in range(6):
        q = lower + rng.uniform(0.2, 0.8, hand.nq) * (upper - lower)
        for f in hand.fingers:
            d, grad = clearance(f.index, q)
            assert len(d) == len(model.moving_pairs[f.index]) and grad.shape == (len(d), hand.nq)
            fd = np.zeros_like(grad)
            for j in range(hand.nq):
                e = np.zeros(hand.nq)
                e[j] = h
                fd[:, j] = (clearance(f.index, q + e)[0] - clearance(f.index, q - e)[0]) / (2 * h)
            worst = max(worst, float(np.abs(fd - grad).max()))
            assert np.abs(grad).max() > 1e-3  # the rates are not all zero
            kinds |= {is_object for _, is_object in model.moving_pairs[f.index]}
        # The distances are the contact model's own (link_distances, by name).
        link_obj, link_link = model.link_distances(q, pose_from(np.eye(3), centre), None)
        assert min(clearance(1, q)[0]) == pytest.approx(
            min(
                [d for n, d in link_obj.items() if model.finger_of_geometry(n) == 1]
                + [
                    d
                    for p, d in link_link.items()
                    if 1 in (model.finger_of_geometry(p[0]), model.finger_of_geometry(p[1]))
                ]
            ),
            abs=1e-9,
        )
    assert worst < 1e-7 and kinds == {True, False}  # link-object and link-link pairs both checked
    # ``within`` keeps the near pairs only.
    d_all, _ = clearance(2, q)
    d_near, g_near = clearance(2, q, within=float(np.median(d_all)))
    assert np.all(d_near < np.median(d_all)) and len(d_near) == int(np.sum(d_all < np.median(d_all)))
    assert g_near.shape == (len(d_near), hand.nq)


def test_a_redundant_finger_keeps_a_clearance_that_its_path_leaves_free():
    # A four-joint finger moves its tip 0.45 m. A "distance" that the free transform drives
    # 0.03 below zero, along the finger's self-motion (which the tip target leaves free),
    # stays at zero (to the linearisation) when the transform is asked to keep it.
    hand = Hand(hand_urdf(four_joints=True), ["f1_tip", "f2_tip", "f3_tip", "f4_tip"])
    lower, upper = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    q0 = lower + 0.5 * (upper - lower) + 0.1
    tips0 = hand.fingertip_positions(q0)
    move = Phase("move", "S134", 1.0, ("p2",), 1, finger=2, path=lambda s: tips0[1] + s * np.array([0.3, -0.2, 0.25]))
    traj = sample_phases([move], np.eye(3), np.zeros(3), tips0, "S1234", 0.02)
    free = joint_trajectory(hand, traj, q0)
    cols = list(hand.finger(2).q_indices)
    w = np.zeros(hand.nq)
    w[cols] = np.linalg.svd(hand.fingertips_and_jacobians(q0)[1][1])[2][-1]  # the self-motion at the start
    if ((free.q - q0) @ w).min() > ((q0 - free.q) @ w).min():
        w = -w
    assert ((free.q - q0) @ w).min() < -0.02

    calls = []

    def distance(finger, q, within):
        calls.append((finger, within))
        if finger != 2:
            return np.zeros(0), np.zeros((0, hand.nq))
        return np.array([(q - q0) @ w]), w[None]

    kept = joint_trajectory(hand, traj, q0, clearance=distance, margin=0.01)
    assert ((kept.q - q0) @ w).min() > -1e-4  # no closer than at the start (it began inside the margin)
    assert kept.residual < 1e-12  # and the fingertip still on its path
    assert {c[0] for c in calls} == {2} and all(c[1] == pytest.approx(0.04) for c in calls)  # only the moving finger
    np.testing.assert_allclose(
        kept.q[:, [c for c in range(hand.nq) if c not in cols]], free.q[:, [c for c in range(hand.nq) if c not in cols]]
    )
