"""Unit-slip warnings: each fires on the slip it names, none on the shipped problems."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.plausibility import unit_warnings
from mountopt.model.problem import from_dict, load_problem, read_yaml

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.mark.parametrize("name", ["paper_16dof", "nvhteam_6dof", "nvhteam_13dof",
                                  "infeasible_window"])
def test_no_warning_on_the_shipped_problems(name):
    assert unit_warnings(load_problem(PROBLEMS / f"{name}.yaml")) == []


def test_dataset_b_inertia_is_flagged_as_published():
    # datasets.md, dataset B: the tensor's principal moments (1.161, 4.204, 5.728 kg·m², from
    # numpy below) break I3 ≤ I1 + I2, which every rigid body satisfies
    p = np.sort(np.linalg.eigvalsh(np.array([[3.932, 1.371, -0.848], [1.371, 1.924, 0.149],
                                             [-0.848, 0.149, 5.237]])))
    assert p[2] > p[0] + p[1]
    (w,) = unit_warnings(load_problem(PROBLEMS / "nvhcalc_6dof.yaml"))
    assert "bodies.engine.inertia_kg_m2" in w and "I₃ ≤ I₁ + I₂" in w


def _nvhteam() -> dict:
    return copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))


def _warnings(data) -> list[str]:
    data.pop("design", None)
    return unit_warnings(from_dict(data, "slip.yaml"))


def _metres(d):
    for el in d["elements"].values():
        el["point_mm"] = [v / 1000 for v in el["point_mm"]]


def _kn_per_mm(d):
    for el in d["elements"].values():
        el["rates_n_per_mm"] = [v / 1000 for v in el["rates_n_per_mm"]]


def _radians(d):
    next(iter(d["elements"].values()))["angles_deg"] = [0, 0, math.pi / 2]


def _m_s2(d):
    next(iter(d["load_cases"]["cases"].values()))["accel_g"] = [0, 0, -9.81]


def _cg_metres(d):
    d["bodies"]["engine"]["cg_mm"] = [v / 1000 for v in d["bodies"]["engine"]["cg_mm"]]


def _one_point_metres(d):
    el = d["elements"]["mount_1"]
    el["point_mm"] = [v / 1000 for v in el["point_mm"]]


def _tonnes(d):
    # mass in t and inertia in t·m²: every frequency √1000 = 31.6× too high (5–15 Hz → 160+)
    engine = d["bodies"]["engine"]
    engine["mass_kg"] /= 1000
    engine["inertia_kg_m2"] = [[v / 1000 for v in row] for row in engine["inertia_kg_m2"]]


def _dsr_metres(d):
    d["dsr"]["point_mm"] = [v / 1000 for v in d["dsr"]["point_mm"]]


def test_a_seat_rail_point_in_metres_is_named():
    # the paper's DSR point (on the chassis, far from the origin) written in metres; the same
    # point near the chassis CG but in mm is fine
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    good = copy.deepcopy(data)
    good["dsr"]["point_mm"] = [c + 5 for c in good["bodies"]["chassis"]["cg_mm"]]
    assert _warnings(good) == []
    _dsr_metres(data)
    (w,) = _warnings(data)
    assert "dsr.point_mm" in w and "not metres" in w


@pytest.mark.parametrize("slip, key, words", [
    (_metres, "point_mm", "in mm"),
    (_kn_per_mm, "elements", "not kN/mm"),
    (_radians, "angles_deg[2]", "radians"),
    (_m_s2, "accel_g", "in g"),
    (lambda d: d.update(damping={"loss_factor": 8}), "damping.loss_factor", "fraction"),
    (lambda d: d["excitation"].update(idle_rpm=85000), "idle_rpm", "idle speeds"),
    # issue 26: a CG or one point in metres, a mass in grams, a ratio written as a percentage
    (_cg_metres, "bodies.engine.cg_mm", "not metres"),
    (_one_point_metres, "elements.mount_1.point_mm", "not metres"),
    (lambda d: d["bodies"]["engine"].update(mass_kg=122922), "bodies.engine.mass_kg", "grams"),
    (lambda d: d["load_cases"].update(static_ratio=70), "load_cases.static_ratio",
     "not a percentage"),
    (lambda d: d["elements"]["mount_2"].update(static_ratio=66.7),
     "elements.mount_2.static_ratio", "not a percentage"),
    (_tonnes, "elements", "not tonnes"),
])
def test_each_slip_is_named(slip, key, words):
    data = _nvhteam()
    assert _warnings(copy.deepcopy(data)) == []
    slip(data)
    found = _warnings(data)
    assert any(key in w and words in w for w in found), found
    assert all(w.startswith("slip.yaml: ") for w in found)


def test_ratios_in_the_design_block_are_named():
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    data["design"]["constraints"]["isolation"] = {"ratio": 41}
    found = unit_warnings(from_dict(data, "slip.yaml"))
    assert any("design.constraints.isolation.ratio: 41" in w for w in found), found


def test_metres_give_the_low_mode_that_the_warning_explains():
    # the frequency check reads the model: positions in metres make the rotations nearly free
    data = _nvhteam()
    _metres(data)
    found = _warnings(data)
    low = [w for w in found if "first mode" in w]
    assert low and float(low[0].split("first mode ")[1].split(" Hz")[0]) < 0.5


def test_every_command_prints_the_warnings_on_stderr(tmp_path, capsys):
    import yaml

    from mountopt.cli import main

    data = _nvhteam()
    data.pop("design")
    _kn_per_mm(data)
    path = tmp_path / "kn.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["modes", str(path), "--json", "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    __import__("json").loads(cap.out)  # stdout stays the JSON payload alone
    assert "warning: " in cap.err and "not kN/mm" in cap.err


def test_percentages_in_dynamic_tables_and_catalogue_parts_are_named():
    """A table row written in percent (scale 70, η 10) and a catalogue part's static ratio 75
    are named; the shipped dynamic and catalogue files give no warning."""
    dynamic = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof_dynamic.yaml"))
    assert unit_warnings(from_dict(copy.deepcopy(dynamic), "slip.yaml")) == []
    dynamic["elements"]["trans_mount_LH"]["dynamic"]["table"][1] = [14.17, 100, 10]
    found = unit_warnings(from_dict(dynamic, "slip.yaml"))
    assert any("elements.trans_mount_LH.dynamic.table[1]" in w and "fractions" in w
               for w in found), found
    cat = copy.deepcopy(read_yaml(PROBLEMS / "catalogue_4mount.yaml"))
    cat["design"]["catalogue"] = {"parts": [
        {"part_id": "A", "u_n_per_mm": 80, "v_n_per_mm": 90, "w_n_per_mm": 160,
         "static_ratio": 0.75, "loss_factor": 0.08, "cost": 10},
        {"part_id": "B", "u_n_per_mm": 70, "v_n_per_mm": 100, "w_n_per_mm": 60,
         "static_ratio": 75, "loss_factor": 0.05, "cost": 12}]}
    found = unit_warnings(from_dict(cat, "slip.yaml"))
    assert len(found) == 1 and "part B" in found[0] and "fractions" in found[0], found
