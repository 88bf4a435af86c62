"""The fitted models, the joint transform, the verifier and the three planners (thesis Chapter 4)."""

from __future__ import annotations

import itertools
import json
import math
import re
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

from fingerplan.core.decomposed import best_strata_order
from fingerplan.core.fields import VectorField
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.smooth import plan_smooth
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    NonCommutingError,
    NonFiniteError,
    PathError,
    TransformError,
    VerificationError,
)
from fingerplan.manipulation.contact_rules import ThesisContacts, thesis_contacts
from fingerplan.manipulation.contact_selection import SelectedContacts
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.decomposed_planner import DecomposedPlanner
from fingerplan.manipulation.export import export_plan
from fingerplan.manipulation.fitted import direct_system, rotation_angles, rotation_of_angles
from fingerplan.manipulation.relocation import Straight
from fingerplan.manipulation.semi_stratified import SemiStratifiedPlanner
from fingerplan.manipulation.settings import (
    DecomposedOptions,
    PlannerSettings,
    RelocationOrder,
    SemiStratifiedOptions,
)
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import StratifiedPlanner
from fingerplan.manipulation.tasks import path_task, pose_task, regrasp_task, rotation_task
from fingerplan.manipulation.trajectory import Phase, sample_phases
from fingerplan.manipulation.transform import joint_trajectory
from fingerplan.manipulation.verify import verify_plan

STRATIFIED, SEMI, DECOMPOSED = StratifiedPlanner(), SemiStratifiedPlanner(), DecomposedPlanner()
PLANNERS = [STRATIFIED, SEMI, DECOMPOSED]
FAST = PlannerSettings(max_step=np.radians(2.0), dt=0.05)


@pytest.fixture(scope="module")
def setup() -> ManipulationSetup:
    return ManipulationSetup()


@pytest.fixture(scope="module")
def small_plans(setup):
    task = rotation_task([1, 1, 1], np.radians(4.0))
    return {fn.name: fn.plan(task, setup, FAST) for fn in PLANNERS}


# -- the fitted model (Propositions 5 and 6) ---------------------------------------------
def test_fitted_system_switches_and_its_bss_is_holonomic(setup):
    fs = setup.fitted
    assert fs.dim == 18
    assert fs.commutation_failures() == []
    bss = fs.bss.system
    assert bss.dim == 14
    deg, chosen = bss.extension(np.zeros(14))
    assert deg == 1 and chosen == list(range(14))  # no Lie bracket needed (Corollary 3)
    # Theorem 4 along a single chain S1234 < S_jkl does not certify this system: one
    # chain reaches the object (6) and one finger (3) of the 15 directions of S_jkl. The
    # other fingers' directions come from the other strata, which the BSS collects.
    for top in ("S234", "S134", "S124", "S123"):
        rep = fs.controllability(np.zeros(18), ["S1234", top])
        assert (rep.ranks, rep.rank, rep.dimension, rep.holds) == ((6, 9), 9, 15, False)


def test_direct_model_is_rejected_with_the_brackets_of_proposition_5():
    ds = direct_system()
    failures = ds.commutation_failures()
    assert {(st, on) for st, on, off, _ in failures if off == "n1"} == {
        ("S1234", "wx"),
        ("S1234", "wy"),
        ("S1234", "wz"),
    }
    # [n1, w_z] moves fingertip 1 along e_z x n1 = (-1, 1, 0)/sqrt(2): the thesis' [f3, g_k] != 0.
    br = next(f for f in failures if f[1:3] == ("wz", "n1"))[3]
    assert br.startswith("[0, 0, 0, 0, 0, 0, -sqrt(2)/2, sqrt(2)/2, 0")
    with pytest.raises(NonCommutingError, match=r"\[n1, wx\]"):
        ds.check_commutation()


def test_object_flows_reach_the_orientation_exactly():
    rng = np.random.default_rng(7)
    for _ in range(50):
        r0 = pin.exp3(rng.normal(size=3))
        r1 = pin.exp3(rng.normal(size=3))
        a = rotation_angles(r1 @ r0.T)
        np.testing.assert_allclose(rotation_of_angles(a), r1 @ r0.T, atol=1e-14)
        # Flows about the palm axes x, then y, then z, each a left multiplication.
        r = r0
        for k in range(3):
            r = pin.exp3(np.eye(3)[k] * a[k]) @ r
        assert np.linalg.norm(pin.log3(r @ r1.T)) < 1e-13
    # The shorter of the two angle sets is taken.
    big = rotation_of_angles([np.pi - 0.1, np.pi - 0.2, np.pi - 0.3])
    assert np.sum(np.abs(rotation_angles(big))) < 1.0


def test_smooth_plan_on_the_fitted_bss_is_one_flow_per_coordinate(setup):
    bss = setup.fitted.bss.system
    x0 = np.zeros(14)
    x1 = np.arange(1.0, 15.0) / 10
    plan = plan_smooth(bss, x0, x1)
    assert [f.field.name for f in plan.flows] == [f.name for f in bss.fields]
    np.testing.assert_allclose([f.parameter for f in plan.flows], x1, atol=1e-14)


# -- the joint transform --------------------------------------------------------------------
def test_joint_trajectory_follows_the_targets_and_the_rate_formula(setup):
    hand, surf = setup.hand, setup.surface
    task = rotation_task([0, 0, 1], 0.1)
    uvz0 = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    phase = Phase(
        "object", "S1234", 1.0, ("wz",), 1, rotation=lambda s: task.rotation_at(s), position=lambda s: np.zeros(3)
    )
    traj = sample_phases([phase], np.eye(3), np.zeros(3), tips0, "S1234", 0.01)
    q0 = pin.neutral(hand.model)
    for f in hand.fingers:
        q0 = hand.set_finger_q(q0, f.index, hand.inverse_kinematics(f.index, traj.tips_palm()[0, f.index - 1]).q)
    jt = joint_trajectory(hand, traj, q0)
    tips = np.array([hand.fingertip_positions(q) for q in jt.q])
    np.testing.assert_allclose(tips, traj.tips_palm(), atol=1e-12)
    assert jt.residual < 1e-12
    # Finite-difference joint rates agree with J^-1 p_dot to O(dt^2).
    assert jt.rate_error < 1e-3


def test_joint_trajectory_stops_at_the_reach_limit_with_a_named_error(setup):
    hand, surf = setup.hand, setup.surface
    uvz0 = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    away = Phase(
        "relocate", "S134", 1.0, ("p2",), 3, finger=2, path=lambda s: tips0[1] + s * np.array([1.5, -1.5, 0.0])
    )
    traj = sample_phases([away], np.eye(3), np.zeros(3), tips0, "S1234", 0.05)
    q0 = hand.neutral()
    for f in hand.fingers:
        q0 = hand.set_finger_q(q0, f.index, hand.inverse_kinematics(f.index, traj.tips_palm()[0, f.index - 1]).q)
    with pytest.raises(TransformError, match="finger 2, subsegment 3") as info:
        joint_trajectory(hand, traj, q0)
    assert info.value.finger == 2 and info.value.subsegment == 3


def test_joint_trajectory_at_once_is_the_sample_by_sample_continuation(setup, small_plans):
    # The batched solve (all samples at once, three-joint fingers) against the per-sample
    # continuation from the previous sample's joints, on every planner's trajectory.
    from fingerplan.manipulation import transform

    hand = setup.hand
    for plan in small_plans.values():
        targets = plan.trajectory.tips_palm()
        q0 = plan.joints.q[0].copy()
        at_once = transform._solve_at_once(hand, targets, q0.copy(), 0.35, 1e-13)
        assert at_once is not None
        in_turn = transform._solve_in_turn(hand, plan.trajectory, targets, q0.copy(), 0.35, 1e-13, 12)
        np.testing.assert_allclose(at_once[0], in_turn[0], atol=1e-11)
        np.testing.assert_allclose(at_once[1], targets, atol=1e-13)


def test_joint_trajectory_at_once_refuses_a_jump(setup):
    # Finger 2's target leaps 0.6 m between two samples: each sample alone is reachable, so
    # the batched Newton converges everywhere, but its joints jump between neighbours: the
    # result is refused, and the per-sample continuation stops with a named error.
    from fingerplan.manipulation import transform

    hand, surf = setup.hand, setup.surface
    uvz0 = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    leap = Phase(
        "relocate", "S134", 1.0, ("p2",), 3, finger=2,
        path=lambda s: tips0[1] + (0.0 if s < 0.5 else 0.6) * np.array([0.0, -0.6, 0.8]),
    )  # fmt: skip
    traj = sample_phases([leap], np.eye(3), np.zeros(3), tips0, "S1234", 0.1)
    q0 = hand.neutral()
    for f in hand.fingers:
        q0 = hand.set_finger_q(q0, f.index, hand.inverse_kinematics(f.index, traj.tips_palm()[0, f.index - 1]).q)
    targets = traj.tips_palm()
    for n in range(len(traj)):  # every target alone is reachable
        hand.inverse_kinematics(2, targets[n, 1])
    assert transform._solve_at_once(hand, targets, q0.copy(), 0.35, 1e-13) is None
    with pytest.raises(TransformError, match="finger 2"):
        joint_trajectory(hand, traj, q0)


