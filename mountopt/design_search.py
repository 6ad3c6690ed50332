"""The design searches of the public API: `solve`, `compare`, `sweep`, `pareto`.

Each runs the policy its command runs (`optim.solve_policy.solve_declared` for solve: the
convex relaxation first, then every side case, each design re-verified by the numpy model)
and returns the typed result whose `to_dict()` is the command's `--json` payload. The
commands call the `*_run` functions, which also hand back the library objects their files and
plots need; nothing here prints or writes a file.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mountopt import arguments, report
from mountopt.analysis import as_problem
from mountopt.arguments import API_OPTIONS
from mountopt.model import units
from mountopt.model.problem import Problem, ProblemError
from mountopt.results import CompareResult, ParetoResult, SolveResult, SweepResult, plain


def _keyword(name: str) -> str:
    return name


def check_options(checks, source: str = API_OPTIONS, name=_keyword) -> None:
    """Integer options within their ranges: (option, value, lo, hi or None) each; a value out
    of range raises ProblemError naming the option (`name(option)`) and the range, a value
    that is not a whole number a TypeError naming it."""
    for option, value, lo, hi in checks:
        arguments.whole(name(option), value, lo, hi, source=source)


# ------------------------------------------------------------------------------- solve


class Solved(NamedTuple):
    """solve's result and the library objects behind it (the Result with its SI design)."""

    result: SolveResult
    dp: object  # optim.design.DesignProblem
    solution: object  # optim.solve_policy.Solution


def solve(problem: Problem, *, tol: float | None = None, max_iter: int | None = None,
          print_level: int | None = None, relaxation: bool = True, convex_start: bool = False,
          starts: int | None = None, robust: bool = False, progress=None) -> SolveResult:
    """The declared design problem (`mountopt solve`): the convex relaxation first (a
    certified infeasible problem is not handed to IPOPT; `relaxation=False` skips it), then
    IPOPT on every side case of the isolation band, each design re-verified by the numpy
    model. `starts`: starts per side case (multistart; default
    `optim.multistart.DEFAULT_STARTS`). With `design.robust: true` the constraints hold over the
    declared tolerance box (`result.robust` says how each was treated); `robust=True` asks
    for that without editing the file. `result.design` is
    the returned design, only when it passed that verification. `progress(item)` is called
    once per IPOPT case.
    A file with `variants:` (a path, its text, a dict or a `VariantSet`) gives one design for
    every variant (`mountopt.variant_solve`: a `VariantSolveResult`; `starts` and `progress`
    apply, the IPOPT options do not)."""
    if not isinstance(problem, Problem):
        from mountopt.variant_solve import solve_api, variant_source

        variants = variant_source(problem)
        if variants is not None:
            return solve_api(variants, starts=starts, progress=progress, tol=tol,
                             max_iter=max_iter, print_level=print_level,
                             relaxation=relaxation, convex_start=convex_start, robust=robust)
    arguments.flag("relaxation", relaxation)
    arguments.flag("convex_start", convex_start)
    arguments.flag("robust", robust)
    if starts is not None:
        check_options((("starts", starts, 1, arguments.MAX_STARTS),))
    problem = as_problem(problem)
    if problem.catalogue is not None:  # a CatalogueResult (optim.catalogue_search)
        from mountopt.catalogue_solve import solve_catalogue

        return solve_catalogue(problem, progress=progress, relaxation=relaxation)[0]
    return solve_run(with_solver_options(as_problem(problem), tol=tol, max_iter=max_iter,
                                         print_level=print_level, relaxation=relaxation,
                                         convex_start=convex_start, robust=robust),
                     relaxation=relaxation, starts=starts, progress=progress).result


