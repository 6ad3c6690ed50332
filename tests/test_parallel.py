"""Side cases on forked workers (optim.parallel): same outcome as one process, in case order."""

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from mountopt.model.problem import from_dict
from mountopt.model.system import stiffness_matrix
from mountopt.optim import case_driver, ipopt, parallel, phase_one
from mountopt.optim.design import design_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _square(v):
    return v * v, os.getpid()


def test_ordered_map_keeps_input_order_and_uses_other_processes():
    items = list(range(7))
    out = list(parallel.ordered_map(_square, items, 2))
    assert [v for v, _ in out] == [i * i for i in items]
    assert {pid for _, pid in out} - {os.getpid()}  # two workers were asked for: forked


def _dies_in_a_worker(v):
    if parallel._IN_WORKER and v == 3:
        os._exit(1)  # a native crash, as far as the parent can tell
    return v + 1


def test_a_dead_worker_does_not_hang_and_its_items_are_done_here():
    assert list(parallel.ordered_map(_dies_in_a_worker, range(6), 2)) == [1, 2, 3, 4, 5, 6]


def test_workers_respect_the_request_and_the_task_count():
    assert parallel.workers(1) == 1
    assert parallel.workers(5, wanted=1) == 1
    assert parallel.workers(3, wanted=8) <= 3


def _with_workers(dp, n):
    solver = dp.spec.solver.model_copy(update={"workers": n})
    design = dp.spec.model_copy(update={"solver": solver})
    spec = dp.problem.spec.model_copy(update={"design": design})
    return dataclasses.replace(dp, problem=dataclasses.replace(dp.problem, spec=spec))


@pytest.fixture(scope="module")
def dp(small_problem):
    """The small engine (conftest.make_small_problem) with rate bounds wide enough that no
    side case is screened out."""
    data = small_problem()
    for v in data["design"]["variables"]:
        v.update(lower_n_per_mm=5, upper_n_per_mm=4000)
    return design_problem(from_dict(data, "wide.yaml"))


def test_parallel_and_sequential_solves_agree(dp):
    """Every case is an independent solve from the same start: the worker count must not
    change any case's result, nor the chosen design."""
    one = case_driver.solve(_with_workers(dp, 1))
    two = case_driver.solve(_with_workers(dp, 2))
    assert one.stats.cases.cases_run >= 2  # the band gives several side cases
    assert one.stats.cases.workers == 1
    cases_one, cases_two = one.stats.cases.case_results, two.stats.cases.case_results
    assert [c["case"] for c in cases_one] == [c["case"] for c in cases_two]
    for a, b in zip(cases_one, cases_two, strict=True):
        assert a["iterations"] == b["iterations"]
        assert a["objective"] == pytest.approx(b["objective"], rel=1e-9)
    assert one.status == two.status
    assert one.objective == pytest.approx(two.objective, rel=1e-9)


def test_dispatch_order_changes_neither_the_cases_nor_the_choice(dp):
    """Cases are dispatched longest first (by their last time with the formulation): the same
    cases, iterations and chosen design as in enumeration order."""
    form = ipopt.IpoptFormulation(dp)
    first = case_driver.solve(dp, formulation=form)  # nothing recorded: last cases first
    cases = [c.description for c in form.cases()]
    assert set(form.case_wall_s) == set(cases) and len(cases) >= 2
    form.case_wall_s = {c: float(len(cases) - i) for i, c in enumerate(cases)}
    assert [c.description for c in case_driver._longest_first(form.cases(), form.case_wall_s)] \
        == cases  # this time in enumeration order
    again = case_driver.solve(dp, formulation=form)
    for a, b in zip(first.stats.cases.case_results, again.stats.cases.case_results,
                    strict=True):
        assert (a["case"], a["iterations"]) == (b["case"], b["iterations"])
    assert again.stats.cases.chosen_case == first.stats.cases.chosen_case


def test_longest_first_and_ties_to_the_first_case():
    from types import SimpleNamespace as NS

    cases = [NS(description=d) for d in "abcd"]
    walls = {"a": 0.1, "b": 0.3}
    assert [c.description for c in case_driver._longest_first(cases, walls)] == ["d", "c", "b", "a"]
    ok, bad = NS(satisfied=True), NS(satisfied=False)
    opt = case_driver.Status.OPTIMAL
    runs = [NS(case="x", status=opt, verification=bad, objective=0.5),
            NS(case="y", status=opt, verification=ok, objective=1.0),
            NS(case="z", status=opt, verification=ok, objective=1.0)]
    assert case_driver._best_of(runs).case == "y"  # the unverified 0.5 never wins; tie: first
    assert case_driver._best_of([None, runs[0]]) is None


