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
from pathlib import Path

import numpy as np

from mountopt.design_file import _comment, _compact, _dump, _flow, _flow_vectors, _plain, _yaml

SUFFIX = "_calibrated"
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
    """(the text of calibrated.yaml, what changed): the user's file round-tripped with the
    calibrated values; a problem without a file on disk is written from its data."""
    path = Path(problem.path)
    y = _yaml()
    doc = None
    if path.is_file():
        doc = y.load(path.read_text(encoding="utf-8"))
        if _plain(doc) != _plain(problem.raw):  # the file changed since it was read
            doc = None
    if doc is None:
        doc = _flow_vectors(copy.deepcopy(problem.raw))
    changes = _write_values(doc, pars, values)
    name = f"{problem.name}{SUFFIX}"
    if "name" in doc:
        doc["name"] = name
    else:
        doc.insert(0, "name", name)
    changes.append(f"name: {name} (its results go to their own folder)")
    if tolerances:
        changes += _write_tolerances(doc, tolerances)
    lines = [*header.rstrip("\n").splitlines(), f"Changed from {path}:"]
    lines += [f"  {c}" for c in changes]
    return "\n".join(_comment(ln) for ln in lines) + "\n\n" + _dump(y, doc), changes
