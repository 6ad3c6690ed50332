"""Load cases inside the linear model (design.constraints.linear_range): body rotations and
element deflections as constraints, not only `respond`'s warning.

Reference (closed form): one body on four equal mounts at (±a, ±b, 0) from its CG, loaded by a
moment M about y. The mounts lie in the CG plane, so the rotation θ_y deflects each mount only
along w, by −θ_y·x, and the pitch stiffness is Σ k_w x² = 4 k_w a² (static ratio 1): θ_y =
M / (4 k_w a²). With a = 0.2 m, k_w = 100 N/mm, M = 500 N·m: θ_y = 0.03125 rad = 1.790°.
Holding θ ≤ 1° needs k_w ≥ M / (4 a² θ) = 179.05 N/mm on each mount; the least rate deviation
from 100 N/mm puts all four there (the problem is symmetric and the objective convex).
"""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.problem import ProblemError, from_dict, read_yaml
from mountopt.optim import case_driver, global_search
from mountopt.optim.constraints import Deflection, Rotation, declared_constraints
from mountopt.optim.design import design_problem
from mountopt.optim.result import Status
from mountopt.optim.verify import verify

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
A, B, M, K_W = 0.2, 0.15, 500.0, 100.0  # m, m, N·m, N/mm
THETA = M / (4 * K_W * 1e3 * A**2)  # rad, the closed form above


def plate(linear_range, rate_ratio=None):
    mounts = {f"m{i}": {"body": "engine", "point_mm": [sx * A * 1e3, sy * B * 1e3, 0.0],
                        "rates_n_per_mm": [K_W, K_W, K_W]}
              for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)])}
    constraints = {"linear_range": linear_range}
    if rate_ratio:
        constraints["rate_ratio"] = rate_ratio
    return {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [5.0, 5.0, 5.0]}},
        "elements": mounts,
        "load_cases": {"static_ratio": 1.0,
                       "cases": {"pitch": {"moment_n_m": [0.0, M, 0.0]}}},
        "design": {"variables": [{"element": m, "axis": "w", "lower_n_per_mm": 20,
                                  "upper_n_per_mm": 400} for m in mounts],
                   "constraints": constraints, "objective": {"rate_deviation": 1.0}},
    }


def test_rotation_check_is_the_closed_form():
    dp = design_problem(from_dict(plate(True), "plate.yaml"))
    rot = [c for c in declared_constraints(dp) if isinstance(c, Rotation)]
    assert [(c.load_case, c.body) for c in rot] == [("pitch", "engine")]
    check = next(c for c in verify(dp, dp.start).checks if c.name.startswith("rotation"))
    assert check.value == pytest.approx(math.degrees(THETA), rel=1e-9)  # 1.790°
    assert check.limit == 5.0 and check.satisfied


def test_ipopt_holds_the_rotation_limit_at_the_closed_form_optimum():
    dp = design_problem(from_dict(plate({"rotation_deg": 1.0}), "plate.yaml"))
    res = case_driver.solve(dp)
    assert res.status == Status.OPTIMAL and res.verified
    k_w = M / (4 * A**2 * math.radians(1.0)) / 1e3  # 179.05 N/mm
    rates = dp.rates(res.k)
    for m in ("m0", "m1", "m2", "m3"):
        assert rates[m][2] / 1e3 == pytest.approx(k_w, rel=1e-4)
    assert res.objective == pytest.approx((k_w / K_W - 1) ** 2, rel=1e-4)


def test_monte_carlo_rotation_matches_the_closed_form():
    from mountopt.optim.monte_carlo import Draws, SampleEvaluator

    dp = design_problem(from_dict(plate({"rotation_deg": 1.0}), "plate.yaml"))
    ev = SampleEvaluator(dp, dp.start)
    stiff = ev.nominal.copy()
    stiff[2::3] *= 2.0  # every k_w doubled: θ halves to 0.895°, inside 1°
    batch = ev.evaluate(Draws(np.array([ev.nominal, stiff]), np.ones((2, 1)), np.ones((2, 1))))
    col = [i for i, c in enumerate(ev.constraints) if isinstance(c, Rotation)][0]
    assert batch.satisfied[:, col].tolist() == [False, True]
    deg = math.degrees(THETA)
    assert batch.margin[:, col] == pytest.approx([(1.0 - deg) / 1.0, (1.0 - deg / 2) / 1.0],
                                                 rel=1e-9)


def test_smooth_margins_have_exact_gradients():
    """global_search's margins of a rotation and a rate ratio against central differences in
    ln k (an independent computation of the same function)."""
    d = plate({"rotation_deg": 1.0}, rate_ratio={"elements": {"m0": 3.0}})
    d["design"]["variables"].append({"element": "m0", "axis": "u", "lower_n_per_mm": 20,
                                     "upper_n_per_mm": 400})
    dp = design_problem(from_dict(d, "plate.yaml"))
    cons = declared_constraints(dp)
    assert global_search.unsupported(dp, cons) is None
    model = global_search.SmoothModel(dp, [c for c in cons if not isinstance(c, Deflection)],
                                      {"rate_deviation": 1.0})
    x = np.log(np.array([120e3, 90e3, 150e3, 80e3, 60e3]))
    _, _, g, dg = model.evaluate(np.exp(x))
    h = 1e-6
    fd = np.column_stack([(model.evaluate(np.exp(x + h * e))[2]
                           - model.evaluate(np.exp(x - h * e))[2]) / (2 * h)
                          for e in np.eye(len(x))])
    assert np.allclose(dg, fd, rtol=1e-6, atol=1e-8)
    # the ratio rows (declared first) are ln 3 − ln(r_i / r_j); m0: u = 60, w = 120 N/mm and
    # v = 100 fixed, so the smallest is ln 3 − ln 2
    assert np.log(3.0) - np.log(120 / 60) == pytest.approx(g[:6].min(), rel=1e-12)


def test_paper_case_linear_range_rows():
    """Every mount, axis and case gets a 15 mm row unless a declared limit is tighter (the
    paper file's 12 mm u/v and 10 mm w limits); bump_2.5g's 20 mm w limit gets one."""
    d = copy.deepcopy(read_yaml(PROBLEMS / "paper_16dof.yaml"))
    d["design"]["constraints"]["linear_range"] = True
    cons = declared_constraints(design_problem(from_dict(d, "paper.yaml")))
    rows = {(c.load_case, c.element, c.axis) for c in cons
            if isinstance(c, Deflection) and c.source == "linear range"}
    assert ("bump_2.5g", "trans_mount_LH", 2) in rows
    assert ("1g_down", "trans_mount_LH", 0) not in rows  # 12 mm declared
    assert ("torque_1st_gear", "trans_mount_LH", 0) in rows  # no declared limit there
    rot = {(c.load_case, c.body) for c in cons if isinstance(c, Rotation)}
    # wheels move in z only: no rotation to limit
    assert rot == {(case, body) for case in d["load_cases"]["cases"]
                   for body in ("engine", "chassis")}


def test_linear_range_errors_name_the_key():
    d = plate({"load_cases": ["braking"]})
    with pytest.raises(ProblemError, match=r"linear_range\.load_cases\[0\].*pitch"):
        declared_constraints(design_problem(from_dict(d, "plate.yaml")))
    d = plate({"rotation_deg": -1})
    with pytest.raises(ProblemError, match=r"linear_range\.rotation_deg"):
        from_dict(d, "plate.yaml")
    d = plate(True)
    d.pop("load_cases")
    with pytest.raises(ProblemError, match=r"design\.constraints\.linear_range.*load_cases"):
        declared_constraints(design_problem(from_dict(d, "plate.yaml")))
