"""CasADi + IPOPT formulation of the declared design problem.

Scaling (methods.md): D = diag(M)^-½, Ms = D M D, Ks = D K D / ω_ref² with ω_ref = 2π f_exc
(or a mean start frequency), rates x = k / k_baseline. Eigenvalues μ of (Ks, Ms) are (f/f_ref)².

Blocks of variables, each added only when a constraint or objective term needs it:
- rates x (and mount positions / angles, which make K nonlinear);
- eigenpairs in the square diagonal form Φᵀ Ks Φ = diag(μ), Φᵀ Ms Φ = I (all n pairs; a subset
  would only give Ritz values), started from the numpy modal analysis, so each pair keeps its
  identity by continuity (methods.md: the only robust form for mode-specific constraints);
- per engine order at idle the real 2n form [[A, −B], [B, A]] [Yr; Yi] = [Gr; Gi] of
  (K + iH − ω²M + iωC) X = F, with C also holding modal damping Ms Φ diag(2ζ√μ) Φᵀ Ms;
- per load case the static solve K_static u = F as equality constraints (never |K⁻¹|).

Band exclusions and subsystem separations are not convex: each side is a case, the cases differ
only in variable / constraint bounds, so the NLP is built once and re-solved per case.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from mountopt.model import units
from mountopt.model.system import assemble, casadi_ops, element_deflection_map
from mountopt.optim import parallel
from mountopt.optim.cases import SideCase, screen_box, separation_block, side_cases, weyl_screen
from mountopt.optim.constraints import (
    Band,
    Compliance,
    Constraint,
    Decoupling,
    Deflection,
    DsrMax,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import DesignProblem, body_modes, identify, start_modes
from mountopt.optim.objective import (
    durability_cases,
    mount_names,
    objective_refs,
    objective_terms,
    weighted_objective,
)
from mountopt.optim.result import Result, SolverStats, Status, final_status, ipopt_status
from mountopt.optim.verify import verify

MAX_CASES = 128
PRUNE = True  # warm re-solves skip cases a previous solve in a larger box shows beaten
# MUMPS's threshold pivoting (IPOPT's default pivtol 1e-6) was a third of each iteration on
# the paper case (2.8 → 1.9 ms). With 0, IPOPT raises the tolerance by itself, up to
# mumps_pivtolmax, whenever a solve comes back inaccurate.
MUMPS_PIVTOL = 0.0
WARM_OPTIONS = {  # IPOPT's warm start from a previous primal-dual solution
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-8,
    "ipopt.warm_start_mult_bound_push": 1e-8,
    "ipopt.mu_init": 1e-5,
    # near a solution (small μ) the KKT system is ill-conditioned: without threshold pivoting
    # the warm steps of the paper case took up to 153 iterations instead of 78
    "ipopt.mumps_pivtol": 1e-6,
}
WARM_MAX_ITER = 80  # a warm step needing more is not a small one: it stops (Pareto) or is
# solved cold (new bounds). The paper front is the same with 80 as with 150, 0.6 s sooner.
ENVELOPE = "deflection envelope"  # g block name of the Pareto ε-constraint
PHASE_ONE = True  # cold cases start from a design on their side (IpoptFormulation.phase_one)
PHASE_ONE_MAX_EVALUATIONS = (100, 400)  # first run, then one more if still unsettled
WARM_PHASE_ONE = True  # a warm start whose rates the new box moves gets phase 1 as well
# A case whose phase 1 stops at a stationary point of the violation (first-order optimality
# ≤ PHASE_ONE_STATIONARY × cost) with a log-violation above PHASE_ONE_INFEASIBLE left is
# locally infeasible: IPOPT is not run on it (see PhaseOne).
PHASE_ONE_INFEASIBLE = 0.01
PHASE_ONE_STATIONARY = 1e-2
BILINEAR_DERIVATIVES = True  # closed-form derivatives of the bilinear blocks (build time)
SUBSET_EXPAND = True  # SX evaluation of the subset form (see measurements in the note)
SQUARE_MAX_DOF = 8  # larger coupled models track only the constrained pairs (_eigen_form)
SUBSET_ORTHOGONALITY = 0.1  # |φ_aᵀMφ_b| bound between tracked pairs of the subset form
LABEL_MARGIN = 1e-3  # KEF fraction by which a label assignment must beat its 2-swap
IDENTITY_SHARE = 0.5  # a tracked pair keeps at least this energy share in the excited body
SYMBOLS = "MX"  # matrix graph: with the analytic eigen-block Hessian it builds in ~0.1 s
ANALYTIC_HESSIAN = True  # closed-form eigen-block Hessian (see _hessian_of_lagrangian)
EXPAND = False  # the Hessian and Jacobian are SX already; expanding the rest costs more
POSITION_SCALE_M = 0.01  # position variables in cm
ANGLE_SCALE_RAD = 0.1


def _zeros(*shape):
    import casadi as ca

    return getattr(ca, SYMBOLS).zeros(*shape)


class _NotAffine(Exception):
    """A block matrix is not affine in the rate variables (closed-form derivatives invalid)."""


def _sparse_dm(a: np.ndarray):
    """CasADi DM holding only the nonzeros of a dense numpy matrix (exact zeros dropped)."""
    import casadi as ca

    rows, cols = np.nonzero(a.T)  # column-major (CCS) order
    sp = ca.Sparsity.triplet(a.shape[0], a.shape[1], cols.tolist(), rows.tolist())
    return ca.DM(sp, a.T[rows, cols].tolist())


def _sx_from_triplets(ca, shape, entries):
    """Sparse SX matrix from (row, col, scalar SX) entries; repeated positions are summed."""
    if not entries:
        return ca.SX(*shape)
    merged: dict[tuple[int, int], object] = {}
    for r, c, v in entries:
        merged[(r, c)] = merged[(r, c)] + v if (r, c) in merged else v
    rc = np.array(list(merged), dtype=np.int64).reshape(-1, 2)
    order = np.lexsort((rc[:, 0], rc[:, 1]))  # column-major (CCS) order
    values = list(merged.values())
    sp = ca.Sparsity.triplet(shape[0], shape[1], rc[order, 0].tolist(), rc[order, 1].tolist())
    return ca.SX(sp, ca.vertcat(*[values[i] for i in order]))


@dataclass
class Block:
    start: int
    size: int
    lower: np.ndarray
    upper: np.ndarray

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)


@dataclass
class PhaseOne:
    """Outcome of phase 1 for one case: rates k, the largest log-violation of the case's
    eigenvalue bounds left there (0: all met) and whether the least squares stopped at a
    stationary point of the violation.

    A stationary point with violation left means no nearby rates in the box meet even the
    eigenvalue bounds, a relaxation of the case. That is a local verdict, as IPOPT's own
    "Infeasible_Problem_Detected" is (its restoration phase also ends at a stationary point
    of the infeasibility). On the paper case's repeated solves with raised lower bounds the two,
    from the same start, agreed on every case (4 of 4); IPOPT had spent 73–410 iterations.
    """

    k: np.ndarray
    violation: float = 0.0
    stationary: bool = False
    start: np.ndarray | None = None  # where the least squares started

    @property
    def infeasible(self) -> bool:
        return self.violation > PHASE_ONE_INFEASIBLE and self.stationary


class IpoptFormulation:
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
        self.terms = dict(dp.spec.objective)
        self.system = dp.system
        self.n = self.system.n
        self._start_system, self._start_modes = start_modes(dp)
        self._scales()
        self.tracked = identify(self._start_system, self._start_modes, dp.body)
        self.body_pairs = body_modes(self._start_modes, dp.body)
        self._x_parts, self._blocks = [], {}
        self._bilinear: list[dict] = []  # blocks M(x)·y − b with M affine in the rates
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
        sym = getattr(self.ca, SYMBOLS).sym(name, size)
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
        mode_kinds = (Window, Band, Decoupling, Separation)
        eig = any(isinstance(c, mode_kinds) for c in self.constraints) or "decoupling" in self.terms
        harmonic = any(isinstance(c, DsrMax) for c in self.constraints) or any(
            t in self.terms for t in ("dsr_idle", "mount_force_peak", "mount_force_sum"))
        zeta = self.dp.problem.spec.damping.modal_ratio or 0.0
        eig = eig or (harmonic and zeta > 0)
        static = any(isinstance(c, (Deflection, Compliance)) for c in self.constraints) or any(
            t in self.terms for t in ("deflection_total", "deflection_max")) or self.envelope
        return eig, harmonic, static, zeta

    def _build(self):
        ca, dp, n = self.ca, self.dp, self.n
        ops = casadi_ops()
        nv = len(dp.variables)
        x = self._var("rates", nv, dp.lower / self.nominal, dp.upper / self.nominal)
        k = self.nominal * x
        r = dp.rate_vector(k)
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
            # The NLP is scaled already (Jacobi and ω_ref², rates / nominal). MUMPS's own
            # permuting scaling and row/column scaling at each factorisation only cost time:
            # 4.0–4.8 → 3.6 ms per iteration on the paper case, at the same optima.
            "ipopt.mumps_permuting_scaling": 0,
            "ipopt.mumps_scaling": 0,
            # free rows (the envelope's, bounds ±∞ until ε is set) need 2×2 pivots: there the
            # paper case took 930 iterations without threshold pivoting instead of 332
            "ipopt.mumps_pivtol": 1e-6 if self.envelope else MUMPS_PIVTOL,
            "print_time": False,
            "expand": EXPAND,
        }
        if self.eigen_form == "subset":
            options["expand"] = SUBSET_EXPAND
        nlp = {"x": X, "f": objective, "g": G}
        if self._bilinear and BILINEAR_DERIVATIVES and self.eigen_form != "square" \
                and not dp.geometry and zeta == 0:
            try:
                derivatives = self._bilinear_derivatives(X, objective, G)
                nlp = derivatives.pop("nlp")  # g with the same affine matrices, on SX
                options.update(derivatives)
            except _NotAffine:  # a matrix not affine in the rates: CasADi differentiates
                pass
        if self.eigen_form == "square" and ANALYTIC_HESSIAN:
            options["hess_lag"] = self._hessian_of_lagrangian(X, objective)
            options["jac_g"] = self._scalar_jacobian(X, G)
        self._nlp, self._options = nlp, options
        self.solver = ca.nlpsol("mounts", "ipopt", self._nlp, options)

    # --------------------------------------------- derivatives of the bilinear blocks

    def _bilinear_derivatives(self, X, objective, G) -> dict:
        """Constraint Jacobian and Lagrangian Hessian with the bilinear blocks in closed form.

        Eigen residual Ks(x)P − MsP·diag(μ), harmonic [[A, −B], [B, A]]y − b and static
        Kst(x)w − b have matrices affine in the rates x: Mᵢ = ∂M/∂xᵢ are numbers (evaluated
        once), so ∂(M y)/∂y = M(x), ∂(M y)/∂xᵢ = Mᵢy and the only Hessian terms are the cross
        terms ∂²(λᵀMy)/∂xᵢ∂y = Mᵢᵀλ (and −Msλ_c between μ_c and φ_c). Differentiating these
        blocks through the assembly was 90 % of the build (0.47 of 0.5 s on the paper case);
        the other rows and the objective are differentiated by CasADi.
        """
        ca, n = self.ca, self.n
        N, m_g = X.shape[0], G.shape[0]
        nv = self._blocks["rates"].size  # rates come first in X
        x_mx = self._x_parts[0]
        full = ca.Function("nlp_all", [X], [objective, G]).expand()
        xs, lf, lg = ca.SX.sym("x", N), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", m_g)
        f_sx, g_sx = full(xs)
        affine_cache: dict[int, tuple] = {}

        def affine(M):
            """(M(x) as SX, [∂M/∂xᵢ as sparse DM]) for an MX matrix affine in the rates."""
            key = id(M)
            if key not in affine_cache:
                fn = ca.Function("m", [x_mx], [ca.densify(M)])
                M0 = np.array(fn(np.zeros(nv)).full())
                dense = [np.array(fn(np.eye(nv)[:, i]).full()) - M0 for i in range(nv)]
                probe = np.linspace(0.5, 1.5, nv)  # affinity check at one more point
                if not np.allclose(np.array(fn(probe).full()),
                                   M0 + sum(p * d for p, d in zip(probe, dense, strict=True)),
                                   rtol=1e-12, atol=1e-12 * max(1.0, np.abs(M0).max())):
                    raise _NotAffine
                # M(x) = M₀ + Σ xᵢMᵢ as one sparse product: a third of the operations of the
                # assembly it replaces, in every evaluation of g and of its Jacobian
                stack = _sparse_dm(np.column_stack([M0.reshape(-1, order="F")]
                                                   + [d.reshape(-1, order="F") for d in dense]))
                m_sx = ca.reshape(ca.mtimes(stack, ca.vertcat(1, xs[:nv])), *M0.shape)
                affine_cache[key] = (ca.sparsify(m_sx), [_sparse_dm(d) for d in dense])
            return affine_cache[key]

        jac: list = []  # (row, col, SX) of the closed-form rows
        cross: list = []  # (row, col, SX), row < col: Hessian cross terms

        def add(target, r0, c0, M):
            rows, cols = M.sparsity().get_triplet()
            for r, c, v in zip(rows, cols, M.nonzeros(), strict=True):
                target.append((r0 + r, c0 + c, v))

        deep = np.zeros(m_g, dtype=bool)
        Ms = _sparse_dm(self.Ms)
        for blk in self._bilinear:
            r0 = self._g_index[blk["rows"]].start
            if blk["kind"] == "eig":
                ph, mu_b = self._blocks["phi"], self._blocks["mu"]
                m = mu_b.size
                P = ca.reshape(xs[ph.slice], n, m)
                mu = xs[mu_b.slice]
                Lam = ca.reshape(lg[r0: r0 + n * m], n, m)
                K, Ki = affine(blk["K"])
                g_sx[r0: r0 + n * m] = ca.vec(ca.mtimes(K, P) - ca.mtimes(Ms, P) @ ca.diag(mu))
                for c in range(m):
                    add(jac, r0 + n * c, ph.start + n * c, K - mu[c] * Ms)
                    add(jac, r0 + n * c, mu_b.start + c, -ca.mtimes(Ms, P[:, c]))
                    add(cross, mu_b.start + c, ph.start + n * c, -ca.mtimes(Ms, Lam[:, c]).T)
                KPL = ca.mtimes(ca.vertcat(*Ki), ca.horzcat(P, Lam))  # [KᵢP, KᵢΛ], all i
                add(jac, r0, 0, ca.horzcat(*[ca.vec(KPL[i * n:(i + 1) * n, :m])
                                             for i in range(nv)]))
                add(cross, 0, ph.start, ca.horzcat(*[ca.vec(KPL[i * n:(i + 1) * n, m:])
                                                     for i in range(nv)]).T)
                deep[r0: r0 + n * m] = True
            else:
                yb = self._blocks[blk["y"]]
                if blk["kind"] == "harmonic":  # rows [re; im] = [[A, −B], [B, A]] [yr; yi]
                    K, Ki = affine(blk["K"])  # A = Ks − Ω²Ms, B = Hs + ΩCs (Cs numeric)
                    Hm, Hi = affine(blk["H"])
                    Om = blk["Om"]
                    A = ca.sparsify(K - Om**2 * Ms)
                    Cs = blk["C"]  # constant: fixed geometry, no modal damping on this path
                    Cs = np.array(ca.evalf(Cs).full()) if isinstance(Cs, ca.MX) else Cs
                    Bm = ca.sparsify(Hm + Om * _sparse_dm(np.asarray(Cs, dtype=float)))
                    M = ca.blockcat([[A, -Bm], [Bm, A]])
                    Mi = [ca.blockcat([[a, -b], [b, a]]) for a, b in zip(Ki, Hi, strict=True)]
                else:
                    M, Mi = affine(blk["K"])
                size = yb.size
                y, lam = xs[yb.slice], lg[r0: r0 + size]
                g_sx[r0: r0 + size] = ca.mtimes(M, y) - ca.DM(blk["b"])
                add(jac, r0, yb.start, M)
                # column i of each: Mᵢy and Mᵢᵀλ, every i in one product
                add(jac, r0, 0, ca.reshape(ca.mtimes(ca.vertcat(*Mi), y), size, nv))
                add(cross, 0, yb.start,
                    ca.reshape(ca.mtimes(ca.vertcat(*[Md.T for Md in Mi]), lam), size, nv).T)
                deep[r0: r0 + size] = True
        rest = ca.vertcat(*[0 if deep[r] else g_sx[r] for r in range(m_g)])
        J = _sx_from_triplets(ca, (m_g, N), jac) + ca.jacobian(rest, xs)
        lag_rest = lf * f_sx + ca.dot(ca.vertcat(*[0 if deep[r] else lg[r]
                                                   for r in range(m_g)]), g_sx)
        C = _sx_from_triplets(ca, (N, N), cross)
        H = ca.hessian(lag_rest, xs)[0] + C + C.T
        p = ca.SX.sym("p", 0)
        return {"nlp": ca.Function("nlp", [xs, p], [f_sx, g_sx], ["x", "p"], ["f", "g"]),
                "grad_f": ca.Function("nlp_grad_f", [xs, p], [f_sx, ca.gradient(f_sx, xs)],
                                      ["x", "p"], ["f", "grad_f_x"]),
                "jac_g": ca.Function("nlp_jac_g", [xs, p], [g_sx, J], ["x", "p"],
                                     ["g", "jac_g_x"]),
                "hess_lag": ca.Function("nlp_hess_l", [xs, p, lf, lg], [ca.triu(H)],
                                        ["x", "p", "lam_f", "lam_g"],
                                        ["triu_hess_gamma_x_x"])}

    @cached_property
    def warm_solver(self):
        """The same NLP with IPOPT's warm start (primal and dual start, small barrier): for a
        continuation whose previous solution is close (Pareto ε steps, new bounds). Built on
        first use, from the cold solver's derivative functions (~0.05 s instead of ~0.5 s)."""
        # the derivative functions of the cold solver, not built (differentiated) again
        derivatives = {opt: self.solver.get_function(fn) for opt, fn in
                       (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"),
                        ("grad_f", "nlp_grad_f"))}
        options = dict(self._options, **derivatives, **WARM_OPTIONS, **{
            "ipopt.max_iter": min(self.dp.spec.solver.max_iter, WARM_MAX_ITER),
        })
        return self.ca.nlpsol("mounts_warm", "ipopt", self._nlp, options)

    def _hessian_of_lagrangian(self, X, objective):
        """Exact Hessian of the Lagrangian, the eigenpair block in closed form.

        With W, Z the symmetric multiplier matrices of ΦᵀKsΦ = diag(μ) and ΦᵀMsΦ = I (upper
        triangles), that block contributes tr(WΦᵀKsΦ) + tr(ZΦᵀMsΦ): its Hessian in vec(Φ) is
        2(W ⊗ Ks + Z ⊗ Ms), its cross term with the design v is ∂vec(2KsΦW)/∂v, and the v–v
        term exists only when geometry makes Ks nonlinear. Automatic differentiation of this
        dense block was the 2–5 s build cost of methods.md; the rest (response and static
        blocks, objective) is differentiated by CasADi, on scalar (SX) expressions so that its
        sparsity is exact.
        """
        ca, n = self.ca, self.n
        N, m = X.shape[0], int(self.lbg.size)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", m)
        ek, em = self._g_index["eig_k"], self._g_index["eig_m"]
        rest = 0
        for part, (name, sl) in zip(self._g_parts, self._g_index.items(), strict=True):
            if name not in ("eig_k", "eig_m"):
                rest = rest + ca.dot(lam_g[sl], part)
        lagrangian_rest = ca.Function("l_rest", [X, lam_f, lam_g],
                                      [lam_f * objective + rest]).expand()
        ks_of = ca.Function("ks", [X], [self._Ks]).expand()
        xs, lf, lg = ca.SX.sym("x", N), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", m)
        H = ca.hessian(lagrangian_rest(xs, lf, lg), xs)[0]
        nv = self._blocks["phi"].start  # rates and geometry come first
        v, Phi = xs[:nv], ca.reshape(xs[nv: nv + n * n], n, n)
        Ks = ks_of(xs)
        W, Z = self._sym_from_triu(lg[ek]), self._sym_from_triu(lg[em])
        Ms = getattr(self, "_Ms_sparse", ca.DM(self.Ms))
        hpp = 2 * (ca.kron(W, Ks) + ca.kron(Z, Ms))
        hpv = ca.jacobian(ca.vec(2 * Ks @ Phi @ W), v)
        hvv = (ca.hessian(ca.trace(W @ Phi.T @ Ks @ Phi), v)[0] if self.dp.geometry
               else ca.SX(nv, nv))
        tail = N - nv - n * n
        H_eig = ca.blockcat([[hvv, hpv.T, ca.SX(nv, tail)],
                             [hpv, hpp, ca.SX(n * n, tail)],
                             [ca.SX(tail, nv), ca.SX(tail, n * n), ca.SX(tail, tail)]])
        return ca.Function("nlp_hess_l", [xs, ca.SX.sym("p", 0), lf, lg], [ca.triu(H + H_eig)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def _scalar_jacobian(self, X, G):
        """Constraint Jacobian on scalar (SX) expressions, the eigenpair rows in closed form.

        Row (i, j) of ΦᵀAΦ (A = Ks or Ms, i ≤ j) has ∂/∂Φ[:, i] = (AΦ)[:, j] and
        ∂/∂Φ[:, j] = (AΦ)[:, i] (twice that on the diagonal), −1 on μ_i for Ks when i = j, and
        (for Ks) ∂/∂v by forward differentiation in the few design variables v. The other
        rows are differentiated by CasADi.
        """
        ca, n = self.ca, self.n
        N = X.shape[0]
        g_of = ca.Function("g_all", [X], [G]).expand()
        ks_of = ca.Function("ks", [X], [self._Ks]).expand()
        xs = ca.SX.sym("x", N)
        gs = g_of(xs)
        phi0, mu0 = self._blocks["phi"].start, self._blocks["mu"].start
        nv = phi0  # rates and geometry come first
        Phi = ca.reshape(xs[phi0: phi0 + n * n], n, n)
        Ks = ks_of(xs)
        Ms = getattr(self, "_Ms_sparse", ca.DM(self.Ms))
        ek, em = self._g_index["eig_k"], self._g_index["eig_m"]
        assert ek.start == 0 and em.start == ek.stop  # the eigen rows come first
        rest = ca.jacobian(gs[em.stop:], xs)
        jk = self._eig_jacobian(Phi, Ks, N, phi0, mu0, xs[:nv])
        jm = self._eig_jacobian(Phi, Ms, N, phi0, None, None)
        return ca.Function("nlp_jac_g", [xs, ca.SX.sym("p", 0)],
                           [gs, ca.vertcat(jk, jm, rest)], ["x", "p"], ["g", "jac_g_x"])

    def _eig_jacobian(self, Phi, A, N, phi0, mu0, v):
        """Rows of vec_triu(ΦᵀAΦ) (− diag μ when mu0 is given); see _scalar_jacobian."""
        ca, n = self.ca, self.n
        i_idx, j_idx = np.triu_indices(n)
        m = len(i_idx)
        a = np.arange(n)
        r_all, c_all, v_all, f_all = [], [], [], []
        for r, (i, j) in enumerate(zip(i_idx, j_idx, strict=True)):
            if i == j:
                r_all.append(np.full(n, r)), c_all.append(phi0 + a + n * i)
                v_all.append(a + n * i), f_all.append(np.full(n, 2.0))
            else:
                r_all += [np.full(n, r), np.full(n, r)]
                c_all += [phi0 + a + n * i, phi0 + a + n * j]
                v_all += [a + n * j, a + n * i]
                f_all += [np.ones(n), np.ones(n)]
        rows, cols = np.concatenate(r_all), np.concatenate(c_all)
        src, fac = np.concatenate(v_all), np.concatenate(f_all)
        order = np.lexsort((rows, cols))  # column-major (CCS) order
        sp = ca.Sparsity.triplet(m, N, rows[order].tolist(), cols[order].tolist())
        AP = ca.vec(A @ Phi)  # (AΦ)[a, c] at a + n·c
        J = ca.SX(sp, AP[src[order].tolist()] * ca.DM(fac[order]))
        if mu0 is not None:
            diag = [r for r, (i, j) in enumerate(zip(i_idx, j_idx, strict=True)) if i == j]
            J = J - ca.SX(ca.Sparsity.triplet(m, N, diag, (mu0 + np.arange(n)).tolist()),
                          ca.DM.ones(n))
        if v is not None and v.shape[0]:
            flat = (i_idx + n * j_idx).tolist()  # (i, j) of ΦᵀKsΦ in column-major order
            Jv = ca.jacobian(ca.vec(Phi.T @ A @ Phi)[flat], v)
            J = J + ca.horzcat(Jv, ca.SX(m, N - v.shape[0]))
        return J

    def _sym_from_triu(self, v):
        """Symmetric W with Σ_{i≤j} v_ij E_ij = tr(W E) for symmetric E (off-diagonals halved)."""
        ca, n = self.ca, self.n
        iu = np.triu_indices(n)
        entries = []
        for idx, (i, j) in enumerate(zip(*iu, strict=True)):
            if i == j:
                entries.append((i * n + i, idx, 1.0))
            else:
                entries += [(j * n + i, idx, 0.5), (i * n + j, idx, 0.5)]
        entries.sort(key=lambda t: (t[1], t[0]))  # column-major order of the sparse matrix
        rows, cols, vals = zip(*entries, strict=True)
        P = ca.DM(ca.Sparsity.triplet(n * n, len(iu[0]), list(rows), list(cols)), list(vals))
        return ca.reshape(ca.mtimes(P, v), n, n)  # works on SX and MX alike

    def _eigen_form(self, eig, harmonic, zeta) -> str:
        """'square' (all n pairs, ΦᵀKΦ = Λ, ΦᵀMΦ = I) or 'subset' (tracked pairs only).

        The square form is the robust one of methods.md, but its KKT system is dense in the
        n² eigenvector entries: ~14 ms per IPOPT iteration at n = 16 on this machine. On a
        coupled model only the excited body's pairs (and those a separation names) carry
        constraints, so they alone are variables there: K φ = λ M φ, φᵀMφ = 1 per pair, and
        |φ_aᵀ M φ_b| ≤ 0.1 between pairs, which rules out the collapse of two pairs onto one
        eigenvector that methods.md warns of (exact eigenvectors are M-orthogonal, so the
        bound is inactive at every true solution). Modal damping needs the whole basis.
        """
        choice = self.dp.spec.solver.eigen_form
        if not eig:
            return "none"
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
                cols |= set(self._other_pairs(c.other))
        return sorted(cols)

    def _subset_block(self, Ks) -> dict:
        ca, n = self.ca, self.n
        cols = self._tracked_columns()
        self.pair_columns = cols
        m = len(cols)
        phi = self._var("phi", n * m, -np.inf, np.inf)
        mu = self._var("mu", m, 0.0, np.inf)
        P = ca.reshape(phi, n, m)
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
        """Real 2n form of the forced response at idle, one block per engine order."""
        from mountopt.model.excitation import excitation_vectors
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
        orders = []
        for j, (order, F) in enumerate(excitation_vectors(problem, rpm)):
            omega = units.rpm_to_rad_s(rpm, order)
            Om = omega / math.sqrt(self.w_ref2)
            DF = self.D @ F / self.w_ref2
            scale = float(np.linalg.norm(DF)) or 1.0
            y = self._var(f"harmonic_{j}", 2 * n, -np.inf, np.inf)
            yr, yi = y[:n], y[n:]
            A = Ks - Om**2 * self.Ms
            B = Hs + Om * Cs
            self._con(f"harmonic_{j}_re", A @ yr - B @ yi - DF.real / scale, 0.0, 0.0)
            self._con(f"harmonic_{j}_im", B @ yr + A @ yi - DF.imag / scale, 0.0, 0.0)
            self._bilinear.append({"kind": "harmonic", "rows": f"harmonic_{j}_re",
                                   "y": f"harmonic_{j}", "K": Ks, "H": Hs, "Om": Om, "C": Cs,
                                   "b": np.concatenate([DF.real, DF.imag]) / scale})
            # physical response X = scale · D · Y
            xr, xi = scale * (self.D @ yr), scale * (self.D @ yi)
            orders.append({"order": order, "omega": omega, "xr": xr, "xi": xi})
        return {"orders": orders, "dsr_row": row}

    def _used_load_cases(self) -> set[str]:
        """Load cases some constraint or objective term reads: only they get static states
        (a case declared for `respond` alone would add n variables and n equations)."""
        used = {c.load_case for c in self.constraints if isinstance(c, (Deflection, Compliance))}
        if self.envelope or any(t in self.terms for t in ("deflection_total", "deflection_max")):
            used |= set(durability_cases(self.dp.problem))
        return used

    def _static_block(self, rates, geometry, ops):
        from mountopt.model.loads import load_vectors, static_ratios

        n, dp = self.n, self.dp
        problem = dp.problem
        ratio = static_ratios(problem)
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
                others = self._other_pairs(c.other)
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

    def _pair(self, label: str) -> int:
        if label not in self.tracked:
            raise self.dp.problem.error("design.constraints", label,
                                        f"no {self.dp.body} mode is identified as {label} at "
                                        "the start design")
        return self.tracked[label]

    def _other_pairs(self, other: str) -> list[int]:
        modes = self._start_modes
        if "." in other:
            return [j for j, d in enumerate(modes.dominant_dofs) if d == other]
        return body_modes(modes, other)

    def cases(self, subsets: bool = False) -> list[SideCase]:
        """Every side choice of the non-convex constraints (bands, separations); with subsets,
        every choice of which labelled modes lie below a band (optim.cases.side_cases)."""
        return side_cases(self.dp, self.constraints, self._start_modes, self.tracked,
                          self.f_ref, subsets=subsets)[:MAX_CASES]

    def screen(self, case: SideCase, lower=None, upper=None) -> str | None:
        """Why a case cannot be feasible in the rate box (None if it may be): the Weyl
        eigenvalue bounds at the softest and stiffest rates (optim.cases.weyl_screen)."""
        cache = self.__dict__.setdefault("_box_eigenvalues", {})  # one pair per box, all cases
        return weyl_screen(self.dp, case, self.f_ref, *_box(self.dp, lower, upper), cache)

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
        lo, hi = _box(self.dp, lower, upper)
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
        of eigenvalues clipped into the bounds; on the paper case its six cases took 276
        instead of 659 iterations, to the same best design. Gives the least-violating point
        found (k0 itself if it already meets the bounds) and the violation left there.
        """
        import scipy.linalg
        from scipy.optimize import least_squares, linear_sum_assignment

        dp = self.dp
        lo_k, hi_k = _box(dp, lower, upper)
        cols = sorted(case.mu_bounds)
        if not cols or dp.geometry:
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

    # ----------------------------------------------------------------------- objective

    def _dsr_squared(self, sym):
        """|a|² summed over orders, a in mm/s²."""
        row = sym["dsr_row"][None, :]
        total = 0
        for o in sym["orders"]:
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
            k = self.rates_expr[e.name]
            c = np.asarray(e.damping)
            total = 0
            for o in sym["orders"]:
                dr, di = dmap @ o["xr"], dmap @ o["xi"]
                loss = e.loss_factor * k + o["omega"] * c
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
                from mountopt.model.modal import solve_modes

                modes = solve_modes(system)
                self._x0_modes = modes
                perm = [self._column_order(system, modes)[j] for j in self.pair_columns]
                self._x0_perm = perm
                parts.append(np.linalg.solve(self.D, modes.shapes[:, perm]).reshape(-1, order="F"))
            elif name == "mu":
                parts.append(self._x0_modes.eigenvalues[self._x0_perm] / self.w_ref2)
            elif name.startswith("harmonic_"):
                parts.append(self._harmonic_start(system, int(name.split("_")[1]), shared))
            elif name.startswith("static_"):
                parts.append(self._static_start(system, int(name.split("_")[1]), shared))
            elif name in ("force_peak", "deflection_peak"):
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

    def _harmonic_start(self, system, j, shared):
        import dataclasses

        from mountopt.model.excitation import excitation_vectors
        from mountopt.model.response import dynamics

        if "dynamics" not in shared:
            problem = dataclasses.replace(self.dp.problem, system=system)
            rpm = problem.spec.excitation.idle_rpm
            shared.update(dynamics=dynamics(problem), rpm=rpm,
                          harmonics=excitation_vectors(problem, rpm))
        order, F = shared["harmonics"][j]
        omega = units.rpm_to_rad_s(shared["rpm"], order)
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
                   backend=None, warm: dict | None = None) -> dict:
        """Solve one case with IPOPT (or `backend(form, x0, bounds) -> raw dict`).

        warm: {"x", "lam_x", "lam_g"} of a previous solution of this case: IPOPT warm start.
        """
        lbx, ubx, lbg, ubg = bounds = self.case_bounds(case, lower, upper)
        x0 = None if x0 is None else np.clip(x0, lbx, ubx)  # None: warm start only
        if backend is not None:
            return _inside_box(backend(self, x0, bounds), lbx, ubx)
        solver, extra = self.solver, {}
        if warm is not None:
            solver, x0 = self.warm_solver, self._warm_primal(warm["x"], lbx, ubx, case, lower,
                                                             upper)
            extra = {"lam_x0": warm["lam_x"], "lam_g0": warm["lam_g"]}
        t0 = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **extra)
        wall = time.perf_counter() - t0
        stats = solver.stats()
        x = np.array(sol["x"].full()).reshape(-1)
        return _inside_box({"x": x, "f": float(sol["f"]), "wall": wall,
                "lam_x": np.array(sol["lam_x"].full()).reshape(-1),
                "lam_g": np.array(sol["lam_g"].full()).reshape(-1),
                "return_status": stats.get("return_status", "unknown"),
                "iterations": stats.get("iter_count"),
                "status": ipopt_status(stats.get("return_status", "")),
                "evaluations": stats.get("n_call_nlp_f")}, lbx, ubx)

    def _warm_primal(self, x: np.ndarray, lbx, ubx, case: SideCase, lower, upper) -> np.ndarray:
        """A previous solution as the start for new bounds. If the new box moves its rates,
        the states (eigenpairs, responses, deflections) are recomputed at the moved rates:
        clipping the rates alone leaves every model equation violated at the start."""
        rates = self._blocks["rates"].slice
        moved = np.clip(x[rates], lbx[rates], ubx[rates])
        if self.dp.geometry or np.array_equal(moved, x[rates]):
            return np.clip(x, lbx, ubx)
        k = moved * self.nominal
        if WARM_PHASE_ONE:
            k = self.phase_one(case, k, lower, upper)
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


def solve(dp: DesignProblem, *, lower=None, upper=None, start=None,
          formulation: IpoptFormulation | None = None, progress=None, backend=None,
          name: str = "ipopt", g_bounds: dict | None = None,
          extra_constraints: list[Constraint] | None = None,
          only_cases: list[str] | None = None, warm: dict | None = None,
          warm_fallback: bool = True,
          case_starts: dict[str, np.ndarray] | None = None) -> Result:
    """Solve every case, verify each design with numpy, return the best verified one.

    backend: another NLP solver for the same formulation (see optim.scipy_nlp); default IPOPT.
    g_bounds / extra_constraints: bounds on named constraint blocks (e.g. the Pareto ε) and the
    matching constraints the numpy verification must check as well.
    only_cases: solve just these side cases (by description), e.g. a continuation that stays
    on the side the full enumeration chose.
    warm: Result.extra["warm"] of a previous solve with this formulation: each case it holds
    starts from that primal-dual point with IPOPT's warm start; if that does not give a
    verified optimum, the case is solved again from the cold start unless warm_fallback is
    False (a continuation that would rather stop there).
    case_starts: rates (N/m) to start given cases from, by description, e.g. the designs
    another objective found on the same sides (see case_start_rates).
    """
    t0 = time.perf_counter()
    form = formulation or IpoptFormulation(dp)
    build = form.build_time_s if formulation is None else 0.0
    k0 = dp.start if start is None else np.clip(start, dp.lower, dp.upper)
    cases = form.cases()
    if only_cases is not None:
        cases = [c for c in cases if c.description in only_cases]
    for case in cases:
        case.g_bounds.update(g_bounds or {})
    runs, best = [], None
    refs = form.objective_refs() if dp is form.dp else objective_refs(dp)
    proof = screen_box(dp, form.constraints, lower, upper)
    if proof.infeasible:
        return _proved_infeasible(dp, form, k0, proof, refs, name, build, t0)
    screened = []
    for case in cases:
        reason = form.screen(case, lower, upper)
        if reason:
            screened.append({"case": case.description, "reason": reason})
    cases = [c for c in cases if c.description not in {s["case"] for s in screened}]
    constraints = form.constraints + list(extra_constraints or ())

    def run_from(case, k):
        if PHASE_ONE and backend is None:
            p1 = form.phase_one_fit(case, k, lower, upper)
            if p1.infeasible:
                return _phase_one_infeasible(dp, form, case, p1, refs, constraints)
            k = p1.k
        return _solve_with_restarts(dp, form, case, form.start_point(k), lower, upper, refs,
                                    backend, constraints)

    def cold_run(case):
        if case_starts and case.description in case_starts:
            x0 = form.start_point(np.clip(case_starts[case.description], dp.lower, dp.upper))
            return _solve_with_restarts(dp, form, case, x0, lower, upper, refs, backend,
                                        constraints)
        run = run_from(case, k0)
        # locally infeasible is no proof: the case is retried from spread-out starts before
        # it is given up (a side that needs the modes to reorder is often far from k0)
        for i, k in enumerate(retry_starts(dp, lower, upper)):
            if run["status"] != Status.LOCALLY_INFEASIBLE:
                break
            again = run_from(case, k)
            again["raw"]["iterations"] = (again["raw"]["iterations"] or 0) + (
                run["raw"]["iterations"] or 0)
            again["retries"] = i + 1
            run = again
        return run

    def run_case(case):
        use = None if backend is not None else (warm or {}).get(case.description)
        if use is not None and len(use["x"]) != form.X.shape[0]:
            use = None  # from another formulation
        if use is None:
            return cold_run(case)
        run = _solve_with_restarts(dp, form, case, None, lower, upper, refs, backend,
                                   constraints, use)
        if not warm_fallback or _verified_optimum(run):
            return run
        cold = cold_run(case)
        cold["raw"]["iterations"] = (cold["raw"]["iterations"] or 0) + (
            run["raw"]["iterations"] or 0)
        return cold

    workers = 1 if backend is not None else parallel.workers(len(cases), dp.spec.solver.workers)
    if backend is None and any(len(p["x"]) == form.X.shape[0] for p in (warm or {}).values()):
        _ = form.warm_solver  # build it here, once, not in every forked worker
    box = _box(dp, lower, upper)
    bounds = {} if backend is not None or g_bounds or extra_constraints or not PRUNE \
        else _relaxation_bounds(warm, box)
    # With bounds from a previous solve over a box holding this one, the cases that were best
    # there go first; a case whose optimum there is already worse than the best found here is
    # not solved: shrinking the box cannot lower a case's optimum.
    waves = [_longest_first(cases, form.case_wall_s)]
    if bounds:
        ranked = sorted(cases, key=lambda c: bounds.get(c.description, -np.inf))
        waves = [ranked[:workers], ranked[workers:]]
    pruned = []
    for i, wave in enumerate(waves):
        if i and best is not None:
            pruned = [{"case": c.description, "reason": (
                f"optimum {bounds[c.description]:.6g} in the previous box, which holds this one, "
                f"is above this solve's best {best['objective']:.6g}: not solved")}
                for c in wave if bounds.get(c.description, -np.inf) > best["objective"]]
            wave = [c for c in wave if c.description not in {p["case"] for p in pruned}]
        for run in parallel.ordered_map(run_case, wave, parallel.workers(len(wave), workers)):
            runs.append(run)
            form.case_wall_s[run["case"]] = run["raw"]["wall"]
            if progress:
                progress(run)
            best = _best_of([best, run])
    if best is None and backend is None and only_cases is None and not g_bounds:
        # no verified design: before giving up, every choice of which labelled modes go below
        # the band, each screened as above (the first pass tried only the lowest at the start)
        tried = {c.description for c in cases} | {s["case"] for s in screened}
        more = [c for c in form.cases(subsets=True) if c.description not in tried
                and not form.screen(c, lower, upper)]
        for case in more:
            case.g_bounds.update(g_bounds or {})
        for run in parallel.ordered_map(run_case, more, parallel.workers(len(more), workers)):
            runs.append(run)
            if progress:
                progress(run)
        cases = cases + more
        best = _best_of(runs)
    order = {c.description: i for i, c in enumerate(cases)}
    runs.sort(key=lambda r: order[r["case"]])
    best = _best_of(runs)  # ties go to the first case, whatever order they ran in
    wall = time.perf_counter() - t0
    start_terms = form.start_terms(k0) if dp is form.dp else objective_terms(dp, k0)
    if not runs:  # every case of the formulation ruled out, without a proof for the problem
        ver = verify(dp, k0, constraints=form.constraints + list(extra_constraints or ()))
        stats = SolverStats(name, iterations=0, evaluations=0, wall_time_s=wall,
                            build_time_s=build, return_status="not run",
                            extra={"cases_run": 0, "cases_screened_out": screened,
                                   "screen": proof.to_dict()})
        value = weighted_objective(dp, start_terms, refs)
        return Result(Status.NO_DESIGN, Status.NO_DESIGN, dp.variables_n_per_mm(k0), value,
                      value, ver, stats, "no design found: every side case of the formulation "
                      "is ruled out by the eigenvalue bounds of the rate box, but the eigenvalue "
                      f"screen of the declared problem is {proof.verdict}, so this is no proof "
                      "that no design exists", extra={"terms": start_terms,
                                                      "terms_start": start_terms,
                                                      "k": k0, "geometry": {}})
    chosen = best or _least_violating(runs)
    # IPOPT's own status for the design reported: a made-up overall one contradicted it (every
    # case Solve_Succeeded, headline "optimal_inaccurate")
    solver_status = chosen["status"]
    status = final_status(solver_status, chosen["verification"].satisfied)
    if best is None and status == Status.LOCALLY_INFEASIBLE and \
            not chosen["verification"].satisfied:
        status = Status.NO_DESIGN  # only a proof makes the problem infeasible
    stats = SolverStats(
        name,
        iterations=sum(r["raw"]["iterations"] or 0 for r in runs),
        evaluations=sum(r["raw"]["evaluations"] or 0 for r in runs),
        wall_time_s=wall,
        build_time_s=build,
        return_status=chosen["raw"]["return_status"],
        extra={"cases_run": len(runs), "cases_screened_out": screened,
               "cases_pruned": pruned, "workers": workers, "screen": proof.to_dict(),
               "chosen_case": chosen["case"],
               "case_results": [{"case": r["case"], "status": str(r["status"]),
                                 "return_status": r["raw"]["return_status"],
                                 "iterations": r["raw"]["iterations"],
                                 "objective": r["objective"],
                                 "verified": r["verification"].satisfied,
                                 "wall_time_s": r["raw"]["wall"],
                                 "variables": dp.variables_n_per_mm(r["k"])}
                                for r in runs]},
    )
    message = "" if best else _no_optimum_message(chosen, solver_status)
    p1 = [r for r in runs if str(r["raw"]["return_status"]).startswith("Phase_One_Infeasible")]
    if not best and p1:
        message += (f"; {len(p1)} of {len(runs)} case(s) locally infeasible by phase 1 (the "
                    "eigenvalue bounds alone missed from the start, the declared start, the "
                    f"box centre and {RETRY_STARTS} spread-out starts), IPOPT not run on them; "
                    "locally infeasible is not a proof: no design found")
    variables = dp.variables_eng(chosen["k"], chosen["geometry"])
    return Result(status, solver_status, variables, chosen["objective"],
                  weighted_objective(dp, start_terms, refs), chosen["verification"], stats,
                  message, extra={"terms": chosen["terms"], "terms_start": start_terms,
                                  "k": chosen["k"], "geometry": chosen["geometry"],
                                  "warm": _warm_points(runs, box, warm, pruned)})


RETRY_STARTS = 4  # starts a locally infeasible case is retried from


def retry_starts(dp, lower=None, upper=None, n: int = RETRY_STARTS) -> np.ndarray:
    """n rate vectors (N/m) spread over the log rate box: the first points of a Halton
    sequence (deterministic), so a retried case runs the same way every time."""
    from scipy.stats import qmc

    lo, hi = _box(dp, lower, upper)
    u = qmc.Halton(d=len(lo), scramble=False).random(n + 1)[1:]  # the first point is 0
    return np.exp(np.log(lo) + u * (np.log(np.maximum(hi, lo)) - np.log(lo)))


def _proved_infeasible(dp, form, k0, proof, refs, name, build, t0) -> Result:
    """The result of a solve whose eigenvalue screen proves the rate box infeasible: IPOPT is
    not run, no design is returned."""
    start_terms = form.start_terms(k0) if dp is form.dp else objective_terms(dp, k0)
    value = weighted_objective(dp, start_terms, refs)
    stats = SolverStats(name, iterations=0, evaluations=0,
                        wall_time_s=time.perf_counter() - t0, build_time_s=build,
                        return_status="not run",
                        extra={"cases_run": 0, "cases_screened_out": [
                            c.to_dict() for c in proof.cases], "screen": proof.to_dict()})
    return Result(Status.INFEASIBLE, Status.INFEASIBLE, dp.variables_n_per_mm(k0), value, value,
                  verify(dp, k0, constraints=form.constraints), stats,
                  "certified infeasible by the eigenvalue screen: every case of the declared "
                  "constraints is ruled out in the rate box (Weyl's monotonicity theorem; see "
                  "the screen's assumptions); no design returned",
                  extra={"terms": start_terms, "terms_start": start_terms, "k": k0,
                         "geometry": {}})


def _box(dp, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """The rate box (N/m) a solve works in."""
    lo = dp.lower if lower is None else np.maximum(dp.lower, lower)
    hi = dp.upper if upper is None else np.minimum(dp.upper, upper)
    return lo, hi


def _warm_points(runs, box, previous=None, pruned=()) -> dict[str, dict]:
    """Primal-dual solution of every solved and verified case, by case, with its objective and
    rate box: the `warm` argument of a later solve of the same formulation (new bounds, a
    continuation step). A case pruned here keeps its previous point, bound and box."""
    out = {r["case"]: {**{k: r["raw"][k] for k in ("x", "lam_x", "lam_g")},
                       "objective": r["objective"], "box": box} for r in runs
           if _verified_optimum(r) and r["raw"].get("lam_x") is not None}
    for p in pruned:
        out[p["case"]] = previous[p["case"]]
    return out


def _relaxation_bounds(warm, box) -> dict[str, float]:
    """Each warm case's optimum in its previous box, where that box holds `box`.

    That solve was a relaxation of this one (same objective and constraints, a larger box), so
    its case optimum bounds this case's from below. IPOPT's case optima are local; the warm
    start continues from the same one, and near it a smaller feasible set cannot give a lower
    minimum, so the bound holds for the optimum this solve would reach.
    """
    lo, hi = box
    out = {}
    for case, point in (warm or {}).items():
        if "box" not in point:
            continue
        plo, phi = point["box"]
        if np.all(lo >= plo * (1 - 1e-12)) and np.all(hi <= phi * (1 + 1e-12)):
            out[case] = point["objective"]
    return out


def case_start_rates(result: Result) -> dict[str, np.ndarray]:
    """The verified design of each side case of a solve (N/m), by case description."""
    return {c["case"]: units.rate(np.array(list(c["variables"].values())))
            for c in (result.stats.extra.get("case_results") or []) if c["verified"]}


_SOLVED = (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)
MAX_RESTARTS = 2


def _verified_optimum(run) -> bool:
    return run["status"] in _SOLVED and run["verification"].satisfied


def _inside_box(raw: dict, lbx: np.ndarray, ubx: np.ndarray) -> dict:
    """The solver's point put back inside its box (all of x: the design variables are what
    matters, most states are unbounded and the eigenvalues' bounds are the case's sides).

    IPOPT relaxes every bound by bound_relax_factor (1e-8 relative) and may return a rate
    1e-6 N/mm past its declared limit; `check` of the written design then rejected a design
    that solve had verified. The model states are recomputed from the rates by the
    verification, so moving a rate by that much changes nothing else."""
    raw["x"] = np.clip(raw["x"], lbx, ubx)
    return raw


def _solve_with_restarts(dp, form, case, x0, lower, upper, refs, backend, constraints,
                         warm=None) -> dict:
    start_x = x0
    for attempt in range(1 + MAX_RESTARTS):
        run = _solve_and_verify(dp, form, case, start_x, lower, upper, refs, backend,
                                constraints, warm if attempt == 0 else None)
        run["restarts"] = attempt
        if run["verification"].satisfied or run["status"] not in _SOLVED:
            break
        # Solved but a constraint fails on the numpy model: the tracked pairs drifted away
        # from the modes the constraints name. Re-identify there and solve again.
        start_x = form.start_point(run["k"])
    return run


def _phase_one_infeasible(dp, form, case, p1: PhaseOne, refs, constraints) -> dict:
    """The run of a case that phase 1 found locally infeasible: IPOPT is not run on it."""
    raw = {"x": form.start_point(p1.k), "f": float("nan"), "wall": 0.0, "lam_x": None,
           "lam_g": None, "iterations": 0, "evaluations": 0,
           "status": Status.LOCALLY_INFEASIBLE,
           "return_status": f"Phase_One_Infeasible (eigenvalue bounds missed by up to "
                            f"{100 * math.expm1(p1.violation):.1f} % at a stationary point "
                            "of the violation; IPOPT not run)"}
    run = _verified_run(dp, form, case, raw, refs, constraints)
    run["restarts"] = 0
    return run


def _solve_and_verify(dp, form, case, x0, lower, upper, refs, backend, constraints,
                      warm=None) -> dict:
    raw = form.solve_case(case, x0, lower, upper, backend, warm)
    return _verified_run(dp, form, case, raw, refs, constraints)


def _verified_run(dp, form, case, raw, refs, constraints) -> dict:
    k, geometry = form.design_of(raw["x"])
    ver = verify(dp, k, geometry, tracked_shapes=form.tracked_shapes(raw["x"]),
                 constraints=constraints)
    terms = objective_terms(dp, k, geometry)
    return {"case": case.description, "status": raw["status"], "raw": raw, "k": k,
            "geometry": geometry, "verification": ver, "terms": terms,
            "objective": weighted_objective(dp, terms, refs)}


def _longest_first(cases, walls: dict[str, float]) -> list:
    """The order to dispatch cases in: with one case left per worker at the end, the slowest
    would otherwise start last and run alone. By each case's last IPOPT time with this
    formulation; cases not solved yet first, later cases of the enumeration first among them
    (more engine modes below the band: on the paper problem those took the most iterations,
    and dispatching them first cut its first solve from 0.54–0.58 to 0.48–0.49 s)."""
    index = {c.description: i for i, c in enumerate(cases)}
    return sorted(cases, key=lambda c: (c.description in walls, -walls.get(c.description, 0.0),
                                        -index[c.description]))


def _better(a, b) -> bool:
    return a["objective"] < b["objective"] - 1e-12


def _best_of(runs):
    """The first verified optimum of lowest objective among runs (None entries allowed)."""
    best = None
    for run in runs:
        if run is not None and _verified_optimum(run) and (best is None or _better(run, best)):
            best = run
    return best


def _least_violating(runs):
    return min(runs, key=lambda r: (r["verification"].max_violation, r["objective"]))


def _no_optimum_message(chosen, solver_status: Status) -> str:
    """Why no case gave a verified optimum, true to the design that is reported instead."""
    if chosen["verification"].satisfied and not chosen["raw"]["iterations"]:
        return (f"no case reached a verified optimum: phase 1 of case '{chosen['case']}' ended "
                "at a point that meets every constraint, but IPOPT was not run from it, so it "
                "is no design")
    if chosen["verification"].satisfied:
        return (f"no case reached a verified optimum: the design shown meets every constraint, "
                f"but IPOPT's status for it is {solver_status}, so it is not an optimum")
    return "no case gave a design that passed verification"
