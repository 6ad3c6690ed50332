"""Side cases of the non-convex mode constraints, and the Weyl screen of each in the rate box.

A band (no mode inside (lo, hi)) holds when m of the excited body's modes lie below it and the
rest above, for some m; a separation holds on one side or the other. Each choice of sides is a
case with plain bounds on the tracked eigenvalues. The screen rules a case out when the
eigenvalues at the softest and stiffest rates of the box already show it cannot hold. IPOPT
(`optim.ipopt`) solves the cases it leaves and `mountopt check` reports the verdict on the same
rule. They can differ in two ways: solve screens the box it runs in (the relaxation's tighter
bounds, when applied) and enumerates at most optim.ipopt.MAX_CASES cases, while check screens
every case in the declared box, so it never claims an infeasibility it has not shown. No solver
is imported here.

Case bounds are on μ = (f / f_ref)², f_ref the formulation's reference frequency (Hz).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from mountopt.model.modal import Modes
from mountopt.optim.constraints import Band, Constraint, Separation, Window
from mountopt.optim.design import DesignProblem, body_modes


@dataclass
class Case:
    """Bounds of one side-enumeration case."""

    description: str
    mu_bounds: dict[int, tuple[float, float]] = field(default_factory=dict)
    g_bounds: dict[str, tuple[float, float]] = field(default_factory=dict)


def separation_block(c: Separation) -> str:
    """The name of a separation's constraint block (the key of its side in Case.g_bounds)."""
    return f"separation {c.label}-{c.other}"


def side_cases(dp: DesignProblem, constraints: list[Constraint], modes: Modes,
               tracked: dict[str, int], f_ref: float) -> list[Case]:
    """Every side choice of the bands and separations, with the windows' bounds in each.

    modes, tracked: the start design's modes and its DOF label → mode index (design.identify);
    a band's sides count the body's modes in the order of their start frequencies. A window on
    a label the start does not identify bounds no mode here (the IPOPT build rejects it).
    """
    windows: dict[int, tuple[float, float]] = {}
    for c in constraints:
        if isinstance(c, Window) and c.label in tracked:
            lo, hi = windows.get(tracked[c.label], (0.0, np.inf))
            windows[tracked[c.label]] = (max(lo, (c.lo_hz / f_ref) ** 2),
                                         min(hi, (c.hi_hz / f_ref) ** 2))
    pairs = sorted(body_modes(modes, dp.body), key=lambda j: modes.eigenvalues[j])
    band_choices = [[(m, (b.lo_hz / f_ref) ** 2, (b.hi_hz / f_ref) ** 2)
                     for m in range(len(pairs) + 1)]
                    for b in constraints if isinstance(b, Band)] or [[None]]
    separations = [c for c in constraints if isinstance(c, Separation)]
    sep_choices = [[(c, side) for side in (+1, -1)] for c in separations]
    out = []
    for combo in itertools.product(*band_choices, *sep_choices):
        case = Case("", dict(windows), {})
        words = []
        for item in combo:
            if item is None:
                continue
            if isinstance(item[0], Separation):
                c, side = item
                d = c.delta_hz / f_ref
                case.g_bounds[separation_block(c)] = (d, np.inf) if side > 0 else (-np.inf, -d)
                words.append(f"{c.label} {'above' if side > 0 else 'below'} {c.other}")
            else:
                m, lo2, hi2 = item
                for rank, j in enumerate(pairs):
                    lo, hi = case.mu_bounds.get(j, (0.0, np.inf))
                    case.mu_bounds[j] = (lo, min(hi, lo2)) if rank < m else (max(lo, hi2), hi)
                words.append(f"{m} {dp.body} modes below the band")
        if any(lo > hi for lo, hi in case.mu_bounds.values()):
            continue  # a window and a band side that cannot both hold
        case.description = ", ".join(words) or "single case"
        out.append(case)
    return out


def weyl_screen(dp: DesignProblem, case: Case, f_ref: float, lo: np.ndarray, hi: np.ndarray,
                cache: dict | None = None) -> str | None:
    """Why a case cannot be feasible in the rate box [lo, hi] (N/m), None if it may be.

    K = Σ kᵢ bᵢbᵢᵀ grows in every rate, so with the geometry fixed the sorted eigenvalues
    obey λⱼ(K(k_lo)) ≤ λⱼ(K(k)) ≤ λⱼ(K(k_hi)) (Weyl's monotonicity). A case asking r
    distinct pairs to lie above t needs r eigenvalues of K(k_hi) above t; one asking r pairs
    below t needs r eigenvalues of K(k_lo) below t. A rigorous, cheap necessary test.
    cache: a dict kept across calls, holding the two eigenvalue sets of each box.
    """
    if dp.geometry or not case.mu_bounds:
        return None
    import scipy.linalg

    cache = {} if cache is None else cache
    key = (lo.tobytes(), hi.tobytes(), f_ref)
    if key not in cache:
        mass = dp.system.mass_matrix()
        w_ref2 = (2 * np.pi * f_ref) ** 2
        cache[key] = tuple(scipy.linalg.eigvalsh(dp.stiffness(k), mass) / w_ref2
                           for k in (lo, hi))
    lam_lo, lam_hi = cache[key]
    need_above = sorted((b[0] for b in case.mu_bounds.values() if b[0] > 0), reverse=True)
    need_below = sorted(b[1] for b in case.mu_bounds.values() if np.isfinite(b[1]))
    for i, t in enumerate(need_above):
        if lam_hi[-1 - i] < t:
            return (f"at the stiffest rates only {int(np.sum(lam_hi >= t))} modes reach "
                    f"{f_ref * np.sqrt(t):.2f} Hz; the case needs {i + 1}")
    for i, t in enumerate(need_below):
        if lam_lo[i] > t:
            return (f"at the softest rates only {int(np.sum(lam_lo <= t))} modes lie below "
                    f"{f_ref * np.sqrt(t):.2f} Hz; the case needs {i + 1}")
    return None


def screen_declared_box(dp: DesignProblem, constraints: list[Constraint]) -> dict:
    """The screen solve runs first, at the declared rate box: every side case and why the
    eigenvalue bounds rule it out (None: they do not). `infeasible` when every case is ruled
    out: no design in the box meets the declared constraints (a proof, as in solve)."""
    from mountopt.optim.design import identify, start_modes

    if dp.geometry:
        return {"applies": False, "infeasible": False, "cases": [],
                "reason": "mount positions or angles are design variables: the eigenvalues "
                          "are not monotone in them"}
    system, modes = start_modes(dp)
    f_ref = dp.f_exc or 1.0  # the unit of the case bounds: the verdict does not depend on it
    cases = side_cases(dp, constraints, modes, identify(system, modes, dp.body), f_ref)
    cache: dict = {}
    rows = [{"case": c.description, "reason": weyl_screen(dp, c, f_ref, dp.lower, dp.upper, cache)}
            for c in cases]
    return {"applies": True, "infeasible": bool(rows) and all(r["reason"] for r in rows),
            "cases": rows, "reason": None}
