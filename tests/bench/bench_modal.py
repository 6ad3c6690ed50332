"""Benchmark: batched modal evaluation of a 16-DOF vehicle against a scipy.linalg.eigh loop.

    python tests/bench/bench_modal.py            # N = 10 000 and 100 000
    python tests/bench/bench_modal.py 50000      # other N

Model: problems/paper_16dof.yaml if it exists, else a vehicle_16dof preset built below (engine
130 kg on four mounts, chassis 1000 kg, wheels 30 kg, tyres 200 N/mm, suspension 20 N/mm
vertical and horizontal). Rates: every rate scaled by its own random factor in [0.5, 2].

Timings are the best of a few repeats (the machine may be shared); the scipy loop is timed on a
subset and extrapolated. Not collected by pytest (tests/bench is ignored).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg
from mountopt.model.batch import BatchModal
from mountopt.model.modal import kinetic_energy_fractions
from mountopt.model.presets import vehicle_16dof
from mountopt.model.problem import load_problem
from mountopt.model.system import Body, Element, System, rate_basis

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "problems" / "paper_16dof.yaml"
SCIPY_SUBSET = 2000
TARGETS = {"eigenvalues": 80_000, "modes": 35_000}  # designs/s on the 2-core machine
TARGET_RATIO = 3.0
WHAT = {"eigenvalues": "eigenvalues only ", "modes": "shapes + KEF     "}


def preset_vehicle() -> System:
    """A plausible 16-DOF small car (SI units)."""
    engine = Body("engine", 130.0, (0.25, 0.0, 0.55),
                  ((5.2, 0.3, -0.37), (0.3, 3.5, 0.22), (-0.37, 0.22, 4.4)), crank_axis=(0, 1, 0))
    chassis = Body("chassis", 1000.0, (1.2, 0.0, 0.45),
                   ((400.0, 0.0, 0.0), (0.0, 1600.0, 0.0), (0.0, 0.0, 1800.0)))
    n_mm = 1e3  # N/m per N/mm
    mounts = [
        Element("mount_right", "engine", "chassis", (0.30, -0.35, 0.70),
                (90 * n_mm, 200 * n_mm, 155 * n_mm), (0.0, 0.0, np.pi / 2)),
        Element("mount_left", "engine", "chassis", (0.45, 0.38, 0.60),
                (150 * n_mm, 60 * n_mm, 140 * n_mm)),
        Element("mount_rear", "engine", "chassis", (0.05, -0.25, 0.35),
                (80 * n_mm, 155 * n_mm, 150 * n_mm), (0.0, -0.17, 0.0)),
        Element("mount_front", "engine", "chassis", (0.55, 0.05, 0.35),
                (100 * n_mm, 100 * n_mm, 120 * n_mm)),
    ]
    points = {"FL": (0.0, 0.75, 0.30), "RL": (2.6, 0.75, 0.30), "RR": (2.6, -0.75, 0.30),
              "FR": (0.0, -0.75, 0.30)}
    return vehicle_16dof(engine, mounts, chassis, dict.fromkeys(points, 30.0), points,
                         dict.fromkeys(points, (20 * n_mm, 20 * n_mm, 20 * n_mm)),
                         dict.fromkeys(points, 200 * n_mm), name="bench_vehicle_16dof")


def best_rate(fn, n_designs: int, repeats: int, *args) -> tuple[float, float]:
    """(best, median) designs/s over `repeats` calls of fn(*args)."""
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(*args)
        rates.append(n_designs / (time.perf_counter() - t))
    return max(rates), float(np.median(rates))


def scipy_loop(basis, mass, rates, shapes: bool):
    out = []
    for k in rates:
        stiffness = (basis * k) @ basis.T
        if shapes:
            lam, phi = scipy.linalg.eigh(stiffness, mass)
            out.append((lam, kinetic_energy_fractions(mass, phi)))
        else:
            out.append(scipy.linalg.eigh(stiffness, mass, eigvals_only=True))
    return out


def main(argv: list[str]) -> int:
    sizes = [int(float(a)) for a in argv] or [10_000, 100_000]
    if PAPER.exists():
        system, source = load_problem(PAPER).system, str(PAPER.relative_to(ROOT))
    else:
        system, source = preset_vehicle(), "model.presets.vehicle_16dof (preset in this file)"
    basis, labels = rate_basis(system)
    mass = system.mass_matrix()
    coretype = os.environ.get("OPENBLAS_CORETYPE")
    print(f"model: {source}: {system.n} DOF, {len(system.elements)} elements, "
          f"{len(labels)} rates")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"
          f", {os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    coretype_note = f"set to {coretype} (it slows numpy here)" if coretype else "not set"
    print(f"OPENBLAS_CORETYPE: {coretype_note}; "
          f"OPENBLAS_NUM_THREADS: {os.environ.get('OPENBLAS_NUM_THREADS', 'not set')}")

    rng = np.random.default_rng(2024)
    serial = BatchModal(system)
    nominal = serial.nominal_rates

    # scipy reference loop on a subset, extrapolated; timed again at the end, and the best of
    # all its runs is the reference (the conservative ratio on a shared machine)
    subset = nominal * rng.uniform(0.5, 2.0, (SCIPY_SUBSET, len(labels)))
    ref = {"eigenvalues": 0.0, "modes": 0.0}

    def time_loop():
        for kind, shapes in (("eigenvalues", False), ("modes", True)):
            best = best_rate(scipy_loop, SCIPY_SUBSET, 2, basis, mass, subset, shapes)[0]
            ref[kind] = max(ref[kind], best)

    time_loop()

    # the batch reproduces the loop (a check, not a timing)
    loop = scipy_loop(basis, mass, subset[:200], True)
    got = serial.modes(subset[:200])
    lam_loop = np.array([lam for lam, _ in loop])
    kef_loop = np.array([kef for _, kef in loop])
    f_err = np.abs(got.frequencies_hz / (np.sqrt(np.clip(lam_loop, 0, None)) / (2 * np.pi)) - 1)
    gaps = np.diff(lam_loop, axis=1).min(axis=1) / lam_loop.max(axis=1)
    simple = gaps > 1e-6  # KEF is unique only for simple eigenvalues
    kef_err = np.abs(got.kef[simple] - kef_loop[simple]).max()
    print(f"check on 200 designs: max relative frequency difference {f_err.max():.1e}, "
          f"max KEF difference {kef_err:.1e} points ({simple.sum()} designs without a repeated "
          "eigenvalue)")

    results = []  # (N, label, kind, best, median)
    t = time.perf_counter()
    with BatchModal(system, processes=2) as parallel:
        parallel._ensure_pool()
        start_s = time.perf_counter() - t
        for n_designs in sizes:
            rates = nominal * rng.uniform(0.5, 2.0, (n_designs, len(labels)))
            repeats = 3 if n_designs <= 20_000 else 2
            load = " ".join(f"{x:.2f}" for x in os.getloadavg())
            print(f"\nN = {n_designs:,} designs (best / median of {repeats}; load average {load})")
            for label, batch in (("stacked, 1 process", serial),
                                 ("stacked, 2 processes", parallel)):
                for kind in ("eigenvalues", "modes"):
                    method = batch.eigenvalues if kind == "eigenvalues" else batch.modes
                    best, median = best_rate(method, n_designs, repeats, rates)
                    results.append((n_designs, label, kind, best, median))
                    print(f"  {label:21s} {WHAT[kind]} {best:9,.0f} / {median:9,.0f} designs/s")
    time_loop()
    print(f"\nscipy.linalg.eigh loop (timed on {SCIPY_SUBSET} designs before and after, best run, "
          "designs/s extrapolated):")
    for kind in ("eigenvalues", "modes"):
        print(f"  {WHAT[kind]} {ref[kind]:9,.0f} designs/s")
    print("\nratio to the scipy loop (best batched run / best loop run):")
    failures = []
    for n_designs, label, kind, best, _ in results:
        ratio = best / ref[kind]
        print(f"  N = {n_designs:<8,} {label:21s} {WHAT[kind]} {ratio:4.1f}x")
        if label.endswith("2 processes") and (best < TARGETS[kind] or ratio < TARGET_RATIO):
            failures.append(f"N={n_designs} {kind}: {best:,.0f} designs/s, {ratio:.1f}x "
                            f"(target {TARGETS[kind]:,}, {TARGET_RATIO:g}x)")
    print(f"\n(worker start-up, not in the timings: {start_s:.2f} s)")
    print("targets (2 processes): eigenvalues >= 80,000/s, shapes + KEF >= 35,000/s, >= 3x loop")
    print("all targets met" if not failures else "NOT MET:\n  " + "\n  ".join(failures))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
