"""Static load cases: exact solve, dataset A's 1 g case, symmetry, ratios, limits, errors."""

import numpy as np
import pytest
from mountopt.model import units
from mountopt.model.loads import (
    element_deflections,
    evaluate_limits,
    load_case_report,
    load_vectors,
    static_solve,
    static_stiffness,
)
from mountopt.model.problem import ProblemError, from_dict
from mountopt.model.system import rotation_matrix, stiffness_matrix

# datasets.md, Dataset A (NVHteam / SAIPA, InputParameters.m): engine on three mounts
ENGINE_CG = np.array([-807.342, -153.998, 312.416])
ENGINE_M = 122.922
MOUNTS = {
    "mount_1": ((92.658, 322.269, 128.244), (0, 0, 90), (91, 200, 155)),
    "mount_2": ((325.658, -336.683, -255.416), (0, 0, 0), (147, 61, 140)),
    "mount_3": ((-188.252, -275.998, -196.249), (0, -10, 0), (80, 156, 150)),
}


def dataset_a(load_cases, **element_extra):
    return from_dict({
        "bodies": {"engine": {
            "mass_kg": ENGINE_M, "cg_mm": ENGINE_CG.tolist(),
            "inertia_kg_m2": [[5.163, 0.301, -0.368], [0.301, 3.458, 0.222],
                              [-0.368, 0.222, 4.431]],
            "crank_axis": [0, 1, 0]}},
        "elements": {n: {"body": "engine", "point_mm": (ENGINE_CG + r).tolist(),
                         "rates_n_per_mm": list(k), "angles_deg": list(a),
                         **element_extra.get(n, {})}
                     for n, (r, a, k) in MOUNTS.items()},
        "load_cases": load_cases,
    })


def test_dataset_a_static_1g_vertical_dynamic_rates():
    # datasets.md (computed): 1 g down on dynamic rates → CG (-0.314, 0.241, -3.201) mm,
    # rotation (-2.216, -3.940, -1.986) mrad. Those digits are reproduced with g = 9.81 m/s²
    # (with 9.80665 the vertical is -3.1998 mm), so the weight is given here as a force.
    p = dataset_a({"static_ratio": 1.0,
                   "cases": {"weight": {"force_n": [0, 0, -ENGINE_M * 9.81]}}})
    (row,) = load_case_report(p)
    assert row["cg_displacement_mm"] == pytest.approx([-0.314, 0.241, -3.201], abs=6e-4)
    assert row["cg_rotation_mrad"] == pytest.approx([-2.216, -3.940, -1.986], abs=6e-4)


def test_accel_g_is_mass_times_standard_gravity():
    p = dataset_a({"cases": {"down": {"accel_g": [0.4, -0.8, -1.0]}}})
    F = load_vectors(p)["down"]
    assert F[:3] == pytest.approx(ENGINE_M * units.G * np.array([0.4, -0.8, -1.0]), rel=1e-15)
    assert not F[3:].any()


def test_static_solve_residual_and_combinations():
    cases = {
        "1g": {"accel_g": [0, 0, -1]},
        "brake": {"accel_g": [-0.8, 0, 0], "combine": ["1g"]},
        "torque": {"torque_n_m": 70, "gear_ratio": 3.6, "efficiency": 0.92},
        "all": {"force_n": [10, 0, 0], "combine": ["brake", "torque"]},
    }
    p = dataset_a({"static_ratio": 1 / 1.5, "cases": cases})
    K = static_stiffness(p)
    F = load_vectors(p)
    u = static_solve(p)
    for name in cases:
        assert np.linalg.norm(K @ u[name] - F[name]) <= 1e-10 * np.linalg.norm(F[name])
    assert F["brake"] == pytest.approx(F["1g"] + ENGINE_M * units.G * np.array(
        [-0.8, 0, 0, 0, 0, 0]), rel=1e-14)
    # torque reaction T·i·η about the crank axis (y)
    assert F["torque"] == pytest.approx([0, 0, 0, 0, 70 * 3.6 * 0.92, 0], rel=1e-14)
    assert F["all"] == pytest.approx(F["brake"] + F["torque"] + [10, 0, 0, 0, 0, 0], rel=1e-14)


