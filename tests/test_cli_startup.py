"""What each command imports and when it prints: `--help` without numpy, `modes --no-plots`
without matplotlib or scipy.optimize, the modes table before the plots, BLAS pinned to one
thread. Timings are in tests/bench/bench_cli.py; these tests check the mechanisms only."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from mountopt.cli import main

PAPER = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof.yaml"


def _run(tmp_path, code: str, **env) -> dict:
    """Run `code` (which calls mountopt.cli.main) in a fresh interpreter; return its JSON line:
    the modules it imported and its BLAS threads."""
    script = (
        "import json, sys\n"
        "from mountopt.cli import main\n"
        "try:\n"
        f"    {code}\n"
        "except SystemExit:\n"
        "    pass\n"
        "info = {'modules': sorted(m for m in sys.modules if '.' not in m or "
        "m.startswith('scipy.'))}\n"
        "if 'numpy' in sys.modules:\n"
        "    from threadpoolctl import threadpool_info\n"
        "    info['blas'] = [p['num_threads'] for p in threadpool_info() "
        "if p['user_api'] == 'blas']\n"
        "sys.__stdout__.write('\\nINFO ' + json.dumps(info) + '\\n')\n"
    )
    clean = {k: v for k, v in os.environ.items()
             if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, env={**clean, **env})
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("INFO "))
    return json.loads(line.removeprefix("INFO "))


def test_help_imports_no_numerical_library(tmp_path):
    info = _run(tmp_path, "main(['--help'])")
    assert not {"numpy", "scipy", "pydantic", "yaml", "matplotlib"} & set(info["modules"])


def test_modes_without_plots_imports_neither_matplotlib_nor_scipy_optimize(tmp_path):
    # the paper case has a design section: its check (mode identity) runs too
    info = _run(tmp_path, f"main(['modes', {str(PAPER)!r}, '--json', '--no-plots', "
                          f"'--out', {str(tmp_path)!r}])")
    assert "numpy" in info["modules"] and "scipy.linalg" in info["modules"]
    assert "matplotlib" not in info["modules"] and "scipy.optimize" not in info["modules"]
    assert sorted(p.name for p in (tmp_path / "paper_16dof").iterdir()) == [
        "mode_shapes.csv", "modes.csv", "modes.json"]


def test_blas_is_pinned_to_one_thread_unless_the_user_sets_it(tmp_path):
    run = f"main(['modes', {str(PAPER)!r}, '--json', '--no-plots', '--out', {str(tmp_path)!r}])"
    assert set(_run(tmp_path, run)["blas"]) == {1}
    if (os.cpu_count() or 1) >= 2:
        assert set(_run(tmp_path, run, OPENBLAS_NUM_THREADS="2")["blas"]) == {2}


def test_modes_prints_its_table_before_drawing(tmp_path, capsys, monkeypatch):
    from mountopt import report

    printed_before = {}
    real = report.plot_kef_heatmap

    def heatmap(*args, **kwargs):
        printed_before["out"] = capsys.readouterr().out
        return real(*args, **kwargs)

    monkeypatch.setattr(report, "plot_kef_heatmap", heatmap)
    assert main(["modes", str(PAPER), "--out", str(tmp_path)]) == 0
    assert "engine roll" in printed_before["out"] and "KEF in percent" in printed_before["out"]
    assert (tmp_path / "paper_16dof" / "kef_heatmap.png").is_file()
    assert capsys.readouterr().out.startswith("wrote ")


def test_no_plots_removes_an_older_runs_plots(tmp_path, capsys):
    folder = tmp_path / "paper_16dof"
    assert main(["modes", str(PAPER), "--shapes", "--out", str(tmp_path)]) == 0
    assert (folder / "mode_map.png").is_file()
    assert len(list((folder / "mode_shapes").glob("mode_*.png"))) == 6  # the engine's modes
    assert main(["modes", str(PAPER), "--no-plots", "--out", str(tmp_path)]) == 0
    # the mode-shape figures go with the other plots (the empty folder stays)
    assert sorted(p.name for p in folder.iterdir()) == ["mode_shapes", "mode_shapes.csv",
                                                       "modes.csv", "modes.json"]
    assert not list((folder / "mode_shapes").iterdir())
    assert capsys.readouterr().out.rstrip().endswith(
        f"wrote {folder}/modes.json, modes.csv, mode_shapes.csv")


@pytest.mark.parametrize("seed", range(3))
def test_the_assignment_matches_scipy(seed):
    # independent computation: scipy's linear_sum_assignment on the negated weights, on
    # random (ties included) rectangular matrices both ways round
    from mountopt.optim.design import max_weight_assignment

    rng = np.random.default_rng(seed)
    for k in range(300):
        n, m = rng.integers(1, 9, 2)
        w = rng.random((n, m)) * 100
        if k % 3 == 0:
            w = np.round(w / 25) * 25
        r, c = linear_sum_assignment(-w)
        r2, c2 = max_weight_assignment(w)
        assert w[r2, c2].sum() == pytest.approx(w[r, c].sum(), abs=1e-9)
        assert len(set(r2)) == len(r2) == min(n, m) == len(set(c2))
        assert r2 == sorted(r2)
        if k % 3:  # no ties: the optimum is unique
            assert (list(r), list(c)) == (r2, c2)


def test_mode_shape_figures_only_with_shapes_and_the_output_says_so(tmp_path, capsys):
    folder = tmp_path / "paper_16dof"
    assert main(["modes", str(PAPER), "--shapes", "--out", str(tmp_path)]) == 0
    assert "mode_shapes/ (6 figures)" in capsys.readouterr().out
    assert main(["modes", str(PAPER), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    # an older run's figures go (none left beside the new tables), and the output says how
    # to draw them
    assert not list((folder / "mode_shapes").iterdir())
    assert (folder / "kef_heatmap.png").is_file() and (folder / "mode_map.png").is_file()
    assert out.rstrip().endswith("mode-shape figures (mode_shapes/mode_NN.png): add --shapes")


def test_shapes_and_no_plots_together_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["modes", str(PAPER), "--shapes", "--no-plots", "--out", str(tmp_path)])
    assert exit_.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert not (tmp_path / "paper_16dof").exists()
