"""Snubbers: a piecewise-linear static force-deflection curve per element axis.

`elements.<e>.snubbers.<axis>: {travel_mm: [lo, hi], rate_n_per_mm: k_n}` adds, to the
element's linear static rate k_s on that local axis, the snubber's rate once the deflection x
leaves its free travel:

    f(x) = k_s·x + k_n·e(x),   e(x) = max(x − hi, 0) + min(x − lo, 0)   (lo < 0 < hi).

A load case is then the minimum of the convex, C¹ potential

    Π(u) = ½uᵀK_s u − Fᵀu + Σ ½k_n·e(d·u)²,

d the axis's deflection row: Newton steps (Hessian K_s + Σ k_n·[e ≠ 0]·d dᵀ) with Armijo
backtracking on Π from the linear solution, stopped when ‖∇Π‖ ≤ GRADIENT_RTOL·‖F‖ (a clear
error when it is not reached). The harmonic response is unchanged: it is linear about the
unloaded state (small amplitudes, the snubbers not touching).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.system import LOCAL_AXES, element_deflection_map

GRADIENT_RTOL = 1e-10
MAX_NEWTON = 100
MAX_BACKTRACK = 60


@dataclass(frozen=True)
class Snubber:
    element: str
    axis: int
    lo: float  # m
    hi: float  # m
    rate: float  # N/m
    row: np.ndarray  # (n,) local deflection on the axis from q


class SnubberError(ValueError):
    """The static equilibrium with snubbers was not found."""


def refuse_snubbers(problem, by: str) -> None:
    """ProblemError (exit 2, HTTP 4xx) when the problem has snubbers and the caller's model
    (`by`) has linear load cases."""
    names = [n for n, e in problem.spec.elements.items() if e.snubbers is not None]
    if names:
        raise problem.error(f"elements.{names[0]}.snubbers", "(snubber curves)",
                            f"snubber curves are not yet supported by {by}, whose load cases "
                            "are linear; elements with snubbers: " + ", ".join(names)
                            + " (`respond` solves their load cases non-linearly)")


def snubbers(problem) -> list[Snubber]:
    """Every declared snubber, SI."""
    out = []
    for e in problem.system.elements:
        spec = problem.spec.elements[e.name].snubbers
        if spec is None:
            continue
        d = element_deflection_map(problem.system, e)
        for j, axis in enumerate(LOCAL_AXES):
            s = getattr(spec, axis)
            if s is not None:
                out.append(Snubber(e.name, j, units.mm(s.travel_mm[0]), units.mm(s.travel_mm[1]),
                                   units.rate(s.rate_n_per_mm), np.asarray(d[j])))
    return out


def excess(s: Snubber, x):
    """e(x): how far the deflection x is past the free travel (signed, m)."""
    return np.maximum(x - s.hi, 0.0) + np.minimum(x - s.lo, 0.0)


def snubber_forces(items: list[Snubber], u) -> dict[str, np.ndarray]:
    """Element → (3,) the snubbers' forces (N, local axes) at displacement u."""
    out: dict[str, np.ndarray] = {}
    for s in items:
        f = out.setdefault(s.element, np.zeros(3))
        f[s.axis] += s.rate * float(excess(s, s.row @ u))
    return out


def solve_with_snubbers(K: np.ndarray, F: np.ndarray, items: list[Snubber], u0: np.ndarray
                        ) -> tuple[np.ndarray, int]:
    """(u, Newton steps) minimising Π from u0; SnubberError if not converged."""
    u = np.asarray(u0, dtype=float).copy()
    scale = max(np.linalg.norm(F), 1e-300)
    rows = np.array([s.row for s in items])
    rates = np.array([s.rate for s in items])
    lo, hi = np.array([s.lo for s in items]), np.array([s.hi for s in items])

    def parts(u):
        x = rows @ u
        e = np.maximum(x - hi, 0.0) + np.minimum(x - lo, 0.0)
        energy = 0.5 * u @ K @ u - F @ u + 0.5 * np.sum(rates * e * e)
        return energy, K @ u - F + rows.T @ (rates * e), e

    energy, grad, e = parts(u)
    for step in range(MAX_NEWTON + 1):
        if np.linalg.norm(grad) <= GRADIENT_RTOL * scale:
            return u, step
        active = (e != 0.0).astype(float)
        H = K + (rows.T * (rates * active)) @ rows
        p = np.linalg.solve(H, -grad)
        slope, alpha = float(grad @ p), 1.0
        for _ in range(MAX_BACKTRACK):
            trial = parts(u + alpha * p)
            if trial[0] <= energy + 1e-4 * alpha * slope:
                break
            alpha *= 0.5
        u = u + alpha * p
        energy, grad, e = trial
    raise SnubberError(f"no static equilibrium in {MAX_NEWTON} Newton steps (gradient "
                       f"{np.linalg.norm(grad):.3g} N, {GRADIENT_RTOL:g} × ‖F‖ = "
                       f"{GRADIENT_RTOL * scale:.3g} N needed)")
