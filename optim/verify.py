"""Independent verification of a design with the plain numpy model.

Whatever a solver returns is re-evaluated here from scratch: modal analysis (scipy eigh; with
dynamic rates the self-consistent modes of model.dynamic_modes, Brent per mode),
mode identity by KEF, decoupling, static deflections (K u = F) and the DSR response. Each
declared constraint becomes a Check with value, limit and margin (margin ≥ 0 means met).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from mountopt.model import units
from mountopt.model.modal import Modes
from mountopt.optim.constraints import (
    Check,
    Constraint,
    Decoupling,
    Separation,
    Window,
    declared_constraints,
)
from mountopt.optim.design import (
    NAME_TO_AXIS,
    DesignProblem,
    body_modes,
    identify,
    modes_of,
    start_modes,
)

BOUND_RTOL = 1e-9  # a rate this far (× its upper bound) outside its box is outside
GEOMETRY_ATOL = 1e-6  # mm or deg: design.yaml rounds positions and angles to 6 decimals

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


def design_problem_at(dp: DesignProblem, k, geometry=None):
    """The Problem with the design filled in (for the numpy response and load functions)."""
    return dataclasses.replace(dp.problem, system=dp.system_at(k, geometry))


@dataclass(frozen=True)
class Precomputed:
    """Values of one design computed by the batched model (`model.batch_static`,
    `model.batch_response`) for `verify` and `objective_terms` to use instead of solving again:
    static displacements per load case (m) and the element deflections they give, the
    reference DSR at idle (mm/s²) and the mount force amplitudes at idle (N per local axis, RSS
    over orders)."""

    static: dict[str, np.ndarray] | None = None
    dsr_mm_s2: float | None = None
    mount_force_n: dict[str, np.ndarray] | None = None
    deflections: dict[str, dict[str, np.ndarray]] | None = None  # case → element → (u, v, w) m

    def idle(self) -> dict | None:
        """The part of `model.response.dsr_idle`'s result these values stand for."""
        if self.dsr_mm_s2 is None and self.mount_force_n is None:
            return None
        return {"dsr_acceleration_mm_s2": self.dsr_mm_s2, "mount_force_n": self.mount_force_n}


def verify(dp: DesignProblem, k, geometry=None, *, tol: float | None = None,
           tracked_shapes: dict[str, np.ndarray] | None = None,
           constraints: list[Constraint] | None = None,
           modes: Modes | None = None, precomputed: Precomputed | None = None) -> Verification:
    """Re-evaluate every declared constraint at design k (N/m) with the numpy model.

    tracked_shapes: the solver's own eigenvectors of the tracked modes; each must still be a
    mode of the excited body (no swap with a chassis or wheel mode). modes / precomputed: the
    design's modes and static and idle values from the batched model (a sweep); the returned
    `dsr` is then only the precomputed part of dsr_idle's result.
    """
    tol = dp.spec.solver.verify_tol if tol is None else tol
    constraints = declared_constraints(dp) if constraints is None else constraints
    problem = design_problem_at(dp, k, geometry)
    system = problem.system
    if modes is None:  # else e.g. from the batched evaluation
        from mountopt.model.dynamic_modes import system_modes

        modes = system_modes(system)  # self-consistent with dynamic rates
    state = DesignState(problem, modes, identify(system, modes, dp.body), tol, precomputed)
    checks = [check for c in constraints for check in c.evaluate(state)]
    ident, dsr = state.identity, state.dsr_if_computed
    tracked: dict[str, int] = {}
    if tracked_shapes:
        checked = {c.label for c in constraints if isinstance(c, (Window, Decoupling, Separation))}
        identity_checks, tracked = _identity_checks(system, modes, dp.body, tracked_shapes,
                                                    {lab: ident.get(lab) for lab in checked},
                                                    _start_labels(dp))
        checks += identity_checks
    return Verification(checks, modes, ident, dsr, tracked=tracked)


class DesignState:
    """One design evaluated on the numpy model, for the constraints' `evaluate`: its modes and
    mode identity, with the static solve and the idle response computed on first use."""

    def __init__(self, problem, modes: Modes, identity: dict[str, int], tol: float,
                 precomputed: Precomputed | None = None):
        self.problem, self.system, self.modes = problem, problem.system, modes
        self.identity, self.tol = identity, tol
        self._dsr = None
        if precomputed is not None:
            if precomputed.static is not None:
                self.__dict__["static"] = precomputed.static  # the cached_property's value
            if precomputed.deflections is not None:
                self.__dict__["deflections"] = precomputed.deflections
            self._dsr = precomputed.idle()

    @cached_property
    def deflections(self) -> dict[str, dict[str, np.ndarray]]:
        """Element deflections (m, local axes) by load case and element."""
        from mountopt.model.loads import element_deflections

        return {case: element_deflections(self.system, u)
                for case, u in self.static.items()}

    @cached_property
    def static(self) -> dict[str, np.ndarray]:
        from mountopt.model.loads import static_solve

        return static_solve(self.problem)

    def work(self, case: str) -> float:
        """fᵀu (J) of a load case on the static stiffness."""
        from mountopt.model.loads import load_vectors

        return float(load_vectors(self.problem)[case] @ self.static[case])

    @property
    def dsr(self) -> dict:
        if self._dsr is None:
            from mountopt.model.response import dsr_idle

            self._dsr = dsr_idle(self.problem)
        return self._dsr

    @property
    def dsr_if_computed(self) -> dict | None:
        return self._dsr

    def modes_of(self, other: str) -> list[int]:
        return modes_of(self.modes, other)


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
