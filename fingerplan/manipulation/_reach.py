"""Contact selection's checks of one finger: reaching a candidate, holding it at the later poses, relocating to it.

`FingerReach` is the part of a selection (``contact_selection._Search``) that asks the
inverse kinematics and the limits of one finger at a time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import JointLimitError, PlanningError, SingularConfigurationError, UnreachableError
from fingerplan.manipulation._candidates import PairClearance, Rejections
from fingerplan.manipulation.explain import ADMISSIBLE
from fingerplan.manipulation.limits import Limits
from fingerplan.manipulation.relocation import PathParams
from fingerplan.manipulation.replay import Replay
from fingerplan.manipulation.state import GraspState
from fingerplan.manipulation.trajectory import curve_points
from fingerplan.model.contacts import pose_from

__all__ = ["MAX_BRANCH_STEP", "REACH", "FingerReach"]

#: The largest joint change [rad] between neighbouring checked points of a relocation path.
MAX_BRANCH_STEP = 0.5
#: The limits a configuration along the way must keep (its joints and its links).
REACH = ("joint_position", "link_object", "link_link")


class FingerReach:
    """One finger's checks, on the selection's set-up, request, poses, margins and candidate grid."""

    setup: Any
    request: Any
    params: PathParams
    pose: pin.SE3
    later: list[pin.SE3]
    moving: list[pin.SE3]
    previous: FloatArray | None
    uv: FloatArray
    limits: Limits
    along: Limits
    pairs: PairClearance
    kept: dict[int, int]
    rejected: dict[int, Rejections]

    def keeps(self, finger: int) -> tuple[int, FloatArray] | None:
        """The finger's held contact as its candidate ``(index, joints)``, if it can go on holding it; else None."""
        k, q = self.kept[finger], self.pairs.held_finger(finger)
        why = self.rejected[finger]
        if q is None:
            why.add("held contact out of reach", k)
            return None
        if self.limits.check(self._state(finger, q, self.pose), (finger,), REACH):
            why.add("held contact out of its limits", k)
            return None
        if not self.holds_later(finger, k, q, lands=False):
            why.add("held contact not held at the next poses", k)
            return None
        why.tried.append((k, ADMISSIBLE))
        return k, q

    def _state(self, finger: int, q_finger: FloatArray, pose: pin.SE3) -> GraspState:
        hand = self.setup.hand
        q = hand.set_finger_q(hand.neutral(), finger, q_finger)
        return GraspState(pose.rotation, pose.translation, np.zeros((hand.num_fingers, 3)), q)

    def reach_clear(
        self, finger: int, point: FloatArray, pose: pin.SE3, q_init: FloatArray | None, limits: Limits
    ) -> FloatArray | None:
        """The joints that put the fingertip at ``point`` keeping ``limits`` (joints, links), or None."""
        try:
            ik = self.setup.hand.inverse_kinematics(finger, point, q_init=q_init, check_limits=True)
        except (UnreachableError, SingularConfigurationError, JointLimitError):
            return None
        if limits.check(self._state(finger, ik.q, pose), (finger,), REACH):
            return None
        return ik.q

    def holds_later(self, finger: int, k: int, q_contact: FloatArray, lands: bool = True) -> bool:
        """The finger lands on grid point ``k`` from above, holds it at the later poses and lifts off at the last.

        Without ``lands`` (a contact it holds already), it holds it at the later poses only.
        The later poses: the request's ``lookahead``, then its ``hold_through`` for the finger.
        """
        surf = self.setup.surface
        c, n = surf.point(*self.uv[k]), surf.normal(*self.uv[k])
        targets = [(self.pose, c + self.params.lift_height * n)] if lands else []
        later = self.later + [pose_from(r, p) for r, p in self.request.hold_through.get(finger, ())]
        for j, later_pose in enumerate(later):
            targets.append((later_pose, c))
            if lands and j == len(later) - 1:
                targets.append((later_pose, c + self.params.lift_height * n))
        qi: FloatArray | None = q_contact
        for target_pose, point in targets:
            qi = self.reach_clear(finger, target_pose.act(point), target_pose, qi, self.along)
            if qi is None:
                return False
        return True

    def relocation_reachable(self, finger: int, k: int, samples: int = 12) -> bool:
        """Can the fingertip relocate from its previous contact to grid point ``k`` at every relocation pose?

        Checked at ``samples`` points of every piece of the request's relocation path,
        `follows()` at each pose; the path's joints at the request's own pose are kept for
        the relocation orders' check beside the other fingers (`PairClearance.order_blocked()`).
        """
        if self.previous is None:
            return True
        try:
            pieces = self.request.relocation(self.setup.surface, self.previous[finger - 1, :2], self.uv[k], self.params)
        except PlanningError:  # e.g. no straight path clears the object
            return False
        grid = np.linspace(0.0, 1.0, samples)
        points = np.concatenate([curve_points(piece[2], grid) for piece in pieces])
        start = self.pairs.held_finger(finger)
        for pose in self.moving:
            path = self.follows(finger, points @ pose.rotation.T + pose.translation, pose, start)
            if path is None:
                return False
            if pose is self.pose:
                self.pairs.paths[(finger, k)] = path
        return True

    def follows(
        self, finger: int, points: FloatArray, pose: pin.SE3, start: FloatArray | None = None
    ) -> FloatArray | None:
        """The finger's joints following ``points`` (palm frame) at ``pose``, continuously, keeping the limits; or None.

        The first point, the contact held now, keeps the set-up's limits (its IK started
        from ``start``, the joints holding it, where known); the others the margins along
        the way.

        A jump of more than `MAX_BRANCH_STEP` between neighbours is another IK branch,
        which the transform would refuse. The IK of all points after the first is solved at
        once from the first's joints where the batched kinematics cover the hand and its
        result is continuous (then it is the continuation); otherwise point by point.
        """
        hand = self.setup.hand
        # The first point is the contact the finger holds: it is there already, so only the
        # set-up's own limits apply (its rolling may have left less than the margins).
        qi = self.reach_clear(finger, points[0], pose, start, self.limits)
        if qi is None:
            return None
        at_once = hand.inverse_kinematics_many(finger, points[1:], qi)
        if at_once is not None:
            q, ok, _ = at_once
            if ok.all() and float(np.max(np.abs(np.diff(np.vstack([qi, q]), axis=0)), initial=0.0)) <= MAX_BRANCH_STEP:
                full = np.tile(hand.neutral(), (len(q), 1))
                full[:, list(hand.finger(finger).q_indices)] = q
                replay = Replay.of_path(self.setup.model, pose, full, (finger,))
                blocked = any(getattr(self.along, kind).check_many(replay).violations for kind in REACH)
                return None if blocked else np.vstack([qi, q])
        path = [qi]
        for point in points[1:]:
            qi = self.reach_clear(finger, point, pose, path[-1], self.along)
            if qi is None or np.max(np.abs(qi - path[-1])) > MAX_BRANCH_STEP:
                return None
            path.append(qi)
        return np.array(path)
