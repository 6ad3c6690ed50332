"""Frequency-separation margins (design.constraints.isolation.margin_hz and the report's
per-mode margins).

References (closed forms): the isolation band of an excitation f = order × rpm / 60 with ratio
r is (f/r, f·r); margin_hz Δ widens it to (f/r − Δ, f·r + Δ), so every mode's distance to the
nearer edge shrinks by exactly Δ. A mode's margin in percent is its distance over that edge.
"""

import copy
import json
import math
from pathlib import Path

import pytest
import yaml
from mountopt.model.problem import from_dict, read_yaml
from mountopt.optim.constraints import Band, declared_constraints
from mountopt.optim.design import design_problem
from mountopt.optim.verify import verify

from mountopt.cli import main
from mountopt.report import separation_margins

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
R = math.sqrt(2.0)


def nvhcalc(margin_hz: float) -> dict:
    """nvhcalc_6dof (800 rpm, 2nd order: 26.67 Hz), its nine rates free in 20–400 N/mm, the
    √2 isolation band with margin_hz, least rate deviation."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhcalc_6dof.yaml"))
    d.pop("load_cases", None)
    d["design"] = {
        "variables": [{"element": e, "axis": a, "lower_n_per_mm": 20, "upper_n_per_mm": 400}
                      for e in ("LH", "RH", "RR") for a in "uvw"],
        "constraints": {"isolation": {"ratio": R, "margin_hz": margin_hz}},
        "objective": {"rate_deviation": 1.0},
        "solver": {"workers": 1},
    }
    return d


def test_margin_widens_the_band_by_delta_on_each_side():
    f = 2 * 800 / 60  # 26.667 Hz
    for delta in (0.0, 0.3):
        dp = design_problem(from_dict(nvhcalc(delta)))
        band = next(c for c in declared_constraints(dp) if isinstance(c, Band))
        assert band.lo_hz == pytest.approx(f / R - delta, rel=1e-12)
        assert band.hi_hz == pytest.approx(f * R + delta, rel=1e-12)
    plain = verify(design_problem(from_dict(nvhcalc(0.0))), design_problem(
        from_dict(nvhcalc(0.0))).start)
    dp = design_problem(from_dict(nvhcalc(0.3)))
    wide = verify(dp, dp.start)
    a = [c.margin for c in plain.checks if c.name.startswith("isolation")]
    b = [c.margin for c in wide.checks if c.name.startswith("isolation")]
    assert a and b == pytest.approx([m - 0.3 for m in a], abs=1e-12)


def test_separation_margins_closed_form():
    modes = [{"number": 1, "name": "engine fore-aft", "frequency_hz": 8.0,
              "body_energy": {"engine": 90.0, "chassis": 10.0}},
             {"number": 2, "name": "chassis bounce", "frequency_hz": 25.0,
              "body_energy": {"engine": 20.0, "chassis": 80.0}},
             {"number": 3, "name": "engine roll", "frequency_hz": 12.0,
              "body_energy": {"engine": 70.0, "chassis": 30.0}},
             {"number": 4, "name": "engine yaw", "frequency_hz": 23.0,
              "body_energy": {"engine": 70.0, "chassis": 30.0}}]
    rows = separation_margins(modes, (10.0, 20.0), "engine")
    assert [r["number"] for r in rows] == [1, 3, 4]  # the chassis mode is not the engine's
    assert [(r["edge_hz"], r["margin_hz"], r["margin_percent"]) for r in rows] == [
        (10.0, 2.0, 20.0), (10.0, -2.0, -20.0), (20.0, 3.0, 15.0)]


def test_solve_reports_margins_and_keeps_delta(tmp_path, capsys):
    path = tmp_path / "iso.yaml"
    path.write_text(yaml.safe_dump(nvhcalc(0.3) | {"name": "iso"}))
    assert main(["solve", str(path), "--json", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["verified"] is True
    f = 2 * 800 / 60
    lo, hi = f / R, f * R
    rows = payload["separation_margins"]
    engine = [m for m in payload["modes_optimum"]
              if max(m["body_energy"], key=m["body_energy"].get) == "engine"]
    assert [r["number"] for r in rows] == [m["number"] for m in engine] and len(rows) == 6
    for r, m in zip(rows, engine, strict=True):
        fm = m["frequency_hz"]
        edge = lo if fm < 0.5 * (lo + hi) else hi
        assert r["margin_hz"] == pytest.approx(max(lo - fm, fm - hi), rel=1e-12)
        assert r["margin_percent"] == pytest.approx(100 * r["margin_hz"] / edge, rel=1e-12)
        assert r["margin_hz"] >= 0.3 * (1 - 1e-3)  # margin_hz kept, within verify_tol
    md = (tmp_path / "iso" / "solve" / "report.md").read_text()
    assert "## Frequency separation from the isolation band" in md
    assert "margin_hz 0.3" in md
