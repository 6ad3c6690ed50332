"""Bad input at the edge: every defect is one clear message (file, key, value, expectation),
exit code 2, no traceback; outputs of a run never mix with an older run's; exit codes survive
a reader that goes away (`| head`)."""

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mountopt.model.problem import read_yaml
from mountopt.optim.result import Status

from mountopt.cli import EXIT_INFEASIBLE, EXIT_INPUT, main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _nvh() -> dict:
    return copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))


def _write(tmp_path, data, name="bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _set(path: str, value):
    def mutate(d):
        keys = path.split(".")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        last = keys[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return mutate


def _flat_nan_inertia(d):
    d["bodies"]["engine"]["inertia_kg_m2"] = [5.0, float("nan"), 4.0]


def _unheld(d):
    """Dataset A on mount_1 alone: one three-rate spring at a point holds the three
    translations and no rotation about that point, so rigid-body modes remain."""
    for name in ("mount_2", "mount_3"):
        d["elements"].pop(name)
    design = d["design"]
    design["variables"] = [v for v in design["variables"] if v["element"] == "mount_1"]
    # rates only: the convex relaxation is rigorous then, and it ran (and "certified" the
    # problem infeasible) before the unheld DOF was named
    design["positions"], design["angles"] = [], []
    design["links"] = []
    d["load_cases"]["limits"] = [lim for lim in d["load_cases"].get("limits", [])
                                 if lim["element"] == "mount_1"]


# (id, mutation, command, pieces the message must hold)
CASES = [
    ("bool-rate", _set("elements.mount_1.rates_n_per_mm", [True, 200, 155]), "modes",
     ["elements.mount_1.rates_n_per_mm[0]", "expected a number, got bool True"]),
    ("string-rate", _set("elements.mount_1.rates_n_per_mm", ["91", 200, 155]), "modes",
     ["elements.mount_1.rates_n_per_mm[0]", "expected a number, got str '91'"]),
    ("nan-cg", _set("bodies.engine.cg_mm", [float("nan"), 0, 0]), "modes",
     ["bodies.engine.cg_mm[0]", "expected a finite number"]),
    ("inf-loss-factor", _set("damping.loss_factor", float("inf")), "modes",
     ["damping.loss_factor", "expected a finite number"]),
    ("nan-in-flat-inertia", _flat_nan_inertia, "modes",
     ["bodies.engine.inertia_kg_m2[1]", "expected a finite number"]),
    ("inf-upper-bound", _set("design.variables.0.upper_n_per_mm", float("inf")), "check",
     ["design.variables[0].upper_n_per_mm", "expected a finite number"]),
    ("ground-as-body", _set("elements.mount_1.body", "ground"), "modes",
     ["elements.mount_1.body", "'ground'", "the fixed base is written as `to: ground`"]),
    ("name-with-path", _set("name", "../escaped"), "modes",
     ["name", "'../escaped'", "expected a plain name"]),
    ("no-variables", _set("design.variables", []), "solve",
     ["design.variables", "expected at least one rate variable"]),
    ("design-unknown-mount", _set("design.variables.0.element", "mount_9"), "modes",
     ["design.variables[0].element", "'mount_9'", "expected an element name"]),
    ("window-lo-above-hi", lambda d: d["design"]["constraints"].update(
        windows=[{"mode": "engine.z", "lo_hz": 12, "hi_hz": 5}]), "modes",
     ["design.constraints.windows[0]", "expected lo_hz < hi_hz"]),
    ("loose-verification", lambda d: d["design"].update(solver={"verify_tol": 1.0}), "solve",
     ["design.solver.verify_tol", "less than or equal to 0.01"]),
    # mount_2.v is 61 N/mm in the file: the baseline start lies below a 100 N/mm floor; the
    # message names the rate the user wrote, not a start_n_per_mm they did not
    ("baseline-below-bounds", _set("design.variables.4.lower_n_per_mm", 100), "solve",
     ["elements.mount_2.rates_n_per_mm[1]: 61.0:", "baseline rate of design variable mount_2.v",
      "(design.variables[4])", "outside its bounds [100, 400] N/mm", "set `start_n_per_mm`",
      "widen the bounds"]),
    ("variable-bound-in-n-per-m", lambda d: d["design"]["variables"][0].update(
        upper_n_per_mm=1e5), "modes", ["design.variables[0].upper_n_per_mm: 100000.0:",
                                       "implausibly stiff", "N/m?"]),
    ("start-outside-bounds", lambda d: d["design"]["variables"][4].update(start_n_per_mm=500),
     "solve", ["design.variables[4].start_n_per_mm: 500.0:", "expected within [30, 400] N/mm"]),
    # a mass no vehicle has, not "DOF ... held by no spring"
    ("mass-1e300", _set("bodies.engine.mass_kg", 1e300), "modes",
     ["bodies.engine.mass_kg: 1e+300:", "expected a mass in kg of at most 1e+06"]),
    # the link's syntax is right; its element does not exist
    ("link-to-missing-element", lambda d: d["design"].update(links=[
        {"kind": "ratio", "a": "mount_4.u", "b": "mount_1.w", "ratio": 0.5}]), "modes",
     ["design.links[0].a: 'mount_4.u':", "no element 'mount_4' is declared"]),
    ("equal-link-to-missing-element", lambda d: d["design"].update(links=[
        {"kind": "equal", "a": "mount_2", "b": "mount_7"}]), "modes",
     ["design.links[0].b: 'mount_7':", "no element 'mount_7' is declared"]),
    # the name is too long for a folder: blamed on the name, not on --out
    ("300-character-name", _set("name", "n" * 300), "modes",
     ["name: 'nnn", "expected a plain name of at most 100"]),
    # r > l: the rod cannot follow the crank round (crank-slider geometry)
    ("conrod-shorter-than-crank", lambda d: d["excitation"].update(engine={
        "cylinders": 4, "reciprocating_mass_kg": 0.5, "crank_radius_mm": 45,
        "conrod_length_mm": 40, "cylinder_spacing_mm": 90}), "modes",
     ["excitation.engine.conrod_length_mm: 40.0:", "longer than the crank radius (45 mm)"]),
]


@pytest.mark.parametrize(("mutate", "command", "pieces"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_defect_is_one_clear_message(tmp_path, capsys, mutate, command, pieces):
    path, code, err = _run_mutated(tmp_path, capsys, mutate, command)
    assert code == EXIT_INPUT, err
    assert err.startswith(f"error: {path}: ") and "Traceback" not in err
    for piece in pieces:
        assert piece in err, err
    assert "expected expected" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.json"))


def _reversed_sweep(d):
    d["excitation"]["sweep_rpm"] = [6000, 600]


# (id, mutation, command, the whole message after "error: <file>: ")
EXACT = [
    ("body-named-ground", lambda d: d["bodies"].update(ground=d["bodies"]["engine"]), "modes",
     "bodies: {engine, ground}: expected body names other than 'ground', which is reserved "
     "for the fixed base (`to: ground`)"),
    ("reversed-sweep-rpm", _reversed_sweep, "modes",
     "excitation.sweep_rpm: [6000, 600]: expected [low, high] with low < high"),
    ("upper-below-lower", _set("design.variables.0.upper_n_per_mm", 20), "modes",
     "design.variables[0]: {element, axis, lower_n_per_mm, upper_n_per_mm}: expected "
     "upper_n_per_mm ≥ lower_n_per_mm, got 20 < 30"),
    ("design-not-a-mapping", _set("design", []), "modes", "design: []: expected a mapping"),
    # one mount at a point: three rigid-body modes, so "are", not "is"
    ("dofs-held-by-no-spring", _unheld, "solve",
     "DOF engine.x, engine.z, engine.ry are held by no spring (rigid-body mode at 0 Hz); add "
     "an element that restrains it, or declare the body `free: true`"),
    # check optimises nothing: the message names what is missing, for any command
    ("check-without-design", lambda d: d.pop("design"), "check",
     "design: '(missing)': expected a `design:` section (variables, constraints, objective), "
     "which this command needs"),
    ("limit-naming-no-declared-case",
     lambda d: d["load_cases"].update(cases={}, limits=[{"element": "mount_1", "axis": "w",
                                                         "limit_mm": 5, "load_cases": ["a"]}]),
     "modes", "load_cases.limits[0].load_cases: 'a': expected a load case (none is declared)"),
]


@pytest.mark.parametrize(("mutate", "command", "message"), [c[1:] for c in EXACT],
                         ids=[c[0] for c in EXACT])
def test_message_wording(tmp_path, capsys, mutate, command, message):
    path, code, err = _run_mutated(tmp_path, capsys, mutate, command)
    assert (code, err) == (EXIT_INPUT, f"error: {path}: {message}\n")


def _run_mutated(tmp_path, capsys, mutate, command):
    """Dataset A's problem with one defect written in, run by one command: (path, code, err)."""
    data = _nvh()
    mutate(data)
    path = _write(tmp_path, data)
    code = main([command, str(path), "--out", str(tmp_path / "out")])
    return path, code, capsys.readouterr().err


@pytest.mark.parametrize(("value", "message"), [
    ("nan", "expected a finite number, got nan"),
    ("inf", "expected a finite number, got inf"),
    ("0", "expected a value greater than 0"),
])
def test_command_line_tol_wording(tmp_path, capsys, value, message):
    code = main(["solve", str(PROBLEMS / "nvhteam_6dof.yaml"), "--tol", value,
                 "--out", str(tmp_path)])
    shown = {"0": "0.0"}.get(value, value)
    assert (code, capsys.readouterr().err) == (
        EXIT_INPUT, f"error: (command line): --tol: {shown}: {message} (as design.solver.tol "
        "in a problem file)\n")


def test_name_cannot_write_outside_out(tmp_path, capsys):
    data = _nvh()
    data["name"] = "../escaped"
    path = _write(tmp_path, data)
    assert main(["modes", str(path), "--out", str(tmp_path / "out")]) == EXIT_INPUT
    assert not (tmp_path / "escaped").exists()


def test_non_utf8_file(tmp_path, capsys):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"name: x\n\xff\xfe\x00bodies: {}\n")
    assert main(["modes", str(path)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert f"error: {path}: (file)" in err and "expected a UTF-8 text (YAML) file" in err


def test_out_that_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "afile.txt"
    blocker.write_text("the user's file\n")
    code = main(["modes", str(PROBLEMS / "nvhteam_6dof.yaml"), "--out", str(blocker)])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and "error: (command line): --out:" in err
    assert "cannot create the results" in err
    assert blocker.read_text() == "the user's file\n"  # nothing the user wrote is touched


@pytest.mark.parametrize(("option", "value", "piece"), [
    ("--tol", "-1", "expected a value greater than 0"),
    ("--max-iter", "0", "expected a value greater than or equal to 1"),
    ("--print-level", "99", "expected a value less than or equal to 12"),
])
def test_command_line_solver_options_are_validated(tmp_path, capsys, option, value, piece):
    code = main(["solve", str(PROBLEMS / "nvhteam_6dof.yaml"), option, value,
                 "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and f"{option}: " in err and piece in err, err
    assert "Traceback" not in err and "RuntimeError" not in err


def test_certified_infeasible_resolve_leaves_no_older_design(tmp_path, capsys):
    """An earlier optimal solve under the same name left design.yaml, report.md and plots; a
    re-solve certified infeasible must not leave them beside its result.json."""
    folder = tmp_path / "infeasible_window" / "solve"
    folder.mkdir(parents=True)
    stale = {n: f"older run: {n}\n" for n in ("design.yaml", "report.md", "mode_map.png",
                                              "dsr_vs_rpm.png")}
    for n, text in stale.items():
        (folder / n).write_text(text)
    (folder / "notes_of_the_user.txt").write_text("mine\n")
    code = main(["solve", str(PROBLEMS / "infeasible_window.yaml"), "--out", str(tmp_path)])
    capsys.readouterr()
    assert code == 1
    assert json.loads((folder / "result.json").read_text())["status"] == "infeasible"
    assert "**infeasible**" in (folder / "report.md").read_text()
    for n in ("design.yaml", "mode_map.png", "dsr_vs_rpm.png"):
        assert not (folder / n).exists(), n
    assert (folder / "notes_of_the_user.txt").read_text() == "mine\n"


def test_exit_code_survives_a_closed_pipe(tmp_path):
    """`mountopt check infeasible | head -1` must still exit 3 (certified infeasible)."""
    proc = subprocess.Popen([sys.executable, "-m", "mountopt.cli", "check",
                             str(PROBLEMS / "infeasible_window.yaml"), "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    proc.stdout.close()  # the reader goes away before any output
    code = proc.wait(timeout=300)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert code == EXIT_INFEASIBLE, err
    assert "Traceback" not in err and "BrokenPipeError" not in err


@pytest.mark.parametrize(("code", "violation", "status"), [
    (1, 0.0, Status.OPTIMAL),  # gtol met: first-order optimal
    (2, 0.0, Status.OPTIMAL_INACCURATE),  # xtol: the step stalled, not a proof
    (1, 1e-3, Status.ERROR),  # "converged" while infeasible
    (0, 0.0, Status.LIMIT),  # iteration limit
    (3, 0.0, Status.ERROR),  # callback stop
])
def test_trust_constr_exit_codes(code, violation, status):
    from mountopt.optim.scipy_nlp import trust_constr_status

    assert trust_constr_status(code, violation) is status


def test_a_bound_row_is_not_called_verified():
    from mountopt.cmd_compare import HEADERS, _cells

    row = {"method": "convex relaxation (lower bound)", "status": "bound", "objective": 0.5,
           "max_violation": None, "verified": False, "evaluations": None, "iterations": None,
           "wall_time_s": 0.1, "vs_ipopt": None, "best": False}
    cells = dict(zip(HEADERS, _cells(row), strict=True))
    assert cells["status"] == "bound" and cells["verified"] == "–"


# ------------------------------------------------------------ inputs are never overwritten


def test_solve_refuses_to_write_over_its_input_file(tmp_path, capsys):
    """The problem file sits where solve writes design.yaml (a results folder edited in
    place): the run stops with exit 2 before writing anything, the file keeps every byte."""
    folder = tmp_path / "nvhteam_6dof" / "solve"
    folder.mkdir(parents=True)
    problem = folder / "design.yaml"
    original = (PROBLEMS / "nvhteam_6dof.yaml").read_bytes()
    problem.write_bytes(original)
    code = main(["solve", str(problem), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT, err
    assert err.startswith("error: (command line): --out: ")
    assert f"replace the input file {problem}" in err
    assert "choose another --out" in err and "Traceback" not in err
    assert problem.read_bytes() == original
    assert sorted(p.name for p in folder.iterdir()) == ["design.yaml"]  # nothing else written


def _args(tmp_path, file, design=None):
    import argparse

    return argparse.Namespace(file=str(file), design=design, out=str(tmp_path / "out"))


def _problem(name="p"):
    from mountopt.model.problem import from_dict

    data = _nvh()
    data["name"] = name
    return from_dict(data, "p.yaml")


@pytest.mark.parametrize(("sub", "outputs", "relpath"), [
    ("compare", "compare", "design.yaml"),  # the best design compare writes or clears
    ("pareto", ("pareto.json", "pareto.csv", "pareto.png", "designs/point_*.yaml"),
     "designs/point_03.yaml"),  # a point file pareto would clear as stale
    ("check", ("check.json",), "check.json"),
    ("solve", None, "my_edit.yaml"),  # a command listing no outputs: its whole folder
])
def test_no_output_or_stale_file_may_be_an_input(tmp_path, sub, outputs, relpath):
    from mountopt.model.problem import ProblemError

    from mountopt.cmd_compare import OUTPUTS as COMPARE_OUTPUTS
    from mountopt.common import results_dir

    outputs = COMPARE_OUTPUTS if outputs == "compare" else outputs
    src = tmp_path / "out" / "p" / sub / relpath
    src.parent.mkdir(parents=True)
    src.write_text("the user's problem\n")
    with pytest.raises(ProblemError, match="replace the input file"):
        results_dir(_args(tmp_path, src), _problem(), sub, outputs=outputs)
    # the same file passed as check's --design is protected too
    with pytest.raises(ProblemError, match="replace the input file"):
        results_dir(_args(tmp_path, PROBLEMS / "nvhteam_6dof.yaml", design=str(src)),
                    _problem(), sub, outputs=outputs)
    assert src.read_text() == "the user's problem\n"


def test_an_output_linked_to_the_input_is_refused_and_other_files_are_fine(tmp_path):
    from mountopt.model.problem import ProblemError

    from mountopt.common import results_dir

    src = tmp_path / "mine.yaml"
    src.write_text("the user's problem\n")
    folder = tmp_path / "out" / "p" / "solve"
    folder.mkdir(parents=True)
    (folder / "design.yaml").symlink_to(src)
    with pytest.raises(ProblemError, match="replace the input file"):
        results_dir(_args(tmp_path, src), _problem(), "solve", outputs=("design.yaml",))
    (folder / "design.yaml").unlink()
    os.link(src, folder / "design.yaml")  # a hard link: the same file under another path
    with pytest.raises(ProblemError, match="replace the input file"):
        results_dir(_args(tmp_path, src), _problem(), "solve", outputs=("design.yaml",))
    # an input beside the outputs, but not one of them, is allowed
    (folder / "design.yaml").unlink()
    beside = folder / "my_edit.yaml"
    beside.write_text("x\n")
    assert results_dir(_args(tmp_path, beside), _problem(), "solve",
                       outputs=("design.yaml",)) == folder


def test_schema_out_keeps_an_existing_file_unless_force(tmp_path, capsys):
    mine = tmp_path / "mine.yaml"
    mine.write_text("name: mine\n")
    assert main(["schema", "--out", str(mine)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"error: (command line): --out: {str(mine)!r}: ")
    assert "the file exists and is kept" in err and "--force" in err
    assert mine.read_text() == "name: mine\n"
    assert main(["schema", "--out", str(mine), "--force"]) == 0
    assert "properties" in json.loads(mine.read_text())
    fresh = tmp_path / "schema.json"
    assert main(["schema", "--out", str(fresh)]) == 0 and fresh.is_file()


@pytest.mark.parametrize("filename", [".dotfile.yaml", "..yaml"])
def test_file_stem_used_as_name_is_a_plain_folder_name(tmp_path, capsys, filename):
    """Without `name:`, the stem names the results folder: '.dotfile' would be a hidden
    folder and '.' (of '..yaml') the --out folder itself."""
    data = _nvh()
    data.pop("name", None)
    path = _write(tmp_path, data, filename)
    out = tmp_path / "out"
    assert main(["modes", str(path), "--out", str(out)]) == EXIT_INPUT
    err = capsys.readouterr().err
    stem = Path(filename).stem
    assert err.startswith(f"error: {path}: name (the file stem): {stem!r}: "), err
    assert "rename the file or set `name:`" in err
    assert not out.exists()
    data["name"] = "named"  # a `name:` makes the file name irrelevant
    path = _write(tmp_path, data, filename)
    assert main(["modes", str(path), "--out", str(out)]) == 0
    assert (out / "named" / "modes.json").is_file()


def _run_text(tmp_path, capsys, text, command="modes"):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code = main([command, str(path), "--out", str(tmp_path / "out")])
    return path, code, capsys.readouterr().err


def _one_line_error(path, code, err) -> str:
    assert code == EXIT_INPUT, err
    assert err.startswith(f"error: {path}: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("depth", [100, 5000])
def test_deep_nesting_is_one_line_not_a_recursion_error(tmp_path, capsys, depth):
    # 100: past mountopt's own limit; 5000: also past libyaml's (when PyYAML has it)
    err = _one_line_error(*_run_text(tmp_path, capsys,
                                     "name: deep\nx: " + "[" * depth + "]" * depth + "\n"))
    assert "line 2" in err and "nest" in err
    if depth == 100:
        assert "nested deeper than 32 levels" in err


@pytest.mark.parametrize("digits", [400, 5000])
def test_a_number_with_hundreds_of_digits(tmp_path, capsys, digits):
    data = _nvh()
    data["bodies"]["engine"]["mass_kg"] = 0  # placeholder replaced by the long integer
    text = yaml.safe_dump(data, sort_keys=False).replace("mass_kg: 0", "mass_kg: 1" + "0" * digits)
    err = _one_line_error(*_run_text(tmp_path, capsys, text))
    assert "expected a finite number" in err
    if digits == 400:  # parsed, then refused by the schema at its key
        assert "bodies.engine.mass_kg" in err


def test_empty_out_is_refused_and_nothing_is_written(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["modes", str(PROBLEMS / "nvhcalc_6dof.yaml"), "--out", ""])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT and "error: (command line): --out: '': expected a folder name" in err
    assert list(tmp_path.iterdir()) == []


def test_dash_reads_the_problem_from_standard_input(tmp_path, capsys, monkeypatch):
    import io

    data = _nvh()
    data.pop("name", None)
    monkeypatch.setattr(sys, "stdin", io.StringIO(yaml.safe_dump(data, sort_keys=False)))
    assert main(["modes", "-", "--json", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    ref = json.loads((tmp_path / "stdin" / "modes.json").read_text())
    assert payload["modes"] == ref["modes"] and len(payload["modes"]) == 6
    monkeypatch.setattr(sys, "stdin", io.StringIO("bodies: 3\nelements: {}\n"))
    assert main(["modes", "-", "--out", str(tmp_path)]) == EXIT_INPUT
    assert capsys.readouterr().err.startswith("error: <stdin>: bodies: 3: expected a mapping")


def test_sweep_steps_are_capped(tmp_path, capsys):
    from mountopt.arguments import MAX_SWEEP_STEPS

    code = main(["sweep", str(PROBLEMS / "nvhteam_6dof.yaml"), "--steps", "1000000",
                 "--out", str(tmp_path)])
    assert (code, capsys.readouterr().err) == (
        EXIT_INPUT, "error: (command line): --steps: 1000000: expected at most "
        f"{MAX_SWEEP_STEPS} scales (each is a full evaluation of the model, about 3 ms on the "
        "paper case)\n")
    assert not any(tmp_path.rglob("*.json"))


def test_progress_shows_only_on_a_run_over_a_second(capsys, monkeypatch):
    import time

    from mountopt.common import progress_bar

    monkeypatch.setenv("MOUNTOPT_PROGRESS", "1")
    quick = progress_bar("quick", 3)
    quick.update()
    quick.close()
    assert capsys.readouterr().err == ""
    slow = progress_bar("slow", 3)
    time.sleep(1.1)
    slow.update()
    slow.close()
    assert "slow" in capsys.readouterr().err
