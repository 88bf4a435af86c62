"""What the three planners share: subsegments, contact targets, and the finishing pipeline.

Every planner cuts its task into subsegments (`subsegment_ends()`), asks the contact
rule for the contacts at each subsegment end (`contact_targets()`, or the task's own
final contacts at the last one) and turns its phases into a verified plan with one
pipeline (`finish()`): sample the phases, transform them to joints
([`joint_trajectory()`][fingerplan.manipulation.transform.joint_trajectory]), verify
([`verify_plan()`][fingerplan.manipulation.verify.verify_plan]). A plan that fails verification is
never returned.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    PlanningTimeoutError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.contact_rules import GraspRequest
from fingerplan.manipulation.fitted import rotation_angles
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import FingerPath, free_clearance
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.manipulation.timing import time_parametrise
from fingerplan.manipulation.trajectory import Phase, axis_rotation, sample_phases
from fingerplan.manipulation.transform import joint_trajectory
from fingerplan.manipulation.verify import verify_plan

__all__ = [
    "SINGULAR_THRESHOLD",
    "contact_targets",
    "finish",
    "initial_grasp",
    "lookahead",
    "reporting_progress",
    "subsegment_ends",
]

Pose = tuple[FloatArray, FloatArray]

#: Smallest admissible singular value [m] of a finger Jacobian for the thesis hand (times the length scale).
SINGULAR_THRESHOLD = 1e-3


def subsegment_ends(task: ObjectTask, settings: PlannerSettings) -> list[float]:
    """Path parameters of the subsegment ends: equal steps within ``max_step`` and ``max_translation``."""
    return task.fractions(settings.max_step, settings.max_translation)


def lookahead(task: ObjectTask, settings: PlannerSettings, frac: float, axis_flows: bool = False) -> list[Pose]:
    """The next subsegment's middle and end poses (where contacts chosen now must still hold).

    The next subsegment ends one ``max_step`` further, or at the task's end. With
    ``axis_flows`` (Algorithms 7 and 8, whose object flows translate first and then turn
    the object about one palm axis at a time) the poses after the translation and half-way
    through and at the end of the x and y flows come first: that path leaves the straight
    one between the subsegment's ends.
    """
    fr = subsegment_ends(task, settings)
    end = min(frac + (fr[1] if len(fr) > 1 else 1.0), 1.0)
    if end <= frac + 1e-12:
        return []
    out = []
    r0, p1 = task.rotation_at(frac), task.position_at(end)
    if axis_flows:
        a, b, _ = rotation_angles(task.rotation_at(end) @ r0.T)
        rx = axis_rotation(0, a) @ r0
        turns = [axis_rotation(0, 0.5 * a) @ r0, rx, axis_rotation(1, 0.5 * b) @ rx, axis_rotation(1, b) @ rx]
        moved = not np.allclose(p1, task.position_at(frac))
        out.extend((r, p1) for r in ([r0] if moved else []) + turns)
    for f in (0.5 * (frac + end), end):
        out.append((task.rotation_at(f), task.position_at(f)))
    return out


def _final_contacts(setup: ManipulationSetup, task: ObjectTask, frac: float, sub: int) -> FloatArray:
    """The task's final contacts as fitted ``(u, v, 0)``, checked on the chart and for reach."""
    fc = task.final_contacts
    if fc is None:  # pragma: no cover - callers check
        raise DomainError("the task has no final contacts", fc)
    nf = setup.hand.num_fingers
    if fc.shape[0] != nf:
        raise DomainError(f"{fc.shape[0]} final contacts given for {nf} fingers", fc)
    out = np.zeros((nf, 3))
    pose = pin.SE3(task.rotation_at(frac), task.position_at(frac))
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
            setup.hand.inverse_kinematics(f.index, point)
        except (UnreachableError, JointLimitError, SingularConfigurationError) as exc:
            raise GraspUnreachableError(f.index, sub, str(exc)) from exc
    return out


