"""Side cases of the non-convex mode constraints, and the eigenvalue screen that proves a rate
box infeasible.

A band (no mode of the excited body inside (lo, hi)) holds when every such mode lies in one of
the allowed intervals around it, so a design spreads its modes over those intervals in some
counts; a separation holds on one side or the other. Two enumerations are built here:

- `side_cases`: the cases IPOPT solves (`optim.ipopt`). Each fixes, for every tracked pair of
  the formulation, the allowed interval it lies in: a windowed pair may take any interval its
  window meets, the other pairs fill the counts in the order of their start frequencies (they
  are interchangeable: the eigenpairs of the formulation may come in any order).
- `screen_box`: the proof `mountopt check` and `mountopt solve` run first. Its cases are derived
  from the constraints alone (never from a start design), and each is ruled out only by a
  theorem (`THEOREM`): a screen that rules out every case proves that no design in the box
  meets the constraints, even within the verification tolerance.

No solver is imported here. Case bounds for IPOPT are on μ = (f / f_ref)², f_ref the
formulation's reference frequency (Hz); the screen works in Hz.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from mountopt.model.dynamic_rates import has_dynamic
from mountopt.model.modal import Modes
from mountopt.optim.constraints import (
    Band,
    Constraint,
    Separation,
    Window,
    allowed_intervals,
    intersect,
    within_tolerance,
)
from mountopt.optim.design import DesignProblem, body_modes

THEOREM = (
    "with the mount positions and angles fixed, K(k) = K0 + sum_i k_i b_i b_i^T grows with "
    "every rate (each adds a positive semidefinite term) and M is fixed, so each sorted "
    "eigenvalue is non-decreasing in every rate (Weyl's monotonicity theorem): at any design in "
    "the box the j-th frequency lies between the j-th frequencies at the softest and at the "
    "stiffest rates. So r distinct modes at or above f need r frequencies of the stiffest "
    "design at or above f, and r distinct modes at or below f need r frequencies of the "
    "softest design at or below f")
TOLERANCE = ("every limit is widened by the verification tolerance first (solver.verify_tol, "
             "relative to the limit, at least 1 Hz), so a proof also covers designs that meet a "
             "constraint only within that tolerance")
SINGLE_BODY = ("every mode of the model is a mode of the {body} (it is the only body), so a "
               "band case places all {n} modes")
COUPLED = ("the model has other bodies: which modes are {body} modes (by kinetic energy) can "
           "change with the rates, so the bands are applied only to the windowed modes, each a "
           "distinct {body} mode")


@dataclass
class SideCase:
    """Bounds of one side-enumeration case of the IPOPT formulation."""

    description: str
    mu_bounds: dict[int, tuple[float, float]] = field(default_factory=dict)
    g_bounds: dict[str, tuple[float, float]] = field(default_factory=dict)


def separation_block(c: Separation) -> str:
    """The name of a separation's constraint block (the key of its side in SideCase.g_bounds)."""
    return f"separation {c.label}-{c.other}"


def _window_intervals(constraints: list[Constraint]) -> dict[str, tuple[float, float]]:
    """label → the intersection (Hz) of the windows declared on it."""
    out: dict[str, tuple[float, float]] = {}
    for c in constraints:
        if isinstance(c, Window):
            lo, hi = out.get(c.label, (0.0, np.inf))
            out[c.label] = (max(lo, c.lo_hz), min(hi, c.hi_hz))
    return out


def compositions(n: int, parts: int):
    """Counts (c_1..c_parts) with sum n, each c_s ≥ 0: every spread of n modes over `parts`
    intervals."""
    for cuts in itertools.combinations(range(n + parts - 1), parts - 1):
        out, prev = [], -1
        for cut in (*cuts, n + parts - 1):
            out.append(cut - prev - 1)
            prev = cut
        yield tuple(out)


def _spread_words(counts, allowed, body: str) -> str:
    """'2 engine modes below the band' for one band; counts per interval for several."""
    if len(allowed) == 2:
        return f"{counts[0]} {body} modes below the band"
    return ", ".join(f"{c} in [{a[0]:.3f}, {a[1]:.4g}] Hz"
                     for c, a in zip(counts, allowed, strict=True) if c)


