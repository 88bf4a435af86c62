"""The ``fingerplan`` command.

Subcommands:

``demo``
    The egg rotation with the planners, writing figures, HTML playback, plans and a
    summary into an output folder (the README's main job).
``plan``
    One planner on one rotation of an object (``--object``: the egg, another analytic
    surface or a mesh file), a target pose (``--pose FILE.json``) or a regrasp with the
    object held still (``--regrasp FILE.json``); writes the plan (``.json``, ``.npz``,
    ``.csv``, ``.yaml`` for ROS 2 or ``.xml`` for MuJoCo keyframes) and optionally the HTML
    playback; ``--json`` prints the summary as JSON; ``--explain WHY.json`` writes, when no
    grasp is found, every contact candidate tried and why it failed.
``sweep``
    Many tasks (``--tasks FILE.jsonl`` or ``--random N``) on a Dask cluster: a local one
    by default, ``--scheduler tcp://host:8786`` for a running one; each task's plan and
    result written as it finishes, a summary at the end, resumed when run again
    ([`fingerplan.batch`][fingerplan.batch]). Exits 0 when every task has a result, verified or not.
``verify``
    Re-verify an exported JSON plan from its joint angles and object poses: against the
    world stored in the file, or against one the user names (``--hand``, ``--object``,
    ``--mu``, ``--mass``, ``--gravity``, ...; each difference from the file's is printed
    first, and the named world's own limits apply).
``view``
    Plan and play back live in a local meshcat server (opens in a browser).
``execute``
    Run a task in a closed loop in MuJoCo (the ``[sim]`` extra): a subsegment at a time,
    the object observed and the rest re-planned from what was seen, in a world
    ``--perturb`` changes (friction, mass, centre of mass, a push, observation noise);
    ``--open-loop`` runs the plan without feedback beside it (`fingerplan.execute`). Exits
    1 when a trial ends farther than ``--tolerance`` from the goal or drops the object.
``hands``
    The named hands (``--hand NAME``): fingers, joints, fingertip radius, default object.
``simulate``
    Replay an exported JSON plan in MuJoCo (the ``[sim]`` extra), after verifying it (a
    plan that fails its verification is not replayed: exit 1), and report what the
    object did: orientation and position error, slip, contact events, a drop
    (`fingerplan.sim`); writes the report, its figure, the MJCF model and, with
    ``--html``, the playback with the simulated object. Exits 1 when the object is
    dropped or ends farther than ``--tolerance`` from the planned orientation.

Commands that take time (``plan``, ``demo``, ``view``, ``execute``, ``sweep``) show their
progress on stderr with the time left: a bar on a terminal, elsewhere a line every 10 s
(``sweep``: a line a finished task); ``--quiet`` shows none.

Exit codes: 0 success (a plan that passes), 1 a plan that fails verification, 2 bad
input (unknown names, malformed numbers, unreadable or unwritable files), 3 a planning
failure (no verified plan exists for the request), 4 an unexpected error (a bug: one line,
the traceback with ``--debug``), 5 a sweep's cluster failed (scheduler lost, workers
killed: the unfinished tasks have no result, and running the same sweep again finishes
them), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM). Errors print one line, no
traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan._interrupts import raise_if_interrupted, watching
from fingerplan._io import check_writable
from fingerplan._plan_outputs import check_outputs, check_scene, explain_failure, write_outputs
from fingerplan._progress import progress_bar
from fingerplan._verify_world import differences, file_assumptions, world_of
from fingerplan.cli_options import build_parser
from fingerplan.demo import plan_summary, run_demo
from fingerplan.errors import (
    ClusterLostError,
    FingerplanError,
    InvalidInputError,
    ModelError,
    OutOfReachError,
    PlanFileError,
    PlanningError,
    caused_by_interrupt,
)
from fingerplan.manipulation.contact_rules import contact_rule, regrasp_targets
from fingerplan.manipulation.export import load_plan
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.planners import PLANNERS, Planner, planner_named
from fingerplan.manipulation.relocation import RELOCATIONS
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import check_keep, pose_task, regrasp_task, rotation_task
from fingerplan.manipulation.verify import verify
from fingerplan.model.named_hands import NAMED_HANDS
from fingerplan.viz.playback import PlaybackScene

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_PLANNING, EXIT_BUG, EXIT_CLUSTER = 0, 1, 2, 3, 4, 5
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143


def _settings(args: argparse.Namespace) -> PlannerSettings:
    return PlannerSettings(max_step=math.radians(args.step), dt=1.0 / args.rate, contacts=contact_rule(args.contacts))


def _planner(args: argparse.Namespace, name: str | None = None) -> Planner:
    """The planner of ``--planner`` (or ``name``) with the ``--relocation`` path, if one is given."""
    path = None if args.relocation is None else RELOCATIONS[args.relocation]
    return planner_named(name or args.planner, path)


def _json_file(path: Path, option: str) -> dict[str, Any]:
    """A JSON object from ``path``, or the named error that says what is wrong with it."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InvalidInputError(f"{option}: cannot read a JSON object from {str(path)!r}: {exc}", str(path)) from exc
    if not isinstance(data, dict):
        raise InvalidInputError(f"{option}: {str(path)!r} holds a {type(data).__name__}, not a JSON object", str(path))
    return data


