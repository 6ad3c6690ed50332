"""Optimisation through frequency-dependent rates (issue 24 item 7): the implicit derivative
of a self-consistent frequency, solve / check / robust on a dynamic problem, each result
re-evaluated here by model.dynamic_modes, and the flat-table limit of the constant-rate solve.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.optimize
import yaml
from mountopt.model.dynamic_modes import frequency_gradient, self_consistent_modes
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict
from mountopt.optim.design import design_problem
from mountopt.optim.solve_policy import solve_declared

from mountopt.cli import main

# test input: rubber mounts 0.7× static, 1.0× at 14.17 Hz, stiffening above (as
# problems/paper_16dof_dynamic.yaml), η rising with f
TABLE = [[0, 0.7, 0.06], [14.17, 1.0, 0.10], [50, 1.1, 0.12], [200, 1.2, 0.14]]
HYDRO = {"rubber_scale": 0.6, "rubber_loss_factor": 0.08, "fluid_scale": 0.5,
         "compliance_ratio": 0.9, "track_hz": 10, "track_damping_ratio": 0.3}
WINDOWS = [{"mode": "engine.z", "lo_hz": 8.0, "hi_hz": 9.0},
           {"mode": "engine.rx", "lo_hz": 9.5, "hi_hz": 12.0}]


def six_dof(table=TABLE, hydromount=False, loss_factor=0.1, tolerances=False):
    """Test input: a 150 kg engine on four unlike mounts, rigid base (6 DOF); design: the u
    and w rates of every mount, windows on bounce and roll, the least rate change."""
    def mount(point, rates):
        el = {"body": "engine", "point_mm": point, "rates_n_per_mm": rates,
              "loss_factor": loss_factor}
        if table is not None:
            el["dynamic"] = {"table": table}
        return el

    elements = {"m1": mount([250, 200, 400], [120, 90, 200]),
                "m2": mount([260, -210, 420], [110, 80, 180]),
                "m3": mount([-240, 190, 380], [100, 95, 210]),
                "m4": mount([-250, -200, 450], [130, 85, 190])}
    if hydromount:
        elements["m2"]["dynamic"] = {"hydromount": HYDRO, "axes": ["w"]}
    return {
        "name": "six_dynamic",
        "bodies": {"engine": {"mass_kg": 150, "cg_mm": [0, 0, 500],
                              "inertia_kg_m2": [4.0, 6.0, 7.0], "crank_axis": [0, 1, 0]}},
        "elements": elements,
        "excitation": {"body": "engine", "idle_rpm": 900,
                       "harmonics": [{"order": 1, "force_n": [0, 0, 300]}]},
        # ±5 % per mount, one factor per element (2^4 corners), for robust
        **({"tolerances": {"rates_percent": 5, "correlation": "per_element"}}
           if tolerances else {}),
        "load_cases": {"body": "engine", "static_ratio": 0.7,
                       "cases": {"weight": {"accel_g": [0, 0, -1]}}},
        "design": {
            "variables": [{"element": f"m{i}", "axis": a, "lower_n_per_mm": 30,
                           "upper_n_per_mm": 600} for i in range(1, 5) for a in "uw"],
            "constraints": {"windows": WINDOWS},
            "objective": {"rate_deviation": 1.0}},
    }


def dof_mode(modes, system, label) -> int:
    """The mode with the largest kinetic energy in DOF `label` (an independent identity)."""
    return int(np.argmax(modes.kef[system.dof_index(label)]))


# ---------------------------------------------------------------- implicit derivative


def test_frequency_gradient_matches_central_differences():
    p = from_dict(six_dof(hydromount=True))
    modes = self_consistent_modes(p.system).modes
    grad = frequency_gradient(p.system, modes)
    for name in ("m1", "m2", "m3"):  # m2: a hydromount on w, tables elsewhere
        rates = np.array(p.system.element(name).rates)
        for a in range(3):
            h = 1e-5 * rates[a]
            f = []
            for sign in (1, -1):
                r = rates.copy()
                r[a] += sign * h
                f.append(self_consistent_modes(p.system, {name: r}).modes.frequencies_hz)
            fd = (f[0] - f[1]) / (2 * h)
            assert np.max(np.abs(grad[name][:, a] - fd)) <= 1e-6 * np.max(np.abs(fd))
    # the frequency dependence matters: without the K_f term of the denominator (the slope of
    # the tables) the derivative of the lowest mode is off by more than 1 %
    from mountopt.model.system import element_deflection_map

    e = p.system.element("m1")
    f0 = modes.frequencies_hz[0]
    b_phi = element_deflection_map(p.system, e) @ modes.shapes[:, 0]
    frozen = e.dynamic.real_factor(f0) * b_phi**2 / (8 * math.pi**2 * f0)
    assert np.max(np.abs(frozen - grad["m1"][0]) / np.abs(grad["m1"][0])) > 0.01


def test_frequency_gradient_of_a_pure_bounce_has_its_closed_form():
    # one engine on four identical mounts at the CG's height: bounce is a pure z mode with
    # (2πf)²m = 4k(1 + a·f), so df/dk = 4(1 + a·f) / (8π²·m·f − 4k·a) (implicit function
    # theorem on the scalar equation)
    mass, kw, a = 150.0, 200e3, 0.01
    el = {"body": "engine", "rates_n_per_mm": [120.0, 90.0, kw / 1e3], "loss_factor": 0.1,
          "dynamic": {"table": [[0.0, 1.0, 0.1], [400.0, 1 + a * 400, 0.1]]}}
    p = from_dict({
        "bodies": {"engine": {"mass_kg": mass, "cg_mm": [0, 0, 500],
                              "inertia_kg_m2": [4.0, 6.0, 7.0], "crank_axis": [0, 1, 0]}},
        "elements": {f"m{i}": {**el, "point_mm": [x, y, 500]} for i, (x, y) in
                     enumerate([(250, 200), (250, -200), (-250, 200), (-250, -200)])}})
    f = scipy.optimize.brentq(lambda f: (2 * math.pi * f) ** 2 * mass - 4 * kw * (1 + a * f),
                              1.0, 100.0, xtol=1e-14)
    modes = self_consistent_modes(p.system).modes
    j = dof_mode(modes, p.system, "engine.z")
    grad = frequency_gradient(p.system, modes)
    closed = 4 * (1 + a * f) / (8 * math.pi**2 * mass * f - 4 * kw * a)
    # every mount's w rate moves the bounce by a quarter of the common rate's derivative
    assert sum(grad[f"m{i}"][j, 2] for i in range(4)) == pytest.approx(closed, rel=1e-9)


# ---------------------------------------------------------------------------- solve


def solved(data, **options):
    dp = design_problem(from_dict(data))
    return dp, solve_declared(dp, **options)


def test_solve_on_dynamic_rates_meets_the_windows_at_self_consistent_frequencies():
    dp, solution = solved(six_dof(hydromount=True), starts=1)
    result = solution.result
    assert str(result.status) == "optimal" and result.verified
    assert any("no certificate" in n for n in solution.notes)
    system = dp.system_at(result.k)
    sc = self_consistent_modes(system)  # independent re-evaluation
    tol = dp.spec.solver.verify_tol
    shifted = []
    for w in WINDOWS:
        j = dof_mode(sc.modes, system, w["mode"])
        f = sc.modes.frequencies_hz[j]
        assert w["lo_hz"] * (1 - tol) <= f <= w["hi_hz"] * (1 + tol)
        # each is a root of det(K(f) − (2πf)²M) = 0
        from mountopt.model.dynamic_modes import stiffness_at

        own = solve_modes(system, stiffness_at(system, f)).frequencies_hz
        assert np.min(np.abs(own - f)) <= 1e-9 * f
        shifted.append(abs(sc.nominal_frequencies_hz[j] - f))
    # the nominal (scale 1) modes would have been judged wrongly: they differ by > 0.1 Hz
    assert max(shifted) > 0.1
    # the design solve returns is the one verify judged, margins reported
    assert all(c.satisfied for c in result.verification.checks)


def flat_pair():
    """The six-DOF test input without tables and with a flat one (scale 1, η = the loss
    factor 0.1), each mount stating static_ratio 0.7 (which wins over the table's 0 Hz
    scale), with a DSR term and a deflection limit so every block of the NLP is present."""
    out = []
    for table in (None, [[0.0, 1.0, 0.1], [100.0, 1.0, 0.1]]):
        data = six_dof(table=table)
        for el in data["elements"].values():
            el["static_ratio"] = 0.7
        data["design"]["objective"] = {"rate_deviation": 1.0, "dsr_idle": 0.5}
        data["dsr"] = {"body": "engine", "point_mm": [300, 0, 500], "direction": "z"}
        data["load_cases"]["limits"] = [{"element": "m1", "axis": "w", "limit_mm": 30,
                                         "load_cases": ["weight"]}]
        data["design"]["solver"] = {"eigen_form": "subset"}
        out.append(data)
    return out


def test_flat_table_nlp_equals_the_constant_rate_nlp():
    # the per-mode form with K(f_j) ≡ K and K*(ω) ≡ K(1 + iη) is the subset form of the
    # constant-rate file: the same variables, constraint values and objective at any point
    from mountopt.optim.ipopt import IpoptFormulation

    const, flat = (IpoptFormulation(design_problem(from_dict(d))) for d in flat_pair())
    assert flat.dynamic and not const.dynamic
    assert list(flat._blocks) == list(const._blocks)
    x0 = const.start_point()
    assert flat.start_point() == pytest.approx(x0, rel=1e-12, abs=1e-12)
    rng = np.random.default_rng(0)
    for x in (x0, x0 * (1 + 0.05 * rng.standard_normal(len(x0)))):
        g_c = np.array(const.g_function(x).full()).ravel()
        g_f = np.array(flat.g_function(x).full()).ravel()
        assert np.max(np.abs(g_f - g_c)) <= 1e-12 * max(1.0, np.max(np.abs(g_c)))
        assert float(flat._f_function(x)) == pytest.approx(float(const._f_function(x)),
                                                           rel=1e-12)


@pytest.mark.slow
def test_flat_table_solve_reproduces_the_constant_rate_solve():
    # the whole search (constant: square form + global stage; flat: per-mode form, no global
    # stage) reaches the same optimum, to IPOPT's tolerance (~24 s for the constant one here)
    _, const = solved(six_dof(table=None), use_relaxation=False)
    _, flat = solved(six_dof(table=[[0.0, 1.0, 0.1], [100.0, 1.0, 0.1]]), use_relaxation=False)
    assert const.result.verified and flat.result.verified
    assert flat.result.k == pytest.approx(const.result.k, rel=1e-4)
    assert flat.result.objective == pytest.approx(const.result.objective, rel=1e-6)


def test_check_accepts_the_design_yaml_of_solve_on_a_dynamic_file(tmp_path, capsys):
    path = tmp_path / "six.yaml"
    path.write_text(yaml.safe_dump(six_dof()))
    out = tmp_path / "out"
    assert main(["solve", str(path), "--out", str(out), "--starts", "1", "--json"]) == 0
    solve = json.loads(capsys.readouterr().out)
    assert solve["status"] == "optimal" and solve["verified"]
    design = out / "six_dynamic" / "solve" / "design.yaml"
    code = main(["check", str(path), "--design", str(design), "--out", str(out), "--json"])
    check = json.loads(capsys.readouterr().out)
    assert code == 0 and check["design_feasible"]
    assert check["relaxation"]["model"] == "not run"
    assert "no certificate" in check["relaxation"]["notes"][0]
    assert check["screen"]["applies"] is False
    # check judged the design.yaml rates: the windows at their self-consistent frequencies
    from mountopt.model.problem import load_problem

    written = load_problem(design)
    sc = self_consistent_modes(written.system).modes
    for w in WINDOWS:
        row = next(c for c in check["constraints"] if c["name"].startswith(
            f"window {w['mode']} "))
        f = sc.frequencies_hz[dof_mode(sc, written.system, w["mode"])]
        assert row["value"] == pytest.approx(f, rel=1e-9)


def test_robust_on_a_dynamic_file_uses_self_consistent_modes(tmp_path, capsys):
    path = tmp_path / "six.yaml"
    path.write_text(yaml.safe_dump(six_dof(tolerances=True)))
    code = main(["robust", str(path), "--samples", "40", "--serial", "--no-plots",
                 "--out", str(tmp_path / "out"), "--json"])
    robust = json.loads(capsys.readouterr().out)
    assert code in (0, 1), robust
    assert robust["samples"] == 40
    system = from_dict(six_dof()).system
    sc = self_consistent_modes(system)
    for label in ("engine.x", "engine.y", "engine.z"):  # below 14.17 Hz: softer than nominal
        row = next(m for m in robust["modes"] if m["label"] == label)
        j = dof_mode(sc.modes, system, label)
        assert row["nominal_hz"] == pytest.approx(sc.modes.frequencies_hz[j], rel=1e-9)
        assert row["nominal_hz"] < sc.nominal_frequencies_hz[j] - 0.05  # not the nominal K's
    # the elasticities are the implicit derivatives: ∂ln f/∂ln k = k·(∂f/∂k)/f
    grad = frequency_gradient(system, sc.modes)
    el = robust["elasticities"]
    j = dof_mode(sc.modes, system, "engine.z")
    value = el["values"][el["modes"].index("engine.z")][el["rates"].index("m1.w")]
    k = system.element("m1").rates[2]
    assert value == pytest.approx(k * grad["m1"][j, 2] / sc.modes.frequencies_hz[j], rel=1e-9)



def test_sweep_on_dynamic_rates_reports_self_consistent_modes():
    from mountopt.optim.tradeoff import sweep
    from mountopt.optim.verify import verify

    dp = design_problem(from_dict(six_dof()))
    out = sweep(dp, [0.8, 1.0, 1.25])
    for row, s in zip(out["rows"], (0.8, 1.0, 1.25), strict=True):
        k = dp.baseline * s
        system = dp.system_at(k)
        sc = self_consistent_modes(system).modes  # independent re-evaluation
        f = sorted(m["frequency_hz"] for m in row["engine_modes"])
        assert f == pytest.approx(np.sort(sc.frequencies_hz).tolist(), rel=1e-9)
        assert row["feasible"] == verify(dp, k).satisfied
    # the scaled designs are not the nominal K's modes
    nominal = solve_modes(dp.system_at(dp.baseline)).frequencies_hz
    f1 = sorted(m["frequency_hz"] for m in out["rows"][1]["engine_modes"])
    assert np.max(np.abs(np.array(f1) - np.sort(nominal))) > 0.1



def test_pareto_on_dynamic_rates_gives_verified_points():
    # every point's design re-evaluated here: windows at its self-consistent frequencies, the
    # DSR with K*(f_idle) (model.response.dsr_idle), the deflection from the static solve
    from mountopt.model.loads import element_deflections, static_solve
    from mountopt.model.response import dsr_idle
    from mountopt.optim.tradeoff import pareto
    from mountopt.optim.verify import design_problem_at

    data = six_dof()
    data["dsr"] = {"body": "engine", "point_mm": [300, 0, 500], "direction": "z"}
    data["design"]["objective"] = {"dsr_idle": 1.0}
    data["load_cases"]["limits"] = [{"element": "m1", "axis": "w", "limit_mm": 30,
                                     "load_cases": ["weight"]}]
    dp = design_problem(from_dict(data))
    out = pareto(dp, 3)
    assert len(out["points"]) == 3
    tol = dp.spec.solver.verify_tol
    for p in out["points"]:
        assert p["verified"]
        k = np.array([p["variables"][v.name] * 1e3 for v in dp.variables])  # N/mm → N/m
        problem = design_problem_at(dp, k)
        sc = self_consistent_modes(problem.system).modes
        for w in WINDOWS:
            f = sc.frequencies_hz[dof_mode(sc, problem.system, w["mode"])]
            assert w["lo_hz"] * (1 - tol) <= f <= w["hi_hz"] * (1 + tol)
        assert p["nvh"] == pytest.approx(dsr_idle(problem)["dsr_acceleration_mm_s2"], rel=1e-6)
        u = static_solve(problem)["weight"]
        d = max(np.max(np.abs(v)) for name, v in element_deflections(problem.system, u).items()
                if name.startswith("m")) * 1e3
        assert p["max_deflection_mm"] == pytest.approx(d, rel=1e-6)


@pytest.mark.slow
def test_robust_solve_bounds_the_windows_by_self_consistent_corners():
    # design.robust: true on dynamic rates (~45 s here): the corner checks are the sorted
    # self-consistent frequencies at k(1 ∓ tol), recomputed here
    data = six_dof(tolerances=True)
    data["design"]["robust"] = True
    dp, solution = solved(data, starts=1)
    result = solution.result
    assert result.verified and result.robust is not None
    assert result.robust.theorem.startswith("dynamic rates")
    r = np.asarray(dp.rate_vector(result.k), dtype=float).reshape(-1)
    for check in result.robust.corner_checks:
        j = int(check.name.split("sorted mode ")[1].rstrip(")")) - 1
        factor = 0.95 if check.corner == "low" else 1.05
        system = dp.system_at(result.k).replace_elements([
            dataclasses.replace(e, rates=tuple(r[3 * i:3 * i + 3] * factor))
            for i, e in enumerate(dp.system.elements)])
        f = np.sort(self_consistent_modes(system).modes.frequencies_hz)
        assert check.value == pytest.approx(f[j], rel=1e-9)
        assert check.satisfied


@pytest.mark.slow
def test_the_dynamic_worked_example_solves_and_its_design_checks(tmp_path, capsys):
    # problems/paper_16dof_dynamic.yaml (README; ~2.5 min on 2 loaded cores): optimal and
    # verified; every engine mode of design.yaml, by its self-consistent frequency computed
    # here, lies outside the isolation band (f_idle/√2, √2·f_idle) = (10.02, 20.04) Hz
    # (model.excitation.isolation_band_hz, ratio √2); check --design accepts the design
    from pathlib import Path

    from mountopt.model.problem import load_problem

    path = Path(__file__).resolve().parents[1] / "problems" / "paper_16dof_dynamic.yaml"
    assert main(["solve", str(path), "--json", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["status"] == "optimal" and payload["verified"]
    design = tmp_path / "paper_16dof_dynamic" / "solve" / "design.yaml"
    written = load_problem(design)
    f_idle = written.excitation_hz
    lo, hi = f_idle / math.sqrt(2), f_idle * math.sqrt(2)
    sc = self_consistent_modes(written.system).modes
    engine = [j for j in range(len(sc.frequencies_hz)) if sc.dominant_bodies[j] == "engine"]
    assert len(engine) == 6
    tol = 1e-4 * hi  # design.solver.verify_tol on the band edge
    for j in engine:
        f = sc.frequencies_hz[j]
        assert f <= lo + tol or f >= hi - tol, (j, f)
    assert main(["check", str(path), "--design", str(design), "--out", str(tmp_path / "c")]) == 0


@pytest.mark.slow
def test_compare_runs_on_dynamic_rates_and_certifies_nothing(tmp_path, capsys):
    """compare on the six-DOF hydromount input: every verified row's objective is the rate
    deviation recomputed here from its rates (mean ((k − k₀)/k₀)², the file's rates as k₀),
    its windows hold at the self-consistent frequencies of its design (each a root of
    det(K(f) − (2πf)²M) = 0, checked here), and no convex row claims anything."""
    from mountopt.model.dynamic_modes import stiffness_at

    data = six_dof(hydromount=True)
    path = tmp_path / "six.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(["compare", str(path), "--de-maxiter", "4", "--de-popsize", "4", "--json",
                 "--out", str(tmp_path / "o")]) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = {r["method"]: r for r in payload["runs"]}
    convex = rows["ipopt (convex start, relaxed bounds)"]
    assert not convex["verified"] and "no certificate" in convex["note"]
    assert any("no convex lower bound: no certificate" in n for n in payload["notes"])
    base = {f"{e}.{a}": data["elements"][e]["rates_n_per_mm"]["uvw".index(a)]
            for e in ("m1", "m2", "m3", "m4") for a in "uw"}
    verified = [r for r in payload["runs"] if r["verified"]]
    assert any(r["method"].startswith("ipopt (baseline") for r in verified)
    for r in verified:
        dev = np.mean([((r["variables"][n] - b) / b) ** 2 for n, b in base.items()])
        assert r["objective"] == pytest.approx(dev, rel=1e-9)
        design = copy_with_rates(data, r["variables"])
        system = from_dict(design).system
        freqs = self_consistent_modes(system).modes.frequencies_hz
        for f in freqs:
            own = solve_modes(system, stiffness_at(system, f)).frequencies_hz
            assert np.min(np.abs(own - f)) <= 1e-9 * f
        for w in WINDOWS:  # some mode of the (one-body) engine lies in each window
            assert any(w["lo_hz"] * (1 - 1e-4) <= f <= w["hi_hz"] * (1 + 1e-4) for f in freqs)


def copy_with_rates(data: dict, variables: dict) -> dict:
    out = yaml.safe_load(yaml.safe_dump(data))
    for name, value in variables.items():
        e, a = name.split(".")
        out["elements"][e]["rates_n_per_mm"]["uvw".index(a)] = value
    return out
