r"""Contact selection: one contact per finger that the hand can hold the object with.

The thesis takes the contacts where the lines $x = \pm y$ of the palm plane meet
the object. That rule fails once the object has turned far (about 58 degrees about
(1, 1, 1) for the shipped hand: finger 3's last link meets the egg). `SelectedContacts`
searches a grid of surface points instead and takes, for each finger, the one nearest to
its preferred point (the thesis contact's direction at radius 1, level with the object's
centre) that keeps the set-up's limits ([`Limits`][fingerplan.manipulation.limits.Limits])
held to the rule's stricter bounds:

* lies in the finger's quadrant, at least ``quadrant_margin`` from its borders (a hand
  whose fingers own no quadrants prefers the point nearest each fingertip with the joints
  in the middle of their limits instead, the Allegro's; or, when all those fingertips are
  inside the object, a hand closing around it there, the point level with the object's
  centre in the direction of the finger's base, seen from above the palm);
* stays ``pole_margin`` away from the chart's poles;
* is reached by the elbow-down inverse kinematics with every joint ``joint_margin``
  inside its limits and the Jacobian's smallest singular value at least ``sigma_min``;
* leaves the finger's links at least ``clearance`` from the object and the palm (coal; near
  a contact the distal capsule, ending inside the fingertip sphere, keeps about the radii's difference);
* can still be held at the ``lookahead`` poses (the next subsegment) with the joints half
  the margin inside their limits and the links half the clearance away, and lifted off at
  the last;
* is reached from the finger's ``previous`` contact with the joints and links so, along the
  relocation path the planner will run ([`relocation`][fingerplan.manipulation.relocation]).

Each finger's candidates are at least ``spread`` apart (so that a second choice is a
real alternative), gathered lazily: ``candidates`` first, then twice and four times as
many only if no combination of those holds. It takes the combination of smallest summed
rank in which no two fingers collide (checked first, once per pair of candidates:
`PairClearance`), every three-finger subset (the grasps during relocations) holds the
object as the stability spec asks
([`grasp_holds()`][fingerplan.manipulation.holding.grasp_holds]), and, from contacts held
now, some order of relocating the fingers one at a time keeps every grasp stable and each
relocating finger's path clear of the others where they are meanwhile: at their new
contacts if they relocated before it, at their old ones if not (the stricter clearance
where it lands, half of it on its way;
[`stable_relocation_order()`][fingerplan.manipulation.holding.stable_relocation_order]).
The grasp carries that check (`Grasp.relocations_clear`), so that the planner's own choice
of the order keeps it too.

Those candidates lie near the preferred points. Where no combination of them will do,
relocating every finger or keeping contacts, the wide search (``wide``) runs in the same
order on candidates from each finger's whole grid, thinned to points half the object's
radius apart, nearest first (a point checked before keeps its verdict): grasps whose
fingers oppose each other across the object, where the preferred points lie side by side.
The LEAP hand's ball at mu 0.5 has no grasp near its preferred points that holds with any
finger lifted (fingers 1-3 collide or slip without the thumb); the wide search finds one.
It runs last because its grasps are less alike from one subsegment to the next: run
before the search that keeps contacts, it took the LEAP's turn about y through grasps that
verify but drop the ball in MuJoCo.

`regrasp_contacts()` moves every finger where a grasp lets it, else keeps one finger's
contact (the one the others cannot hold the object without): the Allegro's thumb at mu 0.5.

Where the planner lets fingers keep their contacts (`GraspRequest.may_stay`: Algorithms 8
and 9) and no such grasp relocates every finger, the search runs again with each finger's
held contact as its first candidate, taken if the finger can go on holding it at the later
poses (`FingerReach.keeps()`). Only the fingers that relocate then need a grasp that holds
without them (`Grasp.staying` lists the others); at the start, one three-finger grasp may
fail, and the finger it leaves out must keep its contact until another grasp holds without it.
After a grasp that kept a contact, the next search keeps contacts first (`GraspRequest.stays_first`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fingerplan._validation import FloatArray, as_positive
from fingerplan.errors import GraspUnreachableError, InvalidInputError, PlanningError
from fingerplan.manipulation._candidates import Candidates, PairClearance, PreferredPoints, Rejections, candidate_grid
from fingerplan.manipulation._combinations import Combinations
from fingerplan.manipulation._reach import MAX_BRANCH_STEP, REACH
from fingerplan.manipulation.explain import ADMISSIBLE, COMBINATION_FAILURES, friction_hint, no_grasp
from fingerplan.manipulation.grasp_request import ContactRule, GraspRequest
from fingerplan.manipulation.holding import why_not_held
from fingerplan.manipulation.relocation import PathParams
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.tasks import check_keep
from fingerplan.model._ik_batch import inverse_kinematics_each
from fingerplan.model.contacts import pose_from
from fingerplan.model.grasp import Grasp
from fingerplan.model.ik import IKResult

__all__ = ["MAX_BRANCH_STEP", "SCALED_KNOBS", "SelectedContacts", "regrasp_contacts", "select_contacts"]

#: The knobs that are lengths, with the thesis hand's values [m]: left at None, they are
#: these times the set-up's length scale.
SCALED_KNOBS = {"quadrant_margin": 0.15, "clearance": 0.005, "sigma_min": 0.1, "spread": 0.1}


@dataclass(frozen=True)
class SelectedContacts:
    """Contact selection (see the module documentation), with its knobs.

    The knobs left at None are lengths whose defaults scale with the hand (`SCALED_KNOBS`
    times the set-up's length scale): ``quadrant_margin`` 0.15 m, ``clearance`` 0.005 m,
    ``sigma_min`` 0.1 m, ``spread`` 0.1 m.

    Attributes:
        quadrant_margin: Contacts lie at least this far [m] inside the finger's quadrant.
        clearance: Smallest link-object (and link-palm) distance [m] at the contact.
        joint_margin: Joints at least this far [rad] inside their limits.
        sigma_min: Smallest singular value [m] of the finger Jacobian at the contact.
        pole_margin: Contacts at least this far [rad] from the chart's poles in ``u``.
        candidates: Candidates per finger tried first (then twice and four times as many).
        spread: Smallest distance [m] between two candidates of one finger.
        grid: Latitude and longitude counts of the grid of candidate points.
        max_tries: Grid points tried per finger (nearest to its preferred point first).
        prefer: A contact rule whose contacts are each finger's first candidate (the
            ``"auto"`` rule: the thesis rule's), taken where they keep every check above;
            None: the grid's points only.
        wide: When no combination of those candidates will do, search once more with each
            finger's candidates from its whole grid, half the object's radius apart (the
            wide search).
    """

    name: str = "selected"
    quadrant_margin: float | None = None
    clearance: float | None = None
    joint_margin: float = 0.15
    sigma_min: float | None = None
    pole_margin: float = 0.35
    candidates: int = 5
    spread: float | None = None
    grid: tuple[int, int] = (25, 72)
    max_tries: int = 400
    prefer: ContactRule | None = None
    wide: bool = True

    def __post_init__(self) -> None:
        for knob in ("quadrant_margin", "clearance", "joint_margin", "sigma_min", "pole_margin", "spread"):
            value = getattr(self, knob)
            if value is None and knob in SCALED_KNOBS:
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"SelectedContacts.{knob} must be a finite number >= 0, got {value!r}", value)
        for knob in ("candidates", "max_tries"):
            value = getattr(self, knob)
            if not isinstance(value, int) or value < 1:
                raise InvalidInputError(f"SelectedContacts.{knob} must be an integer >= 1, got {value!r}", value)
        if len(self.grid) != 2 or any(not isinstance(n, int) or n < 2 for n in self.grid):
            raise InvalidInputError(f"SelectedContacts.grid must be two integers >= 2, got {self.grid!r}", self.grid)
        if self.prefer is not None and (not isinstance(self.prefer, ContactRule) or self.prefer.name == self.name):
            raise InvalidInputError(
                f"SelectedContacts.prefer must be another contact rule (e.g. ThesisContacts()), got {self.prefer!r}",
                self.prefer,
            )

    def knob(self, name: str, length_scale: float) -> float:
        """A knob's value [m or rad] for a hand of ``length_scale`` (scaled defaults filled in)."""
        value = getattr(self, name)
        return SCALED_KNOBS[name] * length_scale if value is None else float(value)

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """The selected grasp for the request (see the module documentation).

        With ``may_stay``, a grasp relocating every finger is searched, then one with each
        finger's held contact its first candidate (`_Search` with ``stays``), in the other
        order with ``stays_first``. Only if neither finds one, the wide search (``wide``) runs
        in the same order. If none is found, the error says why for both modes near the
        preferred points (the record of candidates, ``explain()``, is that of the search
        relocating all).
        """
        if not request.may_stay:  # one mode: near the preferred points, then wide
            return _Search(setup, request, self).select_staged()
        modes = (True, False) if request.stays_first else (False, True)
        searches: dict[bool, _Search] = {}
        failed: dict[bool, GraspUnreachableError] = {}
        for wide in (False, True) if self.wide else (False,):  # the wide search only where no mode finds one
            for stays in modes:
                if stays not in searches:  # built when first asked (the second mode only if the first fails)
                    searches[stays] = _Search(setup, request, self, stays=stays)
                search = searches[stays]
                try:
                    return search.select_wide() if wide else search.select()
                except GraspUnreachableError as exc:
                    failed.setdefault(stays, exc)  # the error that says why: the search near the preferred points
        first, kept = failed[False], failed[True]
        finger = first.finger if first.finger is not None else kept.finger  # the one to blame, if either names one
        why = f"{first.reason}; nor with fingers keeping their contacts: {kept.reason}"
        both = GraspUnreachableError(finger, first.subsegment, why)
        both.explain = first.explain
        raise both from None


class _Search(Combinations):
    """One selection: the request, the rule's bounds on the set-up's limits and the candidate grid."""

    def __init__(
        self,
        setup: ManipulationSetup,
        request: GraspRequest,
        rule: SelectedContacts,
        min_shift: float = 0.0,
        stays: bool = False,
        keep: tuple[int, ...] = (),
    ) -> None:
        self.setup, self.request, self.rule, self.min_shift = setup, request, rule, float(min_shift)
        #: Fingers may keep their contacts (the held one each finger's first candidate), and
        #: a grasp at the start may have one three-finger subset that does not hold.
        self.stays = stays
        #: Fingers whose only candidate is the contact they hold (a regrasp's kept fingers).
        self.keep = keep
        scale = setup.length_scale
        limits = request.limits_of(setup)
        clearance, margin = rule.knob("clearance", scale), rule.joint_margin
        #: At the contact: the rule's margins over the set-up's limits.
        self.strict = limits.stricter(
            joint_position=margin,
            singularity=rule.knob("sigma_min", scale),
            link_object=clearance,
            link_link=clearance,
            quadrant=rule.knob("quadrant_margin", scale),
            pole=rule.pole_margin,
        )
        #: Along the way (later poses, relocation paths): half those margins.
        self.along = limits.stricter(
            joint_position=0.5 * margin, link_object=0.5 * clearance, link_link=0.5 * clearance
        )
        self.limits = limits
        self.pose = pose_from(request.rotation, request.position)
        self.params: PathParams = request.params_of(setup)
        self.later = [pose_from(r, p) for r, p in request.lookahead]
        self.moving = [self.pose] + [pose_from(r, p) for r, p in request.relocation_poses]
        self.previous = None if request.previous is None else np.asarray(request.previous, dtype=float)
        self.uv, pts_obj = candidate_grid(setup.obj, rule.pole_margin, *rule.grid)
        self.points = pts_obj @ self.pose.rotation.T + self.pose.translation
        self.rejected = {f.index: Rejections() for f in setup.hand.fingers}
        #: (finger, grid index) -> the joints it takes the point with, or None (rejected): each point checked once.
        self.verdicts: dict[tuple[int, int], FloatArray | None] = {}
        #: Which three-finger grasps (fingers and grid indices) hold the weight: each decided once.
        self.holds: dict[tuple[int, ...], bool] = {}
        # The first three-finger grasp that did not hold (its grid indices, joints, fingers).
        self.weakest: tuple[tuple[int, ...], FloatArray, list[int], tuple[int, ...]] | None = None
        #: Finger -> index of its preferred rule's contact (appended to the grid's points).
        self.first: dict[int, int] = {}
        if rule.prefer is not None:
            self._append_preferred(rule.prefer)
        #: Finger -> index of the contact it holds now (appended to the grid's points), with ``stays``.
        self.kept: dict[int, int] = {}
        if (stays or keep) and self.previous is not None:
            self._append_held(self.previous, keep)
        self.failed_combinations = dict.fromkeys(COMBINATION_FAILURES, 0)  # by why (for explain_selection())
        self.pairs = PairClearance.beside_held(setup, self.pose, request, self.limits, (self.strict, self.along))
        self.prefer_at = PreferredPoints(setup, self.pose)

    def _append_preferred(self, prefer: ContactRule) -> None:
        """The ``prefer`` rule's contacts at the request, appended to the candidates (none if it has no grasp)."""
        try:
            grasp = prefer.grasp(self.setup, self.request)
        except GraspUnreachableError:
            return
        n = len(self.uv)
        self.uv = np.vstack([self.uv, grasp.fitted[:, :2]])
        self.points = np.vstack([self.points, grasp.points])
        self.first = {f.index: n + c for c, f in enumerate(self.setup.hand.fingers)}

    def _append_held(self, previous: FloatArray, only: tuple[int, ...] = ()) -> None:
        """The contacts held now (``previous``), appended to the candidates (kept by the fingers ``only``, if given)."""
        held = np.column_stack([previous[:, :2], np.zeros(len(previous))])
        n = len(self.uv)
        self.uv = np.vstack([self.uv, held[:, :2]])
        self.points = np.vstack([self.points, [self.setup.obj.fitted_to_point(c, self.pose) for c in held]])
        self.kept = {f.index: n + c for c, f in enumerate(self.setup.hand.fingers) if not only or f.index in only}

    def preferred(self, finger: int) -> tuple[np.ndarray, FloatArray]:
        """Which grid points the finger may take, and the point it prefers."""
        f = self.setup.hand.finger(finger)
        inside = self.strict.quadrant.admits(finger, self.points)
        preferred = self.prefer_at(f)
        if self.min_shift > 0.0 and self.previous is not None:
            old = self.pose.act(self.setup.surface.point(*self.previous[finger - 1, :2]))
            inside &= np.linalg.norm(self.points - old, axis=1) >= self.min_shift
        return inside, preferred

    def admissible(self, finger: int, wide: bool = False) -> Iterator[tuple[int, FloatArray]]:
        """The finger's admissible contacts ``(grid index, joints)``, nearest to its preferred point first.

        ``wide``: from the whole grid, at least `wide_spread()` apart (the wide search).
        """
        inside, preferred = self.preferred(finger)
        pts = self.points
        dist = np.where(inside, np.linalg.norm(pts - preferred, axis=1), np.inf)
        for other, k in self.first.items():  # another finger's preferred contact is not this one's
            dist[k] = -1.0 if other == finger else np.inf
        dist[list(self.kept.values())] = np.inf  # held contacts come first, or not at all
        if finger in self.kept and (kept := self.keeps(finger)) is not None:
            yield kept
        if finger in self.keep:
            return
        spread = self.wide_spread() if wide else self.rule.knob("spread", self.setup.length_scale)
        taken: list[FloatArray] = []
        tries = len(dist) if wide else self.rule.max_tries
        order = [int(k) for k in np.argsort(dist)[:tries] if np.isfinite(dist[k])]
        if wide:  # a coarse grid: each point tried is that far from the ones tried before
            order = _thinned(order, pts, spread)
        solved: dict[int, IKResult | PlanningError] = {}
        for n, k in enumerate(order):
            if any(np.linalg.norm(pts[k] - c) < spread for c in taken):
                continue
            if (finger, k) not in self.verdicts:
                if k not in solved:  # the next candidates' IK at once, more each time (most are asked for)
                    ahead = order[n : n + min(8 << len(solved) // 8, 64)]
                    chunk = [j for j in ahead if (finger, j) not in self.verdicts]
                    solved.update(zip(chunk, inverse_kinematics_each(self.setup.hand, finger, pts[chunk])))
                self.verdicts[finger, k] = self._verdict(finger, k, solved[k])
            if (q := self.verdicts[finger, k]) is not None:
                taken.append(pts[k])
                yield k, q

    def _verdict(self, finger: int, k: int, ik: IKResult | PlanningError) -> FloatArray | None:
        """Grid point ``k``'s joints if the finger may take it (its IK ``ik``), else None (the rejection recorded)."""
        why = self.rejected[finger]
        if not isinstance(ik, IKResult):
            why.add("out of reach", k)
            return None
        found = self.strict.check(
            self._state(finger, ik.q, self.pose), (finger,), ("joint_position", "singularity", *REACH[1:])
        )
        if found:
            why.add(found[0].kind.replace("_", "-") + " limit", k)
        elif not self.holds_later(finger, k, ik.q):
            why.add("not held at the next poses", k)
        elif not self.relocation_reachable(finger, k):
            why.add("relocation path blocked", k)
        else:
            why.tried.append((k, ADMISSIBLE))
            return ik.q
        return None

    def wide_spread(self) -> float:
        """The wide search's spacing of a finger's candidates [m]: half the object's radius."""
        return 0.5 * self.setup.object_radius

    # -- the combination ------------------------------------------------------------------
    def select(self, wide: bool = False) -> Grasp:
        """The grasp (see the module documentation); ``wide``: by the wide search (run after the other failed).

        Raises:
            GraspUnreachableError: a finger has no admissible contact (it is named, with what
                its candidates failed), or no three-finger subset can hold the weight.
        """
        hand = self.setup.hand
        options = [Candidates(self.admissible(f.index, wide)) for f in hand.fingers]
        for f, found in zip(hand.fingers, options):
            if found.get(0) is None:
                where = "in its quadrant " if f.quadrant is not None else ""
                raise no_grasp(
                    self,
                    f.index,
                    f"no contact {where}that it reaches keeping the limits (grid points rejected: "
                    f"{self.rejected[f.index]})",
                )
        if not wide:
            self.options = options
        reason = ""
        # The candidates are gathered lazily: the combinations of the first ``candidates`` a
        # finger first, then of twice and four times as many only if none of those holds (then
        # only the new combinations); a finger's candidates are drawn only as deep as the
        # combinations tried reach. The wide search takes them four times as many at once.
        tried, first = 0, self.rule.candidates
        for count in (4 * first,) if wide else (first, 2 * first, 4 * first):
            chosen = self._best_combination(options, count, tried, self.holds)
            if isinstance(chosen, Grasp):
                return chosen
            reason, tried = chosen or reason, count
        if self.weakest is not None:  # the lowest-ranked combination that did not hold: why not
            key, q, fingers, ks = self.weakest
            fitted = np.column_stack([self.uv[list(key)], np.zeros(len(key))])
            reason += f"; the first one tried: {why_not_held(self.setup, self.pose, fitted, q, fingers, False)}"
            reason += friction_hint(self, ks, q)
        raise no_grasp(
            self, None, f"no stable grasp among the candidate contacts ({reason or 'no candidate contacts'})"
        )

    def select_wide(self) -> Grasp:
        """`select()` by the wide search, after the other failed: if it fails too, the record is the other's again.

        The error raised then is the wide search's; the one that says why is the other's,
        whose ``explain()`` reads this search's record of candidates, restored here.
        """
        record = ({f: replace(r, counts=dict(r.counts), tried=list(r.tried)) for f, r in self.rejected.items()},
                  dict(self.failed_combinations), self.weakest)  # fmt: skip
        try:
            return self.select(wide=True)
        except GraspUnreachableError:
            self.rejected, self.failed_combinations, self.weakest = record
            raise

    def select_staged(self) -> Grasp:
        """`select()`, and where it finds none the wide search (if the rule's ``wide``); the first error if neither."""
        try:
            return self.select()
        except GraspUnreachableError as exc:
            first = exc
        if self.rule.wide:
            try:
                return self.select_wide()
            except GraspUnreachableError:
                pass
        raise first


def _thinned(order: list[int], points: FloatArray, spread: float) -> list[int]:
    """The points of ``order`` at least ``spread`` from every earlier one kept, in that order."""
    kept: list[int] = []
    for k in order:
        if not kept or np.min(np.linalg.norm(points[kept] - points[k], axis=1)) >= spread:
            kept.append(k)
    return kept


def select_contacts(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    subsegment: int = 0,
    rule: SelectedContacts | None = None,
    request: GraspRequest | None = None,
) -> Grasp:
    """Choose a contact per finger at the object pose with contact selection (see the module documentation).

    ``rule`` holds the knobs (default `SelectedContacts()`); ``request`` the rest of what a
    planner asks (the later poses, the contacts held now, the relocation path, the limits;
    default: a grasp on its own, checked against the set-up's
    [`state_limits()`][fingerplan.manipulation.setup.ManipulationSetup.state_limits]); its pose
    and subsegment are replaced by ``rotation``, ``position`` and ``subsegment``.

    Raises:
        GraspUnreachableError: a finger has no admissible contact (it is named), or no
            three-finger subset can hold the weight.
    """
    pose = pose_from(rotation, position)
    base = request if request is not None else GraspRequest(rotation=pose.rotation, position=pose.translation)
    asked = replace(base, rotation=pose.rotation, position=pose.translation, subsegment=subsegment)
    return _Search(setup, asked, rule or SelectedContacts()).select_staged()


def regrasp_contacts(
    setup: ManipulationSetup,
    rotation: Any,
    position: Any,
    current: Any,
    shift: float | None = None,
    rule: SelectedContacts | None = None,
    keep: Sequence[int] | None = None,
) -> Grasp:
    """New contacts for a regrasp of the object held at a pose: each finger ``shift`` [m] or more from its current one.

    ``current`` is the fitted ``(u, v)`` (or ``(u, v, z)``) the fingers hold, ``(F, 2)``;
    ``shift`` defaults to 0.15 m times the set-up's length scale. The contacts are chosen as
    `select_contacts()` chooses them (``rule``'s knobs), with every finger's relocation path
    from its current contact checked and an order of relocating them that keeps every grasp
    stable; pass the result's ``fitted[:, :2]`` and ``staying`` to
    [`regrasp_task()`][fingerplan.manipulation.tasks.regrasp_task].

    ``keep`` names the fingers that keep their contacts (the others move). By default every
    finger moves if some grasp lets it; if none does (a finger the others cannot hold the
    object without, or one with no new contact), one finger keeps its contact: the one the
    error names, else the one the first grasp that failed to hold left out, then each other
    in turn. The grasp's ``staying`` says which.

    Raises:
        GraspUnreachableError: no such contacts (the finger is named).
        DomainError: ``keep`` is not distinct fingers of the hand, or names every finger.
    """
    shift = 0.15 * setup.length_scale if shift is None else as_positive("shift", shift)
    held = np.asarray(current, dtype=float)
    previous = np.column_stack([held[:, :2], np.zeros(len(held))])
    pose = pose_from(rotation, position)
    request = GraspRequest(rotation=pose.rotation, position=pose.translation, previous=previous)
    fingers, rule = [f.index for f in setup.hand.fingers], rule or SelectedContacts()
    if keep is not None:
        return _Search(setup, request, rule, shift, keep=check_keep(keep, len(fingers))).select_staged()
    search = _Search(setup, request, rule, min_shift=shift)
    try:
        return search.select_staged()
    except GraspUnreachableError as exc:
        first = exc
    # First the finger the error names (no new contact for it), then the one the first grasp
    # that failed to hold left out, then each other.
    named = [first.finger] if first.finger is not None else []
    left_out = [f for f in fingers if search.weakest is not None and f not in search.weakest[2]]
    for f in dict.fromkeys(named + left_out + fingers):
        try:
            return _Search(setup, request, rule, shift, keep=(f,)).select_staged()
        except GraspUnreachableError:
            continue
    both = GraspUnreachableError(
        first.finger, first.subsegment, f"{first.reason}; nor with any one finger keeping its contact"
    )
    both.explain = first.explain
    raise both from None
