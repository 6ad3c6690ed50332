"""Engine excitation: orders, closed-form magnitudes, phases and the generalised force."""

import math

import numpy as np
import pytest
from mountopt.model import units
from mountopt.model.excitation import (
    excitation_sweep,
    excitation_vectors,
    generalized_force,
    harmonics_at,
    orders,
)
from mountopt.model.problem import ProblemError, from_dict

M_REC, R_MM, L_MM, S_MM = 0.42, 38.0, 135.0, 82.0  # plausible small-engine data (test input)


def engine_problem(cylinders=3, crank_axis=(0, 1, 0), cylinder_axis=(0, 0, 1), t_gas=0.0,
                   harmonics=(), body_dofs=None):
    body = {"mass_kg": 110, "cg_mm": [0, 0, 0], "inertia_kg_m2": [4, 3.5, 4.2],
            "crank_axis": list(crank_axis)}
    if body_dofs:
        body["dofs"] = body_dofs
    return from_dict({
        "bodies": {"engine": body},
        "elements": {f"m{j}": {"body": "engine", "point_mm": p, "rates_n_per_mm": [100, 90, 150]}
                     for j, p in enumerate([[200, 300, 100], [-200, 300, 100], [0, -300, 50]])},
        "excitation": {"idle_rpm": 850, "engine": {
            "cylinders": cylinders, "reciprocating_mass_kg": M_REC, "crank_radius_mm": R_MM,
            "conrod_length_mm": L_MM, "cylinder_spacing_mm": S_MM,
            "torque_fluctuation_n_m": t_gas, "cylinder_axis": list(cylinder_axis)},
            "harmonics": list(harmonics)},
    })


def by_source(harmonics, word):
    found = [h for h in harmonics if word in h.source]
    assert len(found) == 1, [h.source for h in harmonics]
    return found[0]


def omega(rpm):
    return 2 * math.pi * rpm / 60


# ---- exact slider-crank kinematics, sampled over one revolution (independent of the model)

def piston_x(theta, r, l):
    """Piston distance from the crank centre, exact: r cos θ + √(l² − r² sin² θ)."""
    return r * np.cos(theta) + np.sqrt(l**2 - (r * np.sin(theta)) ** 2)


def derivatives(f, theta, h=1e-4):
    return ((f(theta + h) - f(theta - h)) / (2 * h),
            (f(theta + h) - 2 * f(theta) + f(theta - h)) / h**2)


def harmonic_phasor(signal, theta, n):
    """X_n with signal ≈ Σ Re(X_n e^{inθ}) (θ uniform over one revolution)."""
    return 2.0 * np.mean(signal * np.exp(-1j * n * theta))


THETA = np.linspace(0, 4 * np.pi, 4096, endpoint=False)  # two revolutions: half orders too


def test_idle_frequency_of_the_paper():
    # paper.md / datasets.md: 850 rpm idle, 1st order → 850/60 = 14.17 Hz
    assert units.rpm_to_hz(850, 1) == pytest.approx(14.1667, abs=1e-4)
    assert engine_problem().excitation_hz == pytest.approx(850 / 60)  # default order 1


def test_inline3_orders_and_closed_form_couples():
    p = engine_problem(3, t_gas=25.0)
    rpm = 3000.0
    h = harmonics_at(p, rpm)
    w2 = omega(rpm) ** 2
    r, lam, s = R_MM * 1e-3, R_MM / L_MM, S_MM * 1e-3
    # no shaking force of order 1 or 2 in an inline 3 (120° throws)
    assert not [x for x in h if "force" in x.source]
    primary = by_source(h, "primary rocking couple")
    secondary = by_source(h, "secondary rocking couple")
    # closed form: primary couple √3·m·r·ω²·s, secondary √3·m·r·ω²·(r/l)·s
    assert np.linalg.norm(primary.moment) == pytest.approx(math.sqrt(3) * M_REC * r * w2 * s,
                                                           rel=1e-12)
    assert np.linalg.norm(secondary.moment) == pytest.approx(
        math.sqrt(3) * M_REC * r * w2 * lam * s, rel=1e-12)
    assert (primary.order, secondary.order) == (1.0, 2.0)
    # rocking couple about crank × cylinder axis = y × z = x
    for c in (primary, secondary):
        assert np.abs(c.moment[1:]).max() < 1e-12 * np.abs(c.moment).max()
        assert not np.any(c.force)
    # firing order 1.5: the declared gas-torque amplitude about the crank axis (y)
    gas = by_source(h, "gas torque")
    assert gas.order == 1.5
    assert np.abs(gas.moment) == pytest.approx([0, 25.0, 0], abs=1e-12)
    assert orders(p) == [1.0, 1.5, 2.0]


def test_inline3_couple_phasor_matches_exact_slider_crank():
    # independent: block force of cylinder k is −m·ẍ along the bore (exact kinematics), at
    # position z_k = (k − 1)·s on the crank axis; the couple's 1st harmonic is exact (the
    # slider-crank x(θ) has no odd harmonic beyond cos θ), the 2nd matches to O(λ²).
    p = engine_problem(3)
    rpm = 2000.0
    w = omega(rpm)
    r, l, s = R_MM * 1e-3, L_MM * 1e-3, S_MM * 1e-3
    throws = np.radians([0, 240, 120])
    couple_x = np.zeros_like(THETA)
    for k, phi in enumerate(throws):
        _, x2 = derivatives(lambda t, phi=phi: piston_x(t - phi, r, l), THETA)
        couple_x += (k - 1) * s * (-M_REC * w**2 * x2)  # moment about y × z = x
    h = harmonics_at(p, rpm)
    x1 = harmonic_phasor(couple_x, THETA, 1)
    x2 = harmonic_phasor(couple_x, THETA, 2)
    assert by_source(h, "primary rocking couple").moment[0] == pytest.approx(x1, rel=1e-6)
    lam = r / l
    assert abs(by_source(h, "secondary rocking couple").moment[0] - x2) < lam**2 / 2 * abs(x2)


