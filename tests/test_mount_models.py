"""Closed-form mount models (fractional Zener, inertia-track hydromount) against their closed
forms and an independent solve of the hydromount's lumped equations; the models through the
response and the self-consistent modes."""

import copy
import math

import numpy as np
import pytest
import scipy.optimize
from mountopt.model.dynamic_modes import self_consistent_modes
from mountopt.model.loads import static_axis_ratios
from mountopt.model.mount_models import FractionalZener, Hydromount
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict
from mountopt.model.response import dsr_idle


def loss_peak(law, lo_hz, hi_hz):
    """(f, η) at the loss factor's maximum, by a bounded scalar search on log f."""
    def neg_eta(logf):
        k = law.factor(math.exp(logf))
        return -k.imag / k.real

    r = scipy.optimize.minimize_scalar(neg_eta, bounds=(math.log(lo_hz), math.log(hi_hz)),
                                       method="bounded", options={"xatol": 1e-12})
    return math.exp(r.x), -r.fun


def test_standard_linear_solid_loss_peak():
    # α = 1: η peaks at Ω = √(s₀/s∞) with η_max = (s∞ − s₀)/(2√(s₀s∞)) (Lakes 2009, §2.6)
    s0, s_inf, fr = 1.0, 1.8, 20.0
    f, eta = loss_peak(FractionalZener(s0, s_inf, fr, 1.0), 0.1, 1e4)
    assert f == pytest.approx(fr * math.sqrt(s0 / s_inf), rel=1e-6)
    assert eta == pytest.approx((s_inf - s0) / (2 * math.sqrt(s0 * s_inf)), rel=1e-9)


def test_fractional_zener_loss_peak_and_limits():
    # Pritz 1996 (J. Sound Vib. 195, 103): η_max = (s∞ − s₀) sin(απ/2) / (2√(s₀s∞) +
    # (s₀ + s∞) cos(απ/2)) at Ω = (s₀/s∞)^(1/2α)
    s0, s_inf, fr, a = 1.0, 2.5, 30.0, 0.6
    law = FractionalZener(s0, s_inf, fr, a)
    f, eta = loss_peak(law, 0.01, 1e4)
    assert f == pytest.approx(fr * (s0 / s_inf) ** (1 / (2 * a)), rel=1e-6)
    c, s = math.cos(a * math.pi / 2), math.sin(a * math.pi / 2)
    assert eta == pytest.approx((s_inf - s0) * s / (2 * math.sqrt(s0 * s_inf) + (s0 + s_inf) * c),
                                rel=1e-9)
    assert law.factor(0.0) == s0
    assert law.factor(1e12 * fr) == pytest.approx(s_inf, rel=1e-6)  # (iΩ)^-α → 0 as Ω^-0.6


# hydromount, physical lumped parameters (test input, SI): piston area, chamber compliances,
# track inertance and resistance, main rubber spring
A_P, C1, C2, INERT, RES = 4.0e-3, 8.0e-11, 2.0e-9, 3.3e6, 1.0e8
K_R, ETA_R, K_REF = 2.0e5, 0.1, 2.5e5  # N/m; K_REF the element's rate at scale 1


def lumped_dynamic_stiffness(f_hz):
    """K* by solving C₁p₁ = A_p·x − V, C₂p₂ = V, (iω)²I·V + iωR·V = p₁ − p₂ for x = 1 at each
    frequency (unknowns V, p₁, p₂), then F = k_r(1 + iη_r) + A_p·p₁."""
    out = []
    for f in np.atleast_1d(f_hz):
        s = 2j * math.pi * f
        a = np.array([[1.0, C1, 0.0], [-1.0, 0.0, C2], [INERT * s**2 + RES * s, -1.0, 1.0]])
        v, p1, _ = np.linalg.solve(a, np.array([A_P, 0.0, 0.0], dtype=complex))
        out.append(K_R * (1 + 1j * ETA_R) + A_P * p1)
    return np.array(out)


def hydromount_law():
    wt = math.sqrt((1 / C1 + 1 / C2) / INERT)
    return Hydromount(rubber_scale=K_R / K_REF, rubber_loss_factor=ETA_R,
                      fluid_scale=A_P**2 / C1 / K_REF, compliance_ratio=C2 / (C1 + C2),
                      track_hz=wt / (2 * math.pi), track_damping_ratio=RES / (2 * INERT * wt))


