"""`mountopt calibrate` with measured FRF points (`frf:` entries, output `dsr`; transfer FRFs
and the `uff:` section: test_calibrate_uff58.py).

Every "measured" value here is an independent computation: a problem file with rates (or the
mass) changed in its data, its modes solved by model.modal and its seat-rail response by
model.response.sweep — or, for the one-DOF case, the closed form — never through calibrate's
own parameter mapping (model.calibration_parameters.apply).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model import response
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict

import mountopt
from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
VEHICLE = PROBLEMS / "nvhteam_13dof.yaml"  # engine on mounts, chassis, wheels; a `dsr` point
RATES = {"mount_1": 1.3, "mount_2": 0.8}  # the true w rates: the file's × these
PARAMETERS = """
calibration:
  parameters:
    - {element: mount_1, axis: w, lower_n_per_mm: 50, upper_n_per_mm: 400}
    - {element: mount_2, axis: w, lower_n_per_mm: 50, upper_n_per_mm: 400}
"""
SPEEDS = (1000.0, 2500.0)  # rpm of the measured DSR points


SECOND_ORDER = {"order": 4, "force_n": [0, 0, 40]}  # a second order: RSS differs from order 2


def _vehicle(factors=RATES, two_orders=False) -> dict:
    raw = yaml.safe_load(VEHICLE.read_text())
    if two_orders:
        raw["excitation"]["harmonics"].append(SECOND_ORDER)
    for element, f in factors.items():
        raw["elements"][element]["rates_n_per_mm"][2] *= f
    return raw


def _truth(factors=RATES):
    """The vehicle with the true rates: its modes and DSR (RSS over orders) at SPEEDS."""
    problem = from_dict(_vehicle(factors), "truth")
    dsr = response.sweep(problem, rpm=list(SPEEDS))["dsr_acceleration_mm_s2"]
    return solve_modes(problem.system).frequencies_hz, dsr


def _measured(freqs, dsr, std=0.01) -> dict:
    return {"modes": [{"frequency_hz": float(f), "std_hz": std * float(f)} for f in freqs],
            "frf": [{"rpm": r, "output": "dsr", "value": float(v), "std": std * float(v)}
                    for r, v in zip(SPEEDS, dsr, strict=True)]}


def test_rates_are_recovered_from_modes_and_dsr_points(tmp_path, capsys):
    freqs, dsr = _truth()
    problem = tmp_path / "car.yaml"
    problem.write_text(VEHICLE.read_text() + PARAMETERS)
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump(_measured(freqs[:4], dsr)))  # the four lowest modes only
    code = main(["calibrate", str(problem), "--measured", str(m), "--out", str(tmp_path / "o"),
                 "--json", "--no-plots"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0, payload["warnings"]
    assert payload["status"] == "calibrated"
    values = {p["name"]: p for p in payload["parameters"]}
    raw = yaml.safe_load(VEHICLE.read_text())
    for element, f in RATES.items():
        true = raw["elements"][element]["rates_n_per_mm"][2] * f
        assert values[f"{element}.w"]["value"] == pytest.approx(true, rel=1e-4)
        assert values[f"{element}.w"]["std"] > 0
    rows = payload["frf_residuals"]
    assert [r["rpm"] for r in rows] == list(SPEEDS)
    for r, v in zip(rows, dsr, strict=True):
        assert r["output"] == "dsr" and r["unit"] == "mm/s²" and r["value"] == v
        assert r["model"] == pytest.approx(v, rel=1e-6)
        assert r["start"] != pytest.approx(v, rel=1e-3)  # the file's rates did not fit
    assert payload["fit"]["frf_points"] == 2 and payload["fit"]["measurements"] == 6
    assert payload["verification"]["verified"]
    assert payload["verification"]["frf_max_relative_difference"] < 1e-5
    report = (tmp_path / "o" / "nvhteam_13dof" / "calibrate" / "report.txt").read_text()
    assert "FRF points" in report and "2500 rpm" in report
    # the written file, loaded as a problem, gives the measured DSR (independent: response)
    written = mountopt.load(tmp_path / "o" / "nvhteam_13dof" / "calibrate" / "calibrated.yaml")
    again = response.sweep(written, rpm=list(SPEEDS))["dsr_acceleration_mm_s2"]
    np.testing.assert_allclose(again, dsr, rtol=1e-5)


def test_the_frf_jacobian_is_the_derivative_of_the_response():
    """The fit's central differences (through calibrate's parameter mapping) against a secant
    of model.response on files with the rate changed in their data."""
    from mountopt.model.calibration_parameters import parameters
    from mountopt.model.measurements import measurements_from_dict
    from mountopt.optim.calibration_fit import Model

    freqs, dsr = _truth()
    raw = {**_vehicle({}, two_orders=True), **yaml.safe_load(PARAMETERS)}
    problem = from_dict(raw, "car.yaml")
    meas = measurements_from_dict(_measured(freqs[:4], dsr), problem)
    meas = type(meas)(meas.file, meas.modes, (*meas.frf, _order_point(problem)))
    model = Model(problem, parameters(problem), meas)
    p0 = model.to_p([p.start for p in model.pars])
    # the values themselves: RSS over both orders, and order 2 alone at 1000 rpm
    at_file = response.sweep(from_dict(_vehicle({}, two_orders=True), "file"), rpm=list(SPEEDS))
    np.testing.assert_allclose(model.frf_values(p0), [*at_file["dsr_acceleration_mm_s2"],
                                                      at_file["per_order"][2.0][0]], rtol=1e-12)
    assert at_file["per_order"][2.0][0] < 0.99 * at_file["dsr_acceleration_mm_s2"][0]
    jac = model.frf_jacobian(p0)
    h = 1e-4
    for k, element in enumerate(("mount_1", "mount_2")):
        up, down = (response.sweep(from_dict(_vehicle({element: np.exp(s)}, True), "fd"),
                                   rpm=list(SPEEDS)) for s in (h, -h))
        secant = [(up["dsr_acceleration_mm_s2"][i] - down["dsr_acceleration_mm_s2"][i]) / (2 * h)
                  for i in range(2)]
        secant.append((up["per_order"][2.0][0] - down["per_order"][2.0][0]) / (2 * h))
        np.testing.assert_allclose(jac[:, k], secant, rtol=1e-5)
        assert np.all(np.abs(jac[:, k]) > 1e-3)  # each point responds to each rate


def _order_point(problem):
    """A spectral line: order 2 at 1000/60 × 2 = 33.33 Hz, i.e. 1000 rpm."""
    from mountopt.model.frf_points import frf_point
    from mountopt.model.measurements import MeasuredFrfSpec

    spec = MeasuredFrfSpec(output="dsr", frequency_hz=2 * 1000 / 60, value=1.0, std=0.1)
    point = frf_point("m.yaml", 2, spec, problem)
    assert point.rpm == pytest.approx(1000.0) and point.order == 2.0
    return point


# One body, one DOF (z), one mount: f = √(k/m)/2π fixes only k/m; the seat-rail acceleration
# under a force F at the crank frequency ω, |a| = ω²F / |k(1 + iη) − ω²m| (closed form),
# fixes the scale.
ONE_DOF = {
    "name": "one_dof",
    "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                          "dofs": ["z"]}},
    "elements": {"mount_1": {"body": "engine", "point_mm": [0, 0, 0],
                             "rates_n_per_mm": [100, 100, 200]}},
    "damping": {"loss_factor": 0.05},
    "excitation": {"idle_rpm": 900, "order": 1, "sweep_rpm": [600, 6000],
                   "harmonics": [{"order": 1, "force_n": [0, 0, 100]}]},
    "dsr": {"body": "engine", "point_mm": [0, 0, 0], "direction": "z"},
    "calibration": {"parameters": [
        {"element": "mount_1", "axis": "w", "lower_n_per_mm": 50, "upper_n_per_mm": 800},
        {"body": "engine", "quantity": "mass", "lower_kg": 50, "upper_kg": 400}]},
}
K_TRUE, M_TRUE = 260.0, 130.0  # N/mm, kg: the file's 200 N/mm, 100 kg both × 1.3


def _closed_form(rpm: float) -> tuple[float, float]:
    """(natural frequency Hz, |a| mm/s²) of the one-DOF model with the true k, m."""
    k, m, w = K_TRUE * 1e3, M_TRUE, 2 * np.pi * rpm / 60
    return np.sqrt(k / m) / (2 * np.pi), 1e3 * w**2 * 100 / abs(k * (1 + 0.05j) - w**2 * m)


def test_frequencies_alone_cannot_separate_rate_and_mass_but_a_dsr_point_can():
    f, a = _closed_form(1500.0)
    modes = {"modes": [{"frequency_hz": f, "std_hz": 0.01}]}
    alone = mountopt.calibrate(copy.deepcopy(ONE_DOF), modes, starts=0)
    assert alone.status == "unidentifiable"
    assert [u["kind"] for u in alone.unidentifiable] == ["common_scale"]
    assert all(p["std"] is None for p in alone.parameters)
    both = mountopt.calibrate(copy.deepcopy(ONE_DOF), {**modes, "frf": [
        {"rpm": 1500.0, "output": "dsr", "value": a, "std": 0.01 * a}]})
    assert both.status == "calibrated", both.warnings
    assert both.unidentifiable == []
    assert both.values["mount_1.w"] == pytest.approx(K_TRUE, rel=1e-6)
    assert both.values["engine.mass"] == pytest.approx(M_TRUE, rel=1e-6)
    assert all(p["std"] > 0 for p in both.parameters)


# ------------------------------------------------------------------------- bad input


MODE = "modes:\n  - {frequency_hz: 7.8, std_hz: 0.1}\nfrf:\n"


@pytest.mark.parametrize(("entry", "expected"), [
    ("  - {rpm: 1000, output: dsr, value: 30}\n", ["m.yaml", "frf[0].std", "missing"]),
    ("  - {rpm: 1000, output: force, value: 30, std: 1}\n", ["frf[0].output", "force", "dsr"]),
    ("  - {rpm: 1000, output: dsr, value: -30, std: 1}\n", ["frf[0].value", "-30",
                                                             "greater than 0"]),
    ("  - {rpm: 1000, output: dsr, value: 30, std: 0}\n", ["frf[0].std", "greater than 0"]),
    ("  - {rpm: 1000, output: dsr, value: 30, std: 1}\n  - {rpm: 300, output: dsr, value: 30,"
     " std: 1}\n", ["frf[1].rpm", "300", "sweep_rpm [600, 6000]"]),
    ("  - {frequency_hz: 500, output: dsr, value: 30, std: 1}\n",
     ["frf[0].frequency_hz", "500", "sweep_rpm", "order 2 at 15000 rpm"]),
    ("  - {rpm: 1000, frequency_hz: 33, output: dsr, value: 30, std: 1}\n",
     ["frf[0]", "exactly one of rpm"]),
    ("  - {output: dsr, value: 30, std: 1}\n", ["frf[0]", "exactly one of rpm"]),
    ("  - {rpm: 1000, order: 3, output: dsr, value: 30, std: 1}\n",
     ["frf[0].order", "3", "expected an order the problem excites: 2"]),
    ("  - {rpm: 1000, output: dsr, value: .nan, std: 1}\n", ["frf[0].value", "finite"]),
])
def test_bad_frf_entries_name_the_entry(entry, expected, calibrate_error):
    err = calibrate_error(VEHICLE.read_text() + PARAMETERS, MODE + entry)
    for part in expected:
        assert part in err, err


def test_frf_points_need_mode_stds_and_a_seat_rail_point(calibrate_error):
    point = "  - {rpm: 1000, output: dsr, value: 30, std: 1}\n"
    err = calibrate_error(VEHICLE.read_text() + PARAMETERS,
                 "modes:\n  - {frequency_hz: 7.8}\nfrf:\n" + point)
    assert "modes[0].std_hz" in err and "frf" in err
    rigid = (PROBLEMS / "nvhteam_6dof.yaml").read_text() + PARAMETERS  # no `dsr` section
    err = calibrate_error(rigid, MODE + point)
    assert "frf[0]" in err and "`dsr` section" in err


# ------------------------------------------------------------- universal file, dataset 58


def _frf_set():
    """A dataset 58 as a rig writes one: an accelerance (m/s² per N) at a node, 0–50 Hz."""
    import pyuff

    f = np.linspace(0.0, 50.0, 51)
    return pyuff.prepare_58(
        binary=0, id1="FRF", id2="", id3="", id4="", id5="", func_type=4, ver_num=0,
        load_case_id=0, rsp_ent_name="seat", rsp_node=4, rsp_dir=3, ref_ent_name="engine",
        ref_node=1, ref_dir=3, ord_data_type=5, num_pts=len(f), abscissa_spacing=1,
        abscissa_min=0.0, abscissa_inc=1.0, z_axis_value=0.0, abscissa_spec_data_type=18,
        abscissa_len_unit_exp=0, abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0,
        abscissa_axis_units_lab="Hz", ordinate_spec_data_type=12, ordinate_len_unit_exp=1,
        ordinate_force_unit_exp=0, ordinate_temp_unit_exp=0, ordinate_axis_units_lab="m/s^2",
        orddenom_spec_data_type=13, orddenom_len_unit_exp=0, orddenom_force_unit_exp=1,
        orddenom_temp_unit_exp=0, orddenom_axis_units_lab="N", z_axis_spec_data_type=0,
        z_axis_len_unit_exp=0, z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0,
        z_axis_axis_units_lab="", data=(1 + 0.1j) * np.ones(len(f)), x=f,
        return_full_dict=True)


def test_a_universal_files_frfs_given_directly_are_named_not_silently_dropped(tmp_path,
                                                                             capsys):
    pytest.importorskip("pyuff")
    import pyuff
    from test_calibrate import PROBLEM, RATE_PARAMETERS, UFF_NODES, _true_modes, _write_uff

    problem = tmp_path / "car.yaml"
    problem.write_text(PROBLEM.read_text() + RATE_PARAMETERS)
    # dataset 55 modes and a dataset 58: the modes are read, the FRF skipped with a warning
    both = _write_uff(tmp_path / "hammer.uff", _true_modes(), UFF_NODES)
    pyuff.UFF(str(both)).write_sets([_frf_set()], mode="add")
    result = mountopt.calibrate(problem, both, starts=0)
    assert result.status == "calibrated"
    assert any("hammer.uff: 1 dataset(s) 58 skipped" in w and "`uff: {file, nodes" in w
               for w in result.warnings), result.warnings
    # only a dataset 58: refused, naming it
    only = tmp_path / "frf.uff"
    pyuff.UFF(str(only)).write_sets([_frf_set()], mode="overwrite")
    code = main(["calibrate", str(problem), "--measured", str(only), "--out",
                 str(tmp_path / "out"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "frf.uff: dataset 58 (record 1)" in err and "`uff: {file, nodes" in err, err


def test_the_readme_frf_example_runs():
    """The README's FRF block on the file it names, with two rates as parameters."""
    readme = (PROBLEMS.parent / "README.md").read_text()
    section = readme.split("### Calibration to test data")[1]
    block = section.split("```yaml\n")[3].split("```")[0]
    assert "frf:" in block
    result = mountopt.calibrate(mountopt.load(VEHICLE.read_text() + PARAMETERS, "readme.yaml"),
                                yaml.safe_load(block), starts=0)
    rows = result.frf_residuals
    assert [(r["rpm"], r["order"]) for r in rows] == [(1000, None), (2400, 2), (2400, 2)]
    assert rows[2]["frequency_hz"] == pytest.approx(80.0)
    assert result.fit["frf_points"] == 3 and result.status != "not_converged"


