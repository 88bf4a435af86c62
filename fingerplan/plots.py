"""Figures (matplotlib, no screen needed) and atomic file output.

Every function draws on an `matplotlib.axes.Axes` the caller owns, so figures can
be combined; `save_figure()` writes a PNG atomically (a temporary file in the same
folder, then a rename), so a failed run never leaves half a file behind.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fingerplan._io import atomic_write

__all__ = [
    "new_figure",
    "object_angles",
    "plot_angles_and_contact",
    "plot_clearances_and_stability",
    "plot_contact_evolution",
    "plot_explanation",
    "plot_joints",
    "plot_phase_physics",
    "plot_planar_run",
    "plot_series",
    "plot_simulation",
    "save_figure",
    "set_title",
    "shade_phases",
]


#: The legend's name for the shaded object phases.
OBJECT_PHASE = "object phase: the object turns"


def new_figure(width: float = 6.4, height: float = 4.8) -> tuple[Figure, Axes]:
    """A figure with one set of axes."""
    fig, ax = plt.subplots(figsize=(width, height))
    return fig, ax


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save ``fig`` as a PNG at ``path`` atomically and close it."""
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight"))
    finally:
        plt.close(fig)


def plot_planar_run(
    ax: Axes,
    path_xy: Any,
    representative: Any,
    reached: Any,
    reference: Any | None = None,
    title: str = "",
) -> None:
    """Draw a planar robot run like the thesis' Figures 3.1-3.4.

    Args:
        ax: Axes to draw on.
        path_xy: The robot's path, shape ``(N, 2)``.
        representative: Representative points, shape ``(r + 1, 2)``, drawn as ``o``.
        reached: The points reached at the ends of the segments, drawn as ``+``.
        reference: An optional reference path, shape ``(M, 2)``.
        title: Axes title.
    """
    p = np.asarray(path_xy, dtype=float)
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        ax.plot(ref[:, 0], ref[:, 1], "--", color="0.6", label="reference path")
    ax.plot(p[:, 0], p[:, 1], "-", color="C0", lw=1.2, label="robot path")
    rep = np.asarray(representative, dtype=float)
    ax.plot(rep[:, 0], rep[:, 1], "o", mfc="none", color="C3", ms=8, label="representative points")
    got = np.asarray(reached, dtype=float)
    ax.plot(got[:, 0], got[:, 1], "+", color="k", ms=10, mew=1.5, label="reached points")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    set_title(ax, title)


def object_angles(rotations: Any) -> np.ndarray:
    r"""The integrated angular velocity $\int \omega\,dt$ of a sampled rotation, ``(N, 3)``.

    The thesis' object "angles" (Figures 4.10, 4.18): their derivatives are the palm-frame
    angular velocity. Between samples the rotation is taken along the geodesic.
    """
    rs = np.asarray(rotations, dtype=float)
    steps = [np.zeros(3)] + [pin.log3(rs[n + 1] @ rs[n].T) for n in range(len(rs) - 1)]
    return np.cumsum(np.array(steps), axis=0)


def plot_angles_and_contact(
    fig: Figure, t: Any, rotations: Any, uv: Any, title: str = "", phases: Any = None
) -> list[Axes]:
    """Figures 4.10 / 4.18, stacked: each object angle on its own panel, then finger 1's ``u``, ``v``.

    One panel per angle, so that "one input at a time" shows: each angle changes while the
    others stand still. ``phases`` (``(phase index per sample, kinds)``) shades the object
    phases, the only ones in which the object turns.
    """
    ang = object_angles(rotations)
    uv = np.asarray(uv, dtype=float)
    axes = fig.subplots(4, 1, sharex=True)
    for k, name in enumerate(("x", "y", "z")):
        axes[k].plot(t, ang[:, k], color=f"C{k}", label=f"angle about {name}")
        axes[k].set_ylabel(f"object angle\nabout {name} [rad]", fontsize=8)
    axes[3].plot(t, uv[:, 0], color="C3", label="u1")
    axes[3].plot(t, uv[:, 1], color="C4", ls="--", label="v1")
    axes[3].set_ylabel("finger 1's fitted\ncoordinates [rad]", fontsize=8)
    axes[3].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if phases is not None:
            shade_phases(ax, t, *phases)
    for ax in axes:
        ax.legend(loc="best", fontsize=7)
    set_title(axes[0], title)
    return list(axes)


