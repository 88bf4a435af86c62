"""fingerplan benchmarks: how fast and how exact, with baselines run side by side.

Cases (all through the public API, warmed up, repeated; median and percentiles):

* ``egg/<planner>/<axis>/<angle>``: the egg rotation end to end, with the time split by
  stage (planning, sampling, joint transform, verification);
* ``transform/<method>``: the fitted-to-joint transform on the same fingertip targets (a
  90 degree turn about z at 100 Hz): fingerplan's position-level Newton, differential IK
  with pink (one QP a sample with osqp, as a Pinocchio user would first write it; and daqp
  iterated at each sample until the drift equals fingerplan's: the fair baseline, as in
  ``bench_transform.py``) and open-loop integration of (4.21) as the thesis does; with the largest
  contact drift of each and pink's QPs a sample;
* ``floor/fk_jacobians``: bare Pinocchio FK plus the four fingertip Jacobians at the same
  samples;
* ``verify/decomposed/1,1,1/20`` and ``floor/verifier``: `verify()` of a 20 degree plan, and
  what any verifier must do for it at the least (`verifier_floor()`: FK, coal's fingertip and
  link distances a sample, the fingertips' projections, one force QP per distinct grasp);
* ``scaling/angle`` and ``scaling/rate``: end-to-end time against the angle (about z),
  with the fitted slope and R^2; and against the sample rate (10-100 Hz, 90 degrees) in
  three parts measured apart: planning (it does not depend on the rate), the verifier's
  per-phase checks (a grasp check per distinct grasp) and the per-sample rest, fitted
  against the number of samples (slope, R^2);
* ``core/...``: Lafferriere-Sussmann on Example 3, one hexapod subsegment, the P. Hall basis
  and coordinates to degree 5, highly oscillatory inputs at j = 500.

Run: python benchmarks/bench.py [--quick] [--out benchmarks/results.json]
     python benchmarks/bench.py --compare A.json B.json
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import _one_blas_thread  # noqa: F401  (before numpy: one BLAS thread a process)
import numpy as np
import pinocchio as pin

from fingerplan.core.coordinates import forward_hall_coordinates
from fingerplan.core.hall import HallBasis
from fingerplan.core.oscillatory import simulate_oscillatory_bracket
from fingerplan.core.smooth import plan_smooth
from fingerplan.core.stratified import plan_stratified
from fingerplan.manipulation.limits import grasp as grasp_module
from fingerplan.manipulation.planners import PLANNERS
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.manipulation.transform import joint_trajectory
from fingerplan.manipulation.verify import verify
from fingerplan.model.contacts import stratum_fingers
from fingerplan.model.stability import TorqueBounds, shared_qp
from fingerplan.systems import hexapod, thesis_example3, thesis_example4


def measure(fn: Callable[[], object], repeats: int, warmup: int = 1) -> dict[str, float]:
    """Median and percentiles of wall time [s] over ``repeats`` runs after ``warmup``, and the CPU time beside it.

    The CPU time is this process's (``time.process_time``: user and system, all its threads).
    """
    for _ in range(warmup):
        fn()
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    q = np.percentile(times, [10, 50, 90])
    c = np.percentile(cpu, [10, 50, 90])
    return {
        "median_s": float(q[1]),
        "p10_s": float(q[0]),
        "p90_s": float(q[2]),
        "cpu_median_s": float(c[1]),
        "cpu_p10_s": float(c[0]),
        "cpu_p90_s": float(c[2]),
        "repeats": repeats,
    }


def drift(setup: ManipulationSetup, q: np.ndarray, targets: np.ndarray) -> float:
    """Largest distance between the fingertips of ``q`` and their targets [m]."""
    return float(
        max(np.max(np.linalg.norm(setup.hand.fingertip_positions(qn) - tn, axis=1)) for qn, tn in zip(q, targets))
    )


def transform_pink(setup: ManipulationSetup, q0: np.ndarray, t: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Differential IK with pink: one QP per sample toward the next targets (osqp), as a first try would."""
    from pink import Configuration, solve_ik
    from pink.tasks import FrameTask

    hand = setup.hand
    conf = Configuration(hand.model, hand.model.createData(), q0.copy())
    tasks = [FrameTask(f.tip_frame, position_cost=1.0, orientation_cost=0.0) for f in hand.fingers]
    out = [q0.copy()]
    for n in range(1, len(t)):
        for task, tgt in zip(tasks, targets[n]):
            task.set_target(pin.SE3(np.eye(3), tgt))
        dt = float(t[n] - t[n - 1])
        v = solve_ik(conf, tasks, dt, solver="osqp")
        conf.integrate_inplace(v, dt)
        out.append(conf.q.copy())
    return np.array(out)


