"""Benchmark: `mountopt solve` (CasADi + IPOPT) against scipy differential_evolution.

    python tests/bench/bench_solve.py [problems/paper_16dof.yaml] [--ratio-target 100]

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
from pathlib import Path

import numpy as np

PAPER = str(Path(__file__).resolve().parents[2] / "problems" / "paper_16dof.yaml")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("file", nargs="?", default=PAPER)
    ap.add_argument("--de-maxiter", type=int, default=100000, help="DE generations (the "
                    "time budget normally stops it first)")
    ap.add_argument("--ratio-target", type=float, default=100.0)
    ap.add_argument("--de-popsize", type=int, default=10)
    args = ap.parse_args()

    from mountopt.model.problem import load_problem
    from mountopt.optim import case_driver, ipopt
    from mountopt.optim.design import design_problem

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
    res = case_driver.solve(dp, formulation=form)
    solve_time = time.perf_counter() - t1
    total = build + solve_time
    print(f"IPOPT: status {res.status}, verified {res.verified}, objective {res.objective:.6g}, "
          f"cases {res.stats.cases.cases_run}, iterations {res.stats.iterations}, "
          f"evaluations {res.stats.evaluations}")
    print(f"IPOPT: build {build:.3f} s + solve {solve_time:.3f} s = {total:.3f} s "
          f"(target < 1 s: {'MET' if total < 1 else 'NOT MET'}); {res.stats.cases.workers} "
          "worker process(es)")
    # Repeated solves of the same structure, 5 random tighter lower bounds each: cold (a new
    # start too, every case from scratch) and warm (each case from the first solve's
    # primal-dual solution of that case: an engineer editing the bounds of a solved problem).
    t = time.perf_counter()
    _ = form.warm_solver  # built once per structure, on first use
    print(f"IPOPT warm-start solver build (once per structure): {time.perf_counter() - t:.3f} s")
    rng = np.random.default_rng(0)
    cold, warm, every, floor = [], [], [], []
    for _ in range(5):
        lower = dp.lower * (1 + 0.2 * rng.random(nv))
        lower = np.minimum(lower, dp.upper * 0.9)
        start = np.clip(dp.start * np.exp(0.1 * rng.standard_normal(nv)), lower, dp.upper)
        t = time.perf_counter()
        a = case_driver.solve(dp, formulation=form, lower=lower, start=start)
        cold.append((time.perf_counter() - t, a.verified, a.stats.iterations))
        # a lower bound on any split of IPOPT's own time over the workers: the longest case,
        # or the sum shared evenly
        ipopt_s = [c["wall_time_s"] for c in a.stats.cases.case_results]
        floor.append(max(sum(ipopt_s) / a.stats.cases.workers, max(ipopt_s)))
        t = time.perf_counter()
        b = case_driver.solve(dp, formulation=form, lower=lower, warm=res.warm)
        warm.append((time.perf_counter() - t, b.verified, b.stats.iterations))
        case_driver.PRUNE = False  # the same, every side case re-solved
        t = time.perf_counter()
        c = case_driver.solve(dp, formulation=form, lower=lower, warm=res.warm)
        every.append((time.perf_counter() - t, c.verified, c.stats.iterations))
        case_driver.PRUNE = True
        assert abs(c.objective - b.objective) <= 1e-6 * abs(c.objective), (b.objective,
                                                                             c.objective)
    for label, runs in (("cold: new bounds and start", cold),
                        ("warm: new bounds inside the first solve's, cases it shows beaten "
                         "skipped", warm),
                        ("warm: the same, every case re-solved", every)):
        times = np.array([r[0] for r in runs])
        print(f"IPOPT repeated solves, {label}: mean {times.mean():.3f} s, max "
              f"{times.max():.3f} s, {sum(r[1] for r in runs)}/5 verified, iterations "
              f"{[r[2] for r in runs]} (target < 0.3 s each: "
              f"{'MET' if times.max() < 0.3 else 'NOT MET'})")

    print(f"  cold: IPOPT's time alone, best split over the workers, zero overhead: mean "
          f"{np.mean(floor):.3f} s, max {np.max(floor):.3f} s (the floor of the row above)")

    # --- the peer: differential evolution on a penalty of the numpy model (optim.compare).
    # "≥ 100× faster at an equal or better verified objective" is measured as DE's time to
    # reach IPOPT's verified objective, with a budget of 100× IPOPT's build + solve time: if
    # DE has not reached it by then, the ratio is above 100× whatever DE would need after.
    from mountopt.optim.compare import run_differential_evolution

    budget = args.ratio_target * total
    de = run_differential_evolution(dp, seed=1, maxiter=args.de_maxiter,
                                    popsize=args.de_popsize, target=res.objective,
                                    time_limit_s=budget)
    best = de["best_verified_objective"]
    print(f"differential_evolution: {de['evaluations']} evaluations in {de['wall_time_s']:.1f} s "
          f"(budget {budget:.1f} s = {args.ratio_target:.0f}x IPOPT); best verified objective "
          f"{'none' if best is None else f'{best:.6g}'} vs IPOPT {res.objective:.6g}")
    if de["time_to_target_s"] is not None:
        ratio = de["time_to_target_s"] / total
        verdict = "MET" if ratio >= args.ratio_target else "NOT MET"
        print(f"DE reached IPOPT's objective after {de['time_to_target_s']:.2f} s: ratio "
              f"{ratio:.0f}x (target >= {args.ratio_target:.0f}x): {verdict}")
    elif de["wall_time_s"] >= budget:
        print(f"DE did not reach IPOPT's objective within {de['wall_time_s']:.1f} s: ratio > "
              f"{de['wall_time_s'] / total:.0f}x (target >= {args.ratio_target:.0f}x): MET")
    else:
        print(f"DE stopped after {de['wall_time_s']:.1f} s (maxiter {args.de_maxiter}) without "
              f"reaching IPOPT's objective: ratio > {de['wall_time_s'] / total:.0f}x only; "
              "raise --de-maxiter to use the whole budget")

if __name__ == "__main__":
    main()
