"""The figures a design review reads (issue 26, item 5; docs/figures.md): the baseline and the
limits each one draws, checked on its matplotlib artists (no pixels), and every label legible at
the size a report or README shows the PNG (report.smallest_text_px ≥ report.MIN_TEXT_PX at
report.REVIEW_WIDTH_PX). The commands run as a user runs them, on the shipped paper case."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model import units
from mountopt.model.problem import load_problem

from mountopt import report
from mountopt.cli import main

PAPER = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof.yaml"


@pytest.fixture
def figures(monkeypatch):
    """{file name: (figure, dpi)} of every figure the command saves (saved as usual)."""
    saved = {}
    real = report.save_figure

    def keep(fig, path, dpi):
        saved[Path(path).name] = (fig, dpi)
        real(fig, path, dpi)

    monkeypatch.setattr(report, "save_figure", keep)
    return saved


def _legible(saved: dict) -> None:
    small = {name: report.smallest_text_px(fig, dpi) for name, (fig, dpi) in saved.items()}
    assert all(px >= report.MIN_TEXT_PX for px in small.values()), small


def _band(problem) -> tuple[float, float]:
    # closed form: the √2 band around order × idle rpm / 60 (the paper case declares √2)
    f = problem.spec.excitation.order * problem.spec.excitation.idle_rpm / 60.0
    return f / math.sqrt(2.0), f * math.sqrt(2.0)


def _spans(ax) -> list[tuple[float, float]]:
    """(lo, hi) in data units of the axhspan/axvspan rectangles of `ax` (as polygons or
    rectangles, depending on the matplotlib version), along y for horizontal spans."""
    out = []
    for p in ax.patches:
        xy = np.asarray(p.get_path().vertices)
        xy = p.get_patch_transform().transform(xy) if hasattr(p, "get_patch_transform") else xy
        out.append((xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()))
    return out


def _below_axes(fig, ax) -> bool:
    """The axes' legend lies entirely below its plotting area (it hides no data)."""
    fig.canvas.draw()
    return ax.get_legend().get_window_extent().y1 <= ax.get_window_extent().y0


def test_modes_figures_mark_the_band_and_stay_legible(tmp_path, figures, capsys):
    assert main(["modes", str(PAPER), "--json", "--out", str(tmp_path)]) == 0
    rep = json.loads(capsys.readouterr().out)
    problem = load_problem(PAPER)
    lo, hi = _band(problem)
    # the modes the isolation constraint rejects: engine modes strictly inside the band
    inside = [m["number"] for m in rep["modes"] if lo < m["frequency_hz"] < hi
              and max(m["body_energy"], key=m["body_energy"].get) == "engine"]
    assert inside == [11, 12]  # README: engine roll 10.44 Hz and yaw 13.02 Hz
    fig, _ = figures["kef_heatmap.png"]
    ax = fig.axes[0]
    red = [k + 1 for k, t in enumerate(ax.get_xticklabels()) if t.get_color() == "tab:red"]
    assert red == inside
    boxes = [p for p in ax.patches if p.get_edgecolor()[:3] != (0, 0, 0) and not p.get_fill()]
    assert sorted(b.get_x() + 0.5 + 1 for b in boxes) == inside
    fig, _ = figures["mode_map.png"]
    ax = fig.axes[0]
    (band,) = [(y0, y1) for *_, y0, y1 in _spans(ax)]
    assert band == pytest.approx((lo, hi), rel=1e-9)
    f_exc = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_color() == "tab:red"]
    assert f_exc == pytest.approx([math.sqrt(lo * hi)], rel=1e-12)
    assert _below_axes(fig, ax)
    _legible(figures)


def test_the_mode_shape_figure_is_legible_at_the_readme_size():
    from mountopt.analysis import modes
    from mountopt.mode_figure import ModeShapeFigure

    problem = load_problem(PAPER)
    rep = modes(problem).to_dict()
    figure = ModeShapeFigure(problem.system, "engine", rep.get("axes"), problem.name)
    try:
        figure.title.set_text(figure._title(rep["modes"][10], np.ones(6), 1.0))
        assert report.smallest_text_px(figure.fig, figure.DPI) >= report.MIN_TEXT_PX
    finally:
        figure.close()


