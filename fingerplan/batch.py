"""Many tasks at once: sweeps on a Dask cluster, embedded by default, results never lost.

A `TaskSpec` is plain data (picklable, one JSON line): the rotation, the planner and
its settings, and the set-up as its spec (`ManipulationSetup.spec()`; None for the
thesis hand and the egg). `plan_many()` runs a list of them and writes, as each task
finishes, its verified plan (``plans/NAME.json``) and its result (``results/NAME.json``:
the outcome or the named error, the times, the verification figures), both atomically;
at the end a summary table (``summary.csv``) and figures (``summary.png``). A task whose
result file exists is skipped: running the same sweep again resumes it.

The engine is Dask distributed: by default a ``LocalCluster`` with a worker process per
core (one thread each) that closes at the end, in-process with ``workers=1``, or a running
cluster given by its scheduler's address (``tcp://host:8786``; dask-jobqueue or Kubernetes
deployments work unchanged) or by a ``Client``. Each worker builds a set-up once per spec
(cached) and returns the plan and the result to the client, the one writer of the sweep's
files (`compute_task()`); a result is released from the cluster once stored. A worker that
dies mid-task (killed, out of memory) has its task run again on another; an unexpected
exception is retried twice and then recorded as ``error``; a failure of the cluster (the
scheduler lost, a task cancelled) is no result: the task stays unfinished and
[`ClusterLostError`][fingerplan.errors.ClusterLostError] names them after the rest are stored (a resume runs them).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._dask_sweep import run_on_dask
from fingerplan._io import atomic_write, check_writable
from fingerplan._sweep_report import csv_cell, plot_summary, progress_reporter
from fingerplan.errors import FingerplanError, InvalidInputError
from fingerplan.manipulation.contact_rules import CONTACT_RULES, contact_rule
from fingerplan.manipulation.export import plan_bytes
from fingerplan.manipulation.physical import PHYSICAL_FIELDS, PhysicalSettings, hand_scene
from fingerplan.manipulation.planners import PLANNERS, get_planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import ObjectTask, check_keep, pose_task, regrasp_task, rotation_task
from fingerplan.model.named_hands import NAMED_HANDS

__all__ = [
    "TaskResult",
    "TaskSpec",
    "compute_task",
    "load_tasks",
    "plan_many",
    "random_tasks",
    "run_task",
    "write_summary",
    "write_tasks",
]

_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


@dataclass(frozen=True)
class TaskSpec:
    """One task of a sweep, as plain data.

    Attributes:
        name: Unique within the sweep; names its files (letters, digits, ``_-.``).
        axis: Rotation axis (palm frame).
        angle_deg: Rotation angle [deg].
        position: The object's position [m] (palm frame); None: the hand's (the thesis
            hand's: the palm origin).
        planner: ``stratified``, ``semi`` or ``decomposed``.
        contacts: A contact rule's name (`CONTACT_RULES`: ``auto``, ``selected``, ``thesis``).
        rate_hz: Samples per second of unit-input flow time.
        step_deg: Largest rotation per subsegment [deg].
        setup: JSON text of a set-up's spec (`ManipulationSetup.spec()`); None: the
            hand of ``hand``.
        hand: A named hand or a URDF or MJCF file, with its default object
            ([`hand_scene()`][fingerplan.manipulation.physical.hand_scene]); None: the
            thesis hand and the egg.
        physics: Physical settings on top of the set-up's (`PhysicalSettings`; its
            fields stand beside the others in `to_dict()`: ``mu``, ``mass``,
            ``max_force``, ``disturbance``, ``tip_radius``).
        goal_position: A pose task: the object moves from ``position`` to here [m] while it
            turns by ``angle_deg`` (which may be 0) about ``axis``; None: it turns in place.
        final_contacts: The fitted ``(u, v)`` of each finger's contact at the end; with
            ``angle_deg`` 0 and no ``goal_position``, a regrasp of the object held still.
        keep: A regrasp's fingers that keep their contacts (`regrasp_task()`; a list is made a tuple).
    """

    name: str
    axis: tuple[float, float, float]
    angle_deg: float
    position: tuple[float, float, float] | None = None
    planner: str = "decomposed"
    contacts: str = "auto"
    rate_hz: float = 20.0
    step_deg: float = 2.0
    setup: str | None = None
    physics: PhysicalSettings = field(default_factory=PhysicalSettings)
    hand: str | None = None
    goal_position: tuple[float, float, float] | None = None
    final_contacts: tuple[tuple[float, float], ...] | None = None
    keep: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or not set(self.name) <= _NAME_CHARS or self.name.startswith("."):
            raise InvalidInputError(f"task name {self.name!r}: use letters, digits and _-. only", self.name)
        if self.planner not in PLANNERS:
            raise InvalidInputError(f"task {self.name}: unknown planner {self.planner!r}; {sorted(PLANNERS)}", self)
        if self.contacts not in CONTACT_RULES:
            raise InvalidInputError(
                f"task {self.name}: contacts must be one of {sorted(CONTACT_RULES)}, got {self.contacts!r}", self
            )
        position = self.position if self.position is not None else (0.0, 0.0, 0.0)
        goal = self.goal_position if self.goal_position is not None else (0.0, 0.0, 0.0)
        values = [*self.axis, self.angle_deg, *position, *goal, self.rate_hz, self.step_deg]
        if len(self.axis) != 3 or len(position) != 3 or len(goal) != 3 or not all(math.isfinite(v) for v in values):
            raise InvalidInputError(f"task {self.name}: axis, position and goal_position need 3 finite numbers", self)
        contacts = self.final_contacts or ()
        if any(len(c) != 2 or not all(math.isfinite(x) for x in c) for c in contacts):
            raise InvalidInputError(f"task {self.name}: final_contacts are (u, v) pairs of finite numbers", self)
        if self.angle_deg == 0.0 and self.goal_position is None and not contacts:
            raise InvalidInputError(
                f"task {self.name}: nothing to do: give an angle_deg, a goal_position or final_contacts", self
            )
        if self.keep and (contacts == () or self.angle_deg != 0.0 or self.goal_position is not None):
            raise InvalidInputError(f"task {self.name}: keep is for a regrasp (final_contacts, angle_deg 0)", self)
        try:
            object.__setattr__(self, "keep", check_keep(self.keep))
        except InvalidInputError as exc:
            raise InvalidInputError(f"task {self.name}: {exc}", self) from exc
        if self.rate_hz < 1 or self.step_deg <= 0:
            raise InvalidInputError(f"task {self.name}: rate_hz must be >= 1 and step_deg > 0", self)
        if not isinstance(self.physics, PhysicalSettings):
            raise InvalidInputError(f"task {self.name}: physics must be a PhysicalSettings", self)
        if self.hand is not None and self.setup is not None:
            raise InvalidInputError(f"task {self.name}: give a hand or a set-up, not both", self)
        if self.hand is not None and self.hand not in NAMED_HANDS and not Path(self.hand).is_file():
            raise InvalidInputError(
                f"task {self.name}: unknown hand {self.hand!r}: one of {sorted(NAMED_HANDS)}, or a URDF or MJCF file",
                self,
            )
        own = self.setup is not None or self.hand not in (None, "thesis")
        if self.physics.tip_radius is not None and own:
            raise InvalidInputError(
                f"task {self.name}: tip_radius sets the thesis hand's fingertips; this task has its own hand", self
            )

    def to_dict(self) -> dict[str, Any]:
        """The spec as a JSON-ready dict (the physical settings' fields beside the others)."""
        out = dataclasses.asdict(self)
        out.pop("physics")
        return out | {k: getattr(self.physics, k) for k in PHYSICAL_FIELDS}

    @classmethod
    def from_dict(cls, data: Any) -> TaskSpec:
        """The spec a `to_dict()` dict describes.

        Raises:
            InvalidInputError: not a task spec (the fields are named).
        """
        if not isinstance(data, dict):
            raise InvalidInputError(f"a task is a JSON object, got {str(data)[:100]!r}", data)
        fields = {f.name for f in dataclasses.fields(cls)} - {"physics"} | set(PHYSICAL_FIELDS)
        unknown = set(data) - fields
        if unknown or "name" not in data or "axis" not in data or "angle_deg" not in data:
            raise InvalidInputError(
                f"task {data.get('name')!r}: fields are {sorted(fields)} (name, axis, angle_deg required); "
                f"unknown {sorted(unknown)}",
                data,
            )
        try:
            d = dict(data)
            d["axis"] = tuple(float(x) for x in d["axis"])
            for key in ("position", "goal_position"):
                if d.get(key) is not None:
                    d[key] = tuple(float(x) for x in d[key])
            if d.get("final_contacts") is not None:
                d["final_contacts"] = tuple(tuple(float(x) for x in c) for c in d["final_contacts"])
            for key in ("angle_deg", "rate_hz", "step_deg"):
                if key in d:
                    d[key] = float(d[key])
            d["physics"] = PhysicalSettings.from_dict({k: d.pop(k) for k in PHYSICAL_FIELDS if k in d})
            return cls(**d)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InvalidInputError) and str(exc).startswith("task "):
                raise
            raise InvalidInputError(f"task {data.get('name')!r}: {exc}", data) from exc

    def build(self) -> tuple[ManipulationSetup, ObjectTask]:
        """The task's set-up (built once a process) and its task: a rotation, a pose task or a regrasp.

        Raises:
            FingerplanError: a set-up that cannot be built, or a task it cannot take (e.g.
                final contacts for another number of fingers, or off the object's chart).
        """
        setup, centre = _setup(self.setup, self.physics, self.hand)
        start = self.position if self.position is not None else centre
        contacts = None if self.final_contacts is None else np.array(self.final_contacts)
        if contacts is not None and len(contacts) != setup.hand.num_fingers:
            raise InvalidInputError(
                f"task {self.name}: {len(contacts)} final_contacts for a hand of {setup.hand.num_fingers} fingers", self
            )
        turn = pin.AngleAxis(math.radians(self.angle_deg), _unit(self.axis)).matrix()
        if self.goal_position is not None:
            return setup, pose_task(turn, self.goal_position, position0=start, final_contacts=contacts)
        if self.angle_deg == 0.0:
            check_keep(self.keep, setup.hand.num_fingers)
            return setup, regrasp_task(contacts, position=start, keep=self.keep)
        return setup, rotation_task(self.axis, math.radians(self.angle_deg), position=start, final_contacts=contacts)

    def settings(self) -> PlannerSettings:
        """The planner settings of the task."""
        return PlannerSettings(
            dt=1.0 / self.rate_hz, max_step=math.radians(self.step_deg), contacts=contact_rule(self.contacts)
        )


