"""A design: the values of a problem's design variables, in the units of problem files.

`Design.rates` maps '<element>.<axis>' to N/mm, `positions` and `angles` map an element to its
attachment point (mm) or its angles (deg). The results of `solve`, `compare` and `pareto`
give one (`.design`); `problem.with_design(design)` applies it, `design.write(path, problem)`
writes the problem file with only the design changed (the user's comments and layout kept),
and `Design.from_file` reads one back from such a file, refusing a file whose model differs
from the problem's anywhere but in the design.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from mountopt.model import units

GEOMETRY_ENTRY = re.compile(r"(?P<element>.+)\.(?P<kind>position|angles)\[(?P<i>\d)\]")
KINDS = {"position": "positions", "angles": "angles"}


def _number(v) -> float:
    if isinstance(v, (bool, str, bytes)):  # float() would take True as 1 and '91' as 91
        raise TypeError(f"a {type(v).__name__}")
    return float(v)


def _frozen(mapping, convert=_number, kind: str = "rates"):
    out = {}
    for k, v in dict(mapping).items():
        try:
            out[k] = convert(v)
        except (TypeError, ValueError) as exc:
            expected = "a rate in N/mm" if kind == "rates" else "three numbers"
            raise TypeError(f"Design: {kind}[{k!r}] = {v!r}: expected {expected} "
                            f"({exc})") from None
    return MappingProxyType(out)


def _vector(values) -> tuple[float, ...]:
    out = tuple(_number(v) for v in values)
    if len(out) != 3:
        raise ValueError(f"{len(out)} values")
    return out


@dataclass(frozen=True)
class Design:
    """Rates ('<element>.<axis>' → N/mm), positions (element → mm) and angles (element →
    deg) of a design. A design from a result carries every rate its variables set, the rates
    linked to them included."""

    rates: MappingProxyType = field(default_factory=dict)
    positions: MappingProxyType = field(default_factory=dict)
    angles: MappingProxyType = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "rates", _frozen(self.rates))
        object.__setattr__(self, "positions", _frozen(self.positions, _vector, "positions"))
        object.__setattr__(self, "angles", _frozen(self.angles, _vector, "angles"))

    def __repr__(self) -> str:
        parts = [f"{len(self.rates)} rates"]
        parts += [f"{len(v)} {k}" for k, v in (("positions", self.positions),
                                                ("angles", self.angles)) if v]
        return f"Design({', '.join(parts)})"

    # ------------------------------------------------------------------ conversions

    @classmethod
    def from_variables(cls, variables: dict[str, float]) -> Design:
        """From a result's `variables` (rates '<element>.<axis>' in N/mm, geometry entries
        '<element>.position[i]' in mm and '<element>.angles[i]' in deg)."""
        rates, geometry = {}, {"positions": {}, "angles": {}}
        for name, value in variables.items():
            m = GEOMETRY_ENTRY.fullmatch(name)
            if m is None:
                rates[name] = value
                continue
            vec = geometry[KINDS[m["kind"]]].setdefault(m["element"], [0.0, 0.0, 0.0])
            vec[int(m["i"])] = value
        return cls(rates, **geometry)

    @classmethod
    def of(cls, dp, k, geometry=None) -> Design:
        """The design of variables k (N/m) and geometry (SI) of design problem `dp`: every
        rate the variables set, linked ones included, in N/mm."""
        touched = np.flatnonzero(np.any(dp.rate_map != 0, axis=1))
        rates = np.asarray(dp.rate_vector(np.asarray(k, dtype=float))).reshape(-1)
        names = [f"{e.name}.{ax}" for e in dp.system.elements for ax in "uvw"]
        out = {names[i]: float(units.to_n_per_mm(rates[i])) for i in touched}
        out.update(dp.variables_n_per_mm(k))  # a variable's own value, unrounded
        geo = {"positions": {}, "angles": {}}
        for gname, value in (geometry or {}).items():
            element, kind = gname.split(".")
            to_eng = units.to_mm if kind == "position" else units.to_deg
            geo[KINDS[kind]][element] = [float(to_eng(float(v))) for v in value]
        return cls(out, **geo)

    def vectors(self, dp) -> tuple[np.ndarray, dict | None]:
        """(k in N/m, geometry in SI or None) of design problem `dp`'s variables; a variable
        the design does not set keeps the problem's baseline."""
        k = np.array([units.rate(self.rates[v.name]) if v.name in self.rates else v.baseline
                      for v in dp.variables])
        geometry = {}
        for gv in dp.geometry:
            values = (self.positions if gv.kind == "position" else self.angles).get(gv.element)
            if values is not None:
                to_si = units.mm if gv.kind == "position" else units.rad
                geometry[gv.name] = np.array([to_si(v) for v in values])
        return k, (geometry or None)

    def variables(self) -> dict[str, float]:
        """The inverse of from_variables: rates, then geometry entries."""
        out = dict(self.rates)
        for kind, entry in (("positions", "position"), ("angles", "angles")):
            for element, values in getattr(self, kind).items():
                out.update({f"{element}.{entry}[{i}]": v for i, v in enumerate(values)})
        return out

    def to_dict(self) -> dict:
        return {"rates_n_per_mm": dict(self.rates),
                "positions_mm": {k: list(v) for k, v in self.positions.items()},
                "angles_deg": {k: list(v) for k, v in self.angles.items()}}

    @classmethod
    def from_dict(cls, data: dict) -> Design:
        return cls(data.get("rates_n_per_mm", {}), data.get("positions_mm", {}),
                   data.get("angles_deg", {}))

    # ------------------------------------------------------------------ problem files

    def problem_text(self, problem, header: str = "", name: str | None = None) -> str:
        """The problem file with only this design changed: the user's file (comments, order,
        layout kept) edited value by value, a header comment listing the changes."""
        from mountopt.design_file import design_file

        data = problem.with_design(self, name=name).raw
        return design_file(problem, data, header)

    def write(self, path, problem, header: str = "", name: str | None = None) -> Path:
        """Write `problem_text` to `path` (never onto the problem's own file)."""
        path = Path(path)
        if path.exists() and problem.path.is_file() and path.samefile(problem.path):
            raise problem.error("(output)", str(path),
                                "a path other than the problem file itself (it is never "
                                "overwritten)")
        path.write_text(self.problem_text(problem, header, name), encoding="utf-8")
        return path

    @classmethod
    def from_file(cls, dp, path) -> Design:
        """The design of a problem file that is `dp`'s problem with only its design changed
        (check --design): refused, naming the first differing key, otherwise."""
        k, geometry = design_from_file(dp, path)
        return cls.of(dp, k, geometry)


