"""The band objective (issue 28): `dsr_band`, the worst DSR over the speed bands of the
operating conditions (`excitation.conditions`), in the schema, the numpy model, the global
stage's smooth model and IPOPT, and through `solve`."""

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from mountopt.model.conditions import (
    FINE_STEP,
    SOLVER_STEP,
    band_conditions,
    band_grid,
    band_worst,
    condition_problem,
)
from mountopt.model.problem import ProblemError, ProblemErrors, from_dict
from mountopt.model.response import dsr_idle, reference_dsr_mm_s2
from mountopt.optim import global_search
from mountopt.optim.constraints import declared_constraints
from mountopt.optim.design import design_problem
from mountopt.optim.objective import objective_refs, objective_terms

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _data(name="paper_16dof_release.yaml"):
    return yaml.safe_load((PROBLEMS / name).read_text(encoding="utf-8"))


def _dsr_at(problem, rpm: float) -> float:
    """DSR at one speed by `dsr_idle` (its own per-order path, not the sweep the band uses),
    the excitation's idle moved to that speed."""
    spec = problem.spec.model_copy(update={"excitation": problem.spec.excitation.model_copy(
        update={"idle_rpm": rpm})})
    import dataclasses

    # inputs built from the new spec (so the problem keeps them): the condition's forces stay
    moved = dataclasses.replace(problem, spec=spec, inputs=dataclasses.replace(
        problem.inputs, spec=spec, excitation=dataclasses.replace(problem.inputs.excitation,
                                                                  idle_rpm=float(rpm))))
    assert moved.inputs.excitation.derived_terms is problem.inputs.excitation.derived_terms
    return reference_dsr_mm_s2(dsr_idle(moved))


@pytest.fixture(scope="module")
def release():
    return from_dict(_data(), "paper_16dof_release.yaml")


def test_release_file_states_the_idle_band(release):
    (c,) = band_conditions(release)
    assert c.rpm == (800.0, 900.0)  # idle 850 ± tolerances.idle_rpm_band 50


def test_band_worst_is_the_largest_dsr_over_the_band(release):
    """The band-worst against dsr_idle evaluated every 0.25 rpm: never below any of them and
    equal to their maximum to the resolution of that grid."""
    worst = band_worst(release)
    speeds = np.arange(800.0, 900.0 + 1e-9, 0.25)
    values = np.array([_dsr_at(release, r) for r in speeds])
    assert worst.dsr_mm_s2 >= values.max() * (1 - 1e-9)
    assert worst.dsr_mm_s2 == pytest.approx(values.max(), rel=1e-3)
    # the baseline band-worst (39.2 mm/s² over 800–900 rpm on a 1-rpm grid)
    assert worst.dsr_mm_s2 == pytest.approx(39.2, abs=0.05)


def test_refinement_finds_a_peak_between_grid_points():
    """A lightly damped resonance inside the band, narrower than the grid: the refined
    band-worst reaches the peak dsr_idle finds on a fine scan around it; the grid alone
    does not."""
    data = _data("nvhteam_13dof.yaml")
    data["damping"] = {"loss_factor": 0.002}
    for e in data["elements"].values():
        e.pop("damping_n_s_per_mm", None)
        e["loss_factor"] = 0.002
    p0 = from_dict(copy.deepcopy(data), "light.yaml")
    # the sweep's peak of the excited order, then a band around it with the peak off-grid
    from mountopt.model.response import sweep

    s = sweep(p0, rpm=np.arange(600.0, 3000.0, 0.5))
    a = s["dsr_acceleration_mm_s2"]
    peak = float(s["rpm"][int(np.argmax(a))])
    lo = peak - 6.3  # grid points at lo + k·FINE_STEP: the peak lies 0.3 rpm off them
    data["excitation"]["conditions"] = [{"name": "around the peak", "rpm": [lo, lo + 12.0]}]
    data["design"] = {"variables": [{"element": "mount_1", "axis": "u", "lower_n_per_mm": 50,
                                     "upper_n_per_mm": 150}],
                      "objective": {"dsr_band": 1.0}}
    p = from_dict(data, "light.yaml")
    worst = band_worst(p)
    scan = np.arange(peak - 1.0, peak + 1.0, 0.002)
    fine = max(_dsr_at(p, r) for r in scan)
    grid = max(_dsr_at(p, r) for r in band_grid((lo, lo + 12.0), FINE_STEP))
    assert grid < 0.99 * fine  # the case is a real test of the refinement
    assert worst.dsr_mm_s2 == pytest.approx(fine, rel=1e-3)


