r"""The fitted manipulation planners of thesis Section 4.2 and the task they solve.

All three plan the egg's re-orientation by the hand in subsegments. At the end of every
subsegment the contacts are back where the lines :math:`x = \pm y` of the palm plane
:math:`z = 0` meet the object in its new pose (the thesis' contact rule), and every
plan is turned into joint trajectories and checked by
:func:`~fingerplan.manipulation.verify.verify_plan`; a planner returns only a plan that
passes, and raises otherwise.

* :func:`plan_fitted_stratified` (Algorithm 7): the stratified planner (Algorithm 6) on
  the fitted system: one fictitious input at a time, the object flows (fixed-axis
  rotations x, y, z) first, then for each finger: lift, move along ``u``, then ``v`` at
  constant height, land.
* :func:`plan_semi_stratified` (Algorithm 8): the object moves with fixed contacts up to
  a snapshot taken before a fingertip would leave its quadrant (or at a step limit); the
  snapshot is reached by fitted stratified object flows; then fingers 1-4 are relocated
  one at a time in free space, along three straight segments or at constant distance.
* :func:`plan_decomposed` (Algorithm 9): the flows grouped by stratum; the object
  follows the desired rotation itself, each free fingertip a path of the caller's
  choice above the surface; the order of the strata is the permutation that minimises
  the distance of the basis points to the desired trajectory (eq. 4.30-4.32).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_finite, as_positive, as_vector
from fingerplan.core.stratified import StratifiedSystem, plan_stratified
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    PlanningError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.fitted import fitted_state, fitted_system, rotation_angles
from fingerplan.manipulation.trajectory import FittedTrajectory, JointTrajectory, Phase, joint_trajectory, sample_phases
from fingerplan.manipulation.verify import VerificationReport, verify_plan
from fingerplan.model.contacts import ContactModel, GraspedObject
from fingerplan.model.grasp import Grasp, thesis_grasp
from fingerplan.model.hand import Hand, load_thesis_hand
from fingerplan.model.surfaces import egg

__all__ = [
    "FingerPath",
    "ManipulationPlan",
    "ManipulationSetup",
    "PlannerSettings",
    "RotationTask",
    "plan_decomposed",
    "plan_fitted_stratified",
    "plan_semi_stratified",
    "rotation_task",
    "strata_order_cost",
]

Relocation = Literal["straight", "constant"]
#: A free fingertip path: ``(start, end, surface, settings) -> list of (kind, duration, path, inputs)``.
FingerPath = Callable[[FloatArray, FloatArray, "ManipulationSetup", "PlannerSettings"], list[tuple[str, float, Any]]]


@dataclass(frozen=True)
class RotationTask:
    """Rotate the object about a fixed palm axis through its (fixed) position.

    Attributes:
        axis: Unit axis in the palm frame.
        angle: Signed angle [rad]; any size.
        rotation0: Initial orientation.
        position: Object position [m] (held fixed).
    """

    axis: FloatArray
    angle: float
    rotation0: FloatArray
    position: FloatArray

    def rotation_at(self, fraction: float) -> FloatArray:
        """Orientation after ``fraction`` of the rotation (the desired path)."""
        return np.asarray(pin.exp3(self.axis * self.angle * fraction) @ self.rotation0, dtype=float)

    @property
    def goal_rotation(self) -> FloatArray:
        """The goal orientation."""
        return self.rotation_at(1.0)


def rotation_task(axis: Any, angle: float, rotation0: Any | None = None, position: Any | None = None) -> RotationTask:
    """Validate and build a :class:`RotationTask`.

    Raises:
        ShapeError, NonFiniteError: malformed axis, angle or pose.
        DomainError: a zero axis or a zero angle.
    """
    a = as_vector("axis", axis, 3)
    norm = float(np.linalg.norm(a))
    if norm < 1e-12:
        raise DomainError(f"the rotation axis must be nonzero, got {a.tolist()}", axis)
    th = as_finite("angle", angle)
    if th == 0.0:
        raise DomainError("the rotation angle must be nonzero", angle)
    r0 = np.eye(3) if rotation0 is None else np.asarray(rotation0, dtype=float)
    if r0.shape != (3, 3) or not np.allclose(r0 @ r0.T, np.eye(3), atol=1e-9) or np.linalg.det(r0) < 0:
        raise DomainError("rotation0 must be a rotation matrix", rotation0)
    p = np.zeros(3) if position is None else as_vector("position", position, 3)
    return RotationTask(a / norm, th, r0, p)


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs shared by the planners.

    Attributes:
        max_step: Largest rotation of one subsegment [rad].
        dt: Sample spacing of the trajectories [s].
        lift_height: Height of a lifted fingertip above the surface [m].
        lift_time: Duration of a lift or a landing (moving-off flow) [s].
        finger_speed: Speed of a free fingertip across the surface [m/s] (Algorithms 8, 9).
        relocation: ``"straight"`` (three segments) or ``"constant"`` (constant distance).
        quadrant_margin: Algorithm 8 snapshots before a fingertip comes this close to
            its quadrant's border [m].
        branch: IK branch of the initial grasp.
    """

    max_step: float = math.radians(2.0)
    dt: float = 0.02
    lift_height: float = 0.05
    lift_time: float = 0.25
    finger_speed: float = 0.5
    relocation: Relocation = "constant"
    quadrant_margin: float = 0.05
    branch: Literal["down", "up"] = "down"

    def __post_init__(self) -> None:
        for name in ("max_step", "dt", "lift_height", "lift_time", "finger_speed", "quadrant_margin"):
            as_positive(name, getattr(self, name))
        if self.relocation not in ("straight", "constant"):
            raise InvalidInputError(f"relocation must be 'straight' or 'constant', got {self.relocation!r}")


