"""Benchmark: the multistart within side cases, and the robust solve against the nominal one.

    python tests/bench/bench_multistart.py [a] [b]        # default: both

(a) problems/paper_16dof.yaml, `optim.case_driver.solve(starts=N)` for N = 1, 2, 4, 8, 16, 30 on
    one built formulation (its build time is printed once): best verified objective, local
    solves, distinct local optima and wall time for each N, against N = 1 in the same run. The
    best known design is 0.0048364 (issue 16's SLSQP from 30 random starts; reproduced).
(b) `solve_declared` (what `mountopt solve` runs, relaxation included) on
    problems/paper_16dof.yaml against problems/paper_16dof_robust.yaml (the same case with ±15 %
    on every engine-mount rate, design.robust), each with --starts 1 and the default: wall time
    and objective, and their ratio.

The machine has 2 cores and is shared with other sessions: every timing is noisy; run it more
than once and report the range and /proc/loadavg (printed before and after). Not collected by
pytest (tests/bench is ignored).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the CLI: small matrices, no BLAS threads

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "problems" / "paper_16dof.yaml"
ROBUST = ROOT / "problems" / "paper_16dof_robust.yaml"
STARTS = (1, 2, 4, 8, 16, 30)
BEST_KNOWN = 0.0048364


def _load(path):
    from mountopt.model.problem import load_problem
    from mountopt.optim.design import design_problem

    return design_problem(load_problem(path))


def _loadavg() -> str:
    return Path("/proc/loadavg").read_text().strip()


def bench_starts() -> None:
    from mountopt.optim import case_driver
    from mountopt.optim.ipopt import IpoptFormulation

    dp = _load(PAPER)
    form = IpoptFormulation(dp)
    print(f"(a) paper_16dof multistart; formulation built in {form.build_time_s:.2f} s")
    print(f"{'starts':>6} {'objective':>11} {'vs best known':>13} {'solves':>6} "
          f"{'optima':>6} {'wall s':>7} {'× N=1':>6}")
    base = None
    for n in STARTS:
        t0 = time.perf_counter()
        res = case_driver.solve(dp, formulation=form, starts=n)
        wall = time.perf_counter() - t0
        base = base or wall
        m = res.stats.multistart
        solves = m.solves if m else res.stats.cases.cases_run
        optima = len(m.local_optima) if m else "-"
        print(f"{n:>6} {res.objective:>11.7f} {100 * (res.objective / BEST_KNOWN - 1):>12.2f}% "
              f"{solves:>6} {optima:>6} {wall:>7.2f} {wall / base:>6.2f}"
              f"{'' if res.verified else '  NOT VERIFIED'}")


def bench_robust() -> None:
    from mountopt.optim.multistart import DEFAULT_STARTS
    from mountopt.optim.solve_policy import solve_declared

    print("(b) robust (±15 % on every engine-mount rate) against nominal, solve_declared")
    print(f"{'problem':>20} {'starts':>6} {'status':>16} {'objective':>11} {'wall s':>7} "
          f"{'yield':>7}")
    for starts in (1, DEFAULT_STARTS):
        walls = {}
        for path in (PAPER, ROBUST):
            dp = _load(path)
            t0 = time.perf_counter()
            res = solve_declared(dp, starts=starts).result
            walls[path] = time.perf_counter() - t0
            y = res.robust.monte_carlo["yield"]["value"] if res.robust and \
                res.robust.monte_carlo else None
            print(f"{path.stem:>20} {starts:>6} {str(res.status):>16} {res.objective:>11.7f} "
                  f"{walls[path]:>7.2f} {'' if y is None else f'{100 * y:.1f}%':>7}")
        print(f"{'robust / nominal time':>20} {starts:>6} {walls[ROBUST] / walls[PAPER]:>36.2f}")


def main(argv: list[str]) -> None:
    parts = argv or ["a", "b"]
    print(f"loadavg before: {_loadavg()}")
    if "a" in parts:
        bench_starts()
    if "b" in parts:
        bench_robust()
    print(f"loadavg after: {_loadavg()}")


if __name__ == "__main__":
    main(sys.argv[1:])
