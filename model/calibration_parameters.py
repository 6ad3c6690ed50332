"""The quantities a calibration moves (a problem's `calibration.parameters`), how a set of
their values changes the SI system, and the exact derivatives of K and M with respect to each.

Values are in the file's units (N/mm, mm, kg, kg·m², the inertia factor 1 = as written); the
conversion to SI is model.units'. K is linear in every rate, M in the mass and the inertia
entries; a point or CG coordinate enters K through the lever T(r − c) of every element it
moves, which is affine in the coordinate, so every derivative here is exact (no finite
differences).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from mountopt.model import units
from mountopt.model.problem import Problem, inertia_tensor, written_value
from mountopt.model.schema import POINT_COORDINATES, CalibrationParameterSpec
from mountopt.model.system import (
    LOCAL_AXES,
    System,
    element_deflection_map,
    point_transfer,
    rotation_matrix,
)

UNITS = {"rate": "N/mm", "point": "mm", "mass": "kg", "cg": "mm", "inertia": "1",
         "inertia_entry": "kg·m²"}
# file unit → SI factor of each kind (the inertia factor has none)
_SI = {"rate": units.rate(1.0), "point": units.mm(1.0), "mass": 1.0, "cg": units.mm(1.0),
       "inertia": 1.0, "inertia_entry": 1.0}


@dataclass(frozen=True)
class Parameter:
    """One calibration parameter: where it acts, its start (the file's value) and bounds."""

    name: str
    kind: str  # rate, point, mass, cg, inertia, inertia_entry
    target: str  # the element or body it belongs to
    index: tuple[int, ...]  # local axis / coordinate, or the (i, j) of a tensor entry
    start: float
    lower: float
    upper: float
    prior: tuple[float, float] | None  # (mean, std), the parameter's unit
    sign: float = 1.0  # an off-diagonal entry written as a CAD product enters with −1

    @property
    def unit(self) -> str:
        return UNITS[self.kind]

    @property
    def log(self) -> bool:
        """Fitted in ln(value): positive quantities whose errors are relative."""
        return self.lower > 0 and self.kind not in ("point", "cg")

    @property
    def key(self) -> str:
        """Where the value stands in the problem file."""
        if self.kind == "rate":
            return f"elements.{self.target}.rates_n_per_mm[{self.index[0]}]"
        if self.kind == "point":
            return f"elements.{self.target}.point_mm[{self.index[0]}]"
        if self.kind == "mass":
            return f"bodies.{self.target}.mass_kg"
        if self.kind == "cg":
            return f"bodies.{self.target}.cg_mm[{self.index[0]}]"
        if self.kind == "inertia":
            return f"bodies.{self.target}.inertia_kg_m2 (a factor on the whole tensor)"
        return f"bodies.{self.target}.inertia_kg_m2[{self.index[0]}][{self.index[1]}]"


def parameters(problem: Problem) -> tuple[Parameter, ...]:
    """The problem's calibration parameters (its `calibration:` section, already validated)."""
    spec = problem.spec
    if spec.calibration is None:
        raise problem.error("calibration", "(missing)",
                            "expected a `calibration:` section with `parameters:` (e.g. "
                            "{element: mount_1, axis: w, lower_n_per_mm: 50, "
                            "upper_n_per_mm: 400}) for `mountopt calibrate`")
    return tuple(_parameter(spec, p) for p in spec.calibration.parameters)


def _parameter(spec, p: CalibrationParameterSpec) -> Parameter:
    kind = p.kind
    target = p.element if p.element is not None else p.body
    if kind == "rate":
        index = (LOCAL_AXES.index(p.axis),)
    elif kind == "point":
        index = (POINT_COORDINATES.index(p.point),)
    elif kind == "cg":
        index = (POINT_COORDINATES.index(p.quantity[-1]),)
    elif kind == "inertia_entry":
        index = tuple(POINT_COORDINATES.index(c) for c in p.quantity[-2:])
    else:
        index = ()
    sign = 1.0
    if kind == "inertia_entry" and index[0] != index[1] \
            and spec.bodies[target].inertia_convention == "products":
        sign = -1.0
    lo, hi = p.bounds
    prior = None if p.prior is None else (float(p.prior.mean), float(p.prior.std))
    return Parameter(p.name, kind, target, index, written_value(spec, p), float(lo), float(hi),
                     prior, sign)


# ------------------------------------------------------------------------ the system


def apply(problem: Problem, pars: tuple[Parameter, ...], values) -> System:
    """The problem's SI system with the parameters at `values` (file units, aligned with
    `pars`); everything else as the file declares it."""
    system = problem.system
    by_element: dict[str, dict] = {}
    by_body: dict[str, dict] = {}
    for par, value in zip(pars, values, strict=True):
        group = by_element if par.kind in ("rate", "point") else by_body
        group.setdefault(par.target, {}).setdefault(par.kind, []).append((par, float(value)))
    elements = tuple(_element(e, by_element.get(e.name, {})) for e in system.elements)
    bodies = tuple(_body(problem, b, by_body.get(b.name, {})) for b in system.bodies)
    return System(bodies, elements, system.name, system.meta)


def _element(e, changes: dict):
    if not changes:
        return e
    rates, point = list(e.rates), list(e.point)
    for par, value in changes.get("rate", ()):
        rates[par.index[0]] = value * _SI["rate"]
    for par, value in changes.get("point", ()):
        point[par.index[0]] = value * _SI["point"]
    return dataclasses.replace(e, rates=tuple(rates), point=tuple(point))


def _body(problem: Problem, b, changes: dict):
    if not changes:
        return b
    mass, cg = b.mass, list(b.cg)
    tensor = _entries_tensor(problem, b.name, changes.get("inertia_entry", ()))
    for _par, value in changes.get("mass", ()):
        mass = value
    for par, value in changes.get("cg", ()):
        cg[par.index[0]] = value * _SI["cg"]
    factor = next((v for _p, v in changes.get("inertia", ())), 1.0)
    return dataclasses.replace(b, mass=mass, cg=tuple(cg),
                               inertia=tuple(tuple(r) for r in (factor * tensor).tolist()))


def _entries_tensor(problem: Problem, body: str, entries) -> np.ndarray:
    """The body's tensor (tensor signs) with the calibrated entries in place, before the
    inertia factor."""
    tensor = inertia_tensor(problem.spec.bodies[body]).astype(float)
    for par, value in entries:
        i, j = par.index
        tensor[i, j] = tensor[j, i] = par.sign * value
    return tensor


# ------------------------------------------------------------------------ derivatives


def derivatives(problem: Problem, pars: tuple[Parameter, ...], system: System, values
                ) -> list[tuple[np.ndarray | None, np.ndarray | None]]:
    """(∂K/∂θ, ∂M/∂θ) per parameter at `system` (= apply(problem, pars, values)), SI per
    file unit; None where the matrix does not depend on it."""
    out = []
    for par in pars:
        if par.kind == "rate":
            out.append((_rate_derivative(system, par), None))
        elif par.kind == "point":
            out.append((_point_derivative(system, par), None))
        elif par.kind == "cg":
            out.append((_cg_derivative(system, par), None))
        else:
            out.append((None, _mass_derivative(problem, pars, system, par, values)))
    return out


def _rate_derivative(system: System, par: Parameter) -> np.ndarray:
    d = element_deflection_map(system, system.element(par.target))[par.index[0]]
    return np.outer(d, d) * _SI["rate"]


def _lever_derivative(c: int) -> np.ndarray:
    """∂T(s)/∂s_c (3 × 6): T is affine in the offset s."""
    unit = np.zeros(3)
    unit[c] = 1.0
    return point_transfer(unit) - point_transfer(np.zeros(3))


def _element_k_derivative(system: System, e, d_map: np.ndarray) -> np.ndarray:
    """∂K_e from ∂(AᵀL): Dᵀ diag(k) ∂D + its transpose."""
    d = element_deflection_map(system, e)
    half = d.T @ np.diag(e.rates) @ d_map
    return half + half.T


def _point_derivative(system: System, par: Parameter) -> np.ndarray:
    e = system.element(par.target)
    dt = _lever_derivative(par.index[0])
    g = system.placement[e.body_a]
    if e.body_b is not None:
        g = g - system.placement[e.body_b]
    d_map = rotation_matrix(e.angles).T @ dt @ g
    return _element_k_derivative(system, e, d_map) * _SI["point"]


def _cg_derivative(system: System, par: Parameter) -> np.ndarray:
    dt = _lever_derivative(par.index[0])
    total = np.zeros((system.n, system.n))
    for e in system.elements:
        # the lever of an end on this body is r − c: moving c moves it by −1 (end a) and the
        # relative displacement d_a − d_b carries end b with the opposite sign
        side = (-1.0 if e.body_a == par.target else 0.0) + \
            (1.0 if e.body_b == par.target else 0.0)
        if side:
            d_map = side * rotation_matrix(e.angles).T @ dt @ system.placement[par.target]
            total += _element_k_derivative(system, e, d_map)
    return total * _SI["cg"]


def _mass_derivative(problem, pars, system: System, par: Parameter, values) -> np.ndarray:
    m6 = np.zeros((6, 6))
    if par.kind == "mass":
        m6[:3, :3] = np.eye(3)
    else:
        entries = [(p, v) for p, v in zip(pars, values, strict=True)
                   if p.target == par.target and p.kind == "inertia_entry"]
        if par.kind == "inertia":
            m6[3:, 3:] = _entries_tensor(problem, par.target, entries)
        else:
            factor = next((v for p, v in zip(pars, values, strict=True)
                           if p.target == par.target and p.kind == "inertia"), 1.0)
            i, j = par.index
            m6[3 + i, 3 + j] = m6[3 + j, 3 + i] = par.sign * factor
    g = system.placement[par.target]
    return g.T @ m6 @ g
