"""Why contact selection found no grasp: every candidate tried, what each failed, and what to change.

When [`SelectedContacts`][fingerplan.manipulation.contact_selection.SelectedContacts] raises a
`GraspUnreachableError`, the error's ``explain()`` gives `explain_selection()`'s record
(``fingerplan plan --explain why.json`` writes it, with a figure):

* per finger: the grid points its quadrant (or the whole surface, for a hand without
  quadrants) allows, its preferred point, each point tried with its outcome (the first
  check it failed: out of reach, a joint-position, singularity, link-object or link-link
  limit, not held at the next poses, relocation path blocked; or admissible), and the
  counts by check. A finger's candidates are drawn nearest its preferred point first and
  only as far as the search needed (``admissible_drawn``); a finger with none is drawn to
  the end of its grid;
* the combinations of admissible contacts tried and why those failed (with one finger
  lifted, as during its relocation, the others cannot hold the object; fingers that
  collide; no relocation order from the current contacts);
* the best force-closure margin among the first combinations (the weakest subset of each,
  all fingers but one; 1 is needed; None where no such subset even bears the weight), with
  that combination's diagnosis: the friction it needs, or, where it holds, the links that
  collide (or that no relocation order keeps it stable);
* the lowest friction at which one of those combinations whose fingers do not collide
  holds at this pose (with any one finger lifted; later poses may need more), or None;
* one suggestion: the setting most likely to help, from the check that stopped most.
"""

from __future__ import annotations

import heapq
import itertools
from functools import partial
from typing import Any

import numpy as np

from fingerplan.errors import GraspUnreachableError
from fingerplan.manipulation.holding import friction_advice, grasp_check, subsets_friction, why_not_held
from fingerplan.manipulation.state import GraspState

__all__ = [
    "ADMISSIBLE",
    "COMBINATION_FAILURES",
    "NO_GRID_POINT",
    "explain_selection",
    "friction_hint",
    "no_grasp",
    "suggestion",
]

#: The outcome of a candidate that passed every check of its own.
ADMISSIBLE = "admissible"
#: Why a finger had no candidate at all.
NO_GRID_POINT = "no grid point allowed"
#: Why a combination of admissible contacts failed, in the order they are checked.
COMBINATION_FAILURES = (
    "with one finger lifted, the others cannot hold the object",
    "the fingers collide",
    "no relocation order keeps a stable grasp",
)
#: The setting most likely to help, by the check that stopped most candidates or combinations.
_ADVICE = {
    "out of reach": "place the object within the fingertips' reach (--position) or size it to the hand (--scale)",
    "joint-position limit": "the contacts need joints past their limits: move the object (--position)",
    "singularity limit": "the fingers would be stretched straight: move the object nearer the palm (--position)",
    "link-object limit": "the links would touch the object: place it farther from the palm (--position)",
    "link-link limit": "the fingers would touch each other: move the object (--position) or size it (--scale)",
    NO_GRID_POINT: "no contact point is allowed to the finger (its quadrant): centre the object over the palm "
    "(--position)",
    "not held at the next poses": "shorter subsegments (a smaller --step)",
    "relocation path blocked": "shorter subsegments (a smaller --step), so that fingers move less at a time",
    COMBINATION_FAILURES[0]: "more friction (--mu), a larger force bound (--max-force) or a smaller disturbance",
    COMBINATION_FAILURES[1]: "the fingers would touch each other: move the object (--position) or size it (--scale)",
    COMBINATION_FAILURES[2]: "shorter subsegments (a smaller --step)",
}


def no_grasp(selector: Any, finger: int | None, reason: str) -> GraspUnreachableError:
    """The selection's failure, its explanation attached (``error.explain()``: `explain_selection()`)."""
    exc = GraspUnreachableError(finger, selector.request.subsegment, reason)
    exc.explain = partial(explain_selection, selector)
    return exc


def friction_hint(selector: Any, ks: Any, q: Any) -> str:
    """The friction at which the combination of grid points ``ks`` (joints ``q``) would hold, as advice."""
    mu = subsets_friction(selector.setup, selector.pose, selector.uv[list(ks)], q)
    return friction_advice(mu, "it holds with any one finger lifted, at this pose,") + (
        "; later poses may need more" if mu is not None else ""
    )


def suggestion(counts: dict[str, int]) -> str:
    """The advice for the check with the largest count (ties: the first), or a general one."""
    stopped = [(n, why) for why, n in counts.items() if n > 0 and why != ADMISSIBLE]
    if not stopped:
        return "nothing stopped a candidate: see the error's message"
    why = max(stopped, key=lambda nw: nw[0])[1]
    return f"{why} stopped most: {_ADVICE.get(why, 'see the candidates')}"


