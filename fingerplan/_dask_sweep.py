"""Sweeps on Dask: the tasks mapped on a cluster, each result stored by the client as it finishes.

The engine of [`fingerplan.batch.plan_many()`][fingerplan.batch.plan_many] (see there); here
so that the batch module keeps to the tasks and their files.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
from collections.abc import Callable, Iterator
from typing import Any

from fingerplan.errors import ClusterLostError, InvalidInputError

__all__ = ["CONNECT_TIMEOUT", "run_on_dask"]

Compute = Callable[[Any], tuple[Any, bytes | None]]
Store = Callable[[Any, bytes | None], Any]
Error = Callable[[Any, BaseException], Any]

#: How long [s] the client tries to reach a scheduler it is given.
CONNECT_TIMEOUT = 10.0


def run_on_dask(
    todo: list[Any], client: Any, workers: int | None, compute: Compute, store: Store, error: Error
) -> Iterator[Any]:
    """The tasks ``todo`` on Dask (`fingerplan.batch.plan_many()`), each stored as it finishes; Dask's log silenced.

    ``compute(spec) -> (result, plan)`` runs on a worker; ``store(result, plan)`` here, the
    one writer; ``error(spec, exc)`` is the result of a task's unexpected exception.

    Raises:
        ClusterLostError: the scheduler could not be reached, or the cluster failed under
            some tasks (they have no result; the others are stored).
    """
    try:
        import dask.distributed
    except ImportError as exc:
        raise InvalidInputError('sweeps on Dask need the batch extra: pip install "fingerplan[batch]"', None) from exc
    with _quiet_dask():  # after the import: its loggers exist
        yield from _on_dask(todo, client, workers, dask.distributed, (compute, store, error))


def _on_dask(todo: list[Any], client: Any, workers: int | None, dd: Any, calls: tuple) -> Iterator[Any]:
    Client, LocalCluster, as_completed = dd.Client, dd.LocalCluster, dd.as_completed
    compute, store, error = calls
    own = None
    if client is None:
        n = int(workers) if workers is not None else max(1, os.cpu_count() or 1)
        # No dashboard: it would listen, unauthenticated, on every interface for the sweep's length.
        # The workers ignore Ctrl-C (it reaches the whole process group): this process stops
        # them, in one line; their own log stays quiet below errors.
        with _sigint_ignored():
            own = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                host="127.0.0.1",
                silence_logs=logging.CRITICAL,
            )
        client = Client(own)
    elif isinstance(client, str):
        address = client
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            names = [s.name for s in todo]
            raise ClusterLostError(
                f"cannot reach the scheduler at {address} ({type(exc).__name__}: {' '.join(str(exc).split())})", names
            ) from exc
        own = client
    try:
        futures = client.map(compute, todo, key=[f"task-{s.name}" for s in todo], retries=2)
        by_key = {f.key: s for f, s in zip(futures, todo)}
        pending = as_completed(futures)
        del futures  # as_completed holds them; each is released as soon as it is stored
        lost: dict[str, str] = {}
        for future in pending:
            spec = by_key[future.key]
            try:
                result, plan = future.result()
            except Exception as exc:
                # The task's own exception (after its retries) is its result; a task killed with
                # its workers, cancelled, or whose result could not be fetched is the cluster's.
                if future.status == "error" and type(exc).__name__ != "KilledWorker":
                    result, plan = error(spec, exc), None
                else:
                    lost[spec.name] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
                    future.release()
                    continue
            stored = store(result, plan)
            future.release()  # stored: the cluster may forget it (a worker lost later recomputes nothing)
            yield stored
        if lost:
            first = next(iter(lost.values()))
            raise ClusterLostError(
                f"the cluster failed under {len(lost)} of {len(by_key)} tasks (first: {first}); their results are not "
                "written: run the same sweep again to finish them",
                sorted(lost),
            )
    finally:
        if own is not None:
            client.close()
            if own is not client:
                own.close()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while processes started inside inherit it (in the main thread; elsewhere, as it is)."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's loggers silenced (a closing cluster's tracebacks about lost connections are not the user's)."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
    loggers = [logging.getLogger(name) for name in {"distributed", "tornado", "asyncio", *names}]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)