def solve_run(problem: Problem, *, relaxation: bool = True, starts: int | None = None,
              progress=None) -> Solved:
    """`solve` on a problem whose solver options are already applied."""
    from mountopt.optim.design import design_problem
    from mountopt.optim.solve_policy import solve_declared

    dp = design_problem(problem)
    solution = solve_declared(dp, use_relaxation=relaxation, progress=progress, starts=starts)
    if solution.infeasible_by_relaxation:
        payload = infeasible_payload(dp, solution.relaxation)
    else:
        payload = result_payload(dp, solution.result, solution.relaxation,
                                 list(solution.notes))
    return Solved(SolveResult.from_dict(plain(payload)), dp, solution)


def with_solver_options(problem: Problem, *, tol=None, max_iter=None, print_level=None,
                        relaxation: bool = True, convex_start: bool = False,
                        robust: bool = False, source: str = API_OPTIONS,
                        name=_keyword) -> Problem:
    """The problem with solver options applied (the file itself is never modified), each
    checked by the schema of `design.solver`; an invalid one is reported against `source`
    as `name(option)`. robust: as `design.robust: true` (needs a `tolerances:` section)."""
    import dataclasses

    design = problem.spec.design
    if design is None:
        raise problem.error("design", "(missing)", "a `design:` section is needed to solve")
    if robust and not design.robust:
        if problem.spec.tolerances is None:
            raise ProblemError(source, name("robust"), True,
                               f"expected {problem.path} to declare a `tolerances:` section "
                               "(the box the constraints are to hold over)")
        design = design.model_copy(update={"robust": True})
        problem = dataclasses.replace(problem, spec=problem.spec.model_copy(
            update={"design": design}))
    updates = {k: v for k, v in (("tol", tol), ("max_iter", max_iter),
                                 ("print_level", print_level)) if v is not None}
    if convex_start:
        updates["convex_start"] = True
    if not relaxation:
        updates["relaxed_bounds"] = False
    if not updates:
        return problem
    solver = _validated_solver(design.solver, updates, source, name)
    spec = problem.spec.model_copy(update={"design": design.model_copy(update={"solver": solver})})
    return dataclasses.replace(problem, spec=spec)


