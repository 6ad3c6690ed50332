"""Convex relaxation of the declared design problem (cvxpy + Clarabel).

Before any search, this tells whether the covered targets can be met at all within the rate
bounds, and how far each rate may move.

Model. The LMIs are stated on the engine on a rigid base derived from the declared vehicle
(`model.presets.rigid_base(system, dp.body)`: every other body fixed). For a one-body problem
that IS the declared model and the relaxation is rigorous. For a coupled model (13/16 DOF) it
is not: mode constraints of the coupled model (engine-dominated modes by KEF) do not imply any
LMI of the rigid-base model (a chassis or wheel mode coupled into an engine mode can push the
engine-dominated frequency either way), so a rigid-base certificate proves infeasibility of the
rigid-base statement only; the coupled frequencies at the max-margin design show the gap.
Compliance IS rigorously relaxed on the rigid base (the engine block of K⁻¹ of the coupled
model dominates the inverse of the engine block: f_eᵀ(K⁻¹)_ee f_e ≥ f_eᵀ K_ee⁻¹ f_e).

With K affine in the variables (K = B diag(r) Bᵀ, r = r₀ + P k) the generalised eigenvalues
ω² of (K, M) are constrained through A(x) = Rᵀ K R / ω_ref², R = D·Ms^-½ (D = diag(M)^-½,
Ms = D M D as in methods.md "Scaling"), x = k / k_nominal; eig(A) = (f / f_ref)² exactly, so
every margin is in those units and every matrix entry is O(1).

What the declared constraints imply (convex statements used):
- Windows. On the rigid base every mode is a body mode and the KEF assignment of
  `optim.design.identify` is a bijection between the body's DOFs and its modes. With per-DOF
  intervals [lo_j, hi_j] (several windows on one label intersected, an unwindowed DOF
  [0, ∞)), a bijection σ with ω²_σ(j) ∈ [lo_j², hi_j²] implies, for the sorted eigenvalues,
  ω²_(i) ≥ (sorted lo²)_i and ω²_(i) ≤ (sorted hi²)_i, hence the Ky Fan statements
    sum of the m lowest ω² ≥ sum of the m lowest lo²   (concave ≥: convex, an LMI)
    sum of the m highest ω² ≤ sum of the m highest hi² (convex ≤: an LMI), m = 1..n.
  m = 1 gives K − aM ⪰ 0 with a = min lo² (non-trivial only when every DOF has a window) and
  bM − K ⪰ 0 with b = max hi²; m = n is the trace (linear). Statements implied by the box
  alone (K is monotone in every rate) or by the m = 1 statement are dropped. Not imposed
  (implied but not in this family): which mode carries which window, per-rank bounds such as
  ω²_(1) ≤ (sorted hi²)_1, and mixed statements such as ω²_max − ω²_min ≤ max(hi_j² − lo_k²).
- Bands (isolation / exclusion): no body mode in (lo, hi). The allowed set [0, ∞) minus the
  bands is a union of intervals I_1 … I_r. "Every mode in I_s" is convex (a case per s); a
  spread of the modes over several intervals is not. A spread whose counts cannot be matched
  to the windows (bipartite matching of DOFs to intervals) is eliminated exactly; a spread that
  survives is NOT covered, and then infeasibility of all convex cases certifies nothing: the
  answer is `unknown` unless the windows-only relaxation (valid for every case) is infeasible.
- Compliance fᵀK_s⁻¹f ≤ t (static stiffness: rates × static ratio): [[K_s, f], [fᵀ, t]] ⪰ 0.
- Rate ratios rᵃ ≤ max·rᵇ: linear in the rates, so exact (and exact for the declared coupled
  model too, being about the rates alone); in every case, with the compliance statements.
- Links and box bounds: exact (affine rate map).
Not covered: decoupling (KEF), separation, per-axis deflection limits, DSR, band spreads
(mixed cases) that survive elimination, mount positions and angles (fixed at the declared
geometry: K is not affine in them).

Outputs (see `Relaxation`): per convex case a max-margin problem (maximise m with every
statement holding with margin m: K − aM ⪰ mI-type in the scaled form); m > 0 gives a strictly
feasible design (checked with numpy eigenvalues), m < 0 a Farkas certificate (its duals),
checked independently in numpy (`check_certificate`). Tightest bounds: one DPP problem per
case with a Parameter c, min c·x for c = ±eᵢ, canonicalised once, re-solved 2n times; each
reported bound is the dual (Lagrangian) bound recomputed in numpy from the solver's duals, so
it is a certified outer bound of the convex set however inexact the solver was.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from mountopt.model import units
from mountopt.optim.cases import compositions
from mountopt.optim.certificate import Certificate, Checker
from mountopt.optim.conic import SOLVERS, CaseProblem, deviation_box_min
from mountopt.optim.constraints import (
    Band,
    Constraint,
    Window,
    allowed_intervals,
    declared_constraints,
    intersect,
    within_tolerance,
)
from mountopt.optim.design import DesignProblem
from mountopt.optim.result import RelaxationStats, SolverStats, Status
from mountopt.optim.rigid_base import (
    ComplianceLMI,
    LinearRates,
    RigidBaseModel,
    Spectral,
    Statement,
    ratio_rows,
    spectral_statements,
)
from scipy.optimize import linear_sum_assignment

MARGIN_TOL = 1e-7  # |margin| below this (in (f/f_ref)² units): numerically on the boundary
MIXED_CASES_MAX = 10_000


# ------------------------------------------------------------------------------- the cases


@dataclass
class RelaxationCase:
    name: str
    kind: str  # "convex" | "eliminated" | "not covered"
    statements: list = field(default_factory=list)
    intervals_hz: list | None = None
    reason: str = ""
    verdict: str = "pending"  # feasible | infeasible (certified) | infeasible | unknown | ...
    margin: float | None = None
    k: np.ndarray | None = None
    status: Status | None = None
    solver_status: str | None = None
    check: dict | None = None
    design_check: list | None = None
    certificate: Certificate | None = None
    bounds: dict | None = None
    problem: CaseProblem | None = None

    def to_dict(self, names) -> dict:
        out = {"name": self.name, "kind": self.kind, "verdict": self.verdict,
               "statements": [s.statement for s in self.statements]}
        if self.reason:
            out["reason"] = self.reason
        if self.intervals_hz is not None:
            out["intervals_hz"] = [[lo, None if math.isinf(hi) else hi]
                                   for lo, hi in self.intervals_hz]
        if self.status is not None:
            out["solver"] = {"status": str(self.status), "return_status": self.solver_status}
        if self.margin is not None:
            out["margin"] = self.margin
        if self.k is not None:
            out["max_margin_design_n_per_mm"] = {n: units.to_n_per_mm(float(v))
                                                 for n, v in zip(names, self.k, strict=True)}
        if self.design_check is not None:
            out["design_check"] = self.design_check
        if self.check is not None:
            out["certificate_check"] = self.check
        return out


def _matchable(intervals, allowed, counts) -> bool:
    """Can the DOFs be assigned to count-many slots of each allowed interval, each DOF's
    window meeting its slot's interval? (exact feasibility in eigenvalue space)"""
    slots = [s for s, c in enumerate(counts) for _ in range(c)]
    cost = np.array([[0.0 if intersect(iv, allowed[s]) else 1.0 for s in slots]
                     for iv in intervals])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].sum()) == 0.0


