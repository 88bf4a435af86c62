"""MuJoCo replay: the model is the planned hand, a grasp the force QP rejects drops, one it accepts holds."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import fingerplan as fp
from fingerplan.cli import main
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.contact_rules import thesis_contacts
from fingerplan.manipulation.holding import grasp_check
from fingerplan.manipulation.physical import hand_scene
from fingerplan.model.stability import StabilitySpec
from fingerplan.sim import SimOptions, SimSettings, build_model, planned_forces, simulate_hold, simulate_plan
from fingerplan.sim.outputs import write_simulation

HOLDERS = [2, 3, 4]  # finger 1 lifted: fingers 2 and 3 antipodal, 4 beside


def _setup(mu: float) -> fp.ManipulationSetup:
    return fp.ManipulationSetup(stability=StabilitySpec(mu=mu))


def _grasp(setup: fp.ManipulationSetup):
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    return grasp.q, grasp.fitted


def _simulated(mu: float):
    """The thesis set-up at friction ``mu``, its MuJoCo model and a fresh MjData."""
    setup = _setup(mu)
    sm = build_model(setup)
    return setup, sm, mujoco.MjData(sm.model)


def _same_fingertips(setup: fp.ManipulationSetup, sm, data) -> None:
    hand = setup.hand
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(hand.model.lowerPositionLimit, hand.model.upperPositionLimit)
        data.qpos[sm.qpos_of] = q
        mujoco.mj_forward(sm.model, data)
        tips = np.array([data.geom_xpos[sm.tip_geoms[f.index][0]] for f in hand.fingers])
        assert np.allclose(tips, hand.fingertip_positions(q), atol=1e-9)


def test_the_mujoco_leap_hand_is_the_pinocchio_hand():
    setup, _ = hand_scene("leap")
    sm = build_model(setup)
    _same_fingertips(setup, sm, mujoco.MjData(sm.model))
    assert np.allclose(sm.model.opt.gravity, (0.0, 0.0, 9.81))


def test_the_mujoco_hand_is_the_pinocchio_hand():
    setup, sm, data = _simulated(0.5)
    _same_fingertips(setup, sm, data)
    # The object: the plan's mass, a uniform solid's inertia of its shape, the plan's friction.
    body = mujoco.mj_name2id(sm.model, mujoco.mjtObj.mjOBJ_BODY, "object")
    assert sm.model.body_mass[body] == pytest.approx(setup.stability.mass)
    mass, _, inertia = setup.obj.mass_properties(1.0)
    assert np.allclose(np.sort(sm.model.body_inertia[body]), np.sort(np.linalg.eigvalsh(inertia / mass)), rtol=1e-6)
    assert sm.model.geom_friction[sm.object_geom][0] == pytest.approx(0.5)
    assert np.allclose(sm.model.opt.gravity, setup.stability.gravity)


def _lifted(setup: fp.ManipulationSetup, q: np.ndarray) -> np.ndarray:
    """``q`` with finger 1 turned away from the object (its second joint by 0.3 rad, the side that clears)."""
    idx = setup.hand.finger(1).q_indices[1]
    options = []
    for step in (-0.3, 0.3):
        moved = q.copy()
        moved[idx] += step
        options.append((setup.model.fingertip_distances(moved, pin.SE3.Identity())[0], step, moved))
    clearance, _, moved = max(options, key=lambda o: o[0])
    assert clearance > 0.03
    return moved


def test_a_grasp_the_force_qp_rejects_drops_and_one_it_accepts_holds():
    # Forces of at most 10 N: with mu 0.05 three fingers at the egg's equator cannot carry
    # its 9.81 N weight; with mu 0.8 they can.
    low = fp.ManipulationSetup(stability=StabilitySpec(mu=0.05, max_force=10.0))
    high = fp.ManipulationSetup(stability=StabilitySpec(mu=0.8, max_force=10.0))
    q, fitted = _grasp(low)
    q = _lifted(low, q)
    pose = pin.SE3.Identity()
    rows = [f - 1 for f in HOLDERS]
    # The planner's own verdicts: with mu 0.05 no forces in the cones hold the weight.
    check = grasp_check(low, pose, fitted[rows], q=q, fingers=HOLDERS)
    assert not check.holds and check.margin == -1.0
    assert grasp_check(high, pose, fitted[rows], q=q, fingers=HOLDERS).holds
    label = fp.model.contacts.stratum_name(HOLDERS)
    assert planned_forces(low, q[None], np.eye(3)[None], np.zeros((1, 3)), [label]).squeezed == (0,)
    assert planned_forces(high, q[None], np.eye(3)[None], np.zeros((1, 3)), [label]).squeezed == ()
    # In MuJoCo: out of the grasp by 2 cm is a drop.
    settings = SimSettings(drop_distance=0.02)
    dropped = simulate_hold(low, q, np.eye(3), np.zeros(3), HOLDERS, duration=1.5, settings=settings)
    held = simulate_hold(high, q, np.eye(3), np.zeros(3), HOLDERS, duration=1.5, settings=settings)
    assert dropped.dropped and not dropped.ok
    assert dropped.position[-1][2] < -0.01  # it slid down between the fingers
    assert not held.dropped and held.ok
    assert held.max_orientation_error_deg < 0.01
    assert float(np.max(held.position_error)) < 1e-4
    assert np.all(held.touching[-1, rows]) and not held.touching[-1, 0]


def _friction_use(setup: fp.ManipulationSetup, forces: np.ndarray, fitted: np.ndarray) -> np.ndarray:
    """Each contact's tangential over normal force, as a share of the friction coefficient."""
    _, inward, _ = setup.obj.contact_frames(fitted, pin.SE3.Identity())
    normal = np.einsum("ij,ij->i", forces, inward)
    tangential = np.linalg.norm(forces - normal[:, None] * inward, axis=1)
    return tangential / (setup.stability.mu * normal)


