"""What the three planners share: subsegments, contact targets, and the finishing pipeline.

Every planner cuts its task into subsegments (`subsegment_ends()`), asks the contact
rule for the contacts at each subsegment end (`contact_targets()`, or the task's own
final contacts at the last one), solves its phases as it makes them
([`Rollout`][fingerplan.manipulation.rollout.Rollout]: sampled, rolled or transformed to
joints, so that each relocation starts where the contacts rolled to) and turns the
result into a verified plan with one pipeline (`finish()`): time it
([`time_parametrise()`][fingerplan.manipulation.timing.time_parametrise]) and verify it
([`verify_plan()`][fingerplan.manipulation.verify.verify_plan]) against the set-up's limits
([`ManipulationSetup.limits()`][fingerplan.manipulation.setup.ManipulationSetup.limits]), the
planning context checked at every stage. A plan that fails verification is never returned.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    OutOfReachError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.fitted import rotation_angles
from fingerplan.manipulation.grasp_request import GraspRequest
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import FingerPath
from fingerplan.manipulation.rollout import Rollout
from fingerplan.manipulation.settings import PlannerSettings, ResolvedSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState, Subsegment
from fingerplan.manipulation.tasks import ObjectTask, check_keep
from fingerplan.manipulation.timing import time_parametrise
from fingerplan.manipulation.trajectory import MIN_PHASE_SAMPLES, axis_rotation
from fingerplan.manipulation.verify import verify_plan
from fingerplan.model.grasp import Grasp

__all__ = [
    "Targets",
    "backed_up",
    "check_size",
    "contact_targets",
    "finish",
    "initial_state",
    "lookahead",
    "prepare",
    "subsegment_ends",
]

Pose = tuple[FloatArray, FloatArray]
T = TypeVar("T")


def subsegment_ends(task: ObjectTask, settings: ResolvedSettings) -> list[float]:
    """Path parameters of the subsegment ends: equal steps within ``max_step`` and ``max_translation``."""
    return task.fractions(settings.max_step, settings.max_translation)


def lookahead(task: ObjectTask, settings: ResolvedSettings, frac: float, axis_flows: bool = False) -> list[Pose]:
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
    out: list[Pose] = []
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


def _final_contacts(setup: ManipulationSetup, task: ObjectTask, frac: float, sub: int, held: FloatArray) -> FloatArray:
    """The task's final contacts as fitted ``(u, v, 0)``, checked on the chart and for reach.

    The fingers the task keeps (`ObjectTask.keep`) end at the contacts they hold, ``held``.
    """
    fc = task.final_contacts
    if fc is None:
        raise DomainError("the task has no final contacts", fc)
    nf = setup.hand.num_fingers
    if fc.shape[0] != nf:
        raise DomainError(f"{fc.shape[0]} final contacts given for {nf} fingers", fc)
    check_keep(task.keep, nf)
    out = np.zeros((nf, 3))
    pose = pin.SE3(task.rotation_at(frac), task.position_at(frac))
    for f in setup.hand.fingers:
        if f.index in task.keep:
            out[f.index - 1] = np.asarray(held, dtype=float)[f.index - 1]
            continue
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


class Targets(NamedTuple):
    """The contacts a subsegment ends at, the name of the rule that chose each finger's contact, and its link check.

    ``clear`` is the rule's `Grasp.relocations_clear` (None: not checked): the relocation
    orders a planner may choose are those it passes. ``staying``: the fingers that keep
    their contacts (`Grasp.staying`).
    """

    fitted: FloatArray
    chosen_by: tuple[str, ...]
    clear: Callable[[tuple[int, ...]], bool] | None = None
    staying: tuple[int, ...] = ()

    def relocating(self, fingers: Sequence[int]) -> tuple[int, ...]:
        """The ones of ``fingers`` that relocate (all but `staying`)."""
        return tuple(f for f in fingers if f not in self.staying)

    @classmethod
    def of(cls, grasp: Grasp, settings: ResolvedSettings) -> Targets:
        """A rule's grasp: its fitted contacts, each named by the rule that chose it (default the settings' rule)."""
        by = grasp.chosen_by or (settings.contacts.name,) * len(grasp.fitted)
        return cls(grasp.fitted, by, grasp.relocations_clear, grasp.staying)


def contact_targets(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: ResolvedSettings,
    state: GraspState,
    *,
    end: float,
    subsegment: int,
    relocation: FingerPath,
    context: PlanningContext,
    orders: Sequence[Sequence[int]] | None = None,
    relocation_poses: Sequence[Pose] = (),
    axis_flows: bool = False,
    may_stay: bool = False,
) -> Targets:
    """The contacts at the end of ``subsegment`` (path parameter ``end``), from ``state``.

    The task's final contacts at the end of the task, else the contact rule's, asked with
    the relocation path the planner will run, the lift height of ``settings`` and the
    `lookahead()` poses (``axis_flows``: Algorithm 7's); ``may_stay`` as for `GraspRequest`.
    """
    context.check("subsegments", subsegment)
    if end >= 1.0 - 1e-12 and task.final_contacts is not None:
        final = _final_contacts(setup, task, end, subsegment, np.asarray(state.contacts))
        by = tuple("kept" if f.index in task.keep else "task" for f in setup.hand.fingers)
        return Targets(final, by, staying=task.keep)
    request = GraspRequest(
        rotation=task.rotation_at(end),
        position=task.position_at(end),
        subsegment=subsegment,
        lookahead=lookahead(task, settings, end, axis_flows),
        previous=np.array(state.contacts),
        joints=None if state.q is None else np.array(state.q),
        orders=orders,
        relocation_poses=relocation_poses,
        may_stay=may_stay,
        stays_first=may_stay and context.keeping,
        relocation=relocation,
        params=settings.path_params,
        limits=setup.limits(settings),
        context=context,
    )
    try:
        targets = Targets.of(settings.contacts.grasp(setup, request), settings)
    except GraspUnreachableError as exc:
        exc.at = end if exc.at is None else exc.at  # where it failed, for backed_up()
        raise
    if may_stay:  # the next grasp tries keeping contacts first if this one kept any
        context.keeping = bool(targets.staying)
    return targets


def initial_state(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: ResolvedSettings,
    relocation: FingerPath,
    axis_flows: bool = False,
    may_stay: bool = False,
    hold_through: dict[int, list[Pose]] | None = None,
) -> tuple[GraspState, tuple[str, ...]]:
    """The grasp at the start (contacts and joints), after refusing objects far too small and tasks that reach a base.

    Returns the state and the name of the rule that chose each finger's contact;
    ``axis_flows`` as for `lookahead()`, ``may_stay`` and ``hold_through`` as for `GraspRequest`.
    """
    setup.check_size()
    setup.check_bases_clear(task, subsegment_ends(task, settings))
    request = GraspRequest(
        rotation=task.rotation0,
        position=task.position0,
        subsegment=0,
        lookahead=lookahead(task, settings, 0.0, axis_flows),
        relocation=relocation,
        params=settings.path_params,
        limits=setup.limits(settings),
        may_stay=may_stay,
        hold_through=hold_through or {},
    )
    grasp = settings.contacts.grasp(setup, request)
    return GraspState(task.rotation0, task.position0, grasp.fitted, grasp.q), Targets.of(grasp, settings).chosen_by


def backed_up(
    setup: ManipulationSetup,
    task: ObjectTask,
    settings: ResolvedSettings,
    context: PlanningContext,
    run: Callable[[Rollout, GraspState], T],
    relocation: FingerPath,
    axis_flows: bool = False,
) -> tuple[Rollout, T, tuple[str, ...]]:
    """A plan from the start grasp (`initial_state()`, fingers may keep their contacts): ``run(rollout, start)``.

    A finger that keeps its start contact (the others cannot hold the object without it)
    rolls on it until, some subsegments on, it may reach no contact at all: the start grasp
    looked only one subsegment ahead. Where ``run`` fails naming a finger at a later
    subsegment, the plan is made once more from a start grasp whose contact for that finger
    holds through the subsegment ends (`subsegment_ends()`) up to one ``max_step`` past
    where it failed (`GraspUnreachableError.at`; each finger once, with contact selection,
    the rule that reads `GraspRequest.hold_through`), as long as each attempt gets further.
    The error raised is that of the attempt that got furthest; a retry's other errors (the
    time budget spent) are raised as they are.

    Returns the rollout, what ``run`` returned, and who chose each start contact.
    """
    from fingerplan.manipulation.contact_selection import SelectedContacts  # the rule that reads hold_through

    ends = subsegment_ends(task, settings)
    hold: dict[int, list[Pose]] = {}
    failures: list[tuple[float, GraspUnreachableError]] = []
    while True:
        start, start_by = initial_state(setup, task, settings, relocation, axis_flows, may_stay=True, hold_through=hold)
        rollout = Rollout(setup, settings, start, context)
        context.keeping = False
        try:
            return rollout, run(rollout, start), start_by
        except GraspUnreachableError as exc:
            f, j = exc.finger, exc.subsegment
            at = exc.at if exc.at is not None else float(ends[min(j, len(ends) - 1)])
            further = not failures or at > max(a for a, _ in failures)
            failures.append((at, exc))
            retry = isinstance(settings.contacts, SelectedContacts) and further and j >= 1
            if not retry or f is None or f in hold or isinstance(exc, OutOfReachError):
                raise max(failures, key=lambda failure: failure[0])[1] from None
            until = at + (ends[1] if len(ends) > 1 else 1.0) + 1e-12
            hold = {**hold, f: [(task.rotation_at(e), task.position_at(e)) for e in ends[1:] if e <= until]}


def prepare(
    task: Any, setup: Any | None, settings: Any | None, context: Any | None
) -> tuple[ManipulationSetup, ResolvedSettings, PlanningContext]:
    """Check a planner's arguments, fill in their defaults and start the context's clock.

    Raises:
        InvalidInputError: a task, set-up, settings or context of the wrong type.
        DomainError: a task too large for the settings' bounds (`check_size()`).
    """
    if not isinstance(task, ObjectTask):
        raise InvalidInputError(f"task must be an ObjectTask (e.g. from rotation_task), got {task!r}", task)
    if setup is not None and not isinstance(setup, ManipulationSetup):
        raise InvalidInputError(f"setup must be a ManipulationSetup, got {setup!r}", setup)
    if settings is not None and not isinstance(settings, PlannerSettings):
        raise InvalidInputError(f"settings must be PlannerSettings, got {settings!r}", settings)
    if context is not None and not isinstance(context, PlanningContext):
        raise InvalidInputError(f"context must be a PlanningContext, got {context!r}", context)
    setup = setup or ManipulationSetup()
    resolved = (settings or PlannerSettings()).resolve(setup.length_scale)
    total = check_size(task, resolved, setup.hand.num_fingers)
    return setup, resolved, (context or PlanningContext()).start(total)


def check_size(task: ObjectTask, settings: ResolvedSettings, fingers: int) -> int:
    """Refuse a task that would need more subsegments or samples than the settings allow, before any work.

    Returns the number of subsegments it needs (about).

    The samples are estimated from below: every subsegment relocates each finger once,
    with a lift and a landing of ``lift_time`` each, sampled ``dt`` apart (and at least
    `MIN_PHASE_SAMPLES` times each).

    Raises:
        DomainError: over ``settings.max_subsegments`` or ``settings.max_samples`` (the
            message says which and how to raise it).
    """
    steps = max(task.rotation_length / settings.max_step, task.translation_length / settings.max_translation, 1.0)
    if not np.isfinite(steps) or steps > settings.max_subsegments:
        raise DomainError(
            f"the task needs about {steps:.3g} subsegments of at most {math.degrees(settings.max_step):g} deg; "
            f"the limit is {settings.max_subsegments:,} (PlannerSettings.max_subsegments)",
            steps,
        )
    per_relocation = 2 * max(math.ceil(settings.lift_time / settings.dt), MIN_PHASE_SAMPLES)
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
    settings: ResolvedSettings,
    subsegments: Sequence[Subsegment],
    rollout: Rollout,
    context: PlanningContext,
    options: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
    start_by: Sequence[str] = (),
) -> ManipulationPlan:
    """Time and verify the rolled-out plan: the verified plan.

    ``start_by`` names the rule that chose each finger's first contact; the plan's
    ``extra["contacts_by"]`` lists them, then each subsegment's (its ``facts``).

    Raises:
        VerificationError: the replay fails a check.
        PlanningTimeoutError: the context's time budget is spent.
    """
    limits = setup.limits(settings)
    t0 = time.perf_counter()
    traj, joints = rollout.result()
    traj, joints = time_parametrise(setup.hand, traj, joints, settings.time_law)
    t1 = time.perf_counter()
    report = verify_plan(setup, traj, joints, task.goal_rotation, task.goal_position, limits, context=context)
    t2 = time.perf_counter()
    report.raise_if_failed()
    context.report("verifying", len(traj), len(traj))
    return ManipulationPlan(
        planner=planner,
        task=task,
        settings=settings,
        trajectory=traj,
        joints=joints,
        report=report,
        subsegments=len(subsegments),
        surface=setup.surface,
        joint_names=setup.hand.joint_names,
        setup_spec=setup.spec(),
        limits=limits,
        options=dict(options or {}),
        extra=dict(extra or {}) | {"contacts_by": _contacts_by(start_by, subsegments)},
        timing={**rollout.seconds, "time_law": t1 - t0, "verify": t2 - t1},
    )


def _contacts_by(start_by: Sequence[str], subsegments: Sequence[Subsegment]) -> list[list[str]]:
    """Which rule chose each finger's contact: at the start, then at each subsegment's end."""
    return [list(start_by)] + [list(s.facts.get("contacts_by", ())) for s in subsegments]
