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

import difflib
import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    WithJsonSchema,
    field_validator,
    model_validator,
)

# Validator messages say what is expected, as a phrase ("a finite number, got nan"): whoever
# reports the error (model.problem for a file, solve for a command-line option) puts
# "expected " in front, as it does for pydantic's own "Input should be …".


SEXAGESIMAL = re.compile(r"[-+]?[0-9]+(?::[0-5]?[0-9])+(?:\.[0-9]*)?")  # 12:30
MAX_EXACT_INT = 10**300  # larger integers do not fit a float (max ≈ 1.8e308)


def _number(v):
    """A finite YAML number. pydantic would turn `true` into 1 and '91' into 91, and take
    .nan / .inf, none of which a problem file means as a rate or a length."""
    if isinstance(v, str) and SEXAGESIMAL.fullmatch(v):
        raise ValueError(f"a number, got text {v!r} (YAML 1.1 would read it in base 60; "
                         "problem files use YAML 1.2 numbers: write the value in decimal)")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"a number, got {type(v).__name__} {v!r}")
    if isinstance(v, int) and abs(v) > MAX_EXACT_INT:
        raise ValueError(f"a finite number, got an integer of about "
                         f"{int(v.bit_length() * math.log10(2)) + 1} digits")
    if not math.isfinite(v):
        raise ValueError(f"a finite number, got {v}")
    return v


def _integer(v):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"a whole number, got {type(v).__name__} {v!r}")
    return v


YAML_11_BOOLEANS = {"yes", "no", "on", "off", "y", "n"}


