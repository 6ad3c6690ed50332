"""The declared constraints as a flat list of typed objects, read once from the design spec.

Both the IPOPT formulation (symbolic) and the verification (numpy) interpret this list, so the
meaning of each constraint is written down in one place: here.

- Window(label, lo, hi): the mode identified as `label` (e.g. engine.rz) lies in [lo, hi] Hz.
- Band(body, lo, hi): no mode of `body` lies inside (lo, hi) Hz (isolation ratio r gives
  (f/r, f·r); exclusion ±Δ gives (f − Δ, f + Δ)). Not convex: solved by enumerating sides.
- Decoupling(label, p): KEF of the mode's own DOF ≥ p %.
- Separation(label, other, Δ): |f(label) − f(m)| ≥ Δ for every mode m of `other` (a body or a
  DOF label). Not convex either: each side is a case.
- Deflection(case, element, axis, limit): |static deflection| ≤ limit (m), K_static u = F.
- Compliance(case, t): static work fᵀK_static⁻¹f ≤ t (J); convex (a Schur complement LMI).
- DsrMax(limit): DSR acceleration at idle (RSS over orders) ≤ limit (mm/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from mountopt.model import units
from mountopt.model.excitation import isolation_band_hz
from mountopt.optim.design import DesignProblem, mode_label


@dataclass(frozen=True)
class Window:
    label: str
    lo_hz: float
    hi_hz: float

    @property
    def name(self) -> str:
        return f"window {self.label} [{self.lo_hz:g}, {self.hi_hz:g}] Hz"


@dataclass(frozen=True)
class Band:
    body: str
    lo_hz: float
    hi_hz: float
    source: str  # "isolation" | "exclusion"

    @property
    def name(self) -> str:
        return f"{self.source}: no {self.body} mode in ({self.lo_hz:.3f}, {self.hi_hz:.3f}) Hz"


@dataclass(frozen=True)
class Decoupling:
    label: str
    min_percent: float

    @property
    def name(self) -> str:
        return f"decoupling {self.label} >= {self.min_percent:g} %"


@dataclass(frozen=True)
class Separation:
    label: str
    other: str
    delta_hz: float

    @property
    def name(self) -> str:
        return f"separation {self.label} from {self.other} >= {self.delta_hz:g} Hz"


@dataclass(frozen=True)
class Deflection:
    load_case: str
    element: str
    axis: int
    limit_m: float

    @property
    def name(self) -> str:
        return f"deflection {self.load_case} {self.element}.{'uvw'[self.axis]}"


@dataclass(frozen=True)
class Compliance:
    load_case: str
    limit_j: float  # fᵀK_static⁻¹f ≤ limit (J = N·m)

    @property
    def name(self) -> str:
        return f"compliance {self.load_case} <= {units.to_n_mm(self.limit_j):g} N.mm"


@dataclass(frozen=True)
class DsrMax:
    limit_mm_s2: float

    @property
    def name(self) -> str:
        return f"DSR acceleration at idle <= {self.limit_mm_s2:g} mm/s^2"


Constraint = Window | Band | Decoupling | Separation | Deflection | Compliance | DsrMax


def tolerance_scale(limit: float, unit: str) -> float:
    """What the verification tolerance is relative to: |limit| in the check's unit, floored at
    1 (at 1e-3 for mm: 1 µm). A tolerance floor, not a unit conversion."""
    return max(abs(limit), 1.0) if unit != "mm" else max(abs(limit), 1e-3)


def _widened(c: Constraint, tol: float) -> Constraint | None:
    """The constraint as the verification accepts it: every limit moved out by tol × its
    scale (see tolerance_scale); None for a band that the tolerance closes."""
    if isinstance(c, Window):
        return replace(c, lo_hz=c.lo_hz - tol * tolerance_scale(c.lo_hz, "Hz"),
                       hi_hz=c.hi_hz + tol * tolerance_scale(c.hi_hz, "Hz"))
    if isinstance(c, Band):
        lo = c.lo_hz + tol * tolerance_scale(c.lo_hz, "Hz")
        hi = c.hi_hz - tol * tolerance_scale(c.hi_hz, "Hz")
        return replace(c, lo_hz=lo, hi_hz=hi) if lo < hi else None
    if isinstance(c, Compliance):
        limit = units.to_n_mm(c.limit_j)
        return replace(c, limit_j=units.work_j(limit + tol * tolerance_scale(limit, "N.mm")))
    if isinstance(c, Deflection):
        limit = units.to_mm(c.limit_m)
        return replace(c, limit_m=units.mm(limit + tol * tolerance_scale(limit, "mm")))
    if isinstance(c, (Decoupling, Separation)):
        field_name = "min_percent" if isinstance(c, Decoupling) else "delta_hz"
        limit = getattr(c, field_name)
        return replace(c, **{field_name: limit - tol * tolerance_scale(limit, "%")})
    limit = c.limit_mm_s2  # DsrMax
    return replace(c, limit_mm_s2=limit + tol * tolerance_scale(limit, "mm/s^2"))


def within_tolerance(constraints: list[Constraint], tol: float) -> list[Constraint]:
    """The constraints widened to what the numpy verification accepts with tolerance tol: a
    proof of infeasibility on these also rules out the designs that meet a constraint only
    within the tolerance, so a proof and a verified design can never both stand."""
    return [w for c in constraints if (w := _widened(c, tol)) is not None]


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
    return out


def holds(margin: float, limit: float, tol: float, unit: str) -> bool:
    """check's acceptance of a margin: at least −tol × its scale (tolerance_scale)."""
    return bool(margin >= -tol * tolerance_scale(limit, unit))


def band_margin(f_hz: float, lo_hz: float, hi_hz: float) -> tuple[float, float]:
    """(margin, limit) of a frequency outside the band (lo, hi): the distance beyond the
    nearer edge (negative inside) and that edge."""
    margin = max(lo_hz - f_hz, f_hz - hi_hz)
    return margin, (lo_hz if f_hz < 0.5 * (lo_hz + hi_hz) else hi_hz)