def _task(args: argparse.Namespace, setup: ManipulationSetup, position: list[float]) -> Any:
    """The task: a rotation (``--angle``, ``--axis``), a pose (``--pose``) or a regrasp (``--regrasp``)."""
    if getattr(args, "pose", None) is not None:
        data = _json_file(args.pose, "--pose")
        if "rotation" not in data:
            raise InvalidInputError(f'--pose: {str(args.pose)!r} has no "rotation"', str(args.pose))
        return pose_task(data["rotation"], data.get("position", position), position0=position)
    if getattr(args, "regrasp", None) is not None:
        data = _json_file(args.regrasp, "--regrasp")
        contacts, keep = data.get("contacts"), data.get("keep")
        if keep is not None:
            try:
                keep = check_keep(keep, setup.hand.num_fingers)
            except InvalidInputError as exc:
                raise InvalidInputError(f"--regrasp: {exc}", keep) from exc
        if contacts == "auto":
            grasp = regrasp_targets(setup, contact_rule(args.contacts), np.eye(3), position, data.get("shift"), keep)
            contacts, keep = grasp.fitted, grasp.staying
        elif contacts is None:
            raise InvalidInputError(f'--regrasp: {str(args.regrasp)!r} has no "contacts"', str(args.regrasp))
        return regrasp_task(contacts, position=position, keep=keep or ())
    return rotation_task(args.axis, math.radians(args.angle), position=position)


def _physics(args: argparse.Namespace) -> PhysicalSettings:
    """The physical settings of ``--mu``, ``--mass``, ``--max-force``, ``--disturbance``, ``--tip-radius``, ..."""
    return PhysicalSettings(
        mu=args.mu,
        mass=args.mass,
        max_force=args.max_force,
        disturbance=args.disturbance,
        tip_radius=args.tip_radius,
        gravity=args.gravity,
    )


def _scene(args: argparse.Namespace) -> tuple[ManipulationSetup, list[float]]:
    """The set-up of ``--hand``, the object and the physical settings; the centre (``--position``, ``--height``).

    What is not given comes from the hand (`hand_scene()`).
    """
    setup, centre = hand_scene(
        args.hand,
        _physics(args),
        getattr(args, "object", None),
        getattr(args, "scale", 1.0),
        getattr(args, "convex_hull", False),
        args.tips,
        args.package_dir,
    )
    if getattr(args, "position", None) is not None:
        return setup, list(args.position)
    return setup, [centre[0], centre[1], centre[2] if args.height is None else args.height]


