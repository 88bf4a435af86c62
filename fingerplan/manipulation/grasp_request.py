"""What a planner asks of a contact rule at a subsegment end, and the rule's contract.

A `ContactRule` answers one question, `ContactRule.grasp()`: the grasp (contact points,
their fitted coordinates and the joints that reach them) at an object pose, given what the
planner will do next, a `GraspRequest`: the later poses at which the contacts must still
be held, the contacts held now, the relocation path that will run and the set-up's limits
that every choice must keep. The rules are in
[`fingerplan.manipulation.contact_rules`][fingerplan.manipulation.contact_rules] and
[`fingerplan.manipulation.contact_selection`][fingerplan.manipulation.contact_selection].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from fingerplan._validation import FloatArray
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.limits import Limits
from fingerplan.manipulation.relocation import ConstantDistance, FingerPath, PathParams
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.model.grasp import Grasp

__all__ = ["ContactRule", "GraspRequest"]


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
        joints: The hand's joints holding them now (None: unknown), where the held fingers
            are when the others relocate (each finger's IK at this pose starts from them).
        orders: The relocation orders of the fingers the planner may use (None: any).
        relocation_poses: Other poses at which the fingers may relocate to the new
            contacts (Algorithm 9 may relocate before the object moves).
        may_stay: Whether a finger may keep the contact it holds instead of relocating
            (the planner then runs no relocation for it: Algorithms 8 and 9; Algorithm 7's
            flows lift every finger). A rule may then also start from a grasp that one
            finger must not leave (every three-finger grasp but the one without it holds).
        stays_first: With ``may_stay``: try the grasps in which fingers keep their contacts
            first (the planner's last grasp kept one), before those relocating every finger.
        hold_through: Per finger, more poses at which its contact must still be held
            (after ``lookahead``): where a plan failed for want of a contact for a finger
            that kept its start contact, the start contact is asked to hold that far.
        relocation: The relocation path the planner will run.
        params: Lift height and timing of that path (None: the thesis hand's, scaled to the hand).
        limits: The set-up's limits the grasp must keep (None: the set-up's limits of a
            single grasp,
            [`ManipulationSetup.state_limits()`][fingerplan.manipulation.setup.ManipulationSetup.state_limits]).
        context: The planning context whose time budget a long search checks (None: none).
    """

    rotation: FloatArray
    position: FloatArray
    subsegment: int = 0
    lookahead: Sequence[tuple[FloatArray, FloatArray]] = ()
    previous: FloatArray | None = None
    joints: FloatArray | None = None
    orders: Sequence[Sequence[int]] | None = None
    relocation_poses: Sequence[tuple[FloatArray, FloatArray]] = ()
    may_stay: bool = False
    stays_first: bool = False
    hold_through: Mapping[int, Sequence[tuple[FloatArray, FloatArray]]] = field(default_factory=dict)
    relocation: FingerPath = field(default_factory=ConstantDistance)
    params: PathParams | None = None
    limits: Limits | None = None
    context: PlanningContext | None = None

    def limits_of(self, setup: ManipulationSetup) -> Limits:
        """The request's limits, or the set-up's limits of a single grasp."""
        return self.limits if self.limits is not None else setup.state_limits()

    def params_of(self, setup: ManipulationSetup) -> PathParams:
        """The request's path parameters, or the thesis hand's scaled to the set-up's hand."""
        return self.params if self.params is not None else PathParams().scaled(setup.length_scale)


@runtime_checkable
class ContactRule(Protocol):
    """Where the fingers take hold at a subsegment end (see the module documentation)."""

    @property
    def name(self) -> str:
        """The rule's name (the command line's ``--contacts``)."""
        ...

    def grasp(self, setup: ManipulationSetup, request: GraspRequest) -> Grasp:
        """The grasp at ``request``'s pose.

        Raises:
            GraspUnreachableError: no grasp under this rule (the finger is named where one is to blame).
        """
        ...
