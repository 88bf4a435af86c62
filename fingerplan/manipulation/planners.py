"""The three fitted planners by name, and `plan()`, the one call that runs any of them.

* ``"stratified"``:
  [`plan_fitted_stratified()`][fingerplan.manipulation.stratified_planner.plan_fitted_stratified] (Algorithm 7);
* ``"semi"``: [`plan_semi_stratified()`][fingerplan.manipulation.semi_stratified.plan_semi_stratified] (Algorithm 8);
* ``"decomposed"``: [`plan_decomposed()`][fingerplan.manipulation.decomposed_planner.plan_decomposed] (Algorithm 9).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.decomposed_planner import plan_decomposed
from fingerplan.manipulation.plan import ManipulationPlan
from fingerplan.manipulation.semi_stratified import plan_semi_stratified
from fingerplan.manipulation.settings import PlannerSettings
from fingerplan.manipulation.setup import ManipulationSetup
from fingerplan.manipulation.stratified_planner import plan_fitted_stratified
from fingerplan.manipulation.tasks import ObjectTask

__all__ = ["PLANNERS", "get_planner", "plan"]


#: The planners by their command-line names.
class _Planners(dict[str, Callable[..., ManipulationPlan]]):
    """The planners by name; an unknown name is an `InvalidInputError` listing the known ones."""

    def __missing__(self, name: Any) -> Callable[..., ManipulationPlan]:
        raise InvalidInputError(f"unknown planner {name!r}; choose from {sorted(self)}", name)


PLANNERS: dict[str, Callable[..., ManipulationPlan]] = _Planners(
    decomposed=plan_decomposed, semi=plan_semi_stratified, stratified=plan_fitted_stratified
)


def get_planner(name: str) -> Callable[..., ManipulationPlan]:
    """The planner called ``name`` (a `PLANNERS` key).

    Raises:
        InvalidInputError: an unknown name (the valid ones are listed).
    """
    if not isinstance(name, str) or name not in PLANNERS:
        raise InvalidInputError(f"unknown planner {name!r}; choose from {sorted(PLANNERS)}", name)
    return PLANNERS[name]


def plan(
    task: ObjectTask,
    setup: ManipulationSetup | None = None,
    planner: str = "decomposed",
    settings: PlannerSettings | None = None,
    **options: Any,
) -> ManipulationPlan:
    """Plan ``task`` with the planner called ``planner``; a verified plan or a named error.

    ``options`` go to the planner (e.g. ``finger_path`` for ``"decomposed"``).

    Raises:
        InvalidInputError: an unknown planner, or a task or set-up of the wrong type.
        PlanningError: the planner's named errors (which finger, subsegment or check).
    """
    return get_planner(planner)(task, setup, settings, **options)
