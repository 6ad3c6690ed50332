"""Benchmark: `mountopt sweep` (200 scales) and `mountopt pareto` (30 points) on the paper case.

    python tests/bench/bench_tradeoff.py [problems/paper_16dof.yaml]

Targets (issue 6): sweep of 200 scales ≤ 1 s; pareto with 30 points ≤ 5 s. Peers measured in the
same run: the sweep's modes by a per-design scipy.linalg.eigh loop instead of the batched
evaluation, and the front by a full side enumeration per ε (3 points, extrapolated to 30)
instead of the two continuations. The IPOPT / differential_evolution ratio of `compare` is
measured by tests/bench/bench_solve.py.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

PAPER = str(Path(__file__).resolve().parents[2] / "problems" / "paper_16dof.yaml")


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else PAPER
    import scipy.linalg
    from mountopt.model.problem import load_problem
    from mountopt.optim import case_driver, ipopt
    from mountopt.optim.constraints import Deflection
    from mountopt.optim.design import design_problem
    from mountopt.optim.objective import durability_cases, mount_names
    from mountopt.optim.tradeoff import nvh_term, pareto, sweep, with_objective

    dp = design_problem(load_problem(path))
    print(f"problem {dp.problem.name}: {dp.system.n} DOF, {len(dp.variables)} rate variables")

    scales = np.geomspace(0.3, 3.0, 200)
    sweep(dp, scales[:5])  # warm caches (imports, kinematics)
    t = time.perf_counter()
    out = sweep(dp, scales)
    t_sweep = time.perf_counter() - t
    mass = dp.system.mass_matrix()
    t = time.perf_counter()
    for s in scales:
        scipy.linalg.eigh(dp.stiffness(dp.baseline * s), mass)
    t_loop = time.perf_counter() - t
    from mountopt.model.batch import BatchModal

    rates = np.array([np.asarray(dp.rate_vector(dp.baseline * s)).reshape(-1) for s in scales])
    t = time.perf_counter()
    BatchModal(dp.system).modes(rates)
    t_batch = time.perf_counter() - t
    print(f"sweep, 200 scales: {t_sweep:.3f} s (target <= 1 s); {len(out['transitions'])} "
          f"transitions, recommended {out['recommended']}")
    print(f"  modes of the 200 designs: batched {t_batch * 1e3:.1f} ms vs scipy eigh loop "
          f"{t_loop * 1e3:.1f} ms ({t_loop / t_batch:.1f}x)")

    t = time.perf_counter()
    front = pareto(dp, points=30)
    t_front = time.perf_counter() - t
    ok = sum(p["verified"] for p in front["points"])
    print(f"pareto, 30 points: {t_front:.2f} s (target <= 5 s); {ok}/30 verified")

    # peer: every ε solved by the full side enumeration from the baseline
    term = nvh_term(dp)
    dp_nvh = with_objective(dp, {term: 1.0})
    form = ipopt.IpoptFormulation(dp_nvh, envelope=True)
    names, cases = mount_names(dp.system, dp.body), durability_cases(dp.problem)
    eps_values = [p["epsilon_mm"] for p in front["points"]][::10][:3]
    t = time.perf_counter()
    for eps in eps_values:
        extra = [Deflection(c, m, a, eps * 1e-3) for c in cases for m in names for a in range(3)]
        case_driver.solve(dp_nvh, formulation=form, g_bounds={ipopt.ENVELOPE: (-eps, eps)},
                    extra_constraints=extra)
    per_point = (time.perf_counter() - t) / len(eps_values)
    print(f"  peer: full enumeration per point {per_point:.2f} s -> 30 points "
          f"~{30 * per_point:.1f} s (extrapolated from {len(eps_values)}); continuation "
          f"{30 * per_point / t_front:.1f}x faster")


if __name__ == "__main__":
    main()
