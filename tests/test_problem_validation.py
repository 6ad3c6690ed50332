"""Invalid problem files: each defect gives one clear message (file, key path, value, what was
expected), from `model.problem` and from the CLI (exit code 2, stderr, no traceback)."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml
from mountopt.model.modal import UnrestrainedDofError, solve_modes
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, load_problem, read_yaml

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
     ["bodies.engine.mass", "'mass'",
      "unknown key; did you mean 'mass_kg'? allowed keys: mass_kg, cg_mm, inertia_kg_m2"]),
    ("unknown-top-level-key", _set("element", {}),
     ["element", "unknown key; did you mean 'elements'? allowed keys: name, description, "
      "bodies, elements"]),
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
     ["line 3, column 9", "'elements: {}'", "is not valid YAML: ", "expected ',' or ']'"]),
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
    text = "a: 12\nb: 0x1A\nd: .inf\ne: true\nf: ~\ng: 2001-12-14\nh: 1.5\n"
    path = tmp_path / "types.yaml"
    path.write_text(text)
    assert read_yaml(path) == yaml.safe_load(text)


# YAML 1.2 core schema (yaml.org/spec/1.2.2, 10.3.2): decimal with leading zeros is decimal,
# octal needs 0o; base 60 and digit separators are not numbers. PyYAML's YAML 1.1 reading in
# the comment.
YAML_12 = [("010", 10), ("-007", -7), ("0o17", 15), ("12:30", "12:30"),  # 1.1: 8, -7, -, 750
           ("1_000", "1_000"), ("0b101", "0b101")]  # 1.1: 1000, 5


@pytest.mark.parametrize(("text", "value"), YAML_12, ids=[c[0] for c in YAML_12])
def test_numbers_follow_yaml_1_2(tmp_path, text, value):
    path = tmp_path / "y12.yaml"
    path.write_text(f"x: {text}\n")
    assert read_yaml(path)["x"] == value


def test_a_base_60_scalar_is_refused_naming_the_key(base, tmp_path, capsys):
    data = copy.deepcopy(base)
    data["excitation"] = {"idle_rpm": 1000, "order": 2}
    path = tmp_path / "sexagesimal.yaml"
    text = yaml.safe_dump(data, sort_keys=False)
    assert "idle_rpm: 1000" in text
    path.write_text(text.replace("idle_rpm: 1000", "idle_rpm: 12:30"))
    code, out, err = _run_cli(path, tmp_path, capsys)
    assert (code, out) == (2, "")
    assert f"{path}: excitation.idle_rpm: '12:30': expected a number" in err
    assert "base 60" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_merge_keys_are_supported(tmp_path):
    # YAML merge key (yaml.org/type/merge.html): the mapping's own keys override merged ones
    path = tmp_path / "merge.yaml"
    path.write_text("a: &m1 {x: 1, y: 2}\nb:\n  <<: *m1\n  y: 3\n")
    assert read_yaml(path) == {"a": {"x": 1, "y": 2}, "b": {"x": 1, "y": 3}}
    path.write_text("b:\n  <<: {x: 1}\n  y: 3\n  y: 4\n")
    with pytest.raises(ProblemError, match="duplicate key 'y'"):
        read_yaml(path)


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


# ------------------------------------------------------------------------------ unknown keys


def _model_paths(schema: dict):
    """(key path, data path, model schema) of every model a problem file can hold, found by
    walking the emitted JSON schema (not the pydantic types model.problem walks): a data path
    is a list of keys and list indices, a mapping's entry named 'x'."""
    defs = schema["$defs"]

    def models_in(node):
        """(steps, model name) of the models a value of schema `node` holds at its top."""
        if "$ref" in node:
            return [((), node["$ref"].rsplit("/", 1)[1])]
        out = []
        for branch in node.get("anyOf", []) + node.get("oneOf", []):
            out += models_in(branch)
        if node.get("type") == "array" and isinstance(node.get("items"), dict):
            out += [((0, *st), m) for st, m in models_in(node["items"])]
        if node.get("type") == "object" and isinstance(node.get("additionalProperties"), dict):
            out += [(("x", *st), m) for st, m in models_in(node["additionalProperties"])]
        return out

    todo, seen = [((), schema)], set()
    while todo:
        steps, model = todo.pop()
        yield steps, model
        for key, prop in model["properties"].items():
            for st, name in models_in(prop):
                path = (*steps, key, *st)
                if (name, len(path)) not in seen:
                    seen.add((name, len(path)))
                    todo.append((path, defs[name]))


