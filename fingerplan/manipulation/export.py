"""Export a manipulation plan to JSON, NPZ or CSV (atomically: all or nothing).

* JSON: the task, settings, phases, verifier report and every sample (times, joint
  angles, object pose, fingertips in the palm frame, stratum labels).
* NPZ: the same samples as arrays (for numpy users).
* CSV: one row per sample: time, stratum, phase, subsegment, object position and
  quaternion ``(x, y, z, w)``, the joint angles in the hand's order.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from fingerplan._io import atomic_write
from fingerplan.errors import InvalidInputError

if TYPE_CHECKING:  # pragma: no cover
    from fingerplan.manipulation.planners import ManipulationPlan

__all__ = ["export_plan", "plan_to_dict"]


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    return np.array([pin.Quaternion(r).coeffs() for r in rotations])


def plan_to_dict(plan: ManipulationPlan) -> dict[str, Any]:
    """Everything in a plan as plain JSON-ready data."""
    traj = plan.trajectory
    rep = dataclasses.asdict(plan.report)
    rep["failures"] = list(rep["failures"])
    return {
        "planner": plan.planner,
        "task": plan.task.to_dict(),
        "settings": dataclasses.asdict(plan.settings),
        "subsegments": plan.subsegments,
        "phases": [p.describe() for p in plan.phases],
        "report": rep,
        "extra": json.loads(json.dumps(plan.extra, default=lambda o: list(o))),
        "joint_names": [name for f in plan.setup_joint_names for name in f],
        "samples": {
            "t": traj.t.tolist(),
            "q": plan.joints.q.tolist(),
            "object_position": traj.position.tolist(),
            "object_quaternion_xyzw": _quaternions(traj.rotation).tolist(),
            "fingertips_palm": traj.tips_palm().tolist(),
            "stratum": list(traj.label),
            "phase": traj.phase.tolist(),
        },
    }


def _write_json(plan: ManipulationPlan, tmp: str) -> None:
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(plan_to_dict(plan), fh)


def _write_npz(plan: ManipulationPlan, tmp: str) -> None:
    traj = plan.trajectory
    with open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            t=traj.t,
            q=plan.joints.q,
            object_rotation=traj.rotation,
            object_position=traj.position,
            fingertips_object=traj.tips,
            fingertips_palm=traj.tips_palm(),
            stratum=np.array(traj.label),
            phase=traj.phase,
        )


def _write_csv(plan: ManipulationPlan, tmp: str) -> None:
    traj = plan.trajectory
    quats = _quaternions(traj.rotation)
    names = [name for f in plan.setup_joint_names for name in f]
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "stratum", "phase", "subsegment", "px", "py", "pz", "qx", "qy", "qz", "qw", *names])
        for n in range(len(traj)):
            sub = traj.phases[traj.phase[n]].subsegment if traj.phases else 0
            w.writerow(
                [f"{traj.t[n]:.9g}", traj.label[n], int(traj.phase[n]), sub]
                + [f"{v:.17g}" for v in traj.position[n]]
                + [f"{v:.17g}" for v in quats[n]]
                + [f"{v:.17g}" for v in plan.joints.q[n]]
            )


_WRITERS = {".json": _write_json, ".npz": _write_npz, ".csv": _write_csv}


def export_plan(plan: ManipulationPlan, path: str | os.PathLike[str]) -> Path:
    """Write ``plan`` to ``path``; the format follows the suffix (``.json``, ``.npz``, ``.csv``).

    Raises:
        InvalidInputError: an unknown suffix (nothing is written).
    """
    target = Path(path)
    writer = _WRITERS.get(target.suffix.lower())
    if writer is None:
        raise InvalidInputError(f"unknown export format {target.suffix!r}; use one of {sorted(_WRITERS)}", str(path))
    return atomic_write(target, lambda tmp: writer(plan, tmp))
