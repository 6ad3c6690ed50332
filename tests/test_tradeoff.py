"""compare, sweep and pareto (issue 6) on small problems with independent checks."""

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mountopt.model.modal import solve_modes
from mountopt.model.problem import from_dict, load_problem
from mountopt.optim.compare import compare
from mountopt.optim.design import design_problem
from mountopt.optim.tradeoff import pareto, sweep

from mountopt.cli import main

G = 9.80665  # standard gravity, m/s² per g (the unit of load_cases accel_g)


def closed_form(data: dict, scale: float) -> dict:
    """Independent 2-DOF (z, ry) model of the small problem with both mount rates × scale,
    written out by hand (not model.system / model.response / model.loads).

    A point at (x, 0, 0) on the body moves d_z = z − x·ry (d = t + θ × r), so a vertical
    spring k there adds k·[1, −x]ᵀ[1, −x] to K; M = diag(m, I_yy). The x and y rates do no
    work: with the points on the x axis and only z, ry free, d_x = d_y = 0.
    - frequencies: generalised eigenvalues of (K, M);
    - DSR at idle: (K(1 + iη) − ω²M)·X = F, F = (F_z, M_y), ω = order · 2π·rpm/60, DSR
      acceleration ω²·|X_z − x_dsr·X_ry| (one order: the root-sum-square is that amplitude);
    - static deflections: K·u = (m·a_z·g, 0) (the CG at the origin: no moment), static rates
      = dynamic (no static_ratio declared: model.loads' documented default 1), each mount's
      vertical deflection u_z − x·u_ry.
    """
    import scipy.linalg

    body = data["bodies"]["engine"]
    M = np.diag([body["mass_kg"], body["inertia_kg_m2"][1]])
    x = {n: e["point_mm"][0] * 1e-3 for n, e in data["elements"].items()}
    K = np.zeros((2, 2))
    for n, e in data["elements"].items():
        row = np.array([1.0, -x[n]])
        K += scale * e["rates_n_per_mm"][2] * 1e3 * np.outer(row, row)
    freqs = np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)) / (2 * np.pi)
    ex = data["excitation"]
    (h,) = ex["harmonics"]
    w = h["order"] * 2 * np.pi * ex["idle_rpm"] / 60
    eta = data["damping"]["loss_factor"]
    X = np.linalg.solve(K * (1 + 1j * eta) - w**2 * M, [h["force_n"][2], h["moment_n_m"][1]])
    dsr = w**2 * abs(X[0] - data["dsr"]["point_mm"][0] * 1e-3 * X[1]) * 1e3  # mm/s²
    deflection = {}
    for case, c in data["load_cases"]["cases"].items():
        u = np.linalg.solve(K, [body["mass_kg"] * c["accel_g"][2] * G, 0.0])
        deflection[case] = {n: (u[0] - x[n] * u[1]) * 1e3 for n in x}  # mm
    return {"frequencies_hz": freqs, "dsr_mm_s2": dsr, "deflection_mm": deflection}


def closed_form_feasible(data: dict, scale: float) -> bool:
    """The declared constraints on the closed form: every mode outside the isolation band
    (f_exc/ratio, f_exc·ratio), f_exc = order·rpm/60, and every limited |deflection| ≤ limit."""
    cf = closed_form(data, scale)
    ex = data["excitation"]
    f_exc = ex["order"] * ex["idle_rpm"] / 60
    ratio = data["design"]["constraints"]["isolation"]["ratio"]
    isolated = all(f <= f_exc / ratio or f >= f_exc * ratio for f in cf["frequencies_hz"])
    limits = data["load_cases"]["limits"]
    within = all(abs(d[lim["element"]]) <= lim["limit_mm"]
                 for d in cf["deflection_mm"].values() for lim in limits)
    return isolated and within


@pytest.fixture(scope="module")
def dp(small_problem):
    return design_problem(from_dict(small_problem(), "small.yaml"))


def test_compare_rows_are_verified_by_numpy_and_judged_against_ipopt(dp):
    from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
    from mountopt.optim.verify import verify

    out = compare(dp, de_maxiter=15, de_popsize=8, seed=0)
    rows = {r["method"]: r for r in out["runs"]}
    ipopt_row = rows["ipopt (baseline start)"]
    assert ipopt_row["verified"]
    refs = objective_refs(dp)
    for r in out["runs"]:
        if r["k"] is None:
            continue
        # independent re-evaluation: the row's numbers are the numpy model's, not the solver's
        ver = verify(dp, r["k"])
        assert r["max_violation"] == pytest.approx(ver.max_violation, abs=1e-12)
        assert r["objective"] == pytest.approx(
            weighted_objective(dp, objective_terms(dp, r["k"]), refs), rel=1e-12)
        if r["verified"]:
            tol = 1e-6 * max(1.0, abs(ipopt_row["objective"]))
            within = abs(r["objective"] - ipopt_row["objective"]) <= tol
            assert within or r["vs_ipopt"] in ("worse", "better")
            assert r["vs_ipopt"] == ("equal" if within else r["vs_ipopt"])
    assert sum(r["best"] for r in out["runs"]) == 1


