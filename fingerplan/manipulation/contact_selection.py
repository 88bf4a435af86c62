r"""Contact selection: one contact per finger that the hand can hold the object with.

The thesis takes the contacts where the lines $x = \pm y$ of the palm plane meet
the object. That rule fails once the object has turned far (about 58 degrees about
(1, 1, 1) for the shipped hand: finger 3's last link meets the egg). `select_contacts()`
searches a grid of surface points instead and takes, for each finger, the one nearest to
its preferred point (the thesis contact's direction at radius 1, level with the object's
centre) that

* lies in the finger's quadrant, at least ``quadrant_margin`` from its borders (a hand
  whose fingers own no quadrants prefers the point nearest each fingertip with the joints
  in the middle of their limits instead);
* stays ``pole_margin`` away from the chart's poles;
* is reached by the elbow-down inverse kinematics with every joint ``joint_margin``
  inside its limits and the Jacobian's smallest singular value at least ``sigma_min``;
* leaves the finger's links at least ``clearance`` from the object (coal; the distal
  link's capsule ends inside the fingertip sphere, so near a contact it keeps about the
  sphere's radius less the capsule's);
* can still be held at the ``lookahead`` poses (the next subsegment) with the joints half
  the margin inside their limits, and lifted off at the last;
* is reached from the finger's ``previous`` contact with the joints inside their limits
  and the links clear, along the relocation path that the planner will run
  ([`fingerplan.manipulation.relocation`][fingerplan.manipulation.relocation]: lift-off, the lifted path, landing).

Each finger's candidates are at least ``spread`` apart (so that a second choice is a
real alternative), gathered lazily: ``candidates`` first, then twice and four times as
many only if no combination of those holds.

It keeps the ``candidates`` best contacts of each finger and takes the combination of
smallest summed rank in which every three-finger subset (the grasps during relocations)
holds the object as the set-up's stability spec asks (weight, disturbance, force and joint
torque bounds: [`grasp_check()`][fingerplan.manipulation.holding.grasp_check]) and no two fingers
collide. Contact rules
([`fingerplan.manipulation.contact_rules`][fingerplan.manipulation.contact_rules]) call it with the
planner's own lift height and relocation path.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import (
    GraspUnreachableError,
    JointLimitError,
    PlanningError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.holding import grasp_holds, stable_relocation_order
from fingerplan.manipulation.relocation import ConstantDistance, FingerPath, PathParams
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.trajectory import curve_points
from fingerplan.model.contacts import pose_from
from fingerplan.model.grasp import Grasp
from fingerplan.model.stability import StabilitySpec
from fingerplan.model.surfaces import Surface

__all__ = [
    "SCALED_KNOBS",
    "regrasp_contacts",
    "select_contacts",
]

#: The knobs that are lengths, with the thesis hand's values [m]: left at None, they are
#: these times the set-up's length scale.
#: The largest joint change [rad] between neighbouring checked points of a relocation path.
MAX_BRANCH_STEP = 0.5

SCALED_KNOBS = {"quadrant_margin": 0.15, "clearance": 0.005, "sigma_min": 0.1, "spread": 0.1}


@lru_cache(maxsize=8)
def _grid(surface: Surface, pole_margin: float, n_u: int, n_v: int) -> tuple[FloatArray, FloatArray]:
    us = np.linspace(-(np.pi / 2 - pole_margin), np.pi / 2 - pole_margin, n_u)
    vs = np.linspace(-np.pi, np.pi, n_v, endpoint=False)
    uv = np.array([(u, v) for u in us for v in vs])
    return uv, surface.fitted_to_points(np.column_stack([uv, np.zeros(len(uv))]))


def _reach_clear(
    setup: ManipulationSetup,
    finger: int,
    point: FloatArray,
    pose: pin.SE3,
    q_init: FloatArray | None,
    joint_margin: float,
    clearance: float,
) -> FloatArray | None:
    """The joints that put the fingertip at ``point`` with ``joint_margin`` and link ``clearance``, or None."""
    hand = setup.hand
    try:
        ik = hand.inverse_kinematics(finger, point, q_init=q_init, check_limits=True)
    except (UnreachableError, SingularConfigurationError, JointLimitError):
        return None
    f = hand.fingers[finger - 1]
    if min(np.min(ik.q - f.lower), np.min(f.upper - ik.q)) < joint_margin:
        return None
    if setup.link_clearance(hand.set_finger_q(hand.neutral(), finger, ik.q), pose, finger)[1] < clearance:
        return None
    return ik.q


def _holds_later(
    setup: ManipulationSetup,
    finger: int,
    uv: FloatArray,
    q_contact: FloatArray,
    pose: pin.SE3,
    later: list[pin.SE3],
    lift_height: float,
    clearance: float,
    joint_margin: float,
) -> bool:
    """The finger lands on the contact from above now, holds it at the later poses and lifts off at the last.

    At each of these the joints must stay ``joint_margin`` inside their limits and the
    links ``clearance`` away from the object.
    """
    surf = setup.obj.surface
    c, n = surf.point(*uv), surf.normal(*uv)
    targets = [(pose, c + lift_height * n)]
    for j, later_pose in enumerate(later):
        targets.append((later_pose, c))
        if j == len(later) - 1:
            targets.append((later_pose, c + lift_height * n))
    qi: FloatArray | None = q_contact
    for target_pose, point in targets:
        qi = _reach_clear(setup, finger, target_pose.act(point), target_pose, qi, joint_margin, clearance)
        if qi is None:
            return False
    return True


def _relocation_reachable(
    setup: ManipulationSetup,
    finger: int,
    old: FloatArray,
    new: FloatArray,
    poses: Sequence[pin.SE3],
    relocation: FingerPath,
    params: PathParams,
    joint_margin: float,
    clearance: float,
    samples: int = 12,
) -> bool:
    """Can the fingertip relocate from ``old`` to ``new`` (fitted ``(u, v)``) at each of the object ``poses``?

    Checked at ``samples`` points of every piece of the ``relocation`` path (the one the
    planner will run), with the joints ``joint_margin`` inside their limits, the finger's
    links ``clearance`` away from the object and no joint changing by more than
    `MAX_BRANCH_STEP` between neighbouring points (a jump to another IK branch).
    """
    try:
        pieces = relocation(
            setup.obj.surface, np.asarray(old, dtype=float)[:2], np.asarray(new, dtype=float)[:2], params
        )
    except PlanningError:  # e.g. no straight path clears the object
        return False
    grid = np.linspace(0.0, 1.0, samples)
    points = np.concatenate([curve_points(piece[2], grid) for piece in pieces])
    return all(
        _follows(setup, finger, points @ pose.rotation.T + pose.translation, pose, joint_margin, clearance)
        for pose in poses
    )


def _follows(
    setup: ManipulationSetup, finger: int, points: FloatArray, pose: pin.SE3, joint_margin: float, clearance: float
) -> bool:
    """Can the fingertip follow ``points`` (palm frame) at the object ``pose``, as `_reach_clear()` asks at each?

    The joints must follow the points continuously: a jump of more than `MAX_BRANCH_STEP`
    between neighbours is another IK branch, which the transform would refuse. The IK of all
    points after the first is solved at once from the first's joints where the batched
    kinematics cover the hand and its result is continuous (then it is the continuation);
    otherwise point by point, each from the previous one's joints.
    """
    hand = setup.hand
    qi = _reach_clear(setup, finger, points[0], pose, None, joint_margin, clearance)
    if qi is None:
        return False
    at_once = hand.inverse_kinematics_many(finger, points[1:], qi)
    if at_once is not None:
        q, ok, _ = at_once
        if ok.all() and float(np.max(np.abs(np.diff(np.vstack([qi, q]), axis=0)), initial=0.0)) <= MAX_BRANCH_STEP:
            f = hand.fingers[finger - 1]
            if float(np.min(np.minimum(q - f.lower, f.upper - q), initial=np.inf)) < joint_margin:
                return False
            full, cols = hand.neutral(), list(f.q_indices)
            for qk in q:
                full[cols] = qk
                if setup.link_clearance(full, pose, finger)[1] < clearance:
                    return False
            return True
    for point in points[1:]:
        previous = qi
        qi = _reach_clear(setup, finger, point, pose, qi, joint_margin, clearance)
        if qi is None or np.max(np.abs(qi - previous)) > MAX_BRANCH_STEP:
            return False
    return True


def select_contacts(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    subsegment: int = 0,
    quadrant_margin: float | None = None,
    clearance: float | None = None,
    joint_margin: float = 0.15,
    sigma_min: float | None = None,
    pole_margin: float = 0.35,
    stability: StabilitySpec | None = None,
    grid: tuple[int, int] = (25, 72),
    max_tries: int = 400,
    candidates: int = 5,
    lookahead: Sequence[tuple[Any, Any]] = (),
    previous: Any | None = None,
    orders: Sequence[Sequence[int]] | None = None,
    spread: float | None = None,
    relocation_poses: Sequence[tuple[Any, Any]] = (),
    relocation: FingerPath | None = None,
    params: PathParams | None = None,
    min_shift: float = 0.0,
) -> Grasp:
    """Choose a contact per finger at the object pose (see the module documentation).

    The knobs that are lengths (``quadrant_margin``, ``clearance``, ``sigma_min``,
    ``spread``) left at None are `SCALED_KNOBS` times the set-up's length scale.

    ``lookahead`` lists later object poses (e.g. the next subsegment end) at which the
    contact must still be held, with the fingertip lifted ``params.lift_height`` off it at
    the last one (where the finger will relocate): a contact is admitted only if the
    finger reaches all of these within its joint limits with its links clear. With
    ``previous`` (the fitted contacts the fingers hold now), a combination is taken only
    if some order of relocating the fingers to it (of ``orders``, default any) keeps every
    grasp stable, and each finger's ``relocation`` path (default ``params``: the thesis
    hand's scaled to this hand, [`scaled()`][fingerplan.manipulation.relocation.PathParams.scaled]; default
    [`ConstantDistance`][fingerplan.manipulation.relocation.ConstantDistance]) from its previous
    contact is checked at this pose and at ``relocation_poses`` (e.g. the subsegment's
    start, where Algorithm 9 may relocate). With ``min_shift`` [m] (and ``previous``), each
    finger's new contact is at least that far from its previous one: regrasp targets
    (`regrasp_contacts()`).

    Raises:
        GraspUnreachableError: a finger has no admissible contact (it is named), or no
            three-finger subset can hold the weight.
    """
    hand, obj = setup.hand, setup.obj
    surf = obj.surface
    scale = setup.length_scale
    quadrant_margin = SCALED_KNOBS["quadrant_margin"] * scale if quadrant_margin is None else quadrant_margin
    clearance = SCALED_KNOBS["clearance"] * scale if clearance is None else clearance
    sigma_min = SCALED_KNOBS["sigma_min"] * scale if sigma_min is None else sigma_min
    spread = SCALED_KNOBS["spread"] * scale if spread is None else spread
    path = relocation if relocation is not None else ConstantDistance()
    params = params if params is not None else PathParams().scaled(setup.length_scale)
    pose = pose_from(rotation, position)
    uv, pts_obj = _grid(surf, pole_margin, grid[0], grid[1])
    later = [pin.SE3(np.asarray(r, dtype=float), np.asarray(p, dtype=float)) for r, p in lookahead]
    moving = [pose] + [pin.SE3(np.asarray(r, dtype=float), np.asarray(p, dtype=float)) for r, p in relocation_poses]
    pts = pts_obj @ pose.rotation.T + pose.translation
    neutral_tips = hand.fingertip_positions(hand.neutral())

    def admissible(f: Any) -> Iterator[tuple[int, FloatArray]]:
        """The finger's admissible contacts, nearest to its preferred point first."""
        if f.quadrant is not None:  # the thesis hand: its quadrant, the diagonal direction preferred
            qx, qy = f.quadrant
            inside = (pts[:, 0] * qx > quadrant_margin) & (pts[:, 1] * qy > quadrant_margin)
            preferred = np.array([qx, qy, 0.0]) / np.sqrt(2.0) + pose.translation
        else:  # any hand: nearest the fingertip with its joints in the middle of their limits
            inside = np.ones(len(pts), dtype=bool)
            preferred = neutral_tips[f.index - 1]
        if min_shift > 0.0 and previous is not None:
            old = pose.act(surf.point(*np.asarray(previous, dtype=float)[f.index - 1, :2]))
            inside &= np.linalg.norm(pts - old, axis=1) >= min_shift
        dist = np.where(inside, np.linalg.norm(pts - preferred, axis=1), np.inf)
        taken: list[FloatArray] = []
        for k in np.argsort(dist)[:max_tries]:
            if not np.isfinite(dist[k]):
                return
            if any(np.linalg.norm(pts[k] - c) < spread for c in taken):
                continue
            try:
                ik = hand.inverse_kinematics(f.index, pts[k], check_limits=False)
            except (UnreachableError, SingularConfigurationError):
                continue
            if np.any(ik.q < f.lower + joint_margin) or np.any(ik.q > f.upper - joint_margin):
                continue
            if ik.sigma_min < sigma_min:
                continue
            own = setup.link_clearance(hand.set_finger_q(hand.neutral(), f.index, ik.q), pose, f.index)[1]
            if (
                own >= clearance
                and _holds_later(
                    setup, f.index, uv[k], ik.q, pose, later, params.lift_height, 0.5 * clearance, 0.5 * joint_margin
                )
                and (
                    previous is None
                    or _relocation_reachable(
                        setup,
                        f.index,
                        np.asarray(previous)[f.index - 1],
                        uv[k],
                        moving,
                        path,
                        params,
                        0.5 * joint_margin,
                        0.5 * clearance,
                    )
                )
            ):
                taken.append(pts[k])
                yield int(k), ik.q

    options = [_Candidates(admissible(f)) for f in hand.fingers]
    for f, found in zip(hand.fingers, options):
        if found.get(0) is None:
            raise GraspUnreachableError(
                f.index, subsegment, "no contact in its quadrant that it reaches with its links clear of the object"
            )
    reason = ""
    holds: dict[tuple[int, ...], bool] = {}
    # The candidates are gathered lazily: the combinations of the first ``candidates`` a
    # finger first, then of twice and four times as many only if none of those holds (then
    # only the new combinations); a finger's candidates are drawn only as deep as the
    # combinations tried reach.
    tried = 0
    for count in (candidates, 2 * candidates, 4 * candidates):
        chosen = _best_combination(
            setup, pose, uv, options, count, tried, holds, subsegment, stability, previous, orders
        )
        if isinstance(chosen, tuple):
            return Grasp(*chosen)
        reason, tried = chosen or reason, count
    raise GraspUnreachableError(
        None, subsegment, f"no stable grasp among the candidate contacts ({reason or 'no candidate contacts'})"
    )


