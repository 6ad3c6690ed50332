"""An engine on a rigid base without a `dsr:` section: the mount_force_* objectives solve, and
the design reproduces its idle mount forces in `respond` (dataset A's engine and mounts,
datasets.md, with tests/test_cli_respond.py's excitation)."""

import json

import numpy as np
import pytest
import yaml

from mountopt.cli import main

ENGINE_CG = np.array([-807.342, -153.998, 312.416])
MOUNTS = {  # datasets.md, dataset A: offset from the CG (mm), angles (deg), rates (N/mm)
    "mount_1": ((92.658, 322.269, 128.244), (0, 0, 90), (91, 200, 155)),
    "mount_2": ((325.658, -336.683, -255.416), (0, 0, 0), (147, 61, 140)),
    "mount_3": ((-188.252, -275.998, -196.249), (0, -10, 0), (80, 156, 150)),
}


def rigid_base_problem() -> dict:
    return {
        "name": "rigid_base",
        "bodies": {"engine": {
            "mass_kg": 122.922, "cg_mm": ENGINE_CG.tolist(),
            "inertia_kg_m2": [[5.163, 0.301, -0.368], [0.301, 3.458, 0.222],
                              [-0.368, 0.222, 4.431]],
            "crank_axis": [0, 1, 0]}},
        "elements": {n: {"body": "engine", "point_mm": (ENGINE_CG + r).tolist(),
                         "rates_n_per_mm": list(k), "angles_deg": list(a)}
                     for n, (r, a, k) in MOUNTS.items()},
        "damping": {"loss_factor": 0.1},
        "excitation": {"idle_rpm": 850, "order": 1, "sweep_points": 51, "engine": {
            "cylinders": 3, "reciprocating_mass_kg": 0.45, "crank_radius_mm": 38,
            "conrod_length_mm": 135, "cylinder_spacing_mm": 82,
            "torque_fluctuation_n_m": 30}},
    }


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
    assert "![modes at the start and at the design](mode_map.png)" in (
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
