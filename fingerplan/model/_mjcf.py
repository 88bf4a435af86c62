"""Reading a hand's MJCF (MuJoCo XML): its text made self-contained, and Pinocchio's models of it.

Pinocchio's MJCF parser reads files only, and resolves mesh files against the file's
folder (and the compiler's ``meshdir``). `mjcf_text()` therefore rewrites every mesh
path as an absolute one: the text alone then rebuilds the hand from any temporary file
(a plan file stores the text, as it stores a URDF's).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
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


def mjcf_text(path: str | os.PathLike[str]) -> str:
    """The MJCF file at ``path`` with its mesh files as absolute paths.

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
    if compiler is not None:
        mesh_dir = compiler.get("meshdir") or compiler.get("assetdir") or ""
        for key in ("meshdir", "assetdir"):
            compiler.attrib.pop(key, None)
    else:
        mesh_dir = ""
    for mesh in root.iter("mesh"):
        name = mesh.get("file")
        if name is not None and not Path(name).is_absolute():
            mesh.set("file", str((folder / mesh_dir / name).resolve()))
    return ET.tostring(root, encoding="unicode")


def mjcf_models(text: str) -> tuple[Any, Any, Any]:
    """Pinocchio's kinematic model and collision and visual geometry of the MJCF ``text``.

    Raises:
        ModelError: Pinocchio cannot parse it.
    """
    with tempfile.TemporaryDirectory(prefix="fingerplan-mjcf-") as folder:
        file = str(Path(folder) / "hand.xml")
        Path(file).write_text(text, encoding="utf-8")
        try:
            model = pin.buildModelFromMJCF(file)
            collision = pin.buildGeomFromMJCF(model, file, pin.GeometryType.COLLISION)
            visual = pin.buildGeomFromMJCF(model, file, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio could not parse the MJCF: {exc}") from exc
    return model, collision, visual