def test_case_starts_start_each_case_from_the_given_design(dp):
    """Starting a case at its own optimum ends there in few iterations."""
    first = case_driver.solve(dp)
    starts = case_driver.case_start_rates(first)
    assert set(starts) == {c["case"] for c in first.stats.cases.case_results if c["verified"]}
    again = case_driver.solve(dp, case_starts=starts)
    by_case = {c["case"]: c for c in first.stats.cases.case_results}
    for c in again.stats.cases.case_results:
        if c["case"] in starts:
            assert c["objective"] == pytest.approx(by_case[c["case"]]["objective"], rel=1e-5)
            assert c["iterations"] <= by_case[c["case"]]["iterations"]
    np.testing.assert_allclose(again.k, first.k, rtol=1e-4)


def test_warm_start_of_every_case_after_new_bounds(dp):
    """Result.warm holds each verified case's primal-dual point; a re-solve with the
    same bounds ends at once at the same optimum, and one with tighter bounds is verified."""
    first = case_driver.solve(dp)
    warm = first.warm
    verified = {c["case"] for c in first.stats.cases.case_results if c["verified"]}
    assert set(warm) == verified
    same = case_driver.solve(dp, warm=warm)
    # both stop within IPOPT's tol (1e-7 on the scaled NLP) of the same optimum
    assert same.objective == pytest.approx(first.objective, rel=1e-5)
    assert same.stats.iterations < first.stats.iterations
    lower = dp.lower * 1.5
    tighter = case_driver.solve(dp, lower=lower, warm=warm)
    assert tighter.verified
    assert np.all(tighter.k >= lower * (1 - 1e-6))
    cold = case_driver.solve(dp, lower=lower)
    # the same problem from two starts: on this two-variable problem both reach one design
    assert tighter.objective == pytest.approx(cold.objective, rel=1e-5)


@pytest.fixture(scope="module")
def paper_form():
    from mountopt.model.problem import load_problem

    dp = design_problem(load_problem(PROBLEMS / "paper_16dof.yaml"))
    return dp, ipopt.IpoptFormulation(dp)


# The paper file's isolation band: 850 rpm × order 1 = 14.17 Hz and the √2 isolation ratio
# (datasets.md, "Typical targets"): engine modes below 10.02 Hz or above 20.04 Hz.
PAPER_F_EXC = 850 / 60
PAPER_BAND_HZ = (PAPER_F_EXC / np.sqrt(2), PAPER_F_EXC * np.sqrt(2))


def admissible_band_sides(dp, lower, upper):
    """Independent count of the paper problem's side cases, m = how many engine modes lie
    below the band (the rest above), that the rate box [lower, upper] does not rule out.

    The isolation band leaves each of the engine's modes on one side; sorted by frequency,
    the m lowest below and the others above: one case per m = 0..n, n the engine's mode
    count (its six rigid-body modes; Table II of the paper lists six engine modes). K grows
    with every rate, so by Weyl's monotonicity the sorted eigenvalues of any design in the
    box lie between those of K(lower) and K(upper): a case is possible only if K(upper) has
    at least n − m eigenvalues above the band and K(lower) at least m below it. K here is
    assembled element by element (model.system.stiffness_matrix) and solved with scipy."""
    n = len(dp.system.body(dp.body).dofs)
    M = dp.system.mass_matrix()
    hz = {}
    for name, k in (("lo", lower), ("hi", upper)):
        lam = scipy.linalg.eigh(stiffness_matrix(dp.system, dp.rates(k)), M, eigvals_only=True)
        hz[name] = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    below = int(np.sum(hz["lo"] <= PAPER_BAND_HZ[0]))
    above = int(np.sum(hz["hi"] >= PAPER_BAND_HZ[1]))
    return n, {m for m in range(n + 1) if below >= m and above >= n - m}


def test_phase_one_puts_each_band_case_on_its_side(paper_form):
    """The phase-1 start of each side case of the paper problem meets that case's eigenvalue
    bounds on the numpy model: its m lowest engine modes (by KEF, model.modal) below the band,
    the others above, within the rate box."""
    from mountopt.model.modal import solve_modes
    from mountopt.optim.design import body_modes

    dp, form = paper_form
    n, admissible = admissible_band_sides(dp, dp.lower, dp.upper)
    assert n == 6  # the engine's six rigid-body DOF; paper.md Table II: six engine modes
    assert len(form.cases()) == n + 1  # m = 0..n below the band, no windows to exclude any
    assert {c.description for c in form.cases() if not form.screen(c)} == {
        f"{m} {dp.body} modes below the band" for m in admissible}
    checked = 0
    for case in form.cases():
        if form.screen(case):
            continue
        k = form.phase_one(case, dp.start)
        assert np.all(k >= dp.lower * (1 - 1e-9)) and np.all(k <= dp.upper * (1 + 1e-9))
        modes = solve_modes(dp.system_at(k))
        f = np.sort(modes.frequencies_hz[body_modes(modes, dp.body)])
        below = int(case.description.split()[0])
        lo_hz, hi_hz = PAPER_BAND_HZ
        assert np.all(f[:below] <= lo_hz * (1 + 1e-3)), (case.description, f)
        assert np.all(f[below:] >= hi_hz * (1 - 1e-3)), (case.description, f)
        checked += 1
    assert checked == len(admissible)  # the cases the Weyl bounds leave (here all but "0")


