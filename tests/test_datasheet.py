"""A supplier's dynamic-stiffness CSV as a `dynamic:` table (model.datasheet, `mountopt
datasheet`): the three column pairs, units, errors naming the column and line, round trip."""

import copy
import math

import numpy as np
import pytest
import yaml
from mountopt.model.datasheet import read_datasheet
from mountopt.model.dynamic_rates import complex_rates
from mountopt.model.problem import ProblemError, from_dict

from mountopt.cli import main

K_W = 80.0  # N/mm, the element's rate on the measured axis (test input)


def write(tmp_path, text, name="sheet.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_storage_and_loss_in_n_per_mm(tmp_path):
    path = write(tmp_path, "f_hz,k_storage_n_per_mm,k_loss_n_per_mm\n0,60,3\n15,100,12\n"
                           "50,120,18\n")
    table = read_datasheet(path, K_W)
    # scale = K′/k, η = K″/K′ (the definitions)
    assert np.asarray(table) == pytest.approx(np.array(
        [[0, 60 / 80, 3 / 60], [15, 100 / 80, 12 / 100], [50, 120 / 80, 18 / 120]]), rel=1e-15)


def test_magnitude_and_loss_angle_in_n_per_m(tmp_path):
    path = write(tmp_path, "F_Hz, k_abs_n_per_m, loss_angle_deg\n5, 90000, 10\n20, 130000, 30\n")
    table = read_datasheet(path, K_W)
    # K* = |K*|e^{iδ}: K′ = |K*|cos δ, η = tan δ; 1 N/mm = 1000 N/m
    for row, (f, k_abs, delta) in zip(table, [(5, 90.0, 10.0), (20, 130.0, 30.0)], strict=True):
        d = math.radians(delta)
        assert row == pytest.approx([f, k_abs * math.cos(d) / K_W, math.tan(d)], rel=1e-12)


def test_storage_and_loss_factor(tmp_path):
    path = write(tmp_path, "f_hz,k_storage_n_per_mm,loss_factor\n0,80,0.05\n")
    assert read_datasheet(path, K_W) == [[0.0, 1.0, 0.05]]


@pytest.mark.parametrize("text, where, words", [
    ("freq,k_storage_n_per_mm,loss_factor\n0,80,0.1\n", "header", "expected a column f_hz"),
    ("f_hz,k_storage_kn_per_mm,loss_factor\n0,80,0.1\n", "header", "one pair of stiffness"),
    ("f_hz,k_storage_n_per_mm,loss_factor\n0,80,0.1\n5,abc,0.1\n",
     "column k_storage_n_per_mm, line 3", "expected a finite number"),
    ("f_hz,k_storage_n_per_mm,loss_factor\n0,80,0.1\n5,-1,0.1\n",
     "column k_storage_n_per_mm, line 3", "stiffness > 0"),
    ("f_hz,k_storage_n_per_mm,k_loss_n_per_mm\n0,80,-2\n", "column k_loss_n_per_mm, line 2",
     "≥ 0"),
    ("f_hz,k_abs_n_per_mm,loss_angle_deg\n0,80,95\n", "column loss_angle_deg, line 2",
     "0 ≤ δ < 90"),
    ("f_hz,k_storage_n_per_mm,loss_factor\n10,80,0.1\n5,90,0.1\n", "column f_hz, line 3",
     "strictly ascending"),
    ("f_hz,k_storage_n_per_mm,loss_factor\n", "(file)", "at least one data row"),
])
def test_bad_sheets_name_the_column_and_line(tmp_path, text, where, words):
    path = write(tmp_path, text)
    with pytest.raises(ProblemError) as exc:
        read_datasheet(path, K_W)
    assert str(exc.value).startswith(f"{path}: {where}: ") and words in str(exc.value)


def test_cli_block_pastes_into_a_problem(tmp_path, capsys):
    path = write(tmp_path, "f_hz,k_storage_n_per_mm,k_loss_n_per_mm\n0,60,3\n15,100,12\n")
    assert main(["datasheet", str(path), "--rate-n-per-mm", str(K_W), "--axes", "w"]) == 0
    block = yaml.safe_load(capsys.readouterr().out)
    problem = from_dict({
        "bodies": {"engine": {"mass_kg": 100, "cg_mm": [0, 0, 0], "inertia_kg_m2": [3, 4, 5]}},
        "elements": {f"m{i}": {"body": "engine", "point_mm": p, "rates_n_per_mm": [50, 50, K_W],
                               **copy.deepcopy(block)}
                     for i, p in enumerate([[200, 200, 0], [200, -200, 0], [-200, 0, 0]])},
    })
    e = problem.system.element("m0")
    # at 15 Hz the element's w rate is the sheet's K′ + iK″ = 100 + 12i N/mm
    k = complex_rates(e, 2 * math.pi * 15.0)
    assert k[2] == pytest.approx((100 + 12j) * 1e3, rel=1e-12)
    assert np.real(k[:2]) == pytest.approx([50e3, 50e3], rel=1e-15)


def test_cli_bad_sheet_exits_2(tmp_path, capsys):
    path = write(tmp_path, "f_hz,k_storage_n_per_mm,loss_factor\n0,x,0.1\n")
    assert main(["datasheet", str(path), "--rate-n-per-mm", "80"]) == 2
    assert "column k_storage_n_per_mm, line 2: 'x'" in capsys.readouterr().err
