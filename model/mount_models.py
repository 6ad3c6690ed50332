"""Closed-form mount models: K*(f)/k, a dimensionless factor on an element's rates.

Alternatives to a measured table (model.dynamic_rates); each is written as a factor on the
element's `rates_n_per_mm`, so design variables still move the rates and the model shapes them.

Fractional Zener (fractional standard linear solid; Bagley & Torvik 1983, Pritz 1996):

    K*(f)/k = (s₀ + s∞·(iΩ)^α) / (1 + (iΩ)^α),   Ω = f / f_r,   0 < α ≤ 1,

s₀ the static scale (f → 0), s∞ > s₀ the high-frequency scale, f_r the relaxation frequency.
α = 1 is the standard linear solid (Zener), whose loss factor η = (s∞ − s₀)Ω / (s₀ + s∞Ω²)
peaks at Ω = √(s₀/s∞) with η_max = (s∞ − s₀) / (2√(s₀s∞)) (e.g. Lakes, Viscoelastic
Materials, 2009, §2.6); α < 1 spreads the transition over more decades, as filled rubbers do.

Hydromount with an inertia track (lumped parameters after Flower 1985 / Kim & Singh 1993):
a rubber spring k_r(1 + iη_r) in parallel with a piston of area A_p
on an upper chamber of compliance C₁, joined to a lower chamber C₂ by a track of fluid
inertance I and resistance R. With V the volume through the track,

    C₁p₁ = A_p·x − V,  C₂p₂ = V,  I·V̈ + R·V̇ = p₁ − p₂,  F = k_r(1 + iη_r)·x + A_p·p₁,

which gives K* = k_r(1 + iη_r) + (A_p²/C₁)·[1 − β / (1 − Ω² + 2iζΩ)], with β = C₂/(C₁ + C₂),
Ω = f/f_t, f_t = √((1/C₁ + 1/C₂)/I)/2π the track resonance and ζ = R/(2Iω_t). Normalised by
k: rubber_scale s_r = k_r/k, fluid_scale s_f = (A_p²/C₁)/k. Static: s_r + s_f(1 − β); high
frequency: s_r + s_f; the loss factor peaks near the track resonance (the damping peak a
hydromount is tuned for), and Re K* dips just below it (the notch) when ζ is small.
With a decoupler (Colgate et al. 1995; He & Singh 2005: a free plate, linear while it moves
inside its cage) the fluid has a second path between the chambers, of inertance I_d and
resistance R_d, in parallel with the track. The pressure difference drives both,
V = V_t + V_d = (1/Z_t + 1/Z_d)·(p₁ − p₂) with Z = (iω)²I + iωR, and the track term becomes

    β / (1 − Ω² + 2iζΩ)  →  β·y/(1 + y),   y = 1/z_t + 1/z_d,   z = Z/(1/C₁ + 1/C₂),

z_x = −Ω_x² + 2iζ_xΩ_x with Ω_x = f/f_x, f_d = √((1/C₁ + 1/C₂)/I_d)/2π the decoupler path's
own resonance (above the track's: a light plate) and ζ_d = R_d/(2I_dω_d). Without it
(y = 1/z_t) this is the track alone. Static and high-frequency limits are unchanged; the
open decoupler short-circuits the track at small amplitudes, so the damping peak falls and
the dynamic stiffness stays low up to near f_d — what a decoupler is for.
Amplitude dependence (the decoupler closing on its cage at larger amplitudes, which hands the
flow back to the track; the track's nonlinear resistance) is not modelled: the model is
linear, valid for the small amplitudes of idle shake; at large amplitudes omit the decoupler
(the closed plate) to get the track's damping peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TableLaw:
    """Rows (f Hz ascending, scale, η): linear between rows, constant beyond the ends."""

    f_hz: tuple[float, ...]
    scale: tuple[float, ...]
    loss_factor: tuple[float, ...]

    def factor(self, f_hz) -> np.ndarray:
        f = np.asarray(f_hz, dtype=float)
        s = np.interp(f, self.f_hz, self.scale)
        return s * (1 + 1j * np.interp(f, self.f_hz, self.loss_factor))

    def real_slope(self, f_hz: float) -> float:
        """d Re K*(f)/k / df (1/Hz): the slope of the row segment holding f (0 beyond the
        ends; at a row, the segment above it, as np.interp's right-continuous pieces)."""
        f = float(f_hz)
        fs, ss = self.f_hz, self.scale
        for a, b, sa, sb in zip(fs[:-1], fs[1:], ss[:-1], ss[1:], strict=True):
            if a <= f < b:
                return (sb - sa) / (b - a)
        return 0.0


@dataclass(frozen=True)
class FractionalZener:
    static_scale: float
    high_scale: float
    f_relax_hz: float
    alpha: float

    def factor(self, f_hz) -> np.ndarray:
        x = (1j * np.asarray(f_hz, dtype=float) / self.f_relax_hz) ** self.alpha
        return (self.static_scale + self.high_scale * x) / (1 + x)

    def real_slope(self, f_hz: float) -> float:
        """d Re K*(f)/k / df (1/Hz): dK/dx = (s∞ − s₀)/(1 + x)², dx/df = αx/f."""
        f = float(f_hz)
        if f <= 0.0:
            return 0.0
        x = (1j * f / self.f_relax_hz) ** self.alpha
        return float(np.real((self.high_scale - self.static_scale) / (1 + x) ** 2
                             * self.alpha * x / f))


@dataclass(frozen=True)
class Hydromount:
    rubber_scale: float
    rubber_loss_factor: float
    fluid_scale: float
    compliance_ratio: float  # β = C₂/(C₁ + C₂)
    track_hz: float
    track_damping_ratio: float
    decoupler_hz: float | None = None  # the decoupler path's own resonance (None: none)
    decoupler_damping_ratio: float | None = None

    def factor(self, f_hz) -> np.ndarray:
        f = np.asarray(f_hz, dtype=float)
        if self.decoupler_hz is None:
            om = f / self.track_hz
            track = self.compliance_ratio / (1 - om**2 + 2j * self.track_damping_ratio * om)
        else:
            track = self.compliance_ratio * self._paths(f)[0]
        return (self.rubber_scale * (1 + 1j * self.rubber_loss_factor)
                + self.fluid_scale * (1 - track))

    def _paths(self, f):
        """(g, dg/df) of the two parallel paths, g = (u_t + u_d)/(u_t + u_d + f·u_t·u_d),
        u = (−f/f_x + 2iζ_x)/f_x (each path's impedance over the chambers' stiffness is f·u):
        finite at f = 0, where g = 1."""
        ut, dut = _path(f, self.track_hz, self.track_damping_ratio)
        ud, dud = _path(f, self.decoupler_hz, self.decoupler_damping_ratio)
        num, dnum = ut + ud, dut + dud
        den = num + f * ut * ud
        dden = dnum + ut * ud + f * (dut * ud + ut * dud)
        return num / den, (dnum * den - num * dden) / den**2

    def real_slope(self, f_hz: float) -> float:
        """d Re K*(f)/k / df (1/Hz): −s_f·β·dg/df. Track alone: g = 1/D, dg/dΩ = −D'/D²,
        D = 1 − Ω² + 2iζΩ, D' = −2Ω + 2iζ."""
        if self.decoupler_hz is not None:
            return float(np.real(-self.fluid_scale * self.compliance_ratio
                                 * self._paths(float(f_hz))[1]))
        om = float(f_hz) / self.track_hz
        den = 1 - om**2 + 2j * self.track_damping_ratio * om
        d_track = -self.compliance_ratio * (-2 * om + 2j * self.track_damping_ratio) / den**2
        return float(np.real(-self.fluid_scale * d_track / self.track_hz))


def _path(f, f_x: float, zeta: float):
    """(u, du/df) of one fluid path: u = (−f/f_x + 2iζ)/f_x."""
    return (-f / f_x + 2j * zeta) / f_x, -1.0 / f_x**2
