r"""Rolling contacts: the joints that roll every held fingertip sphere on the moving object without slipping.

A fingertip is a rigid sphere of radius $r$ about the tip frame's origin $p(q)$, on the
distal link (rotation $R_f(q)$). Held on the object (pose $(R, o)$) at the contact point
$c = p - r\,n$ ($n$ the object's outward normal there), it must not slip: the two
material points at $c$ move together (Montana; Murray, Li and Sastry ch. 5),

$$
(J_v + r\,[n]_\times J_\omega)\,\dot q = v_o + \omega_o \times (c - o),
$$

the normal row keeping the contact and the two tangential rows forbidding sliding; spin
about the normal is free (a point contact with friction) and reported by the verifier.
The contact point then moves on both surfaces: the fingertip rolls.

`roll()` follows a sampled object motion one sample at a time with the step of
`docs/physical_model.md`: from the contact $c_k$ at sample $k$, the tip's material point
$m_f = R_f(q_k)^T (c_k - p(q_k))$ and the object's $m_o = R_k^T (c_k - o_k)$ are carried
to sample $k+1$, and Newton finds $q_{k+1}$ with

* the tangential part (about the new normal) of $p(q) + R_f(q) m_f - (o_{k+1} + R_{k+1} m_o)$ zero:
  the material points that touched still coincide (to second order in the step);
* the fingertip centre on the fingertip-centre surface (the object offset by $r$): the
  contact is kept exactly.

The new contact is the projection of $p(q_{k+1})$; its fitted coordinates $(u, v)$ drift
as the fingertip rolls, and the planners carry them (the next relocation starts where the
contact is). With point fingertips ($r = 0$) the step keeps each fingertip fixed on the
object: the thesis' fitted model. A finger with more than three joints takes the least
joint motion with a pull toward the middle of its limits (the transform's step QP).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fingerplan._batched import cross
from fingerplan._validation import FloatArray
from fingerplan.errors import InvalidInputError, TransformError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.transform import RedundantStep
from fingerplan.model.contacts import GraspedObject
from fingerplan.model.hand import Hand

__all__ = ["ROLL_TOLERANCE", "RolledSamples", "roll"]

#: The step's residual [m]: tangential separation of the material points and height of the centre.
ROLL_TOLERANCE = 1e-13
#: Newton steps per sample at most.
_MAX_ITER = 30
#: The largest joint change [rad] of one Newton step (a step that long is heading for another branch).
MAX_JOINT_STEP = 0.35


@dataclass(frozen=True)
class RolledSamples:
    """The joints and contacts of a rolled object motion.

    Attributes:
        q: Joint angles [rad] at every sample, ``(N, nq)`` (the first: the start).
        fitted: Fitted coordinates ``(u, v, z)`` of every fingertip centre, ``(N, F, 3)``
            (``z`` 0 for the held fingers).
        residual: The largest residual [m] of the steps.
    """

    q: FloatArray
    fitted: FloatArray
    residual: float


def _tangents(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit tangents ``(F, 3)`` orthogonal to the unit normals ``n`` and to each other."""
    ref = np.where(np.abs(n[:, [2]]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    t1 = ref - np.sum(ref * n, axis=1, keepdims=True) * n
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, cross(n, t1)


class _Roller:
    """One rolling motion's state: the hand, the object, the held fingers and their step QPs."""

    def __init__(self, hand: Hand, obj: GraspedObject, held: Sequence[int], rolling: bool) -> None:
        self.hand, self.obj = hand, obj
        self.held = [int(i) for i in held]
        self.cols = [list(hand.finger(i).q_indices) for i in self.held]
        # The fixed-centre model (rolling False) keeps the centre on the object: radius 0.
        self.radius = obj.tip_radius if rolling else 0.0
        self.qps = {k: RedundantStep(hand.finger(i)) for k, i in enumerate(self.held) if len(self.cols[k]) > 3}
        self.blame = self.held[0] if self.held else 0

    def frame(self, q: FloatArray, rotation: FloatArray, position: FloatArray, seeds: FloatArray | None) -> tuple:
        """The held fingertips at ``q`` against the object at a pose: centres, rotations, Jacobians, fitted, normals."""
        tips, rots, jacs = self.hand.tip_frame_kinematics(q)
        idx = [i - 1 for i in self.held]
        local = (tips[idx] - position) @ rotation
        fitted = self.obj.surface.points_to_fitted(local, seeds, strict=False)
        if np.any(np.isnan(fitted)):
            bad = self.held[int(np.flatnonzero(np.isnan(fitted[:, 0]))[0])]
            raise TransformError(bad, 0, 0.0, "the fingertip's projection onto the object failed while rolling")
        _, _, normals = self.obj.surface.frames_many(fitted[:, :2])
        return tips[idx], rots[idx], [jacs[i] for i in idx], fitted, normals @ rotation.T

    def step(
        self,
        q: FloatArray,
        before: tuple[FloatArray, FloatArray],
        after: tuple[FloatArray, FloatArray],
        seeds: FloatArray,
    ) -> tuple[FloatArray, FloatArray, float]:
        """The joints at the next sample (the object from pose ``before`` to ``after``), its contacts, residual."""
        (r0, o0), (r1, o1) = before, after
        tips, rots, _, fitted, normals = self.frame(q, r0, o0, seeds)
        contacts = tips - self.radius * normals
        m_tip = np.einsum("fji,fj->fi", rots, contacts - tips)  # R_f^T (c - p)
        target = (contacts - o0) @ r0 @ r1.T + o1  # o1 + R1 R0^T (c - o0)
        q = q.copy()
        worst = np.inf
        for it in range(_MAX_ITER + 1):
            tips, rots, jacs, fitted, normals = self.frame(q, r1, o1, fitted[:, :2])
            arm = np.einsum("fij,fj->fi", rots, m_tip)  # R_f m_f: tip centre to the tip's material point
            gap = tips + arm - target
            t1, t2 = _tangents(normals)
            residual = np.column_stack([np.sum(t1 * gap, axis=1), np.sum(t2 * gap, axis=1), fitted[:, 2]])
            worst = float(np.max(np.abs(residual)))
            self.blame = self.held[int(np.argmax(np.max(np.abs(residual), axis=1)))]
            if worst <= ROLL_TOLERANCE or it == _MAX_ITER:
                break
            for k, (jac, cols) in enumerate(zip(jacs, self.cols)):
                # d(p + R_f m_f)/dq = J_v - [R_f m_f]x J_w; the height's gradient is n^T J_v.
                point = jac[:3] - np.cross(arm[k][:, None], jac[3:], axis=0)
                a = np.vstack([t1[k] @ point, t2[k] @ point, normals[k] @ jac[:3]])
                try:
                    step = self._solve(k, a, -residual[k], q[cols], first=it == 0)
                except np.linalg.LinAlgError:  # a singular contact Jacobian
                    self.blame = self.held[k]
                    return q, fitted, np.inf
                longest = float(np.max(np.abs(step)))
                q[cols] += step * min(1.0, MAX_JOINT_STEP / max(longest, 1e-300))
        return q, fitted, worst

    def _solve(self, k: int, a: FloatArray, r: FloatArray, qf: FloatArray, first: bool) -> FloatArray:
        """The step of held finger ``k``: exact for three joints, the step QP first for more.

        A finger with spare joints takes the step QP (least motion, a pull toward the middle
        of its limits) first, then minimum-norm Newton steps: the QP's own tolerance is not
        the step's.
        """
        if first and k in self.qps:
            f = self.hand.finger(self.held[k])
            step = self.qps[k](qf, a, r, f.lower, f.upper)
            if step is not None:
                return step
        if a.shape[1] > 3:
            return np.asarray(a.T @ np.linalg.solve(a @ a.T + 1e-18 * np.eye(3), r), dtype=float)
        return np.asarray(np.linalg.solve(a, r), dtype=float)


def roll(
    hand: Hand,
    obj: GraspedObject,
    q0: FloatArray,
    rotation: FloatArray,
    position: FloatArray,
    held: Sequence[int],
    *,
    rolling: bool = True,
    context: PlanningContext | None = None,
    subsegment: int = 0,
    times: FloatArray | None = None,
) -> RolledSamples:
    """The joints that roll the ``held`` fingers along the object's sampled motion (module documentation).

    Args:
        hand: The hand.
        obj: The object (its fingertip-centre surface and tip radius).
        q0: The joints at the first sample (the held fingertips on the surface there).
        rotation: Object orientations at the samples, ``(N, 3, 3)``.
        position: Object positions [m] at the samples, ``(N, 3)``.
        held: The fingers in contact (every other finger keeps its joints).
        rolling: False: the fixed-centre model (each fingertip centre fixed on the object,
            the thesis' fitted model read literally: a rigid sphere then slides).
        context: Checked at every 64th sample (progress, the time budget), or None.
        subsegment: The subsegment of the motion, for messages.
        times: The samples' times [s], for messages.

    Raises:
        TransformError: a step does not converge (the finger cannot follow its contact).
    """
    if not held:
        raise InvalidInputError("roll needs at least one held finger", held)
    roller = _Roller(hand, obj, held, rolling)
    n = len(rotation)
    q = np.empty((n, hand.nq))
    fitted_all = np.zeros((n, hand.num_fingers, 3))
    q[0] = q0
    idx = [i - 1 for i in roller.held]
    t = np.zeros(n) if times is None else np.asarray(times, dtype=float)
    _, _, _, fitted, _ = roller.frame(q[0], rotation[0], position[0], None)
    fitted_all[0, idx] = fitted
    worst = 0.0
    for k in range(n - 1):
        if context is not None and k % 64 == 0:
            context.check("transform", k, n)
        before, after = (rotation[k], position[k]), (rotation[k + 1], position[k + 1])
        q[k + 1], fitted, res = roller.step(q[k], before, after, fitted[:, :2])
        if not res <= 1e-9:
            reason = f"the fingertip cannot roll with the object (residual {res:.2e} m after {_MAX_ITER} Newton steps)"
            raise TransformError(roller.blame, subsegment, float(t[k + 1]), reason)
        fitted_all[k + 1, idx] = fitted
        worst = max(worst, res)
    return RolledSamples(q, fitted_all, worst)
