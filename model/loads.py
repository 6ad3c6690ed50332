"""Static load cases: quasi-static loads on a body, solved exactly on the static stiffness.

A load case (`load_cases.cases.<name>`) puts on `load_cases.body` (default engine), at its CG:

- F = m·g·accel_g: the quasi-static inertia/gravity load of the body. accel_g is the load
  factor in g along the global axes, i.e. the direction the body is pushed: the weight is
  [0, 0, −1]; 0.8 g braking in a frame with x forward pushes the engine forward, [0.8, 0, −1]
  with its weight; cornering to the left pushes it to the right. Only that body is loaded: the
  mount deflections do not depend on loads on the bodies beyond the mounts.
- M = torque_n_m · gear_ratio · efficiency · â about the unit crank axis â of the body: the
  torque reaction on the powertrain (give the sign as the block feels it).
- force_n, moment_n_m: further forces and moments at the CG.
- combine: the loads of the listed cases are added (resolved recursively).

The static stiffness scales each element's rates by its `static_ratio` (static / dynamic rate),
else by `load_cases.static_ratio` (datasets use 1/1.3–1/1.5). u = K_s⁻¹F exactly (a linear
solve; no bounds). Element deflections are in the element's local axes, u = Aᵀ(d_body − d_to);
the force an element transmits to its `to` body is k_s·u.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.linalg
from mountopt.model import units
from mountopt.model.excitation import generalized_force
from mountopt.model.modal import RIGID_RTOL
from mountopt.model.system import LOCAL_AXES, System, assemble, element_deflection_map

RESIDUAL_RTOL = 1e-9  # ‖K u − F‖ / ‖F‖ above this: the solve is not trusted
# Validity of the linear, small-angle model: rotations past about 5° (sin θ ≈ θ within 0.13 %,
# but the mount geometry then moves), elastomer deflections past their linear range (rubber
# stiffens progressively and meets its snubbers).
LINEAR_ROTATION_DEG = 5.0
ELASTOMER_LINEAR_RANGE_MM = 15.0


def _spec(problem):
    lc = problem.spec.load_cases
    if lc is None:
        raise problem.error("load_cases", "(missing)",
                            "expected a `load_cases` section (body, static_ratio, cases, limits)")
    return lc


def load_wrenches(problem) -> dict[str, np.ndarray]:
    """(6,) SI force and moment at the load body's CG per case, combinations resolved (built
    once at load: `model.inputs`)."""
    _spec(problem)
    return dict(problem.inputs.load_cases.wrenches)


def load_vectors(problem) -> dict[str, np.ndarray]:
    """Generalised static force vector (n,) per load case (SI), combinations resolved."""
    body = _spec(problem).body
    return {name: generalized_force(problem.system, body, w[:3], w[3:])
            for name, w in load_wrenches(problem).items()}


RUBBER_KINDS = ("mount", "bushing")  # elastomers: static rate below dynamic rate


def static_ratios(problem) -> dict[str, float]:
    """Static / dynamic rate ratio per element: its own `static_ratio`, else the load cases'
    global ratio for elastomeric elements (mounts, bushings) and 1 for steel springs and tyres
    (suspension, tyre), whose static and dynamic rates are the same."""
    lc = problem.spec.load_cases
    default = lc.static_ratio if lc else 1.0
    return {name: (e.static_ratio if e.static_ratio is not None
                   else default if e.kind in RUBBER_KINDS else 1.0)
            for name, e in problem.spec.elements.items()}


def static_axis_ratios(problem) -> dict[str, np.ndarray]:
    """(3,) static / nominal rate ratio per element and local axis: as `static_ratios`, except
    that on the axes of a dynamic table the table's scale at 0 Hz replaces the file-wide
    default; an element's own `static_ratio` wins over its table
    (model.dynamic_rates.static_scale; `static_conflicts` warns when they differ)."""
    from mountopt.model.dynamic_rates import static_scale

    ratio = static_ratios(problem)
    out = {}
    for e in problem.system.elements:
        own = problem.spec.elements[e.name].static_ratio
        out[e.name] = (np.full(3, ratio[e.name]) if e.dynamic is None
                       else static_scale(e, own, ratio[e.name]))
    return out


def static_rates(problem, rates: Mapping | None = None) -> dict[str, np.ndarray]:
    """Static rates (N/m) per element: (rates or declared rates) × static ratio (per axis with
    a dynamic table: `static_axis_ratios`)."""
    rates = rates or {}
    if any(e.dynamic is not None for e in problem.system.elements):
        axis_ratio = static_axis_ratios(problem)
        return {e.name: np.asarray(rates.get(e.name, e.rates), dtype=float) * axis_ratio[e.name]
                for e in problem.system.elements}
    ratio = static_ratios(problem)
    return {e.name: np.asarray(rates.get(e.name, e.rates), dtype=float) * ratio[e.name]
            for e in problem.system.elements}


def static_stiffness(problem, rates: Mapping | None = None) -> np.ndarray:
    """K on the static rates (n × n, N/m): each element's rates × its static ratio."""
    return assemble(problem.system, static_rates(problem, rates))


