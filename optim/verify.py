"""Independent verification of a design with the plain numpy model.

Whatever a solver returns is re-evaluated here from scratch: modal analysis (scipy eigh),
mode identity by KEF, decoupling, static deflections (K u = F) and the DSR response. Each
declared constraint becomes a Check with value, limit and margin (margin ≥ 0 means met).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from mountopt.model import units
from mountopt.model.modal import Modes, solve_modes
from mountopt.model.response import reference_dsr_mm_s2
from mountopt.optim.constraints import (
    Band,
    Compliance,
    Constraint,
    Decoupling,
    Deflection,
    DsrMax,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import NAME_TO_AXIS, DesignProblem, body_modes, identify, start_modes

BOUND_RTOL = 1e-9  # a rate this far (× its upper bound) outside its box is outside
GEOMETRY_ATOL = 1e-6  # mm or deg: design.yaml rounds positions and angles to 6 decimals

@dataclass(frozen=True)
class Check:
    name: str
    value: float
    limit: float
    margin: float
    satisfied: bool
    unit: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "limit": self.limit,
                "margin": self.margin, "satisfied": self.satisfied, "unit": self.unit}


@dataclass
class Verification:
    checks: list[Check]
    modes: Modes
    identity: dict[str, int]  # label → mode, by maximum-KEF assignment (what the checks use)
    dsr: dict | None = None
    notes: list[str] = field(default_factory=list)
    tracked: dict[str, int] = field(default_factory=dict)  # solver pair label → mode, by MAC

    @property
    def satisfied(self) -> bool:
        return all(c.satisfied for c in self.checks)

    @property
    def max_violation(self) -> float:
        """Largest violation relative to its limit (0 when every constraint holds)."""
        worst = 0.0
        for c in self.checks:
            if not c.satisfied:
                worst = max(worst, -c.margin / max(abs(c.limit), 1e-12))
        return worst

    def to_dict(self) -> list[dict]:
        return [c.to_dict() for c in self.checks]


def _check(name, value, limit, margin, tol, unit) -> Check:
    # the scale of the tolerance: |limit|, floored at 1 (in the check's unit), or at 1e-3 mm
    # (1 µm) for mm checks; a tolerance floor, not a unit conversion
    scale = max(abs(limit), 1.0) if unit != "mm" else max(abs(limit), 1e-3)
    return Check(name, float(value), float(limit), float(margin),
                 bool(margin >= -tol * scale), unit)


def design_problem_at(dp: DesignProblem, k, geometry=None):
    """The Problem with the design filled in (for the numpy response and load functions)."""
    return dataclasses.replace(dp.problem, system=dp.system_at(k, geometry))


def verify(dp: DesignProblem, k, geometry=None, *, tol: float | None = None,
           tracked_shapes: dict[str, np.ndarray] | None = None,
           constraints: list[Constraint] | None = None,
           modes: Modes | None = None) -> Verification:
    """Re-evaluate every declared constraint at design k (N/m) with the numpy model.

    tracked_shapes: the solver's own eigenvectors of the tracked modes; each must still be a
    mode of the excited body (no swap with a chassis or wheel mode).
    """
    tol = dp.spec.solver.verify_tol if tol is None else tol
    constraints = declared_constraints(dp) if constraints is None else constraints
    problem = design_problem_at(dp, k, geometry)
    system = problem.system
    modes = solve_modes(system) if modes is None else modes  # e.g. from the batched evaluation
    freqs = modes.frequencies_hz
    ident = identify(system, modes, dp.body)
    checks: list[Check] = []
    dsr = None
    deflections = None
    for c in constraints:
        if isinstance(c, Window):
            j = ident.get(c.label)
            if j is None:
                checks.append(Check(c.name, float("nan"), c.lo_hz, -1.0, False, "Hz"))
                continue
            f = freqs[j]
            margin = min(f - c.lo_hz, c.hi_hz - f)
            checks.append(_check(c.name, f, c.lo_hz if f - c.lo_hz < c.hi_hz - f else c.hi_hz,
                                 margin, tol, "Hz"))
        elif isinstance(c, Band):
            for j in body_modes(modes, c.body):
                f = freqs[j]
                margin = max(c.lo_hz - f, f - c.hi_hz)
                limit = c.lo_hz if f < 0.5 * (c.lo_hz + c.hi_hz) else c.hi_hz
                checks.append(_check(f"{c.source}: {modes.names[j]} (mode {j + 1}) outside "
                                     f"({c.lo_hz:.3f}, {c.hi_hz:.3f}) Hz", f, limit, margin,
                                     tol, "Hz"))
        elif isinstance(c, Decoupling):
            j = ident.get(c.label)
            value = float("nan") if j is None else modes.kef[system.dof_index(c.label), j]
            checks.append(_check(c.name, value, c.min_percent,
                                 -1.0 if j is None else value - c.min_percent, tol, "%"))
        elif isinstance(c, Separation):
            j = ident.get(c.label)
            others = _other_modes(system, modes, c.other)
            if j is None or not others:
                checks.append(Check(c.name, float("nan"), c.delta_hz, -1.0, False, "Hz"))
                continue
            gap = min(abs(freqs[j] - freqs[m]) for m in others)
            checks.append(_check(c.name, gap, c.delta_hz, gap - c.delta_hz, tol, "Hz"))
        elif isinstance(c, Deflection):
            if deflections is None:
                deflections = _deflections(problem)
            d = deflections[c.load_case][c.element][c.axis]
            checks.append(_check(c.name, units.to_mm(abs(d)), units.to_mm(c.limit_m),
                                 units.to_mm(c.limit_m - abs(d)), tol, "mm"))
        elif isinstance(c, Compliance):
            work = _compliance(problem, c.load_case)
            checks.append(_check(c.name, units.to_n_mm(work), units.to_n_mm(c.limit_j),
                                 units.to_n_mm(c.limit_j - work), tol, "N.mm"))
        elif isinstance(c, DsrMax):
            dsr = dsr or _dsr(problem)
            a = reference_dsr_mm_s2(dsr)  # the value IPOPT constrains (direct, not modal)
            checks.append(_check(c.name, a, c.limit_mm_s2, c.limit_mm_s2 - a, tol, "mm/s^2"))
    tracked: dict[str, int] = {}
    if tracked_shapes:
        checked = {c.label for c in constraints if isinstance(c, (Window, Decoupling, Separation))}
        identity_checks, tracked = _identity_checks(system, modes, dp.body, tracked_shapes,
                                                    {lab: ident.get(lab) for lab in checked},
                                                    _start_labels(dp))
        checks += identity_checks
    return Verification(checks, modes, ident, dsr, tracked=tracked)


def _other_modes(system, modes: Modes, other: str) -> list[int]:
    if "." in other:
        return [j for j, d in enumerate(modes.dominant_dofs) if d == other]
    return body_modes(modes, other)


def _deflections(problem) -> dict[str, dict[str, np.ndarray]]:
    from mountopt.model.loads import element_deflections, static_solve

    return {case: element_deflections(problem.system, u)
            for case, u in static_solve(problem).items()}


def _compliance(problem, case: str) -> float:
    """fᵀu (J) of a load case on the static stiffness."""
    from mountopt.model.loads import load_vectors, static_solve

    return float(load_vectors(problem)[case] @ static_solve(problem)[case])


def _dsr(problem) -> dict:
    from mountopt.model.response import dsr_idle

    return dsr_idle(problem)


def _start_labels(dp: DesignProblem) -> dict[str, tuple[int, str]]:
    """label → (start mode, its name): the solver's pairs are labelled at the declared start."""
    system, modes = start_modes(dp)
    out = {lab: (j, modes.names[j]) for lab, j in identify(system, modes, dp.body).items()}
    return out | {f"pair {j + 1}": (j, modes.names[j]) for j in body_modes(modes, dp.body)}


