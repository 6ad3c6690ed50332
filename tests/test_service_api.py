"""The HTTP API in-process (FastAPI's TestClient, a real SQLite store, no workers: jobs stay
queued), for the rules that do not need a job to run: validation, limits, auth, idempotency,
listing, files."""

from __future__ import annotations

import json
import sqlite3

import pytest
import yaml
from fastapi.testclient import TestClient
from service_helpers import PAPER, job_body

from mountopt.service.app import Settings, create_app
from mountopt.service.store import Store


@pytest.fixture
def api(tmp_path):
    def make(**kw):
        return TestClient(create_app(Settings(data=tmp_path / "data", **kw)),
                          base_url="http://127.0.0.1")
    return make


def test_submit_answers_202_with_a_random_id_and_links(api):
    c = api()
    ids = []
    for _ in range(3):
        r = c.post("/v1/jobs", json=job_body("modes"))
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["status"] == "queued" and job["links"]["self"] == f"/v1/jobs/{job['id']}"
        ids.append(job["id"])
    assert len(set(ids)) == 3
    assert all(len(i) == 32 and int(i, 16) >= 0 for i in ids)
    # not sequential: a counter would step by a constant between consecutive ids
    assert len({int(a, 16) - int(b, 16) for a, b in zip(ids, ids[1:], strict=False)}) == 2
    assert c.get(f"/v1/jobs/{ids[0]}").json()["status"] == "queued"


def test_problem_as_a_json_object_is_the_same_problem(api):
    c = api()
    obj = yaml.safe_load(PAPER.read_text())
    r = c.post("/v1/jobs", json={"problem": obj, "command": "check"})
    assert r.status_code == 202, r.text
    stored = Store(c.app.state.settings.data).get(r.json()["id"]).problem
    assert yaml.safe_load(stored) == obj


def test_the_store_is_sqlite_in_wal_mode(api, tmp_path):
    api().post("/v1/jobs", json=job_body("modes"))
    db = sqlite3.connect(tmp_path / "data" / "jobs.sqlite3")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("SELECT COUNT(*) FROM jobs WHERE status = 'queued'").fetchone()[0] == 1


@pytest.mark.parametrize("body, status, words", [
    ({"problem": "bodies: [", "command": "modes"}, 422, "problem.yaml: line "),
    ({"problem": "bodies: {}\nbodies: {}", "command": "modes"}, 422, "bodies"),
    ({"problem": "x: 1", "command": "modes"}, 422, "x"),
    ({"problem": PAPER.read_text(), "command": "optimise"}, 422, "command"),
    ({"problem": PAPER.read_text(), "command": "solve", "options": ["--max-iter", "many"]},
     422, "--max-iter: invalid int value: 'many'"),
    ({"problem": PAPER.read_text(), "command": "solve", "options": ["--frobnicate"]}, 422,
     "unrecognized arguments: --frobnicate"),
    ({"problem": PAPER.read_text(), "command": "solve", "options": ["--out", "/etc"]}, 422,
     "--out"),
    ({"problem": PAPER.read_text(), "command": "check", "options": ["--design=/etc/passwd"]},
     422, "`design` field"),
    # argparse's prefix matching must not open a way around the reserved options
    ({"problem": PAPER.read_text(), "command": "solve", "options": ["--ou", "/tmp/x"]}, 422,
     "own folder"),
    ({"problem": PAPER.read_text(), "command": "solve", "options": ["--o=/tmp/x"]}, 422,
     "own folder"),
    ({"problem": PAPER.read_text(), "command": "check", "options": ["--des", "/etc/passwd"]},
     422, "`design` field"),
    ({"problem": PAPER.read_text(), "command": "check", "options": {"des": "/etc/passwd"}},
     422, "`design` field"),
    ({"problem": PAPER.read_text(), "command": "solve", "design": "a: 1"}, 422,
     "design.yaml"),
    ({"problem": PAPER.read_text(), "command": "modes", "colour": "red"}, 422, "colour"),
    ({"problem": "!!python/object/apply:os.system ['touch /tmp/x']", "command": "modes"}, 422,
     "python/object"),
])
def test_bad_requests_get_a_4xx_with_the_message(api, body, status, words):
    r = api().post("/v1/jobs", json=body)
    assert r.status_code == status, r.text
    assert words in r.json()["detail"]