# --------------------------------------------------------------------------------- result


@dataclass
class Relaxation:
    """Result of `relax`. Rates in N/m aligned with dp.variables; `bounds` in N/mm.

    feasible: True — a convex case (every body mode on one side of each band, with the window
    statements and compliance) has a design meeting all its statements (numpy re-check);
    False — every case is excluded (eliminated exactly, or a Farkas certificate that passed
    the numpy check); None — unknown (band spreads not covered, numerically borderline, or a
    solver failure). It is about the covered statements only (`covers`), necessary
    conditions for the declared problem. certified_infeasible: feasible is False AND the model
    is the declared one (a one-body problem without position/angle variables), so the
    declared problem is proven infeasible within the rate bounds. status: the shared
    vocabulary for the relaxation's own solves (INFEASIBLE when every case is excluded; ERROR
    / LIMIT when a solver failure leaves the answer unknown). rigorous: False for a coupled
    model or with position/angle variables — then the bounds and the max-margin design come
    from the rigid-base statements and are not guaranteed to contain the declared optimum.
    """

    status: Status
    feasible: bool | None
    certified_infeasible: bool
    certificate: dict | None
    lower: np.ndarray
    upper: np.ndarray
    bounds: dict[str, tuple[float, float]]
    max_margin_design: np.ndarray | None
    margin: float | None
    covers: list[str]
    does_not_cover: list[str]
    model: str
    coupled_frequencies_hz: list | None
    stats: SolverStats
    cases: list[dict]
    rigorous: bool = True
    declared_lower: np.ndarray | None = None
    declared_upper: np.ndarray | None = None
    names: list[str] = field(default_factory=list)
    primal_lower: np.ndarray | None = None
    primal_upper: np.ndarray | None = None
    bound_designs_lower: np.ndarray | None = None  # row i: the design minimising rate i
    bound_designs_upper: np.ndarray | None = None
    bounds_source: str = ""
    rigid_base_frequencies_hz: list | None = None
    max_margin_verified: bool | None = None
    max_margin_violations: list[str] = field(default_factory=list)
    f_ref_hz: float | None = None
    notes: list[str] = field(default_factory=list)
    gap: list[dict] = field(default_factory=list)  # body modes: rigid base vs declared, Hz
    candidates: list = field(default_factory=list, repr=False)  # `_candidates`: RelaxationCases

    @property
    def verdict(self) -> str:
        if self.feasible is True:
            return "feasible"
        if self.feasible is False:
            return "infeasible (certified)" if self.certified_infeasible else \
                "infeasible (certified for the rigid-base model only)"
        return "unknown"

    def to_dict(self) -> dict:
        def mm(a):
            return None if a is None else {n: units.to_n_per_mm(float(v))
                                           for n, v in zip(self.names, a, strict=True)}

        return {
            "status": str(self.status),
            "verdict": self.verdict,
            "feasible": self.feasible,
            "certified_infeasible": self.certified_infeasible,
            "rigorous": self.rigorous,
            "model": self.model,
            "f_ref_hz": self.f_ref_hz,
            "certificate": self.certificate,
            "bounds": {k: [float(a), float(b)] for k, (a, b) in self.bounds.items()},
            "declared_bounds": {n: [units.to_n_per_mm(float(a)), units.to_n_per_mm(float(b))]
                                for n, a, b in zip(self.names, self.declared_lower,
                                                   self.declared_upper, strict=True)}
            if self.declared_lower is not None else None,
            "bounds_source": self.bounds_source,
            "primal_bounds": {n: [units.to_n_per_mm(float(a)), units.to_n_per_mm(float(b))]
                              for n, a, b in zip(self.names, self.primal_lower, self.primal_upper,
                                                 strict=True)}
            if self.primal_lower is not None else None,
            "max_margin_design": mm(self.max_margin_design),
            "margin": self.margin,
            "max_margin_verified": self.max_margin_verified,
            "max_margin_violations": self.max_margin_violations,
            "rigid_base_frequencies_hz": self.rigid_base_frequencies_hz,
            "coupled_frequencies_hz": self.coupled_frequencies_hz,
            "gap": self.gap,
            "covers": self.covers,
            "does_not_cover": self.does_not_cover,
            "cases": self.cases,
            "notes": self.notes,
            "stats": self.stats.to_dict(),
        }


