"""The hand on Pinocchio: Jacobian vs eq. (4.3) and finite differences, IK round trips."""

import numpy as np
import pytest

from fingerplan.errors import (
    FingerplanError,
    InvalidInputError,
    ModelError,
    NonFiniteError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.physical import PhysicalSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.hand import Hand, load_thesis_hand, thesis_hand_urdf
from fingerplan.model.thesis_finger import thesis_finger_ik, thesis_finger_tip


@pytest.fixture(scope="module")
def hand():
    return load_thesis_hand()


def random_q(hand, rng):
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    return rng.uniform(lo + 0.05, hi - 0.05)


def eq_4_3(q1, q2, q3):
    """The thesis' printed Jacobian of finger 1 in its base frame (column 3 as printed)."""
    rho = np.sin(q2) + np.sin(q2 - q3)
    drho2 = np.cos(q2) + np.cos(q2 - q3)
    dh2 = -np.sin(q2) - np.sin(q2 - q3)
    c1 = [-rho * np.sin(q1), rho * np.cos(q1), 0.0]
    c2 = [drho2 * np.cos(q1), drho2 * np.sin(q1), dh2]
    c3_printed = [np.cos(q2 - q3) * np.cos(q1), np.cos(q2 - q3) * np.sin(q1), -np.sin(q2 - q3)]
    return np.column_stack([c1, c2, c3_printed])


def test_forward_kinematics_closed_form(hand):
    rng = np.random.default_rng(10)
    for _ in range(20):
        q = random_q(hand, rng)
        for f in hand.fingers:
            q1, q2, q3 = hand.finger_q(q, f.index)
            rho, h = np.sin(q2) + np.sin(q2 - q3), np.cos(q2) + np.cos(q2 - q3)
            expect = f.base.act(np.array([rho * np.cos(q1), rho * np.sin(q1), h]))
            np.testing.assert_allclose(hand.fingertip_position(q, f.index), expect, atol=1e-14)


def test_jacobian_against_eq_4_3_and_finite_differences(hand):
    rng = np.random.default_rng(11)
    rot = hand.finger(1).base.rotation
    for _ in range(20):
        q = random_q(hand, rng)
        jac_palm = hand.fingertip_jacobian(q, 1)
        jac_base = rot.T @ jac_palm
        printed = eq_4_3(*hand.finger_q(q, 1))
        np.testing.assert_allclose(jac_base[:, :2], printed[:, :2], atol=1e-12)
        # Column 3 of (4.3) has the wrong sign in all three rows.
        np.testing.assert_allclose(jac_base[:, 2], -printed[:, 2], atol=1e-12)
        for f in hand.fingers:
            eps = 1e-6
            fd = np.column_stack(
                [
                    (
                        hand.fingertip_position(q + eps * np.eye(hand.nq)[k], f.index)
                        - hand.fingertip_position(q - eps * np.eye(hand.nq)[k], f.index)
                    )
                    / (2 * eps)
                    for k in f.q_indices
                ]
            )
            np.testing.assert_allclose(hand.fingertip_jacobian(q, f.index), fd, atol=1e-8)
        # one forward-kinematics pass gives every fingertip and Jacobian the per-finger calls give
        tips, jacs = hand.fingertips_and_jacobians(q)
        np.testing.assert_allclose(tips, hand.fingertip_positions(q), atol=1e-15)
        for f, jac in zip(hand.fingers, jacs):
            np.testing.assert_allclose(jac, hand.fingertip_jacobian(q, f.index), atol=1e-15)


def test_ik_round_trips(hand):
    rng = np.random.default_rng(12)
    worst = 0.0
    for _ in range(100):
        q = random_q(hand, rng)
        for f in hand.fingers:
            target = hand.fingertip_position(q, f.index)
            ik = hand.inverse_kinematics(f.index, target)
            reached = hand.fingertip_position(hand.set_finger_q(q, f.index, ik.q), f.index)
            worst = max(worst, float(np.linalg.norm(reached - target)))
            np.testing.assert_allclose(ik.q, hand.finger_q(q, f.index), atol=1e-7)
    assert worst < 1e-12


def test_ik_warm_start_and_branches(hand):
    target = np.array([0.6, 0.75, 0.1])
    f = hand.finger(1)
    down = hand.inverse_kinematics(1, target)
    # The closed form (an independent oracle): the hand's limits keep the elbow-down branch.
    closed_down = thesis_finger_ik(f.base, target, f.lower, f.upper, "down")
    closed_up = thesis_finger_ik(f.base, target, f.lower - 10, f.upper + 10, "up")
    np.testing.assert_allclose(down.q, closed_down, atol=1e-10)
    assert down.q[2] > 0 > closed_up[2]
    np.testing.assert_allclose(f.base.act(thesis_finger_tip(closed_up)), target, atol=1e-12)
    warm = hand.inverse_kinematics(1, target + np.array([0.01, 0.0, 0.0]), q_init=down.q)
    assert warm.residual < 1e-12 and warm.iterations <= 6


def test_ik_without_the_closed_form_seed(hand):
    # The same hand without its closed-form seed: the generic solver (damped Newton within
    # the limits from the middle of the limits and a grid) finds the same answers.
    plain = Hand(thesis_hand_urdf(), hand.tip_frames)
    rng = np.random.default_rng(13)
    for _ in range(30):
        q = random_q(hand, rng)
        for f in hand.fingers:
            target = hand.fingertip_position(q, f.index)
            ik = plain.inverse_kinematics(f.index, target)
            np.testing.assert_allclose(
                plain.fingertip_position(plain.set_finger_q(q, f.index, ik.q), f.index), target, atol=1e-12
            )
            assert np.all(ik.q >= f.lower - 1e-12) and np.all(ik.q <= f.upper + 1e-12)
    with pytest.raises(UnreachableError):
        plain.inverse_kinematics(1, [5.0, 5.0, 0.0])


def test_hand_from_a_urdf_path(tmp_path, hand):
    path = tmp_path / "hand.urdf"
    path.write_text(thesis_hand_urdf())
    loaded = Hand(path, hand.tip_frames)
    assert loaded.urdf_path == path and loaded.nq == hand.nq
    q = hand.neutral()
    np.testing.assert_allclose(loaded.fingertip_positions(q), hand.fingertip_positions(q), atol=1e-15)
    with pytest.raises(ModelError, match="neither"):
        Hand(tmp_path / "missing.urdf", hand.tip_frames)


def test_initial_grasp_joint_values_are_equal(hand):
    qs = [hand.inverse_kinematics(f.index, 0.5 * np.sqrt(2) * np.array([*f.quadrant, 0.0])).q for f in hand.fingers]
    for q in qs[1:]:
        np.testing.assert_allclose(q, qs[0], atol=1e-12)
    np.testing.assert_allclose(qs[0][0], np.pi / 4, atol=1e-12)
    # BRIEF: the contact is (0.293, 0.293, 0) in finger 1's base frame; q2 ~ 2.93 elbow down.
    np.testing.assert_allclose(
        hand.finger(1).base.actInv(np.array([1, 1, 0]) / np.sqrt(2)), [0.2929, 0.2929, 0], atol=1e-4
    )
    assert qs[0][1] == pytest.approx(2.933, abs=1e-3)


def test_errors(hand):
    with pytest.raises(UnreachableError) as err:
        hand.inverse_kinematics(1, [-2.0, -2.0, 0.0])
    assert err.value.finger == 1
    # Fully stretched: reach exactly 2, the Jacobian is singular there.
    f = hand.finger(2)
    stretched = f.base.act(np.array([np.sqrt(2.0), np.sqrt(2.0), 0.0]) / np.sqrt(2.0) * 2.0 / np.sqrt(2.0))
    # Within the limits (q3 >= 0.01) that reach is out of it; from the stretched joints
    # themselves the answer is the singular configuration, and says so.
    with pytest.raises(UnreachableError):
        hand.inverse_kinematics(2, stretched)
    q_stretched = thesis_finger_ik(f.base, stretched, f.lower - 1, f.upper + 1, "down")
    assert abs(q_stretched[2]) < 1e-6
    with pytest.raises(SingularConfigurationError) as serr:
        hand.inverse_kinematics(2, stretched, q_init=q_stretched, check_limits=False)
    assert serr.value.sigma_min < 1e-6
    with pytest.raises(NonFiniteError):
        hand.fingertip_positions(np.full(12, np.nan))
    with pytest.raises(InvalidInputError):
        hand.finger(5)
    assert issubclass(UnreachableError, FingerplanError)


def test_bad_urdfs():
    urdf = thesis_hand_urdf()
    with pytest.raises(ModelError, match="no fingertip frame 'f9_tip'"):
        Hand(urdf, ["f1_tip", "f9_tip"])
    with pytest.raises(ModelError, match="has 2 joints, at least 3"):
        Hand(urdf, ["f1_link1"])
    with pytest.raises(ModelError):
        Hand("<robot name='x'><link name='a'><joint></robot>", ["a"])
    with pytest.raises(ModelError):
        Hand("not a urdf", ["f1_tip"])
    # Refused before the description is read: no fingertips, a threshold that is no number.
    for tips in (None, [], "f1_tip"):
        with pytest.raises(InvalidInputError, match="tip_frames must be a non-empty list of names"):
            Hand(urdf, tips)
    with pytest.raises(InvalidInputError, match="singular_threshold must be finite, got nan"):
        Hand(urdf, ["f1_tip"], singular_threshold=float("nan"))


def test_link_capsules_loaded(hand):
    import coal

    geoms = list(hand.collision_model.geometryObjects)
    capsules = [g for g in geoms if isinstance(g.geometry, coal.Capsule)]
    spheres = [g for g in geoms if isinstance(g.geometry, coal.Sphere)]
    assert len(capsules) == 8 and len(spheres) == 4 and len(geoms) == 12
    assert all(g.geometry.radius == pytest.approx(0.02) for g in capsules)
    # The whole finger is covered: link 2's capsule reaches 5 mm short of the tip frame,
    # inside the fingertip sphere (radius 0.03) centred there.
    for i in range(1, 5):
        assert hand.tip_radius(i) == pytest.approx(0.03)
        link2 = next(g for g in capsules if g.name.startswith(f"f{i}_link2"))
        assert link2.geometry.halfLength * 2 == pytest.approx(0.995)
        assert link2.placement.translation[2] + link2.geometry.halfLength == pytest.approx(0.995)


# -- batched kinematics: the same numbers as Pinocchio, configuration by configuration ------
def _batched_against_pinocchio(hand, count=50, seed=12):
    rng = np.random.default_rng(seed)
    q = np.array([random_q(hand, rng) for _ in range(count)])
    tips, jacs = hand.fingertips_and_jacobians_many(q)
    worst = 0.0
    for n in range(count):
        tp, jp = hand.fingertips_and_jacobians(q[n])
        worst = max(worst, np.abs(tips[n] - tp).max(), max(np.abs(a[n] - b).max() for a, b in zip(jacs, jp)))
    return worst


def test_batched_kinematics_agree_with_pinocchio(hand):
    from hands import hand_urdf

    assert _batched_against_pinocchio(hand) < 1e-14  # palm-axis and unaligned revolute joints
    four = Hand(hand_urdf(four_joints=True), ["f1_tip", "f2_tip", "f3_tip", "f4_tip"])
    assert _batched_against_pinocchio(four) < 1e-14  # four joints a finger (3 x 4 Jacobians)
    # A base rotated about all three axes (a general placement rotation).
    text = hand_urdf().replace('rpy="0 0 -1.5707963267948966"', 'rpy="0.3 -0.2 -1.5"')
    tilted = Hand(text, ["f1_tip", "f2_tip", "f3_tip", "f4_tip"])
    assert not np.allclose(tilted.finger(3).base.rotation, hand.finger(3).base.rotation)
    assert _batched_against_pinocchio(tilted) < 1e-14
    # Yaw about x: every finger (columns turned), only finger 1 (a general axis at that depth).
    tips = ["f1_tip", "f2_tip", "f3_tip", "f4_tip"]
    for count in (-1, 1):
        about_x = Hand(hand_urdf().replace('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>', count), tips)
        assert _batched_against_pinocchio(about_x) < 1e-14


def test_closed_form_small_linear_algebra_agrees_with_lapack():
    from fingerplan._batched import cross, smallest_singular_values, solve3

    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 400, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-14)
    np.testing.assert_allclose(cross(a[0], b[0]), np.cross(a[0], b[0]), rtol=0, atol=1e-15)
    jac = rng.normal(size=(2000, 3, 3))
    r = rng.normal(size=(2000, 3))
    x = solve3(jac, r)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", jac, x), r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(x, np.linalg.solve(jac, r[..., None])[..., 0], rtol=1e-8, atol=1e-10)
    flat = np.tile(np.arange(1.0, 10.0).reshape(3, 3), (2, 1, 1))  # singular: no exception, no finite answer
    assert not np.isfinite(solve3(flat, r[:2])).any()
    # The smallest singular value: generic, one small (down to 1e-8 of the largest), two
    # small and meeting, the two largest meeting, all equal, and 3 x 4 matrices.
    u, s, vt = np.linalg.svd(jac)
    cases = [jac, rng.normal(size=(500, 3, 4)), np.tile(np.eye(3), (60, 1, 1)), np.zeros((60, 3, 3))]
    for small in (1e-3, 1e-5, 1e-8):
        for second in (None, 1.0 + 1e-9, 1.0 + 1e-3):
            t = s.copy()
            t[:, 2] = small * s[:, 0]
            if second is not None:
                t[:, 1] = second * t[:, 2]
            cases.append(u @ (t[:, :, None] * vt))
    t = s.copy()
    t[:, 1] = t[:, 0] * (1.0 - 1e-9)
    cases.append(u @ (t[:, :, None] * vt))
    for m in cases:
        exact = np.linalg.svd(m, compute_uv=False)
        error = np.abs(smallest_singular_values(m) - exact[:, -1])
        assert np.all(error <= 1e-12 * np.maximum(exact[:, 0], 1e-300)), (m.shape, error.max())


