"""An engine on a rigid base without a `dsr:` section: the mount_force_* objectives solve, and
the design reproduces its idle mount forces in `respond` (dataset A's engine and mounts,
datasets.md, with tests/test_cli_respond.py's excitation)."""

import json

import numpy as np
import pytest
import yaml
from test_cli_respond import problem_dict

from mountopt.cli import main


def rigid_base_problem() -> dict:
    """test_cli_respond's dataset-A engine without its `dsr:` section and load cases."""
    d = problem_dict(dsr=None, load_cases=None, name="rigid_base")
    d["excitation"]["sweep_points"] = 51
    return d


def test_mount_force_objective_solves_without_dsr(tmp_path, capsys):
    d = rigid_base_problem()  # no `dsr:` section
    d["design"] = {
        "variables": [{"element": m, "axis": a, "lower_n_per_mm": 40, "upper_n_per_mm": 300}
                      for m in ("mount_1", "mount_2", "mount_3") for a in "uvw"],
        "constraints": {"decoupling": [{"mode": "engine", "min_percent": 50}]},
        "objective": {"mount_force_sum": 1.0}}
    path = tmp_path / "rigid_base.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    assert main(["solve", str(path), "--json", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["status"] == "optimal" and payload["verified"]
    term = payload["objective_terms"]["mount_force_sum"]
    assert term["optimum"] < term["start"]
    # the reports: report.md embeds its plot, report.html inlines it and holds the problem
    folder = tmp_path / "rigid_base" / "solve"
    assert "![modes, baseline and design](mode_map.png)" in (
        folder / "report.md").read_text()
    html = (folder / "report.html").read_text(encoding="utf-8")
    assert 'src="data:image/png;base64,' in html and "dsr_vs_rpm" not in html
    assert "mount_force_sum" in html and "reciprocating_mass_kg" in html
    # the written design, run through respond, has that sum of idle mount forces
    design = tmp_path / "rigid_base" / "solve" / "design.yaml"
    assert main(["respond", str(design), "--json", "--out", str(tmp_path / "r")]) == 0
    idle = json.loads(capsys.readouterr().out)["idle"]
    assert idle["dsr_acceleration_mm_s2"] is None
    total = sum(float(np.linalg.norm(f)) for f in idle["mount_force_n"].values())
    assert total == pytest.approx(term["optimum"], rel=1e-5)  # design.yaml: 6 decimals
