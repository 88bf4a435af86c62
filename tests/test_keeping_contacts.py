"""Fingers that keep their contacts: a finger the others cannot hold the object without does not relocate."""

import math

import pytest
from test_named_hands import needs_allegro

import fingerplan as fp
from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene


@pytest.fixture(scope="module")
def allegro_ball_upside_down():
    # The Allegro's fingers 1-3 touch the ball from one side, the thumb from the other; with
    # gravity along -z of the palm frame the ball hangs from fingers 1-3 when the thumb lifts.
    setup, centre = hand_scene("allegro-right", PhysicalSettings(gravity=(0.0, 0.0, -9.81)))
    return setup, fp.rotation_task((0, 0, 1), math.radians(15), position=centre)


@pytest.mark.slow
@needs_allegro
def test_the_allegro_turns_its_ball_at_the_default_friction_keeping_the_thumb(allegro_ball_upside_down):
    # Issue 32: 15 degrees about z at the defaults (mu 0.5), gravity along -z, verifies. No
    # three-finger grasp without the thumb holds at mu 0.5, so the thumb keeps its contact
    # (it rolls) all the way, and some other finger relocates while it holds.
    setup, task = allegro_ball_upside_down
    plan = fp.plan(task, setup)
    assert "Algorithm 9" in plan.planner and setup.stability.mu == 0.5
    assert not any(ph.finger == 4 for ph in plan.trajectory.phases)
    moved = {ph.finger for ph in plan.trajectory.phases if ph.finger is not None}
    assert moved and moved <= {1, 2, 3}
    by = plan.extra["contacts_by"]
    assert all(sub[3] == "kept" for sub in by[1:])
    assert any(rule == "selected" for sub in by[1:] for rule in sub)


@pytest.mark.slow
@needs_allegro
def test_a_planner_that_relocates_every_finger_needs_more_friction_there(allegro_ball_upside_down):
    # Algorithm 7 lifts every finger every subsegment, so each three-finger grasp must hold
    # at the start: the error names the friction that would take.
    setup, task = allegro_ball_upside_down
    with pytest.raises(GraspUnreachableError, match=r"holds with any one finger lifted, at this pose, from mu 0\.\d+"):
        fp.plan(task, setup, "stratified")


@pytest.mark.slow
@needs_allegro
@pytest.mark.parametrize(("planner", "runs_out"), [("decomposed", 9), ("semi", 5)])
def test_the_allegro_turns_20_degrees_at_its_defaults_with_a_start_contact_for_the_thumb_that_lasts(
    monkeypatch, planner, runs_out
):
    # Issue 32 (back up): at the Allegro's defaults (mu 0.5, its tilted gravity) the thumb
    # keeps its start contact, rolling, for the whole turn. Chosen one subsegment ahead, that
    # contact runs out of reach mid-turn (Algorithm 9: at subsegment 9 of 10; Algorithm 8: at
    # its snapshot 5) and no other exists; the planner then plans again from a start whose
    # thumb contact holds further.
    import fingerplan.manipulation.contact_selection as selection

    setup, centre = hand_scene("allegro-right")
    task = fp.rotation_task((0, 0, 1), math.radians(20), position=centre)
    plan = fp.plan(task, setup, planner)
    assert plan.report.ok and setup.stability.mu == 0.5
    assert all(sub[3] == "kept" for sub in plan.extra["contacts_by"][1:])
    # Without backing up (backed_up() backs up only for the rule that reads hold_through):
    monkeypatch.setattr(selection, "SelectedContacts", type("AnotherRule", (), {}))
    with pytest.raises(GraspUnreachableError, match=f"for finger 4 at the end of subsegment {runs_out}:"):
        fp.plan(task, setup, planner)