@dataclass(frozen=True)
class TaskResult:
    """What became of one task.

    Attributes:
        name: The task's name.
        status: ``verified``, the named error's class (``GraspUnreachableError``, ...)
            or ``error`` (an unexpected exception, after the retries).
        message: The error's message (empty when verified).
        seconds: Wall time of the planning and verification [s].
        figures: The verification figures of a verified plan (samples, margins, forces,
            speeds), empty otherwise.
        plan_file: The plan file, relative to the sweep's folder (empty when not verified).
        task: The task spec as a dict.
    """

    name: str
    status: str
    message: str
    seconds: float
    figures: dict[str, float]
    plan_file: str
    task: dict[str, Any]

    @property
    def verified(self) -> bool:
        """True when the task gave a verified plan."""
        return self.status == "verified"


#: Set-ups kept a process: a task file's distinct ones, built once each (a few MB each).
@lru_cache(maxsize=256)
def _setup(
    spec_json: str | None, physics: PhysicalSettings, hand: str | None
) -> tuple[ManipulationSetup, tuple[float, float, float]]:
    """The set-up of a spec or a hand with physical settings and its object's default centre, once per worker."""
    if spec_json is None:
        return hand_scene(hand or "thesis", physics)
    base = ManipulationSetup.from_spec(json.loads(spec_json), local_paths=True)  # made on this machine
    return physics.setup(base=base), (0.0, 0.0, 0.0)


