"""The ``fingerplan`` command's options: the parser of every subcommand (`build_parser()`).

Names users type (planners, contact rules, relocation paths) are offered from the
registries that parse them ([`PLANNERS`][fingerplan.manipulation.planners.PLANNERS],
[`CONTACT_RULES`][fingerplan.manipulation.contact_rules.CONTACT_RULES],
[`RELOCATIONS`][fingerplan.manipulation.relocation.RELOCATIONS]); numbers are checked here,
before any work.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import NoReturn

from fingerplan.manipulation.contact_rules import CONTACT_RULES
from fingerplan.manipulation.planners import PLANNERS
from fingerplan.manipulation.relocation import RELOCATIONS
from fingerplan.model.named_hands import NAMED_HANDS

__all__ = ["build_parser"]


def _three(text: str, what: str, example: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{what} must be three numbers like {example}, got {text!r}") from exc
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} must be three finite numbers like {example}, got {text!r}")
    return values


def _axis(text: str) -> list[float]:
    return _three(text, "axis", "1,1,1")


def _gravity(text: str) -> tuple[float, float, float]:
    x, y, z = _three(text, "gravity", "0,0,-9.81")
    return (x, y, z)


def _number(text: str, smallest: float | None = None, strict: bool = True) -> float:
    """A finite number, above ``smallest`` (``strict``) or at least it."""
    try:
        v = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from exc
    low = smallest is not None and (v <= smallest if strict else v < smallest)
    if not math.isfinite(v) or low:
        bound = "" if smallest is None else f" {'above' if strict else 'at least'} {smallest:g}"
        raise argparse.ArgumentTypeError(f"expected a finite number{bound}, got {text!r}")
    return v


def _positive(text: str) -> float:
    return _number(text, 0.0)


def _rate(text: str) -> float:
    """A sampling rate: at least 1 sample a unit of flow time."""
    return _number(text, 1.0, strict=False)


def _non_negative(text: str) -> float:
    return _number(text, 0.0, strict=False)


def _finite(text: str) -> float:
    return _number(text)


def _physics_args(sp: argparse.ArgumentParser) -> None:
    """``--mu``, ``--mass``, ``--max-force``, ``--disturbance``, ``--tip-radius``, ``--gravity``: physics."""
    g = sp.add_argument_group("physical settings (fingerplan.manipulation.physical.PhysicalSettings)")
    g.add_argument(
        "--mu", type=_non_negative, default=None, help="friction coefficient at the fingertips (default 0.5)"
    )
    g.add_argument("--mass", type=_positive, default=None, help="the object's mass [kg] (default 1)")
    g.add_argument(
        "--max-force", type=_positive, default=None, help="largest contact force [N] (default 5 x the weight)"
    )
    g.add_argument(
        "--disturbance",
        type=_non_negative,
        default=None,
        help="force [N] every grasp must resist along each palm axis on top of the weight, and that force x the "
        "object's radius as a torque (default 0.1 x the weight)",
    )
    g.add_argument(
        "--tip-radius",
        type=_positive,
        default=None,
        help="the thesis hand's fingertip sphere radius [m]; its link capsules get at most 0.8 of it (default 0.03)",
    )
    g.add_argument(
        "--gravity",
        type=_gravity,
        default=None,
        metavar="X,Y,Z",
        help="gravity in the palm frame [m/s^2], i.e. how the hand is turned (default: the hand's; the thesis "
        "hand and a hand file: 0,0,-9.81)",
    )


def _hand_args(sp: argparse.ArgumentParser, default: str | None = "thesis") -> None:
    """``--hand``, ``--tips``, ``--package-dir``: the hand (`fingerplan.model.named_hands`)."""
    g = sp.add_argument_group("the hand (fingerplan.model.named_hands; 'fingerplan hands' lists the named ones)")
    what = "default thesis: the egg at the palm origin" if default else "default: the plan's"
    g.add_argument(
        "--hand",
        default=default,
        help=f"a named hand ({', '.join(NAMED_HANDS)}) or a URDF (.urdf) or MJCF (.xml) file; it sets the default "
        f"object and where it is held ({what})",
    )
    g.add_argument(
        "--tips",
        nargs="+",
        metavar="FRAME",
        default=None,
        help="a hand file's fingertip frames, one per finger (default: found: each leaf link that ends a chain of "
        "three or more revolute joints)",
    )
    _package_dir_arg(g, "the file's folder and its parents")


def _package_dir_arg(group: argparse._ActionsContainer, default: str) -> None:
    """``--package-dir``: where a hand file's meshes are."""
    group.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="where the hand's meshes are: the folder a URDF's package:// paths or an MJCF's mesh files start in, "
        f"repeatable (default: {default})",
    )


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (what was wrong, and where the usage is), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (usage: {self.prog} --help)\n")


