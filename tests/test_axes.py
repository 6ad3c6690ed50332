"""Torque-roll axis and elastic axes (model/axes.py).

Closed form: a body on four identical mounts, local axes along the global ones, at
(±a, ±b, −h) from its CG. Its translational stiffness is diag(4k_u, 4k_v, 4k_w); a force
along x or y through the point (0, 0, −h) (the mounts' plane) loads every mount alike and
gives translation only, and a vertical force through the CG does too: the elastic axes are
x and y through (0, 0, −h) and z through the CG, with zero pitch (e.g. Harris' Shock and
Vibration Handbook, ch. 3, "elastic center" of a symmetric mounting).
"""

from pathlib import Path

import numpy as np
import pytest
from mountopt.model.axes import angle_deg, axes_report, body_stiffness, elastic_axes
from mountopt.model.problem import from_dict, load_problem
from mountopt.model.system import stiffness_matrix

A, B, H = 0.3, 0.2, 0.15  # m
KU, KV, KW = 100e3, 150e3, 400e3  # N/m
CG = np.array([0.1, -0.05, 0.5])


def symmetric():
    mounts = {f"m{i}": {"body": "engine",
                        "point_mm": (1e3 * (CG + [sx * A, sy * B, -H])).tolist(),
                        "rates_n_per_mm": [KU / 1e3, KV / 1e3, KW / 1e3]}
              for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)])}
    return from_dict({
        "bodies": {"engine": {"mass_kg": 100, "cg_mm": (1e3 * CG).tolist(),
                              "inertia_kg_m2": [[4, 0.2, 0], [0.2, 3, 0], [0, 0, 5]],
                              "crank_axis": [0, 1, 0]}},
        "elements": mounts})


def test_symmetric_layout_matches_the_closed_form():
    axes = elastic_axes(symmetric().system, "engine")
    by_dir = {int(np.argmax(np.abs(a.direction))): a for a in axes}
    assert sorted(by_dir) == [0, 1, 2]
    for i, k in enumerate((KU, KV, KW)):
        a = by_dir[i]
        np.testing.assert_allclose(np.abs(a.direction), np.eye(3)[i], atol=1e-12)
        assert a.rate == pytest.approx(4 * k, rel=1e-12)
        assert a.pitch == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(by_dir[0].point, CG + [0, 0, -H], atol=1e-12)
    np.testing.assert_allclose(by_dir[1].point, CG + [0, 0, -H], atol=1e-12)
    np.testing.assert_allclose(by_dir[2].point, CG, atol=1e-12)


def test_a_force_along_an_elastic_axis_gives_translation_only():
    """Dataset A on its rigid base (problems/nvhteam_6dof.yaml): the 6-DOF model's own K (the
    assembly of model.system, independent of model.axes) under the wrench of a unit force
    along each line, plus its pitch moment along it, rotates the body by nothing and
    translates it along the force."""
    system = load_problem(Path(__file__).resolve().parents[1]
                          / "problems/nvhteam_6dof.yaml").system
    K = stiffness_matrix(system)  # q = engine CG x y z rx ry rz: the body's own 6 × 6
    np.testing.assert_allclose(body_stiffness(system, "engine"), K, rtol=1e-12, atol=1e-6)
    cg = np.asarray(system.body("engine").cg)
    for a in elastic_axes(system, "engine"):
        d = a.direction
        wrench = np.concatenate([d, np.cross(a.point - cg, d) + a.pitch * d])
        q = np.linalg.solve(K, wrench)
        assert np.linalg.norm(q[3:]) * 1.0 <= 1e-9 * np.linalg.norm(q[:3])  # θ × 1 m vs t
        np.testing.assert_allclose(q[:3], d / a.rate, rtol=1e-9, atol=1e-15)


def test_report_gives_angles_to_the_crank_axis():
    p = symmetric()
    rep = axes_report(p.system, "engine")
    inertia = np.array([[4, 0.2, 0], [0.2, 3, 0], [0, 0, 5]])
    tra = np.linalg.solve(inertia, [0, 1, 0])
    tra /= np.linalg.norm(tra)
    t = rep["torque_roll_axis"]
    np.testing.assert_allclose(np.abs(t["direction"]), np.abs(tra), rtol=1e-12)
    expected = np.degrees(np.arccos(abs(tra[1])))
    assert t["angle_to_crank_deg"] == pytest.approx(expected, rel=1e-9)
    angles = sorted(a["angle_to_crank_deg"] for a in rep["elastic_axes"])
    assert angles == pytest.approx([0.0, 90.0, 90.0], abs=1e-9)  # y, and x and z
    assert angle_deg([1, 0, 0], [-1, 1, 0]) == pytest.approx(45.0)
