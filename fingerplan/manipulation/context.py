"""The planning context: a plan's deadline and who hears how it proceeds, passed down every stage.

A `PlanningContext` goes with one call of a planner (`plan()` makes one when none is
given). Every stage checks it: contact selection and the planners at each subsegment end,
the sampling at each phase, the joint transform at each chunk of samples and the verifier
at each block of samples, so a time budget stops a plan wherever it is, with a
[`PlanningTimeoutError`][fingerplan.errors.PlanningTimeoutError] that says where.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from fingerplan._interrupts import raise_if_interrupted
from fingerplan._validation import as_positive
from fingerplan.errors import InvalidInputError, PlanningTimeoutError

__all__ = ["PlanningContext", "Progress"]

#: ``(stage, done, total)``: ``stage`` is ``"subsegments"`` (``done`` of about ``total``
#: subsegment ends have their contacts), ``"contacts"`` (contact selection searching, at
#: subsegment ``done`` of about ``total``), ``"sampling"``, ``"transform"`` or
#: ``"verifying"`` (``done`` of ``total`` samples).
Progress = Callable[[str, int, int], None]


@dataclass
class PlanningContext:
    """A plan's time budget and progress callback (see the module documentation).

    Attributes:
        time_budget: Seconds the plan may take before it stops with a
            [`PlanningTimeoutError`][fingerplan.errors.PlanningTimeoutError] (None: no limit).
            The clock starts at `start()` (the planner calls it).
        progress: Called as ``progress(stage, done, total)`` (see `Progress`), or None.
    """

    time_budget: float | None = None
    progress: Progress | None = None
    total_subsegments: int = 0
    subsegment: int = 0
    #: Whether the plan's last grasp kept a finger's contact (the next tries that first).
    keeping: bool = field(default=False, init=False, repr=False)
    _deadline: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.time_budget is not None:
            self.time_budget = as_positive("time_budget", self.time_budget)
        if self.progress is not None and not callable(self.progress):
            raise InvalidInputError(f"progress must be callable, got {self.progress!r}", self.progress)

    def start(self, total_subsegments: int = 0) -> PlanningContext:
        """Start the clock (the deadline is ``time_budget`` from now) for a plan of about ``total_subsegments``."""
        self.total_subsegments = int(total_subsegments)
        self.subsegment, self.keeping = 0, False
        self._deadline = None if self.time_budget is None else time.monotonic() + self.time_budget
        return self

    def report(self, stage: str, done: int, total: int) -> None:
        """Tell the progress callback (if any) that ``done`` of ``total`` of ``stage`` are done."""
        if self.progress is not None:
            self.progress(stage, int(done), int(total))

    def check(self, stage: str = "subsegments", done: int | None = None, total: int | None = None) -> None:
        """Report progress and stop if the budget is spent.

        With ``stage`` ``"subsegments"``, ``done`` is the subsegment reached (the default
        total is the estimate given to `start()`).

        Raises:
            PlanningTimeoutError: past the deadline.
        """
        if stage == "subsegments" and done is not None:
            self.subsegment = int(done)
        if self.progress is not None:
            count = self.subsegment if done is None else int(done)
            self.report(stage, count, max(self.total_subsegments, count) if total is None else int(total))
        raise_if_interrupted()  # a Ctrl-C that a library swallowed (while the command watches)
        if self._deadline is not None and time.monotonic() > self._deadline:
            raise PlanningTimeoutError(float(self.time_budget or 0.0), self.subsegment, stage)
