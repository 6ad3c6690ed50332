"""design.yaml keeps the user's file: only the design's values change, every other line
(comments, order, anchors, layout, unicode) is the user's own, and a header says what changed.
"""

from pathlib import Path

import numpy as np
import yaml
from mountopt.model import units
from mountopt.model.problem import from_dict, load_problem, read_yaml
from mountopt.optim.design import design_problem

from mountopt.design import Design
from mountopt.design_file import design_file

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DESIGN_KEYS = ("rates_n_per_mm:", "point_mm:", "name:", "start_n_per_mm")


def _design_data(dp, k, geometry=None) -> dict:
    """The problem's data with design k (N/m) filled in, as solve writes design.yaml."""
    design = Design.of(dp, k, geometry)
    return dp.problem.with_design(design, name=f"{dp.problem.name}_design").raw


def _written(tmp_path, name, scale=1.1, geometry=None):
    dp = design_problem(load_problem(PROBLEMS / name))
    data = _design_data(dp, dp.start * scale, geometry)
    text = design_file(dp.problem, data, "# test header\n")
    path = tmp_path / "design.yaml"
    path.write_text(text, encoding="utf-8")
    return dp, data, text, path


def test_only_design_lines_change_and_the_header_lists_them(tmp_path):
    dp, data, text, path = _written(tmp_path, "paper_16dof.yaml")
    original = (PROBLEMS / "paper_16dof.yaml").read_text(encoding="utf-8").splitlines()
    lines = text.splitlines()
    header = [ln for ln in lines[:len(lines) - len(original)]]
    body = lines[len(header):]
    assert len(body) == len(original)  # no line added, none removed, none re-wrapped
    changed = [(a, b) for a, b in zip(original, body, strict=True) if a != b]
    assert changed
    for a, b in changed:  # a design value replaced, or a variable's start added at its end
        assert any(k in a for k in DESIGN_KEYS) or (
            b.startswith(a[:-1]) and b[len(a) - 1:].startswith(", start_n_per_mm: "))
        assert a.split(":")[0] == b.split(":")[0]  # the same key, in place
    # the comment after a vector, the anchors and the unicode in comments are the user's
    assert "    rates_n_per_mm: [39.6, 33, 28.6]   # u along the rod" in body
    assert "&not_torque" in text and "*not_torque" in text and "√" in text
    assert "\\u" not in text
    assert header[0] == "# test header" and header[1].startswith("# Changed from")
    assert any("engine_mount_RH.rates_n_per_mm: [178, 26, 80] -> [195.8, 28.6, 88]" in h
               for h in header)
    # the values read back are the design's
    back = read_yaml(path)
    assert back == yaml.safe_load(yaml.safe_dump(data))
    assert back["elements"]["engine_mount_RH"]["rates_n_per_mm"] == [195.8, 28.6, 88]


def test_positions_are_written_in_place(tmp_path):
    """Dataset A's file declares mount positions as variables (problems/nvhteam_6dof.yaml)."""
    dp0 = design_problem(load_problem(PROBLEMS / "nvhteam_6dof.yaml"))
    gv = dp0.geometry[0]
    element = gv.name.split(".")[0]
    moved = np.asarray(gv.start) + units.mm(np.array([5.0, -2.5, 1.0]))
    dp, data, text, path = _written(tmp_path, "nvhteam_6dof.yaml", 1.0, {gv.name: moved})
    back = read_yaml(path)
    np.testing.assert_allclose(back["elements"][element]["point_mm"],
                               units.to_mm(moved), atol=1e-6)
    line = next(ln for ln in text.splitlines()
                if ln.strip().startswith("point_mm:") and
                f"{round(float(units.to_mm(moved[0])), 6)}" in ln)
    assert line.rstrip().endswith("]")  # still one line
    assert f"elements.{element}.point_mm" in text.split("\n\n")[0]


def test_a_problem_without_a_file_is_written_with_vectors_on_one_line(tmp_path):
    raw = read_yaml(PROBLEMS / "nvhcalc_6dof.yaml")
    raw["design"] = {"variables": [{"element": next(iter(raw["elements"])), "axis": "w",
                                    "lower_n_per_mm": 10, "upper_n_per_mm": 2000}],
                     "objective": {"rate_deviation": 1.0}}
    dp = design_problem(from_dict(raw))
    data = _design_data(dp, dp.start * 1.2)
    text = design_file(dp.problem, data, "# header\n")
    assert yaml.safe_load(text) == yaml.safe_load(yaml.safe_dump(data))
    assert any(ln.strip().startswith("rates_n_per_mm: [") for ln in text.splitlines())
    assert any(ln.strip().startswith("inertia_kg_m2: [[") for ln in text.splitlines())


def test_check_reads_back_a_design_whatever_precision_the_users_file_has(tmp_path):
    # issue 23: a point written with 12 significant digits was rounded to 6 decimals in
    # design.yaml, and check then refused solve's own design (the point "differs")
    from mountopt.design import design_from_file

    text = (PROBLEMS / "paper_16dof.yaml").read_text(encoding="utf-8").replace(
        "point_mm: [0, 650, 485]", "point_mm: [0.123456789012, 650.123456789012, 485.0000001]")
    problem_path = tmp_path / "long.yaml"
    problem_path.write_text(text, encoding="utf-8")
    dp = design_problem(load_problem(problem_path))
    k = dp.start * np.linspace(0.7, 1.3, len(dp.start))  # every rate changed
    written = tmp_path / "design.yaml"
    Design.of(dp, k).write(written, dp.problem)
    assert "650.123456789012" in written.read_text(encoding="utf-8")  # as the user wrote it
    k_back, _ = design_from_file(dp, written)  # refused before (ProblemError)
    # the rates come back to the 6 decimals (N/mm) design.yaml writes
    assert np.allclose(units.to_n_per_mm(k_back), np.round(units.to_n_per_mm(k), 6),
                       rtol=0, atol=1e-9)