def test_sweep_scale_one_matches_modes_and_respond(dp, small_problem):
    scales = [0.5, 1.0, 2.0]
    out = sweep(dp, scales)
    row = out["rows"][1]
    modes = solve_modes(dp.system)  # the baseline, as `mountopt modes` computes it
    f = sorted(m["frequency_hz"] for m in row["engine_modes"])
    assert f == pytest.approx(sorted(modes.frequencies_hz), rel=1e-10)
    # the DSR of every row against the hand-written 2-DOF harmonic solve (closed_form)
    for s, r in zip(scales, out["rows"], strict=True):
        cf = closed_form(small_problem(), s)
        assert sorted(m["frequency_hz"] for m in r["engine_modes"]) == pytest.approx(
            cf["frequencies_hz"], rel=1e-10)
        assert r["dsr_idle_mm_s2"] == pytest.approx(cf["dsr_mm_s2"], rel=1e-10)


def test_sweep_frequencies_grow_with_root_of_scale_on_rigid_base(dp):
    # closed form: K → sK with M fixed scales every ω² by s, so f(s) = √s · f(1)
    scales = [0.3, 1.0, 3.0]
    out = sweep(dp, scales)
    base = np.array(sorted(m["frequency_hz"] for m in out["rows"][1]["engine_modes"]))
    for s, row in zip(scales, out["rows"], strict=True):
        f = np.array(sorted(m["frequency_hz"] for m in row["engine_modes"]))
        assert f == pytest.approx(math.sqrt(s) * base, rel=1e-10)


def test_sweep_reports_where_constraints_change(dp, small_problem):
    data = small_problem()
    scales = np.geomspace(0.2, 5.0, 25)
    out = sweep(dp, scales)
    for t in out["transitions"]:
        a, b = t["between"]
        ra = next(r for r in out["rows"] if r["scale"] == a)
        rb = next(r for r in out["rows"] if r["scale"] == b)
        assert ra["checks"][t["constraint"]] != rb["checks"][t["constraint"]]
    # every row's verdict against the closed form (closed_form_feasible)
    expected = [closed_form_feasible(data, s) for s in scales]
    assert [r["feasible"] for r in out["rows"]] == expected
    # No scale of this problem is feasible, so nothing is recommended. Closed form at scale 1:
    # the 2.5 g bump deflects the rear mount 17.65 mm > 12 mm, so s ≥ 17.65/12 = 1.47 is
    # needed, while pitch (8.35 Hz·√s) enters the band at (10.017/8.35)² = 1.44; both modes
    # above 20.04 Hz needs s ≥ (20.04/6.19)² ≈ 10.5, outside the sweep, and one on each side
    # needs f_pitch/f_bounce ≥ ratio² = 2 (it is 1.35 at every s).
    cf = closed_form(data, 1.0)
    f_lo, f_hi = (850 / 60) / math.sqrt(2), (850 / 60) * math.sqrt(2)
    s_deflection = abs(cf["deflection_mm"]["bump"]["rear"]) / 12.0
    s_pitch_in_band = (f_lo / cf["frequencies_hz"][1]) ** 2
    assert s_deflection > s_pitch_in_band
    assert (f_hi / cf["frequencies_hz"][0]) ** 2 > scales[-1]
    assert cf["frequencies_hz"][1] / cf["frequencies_hz"][0] < 2
    assert not any(expected) and out["recommended"] is None


def test_sweep_recommends_the_best_feasible_scale(small_problem):
    """The small problem with the deflection limits raised to 20 mm: by the closed form the
    rear bump deflection (17.65 mm × 1/s) is then within limit from s = 0.88 and pitch stays
    below the band up to s = 1.44, so some scales are feasible. The recommended scale is the
    feasible one of least objective; the objective is the DSR alone (weight 1, divided by
    its baseline value), so it is the feasible scale of least closed-form DSR."""
    data = small_problem()
    for lim in data["load_cases"]["limits"]:
        lim["limit_mm"] = 20
    dp20 = design_problem(from_dict(data, "small_20mm.yaml"))
    scales = np.geomspace(0.2, 5.0, 25)
    out = sweep(dp20, scales)
    expected = [closed_form_feasible(data, s) for s in scales]
    assert [r["feasible"] for r in out["rows"]] == expected
    feasible = [s for s, ok in zip(scales, expected, strict=True) if ok]
    assert len(feasible) >= 2  # a real choice between scales
    best = min(feasible, key=lambda s: closed_form(data, s)["dsr_mm_s2"])
    assert out["recommended"] == pytest.approx(best, rel=1e-12)
    rec = next(r for r in out["rows"] if r["scale"] == out["recommended"])
    assert rec["feasible"]
    assert rec["objective"] == min(r["objective"] for r in out["rows"] if r["feasible"])


