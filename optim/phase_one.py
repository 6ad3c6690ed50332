"""Phase 1 of a side case: rates in the box whose tracked eigenvalues meet the case's bounds.

A least squares on the numpy eigenvalues puts IPOPT's start on the case's side of the band,
with consistent eigenpairs, responses and deflections; where it stops at a stationary point
of the violation with violation left, the case is locally infeasible and IPOPT is not run on
it (`PhaseOne.infeasible`). A mixin of `optim.ipopt.IpoptFormulation`: it reads the
formulation's design problem, mass matrix, reference frequency and column order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mountopt.optim.cases import SideCase
from mountopt.optim.design import rate_box

PHASE_ONE_MAX_EVALUATIONS = (100, 400)  # first run, then one more if still unsettled
# A case whose phase 1 stops at a stationary point of the violation (first-order optimality
# ≤ PHASE_ONE_STATIONARY × cost) with a log-violation above PHASE_ONE_INFEASIBLE left is
# locally infeasible: IPOPT is not run on it (see PhaseOne).
PHASE_ONE_INFEASIBLE = 0.01
PHASE_ONE_STATIONARY = 1e-2


@dataclass
class PhaseOne:
    """Outcome of phase 1 for one case: rates k, the largest log-violation of the case's
    eigenvalue bounds left there (0: all met) and whether the least squares stopped at a
    stationary point of the violation.

    A stationary point with violation left means no nearby rates in the box meet even the
    eigenvalue bounds, a relaxation of the case. That is a local verdict, as IPOPT's own
    "Infeasible_Problem_Detected" is (its restoration phase also ends at a stationary point
    of the infeasibility); tests/test_parallel.py checks that the two agree.
    """

    k: np.ndarray
    violation: float = 0.0
    stationary: bool = False
    start: np.ndarray | None = None  # where the least squares started

    @property
    def infeasible(self) -> bool:
        return self.violation > PHASE_ONE_INFEASIBLE and self.stationary


class PhaseOneFit:
    """Phase 1 methods of a formulation (self.dp, self.mass, self.w_ref2, self._column_order)."""

    def phase_one(self, case: SideCase, k0: np.ndarray, lower=None, upper=None) -> np.ndarray:
        """Rates in the box whose tracked eigenvalues meet the case's bounds, from k0
        (see phase_one_fit)."""
        return self.phase_one_fit(case, k0, lower, upper).k

    def phase_one_fit(self, case: SideCase, k0: np.ndarray, lower=None, upper=None) -> PhaseOne:
        """Phase 1 from k0; if that stops infeasible, from the declared start and from the
        box's log-centre too: the first that meets the bounds, else the least violating. A
        start far from the declared one (a repeated solve) may not reach a side that is
        reachable: on the paper case, "1 below" with raised lower bounds from a perturbed
        start."""
        lo, hi = rate_box(self.dp, lower, upper)
        tried: list[PhaseOne] = []
        for k in (k0, self.dp.start, np.sqrt(lo * np.maximum(hi, lo))):
            k = np.clip(k, lo, np.maximum(hi, lo))
            if any(np.allclose(k, t.start, rtol=1e-9, atol=0) for t in tried):
                continue
            fit = self.phase_one_from(case, k, lower, upper)
            fit.start = k
            if not fit.infeasible:
                return fit
            tried.append(fit)
        return min(tried, key=lambda t: t.violation)

    def phase_one_from(self, case: SideCase, k0: np.ndarray, lower=None, upper=None) -> PhaseOne:
        """Rates in the box whose tracked eigenvalues meet the case's bounds, from k0.

        Least squares on the log-violations log(lo/μ)₊ + log(μ/hi)₊ of the bounded pairs in
        log-rates, on the numpy model: μ from eigh, ∂μ/∂kᵢ = Σₑ Tₑᵢ (bₑᵀφ)² / ω_ref² in closed
        form, each pair tracked by MAC against the previous evaluation (methods.md). IPOPT then
        starts on the case's side with consistent eigenpairs, responses and deflections instead
        of eigenvalues clipped into the bounds, which takes it far fewer iterations to the same
        designs. Gives the least-violating point
        found (k0 itself if it already meets the bounds) and the violation left there.
        """
        import scipy.linalg
        from scipy.optimize import least_squares, linear_sum_assignment

        dp = self.dp
        lo_k, hi_k = rate_box(dp, lower, upper)
        cols = sorted(case.mu_bounds)
        if not cols or dp.geometry or self.dynamic:
            # with dynamic rates the eigenvalues of the nominal K are not the modes' (no
            # verdict from them): IPOPT's own restoration brings the start onto the side
            return PhaseOne(k0)
        bounds = np.array([case.mu_bounds[j] for j in cols])
        B, T = dp.basis, dp.rate_map
        system0 = dp.system_at(k0)
        from mountopt.model.modal import solve_modes

        modes0 = solve_modes(system0)
        order = self._column_order(system0, modes0)
        state = {"ref": modes0.shapes[:, [order[j] for j in cols]]}

        def evaluate(z):
            lam, phi = scipy.linalg.eigh(dp.stiffness(np.exp(z)), self.mass)
            mac = np.abs(state["ref"].T @ self.mass @ phi)
            _, idx = linear_sum_assignment(-mac)
            state.update(ref=phi[:, idx], mu=lam[idx] / self.w_ref2)
            return state["mu"], phi[:, idx]

        z_lo, z_hi = np.log(lo_k), np.log(np.maximum(hi_k, lo_k))
        z0 = np.clip(np.log(k0), z_lo, z_hi)
        free = z_hi - z_lo > 1e-12  # a variable fixed by its box (lower = upper) stays put

        def full(zf):
            z = z0.copy()
            z[free] = zf
            return z

        def residual(zf):
            mu, _ = evaluate(full(zf))
            mu = np.maximum(mu, 1e-300)
            return (np.log(np.maximum(bounds[:, 0] / mu, 1.0))
                    + np.log(np.maximum(mu / bounds[:, 1], 1.0)))

        def jacobian(zf):
            mu, phi = np.maximum(state["mu"], 1e-300), state["ref"]
            dmu = ((B.T @ phi) ** 2).T @ T * np.exp(full(zf)) / self.w_ref2  # (pairs, nv)
            sign = np.where(mu < bounds[:, 0], -1.0, np.where(mu > bounds[:, 1], 1.0, 0.0))
            return (sign[:, None] * dmu / mu[:, None])[:, free]

        if not free.any():
            return PhaseOne(np.exp(z0), float(np.max(residual(z0[free]))))
        if not np.any(residual(z0[free])):
            return PhaseOne(np.exp(z0))
        span = z_hi[free] - z_lo[free]
        inside = np.clip(z0[free], z_lo[free] + 1e-9 * span, z_hi[free] - 1e-9 * span)
        result = PhaseOne(np.exp(z0))
        for budget in PHASE_ONE_MAX_EVALUATIONS:  # more only while a verdict is unsettled
            try:
                fit = least_squares(residual, inside, jac=jacobian,
                                    bounds=(z_lo[free], z_hi[free]), method="trf",
                                    max_nfev=budget)
            except (ValueError, np.linalg.LinAlgError):  # only a start: never fail a solve
                return result
            result = PhaseOne(np.exp(full(fit.x)), float(np.max(fit.fun, initial=0.0)),
                              bool(fit.optimality <= PHASE_ONE_STATIONARY * fit.cost))
            if result.violation <= PHASE_ONE_INFEASIBLE or result.stationary:
                break
            inside = fit.x
        return result
