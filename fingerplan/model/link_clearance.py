r"""How fast a finger's links approach everything else: coal distances and their joint gradients.

The fitted-to-joint transform spends a redundant finger's spare motion (the joints its
fingertip target leaves free) on keeping its links clear. For that it needs, at a
configuration $q$, the signed distance $d$ of each pair of the finger's link against the
object, the palm or another finger's link, and its gradient in the joints. coal gives the
nearest points $p_1$, $p_2$ and the normal $n$ from the first shape to the second; with
the points carried by the bodies,

$$\frac{\partial d}{\partial q} = n^T \left(J_2(p_2) - J_1(p_1)\right),$$

where $J_i(p)$ is the Jacobian of the point $p$ fixed to shape $i$'s joint (Pinocchio's
joint Jacobian moved to the point: $J_v - [p - o]_\times J_\omega$, in the palm frame).
The object and the palm do not move with the joints. The object's distance is less 1.5 x
the mesh's inset, as in
[`ContactModel.link_distances()`][fingerplan.model.contacts.ContactModel.link_distances].
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.model.contacts import ContactModel

__all__ = ["LinkClearance"]


class LinkClearance:
    """The distances of one finger's links to the object (at ``pose``), the palm and the other fingers.

    Args:
        model: The hand and the object.
        pose: The object's pose in the palm frame.
    """

    def __init__(self, model: ContactModel, pose: pin.SE3) -> None:
        self.model, self.pose = model, pose
        self._object = model.geom_model.getGeometryId("object")
        self._inset = 1.5 * model.obj.mesh_inset

    def __call__(self, finger: int, q: Any, within: float = np.inf) -> tuple[FloatArray, FloatArray]:
        """The pairs of ``finger``'s links nearer than ``within`` [m]: distances ``(m,)``, gradients ``(m, nq)``."""
        m = self.model
        hand, gm, gd = m.hand, m.geom_model, m.geom_data
        qv = hand.check_q(q)
        gm.geometryObjects[self._object].placement = self.pose
        pin.computeJointJacobians(hand.model, hand.data, qv)
        pin.updateGeometryPlacements(hand.model, hand.data, gm, gd)
        dist, grads = [], []
        for k, is_object in m.moving_pairs[finger]:
            pin.computeDistance(gm, gd, k)
            res = gd.distanceResults[k]
            d = float(res.min_distance) - (self._inset if is_object else 0.0)
            if d >= within:
                continue
            pair = gm.collisionPairs[k]
            n = np.asarray(res.normal, dtype=float)
            rate = np.zeros(hand.nq)
            for geom, point, sign in (
                (pair.first, res.getNearestPoint1(), -1.0),
                (pair.second, res.getNearestPoint2(), 1.0),
            ):
                joint = gm.geometryObjects[geom].parentJoint
                if joint == 0:
                    continue  # the palm or the object: still
                jac = pin.getJointJacobian(hand.model, hand.data, joint, pin.LOCAL_WORLD_ALIGNED)
                arm = np.asarray(point, dtype=float) - hand.data.oMi[joint].translation
                rate += sign * n @ (jac[:3] - pin.skew(arm) @ jac[3:])
            dist.append(d)
            grads.append(rate)
        return np.array(dist), np.array(grads).reshape(len(grads), hand.nq)