def test_respond_figures_draw_idle_band_and_limits(tmp_path, figures):
    assert main(["respond", str(PAPER), "--out", str(tmp_path)]) == 0
    problem = load_problem(PAPER)
    lo, hi = _band(problem)
    idle = problem.spec.excitation.idle_rpm
    fig, _ = figures["campbell.png"]
    ax = fig.axes[0]
    assert [(y0, y1) for *_, y0, y1 in _spans(ax)] == [pytest.approx((lo, hi), rel=1e-9)]
    idle_lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("idle")]
    assert [ln.get_xdata()[0] for ln in idle_lines] == [idle]
    # each order a line f = order · rpm / 60 through the origin
    for order in (1.0, 1.5, 2.0):
        line = next(ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and np.allclose(
            ln.get_ydata(), units.rpm_to_hz(np.asarray(ln.get_xdata(), float), order)))
        assert line.get_color() == "black"
    assert _below_axes(fig, ax)
    # the load cases: a limit bar per declared (case, mount, axis) limit, at its value
    data = json.loads((tmp_path / "paper_16dof" / "response.json").read_text())
    limits = data["limits"]
    fig, _ = figures["load_cases.png"]
    from matplotlib.colors import to_rgba

    red = to_rgba("tab:red")
    drawn = sorted((a.get_title(), float(seg[0][1])) for a in fig.axes for c in a.collections
                   if tuple(c.get_colors()[0]) == red for seg in c.get_segments())
    assert drawn == sorted((r["element"], r["limit_mm"]) for r in limits)
    _legible(figures)


def test_the_sweep_draws_the_baseline_and_where_the_deflection_limits_hold(tmp_path, figures):
    main(["sweep", str(PAPER), "--out", str(tmp_path)])  # exit 1: no scale meets everything
    data = json.loads((tmp_path / "paper_16dof" / "sweep" / "sweep.json").read_text())
    fig, _ = figures["sweep.png"]
    modes_ax, nvh_ax = fig.axes[0], fig.axes[1]
    for ax in (modes_ax, nvh_ax):
        assert [ln.get_xdata()[0] for ln in ax.get_lines()
                if ln.get_label() == "baseline (×1)"] == [1.0]
    # every deflection limit holds from the scale at which the last one starts holding (the
    # sweep's own transitions; none stops holding again on the paper case)
    events = [t for t in data["transitions"] if t["constraint"].startswith("deflection ")]
    assert {t["event"] for t in events} == {"starts holding"}
    first = min(s for s in data["scales"] if s >= max(t["between"][1] for t in events) - 1e-12)
    (span,) = [(x0, x1) for x0, x1, *_ in _spans(nvh_ax)]
    assert span == pytest.approx((first, max(data["scales"])), rel=1e-12)
    assert "no scale" in fig._suptitle.get_text()
    _legible(figures)


def test_runs_of_a_mask():
    from mountopt.cmd_sweep import runs

    s = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert runs(s, [True, True, False, True, True]) == [(1.0, 2.0), (4.0, 5.0)]
    assert runs(s, [False, False, True, False, False]) == [(3.0, 3.0)]
    assert runs(s, [False] * 5) == []


def test_the_mode_map_of_dynamic_rates_says_self_consistent_and_its_title_fits(tmp_path,
                                                                             figures):
    """With frequency-dependent rates the map shows the self-consistent frequencies and says
    so; the longer title wraps inside the figure (it ran off its right edge)."""
    dynamic = PAPER.with_name("paper_16dof_dynamic.yaml")
    for path, phrase in ((dynamic, "self-consistent natural frequencies"),
                         (PAPER, "the natural frequencies")):
        assert main(["modes", str(path), "--out", str(tmp_path)]) == 0
        fig, _ = figures["mode_map.png"]
        title = fig.axes[0].title
        assert phrase in title.get_text().replace("\n", " ")
        assert ("self-consistent" in title.get_text()) is (path == dynamic)
        fig.canvas.draw()
        box = title.get_window_extent()
        assert 0 <= box.x0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height