class ManipulationSetup:
    """The hand, the object and their contact model (built once, shared by plans).

    Args:
        hand: The hand (default: the thesis hand).
        obj: The object (default: the egg of eq. 4.1).
        contact_tolerance: A fingertip within this distance [m] touches.
    """

    def __init__(self, hand: Hand | None = None, obj: GraspedObject | None = None, contact_tolerance: float = 1e-6):
        self.hand = hand if hand is not None else load_thesis_hand()
        self.obj = obj if obj is not None else GraspedObject(egg())
        self.model = ContactModel(self.hand, self.obj, contact_tolerance)
        self._fitted: StratifiedSystem | None = None

    @property
    def fitted(self) -> StratifiedSystem:
        """The fitted stratified system of this hand (built on first use)."""
        if self._fitted is None:
            self._fitted = fitted_system(self.hand.num_fingers)
        return self._fitted

    @property
    def surface(self) -> Any:
        """The object's surface."""
        return self.obj.surface

    def thesis_grasp(self, rotation: FloatArray, position: FloatArray, subsegment: int) -> Grasp:
        """The x = +-y, z = 0 contacts at a pose and the elbow-down joints that reach them.

        Raises:
            GraspUnreachableError: a finger cannot reach its contact (it is named), or the
                contacts do not exist (the palm origin is outside the object, or on a pole).
        """
        try:
            return thesis_grasp(self.hand, self.obj, pin.SE3(rotation, position), "down")
        except (UnreachableError, JointLimitError, SingularConfigurationError) as exc:
            raise GraspUnreachableError(exc.finger, subsegment, str(exc)) from exc
        except (PlanningError, DomainError) as exc:
            raise GraspUnreachableError(0, subsegment, str(exc)) from exc

    def thesis_contacts(self, rotation: FloatArray, position: FloatArray, subsegment: int) -> FloatArray:
        """Fitted ``(u, v, 0)`` of the thesis contacts at a pose, ``(F, 3)`` (see :meth:`thesis_grasp`)."""
        return self.thesis_grasp(rotation, position, subsegment).fitted


