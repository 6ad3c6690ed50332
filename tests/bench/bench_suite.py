"""Benchmark: IPOPT over a suite of cold solves, against IPOPT's default MUMPS pivoting.

    python tests/bench/bench_suite.py [--instances 8]

IPOPT iteration counts are chaotic under round-off: a change that leaves the mathematics alone
can move one problem by ±20 % and another the other way. Judge a solver change on this suite,
not on one problem. Each problem is solved from its declared start and box, then from random
boxes (lower bounds raised by up to 20 %) and starts (±10 %), serially (one worker, so that the
times add up). The peer is the same formulation with MUMPS's threshold pivoting at IPOPT's
default (pivtol 1e-6) instead of ours (0 for cold solves, see optim.ipopt.MUMPS_PIVTOL); the
ratio is peer time / our time, and the verified objectives of both are printed side by side.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

_PROBLEMS_DIR = Path(__file__).resolve().parents[2] / "problems"  # runs from any folder
PROBLEMS = tuple(str(_PROBLEMS_DIR / f) for f in ("paper_16dof.yaml", "nvhteam_6dof.yaml"))


def run_suite(path: str, instances: int) -> dict:
    from mountopt.model.problem import load_problem
    from mountopt.optim import case_driver, ipopt
    from mountopt.optim.design import design_problem

    dp = design_problem(load_problem(path))
    form = ipopt.IpoptFormulation(dp)
    nv = len(dp.variables)
    rng = np.random.default_rng(0)
    iterations, wall, objectives = 0, 0.0, []
    for i in range(instances):
        lower = start = None
        if i:
            lower = np.minimum(dp.lower * (1 + 0.2 * rng.random(nv)), dp.upper * 0.9)
            start = np.clip(dp.start * np.exp(0.1 * rng.standard_normal(nv)), lower, dp.upper)
        t = time.perf_counter()
        res = case_driver.solve(dp, formulation=form, lower=lower, start=start)
        wall += time.perf_counter() - t
        iterations += res.stats.iterations
        objectives.append(res.objective if res.verified else float("nan"))
    return {"iterations": iterations, "wall": wall, "objectives": objectives}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--instances", type=int, default=8)
    args = ap.parse_args()

    from mountopt.optim import ipopt, parallel

    parallel.workers = lambda n, wanted=None: 1  # serial: times add up, no scheduling noise
    ours_pivtol = ipopt.MUMPS_PIVTOL
    for path in PROBLEMS:
        ours = run_suite(path, args.instances)
        ipopt.MUMPS_PIVTOL = 1e-6  # the peer: IPOPT's default pivoting
        peer = run_suite(path, args.instances)
        ipopt.MUMPS_PIVTOL = ours_pivtol
        print(f"{Path(path).name}: {args.instances} cold solves")
        for label, r in (("ours (pivtol 0)", ours), ("peer (pivtol 1e-6)", peer)):
            objs = " ".join(f"{o:.4g}" for o in r["objectives"])
            print(f"  {label:20s} {r['iterations']:5d} iterations {r['wall']:6.2f} s   "
                  f"verified objectives {objs}")
        better = sum(a < b * (1 - 1e-4) for a, b in zip(ours["objectives"], peer["objectives"],
                                                         strict=True))
        worse = sum(a > b * (1 + 1e-4) for a, b in zip(ours["objectives"], peer["objectives"],
                                                        strict=True))
        print(f"  time ratio peer / ours: {peer['wall'] / ours['wall']:.2f}x; objective better "
              f"in {better}, worse in {worse} of {args.instances} instances")


if __name__ == "__main__":
    main()
