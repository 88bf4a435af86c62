r"""The fitted stratified model of the hand and object (thesis eq. 4.19, 4.22, 4.25).

State (18 for four fingers): object position $p_o$, three object-rotation
coordinates, and the fitted coordinates $(u_i, v_i, z_i)$ of each fingertip. Every
field is a constant unit vector; $z_i$ is finger ``i``'s level function and
$e_{z_i}$ its moving-off field. In the bottom stratum S1234 only the object moves
(the glued fingertips keep their object-frame coordinates); in ``S_jkl`` finger ``i``
also moves along $u_i, v_i$ at constant height. The bottom stratified system has
dimension $6 + 2 \cdot 4 = 14$ and is holonomic (Proposition 6, Corollary 3).

The rotation coordinates are flow parameters, not a chart of SO(3): a flow of
$\omega_k$ for the signed time ``s`` turns the object about the palm axis ``k`` by
``s``, $R \leftarrow R_k(s) R$ (left multiplication: a palm-frame axis). Those rotations do not commute, so
a subsegment from $R_I$ to $R_F$ uses the fixed-axis x-y-z angles of
$R_F R_I^T$, applied in the order x, y, z; the result is exact to round-off.

`direct_system()` is the direct model (4.11), (4.13) in palm coordinates, which the
commutation test rejects (Proposition 5).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
import sympy as sp

from fingerplan._validation import FloatArray, as_matrix, as_positive_int
from fingerplan.core.fields import VectorField
from fingerplan.core.strata import StratifiedSystem, Stratum
from fingerplan.errors import InvalidInputError
from fingerplan.model.contacts import stratum_name

__all__ = [
    "OBJECT_FIELDS",
    "direct_system",
    "fitted_state",
    "fitted_symbols",
    "fitted_system",
    "rotation_angles",
    "rotation_of_angles",
]

#: Names of the six object fields: linear then angular velocity along the palm axes.
OBJECT_FIELDS = ("vx", "vy", "vz", "wx", "wy", "wz")


def fitted_symbols(num_fingers: int = 4) -> tuple[sp.Symbol, ...]:
    """State symbols ``px py pz ax ay az u1 v1 z1 ...`` of the fitted system."""
    n = as_positive_int("num_fingers", num_fingers)
    names = "px py pz ax ay az " + " ".join(f"u{i} v{i} z{i}" for i in range(1, n + 1))
    return tuple(sp.symbols(names, real=True))


def _unit(k: int, n: int, syms: tuple[sp.Symbol, ...], name: str) -> VectorField:
    e = [0] * n
    e[k] = 1
    return VectorField(e, syms, name)


def fitted_system(num_fingers: int = 4, finger_order: Sequence[int] | None = None) -> StratifiedSystem:
    """The fitted stratified system (4.19), (4.22) with one stratum per lifted finger.

    Strata: the bottom ``S12..n`` (all fingers glued) and, for each finger ``i``, the
    stratum without ``i``. The thesis never lifts two fingers at once, so no other
    strata are declared. BSS generator order: the object fields, then ``du_i, dv_i`` for
    the fingers in ``finger_order`` (default 1, 2, ..., n), which makes every subsegment
    move the object first (x, y, z, then the rotations about x, y, z) and then relocate
    the fingers in that order.

    Raises:
        InvalidInputError: ``finger_order`` is not a permutation of the fingers.
    """
    syms = fitted_symbols(num_fingers)
    n = len(syms)
    obj = tuple(_unit(k, n, syms, name) for k, name in enumerate(OBJECT_FIELDS))
    everyone = set(range(1, num_fingers + 1))
    strata = [Stratum(stratum_name(sorted(everyone)), frozenset(f"z{i}" for i in everyone), obj)]
    off = {}
    for i in sorted(everyone):
        base = 6 + 3 * (i - 1)
        others = everyone - {i}
        fields = (*obj, _unit(base, n, syms, f"du{i}"), _unit(base + 1, n, syms, f"dv{i}"))
        strata.append(Stratum(stratum_name(sorted(others)), frozenset(f"z{j}" for j in others), fields))
        off[f"z{i}"] = _unit(base + 2, n, syms, f"dz{i}")
    levels = {f"z{i}": syms[6 + 3 * (i - 1) + 2] for i in sorted(everyone)}
    order = list(range(1, num_fingers + 1)) if finger_order is None else [int(i) for i in finger_order]
    if sorted(order) != sorted(everyone):
        raise InvalidInputError(f"finger_order must be a permutation of 1..{num_fingers}, got {finger_order!r}")
    bottom = strata[0].name
    bss_order = [(bottom, name) for name in OBJECT_FIELDS]
    for i in order:
        without = stratum_name(sorted(everyone - {i}))
        bss_order += [(without, f"du{i}"), (without, f"dv{i}")]
    return StratifiedSystem(syms, levels, off, strata, bss_order, name="fitted hand-object system")


def direct_system(num_fingers: int = 4) -> StratifiedSystem:
    r"""The direct model (4.11), (4.13), (4.17): object pose and fingertip positions in the palm frame.

    State $(p_o, \vartheta, p_{f_1}, \dots)$ with $\dot\vartheta = \omega$
    as (4.11) writes it. A glued fingertip moves with the object,
    $\dot p_{f_i} = v + \omega \times (p_{f_i} - p_o)$; the free one has the three
    palm-axis velocity fields. The moving-off field of finger ``i`` is the palm-frame
    velocity along its initial contact normal (the thesis' $G_{off}$ are the
    palm-axis fields of the free fingertip, eq. 4.18).

    The level functions only serve the model's own checks here: they are the squared
    distance to the unit sphere about the object origin. The brackets that fail do not
    involve them, so the rejection (Proposition 5) holds for the egg as well.
    """
    nf = as_positive_int("num_fingers", num_fingers)
    syms = tuple(sp.symbols("px py pz tx ty tz " + " ".join(f"x{i} y{i} w{i}" for i in range(1, nf + 1)), real=True))
    n = len(syms)
    po = sp.Matrix(syms[0:3])
    tips = [sp.Matrix(syms[6 + 3 * k : 9 + 3 * k]) for k in range(nf)]
    e = sp.eye(3)

    def field(name: str, v: sp.Matrix, w: sp.Matrix, glued: set[int], free: sp.Matrix | None = None) -> VectorField:
        comps: list[Any] = [*v, *w]
        for k in range(nf):
            if k + 1 in glued:
                comps.extend(v + w.cross(tips[k] - po))
            elif free is not None:
                comps.extend(free)
            else:
                comps.extend([0, 0, 0])
        return VectorField(comps, syms, name)

    zero = sp.zeros(3, 1)
    everyone = set(range(1, nf + 1))

    def object_fields(glued: set[int]) -> list[VectorField]:
        lin = [field(f"v{a}", e[:, k], zero, glued) for k, a in enumerate("xyz")]
        ang = [field(f"w{a}", zero, e[:, k], glued) for k, a in enumerate("xyz")]
        return lin + ang

    strata = [
        Stratum(stratum_name(sorted(everyone)), frozenset(f"H{i}" for i in everyone), tuple(object_fields(everyone)))
    ]
    off = {}
    levels = {}
    for i in sorted(everyone):
        others = everyone - {i}
        fields = object_fields(others)
        for k, a in enumerate("xyz"):
            comps = [0] * n
            comps[6 + 3 * (i - 1) + k] = 1
            fields.append(VectorField(comps, syms, f"p{i}{a}"))
        strata.append(Stratum(stratum_name(sorted(others)), frozenset(f"H{j}" for j in others), tuple(fields)))
        quadrant = [(1, 1), (1, -1), (-1, 1), (-1, -1)][(i - 1) % 4]
        normal = sp.Matrix([quadrant[0], quadrant[1], 0]) / sp.sqrt(2)
        comps = [0] * n
        comps[6 + 3 * (i - 1) : 9 + 3 * (i - 1)] = list(normal)
        off[f"H{i}"] = VectorField(comps, syms, f"n{i}")
        d = tips[i - 1] - po
        levels[f"H{i}"] = sp.expand(d.dot(d) - 1)
    return StratifiedSystem(syms, levels, off, strata, name="direct hand-object system")


def rotation_angles(rotation: Any) -> FloatArray:
    r"""Fixed-axis angles ``(a, b, c)`` with $R = R_z(c) R_y(b) R_x(a)$ (shortest of the two sets).

    The flows $\omega_x$ for ``a``, then $\omega_y$ for ``b``, then
    $\omega_z$ for ``c`` turn the identity into ``R``.
    """
    r = as_matrix("rotation", rotation, (3, 3))
    a, b, c = pin.rpy.matrixToRpy(r)
    alt = np.array([a + np.pi, np.pi - b, c + np.pi])
    alt = np.mod(alt + np.pi, 2 * np.pi) - np.pi
    first = np.array([a, b, c])
    return first if np.sum(np.abs(first)) <= np.sum(np.abs(alt)) else alt


def rotation_of_angles(angles: Any) -> FloatArray:
    """$R_z(c) R_y(b) R_x(a)$ for ``angles = (a, b, c)``."""
    a, b, c = (float(x) for x in np.asarray(angles, dtype=float))
    return np.asarray(pin.rpy.rpyToMatrix(a, b, c), dtype=float)


def fitted_state(position: Any, angles: Any, fitted: Any) -> FloatArray:
    """Pack an object position, rotation coordinates and ``(F, 3)`` fitted fingertips into one state."""
    f = as_matrix("fitted", fitted, (None, 3))
    return np.concatenate([np.asarray(position, dtype=float), np.asarray(angles, dtype=float), f.ravel()])
