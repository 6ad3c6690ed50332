"""Convex relaxation (optim.convex): bounds, certificates, max-margin design, backends.

Every LMI statement is re-checked here with numpy eigenvalues of the rigid-base model, built
in the test from model.system.stiffness_matrix (not from optim.convex's matrices).
"""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.model.problem import from_dict, load_problem, read_yaml
from mountopt.model.system import stiffness_matrix
from mountopt.optim import convex
from mountopt.optim.convex import NO_CERTIFICATE_DYNAMIC, NOT_RUN, relax
from mountopt.optim.design import design_problem
from mountopt.optim.result import Status
from scipy.optimize import linear_sum_assignment

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DOFS = ["x", "y", "z", "rx", "ry", "rz"]
G = 9.80665


def dataset_a(lo_hz, hi_hz, lower=40.0, upper=300.0, **constraints):
    """Dataset A (datasets.md; problems/nvhteam_6dof.yaml data): the nine mount rates free,
    every engine mode windowed alike (so the windows are exactly K - aM >= 0, bM - K >= 0)."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d.pop("load_cases")
    windows = [{"mode": f"engine.{a}", "lo_hz": lo_hz, "hi_hz": hi_hz} for a in DOFS]
    d["design"] = {
        "variables": [{"element": f"mount_{i}", "axis": ax, "lower_n_per_mm": lower,
                       "upper_n_per_mm": upper} for i in (1, 2, 3) for ax in "uvw"],
        "constraints": {"windows": windows, **constraints},
        "objective": {"rate_deviation": 1.0},
    }
    return design_problem(from_dict(d, "dataset_a.yaml"))


class Pencil:
    """Independent numpy model: K(k) = K(0) + Σ k_i ∂K/∂k_i from the element-by-element
    assembly, generalised eigenvalues of (K, M) for many designs at once."""

    def __init__(self, dp):
        self.dp = dp
        self.system = dp.system
        zero = np.zeros(len(dp.variables))
        self.k0 = self.K(zero)
        self.kd = np.array([self.K(np.eye(len(zero))[i]) - self.k0 for i in range(len(zero))])
        self.linv = np.linalg.inv(np.linalg.cholesky(self.system.mass_matrix()))

    def K(self, k):
        return stiffness_matrix(self.system, self.dp.rates(k))

    def omega2(self, designs):
        designs = np.atleast_2d(designs)
        ks = self.k0 + np.einsum("ni,ijk->njk", designs, self.kd)
        return np.linalg.eigvalsh(self.linv @ ks @ self.linv.T)

    def freqs(self, designs):
        return np.sqrt(np.clip(self.omega2(designs), 0, None)) / (2 * np.pi)


def independent_samples(dp, n, seed):
    """Independent uniform samples of every rate inside the declared box."""
    rng = np.random.default_rng(seed)
    return dp.lower + (dp.upper - dp.lower) * rng.random((n, len(dp.variables)))


@pytest.fixture(scope="module")
def window_case():
    dp = dataset_a(8.0, 26.0)
    return dp, relax(dp)


def test_bounds_contain_every_lmi_feasible_sample(window_case):
    dp, rel = window_case
    assert rel.feasible is True and rel.status == Status.OPTIMAL
    pencil = Pencil(dp)
    designs = independent_samples(dp, 20_000, seed=5)
    f = pencil.freqs(designs)
    ok = (f[:, 0] >= 8.0) & (f[:, -1] <= 26.0)
    inside = designs[ok]
    assert len(inside) > 200  # enough samples for the test to mean something
    slack = 1e-9 * dp.upper
    assert np.all(inside >= rel.lower - slack) and np.all(inside <= rel.upper + slack)
    # the bounds are not the box: the test could fail if they were cut too tight
    assert np.max(rel.lower - dp.lower) > 20e3  # N/m
    # a sample outside the relaxed bounds never meets the window (same statement)
    outside = np.any((designs < rel.lower - slack) | (designs > rel.upper + slack), axis=1)
    assert outside.sum() > 100 and not np.any(ok & outside)


def test_each_bound_is_attained_by_a_design_meeting_the_lmis(window_case):
    dp, rel = window_case
    pencil = Pencil(dp)
    for i in range(len(dp.variables)):
        for designs, bound in ((rel.bound_designs_lower, rel.lower),
                               (rel.bound_designs_upper, rel.upper)):
            k = designs[i]
            assert np.all(k >= dp.lower * (1 - 1e-9)) and np.all(k <= dp.upper * (1 + 1e-9))
            f = pencil.freqs(k)[0]
            assert f[0] >= 8.0 * (1 - 1e-6) and f[-1] <= 26.0 * (1 + 1e-6)
            # certified (dual) bound and attained (primal) value agree: the bound is tight
            assert abs(k[i] - bound[i]) < 1e-3 * (dp.upper[i] - dp.lower[i])


def test_max_margin_design_is_strictly_inside_the_window(window_case):
    dp, rel = window_case
    f = Pencil(dp).freqs(rel.max_margin_design)[0]
    assert f[0] > 8.0 + 0.05 and f[-1] < 26.0 - 0.05
    # margin m holds in (f / f_ref)^2 units on both sides
    fr = rel.f_ref_hz
    assert (f[0] / fr) ** 2 - (8.0 / fr) ** 2 >= rel.margin * (1 - 1e-5)
    assert (26.0 / fr) ** 2 - (f[-1] / fr) ** 2 >= rel.margin * (1 - 1e-5)
    # every declared constraint is one of the covered statements here: verified feasible
    assert rel.max_margin_verified is True and rel.does_not_cover == []


def _independent_farkas(dp, certificate):
    """From the certificate's matrices alone: φ(k) = Σ tr(G (K(k) − aM)) + Σ tr(G (bM − K(k)))
    is ≥ 0 for every design meeting every mode ∈ [a, b] when each G ⪰ 0; its maximum over the
    box (each rate at its maximising end) must be negative."""
    pencil = Pencil(dp)
    mass = dp.system.mass_matrix()
    c0, g = 0.0, np.zeros(len(dp.variables))
    for case in certificate["cases"]:
        for s in case["statements"]:
            assert s["kind"] == "spectral" and s["m"] == 1
            gm = np.array(s["matrix"])
            assert np.allclose(gm, gm.T, rtol=0, atol=1e-12 * np.abs(gm).max())
            assert np.linalg.eigvalsh(gm).min() >= -1e-12 * np.abs(gm).max()
            sign = 1.0 if s["side"] == "lower" else -1.0
            c0 += sign * (np.sum(gm * pencil.k0) - s["threshold_rad2_s2"] * np.sum(gm * mass))
            g += sign * np.einsum("ij,kij->k", gm, pencil.kd)
    return c0 + np.sum(np.maximum(g * dp.lower, g * dp.upper))


def test_infeasible_window_is_certified_and_the_certificate_checks():
    dp = design_problem(load_problem(PROBLEMS / "infeasible_window.yaml"))
    rel = relax(dp)
    assert rel.feasible is False and rel.certified_infeasible and rel.status == Status.INFEASIBLE
    assert rel.certificate["cases"][0]["passed"]
    assert _independent_farkas(dp, rel.certificate) < 0
    # and the certificate is not vacuous: no sampled design meets the window
    f = Pencil(dp).freqs(independent_samples(dp, 5000, seed=2))
    assert not np.any((f[:, 0] >= 9.0) & (f[:, -1] <= 20.0))


def test_checker_rejects_a_certificate_of_a_feasible_problem(window_case):
    dp, _ = window_case
    model = convex.RigidBaseModel(dp)
    statements = [convex.Spectral("lower", 1, (2 * math.pi * 8.0) ** 2, 6),
                  convex.Spectral("upper", 1, (2 * math.pi * 26.0) ** 2, 6)]
    checker = convex.Checker(model)
    for mats in ([np.eye(6), np.eye(6)], [np.linalg.inv(model.mass), 0 * model.mass]):
        assert not checker.check_infeasible(convex.Certificate(statements, mats))["passed"]


def test_asymmetric_matrix_is_refused_before_it_reaches_cvxpy():
    from mountopt.optim.rigid_base import _symmetric

    with pytest.raises(AssertionError, match="not symmetric"):
        _symmetric("K", np.array([[1.0, 2.0], [0.0, 1.0]]))


def two_dof(windows=(), exclusion=None, lower=10.0, upper=1000.0, ratio_ma2_i=1.0,
            compliance=None):
    """Body with z, ry on two vertical springs at x = ±0.3 m, rear rate linked equal to the
    front rate (one variable k): ω_z² = 2k/m, ω_ry² = 2k a²/I, modes decoupled."""
    m, a = 100.0, 0.3
    inertia = m * a * a / ratio_ma2_i
    d = {
        "bodies": {"engine": {"mass_kg": m, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [1.0, inertia, 1.0], "dofs": ["z", "ry"]}},
        "elements": {"front": {"body": "engine", "point_mm": [300, 0, 0],
                               "rates_n_per_mm": [50, 50, 150]},
                     "rear": {"body": "engine", "point_mm": [-300, 0, 0],
                              "rates_n_per_mm": [50, 50, 150]}},
        "excitation": {"idle_rpm": 840, "order": 1},  # 14 Hz
        "design": {
            "variables": [{"element": "front", "axis": "w", "lower_n_per_mm": lower,
                           "upper_n_per_mm": upper}],
            "links": [{"kind": "ratio", "a": "rear.w", "b": "front.w"}],
            "constraints": {"windows": list(windows)},
            "objective": {"rate_deviation": 1.0},
        },
    }
    if exclusion:
        d["design"]["constraints"]["exclusion"] = {"delta_hz": exclusion}
    if compliance:
        d["load_cases"] = {"static_ratio": 0.5, "cases": {"down": {"accel_g": [0, 0, -1]}}}
        d["design"]["constraints"]["compliance"] = [{"load_case": "down",
                                                     "max_n_mm": compliance}]
    return design_problem(from_dict(d, "two_dof.yaml"))


def test_ky_fan_statements_give_the_closed_form_bounds():
    # m a²/I = 1: both modes at ω² = 2k/m. Windows z in [10, 12] Hz, ry in [0, 9] Hz imply
    # (sorted window bounds) ω1² + ω2² ≥ (2π)²(0² + 10²) and ≤ (2π)²(12² + 9²), i.e.
    # 4k/m ∈ (2π)²·[100, 225]: k ∈ [25, 56.25]·m(2π)². The m = 1 statements alone (every mode
    # ≤ 12 Hz) would give only k ≤ 72 m(2π)².
    dp = two_dof([{"mode": "engine.z", "lo_hz": 10, "hi_hz": 12},
                  {"mode": "engine.ry", "hi_hz": 9}])
    rel = relax(dp)
    scale = 100.0 * (2 * math.pi) ** 2 / 1e3  # m (2π)² in N/mm
    assert rel.bounds["front.w"][0] == pytest.approx(25.0 * scale, rel=1e-6)
    assert rel.bounds["front.w"][1] == pytest.approx(56.25 * scale, rel=1e-6)
    # the relaxation is feasible, the declared problem is not (equal frequencies cannot sit
    # in disjoint windows): the max-margin design must fail the numpy verification
    assert rel.feasible is True and rel.max_margin_verified is False
    assert any("which mode carries which window" in s for s in rel.does_not_cover)


def test_ky_fan_statements_never_cut_a_design_that_meets_the_windows():
    # per-DOF windows (x, y, z, rx, ry, rz), made up around dataset A's modes so that random
    # designs meet them; distinct lower limits make the Ky Fan sums (m = 2..6) non-trivial
    lo, hi = (5, 7, 8, 10, 12, 0), (40, 40, 14, 30, 30, 40)
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d.pop("load_cases")
    d["design"] = {
        "variables": [{"element": f"mount_{i}", "axis": ax, "lower_n_per_mm": 10,
                       "upper_n_per_mm": 250} for i in (1, 2, 3) for ax in "uvw"],
        "constraints": {"windows": [{"mode": f"engine.{a}", "lo_hz": x, "hi_hz": y}
                                    for a, x, y in zip(DOFS, lo, hi, strict=True)]},
        "objective": {"rate_deviation": 1.0},
    }
    dp = design_problem(from_dict(d, "targets.yaml"))
    rel = relax(dp)
    model = convex.RigidBaseModel(dp)
    kept, _ = convex._prune(model, convex.spectral_statements(lo, hi))
    assert sum(s.m > 1 for s in kept) >= 3  # Ky Fan sums are in use
    designs = independent_samples(dp, 4000, seed=11)
    f = Pencil(dp).freqs(designs)
    hits = violations = 0
    for k, fk in zip(designs, f, strict=True):
        meets = model.meets(k, kept)[0]
        violations += not meets
        # modes assignable one-to-one to the six windows (any assignment, so also the KEF
        # one): every implied statement and the relaxed bounds must hold
        cost = np.array([[0.0 if lo[j] <= fi <= hi[j] else 1.0 for j in range(6)] for fi in fk])
        r, c = linear_sum_assignment(cost)
        if cost[r, c].sum() == 0:
            hits += 1
            assert meets
            assert np.all(k >= rel.lower * (1 - 1e-9)) and np.all(k <= rel.upper * (1 + 1e-9))
    assert hits > 1000 and violations >= 5  # the statements hold where they must, and bite


def test_band_with_feasible_mixed_case_is_unknown_not_infeasible():
    # m a²/I = 4: f_ry = 2 f_z. Exclusion 14 ± 4 Hz: no mode in (10, 18). Box k such that
    # f_z ∈ [8, 9.8] Hz (f_ry ∈ [16, 19.6]): "all below 10" and "all above 18" are both
    # impossible, but f_z ≤ 10 with f_ry ≥ 18 (f_z ∈ [9, 9.8]) is feasible — the honest
    # answer of the relaxation is `unknown`, never a certificate.
    def k_of(fz):  # closed form: ω_z² = 2k/m
        return 100.0 * (2 * math.pi * fz) ** 2 / 2 / 1e3

    dp = two_dof(exclusion=4.0, lower=k_of(8.0), upper=k_of(9.8), ratio_ma2_i=4.0)
    rel = relax(dp)
    pure = [c for c in rel.cases if c["name"].startswith("every engine mode in")]
    assert [c["verdict"] for c in pure] == ["infeasible (certified)"] * 2
    assert rel.feasible is None and not rel.certified_infeasible
    assert any("band mixed cases" in s for s in rel.does_not_cover)
    # the mixed design exists (closed form): f_z = 9.5 Hz
    f = Pencil(dp).freqs(np.array([k_of(9.5) * 1e3]))[0]
    assert f[0] <= 10.0 and f[1] >= 18.0


def test_band_without_mixed_cases_is_certified_when_every_side_fails():
    # one DOF (z only): f = √(k/m)/2π; exclusion 14 ± 4 Hz with k limited to f ∈ [11, 17] Hz:
    # both sides fail and there are no mixed cases ⇒ certified infeasible, here exactly: the
    # frequency at the box ends (monotone in k) already lies inside the band.
    m = 100.0
    d = {"bodies": {"engine": {"mass_kg": m, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                               "dofs": ["z"]}},
         "elements": {"s": {"body": "engine", "point_mm": [0, 0, 0],
                            "rates_n_per_mm": [100, 100, 1000]}},
         "excitation": {"idle_rpm": 840, "order": 1},
         "design": {"variables": [{"element": "s", "axis": "w",
                                   "lower_n_per_mm": m * (2 * math.pi * 11) ** 2 / 1e3,
                                   "upper_n_per_mm": m * (2 * math.pi * 17) ** 2 / 1e3}],
                    "constraints": {"exclusion": {"delta_hz": 4.0}},
                    "objective": {"rate_deviation": 1.0}}}
    rel = relax(design_problem(from_dict(d, "one_dof.yaml")))
    assert rel.certified_infeasible
    (part,) = rel.certificate["cases"]
    assert part["kind"] == "exact (combinatorial)" and "[11, 17] Hz" in part["reason"]


def test_compliance_bound_matches_closed_form():
    # 1 g down on m = 100 kg, two equal springs (static ratio 0.5): fᵀK_s⁻¹f = (mg)²/(2·0.5 k)
    # ≤ t ⇔ k ≥ (mg)²/t.
    t_nmm = 20_000.0
    dp = two_dof(compliance=t_nmm)
    rel = relax(dp)
    k_min = (100.0 * G) ** 2 / (t_nmm * 1e-3) / 1e3  # N/mm
    assert rel.bounds["front.w"][0] == pytest.approx(k_min, rel=1e-6)
    assert rel.bounds["front.w"][1] == pytest.approx(1000.0)
    assert any("compliance down" in s for s in rel.covers)


def test_coupled_model_is_stated_on_the_rigid_base_and_never_certified():
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_13dof.yaml"))
    d["design"] = copy.deepcopy(read_yaml(PROBLEMS / "infeasible_window.yaml")["design"])
    dp = design_problem(from_dict(d, "coupled.yaml"))
    rel = relax(dp)
    assert "rigid base" in rel.model and not rel.rigorous
    assert rel.feasible is False and not rel.certified_infeasible
    assert any("coupled model" in s for s in rel.does_not_cover)
    d["design"]["constraints"]["windows"] = [{"mode": f"engine.{a}", "lo_hz": 8, "hi_hz": 26}
                                             for a in DOFS]
    rel = relax(design_problem(from_dict(d, "coupled.yaml")))
    assert rel.feasible is True and len(rel.coupled_frequencies_hz) == 13
    assert len(rel.gap) == 6 and all(g["declared_hz"] is not None for g in rel.gap)


def shipped_design_problems():
    out = []
    for path in sorted(PROBLEMS.glob("*.yaml")):
        data = read_yaml(path)
        if "design" in data:  # each variant of a file with variants (issue 29)
            for variant in [v["name"] for v in data.get("variants", [])] or [None]:
                out.append((path.name if variant is None else f"{path.name} ({variant})",
                            design_problem(load_problem(path, variant))))
    return out


# Problems on which SCS (cvxpy's defaults) is allowed not to converge: none. It converges on
# every shipped design problem and on Dataset A's 8–26 Hz window case (optimal, or a
# certificate of infeasibility for infeasible_window.yaml); a new problem it fails on must be
# named here with the reason, not skipped silently.
SCS_NOT_CONVERGING: set[str] = set()


@pytest.mark.slow  # over ~5 s in the default run's measurements
def test_clarabel_and_scs_agree():
    problems = shipped_design_problems() + [("dataset_a 8-26 Hz", dataset_a(8.0, 26.0))]
    assert len(problems) >= 2
    not_converged = set()
    for name, dp in problems:
        a, b = relax(dp, solver="CLARABEL"), relax(dp, solver="SCS")
        if has_dynamic(dp.system):  # no relaxation bounds it: neither solver runs, both say so
            for r in (a, b):
                assert r.model == NOT_RUN and r.feasible is None, name
                assert r.notes == [NO_CERTIFICATE_DYNAMIC] and not r.certified_infeasible
            continue
        assert a.status == Status.OPTIMAL or a.feasible is False, (name, a.status)
        if b.status != Status.OPTIMAL and b.feasible is not False:
            not_converged.add(name)  # SCS did not converge: nothing to compare
            continue
        assert a.status == b.status, name
        assert a.feasible == b.feasible and a.certified_infeasible == b.certified_infeasible
        width = dp.upper - dp.lower
        assert np.all(np.abs(a.lower - b.lower) <= 1e-3 * width), name
        assert np.all(np.abs(a.upper - b.upper) <= 1e-3 * width), name
    assert not_converged == SCS_NOT_CONVERGING
