"""The README's install as a new user runs it: a fresh virtual environment, `pip install .`
(not editable), then the Python API example, the command line and `mountopt serve` with a
job, run from the repository root (where the checkout's mountopt/ folder comes first on
sys.path) and from another folder (issue 26)."""

from __future__ import annotations

import os
import re
import subprocess
import venv
from pathlib import Path

import httpx
import pytest
from service_helpers import stop_process_group, wait_final, wait_for

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "paper_16dof.yaml"

pytestmark = pytest.mark.slow  # builds and installs the package: about 1-3 min


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return text.split("## Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture(scope="module")
def fresh_python(tmp_path_factory) -> Path:
    env_dir = tmp_path_factory.mktemp("fresh") / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    proc = subprocess.run([str(python), "-m", "pip", "install", "-q", str(ROOT)], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return python


def _env() -> dict:
    # nothing of the test run's own environment may leak in (its PYTHONPATH, its venv)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return {**env, "MPLBACKEND": "Agg"}


def _run(python: Path, cwd: Path, *argv: str, timeout: float = 600):
    return subprocess.run([str(python), *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=_env())


def test_it_is_installed_not_linked_to_the_checkout(fresh_python, tmp_path):
    proc = _run(fresh_python, tmp_path, "-c",
                "import mountopt.model.modal as m, mountopt.optim.verify as v; "
                "print(m.__file__); print(v.__file__)")
    assert proc.returncode == 0, proc.stderr
    for line in proc.stdout.split():
        assert "site-packages" in line and not line.startswith(str(ROOT)), line


def test_the_readme_api_example_runs_from_the_repository_root(fresh_python, tmp_path):
    # the example writes design.yaml in the working folder: here in tmp_path, not the checkout
    example = _readme_example().replace('"design.yaml"', repr(str(tmp_path / "design.yaml")))
    assert example != _readme_example()
    proc = _run(fresh_python, ROOT, "-c", example)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ModesResult(problem='paper_16dof'" in proc.stdout and "optimal True" in proc.stdout
    assert (tmp_path / "design.yaml").is_file()


def test_the_api_runs_from_another_folder(fresh_python, tmp_path):
    proc = _run(fresh_python, tmp_path, "-c",
                f"import mountopt; print(len(mountopt.modes({str(PAPER)!r}).frequencies_hz))")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "16"


@pytest.mark.parametrize("how", ["script", "-m"])
def test_the_cli_runs_from_the_repository_root(fresh_python, tmp_path, how):
    argv = [str(fresh_python.parent / "mountopt")] if how == "script" else \
        [str(fresh_python), "-m", "mountopt"]
    proc = subprocess.run([*argv, "modes", "problems/paper_16dof.yaml", "--no-plots",
                           "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env=_env())
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "paper_16dof" / "modes.json").is_file()


def test_serve_runs_a_job_from_the_repository_root(fresh_python, tmp_path):
    data, log = tmp_path / "data", tmp_path / "serve.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([str(fresh_python.parent / "mountopt"), "serve", "--port", "0",
                                 "--data", str(data), "--workers", "1"], cwd=ROOT,
                                stdout=out, stderr=out, stdin=subprocess.DEVNULL,
                                start_new_session=True, env=_env())
    try:
        def ready():
            text = log.read_text(errors="replace")
            assert proc.poll() is None, text
            match = re.search(r"http://127\.0\.0\.1:(\d+)/", text)
            return match if match and " ready\n" in text else None

        port = wait_for(ready, 120, "the server and its worker are ready", 0.2).group(1)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as http:
            health = http.get("/healthz")
            assert health.status_code == 200 and health.json()["status"] == "ok", health.text
            jid = http.post("/v1/jobs", json={"problem": PAPER.read_text(),
                                              "command": "modes"}).json()["id"]
            job = wait_final(http, jid, timeout_s=180)
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            assert len(http.get(f"/v1/jobs/{jid}/result").json()["modes"]) == 16
            assert http.get("/healthz").json()["worker_restarts"] == 0
    finally:
        stop_process_group(proc)
    assert "Traceback" not in log.read_text(errors="replace")

