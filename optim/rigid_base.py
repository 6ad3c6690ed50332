"""The convex relaxation's model and statements: the excited body on a rigid base, with K
affine in the design variables, scaled so that eig(A(x)) = (f / f_ref)² (`optim.convex` states
its LMIs on it; `optim.certificate` re-checks its certificates in numpy)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from mountopt.model import units
from mountopt.model.presets import rigid_base
from mountopt.model.system import System, rate_basis, stiffness_matrix
from mountopt.optim.design import DesignProblem

SYM_RTOL = 1e-12  # relative asymmetry tolerated in a matrix before it enters an LMI
FEAS_RTOL = 1e-9  # numpy re-check of a design against a statement


@dataclass(frozen=True)
class Spectral:
    """side 'lower': the sum of the m lowest ω² ≥ t; 'upper': the m highest ω² ≤ t (rad²/s²)."""

    side: str
    m: int
    t: float
    n: int
    body: str = "engine"

    @property
    def rms_hz(self) -> float:
        return math.sqrt(self.t / self.m) / (2 * math.pi)

    @property
    def statement(self) -> str:
        op = ">=" if self.side == "lower" else "<="
        which = "lowest" if self.side == "lower" else "highest"
        if self.m == 1:
            return f"every {self.body} mode {op} {self.rms_hz:.4g} Hz"
        if self.m == self.n:
            return (f"sum of all {self.n} {self.body} omega^2 (trace) {op} {self.t:.6g} rad^2/s^2 "
                    f"(RMS frequency {op} {self.rms_hz:.4g} Hz)")
        return (f"sum of the {self.m} {which} {self.body} omega^2 {op} {self.t:.6g} rad^2/s^2 "
                f"(their RMS frequency {op} {self.rms_hz:.4g} Hz)")


@dataclass(frozen=True)
class ComplianceLMI:
    """fᵀ K_s⁻¹ f ≤ t on the rigid base, K_s the static stiffness."""

    load_case: str
    f: np.ndarray  # (n,) generalised load on the rigid-base DOFs (N, N·m)
    t: float  # J

    @property
    def statement(self) -> str:
        return (f"compliance {self.load_case} <= {units.to_n_mm(self.t):g} N.mm "
                "(Schur complement LMI)")


@dataclass(frozen=True)
class LinearRates:
    """c + g·k ≥ 0 in the variables k (N/m): a rate-ratio row max·rᵇ − rᵃ with r = r₀ + P k,
    so g = max·Pᵇ − Pᵃ, c = max·r₀ᵇ − r₀ᵃ. Exact for the declared problem (no rigid-base
    approximation: it is a statement about the rates alone)."""

    label: str
    g: np.ndarray  # (nv,)
    c: float  # N/m

    @property
    def statement(self) -> str:
        return f"{self.label} (linear in the rates)"

    def value(self, k) -> float:
        return float(self.c + self.g @ np.asarray(k, dtype=float))


def ratio_rows(dp: DesignProblem, c) -> list[LinearRates]:
    """The rows of a RateRatio constraint as LinearRates."""
    p, r0 = np.asarray(dp.rate_map, dtype=float), np.asarray(dp.base_rates, dtype=float)
    names = dp.system.elements
    out = []
    for a, b in c.rows(dp):
        ea, eb = names[a // 3].name, names[b // 3].name
        out.append(LinearRates(f"{ea}.{'uvw'[a % 3]} <= {c.max_ratio:g} x {eb}.{'uvw'[b % 3]}",
                               c.max_ratio * p[b] - p[a], float(c.max_ratio * r0[b] - r0[a])))
    return out


Statement = Spectral | ComplianceLMI | LinearRates


def spectral_statements(lo_hz, hi_hz, body: str = "engine") -> list[Spectral]:
    """The Ky Fan statements implied by per-DOF windows (module docstring), before pruning."""
    n = len(lo_hz)
    lo2 = np.sort((2 * np.pi * np.asarray(lo_hz, dtype=float)) ** 2)
    hi2 = np.sort((2 * np.pi * np.asarray(hi_hz, dtype=float)) ** 2)[::-1]
    out = []
    for m in range(1, n + 1):
        t = float(lo2[:m].sum())
        if t > 0 and not (m > 1 and t <= m * lo2[0] * (1 + 1e-12)):
            out.append(Spectral("lower", m, t, n, body))
        tu = float(hi2[:m].sum())
        if np.isfinite(tu) and not (m > 1 and tu >= m * hi2[0] * (1 - 1e-12)):
            out.append(Spectral("upper", m, tu, n, body))
    return out


def _symmetric(name: str, a: np.ndarray) -> np.ndarray:
    """Assert symmetry before a matrix enters a PSD constraint (cvxpy's `>>` would silently
    use the symmetric part), then return the exactly symmetric matrix."""
    a = np.asarray(a, dtype=float)
    scale = max(float(np.abs(a).max()), 1e-300)
    asym = float(np.abs(a - a.T).max())
    if asym > SYM_RTOL * scale:
        raise AssertionError(f"{name} is not symmetric (max |A - A^T| = {asym:.3g}, "
                             f"max |A| = {scale:.3g}): assembly bug")
    return 0.5 * (a + a.T)


class RigidBaseModel:
    """Everything the relaxation states, built from the declared problem.

    Two assemblies on purpose: the cvxpy side uses `rate_basis` (K = B diag(r) Bᵀ), the
    numpy checks (`k_matrix`) use `stiffness_matrix`, the plain element-by-element assembly.
    """

    def __init__(self, dp: DesignProblem, system: System | None = None):
        """system: the model the statements are made on; default the rigid base derived from
        the declared model (a benchmark may pass the declared coupled model itself)."""
        from mountopt.model.loads import static_ratios

        self.dp = dp
        declared = dp.system
        self.declared_is_rigid_base = len(declared.bodies) == 1
        if system is None:
            system = declared if self.declared_is_rigid_base else rigid_base(declared, dp.body)
        self.system: System = system
        self.body = dp.body
        self.n = self.system.n
        self.nv = len(dp.variables)
        self.mass = self.system.mass_matrix()
        self.chol = np.linalg.cholesky(self.mass)
        self.ratio = static_ratios(dp.problem)
        self.nominal = dp.baseline.astype(float)
        # scaling (methods.md): D = diag(M)^-1/2, Ms = D M D; R = D Ms^-1/2, Rᵀ M R = I
        d = np.diag(1.0 / np.sqrt(np.diag(self.mass)))
        ms = _symmetric("Ms", d @ self.mass @ d)
        w, v = np.linalg.eigh(ms)
        self.R = d @ (v @ np.diag(w ** -0.5) @ v.T)
        self.f_ref = dp.f_exc or self._mean_frequency(dp.start)
        self.w_ref2 = (2 * math.pi * self.f_ref) ** 2
        # affine pieces on the rigid base (cvxpy side): K(k) = K0 + Σ k_i K_i
        basis, labels = rate_basis(self.system)
        index = {e.name: i for i, e in enumerate(declared.elements)}
        rows = np.array([3 * index[name] + j for name, j in labels], dtype=int)
        base, pmap = dp.base_rates[rows], dp.rate_map[rows]
        sratio = np.array([self.ratio[name] for name, _ in labels])
        self.K0 = _symmetric("K0", (basis * base) @ basis.T)
        self.Ki = np.array([_symmetric(f"K[{v.name}]", (basis * pmap[:, i]) @ basis.T)
                            for i, v in enumerate(dp.variables)]).reshape(self.nv, self.n, self.n)
        self.Ks0 = _symmetric("Kstatic0", (basis * (sratio * base)) @ basis.T)
        self.Ksi = np.array([_symmetric(f"Kstatic[{v.name}]",
                                        (basis * (sratio * pmap[:, i])) @ basis.T)
                             for i, v in enumerate(dp.variables)]).reshape(self.nv, self.n, self.n)
        for i, ki in enumerate(self.Ki):
            if np.linalg.eigvalsh(ki).min() < -1e-9 * max(np.abs(ki).max(), 1e-300):
                raise AssertionError(f"K[{dp.variables[i].name}] is not PSD: rates must enter "
                                     "with positive ratios")
        self.active = np.array([np.abs(ki).max() > 0 for ki in self.Ki], dtype=bool)

    # ---- scaled data for cvxpy
    def scaled(self, kmat: np.ndarray, name: str) -> np.ndarray:
        return _symmetric(name, self.R.T @ kmat @ self.R / self.w_ref2)

    def a_pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """A(x) = A0 + Σ x_i A_i, eig(A) = (f/f_ref)², x = k / k_nominal."""
        a0 = self.scaled(self.K0, "A0")
        ai = np.array([self.scaled(self.nominal[i] * self.Ki[i], f"A[{i}]")
                       for i in range(self.nv)]).reshape(self.nv, self.n, self.n)
        return a0, ai

    # ---- independent numpy evaluation (element-by-element assembly)
    def rates_at(self, k) -> dict[str, np.ndarray]:
        rates = self.dp.rates(np.asarray(k, dtype=float))
        return {e.name: rates[e.name] for e in self.system.elements}

    def k_matrix(self, k, static: bool = False) -> np.ndarray:
        rates = self.rates_at(k)
        if static:
            rates = {name: self.ratio[name] * r for name, r in rates.items()}
        return stiffness_matrix(self.system, rates)

    def omega2(self, k) -> np.ndarray:
        return scipy.linalg.eigh(self.k_matrix(k), self.mass, eigvals_only=True)

    def frequencies_hz(self, k) -> np.ndarray:
        return np.sqrt(np.clip(self.omega2(k), 0.0, None)) / (2 * math.pi)

    def _mean_frequency(self, k) -> float:
        f = self.frequencies_hz(k)
        return float(np.exp(np.mean(np.log(f[f > 0]))))

    def affine(self, static: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(K(0), [∂K/∂k_i]) from the numpy assembly: K is affine in k, so differences are
        exact up to round-off."""
        zero = np.zeros(self.nv)
        k0 = self.k_matrix(zero, static)
        parts = []
        for i in range(self.nv):
            e = zero.copy()
            e[i] = self.nominal[i]
            parts.append((self.k_matrix(e, static) - k0) / self.nominal[i])
        return k0, np.array(parts).reshape(self.nv, self.n, self.n)

    def load_vectors(self) -> dict[str, np.ndarray]:
        from mountopt.model.loads import load_vectors

        problem = dataclasses.replace(self.dp.problem, system=self.system)
        return load_vectors(problem)

    def meets(self, k, statements, rtol: float = FEAS_RTOL) -> tuple[bool, list[dict]]:
        """Numpy re-check of a design against the statements (eigenvalues, linear solves)."""
        lam = np.sort(self.omega2(k))
        rows, ok = [], True
        for s in statements:
            if isinstance(s, Spectral):
                v = float(lam[: s.m].sum() if s.side == "lower" else lam[::-1][: s.m].sum())
                good = v >= s.t * (1 - rtol) if s.side == "lower" else v <= s.t * (1 + rtol)
            elif isinstance(s, LinearRates):
                v = s.value(k)
                good = v >= -rtol * (abs(s.c) + float(np.abs(s.g) @ np.abs(k)))
            else:
                ks = self.k_matrix(k, static=True)
                v = float(s.f @ np.linalg.solve(ks, s.f))
                good = v <= s.t * (1 + rtol)
            limit = 0.0 if isinstance(s, LinearRates) else s.t
            rows.append({"statement": s.statement, "value": v, "limit": limit, "met": bool(good)})
            ok = ok and good
        return ok, rows