def _nest(steps: tuple, leaf: dict):
    """The smallest data holding `leaf` at `steps` (keys and list indices 0)."""
    node = leaf
    for step in reversed(steps):
        node = [node] if step == 0 else {step: node}
    return node


def _all_errors(data) -> list[ProblemError]:
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(data, "p.yaml")
    return exc.value.errors if isinstance(exc.value, ProblemErrors) else [exc.value]


def test_an_unknown_key_at_any_depth_lists_the_allowed_keys():
    """Optional sections (excitation, dsr, design.constraints.isolation, ...), list items and
    mapping entries included: every model of the schema, a misspelt first key in it."""
    from mountopt.cmd_schema import problem_schema

    checked = []
    for steps, model in _model_paths(problem_schema()):
        allowed = list(model["properties"])
        typo = allowed[0] + "x"  # one letter too many: difflib's nearest is the key itself
        path = ".".join(str(s) for s in (*steps, typo)).replace(".0.", "[0].")
        errs = [e for e in _all_errors(_nest(steps, {typo: 1})) if e.path == path]
        assert len(errs) == 1, (path, [str(e) for e in _all_errors(_nest(steps, {typo: 1}))])
        assert errs[0].expected == (f"unknown key; did you mean {allowed[0]!r}? allowed keys: "
                                    f"{', '.join(allowed)}"), path
        checked.append(model["title"])
    # every model of the schema was reached (the walk itself is not empty or partial)
    assert set(checked) == {"ProblemSpec", *problem_schema()["$defs"]}


@pytest.mark.parametrize(("section", "key", "message"), [
    # the reviewer's examples: each inside an optional section
    ("excitation", "idle", "did you mean 'idle_rpm'? allowed keys: body, idle_rpm, order, "
     "engine, harmonics, sweep_rpm, sweep_points, conditions"),
    ("dsr", "point", "did you mean 'point_mm'? allowed keys: body, point_mm, direction"),
    ("load_cases", "static", "did you mean 'static_ratio'? allowed keys: body, static_ratio, "
     "cases, limits"),
    ("design", "objectve", "did you mean 'objective'? allowed keys: variables, links, "
     "shared, variants_objective, variant_weights, positions, angles, constraints, objective, "
     "solver, robust, catalogue"),
    ("design.constraints.isolation", "ration",
     "did you mean 'ratio'? allowed keys: body, ratio, margin_hz"),
    ("excitation.engine", "cylinder", "did you mean 'cylinders'? allowed keys: cylinders, "
     "reciprocating_mass_kg, crank_radius_mm, conrod_length_mm, cylinder_spacing_mm, "
     "mean_torque_n_m, torque_fluctuation_n_m, cylinder_axis"),
    # the unit dropped: the one key that begins with it
    ("design.variables.0", "lower", "did you mean 'lower_n_per_mm'? allowed keys: element, "
     "axis, lower_n_per_mm, upper_n_per_mm, start_n_per_mm"),
    # nothing close: the allowed keys alone
    ("dsr", "seat", "allowed keys: body, point_mm, direction"),
])
def test_unknown_key_in_a_shipped_problem_names_the_closest_key(tmp_path, capsys, problems_dir,
                                                                 section, key, message):
    data = read_yaml(problems_dir / "paper_16dof.yaml")
    node = data
    for part in section.split("."):
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    node[key] = 1
    path = _write(tmp_path, data)
    code, out, err = _run_cli(path, tmp_path, capsys)
    where = section.replace(".0", "[0]") + "." + key
    assert (code, out) == (2, "")
    assert f"error: {path}: {where}: {key!r}: unknown key; {message}\n" in err, err


