"""Benchmark: `mountopt.solve` against the independent yardstick, on the generated problems.

    python tests/bench/bench_search.py [--family F] [--count N] [--starts 30] [--seed 0]
                                       [--quick] [--json OUT] [--solve-workers 1]

For every problem of tests/bench/problem_families.py (seeded; 14 per family by default), in
the same run and one after the other on one process each:
  (i)  the yardstick (tests/bench/yardstick.py: multistart SLSQP, 30 starts, log rates);
  (ii) `mountopt.solve(problem)`, the package's search through the public API, whatever it is
       at the time (`design.solver.workers` set to --solve-workers, default 1, so both use
       one process: a fair wall-time ratio).
Each design is re-verified here with the numpy model (`optim.verify.verify` + the box) and its
objective recomputed (`optim.objective`); solve's own `verified` flag is not trusted alone.

Prints a row per problem (with, per band, how many body modes lie below/above it at the
yardstick's best and at solve's design), then per family and overall: the fraction of
problems where solve is within 1 % of the best verified objective either method found (of
those where one found a feasible design), median and worst ratio solve / best, the wall-time
and CPU-time ratios solve / yardstick (median and range), and the count of problems where
solve found nothing verified but the yardstick found a feasible design. Machine load
(os.getloadavg) at start and end: the machine is shared, every time is noisy. --quick: 3
problems per family. Not collected by pytest.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the CLI: small matrices, no BLAS threads

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402  (after the BLAS thread settings)
import problem_families  # noqa: E402
import yardstick  # noqa: E402

WITHIN = 0.01  # "within 1 %" of the best
ABS_FLOOR = 1e-9  # objectives this close to 0 (rate_deviation at a feasible baseline) are 0
QUICK_COUNT = 3


@dataclass
class Row:
    name: str
    family: str
    kind: str
    yard_objective: float | None
    yard_feasible_starts: int
    yard_starts: int
    yard_wall_s: float
    yard_cpu_s: float
    solve_status: str
    solve_reported_objective: float | None
    solve_objective: float | None  # re-verified here; None if no design or it fails
    solve_wall_s: float
    solve_cpu_s: float
    solve_note: str
    best: float | None
    ratio: float | None  # solve / best
    within: bool | None  # None: neither found a design
    time_ratio: float  # wall solve / yardstick
    cpu_ratio: float  # CPU time solve / yardstick (this process; solve_workers 1)
    yard_sides: str  # body modes below/above each band at the yardstick's best, e.g. "4/2"
    solve_sides: str
    yard_rates_n_per_mm: dict
    solve_rates_n_per_mm: dict | None


def sides(dp, k) -> str:
    """'below/above' per declared band at design k (N/m), '' without a band."""
    if k is None:
        return ""
    bands = yardstick.mode_sides(dp, k)["bands"]
    return " ".join(f"{b['below']}/{b['above']}" for b in bands)


def reverify(dp, variables: dict | None) -> tuple[float | None, str]:
    """A design's verified objective from its N/mm rates, or None with the reason."""
    from mountopt.model import units
    from mountopt.optim.objective import objective_refs, objective_terms, weighted_objective
    from mountopt.optim.verify import bound_checks, verify

    if not variables:
        return None, "no design returned"
    missing = [n for n in dp.names if n not in variables]
    if missing:
        return None, f"design lacks {missing[0]}"
    k = np.array([units.rate(variables[n]) for n in dp.names])
    v = verify(dp, k)
    bounds_ok = all(c.satisfied for c in bound_checks(dp, k))
    if not (v.satisfied and bounds_ok):
        return None, f"fails re-verification (max violation {v.max_violation:.3g})"
    return weighted_objective(dp, objective_terms(dp, k), objective_refs(dp)), ""


def ratio_of(a: float, best: float) -> float:
    if abs(best) <= ABS_FLOOR:
        return 1.0 if abs(a) <= ABS_FLOOR else math.inf
    return a / best


def within(a: float, best: float) -> bool:
    return a <= best + WITHIN * abs(best) + ABS_FLOOR


