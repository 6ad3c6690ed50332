"""Robust design (`design.robust: true`): the declared constraints over the whole tolerance box
of the rates, not only at the nominal rates.

Exact worst cases, where they exist. With the mount positions and angles fixed,
K(r) = Σᵢ rᵢ bᵢbᵢᵀ grows with every rate (each adds a positive semidefinite term) and M is
fixed, so by Weyl's monotonicity theorem (Courant-Fischer) every eigenvalue counted by index is
non-decreasing in every rate: for every rate vector in the box [r(1−t), r(1+t)] the j-th
frequency lies between the j-th frequencies at the all-low and the all-high corners
(`CORNER_BOUND`). So a band or a window holds over the whole box when the modes it names, by
their sorted index at the nominal design, lie on their side at both corners. Likewise the
static work fᵀK⁻¹f is largest at the soft corner (K⁻¹ decreases as K grows).

Not monotone, so not bounded exactly:
- mode identity (which modes are engine modes, which mode is "engine.rz") and decoupling (KEF):
  checked at the corners and on the Monte Carlo sample, not enforced over the box;
- static deflection components: the soft corner is the worst only when a load acts alone on a
  single spring; with several mounts sharing a load a component can grow at a mixed corner. The
  limits are tightened from the soft corner and a fixed sample, then checked on the Monte Carlo;
- DSR and mount forces: sampled only.

The solve tightens the nominal limits (a narrower-band nominal problem is solved by the side
case driver), checks the design at the corners on the plain numpy model, and tightens again by
the ratio the corners show, up to ROUNDS times. The tightened problem is a restriction chosen
from measured ratios, so its infeasibility proves nothing about the robust problem: the status
is then `no_design_found`, never `infeasible`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.dynamic_modes import self_consistent_modes
from mountopt.model.dynamic_modes import system_modes as solve_modes  # self-consistent if dynamic
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.optim.constraints import (
    Band,
    Compliance,
    Decoupling,
    Deflection,
    DsrMax,
    RateRatio,
    Rotation,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import DesignProblem, body_modes, identify
from mountopt.optim.result import Result, Status

ROUNDS = 4  # tighten-and-solve rounds before giving up on a robust design
SAMPLES = 500  # Monte Carlo samples of the final design (fixed seed)
SEED = 0
TIGHTEN_SAMPLES = 64  # fixed rate samples that tighten the deflection limits each round
SAFETY = 1e-3  # relative extra tightening per round, so a limit met at a corner is met inside

CORNER_BOUND = (
    "K(r) = sum_i r_i b_i b_i^T with each term positive semidefinite and M fixed: every sorted "
    "eigenvalue is non-decreasing in every rate (Weyl / Courant-Fischer), so over the tolerance "
    "box the j-th frequency lies between the j-th frequencies at the all-low and all-high "
    "corners")
CORNER_BOUND_DYNAMIC = (
    "dynamic rates: each self-consistent frequency has df/dk_p = phi^T K_p phi / (8 pi^2 f - "
    "phi^T K_f phi) >= 0 where the rates stiffen slower than f^2, so the sorted self-consistent "
    "frequencies at the all-low and all-high corners bound the box when each mode's "
    "f_j(K(f)) - f has a single root (a rubber table stiffening slowly); not a theorem for "
    "every rate law, and the Monte Carlo checks it")
TREATMENTS = {
    "band": "exact corner bound: the sorted-index frequency of each constrained mode at "
            "k(1-tol) and at k(1+tol) on the side of the band the nominal case needs",
    "window": "exact corner bound: the sorted-index frequency at k(1-tol) >= lower edge and at "
              "k(1+tol) <= upper edge",
    "compliance": "exact soft-corner bound: the static work f^T K^-1 f is largest at k(1-tol)",
    "deflection": "soft corner plus sampling: worst at k(1-tol) only when a load acts alone on "
                  f"one spring; limits tightened from the soft corner and {TIGHTEN_SAMPLES} "
                  f"fixed samples, checked on the Monte Carlo sample",
    "decoupling": "sampled: KEF is not monotone in the rates; checked at the corners and on "
                  "the Monte Carlo sample, not enforced over the box",
    "separation": "sampled: mode identity is not monotone in the rates; checked on the Monte "
                  "Carlo sample, not enforced over the box",
    "dsr_max": "sampled: the response is not monotone in the rates; checked on the Monte "
               "Carlo sample, not enforced over the box",
    "rate_ratio": "exact over the box for independent tolerances: the worst ratio is "
                  "rate_i(1+t_i) / (rate_j(1-t_j)); the nominal limit is tightened to it",
    "rotation": "sampled: the static rotation is not monotone in the rates; checked at the "
                "soft corner and on the Monte Carlo sample, not enforced over the box",
}


def treatment_of(c) -> str:
    for kind, cls in (("band", Band), ("window", Window), ("compliance", Compliance),
                      ("deflection", Deflection), ("decoupling", Decoupling),
                      ("separation", Separation), ("dsr_max", DsrMax),
                      ("rate_ratio", RateRatio), ("rotation", Rotation)):
        if isinstance(c, cls):
            return kind
    return "dsr_max"


@dataclass(frozen=True)
class CornerCheck:
    """One statement checked at a corner of the tolerance box on the plain numpy model."""

    name: str
    corner: str  # "low" (every toleranced rate ×(1−t)) or "high" (×(1+t))
    value: float
    limit: float
    satisfied: bool
    unit: str

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class RobustReport:
    """What the robust solve did and how its design fares over the tolerance box."""

    tolerance: dict  # Tolerances.to_dict()
    treatments: tuple[dict, ...]  # {constraint, treatment}
    rounds: int
    tightened: tuple[dict, ...]  # {constraint, declared, enforced nominally, unit}
    corner_checks: tuple[CornerCheck, ...] = ()
    monte_carlo: dict | None = None  # yield with its Wilson interval, violation probabilities
    messages: tuple[str, ...] = ()
    wall_time_s: float = 0.0
    theorem: str = CORNER_BOUND

    @property
    def corners_hold(self) -> bool:
        return bool(self.corner_checks) and all(c.satisfied for c in self.corner_checks)

    def to_dict(self) -> dict:
        return {"tolerance": self.tolerance, "theorem": self.theorem,
                "treatments": list(self.treatments), "rounds": self.rounds,
                "tightened": list(self.tightened), "corners_hold": self.corners_hold,
                "corner_checks": [c.to_dict() for c in self.corner_checks],
                "monte_carlo": self.monte_carlo, "messages": list(self.messages),
                "wall_time_s": self.wall_time_s}

    def lines(self) -> list[str]:
        out = [f"robust design over the tolerance box ({self._tol_words()}): corners "
               f"{'hold' if self.corners_hold else 'DO NOT hold'} after {self.rounds} round(s)"]
        kinds: dict[str, int] = {}
        for t in self.treatments:
            kinds[t["treatment"]] = kinds.get(t["treatment"], 0) + 1
        for text, n in kinds.items():
            out.append(f"  {n} constraint(s): {text}")
        failed = [c for c in self.corner_checks if not c.satisfied]
        for c in failed[:8]:
            out.append(f"  corner {c.corner}: {c.name}: {c.value:.4g} {c.unit} against "
                       f"{c.limit:.4g} {c.unit}: NOT met")
        mc = self.monte_carlo
        if mc:
            y = mc["yield"]
            out.append(f"  Monte Carlo yield at ±tolerance: {100 * y['value']:.1f} % "
                       f"(95 % Wilson {100 * y['low']:.1f}–{100 * y['high']:.1f} %, "
                       f"{y['samples']} samples, seed {mc['seed']})")
        out += [f"  {m}" for m in self.messages]
        return out

    def _tol_words(self) -> str:
        rates = sorted(set(self.tolerance.get("rates_percent", {}).values()))
        return "rates ±" + "/".join(f"{r:g}" for r in rates) + " %" if rates else "no rates"


# ------------------------------------------------------------------------------ corners


def corner_rates(dp: DesignProblem, tol, k) -> tuple[np.ndarray, np.ndarray]:
    """The full rate vectors (3E, N/m) of design k at the all-low and all-high corners."""
    r = np.asarray(dp.rate_vector(np.asarray(k, dtype=float)), dtype=float).reshape(-1)
    return r * (1 - tol.rates), r * (1 + tol.rates)


def system_with_rates(dp: DesignProblem, r: np.ndarray, geometry=None):
    """The design's numpy System with the full rate vector r (3E, N/m)."""
    system = dp.system_at(dp.start, geometry)
    elements = [dataclasses.replace(e, rates=tuple(float(x) for x in r[3 * i: 3 * i + 3]))
                for i, e in enumerate(system.elements)]
    return system.replace_elements(elements)


