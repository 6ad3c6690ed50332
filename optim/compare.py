"""Solve one declared problem with several optimisers; judge every answer the same way.

Methods: IPOPT from the baseline start (declared box); IPOPT from the convex max-margin start
inside the relaxed bounds; scipy SLSQP and trust-constr on the same NLP with exact CasADi
derivatives; scipy differential_evolution on a penalty of the numpy model (the stochastic
approach of the open tools; fixed seed; rates only, any mount positions/angles frozen at the
declared geometry); and the convex relaxation's certified lower bound on the objective where
the objective is convex in the rates (rate_deviation only) and the relaxation is rigorous.

Status, objective and max violation of every row come from the independent numpy verification,
never from the solver's own report.
"""

from __future__ import annotations

import time

import numpy as np
from mountopt.optim.convex import NOT_RUN
from mountopt.optim.design import DesignProblem
from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
from mountopt.optim.result import Status, final_status
from mountopt.optim.verify import verify

DE_PENALTY = 1e3
EQUAL_RTOL = 1e-6  # objectives this close (relative) count as equal in the table


def _row(method, status, objective, ver, evaluations, iterations, wall, k=None, note="",
         geometry=None, variables=None):
    """One table row. k (N/m) and geometry (m, rad) are the design itself, for design.yaml;
    variables is the same design in engineering units (N/mm, mm, deg) as solve reports it."""
    return {"method": method, "status": str(status), "objective": objective,
            "max_violation": None if ver is None else ver.max_violation,
            "verified": bool(ver is not None and ver.satisfied),
            "evaluations": evaluations, "iterations": iterations, "wall_time_s": wall,
            "k": k, "geometry": geometry or {}, "variables": variables, "note": note}


def _from_result(method, res, wall, note="") -> dict:
    return _row(method, res.status, res.objective, res.verification, res.stats.evaluations,
                res.stats.iterations, wall, res.k, note,
                res.geometry, res.variables)


def run_ipopt(dp, **kw) -> dict:
    from mountopt.optim import case_driver

    t = time.perf_counter()
    res = case_driver.solve(dp, **kw)
    row = _from_result("ipopt (baseline start)", res, time.perf_counter() - t,
                       f"{res.stats.cases.cases_run} case(s)")
    row["chosen_case"] = res.stats.cases.chosen_case
    return row


def run_convex_start(dp, relaxation) -> dict:
    from mountopt.optim import case_driver

    method = "ipopt (convex start, relaxed bounds)"
    if relaxation is None:
        return _row(method, Status.ERROR, None, None, None, None, 0.0,
                    note="the convex relaxation did not run")
    if relaxation.certified_infeasible:
        return _row(method, Status.INFEASIBLE, None, None, None, None, 0.0,
                    note="certified infeasible by the convex relaxation: IPOPT not run")
    if relaxation.model == NOT_RUN:  # a problem it does not bound (dynamic rates)
        return _row(method, Status.ERROR, None, None, None, None, 0.0,
                    note=f"not run: {relaxation.notes[0]}")
    t = time.perf_counter()
    box = (relaxation.lower, relaxation.upper) if relaxation.rigorous else (None, None)
    start = relaxation.max_margin_design
    res = case_driver.solve(dp, lower=box[0], upper=box[1], start=start)
    note = [] if relaxation.rigorous else ["declared box: the relaxation is not rigorous here "
                                           "(coupled model or geometry variables)"]
    if start is None:
        note.append(f"no max-margin design ({_no_design_reason(relaxation)}): IPOPT started "
                    "from the declared start")
    if relaxation.stats and relaxation.stats.wall_time_s:
        note.append(f"relaxation {relaxation.stats.wall_time_s:.3f} s not included")
    return _from_result(method, res, time.perf_counter() - t, "; ".join(note))


def _no_design_reason(relaxation) -> str:
    if relaxation.feasible is True:  # only a case without statements is feasible
        return "every statement of the relaxation is implied by the rate box"
    if relaxation.feasible is False:
        return "the rigid-base statements are infeasible, which certifies nothing here"
    return f"relaxation verdict {relaxation.verdict}"


def run_scipy(dp, method: str, side: list[str] | None = None) -> dict:
    """scipy on the same NLP. With `side`, only the band side IPOPT's enumeration chose is
    solved (the comparison is of NLP solvers on one NLP; the enumeration is IPOPT's)."""
    from mountopt.optim import case_driver, scipy_nlp

    t = time.perf_counter()
    res = case_driver.solve(dp, backend=scipy_nlp.BACKENDS[method], name=method, only_cases=side)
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
    note = "penalty on the numpy model"
    if dp.geometry:  # the search space is the rate box: not the declared problem's
        note += ("; rates only: mount positions/angles frozen at the declared geometry "
                 "(a smaller problem than the other rows solve)")
    row = _row(f"scipy differential_evolution (seed {seed})", status, value, ver, count,
               de.nit, wall, k, note, variables=dp.variables_n_per_mm(k))
    row.update(best_verified_objective=best["objective"],
               time_to_target_s=best["time_to_target_s"])
    return row


BOUND_METHOD = "convex relaxation (lower bound)"


def convex_bound_skipped(dp, relaxation) -> str | None:
    """Why no lower-bound row is sound for this problem (None: the row applies)."""
    if relaxation is not None and relaxation.model == NOT_RUN:
        return f"no convex lower bound: {relaxation.notes[0]}"
    if set(dp.spec.objective) != {"rate_deviation"}:
        return ("no convex lower bound: the objective is not rate_deviation alone, and only "
                "that term is convex in the rates")
    if relaxation is None:
        return "no convex lower bound: the convex relaxation did not run"
    if not relaxation.rigorous:
        why = ("mount positions/angles are design variables" if dp.geometry
               else "the relaxation is on the rigid base of a coupled model")
        return (f"no convex lower bound: the relaxation does not contain the declared "
                f"feasible set ({why}), so its minimum bounds nothing")
    return None


def run_convex_bound(dp, relaxation) -> dict | None:
    """Certified lower bound of the rate_deviation objective over the relaxed feasible set
    (`optim.convex.rate_deviation_bound`); None when no sound bound exists (see
    `convex_bound_skipped`). Every design meeting the declared constraints exactly has an
    objective ≥ this (a verified one may sit below by the verification tolerance)."""
    from mountopt.optim.convex import rate_deviation_bound

    if convex_bound_skipped(dp, relaxation) is not None:
        return None
    t = time.perf_counter()
    value = rate_deviation_bound(dp, relaxation)
    wall = time.perf_counter() - t
    if value is None:  # the relaxation excludes every design in the box
        return _row(BOUND_METHOD, Status.INFEASIBLE, None, None, None, None, wall,
                    note="the relaxed set is empty: no design in the box")
    weight = dp.spec.weights["rate_deviation"]  # the term is not normalised (objective.py)
    return _row(BOUND_METHOD, "bound", weight * value, None, None, None, wall,
                note="a certified bound (numpy Lagrangian of the solver's duals), not a "
                "design: no verification applies")


def compare(dp: DesignProblem, *, de_maxiter: int = 50, de_popsize: int = 10, seed: int = 0,
            progress=None) -> dict:

    # dynamic rates: every row verifies on the self-consistent modes; the relaxation does
    # not bound the problem (optim.convex.relax says so), so no convex start or bound rows
    relaxation = None
    try:
        from mountopt.optim.convex import relax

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
    skipped = convex_bound_skipped(dp, relaxation)
    return {"runs": rows, "best": None if best is None else best["method"],
            "best_k": None if best is None else best["k"], "relaxation": relaxation,
            "notes": [] if skipped is None else [skipped]}