# ------------------------------------------------------------------------------------ relax


def _window_intervals(model: RigidBaseModel, constraints) -> tuple[list, list[str]]:
    labels = list(model.system.dof_labels)
    iv = [(0.0, math.inf)] * len(labels)
    for c in constraints:
        if isinstance(c, Window) and c.label in labels:
            j = labels.index(c.label)
            iv[j] = (max(iv[j][0], c.lo_hz), min(iv[j][1], c.hi_hz))
    empty = [f"windows on {labels[j]} ask for [{lo:g}, {hi:g}] Hz (empty)"
             for j, (lo, hi) in enumerate(iv) if lo > hi]
    return iv, empty


def _prune(model: RigidBaseModel, statements) -> tuple[list, list[str]]:
    """Drop statements implied by the box alone: K(k) is monotone in each rate (every ∂K/∂k_i
    is PSD), so every ω²_(i) is monotone too (Weyl)."""
    lam_lo = np.sort(model.omega2(model.dp.lower))
    lam_hi = np.sort(model.omega2(model.dp.upper))
    kept, dropped = [], []
    for s in statements:
        if isinstance(s, Spectral):
            if s.side == "lower" and lam_lo[: s.m].sum() >= s.t * (1 + 1e-9):
                dropped.append(s.statement)
                continue
            if s.side == "upper" and lam_hi[::-1][: s.m].sum() <= s.t * (1 - 1e-9):
                dropped.append(s.statement)
                continue
        kept.append(s)
    return kept, dropped