def _identity_checks(system, modes: Modes, body: str, tracked_shapes,
                     checked: dict[str, int | None], start: dict[str, tuple[int, str]]
                     ) -> tuple[list[Check], dict[str, int]]:
    """Did a tracked mode of `body` swap with another body's mode (engine bounce with wheel
    hop)? Each solver eigenvector is matched to the numpy mode of largest MAC, which must be
    a mode of `body`. (Label changes among the body's own modes are judged by the KEF-based
    checks above, which identify modes afresh.) Returns the checks and label → matched mode.

    checked: label → the mode the KEF-based checks evaluate it on, for the labels a window,
    decoupling or separation names; the wording says so when that is another mode.
    start: label → (mode, name) at the start, where the solver's pairs got their labels."""
    mass = system.mass_matrix()
    shapes = modes.shapes
    norms = np.einsum("ij,ij->j", shapes, mass @ shapes)
    bodies = modes.dominant_bodies
    out, matched = [], {}
    for label, phi in tracked_shapes.items():
        macs = (phi @ mass @ shapes) ** 2 / ((phi @ mass @ phi) * norms)
        j = int(np.argmax(macs))
        matched[label] = j
        ok = bodies[j] == body and macs[j] >= 0.5
        text = f"mode identity {_tracked_mode(label, start.get(label))} is now " \
               f"{_mode_now(modes, body, j)}"
        if label in checked and checked[label] != j:
            other = "no mode" if checked[label] is None else f"mode {checked[label] + 1}"
            text += (f"; the {label} checks use {other} (the mode with most {label} kinetic "
                     "energy)")
        out.append(Check(text, float(macs[j]), 0.5,  # the value is the MAC
                         float(macs[j] - 0.5) if bodies[j] == body else -1.0, bool(ok), "MAC"))
    return out, matched


