"""Jobs on a real `mountopt serve` (subprocess, loopback, real workers): results equal to the
command line's, failures with the command's message and exit code, time limit, cancel, the
client, `mountopt submit`, and an API fuzz that must never get a 5xx."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import httpx
import pytest
import yaml
from service_helpers import PAPER, Server, assert_nothing_left, job_body, wait_final, wait_for

from mountopt.client import Client, ServiceError


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    data = tmp_path_factory.mktemp("serve") / "data"
    srv = Server(data, "--max-request-bytes", "200000", workers=2)
    try:
        yield srv.start()
    finally:
        srv.stop()
        assert_nothing_left(data)


def _cli_json(tmp_path, command, *args) -> tuple[int, dict | None, str]:
    p = subprocess.run([sys.executable, "-m", "mountopt", command, *map(str, args), "--json",
                        "--out", str(tmp_path / "cli")], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    return p.returncode, (json.loads(p.stdout) if p.stdout.strip() else None), p.stderr


def _without_paths(payload):
    """The payload without what differs between two runs of the same command: the input
    file's path and wall times."""
    if isinstance(payload, dict):
        return {k: _without_paths(v) for k, v in payload.items()
                if k != "file" and "time_s" not in k and k != "wall_s"}
    if isinstance(payload, list):
        return [_without_paths(v) for v in payload]
    return payload


def test_client_check_result_is_the_commands_payload(server, tmp_path):
    code, reference, _ = _cli_json(tmp_path, "check", PAPER)
    with Client(server.url) as c:
        job = c.submit(PAPER, "check")
        job = c.wait(job["id"], timeout=120)
        assert job["status"] == "succeeded"
        assert job["exit_code"] == code == 1  # the paper's baseline misses a target
        result = c.result(job["id"])
        assert _without_paths(result) == _without_paths(reference)
        assert result["file"] == "input/problem.yaml"  # no server path in the payload
        names = {f["name"] for f in c.files(job["id"])}
        assert "check/check.json" in names
        assert json.loads(c.download(job["id"], "check/check.json"))["constraints"] == \
            reference["constraints"]


def test_modes_files_are_served(server):
    with Client(server.url) as c:
        job = c.wait(c.submit(PAPER, "modes")["id"], timeout=120)
        assert job["status"] == "succeeded" and job["exit_code"] == 0
        names = {f["name"] for f in c.files(job["id"])}
        assert {"modes.json", "modes.csv", "kef_heatmap.png", "mode_map.png"} <= names
        assert c.download(job["id"], "mode_map.png")[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failing_job_reports_the_commands_message_and_exit_code(server, tmp_path):
    other = yaml.safe_load(PAPER.read_text())
    other["bodies"]["engine"]["mass_kg"] = 150.0  # not a design of this problem
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(other))
    code, _, stderr = _cli_json(tmp_path, "check", PAPER, "--design", tmp_path / "d.yaml")
    with Client(server.url) as c:
        job = c.wait(c.submit(PAPER, "check", design=other)["id"], timeout=120)
    assert job["status"] == "failed"
    assert job["exit_code"] == code == 2
    line = stderr.strip().splitlines()[-1]
    # the same message, naming the job's input file instead of the path given to the CLI
    assert job["message"] == line.replace(str(tmp_path / "d.yaml"), "input/design.yaml") \
        .replace(str(PAPER), "input/problem.yaml")
    assert "bodies.engine.mass_kg" in job["message"]


def test_time_limit_stops_the_job(server):
    with server.client() as http:
        jid = http.post("/v1/jobs", json=job_body("solve", time_limit_s=0.5)).json()["id"]
        job = wait_final(http, jid, timeout_s=60)
    assert job["status"] == "failed" and job["exit_code"] is None
    assert "time limit of 0.5 s" in job["message"]