def sorted_frequencies(system) -> np.ndarray:
    """The sorted (self-consistent, with dynamic rates) frequencies of a system, Hz."""
    import scipy.linalg
    from mountopt.model.system import rate_basis

    if has_dynamic(system):
        return np.sort(self_consistent_modes(system).modes.frequencies_hz)
    B = rate_basis(system)[0]
    r = np.array([x for e in system.elements for x in e.rates], dtype=float)
    lam = scipy.linalg.eigvalsh((B * r) @ B.T, system.mass_matrix())
    return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)


def corner_checks(dp: DesignProblem, tol, k, constraints) -> list[CornerCheck]:
    """Bands and windows by sorted index (exact over the box), engine modes by KEF at each
    corner (the identity the nominal checks use), compliance and deflections at the soft
    corner, decoupling at both corners. All on the plain numpy model."""
    from mountopt.optim.verify import DesignState

    nominal = dp.system_at(k)
    modes = solve_modes(nominal)
    f_nom = modes.frequencies_hz
    systems = dict(zip(("low", "high"), (system_with_rates(dp, r)
                                         for r in corner_rates(dp, tol, k)), strict=True))
    f_corner = {c: sorted_frequencies(s) for c, s in systems.items()}
    corner_modes = {c: solve_modes(s) for c, s in systems.items()}
    ident = identify(nominal, modes, dp.body)
    out: list[CornerCheck] = []
    for c in constraints:
        if isinstance(c, Band):
            for j in body_modes(modes, c.body):
                below = f_nom[j] <= c.lo_hz + 0.5 * (c.hi_hz - c.lo_hz)
                corner, limit = ("high", c.lo_hz) if below else ("low", c.hi_hz)
                f = f_corner[corner][j]
                ok = f <= limit * (1 + 1e-9) if below else f >= limit * (1 - 1e-9)
                out.append(CornerCheck(f"{c.source}: sorted mode {j + 1} ({modes.names[j]}) "
                                       f"{'below' if below else 'above'} the band", corner,
                                       float(f), limit, bool(ok), "Hz"))
            for corner, m in corner_modes.items():  # engine modes by KEF at the corner
                for j in body_modes(m, c.body):
                    f = m.frequencies_hz[j]
                    ok = f <= c.lo_hz * (1 + 1e-9) or f >= c.hi_hz * (1 - 1e-9)
                    out.append(CornerCheck(f"{c.source}: {m.names[j]} (mode {j + 1}, by KEF at "
                                           "the corner) outside the band", corner, float(f),
                                           c.lo_hz if f < c.hi_hz else c.hi_hz, bool(ok), "Hz"))
        elif isinstance(c, Window) and c.label in ident:
            j = ident[c.label]
            for corner, limit in (("low", c.lo_hz), ("high", c.hi_hz)):
                f = f_corner[corner][j]
                ok = f >= limit * (1 - 1e-9) if corner == "low" else f <= limit * (1 + 1e-9)
                out.append(CornerCheck(f"{c.name} (sorted mode {j + 1})", corner, float(f),
                                       limit, bool(ok), "Hz"))
    soft_problem = dataclasses.replace(dp.problem, system=systems["low"])
    state = DesignState(soft_problem, corner_modes["low"],
                        identify(systems["low"], corner_modes["low"], dp.body),
                        dp.spec.solver.verify_tol)
    for c in constraints:
        if isinstance(c, (Deflection, Compliance, Rotation)):
            for chk in c.evaluate(state):
                out.append(CornerCheck(chk.name, "low", chk.value, chk.limit, chk.satisfied,
                                       chk.unit))
    return out


