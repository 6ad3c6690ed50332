"""The declared design problem as typed SI objects, shared by every formulation.

Rates: every element axis rate is a constant, a design variable, or a fixed ratio of another
rate (links), so the rate vector is affine in the variables: r = r₀ + P·k (N/m). K is then
affine in k (K = B diag(r) Bᵀ) — the property the convex relaxation relies on. Positions and
angles, when declared, enter K nonlinearly (IPOPT only).

Mode identity: the modes of the excited body ('engine') are those whose kinetic energy is
mostly in that body; each is given one of the body's DOFs by a maximum-KEF assignment, so
"engine.rz" names one mode even when two modes share a dominant DOF (dataset A).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from mountopt.model import units
from mountopt.model.modal import DIRECTION_NAMES, Modes, solve_modes
from mountopt.model.problem import Problem, ProblemErrors
from mountopt.model.schema import closest_name
from mountopt.model.shared_parts import shared_rates
from mountopt.model.system import LOCAL_AXES, System, rate_basis

NAME_TO_AXIS = {v: k for k, v in DIRECTION_NAMES.items()} | {"bounce": "z"}
LINK_RTOL = 1e-6  # a rate within this of the one its links imply agrees with them


@dataclass(frozen=True)
class RateVariable:
    name: str  # "<element>.<axis>"
    element: str
    axis: int
    lower: float  # N/m
    upper: float
    start: float
    baseline: float

    @property
    def nominal(self) -> float:
        """Scale of the variable (methods.md: design x = k / k_nominal)."""
        return self.baseline


@dataclass(frozen=True)
class GeometryVariable:
    """A mount position (m) or angle (rad) vector, each component within a box."""

    name: str  # "<element>.position" or "<element>.angles"
    element: str
    kind: str  # "position" | "angles"
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray

    # Results list each component as "<name>[i]" in engineering units (mm, deg): the one
    # place that names and converts them.
    @property
    def unit(self) -> str:
        return "mm" if self.kind == "position" else "deg"

    def entry(self, i: int) -> str:
        return f"{self.name}[{i}]"

    def to_eng(self, values_si) -> list[float]:
        to_eng = units.to_mm if self.kind == "position" else units.to_deg
        return [float(to_eng(v)) for v in values_si]

    def from_entries(self, entries: dict[str, float]) -> np.ndarray:
        """The SI vector back from a result's "<name>[i]" entries."""
        to_si = units.mm if self.kind == "position" else units.rad
        return np.array([to_si(entries[self.entry(i)]) for i in range(len(self.start))])


