"""Batched modal evaluation of one System over many rate vectors (sweeps, Monte Carlo).

The mass matrix is fixed and K is linear in the rates, K(k) = B diag(k) Bᵀ
(`model.system.rate_basis`). With L = chol(M) computed once and C = L⁻¹B,

    A(k) = L⁻¹ K(k) L⁻ᵀ = C diag(k) Cᵀ,   vec A(k) = Σ_p k_p vec(c_p c_pᵀ),

so the standard symmetric matrices A of all designs are one matrix product (designs × 3E) @
(3E × n²), followed by a stacked `np.linalg.eigvalsh` / `np.linalg.eigh` on (N, n, n). An
eigenvector y of A gives the mass-normalised shape φ = L⁻ᵀ y, and M φ = L y, so the kinetic energy
fractions φ ∘ (M φ) need no product with M.

Work is done in chunks of `chunk_size` designs (the temporaries of a chunk stay in cache; a full
(1e5, 16, 16) array is 205 MB), optionally on `workers` threads: numpy releases the GIL in the
stacked LAPACK calls, so two threads use both cores of a 2-core machine.

Unlike `model.modal.solve_modes`, nothing here canonicalises the basis inside a degenerate
eigenspace (KEF of exactly repeated modes is basis-dependent) and no rigid-body check is made:
use `solve_modes` for mode names and on the nominal design.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np
import scipy.linalg

from model.system import System, rate_basis

DEFAULT_CHUNK = 2048
GEMM_ROWS = 16  # designs per small GEMM in _standard (see there)


class BatchModes(NamedTuple):
    """Modes of N designs, sorted by frequency per design (unpacks as a 3-tuple)."""

    frequencies_hz: np.ndarray  # (N, n)
    shapes: np.ndarray  # (N, n, n): [design, DOF, mode], mass-normalised, original coordinates
    kef: np.ndarray  # (N, n, n): [design, DOF, mode], percent, full mass matrix


class BatchModal:
    """Eigenvalues, frequencies, shapes and KEF of `system` for N rate vectors at once.

    Rates are arrays (N, 3E) in N/m whose columns follow `labels`: (element name, local axis
    index 0/1/2 = u/v/w), elements in declaration order. `scaled_rates` builds them from the
    system's own rates.
    """

    def __init__(self, system: System, chunk_size: int = DEFAULT_CHUNK, workers: int = 1):
        if chunk_size < 1 or workers < 1:
            raise ValueError(f"chunk_size and workers must be >= 1, got {chunk_size}, {workers}")
        self.system = system
        self.chunk_size = int(chunk_size)
        self.workers = int(workers)
        self.mass = system.mass_matrix()
        basis, self.labels = rate_basis(system)
        n = system.n
        self._chol = np.linalg.cholesky(self.mass)  # M = L Lᵀ
        self._chol_inv = scipy.linalg.solve_triangular(self._chol, np.eye(n), lower=True)
        c = self._chol_inv @ basis  # C = L⁻¹ B, one column per rate
        # row p is vec(c_p c_pᵀ): vec A(k) = k @ _vec_basis
        self._vec_basis = np.einsum("ip,jp->pij", c, c).reshape(len(self.labels), n * n)
        self._mass_diag = np.diag(self.mass).copy()
        self.nominal_rates = np.array([r for e in system.elements for r in e.rates], dtype=float)

    @property
    def n(self) -> int:
        return self.system.n

    @property
    def dof_labels(self) -> tuple[str, ...]:
        return self.system.dof_labels

    # ---------------------------------------------------------------------------- inputs

    def scaled_rates(self, factors) -> np.ndarray:
        """(N, 3E) rates = factors × the system's own rates.

        factors: (N, 3E) one factor per rate, (N, E) one per element (all three axes), or (N,)
        one per design (every rate scaled alike).
        """
        f = np.asarray(factors, dtype=float)
        n_el = len(self.system.elements)
        if f.ndim == 1:
            f = np.repeat(f[:, None], 3 * n_el, axis=1)
        elif f.ndim == 2 and f.shape[1] == n_el:
            f = np.repeat(f, 3, axis=1)
        if f.ndim != 2 or f.shape[1] != 3 * n_el:
            raise ValueError(
                f"factors of shape {np.shape(factors)}: expected (N,), (N, {n_el}) or "
                f"(N, {3 * n_el})"
            )
        return f * self.nominal_rates

    def _check(self, rates) -> np.ndarray:
        r = np.asarray(rates, dtype=float)
        if r.ndim == 1:
            r = r[None, :]
        if r.ndim != 2 or r.shape[1] != len(self.labels):
            raise ValueError(
                f"rates of shape {np.shape(rates)}: expected (N, {len(self.labels)}) in N/m, "
                "columns as BatchModal.labels"
            )
        return r

    # --------------------------------------------------------------------------- results

    def eigenvalues(self, rates) -> np.ndarray:
        """ω² (rad²/s²) per design, ascending: (N, n)."""
        r = self._check(rates)
        lam = np.empty((len(r), self.n))
        self._run(r, lambda s: self._eigvals_chunk(r[s], lam[s]))
        return lam

    def frequencies_hz(self, rates) -> np.ndarray:
        """Natural frequencies (Hz) per design, ascending: (N, n); rigid modes give 0."""
        return _to_hz(self.eigenvalues(rates))

    def modes(self, rates) -> BatchModes:
        """Frequencies (N, n), mass-normalised shapes and KEF (N, n, n), both [design, DOF, mode].

        Shape signs follow `model.modal.solve_modes` (largest √M_ii-weighted entry positive);
        KEF equals `model.modal.kinetic_energy_fractions(M, shapes)` per design.
        """
        r = self._check(rates)
        n = self.n
        lam = np.empty((len(r), n))
        # stored [design, mode, DOF] (DOF contiguous), returned as transposed views
        shapes_t = np.empty((len(r), n, n))
        kef_t = np.empty((len(r), n, n))
        self._run(r, lambda s: self._modes_chunk(r[s], lam[s], shapes_t[s], kef_t[s]))
        return BatchModes(_to_hz(lam), shapes_t.transpose(0, 2, 1), kef_t.transpose(0, 2, 1))

    # ---------------------------------------------------------------------------- kernel

    def _run(self, rates: np.ndarray, job) -> None:
        slices = [slice(i, min(i + self.chunk_size, len(rates)))
                  for i in range(0, len(rates), self.chunk_size)]
        if self.workers == 1 or len(slices) == 1:
            for s in slices:
                job(s)
            return
        with ThreadPoolExecutor(self.workers) as pool:
            for _ in pool.map(job, slices):  # re-raises a worker's exception
                pass

    def _standard(self, rates: np.ndarray) -> np.ndarray:
        """A = L⁻¹ K L⁻ᵀ of each design, (c, n, n), from vec A = k @ _vec_basis.

        The product is a stack of small GEMMs (GEMM_ROWS designs each) rather than one large
        one: OpenBLAS runs a large GEMM on all cores and its idle threads then spin, which made
        the following stacked eigh ~2x slower on a 2-core machine; small GEMMs stay on the
        calling thread.
        """
        c, p = rates.shape
        out = np.empty((c, self.n * self.n))
        whole = c - c % GEMM_ROWS
        if whole:
            np.matmul(rates[:whole].reshape(-1, GEMM_ROWS, p), self._vec_basis,
                      out=out[:whole].reshape(-1, GEMM_ROWS, self.n * self.n))
        if whole < c:
            np.matmul(rates[whole:], self._vec_basis, out=out[whole:])
        return out.reshape(c, self.n, self.n)

    def _eigvals_chunk(self, rates, lam_out) -> None:
        lam_out[:] = np.linalg.eigvalsh(self._standard(rates))

    def _modes_chunk(self, rates, lam_out, shapes_out, kef_out) -> None:
        lam, y = np.linalg.eigh(self._standard(rates))
        lam_out[:] = lam
        yt = y.transpose(0, 2, 1)  # [design, mode, :] = eigenvector of A
        np.matmul(yt, self._chol_inv, out=shapes_out)  # φᵀ = yᵀ L⁻¹   (φ = L⁻ᵀ y)
        np.matmul(yt, self._chol.T, out=kef_out)  # (M φ)ᵀ = yᵀ Lᵀ   (M φ = L y)
        kef_out *= shapes_out  # φ_i (M φ)_i, before any sign flip (the product is sign-free)
        kef_out *= (100.0 / kef_out.sum(axis=2))[:, :, None]
        weight = shapes_out * shapes_out
        weight *= self._mass_diag
        lead = weight.argmax(axis=2)
        negative = np.take_along_axis(shapes_out, lead[:, :, None], axis=2) < 0
        shapes_out *= np.where(negative, -1.0, 1.0)


def _to_hz(lam: np.ndarray) -> np.ndarray:
    return np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
