"""`mountopt calibrate` and `mountopt.calibrate`: model updating to measured modes.

Every "measured" frequency here is an independent computation: the shipped problem file with
rates (or a mass, a point) changed by known factors in its data, solved by model.modal —
not through calibrate's own parameter mapping (model.calibration_parameters.apply).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict

import mountopt
from mountopt.cli import main

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "nvhteam_6dof.yaml"
# the factors: three rates changed by known amounts
FACTORS = {("mount_1", 2): 1.35, ("mount_2", 0): 0.7, ("mount_3", 1): 1.2}
NAMES = {("mount_1", 2): "mount_1.w", ("mount_2", 0): "mount_2.u", ("mount_3", 1): "mount_3.v"}
RATE_PARAMETERS = """
# what the test may move (appended to the shipped file)
calibration:
  parameters:
    - {element: mount_1, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}  # the big one
    - {element: mount_2, axis: u, lower_n_per_mm: 30, upper_n_per_mm: 400}
    - {element: mount_3, axis: v, lower_n_per_mm: 30, upper_n_per_mm: 400}
"""


def _raw() -> dict:
    return yaml.safe_load(PROBLEM.read_text())


def _true_modes(changes=FACTORS, mass_factor=1.0, point=None):
    """Modes of the shipped file with rates × factors (and its mass, a point, changed)."""
    raw = _raw()
    for (element, axis), factor in changes.items():
        raw["elements"][element]["rates_n_per_mm"][axis] *= factor
    raw["bodies"]["engine"]["mass_kg"] *= mass_factor
    if point is not None:
        element, coord, value = point
        raw["elements"][element]["point_mm"][coord] = value
    return solve_modes(from_dict(raw, "truth").system)


def _true_rates() -> dict[str, float]:
    raw = _raw()
    return {NAMES[key]: raw["elements"][key[0]]["rates_n_per_mm"][key[1]] * f
            for key, f in FACTORS.items()}


@pytest.fixture
def problem_file(tmp_path) -> Path:
    path = tmp_path / "car.yaml"
    path.write_text(PROBLEM.read_text() + RATE_PARAMETERS)
    return path


def _measured(freqs, std_fraction=None, shapes=None) -> dict:
    modes = []
    for j, f in enumerate(freqs):
        entry = {"frequency_hz": float(f)}
        if std_fraction is not None:
            entry["std_hz"] = float(std_fraction * f)
        if shapes is not None:
            entry["shape"] = shapes[j]
        modes.append(entry)
    return {"modes": modes}


def _write(path: Path, data) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


# --------------------------------------------------------------------- the "done when"


def test_noise_free_rates_are_recovered_with_stds_and_the_file_reproduces_them(
        problem_file, tmp_path, capsys):
    truth = _true_modes().frequencies_hz
    measured = _write(tmp_path / "m.yaml", _measured(truth, std_fraction=0.005))
    out = tmp_path / "out"
    code = main(["calibrate", str(problem_file), "--measured", str(measured), "--json",
                 "--out", str(out), "--no-plots"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0, payload["warnings"]
    assert payload["status"] == "calibrated"
    values = {p["name"]: p for p in payload["parameters"]}
    for name, true in _true_rates().items():
        assert values[name]["value"] == pytest.approx(true, rel=1e-4)
        assert values[name]["std"] is not None and values[name]["std"] > 0
        assert values[name]["unit"] == "N/mm"
    assert payload["verification"]["verified"]
    # the written file, as the user runs it: `mountopt modes calibrated.yaml`
    calibrated = out / "nvhteam_6dof" / "calibrate" / "calibrated.yaml"
    assert main(["modes", str(calibrated), "--json", "--out", str(tmp_path / "o2"),
                 "--no-plots"]) == 0
    modes = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose([m["frequency_hz"] for m in modes["modes"]], truth, rtol=1e-5)


def test_calibrated_yaml_keeps_the_users_file_except_the_calibrated_values(
        problem_file, tmp_path):
    truth = _true_modes().frequencies_hz
    measured = _write(tmp_path / "m.yaml", _measured(truth, std_fraction=0.005))
    assert main(["calibrate", str(problem_file), "--measured", str(measured),
                 "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    written = (tmp_path / "out" / "nvhteam_6dof" / "calibrate" / "calibrated.yaml").read_text()
    header, _, body = written.partition("\n\n")
    assert header.startswith("# Calibrated by `mountopt calibrate`")
    old, new = problem_file.read_text().splitlines(), body.splitlines()
    assert len(old) == len(new)  # edited in place: the layout stays line by line
    changed = [(a, b) for a, b in zip(old, new, strict=True) if a != b]
    assert [b.strip() for _a, b in changed] == [
        "name: nvhteam_6dof_calibrated", "rates_n_per_mm: [91, 200, 209.25]",
        "rates_n_per_mm: [102.9, 61, 140]", "rates_n_per_mm: [80, 187.2, 150]"]
    assert "# the big one" in body  # the user's comments stay


def test_with_one_percent_noise_the_true_rates_lie_within_three_std(problem_file):
    # the check on one seeded draw of 1 % noise (seed 0, the first tried)
    truth, true_rates = _true_modes().frequencies_hz, _true_rates()
    noisy = truth * (1 + 0.01 * np.random.default_rng(0).standard_normal(len(truth)))
    result = mountopt.calibrate(mountopt.load(problem_file), _measured(noisy, 0.01))
    assert result.status == "calibrated"
    for p in result.parameters:
        assert abs(p["value"] - true_rates[p["name"]]) <= 3 * p["std"], p


def test_the_stds_match_the_scatter_over_many_noisy_tests(problem_file):
    """Over 40 seeded draws of 1 % noise, the errors / std behave as a standard normal: about
    68 % within one std and nearly all within three. (A single draw can fail 3 std: one draw
    here puts a 3.3 % error on one frequency, and the least-squares estimate, whose cost 5.8
    is below the truth's 19.1, lies 3.4 std from it; that is the data, not the fit.)"""
    problem = mountopt.load(problem_file)
    truth, true_rates = _true_modes().frequencies_hz, _true_rates()
    rng = np.random.default_rng(20261222)
    z = []
    for _trial in range(40):
        noisy = truth * (1 + 0.01 * rng.standard_normal(len(truth)))
        result = mountopt.calibrate(problem, _measured(noisy, std_fraction=0.01), starts=2)
        z += [(p["value"] - true_rates[p["name"]]) / p["std"] for p in result.parameters]
    z = np.abs(np.array(z))
    # 120 checks: binomial sd of the 1-std fraction ≈ 0.043; 3 std: 0.3 % expected outside
    assert 0.55 <= np.mean(z <= 1) <= 0.81, np.mean(z <= 1)
    assert np.mean(z <= 3) >= 0.97, np.sort(z)[-5:]


def test_mass_and_all_rates_together_are_reported_unidentifiable(tmp_path):
    raw = _raw()
    params = [{"body": "engine", "quantity": "mass", "lower_kg": 60, "upper_kg": 250},
              {"body": "engine", "quantity": "inertia", "lower": 0.5, "upper": 2.0}]
    params += [{"element": e, "axis": a, "lower_n_per_mm": 20, "upper_n_per_mm": 600}
               for e in ("mount_1", "mount_2", "mount_3") for a in "uvw"]
    raw["calibration"] = {"parameters": params}
    measured = _measured(_true_modes().frequencies_hz, std_fraction=0.005)
    result = mountopt.calibrate(mountopt.load(raw, "car.yaml"), measured, starts=0)
    assert result.status == "unidentifiable"
    scale = [u for u in result.unidentifiable if u["kind"] == "common_scale"]
    assert len(scale) == 1
    # the direction: every ln-parameter by the same amount, 1/√11 each
    np.testing.assert_allclose(list(scale[0]["direction"].values()), 1 / np.sqrt(11),
                               rtol=1e-3)
    assert set(scale[0]["direction"]) == {"engine.mass", "engine.inertia"} | {
        f"{e}.{a}" for e in ("mount_1", "mount_2", "mount_3") for a in "uvw"}
    assert any("underdetermined" in w for w in result.warnings)  # 11 parameters, 6 modes
    assert all(p["std"] is None for p in result.parameters)


def test_mass_with_some_rates_fixed_is_not_called_confounded():
    # negative control: with the inertia fixed, mass and rates do not scale together
    raw = _raw()
    raw["calibration"] = {"parameters": [
        {"body": "engine", "quantity": "mass", "lower_kg": 60, "upper_kg": 250},
        {"element": "mount_1", "axis": "w", "lower_n_per_mm": 30, "upper_n_per_mm": 400}]}
    truth = _true_modes({("mount_1", 2): 1.2}, mass_factor=1.1).frequencies_hz
    result = mountopt.calibrate(mountopt.load(raw, "car.yaml"), _measured(truth, 0.005))
    assert result.status == "calibrated"
    assert result.unidentifiable == []
    assert result.values["engine.mass"] == pytest.approx(1.1 * 122.922, rel=1e-6)
    assert result.values["mount_1.w"] == pytest.approx(1.2 * 155, rel=1e-6)


def test_a_point_coordinate_and_the_mass_are_recovered_and_written(tmp_path, capsys):
    raw = _raw()
    raw["calibration"] = {"parameters": [
        {"element": "mount_2", "point": "z", "lower_mm": 0, "upper_mm": 120},
        {"body": "engine", "quantity": "mass", "lower_kg": 100, "upper_kg": 150}]}
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    truth = _true_modes({}, mass_factor=0.95, point=("mount_2", 2, 80.0)).frequencies_hz
    measured = _write(tmp_path / "m.yaml", _measured(truth))  # no stds: relative weights
    assert main(["calibrate", str(path), "--measured", str(measured), "--json", "--out",
                 str(tmp_path / "out"), "--no-plots"]) == 0
    payload = json.loads(capsys.readouterr().out)
    values = {p["name"]: p["value"] for p in payload["parameters"]}
    assert values["mount_2.point_z"] == pytest.approx(80.0, rel=1e-6)
    assert values["engine.mass"] == pytest.approx(0.95 * 122.922, rel=1e-6)
    assert payload["fit"]["scale_source"] == "residual"
    written = yaml.safe_load((tmp_path / "out" / "nvhteam_6dof" / "calibrate" /
                              "calibrated.yaml").read_text())
    assert written["elements"]["mount_2"]["point_mm"][2] == pytest.approx(80.0, abs=1e-6)
    assert written["bodies"]["engine"]["mass_kg"] == pytest.approx(0.95 * 122.922, abs=1e-6)


# --------------------------------------------------------------------------- derivatives


def test_the_jacobian_is_the_derivative_of_the_residuals():
    """Every kind of parameter: the exact Jacobian against central differences."""
    from mountopt.model.calibration_parameters import parameters
    from mountopt.model.measurements import measurements_from_dict
    from mountopt.optim.calibration_fit import Model

    raw = _raw()
    raw["bodies"]["engine"]["inertia_convention"] = "products"  # the sign of an entry too
    raw["bodies"]["engine"]["inertia_kg_m2"] = [[5.163, -0.301, 0.368], [-0.301, 3.458, -0.222],
                                               [0.368, -0.222, 4.431]]
    raw["calibration"] = {"parameters": [
        {"element": "mount_1", "axis": "w", "lower_n_per_mm": 30, "upper_n_per_mm": 400},
        {"element": "mount_3", "point": "x", "lower_mm": -1100, "upper_mm": -900},
        {"body": "engine", "quantity": "cg_y", "lower_mm": -200, "upper_mm": -100},
        {"body": "engine", "quantity": "mass", "lower_kg": 100, "upper_kg": 150},
        {"body": "engine", "quantity": "inertia", "lower": 0.5, "upper": 2},
        {"body": "engine", "quantity": "inertia_yy", "lower_kg_m2": 2, "upper_kg_m2": 5},
        {"body": "engine", "quantity": "inertia_xz", "lower_kg_m2": -1, "upper_kg_m2": 1,
         "prior": {"mean": 0.3, "std": 0.1}}]}
    problem = from_dict(raw, "car.yaml")
    pars = parameters(problem)
    meas = measurements_from_dict(_measured(_true_modes().frequencies_hz, 0.01), problem)
    model = Model(problem, pars, meas)
    p0 = model.to_p([p.start for p in pars]) + 0.01
    model.pairing = model.pair(model.to_theta(p0))
    jac = model.evaluate(p0).jacobian
    h = 1e-6
    for k in range(len(pars)):
        step = np.zeros(len(pars))
        step[k] = h
        fd = (model.evaluate(p0 + step).residuals - model.evaluate(p0 - step).residuals) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max(),
                                   err_msg=pars[k].name)


