"""Tables and the data behind the plots that the reports draw (mountopt/report.py,
cmd_pareto): units, margins within tolerance, 100 columns, worst rows first, limits drawn only
on the load cases they apply to, the Pareto envelope as found."""

from pathlib import Path

import pytest

from mountopt import report
from mountopt.cmd_pareto import distinct_designs, envelope


def test_a_margin_within_tolerance_reads_0_and_carries_units():
    met = {"name": "window engine.x [7.35, 95] Hz", "value": 7.3499992, "limit": 7.35,
           "margin": -7.55e-07, "satisfied": True, "unit": "Hz"}
    short = dict(met, margin=-0.992, satisfied=False, value=8.458, limit=9.45)
    rows = report.constraint_rows([met, short])
    assert rows[0][1:] == ["7.35 Hz", "7.35 Hz", "0* Hz", "ok"]
    assert rows[1][1:] == ["8.458 Hz", "9.45 Hz", "-0.992 Hz", "VIOLATED"]
    note = report.tolerance_note(1e-4)
    assert "0.0001" in note and "0*" in note


def test_terminal_tables_stay_within_100_columns():
    rows = [["mode identity engine.y: start mode 1 (engine lateral) is now mode 1, mostly "
             "engine.x (fore-aft); the engine.y checks use mode 3", "1 MAC", "0.5 MAC",
             "0.5 MAC", "ok"]] * 3
    text = report.format_table(["constraint", "value", "limit", "margin", ""], rows, "lrrrl")
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "mostly" in text and "use mode 3" in text  # wrapped, nothing dropped
    assert len(report.format_table(["a"], [["x" * 150]], "l", width=None)) > 150


def test_long_tables_show_the_worst_rows_first():
    limits = [{"load_case": f"c{i}", "element": "m", "axis": "w", "deflection_mm": 1.0,
               "limit_mm": 10.0, "margin_mm": m, "satisfied": m >= 0}
              for i, m in enumerate([5.0, -1.0, 3.0, 0.5, 8.0])]
    shown, left = report.worst_first(limits, lambda r: r["margin_mm"], 3)
    assert [r["margin_mm"] for r in shown] == [-1.0, 0.5, 3.0] and left == 2
    text = report.limits_table(limits, keep=3)
    assert text.splitlines()[2].split()[0] == "c1"  # the failing row first
    assert len(text.splitlines()) == 2 + 3


def test_limits_are_drawn_only_over_the_cases_they_apply_to(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    drawn = []
    real = Axes.hlines
    monkeypatch.setattr(Axes, "hlines", lambda self, y, x0, x1, **kw: (
        drawn.append((self, y, 0.5 * (x0 + x1))), real(self, y, x0, x1, **kw))[1])
    cases = [{"name": n, "mount_deflection_mm": {"m1": [1.0, 2.0, 3.0], "m2": [1, 1, 1]}}
             for n in ("1g", "bump", "torque")]
    limits = [{"load_case": c, "element": "m1", "axis": "w", "limit_mm": 10.0,
               "deflection_mm": 3.0, "satisfied": True} for c in ("1g", "bump")]
    report.plot_load_cases(tmp_path / "lc.png", cases, limits, "test")
    width = 0.8 / 3
    centres = {c: 2 - 0.4 + width * (k + 0.5) for k, c in enumerate(("1g", "bump", "torque"))}
    assert [(ax.get_title(), y) for ax, y, _ in drawn] == [("m1", 10.0), ("m1", 10.0)]
    assert [x for *_, x in drawn] == pytest.approx([centres["1g"], centres["bump"]])
    assert (tmp_path / "lc.png").stat().st_size > 0


def test_pareto_points_as_found_and_the_step_envelope():
    pts = [{"epsilon_mm": e, "verified": True, "max_deflection_mm": d, "nvh": v}
           for e, d, v in [(2.0, 2.0, 100.0), (3.0, 2.9, 20.0), (4.0, 2.9, 20.0),
                           (5.0, 2.9, 20.0), (6.0, 5.5, 25.0), (7.0, 7.0, 1.0)]]
    pts.append({"epsilon_mm": 8.0, "verified": False, "max_deflection_mm": None, "nvh": None})
    designs = distinct_designs(pts)
    assert [(d["max_deflection_mm"], d["nvh"], d["epsilons"]) for d in designs] == [
        (2.0, 100.0, [2.0]), (2.9, 20.0, [3.0, 4.0, 5.0]), (5.5, 25.0, [6.0]),
        (7.0, 1.0, [7.0])]
    # the envelope steps down only where a better design was found (5.5 mm is dominated)
    assert envelope(designs) == ([2.0, 2.9, 7.0], [100.0, 20.0, 1.0])


def test_report_html_is_self_contained(tmp_path):
    from mountopt.html_report import write_html_report

    (tmp_path / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    md = "# t\n\n- status: **ok**\n\n| a | b |\n|---|---|\n| x | 1.5 mm |\n\n![p](plot.png)\n"
    write_html_report(tmp_path / "report.html", md, "t", {"problem file": "a: 1  # √ <x>"})
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert 'src="data:image/png;base64,' in html and "http" not in html
    assert "<td class=\"num\">1.5 mm</td>" in html and "<strong>ok</strong>" in html
    assert "a: 1  # √ &lt;x&gt;" in html
    assert Path(tmp_path / "report.html").stat().st_size > 0
