"""The results of the public API (`mountopt.modes`, `check`, `solve`, ...): frozen dataclasses.

Each result's fields are the top-level keys of its command's `--json` payload, in the same
order, and `to_dict()` returns exactly that payload (plain JSON values: numpy arrays become
lists). `from_dict` reads a payload back (a `result.json`, a service job's result). Nested
parts (a mode, a constraint row, the relaxation) stay in the payload's JSON form, so a result
read back is the result written. A key a payload leaves out (solve's `least_violating_point`
when a design is returned) is `ABSENT`, and `to_dict()` leaves it out too.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, ClassVar

import numpy as np

from mountopt.optim.feasibility import Verdict


class _Absent:
    """A payload key the command does not write in this case."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "ABSENT"

    def __bool__(self) -> bool:
        return False


ABSENT: Any = _Absent()


def plain(value):
    """The JSON form of a payload value: numpy scalars and arrays as Python numbers and
    lists, StrEnums as their strings, tuples as lists."""
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


class _Payload:
    """Shared by the results: to_dict / from_dict over the dataclass fields, a short repr."""

    SHOWN: ClassVar[tuple[str, ...]] = ("problem",)  # the fields the repr shows
    ENUMS: ClassVar[dict[str, type]] = {}  # field → StrEnum it is read back as
    KEYS: ClassVar[dict[str, str]] = {}  # field → payload key, where the key is not a name

    def to_dict(self) -> dict:
        return {self.KEYS.get(f.name, f.name): plain(getattr(self, f.name))
                for f in dataclasses.fields(self) if getattr(self, f.name) is not ABSENT}

    @classmethod
    def from_dict(cls, payload: dict):
        names = [f.name for f in dataclasses.fields(cls)]
        keys = {cls.KEYS.get(n, n): n for n in names}
        unknown = [k for k in payload if k not in keys]
        if unknown:
            raise ValueError(f"{cls.__name__}.from_dict: unknown key(s) {unknown}; expected "
                             f"the keys of the command's --json payload: {list(keys)}")
        values = {n: payload.get(k, ABSENT) for k, n in keys.items()}
        for name, kind in cls.ENUMS.items():
            if values[name] is not ABSENT and values[name] is not None:
                values[name] = kind(values[name])
        return cls(**values)

    def __repr__(self) -> str:
        shown = ", ".join(f"{n}={_short(getattr(self, n))}" for n in self.SHOWN
                          if getattr(self, n) is not ABSENT)
        return f"{type(self).__name__}({shown})"


def _short(v) -> str:
    if isinstance(v, enum.Enum):
        return str(v.value)
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)) and len(v) > 4:
        return f"[{len(v)} items]"
    return repr(v)


def _field():
    return dataclasses.field(default=ABSENT)


@dataclasses.dataclass(frozen=True, repr=False)
class ModesResult(_Payload):
    """`mountopt modes`: frequencies, names, KEF, energy per body, shapes, axes."""

    problem: str
    excitation_hz: float | None
    isolation_ratio: float
    isolation_band_hz: list | None
    dofs: list[str]
    modes: list[dict]
    notes: str
    axes: dict = _field()
    isolation_ratio_source: str = _field()

    SHOWN = ("problem", "frequencies_hz")

    @property
    def frequencies_hz(self) -> list[float]:
        return [m["frequency_hz"] for m in self.modes]


@dataclasses.dataclass(frozen=True, repr=False)
class ResponseResult(_Payload):
    """`mountopt respond`: the harmonic response at idle and the static load cases."""

    problem: str
    dofs: int
    parts: dict[str, bool]
    idle: dict | None
    sweep: dict | None
    resonances: list | None
    load_cases: list
    limits: list
    notes: list[str]
    # the operating conditions' band-worst DSR (model.conditions.BandWorst.to_dict())
    band_worst: dict | None = None

    SHOWN = ("problem", "parts", "dsr_idle_mm_s2")

    @property
    def dsr_idle_mm_s2(self) -> float | None:
        """The DSR acceleration at idle (RSS over orders), when the harmonic part ran."""
        return None if self.idle is None else self.idle.get("dsr_acceleration_mm_s2")


@dataclasses.dataclass(frozen=True, repr=False)
class CheckResult(_Payload):
    """`mountopt check`: the design's constraints and the verdict on the problem."""

    problem: str
    file: str
    design_source: str
    design: dict[str, float]
    design_feasible: bool
    constraints: list[dict]
    max_violation: float
    verify_tol: float
    verdict: Verdict
    proofs: list[str]
    internal_error: str | None
    screen: dict
    relaxation: dict
    exit_code: int
    notes: list[str]
    # a catalogue problem's design: element → its part id (None: its rates are no part's)
    catalogue_parts: dict[str, str | None] | None = None

    SHOWN = ("problem", "design_source", "design_feasible", "verdict")
    ENUMS = {"verdict": Verdict}

    @property
    def infeasible(self) -> bool:
        """Certified: no design within the declared bounds meets the targets."""
        return self.verdict is Verdict.INFEASIBLE


