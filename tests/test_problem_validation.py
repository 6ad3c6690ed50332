"""Invalid problem files: each defect gives one clear message (file, key path, value, what was
expected), from `model.problem` and from the CLI (exit code 2, stderr, no traceback)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from model.modal import UnrestrainedDofError, solve_modes
from model.problem import ProblemError, ProblemErrors, from_dict, load_problem, read_yaml
from mountopt.cli import main


@pytest.fixture
def base(problems_dir) -> dict:
    """Dataset A's bodies and elements (one engine on three mounts, every key valid)."""
    data = yaml.safe_load((problems_dir / "nvhteam_6dof.yaml").read_text())
    return {"name": "base", "bodies": data["bodies"], "elements": data["elements"]}


def _set(path: str, value):
    """A mutation setting a dotted key path (creating the last key)."""
    def mutate(d):
        *head, last = path.split(".")
        for key in head:
            d = d[key]
        d[last] = value
    return mutate


def _two_bodies_far_point(d):
    # mount_1 joins the engine to a chassis; its point is far from both CGs
    d["bodies"]["chassis"] = {"mass_kg": 868.0, "cg_mm": [0.0, 0.0, 0.0],
                              "inertia_kg_m2": [235.0, 920.0, 1000.0]}
    d["elements"]["mount_1"]["to"] = "chassis"
    d["elements"]["mount_1"]["point_mm"] = [5000.0, 0.0, 3000.0]


# (id, mutation, expected pieces of the message besides the file name)
CASES = [
    ("unknown-key", _set("bodies.engine.mass", 122.9),
     ["bodies.engine.mass", "'mass'", "unknown key; allowed keys: mass_kg, cg_mm, inertia_kg_m2"]),
    ("unknown-top-level-key", _set("element", {}),
     ["element", "unknown key; allowed keys: name, description, bodies, elements"]),
    ("wrong-type", _set("bodies.engine.mass_kg", "heavy"),
     ["bodies.engine.mass_kg", "'heavy'", "expected a number"]),
    ("too-few-values", _set("elements.mount_2.point_mm", [1.0, 2.0]),
     ["elements.mount_2.point_mm", "[1.0, 2.0]", "too few values: item [2] is missing"]),
    ("negative-mass", _set("bodies.engine.mass_kg", -122.9),
     ["bodies.engine.mass_kg", "-122.9", "expected a value greater than 0"]),
    ("zero-rate", _set("elements.mount_2.rates_n_per_mm", [147, 0, 140]),
     ["elements.mount_2.rates_n_per_mm[1]", ": 0:", "expected a value greater than 0"]),
    ("negative-rate", _set("elements.mount_2.rates_n_per_mm", [147, -61, 140]),
     ["elements.mount_2.rates_n_per_mm[1]", "-61", "expected a value greater than 0"]),
    ("non-pd-inertia",
     _set("bodies.engine.inertia_kg_m2", [[5.163, 6.0, 0.0], [6.0, 3.458, 0.0], [0, 0, 4.431]]),
     ["bodies.engine.inertia_kg_m2", "[[5.163, 6.0, 0.0]", "expected a positive definite tensor",
      "sign convention of the products of inertia"]),
    ("non-symmetric-inertia",
     _set("bodies.engine.inertia_kg_m2",
          [[5.163, 0.301, -0.368], [0.103, 3.458, 0.222], [-0.368, 0.222, 4.431]]),
     ["bodies.engine.inertia_kg_m2", "[0.103, 3.458, 0.222]", "expected a symmetric 3×3 tensor"]),
    ("point-far-from-both-cgs", _two_bodies_far_point,
     # independent computation: |(5000, 0, 3000)| mm = 5.83 m from the chassis CG (origin),
     # 6.40 m from the engine CG (-807.342, -153.998, 312.416) mm
     ["elements.mount_1.point_mm", "[5000.0, 0.0, 3000.0]",
      "is 5.83 m from the CG of every body it joins", "within 3 m"]),
    ("missing-body", _set("elements.mount_3.body", "engin"),
     ["elements.mount_3.body", "'engin'",
      "expected a body name (engine); the fixed base is written as `to: ground`"]),
    ("missing-to-body", _set("elements.mount_3.to", "chassis"),
     ["elements.mount_3.to", "'chassis'", "expected a body name (engine) or ground"]),
    ("rates-in-n-per-m", _set("elements.mount_1.rates_n_per_mm", [191000, 200000, 155000]),
     ["elements.mount_1.rates_n_per_mm[1]", "200000", "expected N/mm (was it written in N/m?)"]),
    ("inertia-in-kg-mm2",
     _set("bodies.engine.inertia_kg_m2", [[5163000, 301000, -368000], [301000, 3458000, 222000],
                                          [-368000, 222000, 4431000]]),
     # independent computation: sqrt(largest eigenvalue 5.337e6 kg·m² / 122.922 kg) = 208 m
     ["bodies.engine.inertia_kg_m2", "radius of gyration 208 m is implausible",
      "expected kg·m² (was it written in kg·mm²?)"]),
    ("missing-key", lambda d: d["bodies"]["engine"].pop("cg_mm"),
     ["bodies.engine.cg_mm", "required key is missing"]),
]


