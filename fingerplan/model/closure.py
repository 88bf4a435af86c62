r"""Force closure: does a grasp do what a `StabilitySpec` asks, and by what margin?

`check_grasp()` asks whether a grasp holds the object's weight and resists a stated
disturbance on top of it (12 axis wrenches: +-force along each palm axis, +-torque about
each; and the same disturbance without the weight), with every contact force at most
``max_force`` and, given the fingers' Jacobians
([`TorqueBounds`][fingerplan.model.stability.TorqueBounds]), every joint torque within its
URDF effort limit. Its margin is the largest multiple of that disturbance the grasp
resists (linear programs, HiGHS): above 0 the grasp is in force closure, at least 1 it
holds what the spec asks. `grasp_resists()` decides the same yes or no, faster. The
contacts' friction cones and the grasp matrix are those of
[`fingerplan.model.stability`][fingerplan.model.stability].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import highspy
import numpy as np
import scipy.sparse as sp

from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError
from fingerplan.model.stability import (
    StabilitySpec,
    TorqueBounds,
    _bound_rows,
    _check_contacts,
    _highs_model,
    _inequalities,
    cone_generators,
    grasp_matrix,
    shared_qp,
)

__all__ = ["MARGIN_CAP", "GraspCheck", "check_grasp", "disturbance_wrenches", "grasp_resists"]


#: The largest disturbance multiple `check_grasp()` reports (the margin is capped there).
MARGIN_CAP = 100.0


@dataclass(frozen=True)
class GraspCheck:
    r"""What `check_grasp()` found for one grasp.

    Attributes:
        holds: The grasp does what the spec asks: it balances the weight within the
            force and torque bounds and, when force closure is required, its margin is >= 1.
        margin: The largest multiple ``s`` of the stated disturbance the grasp resists,
            on top of the weight and on its own, every force and torque within its bound
            (capped at `MARGIN_CAP`); ``s > 0`` is force closure; -1 when even the
            weight cannot be held.
        forces: The least-effort forces [N] that hold the weight, ``(k, 3)`` (NaN if none).
        max_force: The largest of their norms [N].
        torque_ratio: The largest ``|tau| / effort`` of those forces (0 without torque maps).
        reason: Why it does not hold (empty when it does).
    """

    holds: bool
    margin: float
    forces: FloatArray
    max_force: float
    torque_ratio: float
    reason: str


def disturbance_wrenches(spec: StabilitySpec) -> FloatArray:
    """The 12 disturbances the grasp must resist: +-force along each palm axis, +-torque about each, ``(12, 6)``."""
    f = float(spec.disturbance_force or 0.0)
    t = float(spec.disturbance_torque or 0.0)
    scale = np.array([f, f, f, t, t, t])
    return np.vstack([np.diag(scale), -np.diag(scale)])


def _max_force(spec: StabilitySpec) -> float:
    """A resolved spec's force bound [N] per contact.

    Raises:
        InvalidInputError: the spec is not resolved (`StabilitySpec.resolved()`).
    """
    if spec.max_force is None or spec.disturbance_force is None or spec.disturbance_torque is None:
        raise InvalidInputError("the grasp checks need a resolved StabilitySpec (StabilitySpec.resolved)", spec)
    return float(spec.max_force)


def _grasp_rows(
    points: Any, normals: Any, spec: StabilitySpec, center: Any, tangents: Any, torques: TorqueBounds | None
) -> tuple[FloatArray, ...]:
    """Checked contacts, generators, grasp matrix and the bound rows as ``A x <= b`` of a grasp."""
    p, n = _check_contacts(points, normals)
    max_force = _max_force(spec)
    d = cone_generators(n, spec.mu, spec.facets, tangents)
    g = grasp_matrix(p, d, center)
    joints = torques.joints if torques is not None else ()
    a, lo, hi = _bound_rows(d, max_force, torques, joints)
    a_ub, b_ub = _inequalities(a, lo, hi, g.shape[1])
    return p, n, d, g, a_ub, b_ub


def check_grasp(
    points: Any,
    normals: Any,
    spec: StabilitySpec,
    center: Any | None = None,
    tangents: Any | None = None,
    torques: TorqueBounds | None = None,
) -> GraspCheck:
    r"""Does this grasp hold the weight and resist the disturbance, within the bounds?

    A linear program (HiGHS) gives the margin: the largest $s \in [0, s_{cap}]$
    such that, for each of the 12 axis disturbances $d_k$
    (`disturbance_wrenches()`; by convexity, every wrench in their convex hull), both
    $w + s\,d_k$ (on top of the weight $w$) and $s\,d_k$ alone are
    balanced by forces in the cones, each at most ``max_force``, with every joint torque
    within its effort limit. The second makes $s > 0$ force closure (every small
    wrench resisted, weight or none): fingers that merely support the object from below
    resist small disturbances on top of its weight but not a pull upward. The least-effort
    forces for the weight alone then come from daqp (`ContactForceQP`). ``spec``
    must be `StabilitySpec.resolved()`; without ``require_closure`` only the weight is
    asked for and a grasp that holds it reports `MARGIN_CAP`.
    """
    p, n, d, g, a_ub, b_ub = _grasp_rows(points, normals, spec, center, tangents, torques)
    k = p.shape[0]
    joints = torques.joints if torques is not None else ()
    w = spec.weight()
    dist = disturbance_wrenches(spec) if spec.require_closure else np.zeros((0, 6))
    x, margin = _margin(g, a_ub, b_ub, w, dist)
    nan = np.full((k, 3), np.nan)
    if x is None:
        return GraspCheck(
            False, -1.0, nan, np.inf, np.inf, "it cannot hold the weight within the force and torque bounds"
        )
    margin = margin if spec.require_closure else MARGIN_CAP
    qp = shared_qp(k, spec.mu, spec.facets, joints)
    sol = qp.solve(p, n, w, center, tangents, _max_force(spec), torques)
    forces = sol.forces if sol.feasible else np.einsum("km,kmi->ki", x.reshape(k, -1), d)
    max_force = float(np.max(np.linalg.norm(forces, axis=1)))
    ratio = torques.ratio(forces) if torques is not None else 0.0
    holds = margin >= 1.0 - 1e-9
    reason = (
        ""
        if holds
        else (
            f"it resists only {max(margin, 0.0):.2f} x the stated disturbance ({spec.disturbance_force:.3g} N, "
            f"{spec.disturbance_torque:.3g} N m) within the bounds"
        )
    )
    return GraspCheck(holds, margin, forces, max_force, ratio, reason)


def _margin(
    g: FloatArray, a_ub: FloatArray, b_ub: FloatArray, w: FloatArray, dist: FloatArray
) -> tuple[FloatArray | None, float]:
    r"""Generator weights that balance the weight ``w`` alone, and the margin: the largest $s \le$ `MARGIN_CAP`.

    The margin's linear program (`check_grasp()`) shares only $s$ between its wrenches,
    so its optimum is the least over the wrenches of each one's own largest $s$: for
    each $d_k$, $w + s\,d_k$ and $s\,d_k$ balanced within the bounds. One HiGHS model
    ``g x + s d = -load``, ``a_ub x <= b_ub``, whose ``d`` column and right-hand side
    change from wrench to wrench, warm started. None (and -1) if the weight alone
    cannot be held.
    """
    nv = g.shape[1]
    model = _highs_model(
        np.concatenate([np.zeros(nv), [-1.0]]),
        sp.csc_matrix(np.block([[g, np.ones((6, 1))], [a_ub, np.zeros((len(b_ub), 1))]])),
        np.concatenate([-w, np.full(len(b_ub), -highspy.kHighsInf)]),
        np.concatenate([-w, b_ub]),
        np.zeros(nv + 1),
        np.concatenate([np.full(nv, highspy.kHighsInf), [0.0]]),  # s = 0: the weight alone
    )
    rows = np.arange(6, dtype=np.int32)
    model.run()
    if model.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None, -1.0
    x = np.asarray(model.getSolution().col_value, dtype=float)[:nv]
    model.changeColBounds(nv, 0.0, MARGIN_CAP)
    margin = MARGIN_CAP
    for dk in dist:
        for r in range(6):
            model.changeCoeff(r, nv, float(dk[r]))
        for load in (w, np.zeros(6)):
            model.changeRowsBounds(6, rows, -load, -load)
            if not _solved(model):  # pragma: no cover - s = 0 is always feasible here
                return x, 0.0  # the safe side: no margin
            margin = min(margin, float(model.getSolution().col_value[nv]))
    return x, margin


def grasp_resists(
    points: Any,
    normals: Any,
    spec: StabilitySpec,
    center: Any | None = None,
    tangents: Any | None = None,
    torques: TorqueBounds | None = None,
) -> bool:
    """Does the grasp do what ``spec`` asks, i.e. is `check_grasp()`'s margin at least 1?

    The same definition, decided faster: the margin's linear program shares only ``s``
    between its wrenches, so the margin is at least 1 exactly when every wrench (the
    weight; with force closure required, each ``d_k`` alone and the weight plus each
    ``d_k``) can be balanced within the bounds on its own. Those are feasibility problems
    of one grasp that differ only in their right-hand side: one HiGHS model, warm started
    from wrench to wrench, and the first that fails ends it. The weight plus ``d_k`` needs
    no LP where the sum of the weight's and ``d_k``'s solutions keeps the bounds (it
    balances their sum).
    """
    _, _, _, g, a_ub, b_ub = _grasp_rows(points, normals, spec, center, tangents, torques)
    w = spec.weight()
    dist = disturbance_wrenches(spec) if spec.require_closure else np.zeros((0, 6))
    model = _feasibility_model(g, a_ub, b_ub)
    rows = np.arange(6, dtype=np.int32)

    def balanced(wrench: FloatArray) -> FloatArray | None:
        model.changeRowsBounds(6, rows, -wrench, -wrench)
        return np.asarray(model.getSolution().col_value, dtype=float) if _solved(model) else None

    held = balanced(w)
    if held is None:
        return False
    for dk in dist:
        alone = balanced(dk)
        if alone is None:
            return False
        if np.all(a_ub @ (held + alone) <= b_ub + 1e-9 * (1.0 + np.abs(b_ub))):
            continue  # held + alone balances w + d_k within the bounds
        if balanced(w + dk) is None:
            return False
    return True


def _solved(model: Any) -> bool:
    """Run a (changed) HiGHS model from its last basis: is it optimal?

    A warm start that ends neither optimal nor infeasible (HiGHS reports an error now and
    then after a change) is run again from scratch.
    """
    model.run()
    status = model.getModelStatus()
    if status in (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kInfeasible):
        return status == highspy.HighsModelStatus.kOptimal
    model.clearSolver()
    model.run()
    return model.getModelStatus() == highspy.HighsModelStatus.kOptimal


def _feasibility_model(g: FloatArray, a_ub: FloatArray, b_ub: FloatArray) -> Any:
    """A HiGHS model of ``g x = (set later)``, ``a_ub x <= b_ub``, ``x >= 0``, no objective."""
    nv = g.shape[1]
    return _highs_model(
        np.zeros(nv),
        sp.csc_matrix(np.vstack([g, a_ub])),
        np.concatenate([np.zeros(6), np.full(len(b_ub), -highspy.kHighsInf)]),
        np.concatenate([np.zeros(6), b_ub]),
        np.zeros(nv),
        np.full(nv, highspy.kHighsInf),
    )