@dataclass(frozen=True)
class ManipulationPlan:
    """A verified manipulation plan.

    Attributes:
        planner: Which algorithm made it.
        task: The task.
        settings: The settings used.
        trajectory: Object poses, fingertips and stratum labels at every sample.
        joints: The joint trajectory.
        report: The verifier's report (it passed).
        subsegments: Number of subsegments.
        surface: The object's surface (for fitted coordinates of the samples).
        extra: Planner-specific facts (e.g. the chosen strata orders).
    """

    planner: str
    task: RotationTask
    settings: PlannerSettings
    trajectory: FittedTrajectory
    joints: JointTrajectory
    report: VerificationReport
    subsegments: int
    surface: Any
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def phases(self) -> tuple[Phase, ...]:
        """The phases, in order."""
        return self.trajectory.phases

    def phase_counts(self) -> dict[str, int]:
        """Number of phases of each kind."""
        out: dict[str, int] = {}
        for ph in self.phases:
            out[ph.kind] = out.get(ph.kind, 0) + 1
        return out

    @property
    def setup_joint_names(self) -> list[tuple[str, ...]]:
        """Joint names per finger, in the order of the configuration vector."""
        return list(self.extra.get("joint_names", []))

    def export(self, path: Any) -> Any:
        """Write the plan to ``.json``, ``.npz`` or ``.csv`` (atomically); returns the path."""
        from fingerplan.manipulation.export import export_plan

        return export_plan(self, path)

    def fitted_coordinates(self, finger: int) -> FloatArray:
        """``(u, v, z)`` of a fingertip at every sample (exact projection, ``v`` unwrapped), ``(N, 3)``."""
        out = np.array([self.surface.point_to_fitted(p) for p in self.trajectory.tips[:, finger - 1]])
        out[:, 1] = np.unwrap(out[:, 1])
        return out


# ---------------------------------------------------------------------------------------
# Phase builders
# ---------------------------------------------------------------------------------------
Path = Callable[[float], FloatArray]


def _constant(value: FloatArray) -> Path:
    return lambda s: value.copy()


def _segment(a: FloatArray, b: FloatArray) -> Path:
    """The straight line from ``a`` to ``b``."""
    return lambda s: a + s * (b - a)


def _fitted_segment(surface: Any, a: FloatArray, b: FloatArray) -> Path:
    """The point of fitted coordinates moving linearly from ``a`` to ``b``."""
    return lambda s: surface.fitted_to_point(a + s * (b - a))


def _about_axis(k: int, angle: float, r0: FloatArray) -> Path:
    """A flow of omega_k: rotation about palm axis ``k`` by ``s * angle``, applied to ``r0``."""
    return lambda s: _axis_rotation(k, s * angle) @ r0


def _geodesic(r0: FloatArray, rel: FloatArray) -> Path:
    """The desired rotation: about the fixed axis of ``rel`` by ``s * |rel|``."""
    return lambda s: np.asarray(pin.exp3(s * rel) @ r0, dtype=float)


def _axis_rotation(k: int, angle: float) -> FloatArray:
    e = np.zeros(3)
    e[k] = angle
    return np.asarray(pin.exp3(e), dtype=float)


def _object_phase(
    r0: FloatArray,
    p0: FloatArray,
    rot: Callable[[float], FloatArray],
    duration: float,
    inputs: tuple[str, ...],
    sub: int,
) -> Phase:
    return Phase("object", "S1234", duration, inputs, sub, rotation=rot, position=_constant(p0))


def _stratum_without(finger: int, nf: int) -> str:
    return "S" + "".join(str(j) for j in range(1, nf + 1) if j != finger)


def _unwrap_to(v_target: float, v_ref: float) -> float:
    return v_ref + float(np.mod(v_target - v_ref + np.pi, 2 * np.pi) - np.pi)


def _stratified_phases(
    setup: ManipulationSetup,
    r0: FloatArray,
    p0: FloatArray,
    uvz0: FloatArray,
    r1: FloatArray,
    uv1: FloatArray,
    settings: PlannerSettings,
    sub: int,
) -> tuple[list[Phase], FloatArray, FloatArray]:
    """Algorithm 7 for one subsegment: Algorithm 6 on the fitted system, turned into phases."""
    target = uvz0.copy()
    target[:, 0] = uv1[:, 0]
    target[:, 1] = [_unwrap_to(v, v0) for v, v0 in zip(uv1[:, 1], uvz0[:, 1])]
    target[:, 2] = 0.0
    x_i = fitted_state(p0, np.zeros(3), uvz0)
    x_f = fitted_state(p0, rotation_angles(r1 @ r0.T), target)
    plan = plan_stratified(
        setup.fitted,
        np.array([x_i, x_f]),
        t_f=settings.lift_time,
        off_input=settings.lift_height / settings.lift_time,
        adaptive=False,
    )
    surf = setup.surface
    phases: list[Phase] = []
    r, p, uvz = r0.copy(), p0.copy(), uvz0.copy()
    for f in plan.flows:
        if f.time == 0.0:
            continue
        name, par = f.field.name, f.parameter
        if name in ("vx", "vy", "vz"):
            k = "xyz".index(name[1])
            rr, pp = r.copy(), p.copy()
            step = np.eye(3)[k] * par
            phases.append(
                Phase(
                    "object",
                    f.stratum or "S1234",
                    f.time,
                    (name,),
                    sub,
                    rotation=_constant(rr),
                    position=_segment(pp, pp + step),
                )
            )
            p = p + step
        elif name in ("wx", "wy", "wz"):
            k = "xyz".index(name[1])
            rr = r.copy()
            phases.append(_object_phase(rr, p, _about_axis(k, par, rr), f.time, (name,), sub))
            r = _axis_rotation(k, par) @ rr
        else:
            i = int(name[2:])
            coord = "uvz".index(name[1])
            start = uvz[i - 1].copy()
            end = start.copy()
            end[coord] += par
            kind = "move" if coord < 2 else ("lift" if par > 0 else "land")
            phases.append(
                Phase(
                    kind,
                    f.stratum or "",
                    f.time,
                    (name,),
                    sub,
                    finger=i,
                    path=_fitted_segment(surf, start, end),
                    touching_start=kind == "lift",
                    touching_end=kind == "land",
                )
            )
            uvz[i - 1] = end
    err = float(np.linalg.norm(pin.log3(r @ r1.T)))
    if err > 1e-12:
        raise PlanningError(f"subsegment {sub}: the object flows miss the target orientation by {err:.2e} rad")
    return phases, r, uvz