def relax(dp: DesignProblem, *, solver: str = "CLARABEL",
          constraints: list[Constraint] | None = None) -> Relaxation:
    """The convex relaxation: feasibility (certified), tightest bounds, max-margin design.

    An infeasibility certificate is kept only if the constraints widened by the verification
    tolerance are infeasible too: a certificate must never contradict a design that the
    verification (and so `check`) accepts."""
    solver = solver.upper()
    if solver not in SOLVERS:
        raise ValueError(f"solver {solver!r}: expected one of {SOLVERS}")
    if any(e.dynamic is not None for e in dp.system.elements):
        return not_bounding(dp, solver, NO_CERTIFICATE_DYNAMIC)
    constraints = declared_constraints(dp) if constraints is None else constraints
    exact = _relax(dp, solver, constraints)
    if exact.feasible is not False:
        return exact
    tol = dp.spec.solver.verify_tol
    widened = _relax(dp, solver, within_tolerance(constraints, tol))
    if widened.feasible is False:
        return exact
    return dataclasses.replace(widened, notes=[
        *widened.notes, f"the exact statements are infeasible, but not with the verification "
        f"tolerance ({tol:g}) that check accepts designs by: no certificate is claimed, and "
        "this relaxation is of the widened statements"])


NO_CERTIFICATE_DYNAMIC = (
    "no certificate: the relaxation does not bound a problem with frequency-dependent rates "
    "(its statements are on the eigenvalues of one K(k); a mode here is a root of "
    "det(K(f) − (2πf)²M) = 0 with K(f) the rates at that mode's own frequency)")
NOT_RUN = "not run"


def not_bounding(dp: DesignProblem, solver: str, reason: str) -> Relaxation:
    """The relaxation of a problem it does not bound: not solved, nothing certified (feasible
    None, not rigorous), the declared box as its bounds, the reason in its notes."""
    return Relaxation(
        status=Status.NO_DESIGN, feasible=None, certified_infeasible=False, certificate=None,
        lower=dp.lower.copy(), upper=dp.upper.copy(),
        bounds={nm: (units.to_n_per_mm(float(a)), units.to_n_per_mm(float(b)))
                for nm, a, b in zip(dp.names, dp.lower, dp.upper, strict=True)},
        max_margin_design=None, margin=None, covers=[], does_not_cover=[reason],
        model=NOT_RUN, coupled_frequencies_hz=None,
        stats=SolverStats(name=solver, return_status=NOT_RUN), cases=[], rigorous=False,
        declared_lower=dp.lower, declared_upper=dp.upper, names=dp.names,
        bounds_source=f"declared ({NOT_RUN})", notes=[reason])


def _relax(dp: DesignProblem, solver: str, constraints: list[Constraint]) -> Relaxation:
    t_start = time.perf_counter()
    model = RigidBaseModel(dp)
    checker = Checker(model)
    rigorous = model.declared_is_rigid_base and not dp.geometry
    scope = _Scope()
    compliance = _scope_of(dp, model, constraints, scope)
    cases = _cases(model, constraints, scope)
    solved = []
    for case in cases:
        if case.kind == "convex":
            problem = _solve_case(case, model, checker, compliance, solver, scope)
            solved += [problem] if problem is not None else []
    used = list(dict.fromkeys(s.statement for c in cases for s in c.statements
                              if isinstance(s, Spectral)))
    if used:
        scope.covers.append("implied spectral statements (rigid base): " + "; ".join(used))
    feasible, pure, every = _verdict(cases)
    bounds = _bounds(dp, model, checker, feasible, pure, every, scope)
    best = max((c for c in pure if c.verdict == FEASIBLE and c.k is not None),
               key=lambda c: c.margin, default=None)
    if best is None and every is not None and every.k is not None:
        best = every
        scope.notes.append("max-margin design from the windows-only relaxation (no convex band "
                           "case is feasible): it does not meet the band")
    design = _design_report(dp, model, best, constraints)
    status = _overall_status(cases, feasible)
    stats = SolverStats(
        name=solver, iterations=sum(c.iterations for c in solved) or None,
        wall_time_s=time.perf_counter() - t_start, return_status=str(status),
        relaxation=RelaxationStats(
            solves=sum(c.solves for c in solved), solve_time_s=sum(c.wall for c in solved),
            bound_solves=sum(len(c.bounds["statuses"]) for c in cases if c.bounds),
            first_bound_solve_s=next((c.bounds["first_solve_s"] for c in cases if c.bounds),
                                     None)))
    lower, upper = bounds["lower"], bounds["upper"]
    return Relaxation(
        status=status, feasible=feasible, certified_infeasible=feasible is False and rigorous,
        certificate=_certificate(cases, model, rigorous) if feasible is False else None,
        lower=lower, upper=upper,
        bounds={nm: (units.to_n_per_mm(float(a)), units.to_n_per_mm(float(b)))
                for nm, a, b in zip(dp.names, lower, upper, strict=True)},
        max_margin_design=None if best is None else best.k,
        margin=None if best is None else best.margin,
        covers=scope.covers, does_not_cover=scope.not_covered,
        model=("engine on rigid base (the declared model)" if model.declared_is_rigid_base
               else f"{dp.body} on rigid base (chassis fixed), derived from the declared "
               f"{dp.system.n}-DOF model"),
        coupled_frequencies_hz=design["coupled"], stats=stats,
        cases=[c.to_dict(dp.names) for c in cases], rigorous=rigorous,
        declared_lower=dp.lower, declared_upper=dp.upper, names=dp.names,
        primal_lower=bounds["primal_lower"], primal_upper=bounds["primal_upper"],
        bound_designs_lower=bounds["designs_lower"], bound_designs_upper=bounds["designs_upper"],
        bounds_source=bounds["source"], rigid_base_frequencies_hz=design["rigid_base"],
        max_margin_verified=design["verified"], max_margin_violations=design["violations"],
        f_ref_hz=model.f_ref, notes=scope.notes, gap=design["gap"],
        candidates=[] if feasible is False else _candidates(pure, every))


