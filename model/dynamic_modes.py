"""Self-consistent modes of a model with frequency-dependent rates (model.dynamic_rates).

With dynamic tables the stiffness depends on the frequency it is felt at, K(f) = Σ_e (AᵀL)ᵀ
diag(k_e·scale_e(f)) (AᵀL), and a mode is a root of the nonlinear eigenproblem

    det(K(f) − (2πf)² M) = 0,

not an eigenvalue of the nominal K (scale 1), which is what a tool using the nominal rates for
its modes reports (e.g. Nastran's PBUSHT, whose tables enter only the frequency response).

Per mode, from its nominal frequency and shape: g(f) is the frequency of the eigenpair of
(K(f), M) whose shape is closest (mass-weighted MAC) to the mode's current shape; the mode's
frequency solves g(f) = f, found by secant steps on g(f) − f (a fixed-point step when a secant
step is not defined). g(f*) = f* means (2πf*)² is an eigenvalue of K(f*): a root of the
determinant above. The shape and KEF reported are those of that eigenpair of K(f*).

The shapes of different modes are each of their own K(f_r): they are mass-normalised but not
M-orthogonal to one another (model.response solves Φη = X for participation).

Constant-rate models are not touched: `system_modes` returns `model.modal.solve_modes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model.dynamic_rates import has_dynamic, real_rates_at
from mountopt.model.modal import Modes, solve_modes
from mountopt.model.system import System, assemble, stiffness_matrix

FREQ_RTOL = 1e-10  # |g(f) − f| ≤ FREQ_RTOL·f: converged
MAX_ITERATIONS = 60
SAME_MODE_MAC = 0.99  # two modes whose solutions share a shape this closely: one mode twice


class ModeIterationError(ValueError):
    """A self-consistent mode was not found (no convergence, or two modes met)."""


@dataclass(frozen=True)
class SelfConsistentModes:
    """The modes at their own frequencies (sorted), with the nominal frequency of each."""

    modes: Modes
    nominal: Modes
    nominal_frequencies_hz: np.ndarray  # per self-consistent mode, the nominal one it came from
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
    found = [_solve_one(system, mass, nominal, j, rates) for j in range(len(nominal))]
    _check_distinct(nominal, found, mass)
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
    f_nom = nominal.frequencies_hz[order].copy()
    f_nom.flags.writeable = False
    return SelfConsistentModes(modes, nominal, f_nom, tuple(found[j][2] for j in order))


def _track(system, mass, f, shape, rates):
    """g(f): the eigenpair of (K(f), M) closest in shape to `shape` → (frequency, modes, r)."""
    modes = solve_modes(system, stiffness_at(system, max(f, 0.0), rates))
    r = int(np.argmax(np.abs(modes.shapes.T @ (mass @ shape))))
    return float(modes.frequencies_hz[r]), modes, r


def _solve_one(system, mass, nominal: Modes, j: int, rates):
    """(f*, (modes at K(f*), column), iterations) of nominal mode j."""
    f0 = float(nominal.frequencies_hz[j])
    if f0 == 0.0:  # a free body's rigid mode: no spring acts, any K(f) leaves it at 0 Hz
        return 0.0, (nominal, j), 0
    shape = nominal.shapes[:, j]
    f_prev, h_prev = None, None
    f = f0
    for it in range(1, MAX_ITERATIONS + 1):
        g, modes, r = _track(system, mass, f, shape, rates)
        h = g - f
        if abs(h) <= FREQ_RTOL * max(abs(f), 1e-300):
            return g, (modes, r), it
        shape = modes.shapes[:, r]
        step_ok = h_prev is not None and h != h_prev
        f_next = f - h * (f - f_prev) / (h - h_prev) if step_ok else g
        if not np.isfinite(f_next) or f_next <= 0:
            f_next = g  # a secant step out of range: fall back on the fixed-point step
        f_prev, h_prev, f = f, h, f_next
    raise ModeIterationError(
        f"self-consistent mode {j + 1} ({nominal.names[j]}, nominal {f0:.4g} Hz) did not "
        f"converge in {MAX_ITERATIONS} iterations of det(K(f) − (2πf)²M) = 0 (last f = "
        f"{f:.6g} Hz, residual {h:.3g} Hz); check the dynamic tables of the elements (a "
        "scale rising faster than f² has no solution near the nominal mode)")


def _check_distinct(nominal: Modes, found, mass) -> None:
    shapes = [m.shapes[:, r] for _, (m, r), _ in found]
    for a in range(len(shapes)):
        for b in range(a):
            if found[a][0] == 0.0 or found[b][0] == 0.0:
                continue
            mac = abs(shapes[a] @ mass @ shapes[b]) ** 2 / (
                (shapes[a] @ mass @ shapes[a]) * (shapes[b] @ mass @ shapes[b]))
            if mac > SAME_MODE_MAC and abs(found[a][0] - found[b][0]) <= \
                    1e-6 * max(found[a][0], found[b][0]):
                raise ModeIterationError(
                    f"self-consistent modes {b + 1} ({nominal.names[b]}) and {a + 1} "
                    f"({nominal.names[a]}) converged to the same mode at {found[a][0]:.6g} "
                    "Hz; the dynamic tables move them through each other")