@dataclass(frozen=True)
class DesignProblem:
    problem: Problem
    variables: tuple[RateVariable, ...]
    geometry: tuple[GeometryVariable, ...]
    base_rates: np.ndarray  # (3E,) N/m: rates with every variable at zero
    rate_map: np.ndarray  # (3E, nv): r = base_rates + rate_map @ k
    body: str  # the excited body whose modes are constrained

    @property
    def system(self) -> System:
        return self.problem.system

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    @property
    def f_exc(self) -> float | None:
        return self.problem.excitation_hz

    @property
    def spec(self):
        return self.problem.spec.design

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.variables])

    @property
    def start(self) -> np.ndarray:
        return np.array([v.start for v in self.variables])

    @property
    def baseline(self) -> np.ndarray:
        return np.array([v.baseline for v in self.variables])

    @cached_property
    def basis(self) -> np.ndarray:
        return rate_basis(self.system)[0]

    def rate_vector(self, k):
        """All element rates (3E,) for variables k (numpy or CasADi)."""
        return self.base_rates + self.rate_map @ k

    def rates(self, k) -> dict[str, np.ndarray]:
        r = np.asarray(self.rate_vector(np.asarray(k, dtype=float))).reshape(-1)
        return {e.name: r[3 * i: 3 * i + 3] for i, e in enumerate(self.system.elements)}

    def stiffness(self, k) -> np.ndarray:
        """K(k) = B diag(r(k)) Bᵀ (fixed geometry)."""
        r = np.asarray(self.rate_vector(np.asarray(k, dtype=float))).reshape(-1)
        return (self.basis * r) @ self.basis.T

    def system_at(self, k, geometry: dict[str, np.ndarray] | None = None) -> System:
        """The numpy System with the design's rates (and positions/angles) filled in."""
        rates = self.rates(k)
        geometry = geometry or {}
        elements = []
        for e in self.system.elements:
            e2 = replace(e, rates=tuple(float(x) for x in rates[e.name]))
            if f"{e.name}.position" in geometry:
                e2 = replace(e2, point=tuple(float(x) for x in geometry[f"{e.name}.position"]))
            if f"{e.name}.angles" in geometry:
                e2 = replace(e2, angles=tuple(float(x) for x in geometry[f"{e.name}.angles"]))
            elements.append(e2)
        return self.system.replace_elements(elements)

    def variables_n_per_mm(self, k) -> dict[str, float]:
        return {v.name: float(units.to_n_per_mm(x)) for v, x in zip(self.variables, k, strict=True)}

    def variables_eng(self, k, geometry: dict | None = None) -> dict[str, float]:
        """Rates (N/mm) and, when given, each geometry component (mm, deg) by result name."""
        out = self.variables_n_per_mm(k)
        for gv in self.geometry:
            if geometry and gv.name in geometry:
                values = gv.to_eng(geometry[gv.name])
                out.update({gv.entry(i): v for i, v in enumerate(values)})
        return out

    def variable_units(self) -> dict[str, str]:
        out = {v.name: "N/mm" for v in self.variables}
        out.update({gv.entry(i): gv.unit for gv in self.geometry for i in range(len(gv.start))})
        return out


def rate_box(dp: DesignProblem, lower=None, upper=None) -> tuple[np.ndarray, np.ndarray]:
    """The rate box (N/m) a solve works in: the declared one, narrowed by lower/upper."""
    lo = dp.lower if lower is None else np.maximum(dp.lower, lower)
    hi = dp.upper if upper is None else np.minimum(dp.upper, upper)
    return lo, hi


# ------------------------------------------------------------------------------ building


def _refuse_snubbers(problem: Problem) -> None:
    """The optimisers' load-case models (IPOPT's K_s u = F, the batched static kernels, the
    relaxation) are linear: a problem with snubber curves (load cases solved by Newton on
    the static equilibrium, model.snubbers) is refused rather than optimised or checked on
    the linear model. Dynamic (frequency-dependent) rates are optimised (docs/dynamic.md)."""
    from mountopt.model.snubbers import refuse_snubbers

    refuse_snubbers(problem, "the optimiser (solve, check, robust, sweep, pareto, compare; "
                             "solving its load cases through the snubbers' Newton "
                             "equilibria is not implemented)")


