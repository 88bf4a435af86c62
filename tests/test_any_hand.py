"""Hands other than the thesis': longer links, moved bases, four joints a finger; plans that carry their hand."""

import json
import math

import numpy as np
import pytest
from hands import hand_urdf

import fingerplan as fp
from fingerplan.cli import EXIT_FAILED, EXIT_INPUT, EXIT_OK, main
from fingerplan.errors import PlanFileError
from fingerplan.model.hand import THESIS_QUADRANTS
from fingerplan.model.stability import StabilitySpec

TIPS = ["f1_tip", "f2_tip", "f3_tip", "f4_tip"]
MOVED = ((1.1, 0.9, math.pi), (0.95, -1.05, math.pi / 2), (-1.0, 1.1, -math.pi / 2), (-1.05, -0.95, 0.0))
HANDS = {
    "long links (1.2 m)": (dict(link=1.2), "stratified"),
    "moved bases": (dict(bases=MOVED), "semi"),
    "four joints a finger": (dict(four_joints=True), "decomposed"),
}


@pytest.fixture(scope="module")
def plans():
    out = {}
    task = fp.rotation_task([1, 1, 1], math.radians(20.0))
    for name, (kw, planner) in HANDS.items():
        # One of them with its own mass, friction and gravity, which the plan file must keep.
        stability = StabilitySpec(mu=0.6, mass=0.4, gravity=(0.0, 0.0, -9.8)) if planner == "semi" else None
        setup = fp.ManipulationSetup(fp.Hand(hand_urdf(**kw), TIPS, THESIS_QUADRANTS), stability=stability)
        out[name] = (setup, fp.plan(task, setup, planner, fp.PlannerSettings(dt=0.05)))
    return out


@pytest.mark.parametrize("name", list(HANDS))
def test_other_hands_plan_and_verify_the_egg_task(plans, name):
    setup, plan = plans[name]
    rep = plan.report
    assert rep.ok and rep.final_rotation_error <= 1e-12
    assert rep.max_contact_slip <= 1e-12 and plan.joints.residual <= 1e-12
    assert rep.min_link_object > 0 and rep.min_joint_margin > 0
    # The fingers really are the hand's: FK of the plan's joints puts the tips on the targets.
    tips = np.array([setup.hand.fingertip_positions(q) for q in plan.joints.q])
    assert np.max(np.linalg.norm(tips - plan.trajectory.tips_palm(), axis=2)) <= 1e-12


def test_the_redundant_finger_keeps_its_spare_joint_off_its_limits(plans):
    setup, plan = plans["four joints a finger"]
    for f in setup.hand.fingers:
        assert f.num_joints == 4
        j4 = plan.joints.q[:, f.q_indices[3]]
        assert np.all(np.abs(j4) < 0.6 - 0.1)  # limits +-0.6: the centring QP keeps away from them
        steps = np.abs(np.diff(plan.joints.q[:, list(f.q_indices)], axis=0))
        assert steps.max() <= 0.35


@pytest.mark.parametrize("name", list(HANDS))
def test_exported_plans_carry_their_hand_and_verify_from_the_file_alone(plans, name, tmp_path, capsys):
    setup, plan = plans[name]
    path = fp.export_plan(plan, tmp_path / "plan.json")
    loaded = fp.load_plan(path)
    rebuilt = loaded.setup()
    assert rebuilt.hand.urdf == setup.hand.urdf and rebuilt.hand.nq == setup.hand.nq
    assert rebuilt.stability == setup.stability and rebuilt.obj.tip_radius == setup.obj.tip_radius
    assert fp.verify(loaded, rebuilt).ok
    assert main(["verify", str(path)]) == EXIT_OK
    assert "PASS" in capsys.readouterr().out


def test_a_swapped_hand_fails_verification(plans, tmp_path, capsys):
    _, plan = plans["long links (1.2 m)"]
    path = fp.export_plan(plan, tmp_path / "plan.json")
    data = json.loads(path.read_text())
    thesis = fp.load_thesis_hand()
    # The URDF swapped for the thesis hand's, the hash left: the file says it was changed.
    data["setup"]["hand"]["urdf"] = thesis.urdf
    path.write_text(json.dumps(data))
    with pytest.raises(PlanFileError, match="does not match its SHA-256"):
        fp.load_plan(path).setup()
    assert main(["verify", str(path)]) == EXIT_FAILED
    assert "FAIL" in capsys.readouterr().out
    # Swapped with its hash too: the thesis hand's 1 m links do not reach the planned contacts.
    data["setup"]["hand"]["urdf_sha256"] = thesis.urdf_sha256
    path.write_text(json.dumps(data))
    assert main(["verify", str(path)]) == EXIT_FAILED
    out = capsys.readouterr().out
    assert "FAIL" in out and "slips" in out


def test_unknown_plan_formats_are_refused(plans, tmp_path):
    _, plan = plans["moved bases"]
    path = fp.export_plan(plan, tmp_path / "plan.json")
    data = json.loads(path.read_text())
    for key, value, message in (("format_version", 999, "format version 999"), ("format", "other", "not a fingerplan")):
        bad = dict(data, **{key: value})
        path.write_text(json.dumps(bad))
        with pytest.raises(PlanFileError, match=message):
            fp.load_plan(path)
        assert main(["verify", str(path)]) == EXIT_INPUT