def rate_deviation_bound(dp: DesignProblem, relaxation: Relaxation) -> float | None:
    """Certified lower bound of the `rate_deviation` term over the relaxed set: the least
    bound over the convex sets that may hold a feasible design (a set without statements is
    the box itself). None when the relaxation excludes every set (no design at all). A bound
    on the declared problem only when `relaxation.rigorous`."""
    if relaxation.feasible is False or not relaxation.candidates:
        return None
    checkers: dict[int, Checker] = {}
    values = []
    for case in relaxation.candidates:
        if case.problem is None:
            values.append(deviation_box_min(dp.baseline, dp.lower, dp.upper))
            continue
        model = case.problem.model
        checker = checkers.setdefault(id(model), Checker(model))
        values.append(case.problem.min_rate_deviation(checker))
    return min(values)


FEASIBLE, CERTIFIED, UNKNOWN = "feasible", "infeasible (certified)", "unknown"
EVERY_CASE = "every case (window and compliance statements only, valid for every spread)"


@dataclass
class _Scope:
    """What the relaxation says about itself, collected while it is built."""

    covers: list[str] = field(default_factory=lambda: [
        "rate bounds (box) and links: exact (the rates are affine in the variables)"])
    not_covered: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _scope_of(dp, model: RigidBaseModel, constraints, scope: _Scope) -> list[ComplianceLMI]:
    """Sort the constraints into covered / not covered; the compliance and rate-ratio
    statements (every case holds them)."""
    body = dp.body
    if not model.declared_is_rigid_base:
        scope.not_covered.append(
            f"the declared {dp.system.n}-DOF coupled model: mode statements are made on the "
            f"{body} on a rigid base, an approximation (not a relaxation) of the coupled "
            "engine-dominated modes; see coupled_frequencies_hz for the gap")
    if dp.geometry:
        scope.not_covered.append("mount positions and angles (fixed at the declared geometry: "
                                 "K is not affine in them); bounds assume the declared geometry")
    compliance, deflections = [], []
    for c in constraints:
        if c.convex == "window" and c.label not in model.system.dof_labels:
            scope.not_covered.append(f"{c.name}: not a DOF of the rigid-base model")
        elif c.convex == "lmi":
            lc = dp.problem.spec.load_cases
            if lc is None or lc.body != body:
                scope.not_covered.append(f"{c.name}: the load acts on another body than {body}")
                continue
            compliance.append(ComplianceLMI(c.load_case, model.load_vectors()[c.load_case],
                                            c.limit_j))
            scope.covers.append(f"{c.name}: Schur complement LMI on the static stiffness "
                                "(rigorous: the rigid-base compliance is a lower bound of the "
                                "coupled one)")
        elif c.convex == "band":
            scope.covers.append(f"{c.name}: the convex cases 'every {body} mode below "
                                f"{c.lo_hz:.3f} Hz' and 'every {body} mode above "
                                f"{c.hi_hz:.3f} Hz'")
        elif c.convex == "linear":  # a rate-ratio limit: linear rows in the rates, exact
            rows = ratio_rows(dp, c)
            compliance += rows
            scope.covers.append(f"{c.name}: {len(rows)} linear rows rate_i <= max x rate_j "
                                "(exact: a statement about the rates alone)")
        elif c.convex in ("per-axis", "rotation"):
            deflections.append(c)
        elif c.convex is None:
            scope.not_covered.append(f"{c.name} (not convex in the rates)")
    for kind, what in (("per-axis", "per-axis static deflection limits"),
                       ("rotation", "static body rotation limits")):
        rows = [c for c in deflections if c.convex == kind]
        if rows:
            cases = sorted({c.load_case for c in rows})
            scope.not_covered.append(f"{what} ({len(rows)} rows, load cases "
                                     f"{', '.join(cases)}): not convex in the rates")
    iv, _ = _window_intervals(model, constraints)
    windowed = {c.label for c in constraints if isinstance(c, Window)}
    if windowed and not (len(set(iv)) == 1 and windowed >= set(model.system.dof_labels)):
        scope.not_covered.append("windows: which mode carries which window (mode identity by "
                                 "KEF is not convex); only the implied spectral statements are "
                                 "imposed")
    return compliance


