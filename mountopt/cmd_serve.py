"""`mountopt serve`: the design-optimisation service (HTTP API, results page, job store, workers).

One process serves HTTP (uvicorn) and keeps N worker processes alive (a killed worker is
replaced; its job returns to the queue when its lease runs out). All state is in the data
folder: DATA/jobs.sqlite3 (WAL) and DATA/jobs/<id>/.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

TOKEN_ENV = "MOUNTOPT_TOKEN"


def add_arguments(parser):
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (default 127.0.0.1; any other needs a token)")
    parser.add_argument("--port", type=int, default=8000, help="port (default 8000; 0: any free)")
    parser.add_argument("--data", default="mountopt-data",
                        help="data folder: the job database and each job's files "
                        "(default ./mountopt-data)")
    parser.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    parser.add_argument("--token", help=f"require `Authorization: Bearer TOKEN` (default: "
                        f"${TOKEN_ENV}, if set)")
    parser.add_argument("--time-limit", type=float, default=900.0, metavar="SECONDS",
                        help="longest a job may run, and the default per job (default 900)")
    parser.add_argument("--queue-limit", type=int, default=1000,
                        help="queued jobs before submissions get 429 (default 1000)")
    parser.add_argument("--max-request-bytes", type=int, default=2 * 1024 * 1024,
                        help="largest request body (default 2 MiB)")
    parser.add_argument("--lease", type=float, default=30.0, metavar="SECONDS",
                        help="a worker's lease on its job, renewed every third of it; a killed "
                        "worker's job is requeued once it runs out (default 30)")
    parser.add_argument("--keep-days", type=float, metavar="DAYS",
                        help="delete finished jobs (record and files) this many days after "
                        "they finished (default: keep them)")
    parser.add_argument("--max-jobs", type=int, metavar="N",
                        help="keep at most N finished jobs, deleting the oldest (default: all)")
    parser.add_argument("--retention-interval", type=float, default=60.0, metavar="SECONDS",
                        help="how often --keep-days/--max-jobs are applied (default 60)")
    parser.add_argument("--allowed-host", action="append", default=[], metavar="NAME",
                        help="a name this server answers to in a request's Host and Origin, "
                        "besides the bound address and localhost (repeatable; `*`: any); "
                        "requests naming another host are refused (DNS rebinding)")
    parser.add_argument("--dask-scheduler", metavar="ADDRESS",
                        help="run jobs on this Dask distributed cluster (tcp://host:8786)")


def run(args) -> int:
    from mountopt.model.problem import ProblemError

    token = args.token or os.environ.get(TOKEN_ENV) or None
    _check_args(args, token, ProblemError)
    if args.dask_scheduler:
        _check_scheduler(args.dask_scheduler, ProblemError)
    sock = _bind(args.host, args.port, ProblemError)
    data = Path(args.data).resolve()
    workers = args.workers or len(os.sched_getaffinity(0))
    import uvicorn

    from mountopt.service.app import Settings, create_app
    from mountopt.service.hosts import default_allowed

    settings = Settings(data=data, token=token, queue_limit=args.queue_limit,
                        max_request_bytes=args.max_request_bytes, time_limit_s=args.time_limit,
                        workers=workers, dask_scheduler=args.dask_scheduler,
                        allowed_hosts=(*default_allowed(args.host), *args.allowed_host))
    app = create_app(settings)
    worker_argv = [sys.executable, "-m", "mountopt.service.worker", "--data", str(data),
                   "--lease", str(args.lease), "--parent-pid", str(os.getpid())]
    if args.dask_scheduler:
        worker_argv += ["--dask-scheduler", args.dask_scheduler]
    supervisor = Supervisor(worker_argv, workers)
    app.state.supervisor = supervisor
    host, port = sock.getsockname()[:2]
    print(f"mountopt serve: http://{_url_host(host)}:{port}/ (data {data}, {workers} workers"
          f"{', dask ' + args.dask_scheduler if args.dask_scheduler else ''}"
          f"{', token required' if token else ''})", file=sys.stderr, flush=True)
    supervisor.start()
    retention = Retention(app.state.store, args.keep_days, args.max_jobs,
                          args.retention_interval)
    retention.start()
    _warm_up_validation()
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    try:
        server.run(sockets=[sock])
    finally:
        retention.stop()
        supervisor.stop()
    return 0


def _warm_up_validation() -> None:
    """Submissions are validated as the command line validates files: import what that needs
    now, not in the first request."""
    from mountopt.optim import constraints, design  # noqa: F401 - imported for their cost
    from mountopt.service import jobspec
    from mountopt.service.worker import WARM_UP_PROBLEM

    jobspec.check_problem(WARM_UP_PROBLEM)


def _check_args(args, token, ProblemError) -> None:
    for key, value, ok in (("--workers", args.workers, args.workers is None or args.workers >= 1),
                           ("--time-limit", args.time_limit, args.time_limit > 0),
                           ("--queue-limit", args.queue_limit, args.queue_limit >= 1),
                           ("--lease", args.lease, args.lease > 0),
                           ("--keep-days", args.keep_days,
                            args.keep_days is None or args.keep_days > 0),
                           ("--max-jobs", args.max_jobs,
                            args.max_jobs is None or args.max_jobs >= 1),
                           ("--retention-interval", args.retention_interval,
                            args.retention_interval > 0),
                           ("--max-request-bytes", args.max_request_bytes,
                            args.max_request_bytes >= 1024)):
        if not ok:
            raise ProblemError("(command line)", key, value, "expected a positive number"
                               + (" of at least 1024" if key == "--max-request-bytes" else ""))
    if not _loopback(args.host) and not token:
        raise ProblemError("(command line)", "--host", args.host,
                           "not a loopback address: anyone who can reach it could run jobs; "
                           f"set a token (--token or ${TOKEN_ENV}) to bind it, or keep "
                           "127.0.0.1")


def _check_scheduler(address: str, ProblemError) -> None:
    """Refuse to start on a cluster that cannot be reached (the workers would only fail)."""
    try:
        from distributed import Client
    except ImportError:
        raise ProblemError("(command line)", "--dask-scheduler", address,
                           "needs the `distributed` package: pip install 'mountopt[dask]'") \
            from None
    try:
        Client(address, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False).close()
    except (OSError, TimeoutError, ValueError) as exc:
        raise ProblemError("(command line)", "--dask-scheduler", address,
                           f"cannot reach the Dask scheduler ({type(exc).__name__}: {exc}); "
                           "expected the address of a running one, e.g. tcp://host:8786") \
            from None


SCHEDULER_TIMEOUT_S = 5


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _bind(host: str, port: int, ProblemError) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto IPPROTO_TCP: asyncio sets TCP_NODELAY only on sockets that say they are TCP;
    # without it a keep-alive client waits ~40 ms per answer (Nagle vs delayed ACK)
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((host, port))
    except (OSError, OverflowError) as exc:
        sock.close()
        raise ProblemError("(command line)", "--host/--port", f"{host}:{port}",
                           f"cannot listen there ({getattr(exc, 'strerror', None) or exc}); "
                           "expected a free port on an address of this machine") from None
    sock.listen(128)
    sock.set_inheritable(False)
    return sock


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


class Retention:
    """Applies --keep-days / --max-jobs at start and every `every_s` (a thread of the server;
    the store's purge is one transaction a job, safe beside the workers)."""

    def __init__(self, store, keep_days: float | None, max_jobs: int | None, every_s: float):
        self.store, self.keep_days, self.max_jobs, self.every_s = store, keep_days, max_jobs, \
            every_s
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="retention", daemon=True)

    def start(self) -> None:
        if self.keep_days is not None or self.max_jobs is not None:
            self._thread.start()

    def _loop(self) -> None:
        from mountopt.service.logs import log

        while not self._halt.is_set():
            try:
                deleted = self.store.prune(self.keep_days, self.max_jobs)
            except Exception as exc:  # noqa: BLE001 - a busy database: try again next time
                log("retention_failed", error=f"{type(exc).__name__}: {exc}")
            else:
                if deleted:
                    log("retention", deleted=deleted, keep_days=self.keep_days,
                        max_jobs=self.max_jobs)
            self._halt.wait(self.every_s)

    def stop(self) -> None:
        self._halt.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)


