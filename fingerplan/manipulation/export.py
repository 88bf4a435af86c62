"""Export a manipulation plan to JSON, NPZ or CSV (atomically: all or nothing).

* JSON: the format and its version, the set-up the plan was made for (the hand's URDF
  or MJCF text with its SHA-256, tip frames and quadrants; the object's kind and parameters; the
  contact tolerance, the stability spec), the task, settings (the time law among them),
  phases, verifier report and every sample (times, joint angles, velocities and
  accelerations, object pose, fingertips in the palm frame, stratum labels), and
  ``joint_names``: the joint each column of ``q``, ``qd`` and ``qdd`` holds.
  `load_plan()` refuses another format or version and rebuilds the set-up from the
  file (`LoadedPlan.setup()`), checking the URDF against its hash.
* NPZ: the same samples as arrays (for numpy users), ``joint_names`` naming the columns,
  with the format, version and set-up as a JSON string in ``meta``.
* CSV: one row per sample: time, stratum, phase, subsegment, object position and
  quaternion ``(x, y, z, w)``, the joint angles, then their velocities (``qd_<joint>``)
  and accelerations (``qdd_<joint>``), each column named by the joint it holds.

* YAML: a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` message (``joint_names``, and per
  sample ``positions``, ``velocities``, ``accelerations`` and ``time_from_start``), for a
  ``joint_trajectory_controller`` or ``ros2 topic pub``; no ROS install is needed to write it.

Columns follow the hand's configuration vector (Pinocchio's joint-tree order, which for
the Allegro is not finger by finger): read them by name. Format version 4 (version 3
listed the names finger by finger whatever the columns held).
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._io import atomic_write
from fingerplan.errors import InvalidInputError, ModelError, PlanFileError
from fingerplan.manipulation.limits import StateSettings
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import PathParams, free_clearance
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.trajectory import FittedTrajectory, Phase
from fingerplan.manipulation.transform import JointTrajectory

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MAX_PLAN_BYTES",
    "LoadedPlan",
    "export_plan",
    "load_plan",
    "plan_bytes",
    "plan_to_dict",
    "yaml_number",
]

#: What a plan file says it is, and the version of its layout.
FORMAT, FORMAT_VERSION = "fingerplan-plan", 4
#: The largest plan file `load_plan()` reads (2 GB).
MAX_PLAN_BYTES = 2_000_000_000


@dataclass(frozen=True)
class LoadedPlan:
    """A plan read back from JSON: what the verifier needs to check it again.

    Attributes:
        data: The whole JSON document.
        trajectory: Object poses, labels and phases (the fingertips are not stored).
        joints: The joint trajectory.
        goal_rotation: The task's goal orientation.
        goal_position: The task's goal position [m].
        path: The file it was read from.
    """

    data: dict[str, Any]
    trajectory: FittedTrajectory
    joints: JointTrajectory
    goal_rotation: np.ndarray
    goal_position: np.ndarray
    path: str = ""

    @property
    def limit_settings(self) -> StateSettings:
        """The settings its limits depend on, from the file: the free fingertip's clearance, the acceleration limit.

        Raises:
            PlanFileError: the file's settings state no lift height or time law.
        """
        try:
            settings = self.data["settings"]
            lift = float(settings["lift_height"])
            accel = float(settings["time_law"]["max_acceleration"])
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFileError(self.path, f"its settings state no lift height or time law: {exc!r}") from exc
        return StateSettings(free_clearance(PathParams(lift_height=lift)), accel)

    @property
    def stored_limits(self) -> Any:
        """The limits the file says it was verified against (`verify()` compares them with the set-up's)."""
        return self.data.get("limits")

    def setup(self, package_dirs: Sequence[str | os.PathLike[str]] | None = None) -> ManipulationSetup:
        """The hand and object the plan was made for, rebuilt from the file.

        The hand's meshes are looked for in ``package_dirs``, else as
        [`hand_from_spec()`][fingerplan.model.named_hands.hand_from_spec] finds them.

        Raises:
            PlanFileError: the stored hand's URDF does not match its hash, or the set-up
                cannot be rebuilt from the file (an object made by code alone).
        """
        try:
            return ManipulationSetup.from_spec(self.data.get("setup"), package_dirs)
        except (ModelError, InvalidInputError) as exc:
            raise PlanFileError(self.path, str(exc)) from exc


def load_plan(path: str | os.PathLike[str]) -> LoadedPlan:
    """Read a plan written by `export_plan()` as JSON.

    Raises:
        InvalidInputError: the file is not JSON or not a fingerplan plan (a key is
            missing or an array has the wrong shape), or an NPZ, CSV, YAML or MuJoCo keyframe
            (XML) export (they carry the samples only).
    """
    suffix = Path(path).suffix.lower()
    exports = {".npz": "an NPZ", ".csv": "a CSV", ".yaml": "a ROS 2 (YAML)", ".xml": "a MuJoCo keyframe (XML)"}
    if suffix in exports:
        raise InvalidInputError(
            f"{str(path)!r} is {exports[suffix]} export, for controllers and analysis: it holds the samples, "
            "not the goal and phases a re-verification needs; verify the plan's JSON export (--out plan.json)",
            str(path),
        )
    try:
        size = Path(path).stat().st_size
        if size > MAX_PLAN_BYTES:
            raise InvalidInputError(
                f"{str(path)!r} is {size:,} bytes; a plan file may have at most {MAX_PLAN_BYTES:,}", str(path)
            )
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise InvalidInputError(f"cannot read a plan from {str(path)!r}: {exc}", str(path)) from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise PlanFileError(str(path), f"not a fingerplan plan file (format {got!r}, expected {FORMAT!r})")
    if data.get("format_version") != FORMAT_VERSION:
        raise PlanFileError(
            str(path), f"format version {data.get('format_version')!r}; this fingerplan reads version {FORMAT_VERSION}"
        )
    try:
        smp = data["samples"]
        t = np.asarray(smp["t"], dtype=float)
        q = np.asarray(smp["q"], dtype=float)
        qd = np.asarray(smp["qd"], dtype=float)
        qdd = np.asarray(smp["qdd"], dtype=float)
        pos = np.asarray(smp["object_position"], dtype=float)
        quat = np.asarray(smp["object_quaternion_xyzw"], dtype=float)
        labels = tuple(str(s) for s in smp["stratum"])
        phase = np.asarray(smp["phase"], dtype=int)
        phases = tuple(
            Phase(
                p["kind"],
                p["stratum"],
                float(p["duration"]),
                tuple(p["inputs"]),
                int(p["subsegment"]),
                p["finger"],
                flow_time=float(p["flow_time"]),
            )
            for p in data["phases"]
        )
        goal_r = np.asarray(data["task"]["goal_rotation"], dtype=float)
        goal_p = np.asarray(data["task"]["goal_position"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"{str(path)!r} is not a fingerplan plan: {exc!r}", str(path)) from exc
    n = t.shape[0]
    shapes = {"q": q.shape, "qd": qd.shape, "qdd": qdd.shape, "position": pos.shape, "quaternion": quat.shape}
    if (
        q.ndim != 2
        or q.shape[0] != n
        or qd.shape != q.shape
        or qdd.shape != q.shape
        or pos.shape != (n, 3)
        or quat.shape != (n, 4)
        or len(labels) != n
        or phase.shape != (n,)
        or goal_r.shape != (3, 3)
        or goal_p.shape != (3,)
    ):
        raise InvalidInputError(f"{str(path)!r} is not a fingerplan plan: inconsistent sample arrays {shapes}", shapes)
    rot = np.array([pin.Quaternion(np.asarray(c)).normalized().matrix() for c in quat])
    bottom = max(labels, key=len) if labels else ""
    traj = FittedTrajectory(t, rot, pos, np.zeros((n, 0, 3)), labels, phase, phases, bottom)
    joints = JointTrajectory(t, q, 0.0, 0.0, 0.0, qd, qdd)
    return LoadedPlan(data, traj, joints, goal_r, goal_p, str(path))


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    return np.array([pin.Quaternion(r).coeffs() for r in rotations])


def _timed(values: np.ndarray | None, q: np.ndarray) -> np.ndarray:
    """Velocities or accelerations of a plan with a time law (zeros, which fail the verifier, without)."""
    return np.zeros_like(q) if values is None else values


def _rounded(value: Any) -> Any:
    """The report's figures to 12 significant digits (a plan file is the same bytes for the same input).

    Least-squares forces and projections agree between runs only to round-off;
    ``fingerplan verify`` recomputes every figure anyway.
    """
    if isinstance(value, float):
        return float(f"{value:.12g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def plan_to_dict(plan: ManipulationPlan) -> dict[str, Any]:
    """Everything in a plan as plain JSON-ready data."""
    traj = plan.trajectory
    rep = _rounded(plan.report.to_dict())  # no per-sample series: 'fingerplan verify' recomputes them
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "setup": plan.setup_spec,
        "planner": plan.planner,
        "task": plan.task.to_dict(),
        "settings": plan.settings.to_dict(),
        "options": plan.options,
        "limits": plan.limits.to_dict() if plan.limits is not None else None,
        "subsegments": plan.subsegments,
        "phases": [p.describe() for p in plan.phases],
        "report": rep,
        "extra": json.loads(json.dumps(plan.extra, default=lambda o: list(o))),
        "joint_names": list(plan.joint_names),
        "samples": {
            "t": traj.t.tolist(),
            "q": plan.joints.q.tolist(),
            "qd": _timed(plan.joints.qd, plan.joints.q).tolist(),
            "qdd": _timed(plan.joints.qdd, plan.joints.q).tolist(),
            "object_position": traj.position.tolist(),
            "object_quaternion_xyzw": _quaternions(traj.rotation).tolist(),
            "fingertips_palm": traj.tips_palm().tolist(),
            "stratum": list(traj.label),
            "phase": traj.phase.tolist(),
        },
    }


def _json_bytes(plan: ManipulationPlan) -> bytes:
    return json.dumps(plan_to_dict(plan)).encode("utf-8")


def _npz_bytes(plan: ManipulationPlan) -> bytes:
    traj = plan.trajectory
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        t=traj.t,
        joint_names=np.array(plan.joint_names),
        q=plan.joints.q,
        qd=_timed(plan.joints.qd, plan.joints.q),
        qdd=_timed(plan.joints.qdd, plan.joints.q),
        object_rotation=traj.rotation,
        object_position=traj.position,
        fingertips_object=traj.tips,
        fingertips_palm=traj.tips_palm(),
        stratum=np.array(traj.label),
        phase=traj.phase,
        meta=np.array(json.dumps({"format": FORMAT, "format_version": FORMAT_VERSION, "setup": plan.setup_spec})),
    )
    return buffer.getvalue()


def _csv_bytes(plan: ManipulationPlan) -> bytes:
    traj = plan.trajectory
    quats = _quaternions(traj.rotation)
    names = list(plan.joint_names)
    qd, qdd = _timed(plan.joints.qd, plan.joints.q), _timed(plan.joints.qdd, plan.joints.q)
    text = io.StringIO(newline="")
    w = csv.writer(text)
    rates = [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names]
    w.writerow(["t", "stratum", "phase", "subsegment", "px", "py", "pz", "qx", "qy", "qz", "qw", *names, *rates])
    for n in range(len(traj)):
        sub = traj.subsegment_at(n)
        w.writerow(
            [f"{traj.t[n]:.9g}", traj.label[n], int(traj.phase[n]), sub]
            + [f"{v:.17g}" for v in traj.position[n]]
            + [f"{v:.17g}" for v in quats[n]]
            + [f"{v:.17g}" for v in plan.joints.q[n]]
            + [f"{v:.17g}" for v in qd[n]]
            + [f"{v:.17g}" for v in qdd[n]]
        )
    return text.getvalue().encode("utf-8")


def yaml_number(value: float) -> str:
    """A float as YAML 1.1 reads one back exactly: Python's shortest round trip, with a dot in ``1e-05``'s mantissa."""
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}.0e{exponent}" if e and "." not in mantissa else text


