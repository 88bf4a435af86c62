"""The closed loop: re-plans start at the observed grasp and reach the goal; recordings replay; MuJoCo recovers."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
import pytest

import fingerplan as fp
from fingerplan.errors import InvalidInputError, PlanFileError
from fingerplan.execute import (
    ExecuteSettings,
    Observation,
    Perturbation,
    Piece,
    RecordedHand,
    execute,
    observed_grasp,
)
from fingerplan.execute.replan import angle_between

STEP = math.radians(2.0)
TASK = fp.rotation_task([0.0, 0.0, 1.0], 3 * STEP)  # three subsegments of 2 degrees


@pytest.fixture(scope="module")
def setup() -> fp.ManipulationSetup:
    return fp.ManipulationSetup()


@pytest.fixture(scope="module")
def first(setup):
    return fp.plan(TASK, setup, "decomposed")


@dataclass
class ScriptedHand:
    """A hand that ends every piece where its plan does, turned about palm x by ``lag[k]`` [rad] after piece ``k``.

    Its joints stay the planned ones, so that a lagging object leaves the fingertips off its
    surface (the egg is not round about x): the observed grasp must put them back on it.
    """

    lag: dict[int, float] = field(default_factory=dict)
    noise: dict[int, float] = field(default_factory=dict)
    drop_at: int | None = None
    pieces: list[Piece] = field(default_factory=list)
    clock: float = 0.0

    def execute(self, piece: Piece) -> Observation:
        k = len(self.pieces)
        self.pieces.append(piece)
        self.clock += piece.duration
        turn = pin.exp3(np.array([-self.lag.get(k, 0.0), 0.0, 0.0]))
        rotation = turn @ piece.rotation[-1]  # the truth
        seen = pin.exp3(np.array([-self.noise.get(k, 0.0), 0.0, 0.0])) @ rotation  # what is observed
        position = piece.position[-1].copy()
        q = piece.joints.q[-1].copy()
        return Observation(self.clock, seen, position, q, (True,) * 4, k == self.drop_at, rotation, position)


def test_an_object_on_plan_runs_the_first_plan_to_its_end_without_a_replan(setup, first):
    hand = ScriptedHand()
    done = execute(TASK, hand, setup, first=first)
    assert [s.action for s in done.steps] == ["continue", "continue", "done"]
    assert done.replans == 0 and done.ok
    assert done.final_error_deg < 1e-6
    # The pieces are the plan's subsegments, in order, each starting where the last ended.
    assert [p.subsegment for p in hand.pieces] == [1, 2, 3]
    for a, b in zip(hand.pieces, hand.pieces[1:]):
        assert np.array_equal(a.joints.q[-1], b.joints.q[0])
    assert np.array_equal(hand.pieces[-1].rotation[-1], first.trajectory.rotation[-1])


def test_a_lagging_object_is_replanned_from_the_observed_grasp_and_still_reaches_the_goal(setup, first):
    lag = math.radians(0.4)  # below the 0.5 deg of a slip: the friction assumed stays the planned
    hand = ScriptedHand(lag={0: lag})
    done = execute(TASK, hand, setup, first=first)
    assert done.steps[0].action == "replan"
    assert done.steps[0].error_deg == pytest.approx(0.4, abs=1e-9)
    assert done.steps[0].friction == setup.stability.mu
    assert done.steps[0].replan_seconds > 0
    seen = done.observations[0]
    replan = done.plans[1]
    # The re-plan starts at the observed pose, with the observed grasp: its fingertips on the object there.
    assert np.allclose(replan.trajectory.rotation[0], seen.rotation, atol=1e-12)
    grasp = observed_grasp(setup, seen)
    assert np.allclose(replan.joints.q[0], grasp.q, atol=1e-9)
    where = pin.SE3(seen.rotation, seen.position)
    assert np.max(np.abs(setup.model.fingertip_distances(grasp.q, where))) < 1e-6
    # The planned joints were off the lagging object: the observed grasp moved each fingertip onto it
    # along the surface normal, by its distance from the surface.
    off = setup.model.fingertip_distances(seen.q, where)
    assert np.max(np.abs(off)) > 1e-4
    moved = np.linalg.norm(grasp.points - setup.hand.fingertip_positions(seen.q), axis=1)
    assert np.allclose(moved, np.abs(off), atol=1e-9)
    # The next piece is the re-plan's first subsegment; the last plan ends at the task's goal.
    assert hand.pieces[1].plan == 1 and np.array_equal(hand.pieces[1].joints.q[0], replan.joints.q[0])
    assert angle_between(done.plans[-1].task.goal_rotation, TASK.goal_rotation) < 1e-12
    # What remains (a little over 4 degrees) needs three subsegments; a horizon-1 re-plan plans the first.
    left = angle_between(seen.rotation, TASK.goal_rotation)
    assert 2 * STEP < left < 3 * STEP
    # (along the task's own path, the observed offset fading out: nearly the geodesic for so small an offset)
    assert replan.task.rotation_length == pytest.approx(left / 3, rel=1e-4)
    assert done.ok and done.final_error_deg < 1e-6


def test_a_slip_lowers_the_friction_the_replans_assume_and_the_forces_asked(setup, first):
    hand = ScriptedHand(lag={0: math.radians(1.0), 1: math.radians(1.0)})
    done = execute(TASK, hand, setup, first=first)
    mu = setup.stability.mu
    assert [s.friction for s in done.steps[:2]] == pytest.approx([0.8 * mu, 0.64 * mu])
    # Each re-plan was planned (and verified) at the friction assumed, and its pieces ask forces for it.
    assert done.plans[1].setup_spec["stability"]["mu"] == pytest.approx(0.8 * mu)
    assert hand.pieces[1].setup.stability.mu == pytest.approx(0.8 * mu)
    assert hand.pieces[2].setup.stability.mu == pytest.approx(0.64 * mu)
    assert hand.pieces[0].setup is setup
    # Never below the floor (here 0.7 of the planned coefficient).
    floor = ExecuteSettings(friction_backoff=0.1, min_friction=0.7)
    low = execute(TASK, ScriptedHand(lag={0: math.radians(1.0)}), setup, options=floor, first=first)
    assert low.steps[0].friction == pytest.approx(0.7 * mu)
    assert low.ok
    # Where no plan exists at the lower friction (0.05: nothing holds the egg), the re-plan is made at the one before.
    slick = ExecuteSettings(friction_backoff=0.1, min_friction=0.1)
    back = execute(TASK, ScriptedHand(lag={0: math.radians(1.0)}), setup, options=slick, first=first)
    assert back.steps[0].friction == pytest.approx(mu) and back.steps[0].action == "replan"
    assert back.ok


def test_the_rest_of_a_turn_past_half_a_circle_keeps_its_way_round(setup):
    from fingerplan.execute.replan import progress_on, rest_task

    turn = fp.rotation_task([0.0, 0.0, 1.0], math.radians(270.0))
    radius = setup.object_radius
    # Where a planned pose stands on the path: found from where the plans stood before, not behind it.
    for s in (0.1, 0.5, 0.9):
        assert progress_on(turn, turn.rotation_at(s), turn.position_at(s), max(s - 0.05, 0.0), radius) == (
            pytest.approx(s, abs=1e-4)
        )
    full = fp.rotation_task([0.0, 0.0, 1.0], 2 * math.pi)  # its end is its start
    assert progress_on(full, full.rotation_at(0.0), full.position_at(0.0), 0.0, radius) == pytest.approx(0.0)
    # A quarter done (67.5 deg), the object observed 1 deg behind: the rest turns on 203.5 deg the same way
    # round (the geodesic to the goal would turn 156.5 deg back).
    behind = pin.exp3(np.array([0.0, 0.0, -math.radians(1.0)])) @ turn.rotation_at(0.25)
    seen = Observation(0.0, behind, np.zeros(3), setup.hand.neutral(), (True,) * 4)
    rest, beyond = rest_task(turn, seen, 0.25, fp.PlannerSettings(), setup.length_scale, None)
    assert beyond == ()
    assert rest.rotation_length == pytest.approx(math.radians(203.5), rel=1e-9)
    assert angle_between(rest.rotation_at(0.0), behind) < 1e-12
    assert angle_between(rest.rotation_at(1.0), turn.goal_rotation) < 1e-12
    # Half-way along the rest, the object has turned on the task's way round: 66.5 + 203.5 / 2 deg about z.
    mid = rest.rotation_at(0.5)
    assert math.degrees(math.atan2(mid[1, 0], mid[0, 0])) % 360 == pytest.approx(66.5 + 101.75, abs=1e-9)
    # A horizon of one subsegment: its end 2 deg on, the next subsegment's poses beyond it.
    part, beyond = rest_task(turn, seen, 0.25, fp.PlannerSettings(), setup.length_scale, 1)
    assert part.rotation_length == pytest.approx(math.radians(203.5) / math.ceil(203.5 / 2.0), rel=1e-9)
    assert len(beyond) == 2


def test_a_final_error_is_corrected_and_a_correction_that_hurts_stops(setup, first):
    over = math.radians(0.8)  # the last piece ends 0.8 deg short (above half the 1 deg tolerance)
    done = execute(TASK, ScriptedHand(lag={2: over}), setup, first=first)
    assert [s.action for s in done.steps][-2:] == ["correction", "done"]
    assert done.ok
    # A hand that ends every correction farther off: the loop stops after the first that hurt.
    worse = ScriptedHand(lag={2: over, 3: 1.5 * over, 4: 2 * over, 5: 3 * over})
    hurt = execute(TASK, worse, setup, first=first)
    assert not hurt.ok
    assert "made the observed error larger" in hurt.stopped
    assert len(hurt.steps) == 4
    # No corrections allowed: the loop stops at the task's end and says why it is not within.
    far = ScriptedHand(lag={2: 2 * over})
    none = execute(TASK, far, setup, options=ExecuteSettings(max_corrections=0), first=first)
    assert not none.ok and "0 corrections did not bring" in none.stopped


def test_corrections_stop_at_their_cap_and_decisions_follow_the_observation_not_the_truth(setup, first):
    deg = math.radians(1.0)
    # Each correction ends a little nearer, never within the tolerance: three, then the loop stops.
    slow = ScriptedHand(lag={2: 1.6 * deg, 3: 1.4 * deg, 4: 1.3 * deg, 5: 1.2 * deg})
    capped = execute(TASK, slow, setup, first=first)
    assert [s.action for s in capped.steps] == [
        "continue",
        "continue",
        "correction",
        "correction",
        "correction",
        "done",
    ]
    assert not capped.ok and capped.stopped == "3 corrections did not bring the object within 1 deg"
    # The object truly on plan, observed 0.8 deg off at the end: the loop corrects what it sees; the
    # report's error is the truth's.
    noisy = execute(TASK, ScriptedHand(noise={2: 0.8 * deg}), setup, first=first)
    assert noisy.steps[2].action == "correction"
    assert noisy.steps[2].goal_error_deg < 1e-6 and noisy.final_error_deg < 1e-6
    # Observed within half the tolerance, truly 1.5 deg off: it stops, and says the truth.
    fooled = execute(TASK, ScriptedHand(lag={2: 1.5 * deg}, noise={2: -1.2 * deg}), setup, first=first)
    assert not fooled.ok and "the true one 1.500" in fooled.stopped


@dataclass
class StuckHand(ScriptedHand):
    """A hand whose object never turns: it is seen at the task's start after every piece."""

    def execute(self, piece: Piece) -> Observation:
        seen = super().execute(piece)
        return replace(seen, rotation=TASK.rotation0, true_rotation=TASK.rotation0)