# -- the planners ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", [fn.name for fn in PLANNERS])
def test_planners_return_verified_plans(setup, small_plans, name):
    plan = small_plans[name]
    rep = plan.report
    assert rep.ok, rep.summary()
    assert rep.max_contact_slip <= 1e-9
    assert rep.min_fingertip_distance >= -1e-9
    assert rep.final_rotation_error <= 1e-12
    assert rep.quadrant_violations == 0 and rep.stratum_mismatches == 0
    # Algorithms 7 and 9 cut 4 degrees into two 2-degree subsegments; Algorithm 8 turns
    # the object as far as the contacts can be held (here all the way) before relocating.
    assert plan.subsegments == (1 if name == "semi" else 2)
    counts = plan.phase_counts()
    assert counts["lift"] == counts["land"] == 4 * plan.subsegments  # every finger relocated in each subsegment
    # Never two fingers off the object: every label keeps at least three contacts.
    assert all(len(label) >= 4 for label in plan.trajectory.label)
    # The plan ends at the thesis contacts of the goal pose.
    uv_goal = thesis_contacts(setup, plan.task.goal_rotation, plan.task.goal_position).fitted
    tips_goal = np.array([plan.surface.fitted_to_point(c) for c in uv_goal])
    np.testing.assert_allclose(plan.trajectory.tips[-1], tips_goal, atol=1e-9)


def test_stratified_plan_has_one_input_at_a_time(small_plans):
    plan = small_plans["stratified"]
    assert all(len(p.inputs) == 1 for p in plan.phases)
    kinds = [p.kind for p in plan.phases if p.subsegment == 1]
    assert kinds[:3] == ["object"] * 3  # rotations about x, y, z
    assert kinds[3:] == ["lift", "move", "move", "land"] * 4


def _independent_strata_costs(setup, task, f0, f1, weights=None, uv0=None):
    """Eq. (4.30)-(4.32) by hand: group displacements of the fitted state, times at unit input, straight x_d.

    ``uv0``: the contacts held at the start (default: the thesis rule's there).
    """
    weights = np.ones(18) if weights is None else weights
    r0, r1 = task.rotation_at(f0), task.rotation_at(f1)
    if uv0 is None:
        uv0 = thesis_contacts(setup, r0, task.position_at(f0)).fitted[:, :2]
    uv1 = thesis_contacts(setup, r1, task.position_at(f1)).fitted[:, :2]
    uv1[:, 1] = uv0[:, 1] + np.mod(uv1[:, 1] - uv0[:, 1] + np.pi, 2 * np.pi) - np.pi
    moves = {0: np.concatenate([np.zeros(3), rotation_angles(r1 @ r0.T), np.zeros(12)])}
    for i in range(1, 5):
        d = np.zeros(18)
        d[6 + 3 * (i - 1) : 8 + 3 * (i - 1)] = uv1[i - 1] - uv0[i - 1]
        moves[i] = d
    total_move = sum(moves.values())
    total_time = sum(float(np.sum(np.abs(m))) for m in moves.values())
    costs = {}
    for order in itertools.permutations(range(5)):
        x, t, cost = np.zeros(18), 0.0, 0.0
        for g in order:
            x = x + moves[g]
            t += float(np.sum(np.abs(moves[g])))
            cost += float(np.linalg.norm(weights * (x - (t / total_time) * total_move)))
        costs[order] = cost
    return costs


def test_decomposed_plan_takes_the_strata_order_of_least_cost(setup):
    # relocation_order=RelocationOrder.THESIS: the cheapest order of all, no stability filter.
    task = rotation_task([1, 1, 1], np.radians(4.0))
    plan = DECOMPOSED.plan(
        task, setup, PlannerSettings(max_step=np.radians(2.0), dt=0.05, relocation_order=RelocationOrder.THESIS)
    )
    traj = plan.trajectory
    for n in np.flatnonzero([traj.phases[k].kind == "object" for k in traj.phase]):
        # Every object sample lies on the geodesic about (1, 1, 1).
        rel = pin.log3(traj.rotation[n] @ plan.task.rotation0.T)
        assert np.linalg.norm(np.cross(rel, np.ones(3))) < 1e-12
    orders, reported = plan.extra["strata_orders"], plan.extra["strata_costs"]
    assert len(orders) == 2
    for j, (f0, f1) in enumerate([(0.0, 0.5), (0.5, 1.0)]):
        costs = _independent_strata_costs(setup, task, f0, f1, uv0=_rolled_contacts(plan, j + 1))
        # The chosen order is an argmin (symmetric fingers can tie) among the orders that move
        # the object first (the fingertips roll), the orders really cost
        # differently, and the planner's figures are these.
        least = min(c for o, c in costs.items() if o[0] == 0)
        assert costs[tuple(orders[j])] == pytest.approx(least, rel=1e-12)
        assert max(costs.values()) > 1.15 * min(costs.values())
        assert sum(c < min(costs.values()) + 1e-9 for c in costs.values()) < 10
        assert len(reported[j]) == 120
        for order, cost in costs.items():
            name = " -> ".join("S" + "".join(str(k) for k in range(1, 5) if k != g) for g in order)
            assert reported[j][name] == pytest.approx(cost, rel=1e-9, abs=1e-12)
        # Each group's flow lasts as long as its flows: the object's phase its summed flow angles.
        k = next(p for p in plan.phases if p.subsegment == j + 1 and p.kind == "object")
        angles = rotation_angles(task.rotation_at(f1) @ task.rotation_at(f0).T)
        assert k.flow_time == pytest.approx(float(np.sum(np.abs(angles))), rel=1e-12)


def _rolled_contacts(plan, sub):
    """Where the contacts rolled to in subsegment ``sub``'s object phase: where its fingers relocate from."""
    traj = plan.trajectory
    obj = [n for n in range(len(traj)) if traj.subsegment_at(n) == sub and traj.phases[traj.phase[n]].kind == "object"]
    return np.array([plan.fitted_coordinates(f)[obj[-1], :2] for f in (1, 2, 3, 4)])


def test_decomposed_cost_weights_reach_the_planner(setup):
    # Other weights (position 1/m, angle 3/rad, chart 0.5/rad): the costs the planner reports
    # are eq. (4.30) with them, and differ from the default's.
    from fingerplan.manipulation.settings import CostWeights

    weights = CostWeights(position=1.0, angle=3.0, chart=0.5)
    planner = DecomposedPlanner(DecomposedOptions(cost_weights=weights))
    task = rotation_task([1, 1, 1], np.radians(2.0))
    settings = PlannerSettings(dt=0.05, relocation_order=RelocationOrder.THESIS)
    plan = planner.plan(task, setup, settings)
    reported = plan.extra["strata_costs"][0]
    uv0 = _rolled_contacts(plan, 1)
    costs = _independent_strata_costs(setup, task, 0.0, 1.0, weights.diagonal(4), uv0)
    plain = _independent_strata_costs(setup, task, 0.0, 1.0, uv0=uv0)
    for order, cost in costs.items():
        name = " -> ".join("S" + "".join(str(k) for k in range(1, 5) if k != g) for g in order)
        assert reported[name] == pytest.approx(cost, rel=1e-9, abs=1e-12)
    assert max(abs(costs[o] - plain[o]) / plain[o] for o in costs) > 0.1
    assert plan.options["cost_weights"] == {"position": 1.0, "angle": 3.0, "chart": 0.5}


def test_semi_stratified_takes_large_steps_and_relocates_less_often(setup):
    # Algorithm 8 holds the contacts while the object turns, snapshotting only where a
    # finger could no longer hold its contact; Algorithm 7 relocates every max_step.
    task = rotation_task([1, 1, 1], np.radians(12.0))
    semi = SEMI.plan(task, setup, FAST)
    strat = STRATIFIED.plan(task, setup, FAST)
    assert semi.report.ok and strat.report.ok
    assert strat.subsegments == 6 and strat.phase_counts()["lift"] == 24
    assert semi.subsegments < strat.subsegments
    assert semi.phase_counts()["lift"] == 4 * semi.subsegments < strat.phase_counts()["lift"]
    # Its steps are larger than max_step: the object turns more than 2 degrees between relocations.
    subs = np.array([semi.trajectory.subsegment_at(n) for n in range(len(semi.trajectory))])
    first = semi.trajectory.rotation[np.flatnonzero(subs == 1)[-1]]
    assert np.degrees(np.linalg.norm(pin.log3(first))) > 2.0