def _cases(model: RigidBaseModel, constraints, scope: _Scope) -> list[RelaxationCase]:
    """The cases of the problem: convex ones, exactly eliminated ones, uncovered spreads."""
    labels, body, n = model.system.dof_labels, model.body, model.n
    iv, empty = _window_intervals(model, constraints)
    if empty:
        return [RelaxationCase("windows", "eliminated", reason="; ".join(empty))]
    bands = [c for c in constraints if isinstance(c, Band)]
    # an allowed interval below the lowest frequency at the lower box (or above the highest at
    # the upper box) holds no mode of any design in the box: K is monotone in every rate
    f_lo = model.frequencies_hz(model.dp.lower).min() * (1 - 1e-9)
    f_hi = model.frequencies_hz(model.dp.upper).max() * (1 + 1e-9)
    allowed = [a for a in allowed_intervals(bands) if a[1] >= f_lo and a[0] <= f_hi]
    if not allowed:
        return [RelaxationCase("bands", "eliminated", reason=(
            f"every design in the box has its modes in [{f_lo:.4g}, {f_hi:.4g}] Hz, inside the "
            "bands"))]
    pieces = [[p for p in (intersect(w, a) for a in allowed) if p] for w in iv]
    lost = [labels[j] for j, p in enumerate(pieces) if not p]
    if lost:
        return [RelaxationCase("windows and bands", "eliminated",
                     reason=f"the windows of {', '.join(lost)} lie inside a band")]
    hull = [(min(p[0] for p in ps), max(p[1] for p in ps)) for ps in pieces]
    if len(allowed) == 1:
        windows = any(isinstance(c, Window) for c in constraints)
        return [RelaxationCase("windows" if windows else "all constraints", "convex",
                               intervals_hz=hull)]
    cases = []
    for a in allowed:  # every mode in one allowed interval: convex
        ivs = [intersect(w, a) for w in iv]
        name = f"every {body} mode in [{a[0]:.3f}, {a[1]:.4g}] Hz"
        bad = [labels[j] for j, v in enumerate(ivs) if v is None]
        cases.append(RelaxationCase(name, "eliminated",
                                    reason=f"the windows of {', '.join(bad)} do not "
                          "meet this interval") if bad else
                     RelaxationCase(name, "convex", intervals_hz=ivs))
    alive, dead = [], 0
    for j, counts in enumerate(compositions(n, len(allowed))):
        if j > MIXED_CASES_MAX:  # too many to enumerate: treat the rest as possible
            alive.append(counts)
            break
        if sum(1 for c in counts if c) >= 2:
            if _matchable(iv, allowed, counts):
                alive.append(counts)
            else:
                dead += 1
    if dead:
        scope.covers.append(f"band mixed cases: {dead} spread(s) excluded exactly by the "
                            "windows (no assignment of the DOFs' windows to the allowed "
                            "intervals)")
    if alive:
        desc = "; ".join(", ".join(f"{c} in [{allowed[s][0]:.3f}, {allowed[s][1]:.4g}]"
                                   for s, c in enumerate(cnt) if c) for cnt in alive[:6])
        more = "" if len(alive) <= 6 else f" (+{len(alive) - 6} more)"
        scope.not_covered.append(f"band mixed cases (modes on both sides, not convex): "
                                 f"{len(alive)} spread(s) of the {n} {body} modes not excluded "
                                 f"by the windows: {desc}{more}")
        cases.append(RelaxationCase(EVERY_CASE, "convex", intervals_hz=hull))
        cases.append(RelaxationCase(f"{len(alive)} mixed spread(s)", "not covered",
                          reason="modes on both sides of a band: not convex"))
    return cases