#: The most QPs pink may solve a sample before the baseline counts as not converged.
PINK_CAP = 20


def pink_transform(hand, q0: np.ndarray, targets: np.ndarray, tolerance: float, solver: str):
    """pink's differential IK, iterated per sample until every fingertip is within ``tolerance`` (the fair baseline).

    The stop test reads the fingertips from the configuration's own data, the one pink
    updates (`Configuration` copies the `pin.Data` it is given: a test on that copy never
    sees the fingertips move, and runs every sample to the cap). Returns the joints, the
    number of QPs solved and the samples that reached the cap without the tolerance (a
    comparison at equal accuracy needs none).
    """
    from pink import Configuration, solve_ik
    from pink.tasks import FrameTask

    conf = Configuration(hand.model, hand.model.createData(), q0.copy())
    tasks = [FrameTask(f.tip_frame, position_cost=1.0, orientation_cost=0.0, gain=1.0) for f in hand.fingers]
    fids = [hand.model.getFrameId(f.tip_frame) for f in hand.fingers]
    out, iterations, at_cap = [q0.copy()], 0, 0
    for n in range(1, len(targets)):
        for task, tgt in zip(tasks, targets[n]):
            task.set_target(pin.SE3(np.eye(3), tgt))
        for _ in range(PINK_CAP):
            v = solve_ik(conf, tasks, 1.0, solver=solver, damping=1e-12)
            conf.integrate_inplace(v, 1.0)
            iterations += 1
            err = max(float(np.linalg.norm(conf.data.oMf[fid].translation - tgt)) for fid, tgt in zip(fids, targets[n]))
            if err <= tolerance:
                break
        else:
            at_cap += 1
        out.append(conf.q.copy())
    return np.array(out), iterations, at_cap


