r"""Contact rules: where the fingers take hold of the object at the end of every subsegment.

A [`ContactRule`][fingerplan.manipulation.grasp_request.ContactRule] answers a
[`GraspRequest`][fingerplan.manipulation.grasp_request.GraspRequest] with a grasp:

* `ThesisContacts`: the thesis' rule, the points where the lines $x = \pm y$
  of the palm plane $z = 0$ meet the object, reached elbow-down, with every link
  clear of the object (`thesis_contacts()`);
* [`SelectedContacts`][fingerplan.manipulation.contact_selection.SelectedContacts]: contact
  selection, with its knobs.

`contact_rule()` turns the names users type (``"thesis"``, ``"selected"``: the command
line, sweep task files) into rules.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    PlanningError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.contact_selection import SelectedContacts, regrasp_contacts
from fingerplan.manipulation.grasp_request import ContactRule, GraspRequest
from fingerplan.manipulation.limits import Limits
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.state import GraspState
from fingerplan.model.contacts import pose_from
from fingerplan.model.grasp import Grasp, thesis_grasp

__all__ = ["AUTO_CONTACTS", "CONTACT_RULES", "ThesisContacts", "contact_rule", "regrasp_targets", "thesis_contacts"]


def thesis_contacts(
    setup: ManipulationSetup, rotation: Any, position: Any, subsegment: int = 0, limits: Limits | None = None
) -> Grasp:
    """The x = +-y, z = 0 contacts at a pose and the elbow-down joints that reach them.

    ``subsegment`` only labels the error (the subsegment whose end pose this is); the links
    must keep the link-object limit of ``limits`` (default: the set-up's,
    [`state_limits()`][fingerplan.manipulation.setup.ManipulationSetup.state_limits]).

    Raises:
        GraspUnreachableError: a finger cannot reach its contact, or one of its links
            would touch the object there (the finger is named), or the contacts do not
            exist (the palm origin is outside the object, or on a pole).
    """
    pose = pose_from(rotation, position)
    try:
        grasp = thesis_grasp(setup.hand, setup.obj, pose)
    except (UnreachableError, JointLimitError, SingularConfigurationError) as exc:
        raise GraspUnreachableError(exc.finger, subsegment, str(exc)) from exc
    except (PlanningError, DomainError) as exc:
        raise GraspUnreachableError(None, subsegment, str(exc)) from exc
    limits = limits if limits is not None else setup.state_limits()
    state = GraspState(pose.rotation, pose.translation, grasp.fitted, grasp.q)
    found = limits.check(state, kinds=("link_object",))
    if found:
        raise GraspUnreachableError(found[0].finger, subsegment, f"at its contact: {found[0].message}")
    return replace(grasp, chosen_by=("thesis",) * setup.hand.num_fingers)


@dataclass(frozen=True)
class ThesisContacts:
    """The thesis' rule: the contacts where the lines x = +-y, z = 0 meet the object."""

    name: str = "thesis"

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """`thesis_contacts()` at the request's pose, within its limits."""
        return thesis_contacts(setup, request.rotation, request.position, request.subsegment, request.limits)


#: The thesis rule where its contacts keep contact selection's checks, contact selection elsewhere.
AUTO_CONTACTS = SelectedContacts(name="auto", prefer=ThesisContacts())

#: The contact rules by their command-line names.
CONTACT_RULES: dict[str, ContactRule] = {
    "auto": AUTO_CONTACTS,
    "selected": SelectedContacts(),
    "thesis": ThesisContacts(),
}


def contact_rule(name: str) -> ContactRule:
    """The rule named ``name`` (a `CONTACT_RULES` key), for the command line and task files.

    Raises:
        InvalidInputError: an unknown name (the valid ones are listed).
    """
    if isinstance(name, str) and name in CONTACT_RULES:
        return CONTACT_RULES[name]
    raise InvalidInputError(f"unknown contact rule {name!r}; choose from {sorted(CONTACT_RULES)}", name)


def regrasp_targets(
    setup: ManipulationSetup,
    rule: ContactRule,
    rotation: Any,
    position: Any,
    shift: float | None = None,
    keep: Sequence[int] | None = None,
) -> Grasp:
    """New contacts for a regrasp of the object held at a pose by ``rule``'s grasp there (a regrasp "auto").

    The fingers hold the contacts ``rule`` chooses at the pose, as a planner's start grasp
    that lets fingers keep contacts (`GraspRequest.may_stay`); the new ones are each
    ``shift`` [m] or more away, but for the fingers ``keep`` (default: none if every finger
    can move, else one the others cannot hold the object without; the grasp's ``staying``:
    [`regrasp_contacts()`][fingerplan.manipulation.contact_selection.regrasp_contacts]).

    Raises:
        InvalidInputError: an object far too small for the hand (`ManipulationSetup.check_size()`).
        GraspUnreachableError: the rule has no grasp there, or there are no such new contacts.
        DomainError: ``keep`` is not distinct fingers of the hand, or names every finger.
    """
    setup.check_size()
    pose = pose_from(rotation, position)
    current = rule.grasp(setup, GraspRequest(rotation=pose.rotation, position=pose.translation, may_stay=True))
    return regrasp_contacts(setup, pose.rotation, pose.translation, current.fitted, shift, keep=keep)
