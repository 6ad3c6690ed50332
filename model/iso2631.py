"""ISO 2631-1:1997 frequency weighting of whole-body vibration, for the seat-rail response.

The weightings are the standard's analogue filters (Annex A, the mathematical definition of
the frequency weightings; their magnitudes are the standard's tabulated weighting factors): a
band limit (high pass at f1 = 0.4 Hz, low pass at f2 = 100 Hz, both second order
Butterworth, Q = 1/√2), an acceleration-velocity transition

    H_t(s) = (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²)

and, for W_k only, an upward step

    H_s(s) = (1 + s/(Q5 ω5) + s²/ω5²) / (1 + s/(Q6 ω6) + s²/ω6²) · (ω5/ω6)²,

with ω = 2πf and s = jω. W_k (vertical, z, seated): f3 = f4 = 12.5 Hz, Q4 = 0.63, f5 = 2.37 Hz,
Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91. W_d (horizontal, x and y): f3 = f4 = 2.0 Hz, Q4 = 0.63, no
upward step. The weighted acceleration is an r.m.s. value (clause 6.4): a harmonic of
amplitude A contributes A/√2, and harmonics at different frequencies add in power.

Comfort (Annex C, comfort reactions in public transport): the likely reactions to an overall
weighted r.m.s. acceleration a_w; the standard's ranges overlap, so a value can fall in two.
"""

from __future__ import annotations

import math

import numpy as np
from mountopt.model import units

BAND_LIMIT_HZ = (0.4, 100.0)  # f1, f2
WEIGHTINGS = {
    # name: (f3, f4, Q4, f5, Q5, f6, Q6), Hz (f5..Q6 None: no upward step)
    "W_k": (12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "W_d": (2.0, 2.0, 0.63, None, None, None, None),
}
AXIS_WEIGHTING = {"z": "W_k", "x": "W_d", "y": "W_d"}  # seated, vertical and horizontal
COMFORT = (  # (lowest, highest m/s², reaction), Annex C
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, math.inf, "extremely uncomfortable"),
)


def weighting(frequency_hz, name: str) -> np.ndarray:
    """|W(f)| of weighting `name` ('W_k' or 'W_d') at each frequency (Hz, > 0)."""
    f3, f4, q4, f5, q5, f6, q6 = WEIGHTINGS[name]
    s = 1j * units.hz_to_rad_s(np.asarray(frequency_hz, dtype=float))
    w1, w2 = (units.hz_to_rad_s(f) for f in BAND_LIMIT_HZ)
    w3, w4 = units.hz_to_rad_s(f3), units.hz_to_rad_s(f4)
    h = 1 / (1 + math.sqrt(2) * w1 / s + (w1 / s) ** 2)  # high pass
    h = h / (1 + math.sqrt(2) * s / w2 + (s / w2) ** 2)  # low pass
    h = h * (1 + s / w3) / (1 + s / (q4 * w4) + (s / w4) ** 2)  # acceleration-velocity
    if f5 is not None:
        w5, w6 = units.hz_to_rad_s(f5), units.hz_to_rad_s(f6)
        h = h * (1 + s / (q5 * w5) + (s / w5) ** 2) / (1 + s / (q6 * w6) + (s / w6) ** 2) \
            * (w5 / w6) ** 2
    return np.abs(h)


def axis_weighting(direction: str) -> str:
    """The weighting of a seat-rail direction: W_k vertical (z), W_d horizontal (x, y)."""
    return AXIS_WEIGHTING[direction]


def weighted_rms_m_s2(amplitudes_mm_s2, frequencies_hz, name: str) -> np.ndarray:
    """a_w (m/s² r.m.s.) of harmonics with these amplitudes (mm/s², one per order along the
    first axis) at these frequencies (Hz, same shape): √Σ (W(f)·A/√2)²."""
    a = units.mm(np.asarray(amplitudes_mm_s2, dtype=float))  # mm/s² → m/s², as mm → m
    w = weighting(frequencies_hz, name)
    return np.sqrt(np.sum((w * a) ** 2, axis=0) / 2)


def comfort(a_w: float) -> str:
    """The likely reaction(s) to a_w (m/s² r.m.s.), Annex C; two where ranges overlap."""
    found = [label for lo, hi, label in COMFORT if lo <= a_w < hi]
    return " / ".join(found)
