"""A replay's outputs: the report (JSON), its figure, the MuJoCo model and the playback, written together."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

from fingerplan._io import write_checked
from fingerplan.sim.model import SimModel
from fingerplan.sim.report import SimulationReport

__all__ = ["simulation_files", "write_simulation"]


def simulation_files(
    out: str | os.PathLike[str], report: SimulationReport, model: SimModel, plan: Any = None, setup: Any = None
) -> dict[Path, bytes]:
    """The contents of a replay's files in folder ``out``, made in memory.

    ``simulation.json`` (`SimulationReport.to_dict()`), ``simulation.png``
    ([`plot_simulation()`][fingerplan.plots.plot_simulation]), ``model.xml`` (the MJCF, to open in
    MuJoCo's own viewer) and, given the plan and its set-up, ``playback.html`` with the
    simulated object beside the planned one.
    """
    import matplotlib.pyplot as plt

    from fingerplan.plots import plot_simulation

    folder = Path(out)
    files = {
        folder / "simulation.json": (json.dumps(report.to_dict(), indent=2) + "\n").encode(),
        folder / "model.xml": model.xml.encode(),
    }
    fig = plt.figure(figsize=(7.5, 9.0))
    try:
        plot_simulation(fig, report, f"MuJoCo replay: {report.summary().splitlines()[0].split()[-1].lower()}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    files[folder / "simulation.png"] = buf.getvalue()
    if plan is not None and setup is not None:
        from fingerplan.viz.playback import playback_html

        files[folder / "playback.html"] = playback_html(plan, setup, simulated=report).encode()
    return files


def write_simulation(
    out: str | os.PathLike[str], report: SimulationReport, model: SimModel, plan: Any = None, setup: Any = None
) -> list[Path]:
    """Write `simulation_files()` into ``out``: all of them, or (on a failure) none new."""
    return write_checked(simulation_files(out, report, model, plan, setup), "simulation output")