def side_cases(dp: DesignProblem, constraints: list[Constraint], modes: Modes,
               tracked: dict[str, int], f_ref: float, *,
               subsets: bool = False) -> list[SideCase]:
    """Every case of the IPOPT formulation: a spread of the tracked pairs over the bands'
    allowed intervals, each windowed pair in any interval its window meets, and every side of
    each separation.

    modes, tracked: the start design's modes and its DOF label → mode index (design.identify).
    A window on a label the start does not identify bounds no pair here (the IPOPT build
    rejects it). A windowed pair whose window meets no allowed interval gives no case.
    subsets: with one band, every choice of which unnamed pairs lie below it, not only the
    lowest at the start (the formulation keeps each pair's KEF label, so which labelled modes
    go below matters): solve's second pass when the first finds no design.
    """
    windows = {tracked[lab]: iv for lab, iv in _window_intervals(constraints).items()
               if lab in tracked}
    bands = [c for c in constraints if isinstance(c, Band)]
    separations = [c for c in constraints if isinstance(c, Separation)]
    spreads = (_band_spreads(dp, modes, windows, bands, {j: lab for lab, j in tracked.items()},
                             subsets)
               if bands else [({j: iv for j, iv in windows.items()}, [])])
    out = []
    for (bounds_hz, words), sides in itertools.product(
            spreads, itertools.product(*[(+1, -1) for _ in separations])):
        case = SideCase("", {j: ((a / f_ref) ** 2, (b / f_ref) ** 2)
                             for j, (a, b) in bounds_hz.items()}, {})
        sep_words = []
        for c, side in zip(separations, sides, strict=True):
            d = c.delta_hz / f_ref
            case.g_bounds[separation_block(c)] = (d, np.inf) if side > 0 else (-np.inf, -d)
            sep_words.append(f"{c.label} {'above' if side > 0 else 'below'} {c.other}")
        case.description = ", ".join(words + sep_words) or "single case"
        out.append(case)
    return out


def _band_spreads(dp, modes, windows, bands, names, subsets=False):
    """(pair → interval in Hz, words) of every spread of the body's pairs over the allowed
    intervals: windowed pairs in each interval their window meets, the others filling the
    counts lowest start frequency first (or, with subsets and one band, in every way)."""
    pairs = sorted(body_modes(modes, dp.body), key=lambda j: modes.eigenvalues[j])
    allowed = allowed_intervals(bands)
    windowed = [j for j in pairs if j in windows]
    free = [j for j in pairs if j not in windows]
    choices = [[s for s, a in enumerate(allowed) if intersect(windows[j], a)] for j in windowed]
    out = []
    for counts in compositions(len(pairs), len(allowed)):
        for places in itertools.product(*choices):
            taken = np.bincount(np.asarray(places, dtype=int), minlength=len(allowed))
            if np.any(taken > np.asarray(counts)):
                continue  # more windowed pairs in an interval than the spread puts there
            bounds = {j: intersect(windows[j], allowed[s])
                      for j, s in zip(windowed, places, strict=True)}
            below = counts[0] - taken[0]
            fills = (itertools.combinations(free, below) if subsets and len(allowed) == 2
                     else [tuple(free[:below])] if len(allowed) == 2 else [None])
            for low in fills:
                if low is None:
                    slots = [s for s, c in enumerate(counts) for _ in range(c - taken[s])]
                    spread = {j: allowed[s] for j, s in zip(free, slots, strict=True)}
                else:
                    spread = {j: allowed[0] if j in low else allowed[1] for j in free}
                words = [_spread_words(counts, allowed, dp.body)]
                words += [f"{names[j]} {_side_word(s, allowed)}" for j, s, ch in
                          zip(windowed, places, choices, strict=True) if len(ch) > 1]
                if subsets and low is not None and tuple(free[:below]) != low:
                    words.append(f"{', '.join(names.get(j, f'pair {j + 1}') for j in low)} "
                                 "below" if low else "no unnamed mode below")
                out.append((bounds | spread | {j: iv for j, iv in windows.items()
                                               if j not in bounds}, words))
    return out