def bench_one(p, starts: int, seed: int, solve_workers: int | None) -> Row:
    from mountopt.model import units
    from mountopt.optim.design import design_problem

    import mountopt

    problem = p.load()
    try:
        yard = yardstick.run(problem, starts=starts, seed=seed, name=p.name)
    except Exception as exc:  # recorded in the row, the other problems still run
        print(f"{p.name}: yardstick failed: {type(exc).__name__}: {exc}", flush=True)
        yard = yardstick.YardstickResult(p.name, "declared", None, {}, 0, starts, [], 0.0,
                                         0.0, 0, 0, seed, {"error": str(exc)})
    data = copy.deepcopy(p.data)
    if solve_workers is not None:
        data["design"].setdefault("solver", {})["workers"] = solve_workers
    solve_problem = mountopt.load(data, file=p.name)
    t0, c0 = time.perf_counter(), cpu_time()
    try:
        res = mountopt.solve(solve_problem)
        status, reported = str(getattr(res.status, "value", res.status)), res.objective
        variables = res.variables if res.design_returned else None
    except Exception as exc:  # a crash is a result of the search, recorded, not fatal
        status, reported, variables = f"error: {type(exc).__name__}: {exc}"[:120], None, None
    wall, cpu = time.perf_counter() - t0, cpu_time() - c0
    dp = design_problem(problem)
    sobj, note = reverify(dp, variables)
    sk = None if sobj is None else np.array([units.rate(variables[n]) for n in dp.names])
    found = [x for x in (yard.objective, sobj) if x is not None]
    best = min(found) if found else None
    r = ratio_of(sobj, best) if sobj is not None else None
    w = within(sobj, best) if sobj is not None else (False if best is not None else None)
    return Row(p.name, p.family, p.kind, yard.objective, yard.feasible_starts, yard.starts,
               yard.wall_s, yard.cpu_s, status, reported, sobj, wall, cpu, note, best, r, w,
               wall / yard.wall_s if yard.wall_s > 0 else math.inf,
               cpu / yard.cpu_s if yard.cpu_s > 0 else math.inf,
               sides(dp, yard.k), sides(dp, sk), yard.rates_n_per_mm,
               None if sobj is None else {n: variables[n] for n in dp.names})


def fmt(x, spec=".6g") -> str:
    return "-" if x is None else (f"{x:{spec}}" if math.isfinite(x) else "inf")


HEADER = (f"{'problem':18} {'yardstick':>11} {'feas':>5} {'yard s':>7} {'solve status':>18} "
          f"{'solve obj':>11} {'solve s':>7} {'solve/best':>10} {'≤1%':>4} {'t ratio':>7} "
          f"{'cpu ratio':>9} {'sides y/s':>9}")


def print_row(r: Row) -> None:
    print(f"{r.name:18} {fmt(r.yard_objective):>11} {r.yard_feasible_starts:>2}/{r.yard_starts:<2} "
          f"{r.yard_wall_s:>7.1f} {r.solve_status[:18]:>18} {fmt(r.solve_objective):>11} "
          f"{r.solve_wall_s:>7.1f} {fmt(r.ratio, '.4f'):>10} "
          f"{'-' if r.within is None else ('yes' if r.within else 'NO'):>4} "
          f"{r.time_ratio:>7.3f} {r.cpu_ratio:>9.3f} "
          f"{(r.yard_sides or '-') + ' ' + (r.solve_sides or '-'):>9}"
          + (f"  ({r.solve_note})" if r.solve_note else ""), flush=True)


def summary(rows: list[Row]) -> dict:
    judged = [r for r in rows if r.within is not None]
    ratios = [r.ratio for r in judged if r.ratio is not None]
    times = [r.time_ratio for r in rows]
    cpus = [r.cpu_ratio for r in rows]
    return {
        "problems": len(rows),
        "judged": len(judged),  # one method at least found a verified design
        "within_1pct": sum(bool(r.within) for r in judged),
        "fraction_within_1pct": (sum(bool(r.within) for r in judged) / len(judged)
                                 if judged else None),
        "median_ratio": float(np.median(ratios)) if ratios else None,
        "worst_ratio": float(max(ratios)) if ratios else None,
        "time_ratio_median": float(np.median(times)) if times else None,
        "time_ratio_min": float(min(times)) if times else None,
        "time_ratio_max": float(max(times)) if times else None,
        "cpu_ratio_median": float(np.median(cpus)) if cpus else None,
        "cpu_ratio_min": float(min(cpus)) if cpus else None,
        "cpu_ratio_max": float(max(cpus)) if cpus else None,
        "solve_none_yardstick_feasible": sum(r.solve_objective is None
                                             and r.yard_objective is not None for r in rows),
        "yardstick_none_solve_feasible": sum(r.yard_objective is None
                                             and r.solve_objective is not None for r in rows),
        "neither": sum(r.within is None for r in rows),
        "yard_wall_s": float(sum(r.yard_wall_s for r in rows)),
        "solve_wall_s": float(sum(r.solve_wall_s for r in rows)),
    }


def print_summary(label: str, s: dict) -> None:
    frac = "-" if s["fraction_within_1pct"] is None else f"{100 * s['fraction_within_1pct']:.0f} %"
    print(f"{label:15} {s['within_1pct']}/{s['judged']} within 1 % ({frac}); "
          f"solve/best median {fmt(s['median_ratio'], '.4f')}, worst "
          f"{fmt(s['worst_ratio'], '.4f')}; time solve/yardstick median "
          f"{fmt(s['time_ratio_median'], '.3f')} (range {fmt(s['time_ratio_min'], '.3f')}–"
          f"{fmt(s['time_ratio_max'], '.3f')}), CPU median {fmt(s['cpu_ratio_median'], '.3f')} "
          f"(range {fmt(s['cpu_ratio_min'], '.3f')}–{fmt(s['cpu_ratio_max'], '.3f')}); "
          f"solve none but yardstick feasible: "
          f"{s['solve_none_yardstick_feasible']}; yardstick none but solve feasible: "
          f"{s['yardstick_none_solve_feasible']}; neither: {s['neither']}; total s "
          f"yardstick {s['yard_wall_s']:.0f}, solve {s['solve_wall_s']:.0f}")


