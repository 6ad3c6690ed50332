"""Variants of one vehicle in one problem file (`variants:`), validated once, at load.

Each entry is a `name` plus overrides of the file's top-level keys, deep-merged onto the rest
of the file: mappings merge key by key, lists and scalars replace (a list is one value: a
3-vector or a list of limits is written whole). Every merged variant is validated as a whole
problem; a defect is reported as `file: variants[i] (name): key: value: expected`, or once
without the variant when every variant has it (a defect of the shared part of the file).

One design serves every variant, so a variant may not override what defines the design: the
design variables, links, shared parts, geometry variables and the variants objective, nor the
rates of an element a design variable sets.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

from mountopt.model.problem import (
    Problem,
    ProblemError,
    ProblemErrors,
    _problem,
    source_label,
    validate,
)
from mountopt.model.schema import PLAIN_NAME, ProblemSpec, VariantSpec, closest_name

# design keys every variant shares (one design for all)
FIXED_DESIGN_KEYS = ("variables", "links", "shared", "positions", "angles",
                     "variants_objective", "variant_weights")
OVERRIDABLE = tuple(k for k in ProblemSpec.model_fields if k not in ("name", "variants"))
VARIANT_KEYS = list(VariantSpec.model_fields)  # name, then the keys a variant overrides


def deep_merge(base, overrides):
    """`overrides` merged onto a copy of `base`: mappings key by key (recursively), anything
    else (lists, scalars) replaced whole. Neither argument is modified."""
    if isinstance(base, dict) and isinstance(overrides, dict):
        out = copy.deepcopy(base)
        for key, value in overrides.items():
            out[key] = deep_merge(base[key], value) if key in base else copy.deepcopy(value)
        return out
    return copy.deepcopy(overrides)


def has_variants(data) -> bool:
    return isinstance(data, dict) and "variants" in data


@dataclass(frozen=True)
class Variant:
    name: str
    problem: Problem
    overrides: dict  # the entry's own keys (without `name`)


@dataclass(frozen=True)
class VariantSet:
    """A problem file with variants: the file's data and each variant as a Problem."""

    path: Path
    name: str  # the file's problem name (results folder)
    raw: dict  # the file as read (with `variants:`)
    variants: tuple[Variant, ...]

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variants]

    def variant(self, name: str) -> Problem:
        for v in self.variants:
            if v.name == name:
                return v.problem
        raise unknown_variant(source_label(self.path), name, self.names)

    @property
    def common(self) -> dict:
        """The file's data without `variants:` (what every variant merges onto)."""
        return {k: v for k, v in self.raw.items() if k != "variants"}


def unknown_variant(file: str, name, names: list[str]) -> ProblemError:
    close = closest_name(str(name), names)
    hint = f"did you mean {close!r}? " if close else ""
    return ProblemError(file, "--variant", name,
                        f"unknown variant; {hint}the file declares {', '.join(names)}")


def choose_variant_error(file: str, names: list[str]) -> ProblemError:
    return ProblemError(file, "variants", ", ".join(names),
                        "this file declares variants: choose one (--variant NAME on the command "
                        "line, variant=NAME in the API); `mountopt solve` without --variant "
                        "finds one design for all of them")


def load_variants(data: dict, file: str, path: Path) -> VariantSet:
    """Every variant of the file's data, each validated as a whole problem."""
    entries = _entries(data, file)
    common = {k: v for k, v in data.items() if k != "variants"}
    problems, errors = [], []
    for i, (name, overrides) in enumerate(entries):
        _check_design_overrides(file, i, name, overrides, common)
        merged = deep_merge(common, overrides)
        try:
            spec = validate(merged, file)
        except (ProblemError, ProblemErrors) as exc:
            errors.append((i, name, exc.errors if isinstance(exc, ProblemErrors) else [exc]))
            continue
        problems.append((i, name, spec, merged, overrides))
    if errors:
        raise _variant_errors(file, errors, len(entries))
    base_name = (data.get("name") if isinstance(data.get("name"), str) else None) \
        or ("stdin" if file == "<stdin>" else Path(file).stem)
    out = []
    for _i, name, spec, merged, overrides in problems:
        problem = _problem(path, f"{base_name}.{name}", spec, merged, variant=name)
        out.append(Variant(name, problem, overrides))
    _check_weights(file, out)
    return VariantSet(path, base_name, data, tuple(out))