# ----------------------------------------------------------------------- tightening


def _initial_limits(constraints, t: float) -> dict:
    """Nominal limits before any design is known: frequencies scale by √(1±t) when every rate
    that sets them is toleranced, deflections by 1/(1−t)."""
    out = {}
    for i, c in enumerate(constraints):
        if isinstance(c, Band):
            out[i] = (c.lo_hz / np.sqrt(1 + t), c.hi_hz / np.sqrt(1 - t))
        elif isinstance(c, Window):
            out[i] = (c.lo_hz / np.sqrt(1 - t), c.hi_hz / np.sqrt(1 + t))
        elif isinstance(c, Deflection):
            out[i] = c.limit_m * (1 - t)
        elif isinstance(c, Compliance):
            out[i] = c.limit_j * (1 - t)
        elif isinstance(c, RateRatio):  # rate_i(1+t) ≤ max·rate_j(1−t) at every corner
            out[i] = c.max_ratio * (1 - t) / (1 + t)
    return out


def _apply(constraints, limits: dict) -> list:
    out = []
    for i, c in enumerate(constraints):
        if i not in limits:
            out.append(c)
        elif isinstance(c, (Band, Window)):
            lo, hi = limits[i]
            out.append(dataclasses.replace(c, lo_hz=float(lo), hi_hz=float(hi)))
        elif isinstance(c, Deflection):
            out.append(dataclasses.replace(c, limit_m=float(limits[i])))
        elif isinstance(c, Compliance):
            out.append(dataclasses.replace(c, limit_j=float(limits[i])))
        elif isinstance(c, RateRatio):
            out.append(dataclasses.replace(c, max_ratio=float(limits[i])))
    return out