def contact_targets(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: PlannerSettings,
    frac: float,
    sub: int,
    relocation: FingerPath,
    current: FloatArray | None = None,
    orders: Sequence[Sequence[int]] | None = None,
    relocation_poses: Sequence[Pose] = (),
    axis_flows: bool = False,
) -> FloatArray:
    """Fitted contacts ``(F, 3)`` at the end of subsegment ``sub`` (path parameter ``frac``).

    The task's final contacts at the end of the task, else the contact rule's, asked with
    the relocation path the planner will run, the lift height of ``settings`` and the
    `lookahead()` poses (``axis_flows``: Algorithm 7's).
    """
    check_time(sub)
    if frac >= 1.0 - 1e-12 and task.final_contacts is not None:
        return _final_contacts(setup, task, frac, sub)
    request = GraspRequest(
        task.rotation_at(frac),
        task.position_at(frac),
        sub,
        lookahead(task, settings, frac, axis_flows),
        current,
        orders,
        relocation_poses,
        relocation,
        settings.path_params,
    )
    return settings.contact_rule.grasp(setup, request).fitted


def initial_grasp(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: PlannerSettings,
    relocation: FingerPath,
    axis_flows: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """The fitted contacts and the joints at the start, after refusing tasks that reach a finger's base.

    ``axis_flows`` as for `lookahead()`.
    """
    setup.check_bases_clear(task, subsegment_ends(task, settings))
    request = GraspRequest(
        task.rotation0,
        task.position0,
        0,
        lookahead(task, settings, 0.0, axis_flows),
        relocation=relocation,
        params=settings.path_params,
    )
    grasp = settings.contact_rule.grasp(setup, request)
    return grasp.fitted, grasp.q


def prepare(task: Any, setup: Any | None, settings: Any | None) -> tuple[ManipulationSetup, PlannerSettings]:
    """Check a planner's arguments and fill in their defaults: the set-up and the resolved settings.

    Raises:
        InvalidInputError: a task, set-up or settings of the wrong type.
    """
    if not isinstance(task, ObjectTask):
        raise InvalidInputError(f"task must be an ObjectTask (e.g. from rotation_task), got {task!r}", task)
    if setup is not None and not isinstance(setup, ManipulationSetup):
        raise InvalidInputError(f"setup must be a ManipulationSetup, got {setup!r}", setup)
    if settings is not None and not isinstance(settings, PlannerSettings):
        raise InvalidInputError(f"settings must be PlannerSettings, got {settings!r}", settings)
    setup = setup or ManipulationSetup()
    settings = (settings or PlannerSettings()).resolved(setup.length_scale)
    _TOTAL.set(check_size(task, settings, setup.hand.num_fingers))
    budget = settings.time_budget
    _DEADLINE.set(None if budget is None else (time.monotonic() + budget, budget))
    return setup, settings


#: The running plan's deadline and budget (set by `prepare()`, read at every subsegment end).
_DEADLINE: contextvars.ContextVar[tuple[float, float] | None] = contextvars.ContextVar("deadline", default=None)


#: Who is told how the running plan proceeds (`reporting_progress()`), and its subsegments.
_PROGRESS: contextvars.ContextVar[Callable[[str, int, int], None] | None] = contextvars.ContextVar(
    "progress", default=None
)
_TOTAL: contextvars.ContextVar[int] = contextvars.ContextVar("subsegments", default=0)


@contextlib.contextmanager
def reporting_progress(callback: Callable[[str, int, int], None]) -> Iterator[None]:
    """Within the block, plans call ``callback(stage, done, total)`` as they proceed.

    ``stage`` is ``"subsegments"`` (``done`` of about ``total`` subsegment ends have their
    contacts; the total is estimated from the task's length and ``max_step``, and
    Algorithm 8 takes fewer, longer ones) or ``"verifying"`` (the phases are sampled,
    transformed to joints and replayed; ``done`` is 0, then 1 when the plan is verified).
    """
    token = _PROGRESS.set(callback)
    try:
        yield
    finally:
        _PROGRESS.reset(token)


def _report(stage: str, done: int, total: int) -> None:
    callback = _PROGRESS.get()
    if callback is not None:
        callback(stage, done, total)


def check_time(subsegment: int) -> None:
    """Stop the running plan if its time budget is spent (and report the subsegment done).

    Raises:
        PlanningTimeoutError: past the deadline that `prepare()` set.
    """
    _report("subsegments", subsegment, max(_TOTAL.get(), subsegment))
    deadline = _DEADLINE.get()
    if deadline is not None and time.monotonic() > deadline[0]:
        raise PlanningTimeoutError(deadline[1], subsegment)


def check_size(task: ObjectTask, settings: PlannerSettings, fingers: int) -> int:
    """Refuse a task that would need more subsegments or samples than the settings allow, before any work.

    Returns the number of subsegments it needs (about).

    The samples are estimated from below: every subsegment relocates each finger once,
    with a lift and a landing of ``lift_time`` each, sampled ``dt`` apart.

    Raises:
        DomainError: over ``settings.max_subsegments`` or ``settings.max_samples`` (the
            message says which and how to raise it).
    """
    steps = max(
        task.rotation_length / settings.max_step,
        task.translation_length / float(settings.max_translation or np.inf),
        1.0,
    )
    if not np.isfinite(steps) or steps > settings.max_subsegments:
        raise DomainError(
            f"the task needs about {steps:.3g} subsegments of at most {math.degrees(settings.max_step):g} deg; "
            f"the limit is {settings.max_subsegments:,} (PlannerSettings.max_subsegments)",
            steps,
        )
    per_relocation = 2 * math.ceil(settings.lift_time / settings.dt)
    samples = math.ceil(steps) * fingers * per_relocation
    if samples > settings.max_samples:
        raise DomainError(
            f"the plan would need at least {samples:,} samples ({math.ceil(steps)} subsegments at dt = "
            f"{settings.dt:g} s); the limit is {settings.max_samples:,} (raise PlannerSettings.max_samples, "
            "or the sample spacing dt)",
            samples,
        )
    return math.ceil(steps)


def finish(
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
    """Sample the phases, transform them to joints and verify: the verified plan.

    Raises:
        TransformError: the joints cannot follow (reach, singularity, limits, a branch jump).
        VerificationError: the replay fails a check.
    """
    surf = setup.surface
    tips0 = np.array([surf.fitted_to_point(c) for c in uvz0])
    _report("verifying", 0, 1)
    t0 = time.perf_counter()
    traj = sample_phases(
        phases, task.rotation0, task.position0, tips0, setup.bottom, settings.dt, setup.sample_resolution
    )
    t1 = time.perf_counter()
    threshold = SINGULAR_THRESHOLD * setup.length_scale
    joints = joint_trajectory(setup.hand, traj, q0, singular_threshold=threshold)
    traj, joints = time_parametrise(setup.hand, traj, joints, settings.time_law)
    t2 = time.perf_counter()
    report = verify_plan(
        setup.model,
        traj,
        joints,
        task.goal_rotation,
        task.goal_position,
        min_free_clearance=free_clearance(settings.path_params),
        singular_threshold=threshold,
        stability=setup.stability,
        motion=setup.motion_limits(settings.time_law.max_acceleration),
    )
    t3 = time.perf_counter()
    report.raise_if_failed()
    _report("verifying", 1, 1)
    return ManipulationPlan(
        planner,
        task,
        settings,
        traj,
        joints,
        report,
        subsegments,
        surf,
        tuple(f.joint_names for f in setup.hand.fingers),
        setup.spec(),
        dict(extra or {}),
        {"sample": t1 - t0, "transform": t2 - t1, "verify": t3 - t2},
    )
