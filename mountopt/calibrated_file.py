"""calibrated.yaml: the user's problem file with only the calibrated values changed.

Round-tripped with ruamel.yaml (as design.yaml: mountopt.design_file), so comments, key order
and layout stay; each calibrated rate, point or CG coordinate, mass and inertia entry is
replaced (6 decimals), `name` gets a `_calibrated` suffix (its results go to their own
folder), and a header says where the values came from. With posterior tolerances, the
`tolerances:` section carries ± k·std of each calibrated rate, mass and inertia factor, so
`robust` and `design.robust` see what the test left uncertain.
"""

from __future__ import annotations

import copy
import textwrap

import numpy as np

from mountopt.design_file import (
    _comment,
    _compact,
    _dump,
    _flow,
    _flow_vectors,
    _plain,
    _yaml,
    users_document,
)

SUFFIX = "_calibrated"
HEADER_WIDTH = 96  # the header's comment lines stay within the files' 100 columns
MAX_TOLERANCE_PERCENT = 99.0  # the schema takes tolerances below 100 %


def _write_values(doc, pars, values) -> list[str]:
    changes = []
    factors = {p.target: v for p, v in zip(pars, values, strict=True) if p.kind == "inertia"}
    for par, value in zip(pars, values, strict=True):
        v = _compact(value)
        if par.kind == "rate":
            target, key, i = doc["elements"][par.target], "rates_n_per_mm", par.index[0]
        elif par.kind == "point":
            target, key, i = doc["elements"][par.target], "point_mm", par.index[0]
        elif par.kind == "cg":
            target, key, i = doc["bodies"][par.target], "cg_mm", par.index[0]
        elif par.kind == "mass":
            before = doc["bodies"][par.target]["mass_kg"]
            doc["bodies"][par.target]["mass_kg"] = v
            changes.append(f"bodies.{par.target}.mass_kg: {before} -> {v}")
            continue
        else:
            continue  # the inertia tensor is written whole below
        before = target[key][i]
        target[key][i] = v
        changes.append(f"elements.{par.target}.{key}[{i}]: {before} -> {v}"
                       if par.kind in ("rate", "point") else
                       f"bodies.{par.target}.{key}[{i}]: {before} -> {v}")
    for body in dict.fromkeys(p.target for p in pars
                              if p.kind in ("inertia", "inertia_entry")):
        changes.append(_write_inertia(doc["bodies"][body], body, pars, values,
                                      factors.get(body, 1.0)))
    return changes


def _write_inertia(body_doc, body: str, pars, values, factor: float) -> str:
    raw = np.array([[float(x) for x in row] for row in body_doc["inertia_kg_m2"]]) \
        if isinstance(body_doc["inertia_kg_m2"][0], (list, tuple)) else \
        np.array([float(x) for x in body_doc["inertia_kg_m2"]])
    before = raw.tolist()
    entries = [(p, v) for p, v in zip(pars, values, strict=True)
               if p.target == body and p.kind == "inertia_entry"]
    full = raw.ndim == 2 or any(p.index[0] != p.index[1] for p, _ in entries)
    tensor = (raw if raw.ndim == 2 else np.diag(raw)).copy() if full else raw.copy()
    for p, v in entries:
        i, j = p.index
        if full:
            tensor[i, j] = tensor[j, i] = v
        else:
            tensor[i] = v
    tensor = factor * tensor
    if full:
        new = [_flow([_compact(x) for x in row]) for row in tensor]
        old = body_doc["inertia_kg_m2"]
        if raw.ndim == 2:
            for r in range(3):
                for c in range(3):
                    old[r][c] = new[r][c]
        else:
            body_doc["inertia_kg_m2"] = new
    else:
        for i in range(3):
            body_doc["inertia_kg_m2"][i] = _compact(tensor[i])
    return f"bodies.{body}.inertia_kg_m2: {before} -> {np.round(tensor, 6).tolist()}"


def _write_tolerances(doc, tolerances: dict) -> list[str]:
    """Merge {"elements": {el: {axis: %}}, "bodies": {b: {mass_percent|inertia_percent: %}}}
    into the document's `tolerances:`; a declared tolerance larger than the posterior's
    is kept (the production scatter still applies to new parts)."""
    from ruamel.yaml.comments import CommentedMap

    changes = []
    tol = doc.setdefault("tolerances", CommentedMap())
    elements = tol.setdefault("elements", CommentedMap())
    for el, axes in tolerances.get("elements", {}).items():
        entry = elements.get(el)
        if not isinstance(entry, dict):  # one number for the three axes, or none
            default = float(entry) if entry is not None else float(tol.get("rates_percent", 0))
            entry = CommentedMap((a, _compact(default)) for a in ("u", "v", "w"))
            if default == 0:
                entry = CommentedMap()
            elements[el] = entry
        for axis, pct in axes.items():
            old = float(entry.get(axis, tol.get("rates_percent", 0)))
            entry[axis] = _compact(max(old, pct))
            changes.append(f"tolerances.elements.{el}.{axis}: {entry[axis]} %")
    bodies = tolerances.get("bodies", {})
    if bodies:
        section = tol.setdefault("bodies", CommentedMap())
        for b, keys in bodies.items():
            entry = section.setdefault(b, CommentedMap())
            for key, pct in keys.items():
                entry[key] = _compact(max(float(entry.get(key, 0)), pct))
                changes.append(f"tolerances.bodies.{b}.{key}: {entry[key]} %")
    if not elements:
        del tol["elements"]
    return changes