def test_hydromount_matches_its_lumped_equations():
    law = hydromount_law()
    f = np.geomspace(0.5, 200.0, 60)
    assert K_REF * law.factor(f) == pytest.approx(lumped_dynamic_stiffness(f), rel=1e-10)
    # limits: static k_r + A_p²/(C₁ + C₂) (the chambers in series), track blocked k_r + A_p²/C₁
    assert K_REF * law.factor(0.0).real == pytest.approx(K_R + A_P**2 / (C1 + C2), rel=1e-12)
    assert K_REF * law.factor(1e6).real == pytest.approx(K_R + A_P**2 / C1, rel=1e-6)
    # the damping peak sits near the track resonance (a hydromount's tuning, here ~10 Hz)
    f_peak, eta = loss_peak(law, 1.0, 100.0)
    assert 0.7 * law.track_hz < f_peak < 1.5 * law.track_hz and eta > 0.5


# the decoupler's fluid path (test input, SI): a light plate's inertance and resistance
INERT_D, RES_D = 2.0e4, 2.0e6


def lumped_with_decoupler(f_hz):
    """K* with a decoupler path in parallel with the track: unknowns V_t, V_d, p₁, p₂ from
    C₁p₁ = A_p·x − V_t − V_d, C₂p₂ = V_t + V_d, Z_t·V_t = p₁ − p₂, Z_d·V_d = p₁ − p₂,
    Z = (iω)²I + iωR, for x = 1; F = k_r(1 + iη_r) + A_p·p₁."""
    out = []
    for f in np.atleast_1d(f_hz):
        s = 2j * math.pi * f
        a = np.array([[1.0, 1.0, C1, 0.0], [-1.0, -1.0, 0.0, C2],
                      [INERT * s**2 + RES * s, 0.0, -1.0, 1.0],
                      [0.0, INERT_D * s**2 + RES_D * s, -1.0, 1.0]])
        _, _, p1, _ = np.linalg.solve(a, np.array([A_P, 0.0, 0.0, 0.0], dtype=complex))
        out.append(K_R * (1 + 1j * ETA_R) + A_P * p1)
    return np.array(out)


def decoupler_law(inert_d=INERT_D, res_d=RES_D):
    track = hydromount_law()
    wd = math.sqrt((1 / C1 + 1 / C2) / inert_d)
    return Hydromount(track.rubber_scale, track.rubber_loss_factor, track.fluid_scale,
                      track.compliance_ratio, track.track_hz, track.track_damping_ratio,
                      decoupler_hz=wd / (2 * math.pi),
                      decoupler_damping_ratio=res_d / (2 * inert_d * wd))


def test_a_decoupler_matches_its_lumped_equations_and_limits():
    law, track = decoupler_law(), hydromount_law()
    f = np.geomspace(0.5, 400.0, 80)
    assert K_REF * law.factor(f) == pytest.approx(lumped_with_decoupler(f), rel=1e-10)
    # static and high-frequency limits are the track's (the chambers in series; both paths
    # blocked by their inertia)
    assert law.factor(0.0).real == pytest.approx(track.factor(0.0).real, rel=1e-12)
    assert law.factor(1e7) == pytest.approx(track.factor(1e7), rel=1e-6)
    # a blocked decoupler (inertance and resistance ×1e12) is the track alone (the leak through
    # it is of order Z_t/Z_d ≈ 1e-12 · I_t/I_d ≈ 2e-10)
    blocked = decoupler_law(INERT_D * 1e12, RES_D * 1e12)
    assert blocked.factor(f) == pytest.approx(track.factor(f), rel=1e-8)
    # the open plate short-circuits the track: the damping peak near the track falls well
    # below the track-alone one, and the rate there stays near the static one
    _, eta_track = loss_peak(track, 1.0, 100.0)
    _, eta_open = loss_peak(law, 1.0, 0.5 * law.decoupler_hz)
    assert eta_open < 0.5 * eta_track
    # the derivative the self-consistent Newton and the implicit gradient use
    for fi in (0.0, 3.0, track.track_hz, 40.0, law.decoupler_hz, 300.0):
        h = 1e-6 * max(fi, 1.0)
        fd = (law.factor(fi + h).real - law.factor(max(fi - h, 0.0)).real) / \
            (fi + h - max(fi - h, 0.0))
        assert law.real_slope(fi) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_the_casadi_real_part_of_a_decoupler_is_the_numpy_one():
    import casadi as ca
    from mountopt.optim.dynamic_nlp import real_factor_expr

    law = decoupler_law()
    f = ca.MX.sym("f")
    fun = ca.Function("re", [f], [real_factor_expr(law, f)])
    for fi in (0.0, 1.0, 9.7, 55.0, 250.0):
        assert float(fun(fi)) == pytest.approx(law.factor(fi).real, rel=1e-12)