def _straight_relocation(a_uv: FloatArray, b_uv: FloatArray, setup: ManipulationSetup, settings: PlannerSettings):
    """Three straight segments: up the normal, across, down the normal (object frame)."""
    surf = setup.surface
    a, na = surf.point(*a_uv), surf.normal(*a_uv)
    b, nb = surf.point(*b_uv), surf.normal(*b_uv)
    h = settings.lift_height
    for _ in range(30):
        pa, pb = a + h * na, b + h * nb
        clear = min(float(surf.point_to_fitted(pa + s * (pb - pa))[2]) for s in np.linspace(0.0, 1.0, 41))
        if clear >= 0.5 * settings.lift_height:
            break
        h *= 1.3
    else:
        raise PlanningError("no height makes the straight relocation miss the object")
    across = float(np.linalg.norm(pb - pa)) / settings.finger_speed
    t_lift = settings.lift_time * h / settings.lift_height
    return [
        ("lift", t_lift, _segment(a, pa)),
        ("relocate", max(across, settings.dt), _segment(pa, pb)),
        ("land", t_lift, _segment(pb, b)),
    ]


def _constant_distance_relocation(
    a_uv: FloatArray, b_uv: FloatArray, setup: ManipulationSetup, settings: PlannerSettings
):
    """Up the normal, then ``(u, v)`` linearly at constant height, then down (object frame)."""
    surf = setup.surface
    h = settings.lift_height
    a = np.array([a_uv[0], a_uv[1], 0.0])
    b = np.array([b_uv[0], _unwrap_to(b_uv[1], a_uv[1]), 0.0])
    length = sum(
        float(
            np.linalg.norm(
                surf.fitted_to_point(a + (j + 1) / 20 * (b - a)) - surf.fitted_to_point(a + j / 20 * (b - a))
            )
        )
        for j in range(20)
    )
    up = np.array([0.0, 0.0, h])
    return [
        ("lift", settings.lift_time, _fitted_segment(surf, a, a + up)),
        (
            "move",
            max(length / settings.finger_speed, settings.dt),
            _fitted_segment(surf, a + up, b + up),
        ),
        ("land", settings.lift_time, _fitted_segment(surf, b + up, b)),
    ]


_RELOCATIONS: dict[str, FingerPath] = {"straight": _straight_relocation, "constant": _constant_distance_relocation}


def _finger_phases(
    finger: int,
    a_uv: FloatArray,
    b_uv: FloatArray,
    setup: ManipulationSetup,
    settings: PlannerSettings,
    sub: int,
    path: FingerPath | None = None,
) -> list[Phase]:
    nf = setup.hand.num_fingers
    pieces = (path or _RELOCATIONS[settings.relocation])(a_uv, b_uv, setup, settings)
    stratum = _stratum_without(finger, nf)
    out = []
    for j, (kind, duration, fn) in enumerate(pieces):
        out.append(
            Phase(
                kind,
                stratum,
                float(duration),
                (f"p{finger}",),
                sub,
                finger=finger,
                path=fn,
                touching_start=j == 0,
                touching_end=j == len(pieces) - 1,
            )
        )
    return out


