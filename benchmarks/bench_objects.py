"""The everyday-object benchmark (issue 34): 15 meshes, three 30 degree turns and a regrasp each.

Each shape of [`everyday_objects()`][fingerplan.model.object_set.everyday_objects] at the
hand's scale (2 m across its waist for the thesis hand, 7 cm for another), written to an
STL file, is read as a user's command line would (`hand_scene`: the hand's default
position, density and physics; an exact mesh object, the non-convex ones on their convex
hull) and is given four
tasks: 30 degrees about x, y and z, and a regrasp with the object held still (new
contacts 0.15 m from the ones contact selection takes). Every task is planned at the
defaults a user gets (the decomposed planner, `PlannerSettings()`, the thesis hand's
physics), and a plan counts only when the verifier passes it (the planner returns no
other); with ``--replay`` each verified plan is replayed in MuJoCo and its final
orientation error recorded. A failure is recorded with the planner's named reason.

Writes JSON: per task the result, the wall and CPU time, the reason or the figures;
per object whether it loaded and whether it is convex; the totals.

Run: python benchmarks/bench_objects.py [--replay [turn_z,...]] [--only ball,cube] [--out out/bench/objects.json]
(``--table RESULT.json`` prints the Markdown table of docs/objects.md from a result.)
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

import fingerplan as fp
from fingerplan.errors import FingerplanError
from fingerplan.manipulation.contact_rules import AUTO_CONTACTS, regrasp_targets
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.model.object_set import everyday_objects

#: Words every grasp failure repeats, left out of the table's reasons.
SPEC_WORDS = (
    " with the stated force bound and disturbance (StabilitySpec: mu, max_force, disturbance_force, disturbance_torque)"
)
AXES = {"turn_x": (1.0, 0.0, 0.0), "turn_y": (0.0, 1.0, 0.0), "turn_z": (0.0, 0.0, 1.0)}


def _task(kind: str, setup: fp.ManipulationSetup, centre: np.ndarray, angle_deg: float = 30.0) -> fp.ObjectTask:
    origin = np.asarray(centre, dtype=float)
    if kind == "regrasp":  # as `fingerplan plan --regrasp` with {"contacts": "auto"} makes it
        new = regrasp_targets(setup, AUTO_CONTACTS, np.eye(3), origin)
        return fp.regrasp_task(new.fitted[:, :2], position=origin, keep=new.staying)
    return fp.rotation_task(AXES[kind], math.radians(angle_deg), position=origin)


def _replay(plan: fp.ManipulationPlan, setup: fp.ManipulationSetup) -> dict[str, object]:
    from fingerplan.sim import simulate_plan

    report = simulate_plan(plan, setup)
    return {
        "final_orientation_error_deg": report.final_orientation_error_deg,
        "dropped": bool(report.dropped),
        "ok": bool(report.ok),
    }


def run_task(
    name: str, kind: str, setup: fp.ManipulationSetup, centre: np.ndarray, replay: bool, angle_deg: float = 30.0
) -> dict[str, object]:
    """One task planned at the defaults (a turn of ``angle_deg``): its result and times (and replay)."""
    wall, cpu = time.perf_counter(), time.process_time()
    row: dict[str, object] = {"object": name, "task": kind}
    try:
        task = _task(kind, setup, centre, angle_deg)
        row["keep"] = list(task.keep)  # a regrasp's fingers that keep their contacts
        plan = fp.plan(task, setup, planner="decomposed")
    except FingerplanError as exc:
        row |= {"verified": False, "reason": f"{type(exc).__name__}: {exc}"}
        plan = None
    row |= {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}
    if plan is not None:
        report = plan.report
        row |= {
            "verified": bool(report.ok),
            "samples": report.samples,
            "max_contact_slip_m": float(report.max_contact_slip),
            "coal_stratum_mismatches": int(report.coal_stratum_mismatches),
        }
        if replay:
            row["replay"] = _replay(plan, setup)
    return row


def markdown_table(result: dict) -> str:
    """The docs' table of a result: per object, each task's outcome, wall time and replay error."""
    tasks = list(dict.fromkeys(r["task"] for r in result["tasks"]))
    head = "| object | convex | faces | " + " | ".join(tasks) + " |"
    lines = [head, "|" + "---|" * (3 + len(tasks))]
    failures: list[str] = []
    for obj in result["objects"]:
        if not obj["loaded"]:
            lines.append(f"| {obj['object']} | refused: {obj['reason']} |" + " |" * (1 + len(tasks)))
            continue
        cells = []
        for kind in tasks:
            row = next((r for r in result["tasks"] if r["object"] == obj["object"] and r["task"] == kind), None)
            if row is None:
                cells.append("")
            elif not row["verified"]:
                reason = str(row["reason"]).replace(SPEC_WORDS, "")
                failures.append(f"- {obj['object']}, {kind}: {reason[:400]}")
                cells.append(f"no ({row['wall_s']:.0f} s)")
            else:
                replay = row.get("replay")
                err = f", {replay['final_orientation_error_deg']:.2f} deg" if replay else ""
                cells.append(f"yes ({row['wall_s']:.0f} s{err})")
        hull = "yes" if obj["convex"] else "no (its hull)"
        lines.append(f"| {obj['object']} | {hull} | {obj['faces']} | " + " | ".join(cells) + " |")
    return "\n".join(lines + (["", "Why the others failed:", "", *failures] if failures else []))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/objects.json"), help="the committed one: benchmarks/objects.json"
    )
    parser.add_argument(
        "--replay",
        nargs="?",
        const="turn_x,turn_y,turn_z,regrasp",
        default="",
        help="replay the verified plans of these tasks in MuJoCo (the [sim] extra; default with the flag: all)",
    )
    parser.add_argument("--only", default="", help="comma-separated object names (default: all 15)")
    parser.add_argument("--tasks", default="turn_x,turn_y,turn_z,regrasp", help="comma-separated tasks")
    parser.add_argument("--hand", default="thesis", help="a named hand or a URDF/MJCF file (default: thesis)")
    parser.add_argument("--mu", type=float, default=None, help="friction (default: the defaults' own)")
    parser.add_argument(
        "--size", type=float, default=None, help="waist size [m] (default: 2 for the thesis hand, else 0.07)"
    )
    parser.add_argument("--table", type=Path, default=None, help="print the Markdown table of a result JSON and stop")
    args = parser.parse_args()
    if args.table is not None:
        print(markdown_table(json.loads(args.table.read_text())))
        return

    size = args.size if args.size is not None else (2.0 if args.hand == "thesis" else 0.07)
    shapes = everyday_objects(size)
    names = [n for n in args.only.split(",") if n] or list(shapes)
    unknown = sorted(set(names) - set(shapes))
    if unknown:
        parser.error(f"unknown objects {unknown}: the set is {sorted(shapes)}")
    tasks = [t for t in args.tasks.split(",") if t]
    objects, rows = [], []
    for name in names:
        shape = shapes[name]
        with tempfile.TemporaryDirectory() as tmp:  # as a user has it: a file, the hand's defaults
            path = Path(tmp) / f"{name}.stl"
            shape.mesh.export(path)
            try:
                physics = PhysicalSettings() if args.mu is None else PhysicalSettings(mu=args.mu)
                setup, centre = hand_scene(args.hand, physics, str(path), convex_hull=not shape.convex)
            except FingerplanError as exc:
                objects.append({"object": name, "loaded": False, "reason": str(exc)})
                continue
        faces = len(setup.obj.tessellation.triangles)
        objects.append(
            {"object": name, "loaded": True, "convex": shape.convex, "faces": faces, "mu": setup.stability.mu}
        )
        for kind in tasks:
            row = run_task(name, kind, setup, np.asarray(centre), kind in args.replay.split(","))
            rows.append(row)
            figure = f"{row['wall_s']:6.1f} s" + (f"  {row['reason']}"[:150] if not row["verified"] else "")
            print(f"{name:12s} {kind:8s} {'verified' if row['verified'] else 'FAILED':9s} {figure}", flush=True)
    turns = [r for r in rows if r["task"] != "regrasp"]
    regrasps = [r for r in rows if r["task"] == "regrasp"]
    totals = {
        "objects_loaded": sum(o["loaded"] for o in objects),
        "objects": len(objects),
        "turns_verified": sum(bool(r["verified"]) for r in turns),
        "turns": len(turns),
        "regrasps_verified": sum(bool(r["verified"]) for r in regrasps),
        "regrasps": len(regrasps),
        "wall_s_median": float(np.median([r["wall_s"] for r in rows])) if rows else None,
        "wall_s_p90": float(np.percentile([r["wall_s"] for r in rows], 90)) if rows else None,
    }
    replayed = [r["replay"]["final_orientation_error_deg"] for r in rows if "replay" in r]
    if replayed:
        totals["replay_final_error_deg_median"] = float(np.median(replayed))
        totals["replay_final_error_deg_max"] = float(np.max(replayed))
    result = {
        "benchmark": "objects",
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "hand": args.hand,
        "size_m": size,
        "totals": totals,
        "objects": objects,
        "tasks": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(totals, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
