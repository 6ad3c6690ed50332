"""CasADi + IPOPT formulation: analytic optima, grid cross-check, derivatives, verification."""

import copy
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.problem import from_dict
from mountopt.optim import case_driver, ipopt
from mountopt.optim.design import design_problem
from mountopt.optim.result import Status
from mountopt.optim.verify import verify

G = 9.80665
PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def one_dof(lo_hz=10.0, start=50.0):
    """A 100 kg mass on one vertical spring (z only), rate the only variable."""
    return {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}},
        "elements": {"m": {"body": "engine", "point_mm": [0, 0, 0],
                           "rates_n_per_mm": [start, start, start]}},
        "design": {
            "variables": [{"element": "m", "axis": "w", "lower_n_per_mm": 10,
                           "upper_n_per_mm": 1000}],
            "constraints": {"windows": [{"mode": "engine.z", "lo_hz": lo_hz}]},
            "objective": {"rate_deviation": 1.0},
        },
    }


def test_one_dof_optimum_lands_on_frequency_limit():
    # closed form: f = √(k/m)/2π ≥ f_lo with k pulled towards 50 N/mm ⇒ k* = m (2π f_lo)²
    dp = design_problem(from_dict(one_dof(lo_hz=10.0)))
    res = case_driver.solve(dp)
    k_star = 100.0 * (2 * math.pi * 10.0) ** 2 / 1e3  # N/mm
    assert res.status == Status.OPTIMAL and res.verified
    assert res.variables["m.w"] == pytest.approx(k_star, rel=1e-6)


