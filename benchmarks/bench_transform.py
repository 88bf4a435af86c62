"""The fitted-to-joint transform against its floor and against pink, side by side in one process.

Cases, on the same fingertip targets (the decomposed plan of a turn about z, sampled at
100 Hz, so every joint moves), for the thesis hand and for a hand with four joints a finger:

* ``fingerplan``: :func:`fingerplan.manipulation.transform.joint_trajectory`, the Jacobian
  transform (Newton per sample on Pinocchio FK; the joint-centring QP for four joints);
* ``floor``: what any transform must do at least, Pinocchio FK plus every fingertip
  Jacobian once per sample;
* ``pink``: differential IK with pink, tuned fairly: the daqp solver through qpsolvers
  (quadprog if daqp is missing), and per sample as many IK iterations as it takes to
  reach fingerplan's drift (at most 20), so the two are compared at equal accuracy;
* ``open_loop``: (4.21) integrated open loop as the thesis does (thesis hand only).

BLAS threads are pinned to one before numpy loads. Medians and the 10th/90th percentiles
of wall time over repeated runs after a warm-up; the ratios and the drift of each method
go into the JSON.

Run: python benchmarks/bench_transform.py [--quick] [--out benchmarks/transform.json]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import warnings
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from bench import PINK_CAP, drift, floor, measure, pink_transform, transform_open_loop

import fingerplan as fp
from fingerplan.manipulation.transform import joint_trajectory
from fingerplan.model.hand import THESIS_QUADRANTS


def run(quick: bool) -> dict[str, object]:
    warnings.simplefilter("ignore")
    import qpsolvers
    from hands import hand_urdf

    solver = "daqp" if "daqp" in qpsolvers.available_solvers else "quadprog"
    rep = 3 if quick else 10
    angle = 30 if quick else 90
    hands = {
        "thesis": fp.load_thesis_hand(),
        "four_joints": fp.Hand(hand_urdf(four_joints=True), ["f1_tip", "f2_tip", "f3_tip", "f4_tip"], THESIS_QUADRANTS),
    }
    results: dict[str, object] = {
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(), "pinocchio": pin.__version__},
        "blas_threads": 1,
        "pink_solver": solver,
        "quick": quick,
        "cases": {},
    }
    cases: dict[str, dict[str, object]] = results["cases"]  # type: ignore[assignment]
    for name, hand in hands.items():
        setup = fp.ManipulationSetup(hand)
        plan = fp.plan(
            fp.rotation_task((0, 0, 1), math.radians(angle)),
            setup,
            "decomposed",
            fp.PlannerSettings(dt=0.01, max_step=math.radians(10.0)),
        )
        traj, q0 = plan.trajectory, plan.joints.q[0]
        targets = traj.tips_palm()
        out: dict[str, np.ndarray] = {}

        def ours(hand=hand, traj=traj, q0=q0, out=out) -> None:
            out["fingerplan"] = joint_trajectory(hand, traj, q0).q

        ours_stat = measure(ours, rep)
        ours_drift = drift(setup, out["fingerplan"], targets)
        cases[f"{name}/fingerplan"] = ours_stat | {"max_drift_m": ours_drift, "samples": len(traj)}
        floor_stat = measure(lambda setup=setup, out=out: floor(setup, out["fingerplan"]), rep)
        cases[f"{name}/floor"] = floor_stat | {"samples": len(traj)}
        tolerance = max(ours_drift, 1e-15)
        info: dict[str, int] = {}

        def pink_(hand=hand, q0=q0, targets=targets, out=out, info=info, tolerance=tolerance) -> None:
            out["pink"], info["iterations"], info["at_cap"] = pink_transform(hand, q0, targets, tolerance, solver)

        pink_stat = measure(pink_, max(1, rep // 3))
        cases[f"{name}/pink"] = pink_stat | {
            "max_drift_m": drift(setup, out["pink"], targets),
            "iterations": info["iterations"],
            "qps_per_sample": info["iterations"] / max(1, len(traj) - 1),
            "samples_at_cap": info["at_cap"],
            "samples": len(traj),
        }
        if all(f.num_joints == 3 for f in hand.fingers):
            ol = measure(
                lambda setup=setup, q0=q0, targets=targets, out=out: out.__setitem__(
                    "open_loop", transform_open_loop(setup, q0, targets)
                ),
                rep,
            )
            cases[f"{name}/open_loop"] = ol | {"max_drift_m": drift(setup, out["open_loop"], targets)}
        ratios = {
            "fingerplan_over_floor": ours_stat["median_s"] / floor_stat["median_s"],
            "pink_over_fingerplan": pink_stat["median_s"] / ours_stat["median_s"],
        }
        cases[f"{name}/ratios"] = ratios
        for key in [k for k in cases if k.startswith(name + "/") and not k.endswith("ratios")]:
            c = cases[key]
            extra = f", drift {c['max_drift_m']:.1e} m" if "max_drift_m" in c else ""
            ms = {k: c[k] * 1e3 for k in ("median_s", "p10_s", "p90_s")}
            print(f"{key:24s} {ms['median_s']:9.2f} ms (p10 {ms['p10_s']:.2f}, p90 {ms['p90_s']:.2f}){extra}")
        over_floor, over_pink = ratios["fingerplan_over_floor"], ratios["pink_over_fingerplan"]
        print(f"{name}: fingerplan / floor {over_floor:.2f}x, pink / fingerplan {over_pink:.1f}x")
    return results


def baseline_failures(results: dict[str, object]) -> list[str]:
    """The hands on which pink stopped at its cap short of fingerplan's drift: no comparison at equal accuracy."""
    cases: dict[str, dict[str, object]] = results["cases"]  # type: ignore[assignment]
    return [
        f"{key}: {c['samples_at_cap']} samples at the cap of {PINK_CAP} QPs"
        for key, c in cases.items()
        if key.endswith("/pink") and c["samples_at_cap"]
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("out/bench/transform.json"),
        help="the committed one: benchmarks/transform.json",
    )
    args = parser.parse_args()
    results = run(args.quick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    failed = baseline_failures(results)
    if failed:  # the ratios above compare unequal accuracies
        sys.exit("pink did not converge: " + "; ".join(failed))


if __name__ == "__main__":
    main()
