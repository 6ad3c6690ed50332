"""Benchmark: `mountopt solve` on every planted feasible problem of tests/test_certificates.py.

    python tests/bench/bench_planted.py [--seeds 200] [--json OUT]

Each problem (a random engine on a rigid base, a band in a gap of a planted design's spectrum
and a window on a mode the band separates from its baseline side) has a feasible design by
construction, so `no_design_found` on it is a search failure (issue 23: 9 of 67 before).
Prints each problem's status, objective, time and, without a design, the message's evidence.
Not collected by pytest.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import test_certificates as certificates  # noqa: E402

import mountopt  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200, help="generator seeds tried (0..N-1)")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} at start", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            planted = certificates._planted(seed, Path(tmp))
            if planted is None:
                continue
            data, _, label = planted
            t0 = time.perf_counter()
            r = mountopt.solve(mountopt.load(data, file=f"planted_{seed}"))
            row = {"seed": seed, "label": label, "status": str(r.status),
                   "verified": r.verified, "objective": r.objective,
                   "wall_s": time.perf_counter() - t0,
                   "message": "" if r.verified else r.message}
            rows.append(row)
            print(f"{seed:4d} {label:10s} {row['status']:18s} {r.objective:.6g} "
                  f"{row['wall_s']:6.1f} s {row['message'][:160]}", flush=True)
    bad = [r for r in rows if not r["verified"]]
    print(f"{len(rows)} planted feasible problems, {len(bad)} without a verified design; "
          f"load average {os.getloadavg()[0]:.2f} at end")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
