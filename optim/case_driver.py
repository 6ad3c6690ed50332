"""The side-case driver: solve every case of a formulation, verify each design with numpy,
keep the best verified one.

The strategy, one step each (`solve`):

1. enumerate the side cases of the formulation; the eigenvalue screen of the rate box
   (`optim.cases.screen_box`) may prove the problem infeasible, and a case the Weyl bounds
   rule out is skipped with that reason;
2. bound and prune: with bounds from a previous solve over a box holding this one (warm
   re-solves), a case already beaten there is not solved;
3. one local solve per case from the declared start (phase 1 brings the start onto the case's
   side); a locally infeasible case is retried from spread-out starts;
4. more starts: the global stage on the numpy model (`optim.global_search`) and IPOPT from
   each case's best design it finds (where that stage applies), then the IPOPT multistart in
   the cases still promising (`optim.multistart`);
5. without a verified design, every choice of which labelled modes go below the band;
6. select: the best verified design (every run is verified by the numpy model as it ends),
   with the distinct optima clustered and everything done reported.

Backend-agnostic: IPOPT by default, or any NLP backend for the same formulation
(`optim.scipy_nlp`, one start per case). Without a verified design the answer is "no design
found", never "infeasible".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from mountopt.model import units
from mountopt.optim import multistart, parallel
from mountopt.optim.cases import SideCase, screen_box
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


@dataclass(frozen=True)
class SearchOptions:
    """The options of one `solve` (its keyword arguments; an unknown one is a TypeError).

    lower / upper / start: a tighter rate box (N/m) and another start than the declared ones.
    formulation: an IpoptFormulation built before (its build time is then not counted).
    progress: called with each case's first run.
    backend / name: another NLP solver for the same formulation (optim.scipy_nlp) and its name.
    g_bounds / extra_constraints: bounds on named constraint blocks (e.g. the Pareto ε) and the
    matching constraints the numpy verification must check as well.
    only_cases: solve just these side cases (by description), e.g. a continuation that stays
    on the side the full enumeration chose.
    warm: Result.warm of a previous solve with this formulation: each case it holds starts from
    that primal-dual point with IPOPT's warm start; if that does not give a verified optimum,
    the case is solved again from the cold start unless warm_fallback is False.
    case_starts: rates (N/m) to start given cases from, by description (case_start_rates).
    starts: 1 solves each case once; more runs step 4 (the global stage, or the IPOPT
    multistart with this many starts per case). IPOPT only.
    objective_bound: a certified lower bound on the objective over the whole problem (the
    convex relaxation's, where one exists): no more starts once a verified design meets it.
    """

    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    start: np.ndarray | None = None
    formulation: IpoptFormulation | None = None
    progress: object = None
    backend: object = None
    name: str = "ipopt"
    g_bounds: dict | None = None
    extra_constraints: list[Constraint] | None = None
    only_cases: list[str] | None = None
    warm: dict | None = None
    warm_fallback: bool = True
    case_starts: dict[str, np.ndarray] | None = None
    starts: int = 1
    objective_bound: float | None = None


class CaseSolver:
    """What every local solve of one `solve` shares (formulation, box, start, objective
    normalisers, the constraints the verification checks) and the local solves themselves,
    each verified by the numpy model as it ends."""

    def __init__(self, dp: DesignProblem, form: IpoptFormulation, opts: SearchOptions):
        self.dp, self.form, self.opts = dp, form, opts
        self.lower, self.upper, self.backend = opts.lower, opts.upper, opts.backend
        self.k0 = dp.start if opts.start is None else np.clip(opts.start, dp.lower, dp.upper)
        self.refs = form.objective_refs() if dp is form.dp else objective_refs(dp)
        self.constraints = form.constraints + list(opts.extra_constraints or ())
        self.box = rate_box(dp, opts.lower, opts.upper)

    def verified(self, case: SideCase, x0, warm=None, polish: bool = False) -> CaseRun:
        """Solve a case from x0 (or IPOPT's warm start) and verify it. Solved but failing a
        constraint on the numpy model means the tracked pairs drifted from the modes the
        constraints name: re-identified there and solved again, up to MAX_RESTARTS times."""
        start_x = x0
        for attempt in range(1 + MAX_RESTARTS):
            raw = self.form.solve_case(case, start_x, self.lower, self.upper, self.backend,
                                       warm if attempt == 0 else None, polish)
            run = self.run_of(case, raw)
            run.restarts = attempt
            if run.verification.satisfied or run.status not in _SOLVED:
                break
            start_x = self.form.start_point(run.k)
        return run

    def run_of(self, case: SideCase, raw: CaseSolve) -> CaseRun:
        """A backend's answer as a verified run."""
        dp, form = self.dp, self.form
        k, geometry = form.design_of(raw.x)
        ver = verify(dp, k, geometry, tracked_shapes=form.tracked_shapes(raw.x),
                     constraints=self.constraints)
        terms = objective_terms(dp, k, geometry)
        return CaseRun(case.description, raw, k, geometry, ver, terms,
                       weighted_objective(dp, terms, self.refs))

    def from_rates(self, case: SideCase, k) -> CaseRun:
        """A case from rates k: phase 1 first brings k onto the case's side (IPOPT only)."""
        if self.backend is None:
            p1 = self.form.phase_one_fit(case, k, self.lower, self.upper)
            if p1.infeasible:
                return self._phase_one_infeasible(case, p1)
            k = p1.k
        return self.verified(case, self.form.start_point(k))

    def cold(self, case: SideCase) -> CaseRun:
        """A case without a warm start: from its given start, else from the declared start,
        retried from spread-out starts while locally infeasible (no proof: a side that needs
        the modes to reorder is often far from the start)."""
        given = self.opts.case_starts or {}
        if case.description in given:
            k = np.clip(given[case.description], self.dp.lower, self.dp.upper)
            return self.verified(case, self.form.start_point(k))
        run = self.from_rates(case, self.k0)
        for i, k in enumerate(retry_starts(self.dp, self.lower, self.upper)):
            if run.status != Status.LOCALLY_INFEASIBLE:
                break
            again = self.from_rates(case, k)
            again.solve.iterations = (again.solve.iterations or 0) + (run.solve.iterations or 0)
            again.retries = i + 1
            run = again
        return run

    def first(self, case: SideCase) -> CaseRun:
        """A case's first run: from its warm point when the previous solve has one, else cold
        (and cold after a warm start that gives no verified optimum, unless warm_fallback is
        off)."""
        use = None if self.backend is not None else (self.opts.warm or {}).get(case.description)
        if use is not None and len(use["x"]) != self.form.X.shape[0]:
            use = None  # from another formulation
        if use is None:
            return self.cold(case)
        run = self.verified(case, None, use)
        if not self.opts.warm_fallback or _verified_optimum(run):
            return run
        cold = self.cold(case)
        cold.solve.iterations = (cold.solve.iterations or 0) + (run.solve.iterations or 0)
        return cold

    def _phase_one_infeasible(self, case: SideCase, p1: PhaseOne) -> CaseRun:
        """The run of a case that phase 1 found locally infeasible: IPOPT is not run on it."""
        raw = CaseSolve(self.form.start_point(p1.k), float("nan"), 0.0,
                        f"Phase_One_Infeasible (eigenvalue bounds missed by up to "
                        f"{100 * math.expm1(p1.violation):.1f} % at a stationary point of the "
                        "violation; IPOPT not run)", 0, Status.LOCALLY_INFEASIBLE, 0)
        return self.run_of(case, raw)


@dataclass
class Search:
    """What the steps of `solve` hand on: the cases left to solve, those screened out or
    pruned, each case's run (its best verified one), the other runs (for the totals), what the
    extra starts did, and the worker count."""

    cases: list[SideCase]
    screened: list[dict] = field(default_factory=list)
    pruned: list[dict] = field(default_factory=list)
    runs: list[CaseRun] = field(default_factory=list)
    extra: list[CaseRun] = field(default_factory=list)
    multistart: MultistartStats | None = None
    stage: object = None  # optim.global_search.GlobalStage
    workers: int = 1

    @property
    def best(self) -> CaseRun | None:
        return _best_of(self.runs)


def solve(dp: DesignProblem, **options) -> Result:
    """Solve every case, verify each design with numpy, return the best verified one (the
    options: SearchOptions)."""
    opts = SearchOptions(**options)
    t0 = time.perf_counter()
    form = opts.formulation or IpoptFormulation(dp)
    build = form.build_time_s if opts.formulation is None else 0.0
    solver = CaseSolver(dp, form, opts)
    proof = screen_box(dp, form.constraints, opts.lower, opts.upper)
    if proof.infeasible:
        return _proved_infeasible(dp, form, solver.k0, proof, solver.refs, opts.name, build, t0)
    search = enumerate_cases(solver)
    solve_each_case(solver, search)
    more_starts(solver, search)
    every_subset(solver, search)
    return select(solver, search, proof, build, t0)


def enumerate_cases(solver: CaseSolver) -> Search:
    """Step 1: the formulation's side cases, less those the Weyl bounds of the box rule out."""
    form, opts = solver.form, solver.opts
    cases = form.cases()
    if opts.only_cases is not None:
        cases = [c for c in cases if c.description in opts.only_cases]
    for case in cases:
        case.g_bounds.update(opts.g_bounds or {})
    screened = [{"case": c.description, "reason": reason} for c in cases
                if (reason := form.screen(c, opts.lower, opts.upper))]
    gone = {s["case"] for s in screened}
    cases = [c for c in cases if c.description not in gone]
    workers = 1 if opts.backend is not None else parallel.workers(
        len(cases), solver.dp.spec.solver.workers)
    return Search(cases, screened, workers=workers)


def solve_each_case(solver: CaseSolver, search: Search) -> None:
    """Steps 2 and 3: one run per case. With bounds from a previous solve over a box holding
    this one, the cases that were best there go first, and a case whose optimum there is
    already worse than the best found here is pruned: shrinking the box cannot lower a case's
    optimum."""
    form, opts = solver.form, solver.opts
    if opts.backend is None and any(len(p["x"]) == form.X.shape[0]
                                    for p in (opts.warm or {}).values()):
        _ = form.warm_solver  # build it here, once, not in every forked worker
    bounds = {} if opts.backend is not None or opts.g_bounds or opts.extra_constraints \
        or not PRUNE else _relaxation_bounds(opts.warm, solver.box)
    waves = [_longest_first(search.cases, form.case_wall_s)]
    if bounds:
        ranked = sorted(search.cases, key=lambda c: bounds.get(c.description, -np.inf))
        waves = [ranked[:search.workers], ranked[search.workers:]]
    for i, wave in enumerate(waves):
        best = search.best
        if i and best is not None:
            search.pruned = [{"case": c.description, "reason": (
                f"optimum {bounds[c.description]:.6g} in the previous box, which holds this "
                f"one, is above this solve's best {best.objective:.6g}: not solved")}
                for c in wave if bounds.get(c.description, -np.inf) > best.objective]
            gone = {p["case"] for p in search.pruned}
            wave = [c for c in wave if c.description not in gone]
        for run in parallel.ordered_map(solver.first, wave,
                                        parallel.workers(len(wave), search.workers)):
            search.runs.append(run)
            form.case_wall_s[run.case] = run.solve.wall
            if opts.progress:
                opts.progress(run)


def more_starts(solver: CaseSolver, search: Search) -> None:
    """Step 4: the global stage and IPOPT from its case bests (where it applies), then the
    IPOPT multistart in the cases still promising. No global stage once a verified design
    meets the convex lower bound (the multistart then says so)."""
    opts = solver.opts
    if opts.starts <= 1 or opts.backend is not None:
        return
    best = search.best
    at_bound = opts.objective_bound is not None and best is not None and \
        multistart.meets_bound(best.objective, opts.objective_bound)
    if opts.only_cases is None and not opts.g_bounds and not at_bound:
        search.stage = _global_stage(solver, search)
        if search.stage.applicable:
            _polish(solver, search)
    _multistart(solver, search)  # then IPOPT's own starts in the cases still promising


def every_subset(solver: CaseSolver, search: Search) -> None:
    """Step 5: no verified design yet: before giving up, every choice of which labelled modes
    go below the band, each screened as in step 1 (the first pass tried only the lowest at the
    start)."""
    opts, form = solver.opts, solver.form
    if search.best is not None or opts.backend is not None or opts.only_cases is not None \
            or opts.g_bounds:
        return
    tried = {c.description for c in search.cases} | {s["case"] for s in search.screened}
    more = [c for c in form.cases(subsets=True) if c.description not in tried
            and not form.screen(c, opts.lower, opts.upper)]
    for run in parallel.ordered_map(solver.first, more,
                                    parallel.workers(len(more), search.workers)):
        search.runs.append(run)
        if opts.progress:
            opts.progress(run)
    search.cases = search.cases + more


def select(solver: CaseSolver, search: Search, proof, build: float, t0: float) -> Result:
    """Step 6: the best verified design (ties to the first case in enumeration order), or the
    least violating run without one, with what every step did."""
    dp, form, opts = solver.dp, solver.form, solver.opts
    order = {c.description: i for i, c in enumerate(search.cases)}
    runs = sorted(search.runs, key=lambda r: order[r.case])
    best = _best_of(runs)
    wall = time.perf_counter() - t0
    k0 = solver.k0
    start_terms = form.start_terms(k0) if dp is form.dp else objective_terms(dp, k0)
    if not runs:  # every case of the formulation ruled out, without a proof for the problem
        ver = verify(dp, k0, constraints=solver.constraints)
        stats = SolverStats(opts.name, iterations=0, evaluations=0, wall_time_s=wall,
                            build_time_s=build, return_status="not run",
                            cases=CaseStats(0, search.screened, screen=proof.to_dict()),
                            global_stage=search.stage)
        value = weighted_objective(dp, start_terms, solver.refs)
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
    everything = runs + search.extra
    stats = SolverStats(
        opts.name,
        iterations=sum(r.solve.iterations or 0 for r in everything),
        evaluations=sum(r.solve.evaluations or 0 for r in everything),
        wall_time_s=wall,
        build_time_s=build,
        return_status=chosen.solve.return_status,
        cases=CaseStats(len(runs), search.screened, search.pruned, search.workers,
                        proof.to_dict(), chosen.case,
                        [{"case": r.case, "status": str(r.status),
                          "return_status": r.solve.return_status,
                          "iterations": r.solve.iterations, "objective": r.objective,
                          "verified": r.verification.satisfied,
                          "wall_time_s": r.solve.wall,
                          "variables": dp.variables_n_per_mm(r.k)} for r in runs]),
        multistart=search.multistart,
        global_stage=search.stage,
    )
    message = "" if best else _no_design_message(chosen, solver_status, everything, search)
    variables = dp.variables_eng(chosen.k, chosen.geometry)
    return Result(status, solver_status, variables, chosen.objective,
                  weighted_objective(dp, start_terms, solver.refs), chosen.verification, stats,
                  message, k=chosen.k, geometry=chosen.geometry, terms=chosen.terms,
                  terms_start=start_terms,
                  warm=_warm_points(runs, solver.box, opts.warm, search.pruned))


def _no_design_message(chosen, solver_status, everything, search) -> str:
    """Why no design is returned, with the evidence: the least violation reached and every
    start tried, so `no_design_found` never stands without them."""
    message = _no_optimum_message(chosen, solver_status)
    p1 = [r for r in everything if str(r.solve.return_status).startswith("Phase_One_Infeasible")]
    if p1:
        message += (f"; {len(p1)} of {len(everything)} local solve(s) locally infeasible by "
                    "phase 1 (the eigenvalue bounds alone missed from the declared start and "
                    f"{RETRY_STARTS} spread-out starts), IPOPT not run on them")
    stage = search.stage
    tried = len(everything) + (stage.starts + stage.hops if stage and stage.applicable else 0)
    message += (f"; evidence: least relative violation {chosen.verification.max_violation:.3g} "
                f"(case '{chosen.case}'), {tried} local searches tried in "
                f"{len(search.cases)} case(s)")
    if stage is not None and stage.applicable:
        message += (f", of them {stage.starts + stage.hops} by the global stage on the numpy "
                    "model, none verified")
    return message + "; locally infeasible is not a proof: no design found"


def _multistart(solver: CaseSolver, search: Search) -> None:
    """More IPOPT starts in the cases that may still hold a better design (optim.multistart):
    each case's best verified run takes the place of its first."""
    t0 = time.perf_counter()
    opts, dp = solver.opts, solver.dp
    by_case = {c.description: c for c in search.cases}
    runs, best = search.runs, search.best
    first = {r.case: (r.objective if _verified_optimum(r) else None) for r in runs}
    limited = {r.case for r in runs if r.status == Status.LIMIT}
    kept, left = multistart.promising(first, best.objective if best is not None else None,
                                      limited=limited,
                                      designs={r.case: r.k for r in runs if _verified_optimum(r)})
    bound = opts.objective_bound
    if bound is not None and best is not None and multistart.meets_bound(best.objective, bound):
        left += [{"case": d, "reason": multistart.AT_BOUND.format(bound=bound)} for d in kept]
        kept = []
    # kept comes most promising first: a good incumbent early
    points = multistart.starts(*solver.box, opts.starts - 1)
    tasks = [(by_case[d], k) for d in kept for k in points]
    extra = list(parallel.ordered_map(lambda t: solver.from_rates(*t), tasks,
                                      parallel.workers(len(tasks), search.workers)))
    _keep_better(search, extra)
    found = [(r.objective, r.case, r.k, r.geometry) for r in runs + extra
             if _verified_optimum(r)]
    optima = multistart.distinct_optima(found, dp.variables_eng)
    search.multistart = MultistartStats(
        opts.starts, f"scrambled Sobol (seed {multistart.SEED}) in the log rate box, after the "
        "start", len(runs) + len(extra), tuple(kept), tuple(left), tuple(optima),
        time.perf_counter() - t0)


def _keep_better(search: Search, extra: list[CaseRun]) -> None:
    """Each case keeps its best verified run (the first one unless an extra run beats it); the
    extra runs are kept for the totals."""
    chosen = {r.case: r for r in search.runs}
    for run in extra:
        if _verified_optimum(run) and (run.case not in chosen or not _verified_optimum(
                chosen[run.case]) or _better(run, chosen[run.case])):
            chosen[run.case] = run
    search.runs = [chosen[r.case] for r in search.runs]
    search.extra += extra


def _global_stage(solver: CaseSolver, search: Search):
    """The cheap global search on the numpy model (optim.global_search) over the cases left
    after the screen, each end point judged by the numpy verification."""
    from mountopt.optim import global_search

    dp, constraints, refs = solver.dp, solver.constraints, solver.refs

    def verifier(k):
        ver = verify(dp, k, constraints=constraints)
        return (ver.satisfied, weighted_objective(dp, objective_terms(dp, k), refs),
                ver.max_violation)

    counts = global_search.band_counts(constraints, search.cases, solver.form.f_ref)
    return global_search.run(dp, constraints, refs, solver.box, verifier, counts=counts,
                             workers=search.workers)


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


def _polish(solver: CaseSolver, search: Search) -> None:
    """IPOPT from each case best of the global stage, in the side case it lies in. Where
    IPOPT's polish ends more than SLSQP_MARGIN worse than the (verified) case best it started
    from, that design stands as SLSQP's: `optimal` if SLSQP converged there, else
    `optimal_inaccurate` (verified, no KKT point confirmed)."""
    form = solver.form
    tasks = [(case, c) for c in search.stage.candidates
             if (case := _case_of(form, search.cases, c.k)) is not None]
    for _, c in tasks:  # build the scaled solvers here, once, not in every forked worker
        form.polish_solver(np.clip(form.start_point(c.k), form.lbx, form.ubx))
    extra = list(parallel.ordered_map(
        lambda t: solver.verified(t[0], form.start_point(t[1].k), polish=True),
        tasks, parallel.workers(len(tasks), search.workers)))
    _keep_better(search, extra)
    current = {r.case: r for r in search.runs}
    slsqp = [_slsqp_run(solver, case, c) for case, c in tasks if c.verified and (
        not _verified_optimum(current[case.description])
        or c.objective < current[case.description].objective * (1 - SLSQP_MARGIN))]
    _keep_better(search, slsqp)


SLSQP_MARGIN = 1e-4  # IPOPT's polish stands unless SLSQP's design is this much better


def _slsqp_run(solver: CaseSolver, case: SideCase, candidate) -> CaseRun:
    """A global-stage design as a run of its case (verified afresh)."""
    end = candidate.slsqp
    status = Status.OPTIMAL if end.converged else Status.OPTIMAL_INACCURATE
    raw = CaseSolve(solver.form.start_point(candidate.k), float("nan"), 0.0,
                    f"SLSQP on the numpy model (global stage): {end.message}",
                    end.iterations, status, None)
    return solver.run_of(case, raw)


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