def static_solve(problem, rates: Mapping | None = None) -> dict[str, np.ndarray]:
    """u (n,) per load case from K_s·u = F (exact linear solve); with snubbers, the
    non-linear equilibrium (model.snubbers)."""
    K = static_stiffness(problem, rates)
    M = problem.system.mass_matrix()
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    if lam.min() <= RIGID_RTOL * max(lam.max(), 1e-30):
        raise problem.error("load_cases", "(static stiffness)",
                            "expected every DOF held by a spring: the static stiffness is "
                            "singular (a free body or unrestrained DOF cannot carry a static "
                            "load)")
    F = load_vectors(problem)
    names = list(F)
    if not names:
        return {}
    U = np.linalg.solve(K, np.array([F[c] for c in names]).T).T
    for name, u in zip(names, U, strict=True):
        res = np.linalg.norm(K @ u - F[name])
        if res > RESIDUAL_RTOL * max(np.linalg.norm(F[name]), 1e-300):
            raise problem.error(f"load_cases.cases.{name}", "(solve)",
                                f"static solve residual {res:.3g} N: ill-conditioned stiffness")
    out = dict(zip(names, U, strict=True))
    return _with_snubbers(problem, K, F, out)


def _with_snubbers(problem, K, F, linear: dict) -> dict:
    """With snubbers (model.snubbers) each case's equilibrium is non-linear: Newton from the
    linear solution."""
    from mountopt.model.snubbers import SnubberError, snubbers, solve_with_snubbers

    items = snubbers(problem)
    if not items:
        return linear
    out = {}
    for name, u in linear.items():
        try:
            out[name] = solve_with_snubbers(K, F[name], items, u)[0]
        except SnubberError as exc:
            raise problem.error(f"load_cases.cases.{name}", "(snubbers)",
                                f"expected a static equilibrium with the snubbers: {exc}") \
                from None
    return out


def element_deflections(system: System, u) -> dict[str, np.ndarray]:
    """Local-axis deflection (u, v, w) in m of every element, u = Aᵀ(d_body − d_to)."""
    u = np.asarray(u)
    return {e.name: element_deflection_map(system, e) @ u for e in system.elements}


def evaluate_limits(problem, rates: Mapping | None = None,
                    displacements: Mapping[str, np.ndarray] | None = None) -> list[dict]:
    """One row per declared limit and load case it applies to.

    {load_case, element, axis, deflection_mm (signed), limit_mm, margin_mm = limit − |defl.|,
    satisfied (margin ≥ 0)}. `displacements` (from static_solve) avoids solving again.
    """
    lc = _spec(problem)
    u_cases = static_solve(problem, rates) if displacements is None else displacements
    rows = []
    for case, u in u_cases.items():
        defl = element_deflections(problem.system, u)
        for lim in lc.limits:
            if lim.load_cases is not None and case not in lim.load_cases:
                continue
            d = units.to_mm(float(defl[lim.element][LOCAL_AXES.index(lim.axis)]))
            margin = lim.limit_mm - abs(d)
            rows.append({"load_case": case, "element": lim.element, "axis": lim.axis,
                         "deflection_mm": d, "limit_mm": lim.limit_mm, "margin_mm": margin,
                         "satisfied": bool(margin >= 0.0)})
    return rows