def test_dsr_points_the_model_cannot_meet_make_a_poor_fit(tmp_path, capsys):
    """The modes of the true vehicle with DSR points 3× the true ones at 1 % std: no rates
    explain both (the frequencies pin the rates, and the DSR then misses by ~200 %, ≫ its
    std), so χ²/m stays far above SMALL_CHI2 and the status is poor_fit (exit 1), though the
    frequencies alone fit to well under the 10 % that flags a unit slip."""
    from mountopt.optim.calibration_fit import SMALL_CHI2

    freqs, dsr = _truth()
    problem = tmp_path / "car.yaml"
    problem.write_text(VEHICLE.read_text() + PARAMETERS)
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump(_measured(freqs[:4], 3.0 * dsr)))
    code = main(["calibrate", str(problem), "--measured", str(m), "--out", str(tmp_path / "o"),
                 "--json", "--no-plots"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["status"] == "poor_fit"
    assert payload["fit"]["chi2_per_measurement"] > SMALL_CHI2
    assert max(abs(r["model_hz"] / r["measured_hz"] - 1) for r in payload["residuals"]) < 0.1
    assert min(r["model"] / r["value"] for r in payload["frf_residuals"]) < 0.9
    assert any("does not explain the measurements" in w for w in payload["warnings"])
    assert any(w.startswith("poor fit: the parameters' stds") for w in payload["warnings"])