def _where(i: int, name: str) -> str:
    return f"variants[{i}] ({name})"


def _entries(data: dict, file: str) -> list[tuple[str, dict]]:
    """(name, overrides) of each entry; the entries' own form checked here."""
    entries = data["variants"]
    if not isinstance(entries, list) or not entries:
        raise ProblemError(file, "variants", entries,
                           "expected a non-empty list of {name: ..., overrides}")
    out, seen = [], {}
    for i, entry in enumerate(entries):
        path = f"variants[{i}]"
        if not isinstance(entry, dict):
            raise ProblemError(file, path, entry, "expected a mapping with `name` and the "
                               "keys it overrides")
        name = entry.get("name")
        named = isinstance(name, str) and PLAIN_NAME.fullmatch(name)
        for key in entry:
            if key != "name" and key not in OVERRIDABLE:
                close = closest_name(str(key), VARIANT_KEYS)
                hint = f"did you mean {close!r}? " if close else ""
                raise ProblemError(file, f"{_where(i, name)}: {key}" if named else
                                   f"{path}.{key}", key,
                                   f"unknown key; {hint}allowed keys: "
                                   + ", ".join(VARIANT_KEYS))
        if not named:
            raise ProblemError(file, f"{path}.name", "(missing)" if name is None else name,
                               "expected a plain name (letters, digits, '_', '-', '.')")
        if name in seen:
            raise ProblemError(file, f"{path}.name", name,
                               f"expected a name of its own (variants[{seen[name]}] has it)")
        seen[name] = i
        out.append((name, {k: v for k, v in entry.items() if k != "name"}))
    return out


def _variant_errors(file: str, errors: list, count: int):
    """Each defect once: a defect every variant has is the shared part's (no variant named),
    any other names its variant."""
    def key(e):
        return (e.path, repr(e.value), e.expected)

    per_variant = [{key(e) for e in errs} for _, _, errs in errors]
    shared = set.intersection(*per_variant) if len(errors) == count else set()
    out, told = [], set()
    for i, name, errs in errors:
        for e in errs:
            if key(e) in shared:
                if key(e) not in told:
                    told.add(key(e))
                    out.append(e)
            else:
                out.append(ProblemError(file, f"{_where(i, name)}: {e.path}", e.value,
                                        e.expected))
    return out[0] if len(out) == 1 else ProblemErrors(out)


def _check_design_overrides(file: str, i: int, name: str, overrides: dict,
                            common: dict) -> None:
    """One design for all: a variant may not change what defines it (judged on the data as
    written, before the merge is validated)."""
    design = overrides.get("design")
    if isinstance(design, dict):
        for key in FIXED_DESIGN_KEYS:
            if key in design:
                raise ProblemError(file, f"{_where(i, name)}: design.{key}", "(overridden)",
                                   "expected no override: one design serves every variant, "
                                   f"so design.{key} is the file's own for all of them")
    own = common.get("design") if isinstance(common.get("design"), dict) else {}
    variable_elements = {v.get("element") for v in own.get("variables") or ()
                         if isinstance(v, dict)}
    for group in own.get("shared") or ():
        variable_elements |= set(group) if isinstance(group, list) else set()
    elements = overrides.get("elements")
    for element, values in (elements.items() if isinstance(elements, dict) else ()):
        if element in variable_elements and isinstance(values, dict) \
                and "rates_n_per_mm" in values:
            raise ProblemError(file, f"{_where(i, name)}: elements.{element}.rates_n_per_mm",
                               values["rates_n_per_mm"],
                               "expected no override: the design sets this element's rates "
                               "for every variant")


def _check_weights(file: str, variants: list[Variant]) -> None:
    names = [v.name for v in variants]
    design = variants[0].problem.spec.design
    for key in (design.variant_weights if design else {}):
        if key not in names:
            raise ProblemError(file, f"design.variant_weights.{key}", key,
                               f"expected a variant name ({', '.join(names)})")
