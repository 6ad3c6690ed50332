"""Problem-file schema (YAML, engineering units), validated with pydantic into frozen objects.

Units in a problem file: lengths mm, rates N/mm, dampers N·s/mm, masses kg, inertias kg·m²,
angles degrees, speeds rpm, frequencies Hz, accelerations g, torques N·m. `model.problem`
converts to SI in one place.

Inertia sign convention: `inertia_kg_m2` holds the entries of the inertia tensor about the CG
as they stand, I = [[Ixx, Ixy, Ixz], ...] with Ixy = −∫xy dm (the tensor convention). A CAD
tool's "products of inertia" Pxy = +∫xy dm are written with `inertia_convention: products`,
and then enter the tensor with a minus sign.

Element orientation: local axes u, v, w are the columns of A = Rz(ψ)·Ry(θ)·Rx(φ) with
`angles_deg: [φ, θ, ψ]` (dataset A's convention); the global stiffness is A·diag(k)·Aᵀ.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)


def _number(v):
    """A finite YAML number. pydantic would turn `true` into 1 and '91' into 91, and take
    .nan / .inf, none of which a problem file means as a rate or a length."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"expected a number, got {type(v).__name__} {v!r}")
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v}")
    return v


def _integer(v):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"expected a whole number, got {type(v).__name__} {v!r}")
    return v


Number = Annotated[float, BeforeValidator(_number)]
Integer = Annotated[int, BeforeValidator(_integer)]
AxisName = Literal["x", "y", "z", "rx", "ry", "rz"]
LocalAxis = Literal["u", "v", "w"]
Vec3 = tuple[Number, Number, Number]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
PositiveVec3 = tuple[Positive, Positive, Positive]
NonNegativeVec3 = tuple[NonNegative, NonNegative, NonNegative]
ALL_AXES: tuple[AxisName, ...] = ("x", "y", "z", "rx", "ry", "rz")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---------------------------------------------------------------------------------- vehicle


