"""design.catalogue: the parts file validated at load, branch-and-bound equal to enumeration
(done here, independently, on the file level with the numpy model), the budget, the API, and
solve → design.yaml → check --design on the command line."""

from __future__ import annotations

import copy
import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import ProblemError, from_dict, load_problem
from mountopt.optim.design import design_problem
from mountopt.optim.verify import verify

import mountopt

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "problems" / "catalogue_4mount.yaml"
HEADER = "part_id,u_n_per_mm,v_n_per_mm,w_n_per_mm,static_ratio,loss_factor,cost"
# five parts of problems/catalogue_parts.csv (EM-119, EM-109 are the example's optimum,
# EM-101/112 lie near the baseline of mount_1/mount_3 but, as the enumeration shows, miss
# the windows in some combinations)
TINY_IDS = ("EM-101", "EM-109", "EM-112", "EM-115", "EM-119")


def _csv_rows() -> list[dict]:
    import csv

    with open(ROOT / "problems" / "catalogue_parts.csv", newline="") as f:
        return list(csv.DictReader(f))


def _tiny_data(budget=None, cost_weight=0.002, costs=None) -> dict:
    """The example with three mounts picking from five parts (mount_4 keeps its rates);
    costs: part id → cost instead of the file's."""
    data = yaml.safe_load(EXAMPLE.read_text())
    data["name"] = "catalogue_tiny"
    rows = [r for r in _csv_rows() if r["part_id"] in TINY_IDS]
    parts = [{k: (v if k == "part_id" else float(v)) for k, v in r.items()} for r in rows]
    for p in parts:
        p["cost"] = (costs or {}).get(p["part_id"], p["cost"])
    data["design"]["catalogue"] = {"parts": parts, "cost_weight": cost_weight}
    if budget is not None:
        data["design"]["catalogue"]["budget"] = budget
    data["design"]["variables"] = [v for v in data["design"]["variables"]
                                   if v["element"] != "mount_4"]
    return data


def _enumerate(data: dict) -> list[tuple[float, bool, float, tuple]]:
    """Every leaf, evaluated as its own problem file: each chosen part's rates, static ratio
    and loss factor written into the element, the catalogue removed, and the design checked
    with the numpy verification at its declared rates. (rate deviation, verified, cost, ids):
    the deviation, mean ((k − k_file) / k_file)² over the nine variables, computed here."""
    parts = data["design"]["catalogue"]["parts"]
    elements = sorted({v["element"] for v in data["design"]["variables"]})
    base = {e: np.array(data["elements"][e]["rates_n_per_mm"], float) for e in elements}
    out = []
    for combo in itertools.product(parts, repeat=len(elements)):
        leaf = copy.deepcopy(data)
        del leaf["design"]["catalogue"]
        dev = []
        for e, p in zip(elements, combo, strict=True):
            rates = [p["u_n_per_mm"], p["v_n_per_mm"], p["w_n_per_mm"]]
            leaf["elements"][e].update(rates_n_per_mm=rates, static_ratio=p["static_ratio"],
                                       loss_factor=p["loss_factor"])
            dev += list(((np.array(rates) - base[e]) / base[e]) ** 2)
        cost = sum(p["cost"] for p in combo)
        dp = design_problem(from_dict(leaf, "leaf.yaml"))
        ok = verify(dp, dp.baseline).satisfied
        out.append((float(np.mean(dev)), ok, cost,
                    tuple(p["part_id"] for p in combo)))
    return out


CW = 0.002  # the example's cost weight


@pytest.fixture(scope="module")
def leaves():
    """Objective (rate deviation + CW × cost), verified, cost, ids of every leaf."""
    return [(dev + CW * cost, ok, cost, ids) for dev, ok, cost, ids in _enumerate(_tiny_data())]


