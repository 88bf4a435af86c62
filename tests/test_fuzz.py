"""Fuzzing the public API: a verified plan or a named error (a FingerplanError), never another exception."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fingerplan as fp
from fingerplan.manipulation.planners import get_planner
from fingerplan.manipulation.settings import DecomposedOptions, SemiStratifiedOptions

# Anything a caller might pass where a number, a vector or a matrix is expected.
junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
    st.lists(st.lists(st.floats(-10, 10), min_size=0, max_size=4), max_size=5),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def named_or_fine(fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
    except fp.FingerplanError:
        pass


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(a=junk, b=junk, c=junk)
def test_bad_arguments_give_named_errors(a, b, c):
    named_or_fine(fp.rotation_task, a, b)
    named_or_fine(fp.rotation_task, [0, 0, 1], 0.1, position=c)
    named_or_fine(fp.pose_task, a, b)
    named_or_fine(fp.regrasp_task, a, position=b)
    named_or_fine(fp.PlannerSettings, max_step=a, dt=b)
    named_or_fine(fp.PlannerSettings, contacts=a, relocation_order=c)
    named_or_fine(SemiStratifiedOptions, relocation=b, snapshot_margin=c)
    named_or_fine(DecomposedOptions, relocation=a, cost_weights=b)
    named_or_fine(fp.PlanningContext, time_budget=a, progress=b)
    named_or_fine(fp.StabilitySpec, mu=a, mass=b, max_force=c)
    named_or_fine(fp.TimeLaw, max_acceleration=a, limit_fraction=b)
    named_or_fine(get_planner, a)
    named_or_fine(fp.plan, a, None, "decomposed", b)


def test_random_small_tasks_plan():
    # Small turns about random axes, the egg at the thesis position: each verifies with each
    # planner (a named error fails the test too; the fuzz above covers bad input).
    rng = np.random.default_rng(7)
    names = sorted(fp.PLANNERS)
    for k in range(3):
        axis = rng.normal(size=3)
        degrees = rng.uniform(0.5, 4.0)
        task = fp.rotation_task(axis, math.radians(degrees))
        plan = fp.plan(task, None, names[k], fp.PlannerSettings(dt=0.05))
        assert plan.report.ok and plan.report.final_rotation_error <= 1e-9, (axis, degrees)