# commands whose every design is judged by self-consistent modes
def design_problem(problem: Problem, validate_only: bool = False) -> DesignProblem:
    """Validate the `design:` section against the model and build the affine rate map.
    validate_only: for the load-time check of the section (every command), which does not
    optimise, so dynamic tables are not refused there."""
    spec = problem.spec.design
    if spec is None:
        raise problem.error("design", "(missing)", "expected a `design:` section (variables, "
                            "constraints, objective), which this command needs")
    system = problem.system
    if not validate_only:
        _refuse_snubbers(problem)
    elements = {e.name: i for i, e in enumerate(system.elements)}
    n_rates = 3 * len(system.elements)
    own = np.array([r for e in system.elements for r in e.rates], dtype=float)

    shared_links, followers = shared_rates(problem.spec)
    variables, var_col = [], {}
    for j, v in enumerate(spec.variables):
        path = f"design.variables[{j}]"
        if f"{v.element}.{v.axis}" in followers:  # a shared part's: its leader's variable
            continue
        if v.element not in elements:
            raise problem.error(f"{path}.element", v.element,
                                f"expected an element name ({', '.join(elements)})")
        name = f"{v.element}.{v.axis}"
        if name in var_col:
            raise problem.error(f"{path}", name, "expected each element axis declared once")
        axis = LOCAL_AXES.index(v.axis)
        baseline = own[3 * elements[v.element] + axis]
        start = units.rate(v.start_n_per_mm) if v.start_n_per_mm is not None else baseline
        lo, hi = units.rate(v.lower_n_per_mm), units.rate(v.upper_n_per_mm)
        if not lo <= start <= hi:
            raise _start_outside_box(problem, v, j, axis)
        var_col[name] = len(variables)
        variables.append(RateVariable(name, v.element, axis, lo, hi, start, baseline))

    links = _expand_links(problem, elements, var_col) + shared_links
    base, pmap = own.copy(), np.zeros((n_rates, len(variables)))
    for name, col in var_col.items():
        el, ax = name.split(".")
        row = 3 * elements[el] + LOCAL_AXES.index(ax)
        base[row], pmap[row, col] = 0.0, 1.0
    for target, (source, ratio) in _resolve_links(problem, links, var_col).items():
        el, ax = target.split(".")
        row = 3 * elements[el] + LOCAL_AXES.index(ax)
        if source in var_col:
            base[row], pmap[row] = 0.0, 0.0
            pmap[row, var_col[source]] = ratio
        else:
            sel, sax = source.split(".")
            base[row] = ratio * own[3 * elements[sel] + LOCAL_AXES.index(sax)]
            pmap[row] = 0.0

    geometry = _geometry_variables(problem, elements)
    solve_modes(system)  # a DOF no spring holds is an input error here too (names the DOF)
    body = problem.spec.excitation.body if problem.spec.excitation else "engine"
    if body not in {b.name for b in system.bodies}:
        body = system.bodies[0].name
    dp = DesignProblem(problem, tuple(variables), tuple(geometry), base, pmap, body)
    _check_baseline_links(dp, links)
    return dp


def rates_off_design(dp: DesignProblem, given: dict[str, np.ndarray], k) -> list[tuple]:
    """(element, axis index, given, implied) of every rate (N/m) in `given` that differs from
    the rates the variables k and the links imply: the rule that makes a file's rates one
    design of this problem (its own baseline, or a design file checked against it)."""
    implied = dp.rates(k)
    return [(e.name, j, float(given[e.name][j]), float(implied[e.name][j]))
            for e in dp.system.elements for j in range(3)
            if not np.isclose(given[e.name][j], implied[e.name][j], rtol=LINK_RTOL, atol=0.0)]


def _check_baseline_links(dp: DesignProblem, links) -> None:
    """The declared rates must obey the file's own links: otherwise `modes` (declared rates)
    and check/solve (linked rates) would start from two different baselines."""
    problem = dp.problem
    own = {e.name: np.asarray(e.rates) for e in dp.system.elements}
    direct = {target: (source, ratio, path) for target, source, ratio, path in links}
    errs = []
    for el, j, _, implied in rates_off_design(dp, own, dp.baseline):
        target = f"{el}.{LOCAL_AXES[j]}"
        source, ratio, path = direct[target]
        rule = f"{target} = {source}" if ratio == 1.0 else f"{target} = {ratio:g} × {source}"
        errs.append(problem.error(
            f"elements.{el}.rates_n_per_mm[{j}]", problem.spec.elements[el].rates_n_per_mm[j],
            f"differs from {units.to_n_per_mm(implied):g} N/mm implied by {path} ({rule}); "
            "expected the declared rates to obey the links (write the implied rate, or change "
            "the link)"))
    if errs:
        raise errs[0] if len(errs) == 1 else ProblemErrors(errs)


