"""`mountopt respond`: JSON payload, files written, text report, exit codes."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import load_problem
from mountopt.model.response import dsr_idle

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

# datasets.md, Dataset A (NVHteam / SAIPA): engine on three mounts, rigid base
ENGINE_CG = np.array([-807.342, -153.998, 312.416])
MOUNTS = {
    "mount_1": ((92.658, 322.269, 128.244), (0, 0, 90), (91, 200, 155)),
    "mount_2": ((325.658, -336.683, -255.416), (0, 0, 0), (147, 61, 140)),
    "mount_3": ((-188.252, -275.998, -196.249), (0, -10, 0), (80, 156, 150)),
}


def problem_dict(**drop_or_replace):
    d = {
        "name": "respond_case",
        "bodies": {"engine": {
            "mass_kg": 122.922, "cg_mm": ENGINE_CG.tolist(),
            "inertia_kg_m2": [[5.163, 0.301, -0.368], [0.301, 3.458, 0.222],
                              [-0.368, 0.222, 4.431]],
            "crank_axis": [0, 1, 0]}},
        "elements": {n: {"body": "engine", "point_mm": (ENGINE_CG + r).tolist(),
                         "rates_n_per_mm": list(k), "angles_deg": list(a)}
                     for n, (r, a, k) in MOUNTS.items()},
        "damping": {"loss_factor": 0.1},
        "excitation": {"idle_rpm": 850, "order": 1, "sweep_points": 101, "engine": {
            "cylinders": 3, "reciprocating_mass_kg": 0.45, "crank_radius_mm": 38,
            "conrod_length_mm": 135, "cylinder_spacing_mm": 82,
            "torque_fluctuation_n_m": 30}},
        "dsr": {"body": "engine", "point_mm": [-800, 0, 300], "direction": "z"},
        "load_cases": {"static_ratio": 0.6667,
                       "cases": {"1g": {"accel_g": [0, 0, -1]},
                                 "bump": {"accel_g": [0, 0, 2.5]}},
                       "limits": [{"element": "mount_1", "axis": "w", "limit_mm": 8.0},
                                  {"element": "mount_2", "axis": "v", "limit_mm": 1.0}]},
    }
    for key, value in drop_or_replace.items():
        if value is None:
            d.pop(key)
        else:
            d[key] = value
    return d


def _rot(axis: str, angle_deg: float) -> np.ndarray:
    """Right-handed rotation matrix about the global x, y or z axis."""
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def independent_dsr_idle(data: dict) -> dict[float, float]:
    """DSR acceleration at idle (mm/s²) per order, computed here from the problem dict alone
    (no model.* function), for the single engine body on mounts to ground.

    - M = diag(m, m, m, J) about the CG, J the tensor as written (datasets.md, Dataset A);
    - a point at offset r from the CG moves d = t + θ × r = [I, −skew(r)]·q; a mount adds
      Lᵀ A diag(k) Aᵀ L, A = Rz(ψ)·Ry(θ)·Rx(φ) (datasets.md's orientation convention);
      the loss factor makes it K(1 + iη);
    - excitation of the inline 3 in the time domain over one crank revolution: cylinder k at
      z_k = (k − 1)·s along the crank axis â, throw φ_k = 0°, 240°, 120°, shaking force along
      the bore ĉ m·r·ω²·(cos θ_k + λ·cos 2θ_k), θ_k = θ − φ_k (slider crank, two terms), its
      moment about the CG z_k·(â × ĉ)·F_k; plus the block's reaction to the gas torque
      T_g·sin(1.5θ) about â. The order-n phasor of each signal is its Fourier coefficient
      (2/N)·Σ f(θ_j)·e^{−inθ_j} over two revolutions (1.5 has whole periods in 4π);
    - per order (K(1 + iη) − ω_n²M)·X = W_n, ω_n = n·2π·rpm/60, DSR ω_n²·|row·X| with row
      the z displacement of the DSR point.
    """
    body, ex, eng = data["bodies"]["engine"], data["excitation"], data["excitation"]["engine"]
    cg = np.array(body["cg_mm"]) * 1e-3
    M = np.zeros((6, 6))
    M[:3, :3] = body["mass_kg"] * np.eye(3)
    M[3:, 3:] = body["inertia_kg_m2"]
    K = np.zeros((6, 6))
    for e in data["elements"].values():
        L = np.hstack([np.eye(3), -_skew(np.array(e["point_mm"]) * 1e-3 - cg)])
        phi, theta, psi = e["angles_deg"]
        A = _rot("z", psi) @ _rot("y", theta) @ _rot("x", phi)
        K += L.T @ A @ np.diag(np.array(e["rates_n_per_mm"]) * 1e3) @ A.T @ L
    K = K * (1 + 1j * data["damping"]["loss_factor"])
    a_hat = np.array(body["crank_axis"], float) / np.linalg.norm(body["crank_axis"])
    c_hat = np.array([0.0, 0.0, 1.0])  # EngineSpec's default bore direction (up)
    w_crank = 2 * np.pi * ex["idle_rpm"] / 60
    m, r = eng["reciprocating_mass_kg"], eng["crank_radius_mm"] * 1e-3
    lam, s = eng["crank_radius_mm"] / eng["conrod_length_mm"], eng["cylinder_spacing_mm"] * 1e-3
    th = np.linspace(0, 4 * np.pi, 4096, endpoint=False)
    wrench = np.zeros((6, th.size))
    for k, phi_k in enumerate(np.radians([0.0, 240.0, 120.0])):
        f = m * r * w_crank**2 * (np.cos(th - phi_k) + lam * np.cos(2 * (th - phi_k)))
        wrench[:3] += np.outer(c_hat, f)
        wrench[3:] += np.outer((k - 1) * s * np.cross(a_hat, c_hat), f)
    wrench[3:] -= np.outer(a_hat, eng["torque_fluctuation_n_m"] * np.sin(1.5 * th))
    p = np.array(data["dsr"]["point_mm"]) * 1e-3 - cg
    row = np.array([0, 0, 1, p[1], -p[0], 0])  # z of t + θ × p
    out = {}
    for n in (1.0, 1.5, 2.0):
        W = (2 / th.size) * wrench @ np.exp(-1j * n * th)
        w = n * w_crank
        X = np.linalg.solve(K - w**2 * M, W)
        out[n] = w**2 * abs(row @ X) * 1e3
    return out


def write(tmp_path, data, name="case.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_json_payload_and_files(tmp_path, capsys):
    path = write(tmp_path, problem_dict())
    out = tmp_path / "out"
    assert main(["respond", str(path), "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    idle = payload["idle"]
    assert idle["rpm"] == 850
    assert idle["frequency_hz"] == pytest.approx(850 / 60)  # order 1 × rpm / 60
    # the same number as the library call (direct: the model has loss factors)
    ref = dsr_idle(load_problem(path))
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(ref["dsr_acceleration_mm_s2"],
                                                           rel=1e-12)
    assert idle["method"] == "direct"
    assert [e["order"] for e in idle["per_order"]] == [1.0, 1.5, 2.0]  # I3 orders
    # independent reference: the hand-written 6-DOF model and time-domain I3 excitation
    ref_orders = independent_dsr_idle(problem_dict())
    for e in idle["per_order"]:
        assert e["dsr_acceleration_mm_s2"] == pytest.approx(ref_orders[e["order"]], rel=1e-9)
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(
        np.sqrt(sum(v**2 for v in ref_orders.values())), rel=1e-9)  # root-sum-square
    assert len(payload["sweep"]["rpm"]) == 101 == len(payload["sweep"]["dsr_acceleration_mm_s2"])
    assert payload["sweep"]["rpm"][0] == 600 and payload["sweep"]["rpm"][-1] == 6000
    cases = {c["name"]: c for c in payload["load_cases"]}
    assert set(cases) == {"1g", "bump"}
    assert set(cases["1g"]["mount_deflection_mm"]) == set(MOUNTS)
    assert all(len(v) == 3 for v in cases["1g"]["mount_force_n"].values())
    # every violation is a declared limit whose |deflection| exceeds it
    for c in cases.values():
        for v in c["violations"]:
            d = c["mount_deflection_mm"][v["element"]]["uvw".index(v["axis"])]
            assert abs(d) > v["limit_mm"] and v["margin_mm"] < 0
    # bump (2.5 g, static rates) puts mount_1 w beyond 8 mm; mount_2 v beyond 1 mm in 1 g
    assert {(v["element"], v["axis"]) for v in cases["bump"]["violations"]} >= {
        ("mount_1", "w")}
    assert ("mount_2", "v") in {(v["element"], v["axis"]) for v in cases["1g"]["violations"]}
    folder = out / "respond_case"
    for f in ("response.json", "sweep.csv", "dsr_sweep.png", "load_cases.png",
              "load_cases.csv"):
        assert (folder / f).stat().st_size > 0, f
    with (folder / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 101
    assert float(rows[0]["rpm"]) == 600.0
    assert float(rows[-1]["dsr_acceleration_mm_s2"]) == pytest.approx(
        payload["sweep"]["dsr_acceleration_mm_s2"][-1], rel=1e-12)
    saved = json.loads((folder / "response.json").read_text())
    assert saved["idle"]["dsr_acceleration_mm_s2"] == idle["dsr_acceleration_mm_s2"]


def test_text_report(tmp_path, capsys):
    path = write(tmp_path, problem_dict())
    assert main(["respond", str(path), "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "850 rpm, order 1 -> 14.17 Hz" in text
    assert "mm/s²" in text and "root-sum-square" in text
    assert "top contributing modes at idle" in text
    assert "FAIL" in text and "pass" in text


def test_forced_modal_method_reports_direct_reference(tmp_path, capsys):
    path = write(tmp_path, problem_dict(damping={"loss_factor": 0.1, "modal_ratio": 0.02},
                                        elements={**problem_dict()["elements"], "mount_1": {
                                            **problem_dict()["elements"]["mount_1"],
                                            "damping_n_s_per_mm": [0, 0, 1.0]}}))
    assert main(["respond", str(path), "--json", "--method", "modal",
                 "--out", str(tmp_path / "out")]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["idle"]["method"] == "modal"
    assert payload["idle"]["reference_method"] == "direct"
    assert "direct_dsr_acceleration_mm_s2" in payload["idle"]
    assert any("reference" in n for n in payload["notes"])


def test_file_supporting_neither_part_exits_2_naming_the_key(tmp_path, capsys):
    # no harmonic response without excitation, no load cases without load_cases
    path = write(tmp_path, problem_dict(excitation=None, load_cases=None))
    assert main(["respond", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: excitation: '(missing)': respond needs an `excitation` section" in err
    assert "or a `load_cases` section" in err
    assert not (tmp_path / "out").exists()


HARMONIC_FILES = ["campbell.png", "dsr_frf.png", "dsr_iso2631.png", "dsr_sweep.png",
                  "mount_forces_vs_rpm.png", "sweep.csv", "transmissibility.csv",
                  "transmissibility.png"]


def test_rigid_base_without_dsr_gives_the_mount_forces(tmp_path, capsys):
    """An engine on a rigid base without a seat-rail point: the harmonic part runs for the
    mount forces (the DSR point does not enter them: the same forces as with it), with no DSR
    values and no DSR plots."""
    from mountopt.model.problem import from_dict
    from mountopt.model.response import sweep

    out = tmp_path / "out"
    with_dsr = from_dict(problem_dict())
    full = {"idle": dsr_idle(with_dsr), "sweep": sweep(with_dsr)}
    path = write(tmp_path, problem_dict(dsr=None), "no_dsr.yaml")
    assert main(["respond", str(path), "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["parts"] == {"harmonic": True, "load_cases": True}
    idle = payload["idle"]
    assert idle["dsr_acceleration_mm_s2"] is None and idle["top_modes"] is None
    for m, f in full["idle"]["mount_force_n"].items():
        np.testing.assert_allclose(idle["mount_force_n"][m], f, rtol=1e-12)
        magnitude = np.sqrt((full["sweep"]["mount_force_n"][m] ** 2).sum(axis=1))
        np.testing.assert_allclose(payload["sweep"]["mount_force_n"][m], magnitude, rtol=1e-12)
    assert payload["sweep"]["dsr_acceleration_mm_s2"] is None
    folder = out / "respond_case"
    assert not (folder / "dsr_sweep.png").exists() and not (folder / "dsr_frf.png").exists()
    assert (folder / "mount_forces_vs_rpm.png").is_file()
    with (folder / "sweep.csv").open() as fh:
        assert not any(h.startswith("dsr") for h in next(csv.reader(fh)))
    assert main(["respond", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mount forces only" in text and "DSR acceleration at idle" not in text


def test_without_the_harmonic_sections_the_load_cases_still_run(tmp_path, capsys):
    missing = "excitation"
    """The static load-case report needs no DSR (review L11): respond runs it alone, says so,
    and removes the harmonic files an earlier full run of the same name left."""
    out, folder = tmp_path / "out", tmp_path / "out" / "respond_case"
    assert main(["respond", str(write(tmp_path, problem_dict())), "--json",
                 "--out", str(out)]) == 0
    full = json.loads(capsys.readouterr().out)
    assert full["parts"] == {"harmonic": True, "load_cases": True}
    path = write(tmp_path, problem_dict(**{missing: None}), "static_only.yaml")
    assert main(["respond", str(path), "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["parts"] == {"harmonic": False, "load_cases": True}
    assert payload["idle"] is None and payload["sweep"] is None
    assert any(n.startswith(f"harmonic part not run: no `{missing}` section")
               for n in payload["notes"])
    # the same static results as with the harmonic sections: they do not enter the statics
    assert payload["load_cases"] == full["load_cases"] and payload["limits"] == full["limits"]
    assert sorted(p.name for p in folder.iterdir()) == [
        "load_cases.csv", "load_cases.png", "response.json"]
    assert main(["respond", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"harmonic response not run: no `{missing}` section" in text
    assert "deflection limits:" in text and "DSR acceleration" not in text


def test_shipped_problem_without_dsr_reports_its_load_cases(tmp_path, capsys):
    # problems/nvhteam_6dof.yaml declares 6 load cases and 54 limits (3 mounts × 3 axes × 6)
    # and its source's crank torque, but no dsr: mount forces without a DSR
    assert main(["respond", str(PROBLEMS / "nvhteam_6dof.yaml"), "--json",
                 "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["parts"] == {"harmonic": True, "load_cases": True}
    assert payload["idle"]["dsr_acceleration_mm_s2"] is None
    assert len(payload["load_cases"]) == 6 and len(payload["limits"]) == 54


def test_invalid_reference_exits_2(tmp_path, capsys):
    path = write(tmp_path, problem_dict(dsr={"body": "chassis", "point_mm": [0, 0, 0]}))
    assert main(["respond", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "dsr.body: 'chassis'" in capsys.readouterr().err


def test_without_load_cases(tmp_path, capsys):
    path = write(tmp_path, problem_dict(load_cases=None))
    assert main(["respond", str(path), "--json", "--out", str(tmp_path / "out")]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["load_cases"] == [] and payload["limits"] == []
    assert payload["parts"] == {"harmonic": True, "load_cases": False}


def test_rerun_without_load_cases_removes_the_older_load_case_files(tmp_path, capsys):
    """A folder never mixes two runs: the second run (same name, no load cases) removes the
    load_cases.csv/png of the first and leaves the user's own files alone."""
    out, folder = tmp_path / "out", tmp_path / "out" / "respond_case"
    assert main(["respond", str(write(tmp_path, problem_dict())), "--out", str(out)]) == 0
    assert (folder / "load_cases.csv").is_file() and (folder / "load_cases.png").is_file()
    (folder / "notes.txt").write_text("mine\n")
    path = write(tmp_path, problem_dict(load_cases=None), "nolc.yaml")
    assert main(["respond", str(path), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        HARMONIC_FILES + ["notes.txt", "response.json"])
    assert (folder / "notes.txt").read_text() == "mine\n"


def test_a_load_case_outside_the_linear_model_is_warned_on_stderr(tmp_path, capsys):
    # 2 kN·m about the crank axis turns dataset A's engine far past 5° (its 1 g case: 4 mrad)
    data = problem_dict(excitation=None, dsr=None)
    data["load_cases"]["cases"] = {"1g": {"accel_g": [0, 0, -1]},
                                   "torque": {"moment_n_m": [0, 2000, 0]}}
    path = write(tmp_path, data)
    assert main(["respond", str(path), "--json", "--out", str(tmp_path / "out")]) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    by_name = {c["name"]: c for c in payload["load_cases"]}
    assert by_name["1g"]["linear_range_warnings"] == []
    assert np.degrees(np.linalg.norm(by_name["torque"]["cg_rotation_mrad"]) / 1e3) > 5
    lines = captured.err.splitlines()
    assert any(line.startswith(f"warning: {path}: load_cases.cases.torque: rotates engine by ")
               for line in lines), captured.err
    assert not any("cases.1g" in line for line in lines)


def test_a_cancelling_notch_is_named_with_its_sum_of_magnitudes(tmp_path, capsys):
    """At the release design's idle the modes' contributions cancel to a small remainder: the
    report gives Σ|a_r| against the order's DSR (both recomputed here from the participation
    of every mode) and says they cancel; the baseline paper case (no deep notch) gets no note."""
    root = PROBLEMS.parent
    design = root / "results" / "paper_16dof_release" / "solve" / "design.yaml"
    for path, cancels in ((design, True), (PROBLEMS / "paper_16dof.yaml", False)):
        assert main(["respond", str(path), "--no-plots", "--json", "--out",
                     str(tmp_path / path.stem)]) == 0
        top = json.loads(capsys.readouterr().out)["idle"]["top_modes"]
        order = next(e for e in dsr_idle(load_problem(path))["per_order"]
                     if e["order"] == top["order"])
        summed = sum(m["magnitude_mm_s2"] for m in order["participation"])
        assert top["sum_of_magnitudes_mm_s2"] == pytest.approx(summed, rel=1e-12)
        assert top["order_dsr_mm_s2"] == pytest.approx(order["dsr_acceleration_mm_s2"],
                                                       rel=1e-12)
        # the shares are signed projections on the order's total: they sum to 100 % over all
        assert sum(m["share_percent"] for m in order["participation"]) == pytest.approx(100.0)
        assert (summed >= 10 * order["dsr_acceleration_mm_s2"]) is cancels
        assert main(["respond", str(path), "--no-plots", "--out", str(tmp_path / path.stem)]) == 0
        text = capsys.readouterr().out
        assert ("note: the modes cancel here" in text) is cancels
        if cancels:
            assert f"sum to {summed:.3g} mm/s²" in text