def test_unknown_objective_term_names_the_closest_term(base):
    data = copy.deepcopy(base)
    data["design"] = {"variables": [{"element": "mount_1", "axis": "w", "lower_n_per_mm": 50,
                                     "upper_n_per_mm": 300}], "objective": {"dsr_idl": 1.0}}
    (err,) = _all_errors(data)
    assert str(err) == ("p.yaml: design.objective: {dsr_idl}: expected objective terms from "
                        "dsr_idle, dsr_band, mount_force_peak, mount_force_sum, "
                        "deflection_total, deflection_max, rate_deviation, decoupling; got "
                        "unknown term 'dsr_idl' (did you mean 'dsr_idle'?)")


# ---------------------------------------------------------------------------- JSON schema

# the keywords of JSON Schema draft 2020-12 (core, applicator, validation, annotation) that a
# schema of this kind may use; pydantic's own "gt"/"ge" (emitted when a limit sat outside a
# BeforeValidator) are not among them, and JSON-Schema tools ignore unknown keywords
KEYWORDS = {
    "$schema", "$id", "$ref", "$defs", "$comment", "anyOf", "allOf", "oneOf", "not", "items",
    "prefixItems", "properties", "additionalProperties", "propertyNames", "patternProperties",
    "type", "enum", "const", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum",
    "minItems", "maxItems", "uniqueItems", "required", "minLength", "maxLength", "pattern",
    "minProperties", "maxProperties", "multipleOf", "title", "description", "default",
    "examples", "format", "deprecated", "readOnly", "writeOnly",
}
SCHEMA_MAPS = ("properties", "$defs", "patternProperties")  # name → subschema
SCHEMA_LISTS = ("prefixItems", "anyOf", "allOf", "oneOf")
SCHEMA_ONE = ("items", "additionalProperties", "propertyNames", "not")
TYPES = {"null", "boolean", "object", "array", "number", "integer", "string"}
LIMITS = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "minItems", "maxItems")
# a key's unit suffix → what its description must name
UNITS = {"_kg_m2": "kg·m²", "_n_s_per_mm": "N·s/mm", "_n_per_mm": "N/mm", "_mm_s2": "mm/s²",
         "_n_mm": "N·mm", "_n_m": "N·m", "_mm": "mm", "_kg": "kg", "_deg": "degrees",
         "_hz": "Hz", "_rpm": "rpm", "_g": " g", "_n": "(N)", "_percent": "%"}


def _schema_nodes(node, where="#"):
    """Every subschema of `node` with its JSON pointer (data such as defaults not entered)."""
    yield where, node
    for key in SCHEMA_MAPS:
        for name, sub in node.get(key, {}).items():
            yield from _schema_nodes(sub, f"{where}/{key}/{name}")
    for key in SCHEMA_LISTS:
        for i, sub in enumerate(node.get(key, [])):
            yield from _schema_nodes(sub, f"{where}/{key}/{i}")
    for key in SCHEMA_ONE:
        if isinstance(node.get(key), dict):
            yield from _schema_nodes(node[key], f"{where}/{key}")


def test_schema_uses_standard_keywords_only():
    """A structural check of the emitted schema as draft 2020-12 (the `jsonschema` package is
    not a dependency): known keywords, valid types, numeric limits, resolvable $refs."""
    from mountopt.cmd_schema import JSON_SCHEMA_DIALECT, problem_schema

    schema = problem_schema()
    assert schema["$schema"] == JSON_SCHEMA_DIALECT
    nodes = list(_schema_nodes(schema))
    # the walk went through every model
    assert {w.split("/")[2] for w, _ in nodes if w.startswith("#/$defs/")} == set(
        schema["$defs"])
    for where, node in nodes:
        assert set(node) <= KEYWORDS, (where, set(node) - KEYWORDS)
        types = node.get("type", "null")
        assert set(types if isinstance(types, list) else [types]) <= TYPES, where
        for key in LIMITS:
            if key in node:
                assert isinstance(node[key], (int, float)) and not isinstance(node[key], bool)
        if "$ref" in node:
            assert node["$ref"].removeprefix("#/$defs/") in schema["$defs"], where
        assert set(node.get("required", ())) <= set(node.get("properties", {})), where


