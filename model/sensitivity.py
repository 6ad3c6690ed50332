"""Exact first derivatives of the eigenvalues of K φ = λ M φ (distinct eigenvalues).

With mass-normalised shapes (φᵀMφ = 1), ∂λ_j/∂θ = φ_jᵀ (∂K/∂θ − λ_j ∂M/∂θ) φ_j (Fox and
Kapoor 1968), and f_j = √λ_j / 2π gives ∂f_j/∂θ = ∂λ_j/∂θ / (8π² f_j).
"""

from __future__ import annotations

import numpy as np


def eigenvalue_sensitivities(shapes: np.ndarray, eigenvalues: np.ndarray, derivatives
                             ) -> np.ndarray:
    """(modes × parameters) ∂λ/∂θ from the mass-normalised `shapes` (columns) and
    `derivatives`, one (∂K/∂θ, ∂M/∂θ) per parameter (None where a matrix does not depend on
    it)."""
    out = np.zeros((len(eigenvalues), len(derivatives)))
    for i, (dk, dm) in enumerate(derivatives):
        if dk is not None:
            out[:, i] += np.einsum("kj,kl,lj->j", shapes, dk, shapes)
        if dm is not None:
            out[:, i] -= eigenvalues * np.einsum("kj,kl,lj->j", shapes, dm, shapes)
    return out


def frequency_sensitivities(frequencies_hz: np.ndarray, eigenvalue_derivatives: np.ndarray
                            ) -> np.ndarray:
    """∂f/∂θ (Hz per unit of θ) from ∂λ/∂θ."""
    return eigenvalue_derivatives / (8.0 * np.pi**2 * np.asarray(frequencies_hz)[:, None])
