"""Operating conditions and the band-worst DSR: the worst seat-rail acceleration over the speed
bands the engine really runs in.

Why: idle drifts ±50 rpm with temperature, AC load and gear, and an optimiser told "minimise
the DSR at exactly 850 rpm" puts an antiresonance there, 30× worse 50 rpm away (issue 28). The
engineer's statement is the worst over the band, for each condition the car idles in
(`excitation.conditions`: neutral, drive with its own forces, AC on, ...).

Which bands the `dsr_band` objective takes the worst over (validation refuses two statements):
every declared condition; without conditions, `design.objective.dsr_band.rpm` with the file's
forces; without either, idle_rpm ± tolerances.idle_rpm_band.

The value is the DSR acceleration (mm/s², root-sum-square over the orders at each speed, as
`model.response.dsr_idle`) at its largest over the bands, taken on a FINE_STEP grid and then
refined around the grid's maximum (and every other local maximum of the grid within 2 % of it:
a minimax optimum levels several peaks) by a bounded scalar search, so that no peak between grid
points is missed (a damped mount system's response is smooth on a 1-rpm scale: the narrowest
peak, η = 0.08 at 14 Hz, is 30 rpm wide at the 1st order).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

FINE_STEP = 1.0  # rpm between the points of the grid the band-worst is taken on
SOLVER_STEP = 5.0  # rpm between the points the solvers hold the epigraph on
REFINE_XATOL = 1e-3  # rpm: the refinement's tolerance on the speed of the maximum
PEAK_RTOL = 0.02  # grid peaks this close to the grid's largest are refined too
MAX_PEAKS = 4


@dataclass(frozen=True)
class Condition:
    """An operating condition: its name, speed band [low, high] (rpm) and SI excitation
    (`model.inputs.Excitation`)."""

    name: str
    rpm: tuple[float, float]
    excitation: object

    def to_dict(self) -> dict:
        return {"name": self.name, "rpm": list(self.rpm)}


@dataclass(frozen=True)
class ConditionWorst:
    """The largest DSR over one condition's band and the speed where it occurs."""

    condition: str
    rpm_band: tuple[float, float]
    dsr_mm_s2: float
    rpm: float

    def to_dict(self) -> dict:
        return {"condition": self.condition, "rpm_band": list(self.rpm_band),
                "dsr_acceleration_mm_s2": self.dsr_mm_s2, "rpm": self.rpm}


@dataclass(frozen=True)
class BandWorst:
    """The band-worst DSR over every condition: the value, where, and each condition's."""

    dsr_mm_s2: float
    condition: str
    rpm: float
    per_condition: tuple[ConditionWorst, ...]

    def to_dict(self) -> dict:
        return {"dsr_acceleration_mm_s2": self.dsr_mm_s2, "condition": self.condition,
                "rpm": self.rpm, "definition": DEFINITION,
                "per_condition": [c.to_dict() for c in self.per_condition]}


DEFINITION = (f"largest DSR acceleration (RSS over orders) over each condition's speed band, "
              f"on a {FINE_STEP:g}-rpm grid refined around its maximum")


def band_conditions(problem) -> tuple[Condition, ...]:
    """The conditions the band-worst is taken over (see the module docstring)."""
    conditions = problem.inputs.conditions
    if conditions:
        return conditions
    ex = problem.inputs.excitation
    design = problem.spec.design
    own = design.dsr_band_rpm if design is not None else None
    if own is not None:
        return (Condition("dsr_band", (float(own[0]), float(own[1])), ex),)
    tol = problem.spec.tolerances
    band = tol.idle_rpm_band if tol is not None else 0.0
    if band <= 0:
        raise problem.error("design.objective.dsr_band", "(no band)",
                            "expected a speed band: {weight: w, rpm: [low, high]}, "
                            "excitation.conditions, or tolerances.idle_rpm_band")
    return (Condition("idle band", (ex.idle_rpm - band, ex.idle_rpm + band), ex),)


def condition_problem(problem, condition: Condition):
    """The problem with the condition's excitation (its design, model and everything else
    the same)."""
    if condition.excitation is problem.inputs.excitation:
        return problem
    inputs = dataclasses.replace(problem.inputs, excitation=condition.excitation)
    return dataclasses.replace(problem, inputs=inputs)


def band_grid(rpm: tuple[float, float], step: float) -> np.ndarray:
    """Evenly spaced speeds at most `step` apart over [low, high], both ends included."""
    lo, hi = rpm
    if hi <= lo:
        return np.array([float(lo)])
    return np.linspace(lo, hi, int(np.ceil((hi - lo) / step - 1e-9)) + 1)


def dsr_on(problem, rpm) -> np.ndarray:
    """DSR acceleration (mm/s², RSS over orders; the direct solve's where a modal method
    approximates) at each speed, the problem's own excitation and design."""
    from mountopt.model.response import sweep

    s = sweep(problem, rpm=np.atleast_1d(np.asarray(rpm, dtype=float)))
    a = s.get("direct_dsr_acceleration_mm_s2", s["dsr_acceleration_mm_s2"])
    if a is None:
        raise problem.error("dsr", "(missing)", "the band-worst DSR needs a `dsr` section "
                            "(body, point_mm, direction)")
    return np.asarray(a, dtype=float)


def condition_worst(problem, condition: Condition, step: float = FINE_STEP) -> ConditionWorst:
    """The largest DSR over one condition's band: the grid's maximum, refined between its
    neighbours."""
    from scipy.optimize import minimize_scalar

    p = condition_problem(problem, condition)
    grid = band_grid(condition.rpm, step)
    a = dsr_on(p, grid)
    j = int(np.argmax(a))
    best, at = float(a[j]), float(grid[j])
    for j in _peaks(a):
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        res = minimize_scalar(lambda r: -float(dsr_on(p, [r])[0]), bounds=(lo, hi),
                              method="bounded", options={"xatol": REFINE_XATOL})
        if -res.fun > best:
            best, at = float(-res.fun), float(res.x)
    return ConditionWorst(condition.name, condition.rpm, best, at)


def _peaks(a: np.ndarray) -> list[int]:
    """The grid's local maxima within PEAK_RTOL of its largest, largest first (at most
    MAX_PEAKS): a minimax optimum levels several peaks, any of which may be the true top."""
    if len(a) < 2:
        return []
    padded = np.concatenate([[-np.inf], a, [-np.inf]])
    local = np.flatnonzero((a >= padded[:-2]) & (a >= padded[2:]))
    close = [int(j) for j in local if a[j] >= (1 - PEAK_RTOL) * a.max()]
    return sorted(close, key=lambda j: -a[j])[:MAX_PEAKS]


def band_worst(problem, step: float = FINE_STEP) -> BandWorst:
    """The band-worst DSR of the problem's declared design over every band condition."""
    per = tuple(condition_worst(problem, c, step) for c in band_conditions(problem))
    top = max(per, key=lambda c: c.dsr_mm_s2)
    return BandWorst(top.dsr_mm_s2, top.condition, top.rpm, per)
