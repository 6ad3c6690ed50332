"""A catalogue problem as a service job (real `mountopt serve`, loopback, a real worker): the
client sends the CSV's parts inline and the job's answer is the command line's; a problem
whose relative `file:` cannot travel is refused with a 4xx naming the key."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from service_helpers import Server, assert_nothing_left

from mountopt.client import Client, ServiceError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "problems" / "catalogue_4mount.yaml"
PARTS = ("EM-101", "EM-109", "EM-112", "EM-115", "EM-119")


def _tiny(tmp_path) -> Path:
    """The example on three mounts, its parts file (five rows of the shipped one) beside it."""
    data = yaml.safe_load(EXAMPLE.read_text())
    data["name"] = "catalogue_job"
    data["design"]["variables"] = [v for v in data["design"]["variables"]
                                   if v["element"] != "mount_4"]
    lines = (ROOT / "problems" / "catalogue_parts.csv").read_text().splitlines()
    (tmp_path / "catalogue_parts.csv").write_text(
        "\n".join([lines[0], *[r for r in lines[1:] if r.split(",")[0] in PARTS]]) + "\n")
    path = tmp_path / "job.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.slow
def test_catalogue_job_equals_the_command_line(tmp_path):
    path = _tiny(tmp_path)
    cli = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(path), "--json",
                          "--out", str(tmp_path / "cli")], capture_output=True, text=True,
                         timeout=180)
    assert cli.returncode == 0, cli.stderr
    reference = json.loads(cli.stdout)
    data = tmp_path / "serve" / "data"
    data.parent.mkdir()
    srv = Server(data, workers=1)
    try:
        srv.start()
        with Client(srv.url) as c:
            job = c.wait(c.submit(path, "solve")["id"], timeout=180)  # parts sent inline
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            result = c.result(job["id"])
            for key in ("status", "parts", "objective", "cost", "gap", "nodes_explored",
                        "leaves_evaluated", "leaves_total"):
                assert result[key] == reference[key], key
            design = tmp_path / "cli" / "catalogue_job" / "solve" / "design.yaml"
            job = c.wait(c.submit(path, "check", design=design)["id"], timeout=180)
            assert job["status"] == "succeeded" and job["exit_code"] == 0, job
            checked = c.result(job["id"])
            assert all(x["satisfied"] for x in checked["constraints"])
            with pytest.raises(ServiceError) as exc:  # the file reference itself cannot travel
                c.submit(path.read_text(), "solve")
            assert 400 <= exc.value.status < 500
            assert "design.catalogue.file" in exc.value.detail
            assert "design.catalogue.parts" in exc.value.detail
    finally:
        srv.stop()
        assert_nothing_left(data)
