"""Input checks shared by the whole package (internal)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fingerplan.errors import DomainError, InvalidInputError, NonFiniteError, ShapeError

FloatArray = NDArray[np.float64]
#: A path ``s -> value`` over the path parameter ``s`` in [0, 1] (a rotation, a position, a point).
Curve = Callable[[float], Any]


def as_vector(name: str, value: Any, dim: int | None = None) -> FloatArray:
    """Return ``value`` as a finite float vector (a new array), of length ``dim`` if given."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a vector of numbers, got {value!r}", value) from exc
    if arr.ndim != 1 or (dim is not None and arr.shape[0] != dim):
        raise ShapeError(name, arr, (dim if dim is not None else -1,))
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(name, arr)
    return arr


def as_matrix(name: str, value: Any, shape: tuple[int | None, int | None]) -> FloatArray:
    """Return ``value`` as a finite float matrix of the given shape (None: any size)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a matrix of numbers, got {value!r}", value) from exc
    if arr.ndim != 2 or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ShapeError(name, arr, tuple(-1 if s is None else s for s in shape))
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(name, arr)
    return arr


def as_finite(name: str, value: Any) -> float:
    """Return ``value`` as a finite float."""
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a number, got {value!r}", value) from exc
    if not math.isfinite(out):
        raise NonFiniteError(name, value)
    return out


def as_positive(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    out = as_finite(name, value)
    if out <= 0.0:
        raise DomainError(f"{name} must be > 0, got {out!r}", value)
    return out


def as_nonnegative(name: str, value: Any) -> float:
    """Return ``value`` as a finite float >= 0."""
    out = as_finite(name, value)
    if out < 0.0:
        raise DomainError(f"{name} must be >= 0, got {out!r}", value)
    return out


def as_names(name: str, value: Any) -> tuple[str, ...]:
    """Return ``value``, a non-empty sequence of names (not one string), as a tuple of str."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or not value:
        raise InvalidInputError(f"{name} must be a non-empty list of names, got {value!r}", value)
    return tuple(str(v) for v in value)


def as_positive_int(name: str, value: Any, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum`` (bools and non-integral floats refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"{name} must be an integer >= {minimum}, got {value!r}", value)
    if int(value) < minimum:
        raise DomainError(f"{name} must be an integer >= {minimum}, got {value!r}", value)
    return int(value)


def as_rotation(name: str, value: Any, tol: float = 1e-9) -> FloatArray:
    """Return ``value`` as a 3x3 rotation matrix (orthonormal, determinant +1).

    Accepted: a 3x3 matrix, a unit quaternion as four numbers ``(x, y, z, w)`` (scalar
    last, as scipy and ``pin.Quaternion.coeffs()`` give it), a ``pin.Quaternion``, a
    ``pin.SE3`` (its rotation) or a ``scipy.spatial.transform.Rotation``.

    Raises:
        ShapeError, NonFiniteError: not a finite 3x3 matrix or four numbers.
        DomainError: not a rotation, or a quaternion that is not of unit length (the
            offending value is in the message).
    """
    if hasattr(value, "as_matrix") and callable(value.as_matrix):  # scipy Rotation
        value = value.as_matrix()
    elif hasattr(value, "rotation") and hasattr(value, "translation"):  # pin.SE3
        value = value.rotation
    elif hasattr(value, "toRotationMatrix"):  # pin.Quaternion
        value = value.toRotationMatrix()
    try:
        quaternion = np.shape(value) == (4,)
    except (TypeError, ValueError):  # ragged or odd input: as_matrix names what is wrong
        quaternion = False
    if quaternion:
        q = as_vector(name, value, 4)
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-6:
            raise DomainError(f"{name} as a quaternion (x, y, z, w) must have unit length, got |q| = {norm:.6g}", value)
        x, y, z, w = q / norm
        value = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
    m = as_matrix(name, value, (3, 3))
    if np.linalg.norm(m @ m.T - np.eye(3)) > tol or np.linalg.det(m) < 0:
        raise DomainError(f"{name} must be a rotation matrix, got {m.tolist()}", value)
    return m


def nearest_angle(angle: float, reference: float) -> float:
    """``angle`` shifted by a multiple of 2 pi to lie within pi of ``reference`` [rad]."""
    return reference + float(np.mod(angle - reference + np.pi, 2 * np.pi) - np.pi)