def _tracked_mode(label: str, start: tuple[int, str] | None) -> str:
    """'engine.z: start mode 10 (engine vertical)': the label the solver followed and the
    start mode it was given to."""
    what = label if "." in label else f"of the solver's {label}"
    return f"{what}:" if start is None else f"{what}: start mode {start[0] + 1} ({start[1]})"


def _mode_now(modes: Modes, body: str, j: int) -> str:
    """'mode 10, mostly engine.x (fore-aft)': the body's DOF of largest KEF, the one its
    name ('engine fore-aft') comes from; a mode of another body is said to be one."""
    if modes.dominant_bodies[j] != body:
        return f"mode {j + 1}, {modes.names[j]}: not a {body} mode"
    direction = modes.names[j].removeprefix(body.replace("_", " ") + " ")
    return f"mode {j + 1}, mostly {body}.{NAME_TO_AXIS[direction]} ({direction})"


def bound_checks(dp: DesignProblem, k, geometry: dict[str, np.ndarray] | None = None) -> list:
    """The declared rate bounds (and position/angle boxes, for a design's geometry) as checks:
    a design outside them does not meet the problem. check and sweep judge a design by these
    and the declared constraints together."""
    out = []
    for v, x in zip(dp.variables, k, strict=True):
        lo, hi, val = (units.to_n_per_mm(v.lower), units.to_n_per_mm(v.upper),
                       units.to_n_per_mm(float(x)))
        margin = min(val - lo, hi - val)
        out.append(Check(f"bounds {v.name} [{lo:g}, {hi:g}] N/mm", val,
                         lo if val - lo < hi - val else hi, margin,
                         bool(margin >= -BOUND_RTOL * hi), "N/mm"))
    for gv in dp.geometry if geometry else ():
        for i, (lo, hi, val) in enumerate(zip(gv.to_eng(gv.lower), gv.to_eng(gv.upper),
                                              gv.to_eng(geometry[gv.name]), strict=True)):
            margin = min(val - lo, hi - val)
            out.append(Check(f"bounds {gv.entry(i)} [{lo:g}, {hi:g}] {gv.unit}", val,
                             lo if val - lo < hi - val else hi, margin,
                             bool(margin >= -GEOMETRY_ATOL), gv.unit))
    return out
