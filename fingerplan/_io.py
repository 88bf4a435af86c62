"""Atomic file output (internal): a failed write never leaves half a file behind."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["atomic_write", "atomic_write_all", "check_writable", "write_checked"]


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], Any]) -> Path:
    """Call ``write(tmp_path)`` and move the result to ``path`` only if it succeeds.

    The temporary file is in the target's folder, so the final rename is atomic. The
    file gets the permissions a plain ``open`` would give it (``0o666`` less the umask),
    not the private ones of a temporary file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def atomic_write_all(files: dict[Path, bytes]) -> list[Path]:
    """Write several files, each atomically; if one fails, the ones already written go back to what they were.

    Raises:
        OSError: a file could not be written (none of them is then new).
    """
    done: list[tuple[Path, bytes | None]] = []
    try:
        for path, content in files.items():
            before = path.read_bytes() if path.is_file() else None
            atomic_write(path, _bytes_writer(content))
            done.append((path, before))
    except BaseException:
        for path, before in reversed(done):
            if before is None:
                path.unlink(missing_ok=True)
            else:
                atomic_write(path, _bytes_writer(before))
        raise
    return [path for path, _ in done]


def _bytes_writer(content: bytes) -> Callable[[str], int]:
    """An `atomic_write()` writer that puts ``content`` in the temporary file."""

    def write(tmp: str) -> int:
        return Path(tmp).write_bytes(content)

    return write


def check_writable(path: str | os.PathLike[str], what: str = "output") -> Path:
    """Refuse, before any work, an output path that `atomic_write()` could not write.

    The target must not be a folder, the nearest existing folder above it must be a
    folder (not a file) in which a file can be made: a probe file is made there and
    removed at once (permissions alone do not say it: root may write anywhere, yet not in
    ``/proc``). Nothing else is created.

    Raises:
        OSError: the path is unusable (the message says why).
    """
    target = Path(path)
    if target.is_dir():
        raise IsADirectoryError(f"the {what} {str(target)!r} is a folder")
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"the {what} {str(target)!r} lies under {str(parent)!r}, which is a file")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise PermissionError(
            f"the {what} {str(target)!r} cannot be written: no file can be made in {str(parent)!r} ({exc.strerror})"
        ) from exc
    return target


def write_checked(files: dict[Path, bytes], what: str = "output") -> list[Path]:
    """`check_writable()` every path of ``files``, then `atomic_write_all()` them: all written, or none new.

    Raises:
        InvalidInputError: a path that cannot be written (before any is).
        OSError: a file could not be written (none of them is then new).
    """
    for path in files:
        check_writable(path, what)
    return atomic_write_all(files)