@pytest.mark.parametrize("relaxation_depth", [None, 0, 2])
def test_branch_and_bound_equals_enumeration(leaves, relaxation_depth):
    """Whatever bounds are used (the convex relaxation at no node, the root, or every node
    with up to two parts fixed), the optimum is the enumeration's."""
    data = _tiny_data()
    data["design"]["catalogue"]["relaxation_depth"] = relaxation_depth
    problem = from_dict(data, "tiny.yaml")
    result = mountopt.solve(problem)
    best = min((o, ids) for o, ok, _, ids in leaves if ok)
    assert result.status == mountopt.Status.OPTIMAL and result.verified and result.gap == 0
    assert result.objective == pytest.approx(best[0], rel=1e-12)
    assert result.leaves_total == len(leaves) == 125
    # the search had something to prune: a better leaf than the optimum exists and fails
    assert any(o < best[0] and not ok for o, ok, _, _ in leaves)
    assert result.nodes_explored < 125
    chosen = [result.parts[e] for e in ("mount_1", "mount_2", "mount_3")]
    assert next(o for o, ok, _, ids in leaves if list(ids) == chosen) == \
        pytest.approx(result.objective, rel=1e-12)


def test_unreachable_window_is_proven_infeasible_by_the_relaxation_or_the_screen():
    """engine.z in [40, 45] Hz: no leaf meets it (the enumeration here); the root's convex
    relaxation certifies it, and without the relaxation the screen rules out every child."""
    data = _tiny_data()
    data["design"]["constraints"]["windows"][0] = {"mode": "engine.z", "lo_hz": 40.0,
                                                   "hi_hz": 45.0}
    assert not any(ok for _, ok, _, _ in _enumerate(data))
    result = mountopt.solve(from_dict(data, "tiny.yaml"))
    assert result.status == mountopt.Status.INFEASIBLE and result.nodes_explored == 0
    assert result.pruned["convex (certified infeasible)"] == 1
    data["design"]["catalogue"]["relaxation_depth"] = None
    result = mountopt.solve(from_dict(data, "tiny.yaml"))
    assert result.status == mountopt.Status.INFEASIBLE and result.leaves_evaluated == 0
    assert result.pruned["screen (infeasible)"] == 5


def test_node_limit_reports_limit_not_optimal():
    from mountopt.optim.catalogue_search import search

    problem = from_dict(_tiny_data(), "tiny.yaml")
    result = search(design_problem(problem), problem.catalogue, max_nodes=3)
    assert result.status == mountopt.Status.LIMIT and result.nodes_explored == 3
    assert result.parts == {} and "node limit" in result.message


def test_budget_is_honoured():
    """EM-109 made expensive: the least-deviation feasible choice then costs more than the
    budget, and another feasible choice (from the enumeration) is the optimum within it."""
    costs = {"EM-109": 30.0}
    leaves = _enumerate(_tiny_data(cost_weight=0.0, costs=costs))
    unbudgeted = min((o, c) for o, ok, c, _ in leaves if ok)
    budget = 60.0
    assert unbudgeted[1] > budget  # the budget binds
    best = min((o, c) for o, ok, c, _ in leaves if ok and c <= budget)
    data = _tiny_data(budget=budget, cost_weight=0.0, costs=costs)
    result = mountopt.solve(from_dict(data, "tiny.yaml"))
    assert result.status == mountopt.Status.OPTIMAL
    assert result.cost <= budget and result.cost == pytest.approx(best[1])
    assert result.objective == pytest.approx(best[0], rel=1e-12)
    nothing = mountopt.solve(from_dict(_tiny_data(budget=1.0), "tiny.yaml"))
    assert nothing.status == mountopt.Status.INFEASIBLE and nothing.parts == {}


def test_api_result_and_check_of_its_design():
    problem = from_dict(_tiny_data(), "tiny.yaml")
    result = mountopt.solve(problem)
    payload = result.to_dict()
    assert payload["status"] == "optimal" and payload["kind"] == "catalogue"
    assert set(payload["parts"]) == {"mount_1", "mount_2", "mount_3"}
    assert all(c["satisfied"] for c in payload["checks"])
    json.dumps(payload)  # plain data
    checked = mountopt.check(problem, mountopt.Design(rates=result.rates))
    assert checked.to_dict()["verdict"] is not None
    assert all(c["satisfied"] for c in checked.to_dict()["constraints"])


def _write(tmp_path, csv_text: str, name: str = "parts.csv") -> Path:
    data = yaml.safe_load(EXAMPLE.read_text())
    data["design"]["catalogue"] = {"file": name}
    (tmp_path / name).write_text(csv_text)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


GOOD_ROW = "A1,91,200,155,0.6667,0.05,10"