def explain_selection(selector: Any, combinations: int = 24) -> dict[str, Any]:
    """The record of a contact selection that found no grasp (module documentation).

    ``selector`` is the `SelectedContacts` that raised; ``combinations`` how many of the
    lowest-ranked combinations of admissible contacts have their margins computed.
    """
    pose, hand = selector.pose, selector.setup.hand.fingers
    options = getattr(selector, "options", None)
    grid = len(selector.uv) - len(selector.first)  # the preferred rule's own points come after the grid
    fingers = []
    blocked: dict[str, int] = {}
    for i, f in enumerate(hand):
        if options is not None and not options[i].found:
            options[i].get(0)  # a finger the search never reached: drawn now, to its first admissible contact
        rej = selector.rejected[f.index]
        inside, preferred = selector.preferred(f.index)
        drawn = sum(1 for _, why in rej.tried if why == ADMISSIBLE)
        allowed = int(np.count_nonzero(inside[:grid]))
        fingers.append(
            {
                "finger": f.index,
                "has_quadrant": f.quadrant is not None,
                "grid_points_allowed": allowed,
                "preferred_point": np.asarray(preferred, dtype=float).tolist(),
                "admissible_drawn": drawn,
                "rejected": dict(rej.counts),
                "candidates": [
                    {"point": selector.points[k].tolist(), "uv": selector.uv[k].tolist(), "outcome": why}
                    for k, why in rej.tried
                ],
            }
        )
        if drawn == 0:  # this finger stopped the selection: its own checks decide the advice
            for why, n in (rej.counts or {NO_GRID_POINT: 1}).items():
                blocked[why] = blocked.get(why, 0) + n
    best = _best_margin(selector, combinations) if not blocked else None
    advice = suggestion(blocked if blocked else selector.failed_combinations)
    if best is not None:
        advice += f"; the best combination found: {best['diagnosis']}"
        if best["lowest_friction"] is not None and not blocked:
            mu = best["lowest_friction"]["mu"]
            advice += (
                f"; the lowest friction at which one of the first {combinations} combinations holds at this pose: "
                f"--mu {mu:.2f} (later poses may need more)"
            )
    record: dict[str, Any] = {
        "subsegment": int(selector.request.subsegment),
        "object_pose": {"rotation": pose.rotation.tolist(), "position": pose.translation.tolist()},
        "fingers": fingers,
        "fingers_without_contact": [f["finger"] for f in fingers if f["admissible_drawn"] == 0],
        "combinations_tried": sum(selector.failed_combinations.values()),
        "combinations_failed": dict(selector.failed_combinations),
        "best_combination": best,
        "suggestion": advice,
    }
    return record


def _best_margin(selector: Any, combinations: int) -> dict[str, Any] | None:
    """Of the lowest-ranked combinations of admissible contacts, the one whose weakest subset holds best."""
    options = getattr(selector, "options", None)
    if not options:
        return None
    setup, pose, hand = selector.setup, selector.pose, selector.setup.hand
    found = [len(o.found) for o in options]
    if min(found) == 0:
        return None
    ranks = heapq.nsmallest(combinations, itertools.product(*(range(n) for n in found)), key=lambda r: (sum(r), r))
    best: dict[str, Any] | None = None
    lowest: tuple[float, list[int]] | None = None
    n = hand.num_fingers
    for combo in ranks:
        picks = [options[i].found[r] for i, r in enumerate(combo)]
        ks = [k for k, _ in picks]
        q = hand.neutral()
        for f, (_, qf) in zip(hand.fingers, picks):
            q = hand.set_finger_q(q, f.index, qf)
        state = GraspState(pose.rotation, pose.translation, np.column_stack([selector.uv[ks], np.zeros(n)]), q)
        collide = selector.limits.check(state, kinds=("link_link",))
        mu = None if collide else subsets_friction(setup, pose, selector.uv[ks], q)  # more friction cannot part links
        if mu is not None and (lowest is None or mu < lowest[0]):
            lowest = (mu, ks)
        weakest = None
        for subset in itertools.combinations(range(n), n - 1):
            fitted = np.column_stack([selector.uv[[ks[i] for i in subset]], np.zeros(n - 1)])
            check = grasp_check(setup, pose, fitted, None, q, [i + 1 for i in subset])
            if weakest is None or check.margin < weakest[0]:
                weakest = (float(check.margin), subset, fitted)
        if weakest is not None and (best is None or weakest[0] > best["margin"]):
            margin, subset, fitted = weakest
            best = {
                "margin": margin,
                "contacts_uv": selector.uv[ks].tolist(),
                "weakest_subset": [i + 1 for i in subset],
                "_q": q,
                "_fitted": fitted,
                "_ks": ks,
                "_collide": collide,
            }
    if best is not None:
        best["lowest_friction"] = (
            None if lowest is None else {"mu": lowest[0], "contacts_uv": selector.uv[lowest[1]].tolist()}
        )
        q, ks, collide, fitted = best.pop("_q"), best.pop("_ks"), best.pop("_collide"), best.pop("_fitted")
        if best["margin"] >= 1.0:  # it holds: what else stopped it
            best["diagnosis"] = f"it holds, but {collide[0].message if collide else COMBINATION_FAILURES[2]}"
        else:
            lacks = why_not_held(setup, pose, fitted, q, best["weakest_subset"], friction=False)
            best["diagnosis"] = f"its weakest subset: {lacks}{friction_hint(selector, ks, q)}"
        if best["margin"] <= -0.5:  # grasp_check's sentinel: not even the weight is borne, no margin to speak of
            best["margin"] = None
    return best
