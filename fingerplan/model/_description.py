"""Reading a hand's description, URDF or MJCF: its text given as such or as a file's path, and Pinocchio's models.

A URDF's ``package://`` meshes are resolved in the package directories (by default the
file's folder and its parents); an MJCF's mesh paths are made absolute
([`fingerplan.model._mjcf`][fingerplan.model._mjcf]). Either way the text alone rebuilds
the hand, which is what a plan file stores.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import pinocchio as pin

from fingerplan.errors import ModelError
from fingerplan.model._mjcf import is_mjcf, mjcf_models, mjcf_text

__all__ = [
    "Description",
    "check_confined",
    "is_revolute",
    "read_description",
    "shipped_urdf",
]

_NEITHER = "the text of a URDF (<robot>) or MJCF (<mujoco>) file, or its path"


def shipped_urdf(name: str) -> str:
    """The text of a robot description shipped with fingerplan (``robots/NAME``, package data)."""
    return resources.files("fingerplan.robots").joinpath(name).read_text()


@dataclass(frozen=True)
class Description:
    """A hand's description and Pinocchio's models of it.

    Attributes:
        text: The URDF or MJCF text (an MJCF's mesh paths made absolute).
        format: ``"urdf"`` or ``"mjcf"``.
        path: The file it was read from, or None for text.
        package_dirs: Where a URDF's ``package://`` meshes were looked for.
        model: Pinocchio's kinematic model.
        collision: Its collision geometry.
        visual: Its visual geometry.
    """

    text: str
    format: str
    path: Path | None
    package_dirs: tuple[str, ...]
    model: Any
    collision: Any
    visual: Any


def is_revolute(model: Any, joint: int) -> bool:
    """Whether joint ``joint`` of the Pinocchio ``model`` is a one-variable revolute joint (any axis)."""
    return bool(model.joints[joint].nq == 1 and model.joints[joint].shortname().startswith("JointModelR"))


def _text_and_path(
    source: str | os.PathLike[str], package_dirs: Sequence[str | os.PathLike[str]]
) -> tuple[str, Path | None, str]:
    if isinstance(source, str) and ("<robot" in source or source.lstrip().startswith("<")):
        return source, None, "mjcf" if is_mjcf(source) else "urdf"
    if not isinstance(source, (str, os.PathLike)):
        raise ModelError(f"a hand is {_NEITHER}, got {type(source).__name__}")
    path = Path(source)
    if not path.is_file():
        raise ModelError(f"a hand is {_NEITHER}; {str(source)[:80]!r} is neither")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read the URDF file {str(path)!r}: {exc}") from exc
    if is_mjcf(text):
        return mjcf_text(path, package_dirs)[0], path, "mjcf"
    if "<robot" not in text:
        raise ModelError(f"{str(path)!r} is not a URDF file (no <robot> element) nor an MJCF one (no <mujoco>)")
    return text, path, "urdf"


def read_description(
    source: str | os.PathLike[str] | Description, package_dirs: Sequence[str | os.PathLike[str]] | None = None
) -> Description:
    """The hand described by ``source``: URDF or MJCF text, or a ``.urdf`` or ``.xml`` file's path.

    A `Description` already read is returned as it is (``package_dirs`` are its own).

    Raises:
        ModelError: it cannot be read, is neither format, or Pinocchio cannot parse it.
    """
    if isinstance(source, Description):
        return source
    text, path, fmt = _text_and_path(source, package_dirs or ())
    dirs = [str(d) for d in package_dirs] if package_dirs is not None else []
    if path is not None and package_dirs is None:
        dirs = [str(mjcf_text(path)[1])] if fmt == "mjcf" else [str(parent) for parent in path.resolve().parents]
    if fmt == "mjcf":
        return Description(text, fmt, path, tuple(dirs), *mjcf_models(text, dirs))
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Pinocchio could not parse the URDF: {exc}") from exc
    try:
        collision = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION, None, dirs)
        visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, None, dirs)
    except (RuntimeError, ValueError) as exc:
        where = f"; its meshes were looked for in {dirs or 'no folder'}: name the folder its package:// paths start in"
        hint = f"{where} (--package-dir)" if "could not be found" in str(exc) else ""
        raise ModelError(f"Pinocchio could not build the geometry of the URDF: {exc}{hint}") from exc
    return Description(text, fmt, path, tuple(dirs), model, collision, visual)


def check_confined(text: str, package_dirs: Sequence[str | os.PathLike[str]]) -> None:
    """Refuse a description (URDF or MJCF text) that names a mesh by an absolute path outside ``package_dirs``.

    What a plan file's hand is checked with before it is built: loading it reads no file
    outside the folders the reader names (or a named hand's).

    Raises:
        ModelError: the first such mesh, and the folders.
    """
    dirs = [Path(d).resolve() for d in package_dirs]
    for name in re.findall(r'(?:filename|file)\s*=\s*"([^"]+)"', text):
        local = Path(name.removeprefix("file://"))
        if (name.startswith("file://") or local.is_absolute()) and not any(
            local.resolve().is_relative_to(d) for d in dirs
        ):
            raise ModelError(
                f"the hand names a mesh outside its package folders {[str(d) for d in dirs]}: {name!r} (name the "
                "folder that holds it: --package-dir)"
            )