# ------------------------------------------------------------------------- pairing, inputs


def test_shapes_pair_shuffled_modes_by_mac(problem_file, tmp_path):
    modes = _true_modes()
    shapes = [{lab: float(modes.shapes[i, j]) for i, lab in enumerate(modes.dof_labels)}
              for j in range(6)]
    order = [3, 0, 5, 1, 4, 2]
    measured = {"modes": [{"frequency_hz": float(modes.frequencies_hz[j]), "std_hz": 0.05,
                           "shape": shapes[j]} for j in order]}
    result = mountopt.calibrate(mountopt.load(problem_file), measured)
    assert [p["model_mode"] - 1 for p in result.pairs] == order
    assert all(p["by"] == "mac" and p["mac"] == pytest.approx(1.0, abs=1e-9)
               for p in result.pairs)
    assert result.status == "calibrated"
    for name, true in _true_rates().items():
        assert result.values[name] == pytest.approx(true, rel=1e-4)


def test_mac_plot_and_report_are_written(problem_file, tmp_path):
    modes = _true_modes()
    measured = {"modes": [{"frequency_hz": float(modes.frequencies_hz[j]), "std_hz": 0.05,
                           "shape": {"engine.z": float(modes.shapes[2, j]),
                                     "engine.rx": float(modes.shapes[3, j])}}
                          for j in range(6)]}
    _write(tmp_path / "m.yaml", measured)
    assert main(["calibrate", str(problem_file), "--measured", str(tmp_path / "m.yaml"),
                 "--out", str(tmp_path / "out")]) == 0
    folder = tmp_path / "out" / "nvhteam_6dof" / "calibrate"
    for name in ("calibration.json", "calibrated.yaml", "report.txt", "frequencies.png",
                 "mac.png"):
        assert (folder / name).stat().st_size > 0, name
    assert "f meas Hz" in (folder / "report.txt").read_text()


