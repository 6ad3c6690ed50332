"""An independent yardstick for the one design over variants (issue 29): multistart SLSQP.

    python tests/bench/yardstick_variants.py problems/paper_16dof_variants.yaml [--starts 10]

Each variant's objective and constraint margins come from `yardstick.Evaluator` (the package's
numpy evaluation only, finite-difference gradients); the stacked problem is

    min t  s.t.  objective_v(k) ≤ t,  margins_v(k) ≥ 0  for every variant v,

in z = [ln k, t] (the `worst` variants objective, each variant normalised by its own baseline
as `solve` does). Starts: the declared start, then log-uniform in the box (`log_starts`).
Every end point is re-verified on each variant. Prints each start and the best, and the
time, to compare with `mountopt solve FILE` (its "solver:" line) in the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from yardstick import SLSQP_OPTIONS, Evaluator, log_starts  # noqa: E402


def main(argv=None) -> int:
    from mountopt.model.problem import read_yaml
    from mountopt.model.variants import load_variants
    from mountopt.optim.design import design_problem
    from scipy.optimize import minimize

    import mountopt

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    names = load_variants(read_yaml(Path(args.file)), args.file, Path(args.file)).names
    evs = [Evaluator(design_problem(mountopt.load(args.file, variant=v))) for v in names]
    dp = evs[0].dp
    assert all([x.name for x in e.dp.variables] == [x.name for x in dp.variables] for e in evs)
    lo, hi = np.log(dp.lower), np.log(dp.upper)
    bounds = list(zip(lo, hi, strict=True)) + [(None, None)]

    def cons(z):
        x, t = z[:-1], z[-1]
        return np.concatenate([np.r_[t - e.objective(x), e.margins(x)] for e in evs])

    t0, best = time.perf_counter(), None
    for i, x0 in enumerate(log_starts(dp, args.starts, args.seed)):
        t_init = max(e.objective(x0) for e in evs)
        res = minimize(lambda z: z[-1], np.r_[x0, t_init], method="SLSQP", bounds=bounds,
                       constraints=[{"type": "ineq", "fun": cons}], options=SLSQP_OPTIONS)
        x = np.clip(res.x[:-1], lo, hi)
        ok = all(e.point(x).satisfied for e in evs)
        value = max(e.objective(x) for e in evs)
        print(f"start {i:2d}  {time.perf_counter() - t0:7.1f} s  verified {ok!s:5}  "
              f"worst {value:.8g}", flush=True)
        if ok and (best is None or value < best[0]):
            best = (value, x)
    print(f"best verified worst-variant objective: "
          f"{'none' if best is None else f'{best[0]:.8g}'} ({args.starts} starts, "
          f"{time.perf_counter() - t0:.0f} s, variants {', '.join(names)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
