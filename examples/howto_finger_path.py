"""How to: give the planners a relocation path of your own (a FingerPath).

A relocation path is a callable ``(surface, a_uv, b_uv, params) -> [PathPiece, ...]``: the
pieces of the free fingertip's path in the object frame, each a kind (lift, move, land),
a duration [s] and a curve ``s -> point`` for ``s`` in [0, 1]. Here: lift twice as high
as the default, cross at that height with ``(u, v)`` linear, land. The curves come from
``fitted_segment`` (linear in the fitted coordinates ``(u, v, z)``); durations from
``params`` (lifts take ``lift_time``; a move goes at ``finger_speed``, never shorter than
``dt``). Two rules keep the joints continuous: the path must start and end on the
contacts, and ``v`` must go the short way round (``v`` is an angle). The planner checks the
path (`check_finger_path`) and the verifier checks the plan.

Run: python examples/howto_finger_path.py
"""

import math

import numpy as np

import fingerplan as fp
from fingerplan.manipulation.decomposed_planner import DecomposedPlanner
from fingerplan.manipulation.relocation import PathPiece
from fingerplan.manipulation.settings import DecomposedOptions
from fingerplan.manipulation.trajectory import PhaseKind, fitted_segment


def high_arc(surface, a_uv, b_uv, params):
    """Up the normal to twice the lift height, across at that height, down."""
    height = 2.0 * params.lift_height
    a = np.array([a_uv[0], a_uv[1], 0.0])
    v = a_uv[1] + (b_uv[1] - a_uv[1] + math.pi) % (2.0 * math.pi) - math.pi  # the short way round
    b = np.array([b_uv[0], v, 0.0])
    up = np.array([0.0, 0.0, height])
    a_up, b_up = a + up, b + up
    across = np.linalg.norm(surface.fitted_to_point(b_up) - surface.fitted_to_point(a_up))
    return [
        PathPiece(PhaseKind.LIFT, params.lift_time, fitted_segment(surface, a, a_up)),
        PathPiece(PhaseKind.MOVE, max(across / params.finger_speed, params.dt), fitted_segment(surface, a_up, b_up)),
        PathPiece(PhaseKind.LAND, params.lift_time, fitted_segment(surface, b_up, b)),
    ]


setup = fp.ManipulationSetup()
task = fp.rotation_task((1, 1, 1), math.radians(6.0))
plan = DecomposedPlanner(DecomposedOptions(relocation=high_arc)).plan(task, setup, fp.PlannerSettings(dt=0.05))
print(plan.report.summary())
heights = plan.report.series["fingertip_distance"]
print(f"highest free fingertip {np.max(heights):.3f} m (default paths: {setup.length_scale * 0.05:.3f} m)")
