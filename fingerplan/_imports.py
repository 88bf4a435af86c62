"""Imports of libraries that would swallow a Ctrl-C arriving while they load."""

from __future__ import annotations

import signal
import sys
from typing import Any

from fingerplan.errors import InvalidInputError

__all__ = ["trimesh_module"]


def trimesh_module() -> Any:
    """trimesh, imported so that a Ctrl-C during its import is not lost.

    trimesh imports its optional parts inside ``except BaseException`` (it keeps the error
    to raise when the part is used), so a KeyboardInterrupt raised during one of those
    imports vanishes, and the command ran on to the end (seen: ``fingerplan plan``
    interrupted 2.5 s in, while ``trimesh.ray`` imported ``embreex``). While the import runs,
    a SIGINT is also recorded here, and raised again once it is done.

    Raises:
        InvalidInputError: trimesh is not installed.
    """
    if "trimesh" in sys.modules:
        return sys.modules["trimesh"]
    seen: list[int] = []
    current = signal.getsignal(signal.SIGINT)

    def record(signum: int, frame: Any) -> None:
        seen.append(signum)
        current(signum, frame)  # type: ignore[misc,operator]  # a Python handler (checked below)

    # Only where Ctrl-C calls a Python handler now (the main thread, SIGINT neither ignored
    # nor at the system's default); it is raised again only where it raises KeyboardInterrupt.
    try:
        previous = signal.signal(signal.SIGINT, record) if callable(current) else None
    except ValueError:  # not the main thread
        previous = None
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - a dependency
        raise InvalidInputError("mesh objects need trimesh: pip install trimesh", None) from exc
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if seen and current is signal.default_int_handler:
        raise KeyboardInterrupt
    return trimesh