def test_cancel_stops_a_running_job(server):
    with server.client() as http:
        jid = http.post("/v1/jobs", json=job_body("solve")).json()["id"]
        wait_for(lambda: http.get(f"/v1/jobs/{jid}").json()["status"] == "running", 60,
                 "job running")
        r = http.delete(f"/v1/jobs/{jid}")
        assert r.status_code == 202 and r.json()["cancel_requested"]
        job = wait_final(http, jid, timeout_s=30)
        assert job["status"] == "cancelled"
        assert http.get(f"/v1/jobs/{jid}/result").status_code == 404


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_submit_command_prints_the_payload_and_exits_with_its_code(server, tmp_path):
    code, reference, _ = _cli_json(tmp_path, "check", PAPER)
    p = subprocess.run([sys.executable, "-m", "mountopt", "submit", str(PAPER), "--server",
                        server.url, "--command", "check", "--wait"], capture_output=True,
                       text=True, timeout=180, cwd=tmp_path)
    assert p.returncode == code == 1, p.stderr
    assert _without_paths(json.loads(p.stdout)) == _without_paths(reference)
    p = subprocess.run([sys.executable, "-m", "mountopt", "submit", str(PAPER), "--server",
                        server.url, "--command", "solve", "--options", "--max-iter x"],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip() == "error: options: argument --max-iter: invalid int value: 'x'"
    p = subprocess.run([sys.executable, "-m", "mountopt", "submit", str(PAPER), "--server",
                        "http://127.0.0.1:9"], capture_output=True, text=True, timeout=60,
                       cwd=tmp_path)
    assert p.returncode == 2 and "cannot reach the server" in p.stderr
    assert "Traceback" not in p.stderr


def test_client_errors(server):
    with Client(server.url) as c:
        with pytest.raises(ServiceError) as exc:
            c.submit("bodies: [", "modes")
        assert exc.value.status == 422 and "problem.yaml: line " in exc.value.detail
        with pytest.raises(ServiceError) as exc:
            c.status("0" * 32)
        assert exc.value.status == 404


def _fuzz_requests(rng: random.Random, jid: str):
    routes = ["/v1/jobs", "/v1/validate", f"/v1/jobs/{jid}", f"/v1/jobs/{jid}/result",
              f"/v1/jobs/{jid}/files", "/v1/jobs/" + "a" * 32, "/v1/schema", "/v1/nope"]
    names = ["../../jobs.sqlite3", "..%2f..%2fjobs.sqlite3", "%00", "/etc/passwd",
             "....//....//etc/passwd", "modes.json/../../x", "\\..\\x", "a" * 300]
    bodies = [b"", b"{", b"null", b"[]", b'"x"', b"{}", b'{"problem": 1, "command": 2}',
              b'{"problem": "a: 1", "command": "modes", "options": {"x": [1]}}',
              b'{"problem": {"bodies": 7}, "command": "solve"}',
              b'{"problem": "a: &a [*a]", "command": "modes"}',
              b'{"problem": "!!python/name:os.system", "command": "modes"}',
              b"\xff\xfe\x00", b'{"problem": "' + b"x" * 300000 + b'"}',
              json.dumps({"problem": "{" * 5000, "command": "modes"}).encode(),
              json.dumps({"problem": "a: 1", "command": "modes",
                          "time_limit_s": -1}).encode()]
    types = ["application/json", "text/plain", "application/x-www-form-urlencoded",
             "multipart/form-data", "", "application/json; charset=latin-1"]
    for _ in range(120):
        kind = rng.random()
        if kind < 0.5:
            yield ("POST", rng.choice(routes[:2]), rng.choice(bodies), rng.choice(types))
        elif kind < 0.75:
            yield ("GET", f"/v1/jobs/{rng.choice([jid, 'x', '../..'])}/files/"
                   f"{rng.choice(names)}", b"", "")
        else:
            method = rng.choice(["GET", "PUT", "PATCH", "DELETE", "POST"])
            route = rng.choice(routes)
            if method == "DELETE" and route == f"/v1/jobs/{jid}":
                route = "/v1/jobs/" + "a" * 32  # a valid cancel of the live job is no bad request
            yield method, route, rng.choice(bodies[:6]), rng.choice(types)
    yield ("GET", "/v1/jobs?limit=-3", b"", "")
    yield ("GET", "/v1/jobs?limit=abc&cursor=zz", b"", "")
    yield ("POST", "/v1/jobs", b"x" * 500000, "application/json")


def test_fuzz_every_bad_request_is_a_4xx_with_a_message(server):
    rng = random.Random(15)
    with server.client() as http:
        jid = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
        for method, path, body, ctype in _fuzz_requests(rng, jid):
            headers = {"Content-Type": ctype} if ctype else {}
            try:
                r = http.request(method, path, content=body or None, headers=headers)
            except httpx.RemoteProtocolError:  # the server may close on a body it refused
                continue
            assert r.status_code < 500, (method, path, body[:80], r.status_code, r.text[:300])
            if r.status_code >= 400:
                detail = r.json()["detail"]
                assert detail and "Traceback" not in str(detail), (method, path, r.text)
        # still serving, and still running jobs
        assert http.get("/healthz").json()["status"] == "ok"
        job = wait_final(http, jid, timeout_s=120)
        assert job["status"] == "succeeded"


def _calibration_problem() -> tuple[str, dict]:
    """Dataset A with one rate to calibrate, and its modes with that rate × 1.2 (computed
    here by the plain model: the measurements)."""
    from mountopt.model.modal import solve_modes
    from mountopt.model.problem import from_dict

    text = (PAPER.parent / "nvhteam_6dof.yaml").read_text() + (
        "calibration:\n  parameters:\n    - {element: mount_1, axis: w, lower_n_per_mm: 30, "
        "upper_n_per_mm: 400}\n")
    raw = yaml.safe_load(text)
    raw["elements"]["mount_1"]["rates_n_per_mm"][2] *= 1.2
    f = solve_modes(from_dict(raw, "truth").system).frequencies_hz
    return text, {"modes": [{"frequency_hz": float(x), "std_hz": 0.01 * float(x)} for x in f]}


def test_calibrate_is_a_job_command(server, tmp_path):
    text, measured = _calibration_problem()
    with Client(server.url) as c:
        job = c.wait(c.submit(text, "calibrate", ["--no-plots"], measured=measured)["id"],
                     timeout=120)
        assert job["status"] == "succeeded" and job["exit_code"] == 0, job
        result = c.result(job["id"])
        assert result["parameters"][0]["value"] == pytest.approx(155 * 1.2, rel=1e-6)
        names = {f["name"] for f in c.files(job["id"])}
        assert "calibrate/calibrated.yaml" in names
        # a bad measurement is refused before a job exists, naming the entry
        measured["modes"][1]["frequency_hz"] = -3
        with pytest.raises(ServiceError) as exc:
            c.submit(text, "calibrate", measured=measured)
        assert exc.value.status == 422 and "modes[1].frequency_hz" in str(exc.value)
        with pytest.raises(ServiceError) as exc:
            c.submit(text, "calibrate")
        assert exc.value.status == 422 and "measured" in str(exc.value)
        with pytest.raises(ServiceError) as exc:
            c.submit(text, "modes", measured={"modes": [{"frequency_hz": 7}]})
        assert exc.value.status == 422 and "only calibrate" in str(exc.value)


def test_submit_sends_the_measured_file_of_calibrate(server, tmp_path):
    import mountopt

    text, measured = _calibration_problem()
    problem = tmp_path / "car.yaml"
    problem.write_text(text)
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump(measured))
    argv = [sys.executable, "-m", "mountopt", "submit", str(problem), "--server", server.url,
            "--command", "calibrate", "--options=--no-plots", "--measured", str(m), "--wait"]
    p = subprocess.run(argv, capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    reference = mountopt.calibrate(mountopt.load(problem), m).to_dict()
    got = json.loads(p.stdout)
    assert got["parameters"][0]["value"] == pytest.approx(155 * 1.2, rel=1e-6)
    assert _without_paths({**got, "measured_file": None}) == \
        _without_paths({**reference, "measured_file": None})
    # a bad FRF entry is refused at submission, naming the user's file and the entry
    m.write_text(yaml.safe_dump({**measured, "frf": [{"rpm": 1000, "output": "dsr",
                                                      "value": 30, "std": 1}]}))
    p = subprocess.run(argv, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 2 and p.stdout == ""
    assert f"{m}: frf[0]" in p.stderr and "`dsr` section" in p.stderr, p.stderr
