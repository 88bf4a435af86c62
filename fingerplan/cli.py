"""The ``fingerplan`` command.

Subcommands:

``demo``
    The egg rotation with the planners, writing figures, HTML playback, plans and a
    summary into an output folder (the README's main job).
``plan``
    One planner on one rotation of an object (``--object``: the egg, another analytic
    surface or a mesh file), a target pose (``--pose FILE.json``) or a regrasp with the
    object held still (``--regrasp FILE.json``); writes the plan (``.json``, ``.npz`` or
    ``.csv``) and optionally the HTML playback; ``--json`` prints the summary as JSON.
``sweep``
    Many tasks (``--tasks FILE.jsonl`` or ``--random N``) on a Dask cluster: a local one
    by default, ``--scheduler tcp://host:8786`` for a running one; each task's plan and
    result written as it finishes, a summary at the end, resumed when run again
    ([`fingerplan.batch`][fingerplan.batch]). Exits 0 when every task has a result, verified or not.
``verify``
    Re-verify an exported JSON plan from its joint angles and object poses.
``view``
    Plan and play back live in a local meshcat server (opens in a browser).
``simulate``
    Replay an exported JSON plan in MuJoCo (the ``[sim]`` extra) and report what the
    object did: orientation and position error, slip, contact events, a drop
    (`fingerplan.sim`); writes the report, its figure, the MJCF model and, with
    ``--html``, the playback with the simulated object. Exits 1 when the object is
    dropped or ends farther than ``--tolerance`` from the planned orientation.

Exit codes: 0 success (a plan that passes), 1 a plan that fails verification, 2 bad
input (unknown names, malformed numbers, unreadable or unwritable files), 3 a planning
failure (no verified plan exists for the request), 4 an unexpected error (a bug: one line,
the traceback with ``--debug``), 130 interrupted (Ctrl-C). Errors print one line, no
traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from fingerplan._io import atomic_write, check_writable
from fingerplan.demo import plan_summary, run_demo
from fingerplan.errors import FingerplanError, InvalidInputError, OutOfReachError, PlanFileError, PlanningError
from fingerplan.manipulation.contact_rules import thesis_contacts
from fingerplan.manipulation.contact_selection import regrasp_contacts, select_contacts
from fingerplan.manipulation.export import export_plan, load_plan
from fingerplan.manipulation.pipeline import reporting_progress
from fingerplan.manipulation.planners import PLANNERS, get_planner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import pose_task, regrasp_task, rotation_task
from fingerplan.manipulation.verify import verify
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.objects import named_surface
from fingerplan.viz.playback import PlaybackScene, playback_html

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_PLANNING, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


def _axis(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"axis must be three numbers like 1,1,1, got {text!r}") from exc
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"axis must be three numbers like 1,1,1, got {text!r}")
    return values


def _number(text: str, positive: bool) -> float:
    try:
        v = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc
    if not math.isfinite(v) or (positive and v <= 0):
        raise argparse.ArgumentTypeError(f"expected a {'positive' if positive else 'finite'} number, got {text!r}")
    return v


def _positive(text: str) -> float:
    return _number(text, True)


def _finite(text: str) -> float:
    return _number(text, False)


def _parser() -> argparse.ArgumentParser:

    p = argparse.ArgumentParser(
        prog="fingerplan", description="Stratified manipulation planning with fingertip relocations."
    )
    p.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    sub = p.add_subparsers(dest="command", required=True)

    def task_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--angle", type=_finite, default=30.0, help="rotation angle [deg] (default 30)")
        sp.add_argument("--axis", type=_axis, default=[1.0, 1.0, 1.0], help="rotation axis, e.g. 1,1,1 (default 1,1,1)")
        sp.add_argument("--step", type=_positive, default=2.0, help="largest rotation per subsegment [deg] (default 2)")
        sp.add_argument(
            "--rate",
            type=_positive,
            default=50.0,
            help="samples per second of unit-input flow time (the sampling density; the time law then sets "
            "the times within the joint limits) (default 50)",
        )
        sp.add_argument(
            "--relocation",
            choices=["constant", "straight"],
            default="constant",
            help="a relocating fingertip's path: up the normal, across at constant height over the surface, "
            "down (constant), or up, a straight segment across, down (straight) (default constant)",
        )
        where = sp.add_mutually_exclusive_group()
        where.add_argument(
            "--height", type=_finite, default=0.0, help="height of the object's centre above the palm [m] (default 0)"
        )
        where.add_argument(
            "--position",
            type=_finite,
            nargs=3,
            metavar=("X", "Y", "Z"),
            default=None,
            help="the object's initial position in the palm frame [m] (default 0 0 HEIGHT)",
        )
        sp.add_argument(
            "--time-budget",
            type=_positive,
            default=None,
            help="seconds a planner may spend before it stops with a named error (default: no limit)",
        )
        sp.add_argument(
            "--contacts",
            choices=["thesis", "selected"],
            default="thesis",
            help="contacts at the subsegment ends: the thesis rule (x = +-y in the palm plane) or contact selection "
            "(reach, clearance and a stable grasp along the path; try it when the thesis rule fails) (default thesis)",
        )

    def goal_args(sp: argparse.ArgumentParser) -> None:
        goal = sp.add_mutually_exclusive_group()
        goal.add_argument(
            "--pose",
            type=Path,
            default=None,
            help='instead of --angle/--axis, reach a pose from a JSON file: {"rotation": a 3x3 matrix or a '
            'quaternion [x, y, z, w], "position": [x, y, z]} (default: none)',
        )
        goal.add_argument(
            "--regrasp",
            type=Path,
            default=None,
            help="instead of a rotation, hold the object still and move the fingers to new contacts, from a JSON "
            'file: {"contacts": [[u, v], ...] one per finger, or "auto" with an optional "shift" [m]} (default: none)',
        )

    d = sub.add_parser("demo", help="the egg rotation with every planner, all outputs into a folder")
    d.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    d.add_argument(
        "--planner", choices=[*sorted(PLANNERS), "all"], default="all", help="one planner, or all three (default all)"
    )
    d.add_argument("--no-html", action="store_true", help="skip the HTML playback")
    task_args(d)

    def object_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--object",
            default="egg",
            help="egg, sphere, ellipsoid, superquadric (parameters after ':', e.g. ellipsoid:1.2,0.9,0.8) "
            "or a closed convex mesh file (.stl, .obj, .ply) (default egg)",
        )
        sp.add_argument("--scale", type=_positive, default=1.0, help="scale of the object (default 1)")
        sp.add_argument(
            "--convex-hull", action="store_true", help="plan on a non-convex mesh's convex hull instead of refusing it"
        )

    pl = sub.add_parser("plan", help="plan one rotation and write the plan")
    pl.add_argument(
        "--planner",
        choices=sorted(PLANNERS),
        default="decomposed",
        help="stratified (Algorithm 7), semi (Algorithm 8: contacts held through longer steps) or decomposed "
        "(Algorithm 9: the cheapest order of the strata) (default decomposed)",
    )
    pl.add_argument("--out", type=Path, required=True, help="plan file: .json, .npz or .csv")
    pl.add_argument("--html", type=Path, default=None, help="also write the playback HTML here")
    pl.add_argument(
        "--play", action="store_true", help="the playback page starts playing when opened (default: paused)"
    )
    pl.add_argument(
        "--speed", type=_positive, default=2.0, help="playback speed relative to the plan's time (default 2)"
    )
    pl.add_argument("--json", action="store_true", help="print the summary as JSON")
    task_args(pl)
    goal_args(pl)
    object_args(pl)

    v = sub.add_parser("verify", help="re-verify an exported JSON plan")
    v.add_argument("plan", type=Path, help="an exported JSON plan (fingerplan plan --out plan.json)")
    v.add_argument("--json", action="store_true", help="print the report as JSON")

    si = sub.add_parser("simulate", help="replay an exported JSON plan in MuJoCo (the [sim] extra)")
    si.add_argument("plan", type=Path, help="an exported JSON plan (fingerplan plan --out plan.json)")
    si.add_argument("--out", type=Path, required=True, help="folder: simulation.json, simulation.png, model.xml (MJCF)")
    si.add_argument(
        "--html", action="store_true", help="also write playback.html: the simulated object beside the plan"
    )
    si.add_argument("--rate", type=_positive, default=500.0, help="servo update rate [Hz] (default 500)")
    si.add_argument(
        "--tracking-error",
        type=_positive,
        default=0.1,
        help="joint error [rad] at which a servo reaches its effort limit: its stiffness (default 0.1)",
    )
    si.add_argument("--friction", type=_positive, default=None, help="friction coefficient (default: the plan's)")
    si.add_argument(
        "--tolerance", type=_positive, default=3.0, help="final orientation error [deg] that passes (default 3)"
    )
    si.add_argument("--json", action="store_true", help="print the report as JSON")

    sw = sub.add_parser("sweep", help="plan many tasks (a JSON-lines file or random ones) on a Dask cluster")
    source = sw.add_mutually_exclusive_group(required=True)
    source.add_argument("--tasks", type=Path, help="JSON-lines file, one task a line (fingerplan.batch.TaskSpec)")
    source.add_argument("--random", type=int, metavar="N", help="N random rotation axes (each planner and rule)")
    sw.add_argument("--out", type=Path, required=True, help="sweep folder: results/, plans/, summary.csv/.png")
    sw.add_argument("--scheduler", default=None, help="a running Dask scheduler, e.g. tcp://host:8786")
    sw.add_argument("--workers", type=int, default=None, help="local worker processes (default: cores; 1: no Dask)")
    sw.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")
    sw.add_argument(
        "--angles", type=_finite, nargs="+", default=[15.0, 30.0, 45.0], help="angles [deg] to draw (default 15 30 45)"
    )
    sw.add_argument(
        "--planners", nargs="+", choices=sorted(PLANNERS), default=["decomposed"], help="planners (default decomposed)"
    )
    sw.add_argument(
        "--rules", nargs="+", choices=["thesis", "selected"], default=["thesis"], help="contact rules (default thesis)"
    )
    sw.add_argument("--rate", type=_positive, default=20.0, help="samples per second of flow time (default 20)")
    sw.add_argument("--height", type=_finite, default=0.0, help="height of the egg's centre [m] (default 0)")

    w = sub.add_parser("view", help="plan and play back live in meshcat")
    w.add_argument(
        "--planner",
        choices=sorted(PLANNERS),
        default="decomposed",
        help="stratified (Algorithm 7), semi (Algorithm 8: contacts held through longer steps) or decomposed "
        "(Algorithm 9: the cheapest order of the strata) (default decomposed)",
    )
    w.add_argument("--seconds", type=_positive, default=None, help="keep the server this long (default: until Ctrl-C)")
    task_args(w)
    goal_args(w)
    object_args(w)
    return p


def _settings(args: argparse.Namespace) -> Any:
    return PlannerSettings(
        max_step=math.radians(args.step),
        dt=1.0 / args.rate,
        relocation=args.relocation,
        contacts=args.contacts,
        time_budget=args.time_budget,
    )


def _position(args: argparse.Namespace) -> list[float]:
    return list(args.position) if args.position is not None else [0.0, 0.0, args.height]


def _json_file(path: Path, option: str) -> dict[str, Any]:
    """A JSON object from ``path``, or the named error that says what is wrong with it."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InvalidInputError(f"{option}: cannot read a JSON object from {str(path)!r}: {exc}", str(path)) from exc
    if not isinstance(data, dict):
        raise InvalidInputError(f"{option}: {str(path)!r} holds a {type(data).__name__}, not a JSON object", str(path))
    return data


