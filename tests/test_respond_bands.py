"""`mountopt respond` resolves the declared speed bands: at least one sweep point per 5 rpm
inside the idle band (tolerances.idle_rpm_band) and the speeds exciting the isolation band,
each band's worst DSR reported and shaded in the plot.

References: the isolation band (f/r − Δ, f·r + Δ) Hz of order o is excited between
60·(f/r − Δ)/o and 60·(f·r + Δ)/o rpm (closed form); the band's worst DSR is re-evaluated at
its rpm with `model.response.dsr_idle` (the idle solve, a separate code path from the sweep).
"""

import copy
import json
import math

import numpy as np
import pytest
import yaml
from mountopt.model.problem import load_problem
from mountopt.model.response import dsr_idle
from test_cli_respond import problem_dict

from mountopt.cli import main


def banded(idle_band=50.0, ratio=1.5, margin=0.3):
    d = copy.deepcopy(problem_dict())
    d["tolerances"] = {"idle_rpm_band": idle_band}
    d["design"] = {"variables": [{"element": "mount_1", "axis": "u", "lower_n_per_mm": 20,
                                  "upper_n_per_mm": 400}],
                   "constraints": {"isolation": {"ratio": ratio, "margin_hz": margin}},
                   "objective": {"rate_deviation": 1.0}}
    return d


def test_every_5_rpm_of_each_band_has_a_point(tmp_path, capsys):
    path = tmp_path / "banded.yaml"
    path.write_text(yaml.safe_dump(banded()))
    assert main(["respond", str(path), "--json", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    sw = payload["sweep"]
    rpm = np.asarray(sw["rpm"])
    f = 850 / 60
    expected = {"idle band": (800.0, 900.0),
                "isolation band (order 1)": (60 * (f / 1.5 - 0.3), 60 * (f * 1.5 + 0.3))}
    bands = {b["label"]: b for b in sw["bands"]}
    assert set(bands) == set(expected)
    for label, (lo, hi) in expected.items():
        b = bands[label]
        assert b["rpm"] == pytest.approx([lo, hi], rel=1e-12)
        inside = rpm[(rpm >= lo) & (rpm <= hi)]
        assert inside[0] == pytest.approx(lo) and inside[-1] == pytest.approx(hi)
        assert np.diff(inside).max() <= 5.0 + 1e-9  # every 5-rpm window holds a point
        assert b["points"] == len(inside) >= math.ceil((hi - lo) / 5)
        dsr = np.asarray(sw["dsr_acceleration_mm_s2"])
        j = int(np.argmax(np.where((rpm >= lo) & (rpm <= hi), dsr, -np.inf)))
        assert (b["worst_rpm"], b["worst_dsr_mm_s2"]) == (rpm[j], dsr[j])
        # independent: the idle solve at that speed gives the same DSR
        at = problem_dict()
        at["excitation"]["idle_rpm"] = float(rpm[j])
        (tmp_path / "at.yaml").write_text(yaml.safe_dump(at))
        idle = dsr_idle(load_problem(tmp_path / "at.yaml"))
        assert idle["dsr_acceleration_mm_s2"] == pytest.approx(dsr[j], rel=1e-9)
    assert len(rpm) == len(np.unique(rpm))  # sorted, no repeated speed
    assert (tmp_path / "respond_case" / "dsr_sweep.png").stat().st_size > 0
    main(["respond", str(path), "--out", str(tmp_path)])
    text = capsys.readouterr().out
    idle_band = bands["idle band"]
    assert (f"worst over the idle band 800–900 rpm ({idle_band['points']} sweep points, at most "
            f"5 rpm apart): {idle_band['worst_dsr_mm_s2']:.3f} mm/s² at "
            f"{idle_band['worst_rpm']:.0f} rpm") in text


def test_no_band_declared_keeps_the_declared_sweep(tmp_path, capsys):
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump(problem_dict()))
    assert main(["respond", str(path), "--json", "--out", str(tmp_path)]) == 0
    sw = json.loads(capsys.readouterr().out)["sweep"]
    assert sw["bands"] == [] and len(sw["rpm"]) == 101  # excitation.sweep_points
