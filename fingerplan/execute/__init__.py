"""Closed-loop execution: run a plan a subsegment at a time, observe the object, re-plan the rest from what was seen.

* [`fingerplan.execute.loop`][fingerplan.execute.loop]: the loop (`execute()`), its settings and its result;
* [`fingerplan.execute.replan`][fingerplan.execute.replan]: re-planning from an observation (the observed
  grasp, the rest of the task along its own path, the friction assumed);
* [`fingerplan.execute.hands`][fingerplan.execute.hands]: what it runs on (the `ExecutedHand` protocol, its
  `Observation`, a `RecordedHand` that needs no physics);
* [`fingerplan.execute.mujoco_hand`][fingerplan.execute.mujoco_hand]: the MuJoCo hand (the ``[sim]`` extra);
* [`fingerplan.execute.perturb`][fingerplan.execute.perturb]: what the simulated world gets wrong (friction,
  mass, centre of mass, a push, observation noise).
"""

from fingerplan.execute.hands import ExecutedHand, Observation, Piece, RecordedHand
from fingerplan.execute.loop import ExecuteSettings, Execution, Step, execute, first_plan, plan_piece
from fingerplan.execute.perturb import Perturbation
from fingerplan.execute.replan import ObservedStart, observed_grasp

__all__ = [
    "ExecuteSettings",
    "ExecutedHand",
    "Execution",
    "Observation",
    "ObservedStart",
    "Perturbation",
    "Piece",
    "RecordedHand",
    "Step",
    "execute",
    "first_plan",
    "observed_grasp",
    "plan_piece",
]
