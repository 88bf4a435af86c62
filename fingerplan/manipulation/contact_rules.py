r"""Contact rules: where the fingers take hold of the object at the end of every subsegment.

A `ContactRule` answers one question, `ContactRule.grasp()`: the grasp (contact
points, their fitted coordinates and the joints that reach them) at an object pose, given
what the planner will do next (a `GraspRequest`: the later poses the contacts must
still be held at, the contacts held now, the relocation path that will run).

* `ThesisContacts`: the thesis' rule, the points where the lines $x = \pm y$
  of the palm plane $z = 0$ meet the object, reached elbow-down, with every link
  clear of the object (`thesis_contacts()`);
* `SelectedContacts`: contact selection
  ([`select_contacts()`][fingerplan.manipulation.contact_selection.select_contacts]), with its knobs.

`contact_rule()` turns the command line's names (``"thesis"``, ``"selected"``) into rules.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from fingerplan._validation import FloatArray
from fingerplan.errors import (
    DomainError,
    GraspUnreachableError,
    InvalidInputError,
    JointLimitError,
    PlanningError,
    SingularConfigurationError,
    UnreachableError,
)
from fingerplan.manipulation.contact_selection import SCALED_KNOBS, select_contacts
from fingerplan.manipulation.relocation import ConstantDistance, FingerPath, PathParams
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.contacts import pose_from
from fingerplan.model.grasp import Grasp, thesis_grasp

__all__ = [
    "CONTACT_RULES",
    "ContactRule",
    "GraspRequest",
    "SelectedContacts",
    "ThesisContacts",
    "contact_rule",
    "thesis_contacts",
]


@dataclass(frozen=True)
class GraspRequest:
    """What a planner asks of a contact rule at one subsegment end.

    Attributes:
        rotation: The object's orientation there.
        position: The object's position there [m].
        subsegment: The subsegment whose end it is (0: the start), for error messages.
        lookahead: Later poses ``(rotation, position)`` at which the contacts must still
            be held (the next subsegment), the finger lifting off at the last.
        previous: The fitted contacts held now, ``(F, 3)`` (None at the start).
        orders: The relocation orders of the fingers the planner may use (None: any).
        relocation_poses: Other poses at which the fingers may relocate to the new
            contacts (Algorithm 9 may relocate before the object moves).
        relocation: The relocation path the planner will run.
        params: Lift height and timing of that path.
    """

    rotation: FloatArray
    position: FloatArray
    subsegment: int
    lookahead: Sequence[tuple[FloatArray, FloatArray]] = ()
    previous: FloatArray | None = None
    orders: Sequence[Sequence[int]] | None = None
    relocation_poses: Sequence[tuple[FloatArray, FloatArray]] = ()
    relocation: FingerPath = field(default_factory=ConstantDistance)
    params: PathParams = field(default_factory=PathParams)


@runtime_checkable
class ContactRule(Protocol):
    """Where the fingers take hold at a subsegment end (see the module documentation)."""

    name: str

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """The grasp at ``request``'s pose.

        Raises:
            GraspUnreachableError: no grasp under this rule (the finger is named where one is to blame).
        """
        ...


def thesis_contacts(setup: ManipulationSetup, rotation: Any, position: Any, subsegment: int = 0) -> Grasp:
    """The x = +-y, z = 0 contacts at a pose and the elbow-down joints that reach them.

    ``subsegment`` only labels the error (the subsegment whose end pose this is).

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
    link, d = setup.link_clearance(grasp.q, pose)
    if d <= 0.0:
        finger = setup.model.finger_of_geometry(link)
        raise GraspUnreachableError(
            finger, subsegment, f"link {link} would be {d:.4f} m into the object at its contact"
        )
    return grasp


@dataclass(frozen=True)
class ThesisContacts:
    """The thesis' rule: the contacts where the lines x = +-y, z = 0 meet the object."""

    name: str = "thesis"

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """`thesis_contacts()` at the request's pose."""
        return thesis_contacts(setup, request.rotation, request.position, request.subsegment)


@dataclass(frozen=True)
class SelectedContacts:
    """Contact selection ([`select_contacts()`][fingerplan.manipulation.contact_selection.select_contacts]).

    The knobs left at None are lengths whose defaults scale with the hand (the thesis
    hand's value times the set-up's length scale): ``quadrant_margin`` 0.15 m,
    ``clearance`` 0.005 m, ``sigma_min`` 0.1 m, ``spread`` 0.1 m.

    Attributes:
        quadrant_margin: Contacts lie at least this far [m] inside the finger's quadrant.
        clearance: Smallest link-object distance [m] at the contact.
        joint_margin: Joints at least this far [rad] inside their limits.
        sigma_min: Smallest singular value [m] of the finger Jacobian at the contact.
        pole_margin: Contacts at least this far [rad] from the chart's poles in ``u``.
        candidates: Candidates per finger tried first (then twice and four times as many).
        spread: Smallest distance [m] between two candidates of one finger.
    """

    name: str = "selected"
    quadrant_margin: float | None = None
    clearance: float | None = None
    joint_margin: float = 0.15
    sigma_min: float | None = None
    pole_margin: float = 0.35
    candidates: int = 5
    spread: float | None = None

    def __post_init__(self) -> None:
        for knob in ("quadrant_margin", "clearance", "joint_margin", "sigma_min", "pole_margin", "spread"):
            value = getattr(self, knob)
            if value is None and knob in SCALED_KNOBS:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"SelectedContacts.{knob} must be a finite number >= 0, got {value!r}", value)
        if not isinstance(self.candidates, int) or self.candidates < 1:
            raise InvalidInputError(f"SelectedContacts.candidates must be an integer >= 1, got {self.candidates!r}")

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """[`select_contacts()`][fingerplan.manipulation.contact_selection.select_contacts] for the request."""
        return select_contacts(
            setup,
            request.rotation,
            request.position,
            request.subsegment,
            quadrant_margin=self.quadrant_margin,
            clearance=self.clearance,
            joint_margin=self.joint_margin,
            sigma_min=self.sigma_min,
            pole_margin=self.pole_margin,
            candidates=self.candidates,
            lookahead=request.lookahead,
            previous=request.previous,
            orders=request.orders,
            spread=self.spread,
            relocation_poses=request.relocation_poses,
            relocation=request.relocation,
            params=request.params,
        )


#: The contact rules by their command-line names.
CONTACT_RULES: dict[str, ContactRule] = {"selected": SelectedContacts(), "thesis": ThesisContacts()}


def contact_rule(value: str | ContactRule) -> ContactRule:
    """The rule named ``value`` (a `CONTACT_RULES` key), or ``value`` itself if it is a rule.

    Raises:
        InvalidInputError: an unknown name or an object that is no rule.
    """
    if isinstance(value, str):
        if value in CONTACT_RULES:
            return CONTACT_RULES[value]
        raise InvalidInputError(f"unknown contact rule {value!r}; choose from {sorted(CONTACT_RULES)}", value)
    if isinstance(value, ContactRule):
        return value
    raise InvalidInputError(f"contacts must be a rule name or a ContactRule, got {value!r}", value)