def test_a_loop_that_makes_no_headway_stops_and_says_so(setup, first):
    done = execute(TASK, StuckHand(), setup, options=ExecuteSettings(patience=3), first=first)
    assert done.steps[-1].action == "stalled" and len(done.steps) == 4  # the first piece set the best
    assert "no headway in 3 pieces" in done.stopped and not done.ok


def test_a_drop_stops_the_loop(setup, first):
    done = execute(TASK, ScriptedHand(drop_at=1), setup, first=first)
    assert done.dropped and not done.ok
    assert [s.action for s in done.steps] == ["continue", "dropped"]
    assert "dropped in subsegment 2" in done.stopped


def test_a_recorded_execution_replays_to_the_same_decisions(setup, first, tmp_path):
    done = execute(TASK, ScriptedHand(lag={0: math.radians(0.4)}), setup, first=first)
    path = tmp_path / "execution.json"
    path.write_text(json.dumps(done.to_dict()))
    recorded = RecordedHand.load(path)
    again = execute(TASK, recorded, setup, first=first)
    assert [s.action for s in again.steps] == [s.action for s in done.steps]
    assert len(again.plans) == len(done.plans) == 4  # the first plan, the lag's re-plan, two horizons
    for a, b in zip(again.plans, done.plans):
        assert np.allclose(a.joints.q, b.joints.q, atol=1e-9)
    assert len(recorded.pieces) == len(done.steps)
    # A recording with fewer observations than pieces says so.
    short = RecordedHand(recorded.observations[:1])
    with pytest.raises(InvalidInputError, match="has 1 observations; piece 2 has none"):
        execute(TASK, short, setup, first=first)
    bad = tmp_path / "bad.json"
    bad.write_text('{"observations": [{"time": 0}]}')
    with pytest.raises(PlanFileError, match="lacks its field"):
        RecordedHand.load(bad)