# ---------------------------------------------------------------------------------------
# Planners
# ---------------------------------------------------------------------------------------
def _subsegment_poses(task: RotationTask, settings: PlannerSettings) -> list[FloatArray]:
    n = max(1, math.ceil(abs(task.angle) / settings.max_step - 1e-12))
    return [task.rotation_at(j / n) for j in range(n + 1)]


def _finish(
    planner: str,
    setup: ManipulationSetup,
    task: RotationTask,
    settings: PlannerSettings,
    phases: list[Phase],
    uvz0: FloatArray,
    q0: FloatArray,
    subsegments: int,
    extra: dict[str, Any] | None = None,
) -> ManipulationPlan:
    surf = setup.surface
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    traj = sample_phases(
        phases,
        task.rotation0,
        task.position,
        tips0,
        "S" + "".join(str(f.index) for f in setup.hand.fingers),
        settings.dt,
    )
    joints = joint_trajectory(setup.hand, traj, q0)
    report = verify_plan(setup.model, traj, joints, task.goal_rotation, task.position)
    report.raise_if_failed()
    info = dict(extra or {})
    info["joint_names"] = [f.joint_names for f in setup.hand.fingers]
    return ManipulationPlan(planner, task, settings, traj, joints, report, subsegments, surf, info)


def _initial(setup: ManipulationSetup, task: RotationTask) -> tuple[FloatArray, FloatArray]:
    grasp = setup.thesis_grasp(task.rotation0, task.position, 0)
    return grasp.fitted, grasp.q


def plan_fitted_stratified(
    task: RotationTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 7 on the thesis task (see the module documentation).

    Raises:
        GraspUnreachableError: no grasp under the contact rule at a subsegment end.
        TransformError: the joints cannot follow (reach, singularity, limits).
        VerificationError: the replay fails a check.
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task)
    poses = _subsegment_poses(task, settings)
    phases: list[Phase] = []
    r, uvz = task.rotation0, uvz0.copy()
    for j in range(1, len(poses)):
        target = setup.thesis_contacts(poses[j], task.position, j)
        ph, r, uvz = _stratified_phases(setup, r, task.position, uvz, poses[j], target, settings, j)
        phases.extend(ph)
    return _finish("fitted stratified (Algorithm 7)", setup, task, settings, phases, uvz0, q0, len(poses) - 1)


def _snapshot_fraction(
    setup: ManipulationSetup, task: RotationTask, start: float, contacts: FloatArray, settings: PlannerSettings
) -> float:
    """Algorithm 8's snapshot: the largest step (<= max_step) before a fingertip nears its quadrant border."""
    total = abs(task.angle)
    limit = min(1.0, start + settings.max_step / total)
    surf = setup.surface
    local = np.array([surf.fitted_to_point(c) for c in contacts])
    r_start = task.rotation_at(start)
    grid = np.linspace(start, limit, 61)[1:]
    best = start
    for frac in grid:
        r = task.rotation_at(frac) @ r_start.T
        for f, c in zip(setup.hand.fingers, local):
            p = task.position + r @ (r_start @ c)
            qx, qy = f.quadrant or (0, 0)
            if min(p[0] * qx, p[1] * qy) < settings.quadrant_margin:
                return best
        best = float(frac)
    return best


def plan_semi_stratified(
    task: RotationTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 8 on the thesis task (see the module documentation).

    Raises:
        GraspUnreachableError, TransformError, VerificationError: as for
            :func:`plan_fitted_stratified`.
        PlanningError: a snapshot cannot advance (a fingertip is already at its border).
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task)
    phases: list[Phase] = []
    r, uvz = task.rotation0, uvz0.copy()
    frac, sub = 0.0, 0
    while frac < 1.0 - 1e-12:
        sub += 1
        nxt = _snapshot_fraction(setup, task, frac, uvz, settings)
        if nxt <= frac:
            raise PlanningError(f"subsegment {sub}: a fingertip is at its quadrant border; no snapshot can advance")
        r1 = task.rotation_at(nxt)
        ph, r, uvz = _stratified_phases(setup, r, task.position, uvz, r1, uvz, settings, sub)
        phases.extend(ph)
        target = setup.thesis_contacts(r1, task.position, sub)
        for f in setup.hand.fingers:
            i = f.index
            phases.extend(_finger_phases(i, uvz[i - 1, :2], target[i - 1, :2], setup, settings, sub))
            uvz[i - 1] = target[i - 1]
        frac = nxt
    return _finish("fitted semi-stratified (Algorithm 8)", setup, task, settings, phases, uvz0, q0, sub)


