"""`solve` on a file with `variants:`: one design for every variant (`optim.variants`).

`solve_variants` returns a `VariantSolveResult` (its `to_dict()` is `mountopt solve --json`'s
payload on such a file); `design_text` writes the user's file (variants and all) with only
the design filled in, so `check --design design.yaml --variant NAME` confirms it on each
variant alone.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from mountopt.results import ABSENT, _field, _Payload, plain

METHOD = ("one design vector, every variant's constraints side by side, the objective over "
          "variants as declared (worst: epigraph min τ, τ ≥ J_v; weighted: Σ w_v J_v), each "
          "J_v normalised by the variant's own baseline; SLSQP with exact gradients on the "
          "numpy model (optim.variants) from the declared start, the 8 axis patterns and "
          "scrambled Sobol points, then basin hopping from the best; every end point "
          "verified by the numpy model of each variant alone")


@dataclasses.dataclass(frozen=True, repr=False)
class VariantSolveResult(_Payload):
    """`mountopt solve` on a file with variants: the one design, each variant's objective
    terms, constraints and margins at it, and which variant is active."""

    problem: str
    file: str
    status: Any  # mountopt.optim.result.Status
    verified: bool  # every variant accepts the design (numpy model)
    design_returned: bool
    variants_objective: str  # worst | weighted
    variant_weights: dict[str, float]
    objective: float | None
    objective_start: float
    active_variants: list[str]
    variables: dict[str, float] | None
    variables_start: dict[str, float]
    shared: list[list[str]]
    variants: dict[str, dict]  # name → objective, terms, refs, constraints, margins
    solver: dict
    notes: list[str]
    least_violating_point: dict[str, float] = _field()

    SHOWN = ("problem", "status", "verified", "objective", "active_variants")

    @property
    def optimal(self) -> bool:
        return self.verified and str(self.status) == "optimal"

    @property
    def design(self):
        """The returned design (`mountopt.Design`), None when none passed verification."""
        from mountopt.design import Design

        return Design.from_variables(self.variables) if self.variables else None


def members_of(variant_set):
    """One `optim.variants.Member` per variant (design problem, constraints, baseline refs)."""
    from mountopt.optim.constraints import declared_constraints
    from mountopt.optim.design import design_problem
    from mountopt.optim.objective import objective_refs
    from mountopt.optim.variants import Member

    out = []
    for v in variant_set.variants:
        dp = design_problem(v.problem)
        weights = dp.spec.variant_weights
        out.append(Member(v.name, dp, declared_constraints(dp), objective_refs(dp),
                          float(weights.get(v.name, 1.0))))
    _check_same_variables(variant_set, out)
    return out


def _check_same_variables(variant_set, members) -> None:
    from mountopt.model.problem import ProblemError

    names = members[0].dp.names
    for m in members[1:]:
        if m.dp.names != names:  # overrides of design keys are refused at load: a guard
            raise ProblemError(str(variant_set.path), f"variants ({m.name})", m.dp.names,
                               f"expected the design variables {names} of every variant")


def solve_variants(variant_set, *, starts: int | None = None, progress=None):
    """(VariantSolveResult, members, StackedSolve) of the one design for every variant."""
    from mountopt.model.problem import ProblemError
    from mountopt.optim import variants as stacked

    members = members_of(variant_set)
    why = stacked.unsupported(members)
    file = str(variant_set.path)
    if why:
        raise ProblemError(file, "design", "(variants)",
                           f"one design for all variants is not supported here: {why}; "
                           "solve one variant with --variant NAME (the file declares "
                           f"{', '.join(variant_set.names)})")
    mode = members[0].dp.spec.variants_objective
    run = stacked.solve(members, mode, progress=progress,
                        **({} if starts is None else {"starts": starts}))
    start = [stacked.evaluate(m, m.dp.start) for m in members]
    dp0 = members[0].dp
    per = {}
    active = stacked.active_variants(mode, members, run.per_variant)
    for m, c, s in zip(members, run.per_variant, start, strict=True):
        weights = m.dp.spec.weights
        per[m.name] = {
            "problem": m.dp.problem.name,
            "weight": m.weight,
            "objective": c.objective,
            "objective_start": s.objective,
            "objective_terms": {t: {"value": v, "baseline": c.refs[t],
                                    "normalised": v / c.refs[t], "weight": weights[t]}
                                for t, v in c.terms.items()},
            "satisfied": c.satisfied,
            "max_violation": c.max_violation,
            "min_margin": min((ch.margin for ch in c.checks), default=None),
            "active": m.name in active,
            "constraints": [ch.to_dict() for ch in c.checks],
        }
    payload = {
        "problem": variant_set.name, "file": file, "status": run.status,
        "verified": run.k is not None and all(c.satisfied for c in run.per_variant),
        "design_returned": run.k is not None,
        "variants_objective": mode,
        "variant_weights": {m.name: m.weight for m in members},
        "objective": run.objective,
        "objective_start": stacked.combined(mode, members, start),
        "active_variants": active,
        "variables": None if run.k is None else dp0.variables_n_per_mm(run.k),
        "variables_start": dp0.variables_n_per_mm(dp0.start),
        "shared": [list(g) for g in dp0.spec.shared],
        "variants": per,
        "solver": {"method": METHOD, "local_searches": run.starts,
                   "verified_ends": run.verified_ends, "message": run.slsqp_message,
                   "wall_time_s": run.wall_time_s},
        "notes": [
            "optimal here: SLSQP's last run from the best verified end point stopped at a KKT "
            "point of the stacked problem and every variant's numpy verification accepts "
            "the design: a local optimum; the multistart is a heuristic, not a proof of "
            "global optimality",
            "not run over variants: the convex relaxation and IPOPT (they work on one problem: "
            "`mountopt solve --variant NAME` runs them on one variant)"],
    }
    if run.least_violating is not None:
        payload["least_violating_point"] = dp0.variables_n_per_mm(run.least_violating)
    result = VariantSolveResult.from_dict(plain(payload))
    return result, members, run


def design_text(variant_set, members, variables: dict[str, float]) -> str:
    """The user's file with only the design filled in (the element rates the design and its
    links and shared parts set, each variable's start); `variants:` and everything else as
    written, `name` with a `_design` suffix."""
    import copy

    from mountopt.design import Design
    from mountopt.design_file import design_file
    from mountopt.model.problem import _with_design_data, _with_links
    from mountopt.model.system import LOCAL_AXES

    class _FileProblem:  # what design_file reads of a problem: its file and its data
        path, raw = variant_set.path, variant_set.raw

    common = copy.deepcopy(variant_set.common)
    problem = members[0].dp.problem  # merged data of one variant: take only the design from it
    data = _with_design_data(problem, Design.from_variables(variables))
    # only the rates the design sets (a variant's own overrides stay in its entry)
    for key in _with_links(problem.spec, dict(variables)):
        name, _, axis = key.partition(".")
        j = LOCAL_AXES.index(axis)
        vec = list(common["elements"][name]["rates_n_per_mm"])
        vec[j] = data["elements"][name]["rates_n_per_mm"][j]
        common["elements"][name]["rates_n_per_mm"] = vec
    if "design" in common:
        common["design"]["variables"] = data["design"]["variables"]
    full = {**common, "variants": copy.deepcopy(variant_set.raw["variants"])}
    full["name"] = f"{variant_set.name}_design"
    header = ("One design for every variant, found by `mountopt solve` (optim.variants).\n"
              "Check it on each variant alone: mountopt check --design <this file> "
              "--variant NAME")
    return design_file(_FileProblem, full, header)


def report_lines(result: VariantSolveResult) -> list[str]:
    """The printed summary (and report.md's body)."""
    from mountopt import report

    out = [f"{result.problem}: one design for {len(result.variants)} variants "
           f"({', '.join(result.variants)}), objective over variants: "
           f"{result.variants_objective}"
           + ("" if result.variants_objective == "worst" else
              f" (weights {', '.join(f'{k} {v:g}' for k, v in result.variant_weights.items())})"),
           f"status: {result.status}; every variant accepts the design (numpy model): "
           f"{'yes' if result.verified else 'no'}"]
    if result.objective is not None:
        out.append(f"objective {result.objective:.6g} (start {result.objective_start:.6g}); "
                   f"active variant(s): {', '.join(result.active_variants)}")
    rows = []
    for name, v in result.variants.items():
        terms = "; ".join(f"{t} {d['value']:.4g} (baseline {d['baseline']:.4g}, "
                          f"normalised {d['normalised']:.4g})"
                          for t, d in v["objective_terms"].items())
        rows.append([name, f"{v['objective']:.6g}", f"{v['objective_start']:.6g}",
                     "yes" if v["satisfied"] else "no",
                     "-" if v["min_margin"] is None else f"{v['min_margin']:.4g}",
                     "yes" if v["active"] else "", terms])
    out.append(report.format_table(["variant", "objective", "start", "meets all",
                                    "min margin", "active", "terms"], rows, "lrrlrll"))
    for name, v in result.variants.items():
        tight = sorted(v["constraints"], key=lambda c: c["margin"])[:3]
        out.append(f"  {name}: tightest constraints: " + "; ".join(
            f"{c['name']} margin {c['margin']:.4g}" for c in tight))
    if result.variables:
        rows = [[n, f"{result.variables_start[n]:.2f}", f"{x:.2f}"]
                for n, x in result.variables.items()]
        out.append(report.format_table(["variable", "start N/mm", "design N/mm"], rows, "lrr"))
    if result.shared:
        out.append("shared parts (one variable per axis): " + "; ".join(
            " = ".join(g) for g in result.shared))
    s = result.solver
    out.append(f"solver: {s['local_searches']} local searches ({s['verified_ends']} ended "
               f"verified), {s['wall_time_s']:.1f} s; {s['message']}")
    if result.least_violating_point is not ABSENT:
        out.append("no design passed every variant's verification: least violating point in "
                   "result.json")
    out += [f"note: {n}" for n in result.notes]
    return out


def variant_source(source):
    """The VariantSet of `source` when it declares `variants:` (a path, YAML text, a dict or a
    VariantSet), else None."""
    from pathlib import Path

    from mountopt.analysis import _is_text, load_variants
    from mountopt.model.problem import parse_yaml, read_yaml
    from mountopt.model.variants import VariantSet

    if isinstance(source, VariantSet):
        return source
    if isinstance(source, dict):
        data = source
    elif isinstance(source, str) and _is_text(source):
        data = parse_yaml(source, "<text>")
    elif isinstance(source, (str, Path)):
        data = read_yaml(Path(source))
    else:
        return None
    return load_variants(source) if isinstance(data.get("variants"), list) else None


def solve_api(variant_set, *, starts=None, progress=None, **ipopt) -> VariantSolveResult:
    """`mountopt.solve` on a file with variants."""
    from mountopt import arguments
    from mountopt.design_search import check_options
    from mountopt.model.problem import ProblemError

    defaults = {"tol": None, "max_iter": None, "print_level": None, "relaxation": True,
                "convex_start": False, "robust": False}
    for key, value in ipopt.items():
        if value != defaults[key]:
            raise ProblemError(arguments.API_OPTIONS, key, value,
                               "not an option of the solve over variants (SLSQP on the numpy "
                               "model); solve one variant with mountopt.load(..., variant=NAME)")
    if starts is not None:
        check_options((("starts", starts, 1, arguments.MAX_STARTS),))
    return solve_variants(variant_set, starts=starts, progress=progress)[0]


# --------------------------------------------------------------------------- command line

OUTPUTS = ("result.json", "design.yaml", "report.md")
IPOPT_FLAGS = ("tol", "max_iter", "print_level", "no_relaxation", "convex_start", "robust")


def declares_variants(file) -> bool:
    """The problem file has a `variants:` list (stdin and unreadable files: no; the command's
    own load then says what is wrong)."""
    from pathlib import Path

    from mountopt.model.problem import STDIN, ProblemError, read_yaml

    if not file or str(file) == STDIN:
        return False
    try:
        return isinstance(read_yaml(Path(file)).get("variants"), list)
    except ProblemError:
        return False


def run_cli(args) -> int:
    """`mountopt solve FILE` on a file with variants (no --variant): one design for all."""
    from pathlib import Path
    from types import SimpleNamespace

    from mountopt import report
    from mountopt.analysis import load_variants
    from mountopt.cli import EXIT_NOT_MET, EXIT_OK
    from mountopt.common import clear_stale, print_json, progress_bar, results_dir
    from mountopt.model.problem import ProblemError

    for flag in IPOPT_FLAGS:
        if getattr(args, flag, None) not in (None, False):
            raise ProblemError("(command line)", f"--{flag.replace('_', '-')}",
                               getattr(args, flag), "not an option of the solve over variants "
                               "(SLSQP on the numpy model; IPOPT, the relaxation and robust "
                               "run on one variant: add --variant NAME)")
    variant_set = load_variants(Path(args.file))
    out = results_dir(args, SimpleNamespace(name=variant_set.name), "solve", outputs=OUTPUTS)
    progress = progress_bar("local searches over variants")
    result, members, _ = solve_variants(variant_set, starts=args.starts,
                                        progress=progress.update)
    progress.close()
    payload = result.to_dict()
    written = {"result.json", "report.md"}
    report.write_json(out / "result.json", payload)
    lines = report_lines(result)
    if result.design_returned and result.verified:
        (out / "design.yaml").write_text(design_text(variant_set, members, result.variables),
                                         encoding="utf-8")
        written.add("design.yaml")
    (out / "report.md").write_text(
        f"# {result.problem}: one design for every variant\n\n```\n" + "\n".join(lines)
        + "\n```\n", encoding="utf-8")
    clear_stale(out, OUTPUTS, written)
    if args.json:
        print_json(payload)
    else:
        print("\n".join(lines))
        print(f"wrote {out}/{', '.join(n for n in OUTPUTS if n in written)}")
    return EXIT_OK if result.optimal else EXIT_NOT_MET
