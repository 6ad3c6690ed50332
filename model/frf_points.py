"""Measured response points (`frf:` in a measurement file) and the model's value of each.

An entry is `{rpm | frequency_hz, output, value, std, order?}`. Outputs (`OUTPUTS`):

- `dsr`: the driver's-seat-rail acceleration amplitude (mm/s²) under the file's excitation
  (model.response.sweep, the plain numpy forced response, the direct solve's value where a
  modal method only approximates it). With `rpm` it is the root-sum-square over the declared
  orders at that engine speed (the overall level `respond` and `dsr_idle` report), or, with
  `order`, that order's amplitude at that speed. With `frequency_hz` it is one spectral line:
  the amplitude of order `order` (default `excitation.order`) at the speed where that order is
  at the frequency, rpm = 60·f / order.

Every point needs the problem's `excitation` and `dsr` sections, an rpm inside
`excitation.sweep_rpm` and a declared order; each defect is a ProblemError naming the entry.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from mountopt.model import units
from mountopt.model.problem import ProblemError
from mountopt.model.system import System

OUTPUTS = {"dsr": "mm/s²"}
ORDER_RTOL = 1e-9  # an entry's order equals a declared order to this relative tolerance


@dataclass(frozen=True)
class FrfPoint:
    output: str
    rpm: float
    order: float | None  # None: root-sum-square over the declared orders
    value: float  # measured, in OUTPUTS[output]
    std: float
    given: str  # "rpm" or "frequency_hz": how the entry named its speed

    @property
    def unit(self) -> str:
        return OUTPUTS[self.output]

    @property
    def frequency_hz(self) -> float | None:
        return None if self.order is None else units.rpm_to_hz(self.rpm, self.order)

    def to_dict(self) -> dict:
        return {"output": self.output, "rpm": self.rpm, "order": self.order,
                "frequency_hz": self.frequency_hz, "value": self.value, "std": self.std,
                "unit": self.unit}


def frf_point(file: str, i: int, spec, problem) -> FrfPoint:
    """Entry i of `frf:` (validated by its schema) checked against the problem."""
    from mountopt.model.excitation import orders

    path = f"frf[{i}]"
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


def model_values(problem, system: System, points: tuple[FrfPoint, ...]) -> np.ndarray:
    """Each point's output for `problem` with `system` in place of its own (file units)."""
    from mountopt.model.response import sweep

    if not points:
        return np.zeros(0)
    changed = problem if system is problem.system else replace(problem, system=system)
    rpm = np.array([p.rpm for p in points])
    out = sweep(changed, rpm=rpm)
    rss = out.get("direct_dsr_acceleration_mm_s2", out["dsr_acceleration_mm_s2"])
    per_order = out.get("direct_per_order", out["per_order"])
    return np.array([rss[k] if p.order is None else per_order[p.order][k]
                     for k, p in enumerate(points)], dtype=float)