def _angle_between(r_a: FloatArray, r_b: FloatArray) -> float:
    return float(np.linalg.norm(pin.log3(r_a @ r_b.T)))


def strata_order_cost(order: Sequence[int], r0: FloatArray, r1: FloatArray, uv0: FloatArray, uv1: FloatArray) -> float:
    r"""Eq. (4.30)-(4.32): summed distance of the basis points to the desired trajectory.

    ``order`` lists the groups: 0 is the object (stratum S1234), ``i`` is finger ``i``'s
    stratum. Each group's time is the sum of its flow times (object: the fixed-axis
    angles; finger: :math:`|\Delta u| + |\Delta v|`); the desired trajectory goes
    linearly in time from the start to the goal (the rotation along its geodesic). The
    distance of a state to the trajectory point at the same time is
    :math:`\sqrt{\angle(R, R_d)^2 + \sum_i \|(u, v)_i - (u, v)_{d,i}\|^2}`.
    """
    times = {0: float(np.sum(np.abs(rotation_angles(r1 @ r0.T))))}
    for i in range(1, uv0.shape[0] + 1):
        times[i] = float(np.sum(np.abs(uv1[i - 1] - uv0[i - 1])))
    total = sum(times.values())
    rel = pin.log3(r1 @ r0.T)
    r, uv, t, cost = r0, uv0.copy(), 0.0, 0.0
    for g in order:
        t += times[g]
        if g == 0:
            r = r1
        else:
            uv[g - 1] = uv1[g - 1]
        s = t / total if total > 0 else 1.0
        r_d = pin.exp3(s * rel) @ r0
        uv_d = uv0 + s * (uv1 - uv0)
        cost += math.sqrt(_angle_between(r, r_d) ** 2 + float(np.sum((uv - uv_d) ** 2)))
    return cost


def plan_decomposed(
    task: RotationTask,
    setup: ManipulationSetup | None = None,
    settings: PlannerSettings | None = None,
    finger_path: FingerPath | None = None,
) -> ManipulationPlan:
    """Algorithm 9 on the thesis task (see the module documentation).

    Args:
        task: The rotation task.
        setup: Hand and object.
        settings: Planner settings.
        finger_path: The free fingertip path between two surface points (default: the
            ``settings.relocation`` strategy); it must stay above the surface.

    Raises:
        GraspUnreachableError, TransformError, VerificationError: as for
            :func:`plan_fitted_stratified`.
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task)
    poses = _subsegment_poses(task, settings)
    nf = setup.hand.num_fingers
    phases: list[Phase] = []
    uvz = uvz0.copy()
    orders = []
    for j in range(1, len(poses)):
        r0, r1 = poses[j - 1], poses[j]
        target = setup.thesis_contacts(r1, task.position, j)
        uv0 = uvz[:, :2].copy()
        uv1 = target[:, :2].copy()
        uv1[:, 1] = [_unwrap_to(v, v0) for v, v0 in zip(uv1[:, 1], uv0[:, 1])]
        best = min(itertools.permutations(range(nf + 1)), key=lambda o: strata_order_cost(o, r0, r1, uv0, uv1))
        orders.append(best)
        rel = pin.log3(r1 @ r0.T)
        duration = float(np.linalg.norm(rel)) / math.radians(30.0)
        for g in best:
            if g == 0:
                phases.append(
                    _object_phase(
                        r0,
                        task.position,
                        _geodesic(r0, rel),
                        duration,
                        ("wx", "wy", "wz"),
                        j,
                    )
                )
            else:
                phases.extend(_finger_phases(g, uvz[g - 1, :2], uv1[g - 1], setup, settings, j, finger_path))
                uvz[g - 1] = [uv1[g - 1, 0], uv1[g - 1, 1], 0.0]
    return _finish(
        "fitted decomposed (Algorithm 9)",
        setup,
        task,
        settings,
        phases,
        uvz0,
        q0,
        len(poses) - 1,
        {"strata_orders": orders},
    )
