r"""The closed loop: plan, run the next subsegment, observe the object, re-plan the rest from what was seen.

`execute()` plans the task (any of the three planners; `first_plan()`: for less friction than
stated, `ExecuteSettings.friction_margin`), then repeats:

1. run the next subsegment of the present plan on the hand (a `Piece`: a verified plan's
   samples of one subsegment, ending at rest with every finger down);
2. observe the object's pose, the joints and the contacts (`Observation`);
3. if the object is where the plan has it (within `ExecuteSettings.replan_angle` and
   ``replan_distance``), go on with the plan (what stays valid is reused); otherwise, or when the
   plan is used up short of the goal, **re-plan** from the observed state: the observed grasp
   (`observed_grasp()`: each fingertip projected onto the object where it is observed, the
   joints that put it there, warm-started from the observed ones) is the new plan's first
   grasp, and its task turns the object from the observed pose toward the task's goal, over
   `ExecuteSettings.horizon` subsegments (the whole rest when that is no more).

A piece whose object ends more than `ExecuteSettings.slip_angle` from the plan's slipped: the
loop then assumes less friction than it planned with (`ExecuteSettings.friction_backoff` times
the coefficient it assumed, down to `ExecuteSettings.min_friction` of the planned one), and its
re-plans choose grasps that hold at that friction and ask the fingers for forces inside those
narrower cones (a re-plan that finds none at the lower friction is made at the one before,
which is then the lowest the loop assumes).

When the task's last subsegment has run, the final error is measured; above
`ExecuteSettings.correct_above` times `ExecuteSettings.tolerance_deg` a correction (a re-plan of
the rest, now one short turn) runs, at most `ExecuteSettings.max_corrections` times, and no
more once one made the observed error larger. Every plan the loop runs is a verified
plan; a re-plan that fails (a named error) is reported, and the loop goes on with what is
left of the present plan, or stops if nothing is.

The loop does not overlap planning and execution: every piece ends at rest with every finger
down, and the hand holds the object there while the loop re-plans. A re-plan's cost is its
CPU time over the execution time of the piece it follows (`Step.realtime_factor`): the pause it
adds, against the motion (the target is 0.25).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import DomainError, InvalidInputError, PlanningError, PlanningTimeoutError
from fingerplan.execute.hands import ExecutedHand, Observation, Piece
from fingerplan.execute.replan import (
    Grip,
    angle_between,
    friction_of,
    observed_grasp,
    progress_on,
    replan,
    rest_task,
)
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.physical import PhysicalSettings
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.planners import Planner, get_planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask
from fingerplan.sim.report import phase_names

__all__ = ["ExecuteSettings", "Execution", "Step", "execute", "first_plan", "piece_rows", "plan_piece"]


@dataclass(frozen=True)
class ExecuteSettings:
    """How the loop runs.

    Attributes:
        replan_angle: Re-plan when the object's observed orientation is farther than this [rad]
            from the plan's at a subsegment's end (default 0.1 deg).
        replan_distance: Or its position farther than this [m] (default: 1 % of the object's
            bounding radius).
        horizon: Subsegments a re-plan plans ahead (the last re-plan: the rest of the task).
        tolerance_deg: The final orientation error [deg] the execution must reach.
        correct_above: A correction runs when the observed final error is above this share of
            ``tolerance_deg`` (each correction relocates every finger again, which costs a
            little accuracy of its own).
        max_corrections: Correcting re-plans after the task's end at most (they stop sooner
            when one makes the observed error larger).
        max_pieces: Pieces run at most (a guard; the loop stops there and says so).
        slip_angle: A piece whose object ends farther than this [rad] from the plan's slipped
            (default 0.5 deg): the loop then assumes ``friction_backoff`` times less friction than
            it did, for its re-plans (their grasps) and the forces asked of the fingers.
        friction_backoff: The factor a slip lowers the assumed friction coefficient by.
        min_friction: The least share of the set-up's (stated) friction coefficient the loop assumes.
        friction_margin: The share of the set-up's friction coefficient the loop's own first
            plan assumes (`first_plan()`; default 0.7: its grasps hold, and its fingers are asked
            for forces, at 30 % less friction than stated; at the stated coefficient where no
            plan holds at the lower one). The re-plans start from the first plan's friction (and,
            until a slip is seen, fall back to the stated one where none is found there). A first
            plan given to `execute()` keeps the friction it was made at.
        patience: The loop stops after this many pieces in a row that brought the object no
            nearer the goal (by ``replan_angle``) than it had been: it is making no headway.
        replan_budget: Seconds (wall) a re-plan may take (None: no limit). Every piece ends at
            rest with every finger down, so the hand holds the object while it re-plans; a
            re-plan past the budget stops with a named error and the loop goes on with the plan
            it has.
    """

    replan_angle: float = math.radians(0.1)
    replan_distance: float | None = None
    horizon: int = 1
    tolerance_deg: float = 1.0
    correct_above: float = 0.5
    max_corrections: int = 3
    max_pieces: int = 500
    slip_angle: float = math.radians(0.5)
    friction_backoff: float = 0.8
    min_friction: float = 0.5
    friction_margin: float = 0.7
    replan_budget: float | None = 30.0
    patience: int = 10

    def __post_init__(self) -> None:
        as_positive("replan_angle", self.replan_angle)
        as_positive("tolerance_deg", self.tolerance_deg)
        if not 0.0 < self.correct_above <= 1.0:
            raise InvalidInputError(f"correct_above must be in (0, 1], got {self.correct_above!r}", self.correct_above)
        as_positive("slip_angle", self.slip_angle)
        if self.slip_angle < self.replan_angle:
            raise InvalidInputError(
                f"slip_angle ({self.slip_angle!r} rad) must be at least replan_angle ({self.replan_angle!r} rad): "
                "a slip smaller than a re-plan's trigger would go unseen",
                self.slip_angle,
            )
        for name in ("friction_backoff", "min_friction", "friction_margin"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InvalidInputError(f"{name} must be in (0, 1], got {getattr(self, name)!r}", getattr(self, name))
        if self.friction_margin < self.min_friction:
            raise InvalidInputError(
                f"friction_margin ({self.friction_margin!r}) must be at least min_friction ({self.min_friction!r}): "
                "the first plan cannot assume less friction than the loop ever does",
                self.friction_margin,
            )
        if self.replan_distance is not None:
            as_positive("replan_distance", self.replan_distance)
        if self.replan_budget is not None:
            as_positive("replan_budget", self.replan_budget)
        for name, low in (("horizon", 1), ("max_corrections", 0), ("max_pieces", 1), ("patience", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise InvalidInputError(f"{name} must be an integer >= {low}, got {value!r}", value)


@dataclass(frozen=True)
class Step:
    """One piece run and what the loop did after it.

    Attributes:
        plan: The plan the piece came from (0: the first).
        subsegment: Its subsegment in that plan.
        duration: Its execution time [s] (the hand's clock: pauses included).
        error_deg: The object's orientation error [deg] from the plan's at the piece's end (observed).
        error_m: Its position error [m] (observed).
        goal_error_deg: The orientation error [deg] from the task's goal then (true where known).
        action: ``"continue"`` (the plan goes on), ``"replan"``, ``"horizon"`` (the plan ended
            short of the goal), ``"correction"``, ``"done"``, ``"dropped"``, ``"stalled"`` (no
            headway: `ExecuteSettings.patience`) or ``"replan failed: ..."``.
        replan_seconds: CPU time [s] of the re-plan after it (0 without one).
        friction: The friction coefficient the re-plan after it was made at (None without one).
    """

    plan: int
    subsegment: int
    duration: float
    error_deg: float
    error_m: float
    goal_error_deg: float
    action: str
    replan_seconds: float = 0.0
    friction: float | None = None

    def line(self) -> str:
        """One line for people (progress)."""
        replan = "" if self.replan_seconds <= 0 else f" ({self.replan_seconds:.1f} s CPU)"
        mu = "" if self.friction is None else f" at mu {self.friction:.3g}"
        return (
            f"plan {self.plan}, subsegment {self.subsegment}: {self.error_deg:.3f} deg off the plan, "
            f"{self.goal_error_deg:.3f} deg from the goal -> {self.action[:200]}{mu}{replan}"
        )

    @property
    def realtime_factor(self) -> float | None:
        """The re-plan's CPU time over the piece's execution time (None without a re-plan)."""
        if self.replan_seconds <= 0.0 or self.duration <= 0.0:
            return None
        return self.replan_seconds / self.duration


@dataclass
class Execution:
    """What an execution did.

    Attributes:
        task: The task.
        plans: The first plan, then every re-plan, in order (each verified).
        steps: Every piece run, in order.
        observations: What the hand saw after each piece.
        final_rotation: The object's final orientation (true where known).
        final_position: Its final position [m].
        dropped: Whether the object was lost.
        stopped: Why the loop stopped short of the tolerance, or None.
    """

    task: ObjectTask
    plans: list[Any] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    observations: list[Observation] = field(default_factory=list)
    final_rotation: FloatArray | None = None
    final_position: FloatArray | None = None
    dropped: bool = False
    stopped: str | None = None
    tolerance_deg: float = 1.0

    @property
    def final_error_deg(self) -> float:
        """The final orientation error from the task's goal [deg] (infinite before any piece)."""
        if self.final_rotation is None:
            return math.inf
        return math.degrees(angle_between(self.task.goal_rotation, self.final_rotation))

    @property
    def final_error_m(self) -> float:
        """The final position error from the task's goal [m]."""
        if self.final_position is None:
            return math.inf
        return float(np.linalg.norm(self.final_position - self.task.goal_position))

    @property
    def ok(self) -> bool:
        """Whether the object ended within the tolerance, not dropped."""
        return not self.dropped and self.final_error_deg <= self.tolerance_deg

    @property
    def replans(self) -> int:
        """How many re-plans ran (successful ones)."""
        return len(self.plans) - 1

    def realtime_factors(self) -> list[float]:
        """Every re-plan's real-time factor."""
        return [f for f in (s.realtime_factor for s in self.steps) if f is not None]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the outcome, every step, every observation (a `RecordedHand` reads them back)."""
        rtf = self.realtime_factors()
        return {
            "ok": self.ok,
            "final_error_deg": self.final_error_deg,
            "final_error_m": self.final_error_m,
            "tolerance_deg": self.tolerance_deg,
            "dropped": self.dropped,
            "stopped": self.stopped,
            "replans": self.replans,
            "realtime_factor": {
                "median": float(np.median(rtf)) if rtf else None,
                "worst": max(rtf) if rtf else None,
            },
            "task": self.task.to_dict(),
            "steps": [s.__dict__ | {"realtime_factor": s.realtime_factor} for s in self.steps],
            "observations": [o.to_dict() for o in self.observations],
        }

    def summary(self) -> str:
        """A few lines for people."""
        rtf = self.realtime_factors()
        verdict = "within" if self.ok else "NOT within"
        lines = [
            f"executed {len(self.steps)} pieces of {len(self.plans)} plans ({self.replans} re-plans): "
            f"final error {self.final_error_deg:.3f} deg, {1e3 * self.final_error_m:.2f} mm; "
            + ("the object DROPPED" if self.dropped else f"{verdict} {self.tolerance_deg:g} deg"),
        ]
        if rtf:
            lines.append(f"re-planning real-time factor: median {np.median(rtf):.3f}, worst {max(rtf):.3f}")
        if self.stopped:
            lines.append(f"stopped: {self.stopped}")
        return "\n".join(lines)


def piece_rows(plan: ManipulationPlan, subsegment: int) -> np.ndarray:
    """The samples of ``plan``'s subsegment ``subsegment``, from the previous subsegment's last (where it starts).

    Raises:
        InvalidInputError: no such subsegment.
    """
    tr = plan.trajectory
    sub = np.array([tr.subsegment_at(n) for n in range(len(tr))])
    rows = np.flatnonzero(sub == subsegment)
    if not len(rows):
        raise InvalidInputError(f"the plan has no subsegment {subsegment} (it has {plan.subsegments})", subsegment)
    return np.arange(max(int(rows[0]) - 1, 0), int(rows[-1]) + 1)


def plan_piece(plan: ManipulationPlan, subsegment: int, index: int = 0) -> Piece:
    """Subsegment ``subsegment`` of ``plan`` as a piece (its samples, from the previous one's last).

    Raises:
        InvalidInputError: no such subsegment, or the plan has no time law.
    """
    tr, joints = plan.trajectory, plan.joints
    rows = piece_rows(plan, subsegment)
    part = joints.timed_rows(rows)
    phases = tr.phase[rows]
    first = int(phases.min())
    return Piece(
        joints=part,
        rotation=tr.rotation[rows],
        position=tr.position[rows],
        labels=tuple(tr.label[n] for n in rows),
        phase=phases - first,
        phase_names=phase_names(tr.phases[first : int(phases.max()) + 1]),
        plan=index,
        subsegment=subsegment,
    )


def execute(
    task: ObjectTask,
    hand: ExecutedHand,
    setup: ManipulationSetup | None = None,
    planner: str | Planner = "decomposed",
    settings: PlannerSettings | None = None,
    options: ExecuteSettings | None = None,
    first: Any | None = None,
    on_step: Callable[[Step], None] | None = None,
) -> Execution:
    """Run ``task`` on ``hand`` in a closed loop (the module documentation): plan, run, observe, re-plan.

    Args:
        task: The task.
        hand: Where the pieces run (`MujocoHand`, `RecordedHand`, a robot's driver).
        setup: The planned hand and object (default: the thesis hand and egg).
        planner: The planner (a name or a `Planner`), for the first plan and every re-plan.
        settings: The planner's settings (the re-plans' contact rule starts from the observed grasp).
        options: The loop's settings.
        first: The first plan, when it is made already (it must be of ``task`` and ``setup``): a
            `ManipulationPlan`, or a plan file's [`FilePlan`][fingerplan.execute.from_file.FilePlan].
        on_step: Called with every step as it is taken (progress), or None.

    Raises:
        InvalidInputError: bad arguments.
        PlanningError: the first plan fails (the planner's named error).
    """
    if not isinstance(hand, ExecutedHand):
        raise InvalidInputError(f"hand must be an ExecutedHand (with execute(piece)), got {hand!r}", hand)
    chosen = get_planner(planner) if isinstance(planner, str) else planner
    setup = setup or ManipulationSetup()
    settings = settings or PlannerSettings()
    opts = options or ExecuteSettings()
    replan_distance = opts.replan_distance if opts.replan_distance is not None else 0.01 * setup.object_radius
    out = Execution(task, tolerance_deg=opts.tolerance_deg)
    grip = Grip(setup, opts.friction_backoff, opts.min_friction)
    out.plans.append(first if first is not None else first_plan(task, setup, chosen, settings, opts))
    grip.mu = friction_of(out.plans[0], setup)
    current, sub, corrections, seen_before = out.plans[0], 1, 0, math.inf
    planned_for = [grip.setup]
    axis_flows = chosen.name in ("stratified", "semi")
    at, last_time = 0.0, 0.0  # where the plans stand on the task's path; the hand's clock
    best, stalled = math.inf, 0  # the nearest the object was seen to the goal; pieces since

    def took(step: Step) -> None:
        out.steps.append(step)
        if on_step is not None:
            on_step(step)

    while len(out.steps) < opts.max_pieces:
        piece = replace(plan_piece(current, sub, len(out.plans) - 1), setup=planned_for[-1])
        obs = hand.execute(piece)
        out.observations.append(obs)
        out.final_rotation, out.final_position = (np.array(x, dtype=float) for x in obs.pose)
        duration, last_time = obs.time - last_time, obs.time
        at = progress_on(task, piece.rotation[-1], piece.position[-1], at, setup.object_radius)
        error = angle_between(piece.rotation[-1], obs.rotation)
        error_m = float(np.linalg.norm(piece.position[-1] - obs.position))
        record = Step(
            plan=piece.plan,
            subsegment=sub,
            duration=duration,
            error_deg=math.degrees(error),
            error_m=error_m,
            goal_error_deg=out.final_error_deg,
            action="",
        )
        if obs.dropped:
            out.dropped, out.stopped = True, f"the object dropped in subsegment {sub} of plan {piece.plan}"
            took(replace(record, action="dropped"))
            return out
        seen_goal = angle_between(task.goal_rotation, obs.rotation)
        best, stalled = (seen_goal, 0) if seen_goal < best - opts.replan_angle else (best, stalled + 1)
        if stalled >= opts.patience:
            took(replace(record, action="stalled"))
            out.stopped = (
                f"no headway in {stalled} pieces: the object is seen {math.degrees(seen_goal):.3f} deg from the goal, "
                f"it was {math.degrees(best):.3f} deg"
            )
            return out
        plan_ended = sub >= current.subsegments
        reaches_goal = angle_between(current.task.goal_rotation, task.goal_rotation) < 1e-9 and np.allclose(
            current.task.goal_position, task.goal_position, atol=1e-12
        )
        if plan_ended and reaches_goal:
            seen = math.degrees(angle_between(task.goal_rotation, obs.rotation))  # what the loop knows
            worse = corrections > 0 and seen >= seen_before
            if seen <= opts.correct_above * opts.tolerance_deg or corrections >= opts.max_corrections or worse:
                took(replace(record, action="done"))
                out.stopped = None if out.ok else _why_not(out, opts, seen, seen_before, corrections, worse)
                return out
            corrections, seen_before = corrections + 1, seen
            action = "correction"
        elif plan_ended:
            action = "horizon"
        elif error > opts.replan_angle or error_m > replan_distance:
            action = "replan"
        else:
            took(replace(record, action="continue"))
            sub += 1
            continue
        lower = grip.slip() if error > opts.slip_angle else None  # a slip: try less friction first
        t0 = time.process_time()
        deadline = None if opts.replan_budget is None else time.perf_counter() + opts.replan_budget
        try:
            start = observed_grasp(setup, obs)
            rests = [rest_task(task, obs, at, settings, setup.length_scale, opts.horizon, axis_flows)]
            if rests[0][1]:  # it stops short of the goal: the whole rest next
                rests.append(rest_task(task, obs, at, settings, setup.length_scale, None, axis_flows))
            frictions = grip.tries(lower)
            new, k = replan(chosen, rests, [grip.setup_at(mu) for mu in frictions], settings, start, deadline)
            grip.made(lower, frictions[k])
        except (PlanningError, DomainError) as exc:
            cpu = time.process_time() - t0
            took(replace(record, action=f"replan failed: {exc}", replan_seconds=cpu))
            if plan_ended:
                out.stopped = f"no re-plan from the observed state after subsegment {sub}: {exc}"
                return out
            sub += 1
            continue
        cpu = time.process_time() - t0
        took(replace(record, action=action, replan_seconds=cpu, friction=frictions[k]))
        out.plans.append(new)
        planned_for.append(grip.setup_at(frictions[k]))
        current, sub = new, 1
    out.stopped = f"{opts.max_pieces} pieces run (ExecuteSettings.max_pieces)"
    return out


def first_plan(
    task: ObjectTask,
    setup: ManipulationSetup,
    planner: str | Planner = "decomposed",
    settings: PlannerSettings | None = None,
    options: ExecuteSettings | None = None,
    context: PlanningContext | None = None,
) -> ManipulationPlan:
    """The loop's first plan: made at `ExecuteSettings.friction_margin` of the set-up's friction, else at it.

    The grasps then hold, and the forces asked of the fingers stay inside the cones, at that
    much less friction than stated: a world slipperier than the set-up within the margin does
    not turn the object out of the plan before the loop can see it (a slip is seen only at a
    subsegment's end).

    ``context`` (a time budget, progress) is shared by both tries: the stated friction's gets
    the time the first left, and a first try that ran out of time is not retried.

    Raises:
        PlanningTimeoutError: the budget was spent (by either try).
        PlanningError: no plan at either friction (the stated one's named error).
    """
    chosen = get_planner(planner) if isinstance(planner, str) else planner
    settings = settings or PlannerSettings()
    opts = options or ExecuteSettings()
    mu, began = float(setup.stability.mu), time.monotonic()
    if opts.friction_margin < 1.0:
        try:
            return chosen.plan(
                task, PhysicalSettings(mu=opts.friction_margin * mu).setup(base=setup), settings, context
            )
        except PlanningTimeoutError:
            raise
        except PlanningError:
            pass  # nothing holds at the lower friction: the stated one
        if context is not None and context.time_budget is not None:  # what the first try left (none: it times out)
            context = PlanningContext(max(context.time_budget - (time.monotonic() - began), 1e-9), context.progress)
    return chosen.plan(task, setup, settings, context)


def _why_not(out: Execution, opts: ExecuteSettings, seen: float, before: float, corrections: int, worse: bool) -> str:
    """Why an execution that ended is not within the tolerance."""
    tol = opts.tolerance_deg
    if worse:
        return f"a correction made the observed error larger ({before:.3f} -> {seen:.3f} deg)"
    if seen <= opts.correct_above * tol:
        return f"the observed final error {seen:.3f} deg is within {tol:g} deg, the true one {out.final_error_deg:.3f}"
    return f"{corrections} corrections did not bring the object within {tol:g} deg"
