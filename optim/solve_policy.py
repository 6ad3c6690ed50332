"""How the declared design problem is solved: the policy `mountopt solve` and
`mountopt.solve` share.

The convex relaxation runs first (unless switched off, or the solver options use neither of
its outputs, or the rates are frequency-dependent: it does not bound that problem, so it is
not run and nothing is certified). A certified-infeasible relaxation ends the solve: IPOPT is
not run. On a problem where the relaxation is rigorous its tightest bounds become IPOPT's box
(`relaxed_bounds`), and its max-margin design may be the start (`convex_start`). Then every
side case is solved and verified (`optim.case_driver.solve`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from mountopt.optim.design import DesignProblem
from mountopt.optim.result import Result


@dataclass(frozen=True)
class Solution:
    """A solve of the declared problem: the driver's result (None when the relaxation
    certified the problem infeasible first), the relaxation if it ran, and what the policy
    did (notes)."""

    result: Result | None
    relaxation: object | None  # optim.convex.Relaxation
    notes: tuple[str, ...] = ()

    @property
    def infeasible_by_relaxation(self) -> bool:
        return self.result is None


def relaxation_for(dp: DesignProblem, use: bool = True):
    """The convex relaxation, when the solve options ask for it (None otherwise)."""
    opts = dp.spec.solver
    if not use or not (opts.relaxed_bounds or opts.convex_start):
        return None
    from mountopt.optim.convex import relax

    return relax(dp)


def solve_declared(dp: DesignProblem, *, use_relaxation: bool = True,
                   progress: Callable | None = None, starts: int | None = None) -> Solution:
    """Solve the declared problem the way `mountopt solve` does (see the module docstring).
    starts: starts per side case (default optim.multistart.DEFAULT_STARTS)."""
    from mountopt.model.dynamic_rates import has_dynamic
    from mountopt.optim.case_driver import solve
    from mountopt.optim.multistart import DEFAULT_STARTS

    dynamic = has_dynamic(dp.system)
    relaxation = None if dynamic else relaxation_for(dp, use_relaxation)
    if relaxation is not None and relaxation.certified_infeasible:
        return Solution(None, relaxation)
    lower = upper = start = None
    notes = []
    if dynamic:
        from mountopt.optim.convex import NO_CERTIFICATE_DYNAMIC

        notes.append(NO_CERTIFICATE_DYNAMIC + "; the relaxation was not run and IPOPT keeps "
                     "the declared box")
    if relaxation is not None and dp.spec.solver.relaxed_bounds and relaxation.feasible:
        if relaxation.rigorous:
            lower, upper = relaxation.lower, relaxation.upper
            notes.append("IPOPT box = the convex relaxation's tightest bounds "
                         f"({relaxation.model}); disable with --no-relaxation")
        else:
            why = ("mount positions/angles are variables" if dp.geometry
                   else "the declared model is coupled, the relaxation is on the rigid base")
            notes.append(f"relaxed bounds not applied: the relaxation is not rigorous here "
                         f"({why}) and could cut off the optimum; IPOPT keeps the declared box")
    if relaxation is not None and dp.spec.solver.convex_start and \
            relaxation.max_margin_design is not None:
        start = relaxation.max_margin_design
        notes.append("IPOPT started from the relaxation's max-margin design")
    starts = DEFAULT_STARTS if starts is None else starts
    bound = _objective_bound(dp, relaxation)
    if bound is not None:
        notes.append(f"convex lower bound on the objective {bound:.6g} (rate_deviation, "
                     "rigorous relaxation): the multistart stops once a verified design meets it")
    if dp.spec.robust:
        from mountopt.optim.robust import solve_robust

        result = solve_robust(dp, lower=lower, upper=upper, start=start, progress=progress,
                              starts=starts)
    else:
        result = solve(dp, lower=lower, upper=upper, start=start, progress=progress,
                       starts=starts, objective_bound=bound)
    return Solution(result, relaxation, tuple(notes))


def _objective_bound(dp: DesignProblem, relaxation) -> float | None:
    """A certified lower bound on the weighted objective over the declared problem, where one
    exists (rate_deviation alone, rigorous relaxation: optim.compare.run_convex_bound)."""
    if relaxation is None or not relaxation.feasible:
        return None
    from mountopt.optim.compare import run_convex_bound

    row = run_convex_bound(dp, relaxation)
    return None if row is None or row.get("objective") is None else float(row["objective"])
