"""Solve one declared problem with several optimisers; judge every answer the same way.

Methods: IPOPT from the baseline start (declared box); IPOPT from the convex max-margin start
inside the relaxed bounds; scipy SLSQP and trust-constr on the same NLP with exact CasADi
derivatives; scipy differential_evolution on a penalty of the numpy model (the stochastic
approach of the open tools; fixed seed); and the convex relaxation's lower bound on the
objective where the objective is convex in the rates (rate_deviation only).

Status, objective and max violation of every row come from the independent numpy verification,
never from the solver's own report.
"""

from __future__ import annotations

import time

import numpy as np

from optim.design import DesignProblem
from optim.objective import objective_refs, objective_terms, weighted_objective
from optim.result import Status, final_status
from optim.verify import verify

DE_PENALTY = 1e3
EQUAL_RTOL = 1e-6  # objectives this close (relative) count as equal in the table


def _row(method, status, objective, ver, evaluations, iterations, wall, k=None, note=""):
    return {"method": method, "status": str(status), "objective": objective,
            "max_violation": None if ver is None else ver.max_violation,
            "verified": bool(ver is not None and ver.satisfied),
            "evaluations": evaluations, "iterations": iterations, "wall_time_s": wall,
            "k": k, "note": note}


def _from_result(method, res, wall, note="") -> dict:
    return _row(method, res.status, res.objective, res.verification, res.stats.evaluations,
                res.stats.iterations, wall, res.extra.get("k"), note)


def run_ipopt(dp, **kw) -> dict:
    from optim import ipopt

    t = time.perf_counter()
    res = ipopt.solve(dp, **kw)
    row = _from_result("ipopt (baseline start)", res, time.perf_counter() - t,
                       f"{res.stats.extra.get('cases_run')} case(s)")
    row["chosen_case"] = res.stats.extra.get("chosen_case")
    return row


def run_convex_start(dp, relaxation) -> dict:
    from optim import ipopt

    if relaxation is None or not relaxation.feasible or relaxation.max_margin_design is None:
        status = "infeasible" if relaxation is not None and relaxation.certified_infeasible \
            else "error"
        return _row("ipopt (convex start, relaxed bounds)", status, None, None, None, None, 0.0,
                    note="no strictly feasible convex design")
    t = time.perf_counter()
    box = (relaxation.lower, relaxation.upper) if relaxation.rigorous else (None, None)
    res = ipopt.solve(dp, lower=box[0], upper=box[1], start=relaxation.max_margin_design)
    note = [] if relaxation.rigorous else ["declared box: the relaxation is not rigorous here "
                                           "(coupled model or geometry variables)"]
    if relaxation.stats and relaxation.stats.wall_time_s:
        note.append(f"relaxation {relaxation.stats.wall_time_s:.3f} s not included")
    return _from_result("ipopt (convex start, relaxed bounds)", res, time.perf_counter() - t,
                        "; ".join(note))


def run_scipy(dp, method: str, side: list[str] | None = None) -> dict:
    """scipy on the same NLP. With `side`, only the band side IPOPT's enumeration chose is
    solved (the comparison is of NLP solvers on one NLP; the enumeration is IPOPT's)."""
    from optim import ipopt, scipy_nlp

    t = time.perf_counter()
    res = ipopt.solve(dp, backend=scipy_nlp.BACKENDS[method], name=method, only_cases=side)
    note = f"case: {side[0]}" if side else ""
    return _from_result(f"scipy {method} (exact CasADi derivatives)", res,
                        time.perf_counter() - t, note)