def _task(args: argparse.Namespace, setup: ManipulationSetup) -> Any:
    """The task: a rotation (``--angle``, ``--axis``), a pose (``--pose``) or a regrasp (``--regrasp``)."""
    position = _position(args)
    if getattr(args, "pose", None) is not None:
        data = _json_file(args.pose, "--pose")
        if "rotation" not in data:
            raise InvalidInputError(f'--pose: {str(args.pose)!r} has no "rotation"', str(args.pose))
        return pose_task(data["rotation"], data.get("position", position), position0=position)
    if getattr(args, "regrasp", None) is not None:
        data = _json_file(args.regrasp, "--regrasp")
        contacts = data.get("contacts")
        if contacts == "auto":
            current = (
                select_contacts(setup, np.eye(3), position)
                if args.contacts == "selected"
                else thesis_contacts(setup, np.eye(3), position)
            )
            shift = data.get("shift")
            contacts = regrasp_contacts(setup, np.eye(3), position, current.fitted, shift).fitted
        elif contacts is None:
            raise InvalidInputError(f'--regrasp: {str(args.regrasp)!r} has no "contacts"', str(args.regrasp))
        return regrasp_task(contacts, position=position)
    return rotation_task(args.axis, math.radians(args.angle), position=position)


def _setup(args: argparse.Namespace) -> ManipulationSetup:
    """The thesis hand and the object of ``--object``, ``--scale``, ``--convex-hull``."""
    return ManipulationSetup(obj=GraspedObject(named_surface(args.object, args.scale, args.convex_hull)))


