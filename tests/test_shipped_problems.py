"""The shipped problem files, end to end as a user runs them (`mountopt solve`, `modes`)."""

import json
from pathlib import Path

import pytest
from mountopt.model.modal import solve_modes
from mountopt.model.problem import load_problem
from mountopt.optim.design import design_problem
from mountopt.optim.verify import verify

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
SHIPPED = ["nvhteam_6dof", "nvhteam_13dof", "nvhcalc_6dof", "paper_16dof", "infeasible_window",
           "paper_16dof_robust", "paper_16dof_release"]
# issue 23: a 30-start SLSQP in the declared box found a verified design at objective
# 0.0027743 (four engine modes below the band, yaw and fore-aft above); basin-hopping SLSQP
# outside the package reached the same basin at 0.0027742966 (docs/search.md, section 1). The
# default search must find it or better.
PAPER_BEST_KNOWN = 0.0027743


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_problem_loads_and_has_modes(name):
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    modes = solve_modes(problem.system)
    assert len(modes) == problem.system.n and modes.frequencies_hz.min() > 0


def test_paper_case_is_the_16_dof_vehicle_with_six_engine_mounts():
    # paper.md, Table I: engine 6 + chassis 6 + four wheels z; six engine mounts
    problem = load_problem(PROBLEMS / "paper_16dof.yaml")
    assert problem.system.n == 16
    labels = problem.system.dof_labels
    for wheel in ("FL", "RL", "RR", "FR"):
        assert f"wheel_{wheel}.z" in labels
    mounts = [e for e in problem.system.elements if "engine" in (e.body_a, e.body_b)]
    assert len(mounts) == 6
    # paper.md: idle 850 rpm, 1st order → 850/60 = 14.17 Hz
    assert problem.excitation_hz == pytest.approx(850 / 60)


@pytest.mark.parametrize("name", ["nvhteam_6dof", "paper_16dof"])
@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_solve_is_optimal_verified_and_design_yaml_reproduces_it(name, tmp_path, capsys):
    code = main(["solve", str(PROBLEMS / f"{name}.yaml"), "--json", "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["status"] == "optimal" and payload["verified"]
    assert all(c["satisfied"] for c in payload["constraints"])
    if name == "paper_16dof":
        assert payload["objective"] <= PAPER_BEST_KNOWN
        multi = payload["solver"]["multistart"]
        assert multi["best_objective"] == pytest.approx(payload["objective"], rel=1e-12)
    folder = tmp_path / name / "solve"
    for f in ("result.json", "design.yaml", "report.md", "mode_map.png"):
        assert (folder / f).exists()
    # every engine mode shows its label at the start and the label it is tracked as at the
    # optimum (review L12); a window's value is the frequency of the mode tracked as its label
    engine = sorted(f"engine.{a}" for a in ("x", "y", "z", "rx", "ry", "rz"))
    assert sorted(m["label"] for m in payload["modes_start"] if "label" in m) == engine
    assert sorted(m["tracked_as"] for m in payload["modes_optimum"] if "tracked_as" in m) \
        == engine
    assert payload["mode_tracking"] == "solver"
    for c in payload["constraints"]:
        if c["name"].startswith("window "):
            label = c["name"].split()[1]
            mode = next(m for m in payload["modes_optimum"] if m.get("tracked_as") == label)
            assert mode["frequency_hz"] == pytest.approx(c["value"], rel=1e-12)
    assert "| label |" in (folder / "report.md").read_text()
    # the written design, analysed afresh, has the optimum's frequencies (mountopt modes)
    assert main(["modes", str(folder / "design.yaml"), "--json", "--out", str(tmp_path)]) == 0
    again = json.loads(capsys.readouterr().out)
    f_design = [m["frequency_hz"] for m in again["modes"]]
    f_opt = [m["frequency_hz"] for m in payload["modes_optimum"]]
    assert f_design == pytest.approx(f_opt, rel=1e-6)
    # and it is a design of the problem: check --design accepts it (only the design variables
    # differ; nvhteam_6dof moves mount positions) and finds every constraint met
    assert main(["check", str(PROBLEMS / f"{name}.yaml"), "--design", str(folder / "design.yaml"),
                 "--out", str(tmp_path / "c")]) == 0


def test_infeasible_window_is_infeasible_for_solve(tmp_path, capsys):
    code = main(["solve", str(PROBLEMS / "infeasible_window.yaml"), "--json",
                 "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["status"] == "infeasible" and not payload["variables"]
    assert payload["relaxation"]["certified_infeasible"]


def test_baseline_of_paper_case_violates_isolation_as_table_ii_suggests():
    # datasets.md: against 14.17 Hz the √2 band is (10.02, 20.04) Hz; the paper's engine roll
    # (10.43 Hz) and yaw (13.00 Hz) lie inside it, so a baseline tuned to Table II must fail
    dp = design_problem(load_problem(PROBLEMS / "paper_16dof.yaml"))
    ver = verify(dp, dp.baseline)
    band = [c for c in ver.checks if c.name.startswith("isolation")]
    assert band and not all(c.satisfied for c in band)


def test_release_statement_covers_every_rubber_mount_and_load_case():
    """paper_16dof_release: a 10:1 ratio on each of the six rubber mounts, a 5° rotation limit
    on the engine and the chassis in every load case (wheels move in z only), the 1st-gear
    torque left out (a snubber case), and the paper's baseline outside the linear model in
    bump (trans_mount_LH w 18.1 mm > 15 mm, the paper file's own baseline note)."""
    from mountopt.optim.constraints import RateRatio, Rotation, declared_constraints
    from mountopt.optim.verify import verify

    dp = design_problem(load_problem(PROBLEMS / "paper_16dof_release.yaml"))
    cons = declared_constraints(dp)
    mounts = [e.name for e in dp.system.elements if e.kind == "mount"]
    assert len(mounts) == 6
    assert sorted(c.element for c in cons if isinstance(c, RateRatio)) == sorted(mounts)
    assert all(c.max_ratio == 10 for c in cons if isinstance(c, RateRatio))
    cases = list(dp.problem.spec.load_cases.cases)
    assert "torque_1st_gear" not in cases and len(cases) == 6
    assert {(c.load_case, c.body) for c in cons if isinstance(c, Rotation)} == {
        (case, body) for case in cases for body in ("engine", "chassis")}
    checks = {c.name: c for c in verify(dp, dp.start).checks}
    bump = checks["linear range bump_2.5g trans_mount_LH.w"]
    assert bump.value == pytest.approx(18.1, abs=0.05) and not bump.satisfied
