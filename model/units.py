"""The one place where problem-file engineering units become SI (and back, for output).

Problem files use mm, N/mm, N·s/mm, kg, kg·m², degrees, rpm, Hz, g. Everything inside
`model/` and `optim/` is SI: m, N/m, N·s/m, kg, kg·m², rad, rad/s, m/s², J. No other module
multiplies or divides by a unit factor; it calls one of these.

Factors: MM (m per mm), MM_PER_M (mm per m), N_PER_MM (N/m per N/mm), NS_PER_MM (N·s/m per
N·s/mm), DEG (rad per degree), MRAD_PER_RAD (mrad per rad), G (m/s² per g), INCH (m per in).

In (engineering → SI): mm, rate, damping, rad, g_force (kg × g → N), work_j (N·mm),
rpm_to_rad_s, rpm_to_hz.
Out (SI → engineering, for reports): to_mm, to_n_per_mm, to_deg, to_mrad, to_mm_s2, to_n_mm,
hz_to_rpm, frf_to_file (a transfer FRF per N: m → mm in the numerator, FRF_UNITS).
"""

import math

MM = 1e-3  # m per mm
MM_PER_M = 1e3  # mm per m (x * MM_PER_M is correctly rounded, x / MM can be 1 ulp off)
N_PER_MM = 1e3  # N/m per N/mm
NS_PER_MM = 1e3  # N·s/m per N·s/mm
DEG = math.pi / 180.0  # rad per degree
MRAD_PER_RAD = 1e3  # mrad per rad
G = 9.80665  # m/s² per g (standard gravity)
INCH = 0.0254  # m per inch
# a measured transfer FRF's unit in a measurement file: response (mm-based) per N of force
FRF_UNITS = {"accelerance": "(mm/s²)/N", "mobility": "(mm/s)/N", "receptance": "mm/N"}


def rpm_to_hz(rpm: float, order: float = 1.0) -> float:
    """Excitation frequency of an engine order: order × rpm / 60."""
    return order * rpm / 60.0


def rpm_to_rad_s(rpm, order: float = 1.0):
    """Angular frequency (rad/s) of an engine order: 2π × order × rpm / 60."""
    return 2.0 * math.pi * order * rpm / 60.0


def hz_to_rad_s(hz):
    """Angular frequency (rad/s) of a frequency in Hz: 2π × hz."""
    return 2.0 * math.pi * hz


def hz_to_rpm(hz, order: float = 1.0):
    """Crank speed (rpm) at which engine order `order` excites frequency `hz`: 60 × hz / order."""
    return 60.0 * hz / order


def mm(value):
    """Length in mm → m."""
    return value * MM


def rate(value_n_per_mm):
    """Stiffness in N/mm → N/m."""
    return value_n_per_mm * N_PER_MM


def damping(value_n_s_per_mm):
    """Viscous damping in N·s/mm → N·s/m."""
    return value_n_s_per_mm * NS_PER_MM


def rad(value_deg):
    """Angle in degrees → rad (the same bits as math.radians / np.radians)."""
    return value_deg * DEG


def g_force(mass_kg, accel_g):
    """Inertial force (N) of mass_kg at accel_g (in g): mass × G × accel (in this order)."""
    return mass_kg * G * accel_g


def work_j(value_n_mm):
    """Work or compliance fᵀK⁻¹f in N·mm → J (N·m)."""
    return value_n_mm * MM


def to_n_per_mm(value_n_per_m):
    """Stiffness in N/m → N/mm."""
    return value_n_per_m / N_PER_MM


def to_mm(value_m):
    """Length in m → mm."""
    return value_m * MM_PER_M


def to_mm_s2(value_m_s2):
    """Acceleration in m/s² → mm/s² (÷ MM: the bits every reported DSR value has had)."""
    return value_m_s2 / MM


def to_deg(value_rad):
    """Angle in rad → degrees (× 180/π: the same bits as math.degrees / np.degrees)."""
    return value_rad * (180.0 / math.pi)


def to_mrad(value_rad):
    """Angle in rad → mrad."""
    return value_rad * MRAD_PER_RAD


def to_n_mm(value_j):
    """Work or compliance in J (N·m) → N·mm."""
    return value_j * MM_PER_M


def frf_to_file(value_si):
    """A transfer FRF in (m/s²)/N, (m/s)/N or m/N → (mm/s²)/N, (mm/s)/N or mm/N."""
    return value_si * MM_PER_M
