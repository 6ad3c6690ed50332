"""Issue 26's table of hostile or mistaken inputs, each with the clean answer it must get:
exit 2 naming the key (command line), a warning naming the key, a TypeError / ValueError naming
the argument (Python API), or a 422 naming the field at submit (HTTP), never a traceback, a
silent misreading or a run that goes on for hours."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml
from fastapi.testclient import TestClient
from mountopt.model.problem import ProblemError, read_yaml

import mountopt
from mountopt.cli import EXIT_INPUT, main
from mountopt.service.app import Settings, create_app

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
PAPER = PROBLEMS / "paper_16dof.yaml"
NVH = PROBLEMS / "nvhteam_6dof.yaml"  # dataset A: no dsr point, rate_deviation objective
ROBUST = PROBLEMS / "paper_16dof_robust.yaml"


def _text(path: Path, old: str, new: str) -> str:
    text = path.read_text(encoding="utf-8")
    assert old in text, old
    return text.replace(old, new, 1)


def _nvh(mutate) -> str:
    data = copy.deepcopy(read_yaml(NVH))
    mutate(data)
    return yaml.safe_dump(data, sort_keys=False)


def _no_dsr_dsr_objective(d):
    d.pop("dsr", None)
    d["design"]["objective"] = {"dsr_idle": 1.0}


def _deflection_objective_without_load_cases(d):
    d.pop("load_cases")
    d["design"]["objective"] = {"deflection_max": 1.0}


def _cg_in_metres(d):
    d["bodies"]["engine"]["cg_mm"] = [v / 1000 for v in d["bodies"]["engine"]["cg_mm"]]


# ------------------------------------------------------------------------- command line
# (id, problem text, argv after the file, what stderr must hold); every one exits 2
CLI_ERRORS = [
    ("yaml11-robust-yes", _text(ROBUST, "robust: true", "robust: yes"), ["check"],
     ["design.robust", "'yes'", "true or false", "YAML 1.2"]),
    ("yaml11-robust-on", _text(ROBUST, "robust: true", "robust: on"), ["check"],
     ["design.robust", "'on'", "true or false"]),
    ("yaml11-deflection-limits-no",
     _nvh(lambda d: d["design"].setdefault("constraints", {}).update(deflection_limits="no")),
     ["check"], ["design.constraints.deflection_limits", "'no'", "true or false"]),
    ("bool-in-free", _nvh(lambda d: d["bodies"]["engine"].update(free=1)), ["modes"],
     ["bodies.engine.free", "true or false, got int 1"]),
    ("name-is-a-bool", _nvh(lambda d: d.update(name=False)), ["modes"], ["name", "False"]),
    ("rates-in-n-per-m",
     _nvh(lambda d: d["elements"]["mount_1"].update(rates_n_per_mm=[91000, 200000, 155000])),
     ["modes"], ["elements.mount_1.rates_n_per_mm[0]", "N/m"]),
    ("dsr-objective-without-dsr", _nvh(_no_dsr_dsr_objective), ["solve"],
     ["design.objective.dsr_idle", "needs a `dsr:` section"]),
    ("deflection-objective-without-load-cases",
     _nvh(_deflection_objective_without_load_cases), ["solve"],
     ["design.objective.deflection_max", "`load_cases:`"]),
    ("pareto-points-runaway", NVH.read_text(), ["pareto", "--points", "100000"],
     ["--points", "100000", "expected 2 to 200 points"]),
    ("pareto-points-one", NVH.read_text(), ["pareto", "--points", "1"], ["--points", "1"]),
    ("sweep-steps-runaway", NVH.read_text(), ["sweep", "--steps", "1000000"],
     ["--steps", "1000000", "at most 10000"]),
    ("solve-starts-runaway", NVH.read_text(), ["solve", "--starts", "100000"],
     ["--starts", "100000", "from 1 to 256"]),
    ("compare-de-maxiter-runaway", NVH.read_text(), ["compare", "--de-maxiter", "1000000000"],
     ["--de-maxiter", "from 1 to 10000"]),
    ("compare-de-popsize-runaway", NVH.read_text(), ["compare", "--de-popsize", "100000"],
     ["--de-popsize", "from 1 to 200"]),
    ("robust-samples-runaway", ROBUST.read_text(), ["robust", "--samples", "100000000"],
     ["--samples", "100000000", "from 1 to 1e+06"]),
    ("solve-print-level", NVH.read_text(), ["solve", "--print-level", "99"],
     ["--print-level", "99", "less than or equal to 12"]),
]


@pytest.mark.parametrize("text, argv, words", [c[1:] for c in CLI_ERRORS],
                         ids=[c[0] for c in CLI_ERRORS])
def test_the_command_line_answers_exit_2_naming_the_key(tmp_path, capsys, text, argv, words):
    path = tmp_path / "problem.yaml"
    path.write_text(text, encoding="utf-8")
    code = main([argv[0], str(path), *argv[1:], "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT, err
    assert err.startswith("error: ") and "Traceback" not in err
    for word in words:
        assert word in err, (word, err)
    assert not (tmp_path / "out").exists()  # refused before any work


def test_submit_options_with_an_unclosed_quote(capsys):
    # refused before the server is contacted (port 9: nothing listens there)
    code = main(["submit", str(NVH), "--server", "http://127.0.0.1:9", "--command", "solve",
                 "--options", "--max-iter '200"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT
    assert "--options" in err and "No closing quotation" in err and "Traceback" not in err


def test_yaml_12_reads_no_as_text_where_text_is_expected():
    # YAML 1.1 reads `name: no` as False (then refused as "not a string"); 1.2 reads the text
    problem = mountopt.load(_nvh(lambda d: d.update(name="PLACEHOLDER")).replace(
        "name: PLACEHOLDER", "name: no"))
    assert problem.name == "no"
    # true / false stay booleans
    assert mountopt.load(ROBUST.read_text()).spec.design.robust is True


# ---------------------------------------------------------------------------- warnings
WARNINGS = [
    ("cg-in-metres", _nvh(_cg_in_metres), "bodies.engine.cg_mm", "not metres"),
    ("mass-in-grams", _nvh(lambda d: d["bodies"]["engine"].update(mass_kg=122922)),
     "bodies.engine.mass_kg", "grams"),
    ("static-ratio-percent", _nvh(lambda d: d["load_cases"].update(static_ratio=70)),
     "load_cases.static_ratio", "not a percentage"),
]


@pytest.mark.parametrize("text, key, words", [c[1:] for c in WARNINGS],
                         ids=[c[0] for c in WARNINGS])
def test_a_unit_slip_gets_a_warning_naming_the_key(tmp_path, capsys, text, key, words):
    path = tmp_path / "slip.yaml"
    path.write_text(text, encoding="utf-8")
    assert main(["modes", str(path), "--no-plots", "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert any(key in line and words in line and line.startswith("warning: ")
               for line in err.splitlines()), err


# ------------------------------------------------------------------------------ Python API
@pytest.fixture(scope="module")
def nvh():
    return mountopt.load(NVH)


@pytest.fixture(scope="module")
def robust_case():
    return mountopt.load(ROBUST)


# (id, call on (nvh, robust_case), exception type, words its message must hold)
API_ERRORS = [
    ("sweep-steps-float", lambda p, r: mountopt.sweep(p, steps=2.5), TypeError,
     ["steps=2.5", "whole number"]),
    ("sweep-steps-str", lambda p, r: mountopt.sweep(p, steps="50"), TypeError, ["steps='50'"]),
    ("sweep-lo-str", lambda p, r: mountopt.sweep(p, lo="a"), TypeError, ["lo='a'"]),
    ("sweep-rates-unknown", lambda p, r: mountopt.sweep(p, rates=["nope.u"], steps=2),
     ProblemError, [": rates: 'nope.u'", "mount_1.u"]),
    ("sweep-rates-int", lambda p, r: mountopt.sweep(p, rates=3), TypeError, ["rates=3"]),
    ("sweep-steps-runaway", lambda p, r: mountopt.sweep(p, steps=10**5), ProblemError,
     ["steps", "at most 10000"]),
    ("robust-samples-float", lambda p, r: mountopt.robust(r, samples=10.5), TypeError,
     ["samples=10.5"]),
    ("robust-samples-bool", lambda p, r: mountopt.robust(r, samples=True), TypeError,
     ["samples=True"]),
    ("robust-samples-runaway", lambda p, r: mountopt.robust(r, samples=10**8), ProblemError,
     ["samples", "from 1 to 1e+06"]),
    ("robust-seed-float", lambda p, r: mountopt.robust(r, samples=10, seed=1.5), TypeError,
     ["seed=1.5"]),
    ("pareto-points-float", lambda p, r: mountopt.pareto(p, points=2.5), TypeError,
     ["points=2.5"]),
    ("pareto-points-runaway", lambda p, r: mountopt.pareto(p, points=100000), ProblemError,
     ["points", "2 to 200"]),
    ("solve-starts-float", lambda p, r: mountopt.solve(p, starts=2.5), TypeError,
     ["starts=2.5"]),
    ("solve-starts-runaway", lambda p, r: mountopt.solve(p, starts=10**6), ProblemError,
     ["starts", "from 1 to 256"]),
    ("solve-relaxation-str", lambda p, r: mountopt.solve(p, relaxation="no"), TypeError,
     ["relaxation='no'"]),
    ("solve-max-iter-float", lambda p, r: mountopt.solve(p, max_iter=2.5), ProblemError,
     ["max_iter", "whole number"]),
    ("solve-print-level", lambda p, r: mountopt.solve(p, print_level=99), ProblemError,
     ["print_level", "12"]),
    ("compare-de-maxiter-float", lambda p, r: mountopt.compare(p, de_maxiter=2.5), TypeError,
     ["de_maxiter=2.5"]),
    ("compare-de-popsize-runaway", lambda p, r: mountopt.compare(p, de_popsize=10**6),
     ProblemError, ["de_popsize", "from 1 to 200"]),
    ("with-design-negative-rate", lambda p, r: p.with_design({"mount_1.u": -5}), ProblemError,
     ["design.rates.mount_1.u", "-5", "> 0"]),
    ("with-design-nan-rate", lambda p, r: p.with_design({"mount_1.u": float("nan")}),
     ProblemError, ["design.rates.mount_1.u", "nan"]),
    ("with-design-str-rate", lambda p, r: p.with_design({"mount_1.u": "91"}), TypeError,
     ["mount_1.u", "'91'", "a number"]),
    ("with-design-unknown-rate", lambda p, r: p.with_design({"nope.u": 5}), ProblemError,
     ["design.rates", "'nope.u'"]),
    ("with-design-list", lambda p, r: p.with_design([1, 2]), TypeError,
     ["design is a list", "mountopt.Design"]),
    ("design-str-rate", lambda p, r: mountopt.Design(rates={"mount_1.u": "x"}), TypeError,
     ["rates['mount_1.u']", "'x'"]),
    ("design-short-position", lambda p, r: mountopt.Design(positions={"mount_1": [1, 2]}),
     TypeError, ["positions['mount_1']", "three numbers"]),
    ("check-design-int", lambda p, r: mountopt.check(p, design=123), TypeError, ["design"]),
    ("check-solver-int", lambda p, r: mountopt.check(p, solver=3), TypeError, ["solver=3"]),
    ("check-solver-unknown", lambda p, r: mountopt.check(p, solver="nope"), ValueError,
     ["solver", "'NOPE'", "CLARABEL"]),
    ("load-int", lambda p, r: mountopt.load(123), TypeError, ["mountopt.load", "int"]),
    ("respond-method", lambda p, r: mountopt.respond(p, method="fast"), ValueError,
     ["method", "auto, modal or direct"]),
    ("yaml11-boolean-dict", lambda p, r: mountopt.load(
        {**read_yaml(ROBUST), "design": {**read_yaml(ROBUST)["design"], "robust": "yes"}}),
     ProblemError, ["design.robust", "'yes'"]),
]


@pytest.mark.parametrize("call, kind, words", [c[1:] for c in API_ERRORS],
                         ids=[c[0] for c in API_ERRORS])
def test_the_api_raises_naming_the_argument(nvh, robust_case, call, kind, words):
    with pytest.raises(kind) as info:
        call(nvh, robust_case)
    message = str(info.value)
    for word in words:
        assert word in message, (word, message)
    if kind is TypeError:
        assert not isinstance(info.value, ProblemError)


def test_a_mapping_of_rates_is_a_design():
    # the plain mapping that with_design refuses when wrong is accepted when right
    p = mountopt.load(NVH)
    q = p.with_design({"mount_1.u": 120.0})
    assert q.spec.elements["mount_1"].rates_n_per_mm[0] == 120.0
    assert q.spec.elements["mount_1"].rates_n_per_mm[1:] == p.spec.elements["mount_1"] \
        .rates_n_per_mm[1:]


# ------------------------------------------------------------------------------------ HTTP
@pytest.fixture
def http(tmp_path):
    # a loopback Host: the service refuses any other (issue 27's Host check)
    with TestClient(create_app(Settings(data=tmp_path / "data")),
                    base_url="http://127.0.0.1") as client:
        yield client


# (id, command, options, the field) — each refused at submit, not when the job runs
HTTP_ERRORS = [
    ("print-level", "solve", {"print-level": 99}, "print-level"),
    ("max-iter", "solve", ["--max-iter", "-1"], "max-iter"),
    ("tol", "solve", {"tol": 0}, "tol"),
    ("starts", "solve", {"starts": 100000}, "starts"),
    ("points", "pareto", {"points": 100000}, "points"),
    ("steps", "sweep", {"steps": 1000000}, "steps"),
    ("from-to", "sweep", {"from": 3, "to": 1}, "from/to/steps"),
    ("de-maxiter", "compare", {"de-maxiter": 10**9}, "de-maxiter"),
    ("seed", "compare", {"seed": -1}, "seed"),
]


@pytest.mark.parametrize("command, options, field", [c[1:] for c in HTTP_ERRORS],
                         ids=[c[0] for c in HTTP_ERRORS])
def test_http_refuses_each_option_at_submit(http, command, options, field):
    r = http.post("/v1/jobs", json={"problem": PAPER.read_text(), "command": command,
                                    "options": options})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["detail"].startswith(f"options: {field}: ")
    assert body["errors"][0]["path"] == f"options.{field}"
    assert http.get("/v1/jobs").json()["jobs"] == []  # nothing was queued


def test_http_refuses_a_yaml_11_boolean_naming_the_key(http):
    r = http.post("/v1/jobs", json={"problem": _text(ROBUST, "robust: true", "robust: yes"),
                                    "command": "check"})
    assert r.status_code == 422 and "design.robust" in r.json()["detail"], r.text


def test_http_accepts_the_same_options_in_range(http):
    r = http.post("/v1/jobs", json={"problem": PAPER.read_text(), "command": "solve",
                                    "options": {"print-level": 5, "starts": 2}})
    assert r.status_code == 202, r.text
