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

from dataclasses import dataclass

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
    """check's acceptance of a margin: at least −tol × |limit|."""
    # the scale of the tolerance: |limit|, floored at 1 (in the check's unit), or at 1e-3 mm
    # (1 µm) for mm checks; a tolerance floor, not a unit conversion
    scale = max(abs(limit), 1.0) if unit != "mm" else max(abs(limit), 1e-3)
    return bool(margin >= -tol * scale)


def band_margin(f_hz: float, lo_hz: float, hi_hz: float) -> tuple[float, float]:
    """(margin, limit) of a frequency outside the band (lo, hi): the distance beyond the
    nearer edge (negative inside) and that edge."""
    margin = max(lo_hz - f_hz, f_hz - hi_hz)
    return margin, (lo_hz if f_hz < 0.5 * (lo_hz + hi_hz) else hi_hz)