def test_sweep_never_recommends_a_scale_outside_the_rate_bounds(small_problem, tmp_path, capsys):
    """The 20 mm problem above with both rate variables bounded to [105, 400] N/mm (start 110):
    at scale s both rates are 100·s N/mm, so scales below 1.05 leave the box. Scale 1.0, the
    best scale by the closed-form constraints alone, is then no design of the problem."""
    import yaml

    data = small_problem()
    for lim in data["load_cases"]["limits"]:
        lim["limit_mm"] = 20
    for v in data["design"]["variables"]:
        v.update(lower_n_per_mm=105, start_n_per_mm=110)
    dp_box = design_problem(from_dict(data, "small_box.yaml"))
    scales = np.geomspace(0.2, 5.0, 25)
    out = sweep(dp_box, scales)
    in_box = [105 <= 100 * s <= 400 for s in scales]
    expected = [closed_form_feasible(data, s) and ok for s, ok in zip(scales, in_box, strict=True)]
    assert [r["feasible"] for r in out["rows"]] == expected

    def dsr(s):
        return closed_form(data, s)["dsr_mm_s2"]

    unboxed = min((s for s in scales if closed_form_feasible(data, s)), key=dsr)
    assert unboxed == pytest.approx(1.0, rel=1e-12)  # the best without the box is outside it
    best = min((s for s, ok in zip(scales, expected, strict=True) if ok), key=dsr)
    assert out["recommended"] == pytest.approx(best, rel=1e-12) and best > 1.05
    at_one = next(r for r in out["rows"] if r["scale"] == pytest.approx(1.0, rel=1e-12))
    assert at_one["outside_bounds"] == ["front.w", "rear.w"]
    assert at_one["checks"]["bounds front.w [105, 400] N/mm"] is False
    # the CLI shows why the scale is infeasible and recommends the in-box scale
    path = tmp_path / "small_box.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["sweep", str(path), "--from", "0.2", "--to", "5", "--steps", "25",
                 "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if line.startswith("1.000 "))
    assert row.split()[1:4] == ["no", "2", "outside"]
    assert f"recommended scale: {best:.3f}" in text


def test_pareto_points_are_monotone_non_dominated_and_within_epsilon(dp):
    out = pareto(dp, points=6)
    pts = [p for p in out["points"] if p["verified"]]
    assert len(pts) >= 4
    for p in pts:
        assert p["max_deflection_mm"] <= p["epsilon_mm"] * (1 + 1e-6)
    nvh = [p["nvh"] for p in pts]
    assert all(b <= a * (1 + 1e-6) for a, b in zip(nvh, nvh[1:], strict=False))  # monotone
    for p in pts:  # no other point is at least as good in both and better in one
        for q in pts:
            dominated = (q["nvh"] <= p["nvh"] * (1 - 1e-6)
                         and q["max_deflection_mm"] <= p["max_deflection_mm"] * (1 - 1e-6))
            assert not dominated


