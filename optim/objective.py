"""Objective terms evaluated with the plain numpy model (the verified objective).

Terms (names used in the problem file's `design.objective`, each with an explicit weight):
- dsr_idle: DSR acceleration at idle, root-sum-square over the declared orders (mm/s²);
- dsr_band: the same acceleration at its worst over the speed bands of the operating
  conditions (`model.conditions`: a 1-rpm grid refined around its maximum) (mm/s²);
- mount_force_peak / mount_force_sum: amplitude of the dynamic force through each mount (every
  element attached to the excited body) at idle, all axes, RSS over orders; largest / sum (N);
- deflection_total: √(Σ d²) over load cases, mounts and local axes (mm);
- deflection_max: the largest |d| over load cases, mounts and axes (mm);
  both over the load cases that some limit names (all cases when no limits are declared);
- rate_deviation: mean of ((k − k_baseline) / k_baseline)² over the variables (–);
- decoupling: mean over the excited body's modes of (1 − KEF_own / 100) (–).

The weighted objective is Σ w_t · term_t / ref_t with ref_t the term's value at the baseline
design for dimensional terms (so weights are dimensionless) and 1 for the others.
"""

from __future__ import annotations

import numpy as np
from mountopt.model import units
from mountopt.model.response import mount_names

# term → (unit, normalised by its baseline value)
TERM_UNITS = {
    "dsr_idle": ("mm/s^2", True),
    "dsr_band": ("mm/s^2", True),
    "mount_force_peak": ("N", True),
    "mount_force_sum": ("N", True),
    "deflection_total": ("mm", True),
    "deflection_max": ("mm", True),
    "rate_deviation": ("-", False),
    "decoupling": ("-", False),
}


def durability_cases(problem) -> list[str]:
    """Load cases the deflection terms look at: those some limit names, or all of them.

    A case the engineer left without limits (a torque-reaction case kept for the report, say)
    must not dominate "the largest deflection".
    """
    lc = problem.spec.load_cases
    if lc is None:
        return []
    if not lc.limits:
        return list(lc.cases)
    named = {c for lim in lc.limits for c in (lim.load_cases or lc.cases)}
    return [c for c in lc.cases if c in named]


def max_mount_deflection_mm(problem, body: str, deflections=None) -> float:
    """Largest |deflection| (mm) of the mounts over the durability cases, any local axis
    (deflections: case → element → local deflections (m), when already solved)."""
    return float(np.max(np.abs(mount_deflections_mm(problem, body, deflections)))) \
        if durability_cases(problem) else 0.0


def mount_deflections_mm(problem, body: str, deflections=None) -> np.ndarray:
    """(cases × mounts, 3) local deflections in mm over the durability cases."""
    from mountopt.model.loads import element_deflections, static_solve

    mounts = set(mount_names(problem.system, body))
    cases = set(durability_cases(problem))
    if deflections is None:
        deflections = {case: element_deflections(problem.system, u)
                       for case, u in static_solve(problem).items()}
    return units.to_mm(np.array([v for case, defl in deflections.items() if case in cases
                                 for name, v in defl.items() if name in mounts]))


def objective_terms(dp, k, geometry=None, *, precomputed=None, modes=None) -> dict[str, float]:
    """Raw value of every declared objective term at design k (N/m), numpy model.
    precomputed (`optim.verify.Precomputed`) and modes: the design's values from the batched
    model (a sweep), used instead of solving again."""
    from mountopt.optim.verify import design_problem_at

    problem = design_problem_at(dp, k, geometry)
    system = problem.system
    out = {}
    terms = dp.spec.objective
    deflections = precomputed.deflections if precomputed is not None else None
    if {"dsr_idle", "mount_force_peak", "mount_force_sum"} & set(terms):
        from mountopt.model.response import dsr_idle, reference_dsr_mm_s2

        idle = precomputed.idle() if precomputed is not None else None
        if idle is None:
            idle = dsr_idle(problem)  # without a `dsr` point (rigid base): mount forces only
        forces = {m: float(np.linalg.norm(f)) for m, f in idle["mount_force_n"].items()}
        if "dsr_idle" in terms:
            out["dsr_idle"] = reference_dsr_mm_s2(idle)
        if "mount_force_peak" in terms:
            out["mount_force_peak"] = max(forces.values())
        if "mount_force_sum" in terms:
            out["mount_force_sum"] = sum(forces.values())
    if "dsr_band" in terms:
        from mountopt.model.conditions import band_worst

        out["dsr_band"] = band_worst(problem).dsr_mm_s2
    if {"deflection_total", "deflection_max"} & set(terms):
        d = mount_deflections_mm(problem, dp.body, deflections)
        if "deflection_total" in terms:
            out["deflection_total"] = float(np.sqrt(np.sum(d**2)))
        if "deflection_max" in terms:
            out["deflection_max"] = float(np.max(np.abs(d)))
    if "rate_deviation" in terms:
        base = dp.baseline
        out["rate_deviation"] = float(np.mean(((np.asarray(k) - base) / base) ** 2))
    if "decoupling" in terms:
        from mountopt.model.dynamic_modes import system_modes
        from mountopt.optim.design import identify

        modes = system_modes(system) if modes is None else modes
        ident = identify(system, modes, dp.body)
        vals = [1 - modes.kef[system.dof_index(lab), j] / 100 for lab, j in ident.items()]
        out["decoupling"] = float(np.mean(vals)) if vals else 0.0
    return out


def objective_refs(dp) -> dict[str, float]:
    """Normalisers of the objective terms: their value at the baseline design (or 1)."""
    raw = objective_terms(dp, dp.baseline)
    return {t: (v if TERM_UNITS[t][1] and v > 0 else 1.0) for t, v in raw.items()}


def weighted_objective(dp, terms: dict[str, float], refs: dict[str, float]) -> float:
    return float(sum(w * terms[t] / refs[t] for t, w in dp.spec.weights.items()))
