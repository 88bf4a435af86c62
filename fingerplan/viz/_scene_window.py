"""A meshcat window that keeps the scene in this process, to write the static playback page without a server.

Commands are packed with msgpack (C), byte for byte what meshcat's umsgpack makes; the
animation's numbers go in as 32-bit floats (7 significant digits: 0.1 micrometre on a
1 m hand, far below a pixel), which makes the animation a third smaller.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import msgpack
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

__all__: list[str] = []


def _ext(value: Any) -> msgpack.ExtType:
    if isinstance(value, umsgpack.Ext):  # meshcat's typed arrays
        return msgpack.ExtType(value.type, value.data)
    raise TypeError(f"cannot pack {type(value).__name__}")  # pragma: no cover - meshcat sends no other


def pack(command: Any, single_float: bool = False) -> bytes:
    """A meshcat command as msgpack bytes: the same bytes as meshcat's (pure Python) umsgpack, made in C.

    With ``single_float`` its floats go in as 32-bit ones (meshcat's typed arrays as they are).
    """
    return msgpack.packb(command, default=_ext, use_single_float=single_float)


class SceneWindow:
    """A meshcat window that keeps the scene in this process: enough to write the static page, no server.

    It records every command as meshcat's server does (the same scene tree) and writes the
    page from it with meshcat's own viewer script.
    """

    server_proc = None
    web_url = ""

    def __init__(self) -> None:
        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        data = command.lower()
        kind, path = data["type"], [p for p in data["path"].split("/") if p]
        packed = pack(data, single_float=kind == "set_animation")
        if kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed

    def get_scene(self) -> str:
        commands = "".join(
            create_command(blob)
            for node in walk(self.tree)
            for blob in [node.object, *node.properties, node.transform, node.animation]
            if blob is not None
        )
        script = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        return (
            "<!DOCTYPE html>\n<html>\n<head> <meta charset=utf-8> <title>MeshCat</title> </head>\n<body>\n"
            '<div id="meshcat-pane"></div>\n'
            f"<script>\n{script}\n</script>\n"
            '<script>\nvar viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            f"{commands}\n</script>\n"
            "<style> body {margin: 0; } #meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; } </style>\n"
            "</body>\n</html>\n"
        )
