"""Algorithm 8's snapshot search: every trigger that ends an object step, the step cap, the back-off, the error."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.contact_rules import ThesisContacts, thesis_contacts
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.semi_stratified import SemiStratifiedPlanner, holdable, snapshot_fraction, snapshot_limits
from fingerplan.manipulation.settings import PlannerSettings, SemiStratifiedOptions
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.tasks import pose_task, rotation_task

FAST = PlannerSettings(dt=0.05)


@pytest.fixture(scope="module")
def setup() -> ManipulationSetup:
    return ManipulationSetup()


@pytest.fixture(scope="module")
def held(setup):
    """The thesis grasp at the start: its state, the fingertips in the object frame and the limits."""
    grasp = thesis_contacts(setup, np.eye(3), np.zeros(3))
    state = GraspState(np.eye(3), np.zeros(3), grasp.fitted, grasp.q)
    local = np.array([setup.surface.fitted_to_point(c) for c in grasp.fitted])
    limits = snapshot_limits(setup, setup.limits(FAST.resolve(setup.length_scale)), SemiStratifiedOptions())
    return state, local, limits


def test_each_trigger_of_a_held_grasp_names_its_finger_and_reason(setup, held):
    state, local, limits = held
    pose = pin.SE3.Identity()
    q, finger, why = holdable(setup, limits, pose, local, state.joints())
    assert q is not None and finger is None and why == ""
    # A quadrant margin wider than the contacts' distance from the border (0.71 m).
    q, finger, why = holdable(setup, limits.stricter(quadrant=0.8), pose, local, state.joints())
    assert q is None and finger == 1 and "quadrant's border" in why
    # A link clearance the grasp does not have (its links are 4-9 cm from the egg).
    q, finger, why = holdable(setup, limits.stricter(link_object=0.5), pose, local, state.joints())
    assert q is None and finger in (1, 2, 3, 4) and f"finger {finger}" not in why and "link f" in why
    assert f"f{finger}_link" in why
    # The object raised out of the fingers' reach: the finger that cannot follow is named.
    far = pin.SE3(np.eye(3), np.array([0.0, 0.0, 3.0]))
    q, finger, why = holdable(setup, limits, far, local, state.joints())
    assert q is None and finger == 1 and ("did not converge" in why or "limit" in why)


def test_a_turn_about_z_snapshots_before_the_quadrant_border(setup, held):
    # About z the contacts run along the equator toward their quadrants' borders (45 degrees
    # away); with a 60 degree cap the search stops shortly before 45 degrees, at the border.
    state, _, limits = held
    task = rotation_task([0, 0, 1], math.radians(80.0))
    options = SemiStratifiedOptions(snapshot_max_step=math.radians(60.0))
    settings = FAST.resolve(setup.length_scale)
    frac, finger, why = snapshot_fraction(setup, task, 0.0, state, settings, options, 1, limits)
    turned = frac * 80.0
    assert finger is not None and "quadrant's border" in why
    margin = options.margin(setup.length_scale)
    # The border is 45 degrees away; the margin (at the contact's radius about 1.03 m) takes
    # about asin(margin / r) off it, and the search steps by a degree.
    assert 45.0 - math.degrees(math.asin(margin / 1.03)) - 1.5 < turned < 45.0


def test_the_step_cap_ends_a_free_turn(setup, held):
    state, _, limits = held
    task = rotation_task([0, 0, 1], math.radians(30.0))
    options = SemiStratifiedOptions(snapshot_max_step=math.radians(5.0))
    frac, finger, why = snapshot_fraction(setup, task, 0.0, state, FAST.resolve(setup.length_scale), options, 1, limits)
    assert frac == pytest.approx(5.0 / 30.0) and finger is None and why == ""


def test_a_finger_that_cannot_hold_stops_the_search(setup, held):
    # Lifting the egg by 1.5 m in one step: its fingers follow until one cannot.
    state, _, limits = held
    task = pose_task(np.eye(3), [0.0, 0.0, 1.5])
    settings = PlannerSettings(dt=0.05, max_translation=2.0).resolve(setup.length_scale)
    frac, finger, why = snapshot_fraction(setup, task, 0.0, state, settings, SemiStratifiedOptions(), 1, limits)
    assert 0.0 < frac < 1.0 and finger in (1, 2, 3, 4) and why


class _RefusesFar:
    """The thesis rule, refusing every pose past a path parameter (and recording what it was asked)."""

    name = "refuses far"

    def __init__(self, last: float, task) -> None:
        self.last, self.task, self.asked = last, task, []

    def grasp(self, setup, request):
        r = np.asarray(request.rotation)
        frac = math.atan2(r[1, 0], r[0, 0]) / self.task.rotation_length
        self.asked.append(round(float(frac), 4))
        if frac > self.last + 1e-9:
            raise GraspUnreachableError(None, request.subsegment, "refused for the test")
        return ThesisContacts().grasp(setup, request)


def test_the_snapshot_backs_off_by_halves_until_the_rule_has_contacts(setup):
    task = rotation_task([0, 0, 1], math.radians(20.0))
    rule = _RefusesFar(0.3, task)
    planner = SemiStratifiedPlanner(SemiStratifiedOptions(snapshot_max_step=math.radians(20.0)))
    settings = PlannerSettings(dt=0.05, contacts=rule, max_step=math.radians(2.0))
    with pytest.raises(GraspUnreachableError, match="subsegment 2: refused for the test"):
        planner.plan(task, setup, settings, PlanningContext())
    # The first snapshot is the whole turn (no trigger within 20 degrees about z); refused
    # at 1, the rule is asked at 1/2, then 1/4 (held there), each half as far from the start;
    # from 1/4 likewise, down to one max_step (2 degrees) from the start, where it gives up.
    assert rule.asked == [0.0, 1.0, 0.5, 0.25, 1.0, 0.625, 0.4375, 0.35]


def test_contacts_that_cannot_be_held_one_degree_further_are_a_named_error(setup):
    # A snapshot margin wider than the contacts' distance from their quadrants' borders:
    # the grasp cannot turn at all.
    planner = SemiStratifiedPlanner(SemiStratifiedOptions(snapshot_margin=0.9))
    with pytest.raises(GraspUnreachableError, match="cannot be held while the object turns one degree further") as info:
        planner.plan(rotation_task([0, 0, 1], math.radians(10.0)), setup, FAST)
    assert info.value.finger == 1 and "quadrant's border" in str(info.value)
