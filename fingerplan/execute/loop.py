r"""The closed loop: plan, run the next subsegment, observe the object, re-plan the rest from what was seen.

`execute()` plans the task (any of the three planners), then repeats:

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

The re-plan's cost is measured in CPU time against the execution time of the subsegment
after which it ran (`Step.realtime_factor`): a hand can keep up when that factor stays below 1
(the executor's target is 0.25).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import DomainError, InvalidInputError, PlanningError
from fingerplan.execute.hands import ExecutedHand, Observation, Piece
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.grasp_request import ContactRule, GraspRequest
from fingerplan.manipulation.physical import PhysicalSettings
from fingerplan.manipulation.pipeline import Pose, lookahead, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.planners import Planner, get_planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask, pose_task
from fingerplan.manipulation.transform import JointTrajectory
from fingerplan.model.grasp import Grasp
from fingerplan.sim.report import phase_names

__all__ = [
    "ExecuteSettings",
    "Execution",
    "ObservedStart",
    "Step",
    "angle_between",
    "execute",
    "observed_grasp",
    "piece_rows",
    "plan_piece",
]


def angle_between(a: Any, b: Any) -> float:
    """The angle [rad] of the rotation from ``a`` to ``b``."""
    return float(np.linalg.norm(pin.log3(np.asarray(a, dtype=float).T @ np.asarray(b, dtype=float))))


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
        min_friction: The least share of the planned friction coefficient the loop assumes.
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
    replan_budget: float | None = 30.0

    def __post_init__(self) -> None:
        as_positive("replan_angle", self.replan_angle)
        as_positive("tolerance_deg", self.tolerance_deg)
        if not 0.0 < self.correct_above <= 1.0:
            raise InvalidInputError(f"correct_above must be in (0, 1], got {self.correct_above!r}", self.correct_above)
        as_positive("slip_angle", self.slip_angle)
        for name in ("friction_backoff", "min_friction"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InvalidInputError(f"{name} must be in (0, 1], got {getattr(self, name)!r}", getattr(self, name))
        if self.replan_distance is not None:
            as_positive("replan_distance", self.replan_distance)
        if self.replan_budget is not None:
            as_positive("replan_budget", self.replan_budget)
        for name, low in (("horizon", 1), ("max_corrections", 0), ("max_pieces", 1)):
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
            short of the goal), ``"correction"``, ``"done"``, ``"dropped"`` or
            ``"replan failed: ..."``.
        replan_seconds: CPU time [s] of the re-plan after it (0 without one).
        friction: The friction coefficient the re-plan after it assumed (None without one).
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


@dataclass(frozen=True)
class ObservedStart:
    """A re-plan's contact rule: the observed grasp first, then ``then``'s, foreseeing the task beyond the horizon.

    Attributes:
        start: The observed grasp (the re-plan's first).
        then: The rule of every later grasp.
        beyond: Poses past the re-plan's end where the grasp chosen at its end must still
            hold (the next subsegment of the whole rest, as a plan of the whole task would
            foresee them); empty when the re-plan reaches the goal.
    """

    start: Grasp
    then: ContactRule
    beyond: tuple[tuple[FloatArray, FloatArray], ...] = ()

    @property
    def name(self) -> str:
        """The rule's name: the later grasps' rule's."""
        return self.then.name

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """The observed grasp at the start (subsegment 0), ``then``'s at every later subsegment end."""
        if request.subsegment == 0 and request.previous is None:
            return self.start
        if not request.lookahead and self.beyond:
            request = replace(request, lookahead=self.beyond)
        return self.then.grasp(setup, request)


def observed_grasp(setup: ManipulationSetup, obs: Observation) -> Grasp:
    """The grasp the hand is observed in: every fingertip projected onto the object, the joints that reach it.

    Each fingertip centre (from the observed joints) is put in the observed object frame and
    projected onto the fingertip-centre surface (its fitted ``(u, v)``; the soft contact's
    small penetration or gap is dropped); the joints are inverse kinematics to those points,
    warm-started from the observed joints.

    Raises:
        PlanningError: a fingertip cannot be projected (far from the object) or reached.
    """
    hand, surface = setup.hand, setup.surface
    rot, pos = np.asarray(obs.rotation, dtype=float), np.asarray(obs.position, dtype=float)
    q = hand.check_q(obs.q)
    local = (hand.fingertip_positions(q) - pos) @ rot
    fitted = np.asarray(surface.points_to_fitted(local), dtype=float).copy()
    fitted[:, 2] = 0.0
    points = surface.fitted_to_points(fitted) @ rot.T + pos
    for f in hand.fingers:
        qi = hand.finger_q(q, f.index)
        q = hand.set_finger_q(q, f.index, hand.inverse_kinematics(f.index, points[f.index - 1], qi).q)
    return Grasp(points, fitted, q, ("observed",) * hand.num_fingers)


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
        InvalidInputError: no such subsegment.
    """
    tr, joints = plan.trajectory, plan.joints
    rows = piece_rows(plan, subsegment)
    assert joints.qd is not None and joints.qdd is not None
    part = JointTrajectory(
        joints.t[rows],
        joints.q[rows],
        joints.residual,
        joints.rate_error,
        joints.sigma_min,
        joints.qd[rows],
        joints.qdd[rows],
    )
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


def _rest(
    task: ObjectTask, obs: Observation, settings: PlannerSettings, horizon: int | None, length: float, axis_flows: bool
) -> tuple[ObjectTask, tuple[Pose, ...]]:
    """The task from the observed pose toward the goal: ``horizon`` subsegments of it, or all that is left.

    Returns it and, when it stops short of the goal, the poses beyond its end that its last
    grasp must still hold (`lookahead()` of the whole rest there).
    """
    goal_r, goal_p = task.goal_rotation, task.goal_position
    whole = pose_task(goal_r, goal_p, obs.rotation, obs.position, task.final_contacts)
    resolved = settings.resolve(length)
    left = len(subsegment_ends(whole, resolved)) - 1
    if horizon is None or left <= horizon:
        return whole, ()
    s = subsegment_ends(whole, resolved)[horizon]
    part = pose_task(whole.rotation_at(s), whole.position_at(s), obs.rotation, obs.position)
    return part, tuple(lookahead(whole, resolved, s, axis_flows))


def _replan(
    planner: Planner,
    task: ObjectTask,
    setup: ManipulationSetup,
    settings: PlannerSettings,
    obs: Observation,
    horizon: int,
    budget: float | None,
) -> ManipulationPlan:
    """A verified plan from the observed state: over ``horizon`` subsegments, else (failing) over the whole rest.

    Both tries share ``budget`` seconds (None: no limit).

    Raises:
        PlanningError: neither plan exists (the last one's named error), or the budget is spent.
    """
    deadline = None if budget is None else time.perf_counter() + budget
    start = observed_grasp(setup, obs)
    axis_flows = planner.name in ("stratified", "semi")
    tries: list[int | None] = [horizon, None]
    for k, h in enumerate(tries):
        rest, beyond = _rest(task, obs, settings, h, setup.length_scale, axis_flows)
        rule = ObservedStart(start, settings.contacts, beyond)
        left = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
        try:
            return planner.plan(rest, setup, replace(settings, contacts=rule), PlanningContext(time_budget=left))
        except PlanningError:
            if k == len(tries) - 1 or not beyond:  # the whole rest was tried
                raise
    raise AssertionError("unreachable")  # pragma: no cover


class _Grip:
    """What the loop assumes of the friction: the planned coefficient, lowered at every slip (`ExecuteSettings`)."""

    def __init__(self, setup: ManipulationSetup, opts: ExecuteSettings) -> None:
        self.planned = self.mu = float(setup.stability.mu)
        self.backoff, self.floor = opts.friction_backoff, opts.min_friction * self.planned
        self._setups = {self.mu: setup}

    @property
    def setup(self) -> ManipulationSetup:
        """The set-up at the assumed friction (made once per coefficient)."""
        if self.mu not in self._setups:
            base = self._setups[self.planned]
            self._setups[self.mu] = PhysicalSettings(mu=self.mu).setup(base=base)
        return self._setups[self.mu]

    def slipped(self) -> float | None:
        """Lower the assumed friction after a slip; the coefficient it was (None: at its floor already)."""
        lower = max(self.mu * self.backoff, self.floor)
        if lower >= self.mu - 1e-12:
            return None
        before, self.mu = self.mu, lower
        return before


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
    out.plans.append(first if first is not None else chosen.plan(task, setup, settings))
    current, sub, corrections, seen_before = out.plans[0], 1, 0, math.inf
    grip, planned_for = _Grip(setup, opts), [setup]
    last_time = 0.0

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
        plan_ended = sub >= current.subsegments
        reaches_goal = angle_between(current.task.goal_rotation, task.goal_rotation) < 1e-9 and np.allclose(
            current.task.goal_position, task.goal_position, atol=1e-12
        )
        if plan_ended and reaches_goal:
            seen = math.degrees(angle_between(task.goal_rotation, obs.rotation))  # what the loop knows
            worse = corrections > 0 and seen >= seen_before
            if seen <= opts.correct_above * opts.tolerance_deg or corrections >= opts.max_corrections or worse:
                took(replace(record, action="done"))
                if not out.ok and worse:
                    out.stopped = f"a correction made the observed error larger ({seen_before:.3f} -> {seen:.3f} deg)"
                elif not out.ok:
                    out.stopped = (
                        f"{corrections} corrections did not bring the object within {opts.tolerance_deg:g} deg"
                    )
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
        before = grip.slipped() if error > opts.slip_angle else None
        t0 = time.process_time()
        try:
            try:
                new = _replan(chosen, task, grip.setup, settings, obs, opts.horizon, opts.replan_budget)
            except (PlanningError, DomainError):
                if before is None:
                    raise
                grip.mu = grip.floor = before  # no plan at the lower friction: the one before, and no lower again
                new = _replan(chosen, task, grip.setup, settings, obs, opts.horizon, opts.replan_budget)
        except (PlanningError, DomainError) as exc:
            cpu = time.process_time() - t0
            took(replace(record, action=f"replan failed: {exc}", replan_seconds=cpu))
            if plan_ended:
                out.stopped = f"no re-plan from the observed state after subsegment {sub}: {exc}"
                return out
            sub += 1
            continue
        cpu = time.process_time() - t0
        took(replace(record, action=action, replan_seconds=cpu, friction=grip.mu))
        out.plans.append(new)
        planned_for.append(grip.setup)
        current, sub = new, 1
    out.stopped = f"{opts.max_pieces} pieces run (ExecuteSettings.max_pieces)"
    return out
