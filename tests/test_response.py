"""Harmonic response: closed forms, modal = direct, an independent dense solve of dataset A."""

import math

import numpy as np
import pytest
import scipy.linalg
from mountopt.model.excitation import excitation_vectors
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict, load_problem
from mountopt.model.response import (
    direct_solve,
    dsr_idle,
    dsr_row,
    dynamics,
    element_forces,
    modal_damping_matrix,
    modal_solve,
    point_row,
    sweep,
)
from mountopt.model.system import element_deflection_map, rotation_matrix
from scipy.spatial.transform import Rotation

# ------------------------------------------------------------------------- dataset A (13 DOF)
# datasets.md, Dataset A (NVHteam / SAIPA, InputParameters.m), SI; engine CG and mount offsets
ENGINE_CG = np.array([-807.342, -153.998, 312.416])
ENGINE_I = [[5.163, 0.301, -0.368], [0.301, 3.458, 0.222], [-0.368, 0.222, 4.431]]
MOUNTS = {  # offset from the engine CG (mm), angles (deg), local rates (N/m)
    "mount_1": ((92.658, 322.269, 128.244), (0, 0, 90), (91e3, 200e3, 155e3)),
    "mount_2": ((325.658, -336.683, -255.416), (0, 0, 0), (147e3, 61e3, 140e3)),
    "mount_3": ((-188.252, -275.998, -196.249), (0, -10, 0), (80e3, 156e3, 150e3)),
}
WHEELS = {  # position (m) relative to the sprung-mass CG, unsprung mass, suspension k, damper c
    "FL": ((-1.4, -0.72), 29.5, 20580.0, 3200.0),
    "RL": ((1.4, -0.72), 27.5, 19600.0, 1700.0),
    "RR": ((1.4, 0.72), 27.5, 19600.0, 1700.0),
    "FR": ((-1.4, 0.72), 29.5, 20580.0, 3200.0),
}
TYRE_K = 200e3
MOUNT_C_PER_K = 0.01  # s: the source's mount damping c = 0.01·k (N·s/m from N/m)
DSR_MM = (-250.0, -370.0, -150.0)  # a chassis point (illustrative: the source gives none)
TORQUE_NM = 70.0  # the source drives a torque about body y at 2 × rpm/60 (max torque 70 N·m)


def dataset_a_13dof(method="auto"):
    elements = {}
    for name, (r, ang, k) in MOUNTS.items():
        k_mm = [v / 1e3 for v in k]
        elements[name] = {"body": "engine", "to": "chassis",
                          "point_mm": (ENGINE_CG + r).tolist(), "rates_n_per_mm": k_mm,
                          "angles_deg": list(ang),
                          "damping_n_s_per_mm": [MOUNT_C_PER_K * v for v in k_mm]}
    bodies = {
        "engine": {"mass_kg": 122.922, "cg_mm": ENGINE_CG.tolist(), "inertia_kg_m2": ENGINE_I,
                   "crank_axis": [0, 1, 0]},
        "chassis": {"mass_kg": 868, "cg_mm": [0, 0, 0], "inertia_kg_m2": [235, 920, 1000],
                    "dofs": ["z", "rx", "ry"]},
    }
    for w, ((x, y), m, ks, cs) in WHEELS.items():
        p = [x * 1e3, y * 1e3, 0.0]
        bodies[f"wheel_{w}"] = {"mass_kg": m, "cg_mm": p, "inertia_kg_m2": [1, 1, 1],
                                "dofs": ["z"]}
        elements[f"suspension_{w}"] = {"kind": "suspension", "body": "chassis",
                                       "to": f"wheel_{w}", "point_mm": p,
                                       "rates_n_per_mm": [20, 25, ks / 1e3],
                                       "damping_n_s_per_mm": [0, 0, cs / 1e3]}
        elements[f"tyre_{w}"] = {"kind": "tyre", "body": f"wheel_{w}", "point_mm": p,
                                 "rates_n_per_mm": [300, 150, TYRE_K / 1e3]}
    return from_dict({
        "bodies": bodies, "elements": elements,
        "damping": {"method": method},
        "excitation": {"idle_rpm": 1000, "order": 2,
                       "harmonics": [{"order": 2, "moment_n_m": [0, TORQUE_NM, 0]}]},
        "dsr": {"body": "chassis", "point_mm": list(DSR_MM), "direction": "z"},
    }, "dataset_a_13dof.yaml")


