"""Self-consistent modes of a model with frequency-dependent rates (model.dynamic_rates).

With dynamic tables the stiffness depends on the frequency it is felt at, K(f) = Σ_e (AᵀL)ᵀ
diag(k_e·scale_e(f)) (AᵀL), and a mode is a root of the nonlinear eigenproblem

    det(K(f) − (2πf)² M) = 0,

not an eigenvalue of the nominal K (scale 1), which is what a tool using the nominal rates for
its modes reports (e.g. Nastran's PBUSHT, whose tables enter only the frequency response).

Mode r (ascending order) solves h_r(f) = f_r(K(f)) − f = 0, f_r(K) the r-th eigenfrequency of
(K, M): h_r(f*) = 0 means (2πf*)² is an eigenvalue of K(f*), a root of the determinant above.
h_r is continuous (sorted eigenvalues are continuous in K), positive at small f and negative
once f passes the largest f_r the rates reach, so a root exists; the one nearest the nominal
frequency is bracketed by a geometric walk from it and found by Brent's method. Tracking by
index rather than by shape (MAC) keeps the n solutions distinct: with a strongly frequency-
dependent mount (a hydromount's notch and peak) shape tracking let two modes land on one
root. The shape and KEF reported are those of that eigenpair of K(f*); a mode's name comes
from its shape there, so it can differ from the nominal mode's of the same index.

The shapes of different modes are each of their own K(f_r): they are mass-normalised but not
M-orthogonal to one another (model.response solves Φη = X for participation).

Constant-rate models are not touched: `system_modes` returns `model.modal.solve_modes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from mountopt.model.dynamic_rates import has_dynamic, real_rates_at
from mountopt.model.modal import Modes, solve_modes
from mountopt.model.system import System, assemble, stiffness_matrix

FREQ_RTOL = 1e-12  # Brent's relative tolerance on the root f
MAX_ITERATIONS = 100  # Brent iterations; also the steps of the bracket walk
BRACKET_FACTOR = 1.1  # the bracket walk's step from the nominal frequency


class ModeIterationError(ValueError):
    """A self-consistent mode was not found (no convergence, or two modes met)."""


@dataclass(frozen=True)
class SelfConsistentModes:
    """The modes at their own frequencies (sorted), with the nominal frequency of each."""

    modes: Modes
    nominal: Modes
    # per self-consistent mode, the frequency of the nominal mode of the same shape (MAC)
    nominal_frequencies_hz: np.ndarray
    iterations: tuple[int, ...]

    def to_dict(self) -> dict:
        return {"frequency_hz": self.modes.frequencies_hz.tolist(),
                "nominal_frequency_hz": self.nominal_frequencies_hz.tolist(),
                "iterations": list(self.iterations)}


def system_modes(system: System, rates=None) -> Modes:
    """The modes a design is judged on: self-consistent with dynamic tables, else the
    ordinary eigenproblem of the declared (or given) rates."""
    if has_dynamic(system):
        return self_consistent_modes(system, rates).modes
    return solve_modes(system, None if rates is None else stiffness_matrix(system, rates))


def stiffness_at(system: System, f_hz: float, rates=None) -> np.ndarray:
    """K(f) = Re K*(f) (n × n, N/m)."""
    return assemble(system, real_rates_at(system, f_hz, rates))


def self_consistent_modes(system: System, rates=None) -> SelfConsistentModes:
    """Every mode solved on det(K(f) − (2πf)²M) = 0 from its nominal mode (see the module
    docstring). Raises ModeIterationError naming the mode when one does not converge."""
    nominal = solve_modes(system, stiffness_matrix(system, rates))
    mass = system.mass_matrix()
    stiffness = _StiffnessAt(system, rates)
    found = [_solve_one(system, mass, nominal, j, stiffness) for j in range(len(nominal))]
    order = np.argsort([f for f, *_ in found], kind="stable")
    lam = np.array([(2 * np.pi * found[j][0]) ** 2 for j in order])
    cols = [found[j][1] for j in order]
    arrays = [lam,
              np.column_stack([m.shapes[:, r] for m, r in cols]),
              np.column_stack([m.kef[:, r] for m, r in cols]),
              np.column_stack([m.body_energy[:, r] for m, r in cols])]
    for a in arrays:
        a.flags.writeable = False
    modes = Modes(nominal.dof_labels, nominal.body_names, *arrays)
    f_nom = nominal.frequencies_hz[_nominal_partners(modes, nominal, mass)]
    f_nom.flags.writeable = False
    return SelfConsistentModes(modes, nominal, f_nom, tuple(found[j][2] for j in order))


def frequency_gradient(system: System, modes: Modes, rates=None) -> dict[str, np.ndarray]:
    """Element → (n_modes, 3) ∂f_j/∂r_{e,a} (Hz per N/m) of the self-consistent frequencies
    `modes` (of `self_consistent_modes(system, rates).modes`) by implicit differentiation.

    Mode j satisfies g(f, r) = λ_j(K(f, r)) − (2πf)² = 0 with λ_j = φᵀKφ (φ mass-normalised),
    so ∂g/∂r_p = φᵀK_pφ, ∂g/∂f = φᵀK_fφ − 8π²f and

        df/dr_p = φᵀ K_p φ / (8π² f − φᵀ K_f φ),

    K_p = s_p(f)·b_p b_pᵀ (b_p the element axis' deflection row, s_p = Re K*(f)/k) and
    K_f = Σ_p r_p s_p'(f)·b_p b_pᵀ. A constant-rate element has s = 1, s' = 0 (the
    classical ∂λ/∂r_p = (b_pᵀφ)²). Exact where the tables are differentiable (between rows).
    """
    from mountopt.model.system import element_deflection_map

    rates = rates or {}
    f = modes.frequencies_hz
    phi = modes.shapes
    per = {}
    denominator = 8 * math.pi**2 * f
    for e in system.elements:
        b_phi = element_deflection_map(system, e) @ phi  # (3, n_modes)
        r = np.asarray(rates.get(e.name, e.rates), dtype=float)
        if e.dynamic is None:
            s, ds = np.ones((len(f), 3)), np.zeros((len(f), 3))
        else:
            s = np.array([e.dynamic.real_factor(fj) for fj in f])
            ds = np.array([e.dynamic.real_slope(fj) for fj in f])
        per[e.name] = (b_phi.T ** 2, s, ds, r)
        denominator = denominator - np.sum(b_phi.T ** 2 * ds * r, axis=1)
    return {name: s * bb / denominator[:, None] for name, (bb, s, ds, r) in per.items()}


def _nominal_partners(modes: Modes, nominal: Modes, mass) -> np.ndarray:
    """For each self-consistent mode, the nominal mode of the same shape: a one-to-one
    assignment maximising the total mass-weighted MAC (modes that cross keep their partner,
    which pairing by index would swap)."""
    from scipy.optimize import linear_sum_assignment

    mac = (nominal.shapes.T @ mass @ modes.shapes) ** 2  # mass-normalised shapes
    rows, cols = linear_sum_assignment(-mac)
    partner = np.empty(len(cols), dtype=int)
    partner[cols] = rows
    return partner


class _StiffnessAt:
    """K(f) = B diag(r ∘ s(f)) Bᵀ (B the rate basis, s each axis' Re K*(f)/k): the same
    matrix as `stiffness_at`, without assembling element by element at every evaluation
    (the Brent iterations evaluate it some 20 times per mode)."""

    def __init__(self, system: System, rates=None):
        from mountopt.model.system import rate_basis

        rates = rates or {}
        self.basis = rate_basis(system)[0]
        self.r = np.concatenate([np.asarray(rates.get(e.name, e.rates), dtype=float)
                                 for e in system.elements])
        self.laws = [(3 * i, e.dynamic) for i, e in enumerate(system.elements)
                     if e.dynamic is not None]

    def __call__(self, f_hz: float) -> np.ndarray:
        s = np.ones_like(self.r)
        for start, dyn in self.laws:
            s[start:start + 3] = dyn.real_factor(f_hz)
        return (self.basis * (self.r * s)) @ self.basis.T


def _eigenfrequency(system, mass, f, r, stiffness) -> float:
    """f_r(K(f)): the r-th (ascending) eigenfrequency of (K(f), M), Hz."""
    lam = scipy.linalg.eigh(stiffness(max(f, 0.0)), mass, eigvals_only=True)
    return math.sqrt(max(float(lam[r]), 0.0)) / (2 * math.pi)


def _bracket(h, f0: float) -> tuple[float, float] | None:
    """[a, b] around the root of h nearest f0 on a geometric walk (h(a) > 0 > h(b))."""
    h0 = h(f0)
    if h0 == 0.0:
        return f0, f0
    step = BRACKET_FACTOR if h0 > 0 else 1 / BRACKET_FACTOR
    a = f0
    for _ in range(MAX_ITERATIONS):
        b = a * step
        hb = h(b)
        if (hb < 0) if h0 > 0 else (hb > 0):
            return (a, b) if h0 > 0 else (b, a)
        a = b
    return None


def _solve_one(system, mass, nominal: Modes, j: int, stiffness):
    """(f*, (modes at K(f*), column), evaluations) of the j-th mode: the root of
    h(f) = f_j(K(f)) − f nearest the nominal frequency (Brent's method on a bracket)."""
    f0 = float(nominal.frequencies_hz[j])
    if f0 == 0.0:  # a free body's rigid mode: no spring acts, any K(f) leaves it at 0 Hz
        return 0.0, (nominal, j), 0

    def h(f):
        return _eigenfrequency(system, mass, f, j, stiffness) - f

    ends = _bracket(h, f0)
    if ends is None:
        raise ModeIterationError(
            f"self-consistent mode {j + 1} ({nominal.names[j]}, nominal {f0:.4g} Hz): no "
            f"solution of det(K(f) − (2πf)²M) = 0 found within a factor "
            f"{BRACKET_FACTOR ** MAX_ITERATIONS:.3g} of the nominal frequency; check the "
            "elements' dynamic rates (a scale rising as fast as f² or faster has no solution)")
    import scipy.optimize  # lazy: `modes` on a constant-rate file never needs it (start-up)

    a, b = ends
    if a == b:
        root, evaluations = a, 1
    else:
        root, info = scipy.optimize.brentq(h, a, b, xtol=1e-13 * a, rtol=FREQ_RTOL,
                                           maxiter=MAX_ITERATIONS, full_output=True,
                                           disp=False)
        if not info.converged:
            raise ModeIterationError(
                f"self-consistent mode {j + 1} ({nominal.names[j]}, nominal {f0:.4g} Hz) did "
                f"not converge in {MAX_ITERATIONS} iterations of det(K(f) − (2πf)²M) = 0 "
                f"(last f = {root:.6g} Hz in [{a:.6g}, {b:.6g}] Hz)")
        evaluations = info.function_calls
    modes = solve_modes(system, stiffness(root))
    return float(modes.frequencies_hz[j]), (modes, j), evaluations
