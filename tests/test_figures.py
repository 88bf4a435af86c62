"""The demo's figures: every axes labelled, one quantity per panel, the object angles on panels of their own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fingerplan.demo as demo
from fingerplan.manipulation.planners import plan
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    setup = ManipulationSetup()
    plan_ = plan(rotation_task([1, 1, 1], np.radians(4.0)), setup, "decomposed", PlannerSettings(dt=0.05))
    seen: dict[str, list] = {}
    real = demo.save_figure

    def record(fig, path, **kw):
        seen[Path(path).name] = [
            {
                "x": ax.get_xlabel(),
                "y": ax.get_ylabel(),
                "z": ax.get_zlabel() if hasattr(ax, "get_zlabel") else None,
                "lines": len(ax.get_lines()),
            }
            for ax in fig.axes
        ]
        return real(fig, path, **kw)

    mp = pytest.MonkeyPatch()
    mp.setattr(demo, "save_figure", record)
    try:
        written = demo.write_plan_outputs(plan_, setup, "decomposed", tmp_path_factory.mktemp("demo"), html=False)
    finally:
        mp.undo()
    assert all(p.exists() for p in written)
    return seen


def test_every_figure_labels_every_axes(figures):
    assert sorted(figures) == [
        "clearances_decomposed.png",
        "figure_4_11_decomposed.png",
        "figure_4_18_decomposed.png",
        "figure_4_7_decomposed.png",
        "physics_decomposed.png",
    ]
    for name, axes in figures.items():
        assert axes, name
        assert all(a["y"] for a in axes), (name, axes)  # every panel says what it shows
        assert any(a["x"] for a in axes), (name, axes)  # and the figure what runs along it
        assert all(a["z"] for a in axes if a["z"] is not None), (name, axes)


def test_the_object_angles_have_a_panel_each(figures):
    panels = figures["figure_4_18_decomposed.png"]
    assert [a["lines"] for a in panels[:3]] == [1, 1, 1]
    assert len({a["y"] for a in panels}) == len(panels) == 4
    assert all("[rad]" in a["y"] for a in panels)
    # Figure 4.7 also draws the paths in fitted coordinates, where a small turn's show.
    assert figures["figure_4_7_decomposed.png"][1]["x"].startswith("v [rad]")
