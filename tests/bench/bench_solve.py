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

    # --- the peer: differential evolution on a penalty of the numpy model (optim.compare)
    from optim.compare import run_differential_evolution

    de = run_differential_evolution(dp, seed=1, maxiter=args.de_maxiter,
                                    popsize=args.de_popsize)
    print(f"differential_evolution: verified {de['verified']} (max violation "
          f"{de['max_violation']:.3g}), objective {de['objective']:.6g}, evaluations "
          f"{de['evaluations']}, wall {de['wall_time_s']:.2f} s")
    ratio = de["wall_time_s"] / total
    better = res.verified and (not de["verified"] or res.objective <= de["objective"] + 1e-9)
    print(f"ratio DE / IPOPT wall time (IPOPT build + solve): {ratio:.0f}x (target >= 100x); "
          f"IPOPT objective {'equal or better' if better else 'WORSE'} "
          f"({res.objective:.6g} vs {de['objective']:.6g})")


if __name__ == "__main__":
    main()