def compute_task(spec: TaskSpec) -> tuple[TaskResult, bytes | None]:
    """Plan one task: its result (a named error is a result too) and its verified plan's JSON export (None if none).

    Writes nothing: the sweep's client stores both (`run_task()` here, `plan_many()` on
    Dask), so a worker that outlives its client never writes a result file.
    """
    t0 = time.perf_counter()
    plan_file, figures, status, message, data = "", {}, "verified", "", None
    try:
        setup, task = spec.build()
        plan = get_planner(spec.planner).plan(task, setup, spec.settings())
        plan_file, data = f"plans/{spec.name}.json", plan_bytes(plan, ".json")
        rep = plan.report
        figures = {
            "samples": rep.samples,
            "duration_s": float(plan.joints.t[-1]) if len(plan.joints.t) else 0.0,
            "min_force_closure_margin": rep.min_stability_margin,
            "max_contact_force_n": rep.max_contact_force,
            "max_torque_over_effort": rep.max_torque_ratio,
            "max_speed_over_limit": rep.motion.max_speed_ratio,
            "max_contact_slip_m": rep.max_contact_slip,
        }
    except FingerplanError as exc:
        status, message = type(exc).__name__, str(exc)
    return TaskResult(spec.name, status, message, time.perf_counter() - t0, figures, plan_file, spec.to_dict()), data


