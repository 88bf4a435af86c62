r"""Contact selection: one contact per finger that the hand can hold the object with.

The thesis takes the contacts where the lines :math:`x = \pm y` of the palm plane meet
the object. That rule fails once the object has turned far (about 42 degrees about
(1, 1, 1) for the shipped hand: finger 3's last link meets the egg). :func:`select_contacts`
searches a grid of surface points instead and takes, for each finger, the one nearest to
its preferred point (the thesis contact's direction at radius 1, level with the object's
centre) that

* lies in the finger's quadrant, at least ``quadrant_margin`` from its borders;
* stays ``pole_margin`` away from the chart's poles;
* is reached by the elbow-down inverse kinematics with every joint ``joint_margin``
  inside its limits and the Jacobian's smallest singular value at least ``sigma_min``;
* leaves the finger's links at least ``clearance`` from the object (coal);
* can still be held at the ``lookahead`` poses (the next subsegment) with the joints half
  the margin inside their limits, and lifted off at the last;
* is reached from the finger's ``previous`` contact with the joints inside their limits
  and the links clear: lift-off, the lifted path along the straight line in ``(u, v)``
  (Algorithms 8, 9) and along ``u`` then ``v`` (Algorithm 7), and landing.

Each finger's candidates are at least ``spread`` apart (so that a second choice is a
real alternative), gathered lazily: ``candidates`` first, then twice and four times as
many only if no combination of those holds.

It keeps the ``candidates`` best contacts of each finger and takes the combination of
smallest summed rank in which every three-finger subset (the grasps during relocations)
holds the object's weight with friction (:class:`~fingerplan.model.stability.ContactForceQP`)
and no two fingers collide.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from fingerplan._validation import FloatArray
from fingerplan.errors import GraspUnreachableError, JointLimitError, SingularConfigurationError, UnreachableError
from fingerplan.model.grasp import Grasp
from fingerplan.model.stability import StabilitySpec, shared_qp

if TYPE_CHECKING:  # pragma: no cover
    from fingerplan.manipulation.planners import ManipulationSetup

__all__ = ["grasp_holds", "relocations_hold", "select_contacts", "stable_relocation_order"]


@lru_cache(maxsize=8)
def _grid(surface: Any, pole_margin: float, n_u: int, n_v: int) -> tuple[FloatArray, FloatArray]:
    us = np.linspace(-(np.pi / 2 - pole_margin), np.pi / 2 - pole_margin, n_u)
    vs = np.linspace(-np.pi, np.pi, n_v, endpoint=False)
    uv = np.array([(u, v) for u in us for v in vs])
    return uv, np.array([surface.point(u, v) for u, v in uv])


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
    q_full = hand.set_finger_q(hand.neutral(), finger, ik.q)
    if hand.joint_limit_margin(q_full, finger) < joint_margin:
        return None
    links = setup.model.link_distances(q_full, pose)[0]
    if min(d for name, d in links.items() if name.startswith(f"f{finger}_")) < clearance:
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
    lift_height: float,
    joint_margin: float,
    clearance: float,
    samples: int = 6,
) -> bool:
    """Can the fingertip relocate from ``old`` to ``new`` (fitted ``(u, v)``) at each of the object ``poses``?

    Checked on the way up from the old contact, at ``lift_height`` along the straight line
    in ``(u, v)`` (Algorithms 8 and 9) and along ``u`` first, then ``v`` (Algorithm 7), and
    on the way down onto the new contact, with the joints ``joint_margin`` inside their
    limits and the finger's links ``clearance`` away from the object.
    """
    surf = setup.obj.surface
    a = np.array([old[0], old[1], lift_height])
    b = np.array([new[0], old[1] + float(np.mod(new[1] - old[1] + np.pi, 2 * np.pi) - np.pi), lift_height])
    a0, b0 = a * [1, 1, 0], b * [1, 1, 0]
    paths = ([a0, a, b, b0], [a0, a, np.array([b[0], a[1], b[2]]), b, b0])
    for pose in poses:
        for polyline in paths:
            qi = None
            for p0, p1 in itertools.pairwise(polyline):
                for s in np.linspace(0.0, 1.0, samples):
                    point = pose.act(surf.fitted_to_point(p0 + s * (p1 - p0)))
                    qi = _reach_clear(setup, finger, point, pose, qi, joint_margin, clearance)
                    if qi is None:
                        return False
    return True


def select_contacts(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    subsegment: int = 0,
    quadrant_margin: float = 0.15,
    clearance: float = 0.02,
    joint_margin: float = 0.15,
    sigma_min: float = 0.1,
    pole_margin: float = 0.35,
    stability: StabilitySpec | None = None,
    grid: tuple[int, int] = (25, 72),
    max_tries: int = 400,
    candidates: int = 5,
    lookahead: Sequence[tuple[Any, Any]] = (),
    lift_height: float = 0.05,
    previous: Any | None = None,
    orders: Sequence[Sequence[int]] | None = None,
    spread: float = 0.1,
    relocation_poses: Sequence[tuple[Any, Any]] = (),
) -> Grasp:
    """Choose a contact per finger at the object pose (see the module documentation).

    ``lookahead`` lists later object poses (e.g. the next subsegment end) at which the
    contact must still be held, with the fingertip lifted ``lift_height`` off it at the
    last one (where the finger will relocate): a contact is admitted only if the finger
    reaches all of these within its joint limits with its links clear. With
    ``previous`` (the fitted contacts the fingers hold now), a combination is taken only
    if some order of relocating the fingers to it (of ``orders``, default any) keeps every
    grasp stable, and each finger's lifted path from its previous contact is checked at
    this pose and at ``relocation_poses`` (e.g. the subsegment's start, where Algorithm 9
    may relocate).

    Raises:
        GraspUnreachableError: a finger has no admissible contact (it is named), or no
            three-finger subset can hold the weight.
    """
    hand, obj, model = setup.hand, setup.obj, setup.model
    surf = obj.surface
    pose = pin.SE3(np.asarray(rotation, dtype=float), np.asarray(position, dtype=float))
    uv, pts_obj = _grid(surf, pole_margin, grid[0], grid[1])
    later = [pin.SE3(np.asarray(r, dtype=float), np.asarray(p, dtype=float)) for r, p in lookahead]
    moving = [pose] + [pin.SE3(np.asarray(r, dtype=float), np.asarray(p, dtype=float)) for r, p in relocation_poses]
    pts = pts_obj @ pose.rotation.T + pose.translation

    def admissible(f: Any) -> Iterator[tuple[int, FloatArray]]:
        """The finger's admissible contacts, nearest to its preferred point first."""
        qx, qy = f.quadrant or (1, 1)
        inside = (pts[:, 0] * qx > quadrant_margin) & (pts[:, 1] * qy > quadrant_margin)
        preferred = np.array([qx, qy, 0.0]) / np.sqrt(2.0) + pose.translation
        dist = np.where(inside, np.linalg.norm(pts - preferred, axis=1), np.inf)
        taken: list[FloatArray] = []
        for k in np.argsort(dist)[:max_tries]:
            if not np.isfinite(dist[k]):
                return
            if any(np.linalg.norm(pts[k] - c) < spread for c in taken):
                continue
            seed = hand.analytic_seed(f.index, pts[k], "down")
            if seed is None:
                continue
            try:
                ik = hand.inverse_kinematics(f.index, pts[k], q_init=seed, check_limits=False)
            except (UnreachableError, SingularConfigurationError):
                continue
            if np.any(ik.q < f.lower + joint_margin) or np.any(ik.q > f.upper - joint_margin):
                continue
            if ik.sigma_min < sigma_min:
                continue
            rep = model.clearances(hand.set_finger_q(hand.neutral(), f.index, ik.q), pose)
            own = min(d for name, d in rep.link_object.items() if name.startswith(f"f{f.index}_"))
            if (
                own >= clearance
                and _holds_later(
                    setup, f.index, uv[k], ik.q, pose, later, lift_height, 0.5 * clearance, 0.5 * joint_margin
                )
                and (
                    previous is None
                    or _relocation_reachable(
                        setup,
                        f.index,
                        np.asarray(previous)[f.index - 1],
                        uv[k],
                        moving,
                        lift_height,
                        0.5 * joint_margin,
                        0.5 * clearance,
                    )
                )
            ):
                taken.append(pts[k])
                yield int(k), ik.q

    sources = [admissible(f) for f in hand.fingers]
    options: list[list[tuple[int, FloatArray]]] = [[] for _ in hand.fingers]
    reason = ""
    holds: dict[tuple[int, ...], bool] = {}
    # The candidates are gathered lazily: ``candidates`` a finger first, twice and four
    # times as many only if no combination of those holds (then only new combinations).
    tried = 0
    for count in (candidates, 2 * candidates, 4 * candidates):
        for f, src, found in zip(hand.fingers, sources, options):
            found.extend(itertools.islice(src, count - len(found)))
            if not found:
                raise GraspUnreachableError(
                    f.index, subsegment, "no contact in its quadrant that it reaches with its links clear of the object"
                )
        chosen = _best_combination(setup, pose, uv, options, tried, holds, subsegment, stability, previous, orders)
        if isinstance(chosen, tuple):
            return Grasp(*chosen)
        reason, tried = chosen, count
    raise GraspUnreachableError(0, subsegment, f"no stable grasp among the candidate contacts ({reason})")