def _tighten_rates(dp, tol, k, seed: int = SEED) -> list[np.ndarray]:
    """The soft corner and TIGHTEN_SAMPLES fixed uniform samples of the full rate vector."""
    rng = np.random.default_rng(seed)
    r0 = np.asarray(dp.rate_vector(k), dtype=float)
    return [r0 * (1 - tol.rates)] + [r0 * (1 + tol.rates * rng.uniform(-1, 1, r0.shape))
                                     for _ in range(TIGHTEN_SAMPLES)]


def _worst_deflections(dp, tol, k, defl) -> dict[int, float]:
    from mountopt.model.loads import element_deflections, static_solve

    worst = {i: 0.0 for i, _ in defl}
    for r in _tighten_rates(dp, tol, k):
        s = system_with_rates(dp, r)
        d = {case: element_deflections(s, u) for case, u in
             static_solve(dataclasses.replace(dp.problem, system=s)).items()}
        for i, c in defl:
            worst[i] = max(worst[i], abs(d[c.load_case][c.element][c.axis]))
    return worst


def _retighten(dp, tol, k, constraints, limits: dict) -> dict:
    """Limits for the next round, from the ratios the corners (and, for deflections, a fixed
    sample) show at design k: never looser than the current ones."""
    from mountopt.model.loads import element_deflections, static_solve

    new = dict(limits)
    nominal = dp.system_at(k)
    modes = solve_modes(nominal)
    f_nom = modes.frequencies_hz
    f_lo, f_hi = (sorted_frequencies(system_with_rates(dp, r)) for r in corner_rates(dp, tol, k))
    ident = identify(nominal, modes, dp.body)
    for i, c in enumerate(constraints):
        if isinstance(c, Band):
            lo, hi = limits[i]
            js = body_modes(modes, c.body)
            below = [j for j in js if f_nom[j] <= c.lo_hz + 0.5 * (c.hi_hz - c.lo_hz)]
            above = [j for j in js if j not in below]
            if below:
                rho = max(f_hi[j] / f_nom[j] for j in below)
                lo = min(lo, c.lo_hz / rho * (1 - SAFETY))
            if above:
                rho = min(f_lo[j] / f_nom[j] for j in above)
                hi = max(hi, c.hi_hz / rho * (1 + SAFETY))
            new[i] = (lo, hi)
        elif isinstance(c, Window) and c.label in ident:
            j = ident[c.label]
            lo, hi = limits[i]
            new[i] = (max(lo, c.lo_hz * f_nom[j] / f_lo[j] * (1 + SAFETY)),
                      min(hi, c.hi_hz * f_nom[j] / f_hi[j] * (1 - SAFETY)))
    defl = [(i, c) for i, c in enumerate(constraints) if isinstance(c, Deflection)]
    if defl:
        from mountopt.model.loads import element_deflections, static_solve

        worst = _worst_deflections(dp, tol, k, defl)
        nominal_d = {case: element_deflections(nominal, u) for case, u in
                     static_solve(dataclasses.replace(dp.problem, system=nominal)).items()}
        for i, c in defl:
            nom = abs(nominal_d[c.load_case][c.element][c.axis])
            if worst[i] > 0 and nom > 0:
                new[i] = min(limits[i], c.limit_m * nom / worst[i] * (1 - SAFETY))
    return new


# ---------------------------------------------------------------------------- solving


