"""Batched static load cases: K_s(k) u = F for N rate vectors at once (sweeps, Monte Carlo).

The static stiffness is linear in the rates, K_s(k) = B diag(k ∘ s) Bᵀ with s each rate's
static ratio (`model.loads.static_axis_ratios`: per axis, a dynamic table's 0 Hz scale), so
every design's K_s is one row of a matrix product (N × 3E) @ (3E × n²), and all load cases
of all designs are one stacked `np.linalg.solve` on (N, n, n) with the cases as right-hand
sides. Element deflections are Bᵀu (the rows of Bᵀ are
the local-axis deflection maps, `model.system.rate_basis`).

Loads: F = m·g·accel_g + the case's own forces and moments (`model.loads.load_vectors`). A mass
factor on the loaded body scales only its m·g·accel_g part, F(s) = F + (s − 1)·F_g, F_g found
exactly as the difference of the load vectors at twice and once the body's mass (F is affine
in the mass).

The per-design checks of `model.loads.static_solve` (a singular stiffness, the solve's
residual) are not repeated: the nominal design is solved there first (a caller's job).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from mountopt.model.loads import load_vectors, static_axis_ratios
from mountopt.model.system import rate_basis

DEFAULT_CHUNK = 2048


class BatchStatic:
    """Static displacements, element deflections and static work of N designs of a problem."""

    def __init__(self, problem, chunk_size: int = DEFAULT_CHUNK):
        system = problem.system
        basis, labels = rate_basis(system)
        n, self.n_rates = system.n, basis.shape[1]
        self.n, self.chunk_size = n, int(chunk_size)
        ratio = static_axis_ratios(problem)  # per axis: a dynamic table's 0 Hz scale
        self.static_ratio = np.array([ratio[e][j] for e, j in labels], dtype=float)
        self.labels = labels
        self.maps = np.ascontiguousarray(basis)  # (n, 3E): deflections = u @ maps
        self.vec_basis = np.einsum("ip,jp->pij", basis, basis).reshape(self.n_rates, n * n)
        loads = load_vectors(problem)
        self.cases = list(loads)
        self.loads = np.array([loads[c] for c in self.cases]).reshape(len(self.cases), n)
        self.load_body = problem.spec.load_cases.body
        self.load_body_index = [b.name for b in system.bodies].index(self.load_body)
        self.gravity_loads = self._gravity_loads(problem, loads)

    def _gravity_loads(self, problem, loads) -> np.ndarray:
        """(cases, n): the part of each load vector proportional to the loaded body's mass."""
        system = problem.system
        body = system.body(self.load_body)
        heavier = dataclasses.replace(body, mass=2.0 * body.mass)
        doubled = system.__class__(tuple(heavier if b.name == body.name else b
                                         for b in system.bodies), system.elements,
                                   system.name, system.meta)
        twice = load_vectors(dataclasses.replace(problem, system=doubled))
        return np.array([twice[c] - loads[c] for c in self.cases]).reshape(len(self.cases),
                                                                          self.n)

    def _check(self, rates) -> np.ndarray:
        r = np.atleast_2d(np.asarray(rates, dtype=float))
        if r.ndim != 2 or r.shape[1] != self.n_rates:
            raise ValueError(f"rates of shape {np.shape(rates)}: expected (N, {self.n_rates}) "
                             "in N/m, columns as rate_basis")
        return r

    def displacements(self, rates, load_mass_factor=None) -> np.ndarray:
        """u (N, cases, n) in m: the dynamic rates (N/m) × static ratios, loads of every case;
        load_mass_factor (N,) scales the loaded body's mass (None: as declared)."""
        r = self._check(rates)
        n_rows, n, c = len(r), self.n, len(self.cases)
        out = np.empty((n_rows, c, n))
        if c == 0:
            return out
        for i in range(0, n_rows, self.chunk_size):
            s = slice(i, i + self.chunk_size)
            k = ((r[s] * self.static_ratio) @ self.vec_basis).reshape(-1, n, n)
            f = np.broadcast_to(self.loads, (len(k), c, n))
            if load_mass_factor is not None:
                extra = np.asarray(load_mass_factor, dtype=float)[s] - 1.0
                f = f + extra[:, None, None] * self.gravity_loads
            out[s] = np.linalg.solve(k, f.transpose(0, 2, 1)).transpose(0, 2, 1)
        return out

    def deflections(self, u) -> np.ndarray:
        """Local element deflections (N, cases, 3E) in m from displacements u (N, cases, n)."""
        return u @ self.maps

    def work(self, u, load_mass_factor=None) -> np.ndarray:
        """Static work fᵀu (N, cases) in J."""
        f = self.loads[None]
        if load_mass_factor is not None:
            extra = np.asarray(load_mass_factor, dtype=float) - 1.0
            f = f + extra[:, None, None] * self.gravity_loads
        return np.einsum("ncj,ncj->nc", np.broadcast_to(f, u.shape), u)
