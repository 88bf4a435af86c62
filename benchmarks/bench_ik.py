"""Cold-started inverse kinematics: later starts screened together, every start in turn, many targets at once.

For each hand, targets a finger: drawn uniformly in its reach sphere (most out of reach
for the Allegro), and from forward kinematics at random joints, as they are and moved by
3 % of the reach (reachable, and near the workspace's border). Both ways run on the same
targets in one process (``fingerplan.model.ik.SEQUENTIAL_STARTS`` 2 against unbounded);
the JSON gives each way's CPU time per target (median, 10th and 90th percentiles, total)
and how many targets each reached, with any target one reached and the other did not.
Beside them, ``batched``: all of a finger's targets of a kind in one call of
``fingerplan.model._ik_batch.inverse_kinematics_each`` (contact selection's way; its CPU
time is the call's, a share per target), with the targets where it disagrees with the
screened per-point IK (reached or not, or joints more than 1e-9 rad apart).

With ``--plans N``, also whole plans side by side: the right Allegro's 20-degree turn about
z at the defaults (mu 0.5; contact selection screens thousands of candidates), planned N
times each way in turn, contact selection's IK batched or per point (the IK it had before),
the CPU time of each plan, and whether the plans agree (joints to 1e-9 rad).

Run: python benchmarks/bench_ik.py [--hands allegro-right,thesis] [--targets 150] [--plans 2]
     [--out out/bench/ik.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np

import fingerplan.model.ik as ik
from fingerplan.errors import SingularConfigurationError, UnreachableError
from fingerplan.model._ik_batch import inverse_kinematics_each
from fingerplan.model.named_hands import load_hand

WAYS = {"screened": ik.SEQUENTIAL_STARTS, "every_start": 10**9}


def targets_of(hand, f, count: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The three kinds of target of finger ``f`` (palm frame)."""
    reach = hand.reach(f.index)
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    sphere = f.base.translation + d * reach * rng.uniform(0, 1, count)[:, None] ** (1 / 3)
    qs = f.lower + rng.uniform(0, 1, (count, f.num_joints)) * (f.upper - f.lower)
    fk = np.array([hand.fingertip_positions(hand.set_finger_q(hand.neutral(), f.index, q))[f.index - 1] for q in qs])
    return {
        "reach_sphere": sphere,
        "forward_kinematics": fk,
        "moved_3pc": fk + rng.normal(size=fk.shape) * 0.03 * reach,
    }


def solve(hand, finger: int, target: np.ndarray) -> tuple[np.ndarray | None, float]:
    """The IK's joints (None: refused) and its CPU time."""
    c0 = time.process_time()
    try:
        q = hand.inverse_kinematics(finger, target, check_limits=False).q
    except (UnreachableError, SingularConfigurationError):
        q = None
    return q, time.process_time() - c0


def run(name: str, count: int, seed: int) -> dict:
    """Both ways on one hand's targets."""
    hand = load_hand(name)
    rng = np.random.default_rng(seed)
    out: dict = {"hand": name, "kinds": {}}
    for f in hand.fingers:
        for kind, pts in targets_of(hand, f, count, rng).items():
            row = out["kinds"].setdefault(
                kind,
                {w: {"cpu": [], "reached": 0} for w in WAYS}
                | {"disagree": 0, "batched": {"cpu_total_s": 0.0, "reached": 0, "disagree": 0}},
            )
            ik.SEQUENTIAL_STARTS = WAYS["screened"]  # contact selection's
            c0 = time.process_time()
            batched = inverse_kinematics_each(hand, f.index, pts)
            row["batched"]["cpu_total_s"] += time.process_time() - c0
            for p, got in zip(pts, batched):
                answers = {}
                for way, starts in WAYS.items():  # side by side, target by target
                    ik.SEQUENTIAL_STARTS = starts
                    answers[way], cpu = solve(hand, f.index, p)
                    row[way]["cpu"].append(cpu)
                    row[way]["reached"] += answers[way] is not None
                a, b = answers.values()
                row["disagree"] += (a is None) != (b is None) or (a is not None and not np.array_equal(a, b))
                c = getattr(got, "q", None)
                row["batched"]["reached"] += c is not None
                row["batched"]["disagree"] += (a is None) != (c is None) or (
                    a is not None and not np.allclose(a, c, rtol=0.0, atol=1e-9)
                )
    ik.SEQUENTIAL_STARTS = WAYS["screened"]
    for row in out["kinds"].values():
        for way in WAYS:
            cpu = np.array(row[way].pop("cpu"))
            p10, p50, p90 = np.percentile(cpu, [10, 50, 90])
            row[way] |= {"targets": len(cpu), "cpu_total_s": float(cpu.sum()), "cpu_median_ms": 1e3 * p50}
            row[way] |= {"cpu_p10_ms": 1e3 * p10, "cpu_p90_ms": 1e3 * p90}
        row["speedup_total"] = row["every_start"]["cpu_total_s"] / row["screened"]["cpu_total_s"]
        row["batched"]["targets"] = row["screened"]["targets"]
        row["batched"]["speedup_over_screened"] = row["screened"]["cpu_total_s"] / row["batched"]["cpu_total_s"]
    return out