def test_symmetric_body_under_vertical_load_deflects_vertically_by_mg_over_sum_k():
    # closed form: four identical mounts symmetric about the CG in x and y; a vertical load
    # excites no rotation or horizontal motion and z = m g / Σ k_w
    m, kw = 100.0, 150.0  # kg, N/mm
    mounts = {f"m{i}": {"body": "b", "point_mm": [sx * 300, sy * 200, -80],
                        "rates_n_per_mm": [60, 90, kw]}
              for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)])}
    p = from_dict({"bodies": {"b": {"mass_kg": m, "cg_mm": [0, 0, 0],
                                    "inertia_kg_m2": [3, 4, 5]}},
                   "elements": mounts,
                   "load_cases": {"body": "b", "cases": {"1g": {"accel_g": [0, 0, -1]}}}})
    u = static_solve(p)["1g"]
    z = -m * units.G / (4 * kw * 1e3)
    assert u[2] == pytest.approx(z, rel=1e-12)
    assert np.abs(u[[0, 1, 3, 4, 5]]).max() <= 1e-12 * abs(z)
    defl = element_deflections(p.system, u)
    assert all(d == pytest.approx([0, 0, z], abs=1e-15) for d in defl.values())


def test_static_ratio_scales_deflections_and_element_ratio_overrides():
    one = dataset_a({"static_ratio": 1.0, "cases": {"1g": {"accel_g": [0, 0, -1]}}})
    soft = dataset_a({"static_ratio": 1 / 1.5, "cases": {"1g": {"accel_g": [0, 0, -1]}}})
    assert static_solve(soft)["1g"] == pytest.approx(1.5 * static_solve(one)["1g"], rel=1e-12)
    mixed = dataset_a({"static_ratio": 1 / 1.5, "cases": {"1g": {"accel_g": [0, 0, -1]}}},
                      mount_2={"static_ratio": 0.8})
    expected = stiffness_matrix(mixed.system, {
        "mount_1": np.array(MOUNTS["mount_1"][2]) * 1e3 / 1.5,
        "mount_2": np.array(MOUNTS["mount_2"][2]) * 1e3 * 0.8,
        "mount_3": np.array(MOUNTS["mount_3"][2]) * 1e3 / 1.5})
    assert np.allclose(static_stiffness(mixed), expected, rtol=1e-14, atol=0)
    # a design's rates replace the declared ones before the ratio
    rates = {n: 2 * np.array(k) * 1e3 for n, (_, _, k) in MOUNTS.items()}
    assert static_solve(one, rates)["1g"] == pytest.approx(0.5 * static_solve(one)["1g"],
                                                           rel=1e-12)


def test_mount_forces_balance_the_load():
    p = dataset_a({"static_ratio": 0.7, "cases": {"c": {"accel_g": [0.5, -0.8, -1]}}})
    (row,) = load_case_report(p)
    # forces the mounts pass to ground, rotated to global, sum to the applied load (statics)
    total = sum(rotation_matrix(np.radians(a)) @ np.array(row["mount_force_n"][n])
                for n, (_, a, _) in MOUNTS.items())
    assert total == pytest.approx(row["force_n"], rel=1e-10)
    # and each force is the static rate times the local deflection
    k1 = np.array(MOUNTS["mount_1"][2]) * 0.7
    assert row["mount_force_n"]["mount_1"] == pytest.approx(
        k1 * np.array(row["mount_deflection_mm"]["mount_1"]), rel=1e-12)


def test_limits_margins_and_violations():
    limits = [{"element": "mount_1", "axis": "w", "limit_mm": 4.0},
              {"element": "mount_3", "axis": "u", "limit_mm": 0.5, "load_cases": ["1g"]}]
    p = dataset_a({"static_ratio": 1 / 1.5, "limits": limits,
                   "cases": {"1g": {"accel_g": [0, 0, -1]},
                             "up": {"accel_g": [0, 0, 0.2]}}})
    rows = evaluate_limits(p)
    u = static_solve(p)
    assert [(r["load_case"], r["element"], r["axis"]) for r in rows] == [
        ("1g", "mount_1", "w"), ("1g", "mount_3", "u"), ("up", "mount_1", "w")]
    for r in rows:
        d = element_deflections(p.system, u[r["load_case"]])[r["element"]]
        d_mm = d["uvw".index(r["axis"])] * 1e3
        assert r["deflection_mm"] == pytest.approx(d_mm, rel=1e-12)
        assert r["margin_mm"] == pytest.approx(r["limit_mm"] - abs(d_mm), rel=1e-12)
        assert r["satisfied"] == (abs(d_mm) <= r["limit_mm"])
    # 1 g on static rates (1/1.5 of dynamic): mount_1 w ≈ −5.3 mm, over its 4 mm limit
    assert [r["satisfied"] for r in rows] == [False, False, True]
    report = {r["name"]: r for r in load_case_report(p)}
    assert len(report["1g"]["violations"]) == 2 and not report["up"]["violations"]


