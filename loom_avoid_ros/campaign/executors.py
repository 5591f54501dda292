"""Where a campaign's chunks run: here, in local processes, or on a dask.distributed cluster.

:func:`ordered_map` runs ``fn(*task)`` for every task and yields the results in the tasks'
order, keeping at most a bounded number of tasks in flight (submitted, running or finished but
not yet consumed), so neither the tasks nor their results pile up: a campaign of 10⁶
encounters streams through in chunks. ``dask`` and ``distributed`` are imported only when a
scheduler address is given; the rest of the package does not need them.

Locally, ``workers`` > 1 runs plain ``spawn`` processes (``concurrent.futures``):
``bench/campaign_scale.py`` measures a dask ``LocalCluster`` beside them on the same
encounters: no gain on a 2-core machine (0.65-1.17x their speed in three runs, 0.57-1.07x
counting the cluster's start-up of 2-13 s), so locally no scheduler is started.
"""

from __future__ import annotations

import collections
import multiprocessing
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, TypeVar

from ..core.errors import ParameterError

__all__ = ['IN_FLIGHT_PER_WORKER', 'check_workers', 'ordered_map']

T = TypeVar('T')

IN_FLIGHT_PER_WORKER = 2
"""Tasks kept submitted per worker (one running, one queued behind it)."""


def check_workers(workers: int) -> int:
    """``workers`` if it is a positive integer.

    Raises:
        ParameterError: Otherwise.
    """
    if isinstance(workers, bool) or not (isinstance(workers, int) and workers >= 1):
        raise ParameterError('workers', f'must be a positive integer, got {workers!r}')
    return workers


def _check_scheduler(scheduler: str) -> str:
    if not (isinstance(scheduler, str) and scheduler.strip()):
        raise ParameterError('scheduler', f'must be an address such as tcp://host:8786, '
                                          f'got {scheduler!r}')
    return scheduler.strip()


def _windowed(submit: Callable[..., Any], result: Callable[[Any], T],
              fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]],
              in_flight: int) -> Iterator[T]:
    """Submit tasks ``in_flight`` ahead of the one whose result is yielded next."""
    pending: collections.deque[Any] = collections.deque()
    for task in tasks:
        pending.append(submit(fn, *task))
        if len(pending) >= in_flight:
            yield result(pending.popleft())
    while pending:
        yield result(pending.popleft())


def _local(fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]],
           workers: int) -> Iterator[T]:
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        def result(future: Future[T]) -> T:
            return future.result()

        yield from _windowed(pool.submit, result, fn, tasks, IN_FLIGHT_PER_WORKER * workers)


def _dask(fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]],
          scheduler: str) -> Iterator[T]:
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - distributed is pinned in requirements
        raise ParameterError('scheduler', 'needs the dask and distributed packages '
                                          '(pip install -r requirements.txt)') from exc
    try:
        client = Client(scheduler, timeout='30s', set_as_default=False)
    except OSError as exc:
        raise ParameterError('scheduler', f'cannot reach {scheduler}: {exc}') from exc
    with client:
        threads = sum(client.nthreads().values())
        in_flight = IN_FLIGHT_PER_WORKER * max(threads, 1)

        def submit(f: Callable[..., T], *args: Any) -> Any:
            return client.submit(f, *args, pure=False)

        def result(future: Any) -> T:
            try:
                return future.result()
            finally:
                future.release()

        yield from _windowed(submit, result, fn, tasks, in_flight)


def ordered_map(fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]], *, workers: int = 1,
                scheduler: str | None = None) -> Iterator[T]:
    """``fn(*task)`` for every task, in the tasks' order.

    Args:
        fn: A module-level function (it is pickled to the workers).
        tasks: Argument tuples; consumed lazily, a bounded number ahead of the results.
        workers: Local processes (1: in this process). Ignored with ``scheduler``.
        scheduler: Address of a dask.distributed scheduler (``tcp://host:8786``): the tasks
            run on its workers, which must have this package installed (the same version).

    Raises:
        ParameterError: Bad ``workers`` or ``scheduler``, or an unreachable scheduler.
    """
    check_workers(workers)
    if scheduler is not None:
        return _dask(fn, tasks, _check_scheduler(scheduler))
    if isinstance(tasks, Sequence):
        workers = max(1, min(workers, len(tasks)))
    if workers == 1:
        return (fn(*task) for task in tasks)
    return _local(fn, tasks, workers)
