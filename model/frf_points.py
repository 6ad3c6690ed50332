"""Measured response points (`frf:` in a measurement file) and the model's value of each.

An entry is `{rpm | frequency_hz, output, value, std, order?}`. Outputs (`OUTPUTS`):

- `dsr`: the driver's-seat-rail acceleration amplitude (mm/s²) under the file's excitation
  (model.response.sweep, the plain numpy forced response, the direct solve's value where a
  modal method only approximates it). With `rpm` it is the root-sum-square over the declared
  orders at that engine speed (the overall level `respond` and `dsr_idle` report), or, with
  `order`, that order's amplitude at that speed. With `frequency_hz` it is one spectral line:
  the amplitude of order `order` (default `excitation.order`) at the speed where that order is
  at the frequency, rpm = 60·f / order.

- `accelerance`, `mobility`, `receptance`: a transfer (or driving-point) FRF magnitude, the
  response (acceleration, velocity, displacement) at `response` per unit harmonic force at
  `reference`, at `frequency_hz` (no rpm, no order: no excitation is used). A location is
  `{body, direction: x|y|z, point_mm?}`: that global direction at that point of the body (the
  body's CG without point_mm; a point is fixed in the body, the CG follows a calibrated
  cg_*). Units (model.units.FRF_UNITS): (mm/s²)/N, (mm/s)/N, mm/N. The model's value is
  |row_r · X| (× iω, −ω²) with (K + iH − ω²M + iωC)·X = row_refᵀ (a unit force along the
  direction at the point: generalised force Tᵀf), solved by the plain numpy model
  (model.response.Dynamics.solve, its reference method: direct where modal superposition
  only approximates the damping).

A dsr point needs the problem's `excitation` and `dsr` sections, an rpm inside
`excitation.sweep_rpm` and a declared order; a transfer point needs `frequency_hz` and both
locations on bodies of the model, in a direction the model can move there; each defect is a
ProblemError naming the entry.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from mountopt.model import units
from mountopt.model.problem import ProblemError
from mountopt.model.system import System

OUTPUTS = {"dsr": "mm/s²", **units.FRF_UNITS}
TRANSFER = {"accelerance": "acceleration", "mobility": "velocity", "receptance": "displacement"}
DERIVATIVE = {"displacement": 0, "velocity": 1, "acceleration": 2}  # response = (iω)^k · X
ORDER_RTOL = 1e-9  # an entry's order equals a declared order to this relative tolerance


@dataclass(frozen=True)
class FrfLocation:
    """A point of a body and a global direction; point_mm None: the body's CG."""

    body: str
    direction: str  # x | y | z
    point_mm: tuple[float, float, float] | None = None  # as written (file units)

    def row(self, system: System) -> np.ndarray:
        """(n,) displacement of the point along the direction per unit of q."""
        from mountopt.model.response import point_row

        point = system.body(self.body).cg if self.point_mm is None else \
            tuple(units.mm(x) for x in self.point_mm)
        return point_row(system, self.body, point, self.direction)

    def to_dict(self) -> dict:
        return {"body": self.body, "direction": self.direction,
                "point_mm": None if self.point_mm is None else list(self.point_mm)}


@dataclass(frozen=True)
class FrfPoint:
    output: str
    rpm: float | None  # dsr points; None for a transfer FRF
    order: float | None  # None: root-sum-square over the declared orders
    value: float  # measured, in OUTPUTS[output]
    std: float
    given: str  # "rpm" or "frequency_hz": how the entry named its speed
    hz: float | None = None  # a transfer FRF's frequency
    response: FrfLocation | None = None
    reference: FrfLocation | None = None

    @property
    def unit(self) -> str:
        return OUTPUTS[self.output]

    @property
    def transfer(self) -> bool:
        return self.output in TRANSFER

    @property
    def frequency_hz(self) -> float | None:
        if self.transfer:
            return self.hz
        return None if self.order is None else units.rpm_to_hz(self.rpm, self.order)

    def to_dict(self) -> dict:
        out = {"output": self.output, "rpm": self.rpm, "order": self.order,
               "frequency_hz": self.frequency_hz, "value": self.value, "std": self.std,
               "unit": self.unit}
        if self.transfer:
            out.update(response=self.response.to_dict(), reference=self.reference.to_dict())
        return out


