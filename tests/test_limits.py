"""The one list of limits: each limit against hand-made states, planning and re-verification agreeing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fingerplan as fp
from fingerplan.manipulation.contact_rules import thesis_contacts
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.export import load_plan
from fingerplan.manipulation.limits import SINGULAR_THRESHOLD, Limits
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.verify import verify

FAST = fp.PlannerSettings(dt=0.05)


@pytest.fixture(scope="module")
def setup():
    return fp.ManipulationSetup()


@pytest.fixture(scope="module")
def plan(setup):
    return fp.plan(fp.rotation_task([1, 1, 1], math.radians(4.0)), setup, "stratified", FAST, PlanningContext())


@pytest.fixture(scope="module")
def grasp_state(setup):
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    return GraspState(np.eye(3), np.zeros(3), grasp.fitted, grasp.q)


def _same(a, b, path=""):
    """Field-by-field equality of two reports (floats to 1e-9 relative: rotations come back from quaternions)."""
    if isinstance(a, float) or isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12, nan_ok=True), path
    elif isinstance(a, dict):
        assert sorted(a) == sorted(b), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{k}]")
    else:
        assert a == b, path


def test_reverifying_an_exported_plan_gives_the_planning_time_report(plan, tmp_path):
    path = fp.export_plan(plan, tmp_path / "plan.json")
    loaded = load_plan(path)
    again = verify(loaded, loaded.setup())
    assert again.ok
    _same(plan.report.to_dict(), again.to_dict())
    assert again.limits == plan.limits.to_dict()  # the same limits, parameter by parameter


def test_a_file_whose_limits_were_loosened_is_checked_against_the_setups(plan, setup, tmp_path):
    data = json.loads((fp.export_plan(plan, tmp_path / "plan.json")).read_text())
    # Loosen the stored limits and move finger 2's first joint past its limit at one sample.
    data["limits"]["joint_position"]["margin"] = -1.0
    data["limits"]["link_object"]["min_distance"] = -1.0
    n = len(data["samples"]["q"]) // 2
    data["samples"]["q"][n][3] = float(setup.hand.model.upperPositionLimit[3]) + 0.01
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(data))
    loaded = load_plan(edited)
    report = verify(loaded, loaded.setup())
    assert not report.ok
    assert any("joint f2_j1" in f and "beyond its limits" in f for f in report.failures), report.failures
    assert any("joint_position.margin: the file says -1.0" in f for f in report.failures)
    assert report.limits["joint_position"]["margin"] == 0.0  # what it was checked against


def test_a_state_check_agrees_with_the_trajectory_check_at_that_sample(setup, plan):
    limits = plan.limits
    replay = Replay.of_plan(setup.model, plan.trajectory, plan.joints)
    n = len(plan.trajectory) // 2
    one = Replay.of_state(setup.model, replay.state(n))
    for kind in ("joint_position", "singularity", "link_object", "link_link", "quadrant"):
        whole = getattr(limits, kind).check_many(replay)
        alone = getattr(limits, kind).check_many(one)
        assert alone.value >= whole.value - 1e-12 if getattr(limits, kind).lower_bound else alone.value <= whole.value
    assert one.tips[0] == pytest.approx(replay.tips[n], abs=1e-15)


def test_each_limit_names_what_breaks_it(setup, grasp_state):
    limits = setup.state_limits()
    assert limits.check(grasp_state, kinds=[f.kind for f in limits]) == []
    q = grasp_state.joints()
    q[3] = setup.hand.model.upperPositionLimit[3] + 0.02
    (v,) = limits.check(grasp_state.with_joints(q), kinds=("joint_position",))
    assert v.finger == 2 and v.value == pytest.approx(-0.02) and "joint f2_j1 of finger 2" in v.message
    straight = grasp_state.joints()
    straight[[7, 8]] = 0.0  # finger 3 stretched up: q2 = q3 = 0 is singular
    (v,) = limits.check(grasp_state.with_joints(straight), kinds=("singularity",))
    assert v.finger == 3 and v.value < limits.singularity.threshold
    (v,) = limits.stricter(link_object=0.5).check(grasp_state, kinds=("link_object",))
    assert v.limit == 0.5 and v.value < 0.5 and v.finger in (1, 2, 3, 4)
    (v, *_) = limits.stricter(quadrant=0.8).check(grasp_state, kinds=("quadrant",))
    assert v.finger == 1 and "comes within" in v.message


def test_stricter_only_tightens_and_records_its_bounds(setup):
    limits = setup.state_limits()
    tight = limits.stricter(joint_position=0.1, link_object=0.004, joint_acceleration=2.0)
    assert tight.joint_position.margin == 0.1 and tight.link_object.min_distance == 0.004
    assert tight.joint_acceleration.max_acceleration == 2.0  # a ceiling comes down
    loose = tight.stricter(joint_position=-1.0, joint_acceleration=50.0)
    assert loose.joint_position.margin == 0.1 and loose.joint_acceleration.max_acceleration == 2.0
    assert tight.to_dict()["joint_position"] == {"margin": 0.1}
    with pytest.raises(fp.InvalidInputError, match="no limit named 'speed'"):
        limits.stricter(speed=1.0)


def test_lengths_scale_with_the_hand(setup):
    from hands import hand_urdf

    from fingerplan.model.hand import THESIS_QUADRANTS

    small = fp.ManipulationSetup(
        fp.Hand(hand_urdf(link=0.05), ["f1_tip", "f2_tip", "f3_tip", "f4_tip"], THESIS_QUADRANTS),
        fp.GraspedObject(fp.sphere(0.05)),
    )
    mine: Limits = small.limits(FAST.resolve(small.length_scale))
    theirs = setup.limits(FAST.resolve(setup.length_scale))
    ratio = small.length_scale / setup.length_scale
    assert mine.singularity.threshold == pytest.approx(SINGULAR_THRESHOLD * small.length_scale)
    assert mine.branch_jump.max_tip_step == pytest.approx(theirs.branch_jump.max_tip_step * ratio)
    assert mine.free_fingertip.min_distance == pytest.approx(theirs.free_fingertip.min_distance * ratio)
    assert mine.branch_jump.max_joint_step == theirs.branch_jump.max_joint_step  # an angle