def _start_outside_box(problem, v, j: int, axis: int):
    """The error for a variable whose start lies outside its bounds, naming the key the start
    came from: start_n_per_mm when written, else the element's own rate (the baseline)."""
    box = f"[{v.lower_n_per_mm:g}, {v.upper_n_per_mm:g}] N/mm"
    if v.start_n_per_mm is not None:
        return problem.error(f"design.variables[{j}].start_n_per_mm", v.start_n_per_mm,
                             f"expected within {box}")
    rate = problem.spec.elements[v.element].rates_n_per_mm[axis]
    return problem.error(f"elements.{v.element}.rates_n_per_mm[{axis}]", rate,
                         f"the baseline rate of design variable {v.element}.{v.axis} "
                         f"(design.variables[{j}]) is outside its bounds {box}; set "
                         "`start_n_per_mm` on the variable (a start within the bounds) or widen "
                         "the bounds")


def _expand_links(problem, elements, var_col) -> list[tuple[str, str, float, str]]:
    out = []
    for j, link in enumerate(problem.spec.design.links):
        path = f"design.links[{j}]"
        if link.kind == "equal":
            for key, val in (("a", link.a), ("b", link.b)):
                if val not in elements:
                    raise problem.error(f"{path}.{key}", val,
                                        _no_element(val, elements, " for an 'equal' link"))
        else:
            for key, val in (("a", link.a), ("b", link.b)):
                el, _, ax = val.partition(".")
                if ax not in LOCAL_AXES:
                    raise problem.error(f"{path}.{key}", val,
                                        "expected '<element>.<axis>' with axis u, v or w")
                if el not in elements:
                    raise problem.error(f"{path}.{key}", val, _no_element(el, elements))
        out += [(*pair, path) for pair in link.pairs()]
    return out


def _no_element(name: str, elements, what: str = "") -> str:
    close = closest_name(name, list(elements))
    hint = f"; did you mean {close!r}?" if close else ""
    return f"expected an element name{what}: no element {name!r} is declared{hint}"


def _resolve_links(problem, links, var_col) -> dict[str, tuple[str, float]]:
    """target → (variable or constant source, total ratio); rejects cycles and conflicts."""
    direct = {}
    for target, source, ratio, path in links:
        if target in var_col:
            raise problem.error(f"{path}.a", target,
                                "is a design variable; a linked rate must not also be a variable")
        if target in direct:
            raise problem.error(f"{path}.a", target, "is linked twice; expected one link per rate")
        direct[target] = (source, ratio, path)
    out = {}
    for target in direct:
        seen, ratio, node = {target}, 1.0, target
        while node in direct:
            src, r, path = direct[node]
            ratio *= r
            if src in seen:
                raise problem.error(path, src, "closes a cycle of links")
            seen.add(src)
            node = src
        out[target] = (node, ratio)
    return out


def _geometry_variables(problem, elements) -> list[GeometryVariable]:
    spec, system = problem.spec.design, problem.system
    out = []
    for j, pv in enumerate(spec.positions):
        path = f"design.positions[{j}]"
        if pv.element not in elements:
            raise problem.error(f"{path}.element", pv.element, "expected an element name")
        start = np.array(system.element(pv.element).point)
        lo, hi = units.mm(np.array(pv.lower_mm)), units.mm(np.array(pv.upper_mm))
        if np.any(lo > start + 1e-12) or np.any(hi < start - 1e-12):
            raise problem.error(path, [list(pv.lower_mm), list(pv.upper_mm)],
                                "expected a box [lower_mm, upper_mm] containing the element point")
        out.append(GeometryVariable(f"{pv.element}.position", pv.element, "position", lo, hi,
                                    start))
    for j, av in enumerate(spec.angles):
        path = f"design.angles[{j}]"
        if av.element not in elements:
            raise problem.error(f"{path}.element", av.element, "expected an element name")
        start = np.array(system.element(av.element).angles)
        lo, hi = units.rad(np.array(av.lower_deg)), units.rad(np.array(av.upper_deg))
        if np.any(lo > start + 1e-12) or np.any(hi < start - 1e-12):
            raise problem.error(path, [list(av.lower_deg), list(av.upper_deg)],
                                "expected bounds containing the element's angles_deg")
        out.append(GeometryVariable(f"{av.element}.angles", av.element, "angles", lo, hi, start))
    return out


