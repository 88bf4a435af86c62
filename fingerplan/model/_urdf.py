"""Reading a hand's URDF: its text given as such or as a file's path."""

from __future__ import annotations

import os
from pathlib import Path

from fingerplan.errors import ModelError

__all__ = ["urdf_text"]


def urdf_text(urdf: str | os.PathLike[str]) -> tuple[str, Path | None]:
    """The URDF's text and, if it was given as a path, the path."""
    if isinstance(urdf, str) and "<robot" in urdf:
        return urdf, None
    if not isinstance(urdf, (str, os.PathLike)):
        raise ModelError(f"urdf must be the text of a URDF file or its path, got {type(urdf).__name__}")
    path = Path(urdf)
    if not path.is_file():
        raise ModelError(
            f"urdf must be the text of a URDF file (with a <robot> element) or its path; {str(urdf)[:80]!r} is neither"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read the URDF file {str(path)!r}: {exc}") from exc
    if "<robot" not in text:
        raise ModelError(f"{str(path)!r} is not a URDF file (no <robot> element)")
    return text, path
