"""Objective terms evaluated with the plain numpy model (the verified objective).

Terms (names used in the problem file's `design.objective`, each with an explicit weight):
- dsr_idle: DSR acceleration at idle, root-sum-square over the declared orders (mm/s²);
- mount_force_peak / mount_force_sum: amplitude of the dynamic force through each mount at
  idle (all axes, RSS over orders), the largest / the sum (N);
- deflection_total: √(Σ d²) over load cases, mounts and local axes (mm);
- deflection_max: the largest |d| over load cases, mounts and axes (mm);
- rate_deviation: mean of ((k − k_baseline) / k_baseline)² over the variables (–);
- decoupling: mean over the excited body's modes of (1 − KEF_own / 100) (–).

The weighted objective is Σ w_t · term_t / ref_t with ref_t the term's value at the baseline
design for dimensional terms (so weights are dimensionless) and 1 for the others.
"""

from __future__ import annotations

import math

import numpy as np

from model.system import element_deflection_map

# term → (unit, normalised by its baseline value)
TERM_UNITS = {
    "dsr_idle": ("mm/s^2", True),
    "mount_force_peak": ("N", True),
    "mount_force_sum": ("N", True),
    "deflection_total": ("mm", True),
    "deflection_max": ("mm", True),
    "rate_deviation": ("-", False),
    "decoupling": ("-", False),
}


def static_ratios(problem) -> dict[str, float]:
    """Static / dynamic rate per element: its own `static_ratio`, else load_cases' ratio."""
    lc = problem.spec.load_cases
    default = lc.static_ratio if lc else 1.0
    return {name: (e.static_ratio or default) for name, e in problem.spec.elements.items()}


def damped_matrices(problem, system, modes=None):
    """K, M, C (viscous + modal damping), H (hysteretic), numpy."""
    from model.modal import solve_modes
    from model.system import damping_matrix, hysteretic_matrix, stiffness_matrix

    K, M = stiffness_matrix(system), system.mass_matrix()
    C, H = damping_matrix(system), hysteretic_matrix(system)
    zeta = problem.spec.damping.modal_ratio or 0.0
    if zeta > 0:
        modes = modes or solve_modes(system)
        w = np.sqrt(np.clip(modes.eigenvalues, 0, None))
        MPhi = M @ modes.shapes
        C = C + MPhi @ np.diag(2 * zeta * w) @ MPhi.T
    return K, M, C, H


def idle_responses(problem, system) -> list[tuple[float, float, np.ndarray]]:
    """(order, ω, X complex (n,)) of the direct solve at idle, one per engine order."""
    from model.excitation import excitation_vectors
    from model.response import direct_solve

    rpm = problem.spec.excitation.idle_rpm
    K, M, C, H = damped_matrices(problem, system)
    out = []
    for order, F in excitation_vectors(problem, rpm):
        omega = 2 * math.pi * order * rpm / 60.0
        out.append((order, omega, direct_solve(M, K, C, H, np.array([omega]), F)[0]))
    return out


def mount_force_amplitudes(system, responses) -> dict[str, float]:
    """|f| (N) through each mount, all local axes, RSS over orders."""
    out = {}
    for e in system.elements:
        if e.kind != "mount":
            continue
        d = element_deflection_map(system, e)
        k, c = np.asarray(e.rates), np.asarray(e.damping)
        total = 0.0
        for _, omega, X in responses:
            f = (k * (1 + 1j * e.loss_factor) + 1j * omega * c) * (d @ X)
            total += float(np.sum(np.abs(f) ** 2))
        out[e.name] = math.sqrt(total)
    return out


def objective_terms(dp, k, geometry=None) -> dict[str, float]:
    """Raw value of every declared objective term at design k (N/m), numpy model."""
    from optim.verify import design_problem_at

    problem = design_problem_at(dp, k, geometry)
    system = problem.system
    out = {}
    terms = dp.spec.objective
    if {"dsr_idle", "mount_force_peak", "mount_force_sum"} & set(terms):
        responses = idle_responses(problem, system)
        if "dsr_idle" in terms:
            from model.response import dsr_row

            row = dsr_row(problem)
            out["dsr_idle"] = math.sqrt(sum((omega**2 * abs(row @ X) * 1e3) ** 2
                                            for _, omega, X in responses))
        forces = mount_force_amplitudes(system, responses)
        if "mount_force_peak" in terms:
            out["mount_force_peak"] = max(forces.values())
        if "mount_force_sum" in terms:
            out["mount_force_sum"] = sum(forces.values())
    if {"deflection_total", "deflection_max"} & set(terms):
        from model.loads import element_deflections, static_solve

        d = np.array([v for u in static_solve(problem).values()
                      for name, v in element_deflections(system, u).items()
                      if system.element(name).kind == "mount"]) * 1e3
        if "deflection_total" in terms:
            out["deflection_total"] = float(np.sqrt(np.sum(d**2)))
        if "deflection_max" in terms:
            out["deflection_max"] = float(np.max(np.abs(d)))
    if "rate_deviation" in terms:
        base = dp.baseline
        out["rate_deviation"] = float(np.mean(((np.asarray(k) - base) / base) ** 2))
    if "decoupling" in terms:
        from model.modal import solve_modes
        from optim.design import identify

        modes = solve_modes(system)
        ident = identify(system, modes, dp.body)
        vals = [1 - modes.kef[system.dof_index(lab), j] / 100 for lab, j in ident.items()]
        out["decoupling"] = float(np.mean(vals)) if vals else 0.0
    return out


def objective_refs(dp) -> dict[str, float]:
    """Normalisers of the objective terms: their value at the baseline design (or 1)."""
    raw = objective_terms(dp, dp.baseline)
    return {t: (v if TERM_UNITS[t][1] and v > 0 else 1.0) for t, v in raw.items()}


def weighted_objective(dp, terms: dict[str, float], refs: dict[str, float]) -> float:
    return float(sum(w * terms[t] / refs[t] for t, w in dp.spec.objective.items()))