def test_csv_measurements(problem_file, tmp_path):
    truth = _true_modes().frequencies_hz
    csv = tmp_path / "m.csv"
    rows = "".join(f"{float(f)!r},{0.01 * float(f)!r}\n" for f in truth)
    csv.write_text("frequency_hz,std_hz\n" + rows)
    result = mountopt.calibrate(problem_file, csv)
    for name, true in _true_rates().items():
        assert result.values[name] == pytest.approx(true, rel=1e-4)


def test_posterior_tolerances_are_what_robust_reads(problem_file, tmp_path):
    truth = _true_modes().frequencies_hz
    result = mountopt.calibrate(mountopt.load(problem_file), _measured(truth, 0.01),
                                posterior_tolerances=True, tolerance_sigmas=2.0)
    written = tmp_path / "calibrated.yaml"
    written.write_text(result.calibrated_yaml)
    tol = mountopt.load(written).tolerances.to_dict()["rates_percent"]
    assert set(tol) == set(NAMES.values())
    for p in result.parameters:
        assert tol[p["name"]] == pytest.approx(2 * p["std_percent"], rel=1e-6)


def test_fewer_modes_than_parameters_warns_underdetermined(problem_file):
    truth = _true_modes().frequencies_hz[:2]
    result = mountopt.calibrate(mountopt.load(problem_file), _measured(truth, 0.01), starts=0)
    assert any("underdetermined" in w for w in result.warnings)
    assert result.status == "unidentifiable"
    assert result.unidentifiable and result.unidentifiable[0]["kind"] == "null_direction"


