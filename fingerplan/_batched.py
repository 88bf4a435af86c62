"""Small linear algebra over stacks of 3-vectors and 3 x 3 matrices, in closed form.

numpy's ``cross``, ``linalg.solve`` and ``linalg.eigvalsh`` pay an overhead per matrix
that dominates when the matrices are 3 x 3 and there are thousands of them (a joint
trajectory's finger Jacobians); these formulas act on whole arrays at once.
"""

from __future__ import annotations

import numpy as np

from fingerplan._validation import FloatArray

__all__ = ["cross", "dot", "quaternions", "smallest_singular_values", "solve3"]


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross products over the last axis (numpy's ``cross`` is slow for small arrays)."""
    if a.ndim == 1:  # one vector: scalar arithmetic is the fastest
        return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot products over the last axis, kept as an axis of length 1 (a scalar for two vectors)."""
    return a @ b if a.ndim == 1 else (a * b).sum(axis=-1, keepdims=True)


def solve3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``x`` with ``a x = b`` for stacks of 3 x 3 matrices ``(..., 3, 3)`` and right-hand sides ``(..., 3)``.

    The adjugate: the inverse's rows are the cross products of ``a``'s columns over its
    determinant. A singular matrix gives infinite or NaN entries (no exception): callers
    test ``np.isfinite``.
    """
    c0, c1, c2 = a[..., 0], a[..., 1], a[..., 2]
    rows = cross(np.stack([c1, c2, c0]), np.stack([c2, c0, c1]))  # c1 x c2, c2 x c0, c0 x c1
    det = np.einsum("...i,...i->...", c0, rows[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.einsum("k...i,...i->...k", rows, b) / det[..., None]


def smallest_singular_values(jac: FloatArray) -> FloatArray:
    """The smallest singular value of each of ``(N, 3, n)`` matrices (``n >= 3``).

    The root of the least eigenvalue of ``A = J J^T``: the trigonometric solution of its
    characteristic cubic, then one step of ``l3 = det A / (l1 l2)``, ``l1 l2 = c2 - l3 (c1 - l3)``
    (``c1``, ``c2`` the sums of A's eigenvalues and of their pairwise products), which makes a
    small eigenvalue as exact as ``det A``. Where two eigenvalues (nearly) meet, the cubic's
    solution loses digits: those matrices go to LAPACK's SVD (as do fewer than 48 matrices,
    for which it is the faster). Agrees with the SVD to
    ``1e-12`` of the largest singular value (the tests measure it, down to ``sigma = 1e-8 |J|``).
    """
    if len(jac) < 48:  # a few: LAPACK's SVD is the faster
        return np.asarray(np.linalg.svd(jac, compute_uv=False)[:, -1], dtype=float)
    r0, r1, r2 = jac[:, 0], jac[:, 1], jac[:, 2]
    a00, a11, a22 = (np.einsum("ni,ni->n", r, r) for r in (r0, r1, r2))
    a01, a02, a12 = (np.einsum("ni,ni->n", r, s) for r, s in ((r0, r1), (r0, r2), (r1, r2)))
    c1 = a00 + a11 + a22
    c2 = a00 * a11 + a00 * a22 + a11 * a22 - a01**2 - a02**2 - a12**2
    if jac.shape[2] == 3:
        c3 = np.einsum("ni,ni->n", r0, cross(r1, r2)) ** 2  # det A = det(J)^2, to J's own precision
    else:
        c3 = a00 * (a11 * a22 - a12**2) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02)
    mean = c1 / 3.0
    d0, d1, d2 = a00 - mean, a11 - mean, a22 - mean
    p = np.sqrt((d0**2 + d1**2 + d2**2 + 2.0 * (a01**2 + a02**2 + a12**2)) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        # det((A - mean I) / p) / 2 = cos(3 phi)
        r = (d0 * (d1 * d2 - a12**2) - a01 * (a01 * d2 - a12 * a02) + a02 * (a01 * a12 - d1 * a02)) / (2.0 * p**3)
        least = mean + 2.0 * p * np.cos(np.arccos(np.clip(r, -1.0, 1.0)) / 3.0 + 2.0 * np.pi / 3.0)
        pair = c2 - least * (c1 - least)  # l1 l2
        out = np.sqrt(np.maximum(c3 / pair, 0.0))
    meet = ~(np.abs(r) < 1.0 - 1e-6) | ~(pair > 0.0)  # two eigenvalues meet (or all, p = 0)
    if meet.any():
        out[meet] = np.linalg.svd(jac[meet], compute_uv=False)[:, -1]
    return out


def quaternions(rot: FloatArray) -> FloatArray:
    """Unit quaternions ``(K, 4)`` as ``(x, y, z, w)`` with ``w >= 0`` of rotation matrices ``(K, 3, 3)``.

    Shepperd's method, as Pinocchio's ``Quaternion(R)``: each from the largest of the
    trace and the diagonal, so no component comes from the root of a tiny difference.
    """
    r = rot
    diag = np.stack([r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2], r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    case = np.argmax(diag, axis=1)
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    top = np.sqrt(np.maximum(1.0 + 2.0 * diag[np.arange(len(r)), case] - diag[:, 0], 0.0)) * 2.0  # 4 |largest|
    # (x, y, z, w) times 4 |largest| for each case: w, x, y or z largest.
    candidates = np.stack(
        [
            np.stack([d21, d02, d10, 0.25 * top * top], axis=1),
            np.stack([0.25 * top * top, s01, s02, d21], axis=1),
            np.stack([s01, 0.25 * top * top, s12, d02], axis=1),
            np.stack([s02, s12, 0.25 * top * top, d10], axis=1),
        ]
    )
    quat = candidates[case, np.arange(len(r))] / top[:, None]
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return np.where(quat[:, 3:] < 0.0, -quat, quat)
