"""Forward kinematics of the fingers' serial chains at many configurations at once (numpy).

Pinocchio computes one configuration a call; a joint trajectory needs the fingertips and
their Jacobians at thousands. `FingerChains` reads each finger's chain out of the
Pinocchio model (the joints from the palm to the tip frame's parent joint, their
placements and axes, the tip frame's placement) and evaluates it for ``(N, nq)``
configurations with batched numpy products: the same rigid-body formulas as Pinocchio's
``forwardKinematics`` and ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` (linear part),
agreeing with them to round-off (the tests compare them).

Chains of revolute joints with one configuration variable each (about a palm axis or any
unit axis: all a [`Hand`][fingerplan.model.hand.Hand] accepts) are covered;
`FingerChains.of_model()` returns None for any other joint (e.g. a continuous joint, with
two configuration variables), and its callers use Pinocchio one configuration at a time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fingerplan._batched import cross
from fingerplan._validation import FloatArray
from fingerplan.model._description import is_revolute

__all__ = ["FingerChains"]

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class _Joint:
    """One revolute joint of a chain: its placement in its parent, unit axis and configuration index."""

    rotation: FloatArray  # (3, 3)
    translation: FloatArray  # (3,)
    axis: FloatArray  # (3,), unit
    q_index: int
    column: int | None  # the column of its finger's Jacobian it fills (None: not one of the finger's joints)


def _revolute_axis(model: pin.Model, j: int) -> FloatArray | None:
    """The unit axis of joint ``j``, or None if it is not a one-variable revolute joint."""
    if not is_revolute(model, j):
        return None
    name = model.joints[j].shortname()
    rest = name[len("JointModelR") :]
    if rest in _AXES:
        return np.array(_AXES[rest])
    if rest == "evoluteUnaligned":
        axis = np.asarray(model.joints[j].extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    return None


def _skew(a: FloatArray) -> FloatArray:
    """Cross-product matrices ``(G, 3, 3)`` of the rows of ``a`` (K v = a x v)."""
    z = np.zeros(len(a))
    return np.stack(
        [
            np.stack([z, -a[:, 2], a[:, 1]], -1),
            np.stack([a[:, 2], z, -a[:, 0]], -1),
            np.stack([-a[:, 1], a[:, 0], z], -1),
        ],
        axis=1,
    )


class _Group:
    """Fingers whose chains have the same shape (length, Jacobian columns), stacked.

    ``depths`` holds, per depth of the chains, the fingers' joint placements (translations
    ``(G, 3, 1)``, rotations ``(G, 3, 3)`` or None where all are the identity), axes
    ``(G, 3, 1)``, the palm axis all of them turn about (0, 1, 2 for x, y, z; None
    otherwise) or else the axes' cross-product matrices, configuration indices and the
    Jacobian column.
    """

    def __init__(self, fingers: list[int], depths: list[tuple], tips: FloatArray, width: int) -> None:
        self.fingers, self.depths, self.tips, self.width = fingers, depths, tips, width

    @classmethod
    def of_chains(cls, fingers: list[int], chains: list[list[_Joint]], tips: list[FloatArray]) -> _Group:
        depths = []
        for joints in zip(*chains):  # the group's joints at one depth of their chains
            rot = np.array([j.rotation for j in joints])
            axes = np.array([j.axis for j in joints])
            palm = next((k for k in range(3) if np.array_equal(axes, np.broadcast_to(np.eye(3)[k], axes.shape))), None)
            depths.append(
                (
                    np.array([j.translation for j in joints])[:, :, None],
                    None if np.array_equal(rot, np.broadcast_to(np.eye(3), rot.shape)) else rot,
                    axes[:, :, None],
                    palm if palm is not None else _skew(axes),
                    [j.q_index for j in joints],
                    joints[0].column,
                )
            )
        return cls(fingers, depths, np.array(tips)[:, :, None], sum(j.column is not None for j in chains[0]))

    def one(self, k: int) -> _Group:
        """The group of finger ``k + 1`` alone."""
        i = self.fingers.index(k)
        cut = slice(i, i + 1)
        depths = [
            (t[cut], None if r is None else r[cut], a[cut], sk if isinstance(sk, int) else sk[cut], qi[cut], c)
            for t, r, a, sk, qi, c in self.depths
        ]
        return _Group([k], depths, self.tips[cut], self.width)

    def evaluate(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The group's fingertips ``(G, 3, N)`` and Jacobians ``(G, N, 3, width)`` at configurations ``q`` ``(N, nq)``.

        Rotations are kept as ``(G, 3N, 3)`` (N stacked 3 x 3 blocks a finger) and only ever
        multiplied by constant 3 x 3 matrices on the right: one BLAS product a finger, far
        faster than batched 3 x 3 products. A turn about a palm axis mixes two columns.
        """
        n, g = len(q), len(self.fingers)
        rot = np.tile(np.eye(3), (g, n, 1))  # written in place below: every product makes a new one
        pos = np.zeros((g, 3, n))
        moving = []
        for trans, place, axis, turn, q_index, column in self.depths:
            pos = pos + _apply(rot, trans, n)
            if place is not None:
                rot = rot @ place
            if column is not None:  # the axis (palm frame) is not moved by its own joint
                moving.append((column, pos, _apply(rot, axis, n)))
            x = q[:, q_index].T  # (G, N), each angle repeated on its block's 3 rows below
            sin, cos = np.sin(x).repeat(3, axis=1)[:, :, None], np.cos(x).repeat(3, axis=1)[:, :, None]
            if isinstance(turn, int):  # about palm axis e_k: columns i, j = k + 1, k + 2 turn
                i, j = (turn + 1) % 3, (turn + 2) % 3
                ri, rj = rot[:, :, i : i + 1].copy(), rot[:, :, j : j + 1]
                rot[:, :, i : i + 1] = cos * ri + sin * rj
                rot[:, :, j : j + 1] = cos * rj - sin * ri
            else:  # R Rod(a, x) = R + sin x (R K) + (1 - cos x) (R K K)
                rk = rot @ turn
                rot = rot + sin * rk + (1.0 - cos) * (rk @ turn)
        tip = pos + _apply(rot, self.tips, n)
        jac = np.empty((g, n, 3, self.width))
        for column, origin, axis in moving:  # a revolute joint's column: axis x (tip - joint origin)
            jac[:, :, :, column] = cross(axis.transpose(0, 2, 1), (tip - origin).transpose(0, 2, 1))
        return tip, jac