def test_frequencies_in_rad_per_s_are_warned_about(problem_file, capsys, tmp_path):
    truth = 2 * np.pi * _true_modes().frequencies_hz
    measured = _write(tmp_path / "m.yaml", _measured(truth, 0.01))
    code = main(["calibrate", str(problem_file), "--measured", str(measured), "--out",
                 str(tmp_path / "out"), "--no-plots", "--starts", "1"])
    err = capsys.readouterr().err
    assert code == 1
    assert "rad/s" in err and "cannot get near" in err


GOOD_MEASURED = {"modes": [{"frequency_hz": 7.5}, {"frequency_hz": 8.0}, {"frequency_hz": 9.4},
                           {"frequency_hz": 12.0}]}


@pytest.mark.parametrize("parameters, expected", [
    ("- {element: mount_9, axis: w, lower_n_per_mm: 30, upper_n_per_mm: 400}",
     ["calibration.parameters[0].element", "'mount_9'", "mount_1, mount_2, mount_3"]),
    ("- {element: mount_1, axis: q, lower_n_per_mm: 30, upper_n_per_mm: 400}",
     ["calibration.parameters[0].axis", "'q'", "'u', 'v' or 'w'"]),
    ("- {element: mount_1, axis: w, lower_mm: 30, upper_mm: 400}",
     ["calibration.parameters[0]", "lower_n_per_mm and upper_n_per_mm"]),
    ("- {element: mount_1, axis: w, lower_n_per_mm: 200, upper_n_per_mm: 400}",
     ["calibration.parameters[0]", "mount_1.w", "155", "outside the bounds"]),
    ("- {body: chassis, quantity: mass, lower_kg: 1, upper_kg: 400}",
     ["calibration.parameters[0].body", "'chassis'", "engine"]),
])
def test_bad_parameters_name_the_entry(parameters, expected, calibrate_error):
    text = PROBLEM.read_text() + "calibration:\n  parameters:\n    " + parameters + "\n"
    err = calibrate_error(text, GOOD_MEASURED)
    for part in expected:
        assert part in err, err


