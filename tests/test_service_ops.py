"""Operating the service: retention (--keep-days, --max-jobs, DELETE ?purge=true), /metrics in
the Prometheus text format, structured JSON logs with request and job ids, a job's log capped,
and the OpenAPI document checked against the routes that really answer."""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from service_helpers import PAPER, Server, assert_nothing_left, job_body, wait_final, wait_for

from mountopt.service import runner
from mountopt.service.app import ErrorBody, Settings, create_app
from mountopt.service.runner import CappedLog
from mountopt.service.store import DURATION_BUCKETS, Store

SMALL = """
bodies:
  engine: {mass_kg: 120, cg_mm: [0, 0, 0], inertia_kg_m2: [4, 5, 4]}
elements:
  front: {body: engine, point_mm: [300, 100, 0], rates_n_per_mm: [100, 100, 100]}
  rear: {body: engine, point_mm: [-200, 100, 50], rates_n_per_mm: [100, 100, 100]}
  side: {body: engine, point_mm: [0, -250, 0], rates_n_per_mm: [100, 100, 100]}
"""


def _submit(store: Store, **kw):
    job, _ = store.submit(command="modes", problem=SMALL, options=[], inputs={},
                          time_limit_s=60, queue_limit=1000, **kw)
    return job


def _run_here(store: Store, status="succeeded", files=True) -> str:
    """Claim the oldest queued job and finish it as a worker would, with an attempt folder."""
    job = store.claim("test:1:x", 30, 3)
    attempt = store.job_dir(job.id) / f"attempt-{job.attempt}"
    (attempt / "out" / "modes").mkdir(parents=True)
    if files:
        (attempt / "out" / "modes" / "modes.json").write_text("{}")
        (attempt / "stdout.json").write_text('{"ok": true}')
    assert store.finish(job.id, "test:1:x", job.attempt, status, 0, None, attempt)
    return job.id


# ------------------------------------------------------------------------------ retention


def test_prune_keeps_queued_and_running_and_the_newest(tmp_path):
    store = Store(tmp_path / "data")
    for _ in range(6):
        _submit(store)
    done = [_run_here(store) for _ in range(4)]  # oldest four finished
    running = store.claim("test:2:y", 30, 3)  # fifth running, sixth queued
    assert store.prune(max_jobs=2) == 2
    left = {j.id for j in store.list(limit=100)}
    assert set(done[:2]).isdisjoint(left) and set(done[2:]) <= left
    assert running.id in left and store.counts()["queued"] == 1
    for jid in done[:2]:  # folder and events gone with the row
        assert not store.job_dir(jid).exists() and store.events(jid) == []
    # --keep-days: a job that finished 3 days ago goes, one from an hour ago stays
    db = sqlite3.connect(store.path)
    with db:
        db.execute("UPDATE jobs SET finished = ? WHERE id = ?", (time.time() - 3 * 86400,
                                                                 done[2]))
        db.execute("UPDATE jobs SET finished = ? WHERE id = ?", (time.time() - 3600, done[3]))
    db.close()
    assert store.prune(keep_days=2) == 1
    assert store.get(done[2]) is None and store.get(done[3]) is not None
    assert store.counters()["jobs_deleted"] == 3


@pytest.fixture
def api(tmp_path):
    app = create_app(Settings(data=tmp_path / "data"))
    return TestClient(app, base_url="http://127.0.0.1"), Store(tmp_path / "data")


def test_delete_purge(api):
    c, store = api
    queued = _submit(store)
    r = c.delete(f"/v1/jobs/{queued.id}?purge=true")
    assert r.status_code == 409 and "cancel it first" in r.json()["detail"]
    assert c.delete(f"/v1/jobs/{queued.id}").status_code == 200  # cancelled
    r = c.delete(f"/v1/jobs/{queued.id}?purge=true")
    assert r.status_code == 204
    assert c.get(f"/v1/jobs/{queued.id}").status_code == 404
    assert not store.job_dir(queued.id).exists()
    _submit(store)
    jid = _run_here(store)
    assert c.get(f"/v1/jobs/{jid}/files").json()["files"]
    assert c.delete(f"/v1/jobs/{jid}?purge=1").status_code == 204
    assert c.get(f"/v1/jobs/{jid}/result").status_code == 404


