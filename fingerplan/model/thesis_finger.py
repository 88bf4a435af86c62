r"""Closed forms of the thesis finger (Section 4.1): forward and inverse kinematics of unit links.

In the finger's base frame the tip is $(\rho \cos q_1, \rho \sin q_1, h)$ with
$\rho = \sin q_2 + \sin(q_2 - q_3)$ and $h = \cos q_2 + \cos(q_2 - q_3)$. The
inverse: $\cos q_3 = (\rho^2 + h^2 - 2)/2$, $q_2 = \mathrm{atan2}(\rho, h) + q_3/2$;
``branch="down"`` takes $q_3 > 0$ (the middle joint below the line from base to tip).

These formulas know only the thesis hand's geometry. They are an oracle for the tests (the
Pinocchio model and the Jacobian transform are checked against them) and the seed that
[`load_thesis_hand()`][fingerplan.model.hand.load_thesis_hand] gives its hand's numerical inverse
kinematics; no plan follows them.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_vector

__all__ = ["Branch", "thesis_finger_ik", "thesis_finger_ik_path", "thesis_finger_tip"]

Branch = Literal["down", "up"]


def thesis_finger_tip(q: Any) -> FloatArray:
    """The fingertip [m] in the finger's base frame at joint angles ``q = (q1, q2, q3)``."""
    q1, q2, q3 = as_vector("q", q, 3)
    rho = math.sin(q2) + math.sin(q2 - q3)
    h = math.cos(q2) + math.cos(q2 - q3)
    return np.array([rho * math.cos(q1), rho * math.sin(q1), h])


def thesis_finger_ik(
    base: pin.SE3, target: Any, lower: FloatArray, upper: FloatArray, branch: Branch = "down"
) -> FloatArray | None:
    """The joint angles that put the tip at ``target`` (palm frame), within the limits if possible.

    Of the two yaw representations, each angle shifted by up to 2 pi, the first within
    ``lower``/``upper`` is taken. Returns None if the target is out of reach.
    """
    p = base.actInv(as_vector("target", target, 3))
    rho, h = math.hypot(p[0], p[1]), p[2]
    c3 = (rho * rho + h * h - 2.0) / 2.0
    if not -1.0 <= c3 <= 1.0:
        return None
    q3 = math.acos(c3) * (1.0 if branch == "down" else -1.0)
    two_pi = 2.0 * math.pi
    candidates = [
        np.array([math.atan2(s * p[1], s * p[0]) + two_pi * k1, math.atan2(s * rho, h) + q3 / 2.0 + two_pi * k2, q3])
        for s in (1.0, -1.0)
        for k1 in (0, -1, 1)
        for k2 in (0, -1, 1)
    ]
    for cand in candidates:
        if np.all(cand >= lower - 1e-12) and np.all(cand <= upper + 1e-12):
            return cand
    return candidates[0]


def thesis_finger_ik_path(base: pin.SE3, targets: Any, q_start: Any, branch: Branch = "down") -> FloatArray | None:
    """The closed form along a sequence of targets ``(N, 3)``, continuous from ``q_start``.

    Of the two yaw representations the one nearest ``q_start`` is kept, and the angles are
    unwrapped along the sequence. Returns None if a target is out of reach.
    """
    pts = np.asarray(targets, dtype=float)
    local = (pts - base.translation) @ base.rotation
    rho = np.hypot(local[:, 0], local[:, 1])
    h = local[:, 2]
    c3 = (rho * rho + h * h - 2.0) / 2.0
    if np.any(np.abs(c3) > 1.0):
        return None
    q3 = np.arccos(c3) * (1.0 if branch == "down" else -1.0)
    ref = as_vector("q_start", q_start, 3)
    best: tuple[float, FloatArray] = (np.inf, np.empty((0, 3)))
    for s in (1.0, -1.0):
        q = np.column_stack([np.arctan2(s * local[:, 1], s * local[:, 0]), np.arctan2(s * rho, h) + q3 / 2.0, q3])
        for k in (0, 1):
            q[:, k] += 2.0 * np.pi * np.round((ref[k] - q[0, k]) / (2.0 * np.pi))
            q[:, k] = np.unwrap(q[:, k])
        gap = float(np.max(np.abs(q[0] - ref)))
        if gap < best[0]:
            best = (gap, q)
    return best[1]