def test_phase_one_verdict_of_a_locally_infeasible_case_agrees_with_ipopt(paper_form):
    """With the lower rate bounds raised and another start (the bench's first repeated
    solve), phase 1 from that start cannot reach the paper case "1 engine modes below the
    band": it stops at a stationary point with the eigenvalue bounds still missed, and IPOPT
    run on the case from there reaches the same (local) verdict. The solve then starts phase 1
    again from the declared start, which does reach that side."""
    from mountopt.optim.result import Status

    dp, form = paper_form
    nv = len(dp.variables)
    rng = np.random.default_rng(0)  # the bench's first repeated solve: new bounds and start
    lower = np.minimum(dp.lower * (1 + 0.2 * rng.random(nv)), dp.upper * 0.9)
    start = np.clip(dp.start * np.exp(0.1 * rng.standard_normal(nv)), lower, dp.upper)
    case = next(c for c in form.cases() if c.description.startswith("1 "))
    assert form.screen(case, lower) is None  # the Weyl bounds do not rule it out
    p1 = form.phase_one_from(case, start, lower)
    assert p1.infeasible and p1.violation > 0.1
    raw = form.solve_case(case, form.start_point(p1.k), lower)
    assert raw.status == Status.LOCALLY_INFEASIBLE, raw.return_status
    again = form.phase_one_fit(case, start, lower)
    assert not again.infeasible and again.violation <= phase_one.PHASE_ONE_INFEASIBLE
    assert np.allclose(again.start, np.clip(dp.start, lower, dp.upper))


@pytest.mark.slow  # over ~5 s in the default run's measurements
def test_a_case_phase_one_cannot_reach_from_any_start_is_reported_not_solved():
    """The shipped infeasible window (out of reach of the rate box): every phase-1 start stops
    short (the declared one and the retries), so the case is reported locally infeasible with
    the reason and IPOPT is not run on it. Without the screen's proof that is no proof: the
    problem is 'no design found', not 'infeasible'."""
    from mountopt.model.problem import load_problem
    from mountopt.optim.result import Status

    dp = design_problem(load_problem(PROBLEMS / "infeasible_window.yaml"))
    form = ipopt.IpoptFormulation(dp)
    assert len(form.cases()) == 1
    # the relaxation's certificate proves it (cmd solve runs that first); the eigenvalue
    # screen does not, and the case screen is let through
    assert not case_driver.screen_box(dp, form.constraints).infeasible
    form.screen = lambda *a, **k: None
    res = case_driver.solve(dp, formulation=form)
    assert res.status == Status.NO_DESIGN and res.solver_status == Status.LOCALLY_INFEASIBLE
    assert res.stats.iterations == 0
    (row,) = res.stats.cases.case_results
    assert row["return_status"].startswith("Phase_One_Infeasible") and not row["verified"]


@pytest.mark.slow  # over ~5 s in the default run's measurements
def test_warm_solve_in_a_smaller_box_skips_cases_already_beaten(paper_form):
    """A warm re-solve in a box inside the previous one solves the previous best cases first
    and skips a case whose previous optimum (a relaxation: same problem, larger box) is above
    the best found. Each skipped case, solved anyway in the new box, is indeed worse."""
    dp, form = paper_form
    first = case_driver.solve(dp, formulation=form)
    nv = len(dp.variables)
    lower = np.minimum(dp.lower * (1 + 0.2 * np.random.default_rng(0).random(nv)),
                       dp.upper * 0.9)
    again = case_driver.solve(dp, formulation=form, lower=lower, warm=first.warm)
    assert again.verified and np.all(again.k >= lower * (1 - 1e-9))
    pruned = again.stats.cases.cases_pruned
    # every case the smaller box's Weyl bounds leave is either solved or pruned
    _, admissible = admissible_band_sides(dp, lower, dp.upper)
    assert pruned and again.stats.cases.cases_run + len(pruned) == len(admissible)
    skipped = [p["case"] for p in pruned]
    full = case_driver.solve(dp, formulation=form, lower=lower, only_cases=skipped)
    for row in full.stats.cases.case_results:
        if row["verified"]:
            assert row["objective"] > again.objective, row["case"]
    # the declared box is not inside the smaller one: the points solved there give no bound
    solved = {r["case"] for r in again.stats.cases.case_results}
    warm = {c: p for c, p in again.warm.items() if c in solved}
    wider = case_driver.solve(dp, formulation=form, warm=warm)
    assert wider.verified and not wider.stats.cases.cases_pruned
