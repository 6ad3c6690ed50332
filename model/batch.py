"""Batched modal evaluation of one System over many rate vectors (sweeps, Monte Carlo).

The mass matrix is fixed and K is linear in the rates, K(k) = B diag(k) Bᵀ
(`model.system.rate_basis`). With L = chol(M) computed once and C = L⁻¹B,

    A(k) = L⁻¹ K(k) L⁻ᵀ = C diag(k) Cᵀ,   vec A(k) = Σ_p k_p vec(c_p c_pᵀ),

so the standard symmetric matrices of all designs are one matrix product (designs × 3E) @
(3E × n²), followed by a stacked `np.linalg.eigvalsh` / `np.linalg.eigh` on (N, n, n). An
eigenvector y of A gives the mass-normalised shape φ = L⁻ᵀ y, and M φ = L y, so the kinetic energy
fractions φ ∘ (M φ) need no product with M.

Work is done in chunks of `chunk_size` designs (a chunk's temporaries stay in cache; a full
(1e5, 16, 16) array is 205 MB). `processes=2` spreads large batches over two worker processes
started with OPENBLAS_NUM_THREADS=1 (threads do not help: OpenBLAS's own thread pool in the
parent process slows concurrent LAPACK calls); results come back through shared memory files.
Spawned workers re-import the caller's main module: scripts need `if __name__ == "__main__":`.
Measured with tests/bench/bench_modal.py (16 DOF, 2-core machine, designs/s): one process
~100k eigenvalues only / ~41k with shapes + KEF; two processes 147k-179k / 59k-73k while the
second core is free (no gain when another job holds it); a scipy.linalg.eigh loop 30k / 20k.

Unlike `model.modal.solve_modes`, nothing here canonicalises the basis inside a degenerate
eigenspace (KEF of exactly repeated modes is basis-dependent) and no rigid-body check is made:
use `solve_modes` for mode names and on the nominal design.
"""

from __future__ import annotations

import os
import tempfile
import uuid
import weakref
from typing import NamedTuple

import numpy as np
import scipy.linalg
from mountopt.model.system import System, rate_basis

DEFAULT_CHUNK = 2048
GEMM_ROWS = 16  # designs per small GEMM in _Kernel.standard (see there)
MIN_ROWS_PER_PROCESS = 2048  # fewer rows per process: the batch stays in the caller
# tasks are handed out one at a time: at least TASKS_PER_PROCESS per process and at most
# CHUNKS_PER_TASK chunks each, so a worker slowed by other load on its core gets fewer
TASKS_PER_PROCESS = 4
CHUNKS_PER_TASK = 4


class BatchModes(NamedTuple):
    """Modes of N designs, sorted by frequency per design (unpacks as a 3-tuple)."""

    frequencies_hz: np.ndarray  # (N, n)
    shapes: np.ndarray  # (N, n, n): [design, DOF, mode], mass-normalised, original coordinates
    kef: np.ndarray  # (N, n, n): [design, DOF, mode], percent, full mass matrix


