"""Every Python block in the docs runs as written (those that need a cluster or hours say so, and are not run)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
# The tutorial first: the simulation page replays the plan.json it writes.
ORDER = ("tutorial.md", "objects.md", "simulation.md", "sweeps.md", "howto.md")
BLOCK = re.compile(r"(<!-- not run in CI: (?P<why>[^>]*) -->\n)?```python\n(?P<code>.*?)```", re.S)


def _blocks() -> list[tuple[str, str, str]]:
    """(page, code, why it is not run or "") for every Python block of the docs' pages."""
    pages = sorted(DOCS.glob("*.md"), key=lambda p: (ORDER.index(p.name) if p.name in ORDER else len(ORDER), p.name))
    return [(p.name, m["code"], m["why"] or "") for p in pages for m in BLOCK.finditer(p.read_text(encoding="utf-8"))]


def test_the_docs_have_python_blocks_and_say_why_any_is_not_run():
    blocks = _blocks()
    assert len(blocks) >= 10
    assert all(why for page, code, why in blocks if "SLURMCluster" in code or "2 * np.pi" in code)


@pytest.mark.slow
def test_every_docs_python_block_runs(tmp_path, monkeypatch):
    import trimesh

    monkeypatch.chdir(tmp_path)
    trimesh.creation.icosphere(subdivisions=3, radius=30.0).export("part.stl")  # the objects page's part, in mm
    ran = []
    for page, code, why in _blocks():
        if why or code.lstrip().startswith("--8<--"):  # included examples run as scripts in CI
            continue
        exec(compile(code, f"docs/{page}", "exec"), {"__name__": "__docs__"})
        ran.append(page)
    assert {"tutorial.md", "objects.md", "simulation.md"} <= set(ran), ran
    assert os.path.isfile("plan.json") and os.path.isfile("part_plan.json")
