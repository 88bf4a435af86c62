"""The ``fingerplan`` command's entry point: Ctrl-C while the (long) imports run is one line, exit 130."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path

from fingerplan.errors import caused_by_interrupt

__all__ = ["interrupt_in_one_line", "run"]


def _is_the_command() -> bool:
    """Does this process run the ``fingerplan`` command (the console script)?"""
    return bool(sys.argv) and Path(sys.argv[0]).stem == "fingerplan"  # pip's launchers: no .exe left there


@contextlib.contextmanager
def interrupt_in_one_line() -> Iterator[None]:
    """Ctrl-C inside: for the command, one line and exit 130 (no traceback); elsewhere, as it was."""
    try:
        yield
    except (KeyboardInterrupt, ImportError) as exc:
        if not (_is_the_command() and caused_by_interrupt(exc)):
            raise
        print("fingerplan: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


def run() -> None:
    """The console script: import the command line, then run it (`fingerplan.cli.main()`)."""
    with interrupt_in_one_line():
        from fingerplan.cli import main
    sys.exit(main())
