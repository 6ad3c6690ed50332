"""Harmonic (steady-state) response: direct complex solve and mode superposition.

Equation of motion for one harmonic q(t) = Re(X·e^{iωt}), F(t) = Re(F·e^{iωt}):

    (K + iH − ω²M + iωC)·X = F

- C viscous dampers (N·s/m) per element local axis, assembled like K (model.system);
- H = Σ η_e K_e the hysteretic part of the complex stiffness K(1 + iη) per element;
- modal damping ratios ζ (`damping.modal_ratio`): in mode superposition each mode gets
  ω_r² − ω² + 2iζω_rω; in the direct solve they enter as the equivalent damping matrix
  C_ζ = M·Φ·diag(2ζω_r)·Φᵀ·M (mass-normalised Φ), so both methods solve the same equation.

Methods (`damping.method`): `direct` solves the equation above, exact for any damping. `modal`
superposes modes with ζ_r = ζ + (ΦᵀCΦ)_rr / 2ω_r and η_r = (ΦᵀHΦ)_rr / ω_r²: exact when ΦᵀCΦ
and ΦᵀHΦ are diagonal (proportional damping), an approximation otherwise, in which case the
direct solve is also computed and reported as the reference. `auto`: modal when only modal
damping is declared, direct otherwise.

Dynamic rates (model.dynamic_rates): an element with a `dynamic` law has K*(ω) in place of
k(1 + iη), so K + iH varies with ω; the direct solve then assembles it per frequency (batched
LU), `auto` picks direct and `modal` is refused. The modes (participation, a modal ratio's
C_ζ) are the self-consistent ones (model.dynamic_modes), not M-orthogonal to one another: C_ζ
built on them is a damping matrix whose modal ratios are ζ only approximately.

Acceleration of a point is −ω²·row·X; results are reported in mm/s² (model.units.to_mm_s2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.dynamic_rates import complex_rates, dynamic_elements
from mountopt.model.excitation import (
    crank_speed,
    excitation_sweep,
    isolation_band_hz,
    orders,
)
from mountopt.model.modal import Modes, solve_modes
from mountopt.model.system import (
    AXES,
    System,
    damping_matrix,
    element_deflection_map,
    hysteretic_matrix,
    point_kinematics,
    stiffness_matrix,
)

DIRECT_CHUNK = 2048  # frequencies per batched solve (memory: chunk × n² complex)
MATMUL_BLOCK = 131_072  # m·n·k per GEMM in tall_matmul (below OpenBLAS's threading threshold)
RESIDUAL_RTOL = 1e-10  # relative residual of the "eig" direct solve before falling back to LU
PROPORTIONAL_RTOL = 1e-9  # off-diagonal / diagonal norm of ΦᵀCΦ below this: proportional
RSS_DEFINITION = (
    "root-sum-square over the declared orders of each order's DSR acceleration amplitude "
    "(orders at different frequencies; each order is listed separately)"
)


# ---------------------------------------------------------------------------- kinematics


def point_row(system: System, body: str, point_m, direction: str) -> np.ndarray:
    """(n,) row: displacement of `point_m` (m, global) on `body` along global axis x|y|z."""
    if direction not in ("x", "y", "z"):
        raise ValueError(f"direction {direction!r}: expected x, y or z")
    return np.asarray(point_kinematics(system, body, point_m))[AXES.index(direction)]


def dsr_row(problem) -> np.ndarray:
    """(n,) row of the driver's-seat-rail point declared in `dsr` (displacement along it)."""
    d = problem.inputs.seat_rail
    if d is None:
        raise problem.error("dsr", "(missing)",
                            "expected a `dsr` section (body, point_mm, direction) naming the "
                            "driver's seat rail point")
    return point_row(problem.system, d.body, d.point_m, d.direction)


def point_response(row: np.ndarray, X: np.ndarray, omegas, quantity: str = "acceleration"
                   ) -> np.ndarray:
    """Complex amplitude of row·X as displacement (m), velocity (m/s) or acceleration (m/s²)."""
    w = np.asarray(omegas, dtype=float)
    d = np.asarray(X) @ row
    factor = {"displacement": 1.0, "velocity": 1j * w, "acceleration": -(w**2)}
    if quantity not in factor:
        raise ValueError(f"quantity {quantity!r}: expected one of {list(factor)}")
    return factor[quantity] * d