def test_load_case_errors_are_clear():
    base = {"cases": {"1g": {"accel_g": [0, 0, -1]}}}
    with pytest.raises(ProblemError, match=r"load_cases\.limits\[0\]\.element: 'mount_9'"):
        dataset_a({**base, "limits": [{"element": "mount_9", "axis": "w", "limit_mm": 5}]})
    with pytest.raises(ProblemError, match=r"load_cases\.body: 'gearbox'"):
        dataset_a({**base, "body": "gearbox"})
    with pytest.raises(ProblemError, match=r"combine: 'a -> b -> a'.*without a cycle"):
        dataset_a({"cases": {"a": {"combine": ["b"]}, "b": {"combine": ["a"]}}})
    with pytest.raises(ProblemError, match=r"static_ratio"):
        dataset_a({**base, "static_ratio": -0.5})


def test_torque_load_needs_a_crank_axis():
    p = dataset_a({"cases": {"t": {"torque_n_m": 50}}})
    raw = p.raw
    raw["bodies"]["engine"].pop("crank_axis")
    with pytest.raises(ProblemError, match=r"load_cases\.cases\.t\.torque_n_m.*crank_axis"):
        from_dict(raw)


def test_free_body_cannot_carry_a_static_load():
    p = from_dict({"bodies": {"b": {"mass_kg": 10, "cg_mm": [0, 0, 0],
                                    "inertia_kg_m2": [1, 1, 1], "free": True}},
                   "elements": {"s": {"body": "b", "point_mm": [0, 0, 0],
                                      "rates_n_per_mm": [10, 10, 10]}},
                   "load_cases": {"body": "b", "cases": {"1g": {"accel_g": [0, 0, -1]}}}})
    with pytest.raises(ProblemError, match="singular"):
        static_solve(p)


def _four_mounts(load_cases, linear_range_mm=None):
    """A 100 kg body on four identical mounts at (±0.3, ±0.2, 0) m from its CG, rates
    k = (100, 100, 200) N/mm, axes along the global axes."""
    extra = {} if linear_range_mm is None else {"linear_range_mm": linear_range_mm}
    corners = [(300, 200), (-300, 200), (-300, -200), (300, -200)]
    return from_dict({
        "bodies": {"engine": {"mass_kg": 100, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [4, 5, 6], "crank_axis": [0, 1, 0]}},
        "elements": {f"m{i}": {"body": "engine", "point_mm": [x, y, 0],
                               "rates_n_per_mm": [100, 100, 200], **extra}
                     for i, (x, y) in enumerate(corners)},
        "load_cases": {"static_ratio": 1.0, "cases": load_cases},
    })


@pytest.mark.parametrize("angle_deg, warned", [(4.0, False), (6.0, True)])
def test_a_rotation_past_5_degrees_is_warned(angle_deg, warned):
    # closed form: a yaw moment Mz on four mounts in the CG plane turns the body by
    # θ = Mz / (4 (kx b² + ky a²)) (test_modal's decoupled stiffness), a = 0.3 m, b = 0.2 m
    k_yaw = 4 * (100e3 * 0.2**2 + 100e3 * 0.3**2)
    moment = np.radians(angle_deg) * k_yaw
    (case,) = load_case_report(_four_mounts({"yaw": {"moment_n_m": [0, 0, moment]}}))
    assert case["cg_rotation_mrad"][2] == pytest.approx(1e3 * np.radians(angle_deg), rel=1e-9)
    rotation = [w for w in case["linear_range_warnings"] if "rotates engine" in w]
    assert bool(rotation) is warned
    if warned:
        assert rotation[0].startswith(f"load_cases.cases.yaw: rotates engine by {angle_deg:.1f}°")


@pytest.mark.parametrize("declared, warned", [(None, True), (25.0, False), (18.0, True)])
def test_a_deflection_past_the_linear_range_is_warned(declared, warned):
    # closed form: a vertical force F on four mounts of rate kz deflects each by F / (4 kz):
    # 4 × 200 N/mm × 20 mm = 16 kN gives 20 mm, past the 15 mm default (or a declared 18 mm)
    # and within a declared 25 mm
    p = _four_mounts({"heavy": {"force_n": [0, 0, -16e3]}}, declared)
    (case,) = load_case_report(p)
    assert case["mount_deflection_mm"]["m0"][2] == pytest.approx(-20.0, rel=1e-9)
    warnings = case["linear_range_warnings"]
    assert bool(warnings) is warned
    if warned:
        limit = 15 if declared is None else 18
        listed = ", ".join(f"m{i}.w 20.0 mm > {limit}" for i in range(4))
        assert warnings == [
            f"load_cases.cases.heavy: deflects 4 element(s) beyond their linear range ({listed}; "
            "linear_range_mm, default 15 mm for a mount or bushing): the linear-rate model "
            "does not hold there; this case is indicative only"]