def _validated_solver(solver, updates: dict, source: str, name):
    """The solver options with the overrides, checked by the same schema as the file's
    `design.solver` (model_copy alone would pass tol -1 on to IPOPT)."""
    from pydantic import ValidationError

    try:
        return type(solver).model_validate({**solver.model_dump(), **updates})
    except ValidationError as exc:
        err = exc.errors()[0]
        key = str(err["loc"][0])
        msg = err["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
        msg = ("a value " + msg) if msg.startswith(("greater", "less")) else msg
        raise ProblemError(source, name(key), err.get("input"),
                           f"expected {msg} (as design.solver.{key} in a problem file)") \
            from None


SCATTER_SAMPLES = 500  # Monte Carlo samples of the design over the file's tolerances
SCATTER_SEED = 0


def _scatters(problem) -> bool:
    """Does the file declare a production scatter (rates, masses or inertias)?"""
    tol = problem.tolerances
    return tol is not None and bool(tol.rates.any() or tol.masses.any() or tol.inertias.any())


def _scatter(dp, result) -> dict:
    """The design under the file's tolerances (optim.monte_carlo, SCATTER_SAMPLES samples):
    the yield of the declared constraints and the spread of the DSR (band-worst over the
    objective's bands, or idle ± the idle band) — what release asks of a nominal optimum."""
    from mountopt.optim.monte_carlo import run_monte_carlo

    r = run_monte_carlo(dp, result.k, result.geometry or None, samples=SCATTER_SAMPLES,
                        seed=SCATTER_SEED).result
    y = r.yield_estimate.to_dict()
    dsr = r.dsr_percentiles
    return {"samples": r.samples, "seed": SCATTER_SEED, "tolerances": r.tolerances.to_dict(),
            "yield": {"value": y["yield"], "wilson_95": y["wilson_95"]},
            "dsr_mm_s2": None if dsr is None else dict(zip(("p5", "p50", "p95"), dsr,
                                                            strict=True)),
            "speeds_rpm": [float(min(r.speeds_rpm)), float(max(r.speeds_rpm))]
            if r.speeds_rpm else [],
            "definition": "DSR: the worst over the speeds (5 rpm apart) of each sample; yield: "
                          "every declared constraint met; rates, masses and inertias uniform "
                          "over their ± tolerances"}


def scatter_line(scatter: dict | None) -> str | None:
    """One line for the reports: the yield and the DSR spread under the tolerances."""
    if not scatter:
        return None
    y = scatter["yield"]
    text = (f"under the file's tolerances ({scatter['samples']} Monte Carlo samples, seed "
            f"{scatter['seed']}): yield {100 * y['value']:.1f} % (95 % Wilson "
            f"{100 * y['wilson_95'][0]:.1f}–{100 * y['wilson_95'][1]:.1f} %)")
    d = scatter["dsr_mm_s2"]
    if d is not None:
        lo, hi = scatter["speeds_rpm"]
        where = f"worst over {lo:g}–{hi:g} rpm" if hi > lo else f"at {lo:g} rpm"
        text += (f"; DSR ({where}) median {d['p50']:.3g}, 95th percentile {d['p95']:.3g} "
                 "mm/s²")
    return text


def _band_where(dp, result) -> dict:
    """Where the band-worst DSR is, at the start and at the design: {"worst_at": {"start",
    "optimum": model.conditions.BandWorst.to_dict()}}."""
    from mountopt.model.conditions import band_worst
    from mountopt.optim.verify import design_problem_at

    return {"worst_at": {
        "start": band_worst(design_problem_at(dp, dp.start)).to_dict(),
        "optimum": band_worst(design_problem_at(dp, result.k, result.geometry)).to_dict()}}


def result_payload(dp, result, relaxation, notes) -> dict:
    from mountopt.optim.objective import TERM_UNITS

    ver = result.verification
    stats = result.stats.to_dict() if result.stats else {}
    ratio = report.isolation_ratio(dp.problem.spec)[0]
    before = report.modes_dict(dp.system_at(dp.start), _modes(dp, dp.start), dp.f_exc, ratio)
    after = report.modes_dict(dp.system_at(result.k, result.geometry), ver.modes, dp.f_exc,
                              ratio)
    tracking = _label_modes(dp, ver, before["modes"], after["modes"])
    if dp.geometry:
        notes.append("mount positions/angles are design variables: the convex relaxation does "
                     "not cover them (its bounds assume the declared geometry)")
    payload = {
        "problem": dp.problem.name,
        "status": str(result.status),
        "solver_status": str(result.solver_status),
        "verified": result.verified,
        "design_returned": design_returned(result),
        "message": result.message,
        "objective": result.objective,
        "objective_start": result.objective_start,
        "objective_terms": {t: {"start": result.terms_start.get(t),
                                "optimum": result.terms.get(t),
                                "weight": w, "unit": TERM_UNITS[t][0],
                                **(_band_where(dp, result) if t == "dsr_band" else {})}
                            for t, w in dp.spec.weights.items()},
        "variables": result.variables,
        "variables_start": _start_variables(dp),
        "bounds": _bounds(dp),
        "constraints": ver.to_dict(),
        "max_violation": ver.max_violation,
        "solver": stats,
        "relaxation": relaxation.to_dict() if relaxation is not None else None,
        "modes_start": before["modes"],
        "modes_optimum": after["modes"],
        "mode_tracking": tracking,
        "separation_margins": report.separation_margins(
            after["modes"], report.isolation_band(dp.f_exc, ratio), dp.body),
        "notes": notes,
    }
    if result.robust is not None:
        payload["robust"] = result.robust.to_dict()
    if design_returned(result) and _scatters(dp.problem):
        payload["scatter"] = _scatter(dp, result)
    return payload if payload["design_returned"] else _without_design(payload)


def _without_design(payload: dict) -> dict:
    """No design is returned: the design fields are empty, not filled with the start or an
    unverified point; that point's rates and constraints stay for diagnosis, named as such."""
    return dict(payload, objective=None, variables={}, modes_optimum=None, separation_margins=[],
                objective_terms={t: dict(v, optimum=None, **(
                    {"worst_at": dict(v["worst_at"], optimum=None)} if "worst_at" in v else {}))
                                 for t, v in payload["objective_terms"].items()},
                least_violating_point=payload["variables"])


def infeasible_payload(dp, relaxation) -> dict:
    return {
        "problem": dp.problem.name,
        "status": "infeasible",
        "solver_status": "infeasible",
        "verified": False,
        "message": "certified infeasible by the convex relaxation; IPOPT was not run",
        "objective": None,
        "variables": {},
        "constraints": [],
        "solver": {"name": "clarabel (relaxation)"},
        "relaxation": relaxation.to_dict(),
    }


def _bounds(dp) -> dict[str, list[float]]:
    """Every variable's box in the units `variables` uses (N/mm, mm, deg)."""
    out = {v.name: [units.to_n_per_mm(v.lower), units.to_n_per_mm(v.upper)] for v in dp.variables}
    for gv in dp.geometry:
        for i, box in enumerate(zip(gv.to_eng(gv.lower), gv.to_eng(gv.upper), strict=True)):
            out[gv.entry(i)] = list(box)
    return out


def _label_modes(dp, ver, start: list[dict], returned: list[dict]) -> str:
    """Give each start mode of the excited body its declared label (`label`: the DOF the
    maximum-KEF assignment gives it at the start, the label windows and decouplings name) and
    each returned mode the label it carries (`tracked_as`): the start mode the solver followed
    to it (MAC of its eigenpair), else the assignment at the returned design. Returns which."""
    from mountopt.optim.design import identify, start_modes

    for lab, j in identify(*start_modes(dp), dp.body).items():
        start[j]["label"] = lab
    labelled = {lab: j for lab, j in ver.tracked.items() if "." in lab}  # not "pair 3"
    how = "solver" if labelled else "kinetic energy"
    for lab, j in sorted((labelled or ver.identity).items()):
        m = returned[j]
        m["tracked_as"] = f"{m['tracked_as']}, {lab}" if "tracked_as" in m else lab
    return how


def _start_variables(dp) -> dict[str, float]:
    """The start of every variable in the units `variables` uses (N/mm, mm, deg)."""
    return dp.variables_eng(dp.start, {gv.name: gv.start for gv in dp.geometry})


def design_returned(result) -> bool:
    """A design is returned (design.yaml, plots, "optimum" columns) only when it passed the
    numpy verification: an infeasible or unverified point is reported, never offered as one."""
    return result.verified and str(result.status) != "infeasible"


def _modes(dp, k):
    from mountopt.model.dynamic_modes import system_modes

    return system_modes(dp.system_at(k))  # self-consistent with dynamic rates


# ----------------------------------------------------------------------------- compare

SEED_MAX = 2**32 - 1  # numpy's legacy seeding, which differential_evolution uses


class Compared(NamedTuple):
    result: CompareResult
    dp: object
    runs: list[dict]  # each method's row with its SI design (k, geometry)
    notes: list[str]  # the comparison's own notes (the payload's notes add one before them)


def compare(problem: Problem, *, de_maxiter: int = 50, de_popsize: int = 10, seed: int = 0,
            progress=None) -> CompareResult:
    """IPOPT from the baseline and from the convex start, SLSQP, trust-constr and
    differential evolution on the declared problem, every design re-verified by numpy
    (`mountopt compare`). `result.design` is the best verified design."""
    check_options(compare_options(de_maxiter, de_popsize, seed))
    return compare_run(as_problem(problem), de_maxiter=de_maxiter, de_popsize=de_popsize, seed=seed,
                       progress=progress).result


def compare_options(de_maxiter: int, de_popsize: int, seed: int):
    """compare's integer options and their ranges, for `check_options`."""
    return (("de_maxiter", de_maxiter, 1, arguments.MAX_DE_MAXITER),
            ("de_popsize", de_popsize, 1, arguments.MAX_DE_POPSIZE), ("seed", seed, 0, SEED_MAX))


def compare_run(problem: Problem, *, de_maxiter: int = 50, de_popsize: int = 10,
                seed: int = 0, progress=None) -> Compared:
    from mountopt.optim.compare import compare as compare_methods
    from mountopt.optim.design import design_problem

    dp = design_problem(problem)
    out = compare_methods(dp, de_maxiter=de_maxiter, de_popsize=de_popsize, seed=seed,
                          progress=progress)
    rows = out["runs"]
    best = next((r for r in rows if r["best"]), None)
    notes = ["objective and max_violation are re-evaluated by the numpy model for every "
             "method; max_violation is relative to each constraint's limit", *out["notes"]]
    payload = {"problem": problem.name,
               "runs": [{k: v for k, v in r.items() if k not in ("k", "geometry")}
                        for r in rows],
               "best": out["best"],
               # rates in N/mm and, when they are variables, positions (mm) / angles (deg)
               "best_variables": None if best is None else best["variables"],
               "notes": notes}
    return Compared(CompareResult.from_dict(plain(payload)), dp, rows, out["notes"])


# ------------------------------------------------------------------------ sweep, pareto

def sweep(problem: Problem, *, lo: float = 0.3, hi: float = 3.0, steps: int = 50,
          rates: str | None = None, progress=None) -> SweepResult:
    """All (or `rates`: a comma list of variables or elements) design rates × s, for `steps`
    log-spaced scales s from `lo` to `hi` (`mountopt sweep`): where each constraint starts or
    stops holding and the recommended scale."""
    problem = as_problem(problem)
    lo, hi = arguments.real("lo", lo), arguments.real("hi", hi)
    steps, rates = arguments.whole("steps", steps), arguments.names("rates", rates)
    check_sweep(problem, lo, hi, steps)
    try:
        return sweep_run(problem, lo=lo, hi=hi, steps=steps, rates=rates, progress=progress)
    except ProblemError as exc:  # the selection is checked where it is used: name the argument
        if exc.path != "--rates":
            raise
        raise ProblemError(exc.file, "rates", exc.value, exc.expected) from None


def check_sweep(problem: Problem, lo, hi, steps, source: str = API_OPTIONS,
                names=("steps", "lo/hi/steps")) -> None:
    if steps > arguments.MAX_SWEEP_STEPS:  # each scale is a full evaluation of the model
        raise ProblemError(source, names[0], steps,
                           f"expected at most {arguments.MAX_SWEEP_STEPS} scales (each is a "
                           "full evaluation of the model, about 3 ms on the paper case)")
    if not (0 < lo < hi) or steps < 2:
        raise problem.error(names[1], [lo, hi, steps],
                            "expected 0 < from < to and at least 2 steps")


def check_points(problem: Problem, points: int, name: str = "points") -> None:
    """pareto's number of points: 2 to MAX_PARETO_POINTS (two IPOPT solves each)."""
    if not 2 <= points <= arguments.MAX_PARETO_POINTS:
        raise problem.error(name, points, f"expected 2 to {arguments.MAX_PARETO_POINTS} points "
                            "(two IPOPT solves each)")


def sweep_run(problem: Problem, *, lo, hi, steps, rates=None, progress=None) -> SweepResult:
    from mountopt.optim.design import design_problem
    from mountopt.optim.tradeoff import sweep as sweep_scales

    out = sweep_scales(design_problem(problem), np.geomspace(lo, hi, steps), rates,
                       progress=progress)
    return SweepResult.from_dict(plain(out))


def pareto(problem: Problem, *, points: int = 30, progress=None) -> ParetoResult:
    """NVH (DSR or mount force at idle) against max static deflection by the ε-constraint
    method, every point verified (`mountopt pareto`); `result.designs()` are the verified
    points' designs."""
    from mountopt.optim.design import design_problem
    from mountopt.optim.tradeoff import pareto as front

    problem = as_problem(problem)
    check_points(problem, arguments.whole("points", points))
    return ParetoResult.from_dict(plain(front(design_problem(problem), points,
                                              progress=progress)))
