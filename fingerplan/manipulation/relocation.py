r"""Relocation paths: how a free fingertip moves from one contact to the next (thesis 4.2.2).

A relocation path is a `FingerPath`: a callable
``(surface, a_uv, b_uv, params) -> [PathPiece, ...]`` that returns the pieces of the free
fingertip's path in the object frame, from the contact with fitted coordinates ``a_uv`` to
the one at ``b_uv``. The planners turn the pieces into phases (`finger_phases()`), and
contact selection checks the very same pieces at every pose where a finger may relocate, so
that the contacts it chooses are reachable along the path that will run.

Strategies shipped here:

* `ConstantDistance` (Algorithms 8, 9): up the normal to ``lift_height``, then
  $(u, v)$ linearly at that height, then down;
* `Straight` (Algorithm 8's other strategy): three straight segments, up the normal,
  across, down the normal, raised until the middle one misses the object;
* `AxisAligned`: the path of Algorithm 7's flows, up, along ``u``, along ``v``, down.

The durations of the pieces follow `PathParams`: lifts and landings take
``lift_time``, moves go at ``finger_speed`` (at least ``dt``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from fingerplan._validation import Curve, FloatArray, as_positive, nearest_angle
from fingerplan.errors import InvalidInputError, PathError, PlanningError
from fingerplan.manipulation.trajectory import Phase, PhaseKind, curve_points, fitted_segment, segment
from fingerplan.model.surfaces import Surface

__all__ = [
    "RELOCATIONS",
    "AxisAligned",
    "ConstantDistance",
    "FingerPath",
    "PathParams",
    "PathPiece",
    "Straight",
    "check_finger_path",
    "finger_phases",
    "free_clearance",
]


@dataclass(frozen=True)
class PathParams:
    """The numbers a relocation path is built from.

    Attributes:
        lift_height: Height of a lifted fingertip above the surface [m].
        lift_time: Duration of a lift or a landing (a moving-off flow) [s].
        finger_speed: Speed of a free fingertip across the surface [m/s].
        dt: Shortest duration of a piece [s] (the sample spacing).
    """

    lift_height: float = 0.05
    lift_time: float = 0.25
    finger_speed: float = 0.5
    dt: float = 0.02

    def __post_init__(self) -> None:
        for name in ("lift_height", "lift_time", "finger_speed", "dt"):
            as_positive(name, getattr(self, name))

    def scaled(self, length_scale: float) -> PathParams:
        """The same path for a hand ``length_scale`` times the thesis hand's size (height and speed scaled)."""
        s = as_positive("length_scale", length_scale)
        return PathParams(self.lift_height * s, self.lift_time, self.finger_speed * s, self.dt)


class PathPiece(NamedTuple):
    """One piece of a free fingertip's path.

    Attributes:
        kind: Lift, move, land or relocate (a [`PhaseKind`][fingerplan.manipulation.trajectory.PhaseKind]).
        duration: Its duration [s].
        path: ``s -> point`` [m] in the object frame, ``s`` in [0, 1].
    """

    kind: PhaseKind
    duration: float
    path: Curve


#: A relocation path: ``(surface, a_uv, b_uv, params) -> [PathPiece or (kind, duration, path), ...]``.
FingerPath = Callable[[Surface, FloatArray, FloatArray, PathParams], Sequence[Any]]


def _ends(a_uv: Any, b_uv: Any) -> tuple[FloatArray, FloatArray]:
    """Fitted ``(u, v, 0)`` of both contacts, ``b``'s ``v`` within pi of ``a``'s (no turn the long way round)."""
    a = np.array([float(a_uv[0]), float(a_uv[1]), 0.0])
    b = np.array([float(b_uv[0]), nearest_angle(float(b_uv[1]), a[1]), 0.0])
    return a, b


