"""A lab's own small hand (4 fingers x 4 joints, 5/4/3 cm links): it turns its sphere, and the pair check is exact."""

import itertools
import math

import numpy as np
import pytest

import fingerplan as fp
from fingerplan.errors import GraspUnreachableError, NonFiniteError
from fingerplan.manipulation._candidates import PairClearance
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.model.contacts import pose_from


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
def test_the_small_hand_grasps_its_sphere_facing_the_bases_and_turns_it(small):
    # Issue 32: a hand of a few centimetres without quadrants grasps and turns a sphere sized
    # for it. Its mid-range fingertips are all inside the sphere, so each finger prefers the
    # point level with the centre toward its base; a plan is returned only when it verifies.
    setup, centre = small
    plan = fp.plan(fp.rotation_task((0, 0, 1), math.radians(20), position=centre), setup, "decomposed")
    tips = plan.trajectory.tips_palm()[0]
    for f in setup.hand.fingers:  # the first contacts face the fingers' bases (within 45 degrees)
        contact = tips[f.index - 1] - np.asarray(centre)
        base = f.base.translation - np.asarray(centre)
        cos = (contact[:2] @ base[:2]) / (np.linalg.norm(contact[:2]) * np.linalg.norm(base[:2]))
        assert cos > math.cos(math.radians(45)), (f.index, cos)
    final = plan.trajectory.rotation[-1]
    assert np.isclose(math.degrees(math.acos(np.clip((np.trace(final) - 1) / 2, -1, 1))), 20.0, atol=1e-6)


@pytest.mark.slow
def test_the_small_hand_turns_its_sphere_about_an_oblique_axis(small):
    # About (1, 1, 1) a finger lifting from its old contact grazed one that had already
    # relocated (verification failed after 17 s), and checking every finger beside every
    # other's old contact refused the turn at its first subsegment: the relocation orders
    # are checked, each path beside the others where they are meanwhile.
    setup, centre = small
    plan = fp.plan(fp.rotation_task((1, 1, 1), math.radians(20), position=centre), setup, "decomposed")
    relocated = [ph.finger for ph in plan.trajectory.phases if ph.finger is not None]
    assert plan.subsegments > 1 and len(set(relocated)) > 1  # fingers took turns
    assert plan.report.ok  # and the verifier, which checks every link pair at every sample, passed them


@pytest.mark.slow
def test_a_cube_the_allegros_fingers_collide_on_is_refused_naming_them(tmp_path):
    from fingerplan.model.object_set import everyday_objects

    path = tmp_path / "cube.stl"
    everyday_objects(0.07)["cube"].mesh.export(path)
    setup, centre = hand_scene("allegro-right", PhysicalSettings(mu=0.8), str(path))
    # Algorithm 7 relocates every finger every subsegment, so that each three-finger grasp
    # must hold at the start: on this cube none does whose fingers clear each other.
    with pytest.raises(GraspUnreachableError, match=r"the fingers collide \(the last tried: fingers \d and \d\)"):
        fp.plan(fp.rotation_task((0, 0, 1), math.radians(30), position=centre), setup, "stratified")


def test_the_relocation_order_check_agrees_with_the_link_link_distances(small):
    # Fingers relocating one at a time in a random order, each along a path of joints from
    # its held contact to its new one: order_blocked names the first finger of the order
    # that comes too near another (the lowest-numbered), and where that other was, exactly
    # when coal's full link-link distances of the same configurations (the fingers before
    # it at their new joints, those after at their held ones) have a pair of the two too
    # near: closer than the margin along the way, or than the one at a contact where it lands.
    setup, _ = small
    hand, model = setup.hand, setup.model
    rng = np.random.default_rng(32)
    lower, upper = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    at_contact, along = 0.003, 0.001
    found = {True: 0, False: 0}
    for trial in range(30):
        held, new = (lower + rng.uniform(0.2, 0.8, len(lower)) * (upper - lower) for _ in range(2))
        order = tuple(int(f) for f in rng.permutation(4) + 1)
        keys = [trial * 4 + k for k in range(4)]
        pairs = PairClearance(model, 0.0, (held, at_contact, along))
        paths = {}
        for f in hand.fingers:
            cols = list(f.q_indices)
            paths[f.index] = np.linspace(held[cols], new[cols], 5)
            pairs.paths[(f.index, keys[f.index - 1])] = paths[f.index]
        expected, moved = None, set()
        for f in order:
            near = set()
            for row, qf in enumerate(paths[f][1:]):
                q = held.copy()
                for g in moved:
                    q[list(hand.finger(g).q_indices)] = new[list(hand.finger(g).q_indices)]
                q[list(hand.finger(f).q_indices)] = qf
                _, link_link = model.link_distances(q, pose_from())
                limit = at_contact if row == len(paths[f]) - 2 else along
                for (a, b), d in link_link.items():
                    ends = {model.finger_of_geometry(a), model.finger_of_geometry(b)}
                    if d < limit and f in ends and None not in ends and len(ends) == 2:
                        near |= ends - {f}
            if near:
                expected = (f, min(near), min(near) in moved)
                break
            moved.add(f)
        assert pairs.order_blocked(keys, new, order) == expected
        found[expected is not None] += 1
    assert found[True] and found[False]