def test_inline4_secondary_force_and_torque_closed_form():
    t_gas = 40.0
    p = engine_problem(4, t_gas=t_gas)
    rpm = 1800.0
    w2 = omega(rpm) ** 2
    r, lam = R_MM * 1e-3, R_MM / L_MM
    h = harmonics_at(p, rpm)
    assert all(x.order == 2.0 for x in h), [(x.order, x.source) for x in h]
    # closed form: secondary vertical shaking force 4·m·r·ω²·(r/l) along the bore (z)
    f = by_source(h, "secondary shaking force")
    assert np.abs(f.force) == pytest.approx([0, 0, 4 * M_REC * r * w2 * lam], rel=1e-12)
    assert not [x for x in h if "couple" in x.source]  # flat crank: couples cancel
    # 2nd-order torque: gas T_g sin 2θ and inertia −2·m·r²·ω²·sin 2θ oppose (closed form)
    _, F = excitation_vectors(p, rpm)[0]
    assert abs(F[4]) == pytest.approx(abs(t_gas - 2 * M_REC * r**2 * w2), rel=1e-12)
    assert np.abs(F[[3, 5]]).max() == 0.0


def test_inline4_inertia_torque_matches_exact_slider_crank():
    # independent: crankshaft inertia torque of one cylinder −m·ω²·x'·x'' (energy balance at
    # constant speed), exact kinematics, four cylinders at 0/180/180/0°; the block feels minus
    # it. The model keeps the leading term of the 2nd harmonic: agreement to O(λ²).
    p = engine_problem(4)
    rpm = 4000.0
    w = omega(rpm)
    r, l = R_MM * 1e-3, L_MM * 1e-3
    torque = np.zeros_like(THETA)
    for phi in np.radians([0, 180, 180, 0]):
        x1, x2 = derivatives(lambda t, phi=phi: piston_x(t - phi, r, l), THETA)
        torque += -M_REC * w**2 * x1 * x2
    block = -harmonic_phasor(torque, THETA, 2)
    model = by_source(harmonics_at(p, rpm), "inertia torque").moment[1]
    lam = r / l
    assert abs(model - block) < lam**2 * abs(block)
    assert abs(model) == pytest.approx(2 * M_REC * r**2 * w**2, rel=1e-12)


def test_couple_axis_is_perpendicular_to_crank_and_bore():
    a = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    p = engine_problem(3, crank_axis=a, cylinder_axis=(0, 0, 1))
    m = by_source(harmonics_at(p, 1000), "primary rocking couple").moment
    axis = np.cross(a, [0, 0, 1])
    # |m · axis| = |m|: the couple lies along crank × bore
    assert abs(np.vdot(axis, m)) == pytest.approx(np.linalg.norm(m), rel=1e-12)


def test_amplitudes_grow_with_rpm_squared_and_explicit_harmonics_do_not():
    p = engine_problem(3, harmonics=[{"order": 1, "force_n": [0, 0, 10], "phase_deg": 90}])
    h1, h2 = harmonics_at(p, 1000), harmonics_at(p, 2000)
    c1 = by_source(h1, "primary rocking couple").moment
    c2 = by_source(h2, "primary rocking couple").moment
    assert np.linalg.norm(c2) == pytest.approx(4 * np.linalg.norm(c1), rel=1e-12)
    e1, e2 = by_source(h1, "harmonics[0]"), by_source(h2, "harmonics[0]")
    # phasor 10·e^{i90°} = 10i at every rpm
    assert e1.force[2] == pytest.approx(10j) and e2.force[2] == pytest.approx(10j)


def test_same_order_harmonics_are_summed():
    extra = {"order": 1, "moment_n_m": [3, 0, 0]}
    p = engine_problem(3, harmonics=[extra])
    vec = dict(excitation_vectors(p, 1500))
    couple = by_source(harmonics_at(p, 1500), "primary rocking couple").moment
    assert vec[1.0][3] == pytest.approx(couple[0] + 3.0)
    # the vectorised sweep gives the same vectors as the per-rpm call
    sweep = {o: F for o, F, _ in excitation_sweep(p, [900, 1500])}
    assert np.allclose(sweep[1.0][1], vec[1.0], rtol=1e-14, atol=0)


def test_generalized_force_drops_missing_dofs():
    p = engine_problem(3, body_dofs=["z", "rx", "ry"])
    q = generalized_force(p.system, "engine", [1, 2, 3], [4, 5, 6])
    assert q.tolist() == [3, 4, 5]  # virtual work on z, rx, ry only


def test_engine_excitation_needs_a_crank_axis():
    raw = engine_problem().raw
    raw["bodies"]["engine"].pop("crank_axis")
    with pytest.raises(ProblemError, match=r"bodies\.engine\.crank_axis"):
        from_dict(raw)


def test_bore_parallel_to_crank_axis_is_rejected():
    with pytest.raises(ProblemError, match=r"excitation\.engine\.cylinder_axis"):
        engine_problem(cylinder_axis=(0, 2, 0))
    with pytest.raises(ProblemError, match=r"excitation\.engine\.cylinder_axis"):
        engine_problem(cylinder_axis=(0, 0, 0))


def test_excitation_without_forces_is_reported():
    raw = engine_problem().raw
    raw["excitation"].pop("engine")
    p = from_dict(raw)
    with pytest.raises(ProblemError, match=r"excitation\.engine.*excitation\.harmonics"):
        harmonics_at(p, 850)
