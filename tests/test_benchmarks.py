"""The benchmarks' baselines are fair: pink's iterated IK stops when it reaches the accuracy asked for."""

from __future__ import annotations

import importlib
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import fingerplan as fp
from fingerplan.manipulation.transform import joint_trajectory

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def bench():
    if not os.environ.get("CI"):  # CI installs [test], which has [bench]: there a missing pink fails
        pytest.importorskip("pink", reason="pink comes with the [bench] extra, which [test] installs")
    saved = dict(os.environ)  # the benchmarks pin BLAS threads for their own process
    sys.path.insert(0, str(BENCHMARKS))
    try:
        return importlib.import_module("bench")
    finally:
        sys.path.remove(str(BENCHMARKS))
        os.environ.clear()
        os.environ.update(saved)


def test_pink_reaches_fingerplans_drift_below_its_cap_and_the_cap_is_detected(bench):
    # The published comparison once ran every sample to the cap (its stop test read a copy
    # of pink's data): at fingerplan's own drift pink must stop in a few QPs a sample, at
    # none of them at the cap; asked for the impossible (drift 0), every sample is at the cap.
    setup = fp.ManipulationSetup()
    plan = fp.plan(fp.rotation_task((0, 0, 1), math.radians(6.0)), setup, "decomposed", fp.PlannerSettings(dt=0.05))
    traj, q0 = plan.trajectory, plan.joints.q[0]
    targets = traj.tips_palm()
    ours = joint_trajectory(setup.hand, traj, q0).q
    tolerance = max(bench.drift(setup, ours, targets), 1e-15)
    q, iterations, at_cap = bench.pink_transform(setup.hand, q0, targets, tolerance, "daqp")
    samples = len(targets) - 1
    assert at_cap == 0 and iterations <= 6 * samples, (iterations, samples)
    assert bench.drift(setup, q, targets) <= tolerance
    _, iterations, at_cap = bench.pink_transform(setup.hand, q0, targets[:6], 0.0, "daqp")
    assert at_cap == 5 and iterations == 5 * bench.PINK_CAP
    assert np.all(np.isfinite(q))