# -------------------------------------------------------------------------------- solvers


def tall_matmul(X: np.ndarray, A: np.ndarray) -> np.ndarray:
    """X (nf, n) @ A (n, m) in row chunks small enough that BLAS runs it single-threaded.

    OpenBLAS threads a GEMM above m·n·k ≈ 2.6e5, and a threaded product of these small
    matrices is slow whenever the other core is busy; small chunks keep it on one thread.
    Mixed real/complex operands are cast to complex first (numpy's mixed-dtype matmul
    bypasses BLAS).
    """
    if np.iscomplexobj(X) != np.iscomplexobj(A):
        X, A = X.astype(complex, copy=False), A.astype(complex, copy=False)
    rows = max(1, MATMUL_BLOCK // max(1, A.shape[0] * A.shape[1]))
    if X.shape[0] <= rows:
        return X @ A
    return np.concatenate([X[lo:lo + rows] @ A for lo in range(0, X.shape[0], rows)])



def _forces(F, nf: int, n: int) -> np.ndarray:
    F = np.asarray(F)
    if F.shape == (n,):
        return np.broadcast_to(F, (nf, n))
    if F.shape != (nf, n):
        raise ValueError(f"F has shape {F.shape}: expected ({n},) or ({nf}, {n})")
    return F


def direct_solve(M, K, C, H, omegas, F, algorithm: str = "auto") -> np.ndarray:
    """X (nf, n) complex with (K + iH − ω²M + iωC)·X = F at every ω of `omegas` (rad/s).

    C or H may be None (zero). F is (n,) (the same at every ω) or (nf, n). Vectorised over
    frequency by one of two algorithms (the same equation, no approximation):

    - "eig": diagonalise the first-order form once, E = [[0, I], [−M⁻¹(K + iH), −M⁻¹C]] =
      VΛV⁻¹; then X(ω) = V₁·diag(1/(iω − λ))·P·F with P = (V⁻¹)[:, n:]·M⁻¹: two matrix
      products for all frequencies. Every frequency's residual ‖A(ω)X − F‖ is checked and any
      frequency above RESIDUAL_RTOL (near-defective E, e.g. undamped rigid-body modes) is
      re-solved by "lu".
    - "lu": batched LAPACK solves on (chunk, n, n) stacks.
    - "auto": "eig" when there are more frequencies than 2n, "lu" otherwise.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    w = np.atleast_1d(np.asarray(omegas, dtype=float))
    F = _forces(F, len(w), n)
    A0 = np.asarray(K, dtype=complex)
    if H is not None:
        A0 = A0 + 1j * np.asarray(H, dtype=float)
    C = np.zeros((n, n)) if C is None else np.asarray(C, dtype=float)
    if algorithm == "auto":
        algorithm = "eig" if len(w) > 2 * n else "lu"
    if algorithm == "lu":
        return _direct_lu(M, A0, C, w, F)
    if algorithm != "eig":
        raise ValueError(f"algorithm {algorithm!r}: expected auto, eig or lu")
    X = _direct_eig(M, A0, C, w, F)
    bad = _residual_too_large(M, A0, C, w, F, X)
    if bad.any():
        X[bad] = _direct_lu(M, A0, C, w[bad], F[bad])
    return X


def direct_solve_varying(M, stiffness_at, C, omegas, F) -> np.ndarray:
    """X (nf, n) with (Z(ω) − ω²M + iωC)·X = F, Z(ω) = stiffness_at(ω chunk) a (chunk, n, n)
    complex stiffness that varies with frequency (dynamic rates): batched LU solves, since the
    first-order diagonalisation of `direct_solve` needs one constant stiffness."""
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    w = np.atleast_1d(np.asarray(omegas, dtype=float))
    F = _forces(F, len(w), n)
    C = np.zeros((n, n)) if C is None else np.asarray(C, dtype=float)
    X = np.empty((len(w), n), dtype=complex)
    for lo in range(0, len(w), DIRECT_CHUNK):
        wc = w[lo:lo + DIRECT_CHUNK]
        A = stiffness_at(wc) - (wc**2)[:, None, None] * M[None]
        if C.any():
            A = A + (1j * wc)[:, None, None] * C[None]
        X[lo:lo + DIRECT_CHUNK] = np.linalg.solve(A, F[lo:lo + DIRECT_CHUNK, :, None])[..., 0]
    return X


def _direct_lu(M, A0, C, w, F) -> np.ndarray:
    n = M.shape[0]
    X = np.empty((len(w), n), dtype=complex)
    for lo in range(0, len(w), DIRECT_CHUNK):
        wc = w[lo:lo + DIRECT_CHUNK]
        A = A0[None] - (wc**2)[:, None, None] * M[None]
        if C.any():
            A = A + (1j * wc)[:, None, None] * C[None]
        X[lo:lo + DIRECT_CHUNK] = np.linalg.solve(A, F[lo:lo + DIRECT_CHUNK, :, None])[..., 0]
    return X


def _direct_eig(M, A0, C, w, F) -> np.ndarray:
    n = M.shape[0]
    minv = np.linalg.inv(M)
    E = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ A0, -minv @ C]])
    lam, V = np.linalg.eig(E)
    try:
        P = np.linalg.solve(V, np.vstack([np.zeros((n, n)), minv]))  # (2n, n)
    except np.linalg.LinAlgError:
        return np.full((len(w), n), np.nan, dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        G = tall_matmul(F, P.T) / (1j * w[:, None] - lam)
    return tall_matmul(G, V[:n].T)


def _residual_too_large(M, A0, C, w, F, X) -> np.ndarray:
    """Per frequency: ‖A(ω)X − F‖ > RESIDUAL_RTOL·(‖A(ω)‖‖X‖ + ‖F‖) (Frobenius bound of ‖A‖)."""
    R = (tall_matmul(X, A0.T) - (w**2)[:, None] * tall_matmul(X, M.T)
         + (1j * w)[:, None] * tall_matmul(X, C.T) - F)
    norm_a = np.linalg.norm(A0) + w**2 * np.linalg.norm(M) + w * np.linalg.norm(C)
    scale = norm_a * np.linalg.norm(X, axis=1) + np.linalg.norm(F, axis=1)
    res = np.linalg.norm(R, axis=1)
    return ~(res <= RESIDUAL_RTOL * np.maximum(scale, 1e-300))


def modal_solve(eigenvalues, shapes, zeta, omegas, F, n_modes=None, eta=None) -> np.ndarray:
    """X (nf, n) by mode superposition: X = Σ_r φ_r·(φ_rᵀF) / (ω_r²(1 + iη_r) − ω² + 2iζ_rω_rω).

    eigenvalues: ω_r² (rad²/s², as `Modes.eigenvalues`), ascending; shapes: mass-normalised
    columns (n × n). zeta, eta: scalar or one per mode. n_modes: keep the lowest n_modes modes
    (None: all). F: (n,) or (nf, n).
    """
    lam = np.asarray(eigenvalues, dtype=float)
    phi = np.asarray(shapes, dtype=float)
    m = len(lam) if n_modes is None else int(n_modes)
    lam, phi = lam[:m], phi[:, :m]
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), (len(np.asarray(eigenvalues)),))[:m]
    eta = np.zeros(m) if eta is None else np.broadcast_to(
        np.asarray(eta, dtype=float), (len(np.asarray(eigenvalues)),))[:m]
    w = np.atleast_1d(np.asarray(omegas, dtype=float))
    F = _forces(F, len(w), phi.shape[0])
    wr = np.sqrt(np.clip(lam, 0.0, None))
    denom = lam * (1 + 1j * eta) - (w**2)[:, None] + 2j * zeta * wr * w[:, None]
    return tall_matmul(tall_matmul(F, phi) / denom, phi.T)


def modal_damping_matrix(M, eigenvalues, shapes, zeta) -> np.ndarray:
    """C_ζ = M·Φ·diag(2ζ_rω_r)·Φᵀ·M: the viscous matrix whose modal form is 2ζ_rω_r."""
    wr = np.sqrt(np.clip(np.asarray(eigenvalues, dtype=float), 0.0, None))
    z = np.broadcast_to(np.asarray(zeta, dtype=float), wr.shape)
    mp = np.asarray(M) @ np.asarray(shapes)
    return (mp * (2 * z * wr)) @ mp.T


# ------------------------------------------------------------------------- element forces


def element_forces(system: System, q, rates: Mapping | None = None, omega=None
                   ) -> dict[str, np.ndarray]:
    """Force (N, local axes u, v, w) each element transmits to its `to` body (the chassis for a
    mount), from q (n,) or (nf, n), real or complex.

    The element deflection is u = Aᵀ(d_body − d_to). Without `omega` the force is the elastic
    k·u (static; `rates` overrides the declared rates, N/m). With `omega` (scalar or (nf,),
    rad/s) it is the dynamic force (k(1 + iη) + iωc)·u with the element's loss factor and
    viscous dampers; an element with a dynamic table uses K*(ω) (model.dynamic_rates) in place
    of k(1 + iη). Modal damping ratios are a property of the modes, not of an element, and
    add nothing here.
    """
    rates = rates or {}
    q = np.asarray(q)
    maps = np.vstack([element_deflection_map(system, e) for e in system.elements])  # (3E, n)
    u_all = tall_matmul(q.reshape(-1, q.shape[-1]), maps.T).reshape(*q.shape[:-1], -1)
    out = {}
    for j, e in enumerate(system.elements):
        u = u_all[..., 3 * j:3 * j + 3]
        k = np.asarray(rates.get(e.name, e.rates), dtype=float)
        if omega is None:
            out[e.name] = u * k
        elif e.dynamic is not None:  # K*(ω) at each frequency (model.dynamic_rates)
            w = np.asarray(omega, dtype=float)
            out[e.name] = u * (complex_rates(e, w, k) + 1j * w[..., None] * np.asarray(e.damping))
        else:
            w = np.asarray(omega, dtype=float)[..., None]
            out[e.name] = u * (k * (1 + 1j * e.loss_factor) + 1j * w * np.asarray(e.damping))
    return out


# ------------------------------------------------------------------------- problem level


@dataclass(frozen=True)
class Dynamics:
    """The matrices, modes and chosen method of one design of a problem."""

    system: System
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray  # element viscous dampers
    H: np.ndarray  # hysteretic Σ η_e K_e
    modes: Modes
    zeta: float  # declared modal ratio
    method: str  # "direct" | "modal"
    proportional: bool  # ΦᵀCΦ and ΦᵀHΦ diagonal
    rates: Mapping | None
    # elements with dynamic tables: (element, deflection map (3, n), rates (3,) N/m); empty for
    # constant rates, whose K + iH is the same at every frequency
    varying: tuple = ()

    def stiffness_at(self, omegas) -> np.ndarray:
        """(nf, n, n) complex stiffness K*(ω) at each ω: K + iH with each dynamic element's
        k(1 + iη) replaced by its K*(ω)."""
        w = np.atleast_1d(np.asarray(omegas, dtype=float))
        z = np.broadcast_to(self.K + 1j * self.H, (len(w), *self.K.shape)).copy()
        for e, d, k in self.varying:
            delta = complex_rates(e, w, k) - k * (1 + 1j * e.loss_factor)  # (nf, 3)
            z += np.einsum("ai,fa,aj->fij", d, delta, d)
        return z

    @property
    def reference(self) -> str:
        """The method whose numbers are exact for this damping."""
        return "modal" if self.method == "modal" and self.proportional else "direct"

    @property
    def modal_zeta_eta(self) -> tuple[np.ndarray, np.ndarray]:
        phi, lam = self.modes.shapes, self.modes.eigenvalues
        wr = np.sqrt(np.clip(lam, 0.0, None))
        safe = np.where(wr > 0, wr, 1.0)
        zeta = self.zeta + np.where(wr > 0, np.einsum("ir,ij,jr->r", phi, self.C, phi)
                                    / (2 * safe), 0.0)
        eta = np.where(wr > 0, np.einsum("ir,ij,jr->r", phi, self.H, phi) / safe**2, 0.0)
        return zeta, eta

    @property
    def damping_summary(self) -> dict:
        out = {"viscous": bool(self.C.any()), "hysteretic": bool(self.H.any()),
               "modal_ratio": self.zeta, "proportional": self.proportional,
               "undamped": not (self.C.any() or self.H.any() or self.zeta)}
        if self.varying:  # the elements whose K*(f) the direct solve evaluates per frequency
            out["dynamic_rates"] = [e.name for e, _, _ in self.varying]
            table_eta = any(e.dynamic.has_loss for e, _, _ in self.varying)
            out["hysteretic"] = out["hysteretic"] or table_eta
            out["undamped"] = out["undamped"] and not table_eta
        return out

    def solve(self, omegas, F, method: str | None = None) -> np.ndarray:
        method = method or self.method
        if method == "modal":
            zeta, eta = self.modal_zeta_eta
            return modal_solve(self.modes.eigenvalues, self.modes.shapes, zeta, omegas, F,
                               eta=eta)
        C = self.C
        if self.zeta:
            C = C + modal_damping_matrix(self.M, self.modes.eigenvalues, self.modes.shapes,
                                         self.zeta)
        if self.varying:
            return direct_solve_varying(self.M, self.stiffness_at, C, omegas, F)
        return direct_solve(self.M, self.K, C, self.H, omegas, F)


def _is_diagonal(P: np.ndarray) -> bool:
    off = P - np.diag(np.diag(P))
    scale = np.linalg.norm(np.diag(P))
    return bool(np.linalg.norm(off) <= PROPORTIONAL_RTOL * max(scale, 1e-300)) or not P.any()


def dynamics(problem, stiffness=None, rates: Mapping | None = None, hysteretic=None,
             method: str | None = None) -> Dynamics:
    """Matrices and method for the declared design, or for a new one.

    rates (element name → (3,) N/m) replaces declared rates in K and in H = Σ η_e K_e.
    stiffness (n × n) replaces K (for designs that also move mounts); when the model has loss
    factors, pass `rates` or `hysteretic` with it, so that H follows the design (ValueError
    otherwise). method: override `damping.method`.
    """
    system = problem.system
    if stiffness is not None and rates is None and hysteretic is None and any(
            e.loss_factor for e in system.elements):
        raise ValueError("stiffness given without rates or hysteretic: the hysteretic matrix "
                         "Σ η_e K_e must follow the design; pass rates= or hysteretic=")
    K = np.asarray(stiffness, dtype=float) if stiffness is not None else \
        stiffness_matrix(system, rates)
    H = np.asarray(hysteretic, dtype=float) if hysteretic is not None else \
        hysteretic_matrix(system, rates)
    C = damping_matrix(system)
    zeta = problem.inputs.damping.modal_ratio
    requested = method or problem.inputs.damping.method
    if requested not in ("auto", "modal", "direct"):
        raise ValueError(f"method {requested!r}: expected auto, modal or direct")
    varying = _varying_terms(system, rates)
    if varying and stiffness is not None:
        raise ValueError("stiffness given for a model with dynamic (frequency-dependent) "
                         "rates: K*(ω) is assembled from the elements; pass rates= only")
    if varying:
        return _dynamic_rate_dynamics(system, K, C, H, zeta, requested, rates, varying)
    modes = solve_modes(system, K)
    only_modal = not C.any() and not H.any()
    chosen = ("modal" if only_modal else "direct") if requested == "auto" else requested
    phi = modes.shapes
    proportional = _is_diagonal(phi.T @ C @ phi) and _is_diagonal(phi.T @ H @ phi)
    return Dynamics(system, system.mass_matrix(), K, C, H, modes, zeta, chosen, proportional,
                    rates)


def _varying_terms(system: System, rates: Mapping | None) -> tuple:
    rates = rates or {}
    return tuple((e, np.asarray(element_deflection_map(system, e)),
                  np.asarray(rates.get(e.name, e.rates), dtype=float))
                 for e in dynamic_elements(system))


def _dynamic_rate_dynamics(system, K, C, H, zeta, requested, rates, varying) -> Dynamics:
    """Dynamic tables: the direct solve with K*(ω) at each ω (mode superposition on fixed
    modes would assume constant rates); the modes, for participation and a modal damping
    ratio's C_ζ, are the self-consistent ones (model.dynamic_modes)."""
    from mountopt.model.dynamic_modes import self_consistent_modes

    if requested == "modal":
        raise ValueError("method 'modal': elements " + ", ".join(e.name for e, _, _ in varying)
                         + " have frequency-dependent rates; use the direct method")
    modes = self_consistent_modes(system, rates).modes
    return Dynamics(system, system.mass_matrix(), K, C, H, modes, zeta, "direct", False,
                    rates, varying)


def participation(dyn: Dynamics, row: np.ndarray, omega: float, X: np.ndarray) -> list[dict]:
    """Each mode's contribution to the acceleration row·(−ω²X) at one frequency.

    X (n,) is projected on the modes, η = ΦᵀMX (exact for any damping: X = Φη; with dynamic
    rates η solves Φη = X, the shapes not being M-orthogonal). share_percent
    = Re(c_r·conj(a)) / |a|² × 100 sums to 100 (negative: the mode cancels part of the rest);
    magnitude_mm_s2 = |c_r|. Sorted by magnitude, largest first.
    """
    phi = dyn.modes.shapes
    # self-consistent shapes (dynamic rates) are each of their own K(f_r), not M-orthogonal to
    # one another: the exact coordinates then solve Φη = X
    eta = np.linalg.solve(phi, X) if dyn.varying else phi.T @ (dyn.M @ X)
    contrib = -(omega**2) * (row @ phi) * eta
    total = contrib.sum()
    denom = abs(total) ** 2 or 1.0
    names, freqs = dyn.modes.names, dyn.modes.frequencies_hz
    rows = [
        {
            "mode": j + 1,
            "name": names[j],
            "frequency_hz": float(freqs[j]),
            "share_percent": float(100.0 * (contrib[j] * np.conj(total)).real / denom),
            "magnitude_mm_s2": float(units.to_mm_s2(abs(contrib[j]))),
        }
        for j in range(len(contrib))
    ]
    return sorted(rows, key=lambda r: -r["magnitude_mm_s2"])


def _mm_s2(a) -> np.ndarray:
    return units.to_mm_s2(np.abs(a))


def _excitation(problem):
    from mountopt.model.excitation import excitation_of

    return excitation_of(problem)


def mount_names(system: System, body: str) -> list[str]:
    """The mounts of a body: every element attached to it."""
    return [e.name for e in system.elements if body in (e.body_a, e.body_b)]


def dsr_idle(problem, stiffness=None, rates: Mapping | None = None, hysteretic=None,
             method: str | None = None) -> dict:
    """DSR acceleration at idle (mm/s²) for the declared design or a new one.

    The headline `dsr_acceleration_mm_s2` is the root-sum-square over the declared orders of
    each order's acceleration amplitude at idle (each order at its own frequency order·rpm/60;
    the orders are also listed in `per_order`). `frequency_hz` is that of `excitation.order`.
    Design arguments as in `dynamics`: `rates` (element → (3,) N/m) changes K and H together;
    `stiffness` with `rates` or `hysteretic` for designs that also move mounts.

    Returns {"rpm", "frequency_hz", "dsr_acceleration_mm_s2", "definition", "method",
    "reference_method", "per_order": [{order, frequency_hz, sources, dsr_acceleration_mm_s2,
    phase_deg, method, participation, mount_force_n, (direct|modal)_dsr_acceleration_mm_s2}],
    "top_modes", "mount_force_n", "dsr", "damping"}; with a modal method on non-proportional
    damping the direct values are given too (`direct_dsr_acceleration_mm_s2`) and are the
    reference (participation and mount forces then come from the direct solve). Mount forces
    (amplitudes per local axis, root-sum-square over orders) use `rates` or the declared rates:
    pass `rates` for a new design.
    """
    ex = _excitation(problem)
    row = dsr_row(problem) if problem.spec.dsr is not None else None  # rigid base: forces only
    dyn = dynamics(problem, stiffness, rates, hysteretic, method)
    rpm = float(ex.idle_rpm)
    both = dyn.reference != dyn.method
    per_order, forces_sq, total_sq, total_ref_sq = [], {}, 0.0, 0.0
    mounts = mount_names(dyn.system, ex.body)
    for order, F, sources in excitation_sweep(problem, [rpm]):
        w = np.array([order * float(crank_speed(rpm))])
        X = dyn.solve(w, F)
        entry = {"order": order, "frequency_hz": units.rpm_to_hz(rpm, order),
                 "sources": sources, "dsr_acceleration_mm_s2": None, "phase_deg": None,
                 "method": dyn.method}
        Xp = dyn.solve(w, F, "direct") if both else X
        if row is not None:
            a = point_response(row, X, w)[0]
            entry["dsr_acceleration_mm_s2"] = float(_mm_s2(a))
            entry["phase_deg"] = float(units.to_deg(np.angle(a)))
            total_sq += entry["dsr_acceleration_mm_s2"] ** 2
            if both:
                entry["modal_dsr_acceleration_mm_s2"] = entry["dsr_acceleration_mm_s2"]
                entry["direct_dsr_acceleration_mm_s2"] = float(
                    _mm_s2(point_response(row, Xp, w)[0]))
                total_ref_sq += entry["direct_dsr_acceleration_mm_s2"] ** 2
            entry["participation"] = participation(dyn, row, float(w[0]), Xp[0])
        f = element_forces(dyn.system, Xp[0], rates, omega=float(w[0]))
        entry["mount_force_n"] = {m: np.abs(f[m]).tolist() for m in mounts}
        for m in mounts:
            forces_sq[m] = forces_sq.get(m, 0.0) + np.abs(f[m]) ** 2
        per_order.append(entry)
    out = {
        "rpm": rpm,
        "frequency_hz": units.rpm_to_hz(rpm, ex.order),
        "dsr_acceleration_mm_s2": None,
        "definition": RSS_DEFINITION,
        "method": dyn.method,
        "reference_method": dyn.reference,
        "per_order": per_order,
        "top_modes": None,
        "mount_force_n": {m: np.sqrt(v).tolist() for m, v in forces_sq.items()},
        "dsr": None,
        "damping": dyn.damping_summary,
    }
    if row is None:  # an engine on a rigid base without a seat-rail point: mount forces only
        return out
    dominant = max(per_order, key=lambda e: e["dsr_acceleration_mm_s2"])
    out.update(dsr_acceleration_mm_s2=float(np.sqrt(total_sq)), dsr=problem.spec.dsr.model_dump(),
               top_modes={"order": dominant["order"], "modes": dominant["participation"][:5],
                          "order_dsr_mm_s2": dominant["dsr_acceleration_mm_s2"],
                          "sum_of_magnitudes_mm_s2": float(sum(
                              m["magnitude_mm_s2"] for m in dominant["participation"]))})
    if both:
        out["modal_dsr_acceleration_mm_s2"] = out["dsr_acceleration_mm_s2"]
        out["direct_dsr_acceleration_mm_s2"] = float(np.sqrt(total_ref_sq))
    return out


def reference_dsr_mm_s2(idle: dict) -> float:
    """The DSR value at idle that objectives and limits use: the direct solve's when a modal
    method on non-proportional damping also gave its approximation, else the headline value."""
    return idle.get("direct_dsr_acceleration_mm_s2", idle["dsr_acceleration_mm_s2"])


BAND_RPM_STEP = 5.0  # respond's sweep has a point at least every 5 rpm inside a declared band


@dataclass(frozen=True)
class RpmBand:
    """A speed range the problem declares (rpm), for the sweep to resolve and the plot to
    shade."""

    label: str
    lo: float
    hi: float

    def to_dict(self) -> dict:
        return {"label": self.label, "rpm": [self.lo, self.hi]}


def declared_rpm_bands(problem) -> list[RpmBand]:
    """The idle band (excitation.idle_rpm ± tolerances.idle_rpm_band), the bands of the
    operating conditions that have the file's forces, and the speeds at which
    excitation.order excites the isolation band (design.constraints.isolation, widened by its
    margin_hz): 60·(f/r − Δ)/order to 60·(f·r + Δ)/order rpm."""
    ex = problem.spec.excitation
    if ex is None:
        return []
    out = []
    tol = problem.spec.tolerances
    if tol is not None and tol.idle_rpm_band > 0:
        out.append(RpmBand("idle band", ex.idle_rpm - tol.idle_rpm_band,
                           ex.idle_rpm + tol.idle_rpm_band))
    for c in problem.inputs.conditions:  # with the file's forces: the sweep shows them
        same = [b for b in out if (b.lo, b.hi) == tuple(c.rpm)]
        if c.excitation is problem.inputs.excitation and not same:
            out.append(RpmBand(f"condition {c.name}", *c.rpm))
    design = problem.spec.design
    iso = design.constraints.isolation if design is not None else None
    if iso is not None:
        lo, hi = isolation_band_hz(problem.excitation_hz, iso.ratio)
        lo, hi = max(lo - iso.margin_hz, 0.0), hi + iso.margin_hz
        out.append(RpmBand(f"isolation band (order {ex.order:g})", 60 * lo / ex.order,
                           60 * hi / ex.order))
    return out


def band_resolved_rpm(problem, step: float = BAND_RPM_STEP) -> np.ndarray:
    """The sweep speeds (excitation.sweep_rpm, sweep_points) with, inside every declared band,
    evenly spaced points at most `step` rpm apart (both band ends included), so that no notch
    or peak of the band hides between two points."""
    from mountopt.model.conditions import band_grid

    ex = _excitation(problem)
    parts = [np.linspace(*ex.sweep_rpm, ex.sweep_points)]
    for band in declared_rpm_bands(problem):
        lo = max(band.lo, step)  # 0 rpm excites nothing
        if band.hi > lo:
            parts.append(band_grid((lo, band.hi), step))
    return np.unique(np.concatenate(parts))


def sweep(problem, rpm=None, stiffness=None, rates: Mapping | None = None, hysteretic=None,
          method: str | None = None) -> dict:
    """DSR acceleration and element forces against rpm, every declared order, vectorised.

    rpm: array (default `excitation.sweep_rpm` with `sweep_points` points). Returns {"rpm",
    "orders", "dsr_acceleration_mm_s2" (RSS over orders, as in dsr_idle), "per_order":
    {order: |a| mm/s² (nf,)}, "mount_force_n": {element: (nf, 3) amplitudes N, RSS over orders},
    "method"} (numpy arrays; the reference direct values under "direct_..." when the chosen
    method is modal with non-proportional damping).
    """
    ex = _excitation(problem)
    row = dsr_row(problem) if problem.spec.dsr is not None else None
    dyn = dynamics(problem, stiffness, rates, hysteretic, method)
    rpm = np.linspace(*ex.sweep_rpm, ex.sweep_points) if rpm is None else \
        np.atleast_1d(np.asarray(rpm, dtype=float))
    mounts = mount_names(dyn.system, ex.body)
    per_order, per_order_ref, forces_sq = {}, {}, {m: 0.0 for m in mounts}
    both = dyn.reference != dyn.method
    excitation = excitation_sweep(problem, rpm)
    for order, F, _ in excitation:
        w = order * crank_speed(rpm)
        X = dyn.solve(w, F)
        if row is not None:
            per_order[order] = _mm_s2(point_response(row, X, w))
        if both:
            X = dyn.solve(w, F, "direct")
            if row is not None:
                per_order_ref[order] = _mm_s2(point_response(row, X, w))
        f = element_forces(dyn.system, X, rates, omega=w)
        for m in mounts:
            forces_sq[m] = forces_sq[m] + np.abs(f[m]) ** 2
    out = {
        "rpm": rpm,
        "orders": [order for order, _, _ in excitation],
        # None without a `dsr` point (an engine on a rigid base: mount forces only)
        "dsr_acceleration_mm_s2": (np.sqrt(sum(v**2 for v in per_order.values()))
                                   if row is not None else None),
        "per_order": per_order,
        "mount_force_n": {m: np.sqrt(v) for m, v in forces_sq.items()},
        "method": dyn.method,
        "reference_method": dyn.reference,
        "mount_force_method": "direct" if both else dyn.method,
    }
    if both and row is not None:
        out["direct_dsr_acceleration_mm_s2"] = np.sqrt(sum(v**2 for v in per_order_ref.values()))
        out["direct_per_order"] = per_order_ref
    return out


def resonances(problem, modes: Modes | None = None) -> list[dict]:
    """rpm at which each order meets each mode dominated by the excited body (sweep range)."""
    ex = _excitation(problem)
    if modes is None:
        from mountopt.model.dynamic_modes import system_modes  # self-consistent: dynamic rates

        modes = system_modes(problem.system)
    lo, hi = ex.sweep_rpm
    out = []
    for j, (f, body) in enumerate(zip(modes.frequencies_hz, modes.dominant_bodies, strict=True)):
        if body != ex.body:
            continue
        for order in orders(problem):
            r = units.hz_to_rpm(f, order)
            if lo <= r <= hi:
                out.append({"mode": j + 1, "name": modes.names[j], "frequency_hz": float(f),
                            "order": order, "rpm": float(r)})
    return sorted(out, key=lambda r: r["rpm"])