def test_perturbations_parse_and_refuse_what_they_cannot_mean():
    p = Perturbation.parse("friction=0.7, mass=1.3, com=0.01/0/-0.02, push=2N@3s/0.5s, noise=0.2deg/0.5mm", seed=4)
    assert (p.friction, p.mass, p.com_offset) == (0.7, 1.3, (0.01, 0.0, -0.02))
    assert np.linalg.norm(p.push) == pytest.approx(2.0) and p.push[2] == 0.0
    assert (p.push_time, p.push_duration, p.noise_angle, p.noise_distance) == (3.0, 0.5, 0.2, 5e-4)
    assert np.allclose(p.push_at(3.2), p.push) and not p.push_at(3.6).any() and not p.push_at(2.9).any()
    assert Perturbation.parse("", seed=1).none
    for text, message in [
        ("friction", "not key=value"),
        ("grip=2", "unknown --perturb key 'grip'"),
        ("push=2N", "push must be like 2N@3s"),
        ("com=1/2", "com must be X/Y/Z"),
        ("mass=-1", r"mass must be in \[0, 1e\+06\]"),
        ("noise=0.2rad", "noise must be like 0.2deg"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            Perturbation.parse(text)
    # Observation noise: its spread is what was asked.
    noisy = Perturbation(noise_angle=0.5, noise_distance=1e-3)
    rng = np.random.default_rng(0)
    draws = [noisy.noisy(rng, np.eye(3), np.zeros(3)) for _ in range(2000)]
    angles = np.degrees([angle_between(np.eye(3), r) for r, _ in draws])
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(0.5, rel=0.1)
    assert np.std([p for _, p in draws]) == pytest.approx(1e-3, rel=0.1)


def test_bad_loop_settings_are_refused():
    for kwargs, message in [
        ({"horizon": 0}, "horizon must be an integer >= 1"),
        ({"max_corrections": -1}, "max_corrections must be an integer >= 0"),
        ({"correct_above": 1.5}, r"correct_above must be in \(0, 1\]"),
        ({"tolerance_deg": 0.0}, "tolerance_deg"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            ExecuteSettings(**kwargs)
    with pytest.raises(InvalidInputError, match="hand must be an ExecutedHand"):
        execute(TASK, object())


def test_the_open_loop_asks_the_forces_of_the_friction_its_plan_was_made_at(setup, monkeypatch):
    # The open loop it is compared with runs the first plan asking the fingers for the forces
    # of that plan's friction (the margin's), as the closed loop's first piece does, not for
    # the stated friction's. The piece is caught before MuJoCo runs it.
    from fingerplan.execute import first_plan
    from fingerplan.execute.mujoco_hand import MujocoHand, open_loop
    from fingerplan.execute.replan import planned_setup

    class Caught(Exception):
        pass

    pieces = []

    def catch(self, piece):
        pieces.append(piece)
        raise Caught

    monkeypatch.setattr(MujocoHand, "execute", catch)
    plan = first_plan(TASK, setup)
    with pytest.raises(Caught):
        open_loop(setup, plan)
    assert pieces[0].setup.stability.mu == pytest.approx(0.7 * setup.stability.mu)
    assert planned_setup(fp.plan(TASK, setup, "decomposed"), setup) is setup  # made at the stated friction


@pytest.mark.slow
def test_in_mujoco_the_closed_loop_finishes_a_turn_the_open_loop_loses_at_six_tenths_of_the_friction(tmp_path):
    """Gravity along the palm's -x (the hand on its side), planned at mu 0.7, simulated at 0.6 x 0.7."""
    from fingerplan.execute.mujoco_hand import MujocoHand, open_loop
    from fingerplan.manipulation.physical import PhysicalSettings

    setup = PhysicalSettings(mu=0.7, gravity=(-9.81, 0.0, 0.0)).setup()
    task = fp.rotation_task([0.0, 0.0, 1.0], math.radians(10.0))
    plan = fp.plan(task, setup, "decomposed")
    slippery = Perturbation(friction=0.6)
    lost = open_loop(setup, plan, perturbation=slippery)
    assert lost["final_error_deg"] > 1.0
    hand = MujocoHand(setup, perturbation=slippery)
    done = execute(task, hand, setup, first=plan)
    assert done.ok and done.final_error_deg <= 1.0 and not done.dropped
    assert done.replans >= 1
    # The truth the report uses is MuJoCo's object, not the (here noiseless) observation.
    last = hand.runs[-1].trace
    assert np.allclose(done.final_rotation, last.rotation[last.ticks - 1])
    # Each plan the loop ran passes the verifier from its file.
    from fingerplan.execute.outputs import execution_files, write_execution

    written = write_execution(tmp_path, execution_files(tmp_path, done, setup, hand, lost))
    assert {p.name for p in written} >= {"execution.json", "execution.png", "plan_00.json", "plan_01.json"}
    for p in written:
        if p.name.startswith("plan_"):
            assert fp.verify(fp.load_plan(p)).ok
    report = json.loads((tmp_path / "execution.json").read_text())
    assert report["open_loop"]["final_error_deg"] == pytest.approx(lost["final_error_deg"])


def test_the_command_refuses_a_bad_perturbation_before_any_work(tmp_path, capsys):
    from fingerplan.cli import main

    out = tmp_path / "run"
    for argv, message in [
        (["--perturb", "grip=1"], "unknown --perturb key 'grip'"),
        (["--perturb", "push=3N"], "push must be like 2N@3s"),
        (["--trials", "0"], "--trials must be between 1 and 1000, got 0"),
        (["--horizon", "0"], "--horizon must be >= 1, got 0"),
    ]:
        assert main(["execute", "--angle", "4", "--out", str(out), *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_a_plan_file_runs_in_a_closed_loop_from_the_command_line(tmp_path, capsys):
    from fingerplan.cli import main

    plan_file = tmp_path / "plan.json"
    assert main(["plan", "--angle", "4", "--axis", "0,0,1", "--out", str(plan_file)]) == 0
    out = tmp_path / "run"
    argv = ["simulate", str(plan_file), "--closed-loop", "--out", str(out), "--tolerance", "1", "--html"]
    assert main([*argv, "--perturb", "mass=1.3,push=25N@2s/0.3s", "--open-loop"]) == 0
    text = capsys.readouterr().out
    assert "within 1 deg" in text and "open loop:" in text
    # The file the loop started from is written as it was read; every re-plan verifies from its file.
    assert (out / "plan_00.json").read_bytes() == plan_file.read_bytes()
    report = json.loads((out / "execution.json").read_text())
    assert report["ok"] and report["replans"] == len(list(out.glob("plan_*.json"))) - 1
    for k in range(1, report["replans"] + 1):
        assert main(["verify", str(out / f"plan_{k:02d}.json")]) == 0
    page = (out / "playback.html").read_text()
    assert "pieces a closed loop ran" in page and "the object in MuJoCo" in page
    # The world was perturbed as asked.
    assert report["perturbation"]["mass"] == 1.3 and np.linalg.norm(report["perturbation"]["push"]) == pytest.approx(25)
    # Perturbing without the closed loop is refused, nothing run.
    capsys.readouterr()
    assert main(["simulate", str(plan_file), "--out", str(tmp_path / "x"), "--perturb", "mass=2"]) == 2
    assert "go with --closed-loop" in capsys.readouterr().err


def test_a_plan_file_reads_back_as_the_loops_first_plan(setup, tmp_path):
    from fingerplan.execute.from_file import from_file
    from fingerplan.manipulation.settings import PlannerSettings, RelocationOrder

    settings = PlannerSettings(max_step=math.radians(1.5), relocation_order=RelocationOrder.THESIS)
    turn = fp.rotation_task([0.0, 0.0, 1.0], math.radians(3.0))
    plan = fp.plan(turn, setup, "semi", settings)
    path = fp.export_plan(plan, tmp_path / "plan.json")
    first, planner, read = from_file(fp.load_plan(path), setup)
    assert planner.name == "semi"
    assert read.max_step == settings.max_step and read.dt == settings.dt
    assert read.relocation_order is RelocationOrder.THESIS and read.contacts.name == "auto"
    assert first.task.angle == pytest.approx(math.radians(3.0)) and np.allclose(first.task.axis, [0, 0, 1])
    assert first.subsegments == plan.subsegments and first.file_bytes() == path.read_bytes()
    # The fingertips, recomputed from the joints, are the plan's (object frame).
    assert np.allclose(first.trajectory.tips, plan.trajectory.tips, atol=1e-6)
    # Its first piece is the plan's first subsegment.
    from fingerplan.execute import plan_piece

    assert np.allclose(plan_piece(first, 1).joints.q, plan_piece(plan, 1).joints.q)


@pytest.mark.slow
def test_the_mujoco_hand_is_the_perturbed_world_and_pushes_on_the_executions_clock():
    from fingerplan.execute import plan_piece
    from fingerplan.execute.mujoco_hand import MujocoHand
    from fingerplan.sim import SimSettings, build_model

    setup = fp.ManipulationSetup()
    plan = fp.plan(fp.rotation_task([0.0, 0.0, 1.0], math.radians(2.0)), setup)
    world = Perturbation(
        mass=1.3, com_offset=(0.01, 0.0, -0.02), push=(5.0, 0.0, 0.0), push_time=0.5, push_duration=0.2
    )
    hand = MujocoHand(setup, SimSettings(), world)
    plain = build_model(setup)
    m, body = hand.session.sm.model, int(hand.session.sm.model.geom_bodyid[hand.session.sm.object_geom])
    assert m.body_mass[body] == pytest.approx(1.3 * plain.model.body_mass[body])
    assert np.allclose(m.body_inertia[body], 1.3 * plain.model.body_inertia[body])
    assert np.allclose(m.body_ipos[body] - plain.model.body_ipos[body], [0.01, 0.0, -0.02])
    assert m.body_subtreemass[body] == pytest.approx(m.body_mass[body])  # MuJoCo's derived masses follow
    pushed: list[float] = []
    push = hand.session.on_tick

    def watch(session):
        push(session)
        if session.data.xfrc_applied[body, :3].any():
            pushed.append(hand.clock)

    hand.session.on_tick = watch
    obs = hand.execute(plan_piece(plan, 1))
    # Released after the settling, once; the push on the execution's clock, for its 0.2 s at 500 Hz.
    assert hand.session.released == pytest.approx(SimSettings().settle, abs=2e-3)
    assert pushed and min(pushed) == pytest.approx(0.5, abs=2.5e-3) and max(pushed) < 0.7 + 1e-9
    assert len(pushed) == pytest.approx(0.2 * 500, abs=1)
    assert obs.time == pytest.approx(hand.clock) and obs.time > plan_piece(plan, 1).duration
    # A second piece goes on from the state the first left: no second settling.
    before = hand.session.time
    hand.execute(plan_piece(plan, 1 if plan.subsegments == 1 else 2))
    assert hand.session.released == pytest.approx(SimSettings().settle, abs=2e-3) and hand.session.time > before


def test_the_loops_own_first_plan_assumes_less_friction_than_stated(setup):
    from fingerplan.execute import first_plan

    mu = setup.stability.mu
    # At the default margin (0.7) the egg's three short turns plan at 0.35: the first plan's
    # grasps hold, and the verifier passed its forces, inside the narrower cones.
    plan = first_plan(TASK, setup)
    assert plan.setup_spec["stability"]["mu"] == pytest.approx(0.7 * mu)
    assert plan.report.ok
    # The loop that makes its own first plan assumes that friction from the start: its pieces
    # ask forces for it, and a slip lowers it from there (here from a margin of 0.9: 0.45, 0.36).
    hand = ScriptedHand(lag={0: math.radians(1.0)})
    done = execute(TASK, hand, setup, options=ExecuteSettings(friction_margin=0.9))
    assert done.plans[0].setup_spec["stability"]["mu"] == pytest.approx(0.9 * mu)
    assert hand.pieces[0].setup.stability.mu == pytest.approx(0.9 * mu)
    assert done.steps[0].friction == pytest.approx(0.8 * 0.9 * mu) and done.ok
    # A margin at which nothing holds the egg (0.05 of 0.5): the first plan is made at the stated friction.
    slick = ExecuteSettings(friction_margin=0.1, min_friction=0.1)
    assert first_plan(TASK, setup, options=slick).setup_spec["stability"]["mu"] == pytest.approx(mu)
    # No margin: the stated friction.
    stated = first_plan(TASK, setup, options=ExecuteSettings(friction_margin=1.0))
    assert stated.setup_spec["stability"]["mu"] == pytest.approx(mu)
    with pytest.raises(InvalidInputError, match=r"friction_margin \(0.4\) must be at least min_friction"):
        ExecuteSettings(friction_margin=0.4)


def test_the_friction_a_replan_tries_falls_back_to_the_stated_one_only_while_no_slip_was_seen(setup):
    from fingerplan.execute.replan import Grip

    mu = setup.stability.mu
    grip = Grip(setup, 0.8, 0.5)
    assert grip.tries(None) == [mu]  # at the stated friction: nothing to fall back to
    grip.mu = 0.7 * mu  # the margin's first plan
    assert grip.tries(None) == pytest.approx([0.7 * mu, mu])  # the stated one last
    lower = grip.slip()  # a slip is seen
    assert lower == pytest.approx(0.56 * mu) and grip.tries(lower) == pytest.approx([0.56 * mu, 0.7 * mu])
    grip.made(lower, lower)  # planned at the lower friction
    assert grip.mu == pytest.approx(0.56 * mu) and grip.tries(None) == pytest.approx([0.56 * mu])
    grip.made(grip.slip(), grip.mu)  # the next slip found nothing lower: the floor is where it stands
    assert grip.floor == pytest.approx(0.56 * mu) and grip.lower() is None
    # A slip seen counts whatever its re-plan does: at the floor already (nothing lower to try),
    # or where the re-plan then fails (made() is never called); no stated friction after it.
    for floor in (0.7, 0.5):
        seen = Grip(setup, 0.8, floor)
        seen.mu = 0.7 * mu
        assert seen.tries(None) == pytest.approx([0.7 * mu, mu])
        seen.slip()
        assert seen.tries(None) == pytest.approx([0.7 * mu])


def test_the_first_plans_fallback_to_the_stated_friction_shares_the_budget_and_skips_a_timeout(setup):
    # first_plan() tries the margin's friction, then the stated one; the second try gets what
    # the first left of the time budget, and a first try that ran out of time is not retried
    # (a timeout says nothing about the friction). The planner is stood in for.
    from fingerplan.errors import GraspUnreachableError, PlanningTimeoutError
    from fingerplan.execute import first_plan
    from fingerplan.manipulation.context import PlanningContext

    class Refusing:
        name = "refusing"

        def __init__(self, *errors):
            self.errors, self.calls = list(errors), []

        def plan(self, task, setup_, settings, context):
            self.calls.append((setup_.stability.mu, None if context is None else context.time_budget))
            raise self.errors[len(self.calls) - 1]

    mu = setup.stability.mu
    timing_out = Refusing(PlanningTimeoutError(30.0, 2))
    with pytest.raises(PlanningTimeoutError):
        first_plan(TASK, setup, timing_out, context=PlanningContext(30.0))
    assert timing_out.calls == [(pytest.approx(0.7 * mu), 30.0)]
    refusing = Refusing(
        GraspUnreachableError(None, 1, "none holds at 0.35"), GraspUnreachableError(2, 3, "none at 0.5")
    )
    with pytest.raises(GraspUnreachableError, match=r"none at 0\.5"):
        first_plan(TASK, setup, refusing, context=PlanningContext(30.0))
    (low, budget), (stated, left) = refusing.calls
    assert low == pytest.approx(0.7 * mu) and budget == 30.0
    assert stated == pytest.approx(mu) and 0.0 < left < 30.0
