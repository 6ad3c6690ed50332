"""Batched harmonic response at idle: DSR acceleration and mount forces of N designs at once.

For each design, order and speed the direct equation of `model.response`,

    (K(k) + iH(k) − ω²M + iωC + iωC_ζ)·X = F,   K + iH = B diag(k ∘ (1 + iη)) Bᵀ,

is one stacked complex `np.linalg.solve` on (N, n, n): K and H are linear in the rates, C (the
element dampers) and F (`model.excitation.excitation_sweep`) do not depend on them. With
dynamic tables (model.dynamic_rates) the factor 1 + iη of a tabulated rate becomes K*(ω)/k at
each term's ω, so K + iH is assembled per term. With a modal
damping ratio ζ the equivalent C_ζ = MΦ diag(2ζω_r) ΦᵀM needs each design's modes (pass them).
The DSR acceleration is −ω²·row·X, root-sum-square over the orders as `model.response.dsr_idle`;
the mount forces (k(1 + iη) + iωc)·u per local axis, RSS over orders, as its `mount_force_n`.

The direct solve is the reference `dsr_idle` reports whenever the damping is not proportional;
for proportional damping its modal value is the same number (exact superposition), so the
direct solve is used throughout.

Speeds: one or several rpm (an idle speed band). Results per speed; the worst over the band is
the caller's reduction.
"""

from __future__ import annotations

import numpy as np
from mountopt.model import units
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.model.excitation import crank_speed, excitation_sweep
from mountopt.model.response import dsr_row, mount_names
from mountopt.model.system import damping_matrix, rate_basis

DEFAULT_CHUNK = 1024


class BatchIdle:
    """DSR acceleration (mm/s²) and mount force amplitudes (N) of N designs at given speeds."""

    def __init__(self, problem, rpm, chunk_size: int = DEFAULT_CHUNK):
        ex = problem.spec.excitation
        if ex is None:
            raise problem.error("excitation", "(missing)",
                                "expected an `excitation` section (idle_rpm and engine or "
                                "harmonics)")
        system = problem.system
        basis, labels = rate_basis(system)
        n, self.n_rates = system.n, basis.shape[1]
        self.n, self.chunk_size = n, int(chunk_size)
        self.rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
        self.labels = labels
        self.maps = np.ascontiguousarray(basis)  # (n, 3E): local deflections = X @ maps
        self.vec_basis = np.einsum("ip,jp->pij", basis, basis).reshape(self.n_rates, n * n)
        self.eta = np.array([system.element(e).loss_factor for e, _ in labels], dtype=float)
        self.dampers = np.array([system.element(e).damping[j] for e, j in labels], dtype=float)
        self.mass = system.mass_matrix()
        self.viscous = damping_matrix(system)
        self.zeta = problem.spec.damping.modal_ratio or 0.0
        self.row = dsr_row(problem) if problem.spec.dsr is not None else None
        mounts = set(mount_names(system, ex.body))
        self.mounts = [e.name for e in system.elements if e.name in mounts]
        self.mount_columns = np.array([p for p, (e, _) in enumerate(labels) if e in mounts],
                                      dtype=int)
        # (speed, order) → (ω, F (n,)); the orders at each speed as excitation_sweep lists them
        self.terms = [[(order * float(crank_speed(r)), np.asarray(f[0], dtype=complex))
                       for order, f, _ in excitation_sweep(problem, [r])] for r in self.rpm]
        # dynamic tables: each term's factor on the rates, K*(ω)/k per column (None: constant
        # rates, k(1 + iη) at every ω)
        self.factors = None
        if has_dynamic(system):
            self.factors = [[self._factor(system, w) for w, _ in terms] for terms in self.terms]

    def _factor(self, system, w: float) -> np.ndarray:
        """(3E,) K*(ω)/k of every rate column at ω (rad/s)."""
        out = 1 + 1j * self.eta
        for p, (e, j) in enumerate(self.labels):
            el = system.element(e)
            if el.dynamic is not None:
                out[p] = el.dynamic.complex_factor(w / (2 * np.pi), el.loss_factor)[j]
        return out

    def evaluate(self, rates, mass=None, modes=None) -> tuple[np.ndarray | None, np.ndarray]:
        """(DSR (N, speeds) mm/s² or None without a `dsr` point, mount forces (N, speeds,
        mounts × 3) N). mass: (N, n, n) per-design mass matrices (None: the declared one);
        modes: (eigenvalues (N, n) rad²/s², mass-normalised shapes (N, n, n) [design, DOF,
        mode]), needed with a modal damping ratio."""
        r = np.atleast_2d(np.asarray(rates, dtype=float))
        if r.shape[1] != self.n_rates:
            raise ValueError(f"rates of shape {r.shape}: expected (N, {self.n_rates})")
        if self.zeta and modes is None:
            raise ValueError("a modal damping ratio is declared: pass each design's modes")
        n_rows, n_speeds = len(r), len(self.rpm)
        dsr = np.empty((n_rows, n_speeds)) if self.row is not None else None
        forces = np.empty((n_rows, n_speeds, len(self.mount_columns)))
        for i in range(0, n_rows, self.chunk_size):
            s = slice(i, i + self.chunk_size)
            m = self.mass if mass is None else np.asarray(mass, dtype=float)[s]
            chunk_modes = None if modes is None else (modes[0][s], modes[1][s])
            a, f = self._chunk(r[s], m, chunk_modes)
            if dsr is not None:
                dsr[s] = a
            forces[s] = f
        return dsr, forces

    def _chunk(self, rates, mass, modes):
        n = self.n
        complex_rates = rates * (1 + 1j * self.eta)
        z0 = (complex_rates @ self.vec_basis).reshape(-1, n, n)  # K + iH
        zeta_c = None
        if self.zeta:
            lam, phi = modes
            m_phi = (mass @ phi) if mass.ndim == 3 else np.matmul(mass, phi)
            wr = np.sqrt(np.clip(lam, 0.0, None))
            zeta_c = (m_phi * (2 * self.zeta * wr)[:, None, :]) @ m_phi.transpose(0, 2, 1)
        mount_k = complex_rates[:, self.mount_columns]
        mount_c = self.dampers[self.mount_columns]
        maps = self.maps[:, self.mount_columns]
        dsr = np.zeros((len(rates), len(self.rpm)))
        forces = np.zeros((len(rates), len(self.rpm), len(self.mount_columns)))
        for j, terms in enumerate(self.terms):
            for t, (w, f) in enumerate(terms):
                if self.factors is not None:  # K*(ω) of this term's frequency
                    complex_rates = rates * self.factors[j][t]
                    z0 = (complex_rates @ self.vec_basis).reshape(-1, n, n)
                    mount_k = complex_rates[:, self.mount_columns]
                z = z0 - w * w * mass + 1j * w * self.viscous
                if zeta_c is not None:
                    z = z + 1j * w * zeta_c
                x = np.linalg.solve(z, np.broadcast_to(f, (len(z), n))[..., None])[..., 0]
                if self.row is not None:
                    dsr[:, j] += np.abs(-(w * w) * (x @ self.row)) ** 2
                forces[:, j] += np.abs((mount_k + 1j * w * mount_c) * (x @ maps)) ** 2
        return units.to_mm_s2(np.sqrt(dsr)), np.sqrt(forces)