def design_from_file(dp, path):
    """(k (N/m), geometry or None) of the design variables, read from a problem file.

    The file must be the problem's model with only the design changed: the same bodies,
    elements, damping, excitation, DSR point and load cases (`same_model`), and every rate the
    problem fixes (constants, linked rates) as the problem fixes it. The checked design is then
    exactly the file's design. Its `name`, `description` and `design` section are not read
    (the problem's variables, bounds and constraints apply).
    """
    from mountopt.model.problem import ProblemError, load_problem, read_yaml
    from mountopt.model.system import LOCAL_AXES
    from mountopt.optim.design import rates_off_design

    variant = dp.problem.variant  # the same variant of a design file with variants; one
    if variant is not None and "variants" not in read_yaml(Path(path)):  # without: as is
        variant = None
    other = load_problem(path, variant)
    file = str(path)
    same_model(dp, other)
    k = np.array([other.system.element(v.element).rates[v.axis] for v in dp.variables])
    given = {e.name: np.asarray(other.system.element(e.name).rates) for e in dp.system.elements}
    for name, j, rate, implied in rates_off_design(dp, given, k)[:1]:
        raise ProblemError(
            file, f"elements.{name}.rates_n_per_mm[{j}]", units.to_n_per_mm(rate),
            f"differs from {units.to_n_per_mm(implied):g} N/mm implied by the design "
            f"variables and links of {dp.problem.path} ({name}.{LOCAL_AXES[j]} is not a design "
            "variable, or is linked to one)")
    geometry = {}
    kinds = {"position": "point", "angles": "angles"}
    for gv in dp.geometry:
        geometry[gv.name] = np.asarray(getattr(other.system.element(gv.element),
                                               kinds[gv.kind]), dtype=float)
    return k, (geometry or None)


GEOMETRY_KEYS = {"position": "point_mm", "angles": "angles_deg"}
# element values a global key supplies when the element declares none
DEFAULTED = {"loss_factor": "damping.loss_factor",
             "static_ratio": "load_cases.static_ratio (mounts, bushings) or 1"}
MODEL_RTOL = 1e-9  # a value of the design file within this of the problem's is the same value