def _cmd_demo(args: argparse.Namespace) -> int:
    check_writable(args.out / "summary.json", "demo folder (--out)")
    names = sorted(PLANNERS) if args.planner == "all" else [args.planner]
    planners = [_planner(args, name) for name in names]
    setup, position = _scene(args)
    with progress_bar("planning", args.time_budget, args.quiet) as (progress, context):
        real_size = not args.no_real_size and args.hand == "thesis"
        summary = run_demo(
            args.out,
            args.angle,
            args.axis,
            planners,
            _settings(args),
            not args.no_html,
            progress,
            position,
            context,
            setup,
            real_size,
        )
    for name, s in summary["plans"].items():
        print(
            f"{name:10s} {s['planner']}: {s['subsegments']} subsegments, {s['samples']} samples, "
            f"slip {s['max_contact_slip_m']:.1e} m, orientation error {s['final_orientation_error_rad']:.1e} rad, "
            f"min link clearance {s['min_link_object_m']:.4f} m, force-closure margin "
            f"{s['min_force_closure_margin']:.3f}, {s['planning_time_s']:.1f} s -> verified"
        )
    real = summary.get("real_size")
    if real is not None and "skipped" in real:
        print(f"real-size turn skipped: {real['skipped']}")
    elif real is not None:
        print(
            f"real size  {real['hand']}, ball of 35 mm radius, 20 deg about z at mu {real['mu']}: "
            f"{real['subsegments']} subsegments, slip {real['max_contact_slip_m']:.1e} m, "
            f"{real['planning_time_s']:.1f} s -> verified"
        )
    pages = "" if args.no_html else ", playback HTML"
    print(f"wrote {args.out}/ (summary.json, figures{pages}, plans)")
    return EXIT_OK


def _cmd_plan(args: argparse.Namespace) -> int:
    check_outputs(args)  # a bad path, format or missing extra costs nothing: before planning
    setup, position = _scene(args)
    scene = check_scene(args, setup)
    planner = _planner(args)
    t0 = time.perf_counter()
    try:
        with progress_bar(args.planner, args.time_budget, getattr(args, "quiet", False)) as (_, context):
            plan = planner.plan(_task(args, setup, position), setup, _settings(args), context)
    except PlanningError as exc:
        if args.explain is not None:
            explain_failure(exc, args.explain)
        raise
    summary = plan_summary(plan, time.perf_counter() - t0)
    raise_if_interrupted()  # nothing written after a Ctrl-C, even one a library swallowed
    write_outputs(args, plan, setup, scene)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(plan.report.summary())
        chosen = ", ".join(f"{n} by {rule}" for rule, n in summary["contacts_by"].items())
        print(f"contacts chosen: {chosen}")
        print(f"wrote {args.out}" + (f" and {args.html}" if args.html else ""))
    return EXIT_OK


def _cmd_verify(args: argparse.Namespace) -> int:
    loaded = load_plan(args.plan)
    try:
        setup = loaded.setup(args.package_dir if args.hand is None and args.package_dir else None)
    except PlanFileError as exc:
        print(f"verdict                  FAIL: {exc}")
        return EXIT_FAILED
    world = world_of(args, setup, _physics(args))
    if world is None:
        rep = verify(loaded, setup)
        assumed, doubts = file_assumptions(setup)
        lines = [assumed, *(d for d in doubts if d.startswith("warning"))]
    else:  # the named world's own limits: the file's are what is being questioned
        rep = verify(loaded, world, world.limits(loaded.limit_settings))
        lines, doubts = differences(setup, world), []
    strict = [d.removeprefix("warning: ") for d in doubts] if args.strict else []
    if args.json:
        print(json.dumps(rep.to_dict() | {"assumptions": lines, "strict_failures": strict}, default=str, indent=2))
    else:
        print("\n".join([*lines, rep.summary()]))
        if strict:
            print(f"verdict (--strict)       FAIL: {'; '.join(strict)}")
    if strict:
        return EXIT_FAILED
    return EXIT_OK if rep.ok else EXIT_FAILED


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fingerplan.sim import SimOptions, SimSettings, build_model, simulate_plan
    from fingerplan.sim.outputs import write_simulation

    for name in ("simulation.json", "simulation.png", "model.xml") + (("playback.html",) if args.html else ()):
        check_writable(args.out / name, "simulation output (--out)")
    loaded = load_plan(args.plan)
    setup = loaded.setup(args.package_dir)
    checked = verify(loaded, setup)  # a plan that fails its own verification is not replayed
    if not checked.ok:
        print(json.dumps(checked.to_dict(), default=str, indent=2) if args.json else checked.summary())
        print("fingerplan: not replayed: the plan fails verification (above)", file=sys.stderr)
        return EXIT_FAILED
    settings = SimSettings(
        control_rate=args.rate,
        tracking_error=args.tracking_error,
        tolerance_deg=3.0 if args.tolerance is None else args.tolerance,
        model=SimOptions(friction=args.friction),
    )
    if args.closed_loop:
        from fingerplan.cli_execute import run_file

        code, text = run_file(args, loaded, setup, settings)
        print(text)
        return code
    if args.perturb or args.open_loop:
        raise InvalidInputError("--perturb and --open-loop go with --closed-loop", args.perturb)
    model = build_model(setup, settings.model)
    report = simulate_plan(loaded, setup, settings, model)
    written = write_simulation(args.out, report, model, loaded if args.html else None, setup)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.summary())
        print("wrote " + ", ".join(str(p) for p in written))
    return EXIT_OK if report.ok else EXIT_FAILED