def _per_point(hand, finger: int, targets: np.ndarray) -> list:
    """Contact selection's IK one target at a time (as before the batched IK)."""
    out = []
    for p in targets:
        try:
            out.append(hand.inverse_kinematics(finger, p, check_limits=False))
        except (UnreachableError, SingularConfigurationError) as exc:
            out.append(exc)
    return out


def plans(count: int) -> dict:
    """The Allegro's 20-degree turn about z planned ``count`` times each way, alternating: CPU time of each."""
    import math

    import fingerplan as fp
    import fingerplan.manipulation.contact_selection as selection
    from fingerplan.manipulation.physical import PhysicalSettings, hand_scene

    setup, centre = hand_scene("allegro-right", PhysicalSettings())
    task = fp.rotation_task([0.0, 0.0, 1.0], math.radians(20.0), position=centre)
    ways = {"batched": inverse_kinematics_each, "per_point": _per_point}
    cpu: dict[str, list[float]] = {w: [] for w in ways}
    joints: dict[str, np.ndarray] = {}
    for _ in range(count):
        for way, solver in ways.items():
            selection.inverse_kinematics_each = solver
            c0 = time.process_time()
            plan = fp.plan(task, setup, "decomposed")
            cpu[way].append(time.process_time() - c0)
            joints[way] = plan.joints.q
    selection.inverse_kinematics_each = inverse_kinematics_each
    a, b = joints["batched"], joints["per_point"]
    return {
        "task": "allegro-right, sphere:0.035, 20 deg about z, mu 0.5, decomposed",
        "cpu_s": cpu,
        "median_speedup": float(np.median(cpu["per_point"]) / np.median(cpu["batched"])),
        "same_plan": bool(a.shape == b.shape and np.allclose(a, b, rtol=0.0, atol=1e-9)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hands", default="allegro-right,thesis")
    parser.add_argument("--targets", type=int, default=150, help="targets of each kind a finger")
    parser.add_argument("--seed", type=int, default=36)
    parser.add_argument("--plans", type=int, default=0, help="whole plans each way (0: none)")
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/ik.json"), help="the committed one: benchmarks/ik.json"
    )
    args = parser.parse_args()
    result = {
        "benchmark": "ik",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "targets_per_kind_and_finger": args.targets,
        "hands": [run(h, args.targets, args.seed) for h in args.hands.split(",") if h],
    }
    if args.plans:
        result["plans"] = plans(args.plans)
        print(json.dumps(result["plans"]))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    for h in result["hands"]:
        for kind, row in h["kinds"].items():
            s, e = row["screened"], row["every_start"]
            print(
                f"{h['hand']:14s} {kind:18s} reached {s['reached']:4d}/{s['targets']} ({e['reached']}), "
                f"disagree {row['disagree']}, CPU {e['cpu_total_s']:.2f} -> {s['cpu_total_s']:.2f} s "
                f"(median {e['cpu_median_ms']:.2f} -> {s['cpu_median_ms']:.2f} ms); batched "
                f"{row['batched']['cpu_total_s']:.2f} s ({row['batched']['speedup_over_screened']:.1f}x), "
                f"disagree {row['batched']['disagree']}"
            )
    print(f"wrote {args.out}")
    wrong = any(r["disagree"] or r["batched"]["disagree"] for h in result["hands"] for r in h["kinds"].values())
    wrong |= "plans" in result and not result["plans"]["same_plan"]
    sys.exit(1 if wrong else 0)


if __name__ == "__main__":
    main()
