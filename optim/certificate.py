"""The independent numpy check of the relaxation's answers: a Farkas certificate of
infeasibility (the solver's duals) and the dual bound of each rate, recomputed from the
rigid-base model's matrices, so a reported proof or bound does not rest on the conic solver."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.optim.rigid_base import ComplianceLMI, LinearRates, RigidBaseModel

CHECK_RTOL = 1e-9  # certificate value must be below −CHECK_RTOL × its magnitude scale


@dataclass
class Certificate:
    """Physical dual matrices, one per statement: G (n×n) for a spectral statement, Z
    ((n+1)×(n+1)) for a compliance statement."""

    statements: list
    matrices: list


class Checker:
    """Numpy re-evaluation of duals: the Lagrangian φ(k) = Σ_b φ_b(k), each φ_b ≥ 0 on the
    feasible set by construction, is affine in k; its extreme over the box is exact (each
    variable at the end that maximises / minimises its term).

    Spectral lower (sum of m lowest ω² ≥ t): with Y = Lᵀ G L (M = L Lᵀ) repaired to
    0 ⪯ Y ⪯ ν I, tr Y = m ν (eigenvalues clipped at 0, then + εI), φ = tr(G K(k)) − ν t ≥ 0,
    because tr(G K) = tr(Y L⁻¹ K L⁻ᵀ) ≥ ν·(sum of the m lowest ω²) (Ky Fan). Upper: φ =
    ν t − tr(G K(k)). Compliance: Z ⪰ 0 (clipped), φ = tr(Z [[K_s(k), f], [fᵀ, t]]) ≥ 0.
    Linear (a rate-ratio row c + g·k ≥ 0): λ ≥ 0 (clipped), φ = λ (c + g·k) ≥ 0.
    """

    def __init__(self, model: RigidBaseModel):
        self.model = model
        self.k0, self.kd = model.affine(static=False)
        self.s0, self.sd = None, None
        self.lower, self.upper = model.dp.lower, model.dp.upper

    def _static(self):
        if self.s0 is None:
            self.s0, self.sd = self.model.affine(static=True)
        return self.s0, self.sd

    def repaired(self, statement, mat):
        mat = 0.5 * (np.asarray(mat, dtype=float) + np.asarray(mat, dtype=float).T)
        if isinstance(statement, LinearRates):
            return np.clip(mat, 0.0, None), None
        if isinstance(statement, ComplianceLMI):
            w, v = np.linalg.eigh(mat)
            return (v * np.clip(w, 0.0, None)) @ v.T, None
        n, m = self.model.n, statement.m
        L = self.model.chol
        y = L.T @ mat @ L
        w, v = np.linalg.eigh(0.5 * (y + y.T))
        w = np.clip(w, 0.0, None)
        if m == n:
            w = np.full(n, w.mean())
        elif m > 1:
            excess = w.max() - w.sum() / m
            if excess > 0:
                w = w + excess / (n / m - 1)
        nu = float(w.sum() / m)
        y = (v * w) @ v.T
        linv = np.linalg.inv(L)
        return linv.T @ y @ linv, nu

    def term(self, statement, mat) -> tuple[float, np.ndarray, float]:
        """φ_b(k) = c0 + g·k for the repaired dual, and a magnitude scale of its parts."""
        mat, nu = self.repaired(statement, mat)
        if isinstance(statement, LinearRates):
            lam = float(mat.reshape(-1)[0])
            return lam * statement.c, lam * statement.g, abs(lam * statement.c)
        if isinstance(statement, ComplianceLMI):
            s0, sd = self._static()
            n = self.model.n
            z11, z12, z22 = mat[:n, :n], mat[:n, n], mat[n, n]
            c0 = float(np.sum(z11 * s0) + 2 * z12 @ statement.f + z22 * statement.t)
            g = np.einsum("ij,kij->k", z11, sd)
            scale = abs(float(np.sum(z11 * s0))) + abs(2 * z12 @ statement.f) + \
                abs(z22 * statement.t)
            return c0, g, scale
        sign = 1.0 if statement.side == "lower" else -1.0
        tr0 = float(np.sum(mat * self.k0))
        g = sign * np.einsum("ij,kij->k", mat, self.kd)
        c0 = sign * (tr0 - nu * statement.t)
        return c0, g, abs(tr0) + abs(nu * statement.t)

    def lagrangian(self, cert: Certificate) -> tuple[float, np.ndarray, float]:
        c0, g, scale = 0.0, np.zeros(self.model.nv), 0.0
        for s, mat in zip(cert.statements, cert.matrices, strict=True):
            a, b, sc = self.term(s, mat)
            c0, g, scale = c0 + a, g + b, scale + sc
        return c0, g, scale

    def box_max(self, c0, g) -> float:
        return float(c0 + np.sum(np.maximum(g * self.lower, g * self.upper)))

    def box_min(self, c0, g) -> float:
        return float(c0 + np.sum(np.minimum(g * self.lower, g * self.upper)))

    def check_infeasible(self, cert: Certificate) -> dict:
        """Farkas: φ ≥ 0 on the feasible set; max over the box of φ < 0 ⇒ the set is empty."""
        c0, g, scale = self.lagrangian(cert)
        value = self.box_max(c0, g)
        scale += float(np.sum(np.abs(g) * np.maximum(np.abs(self.lower), np.abs(self.upper))))
        passed = bool(value < -CHECK_RTOL * max(scale, 1e-300))
        return {"max_over_box": value, "scale": scale, "passed": passed}

    def bound(self, i: int, sense: float, cert: Certificate) -> float:
        """Certified bound on k_i: sense +1 → lower bound, −1 → upper bound (N/m).

        The duals are those of min sense·x_i, x = k / k_nominal, so φ enters scaled by
        k_nominal,i: for feasible k, sense·k_i ≥ sense·k_i − k_nom,i·φ(k) ≥ the minimum of that
        affine function over the box."""
        c0, g, _ = self.lagrangian(cert)
        nom = self.model.nominal[i]
        c0, g = nom * c0, -nom * g
        g[i] += sense
        return sense * self.box_min(-c0, g)
