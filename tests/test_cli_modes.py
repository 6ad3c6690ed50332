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
        "kef_heatmap.png", "mode_map.png", "mode_shapes.csv", "modes.csv", "modes.json"]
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
    assert "(ratio √2, the default: no isolation declared)" in out
    assert out.count("<-") == 2  # the one mode, and the note saying what it means
    assert "<-: within ×√2 of the excitation" in out
    assert (tmp_path / "nvhcalc_6dof" / "modes.json").is_file()


def _ratio_2_problem(tmp_path) -> Path:
    import yaml
    from mountopt.model.problem import read_yaml

    data = read_yaml(Path(__file__).resolve().parents[1] / "problems" / "paper_16dof.yaml")
    data["name"] = "ratio2"
    data["design"]["constraints"]["isolation"] = {"ratio": 2.0}
    path = tmp_path / "ratio2.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_the_declared_isolation_ratio_is_the_band_marked(tmp_path, capsys, monkeypatch):
    """paper_16dof with `isolation: {ratio: 2}`: the band is (f/2, 2f) around f = 850 rpm ×
    order 1 / 60 s = 14.17 Hz, not the √2 band, and the mode map draws that band."""
    from matplotlib.axes import Axes

    spans = []
    real_axhspan = Axes.axhspan
    monkeypatch.setattr(Axes, "axhspan", lambda self, lo, hi, **kw: (
        spans.append((lo, hi, kw.get("label"))), real_axhspan(self, lo, hi, **kw))[1])
    path, out = _ratio_2_problem(tmp_path), tmp_path / "out"
    assert main(["modes", str(path), "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    f = 850 / 60
    assert report["excitation_hz"] == pytest.approx(f)
    assert report["isolation_ratio"] == 2.0
    assert report["isolation_band_hz"] == pytest.approx([f / 2, 2 * f])
    assert report["isolation_ratio_source"] == "declared in design.constraints.isolation"
    near = [f / 2 < m["frequency_hz"] < 2 * f and _dominant_body(m) == "engine"
            for m in report["modes"]]
    assert [m["near_excitation"] for m in report["modes"]] == near
    # the √2 band marks fewer modes here: the test tells the two ratios apart
    assert sum(near) > sum(f / 2**0.5 < m["frequency_hz"] < f * 2**0.5
                           and _dominant_body(m) == "engine" for m in report["modes"])
    assert spans == [(pytest.approx(f / 2), pytest.approx(2 * f),
                      f"isolation band {f / 2:.2f}–{2 * f:.2f} Hz (ratio 2)")]

    assert main(["modes", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert (f"isolation band {f / 2:.2f}-{2 * f:.2f} Hz (ratio 2, declared in "
            "design.constraints.isolation)") in text
    assert text.count("<-") == sum(near) + 1 and "√2" not in text
    assert "<-: within ×2 of the excitation" in text


def test_solve_mode_map_band_uses_the_declared_ratio(tmp_path):
    from mountopt.model.problem import load_problem
    from mountopt.optim.design import design_problem

    from mountopt.cmd_solve import _band

    f = 850 / 60  # paper_16dof: 850 rpm, order 1
    assert _band(design_problem(load_problem(_ratio_2_problem(tmp_path)))) == pytest.approx(
        [f / 2, 2 * f])
    default = Path(__file__).resolve().parents[1] / "problems" / "nvhteam_6dof.yaml"
    dp = design_problem(load_problem(default))  # declares no isolation: the √2 band
    assert dp.problem.spec.design.constraints.isolation is None
    assert _band(dp) == pytest.approx([dp.f_exc / 2**0.5, dp.f_exc * 2**0.5])


def _dominant_body(mode: dict) -> str:
    return max(mode["body_energy"], key=mode["body_energy"].get)


def test_band_marks_skip_modes_the_isolation_constraint_does_not_cover(capsys, tmp_path):
    # paper_16dof: the four wheel-hop modes (13.7-13.9 Hz) lie inside the √2 band (10.02,
    # 20.03) Hz, but the isolation constraint covers only the excited body's (engine) modes
    problem = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof.yaml"
    assert main(["modes", str(problem), "--json", "--out", str(tmp_path)]) == 0
    report = json.loads(capsys.readouterr().out)
    lo, hi = report["isolation_band_hz"]
    wheels = [m for m in report["modes"] if _dominant_body(m).startswith("wheel")]
    assert len(wheels) == 4 and all(lo < m["frequency_hz"] < hi for m in wheels)
    assert not any(m["near_excitation"] for m in wheels)
    marked = [m["name"] for m in report["modes"] if m["near_excitation"]]
    assert marked == ["engine roll", "engine yaw"]  # README: both inside the band


@pytest.mark.parametrize("inside_hz, marked", [(1e-7, False), (1e-2, True)])
def test_band_marks_use_checks_tolerance(tmp_path, capsys, inside_hz, marked):
    """nvhteam_6dof with the √2 band's lower edge `inside_hz` below the first engine mode f1:
    check accepts a margin of −1e-7 Hz (verify_tol 1e-4 × f1 ≈ 7e-4 Hz), not one of −1e-2 Hz;
    modes marks what check rejects."""
    import yaml
    from mountopt.model.modal import solve_modes
    from mountopt.model.problem import load_problem, read_yaml
    from mountopt.optim.design import design_problem
    from mountopt.optim.verify import verify

    source = Path(__file__).resolve().parents[1] / "problems" / "nvhteam_6dof.yaml"
    f1 = float(solve_modes(load_problem(source).system).frequencies_hz[0])
    data = read_yaml(source)
    data["name"] = "edge"
    data["excitation"]["idle_rpm"] = (f1 - inside_hz) * 2**0.5 * 60 / data["excitation"]["order"]
    data["design"]["constraints"] = {"isolation": {"ratio": 2**0.5}}
    path = tmp_path / "edge.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    dp = design_problem(load_problem(path))
    (band,) = [c for c in verify(dp, dp.start).checks if "(mode 1)" in c.name]
    assert band.margin == pytest.approx(-inside_hz, rel=1e-6)
    assert band.satisfied is not marked  # check's verdict
    assert main(["modes", str(path), "--json", "--out", str(tmp_path / "out")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["modes"][0]["near_excitation"] is marked
    assert report["modes"][1]["near_excitation"]  # 7.94 Hz: well inside (f1, 2 f1)
