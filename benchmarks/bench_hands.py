"""The named-hand benchmark (issue 33): each hand's default object regrasped and turned 20 degrees, verified, replayed.

Every named hand (`fingerplan hands`) is set up as ``fingerplan plan --hand NAME`` sets it
up (`hand_scene`: its default object, centre, gravity and density, friction 0.5 unless
``--mu``), and given a regrasp (new contacts 0.15 m times the hand's length scale from the
ones contact selection takes, the object held still; a finger the others cannot hold the
object without keeps its contact, as ``--regrasp`` with ``{"contacts": "auto"}`` plans it)
and turns of 20 degrees about x, y and z, each planned by the decomposed planner at
`PlannerSettings()`. A verified plan is replayed in MuJoCo (`fingerplan simulate`'s
replay) and its final orientation error recorded; a failure is recorded with the planner's named reason.

``allegro-right-mjcf`` is the right Allegro as a lab with MuJoCo would hand it over: an MJCF
that MuJoCo's compiler writes from the example-robot-data URDF (``fusestatic="false"``,
``balanceinertia="true"``), loaded as a hand file (``--hand model.xml --package-dir SHARE``),
given the named ``allegro-right``'s tasks (its ball, centre and gravity) to compare with.

Writes JSON: per task the result, the wall and CPU time, the reason or the replay's
figures. ``--table RESULT.json`` prints the Markdown table of docs/hands.md.

Run: python benchmarks/bench_hands.py [--hands leap,thesis,allegro-right-mjcf] [--tasks regrasp,turn_z] [--mu 0.8]
[--out out/bench/hands.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np
from bench_objects import SPEC_WORDS, run_task

from fingerplan.errors import FingerplanError
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.named_hands import NAMED_HANDS, _erd_urdf

TASKS = ("regrasp", "turn_x", "turn_y", "turn_z")
MJCF = "allegro-right-mjcf"


def mjcf_allegro(folder: Path) -> tuple[Path, Path]:
    """The right Allegro written to ``folder`` as MJCF by MuJoCo's compiler, and the folder its meshes are in."""
    import mujoco

    urdf, share = _erd_urdf("allegro_right_hand.urdf")
    keep = '<mujoco><compiler fusestatic="false" balanceinertia="true" discardvisual="false" strippath="false"/>'
    text = urdf.read_text().replace("package://", f"{share}/")
    (folder / "allegro.urdf").write_text(re.sub(r"(<robot[^>]*>)", r"\1" + keep + "</mujoco>", text, count=1))
    mujoco.mj_saveLastXML(str(folder / "allegro.xml"), mujoco.MjModel.from_xml_path(str(folder / "allegro.urdf")))
    return folder / "allegro.xml", share


def _scene(
    name: str, physics: PhysicalSettings, folder: Path
) -> tuple[ManipulationSetup, tuple[float, float, float], str]:
    """The set-up, the object's centre and the object's name of a named hand or of the MJCF Allegro."""
    if name != MJCF:
        return *hand_scene(name, physics), NAMED_HANDS[name].defaults.object
    xml, share = mjcf_allegro(folder)
    named = NAMED_HANDS["allegro-right"].defaults
    setup, _ = hand_scene(xml, replace(physics, gravity=named.gravity), named.object, package_dirs=[share])
    return setup, named.position, named.object


def _refusal(reason: str) -> str:
    """A planner's refusal in a table cell: where, and what friction the first grasp tried would need."""
    where = reason.replace(SPEC_WORDS, "").split(": ", 2)[1]  # after the error's class name
    if (mu := re.search(r"from mu ([0-9.]+)", reason)) is not None:
        return f"{where}: the first grasp tried holds from mu {mu.group(1)}"
    if "not even mu 2" in reason:
        return f"{where}: not even mu 2 holds the first grasp tried (force or torque bounds)"
    return where


def markdown_table(result: dict) -> str:
    """The docs' table: per hand and task, the outcome, planning time and MuJoCo final error."""
    lines = [
        "| hand | object | task | mu | plan | planning [s CPU] | MuJoCo final error [deg] |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in result["tasks"]:
        if row["verified"]:
            replay = row.get("replay") or {}
            error = f"{replay['final_orientation_error_deg']:.2f}" if replay else "-"
            outcome = "verified" + ("" if replay.get("ok", True) else " (drops in MuJoCo)")
        else:
            outcome, error = _refusal(str(row["reason"])), "-"
        task = row["task"] + (f" (keeps {', '.join(map(str, row['keep']))})" if row.get("keep") else "")
        lines.append(
            f"| {row['object']} | {row['shape']} | {task} | {row['mu']:g} | {outcome} | {row['cpu_s']:.0f} | {error} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/hands.json"), help="the committed one: benchmarks/hands.json"
    )
    parser.add_argument(
        "--hands",
        default=",".join([*NAMED_HANDS, MJCF]),
        help="comma-separated named hands (default: all, and the MJCF)",
    )
    parser.add_argument("--tasks", default=",".join(TASKS), help="comma-separated tasks")
    parser.add_argument("--mu", type=float, default=None, help="friction (default: the defaults' own, 0.5)")
    parser.add_argument("--no-replay", action="store_true", help="do not replay the verified plans in MuJoCo")
    parser.add_argument("--table", type=Path, default=None, help="print the Markdown table of a result JSON and stop")
    args = parser.parse_args()
    if args.table is not None:
        print(markdown_table(json.loads(args.table.read_text())))
        return
    hands = [h for h in args.hands.split(",") if h]
    tasks = [t for t in args.tasks.split(",") if t]
    if unknown := sorted(set(hands) - {*NAMED_HANDS, MJCF}) + sorted(set(tasks) - set(TASKS)):
        parser.error(f"unknown hands or tasks {unknown}: hands {sorted(NAMED_HANDS)}, tasks {list(TASKS)}")
    rows = []
    folder = tempfile.TemporaryDirectory(prefix="bench-hands-")
    for name in hands:
        try:
            physics = PhysicalSettings() if args.mu is None else PhysicalSettings(mu=args.mu)
            setup, centre, shape = _scene(name, physics, Path(folder.name))
        except FingerplanError as exc:  # e.g. the [hands] extra missing
            print(f"{name}: not loaded: {exc}", flush=True)
            continue
        for kind in tasks:
            row = run_task(name, kind, setup, np.asarray(centre), not args.no_replay, angle_deg=20.0)
            row |= {"shape": shape, "mu": setup.stability.mu}
            rows.append(row)
            replay = row.get("replay") or {}
            figure = f"{row['cpu_s']:6.1f} s CPU" + (
                f"  {replay['final_orientation_error_deg']:.3f} deg" if replay else f"  {row.get('reason', '')}"[:150]
            )
            print(f"{name:14s} {kind:8s} {'verified' if row['verified'] else 'FAILED':9s} {figure}", flush=True)
    result = {
        "benchmark": "hands",
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "angle_deg": 20.0,
        "planner": "decomposed",
        "verified": sum(bool(r["verified"]) for r in rows),
        "tasks_run": len(rows),
        "tasks": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