def same_model(dp, other) -> None:
    """Refuse a design file whose model differs from the problem's anywhere but in the design
    variables, naming the first differing key with both values (check would otherwise evaluate
    the problem's bodies and loads with the file's rates and report them as the file's)."""
    from mountopt.model.problem import ProblemError

    free: dict[str, set[str]] = {}
    for gv in dp.geometry:
        free.setdefault(gv.element, set()).add(GEOMETRY_KEYS[gv.kind])
    diff = _first_difference(_model_view(dp.problem, free), _model_view(other, free), "")
    if diff is None:
        return
    if not diff[0].startswith("bodies"):
        _same_sections(dp, other)
    key, mine, theirs = diff
    # an optional section one file omits (None) and the other declares: missing / extra
    mine = _MISSING if mine is None and isinstance(theirs, dict) else mine
    theirs = _MISSING if theirs is None and isinstance(mine, dict) else theirs
    if theirs is _MISSING:
        raise ProblemError(str(other.path), key, "(missing)",
                           f"expected {_show(mine)} as in {dp.problem.path}"
                           if not isinstance(mine, dict) else
                           f"expected it as declared in {dp.problem.path}")
    where = (f"is not in {dp.problem.path}" if mine is _MISSING else
             f"differs from {_show(mine)} in {dp.problem.path}")
    field = key.rsplit(".", 1)[-1]
    if key.startswith("elements.") and field in DEFAULTED:
        where += f" (the value that applies: the element's own, else {DEFAULTED[field]})"
    raise ProblemError(str(other.path), key,
                       "(declared)" if isinstance(theirs, dict) else _plain(theirs),
                       f"{where}; expected the problem's model with only its design variables "
                       "changed (the rates of design.variables and the rates linked to them, "
                       "the points/angles of design.positions/angles)")


def _same_sections(dp, other) -> None:
    """A whole optional section one file leaves out is named, not a value derived from it
    (without load_cases every element's static ratio differs, and that came first)."""
    from mountopt.model.problem import ProblemError

    for section in ("excitation", "dsr", "load_cases"):
        mine, theirs = (getattr(p.spec, section) is not None for p in (dp.problem, other))
        if mine != theirs:
            raise ProblemError(str(other.path), section, "(missing)" if mine else "(declared)",
                               f"expected the section as in {dp.problem.path}" if mine else
                               f"is not in {dp.problem.path}; expected the problem's model "
                               "with only its design variables changed")


def _model_view(problem, free: dict[str, set[str]]) -> dict:
    """The parts of a problem that are not design variables, as the comparable values the
    model uses: inertia as the tensor (whatever the convention written), each element's loss
    factor and static ratio as they apply (the built system's, `model.loads.static_ratios`).
    Rates are compared separately, against what the variables and links imply."""
    from mountopt.model.loads import static_ratios
    from mountopt.model.problem import inertia_tensor

    spec = problem.spec
    view = spec.model_dump(exclude={"name", "description", "design"})
    for name, body in spec.bodies.items():
        entry = view["bodies"][name]
        entry.pop("inertia_convention")
        entry["inertia_kg_m2"] = inertia_tensor(body).tolist()
    view["damping"].pop("loss_factor")  # compared as it applies, per element (below)
    if view["load_cases"]:
        view["load_cases"].pop("static_ratio")
    static = static_ratios(problem)
    for name, entry in view["elements"].items():
        entry.pop("rates_n_per_mm")
        entry["loss_factor"] = problem.system.element(name).loss_factor  # the built model's
        entry["static_ratio"] = static[name]
        for key in free.get(name, ()):
            entry.pop(key)
    return view


_MISSING = object()


def _first_difference(mine, theirs, path: str):
    """(key path, problem value, design-file value) of the first difference, or None."""
    if isinstance(mine, dict) and isinstance(theirs, dict):
        for key in [*mine, *(k for k in theirs if k not in mine)]:
            sub = f"{path}.{key}" if path else str(key)
            diff = _first_difference(mine.get(key, _MISSING), theirs.get(key, _MISSING), sub)
            if diff is not None:
                return diff
        return None
    if _is_list(mine) and _is_list(theirs) and len(mine) == len(theirs) and \
            any(isinstance(x, dict) for x in (*mine, *theirs)):
        for j, (a, b) in enumerate(zip(mine, theirs, strict=True)):
            diff = _first_difference(a, b, f"{path}[{j}]")
            if diff is not None:
                return diff
        return None
    return None if _same(mine, theirs) else (path, mine, theirs)


def _is_list(v) -> bool:
    return isinstance(v, (list, tuple))


def _same(a, b) -> bool:
    if _numeric(a) and _numeric(b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return a.shape == b.shape and bool(np.allclose(a, b, rtol=MODEL_RTOL, atol=1e-12))
    return a == b


def _numeric(v) -> bool:
    if _is_list(v):
        return bool(v) and all(_numeric(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _plain(v):
    """Lists for tuples, as the values read in the file."""
    return [_plain(x) for x in v] if _is_list(v) else v


def _show(v) -> str:
    return repr(_plain(v))