def two_mass_problem():
    """Engine (z, ry) on a front and a rear spring: two rates, a pitch window and a bounce
    window, objective: max static deflection under 1 g down (drives rates up) plus rate
    deviation (drives them back to the baseline)."""
    return {
        "bodies": {"engine": {"mass_kg": 120.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [4.0, 5.0, 4.0], "dofs": ["z", "ry"]}},
        "elements": {
            "front": {"body": "engine", "point_mm": [300, 0, 0], "rates_n_per_mm": [100] * 3},
            "rear": {"body": "engine", "point_mm": [-200, 0, 0], "rates_n_per_mm": [100] * 3},
        },
        "load_cases": {"cases": {"down": {"accel_g": [0, 0, -1]}}},
        "design": {
            "variables": [
                {"element": "front", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
                {"element": "rear", "axis": "w", "lower_n_per_mm": 20, "upper_n_per_mm": 400},
            ],
            "constraints": {"windows": [{"mode": "engine.z", "lo_hz": 0, "hi_hz": 9.0},
                                        {"mode": "engine.ry", "lo_hz": 0, "hi_hz": 11.0}]},
            "objective": {"deflection_max": 1.0},
        },
    }


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_two_variables_against_dense_grid():
    # independent computation: every point of a 121 × 121 log grid evaluated by the numpy
    # verification; the best feasible grid value bounds IPOPT's verified optimum from above
    dp = design_problem(from_dict(two_mass_problem()))
    res = case_driver.solve(dp)
    assert res.status == Status.OPTIMAL and res.verified
    best = math.inf
    grid = np.geomspace(20e3, 400e3, 121)
    for kf, kr in itertools.product(grid, grid):
        k = np.array([kf, kr])
        if verify(dp, k).satisfied:
            from mountopt.optim.objective import objective_terms

            best = min(best, objective_terms(dp, k)["deflection_max"])
    got = res.terms["deflection_max"]
    assert got <= best + 1e-9
    assert got == pytest.approx(best, rel=0.02)  # grid spacing 2.5 %: the optimum is close


def test_constraint_jacobian_matches_finite_differences():
    # exact derivatives of every constraint of a problem with eigenpairs, static and harmonic
    # blocks against central differences at the start point
    import casadi as ca

    data = two_mass_problem()
    data["excitation"] = {"idle_rpm": 850, "order": 1,
                          "harmonics": [{"order": 1, "force_n": [0, 0, 100],
                                         "moment_n_m": [0, 20, 0]}]}
    data["dsr"] = {"body": "engine", "point_mm": [100, 0, 0]}
    data["damping"] = {"loss_factor": 0.1}
    data["design"]["constraints"]["dsr_max_mm_s2"] = 1e5
    data["design"]["constraints"]["decoupling"] = [{"mode": "engine.z", "min_percent": 50}]
    data["design"]["objective"] = {"dsr_idle": 1.0, "deflection_max": 0.5}
    dp = design_problem(from_dict(data))
    form = ipopt.IpoptFormulation(dp)
    x0 = form.start_point() + 1e-3 * np.random.default_rng(0).standard_normal(form.X.shape[0])
    jac = ca.Function("j", [form.X], [ca.jacobian(form.g_function(form.X), form.X)])
    J = np.array(jac(x0).full())
    h = 1e-6
    fd = np.zeros_like(J)
    for i in range(len(x0)):
        e = np.zeros_like(x0)
        e[i] = h
        fd[:, i] = (np.array(form.g_function(x0 + e).full()).ravel()
                    - np.array(form.g_function(x0 - e).full()).ravel()) / (2 * h)
    assert np.max(np.abs(J - fd)) <= 1e-6 * max(1.0, np.max(np.abs(J)))


def test_start_point_satisfies_the_model_equations():
    # the numeric start (numpy eigh, direct and static solves) must zero the equality blocks
    data = two_mass_problem()
    data["excitation"] = {"idle_rpm": 850, "harmonics": [{"order": 1, "force_n": [0, 0, 100]}]}
    data["dsr"] = {"body": "engine", "point_mm": [100, 0, 0]}
    data["design"]["objective"] = {"dsr_idle": 1.0}
    dp = design_problem(from_dict(data))
    form = ipopt.IpoptFormulation(dp)
    g = np.array(form.g_function(form.start_point()).full()).ravel()
    eq = form.lbg == form.ubg
    assert np.max(np.abs(g[eq])) < 1e-9


def test_symbolic_dsr_equals_numpy_response():
    # the NLP's DSR term at the start equals model.response.dsr_idle (independent numpy path)
    from mountopt.model.response import dsr_idle

    data = two_mass_problem()
    data["excitation"] = {"idle_rpm": 850, "harmonics": [
        {"order": 1, "force_n": [0, 0, 100]}, {"order": 1.5, "moment_n_m": [0, 30, 0]}]}
    data["dsr"] = {"body": "engine", "point_mm": [100, 0, 0]}
    data["damping"] = {"loss_factor": 0.08, "modal_ratio": 0.02}
    data["design"]["objective"] = {"dsr_idle": 1.0}
    problem = from_dict(data)
    dp = design_problem(problem)
    form = ipopt.IpoptFormulation(dp)
    value = float(form.term_function(form.start_point()))
    ref = dsr_idle(problem)
    ref = ref.get("direct_dsr_acceleration_mm_s2", ref["dsr_acceleration_mm_s2"])
    assert value == pytest.approx(ref, rel=1e-9)


def symmetric_four_mounts():
    """A body with Ixx = Iyy on four identical mounts at (±a, ±a): roll and pitch coincide
    (closed form ω² = 4 k a² / I for both), so the optimum has a repeated eigenvalue."""
    return {
        "bodies": {"engine": {"mass_kg": 100.0, "cg_mm": [0, 0, 0],
                              "inertia_kg_m2": [5.0, 5.0, 7.0], "dofs": ["z", "rx", "ry"]}},
        "elements": {f"m{i}": {"body": "engine", "point_mm": [sx * 250, sy * 250, 0],
                               "rates_n_per_mm": [100, 100, 100]}
                     for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)])},
        "design": {
            "variables": [{"element": "m0", "axis": "w", "lower_n_per_mm": 10,
                           "upper_n_per_mm": 1000}],
            "links": [{"kind": "ratio", "a": f"m{i}.w", "b": "m0.w"} for i in (1, 2, 3)],
            "constraints": {"windows": [{"mode": "engine.rx", "lo_hz": 14.0},
                                        {"mode": "engine.ry", "lo_hz": 14.0}]},
            "objective": {"rate_deviation": 1.0},
        },
    }