def test_a_decoupler_needs_both_keys():
    spec = hydromount_spec()
    spec["hydromount"]["decoupler_hz"] = 120.0
    with pytest.raises((ProblemError, ProblemErrors), match="decoupler_damping_ratio"):
        four_mounts(spec)


def four_mounts(dynamic, **extra_el):
    el = {"body": "engine", "rates_n_per_mm": [120.0, 90.0, 250.0], "loss_factor": 0.1,
          "dynamic": dynamic, **extra_el}
    return from_dict({
        "bodies": {"engine": {"mass_kg": 150.0, "cg_mm": [0, 0, 500],
                              "inertia_kg_m2": [4.0, 6.0, 7.0], "crank_axis": [0, 1, 0]}},
        "elements": {f"m{i}": {**el, "point_mm": [x, y, 500]}
                     for i, (x, y) in enumerate([(250, 200), (250, -200), (-250, 200),
                                                 (-250, -200)])},
        "excitation": {"body": "engine", "idle_rpm": 900,
                       "harmonics": [{"order": 1, "force_n": [0, 0, 300.0]}]},
        "load_cases": {"body": "engine", "static_ratio": 0.7,
                       "cases": {"weight": {"accel_g": [0, 0, -1]}}},
    }, "mounts.yaml")


def hydromount_spec():
    law = hydromount_law()
    return {"hydromount": {"rubber_scale": law.rubber_scale,
                           "rubber_loss_factor": law.rubber_loss_factor,
                           "fluid_scale": law.fluid_scale,
                           "compliance_ratio": law.compliance_ratio,
                           "track_hz": law.track_hz,
                           "track_damping_ratio": law.track_damping_ratio},
            "axes": ["w"]}


def test_hydromounts_through_modes_response_and_static_rates():
    p = four_mounts(hydromount_spec())
    law, kw, mass = hydromount_law(), 250e3, 150.0
    # bounce (pure z) solves (2πf)²m = 4·k_w·Re K*(f)/k (one root in 1–60 Hz here)
    def residual(f):
        return (2 * math.pi * f) ** 2 * mass - 4 * kw * law.factor(f).real

    grid = np.linspace(1.0, 60.0, 2000)
    assert np.count_nonzero(np.diff(np.sign([residual(f) for f in grid]))) == 1
    f_ref = scipy.optimize.brentq(residual, 1.0, 60.0, xtol=1e-14)
    sc = self_consistent_modes(p.system)
    j = sc.modes.dominant_dofs.index("engine.z")
    assert sc.modes.frequencies_hz[j] == pytest.approx(f_ref, rel=1e-6)
    # idle mount force |K*·F/(4K* − mω²)| with K* = K*(f_idle), along w
    f_idle, force = 15.0, 300.0
    k = kw * law.factor(f_idle)
    w = 2 * math.pi * f_idle
    got = dsr_idle(p)["mount_force_n"]["m0"][2]
    assert got == pytest.approx(abs(k * force / (4 * k - mass * w**2)), rel=1e-6)
    # static: the law at 0 Hz on w; the file-wide 0.7 on u and v
    assert static_axis_ratios(p)["m0"] == pytest.approx([0.7, 0.7, law.factor(0).real])


@pytest.mark.parametrize("dynamic, path, words", [
    ({"table": [[0, 1, 0.1]], "fractional": {"static_scale": 1, "high_scale": 2,
                                             "f_relax_hz": 10, "alpha": 0.5}},
     "elements.m0.dynamic", "exactly one of table, fractional, hydromount, got table, "
     "fractional"),
    ({"axes": ["w"]}, "elements.m0.dynamic", "exactly one of"),
    ({"fractional": {"static_scale": 2, "high_scale": 1, "f_relax_hz": 10, "alpha": 0.5}},
     "elements.m0.dynamic.fractional", "high_scale > static_scale"),
    ({"fractional": {"static_scale": 1, "high_scale": 2, "f_relax_hz": 10, "alpha": 1.5}},
     "elements.m0.dynamic.fractional.alpha", "less than or equal to 1"),
    ({"hydromount": {**hydromount_spec()["hydromount"], "compliance_ratio": 1.0}},
     "elements.m0.dynamic.hydromount.compliance_ratio", "less than 1"),
])
def test_bad_models_name_the_key(dynamic, path, words):
    data = copy.deepcopy(four_mounts({"table": [[0, 1, 0.1]]}).raw)
    data["elements"]["m0"]["dynamic"] = dynamic
    with pytest.raises((ProblemError, ProblemErrors)) as exc:
        from_dict(data, "mounts.yaml")
    text = str(exc.value)
    assert text.startswith("mounts.yaml: ") and f" {path}:" in text and words in text