def _fitted_length(surface: Surface, a: FloatArray, b: FloatArray, pieces: int = 20) -> float:
    """Length [m] of the curve whose fitted coordinates run linearly from ``a`` to ``b``."""
    pts = curve_points(fitted_segment(surface, a, b), np.linspace(0.0, 1.0, pieces + 1))
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _lifted(surface: Surface, waypoints: Sequence[FloatArray], params: PathParams) -> list[PathPiece]:
    """Lift along the normal, move through fitted ``waypoints`` (at lift height), land: linear in ``(u, v, z)``."""
    first, last = waypoints[0] * [1, 1, 0], waypoints[-1] * [1, 1, 0]
    out = [PathPiece(PhaseKind.LIFT, params.lift_time, fitted_segment(surface, first, waypoints[0]))]
    for p0, p1 in itertools.pairwise(waypoints):
        length = _fitted_length(surface, p0, p1)
        if length > 0.0 or len(waypoints) == 2:
            move = max(length / params.finger_speed, params.dt)
            out.append(PathPiece(PhaseKind.MOVE, move, fitted_segment(surface, p0, p1)))
    out.append(PathPiece(PhaseKind.LAND, params.lift_time, fitted_segment(surface, waypoints[-1], last)))
    return out


@dataclass(frozen=True)
class ConstantDistance:
    """Up the normal, then ``(u, v)`` linearly at constant height, then down (object frame)."""

    name: str = "constant"

    def __call__(self, surface: Surface, a_uv: Any, b_uv: Any, params: PathParams) -> list[PathPiece]:
        """The three pieces (see the class documentation)."""
        a, b = _ends(a_uv, b_uv)
        up = np.array([0.0, 0.0, params.lift_height])
        return _lifted(surface, [a + up, b + up], params)


@dataclass(frozen=True)
class AxisAligned:
    """Algorithm 7's path: up the normal, along ``u``, along ``v`` at constant height, down."""

    name: str = "axis-aligned"

    def __call__(self, surface: Surface, a_uv: Any, b_uv: Any, params: PathParams) -> list[PathPiece]:
        """The pieces (see the class documentation); a move of zero length is left out."""
        a, b = _ends(a_uv, b_uv)
        up = np.array([0.0, 0.0, params.lift_height])
        return _lifted(surface, [a + up, np.array([b[0], a[1], params.lift_height]), b + up], params)


@dataclass(frozen=True)
class Straight:
    """Three straight segments: up the normal, across, down the normal (object frame).

    The height starts at ``lift_height`` and grows by 30% (at most 30 times) until the
    middle segment stays at least half of ``lift_height`` from the surface.
    """

    name: str = "straight"

    def __call__(self, surface: Surface, a_uv: Any, b_uv: Any, params: PathParams) -> list[PathPiece]:
        """The three pieces (see the class documentation).

        Raises:
            PlanningError: no height makes the middle segment miss the object.
        """
        a, na = surface.point(*a_uv), surface.normal(*a_uv)
        b, nb = surface.point(*b_uv), surface.normal(*b_uv)
        h = params.lift_height
        for _ in range(30):
            pa, pb = a + h * na, b + h * nb
            line = curve_points(segment(pa, pb), np.linspace(0.0, 1.0, 41))
            clear = float(np.min(surface.points_to_fitted(line)[:, 2]))
            if clear >= 0.5 * params.lift_height:
                break
            h *= 1.3
        else:
            raise PlanningError("no height makes the straight relocation miss the object")
        across = float(np.linalg.norm(pb - pa)) / params.finger_speed
        t_lift = params.lift_time * h / params.lift_height
        return [
            PathPiece(PhaseKind.LIFT, t_lift, segment(a, pa)),
            PathPiece(PhaseKind.RELOCATE, max(across, params.dt), segment(pa, pb)),
            PathPiece(PhaseKind.LAND, t_lift, segment(pb, b)),
        ]


#: The relocation strategies by name (the command line's ``--relocation``).
RELOCATIONS: dict[str, FingerPath] = {"constant": ConstantDistance(), "straight": Straight()}


def free_clearance(params: PathParams) -> float:
    """Smallest admissible distance [m] of a free fingertip from the object between lift-off and landing."""
    return 0.02 * params.lift_height