def test_repeated_eigenvalue_at_optimum_converges_and_verifies():
    dp = design_problem(from_dict(symmetric_four_mounts()))
    res = case_driver.solve(dp)
    assert res.status == Status.OPTIMAL and res.verified
    # closed form: 4 k a² = I ω² at ω = 2π·14 Hz, a = 0.25 m, I = 5 kg·m²
    k = 5.0 * (2 * math.pi * 14.0) ** 2 / (4 * 0.25**2) / 1e3
    assert res.variables["m0.w"] == pytest.approx(k, rel=1e-6)
    f = res.verification.modes.frequencies_hz
    assert sorted(f)[1] == pytest.approx(sorted(f)[2], rel=1e-9)  # roll = pitch


def crossing_problem():
    """Engine bounce (z) at 8 Hz on a mount to ground, weakly coupled (5 N/mm) to a wheel whose
    hop is at 13 Hz: a window asks engine bounce above 16 Hz, so the tracked engine mode must
    cross (veer past) the wheel-hop mode."""
    return {
        "bodies": {
            "engine": {"mass_kg": 120.0, "cg_mm": [0, 0, 500], "inertia_kg_m2": [4, 4, 4],
                       "dofs": ["z"]},
            "wheel_FL": {"mass_kg": 30.0, "cg_mm": [0, 0, 0], "inertia_kg_m2": [1, 1, 1],
                         "dofs": ["z"]},
        },
        "elements": {
            "mount": {"body": "engine", "point_mm": [0, 0, 400],
                      "rates_n_per_mm": [300, 300, 300]},
            "link": {"kind": "bushing", "body": "engine", "to": "wheel_FL",
                     "point_mm": [0, 0, 200], "rates_n_per_mm": [5, 5, 5]},
            "tyre": {"kind": "tyre", "body": "wheel_FL", "point_mm": [0, 0, 0],
                     "rates_n_per_mm": [100, 100, 200]},
        },
        "design": {
            "variables": [{"element": "mount", "axis": "w", "lower_n_per_mm": 50,
                           "upper_n_per_mm": 5000}],
            "constraints": {"windows": [{"mode": "engine.z", "lo_hz": 16.0}]},
            "objective": {"rate_deviation": 1.0},
        },
    }


def test_tracked_mode_crosses_wheel_hop_and_identity_is_verified():
    problem = from_dict(crossing_problem())
    dp = design_problem(problem)
    from mountopt.model.modal import solve_modes

    start = solve_modes(problem.system)
    assert start.dominant_bodies[0] == "engine"  # engine bounce below wheel hop at the start
    res = case_driver.solve(dp)
    assert res.status == Status.OPTIMAL and res.verified
    modes = res.verification.modes
    j = res.verification.identity["engine.z"]
    assert modes.frequencies_hz[j] >= 16.0 * (1 - 1e-6)
    assert j == 1 and modes.dominant_bodies[0] == "wheel_FL"  # the two modes swapped order
    assert res.verification.tracked == {"engine.z": 1}  # the solver's pair is the same mode
    # the identity line says which label, where it started and what it is now
    identity = [c for c in res.verification.checks if c.name.startswith("mode identity")]
    assert [c.name for c in identity] == [
        "mode identity engine.z: start mode 1 (engine vertical) is now mode 2, mostly "
        "engine.z (vertical)"]
    assert identity[0].satisfied


def test_identity_line_names_the_label_the_start_and_the_mode_now():
    """A solver pair labelled engine.x that ends on another mode than the one the KEF-based
    checks take as engine.x: the line gives the label, its start mode, the mode it matches now
    with that mode's dominant DOF, and the mode the checks use (review L12). Dataset A
    (problems/nvhteam_6dof.yaml) at its baseline; the facts the wording states are computed
    here from the KEF matrix."""
    from mountopt.model.problem import load_problem

    dp = design_problem(load_problem(Path(__file__).parents[1] / "problems/nvhteam_6dof.yaml"))
    ver0 = verify(dp, dp.baseline)
    modes = ver0.modes
    engine = [i for i, lab in enumerate(modes.dof_labels) if lab.startswith("engine.")]
    dominant = [modes.dof_labels[engine[int(np.argmax(modes.kef[engine, j]))]]
                for j in range(len(modes))]
    x = ver0.identity["engine.x"]  # the start mode labelled engine.x
    other = next(j for j in range(len(modes)) if j != x)
    assert dominant[x] == "engine.x" and dominant[other] != "engine.x"
    # the solver's engine.x eigenvector as if it had ended on mode `other`
    ver = verify(dp, dp.baseline, tracked_shapes={"engine.x": modes.shapes[:, other]})
    direction = {"engine.y": "lateral", "engine.z": "vertical"}[dominant[other]]
    assert ver.tracked == {"engine.x": other}
    assert ver.checks[-1].name == (
        f"mode identity engine.x: start mode {x + 1} (engine fore-aft) is now mode "
        f"{other + 1}, mostly {dominant[other]} ({direction}); the engine.x checks use mode "
        f"{x + 1} (the mode with most engine.x kinetic energy)")
    assert ver.checks[-1].value == pytest.approx(1.0)  # its own shape: MAC 1


