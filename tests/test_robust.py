"""Robust design (design.robust, optim.robust): the corner bound, and the shipped robust case."""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from mountopt.model.excitation import isolation_band_hz
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, load_problem, read_yaml
from mountopt.optim import robust
from mountopt.optim.design import design_problem
from mountopt.optim.result import Status

from mountopt.cli import main

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _random_system(rng, n=6, m=9):
    """K(r) = K0 + Σ r_i b_i b_iᵀ (K0 PSD: the untoleranced springs), M SPD."""
    B = rng.normal(size=(n, m))
    A = rng.normal(size=(n, n))
    K0 = A @ A.T * rng.uniform(0, 1)
    C = rng.normal(size=(n, n))
    M = C @ C.T + n * np.eye(n)
    return K0, B, M


def _eig(K0, B, M, r):
    return scipy.linalg.eigvalsh(K0 + (B * r) @ B.T, M)


def test_sorted_eigenvalues_never_decrease_when_a_rate_grows():
    # Weyl's monotonicity theorem: adding the PSD term dr·b bᵀ cannot lower any sorted
    # eigenvalue of (K, M); checked on random systems and random increases
    rng = np.random.default_rng(1)
    for _ in range(200):
        K0, B, M = _random_system(rng)
        r = rng.uniform(0.1, 10, B.shape[1])
        up = r + rng.uniform(0, 5, r.shape) * (rng.uniform(size=r.shape) < 0.5)
        assert np.all(_eig(K0, B, M, up) >= _eig(K0, B, M, r) - 1e-9 * np.abs(
            _eig(K0, B, M, r)).max())


def test_the_corners_bound_every_sorted_eigenvalue_in_the_box():
    rng = np.random.default_rng(2)
    for _ in range(40):
        K0, B, M = _random_system(rng)
        r, t = rng.uniform(0.1, 10, B.shape[1]), rng.uniform(0, 0.3, B.shape[1])
        lo, hi = _eig(K0, B, M, r * (1 - t)), _eig(K0, B, M, r * (1 + t))
        for _ in range(25):
            lam = _eig(K0, B, M, r * (1 + t * rng.uniform(-1, 1, r.shape)))
            scale = 1e-9 * np.abs(hi).max()
            assert np.all(lam >= lo - scale) and np.all(lam <= hi + scale)


def test_corner_frequencies_bound_the_paper_model_on_samples():
    # the same statement on the 16-DOF model, through optim.robust's own corner helpers
    dp = design_problem(load_problem(PROBLEMS / "paper_16dof_robust.yaml"))
    tol = dp.problem.tolerances
    k = dp.start
    lo_r, hi_r = robust.corner_rates(dp, tol, k)
    f_lo, f_hi = (robust.sorted_frequencies(robust.system_with_rates(dp, r))
                  for r in (lo_r, hi_r))
    rng = np.random.default_rng(3)
    r0 = np.asarray(dp.rate_vector(k), dtype=float)
    for _ in range(50):
        f = robust.sorted_frequencies(robust.system_with_rates(
            dp, r0 * (1 + tol.rates * rng.uniform(-1, 1, r0.shape))))
        assert np.all(f >= f_lo * (1 - 1e-9)) and np.all(f <= f_hi * (1 + 1e-9))