def transform_open_loop(setup: ManipulationSetup, q0: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Open-loop Euler integration of (4.21): q += J^-1 (p_{n+1} - p_n), no correction."""
    hand = setup.hand
    q = q0.copy()
    out = [q.copy()]
    for n in range(1, len(targets)):
        for f in hand.fingers:
            idx = list(f.q_indices)
            jac = hand.fingertip_jacobian(q, f.index)
            q[idx] += np.linalg.solve(jac, targets[n, f.index - 1] - targets[n - 1, f.index - 1])
        out.append(q.copy())
    return np.array(out)


def floor(setup: ManipulationSetup, q: np.ndarray) -> None:
    """Pinocchio FK and the four fingertip Jacobians at every sample."""
    model = setup.hand.model
    data = model.createData()
    fids = [model.getFrameId(f.tip_frame) for f in setup.hand.fingers]
    for qn in q:
        pin.computeJointJacobians(model, data, qn)
        pin.updateFramePlacements(model, data)
        for fid in fids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)


def verifier_floor(setup: ManipulationSetup, plan) -> int:
    """What the verifier must do at the least; returns the number of distinct grasps.

    At every sample: Pinocchio FK with the fingertip Jacobians, coal's fingertip and link
    distances; all fingertips projected onto the surface at once; one force QP (osqp) per
    distinct grasp (same pose, fingers and fingertips), as the verifier counts them.
    """
    hand, model, obj = setup.hand, setup.model, setup.obj
    traj, q = plan.trajectory, plan.joints.q
    spec = setup.stability.resolved(obj.bounding_radius)
    tips = np.empty((len(traj), hand.num_fingers, 3))
    grasps: dict[bytes, tuple[int, tuple[int, ...]]] = {}
    for n in range(len(traj)):
        pose = pin.SE3(traj.rotation[n], traj.position[n])
        tips[n] = hand.fingertips_and_jacobians(q[n])[0]
        model.coal_fingertip_distances(tips[n], pose)
        model.link_distances(q[n], pose)
        fingers = stratum_fingers(traj.label[n])
        if len(fingers) >= 3:
            held = tips[n][[f - 1 for f in fingers]]
            key = np.concatenate([traj.rotation[n].ravel(), traj.position[n], held.ravel()]).round(12).tobytes()
            grasps.setdefault(key + bytes(fingers), (n, fingers))
    local = np.einsum("nji,nfj->nfi", traj.rotation, tips - traj.position[:, None, :])
    uv = obj.local_points_to_fitted(local.reshape(-1, 3)).reshape(tips.shape)
    for n, fingers in grasps.values():
        pose = pin.SE3(traj.rotation[n], traj.position[n])
        points, normals, tangents = obj.contact_frames(uv[n][[f - 1 for f in fingers]], pose)
        torques = TorqueBounds.of_hand(hand, q[n], fingers, points, spec.gravity)
        qp = shared_qp(len(fingers), spec.mu, spec.facets, torques.joints)
        qp.solve(points, normals, spec.weight(), pose.translation, tangents, float(spec.max_force), torques)
    return len(grasps)


def linear_fit(x: list[float], y: list[float]) -> dict[str, float]:
    slope, icpt = np.polyfit(x, y, 1)
    pred = np.polyval([slope, icpt], x)
    ss = float(np.sum((np.asarray(y) - np.mean(y)) ** 2))
    r2 = 1.0 - float(np.sum((np.asarray(y) - pred) ** 2)) / ss if ss > 0 else 1.0
    return {"slope": float(slope), "intercept": float(icpt), "r2": r2}


def run(quick: bool) -> dict[str, object]:
    warnings.simplefilter("ignore")
    setup = ManipulationSetup()
    rep = 1 if quick else 3
    results: dict[str, object] = {
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(), "pinocchio": pin.__version__},
        "quick": quick,
        "cases": {},
    }
    cases: dict[str, object] = results["cases"]  # type: ignore[assignment]

    # -- end to end -------------------------------------------------------------------------
    jobs = (
        [("decomposed", (1, 1, 1), 30)]
        if quick
        else [
            (name, axis, angle)
            for name in sorted(PLANNERS)
            for axis, angle in [((1, 1, 1), 30), ((0, 0, 1), 90), ((0, 0, 1), 360)]
        ]
    )
    for name, axis, angle in jobs:
        settings = PlannerSettings(dt=0.01, max_step=math.radians(2.0 if axis == (1, 1, 1) else 10.0))
        task = rotation_task(axis, math.radians(angle))
        stages: list[dict[str, float]] = []

        def one(name=name, task=task, settings=settings, stages=stages) -> None:
            t0 = time.perf_counter()
            plan = PLANNERS[name].plan(task, setup, settings)
            total = time.perf_counter() - t0
            tm = plan.timing
            stages.append({"total": total, "planning": total - sum(tm.values()), **tm, "samples": len(plan.trajectory)})

        stat = measure(one, rep, warmup=0)
        split = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
        cases[f"egg/{name}/{','.join(map(str, axis))}/{angle}"] = stat | {"stages_s": split}
        print(f"egg {name:10s} {angle:4d} deg about {axis}: {stat['median_s']:.2f} s  {split}", flush=True)

    # -- transform against baselines, and the floor -------------------------------------
    plan = PLANNERS["decomposed"].plan(
        rotation_task((0, 0, 1), math.radians(30 if quick else 90)),
        setup,
        PlannerSettings(dt=0.01, max_step=math.radians(10.0)),
    )
    traj = plan.trajectory
    targets = traj.tips_palm()
    q0 = plan.joints.q[0]
    out: dict[str, np.ndarray] = {}

    def ours() -> None:
        out["fingerplan"] = joint_trajectory(setup.hand, traj, q0).q

    qps: dict[str, float] = {}

    def pink_() -> None:
        out["pink"] = transform_pink(setup, q0, traj.t, targets)

    def pink_iterated() -> None:
        # daqp, each sample until the fingertips are as near their targets as fingerplan's
        tol = max(drift(setup, out["fingerplan"], targets), 1e-15)
        out["pink_daqp_iterated"], solves, at_cap = pink_transform(setup.hand, q0, targets, tol, "daqp")
        qps["pink_daqp_iterated"] = solves / max(1, len(targets) - 1)
        qps["pink_daqp_iterated_at_cap"] = at_cap

    def open_loop() -> None:
        out["open_loop"] = transform_open_loop(setup, q0, targets)

    methods: list[tuple[str, Callable[[], None]]] = [
        ("fingerplan", ours),
        ("pink", pink_),
        ("pink_daqp_iterated", pink_iterated),
        ("open_loop", open_loop),
    ]
    for label, fn in methods:
        stat = measure(fn, rep)
        d = drift(setup, out[label], targets)
        cases[f"transform/{label}"] = stat | {"max_drift_m": d, "samples": len(traj)}
        if label in qps:
            cases[f"transform/{label}"]["qps_per_sample"] = qps[label]
            cases[f"transform/{label}"]["samples_at_cap"] = qps[f"{label}_at_cap"]
        print(
            f"transform {label:18s}: {stat['median_s']:.3f} s for {len(traj)} samples, max drift {d:.2e} m", flush=True
        )
    stat = measure(lambda: floor(setup, out["fingerplan"]), rep * 3)
    cases["floor/fk_jacobians"] = stat | {"samples": len(traj)}
    print(f"floor (FK + 4 Jacobians): {stat['median_s']:.4f} s", flush=True)

    # -- the verifier against its floor ----------------------------------------------------
    checked = PLANNERS["decomposed"].plan(rotation_task((1, 1, 1), math.radians(20)), setup, PlannerSettings(dt=0.05))
    stat = measure(lambda: verify(checked, setup), rep)
    cases["verify/decomposed/1,1,1/20"] = stat | {"samples": len(checked.trajectory)}
    grasps: list[int] = []
    stat = measure(lambda: grasps.append(verifier_floor(setup, checked)), rep)
    cases["floor/verifier"] = stat | {"samples": len(checked.trajectory), "distinct_grasps": grasps[-1]}
    print(
        f"verifier: {cases['verify/decomposed/1,1,1/20']['median_s']:.3f} s for {len(checked.trajectory)} samples, "
        f"floor {stat['median_s']:.3f} s ({grasps[-1]} distinct grasps)",
        flush=True,
    )

    # -- scaling ---------------------------------------------------------------------------
    angles = [30, 90, 180] if quick else [30, 90, 180, 360, 720]
    t_angle = []
    for a in angles:
        s = measure(
            lambda a=a: PLANNERS["decomposed"].plan(
                rotation_task((0, 0, 1), math.radians(a)), setup, PlannerSettings(max_step=math.radians(10.0))
            ),
            1,
            0,
        )
        t_angle.append(s["median_s"])
    cases["scaling/angle"] = {"angles_deg": angles, "median_s": t_angle} | linear_fit(angles, t_angle)
    # Against the rate, three parts measured apart: planning (it does not depend on the
    # rate), the verifier's grasp checks (one per distinct grasp: per phase while fingers
    # relocate, per sample while the object turns) and the per-sample rest (sampling,
    # transform and time law, the verifier's per-sample checks), fitted against the number
    # of samples (not proportional to the rate: each phase also gets enough samples for its
    # path's resolution). Each rate's fastest run is kept: this machine has bursts that slow
    # every stage of a run alike.
    rates = [10, 50, 100] if quick else [10, 20, 25, 40, 50, 75, 100]
    rows: list[dict[str, float]] = []
    stability, grasp = grasp_module.grasp_stability, grasp_module.check_grasp
    for r in rates:
        runs: list[dict[str, float]] = []

        def one_rate(r=r, runs=runs) -> None:
            spent, count = [0.0], [0]

            def timed_stability(*args, **kwargs):
                t = time.perf_counter()
                try:
                    return stability(*args, **kwargs)
                finally:
                    spent[0] += time.perf_counter() - t

            def counted_grasp(*args, **kwargs):
                count[0] += 1
                return grasp(*args, **kwargs)

            grasp_module.grasp_stability, grasp_module.check_grasp = timed_stability, counted_grasp
            try:
                t0 = time.perf_counter()
                plan = PLANNERS["decomposed"].plan(
                    rotation_task((0, 0, 1), math.radians(90)),
                    setup,
                    PlannerSettings(dt=1.0 / r, max_step=math.radians(10.0)),
                )
                total = time.perf_counter() - t0
            finally:
                grasp_module.grasp_stability, grasp_module.check_grasp = stability, grasp
            staged = sum(plan.timing.values())
            runs.append(
                {
                    "total_s": total,
                    "planning_s": total - staged,
                    "grasp_checks_s": spent[0],
                    "grasp_checks": count[0],
                    "per_sample_s": staged - spent[0],
                    "samples": len(plan.trajectory),
                }
            )

        measure(one_rate, rep, 0)
        rows.append({"rate_hz": r} | min(runs, key=lambda x: x["total_s"]))
    fit = linear_fit([x["samples"] for x in rows], [x["per_sample_s"] for x in rows])
    cases["scaling/rate"] = {
        "rows": rows,
        "planning_median_s": statistics.median(x["planning_s"] for x in rows),
        "grasp_check_s": sum(x["grasp_checks_s"] for x in rows) / sum(x["grasp_checks"] for x in rows),
        "per_sample_s": fit["slope"],
        "per_sample_intercept_s": fit["intercept"],
        "r2": fit["r2"],
    }
    sr = cases["scaling/rate"]
    print(
        f"scaling: angle R^2 {cases['scaling/angle']['r2']:.4f}; against the rate: planning "
        f"{sr['planning_median_s']:.2f} s, {sr['grasp_check_s'] * 1e3:.2f} ms a grasp check, the rest "
        f"{sr['per_sample_s'] * 1e3:.3f} ms a sample + {sr['per_sample_intercept_s']:.2f} s (R^2 {sr['r2']:.4f})",
        flush=True,
    )

    # -- core ------------------------------------------------------------------------------
    ex3 = thesis_example3()
    cases["core/example3"] = measure(lambda: plan_smooth(ex3, [0, 0, 0], [0.5, 1, 2], 2.0), 5 if quick else 20)
    hx = hexapod()
    pts = np.zeros((2, 7))
    pts[1, :2] = (4, 4)
    cases["core/hexapod_subsegment"] = measure(
        lambda: plan_stratified(hx, pts, [0, 2], adaptive=False), 5 if quick else 20
    )
    cases["core/hall_basis_2_5"] = measure(lambda: HallBasis(2, 5), 5 if quick else 20)
    basis = HallBasis(2, 5)
    v = np.zeros(len(basis))
    v[:2] = (0.3, -0.2)
    cases["core/coordinates_degree_5"] = measure(
        lambda: forward_hall_coordinates(basis, v, 1.0, "exact"), 3 if quick else 10
    )
    f1, f2 = thesis_example4().fields
    cases["core/hos_j500"] = measure(
        lambda: simulate_oscillatory_bracket(f1, f2, [0, 0, 0], 1.0, 500.0), 1 if quick else 3
    )
    for key in [k for k in cases if k.startswith("core/")]:
        print(f"{key}: {cases[key]['median_s'] * 1e3:.2f} ms", flush=True)

    # -- targets ---------------------------------------------------------------------------
    ours_t = cases["transform/fingerplan"]["median_s"]
    targets_ = {
        "transform >= 10x faster than pink (daqp) at equal drift": cases["transform/pink_daqp_iterated"]["median_s"]
        / ours_t
        >= 10.0,
        "drift >= 1e4x smaller than one-QP-a-sample pink and open loop": all(
            cases[f"transform/{b}"]["max_drift_m"] >= 1e4 * max(cases["transform/fingerplan"]["max_drift_m"], 1e-300)
            for b in ("pink", "open_loop")
        ),
        "pink (daqp) reached fingerplan's drift at every sample below its cap": cases["transform/pink_daqp_iterated"][
            "samples_at_cap"
        ]
        == 0,
        "transform within 3x of the FK+Jacobian floor": ours_t <= 3.0 * cases["floor/fk_jacobians"]["median_s"],
        "verifier within 3x of its floor": cases["verify/decomposed/1,1,1/20"]["median_s"]
        <= 3.0 * cases["floor/verifier"]["median_s"],
        "time linear in angle (R^2 > 0.99)": cases["scaling/angle"]["r2"] > 0.99,
        "per-sample part linear in the samples (R^2 > 0.99)": cases["scaling/rate"]["r2"] > 0.99,
    }
    results["targets"] = targets_
    for k, ok in targets_.items():
        print(f"target: {k}: {'pass' if ok else 'short'}")
    ratio = {
        "pink_over_fingerplan": cases["transform/pink"]["median_s"] / ours_t,
        "pink_daqp_iterated_over_fingerplan": cases["transform/pink_daqp_iterated"]["median_s"] / ours_t,
        "fingerplan_over_floor": ours_t / cases["floor/fk_jacobians"]["median_s"],
        "verifier_over_floor": cases["verify/decomposed/1,1,1/20"]["median_s"] / cases["floor/verifier"]["median_s"],
    }
    results["ratios"] = ratio
    print(f"ratios: {ratio}")
    return results


def compare(a: Path, b: Path) -> None:
    """Print the median ratio B/A of every case the two files share."""
    ca = json.loads(a.read_text())["cases"]
    cb = json.loads(b.read_text())["cases"]
    for key in sorted(set(ca) & set(cb)):
        ma, mb = ca[key].get("median_s"), cb[key].get("median_s")
        if isinstance(ma, (int, float)) and isinstance(mb, (int, float)) and ma > 0:
            print(f"{key:40s} {ma:10.4f} s -> {mb:10.4f} s  ({mb / ma:5.2f}x)")


def main() -> None:
    parser = argparse.ArgumentParser(description="fingerplan benchmarks")
    parser.add_argument("--quick", action="store_true", help="a small subset (a minute or so)")
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench/results.json"), help="the committed one: benchmarks/results.json"
    )
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    args = parser.parse_args()
    if args.compare:
        compare(*args.compare)
        return
    results = run(args.quick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