class _Kernel:
    """The arrays and loops of the computation (small and picklable: sent to workers)."""

    def __init__(self, mass: np.ndarray, basis: np.ndarray, chunk_size: int):
        n = len(mass)
        self.n, self.n_rates, self.chunk_size = n, basis.shape[1], chunk_size
        self.chol = np.linalg.cholesky(mass)  # M = L Lᵀ
        self.chol_inv = scipy.linalg.solve_triangular(self.chol, np.eye(n), lower=True)
        c = self.chol_inv @ basis  # C = L⁻¹ B, one column per rate
        # row p is vec(c_p c_pᵀ): vec A(k) = k @ vec_basis
        self.vec_basis = np.einsum("ip,jp->pij", c, c).reshape(self.n_rates, n * n)
        # row p is vec(b_p b_pᵀ): vec K(k) = k @ raw_vec_basis (designs with their own masses)
        self.raw_vec_basis = np.einsum("ip,jp->pij", basis, basis).reshape(self.n_rates, n * n)
        self.mass_diag = np.diag(mass).copy()

    def run(self, rates, lam, shapes_t=None, kef_t=None) -> None:
        """Fill lam (rows, n) and, if given, shapes_t / kef_t ([design, mode, DOF]) by chunks."""
        for i in range(0, len(rates), self.chunk_size):
            s = slice(i, i + self.chunk_size)
            if shapes_t is None:
                lam[s] = np.linalg.eigvalsh(self.standard(rates[s]))
            else:
                self.modes_chunk(rates[s], lam[s], shapes_t[s], kef_t[s])

    def standard(self, rates: np.ndarray) -> np.ndarray:
        """A = L⁻¹ K L⁻ᵀ of each design, (c, n, n), from vec A = k @ vec_basis.

        A stack of small GEMMs (GEMM_ROWS designs each) rather than one large one: OpenBLAS
        runs a large GEMM on all cores and its idle threads then spin, which made the
        following stacked eigh ~2x slower on a 2-core machine.
        """
        c, nn = len(rates), self.n * self.n
        out = np.empty((c, nn))
        whole = c - c % GEMM_ROWS
        if whole:
            np.matmul(rates[:whole].reshape(-1, GEMM_ROWS, self.n_rates), self.vec_basis,
                      out=out[:whole].reshape(-1, GEMM_ROWS, nn))
        if whole < c:
            np.matmul(rates[whole:], self.vec_basis, out=out[whole:])
        return out.reshape(c, self.n, self.n)

    def modes_chunk(self, rates, lam_out, shapes_out, kef_out) -> None:
        lam, y = np.linalg.eigh(self.standard(rates))
        lam_out[:] = lam
        yt = y.transpose(0, 2, 1)  # [design, mode, :] = eigenvector of A
        np.matmul(yt, self.chol_inv, out=shapes_out)  # φᵀ = yᵀ L⁻¹   (φ = L⁻ᵀ y)
        np.matmul(yt, self.chol.T, out=kef_out)  # (M φ)ᵀ = yᵀ Lᵀ   (M φ = L y)
        kef_out *= shapes_out  # φ_i (M φ)_i: the product does not depend on the sign
        kef_out *= (100.0 / kef_out.sum(axis=2))[:, :, None]
        # sign as model.modal: the entry of largest √M_ii-weighted magnitude is positive
        weight = shapes_out * shapes_out
        weight *= self.mass_diag
        lead = weight.argmax(axis=2)
        negative = np.take_along_axis(shapes_out, lead[:, :, None], axis=2) < 0
        shapes_out *= np.where(negative, -1.0, 1.0)