def _with_conditions(conditions, objective=None):
    data = _data()
    data["excitation"]["conditions"] = conditions
    data["design"]["objective"] = objective or {"dsr_band": 1.0}
    return from_dict(data, "conditions.yaml")


def test_conditions_each_contribute_their_band_and_forces(release):
    """A condition with its own force set: the I3 engine with twice the reciprocating mass
    doubles every order but the gas torque; with the gas torque doubled too, its DSR is
    exactly twice the file's at every speed (the response is linear in the forces)."""
    engine = dict(_data()["excitation"]["engine"])
    doubled = dict(engine, reciprocating_mass_kg=2 * engine["reciprocating_mass_kg"],
                   torque_fluctuation_n_m=2 * engine["torque_fluctuation_n_m"])
    p = _with_conditions([{"name": "neutral", "rpm": [800, 900]},
                          {"name": "drive", "rpm": [680, 720], "engine": doubled},
                          {"name": "ac on", "rpm": [900, 900]}])
    worst = band_worst(p)
    by = {c.condition: c for c in worst.per_condition}
    assert set(by) == {"neutral", "drive", "ac on"}
    base = band_worst(release)
    assert by["neutral"].dsr_mm_s2 == pytest.approx(base.dsr_mm_s2, rel=1e-12)
    drive = next(c for c in band_conditions(p) if c.name == "drive")
    for r in (680.0, 700.0, 720.0):
        assert _dsr_at(condition_problem(p, drive), r) == pytest.approx(
            2 * _dsr_at(release, r), rel=1e-9)
    assert by["drive"].dsr_mm_s2 >= 2 * max(_dsr_at(release, r) for r in (680, 700, 720))
    assert by["ac on"].rpm == 900.0 and by["ac on"].dsr_mm_s2 == pytest.approx(
        _dsr_at(release, 900.0), rel=1e-9)
    assert worst.dsr_mm_s2 == max(c.dsr_mm_s2 for c in worst.per_condition)
    # the objective term is that band-worst
    dp = design_problem(p)
    assert objective_terms(dp, dp.baseline)["dsr_band"] == pytest.approx(worst.dsr_mm_s2)


def test_band_given_in_the_objective():
    data = _data()
    data["design"]["objective"] = {"dsr_band": {"weight": 2.0, "rpm": [820, 880]}}
    p = from_dict(data, "own.yaml")
    assert p.spec.design.weights == {"dsr_band": 2.0}
    (c,) = band_conditions(p)
    assert c.rpm == (820.0, 880.0)


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["design"].__setitem__("objective", {"dsr_band": {"weight": 1, "rpm": [900,
                                                                                    800]}}),
     "design.objective.dsr_band", "low ≤ high"),
    (lambda d: (d["design"].__setitem__("objective", {"dsr_band": {"weight": 1,
                                                                   "rpm": [800, 900]}}),
                d["excitation"].__setitem__("conditions", [{"name": "n", "rpm": [800, 900]}])),
     "design.objective.dsr_band.rpm", "in one place"),
    (lambda d: d.pop("tolerances"), "design.objective.dsr_band", "expected a speed band"),
    (lambda d: d["excitation"].__setitem__("conditions", [{"name": "a", "rpm": [800, 900]},
                                                          {"name": "a", "rpm": [700, 750]}]),
     "excitation.conditions", "unique"),
    (lambda d: d["excitation"].__setitem__("conditions", [{"name": "a", "rpm": [800]}]),
     "excitation.conditions", "rpm"),
    (lambda d: d["design"].__setitem__("objective", {"dsr_idle": {"weight": 1,
                                                                  "rpm": [800, 900]}}),
     "design.objective", "only dsr_band"),
    (lambda d: d.pop("dsr"), "design.objective.dsr_band", "`dsr:`"),
])
def test_bad_band_statements_name_the_key(change, key, words):
    data = _data()
    change(data)
    with pytest.raises((ProblemError, ProblemErrors)) as err:
        from_dict(data, "bad.yaml")
    text = str(err.value)
    assert "bad.yaml" in text and key in text and words in text, text


def test_smooth_band_terms_and_gradients(release):
    """The global stage's band grid against the numpy sweep, and its gradient against central
    differences in ln k."""
    dp = design_problem(release)
    model = global_search.SmoothModel(dp, declared_constraints(dp), objective_refs(dp))
    rng = np.random.default_rng(4)
    k = dp.start * np.exp(rng.uniform(-0.3, 0.3, len(dp.start)))
    model.evaluate(k)
    a, da = model._state.band
    (c,) = band_conditions(release)
    grid = band_grid(c.rpm, SOLVER_STEP)
    from mountopt.model.conditions import dsr_on
    from mountopt.optim.verify import design_problem_at

    np.testing.assert_allclose(a, dsr_on(design_problem_at(dp, k), grid), rtol=1e-9)
    x, h = np.log(k), 1e-6
    fd = []
    for e in np.eye(len(x)):
        model.evaluate(np.exp(x + h * e))
        plus = model._state.band[0]
        model.evaluate(np.exp(x - h * e))
        fd.append((plus - model._state.band[0]) / (2 * h))
    np.testing.assert_allclose(da, np.array(fd).T, rtol=1e-5, atol=1e-6 * np.abs(a).max())


