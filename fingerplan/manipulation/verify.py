"""The independent verifier: replay a joint trajectory through Pinocchio and coal.

It uses only the joint angles (with their velocities and accelerations when the plan has
a time law), the times, the object pose at every sample and the planned stratum labels,
never the planner's fitted coordinates: fingertips come from Pinocchio's forward
kinematics, distances from coal (link capsules, fingertip spheres and the palm against the
object mesh and each other) and from the exact surface projection (fingertips). First the
samples as data ([`fingerplan.manipulation.integrity`][fingerplan.manipulation.integrity]: times, phase indices and
labels, joint continuity, speed and acceleration limits, rest at phase boundaries); then,
at every sample:

* glued fingertips stay on their object points: a finger that touches over a run of
  samples keeps the object-frame point it had at the run's first sample (drift);
* no penetration: no fingertip below the surface by more than the contact tolerance,
  no link shape inside the object: coal's distance to the object's tessellation, which
  lies up to its measured inset inside the true surface, must exceed 1.5 x that inset
  (the bound the tests check), so the check is conservative;
* the free fingertip is clear of the surface between its lift-off and landing;
* no link-link collision between different fingers;
* joint limits and Jacobian conditioning;
* every fingertip in its own quadrant of the palm;
* the stratum that the exact distances give equals the plan's label;
* the stratum that coal identifies equals the plan's label: every finger the plan has
  touching is within [`identification_band`][fingerplan.model.contacts.ContactModel.identification_band]
  of the object's collision mesh (for a mesh object, the mesh itself), every lifted one
  farther, except lifted fingers whose exact height is within twice the band (the start
  of a lift, the end of a landing: closer than the mesh can tell; counted as unresolved);
* the final object pose equals the goal;
* the touching fingers' grasp does what the stability spec asks
  ([`check_grasp()`][fingerplan.model.closure.check_grasp]: the weight and the stated disturbance
  held with every contact force and joint torque within its bound, force closure with a
  margin of at least 1), at every sample (samples with the same grasp once), with the
  margin, the largest force, torque and joint speed reported per phase.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive, as_positive_int
from fingerplan.errors import InvalidInputError, VerificationError
from fingerplan.manipulation.integrity import MotionFigures, MotionLimits, check_motion, check_structure
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.trajectory import FittedTrajectory
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.closure import GraspCheck, check_grasp
from fingerplan.model.contacts import ContactModel, stratum_fingers, stratum_name
from fingerplan.model.stability import StabilitySpec, TorqueBounds

__all__ = ["PhaseStability", "VerifiablePlan", "VerificationReport", "verify", "verify_plan"]


@dataclass(frozen=True)
class PhaseStability:
    """How well one phase's contacts hold the object.

    Attributes:
        phase: Phase index.
        kind: Phase kind.
        fingers: The fingers in contact.
        holds: True when the grasp does what the stability spec asks at every sample.
        margin: Smallest force-closure margin over its samples: the multiple of the stated
            disturbance the grasp resists within the bounds (> 0: force closure; -1: the
            weight cannot be held).
        max_force: Largest least-effort contact force norm [N].
        max_torque_ratio: Largest joint torque of those forces over its effort limit.
        first_failure: The first sample where the grasp does not hold (-1: none).
        max_speed_ratio: Largest joint speed in the phase over its velocity limit.
    """

    phase: int
    kind: str
    fingers: tuple[int, ...]
    holds: bool
    margin: float
    max_force: float
    max_torque_ratio: float = 0.0
    first_failure: int = -1
    max_speed_ratio: float = 0.0


@dataclass(frozen=True)
class VerificationReport:
    """What the verifier measured (distances [m], angles [rad]).

    Attributes:
        samples: Number of samples checked.
        max_contact_drift: Largest distance of a glued fingertip from its object point.
        max_contact_gap: Largest exact distance of a touching fingertip from the surface.
        min_fingertip_distance: Smallest signed fingertip-surface distance (< 0 inside).
        min_free_clearance: Smallest distance of a free fingertip between lift-off and
            landing (at samples labelled free).
        min_link_object: Smallest link-object distance (coal).
        min_link_link: Smallest distance between links of different fingers (coal).
        min_joint_margin: Smallest distance of a joint to its limits.
        min_sigma: Smallest singular value of a finger Jacobian.
        quadrant_violations: Samples with a fingertip outside its quadrant.
        stratum_mismatches: Samples whose measured stratum differs from the label.
        coal_stratum_mismatches: Samples whose coal-identified stratum differs from the label.
        coal_unresolved: Finger-samples too near the surface for coal to tell (lift-off
            and touch-down).
        identification_band: The band [m] within which coal calls a fingertip touching.
        final_rotation_error: Angle of $R_{final} R_{goal}^T$.
        final_position_error: Distance of the final object position from the goal.
        strata: Count of samples per measured stratum.
        stability: Per phase, how the contacts hold the object (empty if not checked).
        motion: Joint steps, speeds and accelerations against their limits.
        failures: One message per failed check (empty: the plan passes).
        series: Per-sample measurements for plots: ``t``, ``fingertip_distance``
            ``(N, F)``, ``min_link_object`` and ``min_link_link`` (NaN where not checked).
    """

    samples: int
    max_contact_drift: float
    max_contact_gap: float
    min_fingertip_distance: float
    min_free_clearance: float
    min_link_object: float
    min_link_link: float
    min_joint_margin: float
    min_sigma: float
    quadrant_violations: int
    stratum_mismatches: int
    final_rotation_error: float
    final_position_error: float
    strata: dict[str, int] = field(default_factory=dict)
    coal_stratum_mismatches: int = 0
    coal_unresolved: int = 0
    identification_band: float = 0.0
    stability: tuple[PhaseStability, ...] = ()
    motion: MotionFigures = field(default_factory=MotionFigures)
    failures: tuple[str, ...] = ()
    series: dict[str, FloatArray] = field(default_factory=dict, repr=False, compare=False)

    @property
    def min_stability_margin(self) -> float:
        """Smallest force-closure margin over the phases (inf if not checked)."""
        return min((s.margin for s in self.stability), default=float("inf"))

    @property
    def max_contact_force(self) -> float:
        """Largest least-effort contact force norm over the phases [N]."""
        return max((s.max_force for s in self.stability), default=0.0)

    @property
    def max_torque_ratio(self) -> float:
        """Largest joint torque over its effort limit over the phases."""
        return max((s.max_torque_ratio for s in self.stability), default=0.0)

    @property
    def ok(self) -> bool:
        """True when every check passed."""
        return not self.failures

    def summary(self) -> str:
        """A short multi-line account."""
        lines = [
            f"samples checked          {self.samples}",
            f"max contact drift        {self.max_contact_drift:.3e} m",
            f"max contact gap          {self.max_contact_gap:.3e} m",
            f"min fingertip distance   {self.min_fingertip_distance:.3e} m",
            f"min free clearance       {self.min_free_clearance:.4f} m",
            f"min link-object distance {self.min_link_object:.4f} m",
            f"min link-link distance   {self.min_link_link:.4f} m",
            f"min joint-limit margin   {self.min_joint_margin:.4f} rad",
            f"min Jacobian sigma       {self.min_sigma:.4f}",
            f"quadrant violations      {self.quadrant_violations}",
            f"stratum mismatches       {self.stratum_mismatches}",
            f"coal stratum mismatches  {self.coal_stratum_mismatches} (band {self.identification_band:.2e} m, "
            f"{self.coal_unresolved} unresolved)",
            f"final orientation error  {self.final_rotation_error:.3e} rad",
            f"final position error     {self.final_position_error:.3e} m",
            f"samples per stratum      {self.strata}",
            f"grasps that hold         {sum(s.holds for s in self.stability)} of {len(self.stability)} phases",
            f"min force-closure margin {self.min_stability_margin:.4f}",
            f"max contact force        {self.max_contact_force:.3f} N",
            f"max torque / effort      {self.max_torque_ratio:.3f}",
            f"max speed / limit        {self.motion.max_speed_ratio:.3f}",
            f"max accel. / limit       {self.motion.max_acceleration_ratio:.3f}",
            f"max joint step           {self.motion.max_joint_step:.4f} rad",
            f"max fingertip step       {self.motion.max_tip_step:.4f} m",
            f"max speed at boundaries  {self.motion.max_boundary_speed:.2e} rad/s",
            "verdict                  " + ("PASS" if self.ok else "FAIL: " + "; ".join(self.failures)),
        ]
        return "\n".join(lines)

    def raise_if_failed(self) -> None:
        """Raise `VerificationError` unless every check passed."""
        if self.failures:
            raise VerificationError(list(self.failures), self)


def verify_plan(
    model: ContactModel,
    traj: FittedTrajectory,
    joints: JointTrajectory,
    goal_rotation: Any,
    goal_position: Any,
    drift_tolerance: float = 1e-9,
    pose_tolerance: float = 1e-9,
    min_free_clearance: float = 1e-4,
    link_margin: float = 0.0,
    singular_threshold: float = 1e-3,
    collision_stride: int = 1,
    stability: StabilitySpec | None = None,
    motion: MotionLimits | None = None,
) -> VerificationReport:
    """Check a joint trajectory against the object motion (see the module documentation).

    Args:
        model: The hand, the object and the contact tolerance.
        traj: The planned object poses and stratum labels (its fingertips are not used).
        joints: The joint trajectory to check.
        goal_rotation: The goal orientation of the object.
        goal_position: The goal position of the object [m].
        drift_tolerance: Largest admissible drift of a glued fingertip [m].
        pose_tolerance: Largest admissible final pose error [rad, m].
        min_free_clearance: Smallest admissible clearance of a lifted fingertip [m].
        link_margin: Smallest admissible link-object and link-link distance [m].
        singular_threshold: Smallest admissible Jacobian singular value.
        collision_stride: Check link collisions every this many samples (1: all).
        stability: What every grasp must do (default
            [`StabilitySpec`][fingerplan.model.stability.StabilitySpec], resolved for the object).
        motion: Joint step, speed and acceleration limits (default
            [`MotionLimits`][fingerplan.manipulation.integrity.MotionLimits]).
    """
    hand, obj = model.hand, model.obj
    drift_tolerance = as_positive("drift_tolerance", drift_tolerance)
    stride = as_positive_int("collision_stride", collision_stride)
    q = joints.q
    if q.shape[0] != len(traj):
        raise VerificationError([f"{q.shape[0]} joint samples for {len(traj)} trajectory samples"], None)
    broken = check_structure(traj, q)
    if broken:
        nan = float("nan")
        return VerificationReport(len(traj), *([nan] * 9), 0, 0, nan, nan, failures=tuple(broken))
    nf = hand.num_fingers
    tol = model.contact_tolerance
    failures: list[str] = []
    anchor: list[FloatArray | None] = [None] * nf
    drift = gap = 0.0
    min_tip = min_free = min_lo = min_ll = min_margin = min_sigma = np.inf
    quad_bad = mismatches = coal_mismatches = unresolved = 0
    band = model.identification_band
    strata: dict[str, int] = {}
    first_fail: dict[str, str] = {}

    def fail(key: str, message: str) -> None:
        first_fail.setdefault(key, message)

    where = traj.where

    tip_series = np.empty((len(traj), nf))
    lo_series = np.full(len(traj), np.nan)
    ll_series = np.full(len(traj), np.nan)
    # Forward kinematics of every sample, then every fingertip's exact projection onto the
    # surface at once (object frame).
    kinematics = [hand.fingertips_and_jacobians(qn) for qn in q]
    tip_points = np.array([tips for tips, _ in kinematics]).reshape(len(traj), nf, 3)
    local = np.einsum("nji,nfj->nfi", traj.rotation, tip_points - traj.position[:, None, :])
    fitted_all = obj.local_points_to_fitted(local.reshape(-1, 3)).reshape(len(traj), nf, 3)
    tip_uv = fitted_all[:, :, :2]
    for n in range(len(traj)):
        pose = pin.SE3(traj.rotation[n], traj.position[n])
        tips = tip_points[n]
        dist = fitted_all[n, :, 2]
        measured = stratum_name([i + 1 for i in range(nf) if abs(dist[i]) <= tol])
        strata[measured] = strata.get(measured, 0) + 1
        label = traj.label[n]
        glued_fingers = set(stratum_fingers(label))
        if measured != label:
            mismatches += 1
            fail("stratum", f"measured stratum {measured} but the plan says {label} {where(n)}")
        coal_d = model.coal_fingertip_distances(tips, pose)
        coal_bad = []
        for i in range(nf):
            planned, found = (i + 1) in glued_fingers, bool(coal_d[i] <= band)
            if planned != found:
                if not planned and dist[i] <= 2 * band:
                    unresolved += 1
                else:
                    coal_bad.append(i + 1)
        if coal_bad:
            coal_mismatches += 1
            f = coal_bad[0]
            state = "touching" if f in glued_fingers else "lifted"
            fail(
                "coal",
                f"coal finds finger {f} {coal_d[f - 1]:.2e} m from the object's mesh (band {band:.2e} m) "
                f"but the plan has it {state} {where(n)}",
            )
        min_tip = min(min_tip, float(dist.min()))
        tip_series[n] = dist
        for i in range(nf):
            finger = i + 1
            glued = finger in glued_fingers
            if glued:
                gap = max(gap, abs(float(dist[i])))
                local = pose.actInv(tips[i])
                if anchor[i] is None:
                    anchor[i] = local
                d = float(np.linalg.norm(pose.act(anchor[i]) - tips[i]))
                drift = max(drift, d)
                if d > drift_tolerance:
                    fail(f"drift{finger}", f"finger {finger} slides {d:.2e} m on the object {where(n)}")
            else:
                anchor[i] = None
                min_free = min(min_free, float(dist[i]))
        if n % stride == 0 or n == len(traj) - 1:
            link_obj, link_link = model.link_distances(q[n], pose)
            link = min(link_obj, key=link_obj.__getitem__)
            pair = min(link_link, key=link_link.__getitem__)
            lo_series[n], ll_series[n] = link_obj[link], link_link[pair]
            min_lo = min(min_lo, link_obj[link])
            min_ll = min(min_ll, link_link[pair])
            if link_obj[link] <= link_margin:
                fail("links", f"link {link} hits the object ({link_obj[link]:.4f} m) {where(n)}")
            if link_link[pair] <= link_margin:
                fail("linklink", f"links {pair[0]} and {pair[1]} collide ({link_link[pair]:.4f} m) {where(n)}")
    # Whole-trajectory checks: quadrants, Jacobian singular values, joint limits.
    for f in hand.fingers:
        if f.quadrant is None:
            continue
        out = np.flatnonzero(hand.quadrants_of(tip_points[:, f.index - 1]) != f.index)
        quad_bad += len(out)
        if len(out):
            fail(f"quadrant{f.index}", f"finger {f.index} leaves its quadrant {where(int(out[0]))}")
    for i in range(nf):
        jac_i = np.array([jacs[i] for _, jacs in kinematics])
        min_sigma = min(min_sigma, float(np.linalg.svd(jac_i, compute_uv=False)[:, -1].min()))
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    min_margin = float(np.min(np.minimum(q - lo, hi - q)))
    if gap > tol:
        fail("gap", f"a glued fingertip is {gap:.2e} m off the surface")
    if min_tip < -tol:
        fail("penetration", f"a fingertip is {-min_tip:.2e} m inside the object")
    if min_free < min_free_clearance:
        fail("free", f"a free fingertip comes within {min_free:.2e} m of the object")
    if min_margin < -1e-12:
        fail("limits", f"a joint is {-min_margin:.2e} rad beyond its limits")
    if min_sigma < singular_threshold:
        fail("singular", f"a finger Jacobian reaches sigma_min = {min_sigma:.2e}")
    r_err = float(np.linalg.norm(pin.log3(traj.rotation[-1] @ np.asarray(goal_rotation, dtype=float).T)))
    p_err = float(np.linalg.norm(traj.position[-1] - np.asarray(goal_position, dtype=float)))
    if r_err > pose_tolerance or p_err > pose_tolerance:
        fail("goal", f"final pose off the goal by {r_err:.2e} rad, {p_err:.2e} m")
    spec = (stability or StabilitySpec()).resolved(obj.bounding_radius)
    figures, motion_failures = check_motion(hand, traj, q, joints.qd, joints.qdd, motion or MotionLimits(), tip_points)
    for k, message in enumerate(motion_failures):
        fail(f"motion{k}", message)
    phases = _phase_stability(model, traj, q, tip_points, tip_uv, spec, figures.speed_ratio)
    for ps in phases:
        if not ps.holds:
            fail(
                f"hold{ps.phase}",
                f"fingers {ps.fingers} do not hold the object as required (margin {ps.margin:.3f} < 1: "
                f"weight, disturbance, force bound {spec.max_force:.3g} N, joint efforts) {where(ps.first_failure)}",
            )
    failures.extend(first_fail.values())
    return VerificationReport(
        len(traj),
        drift,
        gap,
        float(min_tip),
        float(min_free),
        float(min_lo),
        float(min_ll),
        float(min_margin),
        float(min_sigma),
        quad_bad,
        mismatches,
        r_err,
        p_err,
        strata,
        coal_mismatches,
        unresolved,
        band,
        tuple(phases),
        figures,
        tuple(failures),
        {
            "t": traj.t.copy(),
            "fingertip_distance": tip_series,
            "min_link_object": lo_series,
            "min_link_link": ll_series,
        },
    )


def _phase_stability(
    model: ContactModel,
    traj: FittedTrajectory,
    q: FloatArray,
    tip_points: FloatArray,
    tip_uv: FloatArray,
    spec: StabilitySpec,
    speed_ratio: FloatArray,
) -> list[PhaseStability]:
    """The grasp check (forces, torques, force closure) at every sample, gathered per phase.

    ``tip_points`` are the replay's fingertips and ``tip_uv`` their surface projections
    (the per-sample loop's). Samples with the same pose, the same touching fingers and the
    same fingertips (the holding fingers of a lift, move or land) are checked once.
    """
    hand, obj = model.hand, model.obj
    cache: dict[bytes, GraspCheck] = {}
    out = []
    for k in sorted(set(int(p) for p in traj.phase)):
        idx = np.flatnonzero(traj.phase == k)
        holds, margin, force, ratio = True, np.inf, 0.0, 0.0
        fingers: tuple[int, ...] = ()
        first_bad = -1
        for n in idx:
            pose = pin.SE3(traj.rotation[n], traj.position[n])
            fingers = stratum_fingers(traj.label[n])
            if len(fingers) < 3:
                holds, margin, first_bad = False, -1.0, first_bad if first_bad >= 0 else int(n)
                continue
            tips = tip_points[n][[f - 1 for f in fingers]]  # the replay's forward kinematics
            key = np.concatenate([traj.rotation[n].ravel(), traj.position[n], tips.ravel()]).round(12).tobytes()
            key += bytes(fingers)
            check = cache.get(key)
            if check is None:
                points, normals, tangents = obj.contact_frames(tip_uv[n][[f - 1 for f in fingers]], pose)
                torques = TorqueBounds.of_hand(hand, q[n], fingers, points, spec.gravity)
                check = check_grasp(points, normals, spec, pose.translation, tangents, torques)
                cache[key] = check
            if not check.holds and first_bad < 0:
                first_bad = int(n)
            holds = holds and check.holds
            margin = min(margin, check.margin)
            if check.margin >= 0:
                force, ratio = max(force, check.max_force), max(ratio, check.torque_ratio)
        ph = traj.phases[k] if traj.phases else None
        fingers = stratum_fingers(ph.stratum) if ph is not None else fingers
        speed = float(speed_ratio[idx].max()) if speed_ratio.size else 0.0
        kind = ph.kind.value if ph else ""
        out.append(PhaseStability(k, kind, fingers, holds, float(margin), force, ratio, first_bad, speed))
    return out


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
    def max_acceleration(self) -> float:
        """The joint acceleration limit [rad/s^2] of its time law."""
        ...


def verify(plan: VerifiablePlan, setup: ManipulationSetup | None = None, **options: Any) -> VerificationReport:
    """Check a plan again (a [`ManipulationPlan`][fingerplan.manipulation.plan.ManipulationPlan] or a loaded one).

    ``setup`` is the hand and object it was made for (default: the thesis hand and egg);
    ``options`` go to `verify_plan()` (tolerances, stability).

    Raises:
        InvalidInputError: the plan's joints do not fit the set-up's hand.
    """
    setup = setup or ManipulationSetup()
    options.setdefault("singular_threshold", 1e-3 * setup.length_scale)  # as the planners use
    options.setdefault("stability", setup.stability)
    options.setdefault("motion", setup.motion_limits(plan.max_acceleration))
    nq = plan.joints.q.shape[1] if plan.joints.q.ndim == 2 else -1
    if nq != setup.hand.nq:
        raise InvalidInputError(f"the plan has {nq} joints, the hand {setup.hand.nq}", nq)
    return verify_plan(setup.model, plan.trajectory, plan.joints, plan.goal_rotation, plan.goal_position, **options)
