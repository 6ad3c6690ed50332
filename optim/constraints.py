"""The declared constraints as a flat list of typed objects, read once from the design spec.

Each kind is one class that knows its name, its numpy evaluation at a design (`evaluate`: the
checks with value, limit and margin that `optim.verify` collects), the parts of the model it
needs (`needs`: the IPOPT formulation builds only those blocks), how the convex relaxation reads
it (`convex`) and what the verification tolerance accepts (`widened`, for the proofs). The
IPOPT formulation's symbolic rows are built in `optim.ipopt`.

- Window(label, lo, hi): the mode identified as `label` (e.g. engine.rz) lies in [lo, hi] Hz.
- Band(body, lo, hi): no mode of `body` lies inside (lo, hi) Hz (isolation ratio r gives
  (f/r, f·r); exclusion ±Δ gives (f − Δ, f + Δ)). Not convex: solved by enumerating sides.
- Decoupling(label, p): KEF of the mode's own DOF ≥ p %.
- Separation(label, other, Δ): |f(label) − f(m)| ≥ Δ for every mode m of `other` (a body or a
  DOF label). Not convex either: each side is a case.
- Deflection(case, element, axis, limit): |static deflection| ≤ limit (m), K_static u = F.
- Compliance(case, t): static work fᵀK_static⁻¹f ≤ t (J); convex (a Schur complement LMI).
- DsrMax(limit): DSR acceleration at idle (RSS over orders) ≤ limit (mm/s²).
- RateRatio(element, max, pairs): rate_i ≤ max × rate_j for each pair (i, j) of the element's
  local axes (both orders of every pair with a design rate), i.e. max/min of its rates ≤ max.
  Linear in the rates (and in ln k): exact in the convex relaxation and its certificate.
- Rotation(case, body, limit): the norm of the body's static rotation vector ≤ limit (rad), the
  small-angle test `respond` warns by; quadratic in u (θᵀθ ≤ limit²) for the solvers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from mountopt.model import units
from mountopt.model.excitation import isolation_band_hz
from mountopt.optim.design import DesignProblem, body_modes, mode_label

if TYPE_CHECKING:
    from mountopt.optim.verify import DesignState

# which parts of the model a constraint's value needs (the formulation builds only those)
MODES, STATIC, RESPONSE = "modes", "static", "response"
# each class's `convex` says how the relaxation (optim.convex) reads it: "window" (implied
# spectral statements), "band" (its convex one-sided cases), "lmi" (a Schur complement LMI),
# "per-axis" / "rotation" (listed as not convex, grouped), "linear" (exact linear rows in the
# rates), None (not convex in the rates)


@dataclass(frozen=True)
class Check:
    name: str
    value: float
    limit: float
    margin: float
    satisfied: bool
    unit: str = ""

    @property
    def within_tolerance(self) -> bool:
        """Met only by the verification tolerance: the margin itself is negative."""
        return self.satisfied and self.margin < 0

    def to_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "limit": self.limit,
                "margin": self.margin, "satisfied": self.satisfied,
                "within_tolerance": self.within_tolerance, "unit": self.unit}



def _check(name: str, value, limit, margin, state: DesignState, unit: str) -> Check:
    return Check(name, float(value), float(limit), float(margin),
                 holds(margin, limit, state.tol, unit), unit)


def _unidentified(name: str, limit: float, unit: str) -> Check:
    """A mode-identity constraint whose label no mode carries at the design: violated."""
    return Check(name, float("nan"), limit, -1.0, False, unit)


@dataclass(frozen=True)
class Window:
    label: str
    lo_hz: float
    hi_hz: float

    needs = frozenset({MODES})
    convex = "window"

    @property
    def name(self) -> str:
        return f"window {self.label} [{self.lo_hz:g}, {self.hi_hz:g}] Hz"

    def evaluate(self, state: DesignState) -> list[Check]:
        j = state.identity.get(self.label)
        if j is None:
            return [_unidentified(self.name, self.lo_hz, "Hz")]
        f = state.modes.frequencies_hz[j]
        below = f - self.lo_hz < self.hi_hz - f
        return [_check(self.name, f, self.lo_hz if below else self.hi_hz,
                       min(f - self.lo_hz, self.hi_hz - f), state, "Hz")]

    def widened(self, tol: float) -> Window:
        """As the verification accepts it: each edge moved out by tol × its scale."""
        return replace(self, lo_hz=self.lo_hz - tol * tolerance_scale(self.lo_hz, "Hz"),
                       hi_hz=self.hi_hz + tol * tolerance_scale(self.hi_hz, "Hz"))


@dataclass(frozen=True)
class Band:
    body: str
    lo_hz: float
    hi_hz: float
    source: str  # "isolation" | "exclusion"

    needs = frozenset({MODES})
    convex = "band"

    @property
    def name(self) -> str:
        return f"{self.source}: no {self.body} mode in ({self.lo_hz:.3f}, {self.hi_hz:.3f}) Hz"

    def evaluate(self, state: DesignState) -> list[Check]:
        """One check per mode of the body (its modes by kinetic energy at the design)."""
        modes, out = state.modes, []
        for j in body_modes(modes, self.body):
            f = modes.frequencies_hz[j]
            margin, limit = band_margin(f, self.lo_hz, self.hi_hz)
            out.append(_check(f"{self.source}: {modes.names[j]} (mode {j + 1}) outside "
                              f"({self.lo_hz:.3f}, {self.hi_hz:.3f}) Hz", f, limit, margin,
                              state, "Hz"))
        return out

    def widened(self, tol: float) -> Band | None:
        """As the verification accepts it (each edge moved in); None if that closes it."""
        lo = self.lo_hz + tol * tolerance_scale(self.lo_hz, "Hz")
        hi = self.hi_hz - tol * tolerance_scale(self.hi_hz, "Hz")
        return replace(self, lo_hz=lo, hi_hz=hi) if lo < hi else None


@dataclass(frozen=True)
class Decoupling:
    label: str
    min_percent: float

    needs = frozenset({MODES})
    convex = None

    @property
    def name(self) -> str:
        return f"decoupling {self.label} >= {self.min_percent:g} %"

    def evaluate(self, state: DesignState) -> list[Check]:
        j = state.identity.get(self.label)
        if j is None:
            return [_unidentified(self.name, self.min_percent, "%")]
        value = state.modes.kef[state.system.dof_index(self.label), j]
        return [_check(self.name, value, self.min_percent, value - self.min_percent, state,
                       "%")]

    def widened(self, tol: float) -> Decoupling:
        limit = self.min_percent
        return replace(self, min_percent=limit - tol * tolerance_scale(limit, "%"))


@dataclass(frozen=True)
class Separation:
    label: str
    other: str
    delta_hz: float

    needs = frozenset({MODES})
    convex = None

    @property
    def name(self) -> str:
        return f"separation {self.label} from {self.other} >= {self.delta_hz:g} Hz"

    def evaluate(self, state: DesignState) -> list[Check]:
        j = state.identity.get(self.label)
        others = state.modes_of(self.other)
        if j is None or not others:
            return [_unidentified(self.name, self.delta_hz, "Hz")]
        f = state.modes.frequencies_hz
        gap = min(abs(f[j] - f[m]) for m in others)
        return [_check(self.name, gap, self.delta_hz, gap - self.delta_hz, state, "Hz")]

    def widened(self, tol: float) -> Separation:
        limit = self.delta_hz
        return replace(self, delta_hz=limit - tol * tolerance_scale(limit, "Hz"))


@dataclass(frozen=True)
class Deflection:
    load_case: str
    element: str
    axis: int
    limit_m: float
    source: str = "limit"  # "limit" (load_cases.limits) | "linear range" (linear_range)

    needs = frozenset({STATIC})
    convex = "per-axis"

    @property
    def name(self) -> str:
        what = "deflection" if self.source == "limit" else self.source
        return f"{what} {self.load_case} {self.element}.{'uvw'[self.axis]}"

    def evaluate(self, state: DesignState) -> list[Check]:
        d = abs(state.deflections[self.load_case][self.element][self.axis])
        return [_check(self.name, units.to_mm(d), units.to_mm(self.limit_m),
                       units.to_mm(self.limit_m - d), state, "mm")]

    def widened(self, tol: float) -> Deflection:
        limit = units.to_mm(self.limit_m)
        return replace(self, limit_m=units.mm(limit + tol * tolerance_scale(limit, "mm")))


@dataclass(frozen=True)
class Compliance:
    load_case: str
    limit_j: float  # fᵀK_static⁻¹f ≤ limit (J = N·m)

    needs = frozenset({STATIC})
    convex = "lmi"

    @property
    def name(self) -> str:
        return f"compliance {self.load_case} <= {units.to_n_mm(self.limit_j):g} N.mm"

    def evaluate(self, state: DesignState) -> list[Check]:
        work = state.work(self.load_case)
        return [_check(self.name, units.to_n_mm(work), units.to_n_mm(self.limit_j),
                       units.to_n_mm(self.limit_j - work), state, "N.mm")]

    def widened(self, tol: float) -> Compliance:
        limit = units.to_n_mm(self.limit_j)
        return replace(self, limit_j=units.work_j(limit + tol * tolerance_scale(limit, "N.mm")))


@dataclass(frozen=True)
class DsrMax:
    limit_mm_s2: float

    needs = frozenset({RESPONSE})
    convex = None

    @property
    def name(self) -> str:
        return f"DSR acceleration at idle <= {self.limit_mm_s2:g} mm/s^2"

    def evaluate(self, state: DesignState) -> list[Check]:
        from mountopt.model.response import reference_dsr_mm_s2

        a = reference_dsr_mm_s2(state.dsr)  # the value IPOPT constrains (direct, not modal)
        return [_check(self.name, a, self.limit_mm_s2, self.limit_mm_s2 - a, state, "mm/s^2")]

    def widened(self, tol: float) -> DsrMax:
        limit = self.limit_mm_s2
        return replace(self, limit_mm_s2=limit + tol * tolerance_scale(limit, "mm/s^2"))


@dataclass(frozen=True)
class RateRatio:
    element: str
    max_ratio: float
    pairs: tuple[tuple[int, int], ...]  # (i, j): rate i ≤ max_ratio × rate j (local axes)

    needs = frozenset()
    convex = "linear"

    @property
    def name(self) -> str:
        return f"rate ratio {self.element} max/min <= {self.max_ratio:g}"

    def evaluate(self, state: DesignState) -> list[Check]:
        r = state.system.element(self.element).rates
        value = max(r[i] / r[j] for i, j in self.pairs)
        return [_check(self.name, value, self.max_ratio, self.max_ratio - value, state, "")]

    def widened(self, tol: float) -> RateRatio:
        limit = self.max_ratio
        return replace(self, max_ratio=limit + tol * tolerance_scale(limit, ""))

    def rows(self, dp: DesignProblem) -> list[tuple[int, int]]:
        """(a, b) indices into the rate vector r (dp.rate_vector) of each rᵃ ≤ max·rᵇ."""
        e = [el.name for el in dp.system.elements].index(self.element)
        return [(3 * e + i, 3 * e + j) for i, j in self.pairs]


@dataclass(frozen=True)
class Rotation:
    load_case: str
    body: str
    limit_rad: float

    needs = frozenset({STATIC})
    convex = "rotation"  # not convex in the rates (listed, grouped)

    @property
    def name(self) -> str:
        return f"rotation {self.load_case} {self.body} <= {units.to_deg(self.limit_rad):g} deg"

    def evaluate(self, state: DesignState) -> list[Check]:
        theta = state.system.placement[self.body][3:] @ state.static[self.load_case]
        angle, limit = units.to_deg(float(np.linalg.norm(theta))), units.to_deg(self.limit_rad)
        return [_check(self.name, angle, limit, limit - angle, state, "deg")]

    def widened(self, tol: float) -> Rotation:
        limit = units.to_deg(self.limit_rad)
        return replace(self, limit_rad=units.rad(limit + tol * tolerance_scale(limit, "deg")))


Constraint = (Window | Band | Decoupling | Separation | Deflection | Compliance | DsrMax
              | RateRatio | Rotation)


def tolerance_scale(limit: float, unit: str) -> float:
    """What the verification tolerance is relative to: |limit| in the check's unit, floored at
    1 (at 1e-3 for mm: 1 µm). A tolerance floor, not a unit conversion."""
    return max(abs(limit), 1.0) if unit != "mm" else max(abs(limit), 1e-3)


def within_tolerance(constraints: list[Constraint], tol: float) -> list[Constraint]:
    """The constraints widened to what the numpy verification accepts with tolerance tol: a
    proof of infeasibility on these also rules out the designs that meet a constraint only
    within the tolerance, so a proof and a verified design can never both stand."""
    return [w for c in constraints if (w := c.widened(tol)) is not None]


def intersect(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float] | None:
    """The common part of two closed intervals, None if they do not meet."""
    lo, hi = max(a[0], b[0]), min(a[1], b[1])
    return (lo, hi) if lo <= hi else None


def allowed_intervals(bands: list[Band]) -> list[tuple[float, float]]:
    """[0, ∞) minus the union of the open bands (lo, hi): sorted closed intervals (Hz);
    [(0, ∞)] without bands."""
    out, start = [], 0.0
    for lo, hi in sorted((b.lo_hz, b.hi_hz) for b in bands):
        if lo >= start:
            out.append((start, lo))
        start = max(start, hi)
    out.append((start, math.inf))
    return out


def declared_constraints(dp: DesignProblem) -> list[Constraint]:
    spec = dp.spec.constraints
    problem = dp.problem
    body = dp.body
    labels = {lab for lab in dp.system.dof_labels if lab.startswith(body + ".")}
    out: list[Constraint] = []

    def label_of(text: str, path: str) -> str:
        lab = mode_label(text, body)
        if lab not in labels:
            raise problem.error(path, text, f"expected a DOF of the {body} "
                                f"({', '.join(sorted(labels))}) or its mode name")
        return lab

    for j, w in enumerate(spec.windows):
        if w.hi_hz <= w.lo_hz:
            raise problem.error(f"design.constraints.windows[{j}]", [w.lo_hz, w.hi_hz],
                                "expected lo_hz < hi_hz")
        out.append(Window(label_of(w.mode, f"design.constraints.windows[{j}].mode"),
                          w.lo_hz, w.hi_hz))
    f_exc = dp.f_exc
    for key, c in (("isolation", spec.isolation), ("exclusion", spec.exclusion)):
        if c is None:
            continue
        if f_exc is None:
            raise problem.error(f"design.constraints.{key}", "(set)",
                                "needs an `excitation:` section (idle_rpm, order)")
        if c.body != body:
            raise problem.error(f"design.constraints.{key}.body", c.body,
                                f"expected the excited body {body!r}")
        lo, hi = (isolation_band_hz(f_exc, c.ratio) if key == "isolation"
                  else (f_exc - c.delta_hz, f_exc + c.delta_hz))
        if key == "isolation":  # the margin widens the band the solver and verify both use
            lo, hi = lo - c.margin_hz, hi + c.margin_hz
        out.append(Band(body, max(lo, 0.0), hi, key))
    for j, d in enumerate(spec.decoupling):
        path = f"design.constraints.decoupling[{j}].mode"
        targets = sorted(labels) if d.mode == body else [label_of(d.mode, path)]
        out += [Decoupling(t, d.min_percent) for t in targets]
    bodies = {b.name for b in dp.system.bodies}
    for j, s in enumerate(spec.separation):
        path = f"design.constraints.separation[{j}]"
        other = s.other
        if other not in bodies and other not in dp.system.dof_labels:
            raise problem.error(f"{path}.other", other, "expected a body name or a DOF label")
        out.append(Separation(label_of(s.mode, f"{path}.mode"), other, s.delta_hz))
    if spec.deflection_limits and problem.spec.load_cases:
        lc = problem.spec.load_cases
        for lim in lc.limits:
            for case in lim.load_cases or tuple(lc.cases):
                out.append(Deflection(case, lim.element, "uvw".index(lim.axis),
                                      units.mm(lim.limit_mm)))
    for j, c in enumerate(spec.compliance):
        cases = problem.spec.load_cases.cases if problem.spec.load_cases else {}
        if c.load_case not in cases:
            raise problem.error(f"design.constraints.compliance[{j}].load_case", c.load_case,
                                f"expected a load case ({', '.join(cases) or 'none declared'})")
        out.append(Compliance(c.load_case, units.work_j(c.max_n_mm)))
    if spec.dsr_max_mm_s2 is not None:
        if problem.spec.dsr is None or problem.spec.excitation is None:
            raise problem.error("design.constraints.dsr_max_mm_s2", spec.dsr_max_mm_s2,
                                "needs `dsr:` and `excitation:` sections")
        out.append(DsrMax(spec.dsr_max_mm_s2))
    if spec.rate_ratio is not None:
        out += rate_ratios(dp, spec.rate_ratio)
    if spec.linear_range is not None:
        out += linear_range(dp, spec.linear_range, out)
    return out


def rate_ratios(dp: DesignProblem, spec) -> list[RateRatio]:
    """One RateRatio per constrained element: every mount or bushing with design rates on two
    or more local axes (spec.max), and each element listed under spec.elements (its own
    limit). Pairs: both orders of every pair of axes of which at least one rate moves with
    the design (a variable or linked to one); two constant rates are no design choice."""
    from mountopt.model.schema import ELASTOMER_KINDS

    problem, key = dp.problem, "design.constraints.rate_ratio"
    names = [e.name for e in dp.system.elements]
    for name in spec.elements:
        if name not in names:
            raise problem.error(f"{key}.elements.{name}", name,
                                f"expected an element name ({', '.join(names)})")
    moves = np.abs(np.asarray(dp.rate_map)).sum(axis=1) > 0
    out = []
    for e, name in enumerate(names):
        free = [a for a in range(3) if moves[3 * e + a]]
        if name in spec.elements:
            if not free:
                raise problem.error(f"{key}.elements.{name}", spec.elements[name],
                                    "expected an element with a design rate (a variable, or "
                                    "linked to one): this element's rates are all fixed")
            limit = spec.elements[name]
        elif spec.max is not None and len(free) >= 2 and \
                problem.spec.elements[name].kind in ELASTOMER_KINDS:
            limit = spec.max
        else:
            continue
        pairs = tuple((i, j) for i in range(3) for j in range(3)
                      if i != j and (i in free or j in free))
        out.append(RateRatio(name, float(limit), pairs))
    return out


def linear_range(dp: DesignProblem, spec, declared: list[Constraint]) -> list[Constraint]:
    """The load cases inside the linear model: a Rotation per case and body that can rotate,
    and (spec.deflections) a Deflection per case, element with a linear range and local axis,
    unless a declared limit on it is at least as tight."""
    from mountopt.model.loads import linear_ranges_mm

    problem, key = dp.problem, "design.constraints.linear_range"
    lc = problem.spec.load_cases
    if lc is None or not lc.cases:
        raise problem.error(key, "(set)", "needs a `load_cases:` section with cases")
    cases = tuple(lc.cases) if spec.load_cases is None else spec.load_cases
    for j, case in enumerate(cases):
        if case not in lc.cases:
            raise problem.error(f"{key}.load_cases[{j}]", case,
                                f"expected a load case ({', '.join(lc.cases)})")
    out: list[Constraint] = [Rotation(case, body, units.rad(spec.rotation_deg))
                             for case in cases
                             for body, g in dp.system.placement.items() if np.any(g[3:])]
    if spec.deflections:
        tight = {(c.load_case, c.element, c.axis): c.limit_m for c in declared
                 if isinstance(c, Deflection)}
        for name, mm in linear_ranges_mm(problem).items():
            for case in cases:
                for axis in range(3):
                    if tight.get((case, name, axis), math.inf) > units.mm(mm):
                        out.append(Deflection(case, name, axis, units.mm(mm), "linear range"))
    return out


def holds(margin: float, limit: float, tol: float, unit: str) -> bool:
    """check's acceptance of a margin: at least −tol × its scale (tolerance_scale)."""
    return bool(margin >= -tol * tolerance_scale(limit, unit))


def band_margin(f_hz: float, lo_hz: float, hi_hz: float) -> tuple[float, float]:
    """(margin, limit) of a frequency outside the band (lo, hi): the distance beyond the
    nearer edge (negative inside) and that edge."""
    margin = max(lo_hz - f_hz, f_hz - hi_hz)
    return margin, (lo_hz if f_hz < 0.5 * (lo_hz + hi_hz) else hi_hz)