def run_task(spec: TaskSpec, out_dir: str | os.PathLike[str]) -> TaskResult:
    """Plan one task and store its plan and result in ``out_dir`` (atomically); a named error is a result too."""
    return _store(*compute_task(spec), Path(out_dir))


def _error_result(spec: TaskSpec, exc: BaseException) -> TaskResult:
    """An unexpected exception of a task (a bug, not a named error): the result ``error``."""
    return TaskResult(spec.name, "error", f"{type(exc).__name__}: {exc}", 0.0, {}, "", spec.to_dict())


def _unit(axis: Sequence[float]) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(a))
    if norm < 1e-12:
        raise InvalidInputError(f"the rotation axis must be nonzero, got {list(axis)}", axis)
    return a / norm


def _write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _store(result: TaskResult, plan: bytes | None, out: Path) -> TaskResult:
    """Write a task's plan (first) and its result file, each atomically: a result file means its plan is there."""
    if plan is not None:
        atomic_write(out / result.plan_file, lambda tmp: Path(tmp).write_bytes(plan))
    _write_text(out / "results" / f"{result.name}.json", json.dumps(dataclasses.asdict(result), indent=1) + "\n")
    return result


def _same_task(stored: Any, spec: TaskSpec) -> bool:
    """Is the task a result file stores ``spec`` (read as a spec: fields added since default alike)?"""
    try:
        return TaskSpec.from_dict(stored) == spec
    except InvalidInputError:
        return False


def _load_result(path: Path) -> TaskResult | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return TaskResult(**data)
    except (OSError, ValueError, TypeError):
        return None  # unreadable: the task runs again


def plan_many(
    specs: Sequence[TaskSpec],
    out_dir: str | os.PathLike[str],
    client: Any = None,
    workers: int | None = None,
    progress: bool | Callable[[TaskResult], None] = True,
) -> list[TaskResult]:
    """Run the tasks, in parallel, storing each result as it finishes (see the module documentation).

    Args:
        specs: The tasks (unique names).
        out_dir: The sweep's folder; tasks whose result is there already are skipped.
        client: A ``dask.distributed.Client``, or a scheduler address (``tcp://host:8786``);
            None: a ``LocalCluster`` on this machine (closed at the end).
        workers: Worker processes of the local cluster (default: the cores); 1 runs the
            tasks in this process, without Dask.
        progress: A progress bar on stderr (True), none (False), or a function called with
            each result.

    Returns:
        The results of every task, in the order of ``specs`` (those of skipped tasks read
        back from their files).

    Raises:
        InvalidInputError: duplicate names, ``workers`` outside 1..4 x the cores, or a
            scheduler address that is not one (``tcp://host:port``).
        OSError: the folder cannot be written (before any task runs).
    """
    out = Path(out_dir)
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InvalidInputError(f"task names must be unique; repeated: {dup[:5]}", dup)
    most = 4 * (os.cpu_count() or 1)
    if workers is not None and not 1 <= int(workers) <= most:
        raise InvalidInputError(f"workers must be 1..{most} (4 x this machine's cores), got {workers}", workers)
    if isinstance(client, str) and not re.match(r"^tcp://[^\s/]+:\d+$", client):
        raise InvalidInputError(
            f"a scheduler address is like tcp://host:8786 (other protocols: pass a Client), got {client!r}", client
        )
    check_writable(out / "summary.csv", "sweep folder")
    done: dict[str, TaskResult] = {}
    for s in specs:
        r = _load_result(out / "results" / f"{s.name}.json")
        if r is not None and _same_task(r.task, s):
            done[s.name] = r
    todo = [s for s in specs if s.name not in done]
    report = progress_reporter(progress, len(specs), len(done))
    try:
        if todo and client is None and workers == 1:
            for s in todo:
                try:
                    result, plan = compute_task(s)
                except Exception as exc:  # as on Dask: an unexpected error is the task's result
                    result, plan = _error_result(s, exc), None
                done[s.name] = _store(result, plan, out)
                report(done[s.name])
        elif todo:
            for r in run_on_dask(todo, client, workers, compute_task, lambda r, p: _store(r, p, out), _error_result):
                done[r.name] = r
                report(r)
    finally:
        report(None)
    results = [done[s.name] for s in specs]
    write_summary(results, out)
    return results