def test_verification_rejects_a_design_that_violates_a_constraint():
    # a design below the window must never verify (the 1-DOF closed form gives f = 7.1 Hz)
    dp = design_problem(from_dict(one_dof(lo_hz=10.0)))
    ver = verify(dp, np.array([200e3]))
    assert not ver.satisfied
    f = math.sqrt(200e3 / 100.0) / (2 * math.pi)
    assert ver.checks[0].value == pytest.approx(f, rel=1e-12)


def test_infeasible_window_is_not_reported_optimal():
    # closed form: the stiffest rate (1000 N/mm) gives f = √(1e6/100)/2π = 15.9 Hz < 20 Hz
    dp = design_problem(from_dict(one_dof(lo_hz=20.0)))
    res = case_driver.solve(dp)
    assert res.status != Status.OPTIMAL and not res.verified


def test_problem_structure_is_reused_for_new_bounds():
    dp = design_problem(from_dict(one_dof(lo_hz=10.0)))
    form = ipopt.IpoptFormulation(dp)
    first = case_driver.solve(dp, formulation=form)
    second = case_driver.solve(dp, formulation=form, lower=np.array([500e3]))
    assert first.variables["m.w"] < 500
    assert second.variables["m.w"] == pytest.approx(500.0, rel=1e-8)  # the new bound is active
    assert second.stats.build_time_s == 0.0


def test_invalid_design_references_give_clear_errors():
    from mountopt.model.problem import ProblemError

    data = copy.deepcopy(one_dof())
    data["design"]["variables"][0]["element"] = "nope"
    with pytest.raises(ProblemError, match=r"design.variables\[0\].element: 'nope'"):
        design_problem(from_dict(data))
    data = copy.deepcopy(one_dof())
    data["design"]["variables"][0]["start_n_per_mm"] = 5000
    with pytest.raises(ProblemError, match="start_n_per_mm: 5000"):
        design_problem(from_dict(data))


def test_closed_form_eigen_derivatives_equal_automatic_differentiation():
    # the hand-written Jacobian and Lagrangian Hessian of the square eigenpair block against
    # CasADi's own AD of the same expressions, at a random point with random multipliers
    import casadi as ca

    data = two_mass_problem()
    data["excitation"] = {"idle_rpm": 850, "harmonics": [{"order": 1, "force_n": [0, 0, 100]}]}
    data["dsr"] = {"body": "engine", "point_mm": [100, 0, 0]}
    data["damping"] = {"loss_factor": 0.1}
    data["design"]["objective"] = {"dsr_idle": 1.0, "deflection_max": 1.0}
    data["design"]["constraints"]["decoupling"] = [{"mode": "engine.z", "min_percent": 40}]
    form = ipopt.IpoptFormulation(design_problem(from_dict(data)))
    assert form.eigen_form == "square"
    rng = np.random.default_rng(3)
    x = form.start_point() + 0.01 * rng.standard_normal(form.X.shape[0])
    lam = rng.standard_normal(form.lbg.size)
    G = form.g_function(form.X)
    jac = form._scalar_jacobian(form.X, G)
    hess = form._hessian_of_lagrangian(form.X, form.objective_expr)
    ad_jac = ca.Function("aj", [form.X], [ca.jacobian(G, form.X)])
    lam_sym = ca.MX.sym("l", form.lbg.size)
    ad_hess = ca.Function("ah", [form.X, lam_sym], [ca.hessian(
        0.7 * form.objective_expr + ca.dot(lam_sym, G), form.X)[0]])
    J1, J2 = np.array(jac(x, [])[1].full()), np.array(ad_jac(x).full())
    H1, H2 = np.array(hess(x, [], 0.7, lam).full()), np.triu(np.array(ad_hess(x, lam).full()))
    assert np.max(np.abs(J1 - J2)) <= 1e-10 * max(1.0, np.max(np.abs(J2)))
    assert np.max(np.abs(H1 - H2)) <= 1e-10 * max(1.0, np.max(np.abs(H2)))


