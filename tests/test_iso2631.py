"""ISO 2631-1 frequency weighting of the seat-rail response (model/iso2631.py, `respond`).

References: ISO 2631-1:1997, Annex A (the weighting filters' transfer functions and their
parameters) and the standard's table of the principal weighting factors W_k and W_d at the
one-third-octave centre frequencies (printed there × 1000, rounded to 3 digits): the filters
must reproduce that table. Annex C gives the comfort reactions against the overall weighted
r.m.s. acceleration.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model import iso2631
from mountopt.model.problem import read_yaml

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

# ISO 2631-1:1997 weighting factors (table of the principal frequency weightings, ÷ 1000)
W_K_TABLE = {0.5: 0.418, 1.0: 0.482, 2.0: 0.531, 4.0: 0.967, 5.0: 1.039, 6.3: 1.054,
             8.0: 1.036, 10.0: 0.988, 16.0: 0.768, 20.0: 0.636, 31.5: 0.405, 63.0: 0.186}
W_D_TABLE = {0.5: 0.853, 1.0: 1.011, 2.0: 0.890, 4.0: 0.512, 5.0: 0.409, 6.3: 0.323,
             8.0: 0.253, 16.0: 0.125, 20.0: 0.100, 31.5: 0.0632}


@pytest.mark.parametrize("name, table", [("W_k", W_K_TABLE), ("W_d", W_D_TABLE)])
def test_the_filters_reproduce_the_standards_weighting_factors(name, table):
    f = np.array(list(table))
    # the table is rounded to 3 digits (and the standard's nominal band centres are rounded
    # frequencies): within 1.5 units of its last digit
    np.testing.assert_allclose(iso2631.weighting(f, name), list(table.values()), rtol=2e-3,
                               atol=1.5e-3)


def test_w_d_falls_as_1_over_f_above_its_transition():
    # Annex A: above f4 = 2 Hz and well below the 100 Hz band limit, |H_t| → f4² / (f3 f)
    f = np.array([10.0, 15.0, 20.0])
    np.testing.assert_allclose(iso2631.weighting(f, "W_d"), 2.0 / f, rtol=0.03)


def test_vertical_is_w_k_and_horizontal_is_w_d():
    assert iso2631.axis_weighting("z") == "W_k"
    assert iso2631.axis_weighting("x") == iso2631.axis_weighting("y") == "W_d"


def test_weighted_rms_of_harmonics():
    # one harmonic of amplitude A (mm/s²) at f: a_w = W(f) · A / √2, in m/s²
    w8 = float(iso2631.weighting(8.0, "W_k"))
    assert iso2631.weighted_rms_m_s2([100.0], [8.0], "W_k") == pytest.approx(
        w8 * 0.1 / math.sqrt(2), rel=1e-12)
    # two at different frequencies add in power
    w16 = float(iso2631.weighting(16.0, "W_k"))
    expected = math.sqrt((w8 * 0.1) ** 2 + (w16 * 0.05) ** 2) / math.sqrt(2)
    assert iso2631.weighted_rms_m_s2([100.0, 50.0], [8.0, 16.0], "W_k") == pytest.approx(
        expected, rel=1e-12)


@pytest.mark.parametrize("a_w, reaction", [
    (0.2, "not uncomfortable"), (0.4, "a little uncomfortable"),
    (0.55, "a little uncomfortable / fairly uncomfortable"),  # the standard's ranges overlap
    (0.9, "fairly uncomfortable / uncomfortable"), (1.4, "uncomfortable / very uncomfortable"),
    (2.2, "very uncomfortable / extremely uncomfortable"), (3.0, "extremely uncomfortable")])
def test_comfort_reactions_of_annex_c(a_w, reaction):
    assert iso2631.comfort(a_w) == reaction


@pytest.mark.parametrize("direction, weighting", [("z", "W_k"), ("x", "W_d")])
def test_respond_reports_the_weighted_dsr_and_draws_it(tmp_path, capsys, direction, weighting):
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    data["dsr"]["direction"] = direction
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    plots = direction == "z"  # the figure once: drawing is most of the command's time
    assert main(["respond", str(path), "--json", "--out", str(tmp_path / "out"),
                 *([] if plots else ["--no-plots"])]) == 0
    payload = json.loads(capsys.readouterr().out)
    iso = payload["idle"]["iso2631"]
    assert iso["weighting"] == weighting
    orders = payload["idle"]["per_order"]
    expected = math.sqrt(sum(
        (float(iso2631.weighting(e["frequency_hz"], weighting)) * e["dsr_acceleration_mm_s2"]
         / 1000) ** 2 for e in orders) / 2)
    assert iso["weighted_rms_m_s2"] == pytest.approx(expected, rel=1e-12)
    assert iso["comfort"] == iso2631.comfort(expected)
    # a sample of the sweep is the weighted r.m.s. of that speed's orders
    sweep = payload["sweep"]
    i = len(sweep["rpm"]) // 3
    per = [(float(o), sweep["per_order"][o][i]) for o in sweep["per_order"]]
    at_i = math.sqrt(sum((float(iso2631.weighting(o * sweep["rpm"][i] / 60, weighting)) * a
                          / 1000) ** 2 for o, a in per) / 2)
    assert sweep["iso2631_weighted_m_s2"][i] == pytest.approx(at_i, rel=1e-12)
    png = tmp_path / "out" / "paper_16dof" / "dsr_iso2631.png"
    assert png.exists() == plots and (not plots or png.read_bytes()[:4] == b"\x89PNG")