def _solve_case(case: RelaxationCase, model, checker, compliance, solver,
                scope) -> CaseProblem | None:
    """Statements of a convex case (pruned), its max-margin problem, the numpy re-checks."""
    lo = [a for a, _ in case.intervals_hz]
    hi = [b for _, b in case.intervals_hz]
    kept, dropped = _prune(model, spectral_statements(lo, hi, model.body))
    for d in dropped:
        note = f"implied by the box alone (dropped): {d}"
        if note not in scope.notes:
            scope.notes.append(note)
    case.statements = kept + compliance
    if not case.statements:
        case.verdict, case.reason = FEASIBLE, "no statement left (all implied by the box)"
        return None
    problem = CaseProblem(model, case.statements, solver)
    case.problem = problem
    res = problem.max_margin()
    case.status, case.solver_status = res["status"], res["solver_status"]
    case.margin, case.certificate = res["margin"], res["certificate"]
    case.verdict = UNKNOWN
    if res["k"] is None:
        case.reason = f"solver: {res['solver_status']}"
        return problem
    ok, case.design_check = model.meets(res["k"], case.statements)
    if ok:
        case.k = res["k"]
    if case.margin > MARGIN_TOL:
        if ok:
            case.verdict = FEASIBLE
        else:
            case.reason = "the max-margin design failed the numpy re-check"
    elif case.margin < -MARGIN_TOL and case.certificate is not None:
        case.check = checker.check_infeasible(case.certificate)
        if case.check["passed"]:
            case.verdict = CERTIFIED
        else:
            case.reason = "the solver's certificate failed the numpy check"
    else:
        case.reason = f"margin {case.margin:.3g}: numerically on the boundary"
    return problem


def _verdict(cases: list[RelaxationCase]
             ) -> tuple[bool | None, list[RelaxationCase], RelaxationCase | None]:
    for c in cases:
        if c.kind == "eliminated":
            c.verdict = CERTIFIED
        elif c.kind == "not covered":
            c.verdict = UNKNOWN
    every = next((c for c in cases if c.name == EVERY_CASE), None)
    pure = [c for c in cases if c is not every and c.kind in ("convex", "eliminated")]
    uncovered = any(c.kind == "not covered" for c in cases)
    if every is not None and every.verdict == CERTIFIED:
        feasible = False  # the windows-only set contains every case
    elif any(c.verdict == FEASIBLE for c in pure):
        feasible = True
    elif all(c.verdict == CERTIFIED for c in pure) and not uncovered:
        feasible = False
    else:
        feasible = None
    return feasible, pure, every


def _candidates(pure, every) -> list[RelaxationCase]:
    """The convex sets that may hold a feasible design (their union is the relaxed set)."""
    if every is not None:  # spreads survive: the windows-only set contains every case
        return [every] if every.verdict != CERTIFIED else []
    return [c for c in pure if c.verdict != CERTIFIED]


def _bounds(dp, model, checker, feasible, pure, every, scope) -> dict:
    """Envelope of the certified bounds over the sets that may hold a feasible design."""
    out = {"lower": dp.lower.copy(), "upper": dp.upper.copy(), "primal_lower": None,
           "primal_upper": None, "designs_lower": None, "designs_upper": None}
    cases = _candidates(pure, every)
    if feasible is False or not cases:
        out["source"] = "declared (no feasible case: the relaxation gives no bounds)"
        return out
    if any(c.problem is None for c in cases):
        out["source"] = "declared (a case with no statement: the box itself)"
        return out
    nv = model.nv
    env = {"lower": np.full(nv, np.inf), "upper": np.full(nv, -np.inf)}
    for key in ("primal_lower", "primal_upper"):
        out[key] = np.full(nv, np.nan)
    for key in ("designs_lower", "designs_upper"):
        out[key] = np.full((nv, nv), np.nan)
    skip = ~model.active
    for c in cases:
        b = c.bounds = c.problem.bounds(checker, skip)
        for side, better in (("lower", np.less), ("upper", np.greater)):
            take = better(b[side], env[side])
            env[side][take] = b[side][take]
            out[f"primal_{side}"][take] = b[f"primal_{side}"][take]
            out[f"designs_{side}"][take] = b[f"designs_{side}"][take]
    out["lower"] = np.clip(env["lower"], dp.lower, dp.upper)
    out["upper"] = np.clip(env["upper"], dp.lower, dp.upper)
    out["source"] = ("relaxation: certified dual bounds (numpy Lagrangian of the solver's "
                     "duals) over " + " | ".join(f"'{c.name}'" for c in cases))
    if skip.any():
        scope.notes.append("rates that do not enter the rigid-base model keep their declared "
                           "bounds: " + ", ".join(np.array(dp.names)[skip]))
    return out


