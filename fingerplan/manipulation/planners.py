"""The `Planner` protocol, the three fitted planners by name, and `plan()`, the one call that runs any of them.

* ``"stratified"``: [`StratifiedPlanner`][fingerplan.manipulation.stratified_planner.StratifiedPlanner]
  (Algorithm 7);
* ``"semi"``: [`SemiStratifiedPlanner`][fingerplan.manipulation.semi_stratified.SemiStratifiedPlanner]
  (Algorithm 8, with [`SemiStratifiedOptions`][fingerplan.manipulation.settings.SemiStratifiedOptions]);
* ``"decomposed"``: [`DecomposedPlanner`][fingerplan.manipulation.decomposed_planner.DecomposedPlanner]
  (Algorithm 9, with [`DecomposedOptions`][fingerplan.manipulation.settings.DecomposedOptions]).

Each is a sibling of the others on the fitted flows
([`fingerplan.manipulation.fitted_flows`][fingerplan.manipulation.fitted_flows]); a planner
with options is made with them, e.g. ``DecomposedPlanner(DecomposedOptions(relocation=Straight()))``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Protocol, runtime_checkable

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.context import PlanningContext
from fingerplan.manipulation.decomposed_planner import DecomposedPlanner
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.relocation import FingerPath
from fingerplan.manipulation.semi_stratified import SemiStratifiedPlanner
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import StratifiedPlanner
from fingerplan.manipulation.tasks import ObjectTask

__all__ = ["PLANNERS", "Planner", "get_planner", "plan", "planner_named"]


@runtime_checkable
class Planner(Protocol):
    """What every planner is: a name, a title for reports, its options as data, and `plan()`."""

    name: str
    title: str

    def options_dict(self) -> dict[str, Any]:
        """The planner's own options as plain data (exports record them)."""
        ...

    def plan(
        self,
        task: ObjectTask,
        setup: ManipulationSetup | None = None,
        settings: PlannerSettings | None = None,
        context: PlanningContext | None = None,
    ) -> ManipulationPlan:
        """A verified plan of ``task``, or a named error (which finger, subsegment or check)."""
        ...


#: The planners by their command-line names, each with its default options.
PLANNERS: dict[str, Planner] = {
    "decomposed": DecomposedPlanner(),
    "semi": SemiStratifiedPlanner(),
    "stratified": StratifiedPlanner(),
}


def get_planner(name: str) -> Planner:
    """The planner called ``name`` (a `PLANNERS` key), with its default options.

    Raises:
        InvalidInputError: an unknown name (the valid ones are listed).
    """
    if not isinstance(name, str) or name not in PLANNERS:
        raise InvalidInputError(f"unknown planner {name!r}; choose from {sorted(PLANNERS)}", name)
    return PLANNERS[name]


def planner_named(name: str, relocation: FingerPath | None = None) -> Planner:
    """The planner called ``name`` with its default options, or with ``relocation`` as its relocation path.

    Algorithm 7 has no choice of path (its flows trace it): ``relocation`` must then be None.

    Raises:
        InvalidInputError: an unknown name, or a relocation path for Algorithm 7.
    """
    chosen = get_planner(name)
    if relocation is None:
        return chosen
    if isinstance(chosen, SemiStratifiedPlanner):
        return SemiStratifiedPlanner(replace(chosen.options, relocation=relocation))
    if isinstance(chosen, DecomposedPlanner):
        return DecomposedPlanner(replace(chosen.options, relocation=relocation))
    raise InvalidInputError(f"the {name} planner's fingers follow its flows; it takes no relocation path", relocation)


def plan(
    task: ObjectTask,
    setup: ManipulationSetup | None = None,
    planner: str | Planner = "decomposed",
    settings: PlannerSettings | None = None,
    context: PlanningContext | None = None,
) -> ManipulationPlan:
    """Plan ``task`` with ``planner`` (a name or a `Planner`): a verified plan or a named error.

    ``context`` carries the time budget and a progress callback
    ([`PlanningContext`][fingerplan.manipulation.context.PlanningContext]).

    Raises:
        InvalidInputError: an unknown planner, or a task or set-up of the wrong type.
        PlanningError: the planner's named errors (which finger, subsegment or check).
    """
    chosen = get_planner(planner) if isinstance(planner, str) else planner
    if not isinstance(chosen, Planner):
        raise InvalidInputError(
            f"planner must be a name from {sorted(PLANNERS)} or a Planner, got {planner!r}", planner
        )
    return chosen.plan(task, setup, settings, context)
