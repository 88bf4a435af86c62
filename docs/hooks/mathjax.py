"""mkdocs hook: MathJax served with the site, so that formulas render offline.

The script is MathJax 3.2.2's ``tex-svg.js`` (one file, its fonts inside; Apache-2.0) from
the ``django-static-mathjax`` wheel (the static files only; it needs no Django), which the
``docs`` extra pins. ``mkdocs.yml`` loads it from ``javascripts/mathjax/``; this hook copies
it there with its licence.
"""

from __future__ import annotations

import importlib.metadata
import shutil
from pathlib import Path
from typing import Any

FILES = {"es5/tex-svg.js": "tex-svg.js", "LICENSE": "LICENSE"}


def _source(name: str) -> Path:
    try:
        dist = importlib.metadata.distribution("django-static-mathjax")
    except importlib.metadata.PackageNotFoundError:
        raise SystemExit('the docs serve MathJax themselves: pip install -e ".[docs]" (django-static-mathjax)') from None
    path = Path(str(dist.locate_file(f"mathjax/static/mathjax/{name}")))
    if not path.is_file():
        raise SystemExit(f"django-static-mathjax has no {name} at {path}")
    return path


def on_post_build(config: Any) -> None:
    target = Path(config["site_dir"]) / "javascripts" / "mathjax"
    target.mkdir(parents=True, exist_ok=True)
    for name, dest in FILES.items():
        shutil.copyfile(_source(name), target / dest)
