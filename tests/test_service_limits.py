"""Input that could be turned against the service: alias bombs, deep or huge JSON, huge numbers,
wrong types, foreign Host/Origin. Each is answered with a 4xx naming what is wrong, before any
work; against a running server, while the bombs land, /healthz keeps answering."""

from __future__ import annotations

import json
import statistics
import threading
import time

import httpx
import pytest
from fastapi.testclient import TestClient
from service_helpers import PAPER, Server, assert_nothing_left
from test_problem_limits import bomb

from mountopt.service.app import Settings, create_app
from mountopt.service.hosts import default_allowed, host_of

TEXT = PAPER.read_text()


def _deep(levels: int):
    node: dict = {"a": 1}
    for _ in range(levels):
        node = {"a": node}
    return node


def _with(**fields) -> str:
    return json.dumps({"problem": TEXT, "command": "modes", **fields})


# (name, url, raw body, status, words the answer must contain)
CASES = [
    ("bomb in validate", "/v1/validate", json.dumps({"problem": bomb()}), 422,
     "problem.yaml: line 1, column 1"),
    ("bomb in a job", "/v1/jobs", json.dumps({"problem": bomb(), "command": "modes"}), 422,
     "its aliases (*name) expand to"),
    ("bomb as check's design", "/v1/jobs",
     json.dumps({"problem": TEXT, "command": "check", "design": bomb()}), 422, "design.yaml"),
    ("alias inside itself", "/v1/validate", json.dumps({"problem": "a: &a [*a]"}), 422,
     "endless"),
    ("900-deep JSON problem", "/v1/jobs", json.dumps({"problem": _deep(900),
                                                      "command": "modes"}), 400,
     "problem.a.a.a"),
    ("900-deep JSON body", "/v1/validate", "[" * 900 + "]" * 900, 400, "nested deeper than 40"),
    ("100000-deep JSON body", "/v1/validate", "[" * 100000 + "]" * 100000, 400, "nested"),
    ("900-deep YAML problem", "/v1/jobs",
     json.dumps({"problem": "a: " + "[" * 900 + "]" * 900, "command": "modes"}), 422,
     "nested deeper than 32"),
    ("5000-digit integer in the problem", "/v1/jobs",
     '{"problem": {"name": ' + "9" * 5000 + '}, "command": "modes"}', 400,
     "a number written with 5000 characters"),
    ("5000-digit time limit", "/v1/jobs", _with()[:-1] + ', "time_limit_s": ' + "9" * 5000 + "}",
     400, "a number written with 5000 characters"),
    ("5000-digit integer in YAML", "/v1/jobs",
     json.dumps({"problem": TEXT.replace("mass_kg: ", "mass_kg: " + "9" * 5000 + " #", 1),
                 "command": "modes"}), 422, "a number written with 5000 digits"),
    ("1e400 in YAML", "/v1/jobs", json.dumps(
        {"problem": TEXT.replace("mass_kg: ", "mass_kg: 1e400 #", 1), "command": "modes"}),
     422, "bodies.engine.mass_kg"),
    ("NaN", "/v1/jobs", _with()[:-1] + ', "time_limit_s": NaN}', 400, "NaN"),
    ("Infinity", "/v1/jobs", _with()[:-1] + ', "time_limit_s": Infinity}', 400, "Infinity"),
    ("problem a list", "/v1/jobs", json.dumps({"problem": [1, 2], "command": "modes"}), 422,
     "problem"),
    ("problem null", "/v1/jobs", json.dumps({"problem": None, "command": "modes"}), 422,
     "problem"),
    ("options a number", "/v1/jobs", _with(options=5), 422, "options"),
    ("an option a list", "/v1/jobs", _with(options={"max-iter": [1]}), 422, "options"),
    ("time limit text", "/v1/jobs", _with(time_limit_s="soon"), 422, "time_limit_s"),
    ("time limit negative", "/v1/jobs", _with(time_limit_s=-1), 422, "time_limit_s"),
    ("command a number", "/v1/jobs", json.dumps({"problem": TEXT, "command": 3}), 422,
     "command"),
    ("body a list", "/v1/jobs", "[]", 422, "(body)"),
    ("body a string", "/v1/validate", '"x"', 422, "(body)"),
    ("unknown field", "/v1/jobs", _with(priority=1), 422, "priority"),
    ("key a number", "/v1/jobs", json.dumps({"problem": {"1": 2}, "command": "modes"}), 422,
     "unknown key"),
    ("not UTF-8", "/v1/jobs", b'{"problem": "\xff"}', 400, "UTF-8"),
    ("not JSON", "/v1/jobs", "{problem", 400, "not valid JSON"),
    ("200 000 values", "/v1/validate",
     json.dumps({"problem": "a: [" + ",".join(["1"] * 200_000) + "]"}), 422,
     "more than 100000 values"),
]
# near the body limit (2 MiB): a million values, the most a body can carry
BIG = json.dumps({"problem": "a: [" + ",".join(["1"] * 1_000_000) + "]"})


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    app = create_app(Settings(data=tmp_path_factory.mktemp("limits") / "data"))
    return TestClient(app, base_url="http://127.0.0.1", raise_server_exceptions=False)