def _design_report(dp, model: RigidBaseModel, best: RelaxationCase | None, constraints) -> dict:
    """Frequencies of the max-margin design on both models (the gap) and its verification."""
    out = {"coupled": None, "rigid_base": None, "gap": [], "verified": None, "violations": []}
    if best is None:
        return out
    from mountopt.model.modal import solve_modes
    from mountopt.optim.design import identify
    from mountopt.optim.verify import verify

    k = best.k
    declared = dp.system_at(k)
    declared_modes = solve_modes(declared)
    rb = model.system.replace_elements(
        [dataclasses.replace(e, rates=tuple(model.rates_at(k)[e.name]))
         for e in model.system.elements])
    rb_modes = solve_modes(rb)
    rb_id = identify(rb, rb_modes, model.body)
    dec_id = identify(declared, declared_modes, model.body)
    ver = verify(dp, k, constraints=constraints)
    out.update(
        coupled=[float(f) for f in declared_modes.frequencies_hz],
        rigid_base=[float(f) for f in rb_modes.frequencies_hz],
        gap=[{"mode": lab, "rigid_base_hz": float(rb_modes.frequencies_hz[j]),
              "declared_hz": (float(declared_modes.frequencies_hz[dec_id[lab]])
                              if lab in dec_id else None)}
             for lab, j in sorted(rb_id.items(), key=lambda t: t[1])],
        verified=ver.satisfied, violations=[c.name for c in ver.checks if not c.satisfied])
    return out


def _certificate(cases: list[RelaxationCase], model, rigorous: bool) -> dict:
    parts = []
    for c in cases:
        if c.kind == "eliminated":
            parts.append({"case": c.name, "kind": "exact (combinatorial)", "reason": c.reason,
                          "passed": True})
        elif c.certificate is not None and c.check is not None:
            parts.append({"case": c.name, "kind": "Farkas (dual of the max-margin problem)",
                          "margin": c.margin, **c.check,
                          "statements": [_statement_dict(s, g) for s, g in
                                         zip(c.certificate.statements, c.certificate.matrices,
                                             strict=True)]})
    scope = "the declared problem" if rigorous else "the rigid-base statements only"
    said = [f"{p['case']}: " + (p["reason"] if "reason" in p else
                                f"Farkas certificate, max over the box {p['max_over_box']:.3g} "
                                "< 0") for p in parts]
    return {
        "summary": ("infeasible within the declared rate bounds: " + "; ".join(said) +
                    f" (certifies {scope})"),
        "check": ("numpy, independent of cvxpy: per statement the dual matrix is repaired (PSD, "
                  "Ky Fan normalisation 0 <= Y <= nu I, tr Y = m nu) so each term phi_b(k) >= 0 "
                  "on the feasible set; phi = sum phi_b is affine in the rates (K from "
                  "model.system.stiffness_matrix); its maximum over the box, each rate at the "
                  "end that maximises its term, is < 0"),
        "cases": parts,
    }


def _statement_dict(s: Statement, matrix) -> dict:
    """A certificate entry: the statement and its physical dual matrix (G: n×n, SI, for a
    spectral statement on (K, M); Z: (n+1)×(n+1) for [[K_s, f], [fᵀ, t]])."""
    if isinstance(s, Spectral):
        return {"statement": s.statement, "kind": "spectral", "side": s.side, "m": s.m,
                "threshold_rad2_s2": s.t, "matrix": np.asarray(matrix).tolist()}
    if isinstance(s, LinearRates):
        return {"statement": s.statement, "kind": "linear", "g": s.g.tolist(),
                "c_n_per_m": s.c, "multiplier": float(np.asarray(matrix).reshape(-1)[0])}
    return {"statement": s.statement, "kind": "compliance", "load_case": s.load_case,
            "load": s.f.tolist(), "limit_j": s.t, "matrix": np.asarray(matrix).tolist()}


def _overall_status(cases: list[RelaxationCase], feasible: bool | None) -> Status:
    if feasible is False:
        return Status.INFEASIBLE
    statuses = [c.status for c in cases if c.status is not None]
    if any(s in (Status.ERROR, Status.LIMIT) for s in statuses) and feasible is None:
        return next(s for s in statuses if s in (Status.ERROR, Status.LIMIT))
    if any(s == Status.OPTIMAL_INACCURATE for s in statuses):
        return Status.OPTIMAL_INACCURATE
    return Status.OPTIMAL
