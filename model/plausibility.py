"""Warnings for inputs that validate but look like a unit mix-up or a typo.

The schema cannot reject these: each value alone is possible (a 0.3 Hz mode, η = 1.2, 25 g). But
together with the rest of the file they are far outside what an engine-mount model holds, and
the usual cause is a unit slip (metres for mm, kN/mm for N/mm, percent for a fraction, radians
for degrees). Every command prints them on stderr; they never change a result.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from mountopt.model import units

MIN_POINT_SPREAD_MM = 20.0  # attachment points of one body closer than this: metres?
MIN_FREQUENCY_HZ = 0.5  # below any vehicle or engine mode (body bounce is about 1 Hz)
MAX_LOSS_FACTOR = 1.0  # elastomers: 0.05–0.3; above 1 is a percentage written as a number
MAX_LOAD_G = 8.0  # durability load cases reach 3–5 g; 9.81 is m/s² written as g
IDLE_RPM = (300.0, 3000.0)
CRANK_RADIUS_MM = (5.0, 200.0)
RADIAN_TOL = 5e-4  # |angle − kπ/4| below this: a radian value written as degrees
MAX_FIRST_MODE_HZ = 60.0  # mount-system rigid-body modes are 5–25 Hz; ×31.6 for N/m
MAX_MASS_KG = 20_000.0  # a heavy truck's frame; a 150 kg engine in grams is 150 000
MAX_RATIO = 10.0  # static/dynamic rates are 0.5–1, rate links and isolation bands √2–3
FAR_MM = 10 * MIN_POINT_SPREAD_MM  # attachments this far out: the file is in mm


def unit_warnings(problem) -> list[str]:
    """Every warning for the problem, each "file: key: value: what looks wrong"."""
    spec, where = problem.spec, str(problem.path)
    found = (_point_spread(spec) + _metre_points(spec) + _dsr_point(spec) + _loss_factors(spec)
             + _load_factors(spec) + _excitation(spec) + _radian_angles(spec) + _inertias(spec)
             + _masses(spec) + _ratios(spec) + _dynamic_tables(spec) + _catalogue(problem)
             + _lowest_frequency(problem))
    from mountopt.model.dynamic_rates import static_conflicts

    return [f"{where}: {key}: {value}: {why}" for key, value, why in found] + [
        f"{where}: {text}" for text in static_conflicts(problem)]


def _point_spread(spec) -> list[tuple]:
    out = []
    for body in spec.bodies:
        attached = [(name, el.point_mm) for name, el in spec.elements.items()
                    if body in (el.body, el.to)]
        if len(attached) < 3:  # a wheel's tyre and suspension may share its centre
            continue
        spread = max(math.dist(a[1], b[1]) for a, b in itertools.combinations(attached, 2))
        if spread < MIN_POINT_SPREAD_MM:
            name, point = attached[0]
            out.append((f"elements.{name}.point_mm", list(point),
                        f"the {len(attached)} attachment points of body '{body}' lie within "
                        f"{spread:.3g} mm of each other; point_mm is in mm (metres, e.g. 0.45 "
                        "for 450 mm, give near-0 Hz modes)"))
    return out


def _near_origin(point) -> bool:
    """Every coordinate within MIN_POINT_SPREAD_MM of the origin, and not the origin itself
    (a frame whose origin is the point is a choice, not a slip)."""
    return any(point) and max(abs(v) for v in point) < MIN_POINT_SPREAD_MM


def _metre_points(spec) -> list[tuple]:
    """One CG or attachment point written in metres among a body's points in mm: it lies
    within a few mm of the origin while the body's other points are far from it."""
    out = []
    for body_name, body in spec.bodies.items():
        points = [(f"elements.{n}.point_mm", el.point_mm) for n, el in spec.elements.items()
                  if body_name in (el.body, el.to)]
        points.append((f"bodies.{body_name}.cg_mm", body.cg_mm))
        for key, point in points:
            others = [math.dist(q, (0, 0, 0)) for k, q in points if k != key]
            if _near_origin(point) and others and min(others) > FAR_MM:
                out.append((key, list(point),
                            f"every coordinate within {MIN_POINT_SPREAD_MM:g} mm of the origin "
                            f"while the other points of body '{body_name}' are at least "
                            f"{min(others):.0f} mm from it: {key.rsplit('.', 1)[1]} is in mm, "
                            "not metres"))
    return out


