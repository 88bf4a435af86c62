"""``fingerplan sweep``: many tasks on a Dask cluster ([`fingerplan.batch`][fingerplan.batch]), from a file or random.

Progress is a bar on a terminal, a line a task where stderr is none, nothing with ``--quiet``;
the exit codes are the command line's (`fingerplan.cli`): 0 when every task has a result,
verified or not, 5 when the cluster failed under some (run the same command again).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

from fingerplan.batch import load_tasks, plan_many, random_tasks
from fingerplan.errors import InvalidInputError
from fingerplan.manipulation.physical import PhysicalSettings
from fingerplan.manipulation.setup import ManipulationSetup

__all__ = ["run"]


def run(args: argparse.Namespace, physics: PhysicalSettings, scene: Callable[[], tuple[ManipulationSetup, Any]]) -> int:
    """The command: ``args`` as parsed, ``physics`` the flags' physical settings, ``scene`` the set-up and centre.

    Raises:
        InvalidInputError: flags that do not go together, or a bad task file.
        ClusterLostError: the cluster failed under some tasks (exit 5).
    """
    if args.workers is not None and args.workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {args.workers}", args.workers)
    if args.random is not None and args.random < 1:
        raise InvalidInputError(f"--random must be >= 1, got {args.random}", args.random)
    if args.tasks is not None:
        if physics != PhysicalSettings():
            raise InvalidInputError(
                "--mu, --mass, --max-force, --disturbance, --tip-radius and --gravity set --random tasks; a task "
                "file states them per task (fields mu, mass, max_force, disturbance, tip_radius, gravity)",
                str(args.tasks),
            )
        if args.hand != "thesis" or args.tips or args.package_dir:
            raise InvalidInputError(
                "--hand, --tips and --package-dir set --random tasks; a task file names its hand (field hand)",
                str(args.tasks),
            )
        specs = load_tasks(args.tasks)
    elif args.hand == "thesis" and not args.tips and not args.package_dir:
        position = (0.0, 0.0, 0.0 if args.height is None else args.height)
        specs = random_tasks(
            args.random, args.seed, args.angles, args.planners, args.rules, position, args.rate, physics=physics
        )
    else:  # another hand: its set-up (with the physical settings) travels in every task
        setup, centre = scene()
        spec = json.dumps(setup.spec(local_paths=True))
        specs = random_tasks(args.random, args.seed, args.angles, args.planners, args.rules, centre, args.rate, spec)
    progress: Any = False if args.quiet else True if sys.stderr.isatty() else _progress_lines(len(specs))
    results = plan_many(specs, args.out, client=args.scheduler, workers=args.workers, progress=progress)
    verified = sum(r.verified for r in results)
    kinds: dict[str, int] = {}
    for r in results:
        if not r.verified:
            kinds[r.status] = kinds.get(r.status, 0) + 1
    print(f"{verified} of {len(results)} tasks verified; not verified: {kinds or 'none'}")
    print(f"wrote {args.out}/ (results/, plans/, summary.csv, summary.png)")
    return 0


def _progress_lines(total: int) -> Any:
    """A sweep's progress as one line a finished task on stderr (where stderr is no terminal)."""
    count = [0]

    def line(result: Any) -> None:
        count[0] += 1
        print(f"sweep: {count[0]}/{total} {result.name} {result.status} ({result.seconds:.1f} s)", file=sys.stderr)

    return line
