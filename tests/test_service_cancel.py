"""Cancel stops the work, on every executor: the job's process (local) or the Dask worker
process running it (restarted by its nanny) stops using the CPU. A Dask worker killed under a
job: the job is requeued under its lease and finishes exactly once.

CPU is measured with psutil (a dependency of distributed) on the processes that can run a job:
the server's worker processes and their children (local), the cluster's worker processes
(Dask). 'Computing' is 0.5 CPU-seconds used (however loaded the shared machine is), 'idle'
under 0.1 of a core over a 0.5 s window."""

from __future__ import annotations

import contextlib
import os
import signal
import time

import psutil
import pytest
from service_helpers import Server, assert_nothing_left, job_body, wait_final, wait_for

IDLE_CORES = 0.1
WINDOW_S = 0.5


def _cpu_seconds(procs: list[psutil.Process]) -> float:
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:  # ended meanwhile: its time no longer grows
            pass
    return total


def _cores_used(find) -> float:
    """Cores used over WINDOW_S by the processes `find()` returns (looked up at both ends, so a
    process started in the window counts from its start)."""
    before = {p.pid: p for p in find()}
    t0 = {pid: _cpu_seconds([p]) for pid, p in before.items()}
    time.sleep(WINDOW_S)
    used = 0.0
    for p in find():
        now = _cpu_seconds([p])
        if p.pid in t0:
            used += now - t0[p.pid]
        else:
            used += now  # started within the window
    return used / WINDOW_S


def _wait_working(find, cpu_s: float = 0.5, timeout_s: float = 120) -> None:
    """Until the processes `find()` returns have used `cpu_s` of CPU more than now: the job is
    computing (a rate would depend on how busy the shared machine is; this does not)."""
    base = {p.pid: _cpu_seconds([p]) for p in find()}
    wait_for(lambda: sum(_cpu_seconds([p]) - base.get(p.pid, 0.0) for p in find()) >= cpu_s,
             timeout_s, "the job computing", every_s=0.2)


def _wait_idle(find, timeout_s: float) -> float:
    start = time.monotonic()
    deadline = start + timeout_s
    while time.monotonic() < deadline:
        if _cores_used(find) < IDLE_CORES:
            return time.monotonic() - start
    raise AssertionError(f"still using the CPU {timeout_s} s after the cancel")


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _running(http, jid):
    return wait_for(lambda: (j := http.get(f"/v1/jobs/{jid}").json())["status"] == "running"
                    and j, 60, "job running")


def _events(http, jid):
    return [e["event"] for e in http.get(f"/v1/jobs/{jid}/events").json()["events"]]


# ------------------------------------------------------------------------- local processes


def test_cancel_on_local_processes_leaves_the_cpu_idle(tmp_path):
    server = Server(tmp_path / "data", workers=1)
    try:
        server.start()

        def workers():
            return [c for pid in _worker_pids(server) for c in
                    [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]]

        with server.client() as http:
            jid = http.post("/v1/jobs", json=job_body("solve")).json()["id"]
            _running(http, jid)
            _wait_working(workers)
            t = time.monotonic()
            assert http.delete(f"/v1/jobs/{jid}").status_code == 202
            assert wait_final(http, jid, 30)["status"] == "cancelled"
            idle_s = _wait_idle(workers, 30)
            print(f"\nlocal: cancel → cancelled + CPU idle in {time.monotonic() - t:.2f} s "
                  f"(idle check {idle_s:.2f} s after 'cancelled')")
            worker_pid = _worker_pids(server)[0]
            assert psutil.Process(worker_pid).children(recursive=True) == []  # job killed
            nxt = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
            assert wait_final(http, nxt, 60)["status"] == "succeeded"
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")


def _worker_pids(server) -> list[int]:
    with server.client() as http:
        return http.get("/healthz").json()["worker_pids"]


# -------------------------------------------------------------------------------- Dask


@pytest.fixture(scope="module")
def cluster():
    import dask
    from distributed import Client, LocalCluster

    # a task whose worker dies is not rerun by the scheduler: the service requeues its job
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=":0") as lc, \
                Client(lc, set_as_default=False) as client:
            yield lc, client


def _final_with_a_worker(http, job_id: str, lc, client, timeout_s: float) -> dict:
    """wait_final, with the cluster kept at one worker as a cluster manager keeps it: a nanny
    restarting a killed worker can close for good and take the worker with it (the open race
    dask/distributed#7312, seen here under load), which leaves the retry no worker to run on.
    That is the cluster's loss, not the service's; the service's requeue is what is tested."""
    from distributed.core import Status

    deadline = time.monotonic() + timeout_s
    gone_since = None
    while time.monotonic() < deadline:
        job = http.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        lost = all(w.status in (Status.closed, Status.failed) for w in lc.workers.values())
        gone_since = (gone_since or time.monotonic()) if lost else None
        if gone_since is not None and time.monotonic() - gone_since > NANNY_GONE_S:
            lc.scale(0)
            lc.sync(lc._correct_state)  # the closed nanny dropped, then a new one started
            lc.scale(1)
            client.wait_for_workers(1, timeout=120)
            gone_since = None
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} not finished in {timeout_s} s: {job}")


NANNY_GONE_S = 10.0  # a nanny restarting its worker is back well within this