def test_batched_kinematics_decline_joints_they_do_not_cover():
    import pinocchio as pin
    from hands import hand_urdf

    from fingerplan.model.chains import FingerChains

    # A continuous joint has two configuration variables in Pinocchio (cos, sin).
    text = hand_urdf().replace('<joint name="f1_j1" type="revolute">', '<joint name="f1_j1" type="continuous">')
    model = pin.buildModelFromXML(text)
    assert model.nq == 13
    tip = model.getFrameId("f1_tip")
    assert FingerChains.of_model(model, [tip], [[0, 1, 2]]) is None


def test_batched_ik_round_trips_and_flags_what_it_cannot_reach(hand):
    rng = np.random.default_rng(13)
    f = hand.finger(2)
    start = 0.5 * (f.lower + f.upper)
    wanted = start + rng.uniform(-0.3, 0.3, size=(30, 3))
    targets = np.array([hand.fingertip_position(hand.set_finger_q(hand.neutral(), 2, w), 2) for w in wanted])
    far = f.base.translation + np.array([0.0, 0.0, 3.0])  # beyond the finger's 2 m reach
    q, ok, sigma = hand.inverse_kinematics_many(2, np.vstack([targets, far]), start)
    assert ok[:-1].all() and not ok[-1]
    for n in range(len(targets)):  # Pinocchio's FK of the answer, and the one-target IK's answer
        np.testing.assert_allclose(
            hand.fingertip_position(hand.set_finger_q(hand.neutral(), 2, q[n]), 2), targets[n], atol=1e-12
        )
        np.testing.assert_allclose(q[n], hand.inverse_kinematics(2, targets[n], q_init=start).q, atol=1e-9)
        assert sigma[n] == pytest.approx(hand.sigma_min(hand.set_finger_q(hand.neutral(), 2, q[n]), 2), rel=1e-9)