def _write(tmp_path: Path, data: dict, name="bad_problem.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run_cli(path, tmp_path, capsys):
    code = main(["modes", str(path), "--out", str(tmp_path / "results")])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize(("mutate", "pieces"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_from_dict_names_key_value_and_expectation(base, mutate, pieces):
    data = copy.deepcopy(base)
    mutate(data)
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(data, "my_problem.yaml")
    text = str(exc.value)
    assert text.startswith("my_problem.yaml: ")
    for piece in pieces:
        assert piece in text


@pytest.mark.parametrize(("mutate", "pieces"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_load_problem_and_cli_report_the_file(base, tmp_path, capsys, mutate, pieces):
    data = copy.deepcopy(base)
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        load_problem(path)
    assert str(exc.value).startswith(f"{path}: ")
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert code == 2
    assert out == ""
    assert err.startswith(f"error: {path}: ")
    assert "Traceback" not in err
    for piece in pieces:
        assert piece in err
    assert not (tmp_path / "results").exists()  # nothing written for an invalid file


def test_one_error_per_defect(base):
    # a rate written in N/m in two places gives two messages, one per key path
    data = copy.deepcopy(base)
    data["elements"]["mount_1"]["rates_n_per_mm"] = [191000, 200000, 155000]
    with pytest.raises(ProblemErrors) as exc:
        from_dict(data, "p.yaml")
    paths = [e.path for e in exc.value.errors]
    assert paths == [f"elements.mount_1.rates_n_per_mm[{i}]" for i in range(3)]


def test_valid_base_loads(base):
    # the mutations above act on a valid file: without them it loads
    problem = from_dict(copy.deepcopy(base), "nvhteam_6dof.yaml")
    assert problem.system.n == 6


YAML_CASES = [
    ("duplicate-key",
     "name: dup\nbodies:\n  engine:\n    mass_kg: 100\n    mass_kg: 120\n",
     ["line 5, column 5", "'mass_kg: 120'", "is not valid YAML",
      "duplicate key 'mass_kg' (first at line 4)"]),
    ("invalid-yaml", "bodies:\n  engine: [1, 2\nelements: {}\n",
     ["line 3, column 9", "'elements: {}'", "is not valid YAML: expected ',' or ']'"]),
    ("not-a-mapping", "- just\n- a list\n", ["(top level)", "expected a mapping of keys"]),
]


@pytest.mark.parametrize(("text", "pieces"), [c[1:] for c in YAML_CASES],
                         ids=[c[0] for c in YAML_CASES])
def test_yaml_defects(tmp_path, capsys, text, pieces):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(ProblemError) as exc:
        load_problem(path)
    assert str(exc.value).startswith(f"{path}: ")
    for piece in pieces:
        assert piece in str(exc.value)
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert (code, out) == (2, "")
    assert "Traceback" not in err
    for piece in pieces:
        assert piece in err


# engineering notation (YAML 1.2 floats) that PyYAML's YAML 1.1 resolver leaves as strings;
# the expected values are the decimal readings of the notation
SCIENTIFIC = [("1e2", 100.0), ("1.2e2", 120.0), ("1e-2", 0.01), ("-3E+4", -30000.0),
              (".5e1", 5.0), ("1.2e+2", 120.0), ("-.5", -0.5)]


@pytest.mark.parametrize(("text", "value"), SCIENTIFIC, ids=[c[0] for c in SCIENTIFIC])
def test_scientific_notation_is_a_number(tmp_path, text, value):
    path = tmp_path / "sci.yaml"
    path.write_text(f"x: {text}\nquoted: '{text}'\n")
    data = read_yaml(path)
    assert data["x"] == value and type(data["x"]) is float
    assert data["quoted"] == text  # a quoted scalar stays what was written


@pytest.mark.parametrize("text", ["e2", "1e", "1e2x", "1.2.3", "0x1e"])
def test_not_quite_numbers_are_unchanged(tmp_path, text):
    # the widened float resolver leaves everything else as PyYAML reads it
    path = tmp_path / "not_sci.yaml"
    path.write_text(f"x: {text}\n")
    assert read_yaml(path)["x"] == yaml.safe_load(f"x: {text}")["x"]


def test_other_implicit_types_are_unchanged(tmp_path):
    text = "a: 12\nb: 0x1A\nc: 1:30\nd: .inf\ne: true\nf: ~\ng: 2001-12-14\nh: 1.5\n"
    path = tmp_path / "types.yaml"
    path.write_text(text)
    assert read_yaml(path) == yaml.safe_load(text)


def test_mass_in_scientific_notation_loads(base, tmp_path, capsys):
    data = copy.deepcopy(base)
    path = tmp_path / "sci_mass.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False).replace(
        f"mass_kg: {data['bodies']['engine']['mass_kg']}", "mass_kg: 1.2e2"))
    assert load_problem(path).spec.bodies["engine"].mass_kg == 120.0
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert code == 0 and err == ""
    bad = tmp_path / "typo_mass.yaml"
    bad.write_text(path.read_text().replace("mass_kg: 1.2e2", "mass_kg: 1.2e"))
    code, out, err = _run_cli(bad, tmp_path, capsys)
    assert code == 2 and "bodies.engine.mass_kg" in err and "got str '1.2e'" in err


def test_missing_file(tmp_path, capsys):
    path = tmp_path / "no_such_problem.yaml"
    with pytest.raises(ProblemError, match="cannot be read \\(No such file or directory\\)"):
        load_problem(path)
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert (code, out) == (2, "")
    assert err.startswith(f"error: {path}: ")
    assert "cannot be read" in err and "Traceback" not in err


def _collinear(d):
    # every mount on the vertical line through the engine CG: nothing holds rotation about z
    x, y, z = d["bodies"]["engine"]["cg_mm"]
    d["elements"] = {
        "lower": {"body": "engine", "point_mm": [x, y, z - 100.0], "rates_n_per_mm": [80, 80, 100]},
        "upper": {"body": "engine", "point_mm": [x, y, z + 200.0], "rates_n_per_mm": [80, 80, 100]},
    }


def test_dof_held_by_no_spring_is_named(base, tmp_path, capsys):
    data = copy.deepcopy(base)
    _collinear(data)
    problem = from_dict(data, "collinear.yaml")  # a valid file ...
    with pytest.raises(UnrestrainedDofError) as exc:  # ... whose model cannot be solved
        solve_modes(problem.system)
    assert exc.value.dofs == ["engine.rz"]
    path = _write(tmp_path, data, "collinear.yaml")
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert (code, out) == (2, "")
    assert err.startswith(f"error: {path}: DOF engine.rz is held by no spring")
    assert "declare the body `free: true`" in err and "Traceback" not in err


def test_free_body_is_accepted(base, tmp_path, capsys):
    data = copy.deepcopy(base)
    _collinear(data)
    data["bodies"]["engine"]["free"] = True
    path = _write(tmp_path, data, "collinear_free.yaml")
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert code == 0 and err == ""
    modes = solve_modes(load_problem(path).system)
    assert modes.frequencies_hz[0] == 0.0 and modes.dominant_dofs[0] == "engine.rz"