def _masses(spec) -> list[tuple]:
    return [(f"bodies.{n}.mass_kg", b.mass_kg,
             f"above {MAX_MASS_KG:g} kg: mass_kg is in kg (grams?)")
            for n, b in spec.bodies.items() if b.mass_kg > MAX_MASS_KG]


def _ratios(spec) -> list[tuple]:
    """Ratios far from 1: a percentage (static_ratio: 70) or a misplaced factor."""
    found = [(f"elements.{n}.static_ratio", el.static_ratio, "static / dynamic rate")
             for n, el in spec.elements.items() if el.static_ratio is not None]
    if spec.load_cases is not None:
        found.append(("load_cases.static_ratio", spec.load_cases.static_ratio,
                      "static / dynamic rate"))
    design = spec.design
    if design is not None:
        found += [(f"design.links[{i}].ratio", link.ratio, "rate(a) / rate(b)")
                  for i, link in enumerate(design.links) if link.kind == "ratio"]
        iso = design.constraints.isolation
        if iso is not None:
            found.append(("design.constraints.isolation.ratio", iso.ratio,
                          "the band's frequency ratio"))
    return [(key, v, f"above {MAX_RATIO:g}: {what} is a ratio, not a percentage "
             "(0.67 for 67 %)") for key, v, what in found if v > MAX_RATIO]


def _dynamic_tables(spec) -> list[tuple]:
    """A dynamic table's scale or loss factor written as a percentage (scale 70 for 0.7, η 10
    for 0.1), and a hydromount's rubber loss factor likewise: the first such row per element."""
    found = []
    for n, el in spec.elements.items():
        dyn = el.dynamic
        if dyn is None:
            continue
        for i, (_, scale, eta) in enumerate(dyn.table or ()):
            if scale > MAX_RATIO or eta > MAX_LOSS_FACTOR:
                found.append((f"elements.{n}.dynamic.table[{i}]", [_, scale, eta],
                              f"scale above {MAX_RATIO:g} or loss factor above "
                              f"{MAX_LOSS_FACTOR:g}: both are fractions (0.7 and 0.1, not 70 "
                              "and 10)"))
                break
        hydro = dyn.hydromount
        if hydro is not None and hydro.rubber_loss_factor > MAX_LOSS_FACTOR:
            found.append((f"elements.{n}.dynamic.hydromount.rubber_loss_factor",
                          hydro.rubber_loss_factor,
                          f"above {MAX_LOSS_FACTOR:g}: η is a fraction (0.08 for 8 %)"))
    return found


def _catalogue(problem) -> list[tuple]:
    """A catalogue part's static ratio or loss factor written as a percentage."""
    cat = getattr(problem, "catalogue", None)
    if cat is None:
        return []
    return [(f"design.catalogue ({cat.source}) part {p.part_id}",
             {"static_ratio": p.static_ratio, "loss_factor": p.loss_factor},
             f"static ratio above {MAX_RATIO:g} or loss factor above {MAX_LOSS_FACTOR:g}: "
             "both are fractions (0.75 and 0.08, not 75 and 8)")
            for p in cat.parts if p.static_ratio > MAX_RATIO or p.loss_factor > MAX_LOSS_FACTOR]


def _dsr_point(spec) -> list[tuple]:
    """The seat-rail point within a few mm of the origin while its body's CG and attachments
    lie far from it: a point written in metres (0.85 for 850 mm)."""
    dsr = spec.dsr
    if dsr is None or dsr.body not in spec.bodies:
        return []
    reach = [math.dist(el.point_mm, (0, 0, 0)) for el in spec.elements.values()
             if dsr.body in (el.body, el.to)]
    reach.append(math.dist(spec.bodies[dsr.body].cg_mm, (0, 0, 0)))
    near = max(abs(v) for v in dsr.point_mm)
    if near < MIN_POINT_SPREAD_MM and max(reach) > 10 * MIN_POINT_SPREAD_MM:
        return [("dsr.point_mm", list(dsr.point_mm),
                 f"every coordinate within {MIN_POINT_SPREAD_MM:g} mm of the origin, while the "
                 f"attachments of '{dsr.body}' reach {max(reach):.0f} mm: point_mm is in mm, not "
                 "metres")]
    return []


