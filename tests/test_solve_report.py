"""solve's report opens with the answer (issue 26): status, objective before/after, the rates
with their change from the baseline, each constraint's margin, the worst DSR over the rpm
sweep and the warnings; the solver's own details (cases, iterations, multistart) come last,
under a heading of their own."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.problem import from_dict
from mountopt.model.response import sweep

from mountopt.cli import main


def test_the_report_opens_with_the_answer(tmp_path, capsys, small_problem, monkeypatch):
    from mountopt import report

    saved, real = {}, report.save_figure
    monkeypatch.setattr(report, "save_figure", lambda fig, path, dpi: (
        saved.__setitem__(Path(path).name, (fig, dpi)), real(fig, path, dpi)))
    data = small_problem()
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code = main(["solve", str(path), "--starts", "2", "--json", "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["status"] == "optimal" and payload["verified"]
    md = (tmp_path / "small" / "solve" / "report.md").read_text()
    headings = [ln for ln in md.splitlines() if ln.startswith("#")]
    assert headings[:6] == ["# small: mount-rate optimisation", "## The answer",
                            "### Rates: baseline → optimum", "### Objective terms",
                            "### Constraints (numpy verification): value, limit and margin of "
                            "each", "## Modes before → after"]
    assert headings[-1] == "## Solver details"
    answer, details = md.split("## Modes before → after")[0], md.split("## Solver details")[1]
    assert "IPOPT:" in details and "IPOPT:" not in answer and "multistart" not in answer
    # the rates' change from the baseline: the file declares 100 N/mm for both
    for name, value in payload["variables"].items():
        row = next(ln for ln in answer.splitlines() if ln.startswith(f"| {name} |"))
        assert row.split(" | ")[1] == "100"
        assert row.split(" | ")[3] == f"{value - 100:+.1f} %"
    # objective before / after, every constraint with its margin, the warnings
    assert f"{payload['objective_start']:.6g} → {payload['objective']:.6g}" in answer
    n = len(payload["constraints"])
    assert f"- constraints: {n} of {n} met; tightest: " in answer
    table = answer.split("### Constraints")[1].split("\n\n")[1].splitlines()[2:]
    assert len(table) == n  # every constraint, each with value, limit, margin and ok
    assert all(len(row.split(" | ")) == 5 and row.endswith("| yes |") for row in table)
    assert "- input warnings (values that look like a unit slip): none" in answer
    # the worst DSR over the declared sweep, from the model at the baseline and at the optimum
    problem = from_dict(data, str(path))
    base = sweep(problem)["dsr_acceleration_mm_s2"]
    tuned = problem.with_design(payload["variables"])
    best = sweep(tuned)["dsr_acceleration_mm_s2"]
    worst_line = next(ln for ln in answer.splitlines() if "worst DSR acceleration" in ln)
    assert f"baseline {np.max(base):.4g} mm/s²" in worst_line  # the start is the baseline
    assert f"optimum {np.max(best):.4g} mm/s²" in worst_line
    # the DSR plot: the baseline and the design, each marked at idle with its value there
    # (the model evaluated at idle itself), over the isolation band's speeds
    fig, dpi = saved["dsr_vs_rpm.png"]
    ax = fig.axes[0]
    idle = data["excitation"]["idle_rpm"]
    marks = {ln.get_color(): ln.get_ydata()[0] for ln in ax.get_lines()
             if ln.get_marker() == "o"}
    at_idle = [sweep(p, rpm=[idle])["dsr_acceleration_mm_s2"][0] for p in (problem, tuned)]
    # (the design as result.json writes it, so to its printed digits)
    assert [marks["tab:gray"], marks["tab:blue"]] == pytest.approx(at_idle, rel=1e-7)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[-2:] == [f"baseline: {at_idle[0]:.3g} mm/s² at idle",
                           f"optimum: {at_idle[1]:.3g} mm/s² at idle"]
    assert labels[0].startswith("isolation band (order 1)")
    assert report.smallest_text_px(fig, dpi) >= report.MIN_TEXT_PX
    fig, dpi = saved["mode_map.png"]
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()][-2:] == [
        "baseline modes", "optimum modes"]
    assert report.smallest_text_px(fig, dpi) >= report.MIN_TEXT_PX


def test_the_dsr_plot_of_a_band_objective_marks_each_band_worst(tmp_path, capsys,
                                                                small_problem, monkeypatch):
    """With a `dsr_band` objective the plot's legend and marks give what the objective holds:
    each curve's band-worst and its speed, checked against the model on a 0.25-rpm grid over
    the band (an independent sampling: the solver's is 1 rpm, then refined)."""
    from mountopt import report

    saved, real = {}, report.save_figure
    monkeypatch.setattr(report, "save_figure", lambda fig, path, dpi: (
        saved.__setitem__(Path(path).name, (fig, dpi)), real(fig, path, dpi)))
    data = small_problem()
    data["design"]["objective"] = {"dsr_band": {"weight": 1.0, "rpm": [800, 900]}}
    path = tmp_path / "band.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    code = main(["solve", str(path), "--starts", "2", "--json", "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["verified"]
    problem = from_dict(data, str(path))
    grid = np.arange(800.0, 900.0 + 1e-9, 0.25)
    expected = {}
    for colour, p in (("tab:gray", problem),
                      ("tab:blue", problem.with_design(payload["variables"]))):
        dsr = sweep(p, rpm=grid)["dsr_acceleration_mm_s2"]
        expected[colour] = (grid[np.argmax(dsr)], np.max(dsr))
    fig, _ = saved["dsr_vs_rpm.png"]
    ax = fig.axes[0]
    marks = {ln.get_color(): (ln.get_xdata()[0], ln.get_ydata()[0]) for ln in ax.get_lines()
             if ln.get_marker() == "o"}
    for colour, (rpm, value) in expected.items():
        assert marks[colour][0] == pytest.approx(rpm, abs=0.25)
        # the refined maximum is at least the grid's, and the grid brackets it closely
        assert value <= marks[colour][1] * (1 + 1e-9)
        assert marks[colour][1] == pytest.approx(value, rel=1e-3)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[-2:] == [
        f"baseline: band-worst {marks['tab:gray'][1]:.3g} mm/s² at {marks['tab:gray'][0]:.0f} rpm",
        f"optimum: band-worst {marks['tab:blue'][1]:.3g} mm/s² at {marks['tab:blue'][0]:.0f} rpm"]