def _quiet_arg(sp: argparse.ArgumentParser) -> None:
    sp.add_argument(
        "--quiet",
        action="store_true",
        help="no progress on stderr (default: a bar on a terminal, else a line each 10 s)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``fingerplan`` command's parser: every subcommand and its options (errors in one line)."""
    p = _OneLineParser(prog="fingerplan", description="Stratified manipulation planning with fingertip relocations.")
    p.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    sub = p.add_subparsers(dest="command", required=True)

    def task_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--angle", type=_finite, default=30.0, help="rotation angle [deg] (default 30)")
        sp.add_argument("--axis", type=_axis, default=[1.0, 1.0, 1.0], help="rotation axis, e.g. 1,1,1 (default 1,1,1)")
        sp.add_argument("--step", type=_positive, default=2.0, help="largest rotation per subsegment [deg] (default 2)")
        sp.add_argument(
            "--rate",
            type=_rate,
            default=50.0,
            help="samples per second of unit-input flow time (the sampling density; the time law then sets "
            "the times within the joint limits) (default 50)",
        )
        sp.add_argument(
            "--relocation",
            choices=sorted(RELOCATIONS),
            default=None,
            help="a relocating fingertip's path in the semi and decomposed planners: up the normal, across at "
            "constant height over the surface, down (constant), or up, a straight segment across, down (straight) "
            "(default constant; the stratified planner's fingers follow its flows)",
        )
        where = sp.add_mutually_exclusive_group()
        where.add_argument(
            "--height",
            type=_finite,
            default=None,
            help="height of the object's centre above the palm [m] (default: the hand's; the thesis hand: 0)",
        )
        where.add_argument(
            "--position",
            type=_finite,
            nargs=3,
            metavar=("X", "Y", "Z"),
            default=None,
            help="the object's initial position in the palm frame [m] (default: the hand's; the thesis hand: 0 0 0)",
        )
        sp.add_argument(
            "--time-budget",
            type=_positive,
            default=None,
            help="seconds a planner may spend before it stops with a named error (default: no limit)",
        )
        sp.add_argument(
            "--contacts",
            choices=sorted(CONTACT_RULES),
            default="auto",
            help="contacts at the subsegment ends: the thesis rule (x = +-y in the palm plane), contact selection "
            "(reach, clearance and a stable grasp along the path), or auto: the thesis rule's contacts where they "
            "keep selection's checks, selection's elsewhere (default auto)",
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
            'file: {"contacts": [[u, v], ...] one per finger, or "auto" with an optional "shift" [m]; optional "keep": '
            '[fingers that keep their contacts]; with "auto" and no "keep", a finger the others cannot hold the '
            "object without keeps its contact} (default: none)",
        )

    d = sub.add_parser("demo", help="the egg rotation with every planner, all outputs into a folder")
    _quiet_arg(d)
    d.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    d.add_argument(
        "--planner", choices=[*sorted(PLANNERS), "all"], default="all", help="one planner, or all three (default all)"
    )
    d.add_argument("--no-html", action="store_true", help="skip the HTML playback")
    d.add_argument(
        "--no-real-size",
        action="store_true",
        help="skip the real-size turn: the LEAP hand turning a ball of 35 mm radius 20 deg about z at the "
        "default friction (written as *_leap.*; only with the thesis hand)",
    )
    task_args(d)
    _hand_args(d)
    _physics_args(d)

    def object_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--object",
            default=None,
            help="egg, sphere, ellipsoid, superquadric (parameters after ':', e.g. ellipsoid:1.2,0.9,0.8) "
            "or a closed convex mesh file (.stl, .obj, .ply) (default: the hand's; the thesis hand: egg)",
        )
        sp.add_argument("--scale", type=_positive, default=1.0, help="scale of the object (default 1)")
        sp.add_argument(
            "--convex-hull", action="store_true", help="plan on a non-convex mesh's convex hull instead of refusing it"
        )

    pl = sub.add_parser("plan", help="plan one rotation and write the plan")
    _quiet_arg(pl)
    pl.add_argument(
        "--planner",
        choices=sorted(PLANNERS),
        default="decomposed",
        help="stratified (Algorithm 7), semi (Algorithm 8: contacts held through longer steps) or decomposed "
        "(Algorithm 9: the cheapest order of the strata) (default decomposed)",
    )
    pl.add_argument(
        "--out",
        type=Path,
        required=True,
        help="plan file: .json, .npz or .csv; .yaml: a ROS 2 trajectory_msgs/JointTrajectory message; "
        ".xml: MuJoCo keyframes, a key a sample, in the scene 'simulate' builds (the [sim] extra)",
    )
    pl.add_argument("--html", type=Path, default=None, help="also write the playback HTML here")
    pl.add_argument(
        "--explain",
        type=Path,
        default=None,
        metavar="WHY.json",
        help="if no plan is found: write every contact candidate tried and why it failed here, and a figure "
        "beside it (WHY.png)",
    )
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
    _hand_args(pl)
    _physics_args(pl)

    v = sub.add_parser(
        "verify",
        help="re-verify an exported JSON plan: against the world it was made for, or one named by "
        "--hand, --object and the physical settings",
    )
    v.add_argument("plan", type=Path, help="an exported JSON plan (fingerplan plan --out plan.json)")
    v.add_argument("--json", action="store_true", help="print the report as JSON")
    v.add_argument(
        "--strict",
        action="store_true",
        help="also fail a plan whose file assumes physics other than the defaults (friction, force bound, "
        "disturbance, closure) or implausible physics (gravity not 9.81 m/s^2, mu above 2)",
    )
    object_args(v)
    _hand_args(v, default=None)
    _physics_args(v)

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
        "--tolerance",
        type=_positive,
        default=None,
        help="final orientation error [deg] that passes (default 3; with --closed-loop 1, what the loop aims at)",
    )
    si.add_argument("--json", action="store_true", help="print the report as JSON")
    _package_dir_arg(si, "none: a named hand's, or a hand file's without mesh files")
    si.add_argument(
        "--closed-loop",
        action="store_true",
        help="run the plan in a closed loop (fingerplan execute's): a subsegment at a time, re-planned from the "
        "observed object; writes execution.json, execution.png and plan_NN.json instead",
    )
    si.add_argument("--perturb", default=None, help="with --closed-loop: what the world gets wrong (as execute's)")
    si.add_argument("--seed", type=int, default=0, help="with --closed-loop: the perturbation's seed (default 0)")
    si.add_argument("--open-loop", action="store_true", help="with --closed-loop: also run it open loop, beside")

    ex = sub.add_parser(
        "execute", help="run a task in a closed loop in MuJoCo (the [sim] extra): observe, re-plan, finish the turn"
    )
    _quiet_arg(ex)
    ex.add_argument("--planner", choices=sorted(PLANNERS), default="decomposed", help="planner (default decomposed)")
    ex.add_argument(
        "--out", type=Path, required=True, help="folder: execution.json, execution.png, plan_00.json, ... (re-plans)"
    )
    ex.add_argument(
        "--perturb",
        default=None,
        help="what the simulated world gets wrong, e.g. friction=0.7,mass=1.3,com=0.005/0/0,push=2N@3s/0.2s,"
        "noise=0.2deg/0.5mm (friction and mass: scales; com: metres in the object frame; push: a horizontal "
        "force in a direction drawn from the seed; noise: on the observed pose) (default: none)",
    )
    ex.add_argument("--seed", type=int, default=0, help="seed of the perturbation's random parts (default 0)")
    ex.add_argument("--trials", type=int, default=1, help="trials, seeds --seed, --seed + 1, ... (default 1)")
    ex.add_argument("--open-loop", action="store_true", help="also run the first plan without feedback, beside")
    ex.add_argument("--html", action="store_true", help="also write playback.html: the pieces run, MuJoCo's object")
    ex.add_argument(
        "--tolerance", type=_positive, default=1.0, help="final orientation error [deg] that passes (default 1)"
    )
    ex.add_argument(
        "--horizon",
        type=int,
        default=1,
        help="subsegments a re-plan plans ahead (default 1; it widens to the "
        "whole rest where a short one finds no grasp)",
    )
    ex.add_argument("--sim-rate", type=_positive, default=500.0, help="servo update rate [Hz] (default 500)")
    ex.add_argument("--json", action="store_true", help="print the trials as JSON")
    task_args(ex)
    goal_args(ex)
    object_args(ex)
    _hand_args(ex)
    _physics_args(ex)

    sw = sub.add_parser("sweep", help="plan many tasks (a JSON-lines file or random ones) on a Dask cluster")
    _quiet_arg(sw)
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
        "--rules", nargs="+", choices=sorted(CONTACT_RULES), default=["auto"], help="contact rules (default auto)"
    )
    sw.add_argument("--rate", type=_rate, default=20.0, help="samples per second of flow time, at least 1 (default 20)")
    sw.add_argument(
        "--height",
        type=_finite,
        default=None,
        help="height of the object's centre [m] (default: the hand's; the thesis hand: 0)",
    )
    _hand_args(sw)
    _physics_args(sw)

    w = sub.add_parser("view", help="plan and play back live in meshcat")
    _quiet_arg(w)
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
    _hand_args(w)
    _physics_args(w)

    h = sub.add_parser("hands", help="list the named hands (--hand NAME): fingers, joints, fingertip radius")
    h.add_argument("--json", action="store_true", help="print the list as JSON")
    return p
