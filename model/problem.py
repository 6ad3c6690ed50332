"""Load a problem file: YAML → validated ProblemSpec → SI System. Every unit conversion of
input data happens here (with the factors of model.units).

Any defect in the file raises ProblemError naming the file, the key path, the value and what
was expected; callers never see a pydantic or YAML traceback.
"""

from __future__ import annotations

import math
import re
import sys
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mountopt.model import units
from mountopt.model.dynamic_rates import DynamicRates
from mountopt.model.inputs import Inputs, build_inputs
from mountopt.model.schema import ElementSpec, ProblemSpec, closest_name
from mountopt.model.system import Body, Element, System
from mountopt.model.tolerances import Tolerances, build_tolerances
from pydantic import BaseModel, ValidationError

MAX_POINT_DISTANCE_M = 3.0  # a point farther than this from every body it joins is a typo
MAX_PLAUSIBLE_RATE_N_PER_MM = 2e4  # stiffer than a steel bush: the rate was written in N/m
MAX_GYRATION_RADIUS_M = 5.0  # √(I/m) above this: inertia was written in kg·mm²
MAX_PLAUSIBLE_MASS_KG = 1e6  # 1000 t, above any vehicle: a slip (a modal analysis breaks down)


class ProblemError(ValueError):
    """A defect in a problem file: file, key path, value, what was expected."""

    def __init__(self, file: str, path: str, value: Any, expected: str):
        self.file, self.path, self.value, self.expected = file, path, value, expected
        super().__init__(f"{file}: {path}: {_show(value)}: {expected}")


class ProblemErrors(ValueError):
    """Several defects at once (from one validation pass)."""

    def __init__(self, errors: list[ProblemError]):
        self.errors = errors
        super().__init__("\n".join(str(e) for e in errors))


def _show(value: Any) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    text = repr(value) if not isinstance(value, dict) else "{" + ", ".join(map(str, value)) + "}"
    return text if len(text) <= 80 else text[:77] + "..."


# ------------------------------------------------------------------------------------ YAML


MAX_DEPTH = 32  # nesting levels: a problem file needs 5


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """SafeLoader (libyaml's parser and composer when PyYAML has them: the pure-Python scanner
    is a large share of a command's start-up) with YAML 1.2 core-schema numbers and
    merge keys; `read_yaml` checks nesting and duplicate keys on the composed tree."""


def _check_tree(loader, root) -> None:
    """The composed tree judged before anything is built from it: its size bounded, nesting
    bounded (a 5000-deep [[[...]]] would exhaust Python's recursion limit when the data is
    used), aliases bounded (a 400-byte `&a [*a, *a, ...]` "billion laughs" file expands to 10^9
    nodes when the data is walked; `&a [*a]` to an endless one) and no duplicate key among a
    mapping's own keys (PyYAML silently keeps the last one); a key set over a merged one
    (`<<: *anchor`) is an override, not a duplicate. Iterative and linear in the nodes
    written: one pass, and a second (sizing what aliases expand to) only if there are any."""
    stack, seen, nodes, aliased = [(root, 1)], set(), 1, False
    while stack:
        node, depth = stack.pop()
        items = node.value
        if not isinstance(items, list):  # a scalar
            continue
        if id(node) in seen:  # reached again: through an alias
            aliased = True
            continue
        seen.add(id(node))
        if depth > MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"nested deeper than {MAX_DEPTH} levels (a problem file needs "
                "about 5)", node.start_mark)
        nodes += len(items) * (2 if isinstance(node, yaml.MappingNode) else 1)
        if nodes > MAX_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"more than {MAX_NODES} values (a problem file has about 1000)",
                node.start_mark)
        if isinstance(node, yaml.MappingNode):
            _check_keys(loader, node)
            stack.extend((n, depth + 1) for pair in items for n in pair)
        else:
            stack.extend((n, depth + 1) for n in items)
    if aliased:
        _check_aliases(root)


MAX_NODES = 100_000  # values written in a file (a problem file has about 1000)


def _check_keys(loader, node) -> None:
    keys = {}
    for key_node, _value in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        if key in keys:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first at line {keys[key] + 1})",
                key_node.start_mark)
        keys[key] = key_node.start_mark.line


def _check_aliases(root) -> None:
    """What the aliases expand to: not endless, at most MAX_ALIAS_NODES more nodes than are
    written, and no deeper than MAX_DEPTH where they are used."""
    written, sizes = _tree_sizes(root)
    expanded, height = sizes[id(root)] if sizes else (math.inf, math.inf)
    if math.isinf(expanded):
        raise yaml.composer.ComposerError(
            None, None, "an alias (*name) inside the node it names (&name) makes it endless",
            root.start_mark)
    if height > MAX_DEPTH:
        raise yaml.composer.ComposerError(
            None, None, f"nested deeper than {MAX_DEPTH} levels (a problem file needs about 5)",
            _node_at_depth(root, sizes, MAX_DEPTH + 1).start_mark)
    if expanded - written > MAX_ALIAS_NODES:
        raise yaml.composer.ComposerError(
            None, None, f"its aliases (*name) expand to {expanded - written:.3g} more nodes "
            f"than are written; at most {MAX_ALIAS_NODES} are accepted (a problem file's "
            "anchors repeat a list or a mapping a few times)", root.start_mark)


