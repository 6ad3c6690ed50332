"""A bounded load test: 240 mixed small jobs (modes, respond, check) from 8 concurrent clients
against a real `mountopt serve` with 2 workers, with alias bombs and a cancelled solve in the
middle. Nothing is lost (every job finishes, each with the answer its problem gives alone),
nothing runs twice (one claim, one finish per job; a retried submission with its
Idempotency-Key is the same job). Marked slow: `pytest -m slow tests/test_service_load.py`."""

from __future__ import annotations

import json
import threading
import time
from collections import Counter

import pytest
from service_helpers import PAPER, Server, assert_nothing_left, wait_final, wait_for
from test_problem_limits import bomb

from mountopt.service import runner

pytestmark = pytest.mark.slow

CLIENTS, PER_CLIENT = 8, 30
SMALL = """
name: small
bodies:
  engine: {mass_kg: %d, cg_mm: [0, 0, 0], inertia_kg_m2: [4, 5, 4]}
elements:
  front: {body: engine, point_mm: [300, 100, 0], rates_n_per_mm: [100, 120, 90]}
  rear: {body: engine, point_mm: [-200, 100, 50], rates_n_per_mm: [80, 100, 100]}
  side: {body: engine, point_mm: [0, -250, 0], rates_n_per_mm: [100, 100, 150]}
"""
NVH = PAPER.parent / "nvhteam_6dof.yaml"


def _kind(i: int) -> tuple[str, str, list[str]]:
    """Job i of a client: mostly modes of five engine masses, some responds and checks."""
    if i % 6 == 4:
        return "respond", NVH.read_text(), ["--no-plots"]
    if i % 6 == 5:
        return "check", PAPER.read_text(), []
    return "modes", SMALL % (90 + 15 * (i % 5)), ["--no-plots"]


def _answer(command: str, payload: dict):
    """What must be the same for every job of the same input (times and paths removed)."""
    if command == "modes":
        return [m["frequency_hz"] for m in payload["modes"]]
    return json.dumps(_strip(payload), sort_keys=True)


def _strip(v):
    if isinstance(v, dict):
        return {k: _strip(x) for k, x in v.items() if k != "file" and "time_s" not in k
                and k != "wall_s"}
    if isinstance(v, list):
        return [_strip(x) for x in v]
    return v


def test_load_with_a_bomb_and_a_cancel_in_the_middle(tmp_path):
    # references: each input computed alone, in this process, by the runner's own call
    refs = {}
    for i in range(30):
        command, text, opts = _kind(i)
        if (command, text) not in refs:
            out = runner.run_job(command, text, opts, tmp_path / f"ref-{i}")
            refs[(command, text)] = _answer(command, json.loads(out.payload))
    assert len(refs) == 7  # five masses, one respond, one check
    server = Server(tmp_path / "data", workers=2)
    submitted: list[tuple[str, str, str]] = []  # (job id, command, problem text)
    errors, lock, half = [], threading.Lock(), threading.Event()
    try:
        server.start()

        def client(n: int):
            with server.client() as http:
                for i in range(PER_CLIENT):
                    command, text, opts = _kind(i + n)
                    key = f"load-{n}-{i}"
                    body = {"problem": text, "command": command, "options": opts}
                    r = http.post("/v1/jobs", json=body, headers={"Idempotency-Key": key})
                    if r.status_code != 202:
                        errors.append((key, r.status_code, r.text[:200]))
                        continue
                    jid = r.json()["id"]
                    if i % 10 == 3:  # a client that retries (its answer "lost"): same job
                        again = http.post("/v1/jobs", json=body,
                                          headers={"Idempotency-Key": key})
                        if again.status_code != 200 or again.json()["id"] != jid:
                            errors.append((key, "retry made another job", again.text[:200]))
                    with lock:
                        submitted.append((jid, command, text))
                        if len(submitted) == CLIENTS * PER_CLIENT // 2:
                            half.set()
                    if i % 3 == 0:  # some clients wait for their answers as they go
                        http.get(f"/v1/jobs/{jid}", params={"wait": 30})

        threads = [threading.Thread(target=client, args=(n,)) for n in range(CLIENTS)]
        start = time.monotonic()
        for t in threads:
            t.start()
        assert half.wait(300), "half the jobs not submitted in 300 s"
        with server.client() as http:
            # in the middle: bombs, answered at once, and a solve cancelled once running
            bombs = [http.post("/v1/jobs", json={"problem": bomb(), "command": "modes"})
                     for _ in range(3)]
            assert [b.status_code for b in bombs] == [422] * 3
            solve = http.post("/v1/jobs", json={"problem": PAPER.read_text(),
                                                "command": "solve"}).json()["id"]
            wait_for(lambda: http.get(f"/v1/jobs/{solve}").json()["status"] == "running",
                     300, "the solve running")
            assert http.delete(f"/v1/jobs/{solve}").status_code == 202
        for t in threads:
            t.join(timeout=600)
        assert not errors, errors[:5]
        assert len(submitted) == CLIENTS * PER_CLIENT
        with server.client() as http:
            assert wait_final(http, solve, 60)["status"] == "cancelled"
            finished = {}
            for jid, command, text in submitted:
                job = wait_final(http, jid, 600)
                finished[jid] = job
                assert job["status"] == "succeeded", job
                assert job["attempts"] == 1
                events = Counter(e["event"] for e in
                                 http.get(f"/v1/jobs/{jid}/events").json()["events"])
                assert events["claimed"] == 1 and events["succeeded"] == 1, (jid, events)
                payload = http.get(f"/v1/jobs/{jid}/result").json()
                assert _answer(command, payload) == refs[(command, text)], (jid, command)
            elapsed = time.monotonic() - start
            counts = http.get("/healthz").json()["jobs"]
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
    # nothing lost, nothing doubled: the store holds exactly the jobs made, plus the solve
    assert len(finished) == CLIENTS * PER_CLIENT == len({j for j, _, _ in submitted})
    assert counts == {"queued": 0, "running": 0, "succeeded": CLIENTS * PER_CLIENT,
                      "failed": 0, "cancelled": 1}
    kinds = Counter(c for _, c, _ in submitted)
    print(f"\n{len(submitted)} jobs ({dict(kinds)}) from {CLIENTS} clients, 3 bombs refused, "
          f"1 solve cancelled: all finished once in {elapsed:.1f} s "
          f"({len(submitted) / elapsed:.1f} jobs/s)")
