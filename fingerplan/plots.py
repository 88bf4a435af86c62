"""Figures (matplotlib, no screen needed) and atomic file output.

Every function draws on an :class:`matplotlib.axes.Axes` the caller owns, so figures can
be combined; :func:`save_figure` writes a PNG atomically (a temporary file in the same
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
    "plot_joints",
    "plot_phase_physics",
    "plot_planar_run",
    "plot_series",
    "plot_simulation",
    "save_figure",
    "shade_phases",
]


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
    if title:
        ax.set_title(title)


def object_angles(rotations: Any) -> np.ndarray:
    r"""The integrated angular velocity :math:`\int \omega\,dt` of a sampled rotation, ``(N, 3)``.

    The thesis' object "angles" (Figures 4.10, 4.18): their derivatives are the palm-frame
    angular velocity. Between samples the rotation is taken along the geodesic.
    """
    rs = np.asarray(rotations, dtype=float)
    steps = [np.zeros(3)] + [pin.log3(rs[n + 1] @ rs[n].T) for n in range(len(rs) - 1)]
    return np.cumsum(np.array(steps), axis=0)


def plot_angles_and_contact(ax: Axes, t: Any, rotations: Any, uv: Any, title: str = "") -> None:
    """Figures 4.10 / 4.18: object angles and finger 1's ``u``, ``v`` against time."""
    ang = object_angles(rotations)
    for k, name in enumerate(("x", "y", "z")):
        ax.plot(t, ang[:, k], label=f"object angle {name} [rad]")
    uv = np.asarray(uv, dtype=float)
    ax.plot(t, uv[:, 0], "--", label="u1 [rad]")
    ax.plot(t, uv[:, 1], "--", label="v1 [rad]")
    _time_axes(ax, title)


def _time_axes(ax: Axes, title: str) -> None:
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)


def shade_phases(ax: Axes, t: Any, phase: Any, kinds: Any) -> None:
    """Shade the finger phases (grey) behind a time plot; object phases stay white."""
    t = np.asarray(t, dtype=float)
    ph = np.asarray(phase)
    start = 0
    for n in range(1, len(t) + 1):
        if n == len(t) or ph[n] != ph[start]:
            if kinds[int(ph[start])] != "object":
                ax.axvspan(t[start], t[min(n, len(t) - 1)], color="0.9", lw=0, zorder=0)
            start = n


def plot_clearances_and_stability(ax: Axes, series: Any, stability: Any, t_phase_mid: Any, title: str = "") -> None:
    """Clearances (free fingertip, links) and each phase's force-closure margin against time."""
    t = np.asarray(series["t"], dtype=float)
    d = np.asarray(series["fingertip_distance"], dtype=float)
    ax.plot(t, np.max(d, axis=1), label="free fingertip height [m]")
    ok = ~np.isnan(series["min_link_object"])
    ax.plot(t[ok], np.asarray(series["min_link_object"])[ok], label="min link-object distance [m]")
    ax.plot(t_phase_mid, [s.margin for s in stability], "k.", ms=3, label="force-closure margin (per phase)")
    _time_axes(ax, title)


def plot_phase_physics(fig: Figure, phases: Any, max_force: float, title: str = "") -> list[Axes]:
    """Per phase, on four stacked panels: margin, largest force, torque and speed against their limits.

    The force-closure margin (the multiple of the stated disturbance resisted), the largest
    contact force against its bound, the largest joint torque over its effort limit and
    the largest joint speed over its velocity limit; a dashed line marks each limit.

    Args:
        fig: The figure (four axes are added, sharing the phase axis).
        phases: The verifier's :class:`~fingerplan.manipulation.verify.PhaseStability` list.
        max_force: The contact force bound [N].
        title: Title of the top panel.
    """
    k = np.array([s.phase for s in phases])
    rows = [
        ([s.margin for s in phases], "margin [x disturbance]", 1.0),
        ([s.max_force for s in phases], "max contact force [N]", max_force),
        ([s.max_torque_ratio for s in phases], "max torque / effort", 1.0),
        ([s.max_speed_ratio for s in phases], "max joint speed / limit", 1.0),
    ]
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (values, label, limit) in zip(axes, rows):
        ax.plot(k, values, "o", ms=3)
        ax.axhline(limit, color="k", ls="--", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("phase")
    if title:
        axes[0].set_title(title)
    return list(axes)


def plot_series(ax: Axes, t: Any, values: Any, labels: Any, title: str = "") -> None:
    """Columns of ``values`` against time, one labelled line each (e.g. Figures 5.4, 6.1)."""
    vv = np.asarray(values, dtype=float)
    for k, label in enumerate(labels):
        ax.plot(t, vv[:, k], label=label)
    _time_axes(ax, title)


def plot_joints(ax: Axes, t: Any, q: Any, names: Any, title: str = "") -> None:
    """Figure 4.11: one finger's joint angles against time."""
    plot_series(ax, t, q, [f"{name} [rad]" for name in names], title)


def plot_contact_evolution(fig: Figure, vertices: Any, tips_palm: Any, marks: Any, title: str = "") -> Axes:
    """Figure 4.7: the fingertip paths in the palm frame around the object, contacts marked.

    Args:
        fig: The figure (a 3-D axes is added).
        vertices: Object surface points to draw (at the initial pose), ``(V, 3)``.
        tips_palm: Fingertips at every sample, ``(N, F, 3)``.
        marks: The contacts to mark with ``*`` (e.g. at subsegment ends), ``(M, F, 3)``.
        title: Axes title.
    """
    ax = fig.add_subplot(projection="3d")
    v = np.asarray(vertices, dtype=float)
    ax.scatter(v[:, 0], v[:, 1], v[:, 2], s=1, color="0.8", alpha=0.4)
    tips = np.asarray(tips_palm, dtype=float)
    for i in range(tips.shape[1]):
        ax.plot(tips[:, i, 0], tips[:, i, 1], tips[:, i, 2], lw=0.8, label=f"fingertip {i + 1}")
    m = np.asarray(marks, dtype=float).reshape(-1, 3)
    ax.scatter(m[:, 0], m[:, 1], m[:, 2], marker="*", color="k", s=20, label="contacts at subsegment ends")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z (up)")
    ax.legend(loc="upper left", fontsize=7)
    if title:
        ax.set_title(title)
    return ax


def plot_simulation(fig: Figure, report: Any, title: str = "") -> list[Axes]:
    """A MuJoCo replay against its plan (:class:`~fingerplan.sim.report.SimulationReport`), four stacked panels.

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
    if title:
        axes[0].set_title(title)
    for ax in axes:
        ax.grid(True, lw=0.3)
    return list(axes)
