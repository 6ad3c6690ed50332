"""Benchmark: `mountopt serve` against the command line, in one run.

    python tests/bench/bench_service.py                  # 200 jobs, 200 CLI runs
    python tests/bench/bench_service.py --cli-runs 40    # time fewer CLI runs (rate per run)

1. Throughput: 200 `modes` jobs of the paper case submitted concurrently through the client
   (each thread: submit, wait with backoff, fetch the result), against `mountopt modes` run as
   a fresh process in sequence; the ratio of jobs/s. Target ≥ 5 (workers keep imports warm).
2. Under that load, the p95 latency of `GET /v1/jobs/{id}` from a probe polling every 20 ms.
   Target ≤ 20 ms.
3. One `modes` job on an idle server: submit to result, against the same computation in this
   process (warm, the runner's own call); the overhead. Target ≤ 100 ms.

The server runs as a subprocess with a fresh data folder, stopped at the end. The machine is
shared: the load average is printed before and after; judge ranges over runs.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "problems" / "paper_16dof.yaml"
TARGET_RATIO, TARGET_P95_MS, TARGET_OVERHEAD_MS = 5.0, 20.0, 100.0


def start_server(data: Path, workers: int) -> tuple[subprocess.Popen, str]:
    log = open(data.parent / "serve.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "mountopt", "serve", "--port", "0", "--data",
                             str(data), "--workers", str(workers), "--queue-limit", "100000"],
                            stdout=log, stderr=log, cwd=data.parent, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        text = (data.parent / "serve.log").read_text(errors="replace")
        if "http://127.0.0.1:" in text and text.count(" ready\n") >= workers:
            port = text.split("http://127.0.0.1:")[1].split("/")[0]
            return proc, f"http://127.0.0.1:{port}"
        if proc.poll() is not None:
            raise SystemExit(f"server exited:\n{text}")
        time.sleep(0.1)
    stop_server(proc)
    raise SystemExit("server not ready in 120 s")


def stop_server(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def single_job_pairs(url: str, repeats: int = 5) -> list[tuple[float, float]]:
    """(in-process computation, submit-to-result through the service) for one `modes` job,
    measured back to back so both see the same machine load. The in-process time is the
    runner's own call in this (warm) process."""
    from mountopt.client import Client
    from mountopt.service import runner

    text = PAPER.read_text()
    pairs = []
    with tempfile.TemporaryDirectory() as tmp, Client(url) as c:
        runner.run_job("modes", text, [], Path(tmp) / "warm")  # this process pays imports
        for i in range(repeats):
            out = runner.run_job("modes", text, [], Path(tmp) / str(i))
            assert out.exit_code == 0, out.log
            t = time.perf_counter()
            job = c.wait(c.submit(text, "modes")["id"], timeout=120)
            c.result_text(job["id"])
            pairs.append((out.elapsed_s, time.perf_counter() - t))
            assert job["status"] == "succeeded", job
    return pairs


def throughput(url: str, n: int, threads: int) -> tuple[float, list[float]]:
    """n jobs through the client from `threads` threads; returns (jobs/s, probe latencies)."""
    from mountopt.client import Client

    text = PAPER.read_text()
    ids: list[str] = []
    stop = threading.Event()
    probe_ms: list[float] = []

    def one(_):
        with Client(url) as c:
            job = c.submit(text, "modes")
            ids.append(job["id"])
            job = c.wait(job["id"], timeout=1800)
            assert job["status"] == "succeeded", job
            c.result_text(job["id"])

    def probe():
        import httpx

        with httpx.Client(base_url=url, timeout=30) as http:
            i = 0
            while not stop.is_set():
                if ids:
                    jid = ids[i % len(ids)]
                    t = time.perf_counter()
                    r = http.get(f"/v1/jobs/{jid}")
                    probe_ms.append(1000 * (time.perf_counter() - t))
                    assert r.status_code == 200
                    i += 1
                time.sleep(0.02)

    prober = threading.Thread(target=probe)
    prober.start()
    t = time.perf_counter()
    try:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(one, range(n)))
    finally:
        wall = time.perf_counter() - t
        stop.set()
        prober.join()
    return n / wall, probe_ms


def cli_rate(runs: int) -> float:
    """`mountopt modes` as a fresh process each time, in sequence: jobs/s."""
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        for _ in range(runs):
            subprocess.run([sys.executable, "-m", "mountopt", "modes", str(PAPER), "--json",
                            "--out", tmp], check=True, stdout=subprocess.DEVNULL, cwd=tmp)
        return runs / (time.perf_counter() - t)


def p95(values: list[float]) -> float:
    return statistics.quantiles(values, n=20)[18]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--cli-runs", type=int, default=200)
    ap.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    ap.add_argument("--threads", type=int, default=32, help="client threads submitting")
    args = ap.parse_args()
    print(f"cores {len(os.sched_getaffinity(0))}, load average before "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        proc, url = start_server(data, args.workers)
        try:
            pairs = single_job_pairs(url)
            rate, probe_ms = throughput(url, args.jobs, args.threads)
        finally:
            stop_server(proc)
    cli = cli_rate(args.cli_runs)
    overhead = [1000 * (s - c) for c, s in pairs]
    print(f"1. throughput: service {rate:.2f} jobs/s ({args.jobs} jobs, {args.workers} workers,"
          f" {args.threads} client threads), CLI {cli:.3f} jobs/s ({args.cli_runs} runs in "
          f"sequence): ratio {rate / cli:.1f}x (target >= {TARGET_RATIO:g}x)")
    print(f"2. GET /v1/jobs/{{id}} under that load: p95 {p95(probe_ms):.1f} ms, median "
          f"{statistics.median(probe_ms):.1f} ms, max {max(probe_ms):.1f} ms over "
          f"{len(probe_ms)} probes (target p95 <= {TARGET_P95_MS:g} ms)")
    print("3. one job, submit to result vs the same computation in-process just before: "
          + ", ".join(f"{1000 * s:.0f}/{1000 * c:.0f}" for c, s in pairs) + " ms; overhead "
          f"median {statistics.median(overhead):.0f} ms, range {min(overhead):.0f} to "
          f"{max(overhead):.0f} ms (target <= {TARGET_OVERHEAD_MS:g} ms)")
    print(f"load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