@contextlib.contextmanager
def _progress_bar(label: str) -> Iterator[Callable[[str], None]]:
    """A bar on stderr (when it is a terminal) over a plan's subsegments, then its verification.

    Yields a function that names what is being planned (a planner, for the demo).
    """
    bar = tqdm(total=0, desc=label, unit="step", file=sys.stderr, disable=not sys.stderr.isatty())

    def update(stage: str, done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.set_description(f"{label}: {stage}" if stage == "verifying" else label, refresh=False)
        bar.refresh()

    def name(text: str) -> None:
        nonlocal label
        label = text
        bar.reset(total=0)
        bar.set_description(label)

    try:
        with reporting_progress(update):
            yield name
    finally:
        bar.close()


def _cmd_demo(args: argparse.Namespace) -> int:
    names = sorted(PLANNERS) if args.planner == "all" else [args.planner]
    with _progress_bar("planning") as progress:
        summary = run_demo(
            args.out, args.angle, args.axis, names, _settings(args), not args.no_html, progress, _position(args)
        )
    for name, s in summary["plans"].items():
        print(
            f"{name:10s} {s['planner']}: {s['subsegments']} subsegments, {s['samples']} samples, "
            f"drift {s['max_contact_drift_m']:.1e} m, orientation error {s['final_orientation_error_rad']:.1e} rad, "
            f"min link clearance {s['min_link_object_m']:.4f} m, force-closure margin "
            f"{s['min_force_closure_margin']:.3f}, {s['planning_time_s']:.1f} s -> verified"
        )
    print(f"wrote {args.out}/ (summary.json, figures, playback HTML, plans)")
    return EXIT_OK


def _cmd_plan(args: argparse.Namespace) -> int:
    if args.out.suffix.lower() not in (".json", ".npz", ".csv"):
        raise InvalidInputError(f"--out must end in .json, .npz or .csv, got {str(args.out)!r}", str(args.out))
    # Both outputs are checked before the planning starts: a bad path costs nothing.
    check_writable(args.out, "plan file (--out)")
    if args.html is not None:
        check_writable(args.html, "playback page (--html)")
    setup = _setup(args)
    t0 = time.perf_counter()
    with _progress_bar(args.planner):
        plan = get_planner(args.planner)(_task(args, setup), setup, _settings(args))
    summary = plan_summary(plan, time.perf_counter() - t0)
    # Every output is made first, then written together: a failure leaves none of them new.
    html = playback_html(plan, setup, speed=args.speed, play=args.play) if args.html is not None else None
    before = args.out.read_bytes() if html is not None and args.out.is_file() else None
    export_plan(plan, args.out)
    if html is not None:
        try:
            atomic_write(args.html, lambda tmp: Path(tmp).write_text(html, encoding="utf-8"))
        except BaseException:  # the plan file goes back to what it was
            if before is None:
                args.out.unlink(missing_ok=True)
            else:
                atomic_write(args.out, lambda tmp: Path(tmp).write_bytes(before))
            raise
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(plan.report.summary())
        print(f"wrote {args.out}" + (f" and {args.html}" if args.html else ""))
    return EXIT_OK


def _cmd_verify(args: argparse.Namespace) -> int:

    loaded = load_plan(args.plan)
    try:
        setup = loaded.setup()
    except PlanFileError as exc:
        print(f"verdict                  FAIL: {exc}")
        return EXIT_FAILED
    rep = verify(loaded, setup)
    if args.json:
        d = dataclasses.asdict(rep)
        d.pop("series", None)
        d["motion"].pop("speed_ratio", None)
        d["ok"] = rep.ok
        print(json.dumps(d, default=str, indent=2))
    else:
        print(rep.summary())
    return EXIT_OK if rep.ok else EXIT_FAILED


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fingerplan.sim import SimOptions, SimSettings, build_model, simulate_plan
    from fingerplan.sim.outputs import write_simulation

    for name in ("simulation.json", "simulation.png", "model.xml") + (("playback.html",) if args.html else ()):
        check_writable(args.out / name, "simulation output (--out)")
    loaded = load_plan(args.plan)
    setup = loaded.setup()
    settings = SimSettings(
        control_rate=args.rate,
        tracking_error=args.tracking_error,
        tolerance_deg=args.tolerance,
        model=SimOptions(friction=args.friction),
    )
    model = build_model(setup, settings.model)
    report = simulate_plan(loaded, setup, settings, model)
    written = write_simulation(args.out, report, model, loaded if args.html else None, setup)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.summary())
        print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK if report.ok else EXIT_FAILED