def test_the_asked_forces_keep_friction_in_reserve():
    # Fingers 2, 3 and 4 at the egg's equator: their normals are level, so friction carries
    # the whole weight (9.81 N). With forces of at most 8 N, half the cone (0.4) cannot:
    # three forces carry at most 3 x 8 x 0.4 / sqrt(1 + 0.4^2) = 8.9 N tangentially. The
    # least-effort forces of the full cone lean to its edge; the replay's forces take the
    # narrowest cone that holds, between the two.
    label = fp.model.contacts.stratum_name(HOLDERS)
    rows = [f - 1 for f in HOLDERS]
    for max_force, low, high in ((8.0, 0.5, 0.95), (None, 0.0, 0.5 + 1e-9)):
        setup = fp.ManipulationSetup(stability=StabilitySpec(mu=0.8, max_force=max_force))
        q, fitted = _grasp(setup)
        q = _lifted(setup, q)
        asked = planned_forces(setup, q[None], np.eye(3)[None], np.zeros((1, 3)), [label])
        assert asked.squeezed == ()
        forces = asked.forces[0, rows]
        use = _friction_use(setup, forces, fitted[rows])
        assert low < float(np.max(use)) <= high, use
        # They hold the weight: no net force, no net torque about the centre of mass.
        weight = setup.stability.mass * np.asarray(setup.stability.gravity)
        points = setup.obj.contact_frames(fitted[rows], pin.SE3.Identity())[0]
        com = setup.obj.center_of_mass_at(pin.SE3.Identity())
        assert np.allclose(forces.sum(axis=0) + weight, 0.0, atol=1e-6)
        assert np.allclose(np.cross(points - com, forces).sum(axis=0), 0.0, atol=1e-6)
        assert np.all(np.linalg.norm(forces, axis=1) <= (max_force or np.inf) + 1e-6)


def test_the_feed_forward_adds_the_hands_inertial_torques():
    from fingerplan.sim.control import Controller, TickPlan

    setup, sm, data = _simulated(0.8)
    hand = setup.hand
    rng = np.random.default_rng(7)
    q = 0.5 * (hand.model.lowerPositionLimit + hand.model.upperPositionLimit)
    data.qpos[sm.qpos_of] = q
    mujoco.mj_forward(sm.model, data)
    nv, nf = hand.model.nv, hand.num_fingers
    qdd, ff = rng.normal(size=(1, nv)), rng.normal(size=(1, nv))
    plan = TickPlan(
        np.zeros(1), q[None], np.zeros((1, nv)), qdd, ff, np.eye(3)[None], np.zeros((1, 3)),
        np.zeros(1, dtype=int), np.zeros((1, nf), dtype=bool), np.full((1, nf, 3), np.nan), np.zeros((1, nf)),
    )  # fmt: skip
    ones = np.ones(nv)
    Controller(mujoco, sm, data, hand, plan, ones, ones, np.full(nv, np.inf), 1, 0.0, 0.0).command(0)
    from fingerplan.sim.control import _mass_matrix

    mass = _mass_matrix(mujoco, sm.model, data)
    acc = np.zeros(sm.model.nv)
    acc[sm.dof_of] = qdd[0]
    assert np.allclose(data.ctrl[sm.motor], ff[0] + (mass @ acc)[sm.dof_of], atol=1e-12)
    assert np.max(np.abs((mass @ acc)[sm.dof_of])) > 1e-3  # the links have inertia: the term is there