# -------------------------------------------------------------------------------- metrics

_SAMPLE = re.compile(r'^([a-z_]+)(\{[a-z]+="[^"]*"\})? (-?[0-9.e+]+)$')


def parse_prometheus(text: str) -> dict[str, float]:
    """The text exposition format, read strictly: every metric has HELP and TYPE before its
    samples, every sample is `name{label="v"} number`. Returns {name+labels: value}."""
    typed, out = {}, {}
    for line in text.splitlines():
        if line.startswith("# HELP "):
            continue
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split(" ")
            assert kind in ("gauge", "counter", "histogram"), line
            typed[name] = kind
            continue
        m = _SAMPLE.match(line)
        assert m, f"not a sample line: {line!r}"
        name = m.group(1)
        base = re.sub(r"_(bucket|sum|count)$", "", name) if name not in typed else name
        assert base in typed, f"{name} has no TYPE"
        out[name + (m.group(2) or "")] = float(m.group(3))
    return out


def test_metrics_count_what_the_store_holds(api):
    c, store = api
    for _ in range(4):
        _submit(store)
    _run_here(store)
    _run_here(store, status="failed")
    c.delete(f"/v1/jobs/{store.list(limit=1)[0].id}")  # the newest, queued: cancelled
    r = c.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    m = parse_prometheus(r.text)
    assert m['mountopt_jobs{state="queued"}'] == 1 == m["mountopt_queue_depth"]
    assert m['mountopt_jobs{state="succeeded"}'] == 1
    assert m['mountopt_jobs_finished_total{outcome="failed"}'] == 1
    assert m['mountopt_jobs_finished_total{outcome="cancelled"}'] == 1
    # the two run jobs took well under 0.1 s each (claimed and finished here)
    assert m["mountopt_job_duration_seconds_count"] == 2
    assert m['mountopt_job_duration_seconds_bucket{le="+Inf"}'] == 2
    buckets = [m[f'mountopt_job_duration_seconds_bucket{{le="{le:g}"}}']
               for le in DURATION_BUCKETS]
    assert buckets == sorted(buckets) and buckets[-1] == 2  # cumulative
    # totals survive retention; the gauges follow the store
    store.prune(max_jobs=0)
    m = parse_prometheus(c.get("/metrics").text)
    assert m['mountopt_jobs_finished_total{outcome="failed"}'] == 1
    assert m['mountopt_jobs{state="failed"}'] == 0 and m["mountopt_jobs_deleted_total"] == 3
    assert m['mountopt_http_responses_total{code="200"}'] >= 2


def test_metrics_need_the_token(tmp_path):
    c = TestClient(create_app(Settings(data=tmp_path / "d", token="s3cret")),
                   base_url="http://127.0.0.1")
    assert c.get("/metrics").status_code == 401
    assert c.get("/metrics", headers={"authorization": "Bearer s3cret"}).status_code == 200


# ---------------------------------------------------------------------------------- logs


def test_request_ids_and_request_log_lines(api, capfd):
    c, store = api
    r = c.post("/v1/jobs", json={"problem": SMALL, "command": "modes"},
               headers={"x-request-id": "client-abc_1"})
    assert r.status_code == 202 and r.headers["x-request-id"] == "client-abc_1"
    jid = r.json()["id"]
    made = c.get("/healthz", headers={"x-request-id": "not ok: spaces"}).headers["x-request-id"]
    assert re.fullmatch(r"[0-9a-f]{16}", made)
    c.get("/healthz", headers={"host": "evil.example"})  # refused: logged too
    lines = [json.loads(ln) for ln in capfd.readouterr().err.splitlines()
             if ln.startswith("{")]
    requests = [ln for ln in lines if ln["event"] == "request"]
    submit = next(ln for ln in requests if ln["request_id"] == "client-abc_1")
    assert submit["job_id"] == jid and submit["status"] == 202 and submit["method"] == "POST"
    assert any(ln["request_id"] == made and ln["path"] == "/healthz" for ln in requests)
    assert any(ln["status"] == 400 for ln in requests)


