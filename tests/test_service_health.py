"""/healthz on a real `mountopt serve`: 200 with its workers ready, 503 naming the reason when
the workers cannot start (issue 26: workers crash-looped 72 times while /healthz said ok)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import httpx
import pytest
from service_helpers import Server, assert_nothing_left, stop_process_group, wait_for

# Breaks the worker's start the way a broken install does (an import that fails), in the
# worker processes only: the server itself imports and serves as usual.
BROKEN_WORKER = """\
import sys
if "mountopt.service.worker" in getattr(sys, "orig_argv", []):
    sys.modules["mountopt.executor"] = None
"""


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_healthz_is_ok_with_ready_workers(tmp_path):
    with Server(tmp_path / "data", workers=1) as srv, srv.client() as http:
        r = http.get("/healthz")
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["status"] == "ok" and body["problem"] is None
        assert body["workers_ready"] == 1 and len(body["worker_pids"]) == 1


def test_healthz_is_503_with_the_reason_when_workers_cannot_start(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BROKEN_WORKER)
    data = tmp_path / "data"
    log = tmp_path / "serve.log"
    env = {**os.environ, "PYTHONPATH": str(site)}
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "mountopt", "serve", "--port", "0",
                                 "--data", str(data), "--workers", "2"], stdout=out,
                                stderr=out, stdin=subprocess.DEVNULL, start_new_session=True,
                                cwd=tmp_path, env=env)
    try:
        port = wait_for(lambda: re.search(r"http://127\.0\.0\.1:(\d+)/", log.read_text()), 60,
                        "the server listens").group(1)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as http:
            def unhealthy():
                r = http.get("/healthz")
                return r if r.status_code != 200 else None

            # 3 deaths in a row, ~1 s apart (the restart gap), plus the imports
            r = wait_for(unhealthy, 60, "/healthz reports the crash-looping workers", 0.2)
            assert r.status_code == 503
            body = r.json()
            assert body["status"] == "unhealthy" and body["workers_ready"] == 0
            assert "cannot start" in body["problem"]
            assert "mountopt.executor" in body["problem"]  # the worker's last stderr line
            assert body["worker_restarts"] >= 3
            # the rest of the service still answers
            assert http.get("/v1/jobs").status_code == 200
    finally:
        stop_process_group(proc)
    time.sleep(0.1)
    assert_nothing_left(data)
