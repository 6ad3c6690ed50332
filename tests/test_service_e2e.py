"""End to end: `mountopt serve` as a subprocess, a worker killed with SIGKILL while it solves
the paper case, the job requeued and finished exactly once with the CLI's objective; then the
whole server killed and restarted on the same data folder, losing nothing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from service_helpers import PAPER, Server, assert_nothing_left, job_body, wait_final, wait_for


def _events(http, job_id):
    return [e["event"] for e in http.get(f"/v1/jobs/{job_id}/events").json()["events"]]


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_kill9_worker_requeues_and_restart_keeps_everything(tmp_path):
    # the reference: the command line itself, on the same file, in its own process
    ref = subprocess.Popen([sys.executable, "-m", "mountopt", "solve", str(PAPER), "--json",
                            "--out", str(tmp_path / "cli")], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, cwd=tmp_path)
    server = Server(tmp_path / "data", "--lease", "2", workers=1)
    try:
        server.start()
        with server.client() as http:
            r = http.post("/v1/jobs", json=job_body("solve"))
            assert r.status_code == 202, r.text
            job_id = r.json()["id"]
            running = wait_for(lambda: (j := http.get(f"/v1/jobs/{job_id}").json())["status"]
                               == "running" and j, 60, "job running")
            worker_pid = int(running["worker"].split(":")[1])
            time.sleep(1.0)  # inside IPOPT by now (the solve takes seconds)
            assert http.get(f"/v1/jobs/{job_id}").json()["status"] == "running"
            os.kill(worker_pid, signal.SIGKILL)

            job = wait_final(http, job_id, timeout_s=150)
            assert job["status"] == "succeeded", job
            assert job["attempts"] == 2
            assert job["worker"] != running["worker"]  # the replacement worker finished it
            # progress as the command reports it: solve counts its IPOPT cases (no total)
            assert job["progress"]["phase"] == "IPOPT cases" and job["progress"]["done"] >= 1
            events = _events(http, job_id)
            assert events.count("claimed") == 2
            assert events.count("lease_expired") == 1
            assert events.count("succeeded") == 1 and events[-1] == "succeeded"

            out, _ = ref.communicate(timeout=150)
            reference = json.loads(out)
            result = http.get(f"/v1/jobs/{job_id}/result").json()
            # same file, same deterministic IPOPT run: the same objective
            assert result["status"] == reference["status"] == "optimal"
            assert abs(result["objective"] - reference["objective"]) <= \
                1e-9 * abs(reference["objective"])
            assert result["variables"] == reference["variables"]
            files = {f["name"] for f in http.get(f"/v1/jobs/{job_id}/files").json()["files"]}
            assert {"solve/design.yaml", "solve/report.md", "solve/result.json"} <= files
            design = http.get(f"/v1/jobs/{job_id}/files/solve/design.yaml").content

            # two more jobs, then the whole server (and its workers) killed at once
            more = [http.post("/v1/jobs", json=job_body("modes")).json()["id"]
                    for _ in range(2)]
        server.kill9()

        server.start()
        with server.client() as http:
            job2 = http.get(f"/v1/jobs/{job_id}").json()
            assert job2["status"] == "succeeded" and job2["attempts"] == 2
            assert http.get(f"/v1/jobs/{job_id}/result").json() == result
            assert http.get(f"/v1/jobs/{job_id}/files/solve/design.yaml").content == design
            assert _events(http, job_id).count("succeeded") == 1
            for other in more:  # queued or running when killed: each finishes, once
                done = wait_final(http, other, timeout_s=90)
                assert done["status"] == "succeeded", done
                assert _events(http, other).count("succeeded") == 1
                assert http.get(f"/v1/jobs/{other}/result").json()["problem"] == "paper_16dof"
    finally:
        server.stop()
        if ref.poll() is None:
            ref.kill()
        ref.wait(timeout=30)
    assert_nothing_left(tmp_path / "data")
