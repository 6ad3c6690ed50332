"""Where independent tasks run: in this process, on local processes, or on a Dask cluster.

Every flavour has the same two calls: `map(task, specs)` (results in spec order) and
`submit(task, spec)`, a future with `done()`, `result(timeout)` and `cancel()`. A task is a
module-level function of one plain-data spec (dicts, lists, numbers, strings); seeds travel
inside the specs, so a result never depends on which executor ran it. Tasks build their CasADi
and cvxpy objects themselves: nothing heavy is pickled, and only specs and plain results cross
a process boundary.

    run_batch(task, specs)                                  # local processes
    run_batch(task, specs, executor=Serial())               # here, one after the other
    run_batch(task, specs, executor=Dask("tcp://host:8786"))
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Callable, Iterable
from typing import Any, Protocol

Task = Callable[[Any], Any]


class TaskFuture(Protocol):
    def done(self) -> bool: ...
    def result(self, timeout: float | None = None) -> Any: ...
    def cancel(self) -> bool: ...


class Executor(Protocol):
    remote: bool  # tasks may run on another machine: they cannot write into local folders

    def map(self, task: Task, specs: Iterable) -> list: ...
    def submit(self, task: Task, spec) -> TaskFuture: ...
    def close(self) -> None: ...


class _Closing:
    """`with executor:` closes it at the end (a no-op where there is nothing to release)."""

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class TaskDied(RuntimeError):
    """The process running a task ended without a result (killed, or a crash in native code),
    or, on Dask, the worker or scheduler running it was lost."""

    def __init__(self, exitcode: int | None, message: str | None = None):
        self.exitcode = exitcode
        how = f"signal {-exitcode}" if exitcode is not None and exitcode < 0 else \
            f"exit code {exitcode}"
        super().__init__(message or f"the task's process ended without a result ({how})")


class TaskCancelled(RuntimeError):
    pass


def run_batch(task: Task, specs: Iterable, *, executor: Executor | None = None) -> list:
    """task(spec) for every spec, in spec order; by default on local processes."""
    if executor is not None:
        return executor.map(task, specs)
    with LocalProcesses() as ex:
        return ex.map(task, specs)


# ----------------------------------------------------------------------------- serial


class _Done:
    def __init__(self, fn, spec):
        try:
            self._value, self._error = fn(spec), None
        except Exception as exc:  # kept for result(), as a future would
            self._value, self._error = None, exc

    def done(self) -> bool:
        return True

    def result(self, timeout=None):
        if self._error is not None:
            raise self._error
        return self._value

    def cancel(self) -> bool:
        return False

    def wait(self, timeout: float) -> bool:
        return True


def wait(future, timeout: float) -> bool:
    """Block until a future of any flavour is done, or `timeout` has passed."""
    if hasattr(future, "wait"):
        return future.wait(timeout)
    import time

    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        time.sleep(min(0.01, timeout))
    return future.done()


class Serial(_Closing):
    """Tasks run here, one after the other (debugging, or a single small job)."""

    remote = False

    def map(self, task, specs):
        return [task(s) for s in specs]

    def submit(self, task, spec):
        return _Done(task, spec)



# ---------------------------------------------------------------------- local processes


class ProcessFuture:
    """One task on its own forked process. Forking from a warm parent keeps its imports
    (numpy, CasADi, matplotlib) for free; `cancel()` kills the process group at once, which is
    how a running task is stopped (a time limit, a cancelled job). The child dies with the
    process that forked it (Linux PR_SET_PDEATHSIG), so nothing outlives a killed parent."""

    def __init__(self, task: Task, spec):
        ctx = mp.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(task, spec, send, os.getpid()),
                                 daemon=False)
        self._proc.start()
        send.close()
        self._outcome: tuple | None = None
        self._cancelled = False

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def _poll(self, timeout: float | None) -> bool:
        if self._outcome is not None:
            return True
        if self._recv.poll(timeout):
            try:
                self._outcome = self._recv.recv()
            except (EOFError, OSError):  # died after opening the pipe, before a result
                self._proc.join()
                self._outcome = ("died", self._proc.exitcode)
        elif not self._proc.is_alive():
            self._proc.join()
            if self._recv.poll(0):
                return self._poll(0)
            self._outcome = ("died", self._proc.exitcode)
        if self._outcome is not None:
            self._proc.join()
            self._recv.close()
            return True
        return False

    def done(self) -> bool:
        return self._poll(0)

    def wait(self, timeout: float) -> bool:
        """Block until the task has ended or `timeout` has passed; True once it has ended."""
        return self._poll(timeout)

    def result(self, timeout: float | None = None):
        if not self._poll(timeout):
            raise TimeoutError("the task is still running")
        kind, value = self._outcome
        if self._cancelled:
            raise TaskCancelled("the task was cancelled")
        if kind == "ok":
            return value
        if kind == "error":
            raise value
        raise TaskDied(value)

    def cancel(self) -> bool:
        if self._outcome is not None:
            return False
        self._cancelled = True
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self._proc.pid, signal.SIGKILL)
        self._proc.join()
        self._outcome = ("died", self._proc.exitcode)
        self._recv.close()
        return True


def _child(task, spec, send, parent_pid: int):
    os.setpgid(0, 0)  # its own group: cancel() also reaches the processes it forks
    _die_with_parent(parent_pid)
    try:
        outcome = ("ok", task(spec))
    except BaseException as exc:  # reported to the parent, which decides
        outcome = ("error", exc)
    try:
        send.send(outcome)
    except Exception as exc:  # an unpicklable result or error: say so instead
        send.send(("error", RuntimeError(f"the task's result could not be sent back: {exc}")))
    send.close()
    os._exit(0)


def _die_with_parent(parent_pid: int) -> None:
    if sys.platform != "linux":
        return
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


class LocalProcesses(_Closing):
    """Tasks on forked processes of this machine, at most `workers` at once (default: one per
    available core). Forked, not spawned: the children start with the parent's imports."""

    remote = False

    def __init__(self, workers: int | None = None):
        self.workers = workers or len(os.sched_getaffinity(0))

    def map(self, task, specs):
        specs = list(specs)
        results: list = [None] * len(specs)
        running: dict[int, ProcessFuture] = {}
        pending = iter(range(len(specs)))
        try:
            for i in pending:
                while len(running) >= self.workers:
                    self._reap(running, results)
                running[i] = ProcessFuture(task, specs[i])
            while running:
                self._reap(running, results)
        finally:
            for f in running.values():
                f.cancel()
        return results

    @staticmethod
    def _reap(running: dict, results: list) -> None:
        import time

        while True:
            for i, f in list(running.items()):
                if f.done():
                    del running[i]
                    results[i] = f.result()
                    return
            time.sleep(0.005)

    def submit(self, task, spec) -> ProcessFuture:
        return ProcessFuture(task, spec)