def test_capped_log_keeps_head_and_tail():
    log = CappedLog(1000, 500)
    for i in range(100_000):
        log.write(f"line {i}\n")
    text = log.getvalue()
    assert text.startswith("line 0\nline 1\n") and text.endswith("line 99999\n")
    assert len(text) < 1000 + 500 + 200 + 20  # a line may overhang the tail
    total = sum(len(f"line {i}\n") for i in range(100_000))
    assert f"[... {log.dropped} characters" in text and 1000 + log.dropped < total


# ------------------------------------------------------------------------------- OpenAPI


def _documented(app) -> set[tuple[str, str]]:
    doc = app.openapi()
    return {(m.upper(), p) for p, ops in doc["paths"].items() for m in ops}


def _routed(routes) -> set[tuple[str, str]]:
    """(method, path) of every API route, through included routers (FastAPI ≥ 0.16x keeps an
    included router as one entry holding the original)."""
    out = set()
    for r in routes:
        if hasattr(r, "original_router"):
            out |= _routed(r.original_router.routes)
        elif isinstance(r, APIRoute) and r.include_in_schema:
            path = r.path.replace("{name:path}", "{name}")
            out |= {(m, path) for m in r.methods}
    return out


def test_openapi_is_the_routes_and_their_answers(api):
    c, store = api
    app = c.app
    assert _documented(app) == _routed(app.routes)
    doc = c.get("/openapi.json").json()
    assert doc == json.loads(json.dumps(app.openapi()))  # served as generated
    for _ in range(2):
        _submit(store)
    done = _run_here(store)
    queued = store.list("queued")[0].id
    ids = {"job_id": done, "name": "modes.json"}
    bodies = {"/v1/jobs": {"problem": SMALL, "command": "modes"}, "/v1/validate":
              {"problem": SMALL}}
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            documented = {int(code) for code in op["responses"]}
            url = path.format(**ids)
            for target, want in ((url, None), (path.format(job_id="0" * 32, name="x"), 404)):
                if target == url and method == "delete":
                    target = path.format(job_id=queued)
                if want == 404 and "{job_id}" not in path:
                    continue
                r = c.request(method.upper(), target, json=bodies.get(path))
                assert r.status_code in documented, (method, target, r.status_code, r.text)
                if want is not None:
                    assert r.status_code == want, (method, target, r.status_code)
                if r.status_code >= 400:  # every error answer has the documented shape
                    ErrorBody.model_validate(r.json())
                    assert doc["paths"][path][method]["responses"][str(r.status_code)][
                        "content"]["application/json"]["schema"]["$ref"].endswith("ErrorBody")
        # the methods not documented on a path are not served there either
        for method in {"get", "post", "put", "patch", "delete"} - set(ops):
            r = c.request(method.upper(), path.format(**ids))
            assert r.status_code == 405, (method, path, r.status_code)
        for method, op in ops.items():
            url = path.format(**ids)
            # and an error every route can give, with its documented shape
            r = c.request(method.upper(), url, headers={"host": "evil.example"})
            assert r.status_code == 400 and "400" in op["responses"]
            ErrorBody.model_validate(r.json())
    # a request the documented body schema refuses is refused by the route too
    bad = c.post("/v1/jobs", json={"problem": SMALL, "command": "modes", "extra": 1})
    assert bad.status_code == 422 and "422" in doc["paths"]["/v1/jobs"]["post"]["responses"]
    schema = doc["paths"]["/v1/jobs"]["post"]["requestBody"]["content"]["application/json"][
        "schema"]
    assert schema["additionalProperties"] is False and set(schema["required"]) == {
        "problem", "command"}


# --------------------------------------------------------------------- a running server


def _log_lines(server) -> list[dict]:
    return [json.loads(ln) for ln in server.log.read_text(errors="replace").splitlines()
            if ln.startswith("{")]


