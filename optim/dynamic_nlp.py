"""Frequency-dependent rates in the IPOPT formulation (optim.ipopt): CasADi expressions of
Re K*(f)/k at a mode's own (variable) frequency, and the numeric K*(f)/k at a known one.

Why the per-mode form. With dynamic rates each mode sees the stiffness at its own frequency,
K(f_j), so the square form Φᵀ K Φ = diag(μ), Φᵀ M Φ = I (one K for every pair) does not hold
for the self-consistent modes, which are not even M-orthogonal to one another
(model.dynamic_modes). The exact statement is per mode:

    K(f_j) φ_j = (2π f_j)² M φ_j,   φ_jᵀ M φ_j = 1,   f_j = f_ref·√μ_j,

with K(f) = Σ_e (AᵀL)ᵀ diag(k_e ∘ s_e(f)) (AᵀL), s_e the law's Re K*(f)/k. Each pair is then
a root of det(K(f) − (2πf)²M) = 0, the model.dynamic_modes definition, and IPOPT's KKT
system carries the implicit derivative df/dk = φᵀK_kφ / (8π²f − φᵀK_fφ) exactly (no fixed
point iteration inside the NLP, no finite differences). A table's scale is piecewise linear
in f: written as s₀ + Σ slope_i·(clip(f, f_i, f_{i+1}) − f_i), exact everywhere and
differentiable between rows (at a row IPOPT sees one of the two slopes). The closed-form
laws (model.mount_models) are written as the real parts of their formulas.

Responses are at known excitation frequencies: there K*(f_exc) is a constant complex factor
per element axis, so the harmonic block only swaps its constant rate scales.
"""

from __future__ import annotations

import math

import numpy as np
from mountopt.model.mount_models import FractionalZener, Hydromount, TableLaw


def real_factor_expr(law, f):
    """Re K*(f)/k of a law at a CasADi frequency f (Hz)."""
    import casadi as ca

    if isinstance(law, TableLaw):
        fs, ss = law.f_hz, law.scale
        out = ss[0]
        for a, b, sa, sb in zip(fs[:-1], fs[1:], ss[:-1], ss[1:], strict=True):
            if b > a:
                out = out + (sb - sa) / (b - a) * (ca.fmin(ca.fmax(f, a), b) - a)
        return out
    if isinstance(law, FractionalZener):
        # x = (iΩ)^α = Ω^α (cos απ/2 + i sin απ/2); Re (s₀ + s∞x)/(1 + x)
        om_a = (f / law.f_relax_hz) ** law.alpha
        a = om_a * math.cos(law.alpha * math.pi / 2)
        b = om_a * math.sin(law.alpha * math.pi / 2)
        s0, s1 = law.static_scale, law.high_scale
        return ((s0 + s1 * a) * (1 + a) + s1 * b * b) / ((1 + a) ** 2 + b * b)
    if isinstance(law, Hydromount):
        if law.decoupler_hz is not None:
            return law.rubber_scale + law.fluid_scale * (
                1 - law.compliance_ratio * _two_paths_real(law, f))
        om = f / law.track_hz
        re = 1 - om**2
        track = law.compliance_ratio * re / (re**2 + (2 * law.track_damping_ratio * om) ** 2)
        return law.rubber_scale + law.fluid_scale * (1 - track)
    raise TypeError(f"no CasADi form of the rate law {type(law).__name__}")


def _two_paths_real(law, f):
    """Re g of model.mount_models.Hydromount._paths in real arithmetic (CasADi has no complex
    type): g = N/D, N = u_t + u_d, D = N + f·u_t·u_d, u = (−f/f_x + 2iζ_x)/f_x."""
    def path(f_x, zeta):
        return -f / f_x**2, 2 * zeta / f_x

    (ar, ai), (br, bi) = path(law.track_hz, law.track_damping_ratio), \
        path(law.decoupler_hz, law.decoupler_damping_ratio)
    nr, ni = ar + br, ai + bi
    dr, di = nr + f * (ar * br - ai * bi), ni + f * (ar * bi + ai * br)
    return (nr * dr + ni * di) / (dr**2 + di**2)


def element_real_factor(element, f):
    """(3,) CasADi Re K*(f)/k of one element: its law's on the law's axes, 1 elsewhere."""
    import casadi as ca

    if element.dynamic is None:
        return ca.DM.ones(3)
    s = real_factor_expr(element.dynamic.law, f)
    return ca.vertcat(*[s if on else 1.0 for on in element.dynamic.axes])


def element_complex_factor(element, f_hz: float) -> np.ndarray:
    """(3,) complex K*(f)/k of one element at a known frequency (1 + iη for a constant one)."""
    if element.dynamic is None:
        return np.full(3, 1 + 1j * element.loss_factor)
    return np.asarray(element.dynamic.complex_factor(f_hz, element.loss_factor), dtype=complex)
