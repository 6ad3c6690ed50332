"""Rate-ratio limits (design.constraints.rate_ratio): buildable elastomer parts.

References: every ratio below is recomputed in the test from the rates it reports (max/min of
the element's three rates); the minimum-deviation design under the ratio limits is computed
independently with scipy SLSQP on the closed-form objective mean((k/k₀ − 1)²) and the linear
rows k_i ≤ ρ·k_j; the certificate's infeasibility is the closed form max over the box of
ρ·v − u = ρ·v_hi − u_lo < 0 (datasets.md dataset A for the vehicle data).
"""

import copy
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.problem import ProblemError, from_dict, read_yaml
from mountopt.optim import case_driver
from mountopt.optim.constraints import RateRatio, declared_constraints
from mountopt.optim.design import design_problem
from mountopt.optim.result import Status
from mountopt.optim.verify import verify

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def dataset_a(rate_ratio, lower=20.0, upper=400.0, bounds=None, windows=()):
    """Dataset A (problems/nvhteam_6dof.yaml): the nine mount rates free, objective
    rate_deviation; bounds: rate name → (lower, upper) overrides; windows: (label, lo, hi)."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "nvhteam_6dof.yaml"))
    d.pop("load_cases")
    bounds = bounds or {}
    variables = []
    for i in (1, 2, 3):
        for ax in "uvw":
            lo, hi = bounds.get(f"mount_{i}.{ax}", (lower, upper))
            variables.append({"element": f"mount_{i}", "axis": ax, "lower_n_per_mm": lo,
                              "upper_n_per_mm": hi})
    d["design"] = {
        "variables": variables,
        "constraints": {"windows": [{"mode": m, "lo_hz": lo, "hi_hz": hi}
                                    for m, lo, hi in windows],
                        "rate_ratio": rate_ratio},
        "objective": {"rate_deviation": 1.0},
    }
    return d


def ratio_of(rates) -> float:
    r = np.asarray(rates, dtype=float)
    return float(r.max() / r.min())


def test_schema_errors_name_the_key():
    d = dataset_a({})
    with pytest.raises(ProblemError, match=r"design\.constraints\.rate_ratio.*max"):
        from_dict(d, "t.yaml")
    d = dataset_a({"max": 0.5})
    with pytest.raises(ProblemError, match=r"design\.constraints\.rate_ratio\.max"):
        from_dict(d, "t.yaml")
    d = dataset_a({"max": 10, "elements": {"mount_9": 5}})
    with pytest.raises(ProblemError, match=r"rate_ratio\.elements\.mount_9"):
        declared_constraints(design_problem(from_dict(d, "t.yaml")))


def test_pairs_every_mount_and_overrides():
    """max applies to mounts with design rates on ≥ 2 axes; a listed element gets its own
    limit; a pair of two fixed rates is left out (no design choice)."""
    d = dataset_a({"max": 10, "elements": {"mount_3": 4}})
    # mount_2: only u a variable → not under `max`; mount_3 keeps u, v variables
    d["design"]["variables"] = [v for v in d["design"]["variables"]
                                if not (v["element"] == "mount_2" and v["axis"] != "u")
                                and not (v["element"] == "mount_3" and v["axis"] == "w")]
    cons = [c for c in declared_constraints(design_problem(from_dict(d, "t.yaml")))
            if isinstance(c, RateRatio)]
    by = {c.element: c for c in cons}
    assert set(by) == {"mount_1", "mount_3"}
    assert by["mount_1"].max_ratio == 10 and len(by["mount_1"].pairs) == 6
    # mount_3: u, v free, w fixed: all 6 ordered pairs involve u or v
    assert by["mount_3"].max_ratio == 4 and len(by["mount_3"].pairs) == 6
    d["design"]["constraints"]["rate_ratio"] = {"elements": {"mount_2": 3}}
    cons = [c for c in declared_constraints(design_problem(from_dict(d, "t.yaml")))
            if isinstance(c, RateRatio)]
    # mount_2: u free, v and w fixed: (u,v), (v,u), (u,w), (w,u); not (v,w), (w,v)
    assert [c.element for c in cons] == ["mount_2"]
    assert sorted(cons[0].pairs) == [(0, 1), (0, 2), (1, 0), (2, 0)]


def test_verify_reports_max_over_min():
    dp = design_problem(from_dict(dataset_a({"max": 2.0}), "t.yaml"))
    ver = verify(dp, dp.start)
    rows = {c.name: c for c in ver.checks if c.name.startswith("rate ratio")}
    own = read_yaml(PROBLEMS / "nvhteam_6dof.yaml")["elements"]
    for i in (1, 2, 3):
        check = rows[f"rate ratio mount_{i} max/min <= 2"]
        expected = ratio_of(own[f"mount_{i}"]["rates_n_per_mm"])  # e.g. 200/91 = 2.198
        assert check.value == pytest.approx(expected, rel=1e-12)
        assert check.satisfied == (expected <= 2.0)


def _min_deviation_reference(k0, rho):
    """Independent: min mean((k/k₀ − 1)²) s.t. k_i ≤ ρ k_j within each mount (SLSQP)."""
    from scipy.optimize import minimize

    n = len(k0)
    cons = [{"type": "ineq", "fun": (lambda x, i=i, j=j: rho * x[j] - x[i])}
            for m in range(3) for i in range(3 * m, 3 * m + 3)
            for j in range(3 * m, 3 * m + 3) if i != j]
    res = minimize(lambda x: np.mean((x / k0 - 1) ** 2), k0.copy(), method="SLSQP",
                   constraints=cons, bounds=[(20.0, 400.0)] * n,
                   options={"ftol": 1e-14, "maxiter": 500})
    assert res.success
    return res.fun


def test_ipopt_meets_the_ratio_and_matches_an_independent_qp():
    rho = 1.5  # every baseline mount is beyond it (ratios 2.20, 2.41, 1.95)
    dp = design_problem(from_dict(dataset_a({"max": rho}), "t.yaml"))
    res = case_driver.solve(dp)
    assert res.status == Status.OPTIMAL and res.verified
    rates = dp.rates(res.k)
    for i in (1, 2, 3):
        assert ratio_of(rates[f"mount_{i}"]) <= rho * (1 + 1e-4)
    own = read_yaml(PROBLEMS / "nvhteam_6dof.yaml")["elements"]
    k0 = np.array([r for i in (1, 2, 3) for r in own[f"mount_{i}"]["rates_n_per_mm"]], float)
    assert res.objective == pytest.approx(_min_deviation_reference(k0, rho), rel=1e-4)


def test_certificate_of_a_ratio_the_box_cannot_meet():
    """mount_1 v ∈ [150, 300], u ∈ [20, 95] N/mm and v ≤ 1.5 u: max over the box of 1.5 u − v
    is 1.5·95 − 150 = −7.5 N/mm < 0, so no design exists; the relaxation must prove it with a
    certificate its numpy check accepts. With u up to 110 N/mm, 1.5·110 − 150 = +15: feasible."""
    from mountopt.optim.convex import relax

    d = dataset_a({"elements": {"mount_1": 1.5}},
                  bounds={"mount_1.u": (20, 95), "mount_1.v": (150, 300)})
    rel = relax(design_problem(from_dict(d, "t.yaml")))
    assert rel.feasible is False and rel.certified_infeasible
    farkas = [c for c in rel.certificate["cases"] if "max_over_box" in c]
    assert farkas and all(c["passed"] and c["max_over_box"] < 0 for c in farkas)
    linear = [s for c in farkas for s in c["statements"] if s["kind"] == "linear"]
    row = next(s for s in linear if s["statement"].startswith("mount_1.v <= 1.5 x mount_1.u"))
    assert row["multiplier"] > 0
    # the certificate's value, independently: φ(k) = Σ λ_b (1.5 k_rhs − k_lhs) is affine in
    # the three mount_1 rates (N/m), so its maximum over the box takes each rate at one end
    box = {"mount_1.u": (20e3, 95e3), "mount_1.v": (150e3, 300e3), "mount_1.w": (20e3, 400e3)}
    coef = dict.fromkeys(box, 0.0)
    for s in linear:
        lhs, rhs = s["statement"].split(" (")[0].split(" <= 1.5 x ")
        coef[rhs] += 1.5 * s["multiplier"]
        coef[lhs] -= s["multiplier"]
    total = sum(max(c * box[n][0], c * box[n][1]) for n, c in coef.items())
    assert total < 0
    assert farkas[0]["max_over_box"] == pytest.approx(total, rel=1e-9)
    d = dataset_a({"elements": {"mount_1": 1.5}},
                  bounds={"mount_1.u": (20, 110), "mount_1.v": (150, 300)})
    assert relax(design_problem(from_dict(d, "t.yaml"))).feasible is True


def test_monte_carlo_checks_each_sampled_part():
    from mountopt.optim.monte_carlo import Draws, SampleEvaluator

    dp = design_problem(from_dict(dataset_a({"max": 2.5}), "t.yaml"))
    ev = SampleEvaluator(dp, dp.start)
    nominal = ev.nominal
    worse = nominal.copy()
    worse[1] *= 1.2  # 240/91 = 2.64 > 2.5
    rates = np.array([nominal, worse])
    batch = ev.evaluate(Draws(rates, np.ones((2, 1)), np.ones((2, 1))))
    col = [i for i, c in enumerate(ev.constraints) if isinstance(c, RateRatio)
           and c.element == "mount_1"][0]
    assert batch.satisfied[:, col].tolist() == [True, False]
    expected = (2.5 - 240 / 91) / 2.5  # margin relative to the limit (tolerance_scale)
    assert batch.margin[1, col] == pytest.approx(expected, rel=1e-9)


def test_robust_tightens_the_ratio_to_its_exact_box_worst():
    """Over independent ± t tolerances the worst ratio of a nominal r_i/r_j is
    r_i(1+t)/(r_j(1−t)); so r_i/r_j ≤ max(1−t)/(1+t) is exactly what the whole box needs."""
    from mountopt.optim import robust

    c = RateRatio("mount_1", 10.0, ((0, 1),))
    t = 0.15
    limits = robust._initial_limits([c], t)
    assert limits[0] == pytest.approx(10.0 * 0.85 / 1.15, rel=1e-12)
    tight = robust._apply([c], limits)[0]
    nominal = tight.max_ratio  # a design on the tightened limit ...
    assert nominal * (1 + t) / (1 - t) == pytest.approx(10.0, rel=1e-12)  # ... meets 10 at worst