def _flag(v):
    """true or false. pydantic would read 'yes', 'on', 1 as true; YAML 1.2 reads yes/no/on/off
    as text, so a file written for a YAML 1.1 reader is told what to write."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in YAML_11_BOOLEANS:
        raise ValueError(f"true or false, got text {v!r} (YAML 1.1 would read it as a "
                         "boolean; problem files use YAML 1.2: write true or false)")
    raise ValueError(f"true or false, got {type(v).__name__} {v!r}")


def closest_name(word, names) -> str | None:
    """The name `word` was probably meant as: a near spelling (difflib), else the one name it
    begins (`lower` for lower_n_per_mm, `dsr` for dsr_idle: the unit or qualifier dropped)."""
    close = difflib.get_close_matches(str(word), list(names), n=1)
    starts = [n for n in names if n.startswith(f"{word}_")]
    return close[0] if close else (starts[0] if len(starts) == 1 else None)


def number(**limits):
    """A finite number within `limits` (gt, ge, lt, le). The limits sit on the float, inside
    the BeforeValidator, so the JSON schema states them as exclusiveMinimum, minimum, …; put
    outside it (Annotated[Number, Field(gt=0)]) pydantic emits a bare "gt" no tool knows."""
    return Annotated[float, Field(**limits), BeforeValidator(_number)]


def integer(**limits):
    """A whole number within `limits`, as `number`."""
    return Annotated[int, Field(**limits), BeforeValidator(_integer)]


Number = number()
Integer = integer()
Positive = number(gt=0)
NonNegative = number(ge=0)
Fraction = number(gt=0, le=1)
Percent = number(gt=0, le=100)
AboveOne = number(gt=1)
VerifyTol = number(gt=0, le=0.01)
Flag = Annotated[bool, BeforeValidator(_flag)]
Count = integer(ge=1)
MAX_SWEEP_POINTS = 100_000
SweepPoints = integer(ge=2, le=MAX_SWEEP_POINTS)
PrintLevel = integer(ge=0, le=12)
AxisName = Literal["x", "y", "z", "rx", "ry", "rz"]
LocalAxis = Literal["u", "v", "w"]
Vec3 = tuple[Number, Number, Number]
PositiveVec3 = tuple[Positive, Positive, Positive]
NonNegativeVec3 = tuple[NonNegative, NonNegative, NonNegative]
ALL_AXES: tuple[AxisName, ...] = ("x", "y", "z", "rx", "ry", "rz")

# shared descriptions (global axes: those of cg_mm and point_mm)
GEOMETRY_VARIABLE = ("moved by the gradient-based solvers; the convex relaxation, sweep and "
                     "differential evolution keep the declared geometry")
VEC_GLOBAL = "[x, y, z] in the global axes"
ANGLES = ("[φ, θ, ψ] (degrees): the local axes u, v, w are the columns of "
          "A = Rz(ψ)·Ry(θ)·Rx(φ), i.e. the global axes turned by φ about x, then by θ about "
          "the global y, then by ψ about the global z; [0, 0, 0] gives u, v, w = x, y, z")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---------------------------------------------------------------------------------- vehicle


class BodySpec(Strict):
    """A rigid body. `dofs` is the subset it moves in (a wheel: [z])."""

    mass_kg: Positive = Field(description="mass (kg)")
    cg_mm: Vec3 = Field(description=f"centre of gravity {VEC_GLOBAL} (mm)")
    inertia_kg_m2: tuple[Vec3, Vec3, Vec3] | Vec3 = Field(
        description="inertia about the CG in the global axes (kg·m²): the 3×3 tensor (entries "
        "as inertia_convention says), or its diagonal [Ixx, Iyy, Izz]")
    inertia_convention: Literal["tensor", "products"] = Field(
        "tensor", description="off-diagonal entries of inertia_kg_m2: 'tensor', the tensor's "
        "own (Ixy = −∫xy dm); 'products', CAD products of inertia (Pxy = +∫xy dm), which "
        "enter the tensor with a minus sign")
    dofs: tuple[AxisName, ...] = Field(
        ALL_AXES, description="the DOFs the body moves in: translations x, y, z of the CG and "
        "small rotations rx, ry, rz about the global axes (a wheel: [z])")
    free: Flag = Field(False, description="allow rigid-body (0 Hz) modes of this body")
    crank_axis: Vec3 | None = Field(
        None, description=f"crankshaft direction {VEC_GLOBAL} (engine only; the crank turns "
        "right-handedly about it): for the torque-roll axis, torque load cases and "
        "excitation.engine")

    @field_validator("dofs")
    @classmethod
    def _unique_dofs(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("a non-empty list of distinct axes from x, y, z, rx, ry, rz")
        return tuple(a for a in ALL_AXES if a in v)

    @field_validator("crank_axis")
    @classmethod
    def _nonzero_axis(cls, v):
        if v is not None and math.hypot(*v) == 0:
            raise ValueError("a non-zero direction vector")
        return v


MAX_TABLE_ROWS = 1000  # a supplier's data sheet has tens of rows


class FractionalSpec(Strict):
    """Fractional Zener rubber model (model.mount_models): K*(f)/k = (s₀ + s∞(iΩ)^α) /
    (1 + (iΩ)^α), Ω = f / f_relax_hz."""

    static_scale: Positive = Field(description="s₀: K/k as f → 0 (the static rate's scale)")
    high_scale: Positive = Field(description="s∞: K/k as f → ∞, greater than static_scale")
    f_relax_hz: Positive = Field(description="relaxation frequency f_r (Hz)")
    alpha: Fraction = Field(description="fractional order α, 0 < α ≤ 1 (1: standard linear "
                            "solid)")

    @model_validator(mode="after")
    def _stiffening(self):
        if not self.high_scale > self.static_scale:
            raise ValueError(f"high_scale > static_scale, got {self.high_scale:g} and "
                             f"{self.static_scale:g}")
        return self


class HydromountSpec(Strict):
    """Hydromount with an inertia track (model.mount_models): K*(f)/k = s_r(1 + iη_r) +
    s_f[1 − β / (1 − Ω² + 2iζΩ)], Ω = f / track_hz; with a decoupler path in parallel
    (decoupler_hz, decoupler_damping_ratio) the track term is β·y/(1 + y), y = 1/z_t + 1/z_d."""

    rubber_scale: Positive = Field(description="s_r: the main rubber spring's rate / k")
    rubber_loss_factor: NonNegative = Field(0.0, description="η_r of the main rubber spring")
    fluid_scale: Positive = Field(description="s_f: A_p²/C₁ / k, the fluid's rate through "
                                  "the upper chamber with the track blocked")
    compliance_ratio: number(gt=0, lt=1) = Field(
        description="β = C₂/(C₁ + C₂) of the chamber compliances, 0 < β < 1")
    track_hz: Positive = Field(description="inertia-track resonance f_t (Hz)")
    track_damping_ratio: Positive = Field(description="ζ of the track's fluid resistance")
    decoupler_hz: Positive | None = Field(
        None, description="a decoupler: the resonance f_d (Hz) of its fluid path in parallel with "
        "the track (linear, the plate inside its cage: small amplitudes); with "
        "decoupler_damping_ratio")
    decoupler_damping_ratio: Positive | None = Field(
        None, description="ζ_d of the decoupler path's resistance (with decoupler_hz)")

    @model_validator(mode="after")
    def _decoupler_whole(self):
        if (self.decoupler_hz is None) != (self.decoupler_damping_ratio is None):
            raise ValueError("decoupler_hz and decoupler_damping_ratio come together (a "
                             "decoupler needs both; give neither for the track alone)")
        return self


class SnubberSpec(Strict):
    """A snubber on one local axis: free travel [lo, hi] (mm, lo < 0 < hi), then the
    snubber's rate added to the element's static rate (model.snubbers)."""

    travel_mm: tuple[Number, Number] = Field(
        description="[lo, hi] free travel (mm) of the local deflection, lo < 0 < hi")
    rate_n_per_mm: Positive = Field(description="the snubber's rate once it touches (N/mm), "
                                    "added to the element's static rate")

    @field_validator("travel_mm")
    @classmethod
    def _around_zero(cls, v):
        if not v[0] < 0 < v[1]:
            raise ValueError(f"[lo, hi] with lo < 0 < hi (mm), got [{v[0]:g}, {v[1]:g}]")
        return v


class SnubbersSpec(Strict):
    u: SnubberSpec | None = Field(None, description="the snubber on local u")
    v: SnubberSpec | None = Field(None, description="the snubber on local v")
    w: SnubberSpec | None = Field(None, description="the snubber on local w")


class DynamicSpec(Strict):
    """Frequency-dependent rates of an element (model.dynamic_rates), one of `table`,
    `fractional`, `hydromount`: on `axes`, K*(f) = rates_n_per_mm × its factor; a table gives
    scale(f) × (1 + i·η(f)), linear in f between rows and constant beyond the ends. The law's
    loss replaces the element's loss_factor on those axes."""

    table: tuple[tuple[NonNegative, Positive, NonNegative], ...] | None = Field(
        None, description="rows [f_hz, scale, loss_factor], f_hz ≥ 0 strictly ascending, "
        "scale > 0 (on rates_n_per_mm), loss factor η ≥ 0 (a fraction)")
    fractional: FractionalSpec | None = Field(
        None, description="a fractional Zener rubber model in place of a table")
    hydromount: HydromountSpec | None = Field(
        None, description="an inertia-track hydromount model in place of a table")
    axes: tuple[LocalAxis, ...] = Field(
        ("u", "v", "w"), description="the local axes the table applies to (default all three)")

    @model_validator(mode="after")
    def _one_law(self):
        given = [k for k in ("table", "fractional", "hydromount") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("exactly one of table, fractional, hydromount"
                             + (f", got {', '.join(given)}" if given else ""))
        return self

    @field_validator("table")
    @classmethod
    def _sorted_rows(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("at least one row [f_hz, scale, loss_factor]")
        if len(v) > MAX_TABLE_ROWS:
            raise ValueError(f"at most {MAX_TABLE_ROWS} rows, got {len(v)}")
        for j in range(1, len(v)):
            if not v[j][0] > v[j - 1][0]:
                raise ValueError(f"rows sorted by strictly ascending f_hz; row {j} has f_hz "
                                 f"{v[j][0]:g} after {v[j - 1][0]:g} in row {j - 1}")
        return v

    @field_validator("axes")
    @classmethod
    def _distinct_axes(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("a non-empty list of distinct local axes from u, v, w")
        return tuple(a for a in ("u", "v", "w") if a in v)


class ElementSpec(Strict):
    """A three-rate elastic element between `body` and `to` (another body or ground)."""

    kind: Literal["mount", "suspension", "tyre", "bushing"] = Field(
        "mount", description="mount or bushing (elastomer: its static rate is the dynamic "
        "rate × static_ratio), suspension or tyre (static rate = dynamic rate by default)")
    body: str = Field(description="the body it is attached to (a name under bodies)")
    to: str = Field("ground", description="the other end: another body, or ground (the "
                    "fixed base)")
    point_mm: Vec3 = Field(description=f"attachment point {VEC_GLOBAL} (mm)")
    rates_n_per_mm: PositiveVec3 = Field(description="dynamic rates along local u, v, w (N/mm)")
    angles_deg: Vec3 = Field((0.0, 0.0, 0.0), description=f"orientation {ANGLES}")
    damping_n_s_per_mm: NonNegativeVec3 = Field(
        (0.0, 0.0, 0.0), description="viscous damping along local u, v, w (N·s/mm)")
    loss_factor: NonNegative | None = Field(
        None, description="hysteretic loss factor η, a fraction (0.08 for 8 %); default "
        "damping.loss_factor")
    static_ratio: Positive | None = Field(
        None, description="static / dynamic rate for the load cases; default "
        "load_cases.static_ratio for a mount or bushing, 1 otherwise")
    dynamic: DynamicSpec | None = Field(
        None, description="frequency-dependent rates {table: [[f_hz, scale, loss_factor], "
        "...], axes: [u, v, w]}: K*(f) = rates × scale(f) × (1 + iη(f)) on those axes "
        "(responses at each excitation frequency, self-consistent modes); or a closed-form "
        "fractional or hydromount model in place of the table; the load cases use the law "
        "at 0 Hz unless static_ratio is given")
    snubbers: SnubbersSpec | None = Field(
        None, description="piecewise-linear static force-deflection per local axis {u, v, w: "
        "{travel_mm: [lo, hi], rate_n_per_mm}}: the load cases are solved non-linearly "
        "(Newton on the static equilibrium); the harmonic response stays linear (small "
        "amplitudes about the unloaded state)")
    linear_range_mm: Positive | None = Field(
        None, description="deflection (mm, on any local axis) up to which the rates are "
        "linear: a load case deflecting the element further is warned about; default 15 mm "
        "for a mount or bushing, unchecked for suspension and tyres")


# ------------------------------------------------------------------------------- excitation


class EngineSpec(Strict):
    """Inline engine data; the unbalanced orders are derived from it (see model.excitation)."""

    cylinders: Literal[3, 4] = Field(description="number of cylinders of the inline "
                                     "four-stroke engine")
    reciprocating_mass_kg: Positive = Field(
        description="reciprocating mass per cylinder: piston, rings, pin and the conrod's "
        "small-end share (kg)")
    crank_radius_mm: Positive = Field(description="crank radius, half the stroke (mm)")
    conrod_length_mm: Positive = Field(description="conrod length, centre to centre (mm)")
    cylinder_spacing_mm: Positive = Field(
        description="bore pitch: distance between neighbouring cylinders along the crank "
        "axis, the bank centred on the CG (mm)")
    mean_torque_n_m: Number = Field(
        0.0, description="mean torque at idle (N·m): static, so not part of the harmonic "
        "excitation (a torque reaction is a load case)")
    torque_fluctuation_n_m: NonNegative = Field(
        0.0, description="amplitude of the gas-torque fluctuation at the firing order (1.5 "
        "for 3 cylinders, 2 for 4), the same at every rpm (N·m)")
    cylinder_axis: Vec3 = Field((0.0, 0.0, 1.0), description=f"bore direction {VEC_GLOBAL}, "
                                "not parallel to the crank axis (default up)")


class HarmonicSpec(Strict):
    """An explicit harmonic force and moment at the excited body's CG, at `order` × rpm/60."""

    order: Positive = Field(description="engine order: the frequency is order × rpm / 60 Hz")
    force_n: Vec3 = Field((0.0, 0.0, 0.0), description=f"force amplitude {VEC_GLOBAL} at the "
                          "excited body's CG, the same at every rpm (N)")
    moment_n_m: Vec3 = Field((0.0, 0.0, 0.0), description=f"moment amplitude {VEC_GLOBAL} "
                             "about the CG, the same at every rpm (N·m)")
    phase_deg: Number = Field(
        0.0, description="phase (degrees): the harmonic is Re(X·e^{i(order·θ + phase)}), θ "
        "the crank angle, 0 at top dead centre of cylinder 1")


class ConditionSpec(Strict):
    """An operating condition: a speed band the engine runs in (neutral idle, drive idle, AC
    on, ...) and, optionally, its own force set. The `dsr_band` objective is the worst DSR
    over every condition's band."""

    name: str = Field(description="the condition's name (reports say which condition is "
                      "the worst)")
    rpm: tuple[Positive, Positive] = Field(
        description="[low, high] speed band of the condition (rpm); [r, r] for one speed")
    engine: EngineSpec | None = Field(
        None, description="the condition's own engine data (with `harmonics`, the "
        "condition's whole force set: the file's engine and harmonics then do not apply)")
    harmonics: tuple[HarmonicSpec, ...] = Field(
        (), description="the condition's own explicit harmonics (as `engine`: given, they "
        "replace the file's force set)")

    @field_validator("rpm")
    @classmethod
    def _band_ordered(cls, v):
        if v[1] < v[0]:
            raise ValueError("[low, high] with low ≤ high")
        return v

    @property
    def own_forces(self) -> bool:
        return self.engine is not None or bool(self.harmonics)


class DsrBandSpec(Strict):
    """`design.objective.dsr_band` as a mapping: its weight and, without
    excitation.conditions, the speed band it is the worst over."""

    weight: NonNegative = Field(description="weight of the term")
    rpm: tuple[Positive, Positive] | None = Field(
        None, description="[low, high] speed band (rpm) the DSR is the worst over (default: "
        "the conditions' bands, else idle_rpm ± tolerances.idle_rpm_band)")

    @field_validator("rpm")
    @classmethod
    def _band_ordered(cls, v):
        if v is not None and v[1] < v[0]:
            raise ValueError("[low, high] with low ≤ high")
        return v


def _weight_or_band(v) -> str:
    return "band[mapping]" if isinstance(v, (dict, DsrBandSpec)) else "weight[number]"


# an objective term's value: its weight, or (dsr_band) {weight, rpm}. The input's shape picks
# the branch, so an error speaks of that branch alone; the tags hold "[" so that the error
# paths drop them as they drop pydantic's own union tags (model.problem._pydantic_errors)
ObjectiveWeight = Annotated[
    Annotated[NonNegative, Tag("weight[number]")] | Annotated[DsrBandSpec, Tag("band[mapping]")],
    Discriminator(_weight_or_band)]


class ExcitationSpec(Strict):
    body: str = Field("engine", description="the excited body: the harmonics act at its CG, "
                      "and the design constraints are on its modes")
    idle_rpm: Positive = Field(description="idle speed (rpm)")
    order: Positive = Field(
        1.0, description="engine order whose frequency at idle, order × idle_rpm / 60 Hz, "
        "isolation and exclusion keep clear")
    engine: EngineSpec | None = Field(None, description="inline engine data: the unbalanced "
                                      "orders are derived from it")
    harmonics: tuple[HarmonicSpec, ...] = Field(
        (), description="explicit harmonic forces and moments (added to the engine's)")
    sweep_rpm: tuple[Positive, Positive] = Field(
        (600.0, 6000.0), description="[low, high] speed range of the response sweep (rpm)")
    sweep_points: SweepPoints = Field(
        541, description="number of evenly spaced speeds in the sweep")
    conditions: tuple[ConditionSpec, ...] = Field(
        (), description="operating conditions (neutral idle 800–900 rpm, drive idle with its "
        "own forces, AC on, ...): the `dsr_band` objective is the worst DSR over all their "
        "bands, and `respond` reports each condition's worst")

    @field_validator("conditions")
    @classmethod
    def _unique_conditions(cls, v):
        names = [c.name for c in v]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise ValueError(f"condition names must be unique; {dup!r} appears twice")
        return v

    @field_validator("sweep_rpm")
    @classmethod
    def _sweep_increasing(cls, v):
        if v[1] <= v[0]:
            raise ValueError("[low, high] with low < high")
        return v


class DampingSpec(Strict):
    modal_ratio: NonNegative | None = Field(None, description="damping ratio ζ of every mode, "
                                            "a fraction of critical")
    loss_factor: NonNegative | None = Field(
        None, description="hysteretic loss factor η (a fraction) of every element without "
        "its own")
    method: Literal["auto", "modal", "direct"] = Field(
        "auto", description="harmonic response: direct (exact complex solve), modal (mode "
        "superposition, exact for proportional damping; otherwise the direct solve is also "
        "reported as the reference), auto (modal when only modal_ratio is declared, else "
        "direct)")


class PointSpec(Strict):
    body: str = Field(description="the body the point is on")
    point_mm: Vec3 = Field(description=f"the point {VEC_GLOBAL} (mm)")
    direction: Literal["x", "y", "z"] = Field(
        "z", description="the global axis of the acceleration reported")


# ------------------------------------------------------------------------------- load cases


class LoadCaseSpec(Strict):
    accel_g: Vec3 = Field((0.0, 0.0, 0.0), description="load factor in g, F = m·g·accel_g: "
                          "[0, 0, -1] is the weight; braking (x forward) pushes the body +x")
    torque_n_m: Number = Field(
        0.0, description="engine torque (N·m): a moment torque_n_m × gear_ratio × efficiency "
        "about the unit crank axis, signed as the block feels the reaction")
    gear_ratio: Positive = Field(1.0, description="factor on torque_n_m (a gear ratio)")
    efficiency: Fraction = Field(1.0, description="factor on torque_n_m (driveline "
                                 "efficiency, at most 1)")
    force_n: Vec3 = Field((0.0, 0.0, 0.0), description=f"further force {VEC_GLOBAL} at the "
                          "CG (N)")
    moment_n_m: Vec3 = Field((0.0, 0.0, 0.0), description=f"further moment {VEC_GLOBAL} "
                             "about the CG (N·m)")
    combine: tuple[str, ...] = Field((), description="other load cases whose loads are added "
                                     "to this one's")


class LimitSpec(Strict):
    element: str = Field(description="the element whose static deflection is limited")
    axis: LocalAxis = Field(description="its local axis")
    limit_mm: Positive = Field(description="largest |static deflection| along that axis (mm)")
    load_cases: tuple[str, ...] | None = Field(None, description="the load cases it applies "
                                               "to; default: every load case")


class LoadCasesSpec(Strict):
    body: str = Field("engine", description="the loaded body: every case's loads act at its CG")
    static_ratio: Positive = Field(
        1.0, description="static / dynamic rate of mounts and bushings (e.g. 0.667); "
        "suspension springs and tyres keep 1 unless they declare their own")
    cases: dict[str, LoadCaseSpec] = Field(description="load case name → its loads")
    limits: tuple[LimitSpec, ...] = Field((), description="static deflection limits")


# ----------------------------------------------------------------------------------- design


class VariableSpec(Strict):
    element: str = Field(description="the element whose rate is a variable")
    axis: LocalAxis = Field(description="its local axis")
    lower_n_per_mm: Positive = Field(description="lowest rate allowed (N/mm)")
    upper_n_per_mm: Positive = Field(description="highest rate allowed (N/mm)")
    start_n_per_mm: Positive | None = Field(
        None, description="starting rate (N/mm); default the element's declared rate")

    @model_validator(mode="after")
    def _ordered(self):
        if self.upper_n_per_mm < self.lower_n_per_mm:
            raise ValueError(
                f"upper_n_per_mm ≥ lower_n_per_mm, got {self.upper_n_per_mm:g} < "
                f"{self.lower_n_per_mm:g}"
            )
        return self


class LinkSpec(Strict):
    """rate(a) = ratio × rate(b). `a`, `b` are '<element>.<axis>', or element names for
    'equal' (all three axes kept equal)."""

    kind: Literal["ratio", "equal"] = Field(
        description="ratio: rate(a) = ratio × rate(b); equal: the three rates of element a "
        "equal those of element b")
    a: str = Field(description="the rate the link sets: '<element>.<axis>' (ratio) or an "
                   "element name (equal); not a variable itself")
    b: str = Field(description="the rate it follows, written as a")
    ratio: Positive = Field(1.0, description="rate(a) / rate(b) of a ratio link")

    def pairs(self) -> list[tuple[str, str, float]]:
        """(target rate, source rate, ratio) per tied rate, each '<element>.<axis>'."""
        if self.kind == "equal":
            return [(f"{self.a}.{ax}", f"{self.b}.{ax}", 1.0) for ax in ("u", "v", "w")]
        return [(self.a, self.b, self.ratio)]


class PositionVarSpec(Strict):
    element: str = Field(description="the element whose attachment point is a variable "
                         f"({GEOMETRY_VARIABLE})")
    lower_mm: Vec3 = Field(description=f"lower corner {VEC_GLOBAL} of the box the point may "
                           "move in (mm); the box contains point_mm")
    upper_mm: Vec3 = Field(description=f"upper corner {VEC_GLOBAL} of that box (mm)")


class AngleVarSpec(Strict):
    element: str = Field(description=f"the element whose angles_deg are variables "
                         f"({GEOMETRY_VARIABLE})")
    lower_deg: Vec3 = Field(description="lower bounds of angles_deg [φ, θ, ψ] (degrees); "
                            "they contain the element's angles_deg")
    upper_deg: Vec3 = Field(description="upper bounds of angles_deg [φ, θ, ψ] (degrees)")


class WindowSpec(Strict):
    mode: str = Field(description="dominant DOF of the mode at the start, e.g. engine.rz")
    lo_hz: NonNegative = Field(0.0, description="lowest frequency allowed (Hz)")
    hi_hz: Positive = Field(1e6, description="highest frequency allowed (Hz)")


class IsolationSpec(Strict):
    body: str = Field("engine", description="the excited body (excitation.body)")
    ratio: AboveOne = Field(
        math.sqrt(2.0), description="r > 1: no mode of the body in (f/r, f·r), f the "
        "excitation frequency at idle (order × idle_rpm / 60 Hz)")
    margin_hz: NonNegative = Field(
        0.0, description="Δ ≥ 0 (Hz): the band is widened to (f/r − Δ, f·r + Δ) for the solver "
        "and for the verification alike, so a design meeting it keeps Δ from the edges of "
        "(f/r, f·r)")


class ExclusionSpec(Strict):
    body: str = Field("engine", description="the excited body (excitation.body)")
    delta_hz: Positive = Field(description="Δ: no mode of the body in (f − Δ, f + Δ) Hz, f the "
                               "excitation frequency at idle")


class DecouplingSpec(Strict):
    mode: str = Field(description="dominant DOF label, or a body name for all its modes")
    min_percent: Percent = Field(description="least kinetic energy fraction (KEF, %) of the "
                                 "mode in its own DOF")


class SeparationSpec(Strict):
    mode: str = Field(description="dominant DOF label of the tracked mode, e.g. engine.z")
    other: str = Field(description="a body name (all its modes) or a DOF label")
    delta_hz: Positive = Field(description="least frequency gap between the mode and every "
                               "mode of `other` (Hz)")


class ComplianceSpec(Strict):
    """Static work fᵀu = fᵀK⁻¹f of a load case ≤ max (N·mm = mJ): convex in the rates."""

    load_case: str = Field(description="the load case (a name under load_cases.cases)")
    max_n_mm: Positive = Field(description="largest static work fᵀu of that case (N·mm = mJ)")


RatioLimit = number(ge=1)


class RateRatioSpec(Strict):
    """Buildable elastomer parts: the largest over the smallest of an element's three rates."""

    max: RatioLimit | None = Field(
        None, description="largest ratio max/min of the three rates of every mount or bushing "
        "with design variables on two or more local axes (typical rubber parts: 5, at most 10 "
        "with voids or plates). Every pair of the element's rates with at least one design "
        "rate is limited both ways (rate_i ≤ max × rate_j); a rate that is no variable counts "
        "at its declared (or linked) value. Omitted: only the elements listed under elements")
    elements: dict[str, RatioLimit] = Field(
        {}, description="element name → its own limit (overrides max; applies to a listed "
        "element of any kind with at least one design rate)")

    @model_validator(mode="after")
    def _some_limit(self):
        if self.max is None and not self.elements:
            raise ValueError("a limit: `max` (every mount) or `elements` (element → limit)")
        return self


def _linear_range(v):
    """`true` for the defaults, `false` for none."""
    if v is True:
        return {}
    if v is False:
        return None
    return v


class LinearRangeSpec(Strict):
    """Load cases inside the linear, small-angle model (the limits `respond` warns about)."""

    load_cases: tuple[str, ...] | None = Field(
        None, description="the load cases held inside the linear model; default every load "
        "case")
    rotation_deg: Positive = Field(
        5.0, description="largest rotation of every body (the norm of its rotation vector, "
        "degrees) in those cases: the small-angle model holds to about 5°")
    deflections: bool = Field(
        True, description="also limit every element with a linear range (linear_range_mm, "
        "default 15 mm for a mount or bushing) to it on each local axis in those cases")


LinearRange = Annotated[
    LinearRangeSpec | None, BeforeValidator(_linear_range),
    WithJsonSchema({"anyOf": [{"type": "boolean"}, LinearRangeSpec.model_json_schema(),
                              {"type": "null"}]})]


class ConstraintsSpec(Strict):
    windows: tuple[WindowSpec, ...] = Field((), description="a frequency range per mode")
    isolation: IsolationSpec | None = Field(
        None, description="keep the excited body's modes out of a band around the idle "
        "excitation frequency, by a ratio")
    exclusion: ExclusionSpec | None = Field(
        None, description="keep them out of ±delta_hz around it")
    decoupling: tuple[DecouplingSpec, ...] = Field((), description="least KEF of modes")
    separation: tuple[SeparationSpec, ...] = Field(
        (), description="least frequency gap between a mode and the modes of a body or DOF")
    deflection_limits: Flag = Field(True, description="enforce load_cases.limits")
    compliance: tuple[ComplianceSpec, ...] = Field(
        (), description="largest static work per load case")
    dsr_max_mm_s2: Positive | None = Field(
        None, description="largest DSR acceleration at idle, root-sum-square over the orders "
        "(mm/s²); needs dsr: and excitation:")
    rate_ratio: RateRatioSpec | None = Field(
        None, description="buildable parts: limit the ratio of each mount's largest to its "
        "smallest rate, e.g. {max: 10} or {max: 10, elements: {engine_mount_RH: 6}}")
    linear_range: LinearRange = Field(
        None, description="a design whose load cases leave the linear, small-angle model is "
        "infeasible: `true` (every case, rotations ≤ 5°, elements within linear_range_mm) or "
        "{load_cases, rotation_deg, deflections}")


OBJECTIVE_TERMS = (
    "dsr_idle",
    "dsr_band",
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
    max_iter: Count = Field(500, description="IPOPT iteration limit per case")
    print_level: PrintLevel = Field(0, description="IPOPT log detail, 0 (none) to 12")
    relaxed_bounds: Flag = Field(True, description="use the convex relaxation's bounds as box")
    convex_start: Flag = Field(False, description="start from the convex max-margin design")
    verify_tol: VerifyTol = Field(
        1e-4, description="relative tolerance of the verification (at most 1 %: a looser one "
        "would pass designs that violate their constraints)")
    eigen_form: Literal["auto", "square", "subset"] = Field(
        "auto", description="eigenpairs as variables: all (square ΦᵀKΦ = Λ, ΦᵀMΦ = I) or only "
        "the constrained ones (subset); auto: square up to 8 DOF or with modal damping")
    workers: Count | None = Field(
        None, description="processes solving the side cases in parallel; default one per core")


class CatalogueSpec(Strict):
    """`design.catalogue`: every element of design.variables picks a part (model.catalogue)."""

    file: str | None = Field(None, description="CSV of the parts, relative to the problem "
                             "file: columns part_id, u_n_per_mm, v_n_per_mm, w_n_per_mm, "
                             "static_ratio, loss_factor, cost")
    parts: tuple[dict, ...] | None = Field(None, description="the parts inline (instead of "
                                           "`file`), maps with the CSV's columns as keys")
    budget: NonNegative | None = Field(None, description="the chosen parts' total cost at most")
    cost_weight: NonNegative = Field(0.0, description="objective += cost_weight × total cost")
    max_nodes: Count = Field(200_000, description="branch-and-bound node limit (a limit "
                             "reached reports the gap)")
    relaxation_depth: integer(ge=0) | None = Field(
        0, description="the convex relaxation (certified infeasibility, a certified "
        "rate_deviation bound) at the nodes with at most this many parts fixed (0: the root "
        "only; null: never); used where it is rigorous (one body on a rigid base)")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.file is None) == (self.parts is None):
            raise ValueError("exactly one of `file` (a CSV) or `parts` (inline)")
        return self


class DesignSpec(Strict):
    variables: tuple[VariableSpec, ...] = Field(description="the rates the optimiser tunes, "
                                                "each within its bounds")
    links: tuple[LinkSpec, ...] = Field((), description="rates tied to other rates")
    shared: tuple[tuple[str, ...], ...] = Field(
        (), description="groups of elements that are the same part: the same rates u, v, w in "
        "each element's own local axes (a mirrored installation is declared by its "
        "angles_deg); one design variable per group and axis (model.shared_parts)")
    variants_objective: Literal["worst", "weighted"] = Field(
        "worst", description="with `variants:`, the objective of the one design for all: "
        "worst (the largest of the variants' objectives, each normalised by its own baseline) "
        "or weighted (their sum with variant_weights)")
    variant_weights: dict[str, Positive] = Field(
        {}, description="variant name → weight (> 0) of the weighted variants objective; "
        "a variant left out weighs 1")
    positions: tuple[PositionVarSpec, ...] = Field(
        (), description=f"attachment points that may move within a box ({GEOMETRY_VARIABLE})")
    angles: tuple[AngleVarSpec, ...] = Field(
        (), description=f"element orientations that may turn within bounds "
        f"({GEOMETRY_VARIABLE})")
    constraints: ConstraintsSpec = Field(ConstraintsSpec(), description="what every design "
                                         "must meet")
    objective: dict[str, ObjectiveWeight] = Field(
        description="term → weight (≥ 0) of a weighted sum, each dimensional term divided by "
        "its baseline value: dsr_idle (DSR at idle), dsr_band (the worst DSR over a speed "
        "band: every excitation.conditions band, or {weight, rpm: [low, high]}, or idle_rpm ± "
        "tolerances.idle_rpm_band), mount_force_peak / mount_force_sum "
        "(dynamic mount forces at idle), deflection_total / deflection_max (static mount "
        "deflections), rate_deviation (from the baseline rates), decoupling (1 − KEF)",
        json_schema_extra={"propertyNames": {"enum": list(OBJECTIVE_TERMS)}})
    solver: SolverSpec = Field(SolverSpec(), description="solver options")
    robust: Flag = Field(False, description="enforce the constraints over the whole "
                         "`tolerances:` box of the rates, not only at the nominal rates "
                         "(needs a tolerances section)")
    catalogue: CatalogueSpec | None = Field(
        None, description="pick each element of design.variables from a parts catalogue "
        "(branch-and-bound; solve only)")

    @field_validator("variables")
    @classmethod
    def _some_variables(cls, v):
        if not v:
            raise ValueError("at least one rate variable (element, axis, bounds)")
        return v

    @field_validator("objective")
    @classmethod
    def _known_terms(cls, v):
        bad = [k for k in v if k not in OBJECTIVE_TERMS]
        if bad:
            close = closest_name(bad[0], OBJECTIVE_TERMS)
            hint = f" (did you mean {close!r}?)" if close else ""
            raise ValueError(f"objective terms from {', '.join(OBJECTIVE_TERMS)}; got unknown "
                             f"term {bad[0]!r}{hint}")
        if not v or not any(_weight(w) > 0 for w in v.values()):
            raise ValueError("at least one objective term with a positive weight")
        bands = [t for t, w in v.items() if isinstance(w, DsrBandSpec) and t != "dsr_band"]
        if bands:
            raise ValueError(f"term {bands[0]!r} takes a weight (a number); only dsr_band "
                             "takes {weight, rpm}")
        return v

    @property
    def weights(self) -> dict[str, float]:
        """term → weight (a dsr_band mapping's weight)."""
        return {t: _weight(w) for t, w in self.objective.items()}

    @property
    def dsr_band_rpm(self) -> tuple[float, float] | None:
        """The band `objective.dsr_band.rpm` names (None: not given)."""
        w = self.objective.get("dsr_band")
        return w.rpm if isinstance(w, DsrBandSpec) else None


def _weight(w) -> float:
    return float(w.weight if isinstance(w, DsrBandSpec) else w)


# ------------------------------------------------------------------------------- tolerances

TolerancePercent = number(ge=0, lt=100)  # 100 % would let a rate or a mass reach zero
ELASTOMER_KINDS = ("mount", "bushing")  # the kinds `tolerances.rates_percent` applies to


class AxisToleranceSpec(Strict):
    """Per-axis rate tolerances of one element; an axis left out keeps the element's default."""

    u: TolerancePercent | None = Field(None, description="± tolerance of the u rate (percent)")
    v: TolerancePercent | None = Field(None, description="± tolerance of the v rate (percent)")
    w: TolerancePercent | None = Field(None, description="± tolerance of the w rate (percent)")


def _axis_tolerances(v):
    """One number for an element's three rates, written out as {u, v, w}."""
    if isinstance(v, dict):
        return v
    try:
        value = _number(v)
    except ValueError as exc:
        raise ValueError(f"a tolerance in percent or a mapping {{u, v, w}} of them; "
                         f"{exc}") from None
    if not 0 <= value < 100:
        raise ValueError(f"a tolerance in percent, at least 0 and less than 100, got {value:g}")
    return {"u": value, "v": value, "w": value}


ElementTolerance = Annotated[
    AxisToleranceSpec, BeforeValidator(_axis_tolerances),
    WithJsonSchema({"anyOf": [{"type": "number", "minimum": 0, "exclusiveMaximum": 100},
                              AxisToleranceSpec.model_json_schema()]})]


class BodyToleranceSpec(Strict):
    mass_percent: TolerancePercent = Field(0.0, description="± tolerance of the mass (%)")
    inertia_percent: TolerancePercent = Field(
        0.0, description="± tolerance of the inertia tensor (%): the whole tensor about "
        "the CG is scaled by one factor, so it stays positive definite")


class TolerancesSpec(Strict):
    """Production scatter of the design: each toleranced quantity is uniform over nominal ×
    (1 ± tol), the usual reading of a drawing's "± 15 %"."""

    rates_percent: TolerancePercent = Field(
        0.0, description="± tolerance (%) of every rate of every mount and bushing "
        "(elastomer elements); suspension springs and tyres keep 0 unless listed under "
        "elements")
    elements: dict[str, ElementTolerance] = Field(
        {}, description="element name → its own ± rate tolerance (percent): one number for "
        "its three rates, or {u, v, w} (an axis left out keeps the default)")
    correlation: Literal["independent", "per_element"] = Field(
        "independent", description="independent: every rate scatters on its own; "
        "per_element: one factor per element shared by its three rates (one rubber batch), "
        "each rate moving by that factor times its own tolerance")
    bodies: dict[str, BodyToleranceSpec] = Field(
        {}, description="body name → ± mass and inertia tolerances (percent)")
    idle_rpm_band: NonNegative = Field(
        0.0, description="± idle speed band (rpm) around excitation.idle_rpm: DSR and mount "
        "forces count at their worst over the band")


# ------------------------------------------------------------------------------ calibration

LOCAL_AXIS_INDEX = {"u": 0, "v": 1, "w": 2}
POINT_COORDINATES = ("x", "y", "z")
BODY_QUANTITIES = ("mass", "cg_x", "cg_y", "cg_z", "inertia", "inertia_xx", "inertia_yy",
                   "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz")
# the bound keys of each kind of calibration parameter (the entry's unit)
BOUND_KEYS = {"rate": ("lower_n_per_mm", "upper_n_per_mm"),
              "point": ("lower_mm", "upper_mm"),
              "mass": ("lower_kg", "upper_kg"),
              "cg": ("lower_mm", "upper_mm"),
              "inertia": ("lower", "upper"),
              "inertia_entry": ("lower_kg_m2", "upper_kg_m2")}
ALL_BOUND_KEYS = tuple(dict.fromkeys(k for pair in BOUND_KEYS.values() for k in pair))


class PriorSpec(Strict):
    """A Gaussian prior on a calibration parameter, in the parameter's own unit."""

    mean: Number = Field(description="prior mean (the parameter's unit)")
    std: Positive = Field(description="prior standard deviation (the parameter's unit)")


class CalibrationParameterSpec(Strict):
    """One quantity `mountopt calibrate` may move, within its bounds. A rate:
    {element, axis, lower_n_per_mm, upper_n_per_mm}; an element point coordinate: {element,
    point, lower_mm, upper_mm}; a body quantity: {body, quantity, <bounds>} with mass
    (lower_kg, upper_kg), cg_x/cg_y/cg_z (lower_mm, upper_mm), inertia (a factor on the whole
    tensor about the CG, 1 = as written: lower, upper) or one tensor entry inertia_xx …
    inertia_yz as written in the file (lower_kg_m2, upper_kg_m2)."""

    element: str | None = Field(None, description="the element whose rate or point moves")
    axis: LocalAxis | None = Field(None, description="with element: the local axis of the "
                                   "rate (u, v, w)")
    point: Literal["x", "y", "z"] | None = Field(
        None, description="with element: the coordinate of point_mm that moves (global axes)")
    body: str | None = Field(None, description="the body whose quantity moves")
    quantity: Literal[BODY_QUANTITIES] | None = Field(  # type: ignore[valid-type]
        None, description="with body: mass, cg_x, cg_y, cg_z, inertia (a factor on the whole "
        "tensor) or an entry inertia_xx, inertia_yy, inertia_zz, inertia_xy, inertia_xz, "
        "inertia_yz")
    lower_n_per_mm: Positive | None = Field(None, description="rate: lowest value (N/mm)")
    upper_n_per_mm: Positive | None = Field(None, description="rate: highest value (N/mm)")
    lower_mm: Number | None = Field(None, description="point or CG coordinate: lowest (mm)")
    upper_mm: Number | None = Field(None, description="point or CG coordinate: highest (mm)")
    lower_kg: Positive | None = Field(None, description="mass: lowest value (kg)")
    upper_kg: Positive | None = Field(None, description="mass: highest value (kg)")
    lower: Positive | None = Field(None, description="inertia factor: lowest (1 = as written)")
    upper: Positive | None = Field(None, description="inertia factor: highest")
    lower_kg_m2: Number | None = Field(None, description="inertia entry: lowest (kg·m²)")
    upper_kg_m2: Number | None = Field(None, description="inertia entry: highest (kg·m²)")
    prior: PriorSpec | None = Field(None, description="Gaussian prior {mean, std} in the "
                                    "parameter's unit (a MAP fit); default none (least squares)")

    @property
    def kind(self) -> str:
        if self.element is not None:
            return "point" if self.point is not None else "rate"
        q = self.quantity or ""
        return {"mass": "mass", "inertia": "inertia"}.get(
            q, "cg" if q.startswith("cg_") else "inertia_entry")

    @property
    def name(self) -> str:
        """mount_1.w, mount_1.point_z, engine.mass, engine.cg_x, engine.inertia_xy."""
        if self.element is not None:
            return f"{self.element}.{self.axis or 'point_' + str(self.point)}"
        return f"{self.body}.{self.quantity}"

    @property
    def bounds(self) -> tuple[float, float]:
        lo, hi = BOUND_KEYS[self.kind]
        return getattr(self, lo), getattr(self, hi)

    @model_validator(mode="after")
    def _one_quantity(self):
        if (self.element is None) == (self.body is None):
            raise ValueError("either `element` (with axis or point) or `body` (with quantity)")
        if self.element is not None and (self.axis is None) == (self.point is None):
            raise ValueError("with `element`: either `axis` (a rate: u, v, w) or `point` (a "
                             "coordinate of point_mm: x, y, z)")
        if self.element is not None and self.quantity is not None:
            raise ValueError("`quantity` belongs to a `body` entry, not to an `element` one")
        if self.body is not None and (self.quantity is None or self.axis or self.point):
            raise ValueError("with `body`: `quantity` (" + ", ".join(BODY_QUANTITIES) + ") "
                             "and no axis or point")
        want = BOUND_KEYS[self.kind]
        other = [k for k in ALL_BOUND_KEYS if k not in want and getattr(self, k) is not None]
        if other or any(getattr(self, k) is None for k in want):
            raise ValueError(f"bounds {want[0]} and {want[1]} for {self.name} (a {self.kind} "
                             "parameter)" + (f", not {', '.join(other)}" if other else ""))
        lo, hi = self.bounds
        if not lo < hi:
            raise ValueError(f"{want[0]} < {want[1]}, got {lo:g} and {hi:g}")
        return self


class CalibrationSpec(Strict):
    parameters: tuple[CalibrationParameterSpec, ...] = Field(
        description="the quantities `mountopt calibrate` fits to the measurements, each within "
        "its bounds (shaped like design.variables)")

    @field_validator("parameters")
    @classmethod
    def _some_parameters(cls, v):
        if not v:
            raise ValueError("at least one parameter (element and axis, with bounds)")
        names = [p.name for p in v]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise ValueError(f"distinct parameters, got {dup} twice")
        return v


# ---------------------------------------------------------------------------------- problem

# a problem name (from `name:` or the file stem) is a folder under --out: no path in it
MAX_NAME_LENGTH = 100  # a folder name; file systems allow 255 bytes, with room for suffixes
PLAIN_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9_.-]{{0,{MAX_NAME_LENGTH - 1}}}")


class VariantSpec(Strict):
    """One entry of `variants:`; its other keys are overrides of the file's top-level keys,
    checked by model.variants (the merged variant is validated as a whole problem)."""

    name: str = Field(description="the variant's name (--variant NAME); letters, digits, "
                      "'_', '-', '.'")
    description: Any = Field(None, description="overrides `description`")
    bodies: Any = Field(None, description="overrides of `bodies`, deep-merged")
    elements: Any = Field(None, description="overrides of `elements`, deep-merged (not the "
                          "rates of an element the design sets)")
    excitation: Any = Field(None, description="overrides of `excitation`, deep-merged")
    damping: Any = Field(None, description="overrides of `damping`, deep-merged")
    dsr: Any = Field(None, description="overrides of `dsr`, deep-merged")
    load_cases: Any = Field(None, description="overrides of `load_cases`, deep-merged")
    design: Any = Field(None, description="overrides of `design` (constraints, objective, "
                        "solver; not what defines the design: variables, links, shared, "
                        "positions, angles, variants_objective, variant_weights)")
    tolerances: Any = Field(None, description="overrides of `tolerances`, deep-merged")
    calibration: Any = Field(None, description="overrides of `calibration`, deep-merged")


class ProblemSpec(Strict):
    name: str | None = Field(None, description="results go to results/<name>/; default file "
                             "stem; at most 100 letters, digits, '_', '-', '.', not starting "
                             "with '.'")
    description: str = Field("", description="free text about the problem")
    bodies: dict[str, BodySpec] = Field(description="rigid bodies by name ('ground' is "
                                        "reserved for the fixed base)")
    elements: dict[str, ElementSpec] = Field(description="elastic elements (mounts, "
                                             "suspension springs, tyres, bushings) by name")
    excitation: ExcitationSpec | None = Field(
        None, description="the idle excitation: needed by respond, isolation, exclusion and "
        "the DSR and mount-force terms")
    damping: DampingSpec = Field(DampingSpec(), description="damping of the harmonic response")
    dsr: PointSpec | None = Field(None, description="driver's seat rail point (on the chassis) "
                                  "whose acceleration the response reports")
    load_cases: LoadCasesSpec | None = Field(None, description="static load cases and "
                                             "deflection limits")
    design: DesignSpec | None = Field(None, description="the design problem: variables, "
                                      "constraints, objective (check, solve, compare, sweep, "
                                      "pareto)")
    tolerances: TolerancesSpec | None = Field(
        None, description="production tolerances of rates, masses and idle speed (robust)")
    calibration: CalibrationSpec | None = Field(
        None, description="the parameters `mountopt calibrate` fits to measured modes")
    variants: tuple[VariantSpec, ...] = Field(
        (), description="variants of the vehicle in one file (powertrains, trims): each entry "
        "is `name` plus overrides deep-merged onto the rest of the file (mappings merge key "
        "by key; lists and scalars replace), each variant validated as a whole problem "
        "(model.variants)")

    @field_validator("name")
    @classmethod
    def _plain_name(cls, v):
        # the name is a folder under --out: a path in it would write elsewhere
        if v is not None and not PLAIN_NAME.fullmatch(v):
            raise ValueError(f"a plain name of at most {MAX_NAME_LENGTH} letters, digits, '_', "
                             "'-', '.' (not starting with '.', no '/'): it becomes the results "
                             "folder")
        return v

    @field_validator("bodies")
    @classmethod
    def _not_ground(cls, v):
        if "ground" in v:
            raise ValueError("body names other than 'ground', which is reserved for the fixed "
                             "base (`to: ground`)")
        return v
