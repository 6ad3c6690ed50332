"""`mountopt check`: JSON payload, check.json, exit codes 0 / 1 / 2 / 3, --design, --solver."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import read_yaml

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DOFS = ["x", "y", "z", "rx", "ry", "rz"]


def window_problem(tmp_path, lo_hz=8.0, hi_hz=26.0) -> Path:
    """Dataset A (datasets.md; problems/nvhteam_6dof.yaml data), nine rates in 40–300 N/mm,
    every engine mode in [lo, hi]. The baseline violates it (7.45 Hz lowest mode, datasets.md)."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d.pop("load_cases")
    d["name"] = "window_check"
    d["design"] = {
        "variables": [{"element": f"mount_{i}", "axis": ax, "lower_n_per_mm": 40,
                       "upper_n_per_mm": 300} for i in (1, 2, 3) for ax in "uvw"],
        "constraints": {"windows": [{"mode": f"engine.{a}", "lo_hz": lo_hz, "hi_hz": hi_hz}
                                    for a in DOFS]},
        "objective": {"rate_deviation": 1.0},
    }
    path = tmp_path / "window_check.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def run_json(capsys, *argv):
    code = main(["check", *map(str, argv), "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_certified_infeasible_problem_exits_3(tmp_path, capsys):
    code, out = run_json(capsys, PROBLEMS / "infeasible_window.yaml", "--out", tmp_path)
    assert code == 3
    rel = out["relaxation"]
    assert out["design_feasible"] is False
    assert rel["status"] == "infeasible" and rel["certified_infeasible"] is True
    assert rel["certificate"]["cases"][0]["passed"] is True
    assert set(rel["bounds"]) == {f"mount_{i}.{a}" for i in (1, 2, 3) for a in "uvw"}
    assert rel["max_margin_design"] is None
    written = json.loads((tmp_path / "infeasible_window" / "check" / "check.json").read_text())
    assert written["relaxation"]["certified_infeasible"] is True


def test_baseline_violation_exits_1_and_reports_bounds(tmp_path, capsys):
    path = window_problem(tmp_path)
    code, out = run_json(capsys, path, "--out", tmp_path)
    assert code == 1 and out["design_feasible"] is False
    # dataset A's baseline lowest mode 7.4515 Hz (datasets.md) is below the 8 Hz window
    failing = [c for c in out["constraints"] if not c["satisfied"]]
    assert any(abs(c["value"] - 7.4515) < 1e-3 for c in failing)
    rel = out["relaxation"]
    assert rel["feasible"] is True and rel["certified_infeasible"] is False
    lo, hi = rel["bounds"]["mount_1.v"]
    assert 40.0 < lo < hi <= 300.0  # a relaxed bound tighter than the declared one
    assert set(rel["max_margin_design"]) == set(rel["bounds"])
    assert rel["covers"] and rel["does_not_cover"] == []


def test_design_file_at_the_max_margin_design_exits_0(tmp_path, capsys):
    path = window_problem(tmp_path)
    _, out = run_json(capsys, path, "--out", tmp_path)
    design = out["relaxation"]["max_margin_design"]
    data = yaml.safe_load(path.read_text())
    for name, value in design.items():
        element, axis = name.split(".")
        data["elements"][element]["rates_n_per_mm"]["uvw".index(axis)] = value
    design_path = tmp_path / "design.yaml"
    design_path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, out2 = run_json(capsys, path, "--design", design_path, "--out", tmp_path)
    assert code == 0 and out2["design_feasible"] is True
    assert out2["design"] == pytest.approx(design, rel=1e-9)
    assert all(c["satisfied"] for c in out2["constraints"])


def test_design_file_changing_a_fixed_rate_is_invalid_input(tmp_path, capsys):
    path = window_problem(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["design"]["variables"] = data["design"]["variables"][:8]  # mount_3.w now fixed
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    design = copy.deepcopy(data)
    design["elements"]["mount_3"]["rates_n_per_mm"][2] = 99.0
    design_path = tmp_path / "design.yaml"
    design_path.write_text(yaml.safe_dump(design, sort_keys=False))
    code = main(["check", str(path), "--design", str(design_path), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "elements.mount_3.rates_n_per_mm[2]" in err


def test_rate_outside_declared_bounds_is_a_violation(tmp_path, capsys):
    path = window_problem(tmp_path, lo_hz=5.0, hi_hz=30.0)  # the baseline meets this window
    data = yaml.safe_load(path.read_text())
    data["design"]["variables"][1].update(upper_n_per_mm=150, start_n_per_mm=100)
    # mount_1.v baseline is 200 N/mm (datasets.md): outside its declared bounds
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code, out = run_json(capsys, path, "--out", tmp_path)
    failing = [c["name"] for c in out["constraints"] if not c["satisfied"]]
    assert code == 1 and failing == ["bounds mount_1.v [40, 150] N/mm"]


def test_problem_without_design_section_is_invalid_input(tmp_path, capsys):
    code = main(["check", str(PROBLEMS / "nvhcalc_6dof.yaml"), "--out", str(tmp_path)])
    assert code == 2 and "design" in capsys.readouterr().err


def test_text_report_and_scs_backend(tmp_path, capsys):
    path = window_problem(tmp_path)
    code = main(["check", str(path), "--out", str(tmp_path), "--solver", "scs"])
    text = capsys.readouterr().out
    assert code == 1
    assert "convex relaxation" in text and "SCS" in text and "relaxed bounds" in text
    assert "max-margin design" in text
    written = json.loads((tmp_path / "window_check" / "check" / "check.json").read_text())
    _, clarabel = run_json(capsys, path, "--out", tmp_path)
    # agreement to 1e-3 of the 260 N/mm box width
    for name, (lo, hi) in clarabel["relaxation"]["bounds"].items():
        scs_lo, scs_hi = written["relaxation"]["bounds"][name]
        assert np.isclose(lo, scs_lo, atol=0.26) and np.isclose(hi, scs_hi, atol=0.26)


def links_problem(tmp_path, mount_1_u: float) -> Path:
    """Dataset A with the links mount_1.u = 0.5 × mount_1.w and mount_3 equal mount_2."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d["name"] = "links"
    d["elements"]["mount_1"]["rates_n_per_mm"][0] = mount_1_u
    d["elements"]["mount_3"]["rates_n_per_mm"] = list(d["elements"]["mount_2"]["rates_n_per_mm"])
    # linked rates are not variables: mount_1.u and mount_3 leave the variables
    d["design"]["variables"] = [v for v in d["design"]["variables"] if v["element"] != "mount_3"
                                and (v["element"], v["axis"]) != ("mount_1", "u")]
    d["design"]["positions"] = []
    d["design"]["links"] = [{"kind": "ratio", "a": "mount_1.u", "b": "mount_1.w", "ratio": 0.5},
                            {"kind": "equal", "a": "mount_3", "b": "mount_2"}]
    path = tmp_path / "links.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


@pytest.mark.parametrize("command", ["modes", "check", "solve", "sweep", "respond"])
def test_declared_rates_contradicting_the_links_are_invalid_input(tmp_path, capsys, command):
    # the file declares mount_1.u = 91 N/mm; the link implies 0.5 × 155 = 77.5 N/mm
    path = links_problem(tmp_path, 91.0)
    code = main([command, str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"error: {path}: elements.mount_1.rates_n_per_mm[0]: 91.0: ")
    assert "differs from 77.5 N/mm implied by design.links[0] (mount_1.u = 0.5 × mount_1.w)" \
        in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_rates_obeying_the_links_give_one_baseline(tmp_path, capsys):
    path = links_problem(tmp_path, 77.5)
    assert main(["modes", str(path), "--out", str(tmp_path), "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)
    code, out = run_json(capsys, path, "--out", tmp_path)
    window = next(c for c in out["constraints"] if c["name"].startswith("window engine.z"))
    # the same rates in both commands: the engine.z window value is modes' vertical mode
    vertical = [m["frequency_hz"] for m in modes["modes"] if m["name"] == "engine vertical"]
    assert window["value"] == pytest.approx(vertical[0], rel=1e-12)
    # dataset A's engine.z window is [9.45, 10.45] Hz (nvhteam_6dof.yaml): modes' vertical
    # frequency (about 8 Hz) misses it, so check must say not met
    (declared,) = [w for w in read_yaml(path)["design"]["constraints"]["windows"]
                   if w["mode"] == "engine.z"]
    assert not declared["lo_hz"] <= vertical[0] <= declared["hi_hz"]
    assert code == 1 and not window["satisfied"]


def test_check_reports_the_eigenvalue_screen_solve_runs(tmp_path, capsys):
    """engine.rz in [40, 45] Hz with every rate in 40–300 N/mm. Independent check below: at
    the stiffest rates the numpy model's highest mode is 34.1 Hz, and every eigenvalue grows
    with every rate, so no design in the box reaches 40 Hz. The rigid-base relaxation imposes
    only a trace statement here and calls it feasible; check must say infeasible, as solve."""
    from mountopt.model.modal import solve_modes
    from mountopt.model.problem import load_problem
    from mountopt.optim import case_driver
    from mountopt.optim.design import design_problem
    from mountopt.optim.result import Status

    path = window_problem(tmp_path)
    data = yaml.safe_load(path.read_text())
    data["design"]["constraints"]["windows"] = [{"mode": "engine.rz", "lo_hz": 40.0,
                                                 "hi_hz": 45.0}]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    dp = design_problem(load_problem(path))
    stiffest = solve_modes(dp.system_at(dp.upper)).frequencies_hz
    assert stiffest.max() < 40.0

    code, out = run_json(capsys, path, "--out", tmp_path)
    reason = "at the stiffest rates only 0 modes reach 40.00 Hz; the case needs 1"
    assert code == 3 and out["exit_code"] == 3
    assert out["screen"]["infeasible"] is True
    assert out["screen"]["cases"] == [{"case": "single case", "reason": reason}]
    assert out["relaxation"]["feasible"] is True  # the relaxation's own verdict is kept
    res = case_driver.solve(dp)  # solve rules out the same case for the same reason
    assert res.status == Status.INFEASIBLE
    assert res.stats.cases.cases_screened_out == [{"case": "single case", "reason": reason}]

    assert main(["check", str(path), "--out", str(tmp_path)]) == 3
    text = capsys.readouterr().out
    assert "Weyl bounds at the softest and stiffest rates): infeasible (certified)" in text
    assert f"case single case: {reason}" in text
    assert "the eigenvalue screen of the declared model rules out every case" in text


def test_screen_leaves_the_cases_it_cannot_rule_out(tmp_path, capsys):
    # the window problem of the tests above: the baseline misses it but the box reaches it
    code, out = run_json(capsys, window_problem(tmp_path), "--out", tmp_path)
    assert code == 1
    screen = {k: out["screen"][k] for k in ("applies", "infeasible", "reason", "cases")}
    assert screen == {"applies": True, "infeasible": False, "reason": None,
                      "cases": [{"case": "single case", "reason": None}]}
    assert out["screen"]["verdict"] == "0 of 1 case(s) ruled out"


def _design_file(tmp_path, edit, name="design.yaml") -> Path:
    """problems/nvhteam_6dof.yaml (rates and mount positions are variables) edited by `edit`."""
    data = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    edit(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _heavier_engine(d):
    d["bodies"]["engine"].update(mass_kg=500.0, inertia_kg_m2=[50.0, 40.0, 45.0])


def _global_loss_factor(d):
    d["damping"]["loss_factor"] = 0.3  # every mount takes it: none declares its own


def _extra_element(d):
    d["elements"]["mount_4"] = copy.deepcopy(d["elements"]["mount_1"])


@pytest.mark.parametrize("edit, key, theirs, mine", [
    (_heavier_engine, "bodies.engine.mass_kg", "500.0", "differs from 122.922"),
    (_global_loss_factor, "elements.mount_1.loss_factor", "0.3",
     "(the value that applies: the element's own, else damping.loss_factor)"),
    (lambda d: d["excitation"].update(idle_rpm=900), "excitation.idle_rpm", "900", "1000.0"),
    (lambda d: d["load_cases"]["limits"][0].update(limit_mm=99), "load_cases.limits[0].limit_mm",
     "99", "differs from 8.0"),
    (lambda d: d["elements"]["mount_3"].update(angles_deg=[0, -5, 0]),  # not a variable
     "elements.mount_3.angles_deg", "[0.0, -5.0, 0.0]", "differs from [0.0, -10.0, 0.0]"),
    (_extra_element, "elements.mount_4", "(declared)", "is not in"),
    # a whole section left out is named, not a value derived from it (each static ratio)
    (lambda d: d.pop("load_cases"), "load_cases", "(missing)", "expected the section as in"),
])
def test_design_file_with_another_model_is_invalid_input(tmp_path, capsys, edit, key, theirs,
                                                         mine):
    """Only the design variables may differ: with a 500 kg engine the check used to report the
    122.9 kg engine's frequencies as the file's (review M6)."""
    design = _design_file(tmp_path, edit)
    out = tmp_path / "out"
    code = main(["check", str(PROBLEMS / "nvhteam_6dof.yaml"), "--design", str(design),
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"error: {design}: {key}: ") and theirs in err and mine in err
    assert "nvhteam_6dof.yaml" in err.split(key, 1)[1]  # names the problem the value is from
    assert not out.exists()


def test_design_file_of_another_topology_is_invalid_input(tmp_path, capsys):
    # the 13-DOF vehicle (mounts to the chassis) against the 6-DOF rigid-base problem
    code = main(["check", str(PROBLEMS / "nvhteam_6dof.yaml"), "--design",
                 str(PROBLEMS / "nvhteam_13dof.yaml"), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{PROBLEMS / 'nvhteam_13dof.yaml'}: bodies.chassis: '(declared)': is not in " in err


def test_design_file_of_the_same_model_written_otherwise_is_accepted(tmp_path, capsys):
    """The model is compared, not the text: the inertia written with the products convention
    (negated off-diagonal entries), each mount's loss factor written out as the global one,
    another name and design section. The check is then the baseline check, value for value."""
    def rewrite(d):
        body = d["bodies"]["engine"]
        t = body["inertia_kg_m2"]
        body["inertia_kg_m2"] = [[v if i == j else -v for j, v in enumerate(row)]
                                 for i, row in enumerate(t)]
        body["inertia_convention"] = "products"
        for e in d["elements"].values():
            e["loss_factor"] = d["damping"]["loss_factor"]
        d["name"] = "someone_elses_name"
        d["design"]["variables"] = d["design"]["variables"][:1]  # not read: the problem's apply

    problem = PROBLEMS / "nvhteam_6dof.yaml"
    code0, base = run_json(capsys, problem, "--out", tmp_path)
    code, out = run_json(capsys, problem, "--design", _design_file(tmp_path, rewrite),
                         "--out", tmp_path)
    assert code == code0 == 1  # the baseline misses the engine.z window (datasets.md)
    # the design file adds the position boxes (the baseline is inside them by construction)
    checked = [c for c in out["constraints"] if ".position[" not in c["name"]]
    assert [c["name"] for c in checked] == [c["name"] for c in base["constraints"]]
    assert [c["value"] for c in checked] == pytest.approx(
        [c["value"] for c in base["constraints"]], rel=1e-12)


def test_design_file_moving_a_mount_outside_its_box_violates_a_bound(tmp_path, capsys):
    # design.positions allows mount_1 ± 50 mm around its declared point: 100 mm is outside
    def move(d):
        d["elements"]["mount_1"]["point_mm"][0] += 100.0

    code, out = run_json(capsys, PROBLEMS / "nvhteam_6dof.yaml", "--design",
                         _design_file(tmp_path, move), "--out", tmp_path)
    bound = next(c for c in out["constraints"] if c["name"].startswith(
        "bounds mount_1.position[0] [-764.684, -664.684] mm"))
    assert code == 1 and not bound["satisfied"]
    assert bound["value"] == pytest.approx(-714.684 + 100.0) and bound["margin"] == \
        pytest.approx(-50.0)