@pytest.mark.slow  # over ~6 s in the default run's measurements
def test_cli_compare_sweep_pareto_write_outputs(tmp_path, capsys, small_problem):
    import yaml

    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(small_problem()))
    out = tmp_path / "res"
    code = main(["sweep", str(path), "--steps", "8", "--json", "--out", str(out)])
    payload = json.loads(capsys.readouterr().out)
    # by the closed form no scale of the small problem is feasible (the 12 mm bump limit needs
    # s ≥ 1.47 where pitch is in the band: test_sweep_reports_where_constraints_change), so the
    # sweep has nothing to recommend and exits 1
    scales = [r["scale"] for r in payload["rows"]]
    assert not any(closed_form_feasible(small_problem(), s) for s in scales)
    assert payload["recommended"] is None and code == 1
    assert len(payload["rows"]) == 8
    assert (out / "small" / "sweep" / "sweep.png").exists()
    code = main(["pareto", str(path), "--points", "4", "--json", "--out", str(out)])
    front = json.loads(capsys.readouterr().out)
    assert code == 0 and len(front["points"]) == 4
    for p in front["points"]:  # each a verified design within its ε
        assert p["verified"] and p["max_deflection_mm"] <= p["epsilon_mm"] * (1 + 1e-4)
    assert (out / "small" / "pareto" / "pareto.csv").exists()
    # every verified point is a problem file that reproduces its design
    designs = out / "small" / "pareto" / "designs"
    verified = [i for i, p in enumerate(front["points"]) if p["verified"]]
    assert sorted(f.name for f in designs.iterdir()) == [f"point_{i:02d}.yaml" for i in verified]
    i = verified[0]
    point = load_problem(designs / f"point_{i:02d}.yaml")
    for name, value in front["points"][i]["variables"].items():
        element, axis = name.split(".")
        got = point.spec.elements[element].rates_n_per_mm["uvw".index(axis)]
        assert got == pytest.approx(value, rel=1e-6), name
    assert main(["compare", str(path), "--de-maxiter", "5", "--json", "--out", str(out)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert {r["method"] for r in payload["runs"]} >= {"ipopt (baseline start)",
                                                     "scipy slsqp (exact CasADi derivatives)"}
    import csv

    with open(out / "small" / "compare" / "compare.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    for row, run in zip(table, payload["runs"], strict=True):  # numbers, at full precision
        assert float(row["objective"]) == run["objective"], row
    for name in ("compare.md", "compare.csv", "compare.png", "design.yaml"):
        assert (out / "small" / "compare" / name).exists()


def test_differential_evolution_stops_at_a_target_and_at_its_time_budget(dp):
    """The benchmark's time-to-target measure: DE stops once a verified candidate reaches the
    target (any verified one, for an infinite target) or once its time budget is spent."""
    from mountopt.optim.compare import run_differential_evolution
    from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
    from mountopt.optim.verify import verify

    reached = run_differential_evolution(dp, seed=0, maxiter=200, popsize=8,
                                         target=math.inf, time_limit_s=60.0)
    assert reached["time_to_target_s"] is not None
    assert reached["time_to_target_s"] <= reached["wall_time_s"]
    assert reached["iterations"] < 200  # stopped by the target, not by maxiter
    best = reached["best_verified_objective"]
    # the best verified candidate is at least as good as the returned (verified) design
    if verify(dp, reached["k"]).satisfied:
        assert best <= weighted_objective(dp, objective_terms(dp, reached["k"]),
                                          objective_refs(dp)) + 1e-12
    budget = run_differential_evolution(dp, seed=0, maxiter=10_000, popsize=8,
                                        target=-1.0, time_limit_s=0.5)
    assert budget["time_to_target_s"] is None  # a negative objective is never reached
    assert budget["iterations"] < 10_000 and budget["wall_time_s"] < 30.0


def test_sweep_exits_1_when_no_scale_is_feasible(tmp_path, capsys):
    # infeasible_window.yaml: the relaxation certifies no rate in the box meets the window, so
    # no common scale inside the box can (its design-problem comment and test_convex)
    root = Path(__file__).resolve().parents[1]
    code = main(["sweep", str(root / "problems" / "infeasible_window.yaml"), "--steps", "8",
                 "--json", "--out", str(tmp_path)])
    payload = json.loads(capsys.readouterr().out)
    assert payload["recommended"] is None and code == 1


def test_pareto_deflections_are_those_of_the_moved_mounts(small_problem):
    # with a mount position as a variable, each point's max deflection must be that of its
    # own geometry (the declared one understated it and moved points across ε); reference: the
    # point's rates and position written into the problem dict and loaded afresh
    from mountopt.optim.objective import max_mount_deflection_mm

    data = small_problem()
    data["design"]["positions"] = [{"element": "front", "lower_mm": [250, 0, 0],
                                    "upper_mm": [350, 0, 0]}]
    out = pareto(design_problem(from_dict(data)), points=4)
    moved = 0
    for p in (q for q in out["points"] if q["verified"]):
        d = copy.deepcopy(data)
        for name in ("front", "rear"):
            d["elements"][name]["rates_n_per_mm"][2] = p["variables"][f"{name}.w"]
        d["elements"]["front"]["point_mm"] = [p["variables"][f"front.position[{i}]"]
                                              for i in range(3)]
        moved += abs(d["elements"]["front"]["point_mm"][0] - 300) > 1e-3
        d.pop("design")
        expected = max_mount_deflection_mm(from_dict(d), "engine")
        assert p["max_deflection_mm"] == pytest.approx(expected, rel=1e-9)
    assert moved  # the check above is about geometry only if some point moved the mount