def _side_word(s: int, allowed) -> str:
    if len(allowed) == 2:
        return "below the band" if s == 0 else "above the band"
    return f"in [{allowed[s][0]:.3f}, {allowed[s][1]:.4g}] Hz"


def weyl_reason(intervals_hz, f_lo: np.ndarray, f_hi: np.ndarray) -> str | None:
    """Why no design in the box can have distinct modes in these intervals (Hz), None if the
    frequencies at the box corners allow it (THEOREM). f_lo, f_hi: the sorted frequencies at
    the softest and the stiffest rates of the box."""
    need_above = sorted((lo for lo, _ in intervals_hz if lo > 0), reverse=True)
    need_below = sorted(hi for _, hi in intervals_hz if np.isfinite(hi))
    for i, t in enumerate(need_above):
        if i >= len(f_hi) or f_hi[-1 - i] < t:
            return (f"at the stiffest rates only {int(np.sum(f_hi >= t))} modes reach "
                    f"{t:.2f} Hz; the case needs {i + 1}")
    for i, t in enumerate(need_below):
        if i >= len(f_lo) or f_lo[i] > t:
            return (f"at the softest rates only {int(np.sum(f_lo <= t))} modes lie below "
                    f"{t:.2f} Hz; the case needs {i + 1}")
    return None