def _dask_workers(client):
    def find():
        try:  # a worker being killed answers with an error, or not at all: not counted
            pids = client.run(os.getpid, on_error="ignore").values()
        except (OSError, TimeoutError):  # CommClosedError is an OSError
            return []
        return [psutil.Process(pid) for pid in pids
                if isinstance(pid, int) and psutil.pid_exists(pid)]
    return find


def test_cancel_on_dask_stops_the_work(cluster, tmp_path):
    lc, client = cluster
    server = Server(tmp_path / "data", "--dask-scheduler", lc.scheduler_address, workers=1)
    find = _dask_workers(client)
    try:
        server.start()
        with server.client() as http:
            jid = http.post("/v1/jobs", json=job_body("solve")).json()["id"]
            _running(http, jid)
            _wait_working(find)
            old = {p.pid for p in find()}
            t = time.monotonic()
            assert http.delete(f"/v1/jobs/{jid}").status_code == 202
            job = wait_final(http, jid, 90)
            cancelled_s = time.monotonic() - t
            assert job["status"] == "cancelled", job
            # the process that ran the solve is gone, a new one took its place, and the
            # cluster settles idle (the new worker's warm-up imports included)
            wait_for(lambda: not any(_alive(pid) for pid in old), 60, "the old worker gone")
            killed_s = time.monotonic() - t
            wait_for(lambda: {p.pid for p in find()} - old, 60, "the worker restarted")
            idle_s = _wait_idle(find, 60)
            total_s = time.monotonic() - t
            # the next job runs on the restarted worker, to its end
            t2 = time.monotonic()
            nxt = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
            assert wait_final(http, nxt, 120)["status"] == "succeeded"
            print(f"\ndask: cancel → 'cancelled' {cancelled_s:.2f} s, the worker process "
                  f"that ran it gone {killed_s:.2f} s, restarted worker idle {total_s:.2f} s "
                  f"(idle check {idle_s:.2f} s); next modes job {time.monotonic() - t2:.2f} s")
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")


def test_a_killed_dask_worker_requeues_the_job_which_finishes_once(cluster, tmp_path):
    lc, client = cluster
    server = Server(tmp_path / "data", "--dask-scheduler", lc.scheduler_address, workers=1)
    find = _dask_workers(client)
    try:
        server.start()
        with server.client() as http:
            jid = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
            reference = wait_final(http, jid, 120)
            assert reference["status"] == "succeeded"
            expected = http.get(f"/v1/jobs/{jid}/result").json()

            jid = http.post("/v1/jobs", json=job_body("solve")).json()["id"]
            _running(http, jid)
            _wait_working(find)
            for p in find():
                os.kill(p.pid, signal.SIGKILL)
            job = _final_with_a_worker(http, jid, lc, client, 600)
            assert job["status"] == "succeeded", job
            # requeued once; once more if the retry reached the dying worker before the
            # scheduler had removed it (allowed-failures 0: that task fails too)
            events = _events(http, jid)
            assert 2 <= job["attempts"] <= 3, (job, events)
            assert events.count("requeued") == job["attempts"] - 1
            assert events.count("claimed") == job["attempts"]
            assert events.count("succeeded") == 1 and events[-1] == "succeeded"
            result = http.get(f"/v1/jobs/{jid}/result").json()
            assert result["status"] == "optimal"
            # the cluster still answers, and gives what it gave before the kill
            again = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
            assert wait_final(http, again, 120)["status"] == "succeeded"
            assert http.get(f"/v1/jobs/{again}/result").json()["modes"] == expected["modes"]
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")


@pytest.mark.slow
def test_a_lost_dask_scheduler_requeues_the_job_which_finishes_once(tmp_path):
    """The scheduler killed mid-job (its workers end with it, as `dask worker` does): the
    job's future is lost, the job is requeued under its lease, and once a scheduler and a
    worker are back at the same address it runs again and finishes, once."""
    import socket
    import subprocess
    import sys

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs: list[subprocess.Popen] = []

    def start(argv, name):
        log = open(tmp_path / f"{name}-{len(procs)}.log", "wb")
        procs.append(subprocess.Popen(argv, stdout=log, stderr=log, start_new_session=True,
                                      cwd=tmp_path))
        return procs[-1]

    def scheduler():
        return start([*dask, "--host", "127.0.0.1", "--port", str(port),
                      "--dashboard-address", ":0"], "scheduler")

    def worker():
        return start([sys.executable, "-m", "distributed.cli.dask_worker", address,
                      "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                      "--dashboard-address", ":0"], "worker")

    server = Server(tmp_path / "data", "--dask-scheduler", address, workers=1)
    try:
        first = scheduler()
        worker()
        from distributed import Client

        with Client(address, timeout=60, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=120)
        server.start()
        with server.client() as http:
            jid = http.post("/v1/jobs", json=job_body("solve")).json()["id"]
            _running(http, jid)
            time.sleep(2.0)
            os.killpg(first.pid, signal.SIGKILL)
            first.wait(timeout=30)
            wait_for(lambda: "requeued" in _events(http, jid), 120, "the job requeued")
            scheduler()
            worker()
            job = wait_final(http, jid, 600)
            assert job["status"] == "succeeded", job
            assert job["attempts"] == 2
            events = _events(http, jid)
            assert events.count("requeued") == 1 and events.count("claimed") == 2
            assert events.count("succeeded") == 1 and events[-1] == "succeeded"
            assert http.get(f"/v1/jobs/{jid}/result").json()["status"] == "optimal"
    finally:
        server.stop()
        for p in procs:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
    assert_nothing_left(tmp_path / "data")