def test_options_take_the_command_lines_rules_as_a_list_or_an_object(api):
    c = api()
    store = Store(c.app.state.settings.data)
    for options in (["--max-iter", "50", "--no-relaxation"], {"max-iter": 50,
                                                            "no-relaxation": True}):
        r = c.post("/v1/jobs", json=job_body("solve", options=options))
        assert r.status_code == 202, r.text
        assert store.get(r.json()["id"]).options == ["--max-iter", "50", "--no-relaxation"]


def test_malformed_json_is_400_wrong_type_415_too_large_413(api):
    c = api(max_request_bytes=4096)
    r = c.post("/v1/jobs", content=b'{"problem": ', headers={"Content-Type": "application/json"})
    assert r.status_code == 400 and "not valid JSON" in r.json()["detail"]
    r = c.post("/v1/jobs", content=b"problem: x", headers={"Content-Type": "text/plain"})
    assert r.status_code == 415 and "application/json" in r.json()["detail"]
    r = c.post("/v1/jobs", json={"problem": "x" * 5000, "command": "modes"})
    assert r.status_code == 413 and "4096 bytes" in r.json()["detail"]

    def chunks():  # no Content-Length: counted as it is read
        for _ in range(10):
            yield b" " * 1000
    r = c.post("/v1/jobs", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413


def test_queue_limit_answers_429_with_retry_after(api):
    c = api(queue_limit=2)
    for _ in range(2):
        assert c.post("/v1/jobs", json=job_body("modes")).status_code == 202
    r = c.post("/v1/jobs", json=job_body("modes"))
    assert r.status_code == 429
    assert int(r.headers["Retry-After"]) >= 1
    assert "queue is full" in r.json()["detail"]


def test_idempotency_key_same_body_same_job_other_body_409(api):
    c = api()
    key = {"Idempotency-Key": "pipeline-run-17"}
    a = c.post("/v1/jobs", json=job_body("modes"), headers=key)
    b = c.post("/v1/jobs", json=job_body("modes"), headers=key)
    assert a.status_code == 202 and b.status_code == 200
    assert a.json()["id"] == b.json()["id"]
    r = c.post("/v1/jobs", json=job_body("check"), headers=key)
    assert r.status_code == 409 and "pipeline-run-17" in r.json()["detail"]
    assert len(c.get("/v1/jobs").json()["jobs"]) == 1


def test_validate_lists_every_error_with_its_key_path(api):
    c = api()
    ok = c.post("/v1/validate", json={"problem": PAPER.read_text()})
    assert ok.status_code == 200 and ok.json()["name"] == "paper_16dof"
    bad = yaml.safe_load(PAPER.read_text())
    bad["bodies"]["engine"]["mass_kg"] = -5
    bad["elements"]["engine_mount_RH"]["rates_n_per_mm"] = [1, 2]
    r = c.post("/v1/validate", json={"problem": bad})
    assert r.status_code == 422
    paths = [e["path"] for e in r.json()["errors"]]
    assert "bodies.engine.mass_kg" in paths
    assert any(p.startswith("elements.engine_mount_RH.rates_n_per_mm") for p in paths)
    # the same errors the command line gives on the same file
    from mountopt.model.problem import ProblemErrors, from_dict

    with pytest.raises(ProblemErrors) as exc:
        from_dict(bad, "problem.yaml")
    assert [str(e) for e in exc.value.errors] == [e["message"] for e in r.json()["errors"]]


def test_list_filters_by_status_and_pages_with_a_cursor(api):
    c = api()
    ids = [c.post("/v1/jobs", json=job_body("modes")).json()["id"] for _ in range(5)]
    c.delete(f"/v1/jobs/{ids[1]}")
    page1 = c.get("/v1/jobs", params={"limit": 2}).json()
    page2 = c.get("/v1/jobs", params={"limit": 2, "cursor": page1["next_cursor"]}).json()
    page3 = c.get("/v1/jobs", params={"limit": 2, "cursor": page2["next_cursor"]}).json()
    got = [j["id"] for p in (page1, page2, page3) for j in p["jobs"]]
    assert got == ids[::-1]
    assert page3["next_cursor"] is None
    cancelled = c.get("/v1/jobs", params={"status": "cancelled"}).json()["jobs"]
    assert [j["id"] for j in cancelled] == [ids[1]]
    assert c.get("/v1/jobs", params={"status": "done"}).status_code == 422
    assert c.get("/v1/jobs", params={"cursor": "../x"}).status_code == 422


def test_cancel_a_queued_job_and_not_a_finished_one(api):
    c = api()
    jid = c.post("/v1/jobs", json=job_body("modes")).json()["id"]
    r = c.delete(f"/v1/jobs/{jid}")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    assert c.delete(f"/v1/jobs/{jid}").status_code == 409
    assert c.delete("/v1/jobs/" + "0" * 32).status_code == 404


def test_unknown_ids_and_traversal_names_are_404(api):
    c = api()
    jid = c.post("/v1/jobs", json=job_body("modes")).json()["id"]
    for path in ("/v1/jobs/nope", "/v1/jobs/" + "f" * 32, "/v1/jobs/../jobs.sqlite3",
                 f"/v1/jobs/{jid}/files/..%2F..%2Fjobs.sqlite3",
                 f"/v1/jobs/{jid}/files/../../../etc/passwd",
                 f"/v1/jobs/{jid}/files/%2Fetc%2Fpasswd"):
        r = c.get(path)
        assert r.status_code == 404, (path, r.text)
        assert r.json()["detail"]
    assert c.get(f"/v1/jobs/{jid}/result").status_code == 409  # queued: no result yet


def test_token_required_when_set(api):
    c = api(token="s3cret")
    r = c.post("/v1/jobs", json=job_body("modes"))
    assert r.status_code == 401 and r.headers["WWW-Authenticate"] == "Bearer"
    assert c.get("/v1/jobs", headers={"Authorization": "Bearer wrong"}).status_code == 401
    ok = c.post("/v1/jobs", json=job_body("modes"), headers={"Authorization": "Bearer s3cret"})
    assert ok.status_code == 202
    assert c.get("/").status_code == 401  # the page asks for the token
    assert c.get("/healthz").status_code == 200


def test_schema_docs_and_health(api):
    c = api()
    assert "properties" in c.get("/v1/schema").json()
    openapi = c.get("/openapi.json").json()
    assert "/v1/jobs" in openapi["paths"] and "/v1/jobs/{job_id}/result" in openapi["paths"]
    body = openapi["paths"]["/v1/jobs"]["post"]["requestBody"]["content"]["application/json"]
    assert "command" in body["schema"]["properties"]
    assert c.get("/docs").status_code == 200
    assert c.get("/healthz").json()["status"] == "ok"
    assert json.loads(c.get("/v1/jobs").content) == {"jobs": [], "next_cursor": None}


def test_deeply_nested_yaml_is_an_input_error_for_the_service_and_the_cli(api, tmp_path,
                                                                          capsys):
    # found by the API fuzz: PyYAML recursed into a RecursionError (a 500, a CLI traceback)
    r = api().post("/v1/validate", json={"problem": "{" * 5000})
    assert r.status_code == 422 and "nest" in r.json()["detail"]
    r = api().post("/v1/jobs", content=b"[" * 100000, headers={"Content-Type":
                                                                "application/json"})
    assert r.status_code == 400 and "nest" in r.json()["detail"]
    from mountopt.cli import main

    deep = tmp_path / "deep.yaml"
    deep.write_text("[" * 5000)
    assert main(["modes", str(deep), "--out", str(tmp_path)]) == 2
    assert f"error: {deep}: line 1, column" in capsys.readouterr().err


def test_serve_refuses_a_non_loopback_address_without_a_token(tmp_path):
    import subprocess
    import sys

    env = {k: v for k, v in __import__("os").environ.items() if k != "MOUNTOPT_TOKEN"}
    p = subprocess.run([sys.executable, "-m", "mountopt", "serve", "--host", "0.0.0.0",
                        "--data", str(tmp_path / "d")], capture_output=True, text=True,
                       timeout=60, cwd=tmp_path, env=env)
    assert p.returncode == 2
    assert p.stderr.startswith("error: (command line): --host: '0.0.0.0': not a loopback")
    assert "--token" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "d").exists()  # refused before anything was written


