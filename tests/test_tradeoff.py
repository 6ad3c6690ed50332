"""compare, sweep and pareto (issue 6) on small problems with independent checks."""

import json
import math

import numpy as np
import pytest

from model.modal import solve_modes
from model.problem import from_dict
from mountopt.cli import main
from optim.compare import compare
from optim.design import design_problem
from optim.tradeoff import pareto, sweep


def small_problem():
    """An engine (z, ry) on a front and a rear mount to ground, a 1st-order force and pitch
    moment at idle, two load cases with limits, an isolation band around 14.17 Hz."""
    return {
        "bodies": {"engine": {"mass_kg": 120.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [4.0, 5.0, 4.0], "dofs": ["z", "ry"]}},
        "elements": {
            "front": {"body": "engine", "point_mm": [300, 0, 0], "rates_n_per_mm": [100] * 3},
            "rear": {"body": "engine", "point_mm": [-200, 0, 0], "rates_n_per_mm": [100] * 3},
        },
        "damping": {"loss_factor": 0.1},
        "excitation": {"idle_rpm": 850, "order": 1, "harmonics": [
            {"order": 1, "force_n": [0, 0, 50], "moment_n_m": [0, 20, 0]}]},
        "dsr": {"body": "engine", "point_mm": [500, 0, 0]},
        "load_cases": {"cases": {"down": {"accel_g": [0, 0, -1]},
                                 "bump": {"accel_g": [0, 0, 2.5]}},
                       "limits": [{"element": "front", "axis": "w", "limit_mm": 12},
                                  {"element": "rear", "axis": "w", "limit_mm": 12}]},
        "design": {
            "variables": [
                {"element": "front", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
                {"element": "rear", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
            ],
            "constraints": {"isolation": {"ratio": 1.4142135623730951}},
            "objective": {"dsr_idle": 1.0},
        },
    }


@pytest.fixture(scope="module")
def dp():
    return design_problem(from_dict(small_problem(), "small.yaml"))


def test_compare_rows_are_verified_by_numpy_and_judged_against_ipopt(dp):
    from optim.objective import objective_refs, objective_terms, weighted_objective
    from optim.verify import verify

    out = compare(dp, de_maxiter=15, de_popsize=8, seed=0)
    rows = {r["method"]: r for r in out["runs"]}
    ipopt_row = rows["ipopt (baseline start)"]
    assert ipopt_row["verified"]
    refs = objective_refs(dp)
    for r in out["runs"]:
        if r["k"] is None:
            continue
        # independent re-evaluation: the row's numbers are the numpy model's, not the solver's
        ver = verify(dp, r["k"])
        assert r["max_violation"] == pytest.approx(ver.max_violation, abs=1e-12)
        assert r["objective"] == pytest.approx(
            weighted_objective(dp, objective_terms(dp, r["k"]), refs), rel=1e-12)
        if r["verified"]:
            tol = 1e-6 * max(1.0, abs(ipopt_row["objective"]))
            within = abs(r["objective"] - ipopt_row["objective"]) <= tol
            assert within or r["vs_ipopt"] in ("worse", "better")
            assert r["vs_ipopt"] == ("equal" if within else r["vs_ipopt"])
    assert sum(r["best"] for r in out["runs"]) == 1


def test_sweep_scale_one_matches_modes_and_respond(dp):
    from model.response import dsr_idle

    out = sweep(dp, [0.5, 1.0, 2.0])
    row = out["rows"][1]
    modes = solve_modes(dp.system)  # the baseline, as `mountopt modes` computes it
    f = sorted(m["frequency_hz"] for m in row["engine_modes"])
    assert f == pytest.approx(sorted(modes.frequencies_hz), rel=1e-10)
    assert row["dsr_idle_mm_s2"] == pytest.approx(
        dsr_idle(dp.problem)["dsr_acceleration_mm_s2"], rel=1e-10)


def test_sweep_frequencies_grow_with_root_of_scale_on_rigid_base(dp):
    # closed form: K → sK with M fixed scales every ω² by s, so f(s) = √s · f(1)
    scales = [0.3, 1.0, 3.0]
    out = sweep(dp, scales)
    base = np.array(sorted(m["frequency_hz"] for m in out["rows"][1]["engine_modes"]))
    for s, row in zip(scales, out["rows"], strict=True):
        f = np.array(sorted(m["frequency_hz"] for m in row["engine_modes"]))
        assert f == pytest.approx(math.sqrt(s) * base, rel=1e-10)


def test_sweep_reports_where_constraints_change(dp):
    out = sweep(dp, np.geomspace(0.2, 5.0, 25))
    for t in out["transitions"]:
        a, b = t["between"]
        ra = next(r for r in out["rows"] if r["scale"] == a)
        rb = next(r for r in out["rows"] if r["scale"] == b)
        assert ra["checks"][t["constraint"]] != rb["checks"][t["constraint"]]
    if out["recommended"] is not None:
        rec = next(r for r in out["rows"] if r["scale"] == out["recommended"])
        assert rec["feasible"]
        assert rec["objective"] == min(r["objective"] for r in out["rows"] if r["feasible"])


def test_pareto_points_are_monotone_non_dominated_and_within_epsilon(dp):
    out = pareto(dp, points=6)
    pts = [p for p in out["points"] if p["verified"]]
    assert len(pts) >= 4
    for p in pts:
        assert p["max_deflection_mm"] <= p["epsilon_mm"] * (1 + 1e-6)
    nvh = [p["nvh"] for p in pts]
    assert all(b <= a * (1 + 1e-6) for a, b in zip(nvh, nvh[1:], strict=False))  # monotone
    for p in pts:  # no other point is at least as good in both and better in one
        for q in pts:
            dominated = (q["nvh"] <= p["nvh"] * (1 - 1e-6)
                         and q["max_deflection_mm"] <= p["max_deflection_mm"] * (1 - 1e-6))
            assert not dominated


def test_cli_compare_sweep_pareto_write_outputs(tmp_path, capsys):
    import yaml

    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(small_problem()))
    out = tmp_path / "res"
    assert main(["sweep", str(path), "--steps", "8", "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert len(payload["rows"]) == 8
    assert (out / "small" / "sweep" / "sweep.png").exists()
    assert main(["pareto", str(path), "--points", "4", "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    assert (out / "small" / "pareto" / "pareto.csv").exists()
    assert main(["compare", str(path), "--de-maxiter", "5", "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert {r["method"] for r in payload["runs"]} >= {"ipopt (baseline start)",
                                                     "scipy slsqp (exact CasADi derivatives)"}
    for name in ("compare.md", "compare.csv", "compare.png", "design.yaml"):
        assert (out / "small" / "compare" / name).exists()


def test_differential_evolution_stops_at_a_target_and_at_its_time_budget(dp):
    """The benchmark's time-to-target measure: DE stops once a verified candidate reaches the
    target (any verified one, for an infinite target) or once its time budget is spent."""
    from optim.compare import run_differential_evolution
    from optim.objective import objective_refs, objective_terms, weighted_objective
    from optim.verify import verify

    reached = run_differential_evolution(dp, seed=0, maxiter=200, popsize=8,
                                         target=math.inf, time_limit_s=60.0)
    assert reached["time_to_target_s"] is not None
    assert reached["time_to_target_s"] <= reached["wall_time_s"]
    assert reached["iterations"] < 200  # stopped by the target, not by maxiter
    best = reached["best_verified_objective"]
    # the best verified candidate is at least as good as the returned (verified) design
    if verify(dp, reached["k"]).satisfied:
        assert best <= weighted_objective(dp, objective_terms(dp, reached["k"]),
                                          objective_refs(dp)) + 1e-12
    budget = run_differential_evolution(dp, seed=0, maxiter=10_000, popsize=8,
                                        target=-1.0, time_limit_s=0.5)
    assert budget["time_to_target_s"] is None  # a negative objective is never reached
    assert budget["iterations"] < 10_000 and budget["wall_time_s"] < 30.0
