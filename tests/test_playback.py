"""meshcat playback: the static HTML renders the egg and the hand in a real (headless) browser."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest
from matplotlib.image import imread

from fingerplan.manipulation.decomposed_planner import plan_decomposed
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import rotation_task
from fingerplan.viz.playback import frame_indices, save_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_frame_indices_follow_time():
    t = np.linspace(0.0, 10.0, 501)
    idx = frame_indices(t, fps=10.0, speed=2.0)
    assert idx[0] == 0 and idx[-1] == 500
    assert len(idx) == 51  # 5 s of playback at 10 frames per second
    assert np.all(np.diff(idx) > 0)


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    setup = ManipulationSetup()
    plan = plan_decomposed(rotation_task([1, 1, 1], np.radians(2.0)), setup, PlannerSettings(dt=0.05))
    path = save_html(plan, setup, tmp_path_factory.mktemp("html") / "plan.html")
    return path


def test_static_html_is_self_contained(html):
    text = html.read_text()
    assert text.startswith("<!DOCTYPE html>")
    assert "fingerplan-caption" in text and "verifier: PASS" in text
    assert "http://" not in text.split("fingerplan-caption")[1][:2000]  # no remote resources in the caption
    assert len(text) > 100_000  # the meshcat viewer and the scene are inlined


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here (CI installs it)")
def test_headless_browser_renders_the_scene(html, tmp_path):
    assert CHROMIUM is not None, "CI must install chromium (see .ci/run)"
    shot = tmp_path / "shot.png"
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tempfile.mkdtemp()}",
        "--window-size=800,600",
        "--virtual-time-budget=5000",
        f"--screenshot={shot}",
        html.as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)
    img = imread(shot)[..., :3]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # The egg: warm beige (red > green > blue), in the middle of the picture.
    egg = (r > 0.45) & (r - b > 0.12) & (r >= g) & (g > b)
    # The hand: dark grey links.
    links = (np.abs(r - g) < 0.05) & (np.abs(g - b) < 0.06) & (r < 0.35)
    assert egg.mean() > 0.05, egg.mean()
    assert links.mean() > 0.002, links.mean()
    assert egg[200:400, 300:500].mean() > 0.5
