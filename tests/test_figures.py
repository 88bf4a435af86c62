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
                "title": ax.get_title(),
                "legend": sorted(x.get_text() for x in ax.get_legend().get_texts()) if ax.get_legend() else [],
                "unlabelled": sum(1 for a in [*ax.get_lines(), *ax.patches] if a.get_label().startswith("_child")),
                "labelled": sorted({a.get_label() for a in [*ax.get_lines(), *ax.patches, *ax.collections]} - {""}),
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


def test_every_figure_says_what_it_shows_and_every_line_and_band_is_in_a_legend(figures):
    # Titled by what they show (the thesis figure as a note beneath, not the title), each
    # plotted line, shaded band and limit line named in its panel's legend.
    for name, axes in figures.items():
        title = axes[0]["title"]
        assert title and not title.startswith("Figure"), (name, title)
        for a in axes:
            if a["title"] == "in fitted coordinates (o: start)":
                continue  # the start dots share the paths' colours, named in the title
            assert a["unlabelled"] == 0, (name, a)
            named = [x for x in a["labelled"] if not x.startswith("_")]
            assert named == a["legend"], (name, named, a["legend"])
    legends = {name: [x for a in axes for x in a["legend"]] for name, axes in figures.items()}
    assert "object phase: the object turns" in legends["clearances_decomposed.png"]
    assert "needed: 1 x the stated disturbance" in legends["physics_decomposed.png"]
    assert {"object phases: every finger holds", "finger phases: one finger moves, off"} <= set(
        legends["physics_decomposed.png"]
    )
    assert any(x.startswith("force bound") for x in legends["physics_decomposed.png"])
