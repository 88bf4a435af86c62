"""Reading a hand's MJCF (MuJoCo XML): its text made portable, and Pinocchio's models of it.

Pinocchio's MJCF parser reads files only, and resolves mesh files against the file's
folder (and the compiler's ``meshdir``). `mjcf_text()` therefore rewrites every mesh path
relative to one folder, the hand's *package folder* (the MJCF's own folder, or the folder
above it that holds every mesh), and drops ``meshdir``: the text names no path of this
machine. `mjcf_models()` parses such a text with its meshes looked for in the package
folders it is given (a mesh outside them is not read).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pinocchio as pin

from fingerplan.errors import ModelError

__all__ = ["is_mjcf", "mjcf_models", "mjcf_text"]


def is_mjcf(text: str) -> bool:
    """Whether ``text`` is MJCF (its root element is ``<mujoco>``), not URDF."""
    try:
        return ET.fromstring(text).tag == "mujoco"
    except ET.ParseError:
        return False


def mjcf_text(path: str | os.PathLike[str], package_dirs: Sequence[str | os.PathLike[str]] = ()) -> tuple[str, Path]:
    """The MJCF file at ``path`` with its mesh files relative to its package folder, and that folder.

    The package folder is the first of ``package_dirs`` that holds every mesh, else the
    deepest folder that holds the MJCF's own folder and every mesh.

    Raises:
        ModelError: the file cannot be read, is not MJCF, or includes other files (load
            the hand's own file, not a scene that includes it).
    """
    path = Path(path)
    try:
        root = ET.fromstring(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ET.ParseError) as exc:
        raise ModelError(f"cannot read the MJCF file {str(path)!r}: {exc}") from exc
    if root.tag != "mujoco":
        raise ModelError(f"{str(path)!r} is not an MJCF file (its root element is <{root.tag}>, not <mujoco>)")
    if root.find(".//include") is not None:
        raise ModelError(
            f"{str(path)!r} includes other files (<include>): load the hand's own MJCF, not a scene including it"
        )
    compiler = root.find("compiler")
    folder = path.resolve().parent
    mesh_dir = ""
    if compiler is not None:
        mesh_dir = compiler.get("meshdir") or compiler.get("assetdir") or ""
        for key in ("meshdir", "assetdir"):
            compiler.attrib.pop(key, None)
    meshes = [(m, (folder / mesh_dir / m.get("file", "")).resolve()) for m in root.iter("mesh") if m.get("file")]
    named = (Path(d).resolve() for d in package_dirs)
    package = next(
        (d for d in named if all(f.is_relative_to(d) for _, f in meshes)),
        Path(os.path.commonpath([str(folder), *(str(f.parent) for _, f in meshes)])),
    )
    for mesh, file in meshes:
        mesh.set("file", file.relative_to(package).as_posix())
    return ET.tostring(root, encoding="unicode"), package


def mjcf_models(text: str, package_dirs: Sequence[str] = ()) -> tuple[Any, Any, Any]:
    """Pinocchio's kinematic model and collision and visual geometry of the MJCF ``text``.

    Its relative mesh paths are looked for in the first of ``package_dirs`` that holds them all.

    Raises:
        ModelError: its meshes are not found there, or Pinocchio cannot parse it.
    """
    root = ET.fromstring(text)
    names = [m.get("file", "") for m in root.iter("mesh") if m.get("file")]
    dirs = [Path(d).resolve() for d in package_dirs]
    relative = [n for n in names if not Path(n).is_absolute()]
    if relative:
        home = next((d for d in dirs if all((d / n).is_file() for n in relative)), None)
        if home is None:
            raise ModelError(
                f"the MJCF's meshes (e.g. {relative[0]!r}) were looked for in {[str(d) for d in dirs] or 'no folder'}: "
                "name the folder its mesh paths start in (--package-dir)"
            )
        compiler = root.find("compiler")
        if compiler is None:
            compiler = ET.Element("compiler")
            root.insert(0, compiler)
        compiler.set("meshdir", str(home))
    with tempfile.TemporaryDirectory(prefix="fingerplan-mjcf-") as folder:
        file = str(Path(folder) / "hand.xml")
        Path(file).write_text(ET.tostring(root, encoding="unicode"), encoding="utf-8")
        try:
            model = pin.buildModelFromMJCF(file)
            collision = pin.buildGeomFromMJCF(model, file, pin.GeometryType.COLLISION)
            visual = pin.buildGeomFromMJCF(model, file, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio could not parse the MJCF: {exc}") from exc
    return model, collision, visual
