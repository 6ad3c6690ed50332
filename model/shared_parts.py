"""`design.shared`: groups of elements that are the same part (fewer part numbers).

A shared part has one rate per local axis: every element of a group has the same rates u, v, w,
each in its own local axes, so a part mounted mirrored or turned is declared by the element's
`angles_deg` and still shares its rates. Per group and axis there is one design variable:
that of the first element of the group that declares one on that axis (the group's leader);
the other elements' rates on that axis follow it as `equal` links do. Checked at load: every
name an element, no element in two groups, the variables of one axis with the same bounds and
start, and the declared rates of a group equal (they are the baseline design).
"""

from __future__ import annotations

from mountopt.model.problem import ProblemError
from mountopt.model.schema import LOCAL_AXIS_INDEX, ProblemSpec, closest_name

AXES = tuple(LOCAL_AXIS_INDEX)  # u, v, w


def _variables(spec: ProblemSpec) -> dict[str, tuple[int, object]]:
    """'<element>.<axis>' → (its index in design.variables, the variable)."""
    return {f"{v.element}.{v.axis}": (j, v) for j, v in enumerate(spec.design.variables)}


def shared_errors(file: str, spec: ProblemSpec) -> list[ProblemError]:
    if spec.design is None or not spec.design.shared:
        return []
    errs, owner = [], {}
    variables = _variables(spec)
    for i, group in enumerate(spec.design.shared):
        path = f"design.shared[{i}]"
        if len(group) < 2:
            errs.append(ProblemError(file, path, list(group),
                                     "expected at least two elements that are the same part"))
            continue
        bad = False
        for j, name in enumerate(group):
            if name not in spec.elements:
                close = closest_name(name, list(spec.elements))
                hint = f"did you mean {close!r}? " if close else ""
                errs.append(ProblemError(file, f"{path}[{j}]", name,
                                         f"expected an element name; {hint}elements: "
                                         + ", ".join(spec.elements)))
                bad = True
            elif name in owner:
                errs.append(ProblemError(file, f"{path}[{j}]", name,
                                         f"is already in {owner[name]}; expected each element "
                                         "in at most one group (merge the groups)"))
                bad = True
            else:
                owner[name] = path
        if not bad:
            errs += _group_errors(file, path, group, spec, variables)
    return errs


def _group_errors(file, path, group, spec, variables) -> list[ProblemError]:
    errs = []
    first = group[0]
    for axis in AXES:
        declared = [(n, variables[f"{n}.{axis}"]) for n in group if f"{n}.{axis}" in variables]
        for name, (j, var) in declared[1:]:
            lead_name, (_, lead) = declared[0]
            mine = (var.lower_n_per_mm, var.upper_n_per_mm, var.start_n_per_mm)
            theirs = (lead.lower_n_per_mm, lead.upper_n_per_mm, lead.start_n_per_mm)
            if mine != theirs:
                errs.append(ProblemError(
                    file, f"design.variables[{j}] ({name}.{axis})",
                    _bounds(mine), f"differs from {_bounds(theirs)} of {lead_name}.{axis}, "
                    f"the same part ({path}); expected the same bounds (and start)"))
    for name in group[1:]:
        a = spec.elements[name].rates_n_per_mm
        b = spec.elements[first].rates_n_per_mm
        if tuple(a) != tuple(b):
            errs.append(ProblemError(
                file, f"elements.{name}.rates_n_per_mm", _plain(a),
                f"differs from {_plain(b)} of {first}, the same part ({path}); expected the "
                "same declared rates (the baseline design of a shared part)"))
    return errs


def _plain(vector) -> list:
    """Rates as written: 150, not 150.0."""
    return [int(x) if float(x).is_integer() else float(x) for x in vector]


def _bounds(v) -> str:
    lo, hi, start = v
    return f"[{lo:g}, {hi:g}] N/mm" + ("" if start is None else f", start {start:g}")


def shared_rates(spec: ProblemSpec) -> tuple[list[tuple[str, str, float, str]], set[str]]:
    """([(target, source, 1.0, key path)] the groups tie, {variables they replace}): per group
    and axis every element follows the leader (the first declaring a variable there, else the
    first of the group); followers' own variables are dropped (the leader's bounds are theirs)."""
    if spec.design is None:
        return [], set()
    variables = _variables(spec)
    links, dropped = [], set()
    for i, group in enumerate(spec.design.shared):
        for axis in AXES:
            keys = [f"{n}.{axis}" for n in group]
            leader = next((k for k in keys if k in variables), keys[0])
            for key in keys:
                if key != leader:
                    links.append((key, leader, 1.0, f"design.shared[{i}]"))
                    if key in variables:
                        dropped.add(key)
    return links, dropped
