"""`mountopt compare` (optim.compare, mountopt.cmd_compare): its options, the best design it
writes, the convex lower-bound row and the convex-start row."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, load_problem, read_yaml
from mountopt.optim import compare as cmp
from mountopt.optim.convex import relax
from mountopt.optim.design import design_problem
from mountopt.optim.objective import objective_terms

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DOFS = ["x", "y", "z", "rx", "ry", "rz"]


def dataset_a(windows) -> object:
    """problems/nvhteam_6dof.yaml (Dataset A, one body, nine mount rates free) without its
    position variables, so that the relaxation is rigorous, with the given windows."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    del d["design"]["positions"]
    d["design"]["constraints"] = {"windows": windows}
    d["design"]["solver"] = {"workers": 1}
    return design_problem(from_dict(d, "dataset_a.yaml"))


@pytest.mark.parametrize("flag, value", [("--seed", "-1"), ("--seed", "99999999999"),
                                         ("--seed", str(2**32)), ("--de-maxiter", "0"),
                                         ("--de-maxiter", "-5"), ("--de-popsize", "0"),
                                         ("--de-popsize", "-1")])
def test_bad_de_options_are_input_errors_before_any_solve(tmp_path, capsys, flag, value):
    rc = main(["compare", str(PROBLEMS / "infeasible_window.yaml"), flag, value,
               "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and flag in err and value in err
    # the valid range is named: numpy's seeds are 0 … 2**32 − 1, the DE sizes 1 to their caps
    assert ("0 to 4294967295" in err) if flag == "--seed" else ("from 1 to " in err)
    assert not (tmp_path / "infeasible_window").exists()  # nothing solved, nothing written


def test_compare_design_yaml_holds_the_optimised_geometry(tmp_path, capsys, monkeypatch):
    """nvhteam_6dof has mount positions as variables: the design.yaml of the best verified row
    must carry them (else `check` of it sees the declared geometry and fails its windows)."""
    def no_scipy(dp, method, side=None):  # the scipy rows do not bear on design.yaml: skip
        return cmp._row(f"scipy {method}", "error", None, None, None, None, 0.0)

    monkeypatch.setattr(cmp, "run_scipy", no_scipy)
    src = PROBLEMS / "nvhteam_6dof.yaml"
    rc = main(["compare", str(src), "--de-maxiter", "1", "--de-popsize", "1", "--json",
               "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert rc == 0
    best = next(r for r in payload["runs"] if r["best"])
    assert best["method"].startswith("ipopt") and best["verified"]
    folder = tmp_path / "nvhteam_6dof" / "compare"
    design = load_problem(folder / "design.yaml")
    declared = load_problem(src)
    moved = 0.0
    for name in ("mount_1", "mount_2", "mount_3"):
        point = design.raw["elements"][name]["point_mm"]
        want = [payload["best_variables"][f"{name}.position[{i}]"] for i in range(3)]
        assert point == pytest.approx(want, abs=1e-6)  # design.yaml rounds to 6 decimals
        moved = max(moved, float(np.max(np.abs(np.subtract(
            point, declared.raw["elements"][name]["point_mm"])))))
    assert moved > 1e-3  # IPOPT did move a mount: the check below could fail
    # the file reproduces the verified design: every declared constraint holds on it
    assert main(["check", str(folder / "design.yaml"), "--out", str(tmp_path / "c")]) == 0
    # and it is a design of the problem itself (only rates and positions differ)
    assert main(["check", str(src), "--design", str(folder / "design.yaml"),
                 "--out", str(tmp_path / "c")]) == 0
    capsys.readouterr()
    de = next(r for r in payload["runs"] if "differential_evolution" in r["method"])
    assert "positions/angles frozen" in de["note"]
    assert not any(k.endswith("]") for k in de["variables"])  # rates only
    # with position variables the relaxation is not rigorous: no bound row, a note instead
    assert not any(r["status"] == "bound" for r in payload["runs"])
    assert any(n.startswith("no convex lower bound") for n in payload["notes"])
    assert "positions/angles frozen" in (folder / "compare.md").read_text()


def test_bound_row_matches_the_global_optimum_of_a_convex_problem():
    """Every engine mode in [9, 95] Hz on the one-body model is exactly K − aM ⪰ 0, bM − K ⪰
    0 (identity-free, one window for all): with the convex rate_deviation objective the
    problem is convex, so IPOPT's verified local optimum is the global one and the certified
    bound must meet it (from below, up to the verification tolerance IPOPT's design uses)."""
    from mountopt.optim import case_driver

    dp = dataset_a([{"mode": f"engine.{a}", "lo_hz": 9.0, "hi_hz": 95.0} for a in DOFS])
    row = cmp.run_convex_bound(dp, relax(dp))
    assert row is not None and row["status"] == "bound" and row["max_violation"] is None
    res = case_driver.solve(dp)
    assert res.verified
    assert row["objective"] == pytest.approx(res.objective, rel=1e-5)
    # soundness against a strictly feasible design: every rate is a variable (K(αk) = αK(k)),
    # so scaling IPOPT's rates by (9 / f_min)² lifts every mode to ≥ 9 Hz exactly
    k = np.asarray(res.k)
    f_min = solve_modes(dp.system_at(k)).frequencies_hz.min()
    k_feasible = k * (9.0 / f_min) ** 2 * (1 + 1e-9)
    assert np.all(k_feasible <= dp.upper)
    assert solve_modes(dp.system_at(k_feasible)).frequencies_hz.min() >= 9.0
    assert row["objective"] <= objective_terms(dp, k_feasible)["rate_deviation"]
    assert row["objective"] > 0.1  # the baseline (7.1 Hz modes) is outside: a real bound


def test_box_implied_relaxation_bound_and_convex_start():
    """One window, engine.z in [8, 10] Hz: its only statement (the trace) is implied by the
    box, so the relaxation has no max-margin design. The bound is the box minimum of
    mean((k/k₀ − 1)²), 0 at the baseline (inside the box); the convex-start row is IPOPT from
    the declared start in the (unchanged) declared box, i.e. the baseline-start solve."""
    dp = dataset_a([{"mode": "engine.z", "lo_hz": 8.0, "hi_hz": 10.0}])
    relaxation = relax(dp)
    assert relaxation.feasible is True and relaxation.max_margin_design is None
    bound = cmp.run_convex_bound(dp, relaxation)
    assert bound["status"] == "bound" and bound["objective"] == 0.0
    row = cmp.run_convex_start(dp, relaxation)
    first = cmp.run_ipopt(dp)
    assert row["status"] == "optimal" and row["verified"]
    assert "declared start" in row["note"] and "implied by the rate box" in row["note"]
    assert row["objective"] == pytest.approx(first["objective"], rel=1e-9)


def test_certified_infeasible_problem_rows():
    """problems/infeasible_window.yaml is certified infeasible by the relaxation: the bound
    row and the convex-start row say so (infeasible), neither is a solver error."""
    dp = design_problem(load_problem(PROBLEMS / "infeasible_window.yaml"))
    relaxation = relax(dp)
    assert relaxation.certified_infeasible
    bound = cmp.run_convex_bound(dp, relaxation)
    start = cmp.run_convex_start(dp, relaxation)
    assert bound["status"] == start["status"] == "infeasible"
    assert bound["objective"] is None and start["objective"] is None


def test_no_bound_row_for_an_objective_other_than_rate_deviation():
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    del d["design"]["positions"]
    d["design"]["objective"] = {"deflection_max": 1.0}
    dp = design_problem(from_dict(d, "defl.yaml"))
    assert cmp.run_convex_bound(dp, None) is None
    assert "not rate_deviation" in cmp.convex_bound_skipped(dp, None)
