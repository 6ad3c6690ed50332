"""Multistart within each side case (optim.multistart, case_driver.solve(starts=N))."""

import json
from pathlib import Path

import numpy as np
import pytest
from mountopt.model import units
from mountopt.model.problem import load_problem
from mountopt.optim import case_driver, multistart
from mountopt.optim.design import design_problem
from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
from mountopt.optim.verify import verify

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_starts_are_deterministic_inside_the_log_box():
    lo, hi = np.array([20e3, 1e3, 5e4]), np.array([480e3, 1e3, 9e4])  # one fixed variable
    a, b = multistart.starts(lo, hi, 7), multistart.starts(lo, hi, 7)
    assert a.shape == (7, 3) and np.array_equal(a, b)
    assert np.all(a >= lo * (1 - 1e-12)) and np.all(a <= hi * (1 + 1e-12))
    assert np.all(a[:, 1] == pytest.approx(1e3))
    # more starts extend the same sequence: --starts N+1 runs every start of --starts N
    assert np.array_equal(multistart.starts(lo, hi, 9)[:7], a)
    assert multistart.starts(lo, hi, 0).shape == (0, 3)


def test_distinct_optima_cluster_by_objective_and_design():
    k1, k2 = np.array([1e5, 2e5]), np.array([3e5, 2e5])
    found = [(1.0, "a", k1, {}), (1.0 + 1e-7, "a", k1 * (1 + 1e-4), {}), (1.0, "b", k2, {}),
             (0.5, "a", k2, {})]
    optima = multistart.distinct_optima(found, lambda k, g: {"x": float(k[0])})
    assert [(o.objective, o.case, o.starts) for o in optima] == [(0.5, "a", 1), (1.0, "a", 2),
                                                                  (1.0, "b", 1)]


def test_extra_starts_go_to_promising_cases_and_the_rest_is_reported_as_a_heuristic():
    kept, left = multistart.promising({"a": 1.0, "b": 1.4, "c": 2.0, "d": None}, 1.0)
    assert kept == ["a", "b", "d"]  # d: no verified optimum yet, nothing known against it
    assert [x["case"] for x in left] == ["c"] and "heuristic" in left[0]["reason"]
    kept, left = multistart.promising({"a": 1.0, "d": None}, 1.0, limited={"d"})
    assert kept == ["a"] and "iteration" in left[0]["reason"]
    kept, left = multistart.promising({"a": 1.2, "b": 1.0, "c": None, "d": 1.1}, 1.0, most=2)
    assert kept == ["b", "d"] and [x["case"] for x in left] == ["a", "c"]
    assert all("most promising" in x["reason"] for x in left)
    # a case whose first optimum repeats a more promising case's design goes after the others
    k = np.array([1e5, 2e5])
    kept, left = multistart.promising({"a": 1.0, "b": 1.0, "c": 1.1}, 1.0, most=2,
                                      designs={"a": k, "b": k * (1 + 1e-6), "c": 2 * k})
    assert kept == ["a", "c"] and left[0]["case"] == "b"


@pytest.fixture(scope="module")
def six_dof():
    return design_problem(load_problem(PROBLEMS / "nvhteam_6dof.yaml"))


def test_multistart_is_never_worse_and_every_optimum_it_lists_is_verified(six_dof):
    dp = six_dof
    one = case_driver.solve(dp, starts=1)
    four = case_driver.solve(dp, starts=4)
    assert one.stats.multistart is None and one.verified and four.verified
    assert four.objective <= one.objective + 1e-12
    m = four.stats.multistart
    assert m.starts_per_case == 4 and m.best_objective == pytest.approx(four.objective)
    assert m.solves == four.stats.cases.cases_run + 3 * len(m.multistarted)
    refs = objective_refs(dp)
    for o in m.local_optima:  # re-evaluated from scratch on the numpy model
        k = units.rate(np.array([o.variables[v.name] for v in dp.variables]))
        geometry = {gv.name: gv.from_entries(o.variables) for gv in dp.geometry}
        ver = verify(dp, k, geometry)
        assert ver.satisfied
        assert weighted_objective(dp, objective_terms(dp, k, geometry), refs) == pytest.approx(
            o.objective, rel=1e-6)
    payload = four.stats.to_dict()["multistart"]
    assert payload["distinct_local_optima"] == len(m.local_optima) >= 1
    json.dumps(payload)  # plain data


def test_cli_starts_option(tmp_path, capsys):
    path = str(PROBLEMS / "nvhteam_6dof.yaml")
    with pytest.raises(SystemExit) as exc:  # argparse: usage error, exit 2
        main(["solve", path, "--starts", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "--starts" in capsys.readouterr().err
    assert main(["solve", path, "--starts", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "multistart: 2 starts per case" in out and "distinct verified local optima" in out
    payload = json.loads((tmp_path / "nvhteam_6dof" / "solve" / "result.json").read_text())
    assert payload["solver"]["multistart"]["starts_per_case"] == 2
    assert "multistart: 2 starts per case" in (
        tmp_path / "nvhteam_6dof" / "solve" / "report.md").read_text()


def test_no_extra_start_runs_once_the_convex_lower_bound_is_met():
    # one mass on one spring, f = √(k/m)/2π ≥ 10 Hz, rate deviation from 50 N/mm: closed form
    # k* = m (2π·10)² = 394.78 N/mm, objective (k*/50 − 1)² = 47.55; the rigorous relaxation's
    # bound is that value, so no start can beat the first design
    from mountopt.model.problem import from_dict
    from mountopt.optim.solve_policy import solve_declared

    data = {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}},
        "elements": {"m": {"body": "engine", "point_mm": [0, 0, 0],
                           "rates_n_per_mm": [50, 50, 50]}},
        "design": {"variables": [{"element": "m", "axis": "w", "lower_n_per_mm": 10,
                                  "upper_n_per_mm": 1000}],
                   "constraints": {"windows": [{"mode": "engine.z", "lo_hz": 10.0}]},
                   "objective": {"rate_deviation": 1.0}},
    }
    res = solve_declared(design_problem(from_dict(data)), starts=4).result
    k_star = 100.0 * (2 * np.pi * 10.0) ** 2 / 1e3
    assert res.objective == pytest.approx((k_star / 50 - 1) ** 2, rel=1e-6)
    m = res.stats.multistart
    assert m.solves == 1 and not m.multistarted
    assert "convex lower bound" in m.single_start[0]["reason"]
