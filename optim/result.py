"""One status vocabulary and one result type for every solver."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any


class Status(str, Enum):
    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"  # e.g. IPOPT "Solved_To_Acceptable_Level"
    INFEASIBLE = "infeasible"  # proved: a checked certificate or the eigenvalue screen
    LOCALLY_INFEASIBLE = "locally_infeasible"  # a solver found no feasible point: no proof
    NO_DESIGN = "no_design_found"  # no verified design, and no proof that none exists
    LIMIT = "limit"  # iteration or time limit
    ERROR = "error"  # solver failure, or a design that failed verification

    def __str__(self) -> str:
        return self.value


@dataclass
class CaseSolve:
    """What an NLP backend returns for one side case: the point (scaled variables), its
    objective and the backend's own words for how it ended, mapped to Status."""

    x: Any  # numpy array of the formulation's variables
    f: float
    wall: float
    return_status: str
    iterations: int | None
    status: Status
    evaluations: int | None
    lam_x: Any = None  # multipliers (IPOPT only): a warm start for a later solve
    lam_g: Any = None


def _present(obj) -> dict:
    """A dataclass's fields that are set (not None), for a payload."""
    return {f.name: getattr(obj, f.name) for f in fields(obj) if getattr(obj, f.name) is not None}


@dataclass
class CaseStats:
    """What the side-case driver (optim.case_driver) did: each case it ran, screened out or
    pruned, and which one gave the design reported."""

    cases_run: int = 0
    cases_screened_out: list[dict] = field(default_factory=list)  # {case, reason}
    cases_pruned: list[dict] | None = None  # {case, reason}: beaten in a previous, larger box
    workers: int | None = None
    screen: dict | None = None  # optim.cases.Screen.to_dict() of the rate box
    chosen_case: str | None = None
    case_results: list[dict] | None = None  # per case run: status, objective, verified, ...


@dataclass
class RelaxationStats:
    """The convex relaxation's conic solves."""

    solves: int = 0
    solve_time_s: float = 0.0
    bound_solves: int = 0
    first_bound_solve_s: float | None = None


@dataclass
class SolverStats:
    name: str
    iterations: int | None = None
    evaluations: int | None = None
    wall_time_s: float | None = None
    build_time_s: float | None = None
    return_status: str | None = None
    cases: CaseStats | None = None
    relaxation: RelaxationStats | None = None
    multistart: Any = None  # optim.multistart.MultistartStats, when more than one start ran
    global_stage: Any = None  # optim.global_search.GlobalStage, when it was tried

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("name", "iterations", "evaluations", "wall_time_s",
                                             "build_time_s", "return_status")}
        for part in (self.cases, self.relaxation):
            if part is not None:
                out.update(_present(part))
        if self.multistart is not None:
            out["multistart"] = self.multistart.to_dict()
        if self.global_stage is not None:
            out["global_stage"] = self.global_stage.to_dict()
        return out


@dataclass
class Result:
    """A solver's answer. `status` is OPTIMAL only when the solver said so AND the independent
    numpy verification passed; `solver_status` keeps what the solver itself reported."""

    status: Status
    solver_status: Status
    variables: dict[str, float]  # "<element>.<axis>" → N/mm; positions in mm, angles in deg
    objective: float | None
    objective_start: float | None
    verification: Any = None  # optim.verify.Verification
    stats: SolverStats | None = None
    message: str = ""
    k: Any = None  # rates of the design reported (N/m, numpy array), None if none
    geometry: dict[str, Any] = field(default_factory=dict)  # position/angle name → SI array
    terms: dict[str, float] = field(default_factory=dict)  # objective terms at the design
    terms_start: dict[str, float] = field(default_factory=dict)  # ... and at the start
    warm: dict[str, dict] = field(default_factory=dict)  # case → primal-dual point (warm starts)
    robust: Any = None  # optim.robust.RobustReport of a robust solve (design.robust: true)

    @property
    def verified(self) -> bool:
        return self.verification is not None and self.verification.satisfied

    def __repr__(self) -> str:
        obj = "n/a" if self.objective is None else f"{self.objective:.6g}"
        return (f"Result(status={self.status}, solver_status={self.solver_status}, "
                f"objective={obj}, verified={self.verified}, n_vars={len(self.variables)})")


def final_status(solver_status: Status, verified: bool) -> Status:
    """A design that fails verification is never reported optimal."""
    if solver_status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) and not verified:
        return Status.ERROR
    return solver_status