def _ros_yaml_bytes(plan: ManipulationPlan) -> bytes:
    """A ROS 2 ``trajectory_msgs/msg/JointTrajectory`` message as YAML: names, and per sample q, qd, qdd, time."""
    t, q = plan.joints.t, plan.joints.q
    qd, qdd = _timed(plan.joints.qd, q), _timed(plan.joints.qdd, q)

    def row(values: np.ndarray) -> str:
        return "[" + ", ".join(yaml_number(v) for v in values) + "]"

    lines = [
        f"# trajectory_msgs/msg/JointTrajectory: a {FORMAT} version {FORMAT_VERSION} plan's joints ({plan.planner});",
        "# the object's poses and the contacts are in the plan's JSON export.",
        "header:",
        "  stamp: {sec: 0, nanosec: 0}",
        '  frame_id: ""',
        "joint_names: [" + ", ".join(json.dumps(n) for n in plan.joint_names) + "]",
        "points:",
    ]
    for n in range(len(t)):
        nanoseconds = round(float(t[n] - t[0]) * 1e9)
        lines += [
            f"- positions: {row(q[n])}",
            f"  velocities: {row(qd[n])}",
            f"  accelerations: {row(qdd[n])}",
            "  effort: []",
            f"  time_from_start: {{sec: {nanoseconds // 10**9}, nanosec: {nanoseconds % 10**9}}}",
        ]
    return ("\n".join(lines) + "\n").encode("utf-8")