class BatchModal:
    """Eigenvalues, frequencies, shapes and KEF of `system` for N rate vectors at once.

    Rates are arrays (N, 3E) in N/m whose columns follow `labels`: (element name, local axis
    index 0/1/2 = u/v/w), elements in declaration order. `scaled_rates` builds them from the
    system's own rates. With `processes` ≥ 2 use it as a context manager (or call `close`).
    """

    def __init__(self, system: System, chunk_size: int = DEFAULT_CHUNK, processes: int = 0):
        if chunk_size < 1 or processes < 0:
            raise ValueError(f"chunk_size must be >= 1 and processes >= 0, got {chunk_size}, "
                             f"{processes}")
        self.system = system
        self.mass = system.mass_matrix()
        basis, self.labels = rate_basis(system)
        self.nominal_rates = np.array([r for e in system.elements for r in e.rates], dtype=float)
        self._kernel = _Kernel(self.mass, basis, int(chunk_size))
        self.processes = int(processes)
        self._pool = None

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
            raise ValueError(f"factors of shape {np.shape(factors)}: expected (N,), (N, {n_el}) "
                             f"or (N, {3 * n_el})")
        return f * self.nominal_rates

    def _check(self, rates) -> np.ndarray:
        r = np.asarray(rates, dtype=float)
        if r.ndim == 1:
            r = r[None, :]
        if r.ndim != 2 or r.shape[1] != len(self.labels):
            raise ValueError(f"rates of shape {np.shape(rates)}: expected (N, {len(self.labels)}) "
                             "in N/m, columns as BatchModal.labels")
        return np.ascontiguousarray(r)

    # --------------------------------------------------------------------------- results

    def eigenvalues(self, rates) -> np.ndarray:
        """ω² (rad²/s²) per design, ascending: (N, n)."""
        return self._compute(self._check(rates), full=False)[0]

    def frequencies_hz(self, rates) -> np.ndarray:
        """Natural frequencies (Hz) per design, ascending: (N, n); rigid modes give 0."""
        return _to_hz(self.eigenvalues(rates))

    def modes_with_mass(self, rates, mass) -> BatchModes:
        """As `modes`, each design with its own mass matrix `mass` (N, n, n), symmetric
        positive definite (toleranced masses and inertias): a stacked Cholesky per design,
        A = L⁻¹ K L⁻ᵀ, φ = L⁻ᵀ y, M φ = L y."""
        r = self._check(rates)
        mass = np.asarray(mass, dtype=float)
        if mass.shape != (len(r), self.n, self.n):
            raise ValueError(f"mass of shape {mass.shape}: expected ({len(r)}, {self.n}, "
                             f"{self.n})")
        k = self._kernel
        n_rows, n = len(r), self.n
        lam, shapes_t, kef_t = np.empty((n_rows, n)), np.empty((n_rows, n, n)), \
            np.empty((n_rows, n, n))
        for i in range(0, n_rows, k.chunk_size):
            s = slice(i, i + k.chunk_size)
            chol = np.linalg.cholesky(mass[s])
            chol_inv = np.linalg.inv(chol)
            stiff = (r[s] @ k.raw_vec_basis).reshape(-1, n, n)
            a = chol_inv @ stiff @ chol_inv.transpose(0, 2, 1)
            lam[s], y = np.linalg.eigh(a)
            yt = y.transpose(0, 2, 1)
            shapes_t[s] = yt @ chol_inv
            kef_t[s] = yt @ chol.transpose(0, 2, 1)
            kef_t[s] *= shapes_t[s]
            kef_t[s] *= (100.0 / kef_t[s].sum(axis=2))[:, :, None]
            weight = shapes_t[s] ** 2 * np.diagonal(mass[s], axis1=1, axis2=2)[:, None, :]
            lead = weight.argmax(axis=2)
            negative = np.take_along_axis(shapes_t[s], lead[:, :, None], axis=2) < 0
            shapes_t[s] *= np.where(negative, -1.0, 1.0)
        return BatchModes(_to_hz(lam), shapes_t.transpose(0, 2, 1), kef_t.transpose(0, 2, 1))

    def modes(self, rates) -> BatchModes:
        """Frequencies (N, n), mass-normalised shapes and KEF (N, n, n), both [design, DOF, mode].

        Shape signs follow `model.modal.solve_modes` (largest √M_ii-weighted entry positive);
        KEF equals `model.modal.kinetic_energy_fractions(M, shapes)` per design.
        """
        lam, shapes_t, kef_t = self._compute(self._check(rates), full=True)
        # stored [design, mode, DOF] (DOF contiguous), returned as transposed views
        return BatchModes(_to_hz(lam), shapes_t.transpose(0, 2, 1), kef_t.transpose(0, 2, 1))

    # ------------------------------------------------------------------------ execution

    def _compute(self, rates: np.ndarray, full: bool):
        n_rows, n = len(rates), self.n
        if self.processes >= 2 and n_rows >= MIN_ROWS_PER_PROCESS * self.processes:
            return self._compute_parallel(rates, full)
        out = [np.empty((n_rows, n))] + ([np.empty((n_rows, n, n)) for _ in "sk"] if full else [])
        self._kernel.run(rates, *out)
        return out

    def _compute_parallel(self, rates: np.ndarray, full: bool):
        n_rows, n = len(rates), self.n
        shapes = [rates.shape, (n_rows, n)] + ([(n_rows, n, n)] * 2 if full else [])
        folder = "/dev/shm" if os.path.isdir("/dev/shm") else tempfile.gettempdir()
        paths = [os.path.join(folder, f"mountopt-batch-{uuid.uuid4().hex}.f8") for _ in shapes]
        try:
            arrays = [np.memmap(p, dtype=float, mode="w+", shape=s)
                      for p, s in zip(paths, shapes, strict=True)]
            arrays[0][:] = rates
            step = min(-(-n_rows // (TASKS_PER_PROCESS * self.processes)),
                       CHUNKS_PER_TASK * self._kernel.chunk_size)
            tasks = [(paths, shapes, i, min(i + step, n_rows)) for i in range(0, n_rows, step)]
            self._ensure_pool().map(_worker_task, tasks, chunksize=1)
        finally:
            for p in paths:  # the parent's mappings outlive the names
                if os.path.exists(p):
                    os.unlink(p)
        return [a.view(np.ndarray) for a in arrays[1:]]

    def _ensure_pool(self):
        if self._pool is None:
            import multiprocessing

            saved = {k: os.environ.get(k) for k in _SINGLE_THREAD_ENV}
            os.environ.update(_SINGLE_THREAD_ENV)  # read by the children at start-up
            try:
                ctx = multiprocessing.get_context("spawn")
                self._pool = ctx.Pool(self.processes, _worker_init, (self._kernel,))
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
            self._finalizer = weakref.finalize(self, self._pool.terminate)
        return self._pool

    def close(self) -> None:
        """Stop the worker processes (if any were started)."""
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._finalizer.detach()
            self._pool = None

    def __enter__(self) -> BatchModal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
_WORKER_KERNEL: _Kernel | None = None


def _worker_init(kernel: _Kernel) -> None:
    global _WORKER_KERNEL
    _WORKER_KERNEL = kernel


def _worker_task(task) -> None:
    paths, shapes, start, stop = task
    arrays = [np.memmap(p, dtype=float, mode="r+", shape=s)
              for p, s in zip(paths, shapes, strict=True)]
    rates, *out = arrays
    _WORKER_KERNEL.run(rates[start:stop], *(a[start:stop] for a in out))


def _to_hz(lam: np.ndarray) -> np.ndarray:
    return np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
