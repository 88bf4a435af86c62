"""The independent verifier: replay a joint trajectory through Pinocchio and coal.

It uses only the joint angles (with their velocities and accelerations when the plan has
a time law), the times, the object pose at every sample and the planned stratum labels,
never the planner's fitted coordinates: fingertips come from Pinocchio's forward
kinematics, distances from coal (link capsules, fingertip spheres and the palm against the
object mesh and each other) and from the exact surface projection (fingertips), all
measured once ([`Replay`][fingerplan.manipulation.replay.Replay]). `verify_plan()` is a loop
over checks that each return a row of figures and failures:

* the samples as data ([`fingerplan.manipulation.integrity`][fingerplan.manipulation.integrity]:
  times, phase indices and labels); a plan that fails here is not checked further;
* contacts: held fingertips on the surface (gap), no fingertip inside the object
  (penetration), and the stratum that the exact distances give equals the plan's label;
* no slip at the contacts' material points (`slip_steps()`): from sample to sample the
  fingertip's and the object's material points that touched are carried by their own
  bodies' motions; their tangential separation, per interval and summed over a hold, must
  stay within `SLIP_TOLERANCE` plus what exact rolling parts them by (roll^3 / radius^2 an
  interval): a sphere may roll, not slide, and a point fingertip may not move on the object;
* identification: the stratum that coal finds equals the plan's label: every finger the
  plan has touching is within [`identification_band`][fingerplan.model.contacts.ContactModel.identification_band]
  of the object's collision mesh, every lifted one farther, except lifted fingers whose
  exact height is within twice the band (the start of a lift, the end of a landing: closer
  than the mesh can tell; counted as unresolved);
* every limit of the set-up ([`Limits`][fingerplan.manipulation.limits.Limits]: joint
  position, speed and acceleration, branch jumps, singular fingers, link-object and
  link-link clearance, the free fingertip's height, quadrants, poles, the force and torque
  bounds and force closure, at every sample, the grasp's margin, force, torque and joint
  speed reported per phase);
* the time law: rest at every phase boundary, angles consistent with the stored speeds;
* the final object pose equals the goal.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive_int
from fingerplan.errors import InvalidInputError, VerificationError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.integrity import MotionFigures, check_structure, check_time_law
from fingerplan.manipulation.limits import Limits, LimitSettings, grasp_stability
from fingerplan.manipulation.limits.joints import describe_column
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.report import PhaseStability, VerificationReport
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.contacts import stratum_name

__all__ = ["POSE_TOLERANCE", "SLIP_TOLERANCE", "VerifiablePlan", "slip_steps", "verify", "verify_plan"]

#: Largest admissible slip [m] of a held contact, between two samples and over a hold, on
#: top of what exact rolling parts the material points by (`_check_slip()`).
SLIP_TOLERANCE = 1e-9
#: Largest admissible final pose error [rad, m].
POSE_TOLERANCE = 1e-9
#: The verifier reports its progress (and checks the time budget) every this many samples.
_BLOCK = 256


@dataclass
class _Row:
    """What one check found: figures by report field and failure messages."""

    figures: dict[str, Any]
    failures: list[str]


def _check_contacts(replay: Replay, context: PlanningContext | None) -> _Row:
    """Gap, penetration and the measured stratum against the labels."""
    model, traj = replay.model, replay.trajectory
    tol = model.contact_tolerance
    nf = model.hand.num_fingers
    dist = replay.heights
    gap = 0.0
    strata: dict[str, int] = {}
    mismatches = 0
    failures: dict[str, str] = {}
    for n in range(len(replay)):
        if context is not None and n % _BLOCK == 0:
            context.check("verifying", n, len(replay))
        measured = stratum_name([i + 1 for i in range(nf) if abs(dist[n, i]) <= tol])
        strata[measured] = strata.get(measured, 0) + 1
        label = traj.label[n] if traj is not None else stratum_name(replay.touching_fingers(n))
        if measured != label:
            mismatches += 1
            failures.setdefault("stratum", f"measured stratum {measured} but the plan says {label} {replay.where(n)}")
        held = replay.touching[n]
        if held.any():
            gap = max(gap, float(np.max(np.abs(dist[n, held]))))
    min_tip = float(dist.min())
    if gap > tol:
        failures["gap"] = f"a glued fingertip is {gap:.2e} m off the surface"
    if min_tip < -tol:
        failures["penetration"] = f"a fingertip is {-min_tip:.2e} m inside the object"
    figures = {
        "max_contact_gap": gap,
        "min_fingertip_distance": min_tip,
        "stratum_mismatches": mismatches,
        "strata": strata,
    }
    return _Row(figures, list(failures.values()))


def slip_steps(replay: Replay) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    r"""Per interval and finger held at both ends: the slip [m], the contact's roll [m] and spin [rad].

    The tip's and the object's material points that coincide at the contact $c_n$ are
    carried to sample $n + 1$ by their own bodies' motions,

    $$
    d = [p_{n+1} + R_{f,n+1} R_{f,n}^T (c_n - p_n)] - [o_{n+1} + R_{n+1} R_n^T (c_n - o_n)],
    $$

    and the slip is $d$'s part in the tangent plane at the new contact; the roll is how
    far the contact moved on the object, the spin the relative rotation about the normal.
    Returns ``(N - 1, F)`` arrays (NaN where the finger is not held at both samples) and the
    mask of held intervals.
    """
    r, o = replay.rotation, replay.position
    p, rf, c, nrm = replay.tips, replay.tip_rotations, replay.contact_points, replay.normals
    held = replay.touching[:-1] & replay.touching[1:]
    rel_f = np.einsum("nfij,nfkj->nfik", rf[1:], rf[:-1])  # R_f,n+1 R_f,n^T
    rel_o = np.einsum("nij,nkj->nik", r[1:], r[:-1])  # R_n+1 R_n^T
    tip_point = p[1:] + np.einsum("nfij,nfj->nfi", rel_f, c[:-1] - p[:-1])
    obj_point = o[1:, None, :] + np.einsum("nij,nfj->nfi", rel_o, c[:-1] - o[:-1, None, :])
    d = tip_point - obj_point
    normal = nrm[1:]
    tangential = d - np.sum(d * normal, axis=2, keepdims=True) * normal
    slip = np.linalg.norm(tangential, axis=2)
    local_c = np.einsum("nji,nfj->nfi", r, c - o[:, None, :])
    roll = np.linalg.norm(np.diff(local_c, axis=0), axis=2)
    relative = np.einsum("nji,nfjk->nfik", rel_o, rel_f)  # the link's turn seen from the object
    spin = np.zeros_like(slip)
    for idx in np.argwhere(held):
        n, f = (int(i) for i in idx)
        spin[n, f] = float(pin.log3(relative[n, f]) @ (rel_o[n].T @ normal[n, f]))
    nan = np.where(held, 1.0, np.nan)
    return slip * nan, roll * nan, spin * nan, held


def _check_slip(replay: Replay) -> _Row:
    """No slip at the contacts' material points: each interval, and each hold summed (module documentation).

    An interval may slip `SLIP_TOLERANCE` + roll^3 / radius^2 (exact rolling parts the two
    points by about roll^3 / (6 radius^2)); a whole hold `SLIP_TOLERANCE` + the sum of
    those terms over it, so that a slow creep cannot pass either.
    """
    slip, roll, spin, held = slip_steps(replay)
    radius = replay.model.obj.tip_radius
    rolling = roll**3 / radius**2 if radius > 0 else np.zeros_like(roll)
    failures: dict[int, str] = {}
    worst = {"slip": 0.0, "roll": 0.0, "spin": 0.0}
    for f in range(held.shape[1]):
        total = {"slip": 0.0, "roll": 0.0, "spin": 0.0, "allowed": SLIP_TOLERANCE, "from": 0}
        for n in range(held.shape[0]):
            if not held[n, f]:
                total = {"slip": 0.0, "roll": 0.0, "spin": 0.0, "allowed": SLIP_TOLERANCE, "from": n + 1}
                continue
            total["slip"] += slip[n, f]
            total["roll"] += roll[n, f]
            total["spin"] += abs(spin[n, f])
            total["allowed"] += rolling[n, f]
            for key in worst:
                worst[key] = max(worst[key], total[key])
            step = SLIP_TOLERANCE + rolling[n, f]
            if f in failures:
                continue
            if slip[n, f] > step:
                failures[f] = (
                    f"finger {f + 1} slips {slip[n, f]:.2e} m at its contact between samples {n} and {n + 1} "
                    f"(at most {step:.1e} m for a contact that rolls {roll[n, f]:.1e} m) {replay.where(n + 1)}"
                )
            elif total["slip"] > total["allowed"]:
                failures[f] = (
                    f"finger {f + 1} slips {total['slip']:.2e} m at its contact over samples {total['from']} to "
                    f"{n + 1} (at most {total['allowed']:.1e} m over the hold) {replay.where(n + 1)}"
                )
    figures = {
        "max_contact_slip": worst["slip"],
        "max_contact_roll": worst["roll"],
        "max_contact_spin": worst["spin"],
    }
    return _Row(figures, list(failures.values()))


def _check_identification(replay: Replay) -> _Row:
    """The stratum coal identifies against the plan's labels."""
    model = replay.model
    band = model.identification_band
    mismatches = unresolved = 0
    first = ""
    for n in range(len(replay)):
        coal_d = replay.coal_tip_distances(n)
        wrong = []
        for i in range(model.hand.num_fingers):
            planned, found = bool(replay.touching[n, i]), bool(coal_d[i] <= band)
            if planned != found:
                if not planned and replay.heights[n, i] <= 2 * band:
                    unresolved += 1
                else:
                    wrong.append(i + 1)
        if wrong:
            mismatches += 1
            f = wrong[0]
            state = "touching" if replay.touching[n, f - 1] else "lifted"
            first = first or (
                f"coal finds finger {f} {coal_d[f - 1]:.2e} m from the object's mesh (band {band:.2e} m) "
                f"but the plan has it {state} {replay.where(n)}"
            )
    figures = {"coal_stratum_mismatches": mismatches, "coal_unresolved": unresolved, "identification_band": band}
    return _Row(figures, [first] if first else [])