def _engine_modes_at_scale(problem, design_rates: dict, scale: float):
    """Engine-mode frequencies (dominant body by KEF) with every engine mount rate × scale:
    the plain numpy model, built here from the design's rates."""
    elements = []
    for e in problem.system.elements:
        rates = design_rates.get(e.name, e.rates)
        if "engine" in (e.body_a, e.body_b):
            rates = tuple(scale * x for x in rates)
        elements.append(type(e)(**{**e.__dict__, "rates": tuple(rates)}))
    modes = solve_modes(problem.system.replace_elements(elements))
    return [f for f, b in zip(modes.frequencies_hz, modes.dominant_bodies, strict=True)
            if b == "engine"]


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_paper_robust_design_keeps_every_engine_mode_outside_the_band_at_both_corners(
        tmp_path, capsys):
    path = PROBLEMS / "paper_16dof_robust.yaml"
    code = main(["solve", str(path), "--json", "--starts", "1", "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert payload["status"] == "optimal" and payload["verified"] and code == 0
    rob = payload["robust"]
    assert rob["corners_hold"] and rob["monte_carlo"]["yield"]["samples"] == robust.SAMPLES
    kinds = {t["treatment"].split(":")[0] for t in rob["treatments"]}
    assert "exact corner bound" in kinds and "soft corner plus sampling" in kinds
    # independent check: the written design on the plain model, every engine mount rate
    # ×0.85 and ×1.15; band from the paper's idle, 850 rpm 1st order, with the √2 rule
    design = load_problem(tmp_path / "paper_16dof_robust" / "solve" / "design.yaml")
    rates = {e.name: e.rates for e in design.system.elements}
    f_exc = 850 / 60
    lo, hi = f_exc / math.sqrt(2), f_exc * math.sqrt(2)
    assert (lo, hi) == pytest.approx(isolation_band_hz(f_exc, math.sqrt(2)))
    problem = load_problem(path)
    for scale in (0.85, 1.0, 1.15):
        engine = _engine_modes_at_scale(problem, rates, scale)
        assert len(engine) == 6
        assert all(f <= lo * (1 + 1e-6) or f >= hi * (1 - 1e-6) for f in engine), (scale, engine)


def test_robust_solve_without_tolerances_is_an_input_error(tmp_path, capsys):
    data = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof_robust.yaml"))
    del data["tolerances"]
    path = tmp_path / "no_tol.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["solve", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "design.robust" in err and "tolerances" in err


def test_a_window_narrower_than_the_tolerance_spread_is_no_design_never_infeasible():
    # one mass on one spring: f ∝ √k, so ±15 % on k spreads f by √(1.15/0.85) = 1.163 > the
    # window's 10.5 / 10 = 1.05: no robust design exists, but the tightened nominal problem's
    # proof is not one for the robust problem
    data = {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}},
        "elements": {"m": {"body": "engine", "point_mm": [0, 0, 0],
                           "rates_n_per_mm": [400, 400, 400]}},
        "tolerances": {"rates_percent": 15},
        "design": {
            "robust": True,
            "variables": [{"element": "m", "axis": "w", "lower_n_per_mm": 10,
                           "upper_n_per_mm": 1000}],
            "constraints": {"windows": [{"mode": "engine.z", "lo_hz": 10.0, "hi_hz": 10.5}]},
            "objective": {"rate_deviation": 1.0},
        },
    }
    res = robust.solve_robust(design_problem(from_dict(data)))
    assert res.status == Status.NO_DESIGN
    assert "no proof" in res.message or "not at every corner" in res.message


def test_a_feasible_one_dof_robust_window_is_met_at_both_corners():
    # f = √(k/m)/2π must stay in [8, 12] Hz for k × (1 ± 0.1): closed form k ∈
    # [m(2π·8)²/0.9, m(2π·12)²/1.1]; rate deviation pulls k towards 700 N/mm (13.3 Hz), above
    # the top, so the robust optimum is the top end: k* = m (2π·12)² / 1.1 = 516.8 N/mm
    data = {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}},
        "elements": {"m": {"body": "engine", "point_mm": [0, 0, 0],
                           "rates_n_per_mm": [700, 700, 700]}},
        "tolerances": {"rates_percent": 10},
        "design": {
            "robust": True,
            "variables": [{"element": "m", "axis": "w", "lower_n_per_mm": 10,
                           "upper_n_per_mm": 1000}],
            "constraints": {"windows": [{"mode": "engine.z", "lo_hz": 8.0, "hi_hz": 12.0}]},
            "objective": {"rate_deviation": 1.0},
        },
    }
    res = robust.solve_robust(design_problem(from_dict(data)))
    k_star = 100.0 * (2 * math.pi * 12.0) ** 2 / 1.1 / 1e3  # N/mm
    assert res.status == Status.OPTIMAL and res.robust.corners_hold
    assert res.variables["m.w"] == pytest.approx(k_star, rel=2e-3)
    assert res.variables["m.w"] <= k_star * (1 + 1e-9)
