"""Child processes that take Ctrl-C as a terminal delivers it.

A child inherits an ignored signal, and a Python started with SIGINT ignored installs no
KeyboardInterrupt handler: Ctrl-C then does nothing. pytest-xdist's workers and a shell's
background jobs ignore SIGINT, so the tests that send it start their commands through
`as_from_a_terminal`.
"""

from __future__ import annotations

import signal


def as_from_a_terminal() -> None:
    """``preexec_fn`` for `subprocess.Popen`: SIGINT back to its default disposition in the child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
