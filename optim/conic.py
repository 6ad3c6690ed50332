"""The conic layer of the convex relaxation: cvxpy problems of one case, one status map.

`CaseProblem` holds one convex case's statements (`optim.rigid_base`) as LMIs: its
max-margin problem, its certified rate-deviation bound and its DPP bound problem (built once,
re-solved for every ±eᵢ). The duals come back as physical matrices (`Certificate`) that
`optim.certificate.Checker` re-checks in numpy. Every cvxpy status maps into the shared
vocabulary (`optim.result.Status`) through `CVXPY_STATUS`.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
from mountopt.optim.certificate import Certificate, Checker
from mountopt.optim.result import Status
from mountopt.optim.rigid_base import ComplianceLMI, LinearRates, RigidBaseModel, _symmetric

SOLVERS = ("CLARABEL", "SCS")
SCS_OPTIONS = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000}



class _Lmis:
    """The statements of one case as cvxpy constraints, with their duals → physical matrices."""

    def __init__(self, model: RigidBaseModel, statements, x, margin, a0, ai):
        import cvxpy as cp

        self.model, self.statements = model, statements
        n, nv = model.n, model.nv
        self.handles = []
        amat = ai.reshape(nv, n * n).T
        a_expr = a0 + cp.reshape(amat @ x, (n, n), order="F") if nv else a0
        eye = np.eye(n)
        cons = []
        for s in statements:
            if isinstance(s, ComplianceLMI):
                h = self._compliance(s, x, margin, cp)
            elif isinstance(s, LinearRates):  # (c + g·k)/‖g∘k_nom‖ ≥ margin: distance in x
                gx = s.g * model.nominal
                scale = float(np.linalg.norm(gx)) or 1.0
                h = ("linear", [(s.c + gx @ x) / scale >= margin], scale)
            else:
                tmu = s.t / model.w_ref2
                if s.m == s.n:
                    tr0, tri = float(np.trace(a0)), np.trace(ai, axis1=1, axis2=2)
                    expr = tr0 + tri @ x
                    c = (expr >= tmu + s.n * margin) if s.side == "lower" else \
                        (expr <= tmu - s.n * margin)
                    h = ("trace", [c])
                elif s.m == 1:
                    c = (a_expr - (tmu + margin) * eye >> 0) if s.side == "lower" else \
                        ((tmu - margin) * eye - a_expr >> 0)
                    h = ("lmi", [c])
                else:
                    sv = cp.Variable()
                    z = cp.Variable((n, n), PSD=True)
                    if s.side == "lower":
                        c1 = a_expr - (margin + sv) * eye + z >> 0
                        c2 = s.m * sv - cp.trace(z) >= tmu
                    else:
                        c1 = sv * eye + z - a_expr - margin * eye >> 0
                        c2 = s.m * sv + cp.trace(z) <= tmu
                    h = ("lmi", [c1, c2])
            self.handles.append(h)
            cons += h[1]
        self.constraints = cons

    def _compliance(self, s: ComplianceLMI, x, margin, cp):
        model = self.model
        n, nv = model.n, model.nv
        g = model.R.T @ s.f / (math.sqrt(model.w_ref2) * math.sqrt(s.t))
        s0 = np.zeros((n + 1, n + 1))
        s0[:n, :n] = model.scaled(model.Ks0, "Kstatic_s0")
        s0[:n, n] = s0[n, :n] = g
        s0[n, n] = 1.0
        s0 = _symmetric(f"compliance {s.load_case}", s0)
        si = np.zeros((nv, n + 1, n + 1))
        for i in range(nv):
            si[i, :n, :n] = model.scaled(model.nominal[i] * model.Ksi[i], f"Kstatic_s[{i}]")
        smat = si.reshape(nv, (n + 1) ** 2).T
        expr = s0 + cp.reshape(smat @ x, (n + 1, n + 1), order="F") if nv else s0
        c = expr - margin * np.eye(n + 1) >> 0
        self._tmat = getattr(self, "_tmat", {})
        t = np.zeros((n + 1, n + 1))
        t[:n, :n] = model.R / math.sqrt(model.w_ref2)
        t[n, n] = 1.0 / math.sqrt(s.t)
        self._tmat[s.load_case] = t
        return ("compliance", [c])

    def certificate(self) -> Certificate | None:
        model = self.model
        mats = []
        for s, (kind, cons, *rest) in zip(self.statements, self.handles, strict=True):
            scale = rest[0] if rest else 1.0
            dual = cons[0].dual_value
            if dual is None:
                return None
            if kind == "compliance":
                t = self._tmat[s.load_case]
                mats.append(t @ np.asarray(dual) @ t.T)
            elif kind == "linear":  # the multiplier of (c + g·k) itself (1/(N/m))
                lam = float(np.asarray(dual).reshape(-1)[0])
                mats.append(np.array([[lam / scale]]))
            elif kind == "trace":
                nu = float(np.asarray(dual).reshape(-1)[0])
                mats.append(nu * model.R @ model.R.T / model.w_ref2)
            else:
                y = np.asarray(dual, dtype=float)
                mats.append(model.R @ y @ model.R.T / model.w_ref2)
        return Certificate(list(self.statements), mats)


CVXPY_STATUS = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.OPTIMAL_INACCURATE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    "user_limit": Status.LIMIT,
}


def cvxpy_status(text: str | None) -> Status:
    return CVXPY_STATUS.get(text or "", Status.ERROR)


def _solve(prob, solver: str) -> tuple[Status, str, float, int | None]:
    import cvxpy as cp

    opts = SCS_OPTIONS if solver == "SCS" else {}
    t0 = time.perf_counter()
    try:
        # cvxpy warns "Solution may be inaccurate" on stderr; the status says it already
        # (optimal_inaccurate), and every certificate is re-checked in numpy
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate",
                                    category=UserWarning)
            prob.solve(solver=solver, **opts)
        text = prob.status
    except cp.error.SolverError as exc:
        text = f"solver_error: {exc}"
    wall = time.perf_counter() - t0
    stats = getattr(prob, "solver_stats", None)
    iters = getattr(stats, "num_iters", None) if stats is not None else None
    return cvxpy_status(prob.status if not text.startswith("solver_error") else None), text, \
        wall, iters


class CaseProblem:
    """One convex case: its max-margin problem and its DPP bound problem (built lazily)."""

    def __init__(self, model: RigidBaseModel, statements, solver: str):
        self.model, self.statements, self.solver = model, list(statements), solver
        self.a0, self.ai = model.a_pieces()
        self.lower_x = model.dp.lower / model.nominal
        self.upper_x = model.dp.upper / model.nominal
        self._bound = None
        self.solves = 0
        self.wall = 0.0
        self.iterations = 0

    def _record(self, wall, iters):
        self.solves += 1
        self.wall += wall
        self.iterations += iters or 0

    def max_margin(self) -> dict:
        import cvxpy as cp

        model = self.model
        x = cp.Variable(model.nv)
        margin = cp.Variable()
        lmis = _Lmis(model, self.statements, x, margin, self.a0, self.ai)
        prob = cp.Problem(cp.Maximize(margin),
                          [*lmis.constraints, x >= self.lower_x, x <= self.upper_x])
        status, text, wall, iters = _solve(prob, self.solver)
        self._record(wall, iters)
        out = {"status": status, "solver_status": text, "margin": None, "k": None,
               "certificate": None}
        if status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) and x.value is not None:
            xv = np.clip(np.asarray(x.value, dtype=float), self.lower_x, self.upper_x)
            out.update(margin=float(margin.value), k=xv * model.nominal,
                       certificate=lmis.certificate())
        return out

    def min_rate_deviation(self, checker: Checker) -> float:
        """Certified lower bound of mean((k / k_nominal − 1)²) over the case's set (k_nominal is
        the baseline: the `rate_deviation` term). Weak duality, checked in numpy: φ(k) ≥ 0 on
        the set (the repaired duals of the minimisation, as in `bounds`), so f(k) ≥ f(k) − φ(k)
        ≥ the minimum of that separable quadratic over the box. The box minimum of f (φ = 0)
        is a bound too: the larger of the two is returned (the box alone without duals)."""
        import cvxpy as cp

        model = self.model
        x = cp.Variable(model.nv)
        lmis = _Lmis(model, self.statements, x, 0.0, self.a0, self.ai)
        prob = cp.Problem(cp.Minimize(cp.sum_squares(x - 1) / model.nv),
                          [*lmis.constraints, x >= self.lower_x, x <= self.upper_x])
        status, _, wall, iters = _solve(prob, self.solver)
        self._record(wall, iters)
        solved = status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)
        cert = lmis.certificate() if solved else None
        box = deviation_box_min(model.nominal, model.dp.lower, model.dp.upper)
        if cert is None:
            return box
        c0, g, _ = checker.lagrangian(cert)
        return max(box, deviation_box_min(model.nominal, model.dp.lower, model.dp.upper, c0, g))

    def bounds(self, checker: Checker, skip: np.ndarray) -> dict:
        """min/max of every active variable over the case's set: 2n solves of one DPP problem."""
        import cvxpy as cp

        model = self.model
        nv = model.nv
        if self._bound is None:
            x = cp.Variable(nv)
            c = cp.Parameter(nv)
            lmis = _Lmis(model, self.statements, x, 0.0, self.a0, self.ai)
            prob = cp.Problem(cp.Minimize(c @ x),
                              [*lmis.constraints, x >= self.lower_x, x <= self.upper_x])
            assert prob.is_dpp()
            self._bound = (prob, x, c, lmis)
        prob, x, c, lmis = self._bound
        lower, upper = model.dp.lower.copy(), model.dp.upper.copy()
        primal_lo, primal_hi = lower.copy(), upper.copy()
        designs_lo = np.full((nv, nv), np.nan)
        designs_hi = np.full((nv, nv), np.nan)
        statuses, t_first = [], None
        for i in range(nv):
            if skip[i]:
                continue
            for sense in (+1.0, -1.0):
                cv = np.zeros(nv)
                cv[i] = sense
                c.value = cv
                status, text, wall, iters = _solve(prob, self.solver)
                self._record(wall, iters)
                t_first = wall if t_first is None else t_first
                statuses.append(status)
                if status not in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) or x.value is None:
                    continue  # keep the declared bound (safe)
                xv = np.clip(np.asarray(x.value, dtype=float), self.lower_x, self.upper_x)
                cert = lmis.certificate()
                if cert is None:
                    continue
                b = checker.bound(i, sense, cert)
                if sense > 0:
                    lower[i] = max(lower[i], b)
                    primal_lo[i], designs_lo[i] = xv[i] * model.nominal[i], xv * model.nominal
                else:
                    upper[i] = min(upper[i], b)
                    primal_hi[i], designs_hi[i] = xv[i] * model.nominal[i], xv * model.nominal
        return {"lower": lower, "upper": upper, "primal_lower": primal_lo,
                "primal_upper": primal_hi, "designs_lower": designs_lo,
                "designs_upper": designs_hi, "statuses": statuses, "first_solve_s": t_first}


def deviation_box_min(base, lower, upper, c0: float = 0.0, g=None) -> float:
    """min over lower ≤ k ≤ upper of mean((k/base − 1)²) − (c0 + g·k): separable and convex,
    so each k_i is its stationary point b_i (1 + n g_i b_i / 2) clipped to the box."""
    base = np.asarray(base, dtype=float)
    n = base.size
    g = np.zeros(n) if g is None else np.asarray(g, dtype=float)
    k = np.clip(base * (1 + n * g * base / 2), lower, upper)
    return float(np.mean((k / base - 1) ** 2) - c0 - g @ k)