def _loss_factors(spec) -> list[tuple]:
    values = [(f"elements.{n}.loss_factor", el.loss_factor) for n, el in spec.elements.items()]
    values.append(("damping.loss_factor", spec.damping.loss_factor))
    return [(key, v, f"above {MAX_LOSS_FACTOR:g}: η is a fraction (0.08 for 8 %)")
            for key, v in values if v is not None and v > MAX_LOSS_FACTOR]


def _load_factors(spec) -> list[tuple]:
    if spec.load_cases is None:
        return []
    return [(f"load_cases.cases.{n}.accel_g", list(c.accel_g),
             f"|a| = {np.linalg.norm(c.accel_g):.3g} g: accel_g is in g (1 = 9.81 m/s²)")
            for n, c in spec.load_cases.cases.items()
            if np.linalg.norm(c.accel_g) > MAX_LOAD_G]


def _excitation(spec) -> list[tuple]:
    ex, out = spec.excitation, []
    if ex is None:
        return out
    if not IDLE_RPM[0] <= ex.idle_rpm <= IDLE_RPM[1]:
        out.append(("excitation.idle_rpm", ex.idle_rpm,
                    f"outside {IDLE_RPM[0]:g}–{IDLE_RPM[1]:g} rpm, the range of engine idle "
                    f"speeds (it gives {units.rpm_to_hz(ex.idle_rpm, ex.order):.3g} Hz)"))
    if ex.engine is not None and not CRANK_RADIUS_MM[0] <= ex.engine.crank_radius_mm \
            <= CRANK_RADIUS_MM[1]:
        out.append(("excitation.engine.crank_radius_mm", ex.engine.crank_radius_mm,
                    "the crank radius (half the stroke) is in mm, typically 30–60"))
    return out


def _radian_angles(spec) -> list[tuple]:
    out = []
    for name, el in spec.elements.items():
        for i, a in enumerate(el.angles_deg):
            k = round(a / (math.pi / 4))
            if k and abs(a) <= 2 * math.pi + RADIAN_TOL and abs(a - k * math.pi / 4) < RADIAN_TOL:
                out.append((f"elements.{name}.angles_deg[{i}]", a,
                            f"looks like radians ({k}π/4 = {units.to_deg(k * math.pi / 4):g}°"
                            "); angles_deg is in degrees"))
    return out


def _inertias(spec) -> list[tuple]:
    from mountopt.model.problem import inertia_tensor

    out = []
    for name, body in spec.bodies.items():
        try:
            p = np.sort(np.linalg.eigvalsh(inertia_tensor(body)))
        except (ValueError, np.linalg.LinAlgError):
            continue
        if p[0] > 0 and p[2] > (p[0] + p[1]) * (1 + 1e-9):
            out.append((f"bodies.{name}.inertia_kg_m2", [round(float(v), 6) for v in p],
                        "principal moments break I₃ ≤ I₁ + I₂, impossible for a rigid body: "
                        "check the values (kg·m²) and inertia_convention"))
    return out


def _lowest_frequency(problem) -> list[tuple]:
    """A first mode far below any vehicle mode: rates in kN/mm, or lengths in metres."""
    import scipy.linalg
    from mountopt.model.system import stiffness_matrix

    if any(b.free for b in problem.spec.bodies.values()):
        return []
    system = problem.system
    try:
        lam = scipy.linalg.eigh(stiffness_matrix(system), system.mass_matrix(),
                                eigvals_only=True)
    except (np.linalg.LinAlgError, ValueError):
        return []
    if lam[0] <= 1e-10 * lam[-1]:
        return []  # a DOF held by no spring: that check names it
    f = math.sqrt(float(lam[0])) / (2 * math.pi)
    if f < MIN_FREQUENCY_HZ:
        return [("elements", f"first mode {f:.3g} Hz",
                 f"below {MIN_FREQUENCY_HZ:g} Hz: rates are in N/mm (not kN/mm), lengths in "
                 "mm, masses in kg")]
    if f > MAX_FIRST_MODE_HZ:
        return [("elements", f"first mode {f:.3g} Hz",
                 f"above {MAX_FIRST_MODE_HZ:g} Hz, where no mount system's rigid-body modes "
                 "are: rates are in N/mm (not N/m), masses in kg (not tonnes)")]
    return []