def test_the_listening_socket_is_tcp_with_nodelay():
    # asyncio sets TCP_NODELAY on accepted sockets only when the socket says it is TCP;
    # without it every keep-alive answer waited ~40 ms for a delayed ACK
    import socket

    from mountopt.model.problem import ProblemError

    from mountopt.cmd_serve import _bind

    sock = _bind("127.0.0.1", 0, ProblemError)
    try:
        assert sock.proto == socket.IPPROTO_TCP
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
    finally:
        sock.close()


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_serve_refuses_a_dask_scheduler_it_cannot_reach(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "mountopt", "serve", "--port", "0", "--data",
                        str(tmp_path / "d"), "--dask-scheduler", "tcp://127.0.0.1:9"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("error: (command line): --dask-scheduler: 'tcp://127.0.0.1:9': "
                           "cannot reach the Dask scheduler")


def test_a_job_taken_over_after_its_lease_ran_out_finishes_once(tmp_path):
    # the store's rule, without timing: worker a's lease is made to run out, b claims the
    # job, and a's late finish is refused, so only b's outcome and files are recorded
    store = Store(tmp_path / "data")
    job, _ = store.submit(command="modes", problem="x", options=[], inputs={},
                          time_limit_s=60, queue_limit=10)
    a = store.claim("a", lease_s=60, max_attempts=3)
    assert a.id == job.id and a.attempt == 1
    assert store.claim("b", lease_s=60, max_attempts=3) is None  # a's lease holds
    with store._tx(immediate=True) as db:
        db.execute("UPDATE jobs SET lease_until = 0 WHERE id = ?", (job.id,))
    b = store.claim("b", lease_s=60, max_attempts=3)
    assert b.id == job.id and b.attempt == 2
    assert store.heartbeat(job.id, "a", 1, 60, None) == (False, False)  # a learns it lost it
    for who, attempt in (("a", 1), ("b", 2)):
        folder = store.job_dir(job.id) / f"attempt-{attempt}"
        folder.mkdir()
        (folder / "stdout.json").write_text(f'{{"by": "{who}"}}')
    assert not store.finish(job.id, "a", 1, "succeeded", 0, None,
                            store.job_dir(job.id) / "attempt-1")
    assert store.finish(job.id, "b", 2, "succeeded", 0, None,
                        store.job_dir(job.id) / "attempt-2")
    assert not store.finish(job.id, "b", 2, "succeeded", 0, None, None)  # and only once
    assert (store.run_dir(job.id) / "stdout.json").read_text() == '{"by": "b"}'
    events = [e["event"] for e in store.events(job.id)]
    assert events == ["queued", "claimed", "lease_expired", "claimed", "succeeded"]


def test_a_job_whose_workers_keep_dying_fails_after_max_attempts(tmp_path):
    store = Store(tmp_path / "data")
    job, _ = store.submit(command="modes", problem="x", options=[], inputs={},
                          time_limit_s=60, queue_limit=10)
    for attempt in (1, 2):
        assert store.claim(f"w{attempt}", lease_s=-1, max_attempts=2).attempt == attempt
    assert store.claim("w3", lease_s=60, max_attempts=2) is None
    failed = store.get(job.id)
    assert failed.status == "failed" and "lost 2 times" in failed.message
