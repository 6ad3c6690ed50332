"""Transmissibility and frequency-response functions per unit load at the excited body's CG.

Unit loads on the excited body: a force of 1 N along global x, y and z at its CG, and a moment
of 1 N·m about its crank axis (the torque-roll excitation of the gas torque). For each load and
frequency: the amplitude of the force each mount transmits to its `to` body (N per N, or N per
N·m), the magnitude of their sum (global axes) and, with a `dsr` point, the seat-rail
acceleration (mm/s² per N or per N·m). Damping as declared; the reference method of
model.response (direct unless the damping is proportional).

Closed form (1 DOF, mass m on a spring k with loss factor η, r = ω/ω_n): the force
transmissibility is T = |k(1 + iη)| / |k(1 + iη) − mω²| = √(1 + η²) / √((1 − r²)² + η²)
(e.g. Rao, Mechanical Vibrations, §9.10, hysteretic damping in place of 2ζr).
"""

from __future__ import annotations

import numpy as np
from mountopt.model import units
from mountopt.model.excitation import excitation_of, generalized_force, orders
from mountopt.model.response import (
    dsr_row,
    dynamics,
    element_forces,
    mount_names,
    point_response,
)
from mountopt.model.system import rotation_matrix

POINTS = 600


def unit_loads(problem, body: str) -> dict[str, tuple[np.ndarray, str]]:
    """label → (wrench [F; M] at the CG, unit of the response per load)."""
    out = {f"force {a}": (np.eye(6)[i], "N") for i, a in enumerate("xyz")}
    crank = problem.system.body(body).crank_axis
    if crank is not None:
        c = np.asarray(crank, float) / np.linalg.norm(crank)
        out["crank torque"] = (np.concatenate([np.zeros(3), c]), "N·m")
    return out


def frequency_range_hz(problem) -> np.ndarray:
    """Log-spaced Hz covering every order over the sweep range and the lowest mode."""
    from mountopt.model.dynamic_modes import system_modes

    ex = excitation_of(problem)
    lo_rpm, hi_rpm = ex.sweep_rpm
    ords = orders(problem) if ex.declares_forces else [ex.order]
    f = system_modes(problem.system).frequencies_hz
    lo = min(units.rpm_to_hz(lo_rpm, min(ords)), 0.5 * float(f[f > 0].min()))
    hi = max(units.rpm_to_hz(hi_rpm, max(ords)), 1.5 * float(f.max()))
    return np.geomspace(lo, hi, POINTS)


def transmissibility(problem, hz=None) -> dict:
    """Per unit load (those the body's DOFs take): mount force amplitudes, their resultant
    and the DSR acceleration against frequency (numpy arrays). Keys: frequency_hz, body,
    method, loads: {label: {unit, mount_force_n: {mount: (nf,)}, total_force_n: (nf,),
    dsr_acceleration_mm_s2: (nf,) | None}}."""
    body = excitation_of(problem).body
    hz = frequency_range_hz(problem) if hz is None else np.atleast_1d(np.asarray(hz, float))
    w = units.hz_to_rad_s(hz)
    dyn = dynamics(problem)
    system = dyn.system
    row = dsr_row(problem) if problem.spec.dsr is not None else None
    mounts = mount_names(system, body)
    rot = {m: rotation_matrix(system.element(m).angles) for m in mounts}
    loads = {}
    for label, (wrench, unit) in unit_loads(problem, body).items():
        F = generalized_force(system, body, wrench[:3], wrench[3:])
        if not F.any():  # a load along DOFs the body lacks does no work: nothing to show
            continue
        X = dyn.solve(w, F, dyn.reference)
        f = element_forces(system, X, omega=w)
        total = sum(f[m] @ rot[m].T for m in mounts)  # global axes, (nf, 3)
        loads[label] = {
            "unit": unit,
            "mount_force_n": {m: np.linalg.norm(f[m], axis=1) for m in mounts},
            "total_force_n": np.linalg.norm(total, axis=1),
            "dsr_acceleration_mm_s2": None if row is None else
            units.to_mm_s2(np.abs(point_response(row, X, w))),
        }
    return {"frequency_hz": hz, "body": body, "method": dyn.reference, "loads": loads}
