"""Frequency-dependent element rates: K*(f) per element and local axis.

An element's `dynamic: {table: [[f_hz, scale, loss_factor], ...], axes: [u, v, w]}` makes its
complex rate on those axes

    K*(f) = k × scale(f) × (1 + i·η(f)),

k the element's `rates_n_per_mm` (the rates at scale 1, which design variables move), scale and
η linear in f between the table rows and held constant beyond its ends. The table's η replaces
the element's loss factor on those axes; the other axes keep k(1 + iη_e). In place of the
table, `fractional: {...}` or `hydromount: {...}` give K*(f)/k in closed form
(model.mount_models).

What uses it:
- the harmonic response (model.response, model.batch_response): K*(f) at each excitation
  frequency, so the matrix (K + iH)(ω) of the direct solve varies with ω;
- the modes (model.dynamic_modes): K(f) = Re K*(f) = k·scale(f) at the mode's own frequency;
- the static load cases (model.loads): the rates at 0 Hz, k·scale(0) (the first row's scale),
  unless the element states its own `static_ratio`, which then wins (with a warning when it
  differs from the table's 0 Hz scale).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from mountopt.model.mount_models import FractionalZener, Hydromount, TableLaw

AXIS_INDEX = {"u": 0, "v": 1, "w": 2}
SCALE_CONFLICT_RTOL = 1e-9  # static_ratio and the table's 0 Hz scale differ: warn


@dataclass(frozen=True)
class DynamicRates:
    """A rate law K*(f)/k (a table or a closed-form model, model.mount_models) on a subset
    of the element's local axes."""

    law: Any  # TableLaw | FractionalZener | Hydromount: factor(f_hz) → complex K*(f)/k
    axes: tuple[bool, bool, bool] = (True, True, True)

    @classmethod
    def from_spec(cls, spec) -> DynamicRates:
        """From a validated `model.schema.DynamicSpec`."""
        on = tuple(a in spec.axes for a in AXIS_INDEX)
        if spec.table is not None:
            rows = np.asarray(spec.table, dtype=float).reshape(-1, 3)
            law = TableLaw(tuple(rows[:, 0]), tuple(rows[:, 1]), tuple(rows[:, 2]))
        elif spec.fractional is not None:
            m = spec.fractional
            law = FractionalZener(m.static_scale, m.high_scale, m.f_relax_hz, m.alpha)
        else:
            m = spec.hydromount
            law = Hydromount(m.rubber_scale, m.rubber_loss_factor, m.fluid_scale,
                             m.compliance_ratio, m.track_hz, m.track_damping_ratio,
                             m.decoupler_hz, m.decoupler_damping_ratio)
        return cls(law, on)

    @property
    def mask(self) -> np.ndarray:
        return np.array(self.axes, dtype=bool)

    @property
    def static_scale(self) -> float:
        """Re K*(0)/k: a table's first-row scale (held below the table), a model's s₀."""
        return float(np.real(self.law.factor(0.0)))

    @property
    def has_loss(self) -> bool:
        """Whether the law has any loss (η > 0 somewhere): a table's rows, a model always."""
        return not isinstance(self.law, TableLaw) or any(self.law.loss_factor)

    def real_factor(self, f_hz: float) -> np.ndarray:
        """(3,) factor on k of Re K*(f) on the law's axes, 1 elsewhere."""
        return np.where(self.mask, np.real(self.law.factor(f_hz)), 1.0)

    def real_slope(self, f_hz: float) -> np.ndarray:
        """(3,) d(real_factor)/df (1/Hz): the law's slope on its axes, 0 elsewhere."""
        return np.where(self.mask, self.law.real_slope(f_hz), 0.0)

    def complex_factor(self, f_hz, base_loss: float) -> np.ndarray:
        """(..., 3) factor on k of K*(f) at each f: the law's on its axes, 1 + i·base_loss
        (the element's own loss factor) elsewhere."""
        law = self.law.factor(np.asarray(f_hz, dtype=float))
        return np.where(self.mask, law[..., None], 1 + 1j * base_loss)


def refuse_dynamic(problem, by: str) -> None:
    """ProblemError (exit 2, HTTP 4xx) when the problem has dynamic tables and the caller's
    model (`by`) assumes constant rates: refused rather than computed on the wrong model."""
    dyn = [e.name for e in dynamic_elements(problem.system)]
    if dyn:
        raise problem.error(f"elements.{dyn[0]}.dynamic", "(a dynamic table)",
                            f"dynamic (frequency-dependent) rates are not yet supported by {by}"
                            ", whose model assumes constant rates; elements with tables: "
                            + ", ".join(dyn) + " (`modes` and `respond` use them)")


def has_dynamic(system) -> bool:
    return any(e.dynamic is not None for e in system.elements)


def dynamic_elements(system) -> list:
    return [e for e in system.elements if e.dynamic is not None]


def complex_rates(element, omega, rates=None) -> np.ndarray:
    """(..., 3) K*(ω) of one element (N/m) at ω (rad/s, scalar or array); `rates` (3,) N/m
    overrides the declared rates. A constant element gives k(1 + iη) at every ω."""
    k = np.asarray(element.rates if rates is None else rates, dtype=float)
    if element.dynamic is None:
        return np.broadcast_to(k * (1 + 1j * element.loss_factor),
                               np.shape(omega) + (3,))
    f = np.asarray(omega, dtype=float) / (2 * np.pi)
    return k * element.dynamic.complex_factor(f, element.loss_factor)


def real_rates_at(system, f_hz: float, rates=None) -> dict[str, np.ndarray]:
    """Element → Re K*(f) (3,) N/m: k·scale(f) on tabulated axes, k elsewhere."""
    rates = rates or {}
    out = {}
    for e in system.elements:
        k = np.asarray(rates.get(e.name, e.rates), dtype=float)
        out[e.name] = k if e.dynamic is None else k * e.dynamic.real_factor(f_hz)
    return out


def static_scale(element, static_ratio: float | None, default: float) -> np.ndarray:
    """(3,) static / nominal rate ratio per axis: an explicit element `static_ratio` wins;
    else, on a table's axes, the table's 0 Hz scale; else `default` (the file-wide ratio)."""
    if static_ratio is not None:
        return np.full(3, float(static_ratio))
    if element.dynamic is None:
        return np.full(3, float(default))
    return np.where(element.dynamic.mask, element.dynamic.static_scale, float(default))


def static_conflicts(problem) -> list[str]:
    """Warnings: an element states a `static_ratio` that differs from its table at 0 Hz (the
    static_ratio is used for the load cases)."""
    out = []
    for e in problem.system.elements:
        spec = problem.spec.elements[e.name]
        if e.dynamic is None or spec.static_ratio is None:
            continue
        s0 = e.dynamic.static_scale
        if abs(spec.static_ratio - s0) > SCALE_CONFLICT_RTOL * max(abs(s0), 1.0):
            out.append(f"elements.{e.name}.static_ratio: {spec.static_ratio:g}: differs "
                       f"from its dynamic rates' scale at 0 Hz ({s0:g}); the load cases use "
                       "static_ratio (an element's static_ratio wins over its table)")
    return out