class FingerChains:
    """Every fingertip position and its linear Jacobian (palm frame) at many configurations.

    Build it with `of_model()`.
    """

    def __init__(self, groups: list[_Group], num_fingers: int) -> None:
        self._groups = groups
        self._num_fingers = num_fingers
        self._alone = {k: grp.one(k) for grp in groups for k in grp.fingers}

    @classmethod
    def of_model(cls, model: pin.Model, tip_frames: list[int], columns: list[list[int]]) -> FingerChains | None:
        """The chains to the frames ``tip_frames`` (Pinocchio frame ids), or None if a joint is not supported.

        ``columns[k]`` are finger ``k + 1``'s configuration indices: its Jacobian's columns, in that order.
        """
        shapes: dict[tuple, tuple[list[int], list[list[_Joint]], list[FloatArray]]] = {}
        for k, (fid, cols) in enumerate(zip(tip_frames, columns)):
            frame = model.frames[fid]
            joints = []
            j = frame.parentJoint
            while j > 0:
                axis = _revolute_axis(model, j)
                if axis is None:
                    return None
                placement, idx = model.jointPlacements[j], model.joints[j].idx_q
                column = cols.index(idx) if idx in cols else None
                joints.append(_Joint(np.array(placement.rotation), np.array(placement.translation), axis, idx, column))
                j = model.parents[j]
            joints.reverse()
            if sorted(jt.column for jt in joints if jt.column is not None) != list(range(len(cols))):
                return None  # a finger joint off the chain to its tip
            shape = tuple(jt.column for jt in joints)
            group = shapes.setdefault(shape, ([], [], []))
            group[0].append(k)
            group[1].append(joints)
            group[2].append(np.array(frame.placement.translation))  # the frame's orientation does not move it
        return cls([_Group.of_chains(*g) for g in shapes.values()], len(tip_frames))

    def tips_and_jacobians(self, q: FloatArray) -> tuple[FloatArray, list[FloatArray]]:
        """Fingertips ``(N, F, 3)`` and each finger's Jacobians ``(N, 3, n_k)`` at configurations ``q`` ``(N, nq)``."""
        tips = np.empty((len(q), self._num_fingers, 3))
        jacs: list[FloatArray] = [np.empty(0)] * self._num_fingers
        for grp in self._groups:
            tip, jac = grp.evaluate(q)
            for i, k in enumerate(grp.fingers):
                tips[:, k], jacs[k] = tip[i].T, jac[i]
        return tips, jacs

    def tip_and_jacobian(self, k: int, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Finger ``k + 1``'s fingertips ``(N, 3)`` and Jacobians ``(N, 3, n)`` at configurations ``q`` ``(N, nq)``."""
        tip, jac = self._alone[k].evaluate(q)
        return tip[0].T, jac[0]


def _apply(rot: FloatArray, v: FloatArray, n: int) -> FloatArray:
    """``R_i v`` for the ``N`` stacked rotations of each finger: ``(G, 3N, 3)`` times ``(G, 3, 1)`` -> ``(G, 3, N)``."""
    return (rot @ v).reshape(len(rot), n, 3).transpose(0, 2, 1)
