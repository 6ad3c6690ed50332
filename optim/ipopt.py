"""CasADi + IPOPT formulation of the declared design problem.

Scaling (methods.md): D = diag(M)^-½, Ms = D M D, Ks = D K D / ω_ref² with ω_ref = 2π f_exc
(or a mean start frequency), rates x = k / k_baseline. Eigenvalues μ of (Ks, Ms) are (f/f_ref)².

Blocks of variables, each added only when a constraint or objective term needs it:
- rates x (and mount positions / angles, which make K nonlinear);
- eigenpairs in the square diagonal form Φᵀ Ks Φ = diag(μ), Φᵀ Ms Φ = I (all n pairs; a subset
  would only give Ritz values), started from the numpy modal analysis, so each pair keeps its
  identity by continuity (methods.md: the only robust form for mode-specific constraints);
- with dynamic (frequency-dependent) rates, one pair per tracked mode on K at its own
  frequency, K(f_j) φ_j = (2πf_j)² M φ_j, φ_jᵀMφ_j = 1 (optim.dynamic_nlp says why), and the
  responses with K*(ω) at each order's frequency;
- per engine order at idle the real 2n form [[A, −B], [B, A]] [Yr; Yi] = [Gr; Gi] of
  (K + iH − ω²M + iωC) X = F, with C also holding modal damping Ms Φ diag(2ζ√μ) Φᵀ Ms;
- per load case the static solve K_static u = F as equality constraints (never |K⁻¹|).

Band exclusions and subsystem separations are not convex: each side is a case, the cases differ
only in variable / constraint bounds, so the NLP is built once and re-solved per case.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from mountopt.model import units
from mountopt.model.system import assemble, casadi_ops, element_deflection_map
from mountopt.optim.cases import SideCase, separation_block, side_cases, weyl_screen
from mountopt.optim.constraints import (
    MODES,
    RESPONSE,
    STATIC,
    Compliance,
    Constraint,
    Decoupling,
    Deflection,
    DsrMax,
    RateRatio,
    Rotation,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import (
    DesignProblem,
    body_modes,
    identify,
    modes_of,
    rate_box,
    start_modes,
)
from mountopt.optim.ipopt_derivatives import ClosedFormDerivatives, _NotAffine
from mountopt.optim.objective import (
    durability_cases,
    mount_names,
    objective_refs,
    objective_terms,
)
from mountopt.optim.phase_one import PhaseOneFit
from mountopt.optim.result import CaseSolve, Status

MAX_CASES = 128
# MUMPS's threshold pivoting (IPOPT's default pivtol 1e-6) is a large share of each cold
# iteration; with 0, IPOPT raises the tolerance by itself, up to mumps_pivtolmax, whenever a
# solve comes back inaccurate (tests/bench/bench_suite.py compares the two).
MUMPS_PIVTOL = 0.0
WARM_OPTIONS = {  # IPOPT's warm start from a previous primal-dual solution
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-8,
    "ipopt.warm_start_mult_bound_push": 1e-8,
    "ipopt.mu_init": 1e-5,
    # near a solution (small μ) the KKT system is ill-conditioned: warm steps need threshold
    # pivoting
    "ipopt.mumps_pivtol": 1e-6,
}
WARM_MAX_ITER = 80  # a warm step needing more is not a small one: it stops (Pareto) or is
# solved cold (new bounds)
ENVELOPE = "deflection envelope"  # g block name of the Pareto ε-constraint
SQUARE_MAX_DOF = 8  # larger coupled models track only the constrained pairs (_eigen_form)
SUBSET_ORTHOGONALITY = 0.1  # |φ_aᵀMφ_b| bound between tracked pairs of the subset form
LABEL_MARGIN = 1e-3  # KEF fraction by which a label assignment must beat its 2-swap
IDENTITY_SHARE = 0.5  # a tracked pair keeps at least this energy share in the excited body
POSITION_SCALE_M = 0.01  # position variables in cm
ANGLE_SCALE_RAD = 0.1

# IPOPT's return_status in the shared vocabulary (optim.result.Status)
IPOPT_STATUS = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.OPTIMAL_INACCURATE,
    "Feasible_Point_Found": Status.OPTIMAL_INACCURATE,
    # IPOPT converged to a point of locally minimal infeasibility: other starts may succeed
    "Infeasible_Problem_Detected": Status.LOCALLY_INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.LIMIT,
    "Maximum_CpuTime_Exceeded": Status.LIMIT,
    "Maximum_WallTime_Exceeded": Status.LIMIT,
}


def ipopt_status(return_status: str) -> Status:
    return IPOPT_STATUS.get(return_status, Status.ERROR)


def _zeros(*shape):
    import casadi as ca

    return ca.MX.zeros(*shape)  # a matrix graph: the eigen-block derivatives are closed-form


@dataclass
class Block:
    start: int
    size: int
    lower: np.ndarray
    upper: np.ndarray

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)


class IpoptFormulation(ClosedFormDerivatives, PhaseOneFit):
    """The NLP of one design problem structure, built once, solved for any bounds and start."""

    def __init__(self, dp: DesignProblem, constraints: list[Constraint] | None = None, *,
                 envelope: bool = False):
        """envelope: add a constraint block holding every mount deflection of every load case
        (mm, bounds ±∞ until a caller sets them: the ε of the Pareto front)."""
        import casadi as ca

        self.envelope = envelope
        t0 = time.perf_counter()
        self.ca = ca
        self.dp = dp
        self.constraints = declared_constraints(dp) if constraints is None else constraints
        self.terms = dict(dp.spec.weights)
        self.system = dp.system
        self.n = self.system.n
        from mountopt.model.dynamic_rates import has_dynamic

        self.dynamic = has_dynamic(self.system)  # per-mode K(f_j) (optim.dynamic_nlp)
        self._start_system, self._start_modes = start_modes(dp)
        self._scales()
        self.tracked = identify(self._start_system, self._start_modes, dp.body)
        self.body_pairs = body_modes(self._start_modes, dp.body)
        self._x_parts, self._blocks = [], {}
        self._bilinear: list[dict] = []  # blocks M(x)·y − b with M affine in the rates
        self._harmonic_sources: dict[str, tuple] = {}  # response block → (problem, rpm, order)
        self._g_parts, self._g_lb, self._g_ub, self._g_index = [], [], [], {}
        self.case_wall_s: dict[str, float] = {}  # last IPOPT time of each case (scheduling)
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # ------------------------------------------------------------------ scaling & blocks

    def _scales(self):
        dp = self.dp
        mass = self.system.mass_matrix()
        self.mass = mass
        self.D = np.diag(1.0 / np.sqrt(np.diag(mass)))
        self.Ms = self.D @ mass @ self.D
        f_ref = dp.f_exc
        if not f_ref:
            f = self._start_modes.frequencies_hz
            f_ref = float(np.exp(np.mean(np.log(f[f > 0]))))
        self.f_ref = f_ref
        self.w_ref2 = (2 * math.pi * f_ref) ** 2
        self.nominal = dp.baseline

    def _var(self, name: str, size: int, lower, upper):
        sym = self.ca.MX.sym(name, size)
        start = sum(b.size for b in self._blocks.values())
        self._blocks[name] = Block(start, size, np.broadcast_to(lower, size).astype(float).copy(),
                                   np.broadcast_to(upper, size).astype(float).copy())
        self._x_parts.append(sym)
        return sym

    def _con(self, name: str, expr, lower, upper):
        ca = self.ca
        expr = ca.vec(expr)
        start = sum(len(lb) for lb in self._g_lb)
        size = expr.shape[0]
        self._g_index[name] = slice(start, start + size)
        self._g_parts.append(expr)
        self._g_lb.append(np.broadcast_to(lower, size).astype(float).copy())
        self._g_ub.append(np.broadcast_to(upper, size).astype(float).copy())

    # ---------------------------------------------------------------------------- model

    def _needs(self):
        """Which blocks the constraints (their `needs`) and the objective terms ask for."""
        needs = set().union(*(c.needs for c in self.constraints))
        eig = MODES in needs or "decoupling" in self.terms
        harmonic = RESPONSE in needs or any(
            t in self.terms for t in ("dsr_idle", "dsr_band", "mount_force_peak",
                                      "mount_force_sum"))
        zeta = self.dp.problem.inputs.damping.modal_ratio
        eig = eig or (harmonic and zeta > 0)
        static = STATIC in needs or any(
            t in self.terms for t in ("deflection_total", "deflection_max")) or self.envelope
        return eig, harmonic, static, zeta

    def _build(self):
        ca, dp, n = self.ca, self.dp, self.n
        ops = casadi_ops()
        nv = len(dp.variables)
        x = self._var("rates", nv, dp.lower / self.nominal, dp.upper / self.nominal)
        k = self.nominal * x
        r = dp.rate_vector(k)
        self.rate_vector_expr = r  # the ratio limits are linear rows in it
        rates = {e.name: r[3 * i: 3 * i + 3] for i, e in enumerate(self.system.elements)}
        self.points, self.angles = {}, {}
        for gv in dp.geometry:
            scale = POSITION_SCALE_M if gv.kind == "position" else ANGLE_SCALE_RAD
            s = self._var(gv.name, 3, (gv.lower - gv.start) / scale, (gv.upper - gv.start) / scale)
            value = [gv.start[i] + scale * s[i] for i in range(3)]
            (self.points if gv.kind == "position" else self.angles)[gv.element] = value
        geometry = {"points": self.points, "angles": self.angles}
        K = assemble(self.system, rates, ops=ops, **geometry)
        Ks = self._structural(self.D @ K @ self.D / self.w_ref2)
        self.rates_expr, self.geometry_expr = rates, geometry
        eig, harmonic, static, zeta = self._needs()
        sym = {"x": x}
        self.eigen_form = self._eigen_form(eig, harmonic, zeta)
        if eig and self.eigen_form == "square":
            self.pair_columns = list(range(n))
            phi = self._var("phi", n * n, -np.inf, np.inf)
            mu = self._var("mu", n, 0.0, np.inf)
            Phi = ca.reshape(phi, n, n)
            iu = np.triu_indices(n)
            flat = (iu[1] * n + iu[0]).tolist()  # column-major index of the upper triangle
            self._con("eig_k", ca.vec(Phi.T @ Ks @ Phi - ca.diag(mu))[flat], 0.0, 0.0)
            self._con("eig_m", ca.vec(Phi.T @ self.Ms @ Phi - np.eye(n))[flat], 0.0, 0.0)
            sym.update(Phi=Phi, mu=mu)
            self._Ks = Ks
            self._identity_constraints(Phi)
        elif eig:
            sym.update(self._subset_block(Ks))
            self._identity_constraints(sym["Phi"])
        if harmonic:
            sym.update(self._harmonic_block(rates, geometry, Ks, sym, zeta, ops))
        if static:
            sym.update(self._static_block(rates, geometry, ops))
            if self.envelope:
                d = ca.vertcat(*self._durability_deflections(sym))
                self._con(ENVELOPE, units.to_mm(d), -np.inf, np.inf)
        self._mode_constraints(sym)
        objective, self.term_exprs = self._objective(sym, k)
        X = ca.vertcat(*self._x_parts)
        G = ca.vertcat(*self._g_parts) if self._g_parts else _zeros(0, 1)
        self.sym = sym
        self.X = X
        self.objective_expr = objective
        self.lbg = np.concatenate(self._g_lb) if self._g_lb else np.zeros(0)
        self.ubg = np.concatenate(self._g_ub) if self._g_ub else np.zeros(0)
        self.lbx = np.concatenate([b.lower for b in self._blocks.values()])
        self.ubx = np.concatenate([b.upper for b in self._blocks.values()])
        self.term_function = ca.Function("terms", [X], list(self.term_exprs.values()))
        self.g_function = ca.Function("g", [X], [G])
        opts = dp.spec.solver
        options = {
            "ipopt.tol": opts.tol,
            "ipopt.max_iter": opts.max_iter,
            "ipopt.print_level": opts.print_level,
            "ipopt.sb": "yes",
            "ipopt.mu_strategy": "adaptive",
            # The NLP is scaled already (Jacobi and ω_ref², rates / nominal): MUMPS's own
            # permuting and row/column scaling at each factorisation would only cost time.
            "ipopt.mumps_permuting_scaling": 0,
            "ipopt.mumps_scaling": 0,
            # free rows (the envelope's, bounds ±∞ until ε is set) need 2×2 pivots, which only
            # threshold pivoting finds
            "ipopt.mumps_pivtol": 1e-6 if self.envelope else MUMPS_PIVTOL,
            "print_time": False,
            # the square form's Hessian and Jacobian are SX already (expanding the rest costs
            # more); the subset form evaluates fastest as SX
            "expand": self.eigen_form == "subset",
        }
        nlp = {"x": X, "f": objective, "g": G}
        if self._bilinear and self.eigen_form != "square" and not dp.geometry and zeta == 0 \
                and not self.dynamic:  # K(f_j), K*(ω) are not the affine matrices it takes
            try:
                derivatives = self._bilinear_derivatives(X, objective, G)
                nlp = derivatives.pop("nlp")  # g with the same affine matrices, on SX
                options.update(derivatives)
            except _NotAffine:  # a matrix not affine in the rates: CasADi differentiates
                pass
        if self.eigen_form == "square":
            options["hess_lag"] = self._hessian_of_lagrangian(X, objective)
            options["jac_g"] = self._scalar_jacobian(X, G)
        self._nlp, self._options = nlp, options
        self.solver = ca.nlpsol("mounts", "ipopt", self._nlp, options)

    @cached_property
    def warm_solver(self):
        """The same NLP with IPOPT's warm start (primal and dual start, small barrier): for a
        continuation whose previous solution is close (Pareto ε steps, new bounds). Built on
        first use, from the cold solver's derivative functions (not differentiated again)."""
        # the derivative functions of the cold solver, not built (differentiated) again
        derivatives = {opt: self.solver.get_function(fn) for opt, fn in
                       (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"),
                        ("grad_f", "nlp_grad_f"))}
        options = dict(self._options, **derivatives, **WARM_OPTIONS, **{
            "ipopt.max_iter": min(self.dp.spec.solver.max_iter, WARM_MAX_ITER),
        })
        return self.ca.nlpsol("mounts_warm", "ipopt", self._nlp, options)


    def polish_solver(self, x0: np.ndarray):
        """The cold solver with the objective scaled to about 1 at x0: IPOPT's tol is absolute
        on the scaled NLP, and at a DSR notch the objective is 1e-5 (its square), so the
        unscaled solver stops 1e-4 short of the optimum it polishes. Built once per power of
        ten, from the cold solver's derivative functions (not differentiated again)."""
        f0 = float(self._f_function(x0))
        exponent = int(np.clip(-np.floor(np.log10(max(abs(f0), 1e-300))), 0, 12))
        if exponent == 0:
            return self.solver
        cache = self.__dict__.setdefault("_polish_solvers", {})
        if exponent not in cache:
            derivatives = {opt: self.solver.get_function(fn) for opt, fn in
                           (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"),
                            ("grad_f", "nlp_grad_f"))}
            options = dict(self._options, **derivatives,
                           **{"ipopt.obj_scaling_factor": 10.0**exponent})
            cache[exponent] = self.ca.nlpsol(f"mounts_polish_{exponent}", "ipopt", self._nlp,
                                             options)
        return cache[exponent]

    @cached_property
    def _f_function(self):
        return self.ca.Function("f", [self.X], [self.objective_expr])

    def _eigen_form(self, eig, harmonic, zeta) -> str:
        """'square' (all n pairs, ΦᵀKΦ = Λ, ΦᵀMΦ = I) or 'subset' (tracked pairs only).

        The square form is the robust one of methods.md, but its KKT system is dense in the
        n² eigenvector entries, which makes each iteration slow at n = 16. On a
        coupled model only the excited body's pairs (and those a separation names) carry
        constraints, so they alone are variables there: K φ = λ M φ, φᵀMφ = 1 per pair, and
        |φ_aᵀ M φ_b| ≤ 0.1 between pairs, which rules out the collapse of two pairs onto one
        eigenvector that methods.md warns of (exact eigenvectors are M-orthogonal, so the
        bound is inactive at every true solution). Modal damping needs the whole basis.
        """
        choice = self.dp.spec.solver.eigen_form
        if not eig:
            return "none"
        if self.dynamic:
            if harmonic and zeta > 0:
                raise self.dp.problem.error(
                    "damping.modal_ratio", zeta,
                    "0 with dynamic (frequency-dependent) rates: modal damping needs the whole "
                    "M-orthogonal basis of one K, which self-consistent modes are not")
            return "subset"  # per mode on K(f_j): the square form has one K for all pairs
        if choice != "auto":
            return choice
        if (harmonic and zeta > 0) or self.n <= SQUARE_MAX_DOF:
            return "square"
        return "subset"

    def _tracked_columns(self) -> list[int]:
        """Start modes carried as eigenpairs in the subset form."""
        cols = set(self.body_pairs)
        for c in self.constraints:
            if isinstance(c, Separation):
                cols |= set(modes_of(self._start_modes, c.other))
        return sorted(cols)

    def _subset_block(self, Ks) -> dict:
        ca, n = self.ca, self.n
        cols = self._tracked_columns()
        self.pair_columns = cols
        m = len(cols)
        phi = self._var("phi", n * m, -np.inf, np.inf)
        mu = self._var("mu", m, 0.0, np.inf)
        P = ca.reshape(phi, n, m)
        if self.dynamic:  # each pair on K(f_j) at its own frequency (optim.dynamic_nlp)
            self._con("eig_r", ca.vertcat(*[
                self._dynamic_Ks(self.f_ref * ca.sqrt(mu[i])) @ P[:, i]
                - self.Ms @ P[:, i] * mu[i] for i in range(m)]), 0.0, 0.0)
        else:
            self._con("eig_r", ca.vec(Ks @ P - self.Ms @ P @ ca.diag(mu)), 0.0, 0.0)
            self._bilinear.append({"kind": "eig", "rows": "eig_r", "K": Ks})
        gram = P.T @ self.Ms @ P
        self._con("eig_n", ca.diag(gram), 1.0, 1.0)
        if m > 1:
            iu = np.triu_indices(m, 1)
            self._con("eig_o", ca.vec(gram)[(iu[1] * m + iu[0]).tolist()],
                      -SUBSET_ORTHOGONALITY, SUBSET_ORTHOGONALITY)
        # full-size views: column j of Phi is start mode j (zero when it is not tracked)
        zero = _zeros(n, 1)
        Phi = ca.horzcat(*[P[:, cols.index(j)] if j in cols else zero for j in range(n)])
        mu_full = ca.vertcat(*[mu[cols.index(j)] if j in cols else _zeros(1, 1)
                               for j in range(n)])
        return {"Phi": Phi, "mu": mu_full}

    def _dynamic_Ks(self, f):
        """Scaled K(f) = Re K*(f) at a CasADi frequency f (Hz): each element's rates times
        its law's Re K*(f)/k (optim.dynamic_nlp)."""
        from mountopt.optim.dynamic_nlp import element_real_factor

        rates = {e.name: self.rates_expr[e.name] * element_real_factor(e, f)
                 for e in self.system.elements}
        K = assemble(self.system, rates, ops=casadi_ops(), **self.geometry_expr)
        return self._structural(self.D @ K @ self.D / self.w_ref2)

    def _dynamic_matrices(self, omega: float, Cs):
        """(Ks, Hs, Cs) of the response at a known ω with K*(ω) per element: the rates times
        Re and Im of each element's K*(f)/k (1 + iη for a constant element)."""
        from mountopt.optim.dynamic_nlp import element_complex_factor

        ops, f = casadi_ops(), omega / (2 * math.pi)
        fac = {e.name: element_complex_factor(e, f) for e in self.system.elements}
        re = {e.name: self.rates_expr[e.name] * fac[e.name].real for e in self.system.elements}
        im = {e.name: self.rates_expr[e.name] * fac[e.name].imag for e in self.system.elements}
        K = assemble(self.system, re, ops=ops, **self.geometry_expr)
        H = assemble(self.system, im, ops=ops, **self.geometry_expr)
        return (self._structural(self.D @ K @ self.D / self.w_ref2),
                self.D @ H @ self.D / self.w_ref2, Cs)

    def _mu_index(self, j: int) -> int:
        """Position in the variable vector of the eigenvalue of start mode j."""
        return self._blocks["mu"].start + self.pair_columns.index(j)

    def _structural(self, Ks):
        """Ks projected on its structural sparsity (DOF pairs some element couples), so the
        eigen block's Jacobian and Hessian carry no structural zeros. Dense with geometry
        variables (moving a mount can couple new DOF pairs)."""
        if self.dp.geometry:
            return Ks
        B = np.abs(self.dp.basis)
        pattern = (B @ B.T > 0) | (self.Ms != 0)
        rows, cols = np.nonzero(pattern.T)  # column-major (CCS) order
        sp = self.ca.Sparsity.triplet(self.n, self.n, cols.tolist(), rows.tolist())
        self._Ms_sparse = self.ca.DM(sp, self.Ms.T[pattern.T].tolist())
        return self.ca.project(Ks, sp)

    def _identity_constraints(self, Phi):
        """Each tracked pair keeps most of its kinetic energy in the excited body (≥ 50 %).

        Without this the square eigenpair form may satisfy a window by letting the tracked pair
        become another eigenpair (an engine window met by a wheel-hop eigenvector).
        """
        rows = [i for i, lab in enumerate(self.system.dof_labels)
                if lab.split(".")[0] == self.dp.body]
        if len(rows) == self.n or not self.body_pairs:
            return
        Ms_rows = self.Ms[rows, :]
        share = self.ca.vertcat(*[
            self.ca.sum1(Phi[rows, j] * (Ms_rows @ Phi[:, j])) for j in self.body_pairs])
        self._con("identity", share, IDENTITY_SHARE, np.inf)

    def _harmonic_block(self, rates, geometry, Ks, sym, zeta, ops):
        """Real 2n form of the forced response at idle, one block per engine order; with a
        dsr_band term also at every speed of its grid (`model.conditions`, SOLVER_STEP apart),
        each condition with its own forces."""
        from mountopt.model.conditions import (
            SOLVER_STEP,
            band_conditions,
            band_grid,
            condition_problem,
        )
        from mountopt.model.response import dsr_row

        ca, n, dp = self.ca, self.n, self.dp
        problem = dp.problem
        rpm = problem.spec.excitation.idle_rpm
        eta = {e.name: e.loss_factor for e in self.system.elements if e.loss_factor}
        H = assemble(self.system, {name: eta[name] * rates[name] for name in eta}, ops=ops,
                     **geometry) if eta else _zeros(n, n)
        damp = {e.name: e.damping for e in self.system.elements if any(e.damping)}
        C = assemble(self.system, damp, ops=ops, **geometry) if damp else _zeros(n, n)
        Hs = self.D @ H @ self.D / self.w_ref2
        Cs = self.D @ C @ self.D / math.sqrt(self.w_ref2)
        if zeta > 0:
            Phi, mu = sym["Phi"], sym["mu"]
            Cs = Cs + self.Ms @ Phi @ ca.diag(2 * zeta * ca.sqrt(mu)) @ Phi.T @ self.Ms
        row = dsr_row(problem) if problem.spec.dsr is not None else None
        matrices = (Ks, Hs, Cs)
        orders = self._speed_blocks(problem, rpm, "harmonic", matrices)
        band = []
        if "dsr_band" in self.terms:
            for c in band_conditions(problem):
                cp = condition_problem(problem, c)
                for r in band_grid(c.rpm, SOLVER_STEP):
                    band.append(self._speed_blocks(cp, float(r), f"band_{len(band)}", matrices))
        return {"orders": orders, "dsr_row": row, "band": band}

    def _speed_blocks(self, problem, rpm: float, tag: str, matrices) -> list[dict]:
        """One block per engine order of the response at one speed (`problem`'s forces):
        [[A, −B], [B, A]] y = b, A = Ks − Ω²Ms, B = Hs + ΩCs, the physical response
        X = scale · D · y."""
        from mountopt.model.excitation import excitation_vectors

        n = self.n
        Ks, Hs, Cs = matrices
        orders = []
        for j, (order, F) in enumerate(excitation_vectors(problem, rpm)):
            name = f"{tag}_{j}"
            self._harmonic_sources[name] = (problem, rpm, j)
            omega = units.rpm_to_rad_s(rpm, order)
            if self.dynamic:  # K*(ω) at this order's frequency
                Ks, Hs, Cs = self._dynamic_matrices(omega, matrices[2])
            Om = omega / math.sqrt(self.w_ref2)
            DF = self.D @ F / self.w_ref2
            scale = float(np.linalg.norm(DF)) or 1.0
            y = self._var(name, 2 * n, -np.inf, np.inf)
            yr, yi = y[:n], y[n:]
            A = Ks - Om**2 * self.Ms
            B = Hs + Om * Cs
            self._con(f"{name}_re", A @ yr - B @ yi - DF.real / scale, 0.0, 0.0)
            self._con(f"{name}_im", B @ yr + A @ yi - DF.imag / scale, 0.0, 0.0)
            if not self.dynamic:
                self._bilinear.append({"kind": "harmonic", "rows": f"{name}_re",
                                       "y": name, "K": Ks, "H": Hs, "Om": Om, "C": Cs,
                                       "b": np.concatenate([DF.real, DF.imag]) / scale})
            xr, xi = scale * (self.D @ yr), scale * (self.D @ yi)
            orders.append({"order": order, "omega": omega, "xr": xr, "xi": xi})
        return orders

    def _used_load_cases(self) -> set[str]:
        """Load cases some constraint or objective term reads: only they get static states
        (a case declared for `respond` alone would add n variables and n equations)."""
        used = {c.load_case for c in self.constraints
                if isinstance(c, (Deflection, Compliance, Rotation))}
        if self.envelope or any(t in self.terms for t in ("deflection_total", "deflection_max")):
            used |= set(durability_cases(self.dp.problem))
        return used

    def _static_block(self, rates, geometry, ops):
        from mountopt.model.loads import load_vectors, static_axis_ratios, static_ratios

        n, dp = self.n, self.dp
        problem = dp.problem
        # per axis with dynamic rates (a table's 0 Hz scale, model.loads.static_axis_ratios)
        ratio = static_axis_ratios(problem) if self.dynamic else static_ratios(problem)
        Kst = assemble(self.system, {name: ratio[name] * rates[name] for name in rates},
                       ops=ops, **geometry)
        Kst_s = self.D @ Kst @ self.D / self.w_ref2
        used = self._used_load_cases()
        static = {}
        self.load_vectors = {c: F for c, F in load_vectors(problem).items() if c in used}
        for j, (case, F) in enumerate(self.load_vectors.items()):
            DF = self.D @ F / self.w_ref2
            scale = float(np.linalg.norm(DF)) or 1.0
            w = self._var(f"static_{j}", n, -np.inf, np.inf)
            self._con(f"static_{j}", Kst_s @ w - DF / scale, 0.0, 0.0)
            self._bilinear.append({"kind": "static", "rows": f"static_{j}", "y": f"static_{j}",
                                   "K": Kst_s, "b": DF / scale})
            static[case] = scale * (self.D @ w)  # physical u (m)
        defl = {}
        for e in self.system.elements:
            dmap = element_deflection_map(self.system, e, self.points.get(e.name),
                                          self.angles.get(e.name), ops)
            for case, u in static.items():
                defl[(case, e.name)] = dmap @ u
        return {"static": static, "deflections": defl}

    # -------------------------------------------------------------------- constraints

    def _label_constraints(self, Phi):
        """Keep the KEF labels of the tracked pairs what they were at the start.

        Labels come from a maximum-KEF assignment (optim.design.identify). Its 2-swap
        optimality is smooth in Φ: for labelled pairs a, b, KEF(L_a, a) + KEF(L_b, b) ≥
        KEF(L_a, b) + KEF(L_b, a). Without it the solver may meet a window with the pair that
        numpy then labels differently (two strongly coupled modes trading their DOFs).
        """
        ca = self.ca
        labelled = [(lab, j) for lab, j in self.tracked.items()]
        if len(labelled) < 2:
            return

        def kef(label, j):
            i = self.system.dof_index(label)
            return Phi[i, j] * (self.Ms[i:i + 1, :] @ Phi[:, j])

        swaps = [kef(la, a) + kef(lb, b) - kef(la, b) - kef(lb, a)
                 for (la, a), (lb, b) in itertools.combinations(labelled, 2)]
        self._con("labels", ca.vertcat(*swaps), LABEL_MARGIN, np.inf)

    def _mode_constraints(self, sym):
        ca = self.ca
        if any(isinstance(c, (Window, Decoupling, Separation)) for c in self.constraints):
            self._label_constraints(sym["Phi"])
        for c in self.constraints:
            if isinstance(c, Window):  # its bounds go into every case (optim.cases)
                self._pair(c.label)
            elif isinstance(c, Decoupling):
                j = self._pair(c.label)
                i = self.system.dof_index(c.label)
                Phi = sym["Phi"]
                kef = Phi[i, j] * (self.Ms[i:i + 1, :] @ Phi[:, j])
                self._con(f"decoupling {c.label}", kef, c.min_percent / 100.0, np.inf)
            elif isinstance(c, Separation):
                j = self._pair(c.label)
                others = modes_of(self._start_modes, c.other)
                if not others:
                    raise self.dp.problem.error("design.constraints.separation", c.other,
                                                "has no modes at the start design")
                mu = sym["mu"]
                gap = ca.vertcat(*[ca.sqrt(mu[j]) - ca.sqrt(mu[m]) for m in others])
                self._con(separation_block(c), gap, -np.inf, np.inf)  # side set per case
            elif isinstance(c, Deflection):
                d = sym["deflections"][(c.load_case, c.element)][c.axis]
                self._con(c.name, d / c.limit_m, -1.0, 1.0)
            elif isinstance(c, Compliance):
                work = self.load_vectors[c.load_case][None, :] @ sym["static"][c.load_case]
                self._con(c.name, work / c.limit_j, -np.inf, 1.0)
            elif isinstance(c, DsrMax):
                a2 = self._dsr_squared(sym)
                self._con(c.name, a2 / c.limit_mm_s2**2, -np.inf, 1.0)
            elif isinstance(c, RateRatio):  # rᵃ − max·rᵇ ≤ 0, linear in the rates
                r, scale = self.rate_vector_expr, self.dp.rate_vector(self.nominal)
                rows = [(r[a] - c.max_ratio * r[b]) / (c.max_ratio * scale[b])
                        for a, b in c.rows(self.dp)]
                self._con(c.name, ca.vertcat(*rows), -np.inf, 0.0)
            elif isinstance(c, Rotation):  # θᵀθ ≤ limit², θ the body's rotation (rad)
                theta = self.system.placement[c.body][3:] @ sym["static"][c.load_case]
                self._con(c.name, ca.dot(theta, theta) / c.limit_rad**2, -np.inf, 1.0)

    def _pair(self, label: str) -> int:
        if label not in self.tracked:
            raise self.dp.problem.error("design.constraints", label,
                                        f"no {self.dp.body} mode is identified as {label} at "
                                        "the start design")
        return self.tracked[label]

    def cases(self, subsets: bool = False) -> list[SideCase]:
        """Every side choice of the non-convex constraints (bands, separations); with subsets,
        every choice of which labelled modes lie below a band (optim.cases.side_cases)."""
        return side_cases(self.dp, self.constraints, self._start_modes, self.tracked,
                          self.f_ref, subsets=subsets)[:MAX_CASES]

    def screen(self, case: SideCase, lower=None, upper=None) -> str | None:
        """Why a case cannot be feasible in the rate box (None if it may be): the Weyl
        eigenvalue bounds at the softest and stiffest rates (optim.cases.weyl_screen)."""
        cache = self.__dict__.setdefault("_box_eigenvalues", {})  # one pair per box, all cases
        return weyl_screen(self.dp, case, self.f_ref, *rate_box(self.dp, lower, upper), cache)

    # ----------------------------------------------------------------------- objective

    def _dsr_squared(self, sym, orders=None):
        """|a|² summed over orders (the idle's, or another speed's), a in mm/s²."""
        row = sym["dsr_row"][None, :]
        total = 0
        for o in sym["orders"] if orders is None else orders:
            w2 = units.to_mm(o["omega"] ** 2)  # ω² × displacement in mm = mm/s²
            total = total + (w2 * (row @ o["xr"])) ** 2 + (w2 * (row @ o["xi"])) ** 2
        return total

    def _mount_force_squared(self, sym) -> dict[str, object]:
        """|f|² (N²) per mount, summed over axes and orders (force into the chassis side)."""
        ops = casadi_ops()
        out = {}
        for name in mount_names(self.system, self.dp.body):
            e = self.system.element(name)
            dmap = element_deflection_map(self.system, e, self.points.get(e.name),
                                          self.angles.get(e.name), ops)
            k0 = self.rates_expr[e.name]
            c = np.asarray(e.damping)
            total = 0
            for o in sym["orders"]:
                dr, di = dmap @ o["xr"], dmap @ o["xi"]
                if self.dynamic:  # K*(ω) = k·(Re + i·Im) of the law at this order
                    from mountopt.optim.dynamic_nlp import element_complex_factor

                    fac = element_complex_factor(e, o["omega"] / (2 * math.pi))
                    k, loss = k0 * fac.real, k0 * fac.imag + o["omega"] * c
                else:
                    k, loss = k0, e.loss_factor * k0 + o["omega"] * c
                fr = k * dr - loss * di
                fi = k * di + loss * dr
                total = total + self.ca.sumsqr(fr) + self.ca.sumsqr(fi)
            out[e.name] = total
        return out

    def _durability_keys(self) -> list[tuple[str, str]]:
        """(load case, mount) of the durability load cases (see optim.objective)."""
        names = set(mount_names(self.system, self.dp.body))
        cases = set(durability_cases(self.dp.problem))
        return [(case, el) for case in self.load_vectors for el in
                (e.name for e in self.system.elements) if el in names and case in cases]

    def _durability_deflections(self, sym) -> list:
        """Mount deflection vectors (m) of the durability load cases."""
        return [sym["deflections"][key] for key in self._durability_keys()]

    def _objective(self, sym, k):
        ca = self.ca
        exprs, squares = {}, {}
        for term in self.terms:
            if term == "dsr_idle":
                squares[term] = self._dsr_squared(sym)
                exprs[term] = ca.sqrt(squares[term])
            elif term == "dsr_band":
                # epigraph: t ≥ |a(rpm_i)|² / ref² at every grid speed, ref the start's worst
                a2 = [self._dsr_squared(sym, orders) for orders in sym["band"]]
                start = self._start_values({"a2": ca.vertcat(*a2)})["a2"]
                ref2 = float(np.max(start)) or 1.0
                t = self._var("band_peak", 1, 0.0, np.inf)
                self._con("band_peak_epigraph", ca.vertcat(*[v / ref2 - t for v in a2]),
                          -np.inf, 0.0)
                squares[term] = ref2 * t
                exprs[term] = math.sqrt(ref2) * ca.sqrt(t + 1e-16)
            elif term in ("mount_force_peak", "mount_force_sum"):
                f2 = self._mount_force_squared(sym)
                if term == "mount_force_sum":
                    exprs[term] = sum(ca.sqrt(v + 1e-12) for v in f2.values())
                else:
                    start_vals = self._start_values({nm: ca.sqrt(v) for nm, v in f2.items()})
                    ref = max(start_vals.values()) or 1.0
                    t = self._var("force_peak", 1, 0.0, np.inf)
                    self._con("force_peak_epigraph",
                              ca.vertcat(*[v / ref**2 - t for v in f2.values()]), -np.inf, 0.0)
                    exprs[term] = ref * ca.sqrt(t + 1e-16)
            elif term == "deflection_total":
                squares[term] = sum(ca.sumsqr(units.to_mm(v))
                                    for v in self._durability_deflections(sym))
                exprs[term] = ca.sqrt(squares[term])
            elif term == "deflection_max":
                mounts = self._durability_deflections(sym)
                d = units.to_mm(ca.vertcat(*mounts))
                ref = float(np.max(np.abs(self._start_values({"d": d})["d"]))) or 1.0
                t = self._var("deflection_peak", 1, 0.0, np.inf)
                self._con("deflection_peak_epigraph",
                          ca.vertcat(d / ref - t, -d / ref - t), -np.inf, 0.0)
                exprs[term] = ref * t
            elif term == "rate_deviation":
                base = self.dp.baseline
                exprs[term] = ca.sumsqr((k - base) / base) / max(len(base), 1)
            elif term == "decoupling":
                Phi = sym["Phi"]
                vals = []
                for label, j in self.tracked.items():
                    i = self.system.dof_index(label)
                    vals.append(1.0 - Phi[i, j] * (self.Ms[i:i + 1, :] @ Phi[:, j]))
                exprs[term] = sum(vals) / max(len(vals), 1)
        refs = objective_refs(self.dp)
        total = sum(self.terms[t] * exprs[t] / refs[t] for t in exprs)
        active = [t for t, w in self.terms.items() if w > 0]
        if len(active) == 1 and active[0] in squares:
            # One Euclidean-norm term: minimise its square instead, the same minimiser. The
            # norm's curvature grows without bound as it nears zero (the DSR objective heads
            # for an antiresonance); the square is a smooth quadratic form of the states.
            t = active[0]
            total = self.terms[t] * squares[t] / refs[t] ** 2
        return total, exprs

    def _start_values(self, exprs: dict) -> dict:
        """Evaluate expressions of the variables built so far at the numeric start point."""
        ca = self.ca
        X = ca.vertcat(*self._x_parts)
        x0 = self.start_point()
        f = ca.Function("f", [X], list(exprs.values()))
        vals = f(x0[: X.shape[0]])
        vals = vals if isinstance(vals, (list, tuple)) else [vals]
        return {k: np.array(v.full()).reshape(-1) if v.numel() > 1 else float(v)
                for k, v in zip(exprs, vals, strict=True)}

    # ------------------------------------------------------------------------- solving

    def start_point(self, k0: np.ndarray | None = None) -> np.ndarray:
        """Numeric values of every block at rates k0 (default the declared start); kept per
        k0, since repeated solves and every side case start from the same point."""
        dp = self.dp
        k0 = np.asarray(dp.start if k0 is None else k0, dtype=float)
        cache = self.__dict__.setdefault("_start_points", {})
        key = (k0.tobytes(), len(self._blocks))  # during the build, blocks are still added
        if key not in cache:
            cache[key] = self._compute_start_point(k0)
        return cache[key].copy()

    def objective_refs(self) -> dict:
        """The objective's normalising values (baseline terms), computed once."""
        if "_refs" not in self.__dict__:
            self._refs = objective_refs(self.dp)
        return dict(self._refs)

    def start_terms(self, k0: np.ndarray) -> dict:
        """Objective terms of the numpy model at the start k0, kept per k0 (every repeated
        solve and continuation step reports them)."""
        cache = self.__dict__.setdefault("_start_terms", {})
        key = np.asarray(k0, dtype=float).tobytes()
        if key not in cache:
            cache[key] = objective_terms(self.dp, k0)
        return dict(cache[key])

    def _compute_start_point(self, k0: np.ndarray) -> np.ndarray:
        dp = self.dp
        parts = []
        system = dp.system_at(k0)
        shared: dict = {}  # one response and one static solve serve every order / load basis
        for name in self._blocks:
            if name == "rates":
                parts.append(k0 / self.nominal)
            elif name in {gv.name for gv in dp.geometry}:
                parts.append(np.zeros(3))
            elif name == "phi":
                from mountopt.model.dynamic_modes import system_modes

                modes = system_modes(system)  # self-consistent with dynamic rates
                self._x0_modes = modes
                perm = [self._column_order(system, modes)[j] for j in self.pair_columns]
                self._x0_perm = perm
                parts.append(np.linalg.solve(self.D, modes.shapes[:, perm]).reshape(-1, order="F"))
            elif name == "mu":
                parts.append(self._x0_modes.eigenvalues[self._x0_perm] / self.w_ref2)
            elif name in self._harmonic_sources:
                parts.append(self._harmonic_start(system, name, shared))
            elif name.startswith("static_"):
                parts.append(self._static_start(system, int(name.split("_")[1]), shared))
            elif name in ("force_peak", "deflection_peak", "band_peak"):
                parts.append(np.ones(1))
        return np.concatenate(parts) if parts else np.zeros(0)

    def _column_order(self, system, modes) -> list[int]:
        """Which numpy mode starts in each eigenpair column.

        At the declared start this is the identity. From another design (a restart) the modes
        identified by KEF as each constrained label go to that label's column, and the excited
        body's modes to the band columns in ascending order, so every constraint that names a
        pair index means the same mode again.
        """
        n = self.n
        ident = identify(system, modes, self.dp.body)
        perm: list[int | None] = [None] * n
        if any(isinstance(c, (Window, Decoupling, Separation)) for c in self.constraints):
            for label, col in self.tracked.items():
                if label in ident:
                    perm[col] = ident[label]
        else:
            cols = sorted(self.body_pairs, key=lambda j: self._start_modes.eigenvalues[j])
            now = sorted(body_modes(modes, self.dp.body), key=lambda j: modes.eigenvalues[j])
            for col, j in zip(cols, now, strict=False):
                perm[col] = j
        rest = iter(j for j in range(n) if j not in set(perm))
        return [p if p is not None else next(rest) for p in perm]

    def _harmonic_start(self, system, name, shared):
        import dataclasses

        from mountopt.model.excitation import excitation_vectors
        from mountopt.model.response import dynamics

        problem, rpm, j = self._harmonic_sources[name]
        if "dynamics" not in shared:
            shared["dynamics"] = dynamics(dataclasses.replace(self.dp.problem, system=system))
        key = ("forces", id(problem), rpm)
        if key not in shared:  # the forces act at the body's CG: the design does not move it
            shared[key] = excitation_vectors(problem, rpm)
        order, F = shared[key][j]
        omega = units.rpm_to_rad_s(rpm, order)
        X = shared["dynamics"].solve(np.array([omega]), F, "direct")[0]
        DF = self.D @ F / self.w_ref2
        scale = float(np.linalg.norm(DF)) or 1.0
        Y = np.linalg.solve(self.D, X) / scale
        return np.concatenate([Y.real, Y.imag])

    def _static_start(self, system, j, shared):
        import dataclasses

        from mountopt.model.loads import static_solve

        if "static" not in shared:
            shared["static"] = static_solve(dataclasses.replace(self.dp.problem, system=system))
        case = list(self.load_vectors)[j]
        F, u = self.load_vectors[case], shared["static"][case]
        DF = self.D @ F / self.w_ref2
        scale = float(np.linalg.norm(DF)) or 1.0
        return np.linalg.solve(self.D, u) / scale

    def case_bounds(self, case: SideCase, lower=None, upper=None):
        """(lbx, ubx, lbg, ubg) of one case, the rate box optionally tightened."""
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        rates = self._blocks["rates"].slice
        if lower is not None:
            lbx[rates] = np.maximum(lbx[rates], lower / self.nominal)
        if upper is not None:
            ubx[rates] = np.minimum(ubx[rates], upper / self.nominal)
        if "mu" in self._blocks:
            for j, (lo, hi) in case.mu_bounds.items():
                lbx[self._mu_index(j)], ubx[self._mu_index(j)] = lo, hi
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        for name, (lo, hi) in case.g_bounds.items():  # tighten, never relax, declared bounds
            sl = self._g_index[name]
            lbg[sl], ubg[sl] = np.maximum(lbg[sl], lo), np.minimum(ubg[sl], hi)
        return lbx, ubx, lbg, ubg

    def solve_case(self, case: SideCase, x0: np.ndarray, lower=None, upper=None,
                   backend=None, warm: dict | None = None, polish: bool = False) -> CaseSolve:
        """Solve one case with IPOPT (or `backend(form, x0, bounds) -> CaseSolve`).

        warm: {"x", "lam_x", "lam_g"} of a previous solution of this case: IPOPT warm start.
        polish: x0 is near an optimum: the objective scaled to about 1 there (polish_solver).
        """
        lbx, ubx, lbg, ubg = bounds = self.case_bounds(case, lower, upper)
        x0 = None if x0 is None else np.clip(x0, lbx, ubx)  # None: warm start only
        if backend is not None:
            return _inside_box(backend(self, x0, bounds), lbx, ubx)
        solver, extra = (self.polish_solver(x0) if polish else self.solver), {}
        if warm is not None:
            solver, x0 = self.warm_solver, self._warm_primal(warm["x"], lbx, ubx, case, lower,
                                                             upper)
            extra = {"lam_x0": warm["lam_x"], "lam_g0": warm["lam_g"]}
        t0 = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **extra)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        x = np.array(sol["x"].full()).reshape(-1)
        return _inside_box(CaseSolve(
            x=x, f=float(sol["f"]), wall=wall,
            return_status=stats.get("return_status", "unknown"),
            iterations=stats.get("iter_count"),
            status=ipopt_status(stats.get("return_status", "")),
            evaluations=stats.get("n_call_nlp_f"),
            lam_x=np.array(sol["lam_x"].full()).reshape(-1),
            lam_g=np.array(sol["lam_g"].full()).reshape(-1)), lbx, ubx)

    def _warm_primal(self, x: np.ndarray, lbx, ubx, case: SideCase, lower, upper) -> np.ndarray:
        """A previous solution as the start for new bounds. If the new box moves its rates,
        the states (eigenpairs, responses, deflections) are recomputed at the moved rates:
        clipping the rates alone leaves every model equation violated at the start."""
        rates = self._blocks["rates"].slice
        moved = np.clip(x[rates], lbx[rates], ubx[rates])
        if self.dp.geometry or np.array_equal(moved, x[rates]):
            return np.clip(x, lbx, ubx)
        # the moved rates may have left the case's side: phase 1 brings them back
        k = self.phase_one(case, moved * self.nominal, lower, upper)
        return np.clip(self.start_point(k), lbx, ubx)

    def design_of(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        k = x[self._blocks["rates"].slice] * self.nominal
        geometry = {}
        for gv in self.dp.geometry:
            scale = POSITION_SCALE_M if gv.kind == "position" else ANGLE_SCALE_RAD
            geometry[gv.name] = gv.start + scale * x[self._blocks[gv.name].slice]
        return k, geometry

    def tracked_shapes(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Solver eigenvectors (physical) of the excited body's pairs, by start label."""
        if "phi" not in self._blocks:
            return {}
        cols = self.pair_columns
        Phi = x[self._blocks["phi"].slice].reshape(self.n, len(cols), order="F")
        phys = self.D @ Phi
        names = {j: label for label, j in self.tracked.items()}
        return {names.get(j, f"pair {j + 1}"): phys[:, cols.index(j)] for j in self.body_pairs}


def _inside_box(raw: CaseSolve, lbx: np.ndarray, ubx: np.ndarray) -> CaseSolve:
    """The solver's point put back inside its box (all of x: the design variables are what
    matters, most states are unbounded and the eigenvalues' bounds are the case's sides).

    IPOPT relaxes every bound by bound_relax_factor (1e-8 relative) and may return a rate
    1e-6 N/mm past its declared limit; `check` of the written design then rejected a design
    that solve had verified. The model states are recomputed from the rates by the
    verification, so moving a rate by that much changes nothing else."""
    return dataclasses.replace(raw, x=np.clip(raw.x, lbx, ubx))