def _check_limits(replay: Replay, limits: Limits) -> _Row:
    """Every limit's row: the report's figures, and each violation's message."""
    rows = {row.kind: row for row in limits.check_many(replay)}
    speed = rows["joint_speed"].series
    speed = np.zeros(len(replay)) if speed is None else speed
    tip_steps = rows["branch_jump"].series
    figures = {
        "min_joint_margin": rows["joint_position"].value,
        "min_sigma": rows["singularity"].value,
        "min_link_object": rows["link_object"].value,
        "min_link_link": rows["link_link"].value,
        "min_free_clearance": rows["free_fingertip"].value,
        "quadrant_violations": rows["quadrant"].count,
        "_motion": {
            "max_joint_step": rows["branch_jump"].value,
            "max_tip_step": float(tip_steps.max()) if tip_steps is not None and tip_steps.size else 0.0,
            "max_speed_ratio": rows["joint_speed"].value,
            "max_acceleration_ratio": rows["joint_acceleration"].value,
            "speed_ratio": speed,
        },
        "series": {
            "min_link_object": rows["link_object"].series,
            "min_link_link": rows["link_link"].series,
        },
    }
    failures = [v.message for row in rows.values() for v in row.violations]
    return _Row(figures, failures)


def _phase_rows(replay: Replay, limits: Limits, speed: FloatArray) -> tuple[PhaseStability, ...]:
    """The grasp per phase, with its largest joint speed over the limit."""
    phases = grasp_stability(limits.force_closure.model, replay, limits.force_closure.spec)
    out = []
    for (_, idx), ps in zip(replay.phase_samples(), phases):
        out.append(replace(ps, max_speed_ratio=float(speed[idx].max()) if speed.size else 0.0))
    return tuple(out)