def test_the_thesis_hand_with_other_fingertips():
    def radii(hand):
        shapes = {g.name: g.geometry for g in hand.collision_model.geometryObjects}
        return shapes["f1_tip_0"].radius, shapes["f1_link2_0"].radius

    assert radii(load_thesis_hand()) == (0.03, 0.02)
    assert radii(load_thesis_hand(tip_radius=0.01)) == (0.01, pytest.approx(0.008))
    assert radii(load_thesis_hand(tip_radius=0.05)) == (0.05, 0.02)  # links no thicker than the shipped ones
    # The kinematics are the shipped hand's.
    q = load_thesis_hand().neutral()
    assert np.array_equal(
        load_thesis_hand(tip_radius=0.01).fingertip_positions(q), load_thesis_hand().fingertip_positions(q)
    )
    for bad in (0.0, -0.01, float("nan"), "0.01", True):
        with pytest.raises(InvalidInputError, match="tip_radius"):
            load_thesis_hand(tip_radius=bad)
    with pytest.raises(InvalidInputError, match="not both"):
        load_thesis_hand(urdf=thesis_hand_urdf(), tip_radius=0.01)
    with pytest.raises(InvalidInputError, match="its radius in its URDF"):
        PhysicalSettings(tip_radius=0.01).setup(base=ManipulationSetup())