# ------------------------------------------------------------------------------- Dask


class Dask(_Closing):
    """Tasks on a Dask distributed cluster (`distributed` is imported only here). Give the
    scheduler's address, or an existing `distributed.Client`."""

    remote = True

    def __init__(self, address_or_client, warm_up: bool = False):
        from distributed import Client

        if isinstance(address_or_client, Client):
            self.client, self._owned = address_or_client, False
        else:
            self.client, self._owned = Client(address_or_client, set_as_default=False), True
        if warm_up:  # the service's workers: every Dask worker, and each restarted one
            self.client.register_plugin(_warm_up_plugin(), name="mountopt-warm-up")

    def map(self, task, specs):
        futures = self.client.map(task, list(specs), pure=False)
        return self.client.gather(futures)

    def submit(self, task, spec) -> DaskFuture:
        return DaskFuture(self.client, self.client.submit(task, spec, pure=False))

    def close(self):
        if self._owned:
            self.client.close()


class DaskFuture:
    """A task on the cluster. `cancel()` stops it where it runs: a Dask worker cannot interrupt
    a task's thread (IPOPT, a LAPACK call), so the worker process that runs it is killed and
    its nanny starts a new one (other tasks it was running are lost with it: the scheduler
    reruns them, or their jobs are requeued). A worker or scheduler lost under the task is
    TaskDied, as a local process's death is."""

    RESTART_TIMEOUT_S = 60

    def __init__(self, client, future):
        self.client, self.future = client, future
        self._cancelled = False

    def done(self) -> bool:
        return self.future.done()

    def result(self, timeout: float | None = None):
        from concurrent.futures import CancelledError

        from distributed import KilledWorker
        from distributed.comm import CommClosedError

        if self._cancelled:
            raise TaskCancelled("the task was cancelled")
        try:
            return self.future.result(timeout=timeout)
        except KilledWorker as exc:
            raise TaskDied(None, f"the Dask workers running the task were lost ({exc})") \
                from None
        except (CancelledError, CommClosedError) as exc:  # not ours: the scheduler went away
            raise TaskDied(None, f"the Dask scheduler lost the task ({type(exc).__name__}: "
                           f"{exc})") from None

    def running_on(self) -> list[str]:
        """Addresses of the Dask workers processing the task now."""
        with contextlib.suppress(Exception):  # the scheduler gone: nothing to ask
            return [w for w, keys in self.client.processing().items()
                    if self.future.key in keys]
        return []

    def cancel(self) -> bool:
        if self.future.done():
            return False
        self._cancelled = True
        workers = self.running_on()
        with contextlib.suppress(Exception):
            self.client.cancel(self.future, force=True)
        if workers:  # in the background: the caller records the cancel at once
            import threading

            threading.Thread(target=self._stop_workers, args=(workers,), daemon=True,
                             name="dask-stop").start()
        return True

    def _stop_workers(self, workers: list[str]) -> None:
        """End the worker processes at once (SIGKILL, sent from the worker's own event loop,
        which answers while its task thread computes); their nannies start new ones. A worker
        without a nanny would not come back: it is asked to restart, which it refuses, and
        its task runs to its end (its result is dropped)."""
        with contextlib.suppress(Exception):
            info = self.client.scheduler_info(n_workers=-1)["workers"]
            nannied = [w for w in workers if info.get(w, {}).get("nanny")]
            if nannied:
                self.client.run(_kill_this_process, workers=nannied, wait=False)
            rest = [w for w in workers if w not in nannied]
            if rest:
                self.client.restart_workers(rest, timeout=self.RESTART_TIMEOUT_S,
                                            raise_for_error=False)


async def _kill_this_process() -> None:  # a coroutine: run(wait=False) takes no other
    os.kill(os.getpid(), signal.SIGKILL)


def _warm_up_plugin():
    """A Dask worker plugin: import the commands and their backends in the background as a
    worker starts (again, after a cancel restarted it), so its next job starts warm."""
    from distributed import WorkerPlugin

    class WarmUp(WorkerPlugin):
        name = "mountopt-warm-up"

        def setup(self, worker=None):
            import threading

            threading.Thread(target=_import_commands, daemon=True,
                             name="mountopt-warm-up").start()

    return WarmUp()


def _import_commands() -> None:
    import importlib

    with contextlib.suppress(Exception):  # a warm-up only: a job reports its own errors
        from mountopt import cli

        for command in cli._available():
            importlib.import_module(cli._module_name(command))
        for name in ("casadi", "cvxpy", "scipy.optimize", "matplotlib.pyplot"):
            with contextlib.suppress(ImportError):
                importlib.import_module(name)