def _check_goal(traj: FittedTrajectory, goal_rotation: Any, goal_position: Any) -> _Row:
    r_err = float(np.linalg.norm(pin.log3(traj.rotation[-1] @ np.asarray(goal_rotation, dtype=float).T)))
    p_err = float(np.linalg.norm(traj.position[-1] - np.asarray(goal_position, dtype=float)))
    failures = []
    if r_err > POSE_TOLERANCE or p_err > POSE_TOLERANCE:
        failures.append(f"final pose off the goal by {r_err:.2e} rad, {p_err:.2e} m")
    return _Row({"final_rotation_error": r_err, "final_position_error": p_err}, failures)


def verify_plan(
    model_or_setup: Any,
    traj: FittedTrajectory,
    joints: JointTrajectory,
    goal_rotation: Any,
    goal_position: Any,
    limits: Limits,
    collision_stride: int = 1,
    context: PlanningContext | None = None,
) -> VerificationReport:
    """Check a joint trajectory against the object motion and the set-up's limits (module documentation).

    Args:
        model_or_setup: The hand and the object: a
            [`ManipulationSetup`][fingerplan.manipulation.setup.ManipulationSetup] or its
            [`ContactModel`][fingerplan.model.contacts.ContactModel].
        traj: The planned object poses and stratum labels (its fingertips are not used).
        joints: The joint trajectory to check.
        goal_rotation: The goal orientation of the object.
        goal_position: The goal position of the object [m].
        limits: The limits
            ([`ManipulationSetup.limits()`][fingerplan.manipulation.setup.ManipulationSetup.limits]).
        collision_stride: Check link collisions every this many samples (1: all).
        context: The planning context (progress and the time budget), or None.
    """
    model = getattr(model_or_setup, "model", model_or_setup)
    stride = as_positive_int("collision_stride", collision_stride)
    q = joints.q
    if q.shape[0] != len(traj):
        raise VerificationError([f"{q.shape[0]} joint samples for {len(traj)} trajectory samples"], None)
    broken = check_structure(traj, q, joints.qd, joints.qdd)
    if broken:
        return VerificationReport.broken(len(traj), broken)
    replay = Replay.of_plan(model, traj, joints, stride)
    contacts = _check_contacts(replay, context)
    slip = _check_slip(replay)
    ident = _check_identification(replay)
    limit_row = _check_limits(replay, limits)
    accel = limits.joint_acceleration

    def where(n: int, j: int) -> str:
        return f"at sample {n} {describe_column(model, j)} {replay.where(n)}"

    boundary, continuity, law_failures = check_time_law(
        traj.t, np.asarray(traj.phase), q, joints.qd, accel.max_acceleration, accel.slack, where
    )
    goal = _check_goal(traj, goal_rotation, goal_position)
    figures = {**contacts.figures, **slip.figures, **ident.figures, **limit_row.figures, **goal.figures}
    motion = MotionFigures(**figures.pop("_motion"), max_boundary_speed=boundary, max_continuity_ratio=continuity)
    series = {"t": traj.t.copy(), "fingertip_distance": replay.heights.copy(), **figures.pop("series")}
    stability = _phase_rows(replay, limits, motion.speed_ratio)
    failures = contacts.failures + slip.failures + ident.failures + limit_row.failures + law_failures + goal.failures
    return VerificationReport(
        samples=len(traj),
        stability=stability,
        motion=motion,
        failures=tuple(failures),
        limits=limits.to_dict(),
        series=series,
        **figures,
    )


