"""What a problem declares besides its bodies and elements, in SI, built once at load.

The excitation (its harmonic terms derived from the engine data or declared, X0 + X2·ω²), the
driver's seat-rail point, the damping options and the load cases (a force and moment at the
load body's CG per case, combinations resolved) are converted from the problem file's units
here, when the problem is loaded, and carried by `Problem.inputs`; the physics functions read
them instead of re-reading the file's data on every evaluation. A design changes only the
elements, so a problem at a new design keeps its inputs; a problem with another spec or other
bodies (a changed idle speed, a sampled engine mass) builds its own.

An excitation that declares no forces (no engine data, no harmonics) is not an error of the
file as such: `modes` and the load cases do not need them. Its error is kept and raised where
the forces are used, naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from mountopt.model import units


@dataclass(frozen=True)
class Excitation:
    """`excitation`, SI: the excited body, idle speed, the order the idle frequency refers
    to, the sweep's rpm range and every harmonic term (`model.excitation._Term`)."""

    body: str
    idle_rpm: float
    order: float
    sweep_rpm: tuple[float, float]
    sweep_points: int
    declares_forces: bool  # engine data or harmonics declared
    derived_terms: tuple = ()
    error: Exception | None = None  # no forces declared: raised where they are needed

    @property
    def terms(self) -> tuple:
        if self.error is not None:
            raise self.error
        return self.derived_terms


@dataclass(frozen=True)
class SeatRail:
    """`dsr`: the driver's seat-rail point (m, global) on `body`, and the global direction
    of the acceleration reported there."""

    body: str
    point_m: tuple[float, float, float]
    direction: str


@dataclass(frozen=True)
class Damping:
    modal_ratio: float  # ζ of every mode (0 when none is declared)
    method: str  # auto | modal | direct


@dataclass(frozen=True)
class LoadCases:
    """`load_cases`, SI: the load body and each case's (6,) force and moment at its CG."""

    body: str
    wrenches: MappingProxyType


@dataclass(frozen=True)
class Inputs:
    excitation: Excitation | None
    seat_rail: SeatRail | None
    damping: Damping
    load_cases: LoadCases | None
    # excitation.conditions, each with its own SI excitation (`model.conditions`)
    conditions: tuple = ()
    # what they were built from: a problem with another spec or other bodies rebuilds them
    spec: object = field(default=None, repr=False, compare=False)
    bodies: tuple = field(default=(), repr=False, compare=False)

    def built_from(self, spec, system) -> bool:
        return self.spec is spec and self.bodies is system.bodies


def build_inputs(spec, system, error) -> Inputs:
    """The SI inputs of a validated spec on its system; `error(key, value, expected)` makes
    the ProblemError of the problem's file."""
    d = spec.dsr
    seat = None if d is None else SeatRail(d.body, tuple(float(units.mm(c)) for c in d.point_mm),
                                          d.direction)
    damping = Damping(float(spec.damping.modal_ratio or 0.0), spec.damping.method)
    excitation = _excitation(spec, system, error)
    return Inputs(excitation, seat, damping, _load_cases(spec, system, error),
                  _conditions(spec, system, error, excitation), spec, system.bodies)


def _conditions(spec, system, error, excitation) -> tuple:
    """Each declared operating condition with its SI excitation: its own force set when it
    gives engine or harmonics, else the file's (the same object, `excitation`)."""
    from mountopt.model.conditions import Condition

    ex = spec.excitation
    if ex is None:
        return ()
    out = []
    for c in ex.conditions:
        own = _excitation_of(ex.model_copy(update={"engine": c.engine,
                                                   "harmonics": c.harmonics}), system, error) \
            if c.own_forces else excitation
        out.append(Condition(c.name, (float(c.rpm[0]), float(c.rpm[1])), own))
    return tuple(out)


def _excitation(spec, system, error) -> Excitation | None:
    return None if spec.excitation is None else _excitation_of(spec.excitation, system, error)


def _excitation_of(ex, system, error) -> Excitation:
    from mountopt.model.excitation import engine_terms, harmonic_terms

    terms = []
    if ex.engine is not None:
        body = system.body(ex.body)
        if body.crank_axis is None:  # refused by validation: a guard for hand-built problems
            raise error(f"bodies.{ex.body}.crank_axis", None,
                        "expected the crank axis direction of the excited body (needed to "
                        "derive the engine orders)")
        terms += engine_terms(ex.engine, body.crank_axis)
    terms += harmonic_terms(ex.harmonics)
    why = None if terms else error(
        "excitation", "(no engine, no harmonics)",
        "expected `excitation.engine` or `excitation.harmonics` to declare the forces")
    return Excitation(ex.body, float(ex.idle_rpm), float(ex.order),
                      tuple(float(r) for r in ex.sweep_rpm), int(ex.sweep_points),
                      bool(terms), tuple(terms), why)


def _load_cases(spec, system, error) -> LoadCases | None:
    lc = spec.load_cases
    if lc is None:
        return None
    return LoadCases(lc.body, MappingProxyType(_resolved(lc, system, error)))


def _own_wrench(lc, name: str, system, error) -> np.ndarray:
    """(6,) SI force and moment at the load body's CG from the case's own terms."""
    case = lc.cases[name]
    body = system.body(lc.body)
    force = units.g_force(body.mass, np.asarray(case.accel_g, dtype=float))
    force = force + np.asarray(case.force_n, dtype=float)
    moment = np.asarray(case.moment_n_m, dtype=float).copy()
    if case.torque_n_m:
        if body.crank_axis is None:
            raise error(f"load_cases.cases.{name}.torque_n_m", case.torque_n_m,
                        f"expected body {lc.body!r} to declare a crank_axis for the torque "
                        "reaction")
        axis = np.asarray(body.crank_axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        moment = moment + case.torque_n_m * case.gear_ratio * case.efficiency * axis
    return np.concatenate([force, moment])


def _resolved(lc, system, error) -> dict[str, np.ndarray]:
    """Each case's wrench with its combinations added (validation has refused cycles)."""
    done: dict[str, np.ndarray] = {}

    def resolve(name: str, stack: tuple[str, ...]) -> np.ndarray:
        if name in done:
            return done[name]
        if name in stack:
            cycle = " -> ".join((*stack[stack.index(name):], name))
            raise error(f"load_cases.cases.{name}.combine", cycle,
                        "expected combinations without a cycle")
        w = _own_wrench(lc, name, system, error)
        for other in lc.cases[name].combine:
            w = w + resolve(other, (*stack, name))
        done[name] = w
        return w

    return {name: resolve(name, ()) for name in lc.cases}