def independent_dataset_a_matrices():
    """M, K, C, F, DSR row of the 13-DOF model built here from the data alone.

    DOFs: engine x y z rx ry rz, chassis z rx ry, wheels FL RL RR FR z. A point at offset s
    from a CG moves t + θ × s (columns from np.cross); local axes from scipy's intrinsic ZYX
    Euler rotation Rz(ψ)Ry(θ)Rx(φ).
    """
    n = 13
    e = np.eye(3)

    def rigid_cols(s):  # 3 × 6: translation, then rotation about x, y, z
        return np.column_stack([e[0], e[1], e[2], *(np.cross(e[j], s) for j in range(3))])

    def engine_map(p):
        g = np.zeros((3, n))
        g[:, 0:6] = rigid_cols(p - ENGINE_CG * 1e-3)
        return g

    def chassis_map(p):
        g = np.zeros((3, n))
        g[:, 6:9] = rigid_cols(p)[:, [2, 3, 4]]  # z, rx, ry (chassis CG at the origin)
        return g

    def wheel_map(i):
        g = np.zeros((3, n))
        g[2, 9 + i] = 1.0
        return g

    K, C = np.zeros((n, n)), np.zeros((n, n))

    def add(L, R, k, c):
        nonlocal K, C
        K += L.T @ R @ np.diag(k) @ R.T @ L
        C += L.T @ R @ np.diag(c) @ R.T @ L

    for r, ang, k in MOUNTS.values():
        p = (ENGINE_CG + np.array(r)) * 1e-3
        R = Rotation.from_euler("ZYX", ang[::-1], degrees=True).as_matrix()
        add(engine_map(p) - chassis_map(p), R, np.array(k), MOUNT_C_PER_K * np.array(k))
    for i, ((x, y), _, ks, cs) in enumerate(WHEELS.values()):
        p = np.array([x, y, 0.0])
        add(chassis_map(p) - wheel_map(i), np.eye(3), [20e3, 25e3, ks], [0, 0, cs])
        add(wheel_map(i), np.eye(3), [300e3, 150e3, TYRE_K], [0, 0, 0])
    M = np.zeros((n, n))
    M[:3, :3] = 122.922 * np.eye(3)
    M[3:6, 3:6] = ENGINE_I
    M[6:9, 6:9] = np.diag([868, 235, 920])
    M[9:, 9:] = np.diag([m for _, m, _, _ in WHEELS.values()])
    F = np.zeros(n)
    F[4] = TORQUE_NM  # moment about y on the engine
    row = chassis_map(np.array(DSR_MM) * 1e-3)[2]
    return M, K, C, F, row


def dense_real_solve(M, K, C, F, w):
    """(K − ω²M + iωC)X = F as the real 2n system [[A, −B], [B, A]] (scipy, one ω)."""
    A, B = K - w**2 * M, w * C
    big = np.block([[A, -B], [B, A]])
    sol = scipy.linalg.solve(big, np.concatenate([F.real, F.imag]))
    n = len(F)
    return sol[:n] + 1j * sol[n:]


def test_scipy_euler_matches_the_declared_convention():
    # guard for the independent model above: both build Rz(ψ)·Ry(θ)·Rx(φ)
    ang = (12.0, -10.0, 90.0)
    R = Rotation.from_euler("ZYX", ang[::-1], degrees=True).as_matrix()
    assert np.allclose(R, rotation_matrix(np.radians(ang)), atol=1e-14)


def test_dataset_a_direct_solve_matches_independent_dense_solve():
    p = dataset_a_13dof()
    M, K, C, F, row = independent_dataset_a_matrices()
    dyn = dynamics(p)
    assert dyn.method == "direct"  # viscous dampers declared: auto picks the direct solve
    rpm = np.array([600.0, 680.0, 1000.0, 2500.0, 6000.0])  # includes a resonance (≈678 rpm)
    w = 2 * np.pi * 2 * rpm / 60
    ref = np.array([dense_real_solve(M, K, C, F, wi) for wi in w])
    (order, F_model), = excitation_vectors(p, 1000.0)
    assert order == 2.0 and np.allclose(F_model, F, rtol=0, atol=1e-12)
    for algorithm in ("eig", "lu"):
        X = direct_solve(dyn.M, dyn.K, dyn.C, dyn.H, w, F_model, algorithm=algorithm)
        assert np.abs(X - ref).max() <= 1e-9 * np.abs(ref).max()
    a_ref = -(w**2) * (ref @ row) * 1e3  # mm/s²
    assert np.allclose(dsr_row(p), row, rtol=0, atol=1e-15)
    sw = sweep(p, rpm)
    assert sw["per_order"][2.0] == pytest.approx(np.abs(a_ref), rel=1e-9)
    idle = dsr_idle(p)
    assert idle["method"] == "direct"
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(abs(a_ref[2]), rel=1e-9)
    assert idle["per_order"][0]["phase_deg"] == pytest.approx(
        math.degrees(np.angle(a_ref[2])), abs=1e-6)


