r"""The six-legged robot of thesis Example 6 (eq. 2.37-2.42) as a stratified system.

State $(x, y, \theta, \alpha_1, \alpha_2, h_1, h_2)$: body position and heading,
the angles of leg groups 1 (legs 1, 3, 5) and 2 (legs 2, 4, 6), and their heights. Leg
length ``l = 1``. With $\sigma(h) = 1$ if ``h = 0`` else 0 (eq. 2.38):

$$
\dot x = (\sigma_1 \cos\theta, \sigma_1 \sin\theta, l\sigma_1, 1, 0, 0, 0) u_1
       + (\sigma_2 \cos\theta, \sigma_2 \sin\theta, -l\sigma_2, 0, 1, 0, 0) u_2
       + e_{h_1} u_3 + e_{h_2} u_4 .
$$

Strata: S12 (both groups down, the bottom, dimension 5), S1 (group 1 down), S2 (group 2
down), S0 (both up). The thesis names the fields differently in each chapter; this
module uses the names of eq. (3.20) and keeps the other chapters' names in
`THESIS_NAMES`, the one place they are mapped:

==========  =======  ======  ==================================  ======  ======
field       stratum  input   value on the bottom coordinates     (3.20)  (6.13)
==========  =======  ======  ==================================  ======  ======
``g1,1``    S1       u1      (cos th, sin th, 1, 1, 0)           g1,1    --
``g1,2``    S1       u2      (0, 0, 0, 0, 1)                     g1,2    g1,2
``g2,2``    S2       u2      (cos th, sin th, -1, 0, 1)          g2,2    --
``g2,1``    S2       u1      (0, 0, 0, 1, 0)                     g2,1    g2,2
``g12,1``   S12      u1      (cos th, sin th, 1, 1, 0)           --      g12,1
``g12,2``   S12      u2      (cos th, sin th, -1, 0, 1)          --      g12,2
``e_h1``    --       u3      moving-off field of h1              --      --
``e_h2``    --       u4      moving-off field of h2              --      --
==========  =======  ======  ==================================  ======  ======

Chapter 6 then renumbers the strata 1 = S12, 2 = S1, 3 = S2 (so ``g12,1`` becomes
``g1,1`` there). `simulate_hexapod()` integrates eq. (2.37) itself, with the
$\sigma$ switches, so a stratified plan can be replayed on the robot's own model
instead of on the planner's fields.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from fingerplan._validation import FloatArray, as_vector
from fingerplan.core.fields import VectorField
from fingerplan.core.flows import Flow, FlowSequence
from fingerplan.core.nonholonomic import HosSegment
from fingerplan.core.strata import StratifiedSystem, Stratum
from fingerplan.errors import InvalidInputError, PlanningError

__all__ = [
    "BSS_ORDER",
    "HEXAPOD_SYMBOLS",
    "THESIS_NAMES",
    "hexapod",
    "hexapod_inputs",
    "hexapod_velocity",
    "modified_hexapod",
    "replay_on_hexapod",
    "simulate_hexapod",
    "slice_coordinates_5_47",
]

HEXAPOD_SYMBOLS: tuple[sp.Symbol, ...] = tuple(sp.symbols("x y theta alpha1 alpha2 h1 h2", real=True))

#: Field name -> (stratum, input index 0..3, name in eq. 3.20, name in eq. 6.13).
THESIS_NAMES: dict[str, tuple[str | None, int, str | None, str | None]] = {
    "g1,1": ("S1", 0, "g1,1", None),
    "g1,2": ("S1", 1, "g1,2", "g1,2"),
    "g2,2": ("S2", 1, "g2,2", None),
    "g2,1": ("S2", 0, "g2,1", "g2,2"),
    "g12,1": ("S12", 0, None, "g12,1"),
    "g12,2": ("S12", 1, None, "g12,2"),
    "g0,1": ("S0", 0, None, None),
    "g0,2": ("S0", 1, None, None),
    "e_h1": (None, 2, None, None),
    "e_h2": (None, 3, None, None),
}

#: Column order of the BSS in eq. (3.20).
BSS_ORDER: tuple[tuple[str, str], ...] = (("S1", "g1,1"), ("S2", "g2,2"), ("S1", "g1,2"), ("S2", "g2,1"))

LEG_LENGTH = 1.0


def _input_fields(sigma1: int, sigma2: int) -> tuple[list[Any], list[Any]]:
    """Columns of u1 and u2 in eq. (2.37) for given values of sigma(h1), sigma(h2)."""
    _, _, th, *_ = HEXAPOD_SYMBOLS
    c, s = sp.cos(th), sp.sin(th)
    u1 = [sigma1 * c, sigma1 * s, LEG_LENGTH * sigma1, 1, 0, 0, 0]
    u2 = [sigma2 * c, sigma2 * s, -LEG_LENGTH * sigma2, 0, 1, 0, 0]
    return u1, u2


def hexapod(bss_order: Sequence[tuple[str, str]] | None = BSS_ORDER) -> StratifiedSystem:
    """The hexapod of Example 6 as a [`StratifiedSystem`][fingerplan.core.strata.StratifiedSystem].

    Args:
        bss_order: Order of the BSS fields; the default is eq. (3.20). ``None`` takes the
            strata in declaration order (S12 first), which makes the paddling fields of
            S12 the BSS fields (eq. 6.13) and needs no switching for them.
    """
    syms = HEXAPOD_SYMBOLS
    h1, h2 = syms[5], syms[6]
    strata = []
    for name, sig1, sig2 in (("S12", 1, 1), ("S1", 1, 0), ("S2", 0, 1), ("S0", 0, 0)):
        u1, u2 = _input_fields(sig1, sig2)
        num = name[1:]
        on = frozenset(f"h{c}" for c in num if c != "0")
        strata.append(Stratum(name, on, (VectorField(u1, syms, f"g{num},1"), VectorField(u2, syms, f"g{num},2"))))
    e = sp.eye(7)
    off = {
        "h1": VectorField(list(e[:, 5]), syms, "e_h1"),
        "h2": VectorField(list(e[:, 6]), syms, "e_h2"),
    }
    return StratifiedSystem(syms, {"h1": h1, "h2": h2}, off, strata, bss_order, "hexapod")


def modified_hexapod() -> StratifiedSystem:
    r"""The modified, holonomic hexapod of Chapter 5 (eq. 5.39-5.41).

    S12's two fields are replaced by the brackets of the original ones,
    $g_{12,1} = [g^o_{12,1}, g^o_{12,2}] = (-2\sin\theta, 2\cos\theta, 0, 0, 0)$ and
    $g_{12,2} = [g^o_{12,2}, [g^o_{12,1}, g^o_{12,2}]] = (2\cos\theta, 2\sin\theta, 0, 0, 0)$;
    S1 and S2 keep their body field and free swing (eq. 5.40, 5.41). The BSS (5.42) holds
    all six fields, in the order S12, S1, S2.
    """
    syms = HEXAPOD_SYMBOLS
    th = syms[2]
    c, s = sp.cos(th), sp.sin(th)
    u1_s1, u2_s1 = _input_fields(1, 0)
    u1_s2, u2_s2 = _input_fields(0, 1)
    strata = [
        Stratum(
            "S12",
            frozenset({"h1", "h2"}),
            (
                VectorField([-2 * s, 2 * c, 0, 0, 0, 0, 0], syms, "g12,1"),
                VectorField([2 * c, 2 * s, 0, 0, 0, 0, 0], syms, "g12,2"),
            ),
        ),
        Stratum("S1", frozenset({"h1"}), (VectorField(u1_s1, syms, "g1,1"), VectorField(u2_s1, syms, "g1,2"))),
        # Eq. (5.41) lists S2's body field first: g2,1 = u2's column, g2,2 = the swing of group 1.
        Stratum("S2", frozenset({"h2"}), (VectorField(u2_s2, syms, "g2,1"), VectorField(u1_s2, syms, "g2,2"))),
    ]
    e = sp.eye(7)
    off = {"h1": VectorField(list(e[:, 5]), syms, "e_h1"), "h2": VectorField(list(e[:, 6]), syms, "e_h2")}
    order = [(st.name, f.name) for st in strata for f in st.fields]
    return StratifiedSystem(syms, {"h1": syms[5], "h2": syms[6]}, off, strata, order, "modified hexapod")


def slice_coordinates_5_47(taylor: bool = False) -> tuple[sp.Expr, ...]:
    r"""The thesis' flat coordinates (5.47) of the slices of S1 in the modified hexapod.

    On the bottom coordinates $(x, y, \theta, \alpha_1, \alpha_2)$:

    $$
    \Psi_2 = \bigl(x,\ \alpha_2,\ x - \tfrac25 - (\sin\theta - \sin(\theta - \alpha_1)),\
    y - \tfrac25 + (\cos\theta - \cos(\theta - \alpha_1)),\ \theta - \alpha_1\bigr).
    $$

    The printed (5.47) is garbled: it shows the third-order Taylor series of the two
    brackets in $\alpha_1$ about $\theta - \alpha_1$ (the thesis expands the
    flows in series), with ``x(1)`` for ``x(2)`` in the fourth row; ``taylor=True`` gives
    that series. The last three coordinates are first integrals of S1's fields, so they
    are constant on a slice; the first two move along it, and the fields carried to them
    are (5.48).
    """
    x, y, th, a1, a2 = HEXAPOD_SYMBOLS[:5]
    c = th - a1
    if taylor:
        dsin = a1 * sp.cos(c) - a1**2 / 2 * sp.sin(c) - a1**3 / 6 * sp.cos(c)
        dcos = -a1 * sp.sin(c) - a1**2 / 2 * sp.cos(c) + a1**3 / 6 * sp.sin(c)
    else:
        dsin = sp.sin(th) - sp.sin(c)
        dcos = sp.cos(th) - sp.cos(c)
    two_fifths = sp.Rational(2, 5)
    return (x, a2, x - two_fifths - dsin, y - two_fifths + dcos, c)


def hexapod_velocity(x: Any, u: Any, tol: float = 1e-9) -> FloatArray:
    """Right-hand side of eq. (2.37) with the switches sigma(h) = 1 if ``|h| <= tol``."""
    xv = as_vector("x", x, 7)
    uv = as_vector("u", u, 4)
    th, h1, h2 = xv[2], xv[5], xv[6]
    s1 = 1.0 if abs(h1) <= tol else 0.0
    s2 = 1.0 if abs(h2) <= tol else 0.0
    c, s = np.cos(th), np.sin(th)
    g1 = np.array([s1 * c, s1 * s, LEG_LENGTH * s1, 1.0, 0.0, 0.0, 0.0])
    g2 = np.array([s2 * c, s2 * s, -LEG_LENGTH * s2, 0.0, 1.0, 0.0, 0.0])
    return g1 * uv[0] + g2 * uv[1] + np.eye(7)[5] * uv[2] + np.eye(7)[6] * uv[3]


def hexapod_inputs(flows: FlowSequence) -> list[tuple[float, FloatArray]]:
    """The piecewise-constant inputs ``(duration, u)`` that drive eq. (2.37) through ``flows``.

    Raises:
        InvalidInputError: a flow's field is not a hexapod field.
    """
    out = []
    for f in flows:
        u = np.zeros(4)
        u[_input_index(f.field.name)] = f.amplitude
        out.append((f.time, u))
    return out


def simulate_hexapod(
    x0: Any, schedule: Sequence[tuple[float, FloatArray]], rtol: float = 1e-12, atol: float = 1e-12
) -> tuple[FloatArray, FloatArray]:
    """Integrate eq. (2.37) under piecewise-constant inputs; states at every piece's end.

    A piece may swing the groups or move their heights, not both (heights then stay
    constant while the switches matter, so each piece is a smooth ODE).

    Returns:
        ``(t, x)``: times and states, start included.
    """
    x = as_vector("x0", x0, 7)
    t = 0.0
    ts, xs = [t], [x]
    for duration, u in schedule:
        uu = as_vector("u", u, 4)
        if (uu[2] != 0.0 or uu[3] != 0.0) and (uu[0] != 0.0 or uu[1] != 0.0):
            raise InvalidInputError(f"a piece moves a leg group's height while it swings: u = {uu.tolist()}", u)
        if duration > 0.0:
            sol = solve_ivp(
                lambda _t, y, uu=uu: hexapod_velocity(y, uu), (0.0, duration), x, method="DOP853", rtol=rtol, atol=atol
            )
            if not sol.success:
                raise PlanningError(f"integration of the hexapod failed: {sol.message}")
            x = np.asarray(sol.y[:, -1], dtype=float)
        t += duration
        ts.append(t)
        xs.append(x)
    return np.array(ts), np.array(xs)


def _input_index(name: str) -> int:
    if name not in THESIS_NAMES:
        raise InvalidInputError(f"{name!r} is not a hexapod field ({sorted(THESIS_NAMES)})", name)
    return THESIS_NAMES[name][1]


def replay_on_hexapod(x0: Any, steps: Sequence[Flow | HosSegment]) -> tuple[FloatArray, FloatArray]:
    """Drive eq. (2.37), with its switches, by the inputs of a plan's steps; states at every step's end.

    A flow is a constant input on its field's input (`hexapod_inputs()`); a
    [`HosSegment`][fingerplan.core.nonholonomic.HosSegment] applies its oscillatory inputs to the
    inputs of its two fields, integrated finely enough for the oscillation (16 steps a period).

    Returns:
        ``(t, x)``: times and states, start included.
    """
    x = as_vector("x0", x0, 7)
    t = 0.0
    ts, xs = [t], [x]
    for step in steps:
        if isinstance(step, HosSegment):
            idx = [_input_index(f.name) for f in step.fields]

            def velocity(y: FloatArray, u2: FloatArray, idx: list[int] = idx) -> FloatArray:
                u = np.zeros(4)
                u[idx] = u2
                return hexapod_velocity(y, u)

            x = step.integrate(x, velocity)
            t += step.time
            ts.append(t)
            xs.append(x)
        else:
            tt, xx = simulate_hexapod(x, hexapod_inputs(FlowSequence((step,))))
            x, t = xx[-1], t + float(tt[-1])
            ts.append(t)
            xs.append(x)
    return np.array(ts), np.array(xs)
