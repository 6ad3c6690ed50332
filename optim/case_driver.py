"""The side-case driver: solve every case of a formulation, verify each design with numpy,
keep the best verified one.

Backend-agnostic: IPOPT by default, or any NLP backend for the same formulation
(`optim.scipy_nlp`). Before any case runs, the eigenvalue screen of the rate box
(`optim.cases.screen_box`) may prove the problem infeasible; otherwise a case that the Weyl
bounds rule out is skipped with that reason, a locally infeasible case is retried from
spread-out starts, and without a verified design the answer is "no design found", never
"infeasible".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.optim import multistart, parallel
from mountopt.optim.cases import screen_box
from mountopt.optim.constraints import Constraint
from mountopt.optim.design import DesignProblem, rate_box
from mountopt.optim.ipopt import IpoptFormulation
from mountopt.optim.multistart import MultistartStats
from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
from mountopt.optim.phase_one import PhaseOne
from mountopt.optim.result import (
    CaseSolve,
    CaseStats,
    Result,
    SolverStats,
    Status,
    final_status,
)
from mountopt.optim.verify import Verification, verify

PRUNE = True  # warm re-solves skip cases a previous solve in a larger box shows beaten


@dataclass
class CaseRun:
    """One side case solved and verified: the backend's answer, the design it gives, its numpy
    verification and objective, and how many restarts (re-identified tracking) and retries
    (spread-out starts after local infeasibility) it took."""

    case: str
    solve: CaseSolve
    k: np.ndarray
    geometry: dict
    verification: Verification
    terms: dict[str, float]
    objective: float
    restarts: int = 0
    retries: int = 0

    @property
    def status(self) -> Status:
        return self.solve.status


def solve(dp: DesignProblem, *, lower=None, upper=None, start=None,
          formulation: IpoptFormulation | None = None, progress=None, backend=None,
          name: str = "ipopt", g_bounds: dict | None = None,
          extra_constraints: list[Constraint] | None = None,
          only_cases: list[str] | None = None, warm: dict | None = None,
          warm_fallback: bool = True,
          case_starts: dict[str, np.ndarray] | None = None, starts: int = 1,
          objective_bound: float | None = None) -> Result:
    """Solve every case, verify each design with numpy, return the best verified one.

    backend: another NLP solver for the same formulation (see optim.scipy_nlp); default IPOPT.
    g_bounds / extra_constraints: bounds on named constraint blocks (e.g. the Pareto ε) and the
    matching constraints the numpy verification must check as well.
    only_cases: solve just these side cases (by description), e.g. a continuation that stays
    on the side the full enumeration chose.
    warm: Result.warm of a previous solve with this formulation: each case it holds
    starts from that primal-dual point with IPOPT's warm start; if that does not give a
    verified optimum, the case is solved again from the cold start unless warm_fallback is
    False (a continuation that would rather stop there).
    case_starts: rates (N/m) to start given cases from, by description, e.g. the designs
    another objective found on the same sides (see case_start_rates).
    starts: starts per case (optim.multistart), the first being k0 (the declared start or the
    relaxation's); 1 solves each case once. IPOPT only (with a backend, one start).
    objective_bound: a certified lower bound on the objective over the whole problem (the
    convex relaxation's, where one exists): no extra start runs once a verified design meets
    it.
    """
    t0 = time.perf_counter()
    form = formulation or IpoptFormulation(dp)
    build = form.build_time_s if formulation is None else 0.0
    k0 = dp.start if start is None else np.clip(start, dp.lower, dp.upper)
    cases = form.cases()
    if only_cases is not None:
        cases = [c for c in cases if c.description in only_cases]
    for case in cases:
        case.g_bounds.update(g_bounds or {})
    runs, best = [], None
    refs = form.objective_refs() if dp is form.dp else objective_refs(dp)
    proof = screen_box(dp, form.constraints, lower, upper)
    if proof.infeasible:
        return _proved_infeasible(dp, form, k0, proof, refs, name, build, t0)
    screened = []
    for case in cases:
        reason = form.screen(case, lower, upper)
        if reason:
            screened.append({"case": case.description, "reason": reason})
    cases = [c for c in cases if c.description not in {s["case"] for s in screened}]
    constraints = form.constraints + list(extra_constraints or ())

    def run_from(case, k):
        if backend is None:  # cold cases start from a design on their side (phase 1)
            p1 = form.phase_one_fit(case, k, lower, upper)
            if p1.infeasible:
                return _phase_one_infeasible(dp, form, case, p1, refs, constraints)
            k = p1.k
        return _solve_with_restarts(dp, form, case, form.start_point(k), lower, upper, refs,
                                    backend, constraints)

    def cold_run(case):
        if case_starts and case.description in case_starts:
            x0 = form.start_point(np.clip(case_starts[case.description], dp.lower, dp.upper))
            return _solve_with_restarts(dp, form, case, x0, lower, upper, refs, backend,
                                        constraints)
        run = run_from(case, k0)
        # locally infeasible is no proof: the case is retried from spread-out starts before
        # it is given up (a side that needs the modes to reorder is often far from k0)
        for i, k in enumerate(retry_starts(dp, lower, upper)):
            if run.status != Status.LOCALLY_INFEASIBLE:
                break
            again = run_from(case, k)
            again.solve.iterations = (again.solve.iterations or 0) + (
                run.solve.iterations or 0)
            again.retries = i + 1
            run = again
        return run

    def run_case(case):
        use = None if backend is not None else (warm or {}).get(case.description)
        if use is not None and len(use["x"]) != form.X.shape[0]:
            use = None  # from another formulation
        if use is None:
            return cold_run(case)
        run = _solve_with_restarts(dp, form, case, None, lower, upper, refs, backend,
                                   constraints, use)
        if not warm_fallback or _verified_optimum(run):
            return run
        cold = cold_run(case)
        cold.solve.iterations = (cold.solve.iterations or 0) + (
            run.solve.iterations or 0)
        return cold

    workers = 1 if backend is not None else parallel.workers(len(cases), dp.spec.solver.workers)
    if backend is None and any(len(p["x"]) == form.X.shape[0] for p in (warm or {}).values()):
        _ = form.warm_solver  # build it here, once, not in every forked worker
    box = rate_box(dp, lower, upper)
    bounds = {} if backend is not None or g_bounds or extra_constraints or not PRUNE \
        else _relaxation_bounds(warm, box)
    # With bounds from a previous solve over a box holding this one, the cases that were best
    # there go first; a case whose optimum there is already worse than the best found here is
    # not solved: shrinking the box cannot lower a case's optimum.
    waves = [_longest_first(cases, form.case_wall_s)]
    if bounds:
        ranked = sorted(cases, key=lambda c: bounds.get(c.description, -np.inf))
        waves = [ranked[:workers], ranked[workers:]]
    pruned = []
    for i, wave in enumerate(waves):
        if i and best is not None:
            pruned = [{"case": c.description, "reason": (
                f"optimum {bounds[c.description]:.6g} in the previous box, which holds this one, "
                f"is above this solve's best {best.objective:.6g}: not solved")}
                for c in wave if bounds.get(c.description, -np.inf) > best.objective]
            wave = [c for c in wave if c.description not in {p["case"] for p in pruned}]
        for run in parallel.ordered_map(run_case, wave, parallel.workers(len(wave), workers)):
            runs.append(run)
            form.case_wall_s[run.case] = run.solve.wall
            if progress:
                progress(run)
            best = _best_of([best, run])
    extra_runs, multi, stage = [], None, None
    at_bound = objective_bound is not None and best is not None and \
        multistart.meets_bound(best.objective, objective_bound)
    if starts > 1 and backend is None and only_cases is None and not g_bounds and not at_bound:
        stage = _global_stage(dp, form, cases, constraints, refs, box, workers)
        if stage.applicable:
            runs, extra_runs = _polish(dp, form, runs, cases, stage, lower, upper, refs,
                                       constraints, workers)
            best = _best_of(runs)
    if starts > 1 and backend is None and not (stage and stage.applicable):
        runs, extra_runs, multi = _multistart(dp, runs, cases, best, rate_box(dp, lower, upper),
                                              starts, run_from, workers, objective_bound)
        best = _best_of(runs)
    if best is None and backend is None and only_cases is None and not g_bounds:
        # no verified design: before giving up, every choice of which labelled modes go below
        # the band, each screened as above (the first pass tried only the lowest at the start)
        tried = {c.description for c in cases} | {s["case"] for s in screened}
        more = [c for c in form.cases(subsets=True) if c.description not in tried
                and not form.screen(c, lower, upper)]
        for case in more:
            case.g_bounds.update(g_bounds or {})
        for run in parallel.ordered_map(run_case, more, parallel.workers(len(more), workers)):
            runs.append(run)
            if progress:
                progress(run)
        cases = cases + more
        best = _best_of(runs)
    order = {c.description: i for i, c in enumerate(cases)}
    runs.sort(key=lambda r: order[r.case])
    best = _best_of(runs)  # ties go to the first case, whatever order they ran in
    wall = time.perf_counter() - t0
    start_terms = form.start_terms(k0) if dp is form.dp else objective_terms(dp, k0)
    if not runs:  # every case of the formulation ruled out, without a proof for the problem
        ver = verify(dp, k0, constraints=form.constraints + list(extra_constraints or ()))
        stats = SolverStats(name, iterations=0, evaluations=0, wall_time_s=wall,
                            build_time_s=build, return_status="not run",
                            cases=CaseStats(0, screened, screen=proof.to_dict()))
        value = weighted_objective(dp, start_terms, refs)
        return Result(Status.NO_DESIGN, Status.NO_DESIGN, dp.variables_n_per_mm(k0), value,
                      value, ver, stats, "no design found: every side case of the formulation "
                      "is ruled out by the eigenvalue bounds of the rate box, but the eigenvalue "
                      f"screen of the declared problem is {proof.verdict}, so this is no proof "
                      "that no design exists", k=k0, terms=start_terms,
                      terms_start=start_terms)
    chosen = best or _least_violating(runs)
    # IPOPT's own status for the design reported: a made-up overall one contradicted it (every
    # case Solve_Succeeded, headline "optimal_inaccurate")
    solver_status = chosen.status
    status = final_status(solver_status, chosen.verification.satisfied)
    if best is None and status == Status.LOCALLY_INFEASIBLE and \
            not chosen.verification.satisfied:
        status = Status.NO_DESIGN  # only a proof makes the problem infeasible
    stats = SolverStats(
        name,
        iterations=sum(r.solve.iterations or 0 for r in runs + extra_runs),
        evaluations=sum(r.solve.evaluations or 0 for r in runs + extra_runs),
        wall_time_s=wall,
        build_time_s=build,
        return_status=chosen.solve.return_status,
        cases=CaseStats(len(runs), screened, pruned, workers, proof.to_dict(), chosen.case,
                        [{"case": r.case, "status": str(r.status),
                          "return_status": r.solve.return_status,
                          "iterations": r.solve.iterations, "objective": r.objective,
                          "verified": r.verification.satisfied,
                          "wall_time_s": r.solve.wall,
                          "variables": dp.variables_n_per_mm(r.k)} for r in runs]),
        multistart=multi,
        global_stage=stage,
    )
    message = "" if best else _no_optimum_message(chosen, solver_status)
    p1 = [r for r in runs if str(r.solve.return_status).startswith("Phase_One_Infeasible")]
    if not best and p1:
        message += (f"; {len(p1)} of {len(runs)} case(s) locally infeasible by phase 1 (the "
                    "eigenvalue bounds alone missed from the start, the declared start, the "
                    f"box centre and {RETRY_STARTS} spread-out starts), IPOPT not run on them; "
                    "locally infeasible is not a proof: no design found")
    variables = dp.variables_eng(chosen.k, chosen.geometry)
    return Result(status, solver_status, variables, chosen.objective,
                  weighted_objective(dp, start_terms, refs), chosen.verification, stats,
                  message, k=chosen.k, geometry=chosen.geometry, terms=chosen.terms,
                  terms_start=start_terms, warm=_warm_points(runs, box, warm, pruned))


def _multistart(dp, runs, cases, best, box, n_starts, run_from, workers, bound=None):
    """More starts in the cases that may still hold a better design (optim.multistart):
    returns the runs with each case's best verified one in place of its first, the extra runs
    (for the totals) and what was done."""
    t0 = time.perf_counter()
    by_case = {c.description: c for c in cases}
    first = {r.case: (r.objective if _verified_optimum(r) else None) for r in runs}
    limited = {r.case for r in runs if r.status == Status.LIMIT}
    kept, left = multistart.promising(first, best.objective if best is not None else None,
                                      limited=limited,
                                      designs={r.case: r.k for r in runs if _verified_optimum(r)})
    if bound is not None and best is not None and multistart.meets_bound(best.objective, bound):
        left += [{"case": d, "reason": multistart.AT_BOUND.format(bound=bound)} for d in kept]
        kept = []
    # kept comes most promising first: a good incumbent early
    points = multistart.starts(*box, n_starts - 1)
    tasks = [(by_case[d], k) for d in kept for k in points]
    extra = list(parallel.ordered_map(lambda t: run_from(*t), tasks,
                                      parallel.workers(len(tasks), workers)))
    chosen = {r.case: r for r in runs}
    for run in extra:
        if _verified_optimum(run) and (not _verified_optimum(chosen[run.case])
                                       or _better(run, chosen[run.case])):
            chosen[run.case] = run
    found = [(r.objective, r.case, r.k, r.geometry) for r in runs + extra
             if _verified_optimum(r)]
    optima = multistart.distinct_optima(found, dp.variables_eng)
    stats = MultistartStats(n_starts, f"scrambled Sobol (seed {multistart.SEED}) in the log "
                            "rate box, after the start", len(runs) + len(extra), tuple(kept),
                            tuple(left), tuple(optima), time.perf_counter() - t0)
    return [chosen[r.case] for r in runs], extra, stats


def _global_stage(dp, form, cases, constraints, refs, box, workers):
    """The cheap global search on the numpy model (optim.global_search) over the cases left
    after the screen, each end point judged by the numpy verification."""
    from mountopt.optim import global_search

    def verifier(k):
        ver = verify(dp, k, constraints=constraints)
        return ver.satisfied, weighted_objective(dp, objective_terms(dp, k), refs)

    counts = global_search.band_counts(constraints, cases, form.f_ref)
    return global_search.run(dp, constraints, refs, box, verifier, counts=counts,
                             workers=workers)


def _case_of(form, cases, k):
    """The side case a design lies in: the one whose eigenvalue bounds hold at it (its
    eigenpairs as IPOPT starts from there), else the one it misses least."""
    x0 = form.start_point(k)

    def miss(case):
        out = 0.0
        for j, (lo, hi) in case.mu_bounds.items():
            mu = x0[form._mu_index(j)]
            out += max(lo - mu, 0.0) + max(mu - hi, 0.0)
        return out

    return min(cases, key=miss) if cases else None


def _polish(dp, form, runs, cases, stage, lower, upper, refs, constraints, workers):
    """IPOPT from each case best of the global stage, in the side case it lies in: the runs
    with each case's best verified one in place of its first, and the polishing runs."""
    tasks = [(case, c.k) for c in stage.candidates
             if (case := _case_of(form, cases, c.k)) is not None]

    def polish(task):
        case, k = task
        return _solve_with_restarts(dp, form, case, form.start_point(k), lower, upper, refs,
                                    None, constraints)

    extra = list(parallel.ordered_map(polish, tasks, parallel.workers(len(tasks), workers)))
    chosen = {r.case: r for r in runs}
    for run in extra:
        if _verified_optimum(run) and (run.case not in chosen or not _verified_optimum(
                chosen[run.case]) or _better(run, chosen[run.case])):
            chosen[run.case] = run
    return [chosen[r.case] for r in runs], extra


RETRY_STARTS = 4  # starts a locally infeasible case is retried from


def retry_starts(dp, lower=None, upper=None, n: int = RETRY_STARTS) -> np.ndarray:
    """n rate vectors (N/m) spread over the log rate box: the first points of a Halton
    sequence (deterministic), so a retried case runs the same way every time."""
    from scipy.stats import qmc

    lo, hi = rate_box(dp, lower, upper)
    u = qmc.Halton(d=len(lo), scramble=False).random(n + 1)[1:]  # the first point is 0
    return np.exp(np.log(lo) + u * (np.log(np.maximum(hi, lo)) - np.log(lo)))


def _proved_infeasible(dp, form, k0, proof, refs, name, build, t0) -> Result:
    """The result of a solve whose eigenvalue screen proves the rate box infeasible: IPOPT is
    not run, no design is returned."""
    start_terms = form.start_terms(k0) if dp is form.dp else objective_terms(dp, k0)
    value = weighted_objective(dp, start_terms, refs)
    stats = SolverStats(name, iterations=0, evaluations=0,
                        wall_time_s=time.perf_counter() - t0, build_time_s=build,
                        return_status="not run",
                        cases=CaseStats(0, [c.to_dict() for c in proof.cases],
                                        screen=proof.to_dict()))
    return Result(Status.INFEASIBLE, Status.INFEASIBLE, dp.variables_n_per_mm(k0), value, value,
                  verify(dp, k0, constraints=form.constraints), stats,
                  "certified infeasible by the eigenvalue screen: every case of the declared "
                  "constraints is ruled out in the rate box (Weyl's monotonicity theorem; see "
                  "the screen's assumptions); no design returned",
                  k=k0, terms=start_terms, terms_start=start_terms)


def _warm_points(runs, box, previous=None, pruned=()) -> dict[str, dict]:
    """Primal-dual solution of every solved and verified case, by case, with its objective and
    rate box: the `warm` argument of a later solve of the same formulation (new bounds, a
    continuation step). A case pruned here keeps its previous point, bound and box."""
    out = {r.case: {**{k: getattr(r.solve, k) for k in ("x", "lam_x", "lam_g")},
                       "objective": r.objective, "box": box} for r in runs
           if _verified_optimum(r) and r.solve.lam_x is not None}
    for p in pruned:
        out[p["case"]] = previous[p["case"]]
    return out


def _relaxation_bounds(warm, box) -> dict[str, float]:
    """Each warm case's optimum in its previous box, where that box holds `box`.

    That solve was a relaxation of this one (same objective and constraints, a larger box), so
    its case optimum bounds this case's from below. IPOPT's case optima are local; the warm
    start continues from the same one, and near it a smaller feasible set cannot give a lower
    minimum, so the bound holds for the optimum this solve would reach.
    """
    lo, hi = box
    out = {}
    for case, point in (warm or {}).items():
        if "box" not in point:
            continue
        plo, phi = point["box"]
        if np.all(lo >= plo * (1 - 1e-12)) and np.all(hi <= phi * (1 + 1e-12)):
            out[case] = point["objective"]
    return out


def case_start_rates(result: Result) -> dict[str, np.ndarray]:
    """The verified design of each side case of a solve (N/m), by case description."""
    return {c["case"]: units.rate(np.array(list(c["variables"].values())))
            for c in (result.stats.cases.case_results or []) if c["verified"]}


_SOLVED = (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)
MAX_RESTARTS = 2


def _verified_optimum(run) -> bool:
    return run.status in _SOLVED and run.verification.satisfied


def _solve_with_restarts(dp, form, case, x0, lower, upper, refs, backend, constraints,
                         warm=None) -> dict:
    start_x = x0
    for attempt in range(1 + MAX_RESTARTS):
        run = _solve_and_verify(dp, form, case, start_x, lower, upper, refs, backend,
                                constraints, warm if attempt == 0 else None)
        run.restarts = attempt
        if run.verification.satisfied or run.status not in _SOLVED:
            break
        # Solved but a constraint fails on the numpy model: the tracked pairs drifted away
        # from the modes the constraints name. Re-identify there and solve again.
        start_x = form.start_point(run.k)
    return run


def _phase_one_infeasible(dp, form, case, p1: PhaseOne, refs, constraints) -> dict:
    """The run of a case that phase 1 found locally infeasible: IPOPT is not run on it."""
    raw = CaseSolve(form.start_point(p1.k), float("nan"), 0.0,
                    f"Phase_One_Infeasible (eigenvalue bounds missed by up to "
                    f"{100 * math.expm1(p1.violation):.1f} % at a stationary point of the "
                    "violation; IPOPT not run)", 0, Status.LOCALLY_INFEASIBLE, 0)
    return _verified_run(dp, form, case, raw, refs, constraints)


def _solve_and_verify(dp, form, case, x0, lower, upper, refs, backend, constraints,
                      warm=None) -> dict:
    raw = form.solve_case(case, x0, lower, upper, backend, warm)
    return _verified_run(dp, form, case, raw, refs, constraints)


def _verified_run(dp, form, case, raw: CaseSolve, refs, constraints) -> CaseRun:
    k, geometry = form.design_of(raw.x)
    ver = verify(dp, k, geometry, tracked_shapes=form.tracked_shapes(raw.x),
                 constraints=constraints)
    terms = objective_terms(dp, k, geometry)
    return CaseRun(case.description, raw, k, geometry, ver, terms,
                   weighted_objective(dp, terms, refs))


def _longest_first(cases, walls: dict[str, float]) -> list:
    """The order to dispatch cases in: with one case left per worker at the end, the slowest
    would otherwise start last and run alone. By each case's last IPOPT time with this
    formulation; cases not solved yet first, later cases of the enumeration first among them
    (more engine modes below the band: on the paper problem those take the most
    iterations)."""
    index = {c.description: i for i, c in enumerate(cases)}
    return sorted(cases, key=lambda c: (c.description in walls, -walls.get(c.description, 0.0),
                                        -index[c.description]))


def _better(a, b) -> bool:
    return a.objective < b.objective - 1e-12


def _best_of(runs):
    """The first verified optimum of lowest objective among runs (None entries allowed)."""
    best = None
    for run in runs:
        if run is not None and _verified_optimum(run) and (best is None or _better(run, best)):
            best = run
    return best


def _least_violating(runs):
    return min(runs, key=lambda r: (r.verification.max_violation, r.objective))


def _no_optimum_message(chosen, solver_status: Status) -> str:
    """Why no case gave a verified optimum, true to the design that is reported instead."""
    if chosen.verification.satisfied and not chosen.solve.iterations:
        return (f"no case reached a verified optimum: phase 1 of case '{chosen.case}' ended "
                "at a point that meets every constraint, but IPOPT was not run from it, so it "
                "is no design")
    if chosen.verification.satisfied:
        return (f"no case reached a verified optimum: the design shown meets every constraint, "
                f"but IPOPT's status for it is {solver_status}, so it is not an optimum")
    return "no case gave a design that passed verification"
