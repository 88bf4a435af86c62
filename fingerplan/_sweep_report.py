"""What a sweep shows as it runs and at its end: the progress, the summary table's cells, the summary figure.

The parts of [`fingerplan.batch`][fingerplan.batch] that are presentation, not tasks.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["csv_cell", "plot_summary", "progress_reporter"]


def progress_reporter(progress: bool | Callable[[Any], None], total: int, skipped: int) -> Callable[[Any], None]:
    """What `plan_many()` calls with each result (and None at the end): a bar, nothing, or ``progress`` itself."""
    if callable(progress):
        return lambda r: None if r is None else progress(r)
    if not progress:
        return lambda r: None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=skipped, desc="sweep", unit="task")
    counts = {"verified": 0, "refused": 0}

    def report(r: Any) -> None:
        if r is None:
            bar.close()
            return
        counts["verified" if r.verified else "refused"] += 1
        bar.set_postfix(counts, refresh=False)
        bar.update(1)

    return report


def csv_cell(value: Any) -> str:
    """A CSV cell: quoted where it holds a comma, a quote or a line break (which becomes a space)."""
    text = str(value)
    if any(c in text for c in ',"\n'):
        return '"' + text.replace('"', '""').replace("\n", " ") + '"'
    return text


def plot_summary(results: Sequence[Any], path: Path) -> None:
    """``summary.png``: the verified share by angle and by planner, and the time per task."""
    import matplotlib.pyplot as plt

    from fingerplan.plots import save_figure

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    angles = sorted({r.task["angle_deg"] for r in results})
    rate = [np.mean([r.verified for r in results if r.task["angle_deg"] == a]) for a in angles]
    axes[0].bar([f"{a:g}" for a in angles], rate, color="tab:blue")
    axes[0].set(xlabel="angle [deg]", ylabel="verified fraction", ylim=(0, 1), title="Success by angle")
    planners = sorted({r.task["planner"] for r in results})
    rate = [np.mean([r.verified for r in results if r.task["planner"] == p]) for p in planners]
    axes[1].bar(planners, rate, color="tab:green")
    axes[1].set(xlabel="planner", ylabel="verified fraction", ylim=(0, 1), title="Success by planner")
    seconds = [r.seconds for r in results if r.seconds > 0]
    axes[2].hist(seconds, bins=min(20, max(1, len(seconds))), color="tab:gray")
    axes[2].set(xlabel="time per task [s]", ylabel="tasks", title="Time per task")
    fig.tight_layout()
    save_figure(fig, path)