def write_summary(results: Sequence[TaskResult], out_dir: str | os.PathLike[str]) -> None:
    """The summary table (``summary.csv``) and figures (``summary.png``) of a sweep's results."""
    out = Path(out_dir)
    keys = sorted({k for r in results for k in r.figures})
    rows = [
        [r.name, r.status, r.task["planner"], r.task["contacts"], r.task["angle_deg"], f"{r.seconds:.3f}"]
        + [r.figures.get(k, "") for k in keys]
        + [r.message[:300]]
        for r in results
    ]
    lines = [",".join(["name", "status", "planner", "contacts", "angle_deg", "seconds", *keys, "message"])]
    for row in rows:
        lines.append(",".join(csv_cell(c) for c in row))
    _write_text(out / "summary.csv", "\n".join(lines) + "\n")
    if results:
        plot_summary(results, out / "summary.png")


def random_tasks(
    count: int,
    seed: int = 0,
    angles: Sequence[float] = (15.0, 30.0, 45.0),
    planners: Sequence[str] = ("decomposed",),
    contacts: Sequence[str] = ("auto",),
    position: Sequence[float] = (0.0, 0.0, 0.0),
    rate_hz: float = 20.0,
    setup: str | None = None,
    physics: PhysicalSettings | None = None,
) -> list[TaskSpec]:
    """``count`` random axes (seeded), each with an angle drawn from ``angles``, for every planner and contact rule.

    ``physics`` sets every task's physical settings (default: the set-up's own).
    """
    rng = np.random.default_rng(int(seed))
    specs = []
    for k in range(int(count)):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = float(rng.choice(np.asarray(angles, dtype=float)))
        for planner in planners:
            for rule in contacts:
                specs.append(
                    TaskSpec(
                        f"t{k:04d}-{planner}-{rule}",
                        tuple(float(a) for a in axis),  # type: ignore[arg-type]
                        angle,
                        tuple(float(p) for p in position),  # type: ignore[arg-type]
                        planner,
                        rule,
                        rate_hz,
                        setup=setup,
                        physics=physics or PhysicalSettings(),
                    )
                )
    return specs


def load_tasks(path: str | os.PathLike[str]) -> list[TaskSpec]:
    """The tasks of a JSON-lines file (one `TaskSpec.to_dict()` object a line).

    Raises:
        InvalidInputError: no such file, or a line that is not a task (its number is given).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"cannot read the tasks file {str(p)!r}: {exc.strerror}", str(p)) from exc
    specs = []
    for k, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except (ValueError, RecursionError) as exc:
            raise InvalidInputError(f"{p.name} line {k}: not JSON ({exc})", k) from exc
        try:
            spec = TaskSpec.from_dict(data)
            spec.build()  # its set-up and task, checked now rather than on a worker
        except FingerplanError as exc:
            raise InvalidInputError(f"{p.name} line {k}: {exc}", k) from exc
        specs.append(spec)
    if not specs:
        raise InvalidInputError(f"{p.name} holds no tasks", str(p))
    return specs


def write_tasks(specs: Iterable[TaskSpec], path: str | os.PathLike[str]) -> None:
    """Write tasks as JSON lines (atomically): the file `load_tasks()` reads."""
    _write_text(Path(path), "".join(json.dumps(s.to_dict()) + "\n" for s in specs))
