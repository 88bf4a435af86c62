"""The command line's progress on stderr: a bar on a terminal, elsewhere a line every few seconds; the time left."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator

from tqdm import tqdm

from fingerplan.manipulation.context import PlanningContext

__all__ = ["PROGRESS_INTERVAL", "progress_bar"]

_clock = time.monotonic  # the progress lines' clock


#: Seconds between progress lines where stderr is not a terminal (a batch job's log).
PROGRESS_INTERVAL = 10.0

#: The stages whose counts pace the time left: the subsegments reached (reported by the
#: planners' subsegment loop and by the contact search within it) and the samples verified.
_PACED = {"subsegments": "subsegments", "contacts": "subsegments", "verifying": "verifying"}


@contextlib.contextmanager
def progress_bar(
    label: str, time_budget: float | None, quiet: bool = False
) -> Iterator[tuple[Callable[[str], None], PlanningContext]]:
    """Progress on stderr over a plan's subsegments, then its verification, with the time left.

    A bar on a terminal; elsewhere a line every `PROGRESS_INTERVAL` seconds; nothing with
    ``quiet``. Yields a function that names what is being planned (a planner, for the demo),
    and the planning context (the time budget, the progress as its callback).
    """
    bar = tqdm(total=0, desc=label, unit="step", file=sys.stderr, disable=quiet or not sys.stderr.isatty())
    lines = not quiet and not sys.stderr.isatty()
    start = last = _clock()
    # The time left is estimated from the pace of the plan's subsegments (or of verifying) since
    # that stage (re)started: a plan that backs up (made again from another start grasp) counts
    # its subsegments from the first again. The stages within a subsegment (the contact search,
    # the transform's samples) are shown as they come but do not change the pace.
    stage_now, done_now, total_now, since, seen, tries = "", 0, 0, start, start, 1

    def update(stage: str, done: int, total: int) -> None:
        nonlocal last, stage_now, done_now, total_now, since, seen, tries
        now = _clock()
        paced = _PACED.get(stage)
        if paced is not None:
            if paced != stage_now:
                stage_now, since, tries = paced, seen, 1
            elif done < done_now:
                since, tries = seen, tries + 1
            done_now, total_now, seen = done, total, now
        again = f" (try {tries})" if tries > 1 else ""
        bar.total = total
        bar.n = done
        bar.set_description(f"{label}: {stage}" if stage == "verifying" else label + again, refresh=False)
        bar.refresh()
        if lines and now - last >= PROGRESS_INTERVAL:
            last = now
            pace = (now - since) / done_now if done_now > 0 else 0.0
            left = f", about {pace * (total_now - done_now):.0f} s left" if 0 < done_now <= total_now else ""
            print(
                f"fingerplan: {label}: {stage} {done}/{total}{again}, {now - start:.0f} s{left}",
                file=sys.stderr,
                flush=True,
            )

    def name(text: str) -> None:
        nonlocal label, stage_now, done_now, total_now, tries
        label, stage_now, done_now, total_now, tries = text, "", 0, 0, 1  # another plan: its own count
        bar.reset(total=0)
        bar.set_description(label)

    try:
        yield name, PlanningContext(time_budget, update)
    finally:
        bar.close()