@pytest.mark.parametrize("name, url, body, status, words", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_a_4xx_naming_it(api, name, url, body, status, words):
    r = api.post(url, content=body, headers={"content-type": "application/json"})
    assert r.status_code == status, (name, r.status_code, r.text[:300])
    detail = r.json()["detail"]
    assert words in detail or any(words in e["path"] for e in r.json().get("errors", [])), \
        (name, detail[:300])
    assert "Traceback" not in r.text and "internal error" not in detail


def test_nothing_bad_was_queued(api):
    assert api.get("/v1/jobs").json()["jobs"] == []


# ------------------------------------------------------------------- Host and Origin


def test_host_names_parsed():
    assert host_of("localhost:8000") == "localhost"
    assert host_of("[::1]:8000") == "::1"
    assert host_of("Example.COM.") == "example.com"
    assert host_of("::1") == "::1"
    assert set(default_allowed("127.0.0.1")) >= {"127.0.0.1", "localhost"}
    assert "0.0.0.0" not in default_allowed("0.0.0.0")


@pytest.mark.parametrize("headers, status", [
    ({"host": "127.0.0.1:8000"}, 200),
    ({"host": "localhost"}, 200),
    ({"host": "[::1]:8000"}, 200),
    ({"host": "evil.example:8000"}, 400),  # DNS rebinding: the page's name, our address
    ({"host": "127.0.0.1.evil.example"}, 400),
    ({"host": ""}, 400),
    ({"host": "localhost", "origin": "http://localhost:8000"}, 200),
    ({"host": "localhost", "origin": "http://evil.example"}, 403),
    ({"host": "localhost", "origin": "null"}, 403),  # a sandboxed frame, a file: page
    ({"host": "localhost", "origin": "file://"}, 403),
])
def test_host_and_origin(api, headers, status):
    for method, url in (("GET", "/healthz"), ("GET", "/v1/jobs"), ("GET", "/"),
                        ("POST", "/v1/validate")):
        r = api.request(method, url, headers=headers, json={"problem": TEXT})
        if status == 200:
            assert r.status_code < 400, (method, url, r.text[:200])
        else:
            assert r.status_code == status, (method, url, r.status_code, r.text[:200])
            assert ("Host" if status == 400 else "Origin") in r.json()["detail"]


def test_allowed_hosts_are_configurable(tmp_path):
    app = create_app(Settings(data=tmp_path / "d", allowed_hosts=("mounts.example",)))
    c = TestClient(app, base_url="http://mounts.example")
    assert c.get("/healthz").status_code == 200
    assert c.get("/healthz", headers={"host": "localhost"}).status_code == 400
    anyhost = TestClient(create_app(Settings(data=tmp_path / "e", allowed_hosts=("*",))),
                         base_url="http://whatever.example")
    assert anyhost.get("/healthz").status_code == 200


# --------------------------------------------------------------- against a real server


def test_bombs_against_a_running_server_keep_it_responsive(tmp_path):
    """Eight clients post bombs (and the other hostile bodies) for a while; a probe asks
    /healthz every 50 ms throughout. Every bomb gets its 4xx, every probe its 200."""
    hostile = [c for c in CASES if c[0].startswith(("bomb", "900-deep", "5000-digit"))]
    server = Server(tmp_path / "data", "--allowed-host", "mounts.example", workers=1)
    answers, probes, stop = [], [], threading.Event()
    try:
        server.start()

        def attack():
            with server.client() as http:
                for i in range(10):
                    _, url, body, status, _ = hostile[i % len(hostile)]
                    t = time.perf_counter()
                    r = http.post(url, content=body,
                                  headers={"content-type": "application/json"})
                    answers.append((r.status_code, status, time.perf_counter() - t))

        def probe():
            with server.client() as http:
                while not stop.is_set():
                    t = time.perf_counter()
                    r = http.get("/healthz")
                    probes.append((r.status_code, time.perf_counter() - t))
                    time.sleep(0.05)

        prober = threading.Thread(target=probe)
        prober.start()
        attackers = [threading.Thread(target=attack) for _ in range(8)]
        for t in attackers:
            t.start()
        for t in attackers:
            t.join(timeout=300)
        stop.set()
        prober.join(timeout=60)
        with server.client() as http:
            # a foreign Host against the real server, and an allowed extra name
            assert http.get("/healthz", headers={"host": "evil.example"}).status_code == 400
            assert http.get("/healthz", headers={"host": "mounts.example"}).status_code == 200
            assert http.get("/v1/jobs").json()["jobs"] == []  # no bomb became a job
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
    assert len(answers) == 80 and all(got == want for got, want, _ in answers), answers
    assert probes and all(code == 200 for code, _ in probes)
    bomb_s = [s for _, _, s in answers]
    probe_s = [s for _, s in probes]
    print(f"\n{len(answers)} hostile requests from 8 clients: answer max {max(bomb_s):.3f} s, "
          f"median {statistics.median(bomb_s):.3f} s; {len(probes)} /healthz probes: max "
          f"{max(probe_s):.3f} s, median {statistics.median(probe_s):.3f} s")


def test_a_flood_of_the_largest_bodies_waits_its_turn(tmp_path):
    """Four clients each post a body of a million values (1.9 MB, under the 2 MiB limit:
    seconds of YAML composing each). Validations run a few at a time off the event loop, large
    bodies in a lane of their own, so /healthz, job status and small validations keep
    answering while they queue."""
    assert len(BIG) < 2 * 1024 * 1024
    server = Server(tmp_path / "data", workers=1)
    answers, probes, small, stop = [], [], [], threading.Event()
    try:
        server.start()
        with server.client() as http:
            jid = http.post("/v1/jobs", json={"problem": TEXT, "command": "modes"}).json()["id"]

        def flood():
            with httpx.Client(base_url=server.url, timeout=300) as http:
                t = time.perf_counter()
                r = http.post("/v1/validate", content=BIG,
                              headers={"content-type": "application/json"})
                answers.append((r.status_code, r.json()["detail"], time.perf_counter() - t))

        def probe():
            with server.client() as http:
                while not stop.is_set():
                    for url in ("/healthz", f"/v1/jobs/{jid}"):
                        t = time.perf_counter()
                        r = http.get(url)
                        probes.append((r.status_code, time.perf_counter() - t))
                    t = time.perf_counter()  # a small validation: its own lane
                    r = http.post("/v1/validate", json={"problem": TEXT})
                    small.append((r.status_code, time.perf_counter() - t))
                    time.sleep(0.1)

        prober = threading.Thread(target=probe)
        prober.start()
        flooders = [threading.Thread(target=flood) for _ in range(4)]
        for t in flooders:
            t.start()
        for t in flooders:
            t.join(timeout=600)
        stop.set()
        prober.join(timeout=60)
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
    assert len(answers) == 4 and all(a[0] == 422 and "more than 100000 values" in a[1]
                                     for a in answers), answers
    assert probes and all(code == 200 for code, _ in probes)
    assert small and all(code == 200 for code, _ in small)
    probe_s = sorted(s for _, s in probes)
    small_s = sorted(s for _, s in small)
    print(f"\n4 bodies of 10^6 values: answered in {min(a[2] for a in answers):.1f}-"
          f"{max(a[2] for a in answers):.1f} s; {len(probes)} probes (/healthz, job status) "
          f"meanwhile: median {statistics.median(probe_s) * 1000:.0f} ms, max "
          f"{probe_s[-1] * 1000:.0f} ms; {len(small)} small validations: median "
          f"{statistics.median(small_s) * 1000:.0f} ms, max {small_s[-1] * 1000:.0f} ms")


def test_foreign_host_is_refused_by_the_bound_server(tmp_path):
    with Server(tmp_path / "data", workers=1) as server:
        with httpx.Client(base_url=server.url, timeout=30) as http:
            assert http.get("/healthz").status_code == 200  # Host: 127.0.0.1:PORT
            r = http.get("/healthz", headers={"host": "attacker.example"})
            assert r.status_code == 400 and "attacker.example" in r.json()["detail"]
            r = http.post("/v1/validate", json={"problem": TEXT},
                          headers={"origin": "http://attacker.example"})
            assert r.status_code == 403
    assert_nothing_left(tmp_path / "data")
