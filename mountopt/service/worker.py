"""A worker process: claims jobs from the store, runs each through the executor layer and
records the outcome. `python -m mountopt.service.worker --data DIR` (started by `serve`).

Each job runs as one executor task: on local processes, a process forked from this warm
worker (imports paid once, at start) that can be killed for a time limit or a cancel; with
`--dask-scheduler`, a task on the cluster whose files come back inside its outcome. While
it runs, the worker renews the job's lease; if the worker is killed, the lease runs out and
another worker takes the job.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import secrets
import shutil
import signal
import socket
import sys
import time
from pathlib import Path

from mountopt.executor import TaskDied
from mountopt.executor import wait as executor_wait
from mountopt.service import runner
from mountopt.service.logs import log
from mountopt.service.store import Job, Store

TICK_S = 0.02  # longest wait for a running job before looking at its lease and flags
IDLE_S = 0.01  # how often an idle worker looks for a job (a cheap read)
CANCEL_S = 0.25  # how often a running job's cancel flag is read

_stop = False


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="mountopt-worker")
    p.add_argument("--data", required=True)
    p.add_argument("--lease", type=float, default=30.0)
    p.add_argument("--max-attempts", type=int, default=3)
    p.add_argument("--dask-scheduler")
    p.add_argument("--parent-pid", type=int)
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, _on_term)
    signal.signal(signal.SIGINT, _on_term)
    os.environ.setdefault("MPLBACKEND", "Agg")
    store = Store(args.data)
    executor = _executor(args.dask_scheduler)
    if not executor.remote:
        _warm_up()
    worker = f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(3)}"
    print(f"worker {worker} ready", file=sys.stderr, flush=True)
    try:
        while not _stop and _parent_alive(args.parent_pid):
            job = store.claim(worker, args.lease, args.max_attempts) if _work_waiting(store) \
                else None
            if job is None:
                time.sleep(IDLE_S)
                continue
            run(store, executor, job, worker, args.lease, args.max_attempts)
    finally:
        executor.close()
    return 0


def run(store: Store, executor, job: Job, worker: str, lease_s: float,
        max_attempts: int) -> None:
    """Run one claimed job to its end (or until this worker stops holding it)."""
    attempt_dir = store.job_dir(job.id) / f"attempt-{job.attempt}"
    shutil.rmtree(attempt_dir, ignore_errors=True)
    attempt_dir.mkdir(parents=True)
    spec = {"command": job.command, "problem": job.problem, "options": job.options,
            "inputs": job.inputs, "job_dir": None if executor.remote else str(attempt_dir),
            "own_process": True}
    start = time.monotonic()
    log("job_started", job_id=job.id, worker=worker, attempt=job.attempt, command=job.command)
    future = executor.submit(runner.execute, spec)
    beat, look = start + lease_s / 3, start

    def finish(status, exit_code=None, message=None, ran=False):
        """Record the end; the attempt's files become the job's only if the command ran to
        its end (a stopped job's partial files are dropped)."""
        recorded = store.finish(job.id, worker, job.attempt, status, exit_code, message,
                                attempt_dir if ran else None)
        _discard(attempt_dir)
        log("job_finished", job_id=job.id, worker=worker, attempt=job.attempt, status=status,
            exit_code=exit_code, seconds=round(time.monotonic() - start, 3),
            recorded=recorded, message=(message or "")[:300] or None)

    while not executor_wait(future, TICK_S):
        now = time.monotonic()
        if _stop:
            future.cancel()
            store.release(job.id, worker, job.attempt)
            _discard(attempt_dir)
            return
        if now - start > job.time_limit_s:
            future.cancel()
            finish("failed", None, f"error: the job's time limit of {job.time_limit_s:g} s "
                   f"was exceeded; `{job.command}` was stopped")
            return
        cancel = False
        if now >= look:  # a cancel is honoured within CANCEL_S, not at the next heartbeat
            look = now + CANCEL_S
            cancel = store.cancel_requested(job.id)
        if now >= beat:
            beat = now + lease_s / 3
            owned, cancel = store.heartbeat(job.id, worker, job.attempt, lease_s,
                                            runner.read_progress(attempt_dir))
            if not owned:  # taken over (this worker stalled past its lease): not ours to finish
                future.cancel()
                _discard(attempt_dir)
                return
        if cancel:
            future.cancel()
            finish("cancelled", None, "cancelled on request")
            return
    try:
        outcome = future.result()
    except TaskDied as exc:  # the job's own process died (native crash, out of memory)
        if job.attempt < max_attempts:
            store.release(job.id, worker, job.attempt, count_attempt=True)
            _discard(attempt_dir)
            log("job_requeued", job_id=job.id, worker=worker, attempt=job.attempt,
                reason=str(exc))
        else:
            finish("failed", None, f"error: {exc}")
        return
    except Exception as exc:  # noqa: BLE001 - e.g. a Dask worker lost: the job fails, says why
        finish("failed", None, f"error: the job could not run: {type(exc).__name__}: {exc}")
        return
    _write_outcome(attempt_dir, outcome)
    store.heartbeat(job.id, worker, job.attempt, lease_s, runner.read_progress(attempt_dir))
    # the command ran to its end and printed its payload: a design that misses a target (exit
    # 1) or a certified-infeasible check (3) is an answer; an input error (2) or a crash is not
    done = outcome.payload.strip() != "" and outcome.exit_code in (0, 1, 3)
    finish("succeeded" if done else "failed", outcome.exit_code, outcome.message or None,
           ran=True)


def _write_outcome(attempt_dir: Path, outcome) -> None:
    for name, data in outcome.files.items():  # a remote run's files
        path = (attempt_dir / name).resolve()
        if path.is_relative_to(attempt_dir.resolve()):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    (attempt_dir / "stdout.json").write_text(outcome.payload, encoding="utf-8")
    (attempt_dir / "stderr.txt").write_text(outcome.log, encoding="utf-8")
    (attempt_dir / "outcome.json").write_text(json.dumps(outcome.to_dict() | {
        "payload": None, "log": None}), encoding="utf-8")


def _discard(attempt_dir: Path) -> None:
    shutil.rmtree(attempt_dir, ignore_errors=True)  # gone already when it became the run


def _work_waiting(store: Store) -> bool:
    """A cheap read before taking the write lock to claim."""
    with store._read() as db:
        return db.execute("SELECT 1 FROM jobs WHERE status = 'queued' OR (status = 'running' "
                          "AND lease_until < ?) LIMIT 1", (time.time(),)).fetchone() is not None


def _executor(dask_scheduler: str | None):
    from mountopt import executor

    return executor.Dask(dask_scheduler, warm_up=True) if dask_scheduler else \
        executor.LocalProcesses()


WARM_UP_PROBLEM = """
name: warm_up
bodies:
  engine: {mass_kg: 120, cg_mm: [0, 0, 0], inertia_kg_m2: [4, 5, 4]}
elements:
  front: {body: engine, point_mm: [300, 100, 0], rates_n_per_mm: [100, 100, 100]}
  rear: {body: engine, point_mm: [-200, 100, 50], rates_n_per_mm: [100, 100, 100]}
  side: {body: engine, point_mm: [0, -250, 0], rates_n_per_mm: [100, 100, 100]}
"""


def _warm_up() -> None:
    """Import the commands and their backends, and run one tiny `modes` (plots included)
    here, once: every job forked from this worker then starts warm."""
    import importlib
    import tempfile

    from mountopt import cli

    for command in cli._available():  # every command module, imported once here
        importlib.import_module(cli._module_name(command))
    for name in ("casadi", "cvxpy", "scipy.optimize", "matplotlib.pyplot"):
        try:
            __import__(name)
        except ImportError:
            pass
    with tempfile.TemporaryDirectory(prefix="mountopt-warm-") as tmp:
        runner.run_job("modes", WARM_UP_PROBLEM, [], Path(tmp))
    # what is here now is shared with every forked job: keep the collector off it, or the
    # children copy every page it touches
    gc.collect()
    gc.freeze()


def _parent_alive(pid: int | None) -> bool:
    return pid is None or os.getppid() == pid


def _on_term(_signum, _frame):
    global _stop
    _stop = True


if __name__ == "__main__":
    sys.exit(main())
