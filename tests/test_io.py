"""Atomic output: whole files with ordinary permissions, or nothing."""

from __future__ import annotations

import os
import stat

import pytest

from fingerplan._io import atomic_write


def test_atomic_write_gives_plain_permissions_and_leaves_nothing_on_failure(tmp_path):
    umask = os.umask(0o022)
    try:
        path = atomic_write(tmp_path / "a.txt", lambda tmp: open(tmp, "w").write("hello"))
        assert path.read_text() == "hello"
        assert stat.S_IMODE(path.stat().st_mode) == 0o644

        def broken(tmp):
            open(tmp, "w").write("half")
            raise RuntimeError("disk full")

        with pytest.raises(RuntimeError, match="disk full"):
            atomic_write(tmp_path / "b.txt", broken)
    finally:
        os.umask(umask)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
