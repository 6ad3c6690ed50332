"""Independent solves on forked worker processes (the side cases, the Pareto passes).

Forking shares whatever the parent has built (CasADi NLPs, caches) with the workers for free,
where spawning would rebuild it. Results come back in input order, so an outcome never depends
on the number of workers or on their scheduling.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys

_TASK = None  # the callable the forked workers inherit (closures do not pickle)


def workers(n_tasks: int, wanted: int | None = None) -> int:
    """Processes for n_tasks: `wanted`, else one per available core; 1 where fork is unsafe."""
    if n_tasks < 2 or sys.platform != "linux" or mp.current_process().daemon:
        return 1  # fork is Linux-safe only; a pool worker cannot have children
    return max(1, min(wanted or len(os.sched_getaffinity(0)), n_tasks))


def ordered_map(task, items, n_workers: int):
    """Yield task(item) for every item, in item order, on n_workers forked processes.

    BLAS is held to one thread meanwhile: these are small factorisations, where extra threads
    only spin, and two workers on two cores must not oversubscribe them.
    """
    from threadpoolctl import threadpool_limits

    items = list(items)
    with threadpool_limits(limits=1):
        if n_workers <= 1:
            yield from (task(item) for item in items)
            return
        yield from _forked(task, items, n_workers)


def _call(index_item):
    index, item = index_item
    return index, _TASK(item)


def _forked(task, items, n_workers: int):
    global _TASK
    _TASK = task
    try:
        with mp.get_context("fork").Pool(n_workers) as pool:
            done, next_index = {}, 0
            for index, result in pool.imap_unordered(_call, list(enumerate(items))):
                done[index] = result
                while next_index in done:
                    yield done.pop(next_index)
                    next_index += 1
    finally:
        _TASK = None