def run_differential_evolution(dp, *, seed: int = 0, maxiter: int = 50, popsize: int = 10,
                               target: float | None = None, time_limit_s: float | None = None
                               ) -> dict:
    """The open tools' way: a penalty of constraint violations, one model evaluation per
    candidate, log-scaled rates in the declared box.

    target / time_limit_s (benchmarks): stop once a candidate passes verification with an
    objective ≤ target, or after time_limit_s. The row then also holds `time_to_target_s`
    (None if never reached) and `best_verified_objective` over every candidate evaluated.
    """
    from scipy.optimize import differential_evolution

    refs = objective_refs(dp)
    count = 0
    best = {"objective": None, "time_to_target_s": None}
    t = time.perf_counter()

    def penalised(z):
        nonlocal count
        count += 1
        k = np.exp(z)
        try:
            ver = verify(dp, k)
            value = weighted_objective(dp, objective_terms(dp, k), refs)
        except (ValueError, np.linalg.LinAlgError):
            return 1e6
        if ver.satisfied and (best["objective"] is None or value < best["objective"]):
            best["objective"] = value
            if target is not None and value <= target and best["time_to_target_s"] is None:
                best["time_to_target_s"] = time.perf_counter() - t
        return value + DE_PENALTY * sum(max(0.0, -c.margin) / max(abs(c.limit), 1.0)
                                        for c in ver.checks)

    def stop(intermediate_result):  # scipy passes the state under this name
        over = time_limit_s is not None and time.perf_counter() - t > time_limit_s
        return over or best["time_to_target_s"] is not None

    de = differential_evolution(penalised, list(zip(np.log(dp.lower), np.log(dp.upper),
                                                    strict=True)),
                                seed=seed, maxiter=maxiter, popsize=popsize, tol=1e-8,
                                polish=False, callback=stop)
    wall = time.perf_counter() - t
    k = np.exp(de.x)
    ver = verify(dp, k)
    status = final_status(Status.OPTIMAL if de.success else Status.LIMIT, ver.satisfied)
    value = weighted_objective(dp, objective_terms(dp, k), refs)
    row = _row(f"scipy differential_evolution (seed {seed})", status, value, ver, count,
               de.nit, wall, k, "penalty on the numpy model")
    row.update(best_verified_objective=best["objective"],
               time_to_target_s=best["time_to_target_s"])
    return row


def run_convex_bound(dp, relaxation) -> dict | None:
    """Lower bound of a convex objective over the relaxed feasible set."""
    if relaxation is None or set(dp.spec.objective) != {"rate_deviation"}:
        return None
    if not hasattr(relaxation, "minimise_rate_deviation"):
        return None
    t = time.perf_counter()
    value = relaxation.minimise_rate_deviation()
    return _row("convex relaxation (lower bound)", "bound" if value is not None else "error",
                value, None, None, None, time.perf_counter() - t,
                note="a bound, not a design: no verification applies")


def compare(dp: DesignProblem, *, de_maxiter: int = 50, de_popsize: int = 10, seed: int = 0,
            progress=None) -> dict:
    relaxation = None
    try:
        from optim.convex import relax

        relaxation = relax(dp)
    except ImportError:  # pragma: no cover - the convex module ships with the package
        relaxation = None
    first = run_ipopt(dp)
    side = [first["chosen_case"]] if first.get("chosen_case") else None
    steps = [
        lambda: first,
        lambda: run_convex_start(dp, relaxation),
        lambda: run_scipy(dp, "slsqp", side),
        lambda: run_scipy(dp, "trust-constr", side),
        lambda: run_differential_evolution(dp, seed=seed, maxiter=de_maxiter,
                                           popsize=de_popsize),
        lambda: run_convex_bound(dp, relaxation),
    ]
    rows = []
    for step in steps:
        row = step()
        if row is not None:
            rows.append(row)
        if progress:
            progress(row)
    verified = [r for r in rows if r["verified"] and r["objective"] is not None]
    best = None
    if verified:  # the first row (table order) equal to the lowest: ties are not round-off
        low = min(r["objective"] for r in verified)
        best = next(r for r in verified if r["objective"] <= low + EQUAL_RTOL * max(1.0, abs(low)))
    for r in rows:
        r["best"] = r is best
    reference = rows[0]["objective"] if rows[0]["verified"] else None
    for r in rows:
        if reference is None or r["objective"] is None or not r["verified"]:
            r["vs_ipopt"] = None
        else:
            r["vs_ipopt"] = ("equal" if abs(r["objective"] - reference) <= EQUAL_RTOL * max(
                1.0, abs(reference)) else "better" if r["objective"] < reference else "worse")
    return {"runs": rows, "best": None if best is None else best["method"],
            "best_k": None if best is None else best["k"], "relaxation": relaxation}