def test_reports_and_files_are_written_together(tmp_path):
    setup = _setup(0.8)
    q, _ = _grasp(setup)
    settings = SimSettings(settle=0.1)
    sm = build_model(setup, settings.model)
    rep = simulate_hold(setup, q, np.eye(3), np.zeros(3), [1, 2, 3, 4], duration=0.3, settings=settings)
    written = write_simulation(tmp_path / "out", rep, sm)
    assert sorted(p.name for p in written) == ["model.xml", "simulation.json", "simulation.png"]
    data = json.loads((tmp_path / "out" / "simulation.json").read_text())
    assert data["ok"] is True and data["dropped"] is False
    assert data["final_orientation_error_deg"] == pytest.approx(rep.final_orientation_error_deg)
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "model.xml")).nbody == sm.model.nbody
    # A folder that cannot be made: nothing is written.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError):
        write_simulation(blocker / "out", rep, sm)
    assert blocker.read_text() == "x"


@pytest.mark.parametrize(
    "make",
    [
        lambda: SimSettings(cone_fraction=0.0),
        lambda: SimSettings(control_rate=5000.0),
        lambda: SimSettings(control_rate=1e-9),  # 1e12 physics steps a sample: refused, not run
        lambda: SimSettings(settle=-1.0),
        lambda: SimOptions(solref=(0.001, 1.0)),
        lambda: SimOptions(friction=float("nan")),
    ],
)
def test_bad_settings_are_refused(make):
    with pytest.raises(InvalidInputError):
        make()


@pytest.mark.slow
def test_the_egg_plan_replays_in_mujoco_and_the_cli_writes_its_report(tmp_path):
    setup = fp.ManipulationSetup()
    task = fp.rotation_task((1, 1, 1), math.radians(10.0))
    plan = fp.plan(task, setup, "decomposed", fp.PlannerSettings(dt=0.05))
    rep = simulate_plan(plan, setup)
    assert not rep.dropped
    # A rolling plan: MuJoCo's object follows it within half a degree, its contacts slip
    # less than a millimetre, its forces stay within the plan's bound.
    assert rep.max_orientation_error_deg < 0.5, rep.summary()
    assert float(np.max(rep.max_slip)) < 1e-3 and rep.max_force_ratio < 1.2
    assert rep.departure is None
    # Every fingertip leaves and meets the surface when the plan has it do so.
    assert rep.events == (), rep.events
    # The hand's recorded joint angles are MuJoCo's, in Pinocchio's order: by Pinocchio's
    # kinematics each fingertip MuJoCo has touching is on the simulated object's surface.
    assert rep.hand_q is not None and rep.hand_q.shape == (len(rep.t), setup.hand.nq)
    gaps = [
        np.abs(setup.model.fingertip_distances(q, pin.SE3(r, x)))[touch]
        for q, r, x, touch in zip(rep.hand_q, rep.rotation, rep.position, rep.touching)
    ]
    assert rep.touching.sum() > 100 and float(np.max(np.concatenate(gaps))) < 2e-3
    swapped = rep.hand_q[:, ::-1]  # the same angles in another order put the tips elsewhere
    assert (
        float(np.max(np.abs(setup.model.fingertip_distances(swapped[0], pin.SE3(rep.rotation[0], rep.position[0])))))
        > 1e-2
    )
    path = tmp_path / "plan.json"
    fp.export_plan(plan, path)
    code = main(["simulate", str(path), "--out", str(tmp_path / "sim"), "--json", "--html"])
    assert code == 0
    data = json.loads((tmp_path / "sim" / "simulation.json").read_text())
    assert data["final_orientation_error_deg"] == pytest.approx(rep.final_orientation_error_deg, abs=1e-9)
    page = (tmp_path / "sim" / "playback.html").read_text()
    assert "the object in MuJoCo (red wireframe), and the hand (translucent red): final orientation error" in page
    # A tolerance the replay does not meet: exit code 1, the report still written.
    assert main(["simulate", str(path), "--out", str(tmp_path / "strict"), "--tolerance", "1e-6"]) == 1
    assert not json.loads((tmp_path / "strict" / "simulation.json").read_text())["ok"]