# --------------------------------------------------------------------------- mode identity


def body_modes(modes: Modes, body: str) -> list[int]:
    """Indices of the modes whose kinetic energy is mostly in `body`."""
    return [j for j, b in enumerate(modes.dominant_bodies) if b == body]


def modes_of(modes: Modes, other: str) -> list[int]:
    """The modes a separation keeps away from: a body's modes, or those a DOF label
    dominates."""
    if "." in other:
        return [j for j, d in enumerate(modes.dominant_dofs) if d == other]
    return body_modes(modes, other)


def identify(system: System, modes: Modes, body: str) -> dict[str, int]:
    """DOF label of `body` → mode index, by maximum total KEF assignment over its modes."""
    cols = body_modes(modes, body)
    rows = [i for i, lab in enumerate(system.dof_labels) if lab.split(".")[0] == body]
    if not cols or not rows:
        return {}
    r, c = max_weight_assignment(modes.kef[np.ix_(rows, cols)])
    return {system.dof_labels[rows[i]]: cols[j] for i, j in zip(r, c, strict=True)}


def max_weight_assignment(weights) -> tuple[list[int], list[int]]:
    """(rows, cols) pairing min(n, m) rows and columns one to one with the largest total
    weight, rows ascending, as scipy.optimize.linear_sum_assignment(-weights) gives: the
    Hungarian algorithm (shortest augmenting paths, O(n²m)). Here, not from scipy: importing
    scipy.optimize costs every command half a second for a 6 × 6 problem."""
    w = np.asarray(weights, dtype=float)
    flip = w.shape[0] > w.shape[1]
    cost = (-(w.T if flip else w)).tolist()
    n, m = len(cost), len(cost[0]) if cost else 0
    inf = float("inf")
    u, v = [0.0] * (n + 1), [0.0] * (m + 1)
    owner = [0] * (m + 1)  # owner[j]: the row (1-based) holding column j; 0 = free
    for i in range(1, n + 1):
        owner[0], j0 = i, 0
        minv, used, way = [inf] * (m + 1), [False] * (m + 1), [0] * (m + 1)
        while owner[j0]:
            used[j0] = True
            i0, delta, j1 = owner[j0], inf, 0
            row, ui = cost[i0 - 1], u[i0]
            for j in range(1, m + 1):
                if not used[j]:
                    cur = row[j - 1] - ui - v[j]
                    if cur < minv[j]:
                        minv[j], way[j] = cur, j0
                    if minv[j] < delta:
                        delta, j1 = minv[j], j
            for j in range(m + 1):
                if used[j]:
                    u[owner[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
        while j0:
            j1 = way[j0]
            owner[j0] = owner[j1]
            j0 = j1
    pairs = [(owner[j] - 1, j - 1) for j in range(1, m + 1) if owner[j]]
    pairs = sorted((c, r) for r, c in pairs) if flip else sorted(pairs)
    return [p[0] for p in pairs], [p[1] for p in pairs]


def mode_label(text: str, body: str) -> str:
    """Accept 'engine.rz' or 'engine yaw' / 'yaw'; return the DOF label 'engine.rz'."""
    if "." in text:
        return text
    words = text.replace("_", " ").split()
    if words and words[0] == body:
        words = words[1:]
    axis = NAME_TO_AXIS.get(" ".join(words), " ".join(words))
    return f"{body}.{axis}"


def start_modes(dp: DesignProblem) -> tuple[System, Modes]:
    from mountopt.model.dynamic_modes import system_modes

    system = dp.system_at(dp.start)
    return system, system_modes(system)  # self-consistent with dynamic rates