_WRITERS = {".json": _json_bytes, ".npz": _npz_bytes, ".csv": _csv_bytes, ".yaml": _ros_yaml_bytes}


def plan_bytes(plan: ManipulationPlan, suffix: str) -> bytes:
    """The export of ``plan`` in the format of ``suffix`` (``.json``, ``.npz``, ``.csv``, ``.yaml``), as bytes.

    Raises:
        InvalidInputError: an unknown suffix.
    """
    writer = _WRITERS.get(suffix.lower())
    if writer is None:
        raise InvalidInputError(f"unknown export format {suffix!r}; use one of {sorted(_WRITERS)}", suffix)
    return writer(plan)


def export_plan(plan: ManipulationPlan, path: str | os.PathLike[str]) -> Path:
    """Write ``plan`` to ``path``; the format follows the suffix (``.json``, ``.npz``, ``.csv``, ``.yaml``).

    Raises:
        InvalidInputError: an unknown suffix (nothing is written).
    """
    target = Path(path)
    if target.suffix.lower() not in _WRITERS:
        raise InvalidInputError(f"unknown export format {target.suffix!r}; use one of {sorted(_WRITERS)}", str(path))
    data = plan_bytes(plan, target.suffix)
    return atomic_write(target, lambda tmp: Path(tmp).write_bytes(data))