def _best_combination(
    setup: ManipulationSetup,
    pose: pin.SE3,
    uv: FloatArray,
    options: list[list[tuple[int, FloatArray]]],
    tried: int,
    holds: dict[tuple[int, ...], bool],
    subsegment: int,
    stability: StabilitySpec | None,
    previous: Any | None,
    orders: Sequence[Sequence[int]] | None,
) -> tuple[FloatArray, FloatArray, FloatArray] | str:
    """The combination of candidates of smallest summed rank that holds: ``(points, fitted, q)``, or why none does.

    Combinations whose ranks are all below ``tried`` were tried before and are skipped;
    ``holds`` remembers which three-contact grasps (grid indices) hold the weight.
    """
    hand, model, surf = setup.hand, setup.model, setup.obj.surface
    spec = stability or StabilitySpec()
    qp = shared_qp(3, spec.mu, spec.facets)
    frame = {}
    for k in {k for opts in options for k, _ in opts}:
        c = uv[k]
        frame[k] = (
            pose.act(surf.point(*c)),
            -(pose.rotation @ surf.normal(*c)),
            pose.rotation @ surf.derivatives(*c)[0],
        )
    # Combinations in order of their summed preference rank: the first that holds wins.
    combos = sorted(itertools.product(*(range(len(o)) for o in options)), key=lambda r: (sum(r), r))
    reason = "no candidates"
    for ranks in combos:
        if max(ranks) < tried:
            continue
        ks = [options[i][r][0] for i, r in enumerate(ranks)]
        points = np.array([frame[k][0] for k in ks])
        normals = np.array([frame[k][1] for k in ks])
        tangents = np.array([frame[k][2] for k in ks])
        weak = None
        for subset in itertools.combinations(range(hand.num_fingers), 3):
            idx = list(subset)
            key = tuple(ks[i] for i in idx)
            if key not in holds:
                holds[key] = qp.solve(
                    points[idx], normals[idx], spec.weight(), center=pose.translation, tangents=tangents[idx]
                ).feasible
            if not holds[key]:
                weak = tuple(i + 1 for i in idx)
                break
        if weak is not None:
            reason = f"fingers {weak} cannot hold the object"
            continue
        q = hand.neutral()
        for f, r in zip(hand.fingers, ranks):
            q = hand.set_finger_q(q, f.index, options[f.index - 1][r][1])
        if model.clearances(q, pose).min_link_link <= 0.0:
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
        return points, fitted, q
    return reason


