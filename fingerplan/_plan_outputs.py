"""What `fingerplan plan` writes: outputs checked before planning and made together after; a failure explained."""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path
from typing import Any

from fingerplan._io import atomic_write_all, check_writable
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.export import plan_bytes

__all__: list[str] = []

#: The plan file formats by suffix (``.xml``: MuJoCo keyframes, the ``[sim]`` extra).
SUFFIXES = (".json", ".npz", ".csv", ".yaml", ".xml")


def check_outputs(args: argparse.Namespace) -> None:
    """Every output of ``plan`` writable, its format known and its extra installed: before any planning."""
    if args.out.suffix.lower() not in SUFFIXES:
        raise InvalidInputError(
            f"--out must end in {', '.join(SUFFIXES[:-1])} or {SUFFIXES[-1]}, got {str(args.out)!r}", str(args.out)
        )
    if _keyframes(args):
        from fingerplan.sim.model import _mujoco

        _mujoco()
    check_writable(args.out, "plan file (--out)")
    if args.html is not None:
        check_writable(args.html, "playback page (--html)")
    if getattr(args, "explain", None) is not None:
        if args.explain.suffix.lower() != ".json":
            raise InvalidInputError(f"--explain must end in .json, got {str(args.explain)!r}", str(args.explain))
        check_writable(args.explain, "explanation (--explain)")


def _keyframes(args: argparse.Namespace) -> bool:
    """Whether the plan file is MuJoCo keyframes (``--out plan.xml``)."""
    return bool(args.out.suffix.lower() == ".xml")


def check_scene(args: argparse.Namespace, setup: Any) -> Any:
    """MuJoCo keyframes need the set-up's MuJoCo model: built before planning (None for other formats)."""
    if not _keyframes(args):
        return None
    from fingerplan.sim.model import build_model

    return build_model(setup)


def write_outputs(args: argparse.Namespace, plan: Any, setup: Any, scene: Any = None) -> None:
    """The plan file and the playback page, made first and written together (a failure leaves neither new).

    ``scene`` is `check_scene()`'s MuJoCo model, built once for the keyframes.
    """
    if _keyframes(args):
        from fingerplan.sim.keyframes import keyframe_mjcf

        files = {args.out: keyframe_mjcf(plan, setup, scene=scene).encode()}
    else:
        files = {args.out: plan_bytes(plan, args.out.suffix)}
    if args.html is not None:
        from fingerplan.viz.playback import playback_html

        files[args.html] = playback_html(plan, setup, speed=args.speed, play=args.play).encode("utf-8")
    atomic_write_all(files)


def write_explanation(error: BaseException, path: Path) -> list[Path]:
    """``path`` (JSON) and its figure (``.png`` beside it): why planning failed, as far as the error says.

    Contact selection's failures carry the record of every candidate tried
    ([`explain_selection()`][fingerplan.manipulation.explain.explain_selection]); any other
    failure is written as its kind and message.
    """
    found = error
    while found is not None and getattr(found, "explain", None) is None:
        found = found.__cause__ or found.__context__  # type: ignore[assignment]
    record: dict[str, Any] = {"error": type(error).__name__, "message": str(error)}
    files: dict[Path, bytes] = {}
    if found is not None:
        record |= found.explain()  # type: ignore[attr-defined]
        files[path.with_suffix(".png")] = _figure(record)
    else:
        record["explained"] = "the failure was not in contact selection: its message says what stopped it"
    files[path] = (json.dumps(record, indent=1) + "\n").encode()
    return atomic_write_all(dict(sorted(files.items())))


def explain_failure(error: BaseException, path: Path) -> None:
    """`write_explanation()`, saying on stderr what it wrote; its own failure is said and does not hide ``error``."""
    try:
        written = write_explanation(error, path)
    except Exception as exc:  # the planning error is what the user must see
        print(f"fingerplan: the explanation could not be written to {str(path)!r}: {exc}", file=sys.stderr)
        return
    print(f"wrote {', '.join(map(str, written))}: what was tried and why it failed", file=sys.stderr)


def _figure(record: dict[str, Any]) -> bytes:
    import matplotlib.pyplot as plt

    from fingerplan.plots import plot_explanation

    fig = plt.figure(figsize=(18, 5.5))
    try:
        plot_explanation(fig, record)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
    finally:
        plt.close(fig)
    return buf.getvalue()