class _Candidates:
    """A finger's admissible candidates ``(grid index, joints)``, drawn from its source only as deep as asked."""

    def __init__(self, source: Iterator[tuple[int, FloatArray]]) -> None:
        self._source = source
        self.found: list[tuple[int, FloatArray]] = []

    def get(self, rank: int) -> tuple[int, FloatArray] | None:
        """The candidate of this rank (0: the preferred one), or None if the finger has fewer."""
        while len(self.found) <= rank:
            nxt = next(self._source, None)
            if nxt is None:
                return None
            self.found.append(nxt)
        return self.found[rank]


def _best_combination(
    setup: ManipulationSetup,
    pose: pin.SE3,
    uv: FloatArray,
    options: list[_Candidates],
    count: int,
    tried: int,
    holds: dict[tuple[int, ...], bool],
    subsegment: int,
    stability: StabilitySpec | None,
    previous: Any | None,
    orders: Sequence[Sequence[int]] | None,
) -> tuple[FloatArray, FloatArray, FloatArray] | str:
    """The combination of candidates of smallest summed rank that holds: ``(points, fitted, q)``, or why none does.

    The reason is empty when every combination was tried before.

    Combinations of the first ``count`` candidates a finger, whose ranks are not all below
    ``tried`` (those were tried before); ``holds`` remembers which three-contact grasps
    (grid indices) hold the weight.
    """
    hand, model = setup.hand, setup.model
    spec = setup.stability if stability is None else setup.resolve_stability(stability)
    # Combinations in order of their summed preference rank: the first that holds wins.
    combos = sorted(itertools.product(range(count), repeat=len(options)), key=lambda r: (sum(r), r))
    reason = ""  # no combination that was not tried before
    for ranks in combos:
        if max(ranks) < tried:
            continue
        picks = []
        for found, r in zip(options, ranks):
            pick = found.get(r)
            if pick is None:  # the finger has fewer candidates
                break
            picks.append(pick)
        if len(picks) < len(options):
            continue
        ks = [k for k, _ in picks]
        q = hand.neutral()
        for f, (_, qf) in zip(hand.fingers, picks):
            q = hand.set_finger_q(q, f.index, qf)
        weak = None
        for subset in itertools.combinations(range(hand.num_fingers), hand.num_fingers - 1):
            idx = list(subset)
            key = tuple(ks[i] for i in idx)
            if key not in holds:
                # A candidate's joints are its own IK solution, so the key fixes the torques too.
                fitted = np.column_stack([uv[list(key)], np.zeros(len(key))])
                holds[key] = grasp_holds(setup, pose.rotation, pose.translation, fitted, spec, q, [i + 1 for i in idx])
            if not holds[key]:
                weak = tuple(i + 1 for i in idx)
                break
        if weak is not None:
            reason = (
                f"fingers {weak} cannot hold the object with the stated force bound and disturbance "
                "(StabilitySpec: mu, max_force, disturbance_force, disturbance_torque)"
            )
            continue
        if min(model.link_distances(q, pose)[1].values(), default=np.inf) <= 0.0:
            reason = "the fingers collide"
            continue
        if previous is not None:
            try:
                stable_relocation_order(
                    setup, pose.rotation, pose.translation, previous, uv[ks], subsegment, spec, orders
                )
            except GraspUnreachableError:
                reason = "no relocation order from the current contacts keeps a stable grasp"
                continue
        fitted = np.column_stack([uv[ks], np.zeros(hand.num_fingers)])
        return np.array([setup.obj.fitted_to_point(c, pose) for c in fitted]), fitted, q
    return reason


def regrasp_contacts(
    setup: ManipulationSetup, rotation: Any, position: Any, current: Any, shift: float | None = None, **options: Any
) -> Grasp:
    """New contacts for a regrasp of the object held at a pose: each finger ``shift`` [m] or more from its current one.

    ``current`` is the fitted ``(u, v)`` (or ``(u, v, z)``) the fingers hold, ``(F, 2)``;
    ``shift`` defaults to 0.15 m times the set-up's length scale. The contacts are chosen as
    `select_contacts()` chooses them, with every finger's relocation path from its
    current contact checked and an order of relocating them that keeps every grasp
    stable; pass the result's ``fitted[:, :2]`` to
    [`regrasp_task()`][fingerplan.manipulation.tasks.regrasp_task]. ``options`` go to
    `select_contacts()`.

    Raises:
        GraspUnreachableError: no such contacts (the finger is named).
    """
    shift = 0.15 * setup.length_scale if shift is None else as_positive("shift", shift)
    current = np.asarray(current, dtype=float)
    previous = np.column_stack([current[:, :2], np.zeros(len(current))])
    return select_contacts(setup, rotation, position, previous=previous, min_shift=shift, **options)