@pytest.mark.parametrize("measured, expected", [
    ("modes:\n  - {frequency_hz: 7.5}\n  - {frequency_hz: .nan}\n",
     ["m.yaml", "modes[1].frequency_hz", "finite number"]),
    ("modes:\n  - {frequency_hz: 7.5}\n  - {frequency_hz: 8}\n  - {frequency_hz: -9.4}\n",
     ["modes[2].frequency_hz", "-9.4", "greater than 0"]),
    ("modes:\n  - {frequency_hz: 7.5, std_hz: 0.1}\n  - {frequency_hz: 8}\n",
     ["modes[1].std_hz", "every mode or for none"]),
    ("modes:\n  - {frequency_hz: 7.5, shape: {engine.q: 1}}\n",
     ["modes[0].shape.engine.q", "engine.x"]),
    ("modes:\n  - {frequency: 7.5}\n", ["modes[0].frequency", "unknown key",
                                        "did you mean 'frequency_hz'"]),
    ("modes: []\n", ["modes", "at least one"]),
])
def test_bad_measurements_name_the_entry(measured, expected, calibrate_error):
    err = calibrate_error(PROBLEM.read_text() + RATE_PARAMETERS, measured)
    for part in expected:
        assert part in err, err


def test_a_problem_without_a_calibration_section_is_an_input_error(calibrate_error):
    err = calibrate_error(PROBLEM.read_text(), GOOD_MEASURED)
    assert "calibration" in err and "parameters" in err