def corner_frequencies(dp: DesignProblem, lo: np.ndarray, hi: np.ndarray,
                       cache: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sorted frequencies (Hz) at the softest and the stiffest rates of the box (N/m)."""
    import scipy.linalg

    cache = {} if cache is None else cache
    key = (lo.tobytes(), hi.tobytes())
    if key not in cache:
        mass = dp.system.mass_matrix()
        cache[key] = tuple(np.sqrt(np.maximum(scipy.linalg.eigvalsh(dp.stiffness(k), mass),
                                              0.0)) / (2 * np.pi) for k in (lo, hi))
    return cache[key]


def weyl_screen(dp: DesignProblem, case: SideCase, f_ref: float, lo: np.ndarray,
                hi: np.ndarray, cache: dict | None = None) -> str | None:
    """Why an IPOPT case cannot hold in the rate box [lo, hi] (N/m), None if it may: its
    bounded pairs are distinct eigenpairs, so THEOREM applies to them. A reason here is a
    proof about that case of the formulation, not about the declared problem (see
    screen_box)."""
    if dp.geometry or not case.mu_bounds or has_dynamic(dp.system):
        return None  # dynamic rates: the pairs are not eigenpairs of one K (no theorem)
    intervals = [(f_ref * np.sqrt(a), f_ref * np.sqrt(b)) for a, b in case.mu_bounds.values()]
    return weyl_reason(intervals, *corner_frequencies(dp, lo, hi, cache))


@dataclass(frozen=True)
class ScreenCase:
    """One case of the proof: distinct modes of the excited body in these intervals (Hz)."""

    description: str
    intervals_hz: tuple[tuple[float, float], ...]
    reason: str | None  # why no design in the box has it (a proof); None: it may hold

    def to_dict(self) -> dict:
        return {"case": self.description, "reason": self.reason}


@dataclass(frozen=True)
class Screen:
    """The eigenvalue screen of a rate box: its cases, each ruled out or not, and the
    assumptions its proof rests on."""

    applies: bool
    cases: tuple[ScreenCase, ...] = ()
    assumptions: tuple[str, ...] = ()
    reason: str | None = None  # why it does not apply, or why nothing was screened

    @property
    def infeasible(self) -> bool:
        """A proof: at least one case, and every case ruled out."""
        return self.applies and bool(self.cases) and all(c.reason for c in self.cases)

    @property
    def verdict(self) -> str:
        if not self.applies:
            return "not run"
        if not self.cases:
            return "not screened"
        if self.infeasible:
            return "infeasible (certified)"
        return f"{sum(bool(c.reason) for c in self.cases)} of {len(self.cases)} case(s) ruled out"

    @property
    def ruled_out(self) -> list[ScreenCase]:
        return [c for c in self.cases if c.reason]

    def to_dict(self) -> dict:
        return {"applies": self.applies, "infeasible": self.infeasible,
                "verdict": self.verdict, "cases": [c.to_dict() for c in self.cases],
                "assumptions": list(self.assumptions), "reason": self.reason}


def screen_box(dp: DesignProblem, constraints: list[Constraint], lower=None,
               upper=None) -> Screen:
    """The proof solve and check run first: every case of the declared constraints in the rate
    box (the declared one by default), and the theorem that rules each out. The cases come from
    the constraints alone: each windowed mode in any allowed interval its window meets, and on
    a model whose only body is the excited one every spread of all its modes over the allowed
    intervals (COUPLED says what a coupled model keeps)."""
    if dp.geometry:
        return Screen(False, reason="mount positions or angles are design variables: the "
                                    "eigenvalues are not monotone in them")
    if has_dynamic(dp.system):
        return Screen(False, reason="dynamic (frequency-dependent) rates: the modes are roots "
                                    "of det(K(f) − (2πf)²M) = 0, not eigenvalues of one K, so "
                                    "the eigenvalue bounds prove nothing about them")
    from mountopt.optim.verify import BOUND_RTOL

    tol = dp.spec.solver.verify_tol
    constraints = within_tolerance(constraints, tol)
    windows = _window_intervals(constraints)
    bands = [c for c in constraints if isinstance(c, Band)]
    if not windows and not bands:
        return Screen(True, reason="no band or window is declared: nothing to screen")
    body, n = dp.body, dp.system.n
    single = all(lab.split(".")[0] == body for lab in dp.system.dof_labels)
    assumptions = [THEOREM, TOLERANCE,
                   (SINGLE_BODY if single else COUPLED).format(body=body, n=n)]
    if not single and not windows:
        return Screen(True, assumptions=tuple(assumptions),
                      reason=COUPLED.format(body=body) + ", and no window is declared: nothing "
                      "to screen")
    lo = dp.lower if lower is None else np.maximum(dp.lower, lower)
    hi = dp.upper if upper is None else np.minimum(dp.upper, upper)
    # the bounds check of a design accepts rates BOUND_RTOL × upper outside the box
    slack = BOUND_RTOL * dp.upper
    f_lo, f_hi = corner_frequencies(dp, np.maximum(lo - slack, 0.0), hi + slack)
    empty = [lab for lab, (a, b) in windows.items() if a > b]
    if empty:
        return Screen(True, (ScreenCase("windows", (), "the windows declared on "
                                        f"{', '.join(empty)} do not overlap"),), tuple(assumptions))
    allowed = allowed_intervals(bands) if bands else [(0.0, np.inf)]
    cases = []
    labels = sorted(windows)
    choices = [[(s, p) for s, a in enumerate(allowed) if (p := intersect(windows[lab], a))]
               for lab in labels]
    lost = [lab for lab, ch in zip(labels, choices, strict=True) if not ch]
    if lost:
        return Screen(True, (ScreenCase("windows and bands", (), (
            f"the windows of {', '.join(lost)} lie inside a band, and a windowed mode is a "
            f"{body} mode, which every band excludes")),), tuple(assumptions))
    spreads = list(compositions(n, len(allowed))) if single and bands else [None]
    for counts in spreads:
        for places in itertools.product(*choices):
            taken = np.bincount(np.asarray([s for s, _ in places], dtype=int),
                                minlength=len(allowed))
            if counts is not None and np.any(taken > np.asarray(counts)):
                continue  # not a case: more windowed modes in an interval than it holds
            intervals = [p for _, p in places]
            if counts is not None:
                intervals += [allowed[s] for s, c in enumerate(counts)
                              for _ in range(c - taken[s])]
            words = [_spread_words(counts, allowed, body)] if counts is not None else []
            words += [f"{lab} {_side_word(s, allowed)}"
                      for lab, (s, _), ch in zip(labels, places, choices, strict=True)
                      if len(ch) > 1]
            cases.append(ScreenCase(", ".join(words) or "single case", tuple(intervals),
                                    weyl_reason(intervals, f_lo, f_hi)))
    return Screen(True, tuple(cases), tuple(assumptions))
