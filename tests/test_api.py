"""The public API (`import mountopt`): the README's example runs, each result's `to_dict()`
is its command's `--json` payload, results read back with `from_dict`, and a `Design`
applied to a problem is the design the solver returned."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.modal import solve_modes
from mountopt.model.problem import ProblemError, from_dict, load_problem
from mountopt.optim.design import design_problem

import mountopt

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
# fields that record wall times differ from run to run (the acceptance of issue 14 sets them
# aside); everything else must be the same
TIMING = re.compile(r"(wall|build|solve|relax)\w*_s$|^wall_time_s$|_time_s$")


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_the_readme_example_runs(tmp_path, monkeypatch, capsys):
    shutil.copytree(PROBLEMS, tmp_path / "problems")
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_example(), "README.md (Python API)", "exec"), {})
    out = capsys.readouterr().out
    assert "ModesResult(problem='paper_16dof'" in out and "optimal True" in out
    written = yaml.safe_load((tmp_path / "design.yaml").read_text(encoding="utf-8"))
    assert written["elements"]["engine_mount_RH"]["rates_n_per_mm"] != \
        yaml.safe_load((PROBLEMS / "paper_16dof.yaml").read_text())["elements"][
            "engine_mount_RH"]["rates_n_per_mm"]


def _untimed(obj):
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if not TIMING.search(str(k))}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def _cli_json(tmp_path, *argv) -> dict:
    proc = subprocess.run([sys.executable, "-m", "mountopt.cli", *argv, "--json", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True,
                          cwd=tmp_path, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("command, function, extra", [
    ("modes", mountopt.modes, ("--no-plots",)),
    ("respond", mountopt.respond, ("--no-plots",)),
    ("check", mountopt.check, ()),
    pytest.param("solve", mountopt.solve, (), marks=pytest.mark.slow),  # ~15 s
])
def test_to_dict_is_the_commands_json_payload(tmp_path, command, function, extra):
    path = PROBLEMS / "nvhteam_6dof.yaml"
    cli = _cli_json(tmp_path, command, str(path), *extra)
    api = json.loads(json.dumps(function(mountopt.load(path)).to_dict()))
    assert _untimed(api) == _untimed(cli)


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_results_read_back_with_from_dict():
    problem = mountopt.load(PROBLEMS / "nvhteam_6dof.yaml")
    for result in (mountopt.modes(problem), mountopt.respond(problem),
                   mountopt.check(problem), mountopt.solve(problem)):
        payload = json.loads(json.dumps(result.to_dict()))
        back = type(result).from_dict(payload)
        assert back.to_dict() == payload
        assert repr(back) == repr(result)
    solved = mountopt.SolveResult.from_dict(payload)
    assert solved.status is mountopt.Status.OPTIMAL and solved.optimal
    with pytest.raises(ValueError, match="unknown key"):
        mountopt.ModesResult.from_dict({**mountopt.modes(problem).to_dict(), "typo": 1})


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_a_solved_design_applied_is_the_design_the_solver_verified(tmp_path):
    problem = mountopt.load(PROBLEMS / "nvhteam_6dof.yaml")
    result = mountopt.solve(problem)
    assert result.optimal
    tuned = problem.with_design(result.design)
    # independent: the numpy modes of the solver's own rates (N/mm from the payload)
    dp = design_problem(problem)
    k = np.array([result.variables[v.name] * 1e3 for v in dp.variables])
    geometry = {gv.name: gv.from_entries(result.variables) for gv in dp.geometry}
    expected = solve_modes(dp.system_at(k, geometry)).frequencies_hz
    got = solve_modes(tuned.system).frequencies_hz
    # the problem file holds 6 decimals of N/mm: frequencies agree to that rounding
    assert np.allclose(got, expected, rtol=1e-6)
    assert [m["frequency_hz"] for m in result.modes_optimum] == pytest.approx(expected,
                                                                             rel=1e-9)
    assert mountopt.check(tuned).design_feasible
    # a solve of the tuned problem starts at the design
    starts = {f"{v['element']}.{v['axis']}": v["start_n_per_mm"]
              for v in tuned.raw["design"]["variables"]}
    assert starts == pytest.approx({n: result.variables[n] for n in starts}, rel=1e-6)
    assert result.design.positions  # nvhteam_6dof moves mounts: the positions come along
    for element, point in result.design.positions.items():
        assert tuned.raw["elements"][element]["point_mm"] == pytest.approx(point, abs=1e-6)
    # written as a problem file and read back: the same design, to the file's 6 decimals
    path = result.design.write(tmp_path / "design.yaml", problem)
    back = mountopt.Design.from_file(dp, path)
    assert back.rates.keys() == result.design.rates.keys()
    assert all(back.rates[n] == pytest.approx(v, abs=1e-6) for n, v in result.design.rates.items())
    assert back.positions.keys() == result.design.positions.keys()
    for element, point in result.design.positions.items():
        assert back.positions[element] == pytest.approx(point, abs=1e-6)


def test_with_design_follows_links():
    data = yaml.safe_load((PROBLEMS / "nvhteam_6dof.yaml").read_text())
    names = list(data["elements"])
    a, b = names[0], names[1]
    data["design"]["variables"] = [v for v in data["design"]["variables"]
                                   if v["element"] != a]
    data["design"]["links"] = [{"kind": "ratio", "a": f"{a}.w", "b": f"{b}.w", "ratio": 2.0}]
    problem = from_dict(data, "linked.yaml")
    tuned = problem.with_design(mountopt.Design({f"{b}.w": 123.0}))
    rates = {e.name: e.rates for e in tuned.system.elements}
    assert rates[b][2] == pytest.approx(123e3) and rates[a][2] == pytest.approx(246e3)
    with pytest.raises(ProblemError, match="design.rates"):
        problem.with_design(mountopt.Design({"no_such_mount.u": 1.0}))


def test_load_takes_a_path_text_or_dict_and_names_bad_input():
    path = PROBLEMS / "nvhcalc_6dof.yaml"
    text = path.read_text(encoding="utf-8")
    a = mountopt.load(path)
    b = mountopt.load(text)
    c = mountopt.load(yaml.safe_load(text))
    for p in (b, c):
        assert np.array_equal(p.system.mass_matrix(), a.system.mass_matrix())
    with pytest.raises(ValueError) as err:  # ProblemErrors: every defect found at once
        mountopt.load(text.replace("mass_kg:", "mass_kgs:", 1), file="mine.yaml")
    assert "mine.yaml" in str(err.value) and "mass_kgs" in str(err.value)
    assert load_problem(path).spec == a.spec
    # every function takes what load takes, and says what it expected of anything else
    assert mountopt.modes(str(path)).to_dict() == mountopt.modes(a).to_dict()
    with pytest.raises(TypeError, match="expected the path of a problem file"):
        mountopt.load(3)
    with pytest.raises(TypeError, match="expected a mountopt.Design or the path"):
        mountopt.check(PROBLEMS / "nvhteam_6dof.yaml", design={"mount_1.u": 1.0})


def test_bad_keyword_options_name_the_option():
    problem = mountopt.load(PROBLEMS / "nvhteam_6dof.yaml")
    with pytest.raises(ProblemError, match=r"\(options\): tol"):
        mountopt.solve(problem, tol=-1)
    with pytest.raises(ProblemError, match=r"\(options\): seed"):
        mountopt.compare(problem, seed=-1)
    with pytest.raises(ProblemError, match="steps"):
        mountopt.sweep(problem, steps=1)


def test_robust_to_dict_is_the_commands_json_payload(tmp_path):
    data = yaml.safe_load((PROBLEMS / "nvhteam_6dof.yaml").read_text())
    data["tolerances"] = {"rates_percent": 15}
    path = tmp_path / "toleranced.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    cli = _cli_json(tmp_path, "robust", str(path), "--samples", "300", "--seed", "4",
                    "--serial", "--no-plots")
    result = mountopt.robust(path, samples=300, seed=4)
    assert _untimed(json.loads(json.dumps(result.to_dict()))) == _untimed(cli)
    assert result.yield_percent == pytest.approx(100 * cli["yield"]["yield"])
    back = mountopt.RobustResult.from_dict(cli)
    assert back.to_dict() == cli and "yield" in back.to_dict()
    with pytest.raises(ProblemError, match=r"\(options\): samples"):
        mountopt.robust(path, samples=0)
