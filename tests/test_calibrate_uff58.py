"""Transfer FRFs (accelerance, mobility, receptance) as measured points of `mountopt calibrate`,
and FRFs read from a universal file's datasets 58 through a measurement file's `uff:` section.

Every reference value is an independent computation in this file: the one-DOF closed form
|(iω)^k / (k(1 + iη) − ω²m)|, or a direct numpy solve of (K + iH − ω²M)·X = Tᵀf on the shipped
problem with its rates changed in the data (the point rows T written out here from the
rigid-body kinematics u + θ × r), never the code under test (model.frf_points).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import from_dict
from mountopt.model.system import hysteretic_matrix, stiffness_matrix

import mountopt
from mountopt.cli import main

pyuff = pytest.importorskip("pyuff")

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "nvhteam_6dof.yaml"  # engine on three mounts, loss factor 0.01
FACTORS = {("mount_1", 2): 1.35, ("mount_2", 0): 0.7, ("mount_3", 1): 1.2}  # the true rates
PARAMETERS = """
calibration:
  parameters:
    - {element: mount_1, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_2, axis: u, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_3, axis: v, lower_n_per_mm: 30, upper_n_per_mm: 400}
"""
# UFF nodes: 100 the engine's CG, 101 at mount_1's point, 103 at mount_3's point (mm)
POINTS_MM = {101: [-714.684, 168.271, 440.660], 103: [-995.594, -429.996, 116.167]}
NODES = {100: "engine", **{n: {"body": "engine", "point_mm": p} for n, p in POINTS_MM.items()}}
# (response node, dir, reference node, dir): a driving point, two transfers
PATHS = ((101, 3, 101, 3), (103, -1, 101, 3), (100, 2, 103, 2))
LINES_HZ = np.arange(0.0, 40.0 + 1e-9, 0.25)  # the file's lines: 0-40 Hz by 0.25 Hz


def _raw(changes=FACTORS) -> dict:
    raw = yaml.safe_load(PROBLEM.read_text())
    for (element, axis), factor in changes.items():
        raw["elements"][element]["rates_n_per_mm"][axis] *= factor
    return raw


def _row(problem, node: int, direction: int) -> np.ndarray:
    """Displacement of the node along ±x/y/z per unit q = (u, θ) at the CG: u + θ × r."""
    cg = np.asarray(problem.system.bodies[0].cg)
    r = np.zeros(3) if node == 100 else np.asarray(POINTS_MM[node]) * 1e-3 - cg
    axis = abs(direction) - 1
    e = np.eye(3)[axis]
    return np.concatenate([e, np.cross(r, e)])  # (θ × r)·e = θ·(r × e)


def _direct_frf(raw: dict, path, hz, power: int = 2) -> np.ndarray:
    """(iω)^power · rowᵣ (K + iH − ω²M)⁻¹ rowₐ in SI (m/s² per N for power 2)."""
    problem = from_dict(raw, "truth")
    system = problem.system
    K, H, M = stiffness_matrix(system), hysteretic_matrix(system), system.mass_matrix()
    resp, ref = _row(problem, *path[:2]), _row(problem, *path[2:])
    out = []
    for f in np.atleast_1d(hz):
        w = 2 * np.pi * f
        x = np.linalg.solve(K + 1j * H - w**2 * M, ref)
        out.append((1j * w) ** power * (resp @ x))
    return np.array(out)


def _dataset(path, values, **change):
    """A dataset 58 as a rig writes one: accelerance in m/s² per N over LINES_HZ."""
    rsp, rdir, ref, fdir = path
    fields = dict(
        binary=0, id1="FRF", id2="", id3="", id4="", id5="", func_type=4, ver_num=0,
        load_case_id=0, rsp_ent_name="engine", rsp_node=rsp, rsp_dir=rdir,
        ref_ent_name="engine", ref_node=ref, ref_dir=fdir, ord_data_type=6,
        num_pts=len(LINES_HZ), abscissa_spacing=1, abscissa_min=0.0, abscissa_inc=0.25,
        z_axis_value=0.0, abscissa_spec_data_type=18, abscissa_len_unit_exp=0,
        abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0, abscissa_axis_units_lab="Hz",
        ordinate_spec_data_type=12, ordinate_len_unit_exp=1, ordinate_force_unit_exp=0,
        ordinate_temp_unit_exp=0, ordinate_axis_units_lab="m/s^2", orddenom_spec_data_type=13,
        orddenom_len_unit_exp=0, orddenom_force_unit_exp=1, orddenom_temp_unit_exp=0,
        orddenom_axis_units_lab="N", z_axis_spec_data_type=0, z_axis_len_unit_exp=0,
        z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0, z_axis_axis_units_lab="",
        data=np.asarray(values, dtype=complex), x=LINES_HZ)
    fields.update(change)
    return pyuff.prepare_58(**fields, return_full_dict=True)


def _write_uff(path: Path, sets) -> Path:
    pyuff.UFF(str(path)).write_sets(list(sets), mode="overwrite")
    return path


def _truth_sets(scale=1.0, **change):
    raw = _raw()
    return [_dataset(p, scale * _direct_frf(raw, p, LINES_HZ), **change) for p in PATHS]


def _true_modes() -> np.ndarray:
    from mountopt.model.modal import solve_modes

    return solve_modes(from_dict(_raw(), "truth").system).frequencies_hz


def _measured_yaml(folder: Path, uff: dict, std_rel=0.01) -> Path:
    modes = [{"frequency_hz": float(f), "std_hz": std_rel * float(f)} for f in _true_modes()]
    path = folder / "m.yaml"
    path.write_text(yaml.safe_dump({"modes": modes, "uff": uff}, sort_keys=False))
    return path


# ------------------------------------------------------------------ the model's transfer FRF


ONE_DOF = {
    "name": "one_dof",
    "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                          "dofs": ["z"]}},
    "elements": {"mount_1": {"body": "engine", "point_mm": [0, 0, 0],
                             "rates_n_per_mm": [100, 100, 200]}},
    "damping": {"loss_factor": 0.05},
}


@pytest.mark.parametrize(("output", "power"), [("receptance", 0), ("mobility", 1),
                                               ("accelerance", 2)])
def test_one_dof_frf_is_the_closed_form(output, power):
    from mountopt.model.frf_points import model_values
    from mountopt.model.measurements import measurements_from_dict

    problem = mountopt.load(copy.deepcopy(ONE_DOF), "one_dof.yaml")
    at = {"body": "engine", "direction": "z"}
    hz = [3.0, 7.0, 7.2, 12.0]  # f_n = √(2e5/100)/2π = 7.118 Hz
    meas = measurements_from_dict({"modes": [{"frequency_hz": 7.1, "std_hz": 0.1}], "frf": [
        {"frequency_hz": f, "output": output, "response": at, "reference": at, "value": 1.0,
         "std": 0.1} for f in hz]}, problem)
    w = 2 * np.pi * np.array(hz)
    closed = np.abs((1j * w) ** power / (2e5 * (1 + 0.05j) - w**2 * 100.0)) * 1e3  # mm per m
    np.testing.assert_allclose(model_values(problem, problem.system, meas.frf), closed,
                               rtol=1e-12)
    assert meas.frf[0].unit == {"receptance": "mm/N", "mobility": "(mm/s)/N",
                                "accelerance": "(mm/s²)/N"}[output]


def test_six_dof_transfer_accelerance_is_the_direct_solve():
    """Points, the CG and signs of directions as a dataset 58 names them; 1-40 Hz."""
    from mountopt.model.frf_points import model_values
    from mountopt.model.measurements import measurements_from_dict

    raw = _raw()
    problem = from_dict(raw, "truth")
    hz = np.array([1.0, 7.5, 9.4, 16.8, 40.0])

    def where(node, direction):
        out = {"body": "engine", "direction": "xyz"[abs(direction) - 1]}
        return out if node == 100 else {**out, "point_mm": POINTS_MM[node]}

    frf = [{"frequency_hz": float(f), "output": "accelerance", "response": where(*p[:2]),
            "reference": where(*p[2:]), "value": 1.0, "std": 0.1} for p in PATHS for f in hz]
    meas = measurements_from_dict({"modes": [{"frequency_hz": 7.0, "std_hz": 0.1}],
                                   "frf": frf}, problem)
    expected = np.concatenate([np.abs(_direct_frf(raw, p, hz)) * 1e3 for p in PATHS])
    np.testing.assert_allclose(model_values(problem, problem.system, meas.frf), expected,
                               rtol=1e-10)
    assert expected.min() > 1e-3  # every path responds


# ---------------------------------------------------------------------- UFF 58: calibration


def test_rates_are_recovered_from_uff58_frfs(tmp_path, capsys):
    _write_uff(tmp_path / "hammer.uff", _truth_sets())
    problem = tmp_path / "car.yaml"
    problem.write_text(PROBLEM.read_text() + PARAMETERS)
    measured = _measured_yaml(tmp_path, {"file": "hammer.uff", "nodes": NODES,
                                         "std_rel": 0.02, "max_lines": 12, "band_hz": [2, 30]})
    code = main(["calibrate", str(problem), "--measured", str(measured), "--out",
                 str(tmp_path / "o"), "--json", "--no-plots", "--starts", "0"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0, payload["warnings"]
    assert payload["status"] == "calibrated" and payload["verification"]["verified"]
    raw = yaml.safe_load(PROBLEM.read_text())
    values = {p["name"]: p for p in payload["parameters"]}
    for (element, axis), factor in FACTORS.items():
        row = values[f"{element}.{'uvw'[axis]}"]
        true = raw["elements"][element]["rates_n_per_mm"][axis] * factor  # the file's × factor
        assert row["value"] == pytest.approx(true, rel=1e-6)
        assert row["start"] != pytest.approx(true, rel=1e-2) and row["std"] > 0
    rows = payload["frf_residuals"]
    assert len(rows) == 3 * 12 and payload["fit"]["measurements"] == 6 + 36
    assert {r["output"] for r in rows} == {"accelerance"}
    assert all(2 <= r["frequency_hz"] <= 30 and r["unit"] == "(mm/s²)/N" for r in rows)
    assert rows[0]["response"] == {"body": "engine", "direction": "z",
                                   "point_mm": POINTS_MM[101]}
    for r in rows:
        assert r["std"] == pytest.approx(0.02 * r["value"], rel=1e-12)
        assert r["model"] == pytest.approx(r["value"], rel=1e-7)
    assert payload["verification"]["frf_max_relative_difference"] < 1e-5
    report = (tmp_path / "o" / "nvhteam_6dof" / "calibrate" / "report.txt").read_text()
    assert "accelerance" in report and "30 Hz, path 3" in report
    assert "path 1: engine.z at (-714.684, 168.271, 440.66) mm → engine.z at (-714.684, " \
        "168.271, 440.66) mm" in report and "path 3: engine.y at (-995.594" in report
    assert "→ engine.y at its CG" in report


def test_frf_lines_read_are_the_dataset_in_file_units(tmp_path):
    """Chosen frequencies, m/s² and mm/s² files (dataset 164), g: the same (mm/s²)/N."""
    from mountopt.model.measurements import MeasuredSpec, measurements_from_dict

    problem = mountopt.load(PROBLEM.read_text(), "car.yaml")
    base = _truth_sets()
    paths = {
        "m.uff": _write_uff(tmp_path / "m.uff", base),
        "g.uff": _write_uff(tmp_path / "g.uff", _truth_sets(1 / 9.80665,
                                                            ordinate_axis_units_lab="g")),
    }
    mm = tmp_path / "mm.uff"
    pyuff.UFF(str(mm)).write_sets([pyuff.prepare_164(
        units_code=2, units_description="mm", temp_mode=1, length=1000.0, force=1.0,
        temp=1.0, temp_offset=273.15, return_full_dict=True),
        *_truth_sets(1000.0, ordinate_axis_units_lab="mm/s^2")], mode="overwrite")
    paths["mm.uff"] = mm
    picks = [5.1, 9.3, 22.0]
    raw = _raw()
    expected = np.concatenate([np.abs(_direct_frf(raw, p, [5.0, 9.25, 22.0])) * 1e3
                               for p in PATHS])  # the lines nearest the picks
    for name, path in paths.items():
        data = {"modes": [{"frequency_hz": 7.0, "std_hz": 0.1}],
                "uff": {"file": path.name, "nodes": NODES, "std_rel": 0.05,
                        "frequencies_hz": picks}}
        MeasuredSpec.model_validate(data)
        meas = measurements_from_dict(data, problem, "m.yaml", folder=tmp_path)
        got = [p.frequency_hz for p in meas.frf]
        assert got == [5.0, 9.25, 22.0] * 3, name
        np.testing.assert_allclose([p.value for p in meas.frf], expected, rtol=1e-6,
                                   err_msg=name)
        np.testing.assert_allclose([p.std for p in meas.frf], 0.05 * expected, rtol=1e-6)


def test_the_transfer_frf_jacobian_is_the_derivative_of_the_direct_solve():
    """The fit's derivative of each |H| (central differences through calibrate's parameter
    mapping) against secants of the direct solve on files with the rate changed in the data."""
    from mountopt.model.calibration_parameters import parameters
    from mountopt.model.measurements import measurements_from_dict
    from mountopt.optim.calibration_fit import Model

    problem = from_dict({**yaml.safe_load(PROBLEM.read_text()),
                         **yaml.safe_load(PARAMETERS)}, "car.yaml")
    hz = [6.0, 11.0, 19.0]

    def where(node, direction):
        out = {"body": "engine", "direction": "xyz"[abs(direction) - 1]}
        return out if node == 100 else {**out, "point_mm": POINTS_MM[node]}

    meas = measurements_from_dict({"modes": [{"frequency_hz": 7.0, "std_hz": 0.1}], "frf": [
        {"frequency_hz": f, "output": "accelerance", "response": where(*p[:2]),
         "reference": where(*p[2:]), "value": 1.0, "std": 0.1} for p in PATHS for f in hz]},
        problem)
    model = Model(problem, parameters(problem), meas)
    jac = model.frf_jacobian(model.to_p([p.start for p in model.pars]))
    h = 1e-4
    for k, key in enumerate(FACTORS):
        up, down = ({key: np.exp(s)} for s in (h, -h))
        secant = np.concatenate([
            (np.abs(_direct_frf(_raw(up), p, hz)) - np.abs(_direct_frf(_raw(down), p, hz)))
            * 1e3 / (2 * h) for p in PATHS])
        np.testing.assert_allclose(jac[:, k], secant, rtol=1e-5, atol=1e-9)
        assert np.abs(secant).max() > 1e-2  # the rate moves these lines


ONE_DOF_PARAMETERS = {"parameters": [
    {"element": "mount_1", "axis": "w", "lower_n_per_mm": 50, "upper_n_per_mm": 800},
    {"body": "engine", "quantity": "mass", "lower_kg": 50, "upper_kg": 400}]}
K_TRUE, M_TRUE = 260.0, 130.0  # N/mm, kg: the file's 200 N/mm and 100 kg both × 1.3


def test_a_hammer_tests_accelerance_fixes_what_the_frequency_cannot(tmp_path):
    """One DOF: f = √(k/m)/2π fixes k/m only; a driving-point accelerance written to a
    dataset 58 from the closed form −ω²/(k(1 + iη) − ω²m) fixes k and m."""
    k, m = K_TRUE * 1e3, M_TRUE
    w = 2 * np.pi * LINES_HZ
    closed = -(w**2) / (k * (1 + 0.05j) - w**2 * m)  # m/s² per N
    _write_uff(tmp_path / "hammer.uff", [_dataset((1, 3, 1, 3), closed)])
    problem = {**copy.deepcopy(ONE_DOF), "calibration": ONE_DOF_PARAMETERS}
    mode = {"frequency_hz": float(np.sqrt(k / m) / (2 * np.pi)), "std_hz": 0.01}
    alone = mountopt.calibrate(copy.deepcopy(problem), {"modes": [mode]}, starts=0)
    assert [u["kind"] for u in alone.unidentifiable] == ["common_scale"]
    measured = tmp_path / "m.yaml"
    measured.write_text(yaml.safe_dump({"modes": [mode], "uff": {
        "file": "hammer.uff", "nodes": {1: "engine"}, "std_rel": 0.02, "max_lines": 8,
        "band_hz": [1.0, 20.0]}}))
    both = mountopt.calibrate(problem, measured, starts=0)
    assert both.status == "calibrated", both.warnings
    assert both.values["mount_1.w"] == pytest.approx(K_TRUE, rel=1e-6)
    assert both.values["engine.mass"] == pytest.approx(M_TRUE, rel=1e-6)
    assert both.unidentifiable == [] and all(p["std"] > 0 for p in both.parameters)
    assert len(both.frf_residuals) == 8
    from mountopt.calibration_report import plot_frf, transfer_paths

    payload = both.to_dict()
    assert list(transfer_paths(payload)) == ["engine.z at its CG → engine.z at its CG"]
    plot_frf(tmp_path / "frf.png", payload, "one_dof")
    assert (tmp_path / "frf.png").stat().st_size > 10_000


def test_with_noise_the_true_rates_lie_within_three_std(tmp_path):
    """2 % multiplicative noise on the lines' magnitudes (std_rel 0.02), 0.5 % on the
    frequencies (their std_hz), seeded: each true rate within 3 std of its estimate."""
    rng = np.random.default_rng(7)
    sets = []
    raw = _raw()
    for p in PATHS:
        h = _direct_frf(raw, p, LINES_HZ)
        sets.append(_dataset(p, h * (1 + 0.02 * rng.standard_normal(len(h)))))
    _write_uff(tmp_path / "hammer.uff", sets)
    f = _true_modes()
    modes = [{"frequency_hz": float(x * (1 + 0.005 * rng.standard_normal())),
              "std_hz": 0.005 * float(x)} for x in f]
    measured = tmp_path / "m.yaml"
    measured.write_text(yaml.safe_dump({"modes": modes, "uff": {
        "file": "hammer.uff", "nodes": NODES, "std_rel": 0.02, "max_lines": 12,
        "band_hz": [2, 30]}}))
    result = mountopt.calibrate(PROBLEM.read_text() + PARAMETERS, measured, starts=0)
    assert result.status == "calibrated", result.warnings
    assert result.fit["chi2_per_measurement"] < 3  # the noise, not a wrong basin
    file_rates = yaml.safe_load(PROBLEM.read_text())["elements"]
    for row in result.parameters:
        element, axis = row["name"].split(".")
        true = file_rates[element]["rates_n_per_mm"]["uvw".index(axis)] * \
            FACTORS[(element, "uvw".index(axis))]
        assert abs(row["value"] - true) <= 3 * row["std"], row
        assert row["value"] != pytest.approx(true, rel=1e-4)  # the noise moved it


def test_a_node_mapped_to_a_body_is_at_its_coordinates_in_the_file(tmp_path):
    """Dataset 15 (in m, dataset 164 length 1) places nodes 101 and 103: `{101: engine}` then
    reads as the explicit point; node 100, without coordinates, falls back to the CG, warned."""
    from mountopt.model.measurements import load_measurements

    units_m = pyuff.prepare_164(units_code=1, units_description="SI", temp_mode=1,
                                length=1.0, force=1.0, temp=1.0, temp_offset=273.15,
                                return_full_dict=True)
    nums = sorted(POINTS_MM)
    nodes15 = pyuff.prepare_15(node_nums=nums, def_cs=[0] * 2, disp_cs=[0] * 2, color=[1] * 2,
                               x=[POINTS_MM[n][0] / 1000 for n in nums],
                               y=[POINTS_MM[n][1] / 1000 for n in nums],
                               z=[POINTS_MM[n][2] / 1000 for n in nums], return_full_dict=True)
    _write_uff(tmp_path / "rig.uff", [units_m, nodes15, *_truth_sets()])
    problem = mountopt.load(PROBLEM.read_text(), "car.yaml")
    uff = {"file": "rig.uff", "std_rel": 0.05, "max_lines": 4}
    by_body = load_measurements(_write_yaml(tmp_path, {"modes": [{"frequency_hz": 7.0,
        "std_hz": 0.1}], "uff": {**uff, "nodes": {n: "engine" for n in NODES}}}), problem)
    explicit = load_measurements(_write_yaml(tmp_path, {"modes": [{"frequency_hz": 7.0,
        "std_hz": 0.1}], "uff": {**uff, "nodes": NODES}}), problem)
    for a, b in zip(by_body.frf, explicit.frf, strict=True):
        np.testing.assert_allclose(a.response.point_mm or (0, 0, 0),
                                   b.response.point_mm or (0, 0, 0), rtol=1e-6)
        assert (a.response.point_mm is None) == (b.response.point_mm is None)
        assert a.value == b.value
    assert by_body.frf[0].response.point_mm is not None
    assert any("node(s) 100 have no coordinates" in n and "CG" in n for n in by_body.notes)


def test_modes_and_frfs_from_one_universal_file(tmp_path):
    """Datasets 55 (the modes, with node coordinates and units in mm: test_calibrate's
    writer) and 58 in one file; its modes' std from mode_std_rel, which is then required."""
    from test_calibrate import UFF_NODES
    from test_calibrate import _true_modes as true_modes  # the same FACTORS
    from test_calibrate import _write_uff as write_modes

    path = write_modes(tmp_path / "rig.uff", true_modes(), UFF_NODES)
    pyuff.UFF(str(path)).write_sets(_truth_sets(1000.0, ordinate_axis_units_lab="mm/s^2"),
                                    mode="add")
    uff = {"file": "rig.uff", "nodes": NODES, "std_rel": 0.02, "max_lines": 12,
           "band_hz": [2, 30]}
    problem = PROBLEM.read_text() + PARAMETERS
    result = mountopt.calibrate(problem, _write_yaml(tmp_path, {"uff": {
        **uff, "mode_std_rel": 0.01}}), starts=0)
    assert result.status == "calibrated", result.warnings
    # dataset 55 holds a frequency to 6 significant digits (pyuff's format): 1e-5 relative
    assert [p["measured_hz"] for p in result.pairs] == pytest.approx(list(_true_modes()),
                                                                     rel=1e-5)
    assert all(r["std_hz"] == pytest.approx(0.01 * r["measured_hz"]) for r in result.residuals)
    assert len(result.frf_residuals) == 36
    raw = yaml.safe_load(PROBLEM.read_text())
    for (element, axis), factor in FACTORS.items():
        true = raw["elements"][element]["rates_n_per_mm"][axis] * factor
        # the rounded frequencies against the exact FRF lines: 1e-4 relative
        assert result.values[f"{element}.{'uvw'[axis]}"] == pytest.approx(true, rel=1e-4)
    from mountopt.model.problem import ProblemError

    with pytest.raises(ProblemError, match="uff.mode_std_rel: '\\(missing\\)'"):
        mountopt.calibrate(problem, _write_yaml(tmp_path, {"uff": uff}), starts=0)