class VerifiablePlan(Protocol):
    """Anything `verify()` can check: a plan just made, or one read back from a file."""

    @property
    def trajectory(self) -> FittedTrajectory:
        """Object poses and stratum labels."""
        ...

    @property
    def joints(self) -> JointTrajectory:
        """The joint trajectory."""
        ...

    @property
    def goal_rotation(self) -> FloatArray:
        """The goal orientation."""
        ...

    @property
    def goal_position(self) -> FloatArray:
        """The goal position [m]."""
        ...

    @property
    def limit_settings(self) -> LimitSettings:
        """The settings the plan's limits depend on (free clearance, acceleration limit)."""
        ...


def verify(
    plan: VerifiablePlan,
    setup: ManipulationSetup | None = None,
    limits: Limits | None = None,
    context: PlanningContext | None = None,
) -> VerificationReport:
    """Check a plan again (a [`ManipulationPlan`][fingerplan.manipulation.plan.ManipulationPlan] or a loaded one).

    ``setup`` is the hand and object it was made for (default: the thesis hand and egg);
    ``limits`` default to the set-up's at the plan's settings
    ([`ManipulationSetup.limits()`][fingerplan.manipulation.setup.ManipulationSetup.limits]), the
    same limits as when it was planned: a loaded plan's stored limits are not used (a file
    whose limits differ from the set-up's fails, saying which; with ``limits`` given, the
    file's are not compared).

    Raises:
        InvalidInputError: the plan's joints do not fit the set-up's hand.
    """
    setup = setup or ManipulationSetup()
    nq = plan.joints.q.shape[1] if plan.joints.q.ndim == 2 else -1
    if nq != setup.hand.nq:
        raise InvalidInputError(f"the plan has {nq} joints, the hand {setup.hand.nq}", nq)
    given = limits is not None
    limits = limits if limits is not None else setup.limits(plan.limit_settings)
    report = verify_plan(
        setup, plan.trajectory, plan.joints, plan.goal_rotation, plan.goal_position, limits, 1, context
    )
    stored = getattr(plan, "stored_limits", None)
    if stored is None or given:
        return report
    differ = limits.differences(stored)
    if not differ:
        return report
    extra = "the file's limits differ from the set-up's (checked against the set-up's): " + "; ".join(differ)
    return replace(report, failures=(*report.failures, extra))