class Supervisor:
    """Keeps n worker processes running: one that dies (killed, crashed) is started again.

    A worker says `worker ... ready` on stderr once it can take jobs; the supervisor forwards
    each worker's stderr to its own and watches for that line. A slot whose worker died
    CRASH_LOOP times in a row before it was ready is crash-looping (an import error, a bad
    data folder): `health()` then says so, with the worker's last stderr line, and /healthz
    answers 503.
    """

    RESTART_GAP_S = 1.0  # a worker that keeps dying at start must not spin
    CRASH_LOOP = 3  # deaths before ready, in a row, that make a slot unhealthy

    def __init__(self, argv: list[str], n: int):
        self.argv, self.n = argv, n
        self.procs: list[subprocess.Popen | None] = [None] * n
        self._started = [0.0] * n
        self._ready = [False] * n
        self._early_deaths = [0] * n  # consecutive deaths before ready, per slot
        self._restarts = 0
        self._last_exit: list[tuple[int, str] | None] = [None] * n  # (code, last stderr line)
        self._last_line = [""] * n
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="worker-supervisor", daemon=True)
        self._lock = threading.Lock()

    @property
    def restarts(self) -> int:
        """Workers started again after one died (for /metrics)."""
        return self._restarts

    def start(self) -> None:
        self._thread.start()

    def pids(self) -> list[int]:
        with self._lock:
            return [p.pid for p in self.procs if p is not None and p.poll() is None]

    def health(self) -> dict:
        """{healthy, ready, restarts, problem}: problem is None or why the workers are not
        able to run jobs."""
        with self._lock:
            ready = sum(1 for i, p in enumerate(self.procs)
                        if p is not None and p.poll() is None and self._ready[i])
            looping = [i for i in range(self.n) if self._early_deaths[i] >= self.CRASH_LOOP]
            problem = None
            if looping:
                i = looping[0]
                code, line = self._last_exit[i] or (None, "")
                problem = (f"{len(looping)} of {self.n} worker(s) cannot start: worker {i} "
                           f"exited {self._early_deaths[i]} times in a row before it was ready "
                           f"(last exit code {code}{': ' + line if line else ''}); see the "
                           "server's stderr")
            return {"healthy": problem is None, "ready": ready, "restarts": self._restarts,
                    "problem": problem}

    def _loop(self) -> None:
        # workers are started from this thread, which lives as long as the server: their
        # PR_SET_PDEATHSIG fires when it (the server) goes
        while not self._halt.is_set():
            with self._lock:
                for i, proc in enumerate(self.procs):
                    if proc is not None and proc.poll() is not None and \
                            self._last_exit[i] is None:
                        self._record_exit(i, proc)
                    if (proc is None or proc.poll() is not None) and \
                            time.monotonic() - self._started[i] > self.RESTART_GAP_S:
                        if proc is not None:
                            self._restarts += 1
                            _log_restart(proc)
                        self._spawn(i)
            self._halt.wait(0.2)

    def _spawn(self, i: int) -> None:
        proc = subprocess.Popen(self.argv, preexec_fn=_die_with_parent,
                                stdin=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                env=_worker_env())
        self.procs[i], self._started[i] = proc, time.monotonic()
        self._ready[i], self._last_exit[i], self._last_line[i] = False, None, ""
        threading.Thread(target=self._forward, args=(i, proc), daemon=True,
                         name=f"worker-{i}-stderr").start()

    def _record_exit(self, i: int, proc: subprocess.Popen) -> None:
        # the stderr thread may still be reading the last lines: give it a moment
        deadline = time.monotonic() + 0.5
        while proc.stderr is not None and not proc.stderr.closed and \
                time.monotonic() < deadline:
            time.sleep(0.02)
        self._last_exit[i] = (proc.returncode, self._last_line[i])
        self._early_deaths[i] = 0 if self._ready[i] else self._early_deaths[i] + 1

    def _forward(self, i: int, proc: subprocess.Popen) -> None:
        """Copy a worker's stderr to the server's, noting its `ready` line and its last line."""
        with contextlib.suppress(OSError, ValueError):
            for raw in proc.stderr:
                line = raw.decode(errors="replace")
                sys.stderr.write(line)
                sys.stderr.flush()
                text = line.strip()
                if text and self.procs[i] is proc:  # not a replaced worker's last job
                    self._last_line[i] = text[:300]
                    if text.startswith("worker ") and text.endswith(" ready"):
                        self._ready[i] = True
                        self._early_deaths[i] = 0
        with contextlib.suppress(OSError):
            proc.stderr.close()

    def stop(self, grace_s: float = 10.0) -> None:
        self._halt.set()
        self._thread.join(timeout=5)
        with self._lock:
            procs = [p for p in self.procs if p is not None]
            for p in procs:  # SIGTERM: a worker gives its job back to the queue and exits
                with contextlib.suppress(ProcessLookupError):
                    p.terminate()
            deadline = time.monotonic() + grace_s
            for p in procs:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


def _log_restart(proc) -> None:
    from mountopt.service.logs import log

    log("worker_restarted", pid=proc.pid, exit_code=proc.returncode)


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_env() -> dict:
    """One BLAS thread per worker (unless the user set it): the workers already fill the
    cores, and the matrices are small; extra BLAS threads would only spin against each other."""
    return {**{k: "1" for k in BLAS_THREADS}, **os.environ}


def _die_with_parent() -> None:
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
