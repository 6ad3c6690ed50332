"""Snubber curves: the static equilibrium against its closed form, limits on that solution,
validation, and the optimiser's refusal."""

import copy
import math
from pathlib import Path

import pytest
import yaml
from mountopt.model import snubbers as snub_module
from mountopt.model.loads import evaluate_limits, load_case_report, static_solve
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, load_problem

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
# test input: 150 kg on four identical mounts at the CG's height, w rate 200 N/mm, static
# ratio 0.7, so the weight sinks the engine by m·g / (4 · 140 N/mm) = 2.63 mm without snubbers
MASS, KW, RATIO, G = 150.0, 200.0, 0.7, 9.80665
TRAVEL, K_SNUB = 2.0, 600.0  # mm, N/mm


def four_mounts(snubbers=None, accel=-1.0, limits=()):
    el = {"body": "engine", "rates_n_per_mm": [120.0, 90.0, KW]}
    if snubbers is not None:
        el["snubbers"] = snubbers
    return from_dict({
        "bodies": {"engine": {"mass_kg": MASS, "cg_mm": [0, 0, 500],
                              "inertia_kg_m2": [4.0, 6.0, 7.0], "crank_axis": [0, 1, 0]}},
        "elements": {f"m{i}": {**el, "point_mm": [x, y, 500]}
                     for i, (x, y) in enumerate([(250, 200), (250, -200), (-250, 200),
                                                 (-250, -200)])},
        "load_cases": {"body": "engine", "static_ratio": RATIO,
                       "cases": {"drop": {"accel_g": [0, 0, accel]}},
                       "limits": list(limits)},
    }, "mounts.yaml")


W_SNUB = {"w": {"travel_mm": [-TRAVEL, 3.0], "rate_n_per_mm": K_SNUB}}


def test_weight_on_snubbers_matches_the_closed_form():
    p = four_mounts(W_SNUB, accel=-1.0)
    z = static_solve(p)["drop"][p.system.dof_index("engine.z")] * 1e3  # mm
    ks = RATIO * KW
    linear = MASS * G / (4 * ks)  # N / (N/mm) = mm: 2.63 mm, past the 2 mm travel
    assert linear > TRAVEL
    # closed form, the snubber touching: 4·k_s·|z| + 4·k_n·(|z| − travel) = m·g
    ref = (MASS * G + 4 * K_SNUB * TRAVEL) / (4 * (ks + K_SNUB))
    assert -z == pytest.approx(ref, rel=1e-9)
    rep = load_case_report(p)[0]
    # each mount carries a quarter of the weight, linear spring plus snubber
    assert rep["mount_force_n"]["m0"][2] == pytest.approx(-MASS * G / 4, rel=1e-9)


def test_inside_the_free_travel_the_case_is_linear():
    p = four_mounts(W_SNUB, accel=-0.5)
    z = static_solve(p)["drop"][p.system.dof_index("engine.z")] * 1e3
    assert -z == pytest.approx(0.5 * MASS * G / (4 * RATIO * KW), rel=1e-12)


def test_limits_are_checked_on_the_non_linear_solution():
    lim = [{"element": "m0", "axis": "w", "limit_mm": 2.4}]
    assert not evaluate_limits(four_mounts(None, limits=lim))[0]["satisfied"]  # 2.63 mm
    row = evaluate_limits(four_mounts(W_SNUB, limits=lim))[0]
    assert row["satisfied"] and abs(row["deflection_mm"]) < 2.4


def test_no_convergence_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(snub_module, "MAX_NEWTON", 0)
    with pytest.raises(ProblemError, match=r"mounts.yaml: load_cases.cases.drop: "
                       r"'\(snubbers\)': expected a static equilibrium with the snubbers: no "
                       r"static equilibrium in 0 Newton steps"):
        static_solve(four_mounts(W_SNUB))


@pytest.mark.parametrize("snubbers, path, words", [
    ({"w": {"travel_mm": [1, 3], "rate_n_per_mm": 500}}, "elements.m0.snubbers.w.travel_mm",
     "lo < 0 < hi"),
    ({"w": {"travel_mm": [-1, 3], "rate_n_per_mm": 0}},
     "elements.m0.snubbers.w.rate_n_per_mm", "greater than 0"),
    ({"z": {"travel_mm": [-1, 3], "rate_n_per_mm": 500}}, "elements.m0.snubbers", "z"),
])
def test_bad_snubbers_name_the_key(snubbers, path, words):
    data = copy.deepcopy(four_mounts(None).raw)
    data["elements"]["m0"]["snubbers"] = snubbers
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(data, "mounts.yaml")
    assert f"mounts.yaml: {path}" in str(exc.value) and words in str(exc.value)


def test_solve_refuses_snubbers_and_respond_uses_them(tmp_path, capsys):
    data = copy.deepcopy(load_problem(PROBLEMS / "paper_16dof.yaml").raw)
    data["elements"]["torque_rod_front"]["snubbers"] = {
        "w": {"travel_mm": [-8, 8], "rate_n_per_mm": 2000}}
    path = tmp_path / "snub.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["solve", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "snubber curves are not yet supported by the optimiser" in capsys.readouterr().err
    import json

    assert main(["respond", str(path), "--out", str(tmp_path / "o2"), "--json",
                 "--no-plots"]) == 0
    out = json.loads(capsys.readouterr().out)
    case = next(c for c in out["load_cases"] if c["name"] == "torque_1st_gear")
    # the linear case deflected the rod 56.2 mm in w; the snubber holds it near its travel
    w = abs(case["mount_deflection_mm"]["torque_rod_front"][2])
    assert 8.0 < w < 20.0
    assert math.isfinite(w)
