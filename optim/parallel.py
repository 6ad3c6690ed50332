"""Independent solves on forked worker processes (the side cases, the Pareto passes).

Forking shares whatever the parent has built (CasADi NLPs, caches) with the workers for free,
where spawning would rebuild it. Results come back in input order, so an outcome never depends
on the number of workers or on their scheduling.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from contextlib import contextmanager

_TASK = None  # the callable the forked workers inherit (closures do not pickle)
_IN_WORKER = False


def workers(n_tasks: int, wanted: int | None = None) -> int:
    """Processes for n_tasks: `wanted`, else one per available core; 1 where fork is unsafe."""
    if n_tasks < 2 or sys.platform != "linux" or _IN_WORKER:
        return 1  # fork is Linux-safe only; a worker does not fork again
    return max(1, min(wanted or len(os.sched_getaffinity(0)), n_tasks))


def ordered_map(task, items, n_workers: int):
    """Yield task(item) for every item, in item order, on n_workers forked processes.

    BLAS is held to one thread meanwhile: these are small factorisations, where extra threads
    only spin, and two workers on two cores must not oversubscribe them. If a worker dies
    (a crash in native code), the items it left are done here, in this process.
    """
    from threadpoolctl import threadpool_limits

    items = list(items)
    with threadpool_limits(limits=1), _casadi_blas_threads(1):
        if n_workers <= 1:
            yield from (task(item) for item in items)
            return
        yield from _forked(task, items, n_workers)


@contextmanager
def _casadi_blas_threads(n: int):
    """Hold the OpenBLAS that CasADi ships for MUMPS (libcasadi-tp-openblas, which
    threadpoolctl does not recognise) to n threads, restoring its count afterwards."""
    lib = _casadi_openblas()
    if lib is None:
        yield
        return
    before = lib.openblas_get_num_threads()
    lib.openblas_set_num_threads(n)
    try:
        yield
    finally:
        lib.openblas_set_num_threads(before)


def _casadi_openblas():
    """The loaded copy, looked up once it is found (ordered_map runs per solve)."""
    global _CASADI_BLAS
    if _CASADI_BLAS is None:
        _CASADI_BLAS = _find_casadi_openblas()
    return _CASADI_BLAS


_CASADI_BLAS = None


def _find_casadi_openblas():
    import ctypes
    import glob

    try:
        import casadi
    except ImportError:
        return None
    # the copy the IPOPT plugin loaded (by its soname, .so.0): another path to the same file
    # would be loaded as a second, unrelated library
    loaded = _mapped("libcasadi-tp-openblas")
    paths = loaded or sorted(glob.glob(os.path.join(os.path.dirname(casadi.__file__),
                                                    "libcasadi-tp-openblas.so.*")))
    if not paths:
        return None
    try:
        lib = ctypes.CDLL(paths[0])
        lib.openblas_get_num_threads.restype = ctypes.c_int
        return lib
    except (OSError, AttributeError):
        return None


def _mark_worker():
    global _IN_WORKER
    _IN_WORKER = True
    _die_with_parent()


_PARENT_PID = None  # the process that forks the pool


def _die_with_parent() -> None:
    """A pool worker dies with the process that forked it (Linux): killing that process (a
    service cancelling a job, kill -9) must not leave its workers waiting forever."""
    import ctypes
    import signal

    if sys.platform != "linux" or _PARENT_PID is None:
        return
    try:
        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != _PARENT_PID:  # it died before prctl took effect
        os._exit(1)


def _call(index):
    return _TASK(_ITEMS[index])


_ITEMS: list = []


def _forked(task, items, n_workers: int):
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    global _TASK, _ITEMS, _PARENT_PID
    _TASK, _ITEMS, _PARENT_PID = task, items, os.getpid()
    done: dict[int, object] = {}
    try:
        with ProcessPoolExecutor(n_workers, mp_context=mp.get_context("fork"),
                                 initializer=_mark_worker) as pool:
            futures = [pool.submit(_call, i) for i in range(len(items))]
            for i, future in enumerate(futures):
                try:
                    done[i] = future.result()
                except BrokenProcessPool:
                    break
                yield done[i]
    finally:
        _TASK, _ITEMS = None, []
    for i in range(len(done), len(items)):  # a worker died: finish here
        yield task(items[i])


def _mapped(name: str) -> list[str]:
    """Paths of loaded shared objects whose file name starts with `name` (Linux)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if name in line}
    except OSError:
        return []
    return sorted(p for p in paths if os.path.basename(p).startswith(name))