@pytest.mark.parametrize("csv_text, where, value, expected", [
    (HEADER.replace(",cost", "") + "\nA1,91,200,155,0.6667,0.05\n", "header (line 1)",
     None, "expected the column(s) cost"),
    (f"{HEADER}\n{GOOD_ROW}\nA2,90,x1,150,0.7,0.05,12\n", "row 2 (line 3), column v_n_per_mm",
     "'x1'", "expected a number"),
    (f"{HEADER}\n{GOOD_ROW}\nA2,90,100,-150,0.7,0.05,12\n",
     "row 2 (line 3), column w_n_per_mm", "'-150'", "expected a rate > 0 N/mm"),
    (f"{HEADER}\n{GOOD_ROW}\n{GOOD_ROW}\n", "row 2 (line 3), column part_id", "'A1'",
     "expected each part id once (also at row 1 (line 2))"),
    (f"{HEADER}\n", "rows", None, "expected at least one part"),
    (HEADER.replace(",", ";") + "\n" + GOOD_ROW.replace(",", ";") + "\n", "header (line 1)",
     None, "separated by ';'"),
])
def test_csv_errors_name_file_row_column_and_value(tmp_path, csv_text, where, value, expected):
    path = _write(tmp_path, csv_text)
    with pytest.raises(ProblemError) as exc:
        load_problem(path)
    msg = str(exc.value)
    assert msg.startswith(f"{tmp_path / 'parts.csv'}: {where}: ")
    if value is not None:
        assert f": {value}: " in msg
    assert expected in msg


def test_missing_file_and_cli_exit_code(tmp_path):
    path = _write(tmp_path, f"{HEADER}\n{GOOD_ROW}\n")
    (tmp_path / "parts.csv").unlink()
    with pytest.raises(ProblemError, match="design.catalogue.file: .*the parts file does not "
                                           "exist"):
        load_problem(path)
    p = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(path), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "parts.csv" in p.stderr and "does not exist" in p.stderr
    assert "Traceback" not in p.stderr


def test_inline_parts_errors_and_element_rules():
    data = _tiny_data()
    data["design"]["catalogue"]["parts"][1]["cost"] = -3
    with pytest.raises(ProblemError, match=r"design.catalogue.parts\[1\], column cost: -3"):
        from_dict(data, "tiny.yaml")
    data = _tiny_data()
    data["design"]["variables"] = [v for v in data["design"]["variables"]
                                   if (v["element"], v["axis"]) != ("mount_2", "v")]
    with pytest.raises(ProblemError, match="design.variables: 'mount_2': .*missing mount_2.v"):
        from_dict(data, "tiny.yaml")
    data = _tiny_data()
    for v in data["design"]["variables"]:
        if v["element"] == "mount_1" and v["axis"] == "u":
            v["upper_n_per_mm"] = 50  # every part's u is 54 or more
    with pytest.raises(ProblemError, match=r"design.variables: 'mount_1': no catalogue part "
                                           r"has all three rates within .*u \[20, 50\]"):
        from_dict(data, "tiny.yaml")
    data = _tiny_data()
    data["design"]["catalogue"]["file"] = "x.csv"
    with pytest.raises(ProblemError, match="exactly one of"):
        from_dict(data, "tiny.yaml")
    data = _tiny_data()
    del data["design"]["catalogue"]["parts"]
    data["design"]["catalogue"]["file"] = "parts.csv"
    with pytest.raises(ProblemError, match="design.catalogue.parts"):
        from_dict(data, "problem.yaml")  # not a file on disk: a relative file cannot be read


def _cli_solve_tiny(tmp_path) -> tuple[Path, Path, dict]:
    """`mountopt solve` of the tiny catalogue problem as a user runs it: (problem, out, JSON)."""
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(_tiny_data(), sort_keys=False))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(path), "--out",
                        str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return path, out, json.loads(p.stdout)