def test_core_strata_order_cost_differs_between_orders_and_follows_the_weights():
    # Eq. (4.30) on three strata with constant fields: a moves x by 0.3, b moves y by 0.1,
    # c moves z by 0.1 (times 0.3, 0.1, 0.1); x_d goes straight from 0 to (0.3, 0.1, 0.1) in 0.5.
    syms = sp.symbols("x y z", real=True)
    e = [VectorField.constant(v, syms, n) for v, n in (([1, 0, 0], "ex"), ([0, 1, 0], "ey"), ([0, 0, 1], "ez"))]
    flows = FlowSequence((Flow(e[0], 0.3, 1.0, "a"), Flow(e[1], 0.1, 1.0, "b"), Flow(e[2], 0.1, 1.0, "c")))
    goal = np.array([0.3, 0.1, 0.1])

    def desired(t):
        return (t / 0.5) * goal

    def by_hand(order, w):
        step = {"a": np.array([0.3, 0, 0]), "b": np.array([0, 0.1, 0]), "c": np.array([0, 0, 0.1])}
        x, t, cost = np.zeros(3), 0.0, 0.0
        for g in order:
            x = x + step[g]
            t += float(np.sum(step[g]))
            cost += float(np.linalg.norm(w * (x - desired(t))))
        return cost

    for w in (np.ones(3), np.array([1.0, 0.0, 5.0])):
        best, cost, costs = best_strata_order(flows, np.zeros(3), desired, weights=w)
        assert len(costs) == 6
        for order, c in costs.items():
            assert c == pytest.approx(by_hand(order, w), rel=1e-12)
        assert cost == min(costs.values()) and best.groups == min(costs, key=costs.__getitem__)
        assert max(costs.values()) > 1.1 * min(costs.values())
    # An admissibility rule that refuses the best order gives the next best one.
    _, _, costs = best_strata_order(flows, np.zeros(3), desired)
    ranked = sorted(costs, key=costs.__getitem__)
    second, _, _ = best_strata_order(flows, np.zeros(3), desired, admissible=lambda o: o != ranked[0])
    assert second.groups == ranked[1]


def test_verifier_catches_a_slipping_finger(setup, small_plans):
    plan = small_plans["stratified"]
    q = plan.joints.q.copy()
    n = len(q) // 3
    q[n:, 0] += 1e-5  # finger 1's yaw drifts from one sample on
    bad = type(plan.joints)(plan.joints.t, q, 0.0, 0.0, 1.0)
    rep = verify_plan(setup, plan.trajectory, bad, plan.task.goal_rotation, plan.task.goal_position, plan.limits)
    assert not rep.ok
    assert any("finger 1 slips" in f for f in rep.failures)
    with pytest.raises(VerificationError):
        rep.raise_if_failed()


def test_verifier_catches_a_quadrant_a_joint_limit_and_a_singular_finger(setup, small_plans):
    # One sample each: finger 1 reaching into finger 2's quadrant, finger 2's first joint
    # past its upper limit, finger 3 stretched straight (a singular Jacobian).
    plan = small_plans["stratified"]
    hand, n = setup.hand, len(plan.joints.q) // 2
    clean = verify_plan(
        setup, plan.trajectory, plan.joints, plan.task.goal_rotation, plan.task.goal_position, plan.limits
    )
    assert clean.quadrant_violations == 0 and clean.min_joint_margin > 0 and clean.min_sigma > 1e-3
    across = hand.inverse_kinematics(1, np.array([0.7, -0.05, 0.0])).q
    edits = [
        ([0, 1, 2], across, "finger 1 leaves its quadrant"),
        ([3], hand.model.upperPositionLimit[3] + 0.01, "beyond its limits"),
        ([8], 0.0, "sigma_min"),
    ]
    for columns, value, message in edits:
        q = plan.joints.q.copy()
        q[n, columns] = value
        bad = type(plan.joints)(plan.joints.t, q, 0.0, 0.0, 1.0)
        rep = verify_plan(setup, plan.trajectory, bad, plan.task.goal_rotation, plan.task.goal_position, plan.limits)
        assert any(message in f for f in rep.failures), (message, rep.failures)
    assert rep.min_sigma < 1e-3


def test_verifier_catches_a_wrong_goal(setup, small_plans):
    plan = small_plans["semi"]
    rep = verify_plan(setup, plan.trajectory, plan.joints, np.eye(3), plan.task.goal_position, plan.limits)
    assert any("final pose" in f for f in rep.failures)


def test_exports_round_trip(tmp_path, small_plans):
    plan = small_plans["decomposed"]
    js = export_plan(plan, tmp_path / "plan.json")
    data = json.loads(js.read_text())
    assert data["report"]["failures"] == []
    np.testing.assert_allclose(data["samples"]["q"], plan.joints.q)
    npz = np.load(export_plan(plan, tmp_path / "plan.npz"))
    np.testing.assert_array_equal(npz["q"], plan.joints.q)
    assert list(npz["stratum"]) == list(plan.trajectory.label)
    rows = (export_plan(plan, tmp_path / "plan.csv")).read_text().splitlines()
    assert len(rows) == len(plan.trajectory) + 1
    last = rows[-1].split(",")
    nq = plan.joints.q.shape[1]
    np.testing.assert_allclose([float(v) for v in last[11 : 11 + nq]], plan.joints.q[-1], atol=0)
    np.testing.assert_allclose([float(v) for v in last[11 + nq : 11 + 2 * nq]], plan.joints.qd[-1], atol=0)
    with pytest.raises(InvalidInputError, match="unknown export format"):
        export_plan(plan, tmp_path / "plan.xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.csv", "plan.json", "plan.npz"]


def test_bad_tasks_are_refused(setup):
    with pytest.raises(DomainError, match="axis must be nonzero"):
        rotation_task([0, 0, 0], 0.3)
    with pytest.raises(NonFiniteError):
        rotation_task([1, 0, 0], float("nan"))
    with pytest.raises(NonFiniteError):
        rotation_task([np.inf, 0, 0], 0.3)
    with pytest.raises(DomainError, match="rotation matrix"):
        rotation_task([1, 0, 0], 0.3, rotation0=np.diag([1.0, 1.0, -1.0]))
    # Poses the hand cannot hold: the object over finger 1's base, or turned so far that
    # finger 2's contact is out at its base.
    with pytest.raises(GraspUnreachableError, match="finger 1 at the start") as info:
        STRATIFIED.plan(rotation_task([0, 0, 1], 0.1, position=[0.9, 0.9, 0]), setup, FAST)
    assert "m from the finger's base" in info.value.reason
    turned = pin.exp3(np.radians(100.0) * np.ones(3) / np.sqrt(3))
    with pytest.raises(GraspUnreachableError, match="finger 2 at the start"):
        DECOMPOSED.plan(rotation_task([0, 0, 1], 0.1, rotation0=turned), setup, FAST)
    with pytest.raises(InvalidInputError, match="contacts must be a ContactRule"):
        PlannerSettings(contacts="selected")  # type: ignore[arg-type]  # names are parsed at the edges
    with pytest.raises(InvalidInputError, match="relocation path"):
        SemiStratifiedOptions(relocation="teleport")  # type: ignore[arg-type]


@pytest.mark.slow
@pytest.mark.parametrize("fn", PLANNERS, ids=[fn.name for fn in PLANNERS])
def test_thirty_degrees_about_111(setup, fn):
    plan = fn.plan(rotation_task([1, 1, 1], np.radians(30.0)), setup)
    assert plan.report.ok and plan.report.max_contact_slip <= 1e-9
    assert plan.report.final_rotation_error <= 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("fn", PLANNERS, ids=[fn.name for fn in PLANNERS])
def test_sixty_degrees_about_111_fails_with_a_named_error_under_the_thesis_rule(setup, fn):
    # With the thesis contact rule and elbow-down fingers, finger 3's last link (a 0.02 m
    # capsule) meets the egg at the diagonal contact from about 56 degrees on (its coal
    # distance less the tessellation's 1.5 x 0.3 mm inset, as every link check reads
    # it): the planners stop there, naming finger and subsegment, instead of returning a
    # plan.
    # Algorithm 8 holds its contacts through larger steps, so its subsegments are numbered
    # differently; it too stops at finger 3's last link.
    where = r"subsegment \d+" if fn is SEMI else "subsegment 2[7-9]"
    with pytest.raises(GraspUnreachableError, match=f"finger 3 at the end of {where}") as info:
        fn.plan(rotation_task([1, 1, 1], np.radians(60.0)), setup, PlannerSettings(contacts=ThesisContacts()))
    assert info.value.finger == 3 and "link f3_link2_0" in info.value.reason


@pytest.mark.slow
def test_sixty_degrees_about_111_verifies_with_the_default_rule(setup):
    # The auto rule keeps the thesis contacts while they hold and selects where finger 3's
    # link would meet the egg (measured: all three planners verify, 17-22 s each).
    plan = SEMI.plan(rotation_task([1, 1, 1], np.radians(60.0)), setup)
    assert plan.report.ok and plan.report.final_rotation_error <= 1e-12
    chosen = [rule for subsegment in plan.extra["contacts_by"] for rule in subsegment]
    assert chosen[:4] == ["thesis"] * 4 and "selected" in chosen