def cpu_time() -> float:
    """CPU seconds of this process and its waited-for children (forked solver workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def loadavg() -> str:
    a = os.getloadavg()
    return f"{a[0]:.2f} {a[1]:.2f} {a[2]:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", choices=problem_families.FAMILIES, action="append")
    ap.add_argument("--count", type=int, help="problems per family (default 14)")
    ap.add_argument("--starts", type=int, default=yardstick.DEFAULT_STARTS)
    ap.add_argument("--seed", type=int, default=0, help="generator and yardstick seed")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_COUNT} problems per family")
    ap.add_argument("--solve-workers", type=int, default=1,
                    help="design.solver.workers for solve (0: leave the problem's)")
    ap.add_argument("--names", nargs="+", metavar="NAME",
                    help="only these generated problems (e.g. rigid6_00 limits_windows_01)")
    ap.add_argument("--json", metavar="OUT",
                    help="rows written after every problem; an existing OUT is resumed "
                         "(its problems are not run again)")
    ap.add_argument("--summarize", nargs="+", metavar="JSON",
                    help="print the tables of earlier --json runs together, run nothing")
    args = ap.parse_args(argv)
    if args.summarize:
        return summarize(args.summarize)
    families = tuple(args.family or problem_families.FAMILIES)
    count = args.count or (QUICK_COUNT if args.quick else None)
    counts = {f: count for f in families} if count else None
    problems = problem_families.generate(args.seed, families, counts)
    if args.names:
        problems = [p for p in problems if p.name in set(args.names)]
    workers = args.solve_workers or None
    print(f"load average {loadavg()} (1, 5, 15 min) at start; {len(problems)} problems, "
          f"seed {args.seed}, yardstick {args.starts} starts, solve workers "
          f"{workers or '(problem default)'}", flush=True)
    print(HEADER, flush=True)
    rows = resumed_rows(args.json, args.seed, args.starts)
    for r in rows:
        print_row(r)
    done = {r.name for r in rows}
    t0 = time.perf_counter()
    for p in problems:
        if p.name in done:
            continue
        rows.append(bench_one(p, args.starts, args.seed, workers))
        print_row(rows[-1])
        if args.json:  # after every problem: a long run interrupted keeps what it measured
            write_json(args.json, args.seed, args.starts, workers, rows)
    print_tables(rows)
    print(f"load average {loadavg()} (1, 5, 15 min) at end; bench wall "
          f"{time.perf_counter() - t0:.0f} s")
    return 0


def print_tables(rows: list[Row]) -> dict:
    print()
    families = [f for f in problem_families.FAMILIES if any(r.family == f for r in rows)]
    sums = {f: summary([r for r in rows if r.family == f]) for f in families}
    for f in families:
        print_summary(f, sums[f])
    sums["all"] = summary(rows)
    print_summary("all", sums["all"])
    return sums


def write_json(out: str, seed: int, starts: int, workers, rows: list[Row]) -> None:
    sums = {f: summary([r for r in rows if r.family == f])
            for f in {r.family for r in rows}}
    sums["all"] = summary(rows)
    tmp = Path(out + ".tmp")
    tmp.write_text(json.dumps({"seed": seed, "starts": starts, "solve_workers": workers,
                               "rows": [asdict(r) for r in rows], "summary": sums},
                              indent=1, default=float))
    tmp.replace(out)


def read_rows(path: str) -> tuple[dict, list[Row]]:
    data = json.loads(Path(path).read_text())
    return data, [Row(**r) for r in data["rows"]]


def resumed_rows(out: str | None, seed: int, starts: int) -> list[Row]:
    """The rows of an earlier run into OUT with the same seed and starts (none otherwise)."""
    if not out or not Path(out).exists():
        return []
    data, rows = read_rows(out)
    if (data["seed"], data["starts"]) != (seed, starts):
        raise SystemExit(f"{out}: written with seed {data['seed']} and {data['starts']} "
                         f"starts, not {seed} and {starts}; give another --json")
    print(f"resuming {out}: {len(rows)} problems already measured", flush=True)
    return rows


def summarize(paths: list[str]) -> int:
    rows = []
    for path in paths:
        rows += read_rows(path)[1]
    print(HEADER)
    for r in rows:
        print_row(r)
    print_tables(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
