"""`robust` as a job: the same Monte Carlo as `mountopt robust` (same seed, same numbers), with
its design sent as the request's `design`; a job cannot point it at a cluster of its choosing."""

from __future__ import annotations

import json
import subprocess
import sys

from fastapi.testclient import TestClient
from service_helpers import PAPER, Server, assert_nothing_left, job_body, wait_final

from mountopt.service.app import Settings, create_app

ROBUST = PAPER.parent / "paper_16dof_robust.yaml"
ARGS = ["--samples", "300", "--seed", "7", "--no-plots"]


def _without_paths(payload):
    if isinstance(payload, dict):
        return {k: _without_paths(v) for k, v in payload.items()
                if k not in ("file", "design_source", "executor") and "time_s" not in k
                and k != "wall_s"}
    if isinstance(payload, list):
        return [_without_paths(v) for v in payload]
    return payload


def test_robust_job_is_the_commands_monte_carlo(tmp_path):
    cli = subprocess.run([sys.executable, "-m", "mountopt", "robust", str(ROBUST), *ARGS,
                          "--design", str(ROBUST), "--json", "--out", str(tmp_path / "cli")],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert cli.returncode == 0, cli.stderr
    reference = json.loads(cli.stdout)
    with Server(tmp_path / "data", workers=1) as server, server.client() as http:
        body = job_body("robust", ROBUST, options=ARGS, design=ROBUST.read_text())
        r = http.post("/v1/jobs", json=body)
        assert r.status_code == 202, r.text
        job = wait_final(http, r.json()["id"], 300)
        assert job["status"] == "succeeded" and job["exit_code"] == 0, job
        result = http.get(f"/v1/jobs/{job['id']}/result").json()
        names = {f["name"] for f in http.get(f"/v1/jobs/{job['id']}/files").json()["files"]}
    assert_nothing_left(tmp_path / "data")
    assert _without_paths(result) == _without_paths(reference)
    assert result["design_source"] == "input/design.yaml"  # the job's copy, no server path
    assert "robust/robust.json" in names and "robust/constraints.csv" in names


def test_robust_options_are_checked_at_submit(tmp_path):
    c = TestClient(create_app(Settings(data=tmp_path / "d")), base_url="http://127.0.0.1")
    r = c.post("/v1/jobs", json=job_body("robust", ROBUST, options=["--dask-scheduler",
                                                                     "tcp://10.0.0.1:8786"]))
    assert r.status_code == 422 and "--dask-scheduler" in r.json()["detail"]
    r = c.post("/v1/jobs", json=job_body("robust", ROBUST, options={"samples": "many"}))
    assert r.status_code == 422 and "--samples" in r.json()["detail"]
    r = c.post("/v1/jobs", json=job_body("modes", design=ROBUST.read_text()))
    assert r.status_code == 422 and "check and robust" in r.json()["detail"]
    r = c.post("/v1/jobs", json=job_body("robust", ROBUST, options=ARGS))
    assert r.status_code == 202
