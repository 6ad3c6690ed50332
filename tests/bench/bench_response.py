"""Benchmark: a 2,000-point harmonic sweep on a 16-DOF vehicle model, vectorised vs a loop.

    python tests/bench/bench_response.py

Uses problems/paper_16dof.yaml when it exists and declares an excitation and a DSR point;
otherwise a 16-DOF problem with plausible small-car numbers built here (3-cylinder engine on
four mounts, chassis on suspension and tyres, 850 rpm idle). Every timing is the best of
REPEATS runs after one warm-up, measured in this run. Target: vectorised sweep ≤ 50 ms.

BLAS threads: unless OPENBLAS_NUM_THREADS is set, this script sets it to 1 before numpy is
imported. The matrices are 16 × 16, so threading can only add overhead, and on the shared
2-core machines a threaded BLAS call (and the worker threads it leaves spinning) made single
operations take 0.1–28 ms at random while other jobs ran. Run with OPENBLAS_NUM_THREADS=2 to
measure the threaded configuration; the setting in force is printed.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from mountopt.model.excitation import crank_speed, excitation_sweep  # noqa: E402
from mountopt.model.problem import from_dict, load_problem  # noqa: E402
from mountopt.model.response import direct_solve, dsr_row, dynamics, modal_solve, sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
N_POINTS = 2000
REPEATS = 7
TARGET_MS = 50.0


def fallback_problem():
    """A 16-DOF small car (engine 6 + chassis 6 + four wheels z), plausible numbers."""
    wheels = {"FL": (1200, 700), "RL": (-1300, 700), "RR": (-1300, -700), "FR": (1200, -700)}
    bodies = {
        "engine": {"mass_kg": 120, "cg_mm": [1500, 0, 500],
                   "inertia_kg_m2": [[4.5, 0.2, -0.3], [0.2, 3.5, 0.1], [-0.3, 0.1, 4.0]],
                   "crank_axis": [0, 1, 0]},
        "chassis": {"mass_kg": 900, "cg_mm": [0, 0, 450], "inertia_kg_m2": [350, 1200, 1300]},
    }
    elements = {}
    for j, (x, y, z) in enumerate([(1550, 350, 650), (1500, -380, 620), (1200, 0, 350),
                                   (1800, 0, 380)]):
        elements[f"mount_{j + 1}"] = {"body": "engine", "to": "chassis", "point_mm": [x, y, z],
                                      "rates_n_per_mm": [120, 90, 180 - 20 * j],
                                      "damping_n_s_per_mm": [0.1, 0.1, 0.15]}
    for w, (x, y) in wheels.items():
        bodies[f"wheel_{w}"] = {"mass_kg": 35, "cg_mm": [x, y, 300],
                                "inertia_kg_m2": [1, 1, 1], "dofs": ["z"]}
        elements[f"suspension_{w}"] = {"kind": "suspension", "body": "chassis",
                                       "to": f"wheel_{w}", "point_mm": [x, y, 300],
                                       "rates_n_per_mm": [60, 60, 22],
                                       "damping_n_s_per_mm": [0, 0, 2.5]}
        elements[f"tyre_{w}"] = {"kind": "tyre", "body": f"wheel_{w}", "point_mm": [x, y, 300],
                                 "rates_n_per_mm": [1, 1, 200]}
    return from_dict({
        "name": "bench_16dof",
        "bodies": bodies,
        "elements": elements,
        "damping": {"loss_factor": 0.05},
        "excitation": {"idle_rpm": 850, "order": 1, "engine": {
            "cylinders": 3, "reciprocating_mass_kg": 0.45, "crank_radius_mm": 36,
            "conrod_length_mm": 130, "cylinder_spacing_mm": 84, "torque_fluctuation_n_m": 40}},
        "dsr": {"body": "chassis", "point_mm": [200, 370, 300], "direction": "z"},
    }, "bench_16dof.yaml")


def get_problem():
    path = ROOT / "problems" / "paper_16dof.yaml"
    if path.exists():
        p = load_problem(path)
        if p.spec.excitation is not None and p.spec.dsr is not None and p.system.n == 16:
            return p, str(path.relative_to(ROOT))
    return fallback_problem(), "built in bench (paper_16dof.yaml absent or incomplete)"


def best_ms(fn) -> tuple[float, object]:
    out = fn()  # warm-up
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return 1e3 * min(times), out


def main() -> int:
    problem, source = get_problem()
    dyn = dynamics(problem, method="direct")
    M, K, C, H = dyn.M, dyn.K, dyn.C, dyn.H
    ex = problem.spec.excitation
    rpm = np.linspace(*ex.sweep_rpm, N_POINTS)
    order, F, _ = excitation_sweep(problem, rpm)[0]
    w = order * crank_speed(rpm)
    lam, phi = dyn.modes.eigenvalues, dyn.modes.shapes
    zeta, eta = dyn.modal_zeta_eta
    row = dsr_row(problem)

    def loop_direct():
        A0 = K + 1j * H
        return np.array([np.linalg.solve(A0 - wi**2 * M + 1j * wi * C, Fi)
                         for wi, Fi in zip(w, F, strict=True)])

    def loop_modal():
        return np.array([phi @ ((phi.T @ Fi) / (lam * (1 + 1j * eta) - wi**2
                                                + 2j * zeta * np.sqrt(lam) * wi))
                         for wi, Fi in zip(w, F, strict=True)])

    t_loop, X_loop = best_ms(loop_direct)
    t_eig, X_eig = best_ms(lambda: direct_solve(M, K, C, H, w, F, algorithm="eig"))
    t_lu, X_lu = best_ms(lambda: direct_solve(M, K, C, H, w, F, algorithm="lu"))
    t_mloop, Xm_loop = best_ms(loop_modal)
    t_modal, X_modal = best_ms(lambda: modal_solve(lam, phi, zeta, w, F, eta=eta))
    t_sweep, _ = best_ms(lambda: sweep(problem, rpm, method="direct"))

    def rel(a, b):
        return float(np.abs(a - b).max() / np.abs(b).max())

    print(f"model: {source}; {problem.system.n} DOF; {N_POINTS} frequencies "
          f"(order {order:g}, {rpm[0]:g}-{rpm[-1]:g} rpm); best of {REPEATS}; "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"direct, per-frequency loop (baseline)      {t_loop:8.2f} ms")
    print(f"direct, vectorised eig (default)           {t_eig:8.2f} ms   "
          f"x{t_loop / t_eig:6.1f}   max rel diff vs loop {rel(X_eig, X_loop):.1e}")
    print(f"direct, vectorised batched LU              {t_lu:8.2f} ms   "
          f"x{t_loop / t_lu:6.1f}   max rel diff vs loop {rel(X_lu, X_loop):.1e}")
    print(f"modal,  per-frequency loop (baseline)      {t_mloop:8.2f} ms")
    print(f"modal,  vectorised                         {t_modal:8.2f} ms   "
          f"x{t_mloop / t_modal:6.1f}   max rel diff vs loop {rel(X_modal, Xm_loop):.1e}")
    print(f"response.sweep (all orders, DSR + element forces, direct)  {t_sweep:8.2f} ms")
    dsr_diff = rel(X_eig @ row, X_loop @ row)
    ok = max(t_eig, t_modal, t_sweep) <= TARGET_MS
    print(f"target: vectorised sweep <= {TARGET_MS:g} ms (direct, modal and response.sweep): "
          f"{'met' if ok else 'MISSED'} (DSR rel diff eig vs loop {dsr_diff:.1e})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