@dataclasses.dataclass(frozen=True, repr=False)
class SolveResult(_Payload):
    """`mountopt solve`: the returned design (only when it passed the numpy verification),
    its objective, constraints and modes, and how the solver got there."""

    problem: str
    status: Any  # mountopt.optim.result.Status
    solver_status: Any
    verified: bool
    design_returned: bool = _field()
    message: str = _field()
    objective: float | None = _field()
    objective_start: float | None = _field()
    objective_terms: dict = _field()
    variables: dict[str, float] = _field()
    variables_start: dict[str, float] = _field()
    bounds: dict = _field()
    constraints: list[dict] = _field()
    max_violation: float = _field()
    solver: dict = _field()
    relaxation: dict | None = _field()
    modes_start: list[dict] = _field()
    modes_optimum: list[dict] | None = _field()
    mode_tracking: str = _field()
    separation_margins: list[dict] = _field()  # per engine mode: distance to the band edge
    notes: list[str] = _field()
    robust: dict = _field()  # design.robust: true: how each constraint held over the tolerances
    scatter: dict = _field()  # the design under the file's tolerances (Monte Carlo)
    least_violating_point: dict[str, float] = _field()

    SHOWN = ("problem", "status", "verified", "objective")

    @classmethod
    def from_dict(cls, payload: dict):
        from mountopt.optim.result import Status

        out = super().from_dict(payload)
        status = [Status(v) if v in Status._value2member_map_ else v
                  for v in (out.status, out.solver_status)]
        return dataclasses.replace(out, status=status[0], solver_status=status[1])

    @property
    def optimal(self) -> bool:
        """A converged optimum that passed the numpy verification."""
        return str(self.status) == "optimal" and self.verified

    @property
    def design(self):
        """The returned design (`mountopt.Design`), or None when no design is returned."""
        from mountopt.design import Design

        if not self.variables:
            return None
        return Design.from_variables(self.variables)


@dataclasses.dataclass(frozen=True, repr=False)
class CompareResult(_Payload):
    """`mountopt compare`: every method's verified row and the best verified design."""

    problem: str
    runs: list[dict]
    best: str | None
    best_variables: dict[str, float] | None
    notes: list[str]

    SHOWN = ("problem", "best")

    @property
    def design(self):
        from mountopt.design import Design

        return None if not self.best_variables else Design.from_variables(self.best_variables)


@dataclasses.dataclass(frozen=True, repr=False)
class SweepResult(_Payload):
    """`mountopt sweep`: the rates scaled from soft to hard, each scale evaluated."""

    scales: list[float]
    selection: list[str]
    rows: list[dict]
    transitions: list[dict]
    recommended: float | None
    wall_time_s: float

    SHOWN = ("recommended", "scales")


@dataclasses.dataclass(frozen=True, repr=False)
class ParetoResult(_Payload):
    """`mountopt pareto`: NVH against max static deflection, every point verified."""

    term: str
    points: list[dict]
    baseline: dict = _field()
    end_points: dict = _field()
    infeasible_epsilon_mm: list[float] = _field()
    message: str = _field()
    wall_time_s: float = _field()

    SHOWN = ("term", "points")

    def designs(self) -> list:
        """The verified points' designs (`mountopt.Design`), in the order of `points`."""
        from mountopt.design import Design

        return [Design.from_variables(p["variables"]) for p in self.points if p["verified"]]


@dataclasses.dataclass(frozen=True, repr=False)
class RobustResult(_Payload):
    """`mountopt robust`: a Monte Carlo of one design over the declared tolerances."""

    problem: str
    file: str
    design_source: str
    design: dict[str, float]
    executor: str
    wall_time_s: float
    samples: int
    seed: int
    chunk_samples: int
    speeds_rpm: list[float]
    tolerances: dict
    yield_: dict  # "yield" in the payload
    constraints: list[dict]
    modes: list[dict]
    dsr_mm_s2: dict | None
    mount_force_peak_n: dict | None
    elasticities: dict
    notes: list[str]
    samples_needed: dict

    SHOWN = ("problem", "design_source", "samples", "yield_percent")
    KEYS = {"yield_": "yield"}

    @property
    def yield_percent(self) -> float:
        return 100.0 * self.yield_["yield"]


@dataclasses.dataclass(frozen=True, repr=False)
class CalibrationResult(_Payload):
    """`mountopt calibrate`: the problem's calibration parameters fitted to measured modes,
    with their stds, correlations, the mode pairing and what the data cannot determine.
    `calibrated_yaml` (not in the payload) is the text of calibrated.yaml."""

    problem: str
    file: str
    measured_file: str
    status: str
    stop: str
    parameters: list[dict]
    pairs: list[dict]
    residuals: list[dict]
    correlation: dict
    unidentifiable: list[dict]
    fit: dict
    verification: dict
    warnings: list[str]
    tolerances: dict | None
    mac_matrix: list | None
    frf_residuals: list[dict] = dataclasses.field(default_factory=list)
    calibrated_yaml: str = dataclasses.field(default="", compare=False)

    SHOWN = ("problem", "status", "values")
    OUTSIDE_PAYLOAD: ClassVar[tuple[str, ...]] = ("calibrated_yaml",)

    def to_dict(self) -> dict:
        out = super().to_dict()
        for key in self.OUTSIDE_PAYLOAD:
            out.pop(key, None)
        return out

    @property
    def values(self) -> dict[str, float]:
        """Parameter name → calibrated value (its unit)."""
        return {p["name"]: p["value"] for p in self.parameters}

    @property
    def stds(self) -> dict[str, float | None]:
        return {p["name"]: p["std"] for p in self.parameters}
