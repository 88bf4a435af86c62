r"""Re-planning from an observation: the observed grasp, where the task stands, the rest of it, the friction assumed.

* `observed_grasp()`: the grasp the hand is seen in (each fingertip projected onto the object,
  the joints that put it there);
* `progress_on()`: how far along the task's own path a planned pose is (its path parameter);
* `rest_task()`: the rest of the task from the observed pose: back onto the task's own path and
  along it to the goal (a turn of more than 180 degrees keeps its way round), over a horizon;
* `replan()`: a verified plan of the rest that starts with the observed grasp (`ObservedStart`),
  within a time budget;
* `Grip`: the friction the loop assumes, lowered at a slip; `friction_of()` and `planned_setup()`:
  the friction a plan was made at, and the set-up at it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import GraspUnreachableError, PlanningError, PlanningTimeoutError
from fingerplan.execute.hands import Observation
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.grasp_request import ContactRule, GraspRequest
from fingerplan.manipulation.physical import PhysicalSettings
from fingerplan.manipulation.pipeline import Pose, lookahead, subsegment_ends
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.planners import Planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask, path_task
from fingerplan.model.grasp import Grasp

__all__ = [
    "Grip",
    "ObservedStart",
    "angle_between",
    "friction_of",
    "observed_grasp",
    "planned_setup",
    "progress_on",
    "replan",
    "rest_task",
]


def angle_between(a: Any, b: Any) -> float:
    """The angle [rad] of the rotation from ``a`` to ``b``."""
    return float(np.linalg.norm(pin.log3(np.asarray(a, dtype=float).T @ np.asarray(b, dtype=float))))


def friction_of(plan: Any, setup: ManipulationSetup) -> float:
    """The friction coefficient ``plan`` was made at (a plan without its set-up's spec: ``setup``'s)."""
    spec = getattr(plan, "setup_spec", None) or {}
    return float(spec.get("stability", {}).get("mu", setup.stability.mu))


def planned_setup(plan: Any, setup: ManipulationSetup) -> ManipulationSetup:
    """``setup`` at the friction ``plan`` was made at: the forces its pieces ask of the fingers are for it."""
    mu = friction_of(plan, setup)
    return setup if mu == float(setup.stability.mu) else PhysicalSettings(mu=mu).setup(base=setup)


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
    beyond: tuple[Pose, ...] = ()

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


def observed_grasp(setup: ManipulationSetup, obs: Observation, max_gap: float | None = None) -> Grasp:
    """The grasp the hand is observed in: every fingertip projected onto the object, the joints that reach it.

    Each fingertip centre (from the observed joints) is put in the observed object frame and
    projected onto the fingertip-centre surface (its fitted ``(u, v)``; the soft contact's
    small penetration or gap is dropped); the joints are inverse kinematics to those points,
    warm-started from the observed joints (clipped into their limits: a simulator's limits
    are soft).

    Args:
        setup: The hand and object.
        obs: The observation.
        max_gap: The farthest [m] a fingertip may be from its contact (default: 5 % of the
            object's bounding radius): one farther has lost the object.

    Raises:
        GraspUnreachableError: a fingertip farther than ``max_gap`` from the object (it is named).
        PlanningError: a fingertip that cannot be projected onto the object, or whose contact it
            cannot reach (inverse kinematics' named errors).
    """
    hand, surface = setup.hand, setup.surface
    gap = max_gap if max_gap is not None else 0.05 * setup.object_radius
    rot, pos = np.asarray(obs.rotation, dtype=float), np.asarray(obs.position, dtype=float)
    q = np.clip(hand.check_q(obs.q), hand.model.lowerPositionLimit, hand.model.upperPositionLimit)
    local = (hand.fingertip_positions(q) - pos) @ rot
    fitted = np.asarray(surface.points_to_fitted(local), dtype=float).copy()
    for f in hand.fingers:
        off = float(fitted[f.index - 1, 2])
        if abs(off) > gap:
            touching = len(obs.touching) >= f.index and obs.touching[f.index - 1]
            state = "touching" if touching else "not touching"
            raise GraspUnreachableError(
                f.index,
                0,
                f"finger {f.index} is observed {1e3 * off:.2f} mm off the object ({state}; at most "
                f"{1e3 * gap:.2f} mm): it has lost its contact",
            )
    fitted[:, 2] = 0.0
    points = surface.fitted_to_points(fitted) @ rot.T + pos
    for f in hand.fingers:
        qi = hand.finger_q(q, f.index)
        q = hand.set_finger_q(q, f.index, hand.inverse_kinematics(f.index, points[f.index - 1], qi).q)
    return Grasp(points, fitted, q, ("observed",) * hand.num_fingers)


def _pose_gap(task: ObjectTask, s: float, rotation: FloatArray, position: FloatArray, radius: float) -> float:
    return angle_between(task.rotation_at(s), rotation) + float(np.linalg.norm(task.position_at(s) - position)) / radius


def progress_on(
    task: ObjectTask, rotation: Any, position: Any, after: float, radius: float, window: float = math.pi / 2
) -> float:
    """The path parameter of ``task`` nearest a (planned) pose, at or after ``after`` and at most ``window`` [rad] on.

    Nearness: the angle between the orientations plus the distance over ``radius``. The
    window keeps a turn of a full circle (whose end is its start) from jumping ahead.
    """
    rot, pos = np.asarray(rotation, dtype=float), np.asarray(position, dtype=float)
    span = 1.0 if task.rotation_length <= window else window / task.rotation_length
    grid = np.linspace(after, min(1.0, after + span), 201)
    gaps = [_pose_gap(task, s, rot, pos, radius) for s in grid]
    k = int(np.argmin(gaps))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    fine = np.linspace(lo, hi, 41)
    return float(fine[int(np.argmin([_pose_gap(task, s, rot, pos, radius) for s in fine]))])


def rest_task(
    task: ObjectTask,
    obs: Observation,
    at: float,
    settings: PlannerSettings,
    length: float,
    horizon: int | None,
    axis_flows: bool = False,
) -> tuple[ObjectTask, tuple[Pose, ...]]:
    r"""The rest of ``task`` from the observed pose, the plan being at its path parameter ``at``.

    The rest runs along the task's own path from ``at`` to its end, the observed offset from it
    fading out on the way: $R(u) = \exp((1 - u)\,\log(R_o R_t(a)^T))\,R_t(a + u(1 - a))$ (and the
    position alike), so that it starts at the observed pose and ends at the goal, and a turn of
    more than 180 degrees keeps going its way round. Over ``horizon`` subsegments of it, or all of
    it (None, or when no more is left).

    Returns it and, when it stops short of the goal, the poses beyond its end that its last
    grasp must still hold (`lookahead()` of the whole rest there).
    """
    a = float(np.clip(at, 0.0, 1.0))
    offset = np.asarray(pin.log3(np.asarray(obs.rotation) @ task.rotation_at(a).T), dtype=float)
    shift = np.asarray(obs.position, dtype=float) - task.position_at(a)

    def rotation(u: float) -> FloatArray:
        return np.asarray(pin.exp3((1.0 - u) * offset) @ task.rotation_at(a + u * (1.0 - a)), dtype=float)

    def position(u: float) -> FloatArray:
        return task.position_at(a + u * (1.0 - a)) + (1.0 - u) * shift

    whole = path_task(rotation, position, task.final_contacts)
    resolved = settings.resolve(length)
    ends = subsegment_ends(whole, resolved)
    if horizon is None or len(ends) - 1 <= horizon:
        return whole, ()
    h = ends[horizon]
    part = path_task(lambda u: rotation(u * h), lambda u: position(u * h))
    return part, tuple(lookahead(whole, resolved, h, axis_flows))


def replan(
    planner: Planner,
    rest: list[tuple[ObjectTask, tuple[Pose, ...]]],
    setups: list[ManipulationSetup],
    settings: PlannerSettings,
    start: Grasp,
    deadline: float | None,
) -> tuple[ManipulationPlan, int]:
    """A verified plan of the first rest that has one, at the first set-up that has one, by ``deadline``.

    ``rest`` holds the tasks to try in turn (the horizon's, the whole rest's), with their
    poses beyond; ``setups`` the set-ups (frictions) to try in turn. Returns the plan and the
    index of its set-up. Each set-up has an equal share of the time left; a named planning
    error, or its share spent, moves on to the next try.

    Raises:
        PlanningError: no try found a plan (the last one's named error), or the deadline passed.
    """
    last: PlanningError | None = None
    for k, setup in enumerate(setups):
        # Each set-up gets an equal share of what is left (a hopeless low friction cannot take it all).
        until = None if deadline is None else time.perf_counter() + (deadline - time.perf_counter()) / (len(setups) - k)
        for task, beyond in rest:
            left = None if until is None else until - time.perf_counter()
            if left is not None and left <= 0:
                break
            rule = ObservedStart(start, settings.contacts, beyond)
            try:
                return planner.plan(task, setup, replace(settings, contacts=rule), PlanningContext(left)), k
            except PlanningError as exc:  # a named failure or this share's budget spent: the next try
                last = exc
    if last is None:  # the budget was spent before any try
        raise PlanningTimeoutError(0.0, 0, "re-planning")
    raise last


class Grip:
    """The friction the loop assumes: the planned coefficient (or its margin's share), lowered at every slip.

    Args:
        setup: The planned set-up (its friction is the stated coefficient).
        backoff: The factor a slip lowers the coefficient by.
        floor: The least share of the stated coefficient assumed.
    """

    def __init__(self, setup: ManipulationSetup, backoff: float, floor: float) -> None:
        self.planned = self.mu = float(setup.stability.mu)
        self.backoff, self.floor = backoff, floor * self.planned
        self.slipped = False  # whether a slip has lowered what the loop assumes
        self._setups = {self.mu: setup}

    def setup_at(self, mu: float) -> ManipulationSetup:
        """The set-up at friction ``mu`` (made once per coefficient)."""
        if mu not in self._setups:
            self._setups[mu] = PhysicalSettings(mu=mu).setup(base=self._setups[self.planned])
        return self._setups[mu]

    @property
    def setup(self) -> ManipulationSetup:
        """The set-up at the assumed friction."""
        return self.setup_at(self.mu)

    def lower(self) -> float | None:
        """The coefficient a slip would have the loop assume (None: at its floor already)."""
        lower = max(self.mu * self.backoff, self.floor)
        return None if lower >= self.mu - 1e-12 else lower

    def slip(self) -> float | None:
        """A slip is seen: from now on no re-plan falls back to the stated coefficient; the one to try first.

        Returns `lower()`: the coefficient to try first, or None at the floor.
        """
        self.slipped = True
        return self.lower()

    def tries(self, lower: float | None) -> list[float]:
        """The coefficients a re-plan tries in turn.

        After a slip, ``lower`` first, then the one assumed. While only the loop's margin
        (no slip seen, `slip()`) has it assume less than the stated coefficient, the stated
        one last: no re-plan fails for the margin's sake.
        """
        tries = [self.mu] if lower is None else [lower, self.mu]
        if not self.slipped and lower is None and self.mu < self.planned - 1e-12:
            tries.append(self.planned)
        return tries

    def made(self, lower: float | None, mu: float) -> None:
        """A re-plan was made at ``mu``, after a slip that would have the loop assume ``lower`` (None: no slip)."""
        if lower is None:
            return
        if mu == lower:
            self.mu = lower
        else:
            self.floor = self.mu  # no plan at the lower friction: the loop assumes no lower again