# -- the task API ----------------------------------------------------------------------------
def test_pose_task_moves_and_turns_the_object(setup):
    goal_r = pin.exp3(np.array([0.0, 0.0, np.radians(3.0)]))
    task = pose_task(goal_r, [0.01, -0.01, 0.02])
    assert task.translation_length == pytest.approx(np.sqrt(6) * 0.01)
    for fn in (STRATIFIED, DECOMPOSED):
        plan = fn.plan(task, setup, FAST)
        assert plan.report.ok and plan.report.final_position_error <= 1e-12
        np.testing.assert_allclose(plan.trajectory.position[-1], [0.01, -0.01, 0.02], atol=1e-12)
        assert plan.subsegments == 2  # 0.0245 m in steps of at most 0.02 m


def test_regrasp_ends_at_the_given_contacts(setup):
    goal = pin.exp3(np.radians(2.0) * np.ones(3) / np.sqrt(3))
    contacts = thesis_contacts(setup, goal, np.zeros(3), 1).fitted[:, :2].copy()
    contacts[0] += [0.05, 0.08]  # finger 1 ends higher and further round
    task = rotation_task([1, 1, 1], np.radians(2.0), final_contacts=contacts)
    plan = SEMI.plan(task, setup, FAST)
    got = plan.fitted_coordinates(1)[-1]
    np.testing.assert_allclose(got[:2], contacts[0], atol=1e-9)
    assert abs(got[2]) < 1e-9


def test_bad_contacts_and_paths_are_refused(setup):
    with pytest.raises(DomainError, match="finger 2 is off the surface"):
        rotation_task([0, 0, 1], 0.1, final_contacts=[[0, 0.8, 0], [0, -0.8, 0.01], [0, 2.4, 0], [0, -2.4, 0]])
    swapped = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted[[1, 0, 2, 3], :2]
    with pytest.raises(DomainError, match=r"final contact of finger 1 .* is outside its quadrant"):
        DECOMPOSED.plan(regrasp_task(swapped), setup, FAST)
    at_pole = [[1.5705, 0.8], [0, -0.8], [0, 2.4], [0, -2.4]]
    with pytest.raises(DomainError, match="final contact of finger 1"):
        STRATIFIED.plan(rotation_task([0, 0, 1], 0.01, final_contacts=at_pole), setup, FAST)
    with pytest.raises(DomainError, match="jumps"):
        path_task(lambda s: np.eye(3) if s < 0.5 else pin.exp3(np.array([0, 0, 1.0])), lambda s: np.zeros(3))

    def through_the_egg(surface, a_uv, b_uv, params):
        a = surface.fitted_to_point([a_uv[0], a_uv[1], 0.0])
        b = surface.fitted_to_point([b_uv[0], b_uv[1], 0.0])
        return [("relocate", 0.5, lambda s: a + s * (b - a) - 0.3 * np.sin(np.pi * s) * a)]

    with pytest.raises(PathError, match=r"finger \d's path in subsegment 1") as info:
        planner = DecomposedPlanner(DecomposedOptions(relocation=through_the_egg))
        planner.plan(rotation_task([0, 0, 1], np.radians(2.0)), setup, replace(FAST, contacts=ThesisContacts()))
    assert "comes within" in info.value.reason


def test_prescribed_object_path_is_followed_by_the_decomposed_planner(setup):
    # A wobble: turn about z while tilting about x and back.
    def rot(s):
        return pin.exp3(np.array([0.03 * np.sin(np.pi * s), 0.0, 0.06 * s]))

    task = path_task(rot, lambda s: np.zeros(3))
    plan = DECOMPOSED.plan(task, setup, FAST)
    traj = plan.trajectory
    assert plan.report.ok
    for n in np.flatnonzero([traj.phases[k].kind == "object" for k in traj.phase])[::5]:
        # The sample lies on the prescribed path: some s reproduces it.
        s_grid = np.linspace(0, 1, 2001)
        best = min(np.linalg.norm(pin.log3(traj.rotation[n] @ rot(s).T)) for s in s_grid)
        assert best < 1e-4


def test_straight_relocations(setup):
    task = rotation_task([1, 1, 1], np.radians(2.0))
    plan = SemiStratifiedPlanner(SemiStratifiedOptions(relocation=Straight())).plan(
        task, setup, PlannerSettings(dt=0.05)
    )
    assert plan.report.ok
    assert plan.phase_counts()["relocate"] == 4


@pytest.mark.slow
def test_full_turn_about_z(setup):
    # About z the contacts stay on the egg's equator: a full turn (and more) works.
    settings = PlannerSettings(max_step=np.radians(10.0), dt=0.05)
    plan = DECOMPOSED.plan(rotation_task([0, 0, 1], np.radians(370.0)), setup, settings)
    assert plan.report.ok and plan.subsegments == 37
    assert plan.report.final_rotation_error <= 1e-12


def _inside_egg(point_object_frame):
    """Closed form of eq. (4.1): is the point inside the egg (radial slack > 0)?"""
    x, y, z = point_object_frame
    if abs(z) >= 1.5:
        return False
    u = np.arcsin(z / 1.5)
    return (1 + u / np.pi) * np.cos(u) > np.hypot(x, y)


def test_full_turns_about_111_at_the_palm_origin_are_refused(setup):
    # Half way round (1, 1, 1) the egg, centred at the palm origin, holds finger 1's base:
    # no joint angles keep that finger's links out of it, whatever the contacts.
    half = pin.exp3(np.pi * np.ones(3) / np.sqrt(3))
    base = setup.hand.finger(1).base.translation
    assert _inside_egg(half.T @ base)
    with pytest.raises(GraspUnreachableError, match="finger 1 at the end of subsegment") as info:
        DECOMPOSED.plan(rotation_task([1, 1, 1], 2 * np.pi), setup, PlannerSettings(contacts=SelectedContacts()))
    assert "from the finger's base" in info.value.reason
    # Raised 0.7 above the palm every base stays outside the egg all the way round.
    for k in range(0, 360, 5):
        r = pin.exp3(np.radians(k) * np.ones(3) / np.sqrt(3))
        for f in setup.hand.fingers:
            assert not _inside_egg(r.T @ (f.base.translation - [0, 0, 0.7]))


@pytest.mark.slow
def test_a_third_of_a_turn_about_111_with_the_egg_raised():
    # Rubber fingertips (mu 0.8): with 0.5 the contacts that the fingers reach on the
    # raised, tilted egg lie below its centre past about 40 degrees, where a grasp only
    # supports the egg and is not in force closure. (A third of a turn keeps CI short;
    # examples/egg_full_turns.py runs whole turns.)
    from fingerplan.model.stability import StabilitySpec

    setup = ManipulationSetup(stability=StabilitySpec(mu=0.8))
    settings = PlannerSettings(contacts=SelectedContacts(), dt=0.05)
    task = rotation_task([1, 1, 1], np.radians(120.0), position=[0, 0, 0.7])
    plan = SEMI.plan(task, setup, settings)
    rep = plan.report
    assert rep.ok and rep.max_contact_slip <= 1e-9 and rep.min_fingertip_distance >= -1e-9
    assert rep.final_rotation_error <= 1e-12 and rep.final_position_error <= 1e-12
    three = [s for s in rep.stability if len(s.fingers) == 3]
    assert len(three) >= 4 * 60 and all(s.holds for s in three)
    # Physical: force closure, forces within 5 x the weight, torques and speeds within limits.
    assert rep.min_stability_margin >= 1.0 and rep.max_contact_force <= 5 * 9.81 * (1 + 1e-6)
    assert rep.max_torque_ratio <= 1.0 and rep.motion.max_speed_ratio <= 1.0
    assert rep.motion.max_acceleration_ratio <= 1.0 and rep.motion.max_boundary_speed == 0.0


@pytest.mark.slow
def test_algorithm_7_chooses_contacts_that_clear_its_axis_by_axis_path():
    # A random task of benchmarks/fuzz_tasks.py (seed 1, task 12): Algorithm 7 turns the
    # raised egg about x, then y, then z in each subsegment, off the straight path between
    # the subsegment ends; contacts checked only at those ends let finger 2's last link
    # into the egg (-2.4 mm) half-way through an x flow. Checked along the flows, they do not.
    from fingerplan.model.stability import StabilitySpec

    setup = ManipulationSetup(stability=StabilitySpec(mu=1.0))
    task = rotation_task([-0.0983, 0.0955, 0.0356], np.radians(26.27), position=[0, 0, 0.7])
    plan = STRATIFIED.plan(task, setup, PlannerSettings(contacts=SelectedContacts(), dt=0.05))
    assert plan.report.ok and plan.report.min_link_object > 0.0


