"""The one place where problem-file engineering units become SI (and back, for output).

Problem files use mm, N/mm, N·s/mm, kg, kg·m², degrees, rpm, Hz, g. Everything inside
`model/` and `optim/` is SI: m, N/m, N·s/m, kg, kg·m², rad, rad/s, m/s².
"""

import math

MM = 1e-3  # m per mm
N_PER_MM = 1e3  # N/m per N/mm
NS_PER_MM = 1e3  # N·s/m per N·s/mm
DEG = math.pi / 180.0  # rad per degree
G = 9.80665  # m/s² per g (standard gravity)


def rpm_to_hz(rpm: float, order: float = 1.0) -> float:
    """Excitation frequency of an engine order: order × rpm / 60."""
    return order * rpm / 60.0


def mm(value):
    return value * MM


def rate(value_n_per_mm):
    return value_n_per_mm * N_PER_MM


def to_n_per_mm(value_n_per_m):
    return value_n_per_m / N_PER_MM


def to_mm(value_m):
    return value_m / MM


def to_mm_s2(value_m_s2):
    return value_m_s2 / MM
