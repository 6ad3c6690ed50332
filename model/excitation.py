"""Engine excitation: harmonic forces and moments at the excited body's CG, per engine order.

Phasor convention. A harmonic of order n at crank speed ω = 2π·rpm/60 is the real signal
Re(X·e^{i·n·θ}) with θ = ω·t the crank angle, θ = 0 at top dead centre (TDC) of cylinder 1,
the crank turning right-handedly about +â (the body's unit `crank_axis`).
Every amplitude is an actual amplitude at the given rpm (N, N·m), in global axes, applied at the
CG of `excitation.body` (default engine). There is no reaction body: the block is excited.

Derived from `excitation.engine` (inline 3 or 4 cylinders, four-stroke):

- Reciprocating masses only (rotating masses are assumed balanced by crank counterweights; no
  balance shaft). Piston shaking force of one cylinder, on the block along the cylinder axis ĉ:
  m·r·ω²·(cos θₖ + λ·cos 2θₖ), λ = r/l, θₖ = θ − φₖ (first two terms of the slider-crank
  series; the 4th order, O(λ³), is left out).
- Cylinders are evenly spaced by s along the crank axis â, the bank centred on the CG:
  positions zₖ = (k − (N−1)/2)·s, k = 0..N−1. The shaking forces act along ĉ through those
  points, so the couple is (â × ĉ)·Σ zₖ Fₖ: its axis is perpendicular to both the crank axis
  and the cylinder axis (the rocking plane is the plane of the cylinders).
- Inline 3, crank throws φ = (0°, 240°, 120°) (firing order 1-2-3): primary and secondary forces
  cancel; the primary rocking couple has magnitude √3·m·r·ω²·s, the secondary √3·m·r·ω²·λ·s.
- Inline 4, flat crank φ = (0°, 180°, 180°, 0°): primary force and both couples cancel; the
  secondary vertical shaking force is 4·m·r·ω²·λ along ĉ.
- Torque about the crank axis at the firing order (1.5 for I3, 2 for I4). Gas torque: the
  declared fluctuation amplitude T_g, taken as T_g·sin(n_f·θ) on the crankshaft (torque peak
  shortly after firing TDC of cylinder 1). Inertia torque of the reciprocating masses,
  m·r²·ω²·(λ/4·sin θ − ½·sin 2θ − 3λ/4·sin 3θ − ...) per cylinder, summed: it has a firing-order
  component only for the I4 (−2·m·r²·ω²·sin 2θ, opposing the gas torque); the I3's first
  inertia-torque order is the 3rd, not its 1.5 firing order, and is not included. The block
  feels the reaction: minus the crankshaft torque, about +â.
- `mean_torque_n_m` is a static (order 0) quantity: it is not a harmonic and is not used here
  (static torque reactions are load cases, see model.loads).

Explicit `excitation.harmonics` entries are constant amplitudes at every rpm:
X = (force_n, moment_n_m)·e^{i·phase}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.system import System

I3_THROWS_DEG = (0.0, 240.0, 120.0)
I4_THROWS_DEG = (0.0, 180.0, 180.0, 0.0)
FIRING_ORDER = {3: 1.5, 4: 2.0}
ORDER_DECIMALS = 9  # orders equal to this many decimals are one order


@dataclass(frozen=True)
class Harmonic:
    """One harmonic at one rpm: phasors of a force (N) and a moment (N·m) at the body CG."""

    order: float
    force: np.ndarray  # (3,) complex, global axes
    moment: np.ndarray  # (3,) complex, global axes
    source: str


@dataclass(frozen=True)
class _Term:
    """A harmonic whose phasor is X0 + X2·ω² (ω the crank speed in rad/s)."""

    order: float
    wrench0: np.ndarray  # (6,) complex: force, moment
    wrench2: np.ndarray  # (6,) complex, per (rad/s)²
    source: str

    def at(self, omega):
        omega = np.asarray(omega, dtype=float)
        return self.wrench0 + self.wrench2 * omega[..., None] ** 2


def isolation_band_hz(f_exc: float, ratio: float) -> tuple[float, float]:
    """(f/r, f·r): a mode inside it is not isolated from the excitation f (r = √2: the
    transmissibility of a single-DOF mount is above 1 there). The one definition every check,
    constraint, table and plot uses."""
    return f_exc / ratio, f_exc * ratio


def crank_speed(rpm) -> np.ndarray | float:
    """Crank angular speed (rad/s) at `rpm`."""
    return units.rpm_to_rad_s(np.asarray(rpm, dtype=float))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def engine_terms(engine, crank_axis) -> list[_Term]:
    """The unbalanced orders of an inline engine (EngineSpec, engineering units) as _Terms."""
    a = _unit(crank_axis)
    c = _unit(engine.cylinder_axis)
    m = engine.reciprocating_mass_kg
    r = units.mm(engine.crank_radius_mm)
    lam = engine.crank_radius_mm / engine.conrod_length_mm
    s = units.mm(engine.cylinder_spacing_mm)
    n_cyl = engine.cylinders
    throws = units.rad(np.asarray(I3_THROWS_DEG if n_cyl == 3 else I4_THROWS_DEG))
    z = (np.arange(n_cyl) - (n_cyl - 1) / 2.0) * s
    couple_axis = np.cross(a, c)
    name = f"I{n_cyl}"
    terms = []
    for order, coeff, label in ((1, 1.0, "primary"), (2, lam, "secondary")):
        phasors = np.exp(-1j * order * throws)  # cos(n(θ − φ)) = Re(e^{-inφ} e^{inθ})
        force = m * r * coeff * phasors.sum()  # × ω²
        couple = m * r * coeff * (z * phasors).sum()
        if abs(force) > 1e-12 * m * r:
            w2 = np.concatenate([force * c, np.zeros(3)])
            terms.append(_Term(float(order), np.zeros(6, complex), w2,
                               f"{name} {label} shaking force"))
        if abs(couple) > 1e-12 * m * r * s:
            w2 = np.concatenate([np.zeros(3), couple * couple_axis])
            terms.append(_Term(float(order), np.zeros(6, complex), w2,
                               f"{name} {label} rocking couple"))
    n_f = FIRING_ORDER[n_cyl]
    if engine.torque_fluctuation_n_m > 0:
        # crankshaft torque T_g·sin(n_f θ) = Re(−i T_g e^{i n_f θ}); the block feels −T
        w0 = np.concatenate([np.zeros(3), 1j * engine.torque_fluctuation_n_m * a])
        terms.append(_Term(n_f, w0, np.zeros(6, complex),
                           f"gas torque (firing order {n_f:g})"))
    if n_cyl == 4:
        # crankshaft inertia torque −2 m r² ω² sin 2θ = Re(2i m r² ω² e^{2iθ}); block: minus it
        w2 = np.concatenate([np.zeros(3), -2j * m * r**2 * a])
        terms.append(_Term(n_f, np.zeros(6, complex), w2,
                           f"reciprocating inertia torque (order {n_f:g})"))
    return terms


def harmonic_terms(harmonics) -> list[_Term]:
    """The declared `excitation.harmonics` as terms: constant amplitudes, SI."""
    terms = []
    for j, h in enumerate(harmonics):
        ph = np.exp(1j * units.rad(h.phase_deg))
        w0 = np.concatenate([np.asarray(h.force_n, float), np.asarray(h.moment_n_m, float)]) * ph
        terms.append(_Term(float(h.order), w0, np.zeros(6, complex),
                           f"excitation.harmonics[{j}]"))
    return terms


def excitation_of(problem):
    """The problem's excitation (`model.inputs.Excitation`, SI); an error naming the file
    when it declares none."""
    ex = problem.inputs.excitation
    if ex is None:
        raise problem.error("excitation", "(missing)",
                            "expected an `excitation` section (idle_rpm and engine or harmonics)")
    return ex


def _terms(problem) -> tuple[_Term, ...]:
    return excitation_of(problem).terms


def harmonics_at(problem, rpm: float) -> list[Harmonic]:
    """Every declared or derived harmonic at `rpm`, amplitudes at that speed (SI)."""
    omega = float(crank_speed(rpm))
    out = []
    for t in _terms(problem):
        w = t.at(omega)
        out.append(Harmonic(t.order, w[:3].astype(complex), w[3:].astype(complex), t.source))
    return out


def orders(problem) -> list[float]:
    """The distinct orders declared or derived, ascending."""
    return sorted({round(t.order, ORDER_DECIMALS) for t in _terms(problem)})


def generalized_force(system: System, body: str, force, moment) -> np.ndarray:
    """Q = G_bodyᵀ·[F; M] (n,): a force and moment at the body CG on the global DOFs.

    Virtual work F·δt + M·δθ with the body's CG translation t and small rotation θ; DOFs the
    body lacks are dropped (their component does no work in this model).
    """
    wrench = np.concatenate([np.asarray(force), np.asarray(moment)])
    return system.placement[body].T @ wrench


def _grouped(problem) -> list[tuple[float, list[_Term]]]:
    groups: dict[float, list[_Term]] = {}
    for t in _terms(problem):
        groups.setdefault(round(t.order, ORDER_DECIMALS), []).append(t)
    return sorted(groups.items())


def excitation_vectors(problem, rpm: float) -> list[tuple[float, np.ndarray]]:
    """(order, F (n,) complex) per order at `rpm`, harmonics of the same order summed."""
    omega = float(crank_speed(rpm))
    ex = problem.inputs.excitation
    body = ex.body if ex is not None else "engine"
    out = []
    for order, terms in _grouped(problem):
        w = sum(t.at(omega) for t in terms)
        out.append((order, generalized_force(problem.system, body, w[:3], w[3:])))
    return out


def excitation_sweep(problem, rpm) -> list[tuple[float, np.ndarray, list[str]]]:
    """Vectorised over rpm: (order, F (nf, n) complex, sources) per order."""
    omega = crank_speed(np.atleast_1d(rpm))
    body = excitation_of(problem).body
    g = problem.system.placement[body].astype(complex)  # 6 × n (complex GEMM)
    out = []
    for order, terms in _grouped(problem):
        w = sum(t.at(omega) for t in terms)  # (nf, 6)
        out.append((order, w @ g, [t.source for t in terms]))
    return out