def test_a_running_server_logs_counts_prunes_and_restarts(tmp_path):
    server = Server(tmp_path / "data", "--max-jobs", "2", "--retention-interval", "0.5",
                    workers=1)
    try:
        server.start()
        with server.client() as http:
            ids = []
            for _ in range(3):
                r = http.post("/v1/jobs", json={"problem": SMALL, "command": "modes"})
                ids.append(r.json()["id"])
                assert wait_final(http, ids[-1], 120)["status"] == "succeeded"
            # the oldest finished job is pruned by the retention thread (max 2 kept)
            wait_for(lambda: http.get(f"/v1/jobs/{ids[0]}").status_code == 404, 30,
                     "the oldest job pruned")
            assert http.get(f"/v1/jobs/{ids[2]}").json()["status"] == "succeeded"
            assert not (tmp_path / "data" / "jobs" / ids[0]).exists()
            before = parse_prometheus(http.get("/metrics").text)
            pid = http.get("/healthz").json()["worker_pids"][0]
            os.kill(pid, signal.SIGKILL)
            wait_for(lambda: (p := http.get("/healthz").json()["worker_pids"]) and p[0] != pid,
                     30, "the worker restarted")
            m = parse_prometheus(http.get("/metrics").text)
        assert m["mountopt_worker_restarts_total"] == before["mountopt_worker_restarts_total"] \
            + 1 == 1
        assert m['mountopt_jobs_finished_total{outcome="succeeded"}'] == 3
        assert m["mountopt_jobs_deleted_total"] == 1 and m['mountopt_jobs{state="succeeded"}'] == 2
        assert m["mountopt_job_duration_seconds_count"] == 3
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
    lines = _log_lines(server)
    for jid in ids:  # each job: its request line, its start and finish lines
        assert any(ln["event"] == "request" and ln["job_id"] == jid and ln["status"] == 202
                   for ln in lines)
        assert [ln["status"] for ln in lines if ln["event"] == "job_finished"
                and ln["job_id"] == jid] == ["succeeded"]
    assert any(ln["event"] == "retention" for ln in lines)
    assert any(ln["event"] == "worker_restarted" and ln["pid"] == pid for ln in lines)


def test_a_print_level_12_job_writes_a_bounded_log(tmp_path):
    """IPOPT at print level 12 prints megabytes an iteration (CasADi sends it through Python's
    stdout, which a command with --json points at stderr). A job keeps the head and the tail of
    it (runner.LOG_HEAD_CHARS, LOG_TAIL_CHARS); what C code writes to its file descriptors
    goes to the job's own file, never the server's log."""
    problem = PAPER.parent / "nvhteam_6dof.yaml"
    argv = ["--print-level", "12", "--max-iter", "1"]
    # the reference: the same command on the command line prints it all on stderr
    cli = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(problem), *argv,
                          "--json", "--out", str(tmp_path / "cli")], capture_output=True,
                         timeout=300, cwd=tmp_path)
    assert len(cli.stderr) > 1.5 * runner.LOG_HEAD_CHARS  # past the cap
    server = Server(tmp_path / "data", workers=1)
    try:
        server.start()
        with server.client() as http:
            jid = http.post("/v1/jobs", json=job_body("solve", problem, options=argv)).json()[
                "id"]
            job = wait_final(http, jid, 300)
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
    assert job["status"] == "succeeded", job  # exit 1: one iteration does not converge
    run = tmp_path / "data" / "jobs" / jid / "run"
    log = (run / "stderr.txt").read_text()
    assert "characters of log dropped" in log
    assert len(log) <= runner.LOG_HEAD_CHARS + runner.LOG_TAIL_CHARS + 100_000
    assert (run / runner.NATIVE_LOG).stat().st_size <= runner.MAX_FILE_BYTES
    assert server.log.stat().st_size < 200_000
    print(f"\nprint-level 12: the command line printed {len(cli.stderr)} bytes on stderr; "
          f"the job kept {len(log)} characters, native log "
          f"{(run / runner.NATIVE_LOG).stat().st_size} bytes, server log "
          f"{server.log.stat().st_size} bytes")
