"""scipy SLSQP and trust-constr on the same NLP as IPOPT, with exact derivatives.

The objective, constraints, gradient, Jacobian (and, for trust-constr, the Hessian of the
Lagrangian) are CasADi functions of the IPOPT formulation: no finite differences. Each is a
`backend` for `optim.case_driver.solve`, so the same cases, restarts and numpy verification apply.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from mountopt.optim.result import CaseSolve, Status

SCIPY_STATUS_SLSQP = {0: Status.OPTIMAL, 9: Status.LIMIT, 4: Status.LOCALLY_INFEASIBLE}


class _Functions:
    """CasADi functions of one formulation, built once and cached on it."""

    def __init__(self, form):
        import casadi as ca

        X, f = form.X, form.objective_expr
        G = form.g_function(X)
        lam = ca.MX.sym("lam", G.shape[0])
        self.f = ca.Function("f", [X], [f])
        self.grad = ca.Function("grad_f", [X], [ca.gradient(f, X)])
        self.g = ca.Function("g", [X], [G])
        self.jac = ca.Function("jac_g", [X], [ca.jacobian(G, X)])
        self.hess = ca.Function("hess_lag", [X, lam],
                                [ca.hessian(f + ca.dot(lam, G), X)[0]])


def _functions(form) -> _Functions:
    if not hasattr(form, "_scipy_functions"):
        form._scipy_functions = _Functions(form)
    return form._scipy_functions


def _vec(v) -> np.ndarray:
    return np.array(v.full()).reshape(-1)


def slsqp(form, x0, bounds, max_iter: int = 300) -> CaseSolve:
    from scipy.optimize import minimize

    fn = _functions(form)
    lbx, ubx, lbg, ubg = bounds
    eq = np.flatnonzero(lbg == ubg)
    lo = np.flatnonzero((lbg != ubg) & np.isfinite(lbg))
    hi = np.flatnonzero((lbg != ubg) & np.isfinite(ubg))

    def g_all(x):
        return _vec(fn.g(x))

    def jac_all(x):
        return np.array(fn.jac(x).full())

    cons = [{"type": "eq", "fun": lambda x: g_all(x)[eq] - lbg[eq],
             "jac": lambda x: jac_all(x)[eq]}]
    if len(lo):
        cons.append({"type": "ineq", "fun": lambda x: g_all(x)[lo] - lbg[lo],
                     "jac": lambda x: jac_all(x)[lo]})
    if len(hi):
        cons.append({"type": "ineq", "fun": lambda x: ubg[hi] - g_all(x)[hi],
                     "jac": lambda x: -jac_all(x)[hi]})
    t0 = time.perf_counter()
    res = minimize(lambda x: float(fn.f(x)), x0, jac=lambda x: _vec(fn.grad(x)),
                   bounds=list(zip(lbx, ubx, strict=True)), constraints=cons, method="SLSQP",
                   options={"maxiter": max_iter, "ftol": 1e-10})
    wall = time.perf_counter() - t0
    status = SCIPY_STATUS_SLSQP.get(res.status, Status.ERROR)
    return CaseSolve(res.x, float(res.fun), wall, f"SLSQP {res.status}: {res.message}",
                     res.nit, status, res.nfev)


def trust_constr(form, x0, bounds, max_iter: int = 300) -> CaseSolve:
    from scipy.optimize import Bounds, NonlinearConstraint, minimize

    fn = _functions(form)
    lbx, ubx, lbg, ubg = bounds
    con = NonlinearConstraint(lambda x: _vec(fn.g(x)), lbg, ubg,
                              jac=lambda x: np.array(fn.jac(x).full()),
                              hess=lambda x, v: np.array(fn.hess(x, v).full())
                              - np.array(fn.hess(x, np.zeros_like(v)).full()))
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        # "Singular Jacobian matrix. Using SVD decomposition...": scipy's own fallback, on
        # stderr; the result's status and the numpy verification say what came of it
        warnings.filterwarnings("ignore", message="Singular Jacobian matrix")
        res = minimize(lambda x: float(fn.f(x)), x0, jac=lambda x: _vec(fn.grad(x)),
                       hess=lambda x: np.array(fn.hess(x, np.zeros(len(lbg))).full()),
                       bounds=Bounds(lbx, ubx), constraints=[con], method="trust-constr",
                       options={"maxiter": max_iter, "gtol": 1e-8, "xtol": 1e-10})
    wall = time.perf_counter() - t0
    status = trust_constr_status(res.status, res.constr_violation)
    return CaseSolve(res.x, float(res.fun), wall, f"trust-constr {res.status}: {res.message}",
                     res.nit, status, res.nfev)


def trust_constr_status(code: int, violation: float) -> Status:
    """scipy's trust-constr exit code in the one status vocabulary: 1 (gtol) is first-order
    optimal; 2 (xtol) means the step stalled, which is not a proof of optimality."""
    feasible = violation < 1e-6
    if code == 1 and feasible:
        return Status.OPTIMAL
    if code == 2 and feasible:
        return Status.OPTIMAL_INACCURATE
    if code == 0:
        return Status.LIMIT
    return Status.ERROR


BACKENDS = {"slsqp": slsqp, "trust-constr": trust_constr}
