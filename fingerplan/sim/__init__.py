"""Physics replay of plans in MuJoCo (the ``[sim]`` extra: ``pip install "fingerplan[sim]"``).

* :mod:`fingerplan.sim.model`: the MuJoCo model of a set-up (the plan's own hand and object);
* :mod:`fingerplan.sim.replay`: a plan's joint trajectory followed by servos with the planned
  contact forces as feed-forward torques, and what the object did against the plan.
"""

from fingerplan.sim.model import SimModel, SimOptions, build_model
from fingerplan.sim.replay import (
    PlannedForces,
    SimSettings,
    SimulationReport,
    phase_names,
    planned_forces,
    simulate,
    simulate_hold,
    simulate_plan,
)

__all__ = [
    "PlannedForces",
    "SimModel",
    "SimOptions",
    "SimSettings",
    "SimulationReport",
    "build_model",
    "phase_names",
    "planned_forces",
    "simulate",
    "simulate_hold",
    "simulate_plan",
]
