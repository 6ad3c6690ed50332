"""One verdict per design: what solve verifies is what check and the file say (review 2026-12)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.problem import from_dict, read_yaml
from mountopt.model.response import dsr_idle
from mountopt.optim import case_driver
from mountopt.optim.design import design_problem
from mountopt.optim.verify import verify

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _stiff_problem() -> dict:
    """nvhcalc_6dof with all nine rates free in 20–200 N/mm, minimising the 1 g sag: the
    optimum puts rates on their upper bound, where IPOPT's relaxed bounds (bound_relax_factor
    1e-8) let it return 200.0000005 N/mm."""
    data = copy.deepcopy(read_yaml(PROBLEMS / "nvhcalc_6dof.yaml"))
    data["load_cases"] = {"static_ratio": 0.7,
                          "cases": {"1g_down": {"accel_g": [0, 0, -1]}},
                          "limits": [{"element": "LH", "axis": "w", "limit_mm": 10}]}
    data["design"] = {
        "variables": [{"element": e, "axis": a, "lower_n_per_mm": 20, "upper_n_per_mm": 200}
                      for e in ("LH", "RH", "RR") for a in "uvw"],
        "objective": {"deflection_max": 1.0},
        "solver": {"workers": 1},
    }
    return data


def test_solved_rates_stay_inside_the_declared_box():
    dp = design_problem(from_dict(_stiff_problem()))
    res = case_driver.solve(dp)
    assert res.verified
    k = res.k
    at_upper = np.isclose(k, dp.upper, rtol=1e-6)
    assert at_upper.any()  # the case this test is about: the optimum sits on a bound
    # exactly inside, not within a tolerance: `check --design` allows 1e-9 × the bound only
    assert np.all(k <= dp.upper) and np.all(k >= dp.lower)
    for name, value in res.variables.items():
        v = next(v for v in dp.spec.variables if f"{v.element}.{v.axis}" == name)
        assert v.lower_n_per_mm <= value <= v.upper_n_per_mm, name


def test_dsr_limit_is_verified_on_the_value_ipopt_constrains():
    # With damping.method modal on non-proportional damping (the paper's mounts have loss
    # factors, its suspension viscous dampers), the numpy model reports the modal approximation
    # and the direct solve as the reference. IPOPT's harmonic block is the direct solve, and
    # the dsr_idle objective uses the direct value: the limit must be checked on it too.
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    data["damping"]["method"] = "modal"
    data["design"]["constraints"]["dsr_max_mm_s2"] = 100.0
    dp = design_problem(from_dict(data))
    idle = dsr_idle(dp.problem)
    modal, direct = idle["dsr_acceleration_mm_s2"], idle["direct_dsr_acceleration_mm_s2"]
    assert idle["method"] == "modal" and abs(modal - direct) > 1e-3 * direct
    ver = verify(dp, dp.baseline)
    check = next(c for c in ver.checks if c.name.startswith("DSR"))
    # the independent value: the plain direct solve of the same problem
    reference = dsr_idle(dp.problem, method="direct")["dsr_acceleration_mm_s2"]
    assert check.value == pytest.approx(reference, rel=1e-12)
    assert check.value != pytest.approx(modal, rel=1e-6)


def _write(tmp_path, data: dict, name: str) -> Path:
    import yaml

    data = dict(data, name=name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_no_design_is_written_when_no_case_gives_one(tmp_path, capsys):
    # One free rate cannot move engine yaw (13.0 Hz at the baseline) out of the √2 band around
    # 14.17 Hz while the other five modes stay below it: phase 1 finds the only case locally
    # infeasible and IPOPT never runs. Nothing may be offered as a design, and the headline
    # must not claim an IPOPT status.
    from mountopt.cli import main

    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    data["design"]["variables"] = [v for v in data["design"]["variables"]
                                   if (v["element"], v["axis"]) == ("engine_mount_RH", "w")]
    data["design"]["solver"] = {"workers": 1}
    path = _write(tmp_path, data, "one_rate")
    out = tmp_path / "out"
    folder = out / "one_rate" / "solve"
    folder.mkdir(parents=True)
    (folder / "design.yaml").write_text("stale: from an earlier run\n")
    code = main(["solve", str(path), "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 1
    assert sorted(p.name for p in folder.iterdir()) == ["report.html", "report.md",
                                                        "result.json"]
    assert "IPOPT not run" in text and "no design returned" in text
    assert "optimum" not in text.split("no design returned")[1]
    md = (folder / "report.md").read_text()
    assert "no design returned" in md and "objective (weighted" not in md
    main(["solve", str(path), "--json", "--out", str(out)])
    payload = __import__("json").loads(capsys.readouterr().out)
    # locally infeasible is no proof (the coupled model has no screen proof here)
    assert payload["status"] == "no_design_found" and payload["design_returned"] is False
    # nothing poses as the design: the point reached is there for diagnosis, named as such
    assert payload["variables"] == {} and payload["objective"] is None
    assert payload["modes_optimum"] is None
    assert all(t["optimum"] is None for t in payload["objective_terms"].values())
    assert set(payload["least_violating_point"]) == {"engine_mount_RH.w"}


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_an_unconverged_verified_design_is_labelled_as_such(tmp_path, capsys):
    # 3 IPOPT iterations per case: every case stops at the limit. The least-violating point
    # meets every constraint, so it is returned, but as "returned", not "optimum", and the
    # message says why, instead of "no case gave a design that passed verification". One start
    # per case: no global stage, whose SLSQP would find a converged design by itself.
    from mountopt.cli import main

    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    data["design"]["solver"] = {"workers": 1, "max_iter": 3}
    path = _write(tmp_path, data, "three_iterations")
    code = main(["solve", str(path), "--starts", "1", "--json", "--out", str(tmp_path)])
    payload = __import__("json").loads(capsys.readouterr().out)
    assert code == 1
    assert payload["status"] == "limit" and payload["solver_status"] == "limit"
    assert payload["verified"] is True and payload["design_returned"] is True
    assert "meets every constraint" in payload["message"]
    assert "passed verification" not in payload["message"]
    folder = tmp_path / "three_iterations" / "solve"
    assert "NOT a converged optimum" in (folder / "design.yaml").read_text()
    assert "| variable | baseline | returned | change | bounds | unit |" in \
        (folder / "report.md").read_text()