def test_schema_states_the_limits_validation_enforces():
    from mountopt.cmd_schema import problem_schema

    defs = problem_schema()["$defs"]

    def prop(model, key):
        return defs[model]["properties"][key]

    assert prop("BodySpec", "mass_kg")["exclusiveMinimum"] == 0
    assert [p["exclusiveMinimum"] for p in prop("ElementSpec", "rates_n_per_mm")["prefixItems"]
            ] == [0, 0, 0]
    assert [p["minimum"] for p in prop("ElementSpec", "damping_n_s_per_mm")["prefixItems"]
            ] == [0, 0, 0]
    eff = prop("LoadCaseSpec", "efficiency")
    assert (eff["exclusiveMinimum"], eff["maximum"]) == (0, 1)
    assert prop("IsolationSpec", "ratio")["exclusiveMinimum"] == 1
    points = prop("ExcitationSpec", "sweep_points")
    assert (points["type"], points["minimum"], points["maximum"]) == ("integer", 2, 100_000)
    assert prop("SolverSpec", "verify_tol")["maximum"] == 0.01
    workers = prop("SolverSpec", "workers")["anyOf"][0]
    assert (workers["type"], workers["minimum"]) == ("integer", 1)
    objective = prop("DesignSpec", "objective")
    weight, band = objective["additionalProperties"]["oneOf"]  # a weight, or {weight, rpm}
    assert weight["minimum"] == 0 and band["$ref"].endswith("/DsrBandSpec")
    assert defs["DsrBandSpec"]["properties"]["weight"]["minimum"] == 0
    assert {"dsr_idle", "dsr_band"} <= set(objective["propertyNames"]["enum"])


def test_every_schema_key_has_a_description_with_its_unit():
    from mountopt.cmd_schema import problem_schema

    schema = problem_schema()
    models = {"ProblemSpec": schema, **schema["$defs"]}
    count = 0
    for model, node in models.items():
        for key, prop in node["properties"].items():
            text = prop.get("description", "")
            assert len(text) > 8, f"{model}.{key}"
            suffix = next((s for s in UNITS if key.endswith(s)), None)
            if suffix:
                assert UNITS[suffix] in text, (f"{model}.{key}", text)
            count += 1
    assert count >= 117  # every key (117 when this test was written)


def test_angles_description_is_the_rotation_the_model_uses():
    """The schema's statement A = Rz(ψ)·Ry(θ)·Rx(φ) for angles_deg [φ, θ, ψ], built here from
    the elementary rotations, is model.system.rotation_matrix."""
    import numpy as np
    from mountopt.model.system import rotation_matrix

    from mountopt.cmd_schema import problem_schema

    text = problem_schema()["$defs"]["ElementSpec"]["properties"]["angles_deg"]["description"]
    assert "[φ, θ, ψ] (degrees)" in text and "A = Rz(ψ)·Ry(θ)·Rx(φ)" in text

    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    phi, theta, psi = np.radians([20.0, -35.0, 70.0])
    np.testing.assert_allclose(rotation_matrix((phi, theta, psi)),
                               rz(psi) @ ry(theta) @ rx(phi), atol=1e-15)
    # [0, 0, 90]: u along y (the first column), as the README's example mount says
    np.testing.assert_allclose(rotation_matrix(np.radians([0, 0, 90]))[:, 0], [0, 1, 0],
                               atol=1e-15)