def _write_yaml(folder: Path, data: dict) -> Path:
    path = folder / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# ------------------------------------------------------------------------------ bad input


def _refused(tmp_path, capsys, sets, uff: dict) -> str:
    _write_uff(tmp_path / "hammer.uff", sets)
    problem = tmp_path / "car.yaml"
    problem.write_text(PROBLEM.read_text() + PARAMETERS)
    measured = _measured_yaml(tmp_path, {"file": "hammer.uff", "nodes": NODES, **uff})
    code = main(["calibrate", str(problem), "--measured", str(measured), "--out",
                 str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    return err


RECORD = "hammer.uff: dataset 58 (record 1)."


@pytest.mark.parametrize(("change", "expected"), [
    ({"abscissa_axis_units_lab": "rad/s"}, ["abscissa_axis_units_lab: 'rad/s'", "Hz"]),
    ({"abscissa_spec_data_type": 17}, ["abscissa_spec_data_type: 17", "18 (frequency)"]),
    ({"ordinate_axis_units_lab": "m/s"}, ["ordinate_axis_units_lab: 'm/s'",
                                          "unit of acceleration", "accelerance"]),
    ({"ordinate_axis_units_lab": "Pa"}, ["ordinate_axis_units_lab: 'Pa'", "response unit"]),
    ({"ordinate_axis_units_lab": ""}, ["ordinate_axis_units_lab", "units dataset 164"]),
    ({"ordinate_spec_data_type": 15}, ["ordinate_spec_data_type: 15", "12 (acceleration"]),
    ({"ordinate_len_unit_exp": 0}, ["ordinate_len_unit_exp: 0", "expected 1"]),
    ({"orddenom_spec_data_type": 8}, ["orddenom_spec_data_type: 8", "13 (excitation force)"]),
    ({"orddenom_axis_units_lab": "lbf"}, ["orddenom_axis_units_lab: 'lbf'", "expected N"]),
    ({"func_type": 1}, ["func_type: 1", "expected 4"]),
    ({"rsp_dir": 5}, ["rsp_dir: 5", "translation"]),
    ({"ref_node": 7}, ["ref_node: 7", "uff.nodes in", "100, 101, 103"]),
    ({"ord_data_type": 4, "data": np.ones(len(LINES_HZ))}, ["ord_data_type", "complex"]),
])
def test_a_dataset_that_does_not_fit_is_refused_naming_the_field(tmp_path, capsys, change,
                                                                  expected):
    err = _refused(tmp_path, capsys, _truth_sets(**change), {"std_rel": 0.05})
    assert RECORD in err, err
    for part in expected:
        assert part in err, err


@pytest.mark.parametrize(("uff", "expected"), [
    ({}, ["m.yaml: uff.std_rel: '(missing)'", "no standard deviation"]),
    ({"std_rel": 0.05, "frequencies_hz": [45.0]},
     ["m.yaml: uff.frequencies_hz[0]: 45.0", "[0.25, 40] Hz"]),
    ({"std_rel": 0.05, "frequencies_hz": [5.0], "max_lines": 4}, ["m.yaml: uff", "at most one"]),
    ({"std_rel": 0.05, "band_hz": [30, 20]}, ["m.yaml: uff.band_hz", "lo < hi"]),
    ({"std_rel": 0.05, "nodes": {**NODES, 100: "chassis"}},
     ["m.yaml: uff.nodes.100: 'chassis'", "expected a body of the model (engine)"]),
    ({"std_rel": 0.05, "file": "missing.uff"}, ["m.yaml: uff.file: 'missing.uff'",
                                                 "does not exist"]),
    ({"std_rel": -0.05}, ["m.yaml: uff.std_rel", "greater than 0"]),
])
def test_a_bad_uff_section_is_refused_naming_the_key(tmp_path, capsys, uff, expected):
    err = _refused(tmp_path, capsys, _truth_sets(), uff)
    for part in expected:
        assert part in err, err


def test_a_units_dataset_that_contradicts_the_label_is_refused(tmp_path, capsys):
    units_mm = pyuff.prepare_164(units_code=2, units_description="mm", temp_mode=1,
                                 length=1000.0, force=1.0, temp=1.0, temp_offset=273.15,
                                 return_full_dict=True)
    err = _refused(tmp_path, capsys, [units_mm, *_truth_sets()], {"std_rel": 0.05})
    assert "hammer.uff: dataset 58 (record 2).ordinate_axis_units_lab: 'm/s^2'" in err
    assert "length unit of dataset 164 (1000 per metre)" in err


@pytest.mark.parametrize(("entry", "expected"), [
    ({"rpm": 1000}, ["frf[0]", "frequency_hz alone"]),
    ({"reference": None}, ["frf[0].reference", "(missing)"]),
    ({"response": {"body": "chassis", "direction": "z"}},
     ["frf[0].response.body: 'chassis'", "(engine)"]),
    ({"response": {"body": "engine", "direction": "x"}},
     ["frf[0].response.direction: 'x'", "its DOFs: z"]),
    ({"response": {"body": "engine", "direction": "rx"}}, ["frf[0].response.direction"]),
    ({"output": "dsr", "frequency_hz": None, "rpm": 1000},
     ["frf[0].response", "expected no response for output 'dsr'"]),
])
def test_bad_transfer_entries_name_the_entry(entry, expected):
    from mountopt.model.measurements import measurements_from_dict
    from mountopt.model.problem import ProblemError

    problem = mountopt.load(copy.deepcopy(ONE_DOF), "one_dof.yaml")
    at = {"body": "engine", "direction": "z"}
    point = {"frequency_hz": 5.0, "output": "mobility", "response": at, "reference": at,
             "value": 1.0, "std": 0.1, **entry}
    with pytest.raises(ProblemError) as exc:
        measurements_from_dict({"modes": [{"frequency_hz": 7.1, "std_hz": 0.1}],
                                "frf": [{k: v for k, v in point.items() if v is not None}]},
                               problem, "m.yaml")
    for part in expected:
        assert part in str(exc.value), str(exc.value)


# ------------------------------------------------------------------- the service and submit


def test_submit_reads_the_universal_file_on_the_client_and_the_service_refuses_it(tmp_path):
    from mountopt.cmd_submit import _measured
    from mountopt.service.jobspec import RequestError, check_measured

    _write_uff(tmp_path / "hammer.uff", _truth_sets())
    measured = _measured_yaml(tmp_path, {"file": "hammer.uff", "nodes": NODES,
                                         "std_rel": 0.05, "max_lines": 5})
    text = PROBLEM.read_text()
    sent = _measured(str(measured), tmp_path / "car.yaml", text)
    assert "uff" not in sent and len(sent["frf"]) == 15 and len(sent["modes"]) == 6
    problem = mountopt.load(text, "car.yaml")
    check_measured(yaml.safe_dump(sent), problem)  # what the client sends passes
    with pytest.raises(RequestError) as exc:
        check_measured(measured.read_text(), problem)
    assert "uff.file" in str(exc.value) and "mountopt submit" in str(exc.value)


def test_the_readme_uff_block_is_a_valid_measurement_file(tmp_path):
    """The README's `uff:` example, on a file written here with its node numbers."""
    from mountopt.model.measurements import measurements_from_dict

    readme = (ROOT / "README.md").read_text()
    section = readme.split("### Calibration to test data")[1]
    blocks = [b.split("```")[0] for b in section.split("```yaml\n")[1:]]
    block = next(b for b in blocks if "\nuff:" in b)
    data = yaml.safe_load(block)
    sets = [_dataset((101, 3, 101, 3), _direct_frf(_raw(), (101, 3, 101, 3), LINES_HZ)),
            _dataset((103, -1, 101, 3), _direct_frf(_raw(), (103, -1, 101, 3), LINES_HZ))]
    _write_uff(tmp_path / data["uff"]["file"], sets)
    meas = measurements_from_dict(data, mountopt.load(PROBLEM.read_text(), "car.yaml"),
                                  "M.yaml", folder=tmp_path)
    assert len(meas.frf) == 2 * len(data["uff"]["frequencies_hz"])
    assert {p.output for p in meas.frf} == {"accelerance"}
    # and the transfer `frf:` block before it, with the modes of the uff block
    transfer = yaml.safe_load(next(b for b in blocks if "output: accelerance" in b))
    point = measurements_from_dict({"modes": data["modes"], **transfer},
                                   mountopt.load(PROBLEM.read_text(), "car.yaml")).frf[0]
    assert point.transfer and point.response == point.reference
    assert point.response.point_mm == tuple(POINTS_MM[101])
