"""A lab's own small hand (4 fingers x 4 joints, 5/4/3 cm links): its failure is named, and the pair check is exact."""

import itertools
import math

import numpy as np
import pytest
from hands import small_hand_urdf

import fingerplan as fp
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation._candidates import PairClearance
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.model.contacts import pose_from


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("small") / "small4x4.urdf"
    path.write_text(small_hand_urdf())
    return hand_scene(str(path), PhysicalSettings())


def test_pair_clearance_agrees_with_the_link_link_limit(small):
    # Joints drawn at random for every finger: the pair check finds two colliding fingers
    # exactly when the full link-link limit finds links of two fingers too near.
    setup, _ = small
    hand, model = setup.hand, setup.model
    limit = setup.state_limits().link_link
    pairs = PairClearance(model, limit.min_distance)
    rng = np.random.default_rng(38)
    lower, upper = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    found = {True: 0, False: 0}
    for trial in range(60):
        q = lower + rng.uniform(0.2, 0.8, len(lower)) * (upper - lower)
        _, link_link = model.link_distances(q, pose_from())
        between = {
            p: d
            for p, d in link_link.items()
            if None not in (model.finger_of_geometry(p[0]), model.finger_of_geometry(p[1]))
        }
        expected = min(between.values()) < limit.min_distance
        got = pairs.collide(list(range(trial * 4, trial * 4 + 4)), q)  # fresh keys: computed, not cached
        assert (got is not None) == expected
        if got is not None:
            names = [p for p, d in between.items() if d < limit.min_distance]
            fingers = {tuple(sorted((model.finger_of_geometry(a), model.finger_of_geometry(b)))) for a, b in names}
            assert got in fingers
        found[expected] += 1
    assert found[True] and found[False]  # both outcomes were exercised
    # and a pair's answer is kept: the same candidates at other joints give the first answer
    q0 = hand.neutral()
    first = pairs.collide([0, 1, 2, 3], q0)
    assert pairs.collide([0, 1, 2, 3], lower) == first


@pytest.mark.slow
def test_the_small_hand_fails_naming_the_colliding_fingers(small):
    setup, centre = small
    with pytest.raises(GraspUnreachableError, match=r"the fingers collide \(the last tried: fingers \d and \d\)"):
        fp.plan(fp.rotation_task((1, 1, 1), math.radians(20), position=centre), setup, "decomposed")


def test_every_finger_pair_of_the_small_hand_has_link_pairs(small):
    setup, _ = small
    for i, j in itertools.combinations(range(1, 5), 2):
        assert setup.model.finger_pair_distances(setup.hand.neutral(), [(i, j)])[0] < math.inf