def solve_robust(dp: DesignProblem, *, starts: int = 1, lower=None, upper=None, start=None,
                 progress=None, samples: int = SAMPLES, seed: int = SEED) -> Result:
    """The robust solve (see the module docstring). Returns the driver's Result with
    `robust` filled in; its status is OPTIMAL only if the nominal verification passed, the
    solver said optimal and every corner check holds."""
    from mountopt.optim import case_driver
    from mountopt.optim.ipopt import IpoptFormulation

    t0 = time.perf_counter()
    tol = dp.problem.tolerances
    if tol is None:
        raise dp.problem.error("design.robust", True, "expected a `tolerances:` section (for "
                               "example `tolerances: {rates_percent: 15}`) for a robust design")
    if dp.geometry:
        raise dp.problem.error("design.robust", True, "expected fixed mount positions and "
                               "angles: the corner bound needs K linear in the rates")
    declared = declared_constraints(dp)
    t = float(np.max(tol.rates)) if tol.rates.size else 0.0
    limits = _initial_limits(declared, t)
    result, checks, messages, rounds = None, [], [], 0
    if tol.varies_bodies:
        messages.append("mass and inertia tolerances are not in the corner bound (it holds for "
                        "the rates with M fixed): they are sampled by the Monte Carlo only")
    if tol.correlation != "independent":
        messages.append(f"correlation {tol.correlation}: the corners (every rate at its end) "
                        "still bound every sorted frequency of any correlated draw")
    for rounds in range(1, ROUNDS + 1):
        try:
            tightened = _apply(declared, limits)
            form = IpoptFormulation(dp, tightened)
        except Exception as exc:  # a band tightened shut, a window emptied
            messages.append(f"round {rounds}: the tightened problem could not be built ({exc})")
            break
        result = case_driver.solve(dp, formulation=form, lower=lower, upper=upper, start=start,
                                   progress=progress, starts=starts,
                                   extra_constraints=_untightened(declared, tightened))
        if not result.verified or result.k is None:
            messages.append(f"round {rounds}: no verified design of the tightened nominal "
                            f"problem ({result.status})")
            break
        checks = corner_checks(dp, tol, result.k, declared)
        if all(c.satisfied for c in checks):
            break
        limits = _retighten(dp, tol, result.k, declared, limits)
    report = RobustReport(
        tol.to_dict(), tuple({"constraint": c.name, "treatment": TREATMENTS[treatment_of(c)]}
                             for c in declared), rounds, _tightened_rows(declared, limits),
        tuple(checks), _monte_carlo(dp, result, samples, seed) if result is not None and
        result.verified else None, tuple(messages), time.perf_counter() - t0,
        CORNER_BOUND_DYNAMIC if has_dynamic(dp.system) else CORNER_BOUND)
    return _robust_result(result, report, dp)


def _untightened(declared, tightened) -> list:
    """The declared constraints the tightened ones do not already imply (the driver verifies
    both): none of them loosen, so the declared list itself is checked as well."""
    return [c for c, d in zip(declared, tightened, strict=True) if c != d]


def _tightened_rows(declared, limits) -> tuple[dict, ...]:
    rows = []
    for i, c in enumerate(declared):
        if i not in limits:
            continue
        if isinstance(c, (Band, Window)):
            rows.append({"constraint": c.name, "declared": [c.lo_hz, c.hi_hz],
                         "enforced_nominally": [float(x) for x in limits[i]], "unit": "Hz"})
        elif isinstance(c, Deflection):
            rows.append({"constraint": c.name, "declared": units.to_mm(c.limit_m),
                         "enforced_nominally": float(units.to_mm(limits[i])), "unit": "mm"})
        elif isinstance(c, Compliance):
            rows.append({"constraint": c.name, "declared": c.limit_j,
                         "enforced_nominally": float(limits[i]), "unit": "J"})
        elif isinstance(c, RateRatio):
            rows.append({"constraint": c.name, "declared": c.max_ratio,
                         "enforced_nominally": float(limits[i]), "unit": ""})
    return tuple(rows)


def _monte_carlo(dp, result, samples: int, seed: int) -> dict | None:
    """Yield of the design over the tolerances (optim.monte_carlo, the batched model)."""
    from mountopt.optim.monte_carlo import run_monte_carlo

    run = run_monte_carlo(dp, result.k, result.geometry or None, samples=samples, seed=seed)
    return _mc_summary(run, seed)


def _mc_summary(run, seed) -> dict:
    r = run.result
    y = r.yield_estimate.to_dict()
    return {"seed": seed, "samples": r.samples,
            "yield": {"value": y["yield"], "low": y["wilson_95"][0], "high": y["wilson_95"][1],
                      "samples": y["samples"]},
            "violation_probability": {c.name: c.violation_probability for c in r.constraints},
            "notes": list(r.notes)}


def _robust_result(result: Result | None, report: RobustReport, dp) -> Result:
    if result is None:
        raise RuntimeError("robust solve ran no round")
    status = result.status
    message = result.message
    if status == Status.INFEASIBLE:
        status = Status.NO_DESIGN  # a proof about the tightened problem, not the robust one
        message = ("no robust design found: the tightened nominal problem is infeasible, but "
                   "its limits come from measured corner ratios, so this is no proof that the "
                   "robust problem is infeasible")
    elif status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) and not report.corners_hold:
        status = Status.NO_DESIGN
        message = (f"no robust design found in {report.rounds} round(s): the design returned "
                   "meets the declared constraints at the nominal rates but not at every "
                   "corner of the tolerance box (see robust.corner_checks)")
    return dataclasses.replace(result, status=status, message=message, robust=report)