def _pieces(raw: Sequence[Any], finger: int, sub: int) -> list[PathPiece]:
    """The pieces of a path as `PathPiece` (a user's tuples checked and converted)."""
    if not raw:
        raise PathError(finger, sub, "the path has no pieces")
    out = []
    for j, piece in enumerate(raw):
        try:
            kind, duration, fn = piece
            out.append(PathPiece(PhaseKind.of(kind), float(duration), fn))
        except (TypeError, ValueError, InvalidInputError) as exc:
            raise PathError(finger, sub, f"piece {j + 1} must be (kind, duration, s -> point): {exc}") from exc
    return out


def check_finger_path(
    pieces: Sequence[PathPiece],
    a: FloatArray,
    b: FloatArray,
    surface: Surface,
    finger: int,
    sub: int,
    clearance: float,
) -> None:
    """A relocation path must start at ``a``, end at ``b``, be continuous and stay ``clearance`` above the surface.

    Raises:
        PathError: names the finger, the subsegment and the piece.
    """
    ends = [np.asarray(pieces[0].path(0.0)), *(np.asarray(p.path(1.0)) for p in pieces)]
    starts = [np.asarray(p.path(0.0)) for p in pieces]
    if np.linalg.norm(ends[0] - a) > 1e-9 or np.linalg.norm(ends[-1] - b) > 1e-9:
        raise PathError(finger, sub, f"the path must run from {a.tolist()} to {b.tolist()}")
    for j in range(1, len(pieces)):
        if np.linalg.norm(starts[j] - ends[j]) > 1e-9:
            raise PathError(finger, sub, f"piece {j + 1} does not start where piece {j} ends")
    grids = []
    for j, piece in enumerate(pieces):
        if not np.isfinite(piece.duration) or piece.duration <= 0.0:
            raise PathError(finger, sub, f"piece {j + 1} ({piece.kind}) has duration {piece.duration!r}")
        grids.append(np.linspace(0.0, 1.0, 21)[(1 if j == 0 else 0) : (-1 if j == len(pieces) - 1 else None)])
    # Every piece's points projected at once (one batched Newton), then checked piece by piece.
    heights = surface.points_to_fitted(np.concatenate([curve_points(p.path, g) for p, g in zip(pieces, grids)]))[:, 2]
    for j, (piece, z) in enumerate(zip(pieces, np.split(heights, np.cumsum([len(g) for g in grids])[:-1]))):
        if np.min(z) < clearance:
            k = int(np.argmin(z))
            where = f"comes within {z[k]:.3g} m of the object at s = {grids[j][k]:.3g}"
            raise PathError(finger, sub, f"piece {j + 1} ({piece.kind}) {where}")


def finger_phases(
    finger: int,
    a_uv: Any,
    b_uv: Any,
    surface: Surface,
    params: PathParams,
    sub: int,
    stratum: str,
    path: FingerPath,
    duration: float | None = None,
) -> list[Phase]:
    """The phases of one relocation of ``finger`` from ``a_uv`` to ``b_uv`` along ``path``, in ``stratum``.

    ``duration`` [s], if given, rescales the pieces so that the relocation lasts that long
    (their own durations give each piece's share).

    Raises:
        PathError: the path misses its ends, jumps, or comes too near the object.
    """
    pieces = _pieces(path(surface, np.asarray(a_uv, dtype=float), np.asarray(b_uv, dtype=float), params), finger, sub)
    a = surface.fitted_to_point([a_uv[0], a_uv[1], 0.0])
    b = surface.fitted_to_point([b_uv[0], b_uv[1], 0.0])
    check_finger_path(pieces, a, b, surface, finger, sub, free_clearance(params))
    scale = 1.0 if duration is None else as_positive("duration", duration) / sum(p.duration for p in pieces)
    return [
        Phase(
            piece.kind,
            stratum,
            piece.duration * scale,
            (f"p{finger}",),
            sub,
            finger=finger,
            path=piece.path,
            touching_start=j == 0,
            touching_end=j == len(pieces) - 1,
        )
        for j, piece in enumerate(pieces)
    ]
