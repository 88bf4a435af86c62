"""A Ctrl-C that a library swallowed still stops the command.

Some libraries run code inside ``except BaseException`` (trimesh's optional imports are one;
`fingerplan._imports` guards that one), so a KeyboardInterrupt raised there vanishes and a
``fingerplan plan`` interrupted at the wrong moment ran on to the end and wrote its plan
(seen once in CI: exit 0, 2 s into a plan). While `watching()`, SIGINT is recorded as well
as raised, and `raise_if_interrupted()` raises it again where the planners check their time
budget and before a command writes its outputs.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["raise_if_interrupted", "watching"]

_seen: list[int] = []


def _record(signum: int, frame: Any) -> None:
    _seen.append(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def watching() -> Iterator[None]:
    """SIGINT recorded while inside (in the main thread, where Ctrl-C raises KeyboardInterrupt); else as it is."""
    _seen.clear()
    ours = threading.current_thread() is threading.main_thread() and (
        signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    previous = signal.signal(signal.SIGINT, _record) if ours else None
    try:
        yield
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        _seen.clear()


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C came while `watching()` (even one that something swallowed)."""
    if _seen:
        raise KeyboardInterrupt