def test_axis_flow_lookahead_lies_on_the_object_flows_path(setup):
    # The lookahead of Algorithms 7 and 8 names poses on the path their object flows take
    # (translate, then turn about x, y, z): each is a pose the phases pass through, and the
    # subsegment's end is looked at even when it is the task's end (a short last step).
    from fingerplan.manipulation.fitted_flows import stratified_phases
    from fingerplan.manipulation.pipeline import lookahead
    from fingerplan.manipulation.state import GraspState

    task = pose_task(pin.exp3(np.radians(7.0) * np.array([0.6, -0.48, 0.64])), [0.02, -0.01, 0.03])
    settings = PlannerSettings(max_step=np.radians(2.0)).resolve(setup.length_scale)
    contacts = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    for frac in (0.0, 0.95):
        end = min(frac + task.fractions(settings.max_step, settings.max_translation)[1], 1.0)
        state = GraspState(task.rotation_at(frac), task.position_at(frac), contacts)
        phases, _ = stratified_phases(setup, state, task.rotation_at(end), task.position_at(end), contacts, settings, 1)
        on_path = [(ph.rotation(s), ph.position(s)) for ph in phases for s in np.linspace(0.0, 1.0, 201)]
        poses = lookahead(task, settings, frac, axis_flows=True)
        assert len(poses) == 7  # after the translation, x and y flows half-way and at their ends, middle, end
        for r, p in poses[:5]:
            assert min(np.linalg.norm(pin.log3(r @ r1.T)) + np.linalg.norm(p - p1) for r1, p1 in on_path) < 1e-9
        np.testing.assert_allclose(poses[-1][0], task.rotation_at(end), atol=1e-12)
    assert lookahead(task, settings, 1.0, axis_flows=True) == []


@pytest.mark.slow
def test_algorithm_8_chooses_contacts_that_clear_its_axis_by_axis_path():
    # A random task of benchmarks/fuzz_tasks.py (seed 1, task 2): Algorithm 8's object
    # flows turn the raised egg about x, y, z too; contacts checked only on the straight
    # path left finger 3's second link 1.9 mm from the egg one degree into the next step,
    # and the planner stopped (GraspUnreachableError). Checked along the flows, it plans.
    from fingerplan.model.stability import StabilitySpec

    setup = ManipulationSetup(stability=StabilitySpec(mu=1.0))
    task = rotation_task([0.9054, 0.4464, -0.5370], np.radians(55.01), position=[0, 0, 0.7])
    plan = SEMI.plan(task, setup, PlannerSettings(contacts=SelectedContacts(), dt=0.05))
    assert plan.report.ok and plan.report.min_link_object > 0.0


def test_target_pose_and_target_contacts(setup):
    from fingerplan.manipulation.contact_selection import select_contacts

    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    goal_r = pin.exp3(np.radians(12.0) * axis)
    goal_p = np.array([0.02, -0.03, 0.05])
    target = select_contacts(setup, goal_r, goal_p).fitted[:, :2] + [[0.05, 0.05], [0, 0], [-0.04, 0.03], [0, 0]]
    task = pose_task(goal_r, goal_p, final_contacts=target)
    plan = DECOMPOSED.plan(task, setup, PlannerSettings(contacts=SelectedContacts(), dt=0.05))
    assert plan.report.ok and plan.report.final_rotation_error <= 1e-12 and plan.report.final_position_error <= 1e-12
    for finger in range(1, 5):
        np.testing.assert_allclose(plan.fitted_coordinates(finger)[-1, :2], target[finger - 1], atol=1e-9)
    assert all(s.holds for s in plan.report.stability)


# -- contact selection -----------------------------------------------------------------------
def test_selected_contacts_are_the_thesis_ones_when_those_are_good(setup):
    from fingerplan.manipulation.contact_selection import select_contacts

    chosen = select_contacts(setup, np.eye(3), np.zeros(3))
    np.testing.assert_allclose(chosen.fitted, thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted, atol=1e-12)


def test_selected_contacts_where_the_thesis_rule_fails(setup):
    from fingerplan.manipulation.contact_selection import select_contacts
    from fingerplan.manipulation.holding import grasp_check
    from fingerplan.model.stability import ContactForceQP

    r = pin.exp3(np.radians(60.0) * np.ones(3) / np.sqrt(3))
    with pytest.raises(GraspUnreachableError, match="finger 3"):
        thesis_contacts(setup, r, np.zeros(3), 1)
    grasp = select_contacts(setup, r, np.zeros(3))
    pose = pin.SE3(r, np.zeros(3))
    rep = setup.model.clearances(grasp.q, pose)
    assert rep.min_link_object >= 0.005 and rep.min_link_link > 0.0
    tips = setup.hand.fingertip_positions(grasp.q)
    np.testing.assert_allclose(tips, grasp.points, atol=1e-12)
    assert [setup.hand.quadrant_of(p) for p in tips] == [1, 2, 3, 4]
    assert np.all(np.abs(rep.fingertip) < 1e-12)
    # Every three-finger grasp holds the weight within the force bound (the least-effort
    # QP, independent of the selection's LP), and resists the disturbance (margin >= 1).
    spec = setup.stability
    qp = ContactForceQP(3, spec.mu, spec.facets)
    points, normals, _ = setup.obj.contact_frames(grasp.fitted[:, :2], pose)
    for drop in range(4):
        keep = [i for i in range(4) if i != drop]
        sol = qp.solve(points[keep], normals[keep], spec.weight(), max_force=spec.max_force)
        assert sol.feasible and np.max(np.linalg.norm(sol.forces, axis=1)) <= spec.max_force * (1 + 1e-6)
        check = grasp_check(setup, pose, grasp.fitted[keep], q=grasp.q, fingers=[i + 1 for i in keep])
        assert check.holds and check.margin >= 1.0


def test_a_grasp_that_does_not_hold_says_the_friction_it_needs():
    from dataclasses import replace as changed

    from fingerplan.manipulation.holding import grasp_holds, why_not_held
    from fingerplan.manipulation.physical import PhysicalSettings

    slippery = PhysicalSettings(mu=0.1).setup()
    grasp = thesis_contacts(slippery, np.eye(3), np.zeros(3), 0)
    three, fingers = grasp.fitted[:3], [1, 2, 3]
    text = why_not_held(slippery, pin.SE3.Identity(), three, grasp.q, fingers)
    needed = float(text.split("hold from mu ")[1].split(" ")[0])
    assert ("of the 1 needed" in text or "cannot hold the weight" in text) and 0.1 < needed < 2.0

    def holds(mu):
        spec = changed(slippery.stability, mu=mu)
        return grasp_holds(slippery, np.eye(3), np.zeros(3), three, spec, grasp.q, fingers)

    # The bisection's answer, checked by the decision itself on both sides of it.
    assert holds(needed) and not holds(needed - 0.01)
    assert why_not_held(PhysicalSettings(mu=needed + 0.05).setup(), pin.SE3.Identity(), three, grasp.q) == "it holds"


def test_the_auto_rule_is_the_thesis_rule_where_that_one_is_good(setup):
    from fingerplan.manipulation.contact_rules import AUTO_CONTACTS, ThesisContacts

    assert PlannerSettings().contacts is AUTO_CONTACTS
    task = rotation_task([1, 1, 1], np.radians(4.0))
    thesis = SEMI.plan(task, setup, PlannerSettings(contacts=ThesisContacts(), dt=0.05))
    auto = SEMI.plan(task, setup, PlannerSettings(dt=0.05))
    np.testing.assert_array_equal(auto.joints.q, thesis.joints.q)
    assert auto.extra["contacts_by"] == [["thesis"] * 4] * (auto.subsegments + 1)
    assert thesis.extra["contacts_by"] == auto.extra["contacts_by"]