def test_epigraph_rows_and_exchange(release):
    """The epigraph variable τ: the objective is τ, each grid speed's row τ − ln(a_i/ref);
    the exchange adds the fine band-worst's speed when it lies off the grid."""
    dp = design_problem(release)
    refs = objective_refs(dp)
    model = global_search.SmoothModel(dp, declared_constraints(dp), refs)
    x = np.log(dp.start)
    z = model.epigraph_start(x)
    assert len(z) == len(x) + 1
    f, df, g, dg = model._epigraph(z[:-1], z[-1])
    a = model._state.band[0]
    assert f == z[-1] and df[-1] == 1.0
    np.testing.assert_allclose(g[-len(a):], z[-1] - np.log(a / refs["dsr_band"]))
    assert np.min(g[-len(a):]) == pytest.approx(0.0, abs=1e-12)  # τ starts at the grid's max
    # the baseline's band-worst is at 800 rpm, a grid point: nothing to add
    assert not model.exchange(dp.start)
    before = len(model.band.points)
    assert model.band.add("idle band", 812.5) and len(model.band.points) == before + 1
    assert not model.band.add("idle band", 812.5)


def test_ipopt_band_epigraph_at_the_start(release):
    """IPOPT's band term at its start point is the grid's band-worst of the numpy model."""
    from mountopt.optim.ipopt import IpoptFormulation

    dp = design_problem(release)
    form = IpoptFormulation(dp)
    x0 = form.start_point()
    value = float(form.term_function(x0)) if not isinstance(form.term_function(x0), list) \
        else float(form.term_function(x0)[0])
    (c,) = band_conditions(release)
    grid = band_grid(c.rpm, SOLVER_STEP)
    from mountopt.model.conditions import dsr_on

    assert value == pytest.approx(float(np.max(dsr_on(release, grid))), rel=1e-6)
    g = np.array(form.g_function(x0)).ravel()
    rows = form._g_index["band_peak_epigraph"]
    assert np.max(g[rows]) == pytest.approx(0.0, abs=1e-9)  # t = 1 at the start's maximum


@pytest.mark.slow  # a solve with the global stage: about a minute on a loaded 2-core machine
def test_solve_with_conditions_is_locally_optimal_and_reports_the_true_worst():
    """nvhteam_13dof with three mounts' rates free and two conditions (drive with its own
    doubled forces): solve's verified design reports the band-worst the model gives on a
    0.1-rpm scan (dsr_idle per speed, another code path), better than the baseline's, and no
    random small move inside the box improves it (a local optimum)."""
    import mountopt

    data = _data("nvhteam_13dof.yaml")
    data["excitation"]["conditions"] = [
        {"name": "neutral", "rpm": [950, 1050]},
        {"name": "drive", "rpm": [780, 820],
         "harmonics": [{"order": 2, "moment_n_m": [0, 140, 0]}]}]
    data["design"] = {
        "variables": [{"element": f"mount_{i}", "axis": a, "lower_n_per_mm": 40,
                       "upper_n_per_mm": 300} for i in (1, 2, 3) for a in "uvw"],
        "objective": {"dsr_band": 1.0}}
    p = mountopt.load(data, file="conditions13.yaml")
    res = mountopt.solve(p)
    assert res.verified and str(res.status.value if hasattr(res.status, "value")
                                else res.status).startswith("optimal")
    dp = design_problem(p)
    k = np.array([res.variables[n] for n in dp.names]) * 1e3
    from mountopt.optim.verify import design_problem_at

    at = design_problem_at(dp, k)
    scan = []
    for c in band_conditions(at):
        cp = condition_problem(at, c)
        scan += [_dsr_at(cp, r) for r in np.arange(c.rpm[0], c.rpm[1] + 1e-9, 0.1)]
    truth = max(scan)
    base = band_worst(p).dsr_mm_s2
    assert res.objective == pytest.approx(truth / base, rel=2e-3)
    assert truth < base
    rng = np.random.default_rng(0)
    lo, hi = dp.lower, dp.upper
    for _ in range(20):
        trial = np.clip(k * np.exp(rng.uniform(-0.02, 0.02, len(k))), lo, hi)
        assert band_worst(design_problem_at(dp, trial)).dsr_mm_s2 >= truth * (1 - 1e-3)