def test_bad_options_name_the_option(problem_file, tmp_path, capsys):
    m = _write(tmp_path / "m.yaml", GOOD_MEASURED)
    code = main(["calibrate", str(problem_file), "--measured", str(m), "--starts", "-1",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    assert "--starts" in capsys.readouterr().err


def test_the_schema_documents_calibration(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    props = schema["$defs"]["CalibrationParameterSpec"]["properties"]
    for key in ("element", "axis", "point", "body", "quantity", "lower_n_per_mm", "lower_kg",
                "prior"):
        assert key in props


def test_result_round_trips_through_to_dict(problem_file):
    result = mountopt.calibrate(problem_file, _measured(_true_modes().frequencies_hz, 0.01))
    payload = result.to_dict()
    assert "calibrated_yaml" not in payload
    assert json.loads(json.dumps(payload)) == payload
    back = mountopt.CalibrationResult.from_dict(copy.deepcopy(payload))
    assert back.to_dict() == payload
    assert set(payload["parameters"][0]) >= {"name", "value", "start", "std", "unit"}


def test_the_readme_calibration_example_runs():
    """The README's two YAML blocks (the parameters and M.yaml) as a user would paste them
    into dataset A's file: they validate, name their parameters and run."""
    readme = (PROBLEM.parents[1] / "README.md").read_text()
    section = readme.split("### Calibration to test data")[1]
    blocks = [b.split("```")[0] for b in section.split("```yaml\n")[1:3]]
    problem = mountopt.load(PROBLEM.read_text() + blocks[0], "readme.yaml")
    result = mountopt.calibrate(problem, yaml.safe_load(blocks[1]), starts=0)
    assert [p["name"] for p in result.parameters] == [
        "mount_1.w", "mount_2.point_z", "engine.mass", "engine.cg_x", "engine.inertia",
        "engine.inertia_xz"]
    assert result.pairs[0]["by"] == "mac" and result.pairs[1]["by"] == "order"
    assert any("underdetermined" in w for w in result.warnings)  # 2 modes + 1 prior < 6


def test_inertia_entries_are_recovered_and_written_as_a_tensor(tmp_path, capsys):
    """An inertia written as a diagonal: calibrating an off-diagonal entry writes the full
    tensor (the round-trip path), and the file reproduces the modes."""
    raw = _raw()
    diag = [5.163, 3.458, 4.431]  # dataset A's diagonal, its products dropped
    raw["bodies"]["engine"]["inertia_kg_m2"] = diag
    truth_raw = copy.deepcopy(raw)
    tensor = np.diag(diag).tolist()
    tensor[0][2] = tensor[2][0] = -0.368
    tensor[1][1] = 1.1 * diag[1]
    truth_raw["bodies"]["engine"]["inertia_kg_m2"] = tensor
    truth = solve_modes(from_dict(truth_raw, "truth").system).frequencies_hz
    raw["calibration"] = {"parameters": [
        {"body": "engine", "quantity": "inertia_xz", "lower_kg_m2": -1, "upper_kg_m2": 1},
        {"body": "engine", "quantity": "inertia_yy", "lower_kg_m2": 2, "upper_kg_m2": 6}]}
    path = tmp_path / "b.yaml"
    path.write_text("# a comment the round trip keeps\n" + yaml.safe_dump(raw, sort_keys=False))
    measured = _write(tmp_path / "m.yaml", _measured(truth, 0.005))
    out = tmp_path / "out"
    assert main(["calibrate", str(path), "--measured", str(measured), "--json", "--out",
                 str(out), "--no-plots"]) == 0
    payload = json.loads(capsys.readouterr().out)
    values = {p["name"]: p["value"] for p in payload["parameters"]}
    assert values["engine.inertia_xz"] == pytest.approx(-0.368, rel=1e-5)
    assert values["engine.inertia_yy"] == pytest.approx(1.1 * diag[1], rel=1e-5)
    calibrated = out / "nvhteam_6dof" / "calibrate" / "calibrated.yaml"
    text = calibrated.read_text()
    assert "# a comment the round trip keeps" in text
    written = yaml.safe_load(text)["bodies"]["engine"]["inertia_kg_m2"]
    np.testing.assert_allclose(written, tensor, atol=1e-6)
    assert main(["modes", str(calibrated), "--json", "--out", str(tmp_path / "o2"),
                 "--no-plots"]) == 0
    modes = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose([m["frequency_hz"] for m in modes["modes"]], truth, rtol=1e-5)


def _write_uff(path: Path, modes, nodes_mm: dict[int, list[float]], units=True) -> Path:
    """A universal file as a test rig writes one: units (164, mm), node coordinates (15) and
    one dataset 55 per mode with each node's translation d = T(r − c)·q (in mm), q the mode's
    CG motion from the model (an independent computation of what the nodes see)."""
    import pyuff
    from mountopt.model.system import point_transfer

    cg = np.array(_raw()["bodies"]["engine"]["cg_mm"]) / 1000
    sets = []
    if units:
        sets.append(pyuff.prepare_164(units_code=2, units_description="mm (milli newton)",
                                      temp_mode=1, length=1000.0, force=1.0, temp=1.0,
                                      temp_offset=273.15, return_full_dict=True))
    nums = sorted(nodes_mm)
    sets.append(pyuff.prepare_15(node_nums=nums, def_cs=[0] * len(nums),
                                 disp_cs=[0] * len(nums), color=[1] * len(nums),
                                 x=[nodes_mm[n][0] for n in nums],
                                 y=[nodes_mm[n][1] for n in nums],
                                 z=[nodes_mm[n][2] for n in nums], return_full_dict=True))
    for j in range(len(modes.frequencies_hz)):
        motion = np.array([point_transfer(np.array(nodes_mm[n]) / 1000 - cg) @ modes.shapes[:, j]
                           for n in nums]) * 1000  # mm
        sets.append(pyuff.prepare_55(
            model_type=1, analysis_type=2, data_ch=2, spec_data_type=8, data_type=2,
            n_data_per_node=3, r1=motion[:, 0], r2=motion[:, 1], r3=motion[:, 2],
            load_case=1, mode_n=j + 1, freq=float(modes.frequencies_hz[j]), modal_m=1.0,
            modal_damp_vis=0.0, modal_damp_his=0.0, node_nums=np.array(nums),
            id1="calibration test", id2="mode", id3="NONE", id4="NONE", id5="NONE"))
    uff = pyuff.UFF(str(path))
    uff.write_sets(sets, mode="overwrite")
    return path


UFF_NODES = {1: [-714.684, 168.271, 440.660], 2: [-481.684, -490.681, 57.0],
             3: [-995.594, -429.996, 116.167], 4: [-807.0, -154.0, 500.0]}


def test_modes_from_a_universal_file_pair_by_mac_and_recover_the_rates(problem_file, tmp_path):
    pytest.importorskip("pyuff")  # the `uff` extra (in `dev`); without it: a skip that says so
    path = _write_uff(tmp_path / "hammer.uff", _true_modes(), UFF_NODES)
    result = mountopt.calibrate(problem_file, path)
    assert all(p["by"] == "mac" and p["mac"] == pytest.approx(1.0, abs=1e-6)
               for p in result.pairs)
    # the format writes 6 significant digits (%13.5e): the rates follow to about 1e-5
    for name, true in _true_rates().items():
        assert result.values[name] == pytest.approx(true, rel=1e-3)


def test_a_universal_file_without_units_is_refused(problem_file, tmp_path, capsys):
    pytest.importorskip("pyuff")
    path = _write_uff(tmp_path / "hammer.uff", _true_modes(), UFF_NODES, units=False)
    code = main(["calibrate", str(problem_file), "--measured", str(path), "--out",
                 str(tmp_path / "out"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2 and "hammer.uff" in err and "dataset 164" in err, err


def test_a_std_as_large_as_the_value_is_poorly_determined_not_calibrated(problem_file):
    """Six exact frequencies each given with a 50 % std: the fit is regular (no null
    direction) but the stds of the rates exceed the rates themselves (Gauss–Newton: the
    std scales with the measurement std, √(JᵀJ)⁻¹ with J ∝ 1/std), so the status says the
    data do not fix them and the exit is 1, not "calibrated"."""
    truth = _true_modes().frequencies_hz
    sharp = mountopt.calibrate(mountopt.load(problem_file), _measured(truth, 0.005), starts=0)
    assert sharp.status == "calibrated"
    vague = mountopt.calibrate(mountopt.load(problem_file), _measured(truth, 0.5), starts=0)
    stds = {p["name"]: p["std_percent"] for p in vague.parameters}
    # the stds scale with the measurement std: 100× the sharp test's
    for p in sharp.parameters:
        assert stds[p["name"]] == pytest.approx(100 * p["std_percent"], rel=1e-3)
    assert any(v > 100 for v in stds.values())
    assert vague.status == "poorly_determined"
    assert any("poorly determined" in w for w in vague.warnings)
