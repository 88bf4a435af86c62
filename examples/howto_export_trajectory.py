"""How to: export a time-parametrised joint trajectory for a controller.

A plan's joints carry their time law (each phase from rest to rest within the URDF's speed
limits and a stated acceleration limit). ``plan.resample(rate)`` gives uniform samples of
angles, velocities and accelerations; ``export_plan`` writes JSON (re-verifiable), NPZ,
CSV (for controllers and analysis) or YAML (a ROS 2 ``trajectory_msgs/JointTrajectory``
message). Every column is named by the joint it holds (``plan.joint_names``). With MuJoCo
(the ``[sim]`` extra), ``fingerplan.sim.keyframes.keyframe_mjcf`` writes the scene with a
keyframe a sample (``fingerplan plan --out plan.xml`` does the same).

Run: python examples/howto_export_trajectory.py [--out out/howto] [--rate 200]
"""

import argparse
import math
from pathlib import Path

import numpy as np

import fingerplan as fp
from fingerplan.errors import ModelError

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("out/howto"))
parser.add_argument("--rate", type=float, default=200.0, help="controller rate [Hz] (default 200)")
args = parser.parse_args()

setup = fp.ManipulationSetup()
plan = fp.plan(fp.rotation_task((1, 1, 1), math.radians(4.0)), setup, settings=fp.PlannerSettings(dt=0.05))
samples = plan.resample(args.rate)  # uniform: t, q, qd, qdd
vmax = setup.hand.model.velocityLimit
print(f"{len(samples.t)} samples at {args.rate:g} Hz over {samples.t[-1]:.2f} s")
print(f"largest joint speed {np.max(np.abs(samples.qd)):.3f} rad/s (limit {np.min(vmax):g})")
print(
    f"largest joint acceleration {np.max(np.abs(samples.qdd)):.3f} rad/s^2 (limit {plan.settings.max_acceleration:g})"
)
args.out.mkdir(parents=True, exist_ok=True)
uniform = args.out / f"joints_{args.rate:g}hz.csv"
np.savetxt(
    uniform,
    np.column_stack([samples.t, samples.q, samples.qd]),
    delimiter=",",
    header=",".join(["t", *plan.joint_names, *(f"qd_{name}" for name in plan.joint_names)]),
    comments="",
)
for suffix in ("json", "npz", "csv", "yaml"):  # the plan's own samples (JSON: with object poses and strata)
    fp.export_plan(plan, args.out / f"plan.{suffix}")
written = "plan.json, .npz, .csv, .yaml"
try:
    from fingerplan.sim.keyframes import keyframe_mjcf

    (args.out / "plan.xml").write_text(keyframe_mjcf(plan, setup), encoding="utf-8")
    written += ", .xml (MuJoCo keyframes)"
except ModelError as exc:  # no MuJoCo here: the other files stand
    print(f"no MuJoCo keyframes: {exc}")
print(f"wrote {uniform} and {written}")