def test_every_finger_pair_of_the_small_hand_has_link_pairs(small):
    setup, _ = small
    for i, j in itertools.combinations(range(1, 5), 2):
        assert setup.model.finger_pair_distances(setup.hand.neutral(), [(i, j)])[0] < math.inf


def test_the_ik_screen_of_later_starts_loses_no_reachable_target(small, monkeypatch):
    # Targets from forward kinematics at random joints (reachable), and the same moved by 3 %
    # of the reach (some beyond it): the IK with its later starts screened together finds
    # exactly the targets, and the joints, that trying every start in turn finds.
    import fingerplan.model.ik as ik
    from fingerplan.errors import SingularConfigurationError, UnreachableError

    hand = small[0].hand
    rng = np.random.default_rng(33)

    def solve(f, p):
        try:
            return hand.inverse_kinematics(f.index, p, check_limits=False).q
        except (UnreachableError, SingularConfigurationError):
            return None

    found = {"reached": 0, "refused": 0}
    for f in hand.fingers:
        qs = f.lower + rng.uniform(0, 1, (20, f.num_joints)) * (f.upper - f.lower)
        tips = np.array(
            [hand.fingertip_positions(hand.set_finger_q(hand.neutral(), f.index, q))[f.index - 1] for q in qs]
        )
        for p in np.vstack([tips, tips + rng.normal(size=tips.shape) * 0.03 * hand.reach(f.index)]):
            monkeypatch.setattr(ik, "SEQUENTIAL_STARTS", 2)
            screened = solve(f, p)
            monkeypatch.setattr(ik, "SEQUENTIAL_STARTS", 10**9)
            full = solve(f, p)
            assert (screened is None) == (full is None)
            if full is not None:
                np.testing.assert_array_equal(screened, full)
            found["reached" if full is not None else "refused"] += 1
    assert found["reached"] >= 100 and found["refused"] >= 5  # both outcomes exercised


@pytest.mark.parametrize("hand_name", ["small", "thesis"])
def test_ik_of_many_targets_at_once_answers_as_one_by_one(small, hand_name):
    # Contact selection's batched IK: for targets from forward kinematics at random joints
    # (reachable), the same moved by 3 % of the reach (some beyond it) and points on a grid
    # around the palm (mostly out of reach), every answer is the per-point IK's: the same
    # refusal, or the same joints (to rounding: the batched kinematics differ in the last bits).
    from fingerplan.model._ik_batch import inverse_kinematics_each

    hand = small[0].hand if hand_name == "small" else fp.ManipulationSetup().hand
    rng = np.random.default_rng(34)
    outcomes = {"reached": 0, "refused": 0}
    for f in hand.fingers:
        qs = f.lower + rng.uniform(0, 1, (15, f.num_joints)) * (f.upper - f.lower)
        tips = np.array(
            [hand.fingertip_positions(hand.set_finger_q(hand.neutral(), f.index, q))[f.index - 1] for q in qs]
        )
        reach = hand.reach(f.index)
        grid = f.base.translation + reach * rng.uniform(-1.0, 1.0, (30, 3))
        targets = np.vstack([tips, tips + rng.normal(size=tips.shape) * 0.03 * reach, grid])
        for p, got in zip(targets, inverse_kinematics_each(hand, f.index, targets)):
            try:
                one = hand.inverse_kinematics(f.index, p, check_limits=False)
            except fp.PlanningError as exc:
                assert type(got) is type(exc), (p, got, exc)
                outcomes["refused"] += 1
                continue
            assert isinstance(got, fp.model.ik.IKResult), (p, got)
            np.testing.assert_allclose(got.q, one.q, atol=1e-9)
            assert got.residual <= 1e-10 and got.sigma_min == pytest.approx(one.sigma_min, rel=1e-6)
            outcomes["reached"] += 1
    assert outcomes["reached"] >= 60 and outcomes["refused"] >= 30  # both outcomes exercised
    # A target that is not a finite point is refused before any work, as the per-point IK refuses it.
    with pytest.raises(NonFiniteError):
        inverse_kinematics_each(hand, 1, [[np.nan, 0.0, 0.0]])
