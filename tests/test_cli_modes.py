"""`mountopt modes`: JSON payload, written files, text table (always with --out tmp_path)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import pytest

from mountopt.cli import main

# datasets.md, dataset A (computed, engine on a rigid base), Hz
DATASET_A_HZ = [7.4515, 7.9442, 9.4101, 11.9821, 16.7923, 22.5776]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def dataset_a_run(tmp_path_factory):
    """One `mountopt modes problems/nvhteam_6dof.yaml --json --out <tmp>` run for the module."""
    out = tmp_path_factory.mktemp("modes")
    problem = Path(__file__).resolve().parents[1] / "problems" / "nvhteam_6dof.yaml"
    # capsys is function-scoped: capture this module-scoped run by hand
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["modes", str(problem), "--json", "--out", str(out)])
    return code, stdout.getvalue(), stderr.getvalue(), out / "nvhteam_6dof"


def test_json_payload(dataset_a_run):
    code, stdout, stderr, _ = dataset_a_run
    assert code == 0 and stderr == ""
    report = json.loads(stdout)
    assert report["dofs"] == [f"engine.{a}" for a in ("x", "y", "z", "rx", "ry", "rz")]
    modes = report["modes"]
    assert [m["frequency_hz"] for m in modes] == pytest.approx(DATASET_A_HZ, rel=1e-4)
    for m in modes:
        assert set(m) >= {"frequency_hz", "name", "dominant_dof", "kef", "body_energy"}
        assert set(m["kef"]) == set(report["dofs"])
        assert sum(m["kef"].values()) == pytest.approx(100.0, abs=1e-9)
        assert m["body_energy"] == {"engine": pytest.approx(100.0, abs=1e-9)}
        assert m["dominant_dof"] == max(m["kef"], key=m["kef"].get)
        assert m["name"].startswith("engine ")
    # datasets.md, dataset A KEF table: the dominant DOF of each mode (largest entry per column)
    assert [m["dominant_dof"] for m in modes] == [
        f"engine.{a}" for a in ("y", "z", "x", "rz", "rx", "rz")]
    # datasets.md, dataset A KEF table (3 decimals: 6e-4 percentage points covers the rounding)
    assert modes[4]["kef"]["engine.rx"] == pytest.approx(91.817, abs=6e-4)


def test_files_are_written_into_out_problem_name(dataset_a_run):
    _, stdout, _, folder = dataset_a_run
    assert sorted(p.name for p in folder.iterdir()) == [
        "kef_heatmap.png", "mode_map.png", "modes.csv", "modes.json"]
    assert json.loads((folder / "modes.json").read_text()) == json.loads(stdout)
    for png in ("kef_heatmap.png", "mode_map.png"):
        data = (folder / png).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 1000
    with (folder / "modes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    assert [float(r["frequency_hz"]) for r in rows] == pytest.approx(DATASET_A_HZ, rel=1e-4)
    assert float(rows[0]["kef_engine.y_percent"]) == pytest.approx(75.064, abs=6e-4)  # dataset A


def test_text_output_lists_the_modes(problems_dir, tmp_path, capsys):
    code = main(["modes", str(problems_dir / "nvhcalc_6dof.yaml"), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "nvhcalc_6dof: 6 DOF, 3 elements" in out
    # datasets.md, dataset B (computed): frequencies as printed with 3 decimals
    for f in ("5.923", "7.720", "8.981", "15.344", "17.223", "27.545"):
        assert f in out
    # the problem's excitation: 800 rpm, 2nd order = 26.67 Hz; only 27.545 Hz lies within √2
    assert "800 rpm, order 2 -> 26.67 Hz" in out
    assert out.count("<- within √2 of excitation") == 1
    assert (tmp_path / "nvhcalc_6dof" / "modes.json").is_file()