MAX_ALIAS_NODES = 10_000  # nodes aliases may add to those written; a problem file adds ~50


def _children(node) -> list:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return node.value if isinstance(node, yaml.SequenceNode) else []


def _tree_sizes(root) -> tuple[int, dict[int, tuple[float, float]]]:
    """(distinct nodes, {id(node): (nodes once every alias is expanded, height)}), by one
    post-order walk that sizes each distinct node once; an alias inside the node it names
    (`&a [*a]`) makes the expansion endless: then the dict is empty."""
    size: dict[int, tuple[float, float]] = {}
    open_nodes: set[int] = set()  # the nodes on the path being walked
    stack = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            kids = [size[id(c)] for c in _children(node)]
            level = 0 if isinstance(node, yaml.ScalarNode) else 1  # collections nest
            size[key] = (1 + sum(k[0] for k in kids),
                         level + max((k[1] for k in kids), default=0))
            open_nodes.discard(key)
        elif key in open_nodes:  # reached again below itself: an endless structure
            return len(size) + len(open_nodes), {}
        elif key not in size:
            open_nodes.add(key)
            stack.append((node, True))
            stack.extend((c, False) for c in _children(node) if id(c) not in size)
    return len(size), size


def _node_at_depth(root, sizes: dict, depth: int):
    """The node `depth` levels down the tallest branch (where a message points)."""
    node = root
    for _ in range(depth - 1):
        kids = _children(node)
        if not kids:
            break
        node = max(kids, key=lambda c: sizes[id(c)][1])
    return node


def _load_text(text: str):
    loader = _UniqueKeyLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        _check_tree(loader, root)
        loader.constructed_objects = {}  # the keys built by the check: build the data afresh
        return loader.construct_document(root)
    finally:
        loader.dispose()