def grasp_holds(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    fitted: Any,
    stability: StabilitySpec | None = None,
    safety: float = 1.0,
) -> bool:
    """Do these fitted contacts ``(k, 2 or 3)`` hold the object's weight at the pose (friction cones)?

    ``safety`` < 1 checks with that fraction of the friction coefficient, for a margin.
    """
    spec = stability or StabilitySpec()
    spec = StabilitySpec(spec.mu * safety, spec.facets, spec.mass, spec.gravity)
    surf = setup.obj.surface
    pose = pin.SE3(np.asarray(rotation, dtype=float), np.asarray(position, dtype=float))
    uv = np.asarray(fitted, dtype=float)[:, :2]
    points = np.array([pose.act(surf.point(*c)) for c in uv])
    normals = np.array([-(pose.rotation @ surf.normal(*c)) for c in uv])
    tangents = np.array([pose.rotation @ surf.derivatives(*c)[0] for c in uv])
    qp = shared_qp(len(uv), spec.mu, spec.facets)
    return qp.solve(points, normals, spec.weight(), center=pose.translation, tangents=tangents).feasible


def relocations_hold(
    setup: ManipulationSetup,
    groups: Sequence[tuple[Any, Any, Sequence[int]]],
    old: Any,
    new: Any,
    stability: StabilitySpec | None = None,
) -> bool:
    """Do the grasps hold while fingers move from ``old`` to ``new`` contacts one at a time?

    ``groups`` lists ``(rotation, position, fingers)``: at each object pose the named
    fingers relocate in that order. The four-finger grasp at each pose and every
    three-finger grasp during a relocation (moved fingers at ``new``, the others at
    ``old``) must hold the weight.
    """
    nf = setup.hand.num_fingers
    state = np.asarray(old, dtype=float)[:, :2].copy()
    target = np.asarray(new, dtype=float)[:, :2]
    for rotation, position, fingers in groups:
        if not grasp_holds(setup, rotation, position, state, stability):
            return False
        for f in fingers:
            holding = [g - 1 for g in range(1, nf + 1) if g != f]
            if not grasp_holds(setup, rotation, position, state[holding], stability):
                return False
            state[f - 1] = target[f - 1]
    return True


def stable_relocation_order(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    old: Any,
    new: Any,
    subsegment: int,
    stability: StabilitySpec | None = None,
    orders: Sequence[Sequence[int]] | None = None,
) -> tuple[int, ...]:
    """The first order (1-based fingers) in which relocating one finger at a time keeps a stable grasp.

    While finger ``k`` moves, the fingers before it in the order hold at their ``new``
    contacts and the ones after it at their ``old`` contacts; those three must hold the
    object's weight (:func:`relocations_hold`). ``orders`` are tried in turn (default:
    1, 2, 3, 4 first, then every other permutation).

    Raises:
        GraspUnreachableError: no order keeps every three-finger grasp stable.
    """
    nf = setup.hand.num_fingers
    candidates = [tuple(c) for c in orders] if orders is not None else list(itertools.permutations(range(1, nf + 1)))
    for order in candidates:
        if relocations_hold(setup, [(rotation, position, order)], old, new, stability):
            return tuple(int(f) for f in order)
    raise GraspUnreachableError(
        0, subsegment, "no order of relocating the fingers one at a time keeps a stable three-finger grasp"
    )