def test_shipped_dataset_a_13dof_is_damped_as_the_source(problems_dir):
    # the shipped file against the independent model above (the source's viscous mount
    # dampers c = 0.01 s·k, its suspension dampers, undamped tyres, no hysteretic loss):
    # the forced response agrees over the sweep, 800 rpm and the ≈678 rpm resonance included
    p = load_problem(problems_dir / "nvhteam_13dof.yaml")
    M, K, C, F, row = independent_dataset_a_matrices()
    dyn = dynamics(p)
    assert not dyn.H.any()
    assert np.abs(dyn.C - C).max() <= 1e-12 * np.abs(C).max()
    rpm = np.array([600.0, 680.0, 800.0, 1000.0, 2500.0, 6000.0])
    w = 2 * np.pi * 2 * rpm / 60
    a_ref = -(w**2) * (np.array([dense_real_solve(M, K, C, F, wi) for wi in w]) @ row) * 1e3
    assert sweep(p, rpm)["dsr_acceleration_mm_s2"] == pytest.approx(np.abs(a_ref), rel=1e-9)


# -------------------------------------------------------------------- single DOF closed form

M1, K1, C1, F1 = 50.0, 2.0e5, 300.0, 120.0  # kg, N/m, N·s/m, N (test input)


def sdof(damping=None, **extra):
    el = {"body": "mass", "point_mm": [0, 0, 0], "rates_n_per_mm": [1, 1, K1 / 1e3],
          "damping_n_s_per_mm": [0, 0, C1 / 1e3]}
    if damping is not None:
        el.pop("damping_n_s_per_mm")
    return from_dict({
        "bodies": {"mass": {"mass_kg": M1, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                            "dofs": ["z"]}},
        "elements": {"spring": el},
        "damping": damping or {},
        "excitation": {"body": "mass", "idle_rpm": 600,
                       "harmonics": [{"order": 1, "force_n": [0, 0, F1]}]},
        "dsr": {"body": "mass", "point_mm": [0, 0, 0], "direction": "z"},
        **extra,
    })


def closed_form(w):
    """X = F/(k − mω² + icω): amplitude F/√((k − mω²)² + (cω)²), phase −atan2(cω, k − mω²)."""
    amp = F1 / np.sqrt((K1 - M1 * w**2) ** 2 + (C1 * w) ** 2)
    return amp, -np.arctan2(C1 * w, K1 - M1 * w**2)


def test_single_dof_direct_and_modal_match_closed_form():
    w = np.linspace(5.0, 200.0, 300)  # through resonance √(k/m) = 63.2 rad/s
    amp, phase = closed_form(w)
    p = sdof()
    dyn = dynamics(p)
    X = dyn.solve(w, np.array([F1]))[:, 0]
    assert np.abs(X) == pytest.approx(amp, rel=1e-12)
    assert np.angle(X) == pytest.approx(phase, abs=1e-12)
    zeta = C1 / (2 * math.sqrt(K1 * M1))  # the same damper as a modal ratio
    Xm = modal_solve([K1 / M1], [[1 / math.sqrt(M1)]], zeta, w, np.array([F1]))[:, 0]
    assert np.abs(Xm) == pytest.approx(amp, rel=1e-12)
    assert np.angle(Xm) == pytest.approx(phase, abs=1e-12)


def test_single_dof_idle_acceleration_and_phase():
    p = sdof()
    w = 2 * math.pi * 600 / 60
    amp, phase = closed_form(w)
    idle = dsr_idle(p)
    assert idle["frequency_hz"] == pytest.approx(10.0)  # order 1 × 600 rpm / 60
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(w**2 * amp * 1e3, rel=1e-12)
    # a = −ω²X: phase of X plus 180°
    assert math.radians(idle["per_order"][0]["phase_deg"]) == pytest.approx(
        math.remainder(phase + math.pi, 2 * math.pi), abs=1e-12)