_INT_TAG, _FLOAT_TAG = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"
# YAML 1.2 core schema, not PyYAML's YAML 1.1: 010 is ten (1.1: octal 8), 12:30 is text (1.1:
# base 60, 750), 1_000 is text; 1e2 and 1.2e2 are numbers (1.1 needs a dot and a signed
# exponent). Octal and hex only with 0o / 0x. A scalar these do not match stays a string, which
# the schema then refuses where a number is expected, naming the key.
_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9]+[eE][-+]?[0-9]+
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X)
_BOOL_TAG = "tag:yaml.org,2002:bool"
# YAML 1.2 core booleans: true and false only. YAML 1.1 also reads yes/no/on/off (and y/n in
# some readers) as booleans, so `name: no` became False; here they are text, and a key that
# wants a boolean refuses them by name (model.schema.Flag).
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
# the number and boolean resolvers replaced in place: the other implicit types, and their
# order, unchanged
_UniqueKeyLoader.yaml_implicit_resolvers = {
    first: [(tag, {_FLOAT_TAG: _FLOAT, _INT_TAG: _INT, _BOOL_TAG: _BOOL}.get(tag, rx))
            for tag, rx in resolvers]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
for _first in "0123456789-+.":  # a first character 1.1 resolved differently (".5", "-.5")
    _resolvers = _UniqueKeyLoader.yaml_implicit_resolvers.setdefault(_first, [])
    for _tag, _rx in ((_INT_TAG, _INT), (_FLOAT_TAG, _FLOAT)):
        if _tag not in [t for t, _ in _resolvers]:
            _resolvers.append((_tag, _rx))


def _construct_int(loader, node):
    text = loader.construct_scalar(node)
    try:
        if text.startswith(("0o", "0x")):
            return int(text[2:], 8 if text[1] == "o" else 16)
        return int(text, 10)
    except ValueError:  # beyond Python's int-from-text digit limit (4300 digits)
        raise yaml.constructor.ConstructorError(
            None, None, f"a number written with {len(text)} digits: expected a finite number",
            node.start_mark) from None


_UniqueKeyLoader.add_constructor(_INT_TAG, _construct_int)


STDIN = "-"  # the problem file name that reads standard input


def source_label(path) -> str:
    """How messages name the problem file ('<stdin>' for `-`)."""
    return "<stdin>" if str(path) == STDIN else str(path)


def read_yaml(path: Path) -> dict:
    file = source_label(path)
    try:
        text = sys.stdin.read() if str(path) == STDIN else path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemError(file, "(file)", file, f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ProblemError(file, "(file)", f"byte {exc.start}",
                           "expected a UTF-8 text (YAML) file") from None
    return parse_yaml(text, file)


def parse_yaml(text: str, file: str) -> dict:
    """YAML text (of the file named `file`, for messages) → the top-level mapping."""
    try:
        data = _load_text(text)
    except RecursionError:  # PyYAML without libyaml composes recursively
        raise ProblemError(file, "(YAML)", "(nesting)", f"is not valid YAML: nested deeper "
                           f"than {MAX_DEPTH} levels (a problem file needs about 5)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(YAML)"
        problem = getattr(exc, "problem", None) or str(exc)
        lines = text.splitlines()
        source = lines[mark.line].strip() if mark and mark.line < len(lines) else "(end of file)"
        raise ProblemError(file, where, source, f"is not valid YAML: {problem}") from None
    if not isinstance(data, dict):
        raise ProblemError(file, "(top level)", data, "expected a mapping of keys")
    return data


# ------------------------------------------------------------------------------ validation


def _loc_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _model_at(cls: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """Walk the schema along a pydantic error location to the model holding its last key
    (through optional sections, lists and mappings: `excitation` is `ExcitationSpec | None`)."""
    current: Any = cls
    for part in loc:
        current = _step(current, part)
        if current is None:
            return None
    current = _unwrap(current)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _unwrap(tp: Any) -> Any:
    """The type inside Optional / a union holding one model / Annotated."""
    while True:
        origin = typing.get_origin(tp)
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if origin in (typing.Union, types.UnionType):
            args = [typing.get_args(a)[0] if typing.get_origin(a) is typing.Annotated else a
                    for a in args]  # tagged branches (a discriminated union)
            models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
            tp = models[0] if models else (args[0] if args else None)
        elif origin is typing.Annotated:
            tp = args[0]
        else:
            return tp


def _step(tp: Any, part: Any) -> Any:
    """The type at key or index `part` of a value of type `tp` (None if there is none)."""
    tp = _unwrap(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        field = tp.model_fields.get(part) if isinstance(part, str) else None
        return field.annotation if field else None
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is dict:
        return args[1]
    if origin is tuple and args and isinstance(part, int):
        return args[0] if len(args) == 2 and args[1] is Ellipsis else args[min(part, len(args) - 1)]
    return None


def _unknown_key_message(key: Any, owner: type[BaseModel] | None) -> str:
    """'unknown key; did you mean …? allowed keys: …' for a key the model `owner` lacks."""
    if owner is None:  # not reached for any key path of ProblemSpec (tests walk them all)
        return "unknown key; allowed keys: see `mountopt schema`"
    allowed = list(owner.model_fields)
    close = closest_name(key, allowed)
    hint = f"did you mean {close!r}? " if close else ""
    return f"unknown key; {hint}allowed keys: {', '.join(allowed)}"


def _closest_branch(errors: list[dict]) -> list[dict]:
    """Of a union's branches (a 3×3 tensor or a 3-vector), keep the errors of the one the input
    came closest to (fewest errors): [5, .nan, 4] is a 3-vector with one bad entry, not a
    tensor whose three rows are not lists."""
    def branch(err):
        loc = err["loc"]
        for i, p in enumerate(loc):
            if isinstance(p, str) and "[" in p:
                return loc[:i], p
        return None, None

    count: dict = {}
    for err in errors:
        owner, tag = branch(err)
        if tag is not None:
            count.setdefault(owner, {}).setdefault(tag, 0)
            count[owner][tag] += 1
    best = {owner: min(tags, key=tags.get) for owner, tags in count.items()}
    keep = []
    for err in errors:
        owner, tag = branch(err)
        if tag is None or best[owner] == tag:
            keep.append(err)
    return keep


def _pydantic_errors(file: str, exc: ValidationError, root: type[BaseModel] | None = None
                     ) -> list[ProblemError]:
    """One ProblemError per defect pydantic found validating `root` (default ProblemSpec)."""
    root = root or ProblemSpec
    out = []
    for err in _closest_branch(exc.errors()):
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        # drop union-branch tags pydantic inserts (e.g. 'tuple[float, float, float]')
        loc = tuple(p for p in loc if not (isinstance(p, str) and "[" in p))
        path = _loc_path(loc)
        value = err.get("input")
        if err["type"] == "extra_forbidden":
            owner = _model_at(root, loc[:-1])
            out.append(ProblemError(file, path, loc[-1], _unknown_key_message(loc[-1], owner)))
        elif err["type"] == "missing" and loc and isinstance(loc[-1], int):
            # a list shorter than its tuple ([1, 2] for a 3-vector): not a missing key
            out.append(ProblemError(file, _loc_path(loc[:-1]), value,
                                    f"too few values: item [{loc[-1]}] is missing"))
        elif err["type"] == "missing":
            out.append(ProblemError(file, path, "(missing)", "required key is missing"))
        elif err["type"] == "too_long":
            ctx = err.get("ctx") or {}
            out.append(ProblemError(file, path, value, f"expected at most {ctx.get('max_length')} "
                                    f"values, got {ctx.get('actual_length')}"))
        else:
            out.append(ProblemError(file, path, value,
                                    _expected(err["msg"].removeprefix("Value error, "))))
    # one message per key path: union branches repeat the same defect; an unknown key first
    # (a misspelt key also makes the intended one "missing")
    unique, seen = [], set()
    for e in sorted(out, key=lambda e: not e.expected.startswith("unknown key")):
        if e.path not in seen:
            unique.append(e)
            seen.add(e.path)
    return unique


def _expected(msg: str) -> str:
    """pydantic's 'Input should be greater than 0' → 'expected a value greater than 0'; the
    schema's validators give the expectation alone ('a finite number, got nan')."""
    if msg.startswith("Input should be "):
        rest = msg.removeprefix("Input should be ")
        rest = rest.replace("a valid tuple", "a list").replace("a valid dictionary", "a mapping")
        rest = re.sub(r" or instance of \w+$", "", rest)  # a model's name means nothing in YAML
        return "expected " + ("a value " + rest if rest.startswith(("greater", "less")) else rest)
    if msg.startswith("expected "):  # already phrased as an expectation: never say it twice
        return msg
    return f"expected {msg[0].lower()}{msg[1:]}"


def _semantic_errors(file: str, spec: ProblemSpec) -> list[ProblemError]:
    errs: list[ProblemError] = []
    for name, b in spec.bodies.items():
        path = f"bodies.{name}"
        errs += _mass_errors(file, path, b) or _inertia_errors(file, path, b)
    errs += _engine_errors(file, spec)
    for name, e in spec.elements.items():
        errs += _element_errors(file, f"elements.{name}", e, spec)
    errs += _reference_errors(file, spec)
    errs += _variable_rate_errors(file, spec)
    errs += _objective_errors(file, spec)
    errs += _tolerance_errors(file, spec)
    errs += _calibration_errors(file, spec)
    errs += _dynamic_errors(file, spec)
    from mountopt.model.shared_parts import shared_errors

    errs += shared_errors(file, spec)
    return errs


def _dynamic_errors(file: str, spec: ProblemSpec) -> list[ProblemError]:
    """Mode superposition assumes constant rates: with a dynamic table only the direct solve
    (K*(ω) at each frequency) is exact."""
    dyn = [n for n, e in spec.elements.items() if e.dynamic is not None]
    if dyn and spec.damping.method == "modal":
        return [ProblemError(file, "damping.method", "modal",
                             "expected direct or auto: elements " + ", ".join(dyn) + " have "
                             "frequency-dependent rates (dynamic), which mode superposition "
                             "on fixed modes does not represent")]
    return []


def written_value(spec: ProblemSpec, par) -> float:
    """The value the file gives a calibration parameter (its unit; the inertia factor is 1)."""
    from mountopt.model.schema import LOCAL_AXIS_INDEX, POINT_COORDINATES

    if par.kind == "rate":
        return float(spec.elements[par.element].rates_n_per_mm[LOCAL_AXIS_INDEX[par.axis]])
    if par.kind == "point":
        return float(spec.elements[par.element].point_mm[POINT_COORDINATES.index(par.point)])
    body = spec.bodies[par.body]
    if par.kind == "mass":
        return float(body.mass_kg)
    if par.kind == "cg":
        return float(body.cg_mm[POINT_COORDINATES.index(par.quantity[-1])])
    if par.kind == "inertia":
        return 1.0
    i, j = (POINT_COORDINATES.index(c) for c in par.quantity[-2:])
    raw = np.array(body.inertia_kg_m2, dtype=float)
    return float(raw[i, j] if raw.ndim == 2 else (raw[i] if i == j else 0.0))


def _calibration_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    """Each calibration parameter names a declared element or body, and the file's value of
    it (where the fit starts) lies within its bounds."""
    if spec.calibration is None:
        return []
    errs = []
    for i, par in enumerate(spec.calibration.parameters):
        path = f"calibration.parameters[{i}]"
        if par.element is not None and par.element not in spec.elements:
            errs.append(ProblemError(file, f"{path}.element", par.element,
                                     f"expected an element name {_names(spec.elements)}"))
            continue
        if par.body is not None and par.body not in spec.bodies:
            errs.append(ProblemError(file, f"{path}.body", par.body,
                                     f"expected a body name {_names(spec.bodies)}"))
            continue
        if par.kind == "rate" and par.bounds[1] > MAX_PLAUSIBLE_RATE_N_PER_MM:
            errs.append(_too_stiff(file, f"{path}.upper_n_per_mm", par.bounds[1]))
            continue
        lo, hi = par.bounds
        value = written_value(spec, par)
        if not lo <= value <= hi:
            keys = " and ".join(k for k in type(par).model_fields
                                if k.startswith(("lower", "upper")) and getattr(par, k) is not None)
            errs.append(ProblemError(file, path, par.name,
                                     f"the file's value {value:g} lies outside the bounds "
                                     f"[{lo:g}, {hi:g}] ({keys}); the fit starts at the file's "
                                     "value: widen the bounds or change the value"))
    return errs


# what each objective term is computed from (every declared term is, whatever its weight)
_OBJECTIVE_NEEDS = {"dsr_idle": ("dsr", "excitation"), "dsr_band": ("dsr", "excitation"),
                    "mount_force_peak": ("excitation",),
                    "mount_force_sum": ("excitation",), "deflection_total": ("load_cases",),
                    "deflection_max": ("load_cases",)}


def _objective_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    """An objective term needs the sections it is computed from (a dsr_idle objective without
    a `dsr:` point would fail inside the solver)."""
    if spec.design is None:
        return []
    errs = []
    for term in spec.design.objective:
        missing = [s for s in _OBJECTIVE_NEEDS.get(term, ()) if getattr(spec, s) is None]
        if missing:
            errs.append(ProblemError(file, f"design.objective.{term}",
                                     spec.design.objective[term],
                                     f"needs a `{'`, `'.join(f'{m}:' for m in missing)}` "
                                     f"section (the term is computed from it); declare it or "
                                     "use another term"))
    if "dsr_band" in spec.design.objective and spec.excitation is not None:
        errs += _dsr_band_errors(file, spec)
    return errs


def _dsr_band_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    """dsr_band needs exactly one statement of its band: the conditions, its own rpm, or the
    idle band of the tolerances."""
    own = spec.design.dsr_band_rpm
    conditions = spec.excitation.conditions
    tol = spec.tolerances
    if own is not None and conditions:
        return [ProblemError(file, "design.objective.dsr_band.rpm", list(own),
                             "expected the band in one place: the file declares "
                             "excitation.conditions, whose bands the term is the worst over; "
                             "leave out rpm here or the conditions")]
    if own is None and not conditions and (tol is None or tol.idle_rpm_band <= 0):
        return [ProblemError(file, "design.objective.dsr_band", spec.design.objective["dsr_band"],
                             "expected a speed band to take the worst DSR over: "
                             "{weight: w, rpm: [low, high]}, excitation.conditions, or "
                             "tolerances.idle_rpm_band (± rpm around the idle)")]
    return []


def _tolerance_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    """Names under tolerances: exist; an idle band needs an idle speed it stays above zero of."""
    tol = spec.tolerances
    if tol is None:
        return []
    errs = []
    for name in tol.elements:
        if name not in spec.elements:
            errs.append(ProblemError(file, f"tolerances.elements.{name}", name,
                                     f"expected an element name {_names(spec.elements)}"))
    for name in tol.bodies:
        if name not in spec.bodies:
            errs.append(ProblemError(file, f"tolerances.bodies.{name}", name,
                                     f"expected a body name {_names(spec.bodies)}"))
    if tol.idle_rpm_band > 0:
        if spec.excitation is None:
            errs.append(ProblemError(file, "tolerances.idle_rpm_band", tol.idle_rpm_band,
                                     "expected an excitation: section with idle_rpm (the band "
                                     "is ± rpm around it)"))
        elif tol.idle_rpm_band >= spec.excitation.idle_rpm:
            errs.append(ProblemError(file, "tolerances.idle_rpm_band", tol.idle_rpm_band,
                                     f"expected a band below the idle speed "
                                     f"({spec.excitation.idle_rpm:g} rpm): ± band around it"))
    return errs


def _variable_rate_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    """Variable bounds and starts get the element rates' N/m check: a bound of 1e5 "N/mm" lets
    the optimiser reach a rate the element itself could not be declared with."""
    if spec.design is None:
        return []
    errs = []
    for i, v in enumerate(spec.design.variables):
        for key in ("lower_n_per_mm", "upper_n_per_mm", "start_n_per_mm"):
            value = getattr(v, key)
            if value is not None and value > MAX_PLAUSIBLE_RATE_N_PER_MM:
                errs.append(_too_stiff(file, f"design.variables[{i}].{key}", value))
    return errs


def _too_stiff(file, key: str, value) -> ProblemError:
    return ProblemError(file, key, value,
                        f"implausibly stiff (above {MAX_PLAUSIBLE_RATE_N_PER_MM:g} N/mm, stiffer "
                        "than a steel bush): expected N/mm (was it written in N/m?)")


def inertia_tensor(b) -> np.ndarray:
    """The 3×3 tensor (tensor-sign entries) from a BodySpec's inertia entry."""
    raw = np.array(b.inertia_kg_m2, dtype=float)
    tensor = np.diag(raw) if raw.ndim == 1 else raw
    if b.inertia_convention == "products":
        tensor = np.diag(np.diag(tensor)) - (tensor - np.diag(np.diag(tensor)))
    return tensor


def _mass_errors(file, path, b) -> list[ProblemError]:
    if b.mass_kg > MAX_PLAUSIBLE_MASS_KG:
        return [ProblemError(file, f"{path}.mass_kg", b.mass_kg,
                             f"expected a mass in kg of at most {MAX_PLAUSIBLE_MASS_KG:g} "
                             f"({MAX_PLAUSIBLE_MASS_KG / 1e3:g} t): check the value and unit")]
    return []


def _engines(spec: ProblemSpec) -> list[tuple[str, object]]:
    """(key, engine spec) of the file's engine and of every condition's own engine."""
    ex = spec.excitation
    if ex is None:
        return []
    out = [("excitation.engine", ex.engine)] if ex.engine is not None else []
    return out + [(f"excitation.conditions[{i}].engine", c.engine)
                  for i, c in enumerate(ex.conditions) if c.engine is not None]


def _engine_errors(file, spec: ProblemSpec) -> list[ProblemError]:
    return [ProblemError(file, f"{key}.conrod_length_mm", engine.conrod_length_mm,
                         f"expected a connecting rod longer than the crank radius "
                         f"({engine.crank_radius_mm:g} mm): a shorter one cannot follow "
                         "the crank round (typically 3-4 × the crank radius)")
            for key, engine in _engines(spec)
            if engine.conrod_length_mm <= engine.crank_radius_mm]


def _inertia_errors(file, path, b) -> list[ProblemError]:
    t = inertia_tensor(b)
    key = f"{path}.inertia_kg_m2"
    if not np.allclose(t, t.T, rtol=1e-9, atol=1e-12):
        return [ProblemError(file, key, t.tolist(), "expected a symmetric 3×3 tensor")]
    eig = np.linalg.eigvalsh(t)
    if eig.min() <= 0:
        return [ProblemError(file, key, t.tolist(),
                             f"expected a positive definite tensor (eigenvalues {eig.round(6)}); "
                             "check the sign convention of the products of inertia")]
    if math.sqrt(eig.max() / b.mass_kg) > MAX_GYRATION_RADIUS_M:
        return [ProblemError(file, key, t.tolist(),
                             f"radius of gyration {math.sqrt(eig.max() / b.mass_kg):.3g} m is "
                             "implausible: expected kg·m² (was it written in kg·mm²?)")]
    return []


def _element_errors(file, path, e: ElementSpec, spec: ProblemSpec) -> list[ProblemError]:
    errs = []
    if e.body not in spec.bodies:  # `to` may be ground, `body` may not
        errs.append(ProblemError(file, f"{path}.body", e.body,
                                 f"expected a body name {_names(spec.bodies)}; the fixed "
                                 "base is written as `to: ground`"))
    if e.to != "ground" and e.to not in spec.bodies:
        errs.append(ProblemError(file, f"{path}.to", e.to,
                                 f"expected a body name {_names(spec.bodies)} or ground"))
    if e.body == e.to:
        errs.append(ProblemError(file, f"{path}.to", e.to, "expected a different body than `body`"))
    for j, k in enumerate(e.rates_n_per_mm):
        if k > MAX_PLAUSIBLE_RATE_N_PER_MM:
            errs.append(_too_stiff(file, f"{path}.rates_n_per_mm[{j}]", k))
    if errs:
        return errs
    ends = [spec.bodies[n] for n in (e.body, e.to) if n != "ground"]
    dist = units.mm(min(math.dist(e.point_mm, b.cg_mm) for b in ends))
    if dist > MAX_POINT_DISTANCE_M:
        errs.append(ProblemError(file, f"{path}.point_mm", list(e.point_mm),
                                 f"is {dist:.2f} m from the CG of every body it joins; expected "
                                 f"within {MAX_POINT_DISTANCE_M:g} m (mm, not another unit?)"))
    return errs


def _reference_errors(file: str, spec: ProblemSpec) -> list[ProblemError]:
    errs = []
    bodies = spec.bodies
    if spec.excitation and spec.excitation.body not in bodies:
        errs.append(ProblemError(file, "excitation.body", spec.excitation.body,
                                 f"expected a body name {_names(bodies)}"))
    if spec.dsr and spec.dsr.body not in bodies:
        errs.append(ProblemError(file, "dsr.body", spec.dsr.body,
                                 f"expected a body name {_names(bodies)}"))
    if spec.dsr and spec.dsr.body in bodies:
        dist = units.mm(math.dist(spec.dsr.point_mm, bodies[spec.dsr.body].cg_mm))
        if dist > MAX_POINT_DISTANCE_M:
            errs.append(ProblemError(file, "dsr.point_mm", list(spec.dsr.point_mm),
                                     f"is {dist:.2f} m from the CG of body {spec.dsr.body!r}; "
                                     f"expected within {MAX_POINT_DISTANCE_M:g} m (mm, not "
                                     "another unit?)"))
    ex = spec.excitation
    for key, engine in _engines(spec) if ex and ex.body in bodies else ():
        axis = bodies[ex.body].crank_axis
        if axis is None:
            errs.append(ProblemError(file, f"bodies.{ex.body}.crank_axis", None,
                                     "expected the crank axis direction of the excited body "
                                     f"({key} derives its orders from it)"))
            break
        if not np.any(engine.cylinder_axis) or np.linalg.norm(
                np.cross(_unit(axis), _unit(engine.cylinder_axis))) < 1e-6:
            errs.append(ProblemError(file, f"{key}.cylinder_axis", list(engine.cylinder_axis),
                                     "expected a non-zero bore direction not parallel to the "
                                     "crank axis "
                                     f"{list(axis)}"))
    lc = spec.load_cases
    if lc and lc.body in bodies and bodies[lc.body].crank_axis is None:
        for name, case in lc.cases.items():
            if case.torque_n_m:
                errs.append(ProblemError(file, f"load_cases.cases.{name}.torque_n_m",
                                         case.torque_n_m,
                                         f"expected body {lc.body!r} to declare a crank_axis "
                                         "(the torque reaction acts about it)"))
    if lc:
        errs += _combine_cycles(file, lc)
        if lc.body not in bodies:
            errs.append(ProblemError(file, "load_cases.body", lc.body,
                                     f"expected a body name {_names(bodies)}"))
        for name, case in lc.cases.items():
            for j, other in enumerate(case.combine):
                if other not in lc.cases or other == name:
                    errs.append(ProblemError(file, f"load_cases.cases.{name}.combine[{j}]", other,
                                             f"expected another load case {_names(lc.cases)}"))
        for j, lim in enumerate(lc.limits):
            if lim.element not in spec.elements:
                errs.append(ProblemError(file, f"load_cases.limits[{j}].element", lim.element,
                                         f"expected an element name {_names(spec.elements)}"))
            for c in lim.load_cases or ():
                if c not in lc.cases:
                    errs.append(ProblemError(file, f"load_cases.limits[{j}].load_cases", c,
                                             f"expected a load case {_names(lc.cases)}"))
    return errs


def _names(names) -> str:
    """'(a, b, c)', the names an entry may take; '(none is declared)' for an empty section."""
    return f"({', '.join(names)})" if names else "(none is declared)"


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _combine_cycles(file: str, lc) -> list[ProblemError]:
    """A load case that combines itself through other cases (a → b → a) has no total."""
    errs, reported = [], set()
    for start in lc.cases:
        stack = [(start, (start,))]
        while stack:
            name, path = stack.pop()
            for other in lc.cases[name].combine if name in lc.cases else ():
                if other == start and len(path) > 1 and start not in reported:
                    reported.update(path)
                    errs.append(ProblemError(file, f"load_cases.cases.{start}.combine",
                                             " -> ".join((*path, start)),
                                             "expected combinations without a cycle"))
                elif other not in path and other in lc.cases:
                    stack.append((other, (*path, other)))
    return errs


# ------------------------------------------------------------------------------ SI system


def to_system(spec: ProblemSpec, name: str) -> System:
    """The SI model of a validated spec (the one place engineering units become SI)."""
    eta_global = spec.damping.loss_factor or 0.0
    bodies = tuple(
        Body(
            name=n,
            mass=b.mass_kg,
            cg=tuple(units.mm(c) for c in b.cg_mm),
            inertia=tuple(tuple(r) for r in inertia_tensor(b).tolist()),
            dofs=tuple(b.dofs),
            free=b.free,
            crank_axis=b.crank_axis,
        )
        for n, b in spec.bodies.items()
    )
    elements = tuple(
        Element(
            name=n,
            body_a=e.body,
            body_b=None if e.to == "ground" else e.to,
            point=tuple(units.mm(c) for c in e.point_mm),
            rates=tuple(units.rate(k) for k in e.rates_n_per_mm),
            angles=tuple(units.rad(a) for a in e.angles_deg),
            damping=tuple(units.damping(c) for c in e.damping_n_s_per_mm),
            loss_factor=e.loss_factor if e.loss_factor is not None else eta_global,
            kind=e.kind,
            dynamic=DynamicRates.from_spec(e.dynamic) if e.dynamic is not None else None,
        )
        for n, e in spec.elements.items()
    )
    return System(bodies, elements, name)


@dataclass(frozen=True)
class Problem:
    """A validated problem: its file, the typed spec (engineering units) and the SI system."""

    path: Path
    name: str
    spec: ProblemSpec
    system: System
    raw: dict
    # SI excitation, seat rail, damping and load cases: built once at load
    inputs: Inputs | None = field(default=None, compare=False)
    # the `tolerances:` section in SI fractions, built once at load; None without the section
    tolerances: Tolerances | None = field(default=None, compare=False)
    # `design.catalogue` read and validated at load (model.catalogue); None without one
    catalogue: Any = field(default=None, compare=False)
    # the variant of a file with `variants:` this problem is (model.variants), else None
    variant: str | None = field(default=None, compare=False)

    def __post_init__(self):
        # a new design keeps them (dataclasses.replace passes them on); another spec or other
        # bodies (the excitation, masses and load cases they hold) build their own
        if self.inputs is None or not self.inputs.built_from(self.spec, self.system):
            object.__setattr__(self, "inputs", build_inputs(self.spec, self.system, self.error))

    @property
    def excitation_hz(self) -> float | None:
        ex = self.spec.excitation
        return units.rpm_to_hz(ex.idle_rpm, ex.order) if ex else None

    def error(self, path: str, value: Any, expected: str) -> ProblemError:
        return ProblemError(source_label(self.path), path, value, expected)

    def with_design(self, design, name: str | None = None) -> Problem:
        """This problem with a design applied: `design.rates` ('<element>.<axis>' → N/mm),
        `design.positions` and `design.angles` (element → mm / deg vectors), e.g. a
        `mountopt.Design`. Rates the problem links to a rate the design sets follow their
        links; each rate variable the design sets starts at its value (clamped to its box),
        so a solve of the result starts there. `name` renames the problem (its results then
        go to their own folder). The file itself is never touched."""
        data = _with_design_data(self, design)
        if name is not None:
            data["name"] = name
        return from_dict(data, str(self.path))


DESIGN_DECIMALS = 6  # a design's values as written in a problem file (N/mm, mm, deg)


def _with_design_data(problem: Problem, design) -> dict:
    """The problem's data (a copy) with the design's values in it."""
    import copy

    from mountopt.model.system import LOCAL_AXES

    design = _as_design(design)
    data = copy.deepcopy(problem.raw)
    elements = data["elements"]
    for key, value in design.rates.items():
        _check_rate(problem, key, value)
    rates = _with_links(problem.spec, dict(design.rates))
    new: dict[str, list] = {}
    for key, value in rates.items():
        element, _, axis = key.partition(".")
        if element not in elements or axis not in LOCAL_AXES:
            raise problem.error("design.rates", key,
                                "expected '<element>.<axis>' of a declared element, axis u, v "
                                "or w; elements: " + _names(list(elements)))
        vec = new.setdefault(element, list(elements[element]["rates_n_per_mm"]))
        vec[LOCAL_AXES.index(axis)] = round(float(value), DESIGN_DECIMALS)
    for element, vec in new.items():
        if not np.allclose(vec, elements[element]["rates_n_per_mm"], rtol=1e-9):
            elements[element]["rates_n_per_mm"] = vec
    for kind, key in (("positions", "point_mm"), ("angles", "angles_deg")):
        for element, values in getattr(design, kind, {}).items():
            if element not in elements:
                raise problem.error(f"design.{kind}", element,
                                    "expected a declared element: " + _names(list(elements)))
            elements[element][key] = [round(float(v), DESIGN_DECIMALS) for v in values]
    for var in (data.get("design") or {}).get("variables", []):
        name = f"{var['element']}.{var['axis']}"
        if name in rates:  # a shared part's other variables start where its leader does
            value = min(max(float(rates[name]), var["lower_n_per_mm"]),
                        var["upper_n_per_mm"])
            var["start_n_per_mm"] = round(value, DESIGN_DECIMALS)
    return data


class _Rates:
    """A plain mapping given to `with_design`: its rates, no geometry."""

    def __init__(self, rates):
        self.rates, self.positions, self.angles = dict(rates), {}, {}


def _as_design(design):
    """A design (anything with `rates`, optionally `positions`/`angles`), or a plain mapping
    '<element>.<axis>' → N/mm taken as its rates; anything else is a TypeError."""
    from collections.abc import Mapping

    if isinstance(design, Mapping):
        return _Rates(design)
    if not isinstance(getattr(design, "rates", None), Mapping):
        raise TypeError(f"with_design: design is a {type(design).__name__}; expected a "
                        "mountopt.Design or a mapping '<element>.<axis>' → rate (N/mm)")
    return design


def _check_rate(problem, key, value) -> None:
    if not isinstance(key, str):
        raise TypeError(f"with_design: design.rates key {key!r} is a {type(key).__name__}; "
                        "expected '<element>.<axis>' (str)")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"with_design: design.rates[{key!r}] = {value!r} is a "
                        f"{type(value).__name__}; expected a rate in N/mm (a number)")
    if not (math.isfinite(value) and value > 0):
        raise problem.error(f"design.rates.{key}", value, "expected a rate in N/mm > 0")


def _with_links(spec: ProblemSpec, rates: dict[str, float]) -> dict[str, float]:
    """The rates with every rate linked to one of them (design.links, chains followed)."""
    from mountopt.model.shared_parts import shared_rates

    links = [p for link in (spec.design.links if spec.design is not None else ())
             for p in link.pairs()] + [p[:3] for p in shared_rates(spec)[0]]
    changed = True
    while changed:  # a chain a ← b ← c resolves in at most len(links) passes
        changed = False
        for target, source, ratio in links:
            if source in rates and target not in rates:
                rates[target] = ratio * rates[source]
                changed = True
    return rates


def validate_model(root: type[BaseModel], data: Any, file: str):
    """`data` validated as `root`; every defect a ProblemError (ProblemErrors if several)."""
    try:
        return root.model_validate(data)
    except ValidationError as exc:
        errs = _pydantic_errors(file, exc, root)
        raise (errs[0] if len(errs) == 1 else ProblemErrors(errs)) from None


def validate(data: dict, file: str = "<problem>") -> ProblemSpec:
    spec = validate_model(ProblemSpec, data, file)
    errs = _semantic_errors(file, spec)
    if errs:
        raise errs[0] if len(errs) == 1 else ProblemErrors(errs)
    return spec


def load_problem(path: str | Path, variant: str | None = None) -> Problem:
    """The problem file at `path`; `-` reads standard input (named `stdin` without `name:`).
    A file with `variants:` gives the one named `variant` (model.variants)."""
    path = Path(path)
    data = read_yaml(path)
    if "variants" in data or variant is not None:
        return _one_variant(data, source_label(path), path, variant)
    spec = validate(data, source_label(path))
    name = spec.name or ("stdin" if str(path) == STDIN else path.stem)
    return _problem(path, name, spec, data)


def from_dict(data: dict, file: str = "<problem>", variant: str | None = None) -> Problem:
    if "variants" in data or variant is not None:
        return _one_variant(data, file, Path(file), variant)
    spec = validate(data, file)
    name = spec.name or Path(file).stem
    return _problem(Path(file), name, spec, data)


def _one_variant(data: dict, file: str, path: Path, variant: str | None) -> Problem:
    from mountopt.model.variants import choose_variant_error, load_variants

    if "variants" not in data:
        raise ProblemError(file, "--variant", variant, "the file declares no `variants:`")
    variants = load_variants(data, file, path)
    if variant is None:
        raise choose_variant_error(file, variants.names)
    return variants.variant(variant)


def _problem(path: Path, name: str, spec: ProblemSpec, data: dict,
             variant: str | None = None) -> Problem:
    system = to_system(spec, name)
    tol = build_tolerances(spec.tolerances, system) if spec.tolerances else None
    from mountopt.model.catalogue import build_catalogue

    return Problem(path, name, spec, system, data, tolerances=tol,
                   catalogue=build_catalogue(spec, path, source_label(path)), variant=variant)
