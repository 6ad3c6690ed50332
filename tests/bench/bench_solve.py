"""Benchmark: `mountopt solve` (CasADi + IPOPT) against scipy differential_evolution.

    python tests/bench/bench_solve.py [problems/paper_16dof.yaml] [--de-maxiter 60]

Both optimise the same declared objective and constraints; the peer does it the way the open
tools do: a penalty on the constraint violations of the numpy model, one full evaluation per
candidate. Every design is verified by the numpy model and the verified objective is printed.
Targets (issue 4): IPOPT ≥ 100× faster at an equal or better verified objective; symbolic
build + solve < 1 s; repeated solves of the same structure (new bounds or start) < 0.3 s.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("file", nargs="?", default="problems/paper_16dof.yaml")
    ap.add_argument("--de-maxiter", type=int, default=60)
    ap.add_argument("--de-popsize", type=int, default=10)
    args = ap.parse_args()

    from model.problem import load_problem
    from optim import ipopt
    from optim.design import design_problem
    from optim.objective import objective_refs, objective_terms, weighted_objective
    from optim.verify import verify

    print(f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}")
    problem = load_problem(args.file)
    dp = design_problem(problem)
    nv = len(dp.variables)
    print(f"problem {problem.name}: {problem.system.n} DOF, {nv} rate variables")

    # --- IPOPT: build + all cases, then repeated solves of the same structure
    t0 = time.perf_counter()
    form = ipopt.IpoptFormulation(dp)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = ipopt.solve(dp, formulation=form)
    solve_time = time.perf_counter() - t1
    total = build + solve_time
    print(f"IPOPT: status {res.status}, verified {res.verified}, objective {res.objective:.6g}, "
          f"cases {res.stats.extra['cases_run']}, iterations {res.stats.iterations}, "
          f"evaluations {res.stats.evaluations}")
    print(f"IPOPT: build {build:.3f} s + solve {solve_time:.3f} s = {total:.3f} s "
          f"(target < 1 s)")
    rng = np.random.default_rng(0)
    repeat = []
    for _ in range(5):
        lower = dp.lower * (1 + 0.2 * rng.random(nv))
        lower = np.minimum(lower, dp.upper * 0.9)
        start = np.clip(dp.start * np.exp(0.1 * rng.standard_normal(nv)), lower, dp.upper)
        t = time.perf_counter()
        ipopt.solve(dp, formulation=form, lower=lower, start=start)
        repeat.append(time.perf_counter() - t)
    print(f"IPOPT repeated solves (new bounds and start, same structure): "
          f"mean {np.mean(repeat):.3f} s, max {np.max(repeat):.3f} s (target < 0.3 s each)")

    # --- the peer: differential evolution on a penalty of the numpy model
    refs = objective_refs(dp)
    evaluations = 0

    def penalised(z):
        nonlocal evaluations
        evaluations += 1
        k = np.exp(z)
        try:
            ver = verify(dp, k)
            value = weighted_objective(dp, objective_terms(dp, k), refs)
        except Exception:  # a singular design: worst value
            return 1e6
        violation = sum(max(0.0, -c.margin) / max(abs(c.limit), 1.0) for c in ver.checks)
        return value + 1e3 * violation

    from scipy.optimize import differential_evolution

    bounds = list(zip(np.log(dp.lower), np.log(dp.upper), strict=True))
    t = time.perf_counter()
    de = differential_evolution(penalised, bounds, seed=1, maxiter=args.de_maxiter,
                                popsize=args.de_popsize, tol=1e-8, polish=False)
    de_time = time.perf_counter() - t
    k_de = np.exp(de.x)
    ver_de = verify(dp, k_de)
    obj_de = weighted_objective(dp, objective_terms(dp, k_de), refs)
    print(f"differential_evolution: verified {ver_de.satisfied} (max violation "
          f"{ver_de.max_violation:.3g}), objective {obj_de:.6g}, evaluations {evaluations}, "
          f"wall {de_time:.2f} s")
    ratio = de_time / total
    better = res.verified and (not ver_de.satisfied or res.objective <= obj_de + 1e-9)
    print(f"ratio DE / IPOPT wall time: {ratio:.0f}x (target >= 100x); IPOPT objective "
          f"{'equal or better' if better else 'WORSE'} ({res.objective:.6g} vs {obj_de:.6g})")


if __name__ == "__main__":
    main()
