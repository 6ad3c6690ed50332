"""Benchmark: the Monte Carlo over production tolerances (`mountopt robust`) and the batched
sweep, each against its peer in the same run.

    python tests/bench/bench_robust.py [a] [b] [c]        # default: all three

(a) 1e5 samples on problems/paper_16dof.yaml with ±15 % on every mount rate and constraints of
    every batched kind (the file's deflection limits, an exclusion band ±0.8 Hz around the idle
    order, KEF decoupling of engine.z ≥ 45 %, DSR at idle ≤ 42 mm/s²; the file's isolation
    rule is replaced because the paper's baseline violates it in every sample), in one process,
    against a per-sample loop over the plain numpy model (`optim.monte_carlo.reference_pass`,
    i.e. `optim.verify.verify`) timed on the first 1000 samples of the same seed and scaled to
    1e5. Target ≥ 20×. The loop's pass/fail must equal the Monte Carlo's on those samples.
(b) 1e6 samples of the same problem on a distributed.LocalCluster (2 worker processes, 1
    thread each) against one process (Serial). 2 cores: 2× is the ceiling. The cluster runs
    twice: with the workers' malloc trim threshold raised, and with Dask's default worker
    environment (MALLOC_TRIM_THRESHOLD_=65536, suspected of slowing the batched numpy work).
(c) the sweep of 200 scales: `optim.tradeoff.sweep` (batched static and idle solves) against
    the sweep as it was before batching (optim/tradeoff.py of commit BEFORE, loaded from git).

The machine is shared with other sessions: every timing is noisy; run it more than once and
report the range and /proc/loadavg. Not collected by pytest (tests/bench is ignored).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time
import types
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the CLI: small matrices, no BLAS threads

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "problems" / "paper_16dof.yaml"
BEFORE = "669888a"  # main before issue 16: the per-scale sweep
LOOP_SAMPLES = 1000
SEED = 2026


def loadavg() -> str:
    return Path("/proc/loadavg").read_text().strip()


def problem():
    from mountopt.model.problem import from_dict, read_yaml
    from mountopt.optim.design import design_problem

    data = copy.deepcopy(read_yaml(PAPER))
    data["tolerances"] = {"rates_percent": 15}
    constraints = data["design"]["constraints"]
    constraints.pop("isolation")
    constraints.update({"exclusion": {"delta_hz": 0.8},
                        "decoupling": [{"mode": "engine.z", "min_percent": 45}],
                        "dsr_max_mm_s2": 42})
    return design_problem(from_dict(data, str(PAPER)))


def bench_a(samples: int = 100_000) -> None:
    from mountopt.optim import monte_carlo as mc

    from mountopt import executor

    dp = problem()
    mc.run_monte_carlo(dp, dp.baseline, samples=200, seed=SEED)  # warm caches
    t = time.perf_counter()
    run = mc.run_monte_carlo(dp, dp.baseline, samples=samples, seed=SEED,
                             executor=executor.Serial())
    t_mc = time.perf_counter() - t
    ev = mc.SampleEvaluator(dp, dp.baseline, rpm=mc.idle_speeds(dp.problem))
    d = mc.draw(dp.problem.tolerances, ev.nominal, min(mc.CHUNK_SAMPLES, samples),
                mc.chunk_rng(SEED, 0))
    t = time.perf_counter()
    loop = [mc.reference_pass(ev, d.rates[i], d.mass[i], d.inertia[i])
            for i in range(LOOP_SAMPLES)]
    t_loop = (time.perf_counter() - t) * samples / LOOP_SAMPLES
    same = bool(np.array_equal(loop, run.passed[:LOOP_SAMPLES]))
    y = run.result.yield_estimate
    print(f"(a) {samples} samples, one process: Monte Carlo {t_mc:.1f} s "
          f"({samples / t_mc:.0f} samples/s, corners and elasticities included); per-sample "
          f"verify loop {t_loop:.0f} s (timed on {LOOP_SAMPLES}, scaled) -> "
          f"{t_loop / t_mc:.1f}x (target >= 20x)")
    print(f"    yield {100 * y.value:.2f} % [{100 * y.low:.2f}, {100 * y.high:.2f}]; loop and "
          f"Monte Carlo pass/fail identical on the first {LOOP_SAMPLES}: {same} (loop yield "
          f"{100 * np.mean(loop):.1f} %, Monte Carlo {100 * run.passed[:LOOP_SAMPLES].mean():.1f}"
          f" %); load {loadavg()}")
    with executor.LocalProcesses() as local:
        t = time.perf_counter()
        forked = mc.run_monte_carlo(dp, dp.baseline, samples=samples, seed=SEED,
                                    executor=local)
        t_local = time.perf_counter() - t
    print(f"    the same on local processes ({local.workers}): {t_local:.1f} s "
          f"({t_mc / t_local:.2f}x one process), yield identical: "
          f"{forked.result.yield_estimate == y}")


def bench_b(samples: int = 1_000_000) -> None:
    from distributed import LocalCluster
    from mountopt.optim import monte_carlo as mc

    from mountopt import executor

    dp = problem()
    mc.run_monte_carlo(dp, dp.baseline, samples=200, seed=SEED)
    t = time.perf_counter()
    one = mc.run_monte_carlo(dp, dp.baseline, samples=samples, seed=SEED,
                             executor=executor.Serial())
    t_one = time.perf_counter() - t
    print(f"(b) {samples} samples: one process {t_one:.1f} s (load {loadavg()}); "
          f"yield {100 * one.result.yield_estimate.value:.3f} %")
    import dask

    # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which also fixes glibc's
    # mmap threshold at 128 kB (every temporary array of a batch a fresh mmap); single
    # processes with it set ran chunks 1.0-2.8x slower, too noisy to be sure: measured both ways.
    for label, trim in (("raised trim threshold (256 MB)", 256 * 2**20),
                        ("Dask's default environment", None)):
        config = {} if trim is None else {
            "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": trim}
        with dask.config.set(config), LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None) as cluster, \
                executor.Dask(cluster.scheduler_address) as client:
            mc.run_monte_carlo(dp, dp.baseline, samples=2 * mc.CHUNK_SAMPLES, seed=SEED,
                               executor=client)  # workers import and build their model once
            t = time.perf_counter()
            two = mc.run_monte_carlo(dp, dp.baseline, samples=samples, seed=SEED,
                                     executor=client)
            t_two = time.perf_counter() - t
        print(f"    LocalCluster 2 workers, {label}: {t_two:.1f} s (load {loadavg()}) -> "
              f"{t_one / t_two:.2f}x one process (ceiling 2x); yield identical: "
              f"{two.result.yield_estimate == one.result.yield_estimate}")


def bench_c(scales: int = 200) -> None:
    from mountopt.model.problem import load_problem
    from mountopt.optim import tradeoff
    from mountopt.optim.design import design_problem

    source = subprocess.check_output(["git", "-C", str(ROOT), "show",
                                      f"{BEFORE}:optim/tradeoff.py"])
    old = types.ModuleType("tradeoff_before")
    exec(compile(source, f"{BEFORE}:optim/tradeoff.py", "exec"), old.__dict__)
    dp = design_problem(load_problem(PAPER))
    s = np.geomspace(0.3, 3.0, scales)
    tradeoff.sweep(dp, s[:5])
    old.sweep(dp, s[:5])
    t = time.perf_counter()
    new = tradeoff.sweep(dp, s)
    t_new = time.perf_counter() - t
    t = time.perf_counter()
    before = old.sweep(dp, s)
    t_old = time.perf_counter() - t
    same = [r["checks"] for r in new["rows"]] == [r["checks"] for r in before["rows"]]
    print(f"(c) sweep of {scales} scales: batched {t_new:.2f} s, before ({BEFORE}) "
          f"{t_old:.2f} s -> {t_old / t_new:.2f}x; same checks: {same}; load {loadavg()}")


def main() -> None:
    which = sys.argv[1:] or ["a", "b", "c"]
    print(f"load at start {loadavg()}")
    for part in which:
        {"a": bench_a, "b": bench_b, "c": bench_c}[part]()


if __name__ == "__main__":
    main()