@pytest.mark.slow
def test_the_auto_rule_selects_where_the_thesis_rule_fails(setup):
    # The egg raised 0.3 and turned 25 degrees about an oblique axis: the thesis contacts
    # (in the palm plane, low on the egg) leave no stable three-finger grasp at
    # subsegment 6; the auto rule keeps the thesis contacts where they pass selection's
    # checks and selects the others, and the plan verifies.
    from fingerplan.manipulation.contact_rules import ThesisContacts

    task = rotation_task([1.0, -0.5, 0.3], np.radians(25.0), position=[0.0, 0.0, 0.3])
    with pytest.raises(GraspUnreachableError, match="subsegment 6"):
        DECOMPOSED.plan(task, setup, PlannerSettings(contacts=ThesisContacts()))
    plan = DECOMPOSED.plan(task, setup, PlannerSettings())
    assert plan.report.ok and all(s.holds for s in plan.report.stability)
    chosen = plan.extra["contacts_by"]
    assert len(chosen) == plan.subsegments + 1
    # The thesis contacts hold at the start, as the thesis rule's own; by subsegment 6 some
    # finger's contact is selected.
    assert chosen[0] == ["thesis"] * 4 and "selected" in chosen[6]
    first = thesis_contacts(setup, np.eye(3), [0.0, 0.0, 0.3], 0)
    for finger in range(1, 5):
        np.testing.assert_allclose(plan.fitted_coordinates(finger)[0, :2], first.fitted[finger - 1, :2], atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("fn", PLANNERS, ids=[fn.name for fn in PLANNERS])
def test_sixty_degrees_about_111_with_selected_contacts(setup, fn):
    # The thesis rule stops at 58 degrees (finger 3's link); selected contacts, checked
    # through the next subsegment, with a relocation order that keeps every grasp stable,
    # take the egg to 60 with all three planners.
    settings = PlannerSettings(contacts=SelectedContacts())
    plan = fn.plan(rotation_task([1, 1, 1], np.radians(60.0)), setup, settings)
    assert plan.report.ok and plan.report.max_contact_slip <= 1e-9
    assert plan.report.final_rotation_error <= 1e-12
    assert all(s.holds for s in plan.report.stability)


@pytest.mark.parametrize("fn", PLANNERS, ids=[fn.name for fn in PLANNERS])
def test_regrasp_with_the_object_held_still(setup, fn):
    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted[:, :2]
    goal = start + np.array([[0.06, 0.05], [-0.05, -0.04], [0.04, -0.05], [-0.06, 0.05]])
    plan = fn.plan(regrasp_task(goal), setup, FAST)
    assert plan.report.ok and plan.subsegments == 1
    np.testing.assert_allclose(plan.trajectory.rotation, np.broadcast_to(np.eye(3), plan.trajectory.rotation.shape))
    for finger in range(1, 5):
        np.testing.assert_allclose(plan.fitted_coordinates(finger)[-1, :2], goal[finger - 1], atol=1e-9)
    assert plan.phase_counts()["lift"] == 4
    with pytest.raises(DomainError, match="needs final contacts"):
        regrasp_task(None)


@pytest.mark.parametrize("fn", [SEMI, DECOMPOSED], ids=["semi", "decomposed"])
def test_a_regrasp_that_keeps_a_finger_moves_only_the_others(setup, fn):
    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted[:, :2]
    goal = start + np.array([[0.06, 0.05], [-0.05, -0.04], [0.04, -0.05], [-0.06, 0.05]])
    plan = fn.plan(regrasp_task(goal, keep=[2]), setup, FAST)
    assert plan.report.ok and plan.task.keep == (2,)
    kept = plan.fitted_coordinates(2)  # finger 2 holds its start contact at every sample
    np.testing.assert_allclose(kept[:, :2], np.broadcast_to(start[1], kept[:, :2].shape), atol=1e-9)
    assert np.max(np.abs(kept[:, 2])) < 1e-9
    for finger in (1, 3, 4):
        np.testing.assert_allclose(plan.fitted_coordinates(finger)[-1, :2], goal[finger - 1], atol=1e-9)
    assert plan.phase_counts()["lift"] == 3
    assert sorted(p.finger for p in plan.phases if p.finger is not None and p.kind.value == "lift") == [1, 3, 4]


def test_regrasp_contacts_keep_the_fingers_named_and_move_the_others_by_the_shift(setup):
    from fingerplan.manipulation.contact_selection import regrasp_contacts

    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0)
    moved = regrasp_contacts(setup, np.eye(3), np.zeros(3), start.fitted, shift=0.2)
    assert moved.staying == ()  # the thesis hand can let go of any finger: every one moves
    new = regrasp_contacts(setup, np.eye(3), np.zeros(3), start.fitted, shift=0.2, keep=[3])
    assert new.staying == (3,)
    np.testing.assert_allclose(new.fitted[2, :2], start.fitted[2, :2], atol=1e-12)
    for f in (0, 1, 3):
        assert np.linalg.norm(new.points[f] - start.points[f]) >= 0.2 - 1e-9
    with pytest.raises(DomainError, match=r"keep must name distinct fingers 1 to 4, got \[5, 0\]"):
        regrasp_contacts(setup, np.eye(3), np.zeros(3), start.fitted, keep=[5, 0])
    with pytest.raises(DomainError, match="keep names every finger"):
        regrasp_contacts(setup, np.eye(3), np.zeros(3), start.fitted, keep=[1, 2, 3, 4])


def test_a_regrasp_keeping_fingers_is_checked_and_the_stratified_planner_refuses_it(setup):
    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted[:, :2]
    for bad in ([0], [2, 2], [1.5], [True], ["2"], 3):
        with pytest.raises(DomainError, match="keep must"):
            regrasp_task(start, keep=bad)
    with pytest.raises(InvalidInputError, match=r"does not plan a regrasp that keeps fingers \[3\]"):
        STRATIFIED.plan(regrasp_task(start, keep=[3]), setup, FAST)
    with pytest.raises(DomainError, match=r"keep must name distinct fingers 1 to 4, got \[5\]"):
        SEMI.plan(regrasp_task(start, keep=[5]), setup, FAST)
    with pytest.raises(DomainError, match="keep must"):  # a plan file's task, rebuilt, is checked the same way
        replace(regrasp_task(start), keep=(0,))
    assert regrasp_task(start, keep=[4, 1]).to_dict()["keep"] == [1, 4]


def test_stable_relocation_order(setup):
    from fingerplan.manipulation.holding import grasp_holds, stable_relocation_order
    from fingerplan.model.stability import StabilitySpec

    c = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    assert stable_relocation_order(setup, np.eye(3), np.zeros(3), c, c, 1) == (1, 2, 3, 4)
    # Gravity sideways and new contacts far round: relocating 1, 2, 3, 4 in turn drops the
    # egg on the way, another order holds it at every step (checked grasp by grasp).
    side = StabilitySpec(mu=0.5, gravity=(7.2, 6.0, 2.88), max_force=np.inf, require_closure=False)
    new = c.copy()
    new[:, :2] += [[-0.27, -0.27], [-0.095, -0.18], [-0.41, 0.05], [-0.2, 0.1]]
    order = stable_relocation_order(setup, np.eye(3), np.zeros(3), c, new, 1, stability=side)
    assert order != (1, 2, 3, 4) and sorted(order) == [1, 2, 3, 4]

    def every_grasp_holds(order):
        state = c[:, :2].copy()
        for f in order:
            held = [g - 1 for g in range(1, 5) if g != f]
            if not grasp_holds(setup, np.eye(3), np.zeros(3), state[held], side):
                return False
            state[f - 1] = new[f - 1, :2]
        return grasp_holds(setup, np.eye(3), np.zeros(3), state, side)

    assert every_grasp_holds(order) and not every_grasp_holds((1, 2, 3, 4))
    # Upside down (gravity along +z) with friction below the equator normal's tilt
    # (1/pi)/1.5, no equator grasp can pull the egg down: no order works.
    spec = StabilitySpec(mu=0.1, gravity=(0.0, 0.0, 9.81), require_closure=False)
    assert grasp_holds(setup, np.eye(3), np.zeros(3), c[:3])
    assert not grasp_holds(setup, np.eye(3), np.zeros(3), c[:3], spec)
    with pytest.raises(GraspUnreachableError, match="no order of relocating"):
        stable_relocation_order(setup, np.eye(3), np.zeros(3), c, c, 1, stability=spec)


def test_relocation_orders_of_the_fingers_that_move_and_their_link_check(setup):
    from fingerplan.manipulation.holding import stable_relocation_order

    c = thesis_contacts(setup, np.eye(3), np.zeros(3), 0).fitted
    at = (setup, np.eye(3), np.zeros(3), c, c, 1)
    # Only the fingers that relocate are ordered; the others keep their contacts.
    assert stable_relocation_order(*at, fingers=(3, 1)) == (3, 1)
    assert stable_relocation_order(*at, orders=[(1, 2, 3, 4)], fingers=(2, 4)) == (2, 4)
    with pytest.raises(GraspUnreachableError):  # an order that leaves out a finger that moves
        stable_relocation_order(*at, orders=[(1, 2, 3)])
    # The link check passes orders or not: the first that holds and passes it is taken.
    seen = []

    def not_finger_1_first(order):
        seen.append(order)
        return order[0] != 1

    order = stable_relocation_order(*at, clear=not_finger_1_first)
    assert order[0] != 1 and seen[-1] == order and all(o[0] == 1 for o in seen[:-1])
    with pytest.raises(GraspUnreachableError, match="keeps the fingers' links clear of each other"):
        stable_relocation_order(*at, clear=lambda order: False)


