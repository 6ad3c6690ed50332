"""Multistart within each side case: quasi-random starts in the log rate box, which cases get
them, and the distinct local optima the starts end at.

A side case of the formulation (optim.cases) is still non-convex: on the paper problem the
"5 engine modes below the band" case has one local optimum with engine yaw above the band and a
better one with engine fore-aft above it, and which one IPOPT reaches depends on the start.

Pruning. A case (with all its starts) is pruned only by a lower bound on its optimum that is not
below the best verified objective so far: the optimum of that case in a previous solve over a
box holding this one (`case_driver._relaxation_bounds`). No lower bound exists for a start (a
local solve from it may end anywhere in its case), nor for a DSR or mount-force objective (the
convex relaxation bounds only the rate-deviation objective, over the whole problem). Without a
bound, the extra starts go to the cases whose first local optimum is within `PROMISING` times
the incumbent; the others keep their single start. That choice is a heuristic, not a proof,
and the result says so for every case it leaves out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_STARTS = 16  # starts per case, the declared (or relaxation) start included
PROMISING = 1.5  # extra starts for cases whose first optimum is within this × the incumbent
MAX_CASES = 4  # ... and at most this many of them, most promising first (separations double
# the cases, and sides that do not bind give many cases with the same first optimum)
SEED = 0  # the scrambled Sobol sequence's seed: every solve runs the same starts
SAME_OBJECTIVE_RTOL = 1e-5  # two verified optima are one local optimum when their objectives
SAME_DESIGN_LOG = 1e-2  # and every log-rate agree to these (IPOPT's tolerance is far finer)
HEURISTIC = ("no lower bound on this case's optimum exists (a DSR or mount-force objective has "
             "no convex bound), so it is not pruned; it keeps its one start because its first "
             "local optimum is more than {ratio:g} × the best verified objective: a heuristic, "
             "not a proof that it holds no better design")


def starts(lo: np.ndarray, hi: np.ndarray, n: int, seed: int = SEED) -> np.ndarray:
    """n rate vectors (N/m) spread over the log rate box [lo, hi]: a scrambled Sobol sequence
    with a fixed seed (deterministic). Unscrambled Halton points in 18 dimensions line up in
    their first hundreds (its high-dimension projections are correlated), which on the paper
    case left the better optimum's basin unsampled in 30 starts."""
    if n <= 0:
        return np.zeros((0, len(lo)))
    import warnings

    from scipy.stats import qmc

    with warnings.catch_warnings():  # n not a power of 2: balance is not needed here
        warnings.filterwarnings("ignore", message="The balance properties")
        u = qmc.Sobol(d=len(lo), scramble=True, seed=seed).random(n)
    span = np.log(np.maximum(hi, lo)) - np.log(lo)
    return np.exp(np.log(lo) + u * span)


@dataclass(frozen=True)
class LocalOptimum:
    """One distinct verified local optimum: its objective, case, rates (N/mm) and how many
    starts ended there."""

    objective: float
    case: str
    starts: int
    variables: dict[str, float]

    def to_dict(self) -> dict:
        return {"objective": self.objective, "case": self.case, "starts": self.starts,
                "variables": self.variables}


@dataclass(frozen=True)
class MultistartStats:
    """What the multistart did: starts per case asked for, solves run, cases that got extra
    starts, cases left with one (and why), the distinct verified local optima (best first)."""

    starts_per_case: int
    sequence: str
    solves: int
    multistarted: tuple[str, ...] = ()
    single_start: tuple[dict, ...] = ()  # {case, reason}
    local_optima: tuple[LocalOptimum, ...] = field(default_factory=tuple)
    wall_time_s: float = 0.0

    @property
    def best_objective(self) -> float | None:
        return self.local_optima[0].objective if self.local_optima else None

    def to_dict(self) -> dict:
        return {"starts_per_case": self.starts_per_case, "sequence": self.sequence,
                "solves": self.solves, "multistarted": list(self.multistarted),
                "single_start": list(self.single_start),
                "distinct_local_optima": len(self.local_optima),
                "best_objective": self.best_objective,
                "local_optima": [o.to_dict() for o in self.local_optima],
                "wall_time_s": self.wall_time_s}


AT_BOUND = ("the best verified objective already meets the convex lower bound {bound:.6g} "
            "of the whole problem (certified): no start can beat it")
BOUND_RTOL = 1e-6  # a verified design may sit below the bound by the verification tolerance


def meets_bound(objective: float, bound: float) -> bool:
    return objective <= bound + BOUND_RTOL * max(abs(bound), 1e-12)


CAPPED = ("heuristic: only the {n} most promising cases (lowest first verified objective) get "
          "extra starts; this one keeps its one start, which is no proof that it holds no better "
          "design")


