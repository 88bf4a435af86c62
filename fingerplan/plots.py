"""Figures (matplotlib, no screen needed) and atomic file output.

Every function draws on an :class:`matplotlib.axes.Axes` the caller owns, so figures can
be combined; :func:`save_figure` writes a PNG atomically (a temporary file in the same
folder, then a rename), so a failed run never leaves half a file behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = ["atomic_write", "new_figure", "plot_planar_run", "save_figure"]


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], Any]) -> Path:
    """Call ``write(tmp_path)`` and move the result to ``path`` only if it succeeds."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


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