def test_cli_solve_writes_a_design_that_check_accepts(tmp_path):
    path, out, payload = _cli_solve_tiny(tmp_path)
    assert payload["status"] == "optimal" and payload["gap"] == 0
    design = out / "catalogue_tiny" / "solve" / "design.yaml"
    written = load_problem(design)
    for e, pid in payload["parts"].items():
        assert list(written.spec.elements[e].rates_n_per_mm) == \
            payload["part_details"][e]["rates_n_per_mm"], pid
    p = subprocess.run([sys.executable, "-m", "mountopt", "check", str(path), "--design",
                        str(design), "--out", str(out), "--json"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    checked = json.loads(p.stdout)
    assert all(c["satisfied"] for c in checked["constraints"])
    # the same margins as the solve's own verification (the parts' static ratios applied)
    margins = {c["name"]: c["margin"] for c in payload["checks"]}
    assert {c["name"]: c["margin"] for c in checked["constraints"]
            if not c["name"].startswith("bounds ")} == pytest.approx(margins)


def test_the_design_written_from_a_csv_stands_alone(tmp_path):
    """A catalogue given as a CSV file: solve's design.yaml carries the parts inline (the CSV's
    rows, read here with the csv module), so moved to a folder without the CSV it still loads
    and `check --design` accepts it there."""
    import shutil

    data = _tiny_data()
    rows = [{k: str(v) for k, v in p.items()} for p in data["design"]["catalogue"]["parts"]]
    header = list(rows[0])
    (tmp_path / "parts.csv").write_text(
        "\n".join([",".join(header)] + [",".join(r[h] for h in header) for r in rows]) + "\n")
    data["design"]["catalogue"] = {"file": "parts.csv", "cost_weight": 0.002}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(path), "--out",
                        str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    design = moved / "design.yaml"
    shutil.copy(out / "catalogue_tiny" / "solve" / "design.yaml", design)
    cat = yaml.safe_load(design.read_text())["design"]["catalogue"]
    assert "file" not in cat
    assert [{k: str(v) for k, v in r.items()} for r in cat["parts"]] == \
        [{k: str(float(v)) if k != "part_id" else v for k, v in r.items()} for r in rows]
    load_problem(design)
    p = subprocess.run([sys.executable, "-m", "mountopt", "check", str(path), "--design",
                        "design.yaml", "--out", str(out), "--json"], capture_output=True,
                       text=True, timeout=120, cwd=moved)
    assert p.returncode == 0, p.stderr
    assert all(c["satisfied"] for c in json.loads(p.stdout)["constraints"])


def test_a_catalogue_with_dynamic_rates_is_refused(tmp_path):
    """The branch-and-bound's pruning bounds hold for constant rates: a dynamic table is
    refused (exit 2) naming the element, not solved on a wrong bound."""
    data = _tiny_data()
    data["elements"]["mount_1"]["dynamic"] = {"table": [[0, 0.8, 0.05], [50, 1.2, 0.1]]}
    path = tmp_path / "dyn.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    p = subprocess.run([sys.executable, "-m", "mountopt", "solve", str(path), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "elements.mount_1.dynamic" in p.stderr and "design.catalogue" in p.stderr
    assert "Traceback" not in p.stderr


def test_check_names_each_part_and_fails_a_design_that_is_no_part(tmp_path):
    """check of solve's design names each element's part (the ids solve chose); with one rate
    moved off every part (85 N/mm: no row of the catalogue has it) the design meets its
    constraints but is not buyable: design_feasible false, exit 1, the element named."""
    path, out, payload = _cli_solve_tiny(tmp_path)
    chosen = payload["parts"]
    design = out / "catalogue_tiny" / "solve" / "design.yaml"
    checked = mountopt.check(str(path), str(design)).to_dict()
    assert checked["catalogue_parts"] == chosen and checked["design_feasible"]
    data = yaml.safe_load(design.read_text())
    element = sorted(chosen)[0]
    parts = {r["part_id"]: r for r in data["design"]["catalogue"]["parts"]}
    assert all(r["u_n_per_mm"] != 85.0 for r in parts.values())
    data["elements"][element]["rates_n_per_mm"][0] = 85.0
    off = tmp_path / "off.yaml"
    off.write_text(yaml.safe_dump(data, sort_keys=False))
    p = subprocess.run([sys.executable, "-m", "mountopt", "check", str(path), "--design",
                        str(off), "--out", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 1, p.stderr
    assert f"{element} NONE (its rates are no part of the catalogue" in p.stdout
    off_check = mountopt.check(str(path), str(off)).to_dict()
    assert off_check["catalogue_parts"][element] is None and not off_check["design_feasible"]