def _cmd_view(args: argparse.Namespace) -> int:
    setup = _setup(args)
    with _progress_bar(args.planner):
        plan = get_planner(args.planner)(_task(args, setup), setup, _settings(args))
    # SIGTERM and SIGHUP end the server as Ctrl-C does (the scene closes on the way out).
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        with PlaybackScene(plan, setup) as scene:
            until = "Ctrl-C to stop" if args.seconds is None else f"for {args.seconds:g} s"
            print(f"open {scene.play()} (the plan passed verification); serving {until}", flush=True)
            if args.seconds is None:
                while True:
                    time.sleep(1.0)
            else:
                time.sleep(args.seconds)
    except KeyboardInterrupt:
        pass  # the scene has closed its server on the way out
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from fingerplan.batch import load_tasks, plan_many, random_tasks

    if args.workers is not None and args.workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {args.workers}", args.workers)
    if args.random is not None and args.random < 1:
        raise InvalidInputError(f"--random must be >= 1, got {args.random}", args.random)
    if args.tasks is not None:
        specs = load_tasks(args.tasks)
    else:
        position = (0.0, 0.0, args.height)
        specs = random_tasks(args.random, args.seed, args.angles, args.planners, args.rules, position, args.rate)
    results = plan_many(specs, args.out, client=args.scheduler, workers=args.workers, progress=sys.stderr.isatty())
    verified = sum(r.verified for r in results)
    kinds: dict[str, int] = {}
    for r in results:
        if not r.verified:
            kinds[r.status] = kinds.get(r.status, 0) + 1
    print(f"{verified} of {len(results)} tasks verified; not verified: {kinds or 'none'}")
    print(f"wrote {args.out}/ (results/, plans/, summary.csv, summary.png)")
    return EXIT_OK


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit code (see the module documentation)."""
    parser = _parser()
    args = parser.parse_args(argv)
    commands = {
        "demo": _cmd_demo,
        "plan": _cmd_plan,
        "simulate": _cmd_simulate,
        "sweep": _cmd_sweep,
        "verify": _cmd_verify,
        "view": _cmd_view,
    }
    try:
        return commands[args.command](args)
    except PlanningError as exc:
        # Contact selection can help where the thesis rule found no grasp, not where the
        # object is out of reach (or its message already says so).
        thesis = getattr(args, "contacts", None) == "thesis" and not isinstance(exc, OutOfReachError)
        hint = "; try --contacts selected" if thesis and "--contacts selected" not in str(exc) else ""
        print(f"fingerplan: no verified plan: {exc}{hint}", file=sys.stderr)
        return EXIT_PLANNING
    except (FingerplanError, OSError) as exc:  # bad input (InvalidInputError) and unusable files
        print(f"fingerplan: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fingerplan: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: one line, the traceback only when asked for
        if args.debug:
            raise
        print(f"fingerplan: internal error ({type(exc).__name__}: {exc}); rerun with --debug", file=sys.stderr)
        return EXIT_BUG


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
