"""Transmissibility and DSR FRF per unit load (model/transmissibility.py) against the 1-DOF
closed form, and the CSV behind transmissibility.png.

Closed form: a mass m on a spring k with loss factor η, harmonic force F at ω, r = ω/ω_n,
ω_n = √(k/m): the force through the spring is |k(1 + iη)·X| with X = F / (k(1 + iη) − mω²),
so T = √(1 + η²) / √((1 − r²)² + η²) (Rao, Mechanical Vibrations, §9.10, with the
hysteretic η in place of 2ζr); the acceleration is ω²|X| per unit F.
"""

import csv
import math

import numpy as np
import pytest
from mountopt.model.problem import from_dict
from mountopt.model.transmissibility import transmissibility

M, K, ETA = 80.0, 300e3, 0.12  # kg, N/m, –


def one_dof(dsr=True):
    d = {
        "bodies": {"mass": {"mass_kg": M, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                            "dofs": ["z"], "crank_axis": [0, 1, 0]}},
        "elements": {"spring": {"body": "mass", "point_mm": [0, 0, 0],
                                "rates_n_per_mm": [1, 1, K / 1e3]}},
        "damping": {"loss_factor": ETA},
        "excitation": {"body": "mass", "idle_rpm": 900,
                       "harmonics": [{"order": 1, "force_n": [0, 0, 1]}]},
    }
    if dsr:
        d["dsr"] = {"body": "mass", "point_mm": [0, 0, 0], "direction": "z"}
    return from_dict(d)


def closed_form(hz):
    r = 2 * np.pi * hz / math.sqrt(K / M)
    return np.sqrt(1 + ETA**2) / np.sqrt((1 - r**2) ** 2 + ETA**2)


def test_force_transmissibility_matches_the_1dof_closed_form():
    fn = math.sqrt(K / M) / (2 * math.pi)
    hz = np.array([0.1 * fn, 0.7 * fn, fn, math.sqrt(2) * fn, 3 * fn, 10 * fn])
    tr = transmissibility(one_dof(), hz)
    z = tr["loads"]["force z"]
    np.testing.assert_allclose(z["mount_force_n"]["spring"], closed_form(hz), rtol=1e-9)
    np.testing.assert_allclose(z["total_force_n"], closed_form(hz), rtol=1e-9)
    assert z["mount_force_n"]["spring"][3] == pytest.approx(1.0, rel=0.02)  # T ≈ 1 at √2 fₙ
    w = 2 * np.pi * hz
    accel = w**2 / np.abs(K * (1 + 1j * ETA) - M * w**2)  # m/s² per N
    np.testing.assert_allclose(z["dsr_acceleration_mm_s2"], 1e3 * accel, rtol=1e-9)
    # loads along DOFs the body lacks do no work: not shown
    assert list(tr["loads"]) == ["force z"]


def test_without_dsr_only_the_forces(tmp_path):
    tr = transmissibility(one_dof(dsr=False), [5.0])
    assert tr["loads"]["force z"]["dsr_acceleration_mm_s2"] is None
    assert tr["loads"]["force z"]["total_force_n"][0] == pytest.approx(closed_form(5.0),
                                                                       rel=1e-9)


def test_respond_writes_the_data_behind_the_plot(tmp_path):
    import yaml

    from mountopt.cli import main

    raw = dict(one_dof().raw, name="tr")
    path = tmp_path / "tr.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["respond", str(path), "--out", str(tmp_path)]) == 0
    folder = tmp_path / "tr"
    for name in ("transmissibility.png", "dsr_frf.png", "mount_forces_vs_rpm.png"):
        assert (folder / name).stat().st_size > 0
    with (folder / "transmissibility.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    hz = np.array([float(r["frequency_hz"]) for r in rows])
    col = np.array([float(r["force_z_spring_force_n_per_n"]) for r in rows])
    np.testing.assert_allclose(col, closed_form(hz), rtol=1e-9)