def _time_axes(ax: Axes, title: str, ylabel: str = "") -> None:
    ax.set_xlabel("t [s]")
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    set_title(ax, title)


def set_title(ax: Axes, title: str) -> None:
    """A title of what the figure shows; a second line (after a newline) in small grey type.

    The second line says, e.g., which plan it is and the thesis figure it matches.
    """
    if not title:
        return
    what, _, note = title.partition("\n")
    ax.set_title(what, fontsize=10, pad=15 if note else 6)
    if note:
        ax.annotate(
            note,
            (0.5, 1.0),
            xycoords="axes fraction",
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
            color="0.35",
        )


def shade_phases(ax: Axes, t: Any, phase: Any, kinds: Any) -> None:
    """Shade the object phases (light blue) behind a time plot: the only phases in which the object moves.

    The first band is labelled ("object phase: the object turns") for the axes' legend.
    """
    t = np.asarray(t, dtype=float)
    ph = np.asarray(phase)
    start, label = 0, OBJECT_PHASE
    for n in range(1, len(t) + 1):
        if n == len(t) or ph[n] != ph[start]:
            if kinds[int(ph[start])] == "object":
                ax.axvspan(t[start], t[min(n, len(t) - 1)], color="#dbe9f6", lw=0, zorder=0, label=label)
                label = "_nolegend_"
            start = n


def plot_clearances_and_stability(
    fig: Figure, series: Any, stability: Any, t_phase_mid: Any, title: str = "", phases: Any = None
) -> list[Axes]:
    """Two stacked panels: clearances [m] (free fingertip, links) and each phase's force-closure margin.

    ``phases`` (``(phase index per sample, kinds)``) shades the object phases.
    """
    t = np.asarray(series["t"], dtype=float)
    d = np.asarray(series["fingertip_distance"], dtype=float)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t, np.max(d, axis=1), label="free fingertip height")
    ok = ~np.isnan(series["min_link_object"])
    top.plot(t[ok], np.asarray(series["min_link_object"])[ok], label="min link-object distance")
    top.set_ylabel("distance [m]")
    bottom.plot(t_phase_mid, [s.margin for s in stability], "k.", ms=4, label="each phase's margin")
    bottom.axhline(1.0, color="k", ls="--", lw=0.8, label="needed: the stated disturbance (1)")
    bottom.set_ylabel("force-closure margin\n[x disturbance]", fontsize=8)
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        if phases is not None:
            shade_phases(ax, t, *phases)
        ax.legend(loc="best", fontsize=8)
    set_title(top, title)
    return [top, bottom]


def plot_phase_physics(fig: Figure, phases: Any, max_force: float, title: str = "", kinds: Any = None) -> list[Axes]:
    """Per phase, on four stacked panels: margin, largest force, torque and speed against their limits.

    The force-closure margin (the multiple of the stated disturbance resisted), the largest
    contact force against its bound, the largest joint torque over its effort limit and
    the largest joint speed over its velocity limit; a dashed line marks each limit. With
    ``kinds``, object phases (every finger holds: the larger margins, the smaller forces)
    and finger phases (one finger off: its share carried by the others) are told apart.

    Args:
        fig: The figure (four axes are added, sharing the phase axis).
        phases: The verifier's [`PhaseStability`][fingerplan.manipulation.verify.PhaseStability] list.
        max_force: The contact force bound [N].
        title: Title of the top panel.
        kinds: Each phase's kind (``"object"`` or a finger phase's), indexed by phase.
    """
    k = np.array([s.phase for s in phases])
    rows = [
        ([s.margin for s in phases], "margin [x disturbance]", 1.0, "needed: 1 x the stated disturbance"),
        ([s.max_force for s in phases], "max contact force [N]", max_force, f"force bound {max_force:g} N"),
        ([s.max_torque_ratio for s in phases], "max torque / effort", 1.0, "effort limit (URDF)"),
        ([s.max_speed_ratio for s in phases], "max joint speed / limit", 1.0, "velocity limit (URDF)"),
    ]
    held = np.array([kinds is None or kinds[int(p)] == "object" for p in k], dtype=bool)
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (values, label, limit, limit_label) in zip(axes, rows):
        v = np.asarray(values, dtype=float)
        if kinds is None:
            ax.plot(k, v, "o", ms=3, label="each phase")
        else:
            if held.any():
                ax.plot(k[held], v[held], "o", ms=3, color="C0", label="object phases: every finger holds")
            if (~held).any():
                ax.plot(k[~held], v[~held], "s", ms=3, color="C1", label="finger phases: one finger moves, off")
        if np.isfinite(limit):
            ax.axhline(limit, color="k", ls="--", lw=0.8, label=limit_label)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("phase")
    set_title(axes[0], title)
    return list(axes)


