"""Physics replay of plans in MuJoCo (the ``[sim]`` extra: ``pip install "fingerplan[sim]"``).

* [`fingerplan.sim.model`][fingerplan.sim.model]: the MuJoCo model of a set-up (the plan's own hand and object);
* [`fingerplan.sim.forces`][fingerplan.sim.forces]: the contact forces asked of the fingers (the planner's force QP);
* [`fingerplan.sim.settings`][fingerplan.sim.settings]: how a plan is replayed (`SimSettings`);
* [`fingerplan.sim.replay`][fingerplan.sim.replay]: a plan's joint trajectory followed by servos with those forces
  as feed-forward torques;
* [`fingerplan.sim.session`][fingerplan.sim.session]: a live hand and object on which trajectories run one
  after another (what the replay and the closed-loop executor share);
* [`fingerplan.sim.control`][fingerplan.sim.control]: the replay's controller (servo gains, force regulation,
  the contact measurement, the control loop);
* [`fingerplan.sim.report`][fingerplan.sim.report]: what the object did against the plan;
* [`fingerplan.sim.outputs`][fingerplan.sim.outputs]: the report, figure, MJCF and playback written together;
* [`fingerplan.sim.keyframes`][fingerplan.sim.keyframes]: a plan as MuJoCo keyframes
  (``fingerplan plan --out plan.xml``).
"""

from fingerplan.sim.forces import PlannedForces, planned_forces
from fingerplan.sim.model import SimModel, SimOptions, build_model
from fingerplan.sim.replay import simulate, simulate_hold, simulate_plan
from fingerplan.sim.report import SimulationReport, contact_events, phase_names
from fingerplan.sim.session import Run, SimSession
from fingerplan.sim.settings import SimSettings

__all__ = [
    "PlannedForces",
    "Run",
    "SimModel",
    "SimOptions",
    "SimSession",
    "SimSettings",
    "SimulationReport",
    "build_model",
    "contact_events",
    "phase_names",
    "planned_forces",
    "simulate",
    "simulate_hold",
    "simulate_plan",
]