class BodySpec(Strict):
    """A rigid body. `dofs` is the subset it moves in (a wheel: [z])."""

    mass_kg: Positive
    cg_mm: Vec3
    inertia_kg_m2: tuple[Vec3, Vec3, Vec3] | Vec3 = Field(
        description="3×3 tensor about the CG (tensor entries, Ixy = −∫xy dm), or [Ixx, Iyy, Izz]"
    )
    inertia_convention: Literal["tensor", "products"] = "tensor"
    dofs: tuple[AxisName, ...] = ALL_AXES
    free: bool = Field(False, description="allow rigid-body (0 Hz) modes of this body")
    crank_axis: Vec3 | None = Field(None, description="crankshaft direction (engine only)")

    @field_validator("dofs")
    @classmethod
    def _unique_dofs(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("expected a non-empty list of distinct axes from x, y, z, rx, ry, rz")
        return tuple(a for a in ALL_AXES if a in v)

    @field_validator("crank_axis")
    @classmethod
    def _nonzero_axis(cls, v):
        if v is not None and math.hypot(*v) == 0:
            raise ValueError("expected a non-zero direction vector")
        return v


class ElementSpec(Strict):
    """A three-rate elastic element between `body` and `to` (another body or ground)."""

    kind: Literal["mount", "suspension", "tyre", "bushing"] = "mount"
    body: str
    to: str = "ground"
    point_mm: Vec3
    rates_n_per_mm: PositiveVec3 = Field(description="dynamic rates along local u, v, w (N/mm)")
    angles_deg: Vec3 = (0.0, 0.0, 0.0)
    damping_n_s_per_mm: NonNegativeVec3 = (0.0, 0.0, 0.0)
    loss_factor: NonNegative | None = Field(None, description="hysteretic η; default global")
    static_ratio: Positive | None = Field(None, description="static/dynamic rate; default global")


# ------------------------------------------------------------------------------- excitation


class EngineSpec(Strict):
    """Inline engine data; the unbalanced orders are derived from it (see model.excitation)."""

    cylinders: Literal[3, 4]
    reciprocating_mass_kg: Positive
    crank_radius_mm: Positive
    conrod_length_mm: Positive
    cylinder_spacing_mm: Positive
    mean_torque_n_m: Number = 0.0
    torque_fluctuation_n_m: NonNegative = Field(
        0.0, description="amplitude of the gas-torque fluctuation at the firing order"
    )
    cylinder_axis: Vec3 = Field((0.0, 0.0, 1.0), description="bore direction (default up)")


class HarmonicSpec(Strict):
    """An explicit harmonic force and moment at the excited body's CG, at `order` × rpm/60."""

    order: Positive
    force_n: Vec3 = (0.0, 0.0, 0.0)
    moment_n_m: Vec3 = (0.0, 0.0, 0.0)
    phase_deg: Number = 0.0


class ExcitationSpec(Strict):
    body: str = "engine"
    idle_rpm: Positive
    order: Positive = Field(1.0, description="order whose frequency is kept clear at idle")
    engine: EngineSpec | None = None
    harmonics: tuple[HarmonicSpec, ...] = ()
    sweep_rpm: tuple[Positive, Positive] = (600.0, 6000.0)
    sweep_points: Annotated[Integer, Field(ge=2, le=100_000)] = 541

    @model_validator(mode="after")
    def _sweep_increasing(self):
        if self.sweep_rpm[1] <= self.sweep_rpm[0]:
            raise ValueError(f"sweep_rpm {list(self.sweep_rpm)}: expected [low, high], low < high")
        return self


class DampingSpec(Strict):
    modal_ratio: NonNegative | None = Field(None, description="ζ for every mode")
    loss_factor: NonNegative | None = Field(None, description="η for elements without their own")
    method: Literal["auto", "modal", "direct"] = "auto"


class PointSpec(Strict):
    body: str
    point_mm: Vec3
    direction: Literal["x", "y", "z"] = "z"


# ------------------------------------------------------------------------------- load cases


class LoadCaseSpec(Strict):
    accel_g: Vec3 = Field((0.0, 0.0, 0.0), description="load factor in g, F = m·g·accel_g: "
                          "[0, 0, -1] is the weight; braking (x forward) pushes the body +x")
    torque_n_m: Number = Field(0.0, description="engine torque; reaction about the crank axis")
    gear_ratio: Positive = 1.0
    efficiency: Annotated[Number, Field(gt=0, le=1)] = 1.0
    force_n: Vec3 = (0.0, 0.0, 0.0)
    moment_n_m: Vec3 = (0.0, 0.0, 0.0)
    combine: tuple[str, ...] = Field((), description="sum these other load cases as well")


class LimitSpec(Strict):
    element: str
    axis: LocalAxis
    limit_mm: Positive
    load_cases: tuple[str, ...] | None = Field(None, description="default: every load case")


class LoadCasesSpec(Strict):
    body: str = "engine"
    static_ratio: Positive = Field(
        1.0, description="static / dynamic rate of mounts and bushings (e.g. 0.667); "
        "suspension springs and tyres keep 1 unless they declare their own")
    cases: dict[str, LoadCaseSpec]
    limits: tuple[LimitSpec, ...] = ()


# ----------------------------------------------------------------------------------- design


class VariableSpec(Strict):
    element: str
    axis: LocalAxis
    lower_n_per_mm: Positive
    upper_n_per_mm: Positive
    start_n_per_mm: Positive | None = None

    @model_validator(mode="after")
    def _ordered(self):
        if self.upper_n_per_mm < self.lower_n_per_mm:
            raise ValueError(
                f"upper_n_per_mm {self.upper_n_per_mm} is below lower_n_per_mm "
                f"{self.lower_n_per_mm}"
            )
        return self


class LinkSpec(Strict):
    """rate(a) = ratio × rate(b). `a`, `b` are '<element>.<axis>', or element names for
    'equal' (all three axes kept equal)."""

    kind: Literal["ratio", "equal"]
    a: str
    b: str
    ratio: Positive = 1.0


class PositionVarSpec(Strict):
    element: str
    lower_mm: Vec3
    upper_mm: Vec3


class AngleVarSpec(Strict):
    element: str
    lower_deg: Vec3
    upper_deg: Vec3


class WindowSpec(Strict):
    mode: str = Field(description="dominant DOF of the mode at the start, e.g. engine.rz")
    lo_hz: NonNegative = 0.0
    hi_hz: Positive = 1e6


class IsolationSpec(Strict):
    body: str = "engine"
    ratio: Annotated[Number, Field(gt=1)] = math.sqrt(2.0)


class ExclusionSpec(Strict):
    body: str = "engine"
    delta_hz: Positive


class DecouplingSpec(Strict):
    mode: str = Field(description="dominant DOF label, or a body name for all its modes")
    min_percent: Annotated[Number, Field(gt=0, le=100)]


class SeparationSpec(Strict):
    mode: str = Field(description="dominant DOF label of the tracked mode, e.g. engine.z")
    other: str = Field(description="a body name (all its modes) or a DOF label")
    delta_hz: Positive


class ComplianceSpec(Strict):
    """Static work fᵀu = fᵀK⁻¹f of a load case ≤ max (N·mm = mJ): convex in the rates."""

    load_case: str
    max_n_mm: Positive


class ConstraintsSpec(Strict):
    windows: tuple[WindowSpec, ...] = ()
    isolation: IsolationSpec | None = None
    exclusion: ExclusionSpec | None = None
    decoupling: tuple[DecouplingSpec, ...] = ()
    separation: tuple[SeparationSpec, ...] = ()
    deflection_limits: bool = Field(True, description="enforce load_cases.limits")
    compliance: tuple[ComplianceSpec, ...] = ()
    dsr_max_mm_s2: Positive | None = None


OBJECTIVE_TERMS = (
    "dsr_idle",
    "mount_force_peak",
    "mount_force_sum",
    "deflection_total",
    "deflection_max",
    "rate_deviation",
    "decoupling",
)


class SolverSpec(Strict):
    tol: Positive = Field(1e-7, description="IPOPT tol on the scaled NLP (1e-8, its own "
                          "default, failed in the line search at degenerate optima)")
    max_iter: Annotated[Integer, Field(ge=1)] = 500
    print_level: Annotated[Integer, Field(ge=0, le=12)] = 0
    relaxed_bounds: bool = Field(True, description="use the convex relaxation's bounds as box")
    convex_start: bool = Field(False, description="start from the convex max-margin design")
    verify_tol: Annotated[Positive, Field(le=0.01)] = Field(
        1e-4, description="relative tolerance of the verification (at most 1 %: a looser one "
        "would pass designs that violate their constraints)")
    eigen_form: Literal["auto", "square", "subset"] = Field(
        "auto", description="eigenpairs as variables: all (square ΦᵀKΦ = Λ, ΦᵀMΦ = I) or only "
        "the constrained ones (subset); auto: square up to 8 DOF or with modal damping")
    workers: Annotated[Integer, Field(ge=1)] | None = Field(
        None, description="processes solving the side cases in parallel; default one per core")


class DesignSpec(Strict):
    variables: tuple[VariableSpec, ...]
    links: tuple[LinkSpec, ...] = ()
    positions: tuple[PositionVarSpec, ...] = ()
    angles: tuple[AngleVarSpec, ...] = ()
    constraints: ConstraintsSpec = ConstraintsSpec()
    objective: dict[str, NonNegative] = Field(description="term → weight")
    solver: SolverSpec = SolverSpec()

    @field_validator("variables")
    @classmethod
    def _some_variables(cls, v):
        if not v:
            raise ValueError("expected at least one rate variable (element, axis, bounds)")
        return v

    @field_validator("objective")
    @classmethod
    def _known_terms(cls, v):
        bad = [k for k in v if k not in OBJECTIVE_TERMS]
        if bad:
            raise ValueError(f"unknown objective term {bad[0]!r}; expected {OBJECTIVE_TERMS}")
        if not v or not any(w > 0 for w in v.values()):
            raise ValueError("expected at least one objective term with a positive weight")
        return v


# ---------------------------------------------------------------------------------- problem

# a problem name (from `name:` or the file stem) is a folder under --out: no path in it
PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


class ProblemSpec(Strict):
    name: str | None = Field(None, description="results go to results/<name>/; default file "
                             "stem; letters, digits, '_', '-', '.', not starting with '.'")
    description: str = ""
    bodies: dict[str, BodySpec]
    elements: dict[str, ElementSpec]
    excitation: ExcitationSpec | None = None
    damping: DampingSpec = DampingSpec()
    dsr: PointSpec | None = Field(None, description="driver's seat rail point (on the chassis)")
    load_cases: LoadCasesSpec | None = None
    design: DesignSpec | None = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v):
        # the name is a folder under --out: a path in it would write elsewhere
        if v is not None and not PLAIN_NAME.fullmatch(v):
            raise ValueError("expected a plain name of letters, digits, '_', '-', '.' (not "
                             "starting with '.', no '/'): it becomes the results folder")
        return v

    @field_validator("bodies")
    @classmethod
    def _not_ground(cls, v):
        if "ground" in v:
            raise ValueError("body name 'ground' is reserved for the fixed base (`to: ground`)")
        return v
