r"""What a user asks of the manipulation planners: an object motion, optionally final contacts.

An `ObjectTask` is a desired object path $s \mapsto (R(s), p(s))$,
$s \in [0, 1]$, plus optional final contacts (a regrasp). Build one with

* `rotation_task()`: turn about a fixed palm axis by any angle (360 degrees and more),
  the position held;
* `pose_task()`: reach a target pose (rotation along the geodesic, position along the
  straight line);
* `path_task()`: any prescribed path (two callables), checked for continuity;
* `regrasp_task()`: hold the object still and move the contacts (finger gaiting).

The planners cut the path into subsegments of at most ``max_step`` of rotation and
``max_translation`` of translation; between the subsegment ends, only the decomposed
planner (Algorithm 9) follows the prescribed path itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import Curve, FloatArray, as_finite, as_positive_int, as_rotation, as_vector
from fingerplan.errors import DomainError, InvalidInputError

__all__ = ["ObjectTask", "check_keep", "path_task", "pose_task", "regrasp_task", "rotation_task"]


def check_keep(keep: Any, num_fingers: int | None = None) -> tuple[int, ...]:
    """A regrasp's kept fingers, sorted: distinct integers 1 to ``num_fingers`` (if given), not every finger.

    Raises:
        DomainError: anything else (the value and the range in the message).
    """
    values = list(keep) if isinstance(keep, (list, tuple)) else None
    if values is None or any(not isinstance(f, (int, np.integer)) or isinstance(f, bool) for f in values):
        raise DomainError(f"keep must be a list of fingers (1-based integers), got {keep!r}", keep)
    top = "" if num_fingers is None else f" to {num_fingers}"
    if len(set(values)) != len(values) or any(f < 1 or (num_fingers is not None and f > num_fingers) for f in values):
        raise DomainError(f"keep must name distinct fingers 1{top}, got {values}", keep)
    if num_fingers is not None and len(values) >= num_fingers:
        raise DomainError(f"keep names every finger ({values}): a regrasp must move at least one", keep)
    return tuple(sorted(int(f) for f in values))


def _check_contacts(contacts: Any | None) -> FloatArray | None:
    if contacts is None:
        return None
    try:
        c = np.array(contacts, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DomainError(
            f"final contacts must be numbers (fitted u, v per finger), got {contacts!r}", contacts
        ) from exc
    if c.ndim != 2 or c.shape[1] not in (2, 3):
        raise DomainError(f"final contacts must be (F, 2) fitted (u, v) or (F, 3) (u, v, 0), got shape {c.shape}", c)
    if not np.all(np.isfinite(c)):
        raise DomainError(f"final contacts must be finite, got {c.tolist()}", c)
    if c.shape[1] == 3:
        off = np.flatnonzero(np.abs(c[:, 2]) > 0.0)
        if off.size:
            i = int(off[0])
            raise DomainError(f"final contact of finger {i + 1} is off the surface: z = {c[i, 2]!r} (must be 0)", c)
        c = c[:, :2]
    return c


@dataclass(frozen=True)
class ObjectTask:
    """A desired object path and, optionally, the contacts to end at.

    Attributes:
        rotation_path: ``s -> R`` for ``s`` in [0, 1].
        position_path: ``s -> p`` [m].
        rotation_length: Total rotation along the path [rad].
        translation_length: Total translation along the path [m].
        final_contacts: Fitted ``(u, v)`` of each finger at the end, ``(F, 2)``; None
            ends at the thesis contacts (x = +-y, z = 0).
        axis: The fixed axis of a `rotation_task()` (else None).
        angle: Its angle [rad] (else None).
        description: A readable summary.
        keep: The fingers (1-based) that keep the contacts they hold to the end, whatever
            ``final_contacts`` says for them (a regrasp of the others; `regrasp_task()`).
    """

    rotation_path: Curve
    position_path: Curve
    rotation_length: float
    translation_length: float
    final_contacts: FloatArray | None = None
    axis: FloatArray | None = None
    angle: float | None = None
    description: str = ""
    keep: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "keep", check_keep(self.keep))

    def rotation_at(self, s: float) -> FloatArray:
        """Desired orientation at path parameter ``s``."""
        return np.asarray(self.rotation_path(float(s)), dtype=float)

    def position_at(self, s: float) -> FloatArray:
        """Desired position [m] at path parameter ``s``."""
        return np.asarray(self.position_path(float(s)), dtype=float)

    @property
    def rotation0(self) -> FloatArray:
        """Start orientation."""
        return self.rotation_at(0.0)

    @property
    def position0(self) -> FloatArray:
        """Start position [m]."""
        return self.position_at(0.0)

    @property
    def goal_rotation(self) -> FloatArray:
        """Goal orientation."""
        return self.rotation_at(1.0)

    @property
    def goal_position(self) -> FloatArray:
        """Goal position [m]."""
        return self.position_at(1.0)

    def fractions(self, max_step: float, max_translation: float) -> list[float]:
        """Path parameters of the subsegment ends: equal steps within ``max_step`` [rad], ``max_translation`` [m]."""
        n = max(
            1,
            math.ceil(self.rotation_length / max_step - 1e-12),
            math.ceil(self.translation_length / max_translation - 1e-12),
        )
        return [j / n for j in range(n + 1)]

    def to_dict(self) -> dict[str, Any]:
        """Plain data for exports."""
        return {
            "description": self.description,
            "axis": None if self.axis is None else self.axis.tolist(),
            "angle": self.angle,
            "rotation0": self.rotation0.tolist(),
            "position0": self.position0.tolist(),
            "goal_rotation": self.goal_rotation.tolist(),
            "goal_position": self.goal_position.tolist(),
            "final_contacts": None if self.final_contacts is None else self.final_contacts.tolist(),
            "keep": list(self.keep),
        }


def rotation_task(
    axis: Any,
    angle: float,
    rotation0: Any | None = None,
    position: Any | None = None,
    final_contacts: Any | None = None,
) -> ObjectTask:
    """Rotate the object by ``angle`` [rad] about the palm axis ``axis`` through its fixed position.

    Raises:
        ShapeError, NonFiniteError: malformed axis, angle or position.
        DomainError: a zero axis, a zero angle, a ``rotation0`` that is no rotation, or
            final contacts off the surface.
    """
    a = as_vector("axis", axis, 3)
    norm = float(np.linalg.norm(a))
    if norm < 1e-12:
        raise DomainError(f"the rotation axis must be nonzero, got {a.tolist()}", axis)
    th = as_finite("angle", angle)
    if th == 0.0:
        raise DomainError("the rotation angle must be nonzero", angle)
    r0 = np.eye(3) if rotation0 is None else as_rotation("rotation0", rotation0)
    p = np.zeros(3) if position is None else as_vector("position", position, 3)
    unit = a / norm
    return ObjectTask(
        lambda s: np.asarray(pin.exp3(unit * th * s) @ r0, dtype=float),
        lambda s: p.copy(),
        abs(th),
        0.0,
        _check_contacts(final_contacts),
        unit,
        th,
        f"rotate {math.degrees(th):.4g} deg about {np.round(unit, 4).tolist()}",
    )


def pose_task(
    goal_rotation: Any,
    goal_position: Any | None = None,
    rotation0: Any | None = None,
    position0: Any | None = None,
    final_contacts: Any | None = None,
) -> ObjectTask:
    """Reach a target pose: the rotation along the geodesic, the position along the line.

    The rotations may be 3x3 matrices, quaternions ``(x, y, z, w)``, ``pin.Quaternion``,
    ``pin.SE3`` or scipy ``Rotation`` objects. With a ``pin.SE3`` goal and no
    ``goal_position``, its translation is the goal position.

    Raises:
        DomainError: a value that is no rotation, contacts off the surface.
        InvalidInputError: no goal position.
    """
    r1 = as_rotation("goal_rotation", goal_rotation)
    if goal_position is None:
        if not hasattr(goal_rotation, "translation"):
            raise InvalidInputError("pose_task needs a goal_position (or a pin.SE3 goal that carries one)", None)
        goal_position = goal_rotation.translation
    p1 = as_vector("goal_position", goal_position, 3)
    r0 = np.eye(3) if rotation0 is None else as_rotation("rotation0", rotation0)
    p0 = np.zeros(3) if position0 is None else as_vector("position0", position0, 3)
    rel = np.asarray(pin.log3(r1 @ r0.T), dtype=float)
    return ObjectTask(
        lambda s: np.asarray(pin.exp3(rel * s) @ r0, dtype=float),
        lambda s: p0 + s * (p1 - p0),
        float(np.linalg.norm(rel)),
        float(np.linalg.norm(p1 - p0)),
        _check_contacts(final_contacts),
        description=f"reach {np.round(p1, 4).tolist()}, turned {math.degrees(np.linalg.norm(rel)):.4g} deg",
    )


def path_task(
    rotation_path: Curve,
    position_path: Curve,
    final_contacts: Any | None = None,
    samples: int = 400,
    max_jump: float = 0.05,
) -> ObjectTask:
    """A prescribed object path, checked at ``samples`` points.

    Raises:
        DomainError: a sample that is no rotation or not finite, or a jump of more than
            ``max_jump`` [rad or m] between neighbouring samples (the path must be
            continuous for the planners to follow it).
    """
    n = as_positive_int("samples", samples, 2)
    rs, ps = [], []
    for j in range(n + 1):
        s = j / n
        rs.append(as_rotation(f"rotation_path({s:.4g})", rotation_path(s)))
        ps.append(as_vector(f"position_path({s:.4g})", position_path(s), 3))
    steps_r = [float(np.linalg.norm(pin.log3(rs[j + 1] @ rs[j].T))) for j in range(n)]
    steps_p = [float(np.linalg.norm(ps[j + 1] - ps[j])) for j in range(n)]
    for j in range(n):
        if steps_r[j] > max_jump or steps_p[j] > max_jump:
            raise DomainError(
                f"the object path jumps by {max(steps_r[j], steps_p[j]):.4g} between s = {j / n:.4g} and "
                f"{(j + 1) / n:.4g} (at most {max_jump} allowed)",
                j,
            )
    return ObjectTask(
        rotation_path,
        position_path,
        float(sum(steps_r)),
        float(sum(steps_p)),
        _check_contacts(final_contacts),
        description="prescribed path",
    )


def regrasp_task(
    final_contacts: Any, rotation: Any | None = None, position: Any | None = None, keep: Sequence[int] = ()
) -> ObjectTask:
    """Hold the object still at a pose and move the fingers to ``final_contacts`` (finger gaiting).

    The fingers ``keep`` (1-based) keep the contacts they hold instead (their rows of
    ``final_contacts`` are not used): the regrasp of a hand that cannot let go of them, e.g.
    `regrasp_contacts()`'s ``staying``. The planners that let fingers keep contacts
    (decomposed, semi-stratified) plan it; the stratified planner lifts every finger.

    Raises:
        DomainError: no final contacts, contacts off the surface, a matrix that is no
            rotation, or ``keep`` not distinct integers >= 1 (`check_keep()`; the hand's
            count is checked when it is planned).
    """
    contacts = _check_contacts(final_contacts)
    if contacts is None:
        raise DomainError("a regrasp needs final contacts", final_contacts)
    kept = check_keep(keep)
    r = np.eye(3) if rotation is None else as_rotation("rotation", rotation)
    p = np.zeros(3) if position is None else as_vector("position", position, 3)
    return ObjectTask(
        lambda s: r.copy(), lambda s: p.copy(), 0.0, 0.0, contacts, description="regrasp",
        keep=kept,
    )  # fmt: skip
