"""How many grasps exist: random contact combinations of a named hand's object, checked outside the planner's search.

For each finger, the grid points of contact selection's grid (25 x 72, 0.35 rad from the
poles) that its inverse kinematics reaches within the joint limits, with its links clear of
the object by the set-up's own limits (`state_limits()`). Then ``--samples`` random
combinations, one reachable point a finger (seeded): how many have the fingers' links clear
of each other, how many of those let fingers 1 to F-1 hold the object without the last
finger (the thumb), and how many let every (F-1)-finger subset hold it (what a regrasp that
moves every finger needs at its start), each by `grasp_holds()` with the joint torques.

It answers "is there a grasp the search misses, or none at all?" for docs/hands.md.

Writes JSON: a run per hand (``--hands``, comma-separated), and ``--commit`` if given. The
committed ``benchmarks/random_grasps.json`` is ``--hands allegro-right,leap --commit 72c98ff``
(its two runs were made as two processes at once, one hand each, and put together).

Run: python benchmarks/random_grasps.py [--hands allegro-right,leap] [--mu 0.5] [--samples 40000] [--seed 1]
[--commit ID] [--out out/bench/random_grasps.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np
import pinocchio as pin

from fingerplan.errors import PlanningError
from fingerplan.manipulation._candidates import candidate_grid
from fingerplan.manipulation.holding import grasp_holds
from fingerplan.manipulation.physical import PhysicalSettings, hand_scene
from fingerplan.manipulation.state import GraspState


def reachable(setup, centre: np.ndarray) -> tuple[np.ndarray, dict[int, list[tuple[int, np.ndarray]]]]:
    """The grid's fitted (u, v) and, per finger, the points it reaches (index, joints) with its links clear."""
    hand, limits = setup.hand, setup.state_limits()
    pose = pin.SE3(np.eye(3), centre)
    uv, _ = candidate_grid(setup.obj, 0.35, 25, 72)
    out: dict[int, list[tuple[int, np.ndarray]]] = {}
    for f in hand.fingers:
        out[f.index] = []
        for k, p in enumerate(uv):
            try:
                ik = hand.inverse_kinematics(f.index, setup.obj.fitted_to_point(np.r_[p, 0.0], pose))
            except PlanningError:
                continue
            fitted = np.tile([*p, 0.0], (hand.num_fingers, 1))
            state = GraspState(np.eye(3), centre, fitted, hand.set_finger_q(hand.neutral(), f.index, ik.q))
            if not limits.check(state, fingers=[f.index], kinds=("link_object", "joint_position")):
                out[f.index].append((k, ik.q))
    return uv, out


def run(hand: str, mu: float, samples: int, seed: int) -> dict[str, object]:
    """One hand's run: its reachable points and the counts of random combinations (see the module documentation)."""
    setup, centre = hand_scene(hand, PhysicalSettings(mu=mu))
    centre = np.asarray(centre, dtype=float)
    n, limits = setup.hand.num_fingers, setup.state_limits()
    wall, cpu = time.perf_counter(), time.process_time()
    uv, reach = reachable(setup, centre)
    rng = np.random.default_rng(seed)
    counts = {"links_clear": 0, "without_last_holds": 0, "every_subset_holds": 0}
    for _ in range(samples):
        pick = [reach[f][rng.integers(len(reach[f]))] for f in range(1, n + 1)]
        fitted = np.array([[*uv[k], 0.0] for k, _ in pick])
        q = setup.hand.neutral()
        for f, (_, qf) in enumerate(pick, start=1):
            q = setup.hand.set_finger_q(q, f, qf)
        if limits.check(GraspState(np.eye(3), centre, fitted, q), kinds=("link_link",)):
            continue
        counts["links_clear"] += 1
        if not grasp_holds(setup, np.eye(3), centre, fitted[: n - 1], q=q, fingers=list(range(1, n))):
            continue
        counts["without_last_holds"] += 1
        subsets = ([g for g in range(1, n + 1) if g != lifted] for lifted in range(1, n))
        if all(grasp_holds(setup, np.eye(3), centre, fitted[[g - 1 for g in s]], q=q, fingers=s) for s in subsets):
            counts["every_subset_holds"] += 1
    return {
        "hand": hand,
        "mu": mu,
        "samples": samples,
        "seed": seed,
        "reachable_points": {str(f): len(v) for f, v in reach.items()},
        **counts,
        "wall_s": time.perf_counter() - wall,
        "cpu_s": time.process_time() - cpu,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hands", default="allegro-right,leap", help="comma-separated named hands")
    parser.add_argument("--mu", type=float, default=0.5)
    parser.add_argument("--samples", type=int, default=40000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--commit", default=None, help="the commit measured, recorded in the JSON")
    parser.add_argument("--out", type=Path, default=Path("out/bench/random_grasps.json"))
    args = parser.parse_args()
    runs = [run(h, args.mu, args.samples, args.seed) for h in args.hands.split(",") if h]
    result = {"benchmark": "random_grasps", **({"commit": args.commit} if args.commit else {}), "runs": runs}
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