def linear_ranges_mm(problem) -> dict[str, float]:
    """Linear range (mm) per element that has one: its own, else the elastomers' default."""
    out = {}
    for name, e in problem.spec.elements.items():
        if e.linear_range_mm is not None:
            out[name] = e.linear_range_mm
        elif e.kind in RUBBER_KINDS:
            out[name] = ELASTOMER_LINEAR_RANGE_MM
    return out


def linear_range_warnings(problem, case: str, u) -> list[str]:
    """Where load case `case` (displacement u, SI) leaves the linear, small-angle model: a body
    rotating past LINEAR_ROTATION_DEG, an element deflecting past its linear range."""
    system, key = problem.system, f"load_cases.cases.{case}"
    out = []
    for body, g in system.placement.items():
        angle = float(units.to_deg(np.linalg.norm(g[3:] @ u)))
        if angle > LINEAR_ROTATION_DEG:
            out.append(f"{key}: rotates {body} by {angle:.1f}° "
                       f"({units.to_mrad(units.rad(angle)):.0f} mrad): the small-angle, linear "
                       f"model holds to about {LINEAR_ROTATION_DEG:g}°; this case is indicative "
                       "only")
    ranges = linear_ranges_mm(problem)
    defl = element_deflections(system, u)
    beyond = []
    for name, limit in ranges.items():
        d = units.to_mm(np.abs(defl[name]))
        j = int(np.argmax(d))
        if d[j] > limit:
            beyond.append((float(d[j]), f"{name}.{LOCAL_AXES[j]} {d[j]:.1f} mm > {limit:g}"))
    if beyond:
        listed = ", ".join(text for _, text in sorted(beyond, key=lambda b: -b[0]))
        out.append(f"{key}: deflects {len(beyond)} element(s) beyond their linear range "
                   f"({listed}; linear_range_mm, default {ELASTOMER_LINEAR_RANGE_MM:g} mm for a "
                   "mount or bushing): the linear-rate model does not hold there; this case "
                   "is indicative only")
    return out


def load_case_report(problem, rates: Mapping | None = None) -> list[dict]:
    """Per load case: load, CG displacement (mm) and rotation (mrad) of the load body, each
    element at that body (its mounts) with local deflection (mm) and force (N), limit rows and
    the violated ones, and where the case leaves the linear model (linear_range_warnings)."""
    lc = _spec(problem)
    system = problem.system
    u_cases = static_solve(problem, rates)
    wrenches = load_wrenches(problem)
    limits = evaluate_limits(problem, rates, u_cases)
    k_static = static_rates(problem, rates)
    g = system.placement[lc.body]
    mounts = [e.name for e in system.elements if lc.body in (e.body_a, e.body_b)]
    out = []
    from mountopt.model.snubbers import snubber_forces, snubbers

    items = snubbers(problem)
    for case, u in u_cases.items():
        defl = element_deflections(system, u)
        snub = snubber_forces(items, u)  # a snubber's force adds to the linear k_s·u
        cg = g @ u
        rows = [r for r in limits if r["load_case"] == case]
        out.append({
            "name": case,
            "body": lc.body,
            "force_n": wrenches[case][:3].tolist(),
            "moment_n_m": wrenches[case][3:].tolist(),
            "cg_displacement_mm": units.to_mm(cg[:3]).tolist(),
            "cg_rotation_mrad": units.to_mrad(cg[3:]).tolist(),
            "mount_deflection_mm": {m: units.to_mm(defl[m]).tolist() for m in mounts},
            "mount_force_n": {m: (k_static[m] * defl[m] + snub.get(m, 0.0)).tolist()
                              for m in mounts},
            "limits": rows,
            "violations": [r for r in rows if not r["satisfied"]],
            "linear_range_warnings": linear_range_warnings(problem, case, u),
        })
    return out