LIMITED = ("its first solve stopped at the iteration or time limit (design.solver.max_iter, "
           "--max-iter): more starts would spend that budget again, so it keeps one start")


def promising(first: dict[str, float | None], incumbent: float | None,
              ratio: float = PROMISING, limited=(), most: int = MAX_CASES,
              designs: dict[str, np.ndarray] | None = None) -> tuple[list[str], list[dict]]:
    """Which cases get extra starts: those whose first verified optimum is within ratio × the
    incumbent and those without a verified optimum yet (nothing is known against them), the
    most promising `most` of them (lowest first objective, then those without one); never
    those in `limited` (their first solve hit the iteration limit). designs: case → rates of
    its first optimum; a case whose first optimum is the same design as a more promising
    case's (a separation side that does not bind) comes after every distinct one.
    first: case → its first verified objective (None: none). Returns (kept, left with reasons)."""
    kept, left = _promising(first, incumbent, ratio, limited)
    kept.sort(key=lambda d: (first[d] is None, first[d] or 0.0))
    if designs:
        seen: list[np.ndarray] = []
        distinct, repeats = [], []
        for d in kept:
            k = designs.get(d)
            same = k is not None and any(
                np.max(np.abs(np.log(k) - np.log(s0))) <= SAME_DESIGN_LOG for s0 in seen)
            (repeats if same else distinct).append(d)
            if k is not None and not same:
                seen.append(k)
        kept = distinct + repeats
    left += [{"case": d, "reason": CAPPED.format(n=most)} for d in kept[most:]]
    return kept[:most], left


def _promising(first, incumbent, ratio, limited) -> tuple[list[str], list[dict]]:
    kept, left = [], []
    for case, value in first.items():
        if case in limited:
            left.append({"case": case, "reason": LIMITED})
        elif value is None or incumbent is None or value <= ratio * max(incumbent, 0.0) or \
                incumbent <= 0 and value <= incumbent:
            kept.append(case)
        else:
            left.append({"case": case, "reason": HEURISTIC.format(ratio=ratio)})
    return kept, left


def clusters(found: list[tuple]) -> list[list[tuple]]:
    """Group verified optima (objective, case, rates N/m, ...) that are one local optimum: the
    same objective and every log-rate within SAME_DESIGN_LOG; best group first, each group's
    best item first."""
    groups: list[list] = []
    for item in sorted(found, key=lambda t: t[0]):
        value, k = item[0], item[2]
        for g in groups:
            v0, k0 = g[0][0], g[0][2]
            if abs(value - v0) <= SAME_OBJECTIVE_RTOL * max(abs(v0), 1e-300) and \
                    np.max(np.abs(np.log(k) - np.log(k0))) <= SAME_DESIGN_LOG:
                g.append(item)
                break
        else:
            groups.append([item])
    return groups


def distinct_optima(found: list[tuple], names) -> list[LocalOptimum]:
    """Cluster verified optima (objective, case, rates N/m, geometry) by objective and rate
    distance (max |Δ ln k|); best first. names(k, geometry) gives the design's variables by
    result name (N/mm, mm, deg)."""
    return [LocalOptimum(float(g[0][0]), g[0][1], len(g), names(*g[0][2:]))
            for g in clusters(found)]


def report_lines(stats) -> list[str]:
    """Plain lines for the printed and written reports: the multistart and the cases pruned
    (stats: the result's SolverStats)."""
    out = []
    cases = stats.cases if stats is not None else None
    for p in (cases.cases_pruned or []) if cases is not None else []:
        out.append(f"pruned case '{p['case']}': {p['reason']}")
    stage = stats.global_stage if stats is not None else None
    if stage is not None:
        out += stage.report_lines()
    m = stats.multistart if stats is not None else None
    if m is None:
        return out
    out.append(f"multistart: {m.starts_per_case} starts per case ({m.sequence}) in "
               f"{len(m.multistarted)} case(s), {m.solves} local solves, "
               f"{len(m.local_optima)} distinct verified local optima, best "
               + ("none" if m.best_objective is None else f"{m.best_objective:.6g}")
               + f", {m.wall_time_s:.2f} s")
    for o in m.local_optima[:5]:
        out.append(f"  local optimum {o.objective:.6g} in '{o.case}' ({o.starts} start(s))")
    if len(m.local_optima) > 5:
        out.append(f"  ... {len(m.local_optima) - 5} more in result.json")
    for reason in dict.fromkeys(x["reason"] for x in m.single_start):
        n = sum(x["reason"] == reason for x in m.single_start)
        out.append(f"  one start only in {n} case(s): {reason}")
    return out