def test_respond_reports_each_conditions_worst(tmp_path, capsys):
    """respond prints and writes the band-worst of every condition: the values band_worst
    gives (tested above against dsr_idle)."""
    import json

    from mountopt.cli import main

    data = _data()
    data["excitation"]["conditions"] = [{"name": "neutral", "rpm": [800, 900]},
                                        {"name": "ac on", "rpm": [900, 900]}]
    path = tmp_path / "cond.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    assert main(["respond", str(path), "--json", "--no-plots", "--out", str(tmp_path)]) == 0
    payload = json.loads(capsys.readouterr().out)
    worst = band_worst(from_dict(data, str(path)))
    got = {c["condition"]: c["dsr_acceleration_mm_s2"]
           for c in payload["band_worst"]["per_condition"]}
    assert got == pytest.approx({c.condition: c.dsr_mm_s2 for c in worst.per_condition})
    assert main(["respond", str(path), "--no-plots", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "neutral 800–900 rpm" in text and "ac on 900–900 rpm" in text
    # the file's forces: the conditions are shaded bands of the sweep too, a band the idle
    # band already is (neutral 800–900) once
    bands = payload["sweep"]["bands"]
    assert "condition ac on" in [b["label"] for b in bands]
    assert [b["rpm"] for b in bands].count([800.0, 900.0]) == 1


def test_solve_robust_flag_needs_tolerances(capsys):
    from mountopt.cli import main

    assert main(["solve", str(PROBLEMS / "paper_16dof.yaml"), "--robust"]) == 2
    err = capsys.readouterr().err
    assert "--robust" in err and "tolerances:" in err


@pytest.mark.slow  # the release solve: about 4 minutes on the loaded 2-core machine
def test_release_problem_done_when(tmp_path, capsys):
    """Issue 28's "Done when" on problems/paper_16dof_release.yaml: optimal and verified; the
    band-worst DSR by `respond` on the written design.yaml at least 20× better than the
    baseline's (its band-worst, measured here by respond on the file itself) and within 5 % of
    the reported term; every rubber mount within 10:1; respond prints no linear-range
    warning."""
    import json

    from mountopt.cli import main

    src = PROBLEMS / "paper_16dof_release.yaml"
    assert main(["solve", str(src), "--json", "--out", str(tmp_path)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["status"] == "optimal" and result["verified"]
    design = tmp_path / "paper_16dof_release" / "solve" / "design.yaml"

    def respond(path):
        assert main(["respond", str(path), "--json", "--no-plots", "--out",
                     str(tmp_path / "r")]) == 0
        out = capsys.readouterr()
        return json.loads(out.out), out.err

    base, _ = respond(src)
    after, warnings = respond(design)
    idle = [b for b in after["sweep"]["bands"] if b["label"] == "idle band"][0]
    base_idle = [b for b in base["sweep"]["bands"] if b["label"] == "idle band"][0]
    assert idle["worst_dsr_mm_s2"] * 20 <= base_idle["worst_dsr_mm_s2"]
    term = result["objective_terms"]["dsr_band"]
    assert idle["worst_dsr_mm_s2"] == pytest.approx(term["optimum"], rel=0.05)
    # design.yaml holds the rates to the digits it writes: the same band-worst to 1e-6
    assert after["band_worst"]["dsr_acceleration_mm_s2"] == pytest.approx(term["optimum"],
                                                                            rel=1e-6)
    data = yaml.safe_load(design.read_text(encoding="utf-8"))
    for name, e in data["elements"].items():
        if e.get("kind", "mount") == "mount":
            r = e["rates_n_per_mm"]
            assert max(r) <= 10 * min(r) * (1 + 1e-4), name
    assert "linear range" not in warnings and "small-angle" not in warnings, warnings
    assert result["scatter"]["dsr_mm_s2"]["p95"] >= result["scatter"]["dsr_mm_s2"]["p50"]


def test_every_levelled_peak_is_refined():
    """A minimax optimum levels several peaks (the robust release design: 1.004599 mm/s² at
    827.4 rpm and 1.004598 at 900): the refinement looks at each local maximum of the grid
    within 2 % of the largest, largest first, and at no lower one."""
    from mountopt.model.conditions import _peaks

    a = np.array([1.0, 3.0, 2.0, 2.99, 1.0, 2.0, 0.5])
    assert _peaks(a) == [1, 3]
    assert _peaks(np.array([1.0, 2.0])) == [1]  # a band edge can be the peak
    assert _peaks(np.array([5.0])) == []
