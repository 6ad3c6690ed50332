"""The executor layer: the same specs give the same results here, on local processes and on
a Dask distributed.LocalCluster; a running task can be cancelled; a task whose process dies
says so. The service on Dask: `mountopt serve --dask-scheduler` runs jobs on the cluster's
workers and keeps its store as the record."""

from __future__ import annotations

import signal
import time

import pytest
from service_helpers import Server, assert_nothing_left, job_body, wait_final

from mountopt import executor
from mountopt.service import runner

SMALL = """
bodies:
  engine: {mass_kg: %s, cg_mm: [0, 0, 0], inertia_kg_m2: [4, 5, 4]}
elements:
  front: {body: engine, point_mm: [300, 100, 0], rates_n_per_mm: [100, 120, 90]}
  rear: {body: engine, point_mm: [-200, 100, 50], rates_n_per_mm: [80, 100, 100]}
  side: {body: engine, point_mm: [0, -250, 0], rates_n_per_mm: [100, 100, 150]}
"""


def _specs():
    return [{"command": "modes", "problem": SMALL % mass, "options": [], "inputs": {}}
            for mass in (90, 120, 150)]


def _frequencies(outcome) -> list[float]:
    import json

    assert outcome.exit_code == 0, outcome.log
    return [m["frequency_hz"] for m in json.loads(outcome.payload)["modes"]]


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as lc:
        yield lc


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_serial_local_processes_and_dask_give_the_same_results(cluster):
    serial = executor.run_batch(runner.execute, _specs(), executor=executor.Serial())
    local = executor.run_batch(runner.execute, _specs())
    with executor.Dask(cluster.scheduler_address) as dask:
        remote = executor.run_batch(runner.execute, _specs(), executor=dask)
    freqs = [_frequencies(o) for o in serial]
    assert [_frequencies(o) for o in local] == freqs
    assert [_frequencies(o) for o in remote] == freqs
    # a heavier engine on the same mounts: every mode lower (Rayleigh quotient, M grows)
    assert freqs[0][0] > freqs[1][0] > freqs[2][0]
    # without a job folder, a task brings its files back inside the outcome
    for outcome in (serial[0], local[0], remote[0]):
        assert "input/problem.yaml" in outcome.files
        assert any(name.endswith("/modes.csv") for name in outcome.files)


def test_local_processes_keep_the_spec_order_with_more_specs_than_workers():
    specs = [0.05 * (3 - i) for i in range(4)]  # the first sleeps longest
    with executor.LocalProcesses(workers=2) as ex:
        assert ex.map(_identity_after_sleep, specs) == specs


def _identity_after_sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_a_running_task_is_cancelled_and_a_dead_one_says_so():
    ex = executor.LocalProcesses()
    future = ex.submit(time.sleep, 60)
    time.sleep(0.2)
    assert not future.done()
    start = time.monotonic()
    assert future.cancel()
    assert time.monotonic() - start < 5 and future.done()
    with pytest.raises(executor.TaskCancelled):
        future.result()
    died = ex.submit(signal.raise_signal, signal.SIGKILL)
    with pytest.raises(executor.TaskDied) as exc:
        died.result(timeout=30)
    assert exc.value.exitcode == -signal.SIGKILL
    ok = ex.submit(abs, -3)
    assert ok.result(timeout=30) == 3


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_serve_runs_jobs_on_a_dask_cluster(cluster, tmp_path):
    server = Server(tmp_path / "data", "--dask-scheduler", cluster.scheduler_address,
                    workers=1)
    try:
        server.start()
        with server.client() as http:
            assert http.get("/healthz").json()["executor"] == "dask"
            jid = http.post("/v1/jobs", json=job_body("modes")).json()["id"]
            job = wait_final(http, jid, timeout_s=120)
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            result = http.get(f"/v1/jobs/{jid}/result").json()
            assert result["problem"] == "paper_16dof" and len(result["modes"]) == 16
            # the job's files came back from the cluster into the job's folder
            names = {f["name"] for f in http.get(f"/v1/jobs/{jid}/files").json()["files"]}
            assert {"modes.json", "modes.csv", "kef_heatmap.png", "mode_map.png"} <= names
            png = http.get(f"/v1/jobs/{jid}/files/mode_map.png").content
            assert png[:4] == b"\x89PNG"
            # it ran on the cluster: a payload that names its input file names the Dask
            # worker's scratch folder (a local worker runs in the job's folder)
            cid = http.post("/v1/jobs", json=job_body("check")).json()["id"]
            assert wait_final(http, cid, timeout_s=120)["exit_code"] == 1
            checked = http.get(f"/v1/jobs/{cid}/result").json()
            assert "/mountopt-job-" in checked["file"]
    finally:
        server.stop()
    assert_nothing_left(tmp_path / "data")