def calibrated_file(problem, pars, values, header: str, tolerances: dict | None = None
                    ) -> tuple[str, list[str]]:
    """(the text of calibrated.yaml, what changed). The user's text is edited in place, value
    by value, so its layout stays exactly as written; where it cannot be (an inertia written
    as a diagonal that now needs its off-diagonal entries, a `tolerances:` section to merge
    into, the file changed since it was read) the round-trip document is written instead
    (comments and key order kept). A problem without a file on disk is written from its data."""
    y = _yaml()
    text, doc = users_document(problem, y)
    name = f"{problem.name}{SUFFIX}"
    body = None
    if doc is not None and not (tolerances and "tolerances" in doc):
        edited = _in_place(text, doc, pars, values, name)
        if edited is not None:
            body, changes = edited
            if tolerances:
                extra = CommentedMapFactory()
                changes += _write_tolerances(extra, tolerances)
                body = body.rstrip("\n") + "\n\n" + _dump(y, extra)
            expected = _plain(doc)
            _write_values(expected, pars, values)
            expected["name"] = name
            if tolerances:
                _write_tolerances(expected, tolerances)
            if _plain(_read(body)) != _plain(expected):
                body = None  # the edit missed: the round trip is the safe path
    if body is None:
        if doc is None:
            doc = _flow_vectors(copy.deepcopy(problem.raw))
        changes = _write_values(doc, pars, values)
        if "name" in doc:
            doc["name"] = name
        else:
            doc.insert(0, "name", name)
        if tolerances:
            changes += _write_tolerances(doc, tolerances)
        body = _dump(y, doc)
    changes.append(f"name: {name} (its results go to their own folder)")
    lines = [w for ln in header.rstrip("\n").splitlines()
             for w in textwrap.wrap(ln, HEADER_WIDTH)] + [f"Changed from {problem.path}:"]
    lines += [f"  {c}" for c in changes]
    return "\n".join(_comment(ln) for ln in lines) + "\n\n" + body, changes


def _read(text: str):
    """The data of a YAML text (libyaml's fast reader: only the values are compared)."""
    from mountopt.model.problem import parse_yaml

    return parse_yaml(text, "calibrated.yaml")


def CommentedMapFactory():  # noqa: N802 - a ruamel mapping, made where ruamel is imported
    from ruamel.yaml.comments import CommentedMap

    return CommentedMap()


def _scalar_sites(doc, pars, values):
    """(container, index or key, new value, change text) of every calibrated scalar, or None
    when a value has no scalar of its own in the file (a diagonal inertia gaining entries)."""
    sites = []
    factors = {p.target: v for p, v in zip(pars, values, strict=True) if p.kind == "inertia"}
    for par, value in zip(pars, values, strict=True):
        if par.kind in ("rate", "point"):
            key = "rates_n_per_mm" if par.kind == "rate" else "point_mm"
            seq = doc["elements"][par.target][key]
            sites.append((seq, par.index[0], value,
                          f"elements.{par.target}.{key}[{par.index[0]}]"))
        elif par.kind == "cg":
            seq = doc["bodies"][par.target]["cg_mm"]
            sites.append((seq, par.index[0], value, f"bodies.{par.target}.cg_mm[{par.index[0]}]"))
        elif par.kind == "mass":
            sites.append((doc["bodies"][par.target], "mass_kg", value,
                          f"bodies.{par.target}.mass_kg"))
    for body in dict.fromkeys(p.target for p in pars if p.kind in ("inertia", "inertia_entry")):
        written = doc["bodies"][body]["inertia_kg_m2"]
        diagonal = not hasattr(written[0], "__len__")
        tensor = np.diag([float(x) for x in written]) if diagonal else \
            np.array([[float(x) for x in row] for row in written])
        for p, v in zip(pars, values, strict=True):
            if p.target == body and p.kind == "inertia_entry":
                i, j = p.index
                if diagonal and i != j:
                    return None
                tensor[i, j] = tensor[j, i] = v
        tensor = factors.get(body, 1.0) * tensor
        for i in range(3):
            for j in range(3 if not diagonal else 0):
                sites.append((written[i], j, tensor[i, j],
                              f"bodies.{body}.inertia_kg_m2[{i}][{j}]"))
            if diagonal:
                sites.append((written, i, tensor[i, i], f"bodies.{body}.inertia_kg_m2[{i}]"))
    return sites


def _in_place(text: str, doc, pars, values, name: str):
    """(the edited text, changes), or None when some value cannot be edited in place."""
    from mountopt.design_file import PLAIN, _apply_edits, _changed, _fmt, _token

    lines = text.splitlines(keepends=True)
    sites = _scalar_sites(doc, pars, values)
    if sites is None:
        return None
    edits, changes = [], []
    for container, where, new, label in sites:
        old = container[where]
        if not _changed(old, new):
            continue
        ln, col = container.lc.item(where) if isinstance(where, int) else \
            container.lc.value(where)
        span = _token(lines, ln, col)
        if span is None:
            return None
        edits.append((ln, *span, _fmt(new)))
        changes.append(f"{label}: {old} -> {_compact(new)}")
    if "name" in doc:
        ln, col = doc.lc.value("name")
        span = _token(lines, ln, col, PLAIN)
        if span is None:
            return None
        edits.append((ln, *span, name))
    else:
        ln, _ = doc.lc.key(next(iter(doc)))
        edits.append((ln, 0, 0, f"name: {name}\n"))
    return _apply_edits(text, edits), changes