def frf_point(file: str, i: int, spec, problem) -> FrfPoint:
    """Entry i of `frf:` (validated by its schema) checked against the problem."""
    from mountopt.model.excitation import orders

    path = f"frf[{i}]"
    if spec.output in TRANSFER:
        return _transfer_point(file, path, spec, problem.system)
    for key in ("response", "reference"):
        if getattr(spec, key) is not None:
            raise ProblemError(file, f"{path}.{key}", getattr(spec, key), "expected no "
                               f"{key} for output 'dsr' (the seat-rail point and the "
                               "problem's excitation); a transfer FRF is output accelerance, "
                               "mobility or receptance")
    if (spec.rpm is None) == (spec.frequency_hz is None):
        raise ProblemError(file, path, "rpm and frequency_hz" if spec.rpm is not None else
                           "(neither)", "expected exactly one of rpm (engine speed) or "
                           "frequency_hz (the frequency of one order)")
    ex = problem.spec.excitation
    if ex is None:
        raise ProblemError(file, path, spec.output, f"output {spec.output!r} needs the "
                           f"problem's `excitation` section ({problem.path} has none)")
    if spec.output == "dsr" and problem.spec.dsr is None:
        raise ProblemError(file, path, spec.output, "output 'dsr' needs the problem's `dsr` "
                           f"section (the seat-rail point; {problem.path} has none)")
    declared = orders(problem)
    order = spec.order
    if order is None and spec.frequency_hz is not None:
        order = float(ex.order)
    if order is not None:
        match = [o for o in declared if abs(o - order) <= ORDER_RTOL * max(abs(o), 1.0)]
        if not match:
            raise ProblemError(file, f"{path}.order", order, "expected an order the problem "
                               "excites: " + ", ".join(f"{o:g}" for o in declared))
        order = match[0]
    rpm = float(spec.rpm) if spec.rpm is not None else units.hz_to_rpm(spec.frequency_hz, order)
    lo, hi = ex.sweep_rpm
    if not lo <= rpm <= hi:
        key = "rpm" if spec.rpm is not None else "frequency_hz"
        raise ProblemError(file, f"{path}.{key}", getattr(spec, key),
                           f"expected a speed inside excitation.sweep_rpm [{lo:g}, {hi:g}] rpm"
                           + ("" if spec.rpm is not None else
                              f" (this frequency is order {order:g} at {rpm:.6g} rpm)"))
    return FrfPoint(spec.output, rpm, order, float(spec.value), float(spec.std),
                    "rpm" if spec.rpm is not None else "frequency_hz")


def _transfer_point(file, path, spec, system: System) -> FrfPoint:
    output = spec.output
    if spec.frequency_hz is None or spec.rpm is not None or spec.order is not None:
        given = {k: getattr(spec, k) for k in ("rpm", "order") if getattr(spec, k) is not None}
        raise ProblemError(file, path, given or "(no frequency_hz)", f"expected frequency_hz "
                           f"alone for output {output!r} (a response per unit force at one "
                           "frequency; rpm and order belong to output 'dsr')")
    locations = []
    for key in ("response", "reference"):
        loc = getattr(spec, key)
        if loc is None:
            raise ProblemError(file, f"{path}.{key}", "(missing)", "expected {body, "
                               f"direction: x|y|z, point_mm?}} for output {output!r}")
        locations.append(_location(file, f"{path}.{key}", loc, system))
    return FrfPoint(output, None, None, float(spec.value), float(spec.std), "frequency_hz",
                    float(spec.frequency_hz), *locations)


def _location(file, path, spec, system: System) -> FrfLocation:
    names = [b.name for b in system.bodies]
    if spec.body not in names:
        raise ProblemError(file, f"{path}.body", spec.body,
                           f"expected a body of the model ({', '.join(names)})")
    point = None if spec.point_mm is None else tuple(float(x) for x in spec.point_mm)
    loc = FrfLocation(spec.body, spec.direction, point)
    if not np.any(loc.row(system)):
        raise ProblemError(file, f"{path}.direction", spec.direction,
                           f"expected a direction body {spec.body!r} can move in at that "
                           f"point (its DOFs: {', '.join(system.body(spec.body).dofs)})")
    return loc


def model_values(problem, system: System, points: tuple[FrfPoint, ...]) -> np.ndarray:
    """Each point's output for `problem` with `system` in place of its own (file units)."""
    from mountopt.model.response import sweep

    if not points:
        return np.zeros(0)
    changed = problem if system is problem.system else replace(problem, system=system)
    out = np.zeros(len(points))
    dsr = [k for k, p in enumerate(points) if not p.transfer]
    if dsr:
        res = sweep(changed, rpm=np.array([points[k].rpm for k in dsr]))
        rss = res.get("direct_dsr_acceleration_mm_s2", res["dsr_acceleration_mm_s2"])
        per_order = res.get("direct_per_order", res["per_order"])
        out[dsr] = [rss[j] if points[k].order is None else per_order[points[k].order][j]
                    for j, k in enumerate(dsr)]
    transfer = [k for k, p in enumerate(points) if p.transfer]
    if transfer:
        out[transfer] = transfer_values(changed, [points[k] for k in transfer])
    return out


def transfer_values(problem, points) -> np.ndarray:
    """|H| of each transfer point (file units): one batched solve, a unit force per row."""
    from mountopt.model.response import dynamics

    system = problem.system
    dyn = dynamics(problem)
    w = units.hz_to_rad_s(np.array([p.hz for p in points]))
    forces = np.array([p.reference.row(system) for p in points])  # Tᵀf for f = 1 N
    rows = np.array([p.response.row(system) for p in points])
    X = dyn.solve(w, forces, dyn.reference)
    d = np.sum(X * rows, axis=1)  # m per N
    power = np.array([DERIVATIVE[TRANSFER[p.output]] for p in points])
    return units.frf_to_file(np.abs((1j * w) ** power * d))
