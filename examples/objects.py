"""Plan and verify on every kind of object: analytic surfaces and meshes read from STL files.

For each object (the egg, a sphere at the palm origin and off it, a flat and a tall
ellipsoid, a superquadric, and three meshes written to STL and read back: an icosphere,
a rounded box, a scanned-looking pebble) it plans 20 degree rotations about x and z and a
regrasp with the object held still, with the decomposed planner and contact selection,
and prints whether each plan passed the verifier, with coal's stratum identification.

    python examples/objects.py            # all 27 plans, about 8 minutes on 2 cores
    python examples/objects.py --quick    # three of them (CI)

Writes ``out/objects/summary.json``, the STL files and the plans (JSON), and the
benchmark set of 15 everyday shapes (``fingerplan.model.object_set``) as STL files at the
thesis hand's scale (``set_thesis/``) and the Allegro's (``set_allegro/``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import fingerplan as fp
from fingerplan.manipulation.contact_selection import select_contacts
from fingerplan.model.meshes import example_meshes
from fingerplan.model.object_set import everyday_objects

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/objects"))
parser.add_argument("--quick", action="store_true", help="three plans instead of 27")
args = parser.parse_args()
(args.out / "meshes").mkdir(parents=True, exist_ok=True)

stl = {}
for name, mesh in example_meshes().items():
    stl[name] = args.out / "meshes" / f"{name}.stl"
    mesh.export(stl[name])
# The benchmark set (benchmarks/bench_objects.py plans on it): 15 everyday shapes at the
# thesis hand's scale and at the Allegro's, as STL files any of the commands read.
for size, folder in ((2.0, "set_thesis"), (0.07, "set_allegro")):
    (args.out / folder).mkdir(parents=True, exist_ok=True)
    for name, shape in everyday_objects(size).items():
        shape.mesh.export(args.out / folder / f"{name}.stl")

# name -> (how to make its surface, where its origin sits in the palm frame)
OBJECTS = {
    "egg": (lambda: fp.egg(), (0.0, 0.0, 0.0)),
    "sphere": (lambda: fp.sphere(1.0), (0.0, 0.0, 0.0)),
    "sphere_off_centre": (lambda: fp.sphere(1.0), (0.05, -0.05, 0.15)),
    "ellipsoid_flat": (lambda: fp.ellipsoid(1.2, 0.9, 0.8), (0.0, 0.0, 0.0)),
    "ellipsoid_tall": (lambda: fp.ellipsoid(0.9, 0.8, 1.2), (0.0, 0.0, 0.0)),
    "superquadric": (lambda: fp.superquadric(0.9, 0.8, 1.0, 4), (0.0, 0.0, 0.0)),
    "icosphere_stl": (lambda: fp.mesh_surface(stl["icosphere"]), (0.0, 0.0, 0.1)),
    "rounded_box_stl": (lambda: fp.mesh_surface(stl["rounded_box"]), (0.0, 0.0, 0.0)),
    "pebble_stl": (lambda: fp.mesh_surface(stl["pebble"]), (0.0, 0.0, 0.0)),
}
TASKS = ("rotate_x", "rotate_z", "regrasp")
RUNS = (
    [("sphere_off_centre", "rotate_z"), ("rounded_box_stl", "regrasp"), ("pebble_stl", "rotate_x")]
    if args.quick
    else [(o, t) for o in OBJECTS for t in TASKS]
)
settings = fp.PlannerSettings(contacts=fp.SelectedContacts())


def make_task(kind: str, setup: fp.ManipulationSetup, position: np.ndarray) -> fp.ObjectTask:
    if kind == "regrasp":  # new contacts 0.15 m from the ones contact selection takes now
        start = select_contacts(setup, np.eye(3), position)
        new = fp.regrasp_contacts(setup, np.eye(3), position, start.fitted)
        return fp.regrasp_task(new.fitted[:, :2], position=position, keep=new.staying)
    axis = [1.0, 0.0, 0.0] if kind == "rotate_x" else [0.0, 0.0, 1.0]
    return fp.rotation_task(axis, math.radians(20.0), position=position)


rows = []
setups: dict[str, fp.ManipulationSetup] = {}
header = ("object", "task", "result", "samples", "margin", "coal band", "unres.", "s")
print("{:18s} {:9s} {:22s} {:>7s} {:>6s} {:>9s} {:>6s} {:>5s}".format(*header))
for name, kind in RUNS:
    make, position = OBJECTS[name]
    if name not in setups:
        setups[name] = fp.ManipulationSetup(obj=fp.GraspedObject(make()))
    setup = setups[name]
    t0 = time.perf_counter()
    row = {"object": name, "task": kind, "fit_error_m": setup.obj.mesh_inset}
    try:
        plan = fp.plan(make_task(kind, setup, np.array(position)), setup, planner="decomposed", settings=settings)
        rep = plan.report
        fp.export_plan(plan, args.out / f"{name}_{kind}.json")
        row.update(
            result="verified",
            samples=rep.samples,
            min_margin=rep.min_stability_margin,
            coal_mismatches=rep.coal_stratum_mismatches,
            coal_unresolved=rep.coal_unresolved,
            band_m=rep.identification_band,
        )
    except fp.FingerplanError as exc:
        row.update(result=type(exc).__name__, error=str(exc))
    row["time_s"] = time.perf_counter() - t0
    rows.append(row)
    print(
        f"{name:18s} {kind:9s} {row['result']:22s} {row.get('samples', 0):7d} "
        f"{row.get('min_margin', math.nan):6.2f} {row.get('band_m', math.nan):9.2e} "
        f"{row.get('coal_unresolved', 0):6d} {row['time_s']:5.1f}",
        flush=True,
    )

(args.out / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
failed = [r for r in rows if r["result"] != "verified"]
print(f"{len(rows) - len(failed)} of {len(rows)} plans verified; wrote {args.out}/")
if failed:
    raise SystemExit(f"not verified: {[(r['object'], r['task'], r['result']) for r in failed]}")