def plot_series(ax: Axes, t: Any, values: Any, labels: Any, title: str = "", ylabel: str = "value") -> None:
    """Columns of ``values`` against time, one labelled line each (e.g. Figures 5.4, 6.1)."""
    vv = np.asarray(values, dtype=float)
    for k, label in enumerate(labels):
        ax.plot(t, vv[:, k], label=label)
    _time_axes(ax, title, ylabel)


def plot_joints(ax: Axes, t: Any, q: Any, names: Any, title: str = "") -> None:
    """Figure 4.11: one finger's joint angles against time."""
    plot_series(ax, t, q, list(names), title, "joint angle [rad]")


def plot_contact_evolution(
    fig: Figure,
    vertices: Any,
    tips_palm: Any,
    marks: Any,
    title: str = "",
    fitted: Any = None,
    max_points: int = 3000,
) -> list[Axes]:
    """Figure 4.7: the fingertip paths in the palm frame around the object, contacts marked.

    With ``fitted`` (each finger's ``(u, v)`` at every sample, ``(N, F, 2)``) a second panel
    draws the same paths in fitted coordinates, where a small turn's paths, dots in the
    palm frame, are legible.

    Args:
        fig: The figure (a 3-D axes is added, and a 2-D one with ``fitted``).
        vertices: Object surface points to draw (at the initial pose), ``(V, 3)``: every
            k-th of them, at most ``max_points`` (a faint backdrop of the paths; a 3-D
            scatter of a fine tessellation's 18,000 vertices is most of the figure's time).
        tips_palm: Fingertips at every sample, ``(N, F, 3)``.
        marks: The contacts to mark with ``*`` (e.g. at subsegment ends), ``(M, F, 3)``.
        title: Axes title.
        fitted: Optional fitted coordinates of the fingertips, ``(N, F, 2)``.
        max_points: The most surface points drawn.
    """
    ax = fig.add_subplot(1, 2 if fitted is not None else 1, 1, projection="3d")
    v = np.asarray(vertices, dtype=float)
    v = v[:: max(1, -(-len(v) // max_points))]
    ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=1, color="0.8", alpha=0.4)
    tips = np.asarray(tips_palm, dtype=float)
    m = np.asarray(marks, dtype=float).reshape(-1, 3)
    # Hollow rings under the paths: a short path stays visible inside its marks.
    ax.scatter(
        m[:, 0],
        m[:, 1],
        m[:, 2],
        marker="o",
        facecolors="none",
        edgecolors="k",
        s=18,
        lw=0.6,
        label="contacts at subsegment ends",
        zorder=1,
    )
    for i in range(tips.shape[1]):
        ax.plot(tips[:, i, 0], tips[:, i, 1], tips[:, i, 2], lw=1.6, label=f"fingertip {i + 1}", zorder=2)
    span = np.ptp(np.vstack([v, tips.reshape(-1, 3)]), axis=0)
    ax.set_box_aspect(np.maximum(span, 1e-3 * span.max()))  # metres alike on the three axes
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z (up) [m]")
    ax.legend(loc="upper left", fontsize=7)
    set_title(ax, title)
    axes = [ax]
    if fitted is not None:
        uv = np.asarray(fitted, dtype=float)
        flat = fig.add_subplot(1, 2, 2)
        fig.subplots_adjust(wspace=0.45)
        for i in range(uv.shape[1]):
            flat.plot(uv[:, i, 1], uv[:, i, 0], lw=0.8, color=f"C{i}", label=f"fingertip {i + 1}")
            flat.plot(uv[0, i, 1], uv[0, i, 0], "o", ms=4, color=f"C{i}")
        flat.set_xlabel("v [rad] (longitude)")
        flat.set_ylabel("u [rad] (latitude)")
        flat.set_title("in fitted coordinates (o: start)", fontsize=9)
        flat.grid(True, alpha=0.3)
        flat.legend(loc="best", fontsize=7)
        axes.append(flat)
    return axes


def plot_simulation(fig: Figure, report: Any, title: str = "") -> list[Axes]:
    """A MuJoCo replay against its plan, four stacked panels.

    The report is a [`SimulationReport`][fingerplan.sim.report.SimulationReport].
    Orientation error [deg] with the tolerance, position error [mm], each touching
    fingertip's slip [mm], and each fingertip's simulated normal force beside the
    feed-forward force asked of it [N], over time since the release.
    """
    axes = fig.subplots(4, 1, sharex=True)
    t = np.asarray(report.t)
    axes[0].plot(t, np.degrees(report.orientation_error), color="C0")
    axes[0].axhline(report.tolerance_deg, color="0.5", lw=0.8, ls="--", label=f"tolerance {report.tolerance_deg:g} deg")
    axes[0].set_ylabel("orientation\nerror [deg]")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].plot(t, 1e3 * np.asarray(report.position_error), color="C1")
    axes[1].set_ylabel("position\nerror [mm]")
    for i in range(report.slip.shape[1]):
        axes[2].plot(t, 1e3 * report.slip[:, i], lw=0.8, label=f"finger {i + 1}")
        axes[3].plot(t, report.normal_force[:, i], lw=0.8, color=f"C{i}", label=f"finger {i + 1}")
        axes[3].plot(t, report.planned_force[:, i], lw=0.6, ls=":", color=f"C{i}")
    axes[2].set_ylabel("slip [mm]")
    axes[2].legend(loc="upper left", fontsize=8, ncol=report.slip.shape[1])
    axes[3].set_ylabel("normal force [N]\n(dotted: asked)")
    axes[3].set_xlabel("time since release [s]")
    set_title(axes[0], title)
    for ax in axes:
        ax.grid(True, lw=0.3)
    return list(axes)


def plot_explanation(fig: Figure, record: Any) -> list[Axes]:
    """Why no grasp: each finger's candidates around the object by outcome, the counts by check, the combinations.

    ``record`` is [`explain_selection()`][fingerplan.manipulation.explain.explain_selection]'s.
    """
    fingers = record["fingers"]
    outcomes = sorted({c["outcome"] for f in fingers for c in f["candidates"]} | {"admissible"})
    failed = ["tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan"]
    colour = {o: failed[k % len(failed)] for k, o in enumerate(o for o in outcomes if o != "admissible")}
    colour["admissible"] = "tab:green"
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    for o in outcomes:
        pts = np.array([c["point"] for f in fingers for c in f["candidates"] if c["outcome"] == o]).reshape(-1, 3)
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=12, color=colour[o], label=o)
    pref = np.array([f["preferred_point"] for f in fingers])
    ax.scatter(pref[:, 0], pref[:, 1], pref[:, 2], marker="*", s=80, color="k", label="each finger's preferred point")
    for f, p in zip(fingers, pref):
        ax.text(p[0], p[1], p[2], f"  {f['finger']}", fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z (up) [m]")
    ax.legend(loc="upper left", fontsize=7)
    set_title(ax, f"Candidate contacts tried, by outcome\nsubsegment {record['subsegment']}")
    bars = fig.add_subplot(1, 3, 2)
    names = [f"finger {f['finger']}" for f in fingers]
    left = np.zeros(len(fingers))
    for o in outcomes:
        n = np.array([f["admissible_drawn"] if o == "admissible" else f["rejected"].get(o, 0) for f in fingers], float)
        bars.barh(names, n, left=left, color=colour[o], label=o)
        left += n
    bars.set_xlabel("candidates")
    bars.set_ylabel("finger")
    bars.legend(loc="best", fontsize=7)
    set_title(bars, "What each finger's candidates failed\nthe first check each failed, or admissible")
    combos = fig.add_subplot(1, 3, 3)
    why_failed: dict[str, int] = record.get("combinations_failed") or {}
    combos.barh(list(why_failed), list(why_failed.values()), color="tab:red", label="combinations that failed so")
    combos.set_xlabel(f"combinations of admissible contacts (of {record.get('combinations_tried', 0)} tried)")
    combos.set_ylabel("why the combination failed")
    combos.tick_params(axis="y", labelsize=7)
    combos.legend(loc="best", fontsize=7)
    set_title(combos, "Combinations of admissible contacts\nwhy each failed (none if a finger had no contact)")
    fig.subplots_adjust(wspace=0.6, left=0.04, right=0.98, bottom=0.2)
    fig.text(0.05, 0.02, "Suggestion: " + record["suggestion"], fontsize=8, wrap=True, va="bottom")
    return [ax, bars]