def test_hysteretic_single_dof():
    # K(1 + iη): X = F/(k(1 + iη) − mω²) (closed form)
    eta = 0.08
    p = sdof(damping={"loss_factor": eta})
    w = np.array([30.0, 63.0, 90.0])
    X = dynamics(p).solve(w, np.array([F1]))[:, 0]
    assert X == pytest.approx(F1 / (K1 * (1 + 1j * eta) - M1 * w**2), rel=1e-12)


# ------------------------------------------------------------- modal vs direct, truncation

def six_dof(damping, method="auto"):
    return from_dict({
        "bodies": {"engine": {"mass_kg": 122.922, "cg_mm": ENGINE_CG.tolist(),
                              "inertia_kg_m2": ENGINE_I, "crank_axis": [0, 1, 0]}},
        "elements": {name: {"body": "engine", "point_mm": (ENGINE_CG + r).tolist(),
                            "rates_n_per_mm": [v / 1e3 for v in k], "angles_deg": list(a),
                            **damping.get(name, {})}
                     for name, (r, a, k) in MOUNTS.items()},
        "damping": {**damping.get("global", {}), "method": method},
        "excitation": {"idle_rpm": 1000, "order": 2, "engine": {
            "cylinders": 4, "reciprocating_mass_kg": 0.5, "crank_radius_mm": 40,
            "conrod_length_mm": 140, "cylinder_spacing_mm": 88, "torque_fluctuation_n_m": 60}},
        "dsr": {"body": "engine", "point_mm": [-800, 0, 300], "direction": "z"},
    })


def test_modal_superposition_equals_direct_with_all_modes():
    modal_only = {"global": {"modal_ratio": 0.05}}
    pm, pd = six_dof(modal_only, "modal"), six_dof(modal_only, "direct")
    assert dynamics(six_dof(modal_only)).method == "modal"  # auto: only modal damping
    rpm = np.linspace(300, 6000, 400)  # crosses every mode (7.5–22.6 Hz) at order 2
    sm, sd = sweep(pm, rpm), sweep(pd, rpm)
    assert (sm["method"], sd["method"]) == ("modal", "direct")
    rel = np.abs(sm["per_order"][2.0] - sd["per_order"][2.0]) / sd["per_order"][2.0]
    assert rel.max() <= 1e-8
    # complex responses too, and the modal damping matrix is the one direct_solve used
    dyn = dynamics(pm)
    w = 2 * np.pi * 2 * rpm / 60
    F = excitation_vectors(pm, 1000)[0][1]
    Xm = modal_solve(dyn.modes.eigenvalues, dyn.modes.shapes, 0.05, w, F)
    Cz = modal_damping_matrix(dyn.M, dyn.modes.eigenvalues, dyn.modes.shapes, 0.05)
    Xd = direct_solve(dyn.M, dyn.K, Cz, None, w, F)
    assert np.abs(Xm - Xd).max() <= 1e-8 * np.abs(Xd).max()


def test_modal_truncation_error_decreases_as_modes_are_added():
    p = six_dof({"global": {"modal_ratio": 0.03}})
    dyn = dynamics(p)
    lam, phi = dyn.modes.eigenvalues, dyn.modes.shapes
    w = 2 * np.pi * np.array([9.0, 14.0, 30.0])
    F = excitation_vectors(p, 1000)[0][1]
    full = modal_solve(lam, phi, 0.03, w, F)
    # error in the mass norm ‖X − X_m‖_M, X_m the lowest m modes: Σ_{r>m} |η_r|² by
    # M-orthogonality, so it can only fall; with a generic force it falls strictly
    errs = []
    for m in range(1, 7):
        d = full - modal_solve(lam, phi, 0.03, w, F, n_modes=m)
        errs.append(np.sqrt(np.einsum("fi,ij,fj->", d.conj(), dyn.M, d).real))
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs
    assert errs[-1] <= 1e-12 * errs[0]


def test_non_proportional_damping_reports_the_direct_reference():
    damp = {"mount_1": {"damping_n_s_per_mm": [0.0, 0.0, 2.0]}}  # one damper: not proportional
    modal, direct = dsr_idle(six_dof(damp, "modal")), dsr_idle(six_dof(damp, "direct"))
    assert modal["method"] == "modal" and modal["reference_method"] == "direct"
    assert modal["direct_dsr_acceleration_mm_s2"] == pytest.approx(
        direct["dsr_acceleration_mm_s2"], rel=1e-12)
    assert "direct_dsr_acceleration_mm_s2" not in direct
    assert direct["reference_method"] == "direct"


