"""One design for every variant of a problem file: the stacked problem.

One design vector k (the variables every variant shares), every variant's model side by side
(`optim.global_search.SmoothModel`: exact first derivatives in x = ln k), every constraint
of every variant, and the objective over variants as declared (`design.variants_objective`):
- worst: min τ subject to τ ≥ J_v(k) for each variant v (the epigraph form: the max itself
  is not smooth), with J_v the variant's weighted objective, each term divided by that
  variant's own baseline value as a single problem's are;
- weighted: min Σ_v w_v J_v(k) (`design.variant_weights`, 1 where not given).

Search: SLSQP from the 8 axis patterns of the rate box, the declared start and scrambled Sobol
points, then basin hopping from the best; every end point is judged by the plain numpy
verification of each variant alone (`optim.verify.verify`, the rate bounds), the objective
recomputed from `optim.objective.objective_terms`; only a design every variant accepts is
returned. The status is optimal when SLSQP's last run from the best ends at a KKT point of the
stacked problem and the design passes every variant's verification: a local optimum (the
multistart is a heuristic, not a proof of global optimality).

Not covered (refused with the reason): what the smooth model does not cover
(`global_search.unsupported`: geometry variables, modal damping, decoupling/separation
constraints, objective terms other than dsr_idle, mount_force_sum, rate_deviation) and the
dsr_band term (its own epigraph is per single problem here), and a parts catalogue (its
branch-and-bound, optim.catalogue_search, works on one problem).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from mountopt.optim.design import DesignProblem
from mountopt.optim.result import Status

STARTS = 4  # Sobol starts besides the 8 axis patterns and the declared start
HOPS = 4  # basin-hopping restarts from the best
HOP = 0.3  # their perturbation in ln k
MAX_ITER = 200  # SLSQP iterations per local search
CONFIRM_ITER = 500
FTOL = 1e-9
SEED = 1
ACTIVE_RTOL = 1e-6  # a variant whose objective is within this of the worst is active


@dataclass
class Member:
    """One variant in the stack: its design problem, constraints, baseline refs, weight."""

    name: str
    dp: DesignProblem
    constraints: list
    refs: dict
    weight: float
    model: object = None  # global_search.SmoothModel


def unsupported(members: list[Member]) -> str | None:
    from mountopt.optim.global_search import unsupported as smooth_unsupported

    for m in members:
        why = smooth_unsupported(m.dp, m.constraints)
        if why is None and m.dp.spec.weights.get("dsr_band"):
            why = "the objective has a dsr_band term"
        if why is None and m.dp.problem.catalogue is not None:
            # continuous rates would not be parts: branch-and-bound runs on one problem
            why = ("design.catalogue: the parts are chosen by branch-and-bound on one "
                   "problem, not over variants")
        if why:
            return f"variant {m.name}: {why}"
    return None


class Stack:
    """The stacked NLP in z = ln k (weighted) or z = [ln k, τ] (worst)."""

    def __init__(self, members: list[Member], mode: str):
        from mountopt.optim.global_search import SmoothModel

        self.members, self.mode = members, mode
        for m in members:
            m.model = SmoothModel(m.dp, m.constraints, m.refs)
        self.n = len(members[0].dp.variables)
        self._cache = None

    def _at(self, z):
        z = np.asarray(z, dtype=float)
        if self._cache is not None and np.array_equal(self._cache[0], z):
            return self._cache[1:]
        x = z[:self.n]
        k = np.exp(x)
        parts = [m.model.evaluate(k) for m in self.members]
        g = [p[2] for p in parts]
        dg = [p[3] for p in parts]
        if self.mode == "worst":
            tau = z[self.n]
            fun, dfun = tau, np.append(np.zeros(self.n), 1.0)
            dg = [np.hstack([d, np.zeros((len(d), 1))]) for d in dg]
            g += [np.array([tau - f for f, _, _, _ in parts])]
            dg += [np.hstack([-np.vstack([df for _, df, _, _ in parts]),
                              np.ones((len(parts), 1))])]
        else:
            fun = sum(m.weight * p[0] for m, p in zip(self.members, parts, strict=True))
            dfun = sum(m.weight * p[1] for m, p in zip(self.members, parts, strict=True))
        value = (float(fun), np.asarray(dfun, dtype=float), np.concatenate(g), np.vstack(dg))
        self._cache = (z.copy(), *value)
        return value

    def fun(self, z):
        return self._at(z)[0]

    def jac(self, z):
        return self._at(z)[1]

    def cons(self, z):
        return self._at(z)[2]

    def cons_jac(self, z):
        return self._at(z)[3]

    def start(self, x) -> np.ndarray:
        if self.mode != "worst":
            return np.asarray(x, dtype=float)
        k = np.exp(x)
        return np.append(x, max(m.model.evaluate(k)[0] for m in self.members))

    def accept(self, z) -> None:
        for m in self.members:
            m.model.accept(np.asarray(z, dtype=float)[:self.n])

    def local_search(self, x0, lo, hi, max_iter: int = MAX_ITER):
        from scipy.optimize import minimize

        for m in self.members:
            m.model.below = None  # each mode on its nearer side of each variant's band
            m.model.start_tracking(np.exp(x0))
        bounds = list(zip(lo, hi, strict=True)) + ([(None, None)] if self.mode == "worst"
                                                   else [])
        with np.errstate(all="ignore"):
            res = minimize(self.fun, self.start(x0), jac=self.jac, method="SLSQP",
                           bounds=bounds, callback=self.accept,
                           constraints=[{"type": "ineq", "fun": self.cons,
                                         "jac": self.cons_jac}],
                           options={"maxiter": max_iter, "ftol": FTOL})
        return np.clip(res.x[:self.n], lo, hi), res


@dataclass(frozen=True)
class VariantCheck:
    """One variant at a design, by the plain numpy model alone."""

    name: str
    satisfied: bool
    objective: float  # the variant's weighted objective (terms / its own baseline's)
    terms: dict  # raw term values
    refs: dict  # its baseline values (normalisers)
    checks: list  # optim.constraints.Check (declared constraints, then the rate bounds)
    max_violation: float


def evaluate(member: Member, k) -> VariantCheck:
    from mountopt.optim.objective import objective_terms, weighted_objective
    from mountopt.optim.verify import bound_checks, verify

    ver = verify(member.dp, k, constraints=member.constraints)
    checks = ver.checks + bound_checks(member.dp, k)
    terms = objective_terms(member.dp, k)
    worst = max([0.0] + [-c.margin / max(abs(c.limit), 1e-12) for c in checks
                         if not c.satisfied])
    return VariantCheck(member.name, all(c.satisfied for c in checks),
                        weighted_objective(member.dp, terms, member.refs), terms, member.refs,
                        checks, worst)


def combined(mode: str, members: list[Member], checks: list[VariantCheck]) -> float:
    if mode == "worst":
        return max(c.objective for c in checks)
    return float(sum(m.weight * c.objective for m, c in zip(members, checks, strict=True)))


@dataclass(frozen=True)
class StackedSolve:
    status: Status
    k: np.ndarray | None  # None: no end point passed every variant's verification
    objective: float | None
    per_variant: tuple[VariantCheck, ...]
    least_violating: np.ndarray | None
    starts: int
    verified_ends: int
    slsqp_message: str
    wall_time_s: float
    notes: list = field(default_factory=list)


def solve(members: list[Member], mode: str, *, starts: int = STARTS, hops: int = HOPS,
          seed: int = SEED, progress=None) -> StackedSolve:
    from mountopt.optim import multistart
    from mountopt.optim.global_search import axis_patterns

    t0 = time.perf_counter()
    stack = Stack(members, mode)
    dp0 = members[0].dp
    box = (dp0.lower, dp0.upper)
    lo, hi = np.log(box[0]), np.log(np.maximum(box[1], box[0]))
    x_start = np.log(np.clip(dp0.start, *box))
    seeds = [x_start] + axis_patterns(dp0, lo, hi) + list(np.log(multistart.starts(
        *box, starts, seed=seed)))

    def judged(x):
        k = np.exp(x)
        checks = [evaluate(m, k) for m in members]
        return k, checks, all(c.satisfied for c in checks), combined(mode, members, checks)

    best, closest, verified = None, None, 0
    for x0 in seeds:
        x, _ = stack.local_search(x0, lo, hi)
        k, checks, ok, value = judged(x)
        verified += ok
        if ok and (best is None or value < best[1]):
            best = (k, value)
        violation = max(c.max_violation for c in checks)
        if closest is None or violation < closest[1]:
            closest = (k, violation)
        if progress:
            progress()
    rng = np.random.default_rng(seed)
    for _ in range(hops if best is not None else 0):
        x0 = np.clip(np.log(best[0]) + rng.uniform(-HOP, HOP, len(lo)), lo, hi)
        x, _ = stack.local_search(x0, lo, hi)
        k, _, ok, value = judged(x)
        verified += ok
        if ok and value < best[1] * (1 - 1e-9):
            best = (k, value)
        if progress:
            progress()
    message, status = "no end point passed every variant's verification", Status.NO_DESIGN
    if best is not None:  # SLSQP once more from the best: its word on a KKT point
        x, res = stack.local_search(np.log(best[0]), lo, hi, CONFIRM_ITER)
        k, _, ok, value = judged(x)
        if ok and value <= best[1] * (1 + 1e-9):
            best = (k, value)
        message = f"SLSQP {res.status}: {res.message}"
        status = Status.OPTIMAL if res.success and ok else Status.OPTIMAL_INACCURATE
    k = None if best is None else best[0]
    per = tuple(evaluate(m, k if k is not None else closest[0]) for m in members)
    return StackedSolve(status, k, None if best is None else combined(mode, members, list(per)),
                        per, None if best is not None else closest[0], len(seeds) + hops,
                        verified, message, time.perf_counter() - t0)


def active_variants(mode: str, members: list[Member], per: tuple[VariantCheck, ...]
                    ) -> list[str]:
    """worst: the variants whose objective is the worst (within ACTIVE_RTOL); weighted: the
    one contributing most."""
    if mode == "worst":
        top = max(c.objective for c in per)
        return [c.name for c in per if c.objective >= top - ACTIVE_RTOL * max(abs(top), 1e-12)]
    contrib = [m.weight * c.objective for m, c in zip(members, per, strict=True)]
    return [per[int(np.argmax(contrib))].name]