@pytest.mark.parametrize(("gravity", "failing"), [((7.2, 6.0, 2.88), 1), ((9.81, 0.0, 0.0), 2)])
def test_a_finger_that_keeps_its_contact_needs_no_grasp_without_it(gravity, failing):
    # Contact selection's check of a combination: the three-finger grasps without each
    # finger that relocates must hold; one without a finger that keeps its contact need not,
    # and at the start, with fingers allowed to keep their contacts, one may fail if the
    # full grasp holds. The thesis grasp with gravity sideways at mu 0.3: ``failing`` of its
    # four three-finger grasps drop the egg (checked first, grasp by grasp), the full one holds.
    from fingerplan.manipulation.contact_selection import _Search
    from fingerplan.manipulation.grasp_request import GraspRequest
    from fingerplan.manipulation.holding import grasp_holds
    from fingerplan.model.stability import StabilitySpec

    sideways = ManipulationSetup(stability=StabilitySpec(mu=0.3, gravity=gravity, require_closure=False))
    grasp = thesis_contacts(sideways, np.eye(3), np.zeros(3), 0)
    fitted, q = grasp.fitted, grasp.q
    without = {  # finger left out -> whether the other three hold
        leave: grasp_holds(sideways, np.eye(3), np.zeros(3), fitted[[f - 1 for f in range(1, 5) if f != leave]],
                           None, q, [f for f in range(1, 5) if f != leave])
        for leave in range(1, 5)
    }  # fmt: skip
    assert sum(not h for h in without.values()) == failing
    assert grasp_holds(sideways, np.eye(3), np.zeros(3), fitted, None, q)
    request = GraspRequest(rotation=np.eye(3), position=np.zeros(3))
    for stays, spare in ((False, 0), (True, 1)):
        search = _Search(sideways, request, SelectedContacts(), stays=stays)
        n = len(search.uv)
        search.uv = np.vstack([search.uv, fitted[:, :2]])
        ks = [n, n + 1, n + 2, n + 3]
        weak = search._weak_subset(ks, q, {}, [1, 2, 3, 4])
        assert (weak is None) == (failing <= spare)
        if weak is not None:  # it names a grasp that drops the egg
            assert not without[({1, 2, 3, 4} - set(weak)).pop()]
        # with the fingers whose grasps drop the egg keeping their contacts, nothing is needed of them
        assert search._weak_subset(ks, q, {}, [f for f, h in without.items() if h]) is None


# -- the Jacobian transform against the thesis finger's closed form ---------------------------
def test_jacobian_transform_agrees_with_the_closed_form(setup, small_plans):
    from fingerplan.model.thesis_finger import thesis_finger_ik_path

    hand = setup.hand
    for name, plan in small_plans.items():
        targets = plan.trajectory.tips_palm()
        q = plan.joints.q
        for f in hand.fingers:
            cols = list(f.q_indices)
            closed = thesis_finger_ik_path(f.base, targets[:, f.index - 1], q[0, cols])
            assert np.max(np.abs(q[:, cols] - closed)) < 1e-10, name
        # The joints reach their targets to round-off at every sample: no drift.
        tips = np.array([hand.fingertip_positions(qn) for qn in q])
        assert np.max(np.linalg.norm(tips - targets, axis=2)) <= 1e-12
        assert plan.joints.residual <= 1e-12 and plan.report.max_contact_slip <= 1e-12


def test_plain_python_errors_of_bad_input_are_named_errors():
    from fingerplan.errors import FingerplanError
    from fingerplan.manipulation.planners import PLANNERS, get_planner, plan

    with pytest.raises(InvalidInputError, match="unknown planner 'bogus'"):
        get_planner("bogus")
    assert "bogus" not in PLANNERS
    with pytest.raises(InvalidInputError, match="planner must be a name"):
        plan(rotation_task([0, 0, 1], 0.1), None, object())  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="task must be an ObjectTask"):
        DECOMPOSED.plan(None, ManipulationSetup())
    with pytest.raises(InvalidInputError, match="settings must be PlannerSettings"):
        SEMI.plan(rotation_task([0, 0, 1], 0.1), None, {"dt": 0.1})
    with pytest.raises(FingerplanError, match="final contacts must be numbers"):
        regrasp_task([["a", "b"]] * 4)


def test_tasks_too_large_are_refused_before_any_work(monkeypatch):
    # Before any work: the contact rule (the first thing a planner runs) is never reached.
    import fingerplan.manipulation.pipeline as pipeline
    import fingerplan.manipulation.stratified_planner as alg7

    def no_work(*args, **kwargs):
        raise AssertionError("planning started")

    monkeypatch.setattr(pipeline, "initial_state", no_work)  # Algorithms 8 and 9 start in pipeline.backed_up
    monkeypatch.setattr(alg7, "initial_state", no_work)
    cases = [
        (rotation_task([1, 1, 1], 1e9), None, "subsegments of at most 2 deg; the limit is 100,000"),
        (rotation_task([1, 1, 1], 1e308), None, "about inf subsegments"),
        (rotation_task([1, 1, 1], 0.5), PlannerSettings(dt=1e-6), "at least 30,000,000 samples"),
        (rotation_task([1, 1, 1], 0.5), PlannerSettings(max_step=1e-9), "PlannerSettings.max_subsegments"),
    ]
    for task, settings, message in cases:
        with pytest.raises(DomainError, match=message):
            DECOMPOSED.plan(task, None, settings)
    # The limit is a setting: lowered, a small task is refused too.
    with pytest.raises(DomainError, match="max_samples"):
        STRATIFIED.plan(rotation_task([0, 0, 1], 0.02), None, PlannerSettings(dt=1e-4, max_samples=100))
    # Too sparse a sampling is refused when the settings are made (scipy failed on dt = 1e300).
    with pytest.raises(InvalidInputError, match="dt must be at most 1"):
        PlannerSettings(dt=1e300)


def test_a_time_budget_ends_the_search_with_a_named_error():
    import time

    from fingerplan.errors import PlanningTimeoutError

    started = time.perf_counter()
    with pytest.raises(PlanningTimeoutError, match=r"time budget of 0\.5 s is spent (at|while \w+ \()") as info:
        DECOMPOSED.plan(rotation_task([1, 1, 1], np.radians(30.0)), None, None, PlanningContext(time_budget=0.5))
    # It stops where it is (how far it got depends on the machine's speed), and says so.
    assert time.perf_counter() - started < 10.0  # the whole plan takes 10-25 s here: it did not run to the end
    n = info.value.subsegment
    assert info.value.budget == 0.5 and re.search(rf"(at subsegment {n}\b|\({n} subsegments\))", str(info.value))


def test_plans_report_their_progress(setup):
    seen = []
    plan = DECOMPOSED.plan(
        rotation_task([1, 1, 1], np.radians(6.0)), setup, None, PlanningContext(None, lambda *a: seen.append(a))
    )
    # 6 degrees in steps of at most 2: three subsegment ends, each followed by the sampling
    # and the joints of its phases as they are planned; then the verification to its last sample.
    ends = [x for x in seen if x[0] == "subsegments"]
    assert ends == [("subsegments", 1, 3), ("subsegments", 2, 3), ("subsegments", 3, 3)]
    assert {"sampling", "transform", "verifying"} <= {x[0] for x in seen}
    first_verifying = next(k for k, x in enumerate(seen) if x[0] == "verifying")
    assert all(x[0] == "verifying" for x in seen[first_verifying:])
    assert seen[-1] == ("verifying", len(plan.trajectory), len(plan.trajectory))
    seen.clear()
    DECOMPOSED.plan(rotation_task([1, 1, 1], np.radians(2.0)), setup)
    assert seen == []  # another plan's context: nobody is told


def test_the_time_budget_holds_during_sampling_transform_and_verification(setup, monkeypatch):
    import types

    import fingerplan.manipulation.context as context_module
    from fingerplan.errors import PlanningTimeoutError

    # The context's clock stands still but for the 0.6 s the chosen stage "takes": the test
    # does not depend on how fast this machine plans.
    now = [0.0]
    monkeypatch.setattr(context_module, "time", types.SimpleNamespace(monotonic=lambda: now[0]))
    for stage in ("sampling", "transform", "verifying"):

        def slow(name, done, total, stage=stage):
            if name == stage:
                now[0] += 0.6

        with pytest.raises(PlanningTimeoutError, match=f"while {stage}") as info:
            STRATIFIED.plan(rotation_task([0, 0, 1], np.radians(2.0)), setup, FAST, PlanningContext(0.5, slow))
        assert info.value.stage == stage