def test_uniform_loss_factor_is_proportional_and_modal_is_exact():
    # H = ηK is diagonal in the modes: modal superposition with η_r = η is exact
    p = six_dof({"global": {"loss_factor": 0.1}}, "modal")
    idle = dsr_idle(p)
    assert idle["reference_method"] == "modal"
    ref = dsr_idle(six_dof({"global": {"loss_factor": 0.1}}, "direct"))
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(ref["dsr_acceleration_mm_s2"],
                                                           rel=1e-10)


def test_idle_headline_is_rss_of_orders_each_from_its_own_solve():
    p = six_dof({"global": {"loss_factor": 0.05}})
    p3 = from_dict({**p.raw, "excitation": {**p.raw["excitation"], "harmonics": [
        {"order": 1, "force_n": [0, 0, 30]}, {"order": 4, "moment_n_m": [5, 0, 0]}]}})
    idle = dsr_idle(p3)
    dyn = dynamics(p3)
    row = dsr_row(p3)
    amps = []
    for order, F in excitation_vectors(p3, 1000):  # independent: LU solve per order
        w = 2 * np.pi * order * 1000 / 60
        X = np.linalg.solve(dyn.K + 1j * dyn.H - w**2 * dyn.M, F)
        amps.append(w**2 * abs(row @ X) * 1e3)
    assert [e["order"] for e in idle["per_order"]] == [1.0, 2.0, 4.0]
    assert [e["dsr_acceleration_mm_s2"] for e in idle["per_order"]] == pytest.approx(amps,
                                                                                     rel=1e-10)
    assert idle["dsr_acceleration_mm_s2"] == pytest.approx(math.sqrt(sum(a * a for a in amps)),
                                                           rel=1e-10)


def test_modal_participation_sums_to_the_response():
    idle = dsr_idle(six_dof({"mount_2": {"damping_n_s_per_mm": [0.5, 0.1, 0.3]}}))
    part = idle["per_order"][0]["participation"]
    assert sum(m["share_percent"] for m in part) == pytest.approx(100.0, abs=1e-8)
    assert len(part) == 6
    assert idle["top_modes"]["modes"][0] == part[0]  # largest contribution first
    assert part[0]["magnitude_mm_s2"] >= part[-1]["magnitude_mm_s2"]


def test_element_forces_balance_the_equation_of_motion():
    # Σ_e (AᵀL)ᵀ f_e = (K(1 + iη) + iωC)X = F + ω²MX for the forces elements pass to ground
    damp = {"mount_1": {"damping_n_s_per_mm": [0.3, 0.2, 0.9], "loss_factor": 0.2},
            "global": {"loss_factor": 0.05}}
    p = six_dof(damp)
    dyn = dynamics(p)
    (order, F), = excitation_vectors(p, 1000)
    w = 2 * np.pi * order * 1000 / 60
    X = dyn.solve(np.array([w]), F)[0]
    forces = element_forces(p.system, X, omega=w)
    total = sum(element_deflection_map(p.system, e).T @ forces[e.name]
                for e in p.system.elements)
    assert np.abs(total - (F + w**2 * dyn.M @ X)).max() <= 1e-10 * np.abs(F).max()
    # static: the elastic force k·u only
    f_static = element_forces(p.system, X.real)
    e1 = p.system.element("mount_1")
    assert f_static["mount_1"] == pytest.approx(
        np.array(e1.rates) * (element_deflection_map(p.system, e1) @ X.real), rel=1e-14)


def test_direct_eig_falls_back_for_a_defective_undamped_free_mode():
    # a free mass (rigid-body mode, no damping): the first-order form has a Jordan block at 0
    M = np.diag([2.0, 3.0])
    K = np.array([[0.0, 0.0], [0.0, 5e4]])
    w = np.linspace(1.0, 300.0, 50)
    F = np.array([1.0, 2.0])
    X_eig = direct_solve(M, K, None, None, w, F, algorithm="eig")
    X_ref = np.array([np.linalg.solve(K - wi**2 * M, F) for wi in w])
    assert np.abs(X_eig - X_ref).max() <= 1e-10 * np.abs(X_ref).max()