@pytest.mark.parametrize("form_name", ["square", "subset"])
def test_subset_and_square_eigen_forms_agree(form_name):
    # the same coupled crossing problem with every pair as variables, or the tracked ones
    # only; each form against the closed-form optimum. Only z DOFs: the points do not matter,
    # K = [[k + c, −c], [−c, c + t]], M = diag(m_e, m_w) with link c = 5 N/mm, tyre t = 200
    # N/mm. rate_deviation pulls k down to the baseline 300 N/mm (8 Hz), so the window is
    # active: λ = (2π·16 Hz)² is an eigenvalue, det(K − λM) = 0 ⇔
    # k = m_e λ − c + c²/(c + t − m_w λ). It is the upper one (λ > (c + t)/m_w, wheel hop
    # 13.2 Hz), the engine mode after the crossing (test above).
    data = crossing_problem()
    data["design"]["solver"] = {"eigen_form": form_name}
    dp = design_problem(from_dict(data))
    form = ipopt.IpoptFormulation(dp)
    assert form.eigen_form == form_name  # the parametrised form is the one solved
    res = case_driver.solve(dp, formulation=form)
    assert res.status == Status.OPTIMAL and res.verified
    b, e = data["bodies"], data["elements"]
    m_e, m_w = b["engine"]["mass_kg"], b["wheel_FL"]["mass_kg"]
    c, t = e["link"]["rates_n_per_mm"][2] * 1e3, e["tyre"]["rates_n_per_mm"][2] * 1e3
    lam = (2 * math.pi * data["design"]["constraints"]["windows"][0]["lo_hz"]) ** 2
    assert lam > (c + t) / m_w
    k = m_e * lam - c + c**2 / (c + t - m_w * lam)
    assert res.variables["mount.w"] == pytest.approx(k / 1e3, rel=1e-6)


def test_closed_form_bilinear_derivatives_equal_automatic_differentiation():
    """The subset form's eigen residual, harmonic and static blocks have their Jacobian and
    Hessian written in closed form (_bilinear_derivatives); they must equal CasADi's own AD of
    the same NLP. The paper case has dampers, a loss factor and load cases, and the objective
    here mixes terms so that epigraph and rest rows are present too."""
    import casadi as ca
    from mountopt.model.problem import load_problem
    from mountopt.optim.tradeoff import with_objective

    dp = design_problem(load_problem(PROBLEMS / "paper_16dof.yaml"))
    dp = with_objective(dp, {"dsr_idle": 1.0, "deflection_max": 0.5, "mount_force_sum": 0.2})
    form = ipopt.IpoptFormulation(dp, envelope=True)
    assert form.eigen_form == "subset" and form._bilinear
    rng = np.random.default_rng(5)
    x = form.start_point() * (1 + 0.05 * rng.standard_normal(form.X.shape[0]))
    lam = rng.standard_normal(form.lbg.size)
    G = form.g_function(form.X)
    lam_sym = ca.MX.sym("l", form.lbg.size)
    ad = ca.Function("ad", [form.X, lam_sym], [ca.jacobian(G, form.X), ca.triu(ca.hessian(
        0.7 * form.objective_expr + ca.dot(lam_sym, G), form.X)[0])])
    J_ad, H_ad = (np.array(ca.densify(M).full()) for M in ad(x, lam))
    J = np.array(ca.densify(form.solver.get_function("nlp_jac_g")(x, [])[1]).full())
    H = np.array(ca.densify(form.solver.get_function("nlp_hess_l")(x, [], 0.7, lam)).full())
    assert np.max(np.abs(J - J_ad)) <= 1e-10 * np.max(np.abs(J_ad))
    assert np.max(np.abs(H - H_ad)) <= 1e-10 * np.max(np.abs(H_ad))
