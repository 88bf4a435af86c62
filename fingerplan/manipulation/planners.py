r"""The fitted manipulation planners of thesis Section 4.2 and the task they solve.

All three plan an object task (:mod:`fingerplan.manipulation.tasks`) in subsegments. At
the end of every subsegment the contacts are back where the lines :math:`x = \pm y` of
the palm plane :math:`z = 0` meet the object in its new pose (the thesis' contact rule),
or at contacts chosen by :func:`~fingerplan.manipulation.contact_selection.select_contacts`
(``PlannerSettings(contacts="selected")``), or at the task's final contacts. Every plan is
turned into joint trajectories and checked by
:func:`~fingerplan.manipulation.verify.verify_plan`; a planner returns only a plan that
passes, and raises otherwise.

* :func:`plan_fitted_stratified` (Algorithm 7): the stratified planner (Algorithm 6) on
  the fitted system: one fictitious input at a time, the object flows (fixed-axis
  rotations x, y, z) first, then for each finger, in the order of the BSS fields: lift,
  move along ``u``, then ``v`` at constant height, land.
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
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive
from fingerplan.core.strata import StratifiedSystem
from fingerplan.core.stratified import plan_stratified
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    PathError,
    PlanningError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.contact_selection import relocations_hold, stable_relocation_order
from fingerplan.manipulation.fitted import fitted_state, fitted_system, rotation_angles
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.trajectory import FittedTrajectory, JointTrajectory, Phase, joint_trajectory, sample_phases
from fingerplan.manipulation.verify import VerificationReport, verify_plan
from fingerplan.model.contacts import ContactModel, GraspedObject
from fingerplan.model.grasp import Grasp, thesis_grasp
from fingerplan.model.hand import Hand, load_thesis_hand
from fingerplan.model.surfaces import egg

__all__ = [
    "PLANNERS",
    "FingerPath",
    "ManipulationPlan",
    "ManipulationSetup",
    "PlannerSettings",
    "plan_decomposed",
    "plan_fitted_stratified",
    "plan_semi_stratified",
    "strata_order_cost",
]

Relocation = Literal["straight", "constant"]
#: A free fingertip path: ``(a_uv, b_uv, setup, settings) -> [(kind, duration, s -> point), ...]`` (object frame).
FingerPath = Callable[[FloatArray, FloatArray, "ManipulationSetup", "PlannerSettings"], list[tuple[str, float, Any]]]


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs shared by the planners.

    Attributes:
        max_step: Largest rotation of one subsegment [rad]. With the thesis hand's
            0.02 m link capsules, steps much above 2 degrees about (1, 1, 1) make finger
            3's last link cut into the egg while the contacts are held.
        max_translation: Largest translation of one subsegment [m].
        dt: Sample spacing of the trajectories [s].
        lift_height: Height of a lifted fingertip above the surface [m].
        lift_time: Duration of a lift or a landing (moving-off flow) [s].
        finger_speed: Speed of a free fingertip across the surface [m/s] (Algorithms 8, 9).
        relocation: ``"straight"`` (three segments) or ``"constant"`` (constant distance).
        quadrant_margin: Algorithm 8 snapshots before a fingertip comes this close to
            its quadrant's border [m].
        contacts: The contacts at the subsegment ends: ``"thesis"`` (x = +-y, z = 0) or
            ``"selected"`` (:func:`~fingerplan.manipulation.contact_selection.select_contacts`).
        relocation_order: ``"stable"`` relocates the fingers in the first order (1, 2, 3, 4
            first) whose three-finger grasps all hold the weight
            (:func:`~fingerplan.manipulation.contact_selection.stable_relocation_order`);
            ``"thesis"`` always uses 1, 2, 3, 4 and leaves the check to the verifier. In
            Algorithm 7 the order is that of the finger fields in the fitted system's BSS
            (:meth:`ManipulationSetup.fitted_for`). The decomposed planner skips strata
            orders whose grasps would not hold.
    """

    max_step: float = math.radians(2.0)
    max_translation: float = 0.02
    dt: float = 0.02
    lift_height: float = 0.05
    lift_time: float = 0.25
    finger_speed: float = 0.5
    relocation: Relocation = "constant"
    quadrant_margin: float = 0.05
    contacts: Literal["thesis", "selected"] = "thesis"
    relocation_order: Literal["stable", "thesis"] = "stable"

    def __post_init__(self) -> None:
        for name in (
            "max_step",
            "max_translation",
            "dt",
            "lift_height",
            "lift_time",
            "finger_speed",
            "quadrant_margin",
        ):
            as_positive(name, getattr(self, name))
        if self.relocation_order not in ("stable", "thesis"):
            raise InvalidInputError(f"relocation_order must be 'stable' or 'thesis', got {self.relocation_order!r}")
        if self.contacts not in ("thesis", "selected"):
            raise InvalidInputError(f"contacts must be 'thesis' or 'selected', got {self.contacts!r}")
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
        self._fitted: dict[tuple[int, ...], StratifiedSystem] = {}

    @property
    def fitted(self) -> StratifiedSystem:
        """The fitted stratified system of this hand, fingers relocated 1, 2, ..., n (built on first use)."""
        return self.fitted_for(tuple(f.index for f in self.hand.fingers))

    def fitted_for(self, finger_order: Sequence[int]) -> StratifiedSystem:
        """The fitted system whose BSS relocates the fingers in ``finger_order`` (cached)."""
        key = tuple(int(i) for i in finger_order)
        if key not in self._fitted:
            self._fitted[key] = fitted_system(self.hand.num_fingers, key)
        return self._fitted[key]

    @property
    def surface(self) -> Any:
        """The object's surface."""
        return self.obj.surface

    def check_bases_clear(self, task: ObjectTask, ends: Sequence[float]) -> None:
        """Refuse a task whose object comes nearer a finger's base than the finger's link radius.

        Checked at the subsegment ends ``ends`` (path parameters) and their midpoints.

        A base inside (or against) the object leaves no joint angles with the links clear,
        whatever the contacts: e.g. a half turn about (1, 1, 1) with the egg centred at the
        palm origin puts finger 1's base 0.15 m inside it.

        Raises:
            GraspUnreachableError: names the finger, the path parameter and the distance.
        """
        for f in self.hand.fingers:
            radius = self.model.link_radius(f.index)
            base = f.base.translation
            samples = [(0, ends[0])] + [
                (k, s) for k in range(1, len(ends)) for s in ((ends[k - 1] + ends[k]) / 2, ends[k])
            ]
            for k, s in samples:
                pose = pin.SE3(task.rotation_at(s), task.position_at(s))
                d, _ = self.obj.coal_distance(base, pose)
                if d < radius:
                    raise GraspUnreachableError(
                        f.index,
                        k,
                        f"at s = {s:.4g} of the task the object is {d:.3f} m from the finger's base (its links are "
                        f"{radius} m thick): no grasp exists there; move the object away from the base (e.g. raise it)",
                    )

    def thesis_grasp(self, rotation: FloatArray, position: FloatArray, subsegment: int) -> Grasp:
        """The x = +-y, z = 0 contacts at a pose and the elbow-down joints that reach them.

        Raises:
            GraspUnreachableError: a finger cannot reach its contact, or one of its links
                would touch the object there (the finger is named), or the contacts do not
                exist (the palm origin is outside the object, or on a pole).
        """
        pose = pin.SE3(rotation, position)
        try:
            grasp = thesis_grasp(self.hand, self.obj, pose, "down")
        except (UnreachableError, JointLimitError, SingularConfigurationError) as exc:
            raise GraspUnreachableError(exc.finger, subsegment, str(exc)) from exc
        except (PlanningError, DomainError) as exc:
            raise GraspUnreachableError(0, subsegment, str(exc)) from exc
        rep = self.model.clearances(grasp.q, pose)
        link = min(rep.link_object, key=rep.link_object.__getitem__)
        if rep.link_object[link] <= 0.0:
            finger = int(link[1]) if link[:1] == "f" and link[1:2].isdigit() else 0
            raise GraspUnreachableError(
                finger, subsegment, f"link {link} would be {rep.link_object[link]:.4f} m into the object at its contact"
            )
        return grasp

    def grasp(
        self,
        rotation: FloatArray,
        position: FloatArray,
        subsegment: int,
        rule: str = "thesis",
        lookahead: Sequence[tuple[FloatArray, FloatArray]] = (),
        previous: FloatArray | None = None,
        orders: Sequence[Sequence[int]] | None = None,
        relocation_poses: Sequence[tuple[FloatArray, FloatArray]] = (),
    ) -> Grasp:
        """The grasp at a pose by the contact ``rule`` (``"thesis"`` or ``"selected"``).

        ``lookahead``: later poses the selected contacts must still be held at;
        ``previous``: the contacts held now (the fingers must be able to move from them,
        at this pose and at ``relocation_poses``).
        """
        if rule == "selected":
            from fingerplan.manipulation.contact_selection import select_contacts

            return select_contacts(
                self,
                rotation,
                position,
                subsegment,
                lookahead=lookahead,
                previous=previous,
                orders=orders,
                relocation_poses=relocation_poses,
            )
        return self.thesis_grasp(rotation, position, subsegment)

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
    task: ObjectTask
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
    p1: FloatArray,
    uv1: FloatArray,
    settings: PlannerSettings,
    sub: int,
    finger_order: Sequence[int] | None = None,
) -> tuple[list[Phase], FloatArray, FloatArray]:
    """Algorithm 7 for one subsegment: Algorithm 6 on the fitted system, turned into phases.

    ``finger_order`` is the BSS order of the finger fields (default 1, 2, ..., n): the
    order in which the fingers relocate.
    """
    target = uvz0.copy()
    target[:, 0] = uv1[:, 0]
    target[:, 1] = [_unwrap_to(v, v0) for v, v0 in zip(uv1[:, 1], uvz0[:, 1])]
    target[:, 2] = 0.0
    x_i = fitted_state(p0, np.zeros(3), uvz0)
    x_f = fitted_state(p1, rotation_angles(r1 @ r0.T), target)
    system = setup.fitted if finger_order is None else setup.fitted_for(finger_order)
    plan = plan_stratified(
        system,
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
    err = float(np.linalg.norm(pin.log3(r @ r1.T))) + float(np.linalg.norm(p - p1))
    if err > 1e-12:
        raise PlanningError(f"subsegment {sub}: the object flows miss the target pose by {err:.2e}")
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
    surf = setup.surface
    a = surf.fitted_to_point([a_uv[0], a_uv[1], 0.0])
    b = surf.fitted_to_point([b_uv[0], b_uv[1], 0.0])
    _check_finger_path(pieces, a, b, surf, finger, sub, _clearance(settings))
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
def _check_finger_path(
    pieces: list[tuple[str, float, Any]],
    a: FloatArray,
    b: FloatArray,
    surface: Any,
    finger: int,
    sub: int,
    clearance: float,
) -> None:
    """A relocation path must start at ``a``, end at ``b``, be continuous and stay above the surface."""
    if not pieces:
        raise PathError(finger, sub, "the path has no pieces")
    ends = [pieces[0][2](0.0), *(fn(1.0) for _, _, fn in pieces)]
    starts = [fn(0.0) for _, _, fn in pieces]
    if np.linalg.norm(ends[0] - a) > 1e-9 or np.linalg.norm(ends[-1] - b) > 1e-9:
        raise PathError(finger, sub, f"the path must run from {a.tolist()} to {b.tolist()}")
    for j in range(1, len(pieces)):
        if np.linalg.norm(starts[j] - ends[j]) > 1e-9:
            raise PathError(finger, sub, f"piece {j + 1} does not start where piece {j} ends")
    for j, (kind, duration, fn) in enumerate(pieces):
        if not np.isfinite(duration) or duration <= 0.0:
            raise PathError(finger, sub, f"piece {j + 1} ({kind}) has duration {duration!r}")
        for s in np.linspace(0.0, 1.0, 21):
            if (j == 0 and s == 0.0) or (j == len(pieces) - 1 and s == 1.0):
                continue
            z = float(surface.point_to_fitted(fn(s))[2])
            if z < clearance:
                raise PathError(
                    finger, sub, f"piece {j + 1} ({kind}) comes within {z:.3g} m of the object at s = {s:.3g}"
                )


def _ends(task: ObjectTask, settings: PlannerSettings) -> list[float]:
    return task.fractions(settings.max_step, settings.max_translation)


def _targets(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: PlannerSettings,
    frac: float,
    sub: int,
    last: bool,
    current: FloatArray | None = None,
    orders: Sequence[Sequence[int]] | None = None,
    relocation_poses: Sequence[tuple[FloatArray, FloatArray]] = (),
) -> FloatArray:
    """Contacts at the end of a subsegment: the contact rule, or the task's final contacts at the end."""
    r, p = task.rotation_at(frac), task.position_at(frac)
    if not last or task.final_contacts is None:
        look = _lookahead(task, settings, frac)
        return setup.grasp(r, p, sub, settings.contacts, look, current, orders, relocation_poses).fitted
    fc = task.final_contacts
    nf = setup.hand.num_fingers
    if fc.shape[0] != nf:
        raise DomainError(f"{fc.shape[0]} final contacts given for {nf} fingers", fc)
    out = np.zeros((nf, 3))
    pose = pin.SE3(r, p)
    for f in setup.hand.fingers:
        u, v = fc[f.index - 1]
        try:
            uu, vv = setup.surface.check_uv(u, v)
        except DomainError as exc:
            raise DomainError(f"final contact of finger {f.index}: {exc}", fc) from exc
        out[f.index - 1] = (uu, vv, 0.0)
        point = pose.act(setup.surface.fitted_to_point(out[f.index - 1]))
        if f.quadrant is not None and setup.hand.quadrant_of(point) != f.index:
            raise DomainError(
                f"final contact of finger {f.index} at {np.round(point, 4).tolist()} (palm frame) is outside its "
                f"quadrant (signs {f.quadrant})",
                fc,
            )
        try:
            setup.hand.inverse_kinematics(f.index, point, branch="down")
        except (UnreachableError, JointLimitError, SingularConfigurationError) as exc:
            raise GraspUnreachableError(f.index, sub, str(exc)) from exc
    return out


def _lookahead(task: ObjectTask, settings: PlannerSettings, frac: float) -> list[tuple[FloatArray, FloatArray]]:
    """The next subsegment's middle and end poses (where contacts chosen now must still hold)."""
    fr = _ends(task, settings)
    step = fr[1] if len(fr) > 1 else 1.0
    out = []
    for f in (frac + 0.5 * step, frac + step):
        if f <= 1.0 + 1e-12:
            f = min(f, 1.0)
            out.append((task.rotation_at(f), task.position_at(f)))
    return out


def _clearance(settings: PlannerSettings) -> float:
    """Smallest admissible distance of a free fingertip from the object between lift-off and landing [m]."""
    return 0.02 * settings.lift_height


def _finish(
    planner: str,
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: PlannerSettings,
    phases: list[Phase],
    uvz0: FloatArray,
    q0: FloatArray,
    subsegments: int,
    extra: dict[str, Any] | None = None,
) -> ManipulationPlan:
    surf = setup.surface
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    t0 = time.perf_counter()
    traj = sample_phases(
        phases,
        task.rotation0,
        task.position0,
        tips0,
        "S" + "".join(str(f.index) for f in setup.hand.fingers),
        settings.dt,
    )
    t1 = time.perf_counter()
    joints = joint_trajectory(setup.hand, traj, q0)
    t2 = time.perf_counter()
    report = verify_plan(
        setup.model, traj, joints, task.goal_rotation, task.goal_position, min_free_clearance=_clearance(settings)
    )
    t3 = time.perf_counter()
    report.raise_if_failed()
    info = dict(extra or {})
    info["joint_names"] = [f.joint_names for f in setup.hand.fingers]
    info["timing_s"] = {"sample": t1 - t0, "transform": t2 - t1, "verify": t3 - t2}
    return ManipulationPlan(planner, task, settings, traj, joints, report, subsegments, surf, info)


def _initial(setup: ManipulationSetup, task: ObjectTask, settings: PlannerSettings) -> tuple[FloatArray, FloatArray]:
    setup.check_bases_clear(task, _ends(task, settings))
    grasp = setup.grasp(task.rotation0, task.position0, 0, settings.contacts, _lookahead(task, settings, 0.0))
    return grasp.fitted, grasp.q


def plan_fitted_stratified(
    task: ObjectTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 7 (see the module documentation).

    Raises:
        GraspUnreachableError: no grasp under the contact rule at a subsegment end.
        DomainError: final contacts outside the surface chart (at a pole).
        TransformError: the joints cannot follow (reach, singularity, limits).
        VerificationError: the replay fails a check.
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task, settings)
    fr = _ends(task, settings)
    phases: list[Phase] = []
    r, p, uvz = task.rotation0, task.position0, uvz0.copy()
    default = tuple(f.index for f in setup.hand.fingers)
    stable = settings.relocation_order == "stable"
    for j in range(1, len(fr)):
        # Algorithm 7 relocates the fingers in the order of the BSS fields: 1, 2, 3, 4, or
        # (relocation_order="stable") the BSS ordered so that every grasp holds.
        target = _targets(setup, task, settings, fr[j], j, j == len(fr) - 1, uvz, None if stable else [default])
        r1, p1 = task.rotation_at(fr[j]), task.position_at(fr[j])
        order = stable_relocation_order(setup, r1, p1, uvz, target, j) if stable else default
        ph, r, uvz = _stratified_phases(setup, r, p, uvz, r1, p1, target, settings, j, order)
        p = p1
        phases.extend(ph)
    return _finish("fitted stratified (Algorithm 7)", setup, task, settings, phases, uvz0, q0, len(fr) - 1)


def _snapshot_fraction(
    setup: ManipulationSetup, task: ObjectTask, start: float, contacts: FloatArray, settings: PlannerSettings
) -> float:
    """Algorithm 8's snapshot: the largest step (within the limits) before a fingertip nears its quadrant border."""
    fr = _ends(task, settings)
    limit = min(1.0, start + fr[1])
    surf = setup.surface
    local = np.array([surf.fitted_to_point(c) for c in contacts])
    best = start
    for frac in np.linspace(start, limit, 61)[1:]:
        pose = pin.SE3(task.rotation_at(frac), task.position_at(frac))
        for f, c in zip(setup.hand.fingers, local):
            tip = pose.act(c)
            qx, qy = f.quadrant or (0, 0)
            if min(tip[0] * qx, tip[1] * qy) < settings.quadrant_margin:
                return best
        best = float(frac)
    return best


def plan_semi_stratified(
    task: ObjectTask, setup: ManipulationSetup | None = None, settings: PlannerSettings | None = None
) -> ManipulationPlan:
    """Algorithm 8 (see the module documentation).

    Raises:
        GraspUnreachableError, DomainError, TransformError, VerificationError: as for
            :func:`plan_fitted_stratified`.
        PathError: a relocation path cannot clear the object.
        PlanningError: a snapshot cannot advance (a fingertip is already at its border).
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task, settings)
    phases: list[Phase] = []
    r, p, uvz = task.rotation0, task.position0, uvz0.copy()
    frac, sub = 0.0, 0
    while frac < 1.0 - 1e-12:
        sub += 1
        nxt = _snapshot_fraction(setup, task, frac, uvz, settings)
        if nxt <= frac:
            raise PlanningError(f"subsegment {sub}: a fingertip is at its quadrant border; no snapshot can advance")
        if nxt > 1.0 - 1e-12:
            nxt = 1.0
        r1, p1 = task.rotation_at(nxt), task.position_at(nxt)
        ph, r, uvz = _stratified_phases(setup, r, p, uvz, r1, p1, uvz, settings, sub)
        p = p1
        phases.extend(ph)
        allowed = None if settings.relocation_order == "stable" else [tuple(f.index for f in setup.hand.fingers)]
        target = _targets(setup, task, settings, nxt, sub, nxt == 1.0, uvz, allowed)
        order = tuple(f.index for f in setup.hand.fingers)
        if settings.relocation_order == "stable":
            order = stable_relocation_order(setup, r1, p1, uvz, target, sub)
        for i in order:
            phases.extend(_finger_phases(i, uvz[i - 1, :2], target[i - 1, :2], setup, settings, sub))
            uvz[i - 1] = target[i - 1]
        frac = nxt
    return _finish("fitted semi-stratified (Algorithm 8)", setup, task, settings, phases, uvz0, q0, sub)


def _angle_between(r_a: FloatArray, r_b: FloatArray) -> float:
    return float(np.linalg.norm(pin.log3(r_a @ r_b.T)))


def strata_order_cost(
    order: Sequence[int],
    r0: FloatArray,
    r1: FloatArray,
    uv0: FloatArray,
    uv1: FloatArray,
    p0: FloatArray | None = None,
    p1: FloatArray | None = None,
) -> float:
    r"""Eq. (4.30)-(4.32): summed distance of the basis points to the desired trajectory.

    ``order`` lists the groups: 0 is the object (stratum S1234), ``i`` is finger ``i``'s
    stratum. Each group's time is the sum of its flow times (object: the fixed-axis
    angles; finger: :math:`|\Delta u| + |\Delta v|`); the desired trajectory goes
    linearly in time from the start to the goal (the rotation along its geodesic). The
    distance of a state to the trajectory point at the same time is
    :math:`\sqrt{\|p - p_d\|^2 + \angle(R, R_d)^2 + \sum_i \|(u, v)_i - (u, v)_{d,i}\|^2}`
    (positions default to zero).
    """
    pa = np.zeros(3) if p0 is None else np.asarray(p0, dtype=float)
    pb = pa if p1 is None else np.asarray(p1, dtype=float)
    times = {0: float(np.sum(np.abs(rotation_angles(r1 @ r0.T)))) + float(np.sum(np.abs(pb - pa)))}
    for i in range(1, uv0.shape[0] + 1):
        times[i] = float(np.sum(np.abs(uv1[i - 1] - uv0[i - 1])))
    total = sum(times.values())
    rel = pin.log3(r1 @ r0.T)
    r, p, uv, t, cost = r0, pa, uv0.copy(), 0.0, 0.0
    for g in order:
        t += times[g]
        if g == 0:
            r, p = r1, pb
        else:
            uv[g - 1] = uv1[g - 1]
        s = t / total if total > 0 else 1.0
        r_d = pin.exp3(s * rel) @ r0
        p_d = pa + s * (pb - pa)
        uv_d = uv0 + s * (uv1 - uv0)
        d2 = float(np.sum((p - p_d) ** 2)) + _angle_between(r, r_d) ** 2 + float(np.sum((uv - uv_d) ** 2))
        cost += math.sqrt(d2)
    return cost


def plan_decomposed(
    task: ObjectTask,
    setup: ManipulationSetup | None = None,
    settings: PlannerSettings | None = None,
    finger_path: FingerPath | None = None,
) -> ManipulationPlan:
    """Algorithm 9 (see the module documentation).

    Args:
        task: The object task; its path is followed exactly in the object phases.
        setup: Hand and object.
        settings: Planner settings.
        finger_path: The free fingertip path between two surface points, as
            ``(a_uv, b_uv, setup, settings) -> [(kind, duration, s -> point), ...]`` in
            the object frame (default: the ``settings.relocation`` strategy).

    Raises:
        PathError: a fingertip path that does not join its contacts or comes too close
            to the object (finger and subsegment named).
        GraspUnreachableError, DomainError, TransformError, VerificationError: as for
            :func:`plan_fitted_stratified`.
    """
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    uvz0, q0 = _initial(setup, task, settings)
    fr = _ends(task, settings)
    nf = setup.hand.num_fingers
    phases: list[Phase] = []
    uvz = uvz0.copy()
    orders = []
    for j in range(1, len(fr)):
        f0, f1 = fr[j - 1], fr[j]
        r0, r1 = task.rotation_at(f0), task.rotation_at(f1)
        p0, p1 = task.position_at(f0), task.position_at(f1)
        # Fingers may relocate before the object moves (at the start pose) or after it.
        target = _targets(setup, task, settings, f1, j, j == len(fr) - 1, uvz, None, [(r0, p0)])
        uv0 = uvz[:, :2].copy()
        uv1 = target[:, :2].copy()
        uv1[:, 1] = [_unwrap_to(v, v0) for v, v0 in zip(uv1[:, 1], uv0[:, 1])]
        ranked = sorted(
            itertools.permutations(range(nf + 1)), key=lambda o: strata_order_cost(o, r0, r1, uv0, uv1, p0, p1)
        )
        if settings.relocation_order == "stable":
            best = _first_stable_strata_order(setup, ranked, (r0, p0), (r1, p1), uvz, target, j)
        else:
            best = ranked[0]
        orders.append(best)
        angle = float(np.linalg.norm(pin.log3(r1 @ r0.T)))
        duration = max(angle / math.radians(30.0), float(np.linalg.norm(p1 - p0)) / 0.1, settings.dt)
        for g in best:
            if g == 0:
                phases.append(
                    Phase(
                        "object",
                        "S1234",
                        duration,
                        ("vx", "vy", "vz", "wx", "wy", "wz"),
                        j,
                        rotation=_along(task.rotation_at, f0, f1),
                        position=_along(task.position_at, f0, f1),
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
        len(fr) - 1,
        {"strata_orders": orders},
    )


def _first_stable_strata_order(
    setup: ManipulationSetup,
    ranked: list[tuple[int, ...]],
    start: tuple[FloatArray, FloatArray],
    end: tuple[FloatArray, FloatArray],
    old: FloatArray,
    new: FloatArray,
    sub: int,
) -> tuple[int, ...]:
    """The cheapest strata order (0 = object) whose grasps hold: fingers before 0 move at the start pose."""
    for order in ranked:
        k = order.index(0)
        if relocations_hold(setup, [(*start, order[:k]), (*end, order[k + 1 :])], old, new):
            return order
    raise GraspUnreachableError(0, sub, "no order of the strata keeps a stable three-finger grasp")


def _along(path: Callable[[float], FloatArray], f0: float, f1: float) -> Path:
    """The task's own path between two of its parameters."""
    return lambda s: path(f0 + s * (f1 - f0))


#: The planners by their command-line names.
PLANNERS: dict[str, Callable[..., ManipulationPlan]] = {
    "decomposed": plan_decomposed,
    "semi": plan_semi_stratified,
    "stratified": plan_fitted_stratified,
}