def test_point_row_is_rigid_body_kinematics():
    p = six_dof({})
    row = point_row(p.system, "engine", [0.0, 0.0, 0.0], "z")
    s = -ENGINE_CG * 1e-3  # the origin seen from the engine CG
    # z displacement of the point: z + rx·s_y − ry·s_x (t + θ × s)
    assert row == pytest.approx([0, 0, 1, s[1], -s[0], 0], abs=1e-15)
    with pytest.raises(ValueError, match="direction"):
        point_row(p.system, "engine", [0, 0, 0], "rz")


# ------------------------------------------------------------------------- invalid inputs

def test_dsr_on_a_missing_body_is_an_error():
    raw = sdof().raw
    with pytest.raises(ProblemError, match=r"dsr\.body: 'chassis'.*expected a body name"):
        from_dict({**raw, "dsr": {"body": "chassis", "point_mm": [0, 0, 0]}})


def test_dsr_point_far_from_its_body_is_an_error():
    raw = sdof().raw
    with pytest.raises(ProblemError, match=r"dsr\.point_mm.*from the CG of body 'mass'"):
        from_dict({**raw, "dsr": {"body": "mass", "point_mm": [4500, 0, 0]}})  # 4.5 m


def test_negative_damping_is_an_error():
    raw = sdof().raw
    bad = {**raw, "elements": {"spring": {**raw["elements"]["spring"],
                                          "damping_n_s_per_mm": [0, 0, -0.3]}}}
    with pytest.raises(ProblemError, match=r"elements\.spring\.damping_n_s_per_mm\[2\]"):
        from_dict(bad)
    with pytest.raises((ProblemError, ProblemErrors), match=r"damping\.modal_ratio"):
        from_dict({**raw, "damping": {"modal_ratio": -0.02}})
    with pytest.raises(ProblemError, match=r"damping\.loss_factor"):
        from_dict({**raw, "damping": {"loss_factor": -0.1}})


def test_missing_dsr_or_excitation_names_the_key():
    raw = sdof().raw
    no_dsr = from_dict({k: v for k, v in raw.items() if k != "dsr"})
    with pytest.raises(ProblemError, match=r": dsr: .*`dsr` section"):
        dsr_row(no_dsr)
    no_ex = from_dict({k: v for k, v in raw.items() if k != "excitation"})
    with pytest.raises(ProblemError, match=r": excitation: .*`excitation` section"):
        sweep(no_ex)


def test_rigid_base_without_dsr_gives_the_mount_forces():
    """No `dsr` point (an engine on a rigid base): dsr_idle and sweep give the transmitted
    force, the 1-DOF closed form |k·X| = k·F/√((k − mω²)² + (cω)²) of the spring alone (its
    viscous part is in `element_forces` too: |k + icω|·|X|), and no DSR values."""
    raw = sdof().raw
    no_dsr = from_dict({k: v for k, v in raw.items() if k != "dsr"})
    idle = dsr_idle(no_dsr)
    assert idle["dsr_acceleration_mm_s2"] is None and idle["dsr"] is None
    w = 2 * np.pi * 600 / 60
    amp, _ = closed_form(w)
    expected = abs(K1 + 1j * C1 * w) * amp
    assert idle["mount_force_n"]["spring"][2] == pytest.approx(expected, rel=1e-9)
    sw = sweep(no_dsr, rpm=[600.0, 900.0])
    assert sw["dsr_acceleration_mm_s2"] is None and sw["orders"] == [1.0]
    assert sw["mount_force_n"]["spring"][0, 2] == pytest.approx(expected, rel=1e-9)


def test_new_stiffness_without_rates_is_refused_when_loss_factors_exist():
    p = six_dof({"global": {"loss_factor": 0.05}})
    K = dynamics(p).K
    with pytest.raises(ValueError, match="hysteretic"):
        dsr_idle(p, stiffness=2 * K)
    # with rates the hysteretic matrix follows the design: doubling every rate doubles K, H
    rates = {e.name: 2 * np.array(e.rates) for e in p.system.elements}
    a = dsr_idle(p, stiffness=2 * K, rates=rates)
    b = dsr_idle(p, rates=rates)
    assert a["dsr_acceleration_mm_s2"] == pytest.approx(b["dsr_acceleration_mm_s2"], rel=1e-12)
    assert b["dsr_acceleration_mm_s2"] != pytest.approx(dsr_idle(p)["dsr_acceleration_mm_s2"],
                                                        rel=1e-3)