def _cmd_execute(args: argparse.Namespace) -> int:
    from fingerplan.cli_execute import run

    if args.horizon < 1:
        raise InvalidInputError(f"--horizon must be >= 1, got {args.horizon}", args.horizon)
    setup, position = _scene(args)
    with progress_bar(args.planner, args.time_budget, getattr(args, "quiet", False)) as (_, context):
        code, text = run(args, setup, _task(args, setup, position), _planner(args), _settings(args), context)
    print(text)
    return code


def _cmd_view(args: argparse.Namespace) -> int:
    setup, position = _scene(args)
    planner = _planner(args)
    with progress_bar(args.planner, args.time_budget, getattr(args, "quiet", False)) as (_, context):
        plan = planner.plan(_task(args, setup, position), setup, _settings(args), context)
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
    from fingerplan.cli_sweep import run

    return run(args, _physics(args), lambda: _scene(args))


def _cmd_hands(args: argparse.Namespace) -> int:
    rows = []
    for entry in NAMED_HANDS.values():
        row: dict[str, Any] = {"name": entry.name, "summary": entry.summary, "source": entry.source}
        try:
            hand = entry.load()
        except ModelError as exc:  # its package is not installed
            row["missing"] = str(exc)
        else:
            row |= {
                "fingers": hand.num_fingers,
                "joints": hand.nq,
                "tip_radius_m": hand.tip_radius(1),
                "object": entry.defaults.object,
                "position_m": list(entry.defaults.position),
            }
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    for row in rows:
        if "missing" in row:
            print(f"{row['name']:14s} not available: {row['missing']}")
            continue
        where = ", ".join(f"{c:g}" for c in row["position_m"])
        print(
            f"{row['name']:14s} {row['fingers']} fingers, {row['joints']} joints, "
            f"fingertips {row['tip_radius_m']:g} m; object {row['object']} at ({where}) m; "
            f"{row['summary']} [{row['source']}]"
        )
    return EXIT_OK


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that it unwinds (files closed, clusters shut) as on Ctrl-C."""


def _terminate(signum: int, frame: Any) -> None:
    raise _Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit code (see the module documentation)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    commands = {
        "demo": _cmd_demo,
        "execute": _cmd_execute,
        "hands": _cmd_hands,
        "plan": _cmd_plan,
        "simulate": _cmd_simulate,
        "sweep": _cmd_sweep,
        "verify": _cmd_verify,
        "view": _cmd_view,
    }
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread: leave the signals alone
        previous = None
    try:
        with watching():
            return commands[args.command](args)
    except ClusterLostError as exc:
        print(f"fingerplan: {exc}", file=sys.stderr)
        return EXIT_CLUSTER
    except _Terminated:
        print("fingerplan: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except PlanningError as exc:
        # Contact selection can help where the thesis rule found no grasp, not where the
        # object is out of reach (or its message already says so).
        thesis = getattr(args, "contacts", None) == "thesis" and not isinstance(exc, OutOfReachError)
        hint = "; try --contacts auto" if thesis and "--contacts" not in str(exc) else ""
        print(f"fingerplan: no verified plan: {exc}{hint}", file=sys.stderr)
        return EXIT_PLANNING
    except (FingerplanError, OSError) as exc:  # bad input (InvalidInputError) and unusable files
        print(f"fingerplan: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fingerplan: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: one line, the traceback only when asked for
        if caused_by_interrupt(exc):  # e.g. an import that Ctrl-C stopped
            print("fingerplan: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        if args.debug:
            raise
        print(f"fingerplan: internal error ({type(exc).__name__}: {exc}); rerun with --debug", file=sys.stderr)
        return EXIT_BUG
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
