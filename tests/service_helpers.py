"""A real `mountopt serve` for the tests: a subprocess on a free loopback port, waited for with
bounded loops, and always stopped (the whole process group, workers and jobs included)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "paper_16dof.yaml"
FINAL = ("succeeded", "failed", "cancelled")


class Server:
    def __init__(self, data: Path, *args: str, workers: int = 1, token: str | None = None,
                 env: dict | None = None):
        self.data, self.args, self.workers, self.token = Path(data), args, workers, token
        self.env = env
        self.proc: subprocess.Popen | None = None
        self.url, self.starts = "", 0

    def start(self, ready_s: float = 90) -> Server:
        """Start it (again) and wait until it listens and every worker has warmed up."""
        argv = [sys.executable, "-m", "mountopt", "serve", "--port", "0", "--data",
                str(self.data), "--workers", str(self.workers), *self.args]
        if self.token:
            argv += ["--token", self.token]
        self.starts += 1
        self.log = self.data.parent / f"{self.data.name}-serve-{self.starts}.log"
        self._log = open(self.log, "wb")
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=self._log,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     cwd=self.data.parent,  # not the repo: its mountopt/
                                     env={**os.environ, **(self.env or {})})
        deadline = time.monotonic() + ready_s
        while time.monotonic() < deadline:
            text = self.log.read_text(errors="replace")
            match = re.search(r"http://127\.0\.0\.1:(\d+)/", text)
            if match and text.count(" ready\n") >= self.workers:
                self.url = f"http://127.0.0.1:{match.group(1)}"
                return self
            if self.proc.poll() is not None:
                raise RuntimeError(f"mountopt serve exited ({self.proc.returncode}):\n{text}")
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"mountopt serve not ready in {ready_s} s:\n{self.log.read_text()}")

    def client(self) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30)

    def kill9(self) -> None:
        """SIGKILL the server, its workers and their jobs at once (a crashed machine)."""
        if self.proc and self.proc.poll() is None:
            _killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=30)
        self._close_log()

    def stop(self) -> None:
        if self.proc is None:
            return
        stop_process_group(self.proc)
        self._close_log()

    def _close_log(self) -> None:
        log = getattr(self, "_log", None)
        if log and not log.closed:
            log.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def stop_process_group(proc: subprocess.Popen) -> None:
    """SIGTERM a server started in its own process group, give it 20 s, then SIGKILL whatever
    is left in the group (its workers and their jobs)."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            pass
    _killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def _killpg(pid: int, sig) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def wait_final(http: httpx.Client, job_id: str, timeout_s: float = 120) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = http.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in FINAL:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} not finished in {timeout_s} s: {job}")


def wait_for(predicate, timeout_s: float, what: str, every_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every_s)
    raise AssertionError(f"{what}: not within {timeout_s} s")


def job_body(command: str, problem_file: Path = PAPER, **kw) -> dict:
    return {"problem": problem_file.read_text(), "command": command, **kw}


def processes_of(data: Path) -> list[int]:
    """Live processes started for this data folder (server, workers, jobs and their pools all
    carry it on their command line)."""
    needle = str(data).encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in cmdline and state != "Z":
            pids.append(int(entry.name))
    return pids


def assert_nothing_left(data: Path, timeout_s: float = 15) -> None:
    deadline = time.monotonic() + timeout_s
    while (left := processes_of(data)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for pid in left:  # never leave them running, even when failing
        _kill(pid)
    assert not left, f"processes still running after the server stopped: {left}"


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