@pytest.mark.slow
def test_the_centre_fixed_model_leaves_the_object_off_its_path_where_the_rolling_plan_holds():
    # The same turn planned with the fingertip centres fixed on the object (the thesis'
    # model read literally, refused by the verifier) and with rolling contacts, both
    # replayed: the fixed-centre joints leave the object off its path.
    from fingerplan.manipulation.rollout import Rollout
    from fingerplan.manipulation.timing import time_parametrise
    from fingerplan.sim import simulate

    setup = fp.ManipulationSetup()
    task = fp.rotation_task((1, 1, 1), math.radians(6.0))
    rolling = fp.plan(task, setup, "semi", fp.PlannerSettings(dt=0.05))
    settings = fp.PlannerSettings(dt=0.05, rolling=False).resolve(setup.length_scale)
    context = fp.PlanningContext().start(1)
    rollout = Rollout(setup, settings, _start_of(rolling), context)
    rollout.run(rolling.phases)
    traj, joints = time_parametrise(setup.hand, *rollout.result(), settings.time_law)
    fixed = simulate(setup, joints, traj.rotation, traj.position, traj.label, traj.phase)
    held = simulate_plan(rolling, setup)
    assert held.max_orientation_error_deg < 0.5 and held.final_orientation_error_deg < 0.1
    assert fixed.final_orientation_error_deg > 10 * held.final_orientation_error_deg
    # A rigid fingertip cannot follow the fixed-centre joints: it slides or drags the
    # object with it (MuJoCo's friction holds here, so the object is dragged off its path).
    assert fixed.max_orientation_error_deg > 3 * held.max_orientation_error_deg


def _start_of(plan):
    from fingerplan.manipulation.state import GraspState

    traj, first = plan.trajectory, plan.trajectory.tips[0]
    fitted = plan.surface.points_to_fitted(first)
    fitted[:, 2] = 0.0
    return GraspState(traj.rotation[0], traj.position[0], fitted, plan.joints.q[0])


def test_the_replay_pauses_at_every_stratum_switch():
    from fingerplan.manipulation.transform import JointTrajectory
    from fingerplan.sim.session import _with_dwell

    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    q = np.arange(5.0)[:, None] * np.ones((5, 2))
    qd = np.ones((5, 2))
    joints = JointTrajectory(t, q, 0.0, 0.0, 0.0, qd, qd)
    labels = ["S1234", "S1234", "S234", "S234", "S1234"]
    rot, pos = np.tile(np.eye(3), (5, 1, 1)), np.arange(15.0).reshape(5, 3)
    timed, rots, p, lab, ph, plan_t = _with_dwell(joints, rot, pos, labels, np.arange(5), 0.5)
    # A lift-off before sample 2 (finger 1 leaves) and a touch-down at sample 4 (it lands).
    assert list(plan_t) == [0.0, 1.0, 1.0, 2.0, 3.0, 4.0, 4.0]
    assert np.all(np.diff(timed.t) > 0) and timed.t[-1] == pytest.approx(4.0 + 2 * 0.5)
    # The lift-off pause: the pose before the lift, the stratum after it, at rest.
    assert rots.shape == (7, 3, 3)
    assert lab[2] == "S234" and np.array_equal(timed.q[2], q[1]) and np.array_equal(p[2], pos[1])
    assert np.all(timed.qd[2] == 0.0) and np.all(timed.qd[6] == 0.0) and lab[6] == "S1234"
    assert list(ph) == [0, 1, 2, 2, 3, 4, 4]
    same = _with_dwell(joints, rot, pos, labels, np.arange(5), 0.0)
    assert same[0] is joints


def test_plan_keyframes_pose_mujocos_hand_and_object_as_the_plan(tmp_path):
    # `plan --out plan.xml`: the scene with a key a sample. Loaded by MuJoCo, each key puts
    # the fingertip spheres where Pinocchio's kinematics puts them and the object at its
    # planned pose (MuJoCo's own kinematics, not ours).
    from fingerplan.sim import build_model

    out = tmp_path / "plan.xml"
    assert main(["plan", "--angle", "4", "--out", str(out), "--quiet"]) == 0
    setup = fp.ManipulationSetup()
    plan = fp.plan(fp.rotation_task((1, 1, 1), math.radians(4.0)), setup, "decomposed")  # the same task
    traj = plan.trajectory
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nkey == len(traj) > 100
    data = mujoco.MjData(model)
    sm = build_model(setup)  # the same scene: its geom ids are the file's
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    for n in (0, len(traj) // 2, len(traj) - 1):
        mujoco.mj_resetDataKeyframe(model, data, n)
        mujoco.mj_forward(model, data)
        assert model.key_time[n] == pytest.approx(traj.t[n] - traj.t[0], abs=1e-9)
        expected = setup.hand.fingertip_positions(plan.joints.q[n])
        for i, geoms in sm.tip_geoms.items():
            np.testing.assert_allclose(data.geom_xpos[geoms[0]], expected[i - 1], atol=1e-9)
        np.testing.assert_allclose(data.xpos[body], traj.position[n], atol=1e-9)
        np.testing.assert_allclose(data.xmat[body].reshape(3, 3), traj.rotation[n], atol=1e-9)
    # Another suffix is refused before planning, naming the formats.
    assert main(["plan", "--out", str(tmp_path / "plan.txt"), "--quiet"]) == 2
    assert not (tmp_path / "plan.txt").exists()