def test_pose_goals_in_every_rotation_form():
    from scipy.spatial.transform import Rotation

    r = Rotation.from_rotvec([0.1, -0.2, 0.25])
    m = r.as_matrix()
    forms = [m, r, r.as_quat(), pin.Quaternion(m), pin.SE3(m, np.array([0.0, 0.0, 0.1]))]
    for goal in forms:
        task = pose_task(goal, [0.0, 0.0, 0.1])
        np.testing.assert_allclose(task.goal_rotation, m, atol=1e-12)
    # an SE3 goal carries its position
    np.testing.assert_allclose(pose_task(forms[-1]).goal_position, [0.0, 0.0, 0.1])
    with pytest.raises(DomainError, match="unit length"):
        pose_task([0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="goal_position"):
        pose_task(m)
    for junk in ({}, [[1.0, 0.0], [0.0]], "x", [1.0, 2.0, 3.0, float("nan")]):  # what the fuzz test found
        with pytest.raises(InvalidInputError):
            pose_task(junk, [0.0, 0.0, 0.0])


def test_an_explained_selection_names_the_finger_that_stopped_it_and_draws_the_others():
    # A quadrant margin wider than the quadrants leaves finger 1 (the first asked) no grid
    # point: the search stops there, before drawing the others. The explanation draws them
    # too, so it says that every finger lacks a contact and why: no point allowed.
    from fingerplan.errors import GraspUnreachableError
    from fingerplan.manipulation.contact_selection import SelectedContacts, select_contacts
    from fingerplan.manipulation.explain import NO_GRID_POINT

    setup = ManipulationSetup()
    with pytest.raises(GraspUnreachableError) as caught:
        select_contacts(setup, np.eye(3), np.zeros(3), rule=SelectedContacts(quadrant_margin=5.0))
    assert caught.value.finger == 1 and caught.value.explain is not None
    record = caught.value.explain()
    assert record["fingers_without_contact"] == [1, 2, 3, 4]
    assert all(f["grid_points_allowed"] == 0 and f["candidates"] == [] for f in record["fingers"])
    assert record["suggestion"].startswith(NO_GRID_POINT) and "--position" in record["suggestion"]
    assert record["best_combination"] is None and record["combinations_tried"] == 0
    # With the quadrants as they are, the same pose has a grasp (the margin is what stopped it).
    assert select_contacts(setup, np.eye(3), np.zeros(3)).q.shape == (setup.hand.nq,)


@pytest.mark.parametrize("power", [1.0, 3.0])
def test_a_phase_gets_samples_where_its_fingertip_is_fastest(power):
    # A 1 m move at a pace that varies (s^3: three times the mean pace at the end) is
    # sampled so that no step exceeds the resolution, not just its mean step.
    tips0 = np.zeros((4, 3))
    move = Phase("move", "S234", 1.0, ("p1",), 1, finger=1, path=lambda s: np.array([s**power, 0.0, 0.0]))
    traj = sample_phases([move], np.eye(3), np.zeros(3), tips0, "S1234", dt=1.0, resolution=0.01)
    steps = np.linalg.norm(np.diff(traj.tips[:, 0], axis=0), axis=1)
    assert steps.max() <= 0.01 * (1 + 1e-9) * (1.0 if power == 1.0 else 1.2)
    assert len(steps) <= 1.25 * power * 100  # and not many more than the fastest pace needs


def test_after_a_grasp_that_kept_contacts_the_next_tries_keeping_them_first():
    # The thesis egg turned 2 degrees from its start grasp: a grasp relocating every finger
    # exists, and is taken unless the request asks for kept contacts first (the planner's
    # last grasp kept one); then every finger keeps its contact (it still holds there).
    from fingerplan.manipulation.grasp_request import GraspRequest

    setup = ManipulationSetup()
    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0)
    turned = pin.exp3(np.array([0.0, 0.0, math.radians(2.0)]))
    rule = SelectedContacts()
    ask = {"rotation": turned, "position": np.zeros(3), "subsegment": 1, "previous": start.fitted, "joints": start.q}
    relocating = rule.grasp(setup, GraspRequest(**ask, may_stay=True))
    assert relocating.staying == ()
    keeping = rule.grasp(setup, GraspRequest(**ask, may_stay=True, stays_first=True))
    assert keeping.staying == (1, 2, 3, 4)
    np.testing.assert_allclose(keeping.fitted[:, :2], start.fitted[:, :2], atol=1e-9)
    # Without may_stay, stays_first asks nothing.
    assert rule.grasp(setup, GraspRequest(**ask, stays_first=True)).staying == ()
    # A plan starts with no grasp kept (a context used for another plan before).
    context = PlanningContext()
    context.keeping = True
    assert context.start().keeping is False


@pytest.mark.parametrize(
    ("relocating", "keeping", "blamed"), [(None, 3, 3), (2, 3, 2), (2, None, 2), (None, None, None)]
)
def test_when_both_searches_fail_the_error_blames_the_finger_either_one_names(monkeypatch, relocating, keeping, blamed):
    # With may_stay, the grasp relocating every finger and the one keeping held contacts are
    # searched in turn; when both fail, the error says why for both, and names the finger the
    # relocating search names, else the keeping one's (the planner backs up for that finger);
    # the record of candidates is the relocating search's (the wide search's, run after both,
    # fails too and is not what the error reports). The searches are stood in for.
    from fingerplan.manipulation import contact_selection
    from fingerplan.manipulation.grasp_request import GraspRequest

    calls = []

    def failed(search, wide=False):
        calls.append((search.stays, wide))
        finger = keeping if search.stays else relocating
        exc = GraspUnreachableError(finger, 4, "kept: none holds" if search.stays else "relocating: none holds")
        exc.explain = (lambda: {"kept": True}) if search.stays else (lambda: {"kept": False})
        if wide:  # the wide search, run after both: its errors are not the ones that say why
            exc = GraspUnreachableError(1, 4, "wide: none holds")
        raise exc

    monkeypatch.setattr(contact_selection._Search, "select", failed)
    setup = ManipulationSetup()
    start = thesis_contacts(setup, np.eye(3), np.zeros(3), 0)
    ask = {"rotation": np.eye(3), "position": np.zeros(3), "subsegment": 4, "previous": start.fitted, "joints": start.q}
    for first in (False, True):
        calls.clear()
        with pytest.raises(GraspUnreachableError) as caught:
            SelectedContacts().grasp(setup, GraspRequest(**ask, may_stay=True, stays_first=first))
        modes = [first, not first]
        assert calls == [(m, False) for m in modes] + [(m, True) for m in modes]  # wide only after both
        assert caught.value.finger == blamed and caught.value.subsegment == 4
        assert (
            caught.value.reason == "relocating: none holds; nor with fingers keeping their contacts: kept: none holds"
        )
        assert caught.value.explain is not None and caught.value.explain() == {"kept": False}
    # Without may_stay only the relocating search runs, and its error is raised as it is.
    with pytest.raises(GraspUnreachableError, match=r"^no grasp") as alone:
        SelectedContacts().grasp(setup, GraspRequest(**ask))
    assert alone.value.finger == relocating and alone.value.reason == "relocating: none holds"


def test_a_plan_that_runs_out_of_contacts_for_a_finger_is_made_again_holding_its_start_contact_further(monkeypatch):
    # backed_up(): a failure naming a finger at a later subsegment plans again, from a start
    # grasp whose contact for that finger holds through the next subsegment's end; each
    # finger once, and only while each attempt gets further; a failure naming no finger, at
    # the start or out of reach is raised as it is; of several, the one that got furthest.
    # The start grasps are real (the thesis egg, contact selection); ``run`` stands in for
    # the planner's subsegments.
    import fingerplan.manipulation.pipeline as pipeline
    from fingerplan.errors import OutOfReachError

    setup, task = ManipulationSetup(), rotation_task([0, 0, 1], math.radians(10))
    settings = PlannerSettings(contacts=SelectedContacts()).resolve(setup.length_scale)
    asked, real_start = [], pipeline.initial_state

    def start(*args, hold_through=None, **kwargs):
        asked.append({f: len(p) for f, p in (hold_through or {}).items()})
        return real_start(*args, hold_through=hold_through, **kwargs)

    monkeypatch.setattr(pipeline, "initial_state", start)

    def attempts(failures):
        def run(rollout, state):
            assert rollout.state is state
            if failures:
                kind, finger, sub = failures.pop(0)
                raise kind(finger, sub, "out of reach")
            return "planned"

        return run

    def back(failures):
        asked.clear()
        return pipeline.backed_up(setup, task, settings, PlanningContext(), attempts(failures), Straight())

    g = GraspUnreachableError
    assert back([(g, 2, 3)])[1] == "planned" and asked == [{}, {2: 4}]  # ends 1-4 of 5
    assert back([(g, 2, 3), (g, 4, 5)])[1] == "planned" and asked == [{}, {2: 4}, {2: 4, 4: 5}]
    for failures, raised in (
        ([(g, None, 3)], 3),  # no finger named
        ([(g, 1, 0)], 0),  # at the start
        ([(OutOfReachError, 1, 2)], 2),
        ([(g, 2, 4), (g, 2, 2)], 4),  # the same finger again
        ([(g, 2, 4), (g, 3, 3)], 4),  # the second attempt got less far
    ):
        with pytest.raises(GraspUnreachableError) as info:
            back(list(failures))
        assert info.value.subsegment == raised and len(asked) == len(failures)
