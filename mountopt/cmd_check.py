"""`mountopt check FILE [--design DESIGN.yaml]`: evaluate a design, certify feasibility.

1. Every declared constraint (and the declared rate bounds) at the baseline design, or at the
   design read from DESIGN.yaml (the problem with only its design variables changed, e.g. the
   design.yaml written by `mountopt solve`: any other difference, a body, an element, the
   damping, excitation, DSR point or load cases, is refused with exit 2), re-evaluated with
   the numpy model (`optim.verify.verify`): value, limit, margin, pass/fail.
2. The eigenvalue screen solve runs first (`optim.cases.screen_box`): the cases derived from
   the declared bands and windows (each windowed mode on any side its window allows), each
   ruled out only by Weyl's monotonicity theorem at the softest and stiffest rates, with its
   assumptions printed; every case ruled out certifies the problem infeasible.
3. The convex relaxation (`optim.convex.relax`): feasible / infeasible (certified) / unknown,
   the tightest rate bounds (declared → relaxed, N/mm), the max-margin design, and what the
   relaxation covers and does not cover.

Exit codes: 0 the design meets every constraint; 1 it violates one; 3 the problem is
certified infeasible within the declared bounds (by the screen or the relaxation, both on the
constraints widened by the verification tolerance); 2 invalid input. A proof together with a
design that passes the verification is an internal error: the proof is withheld, the verdict
is "unknown" (`optim.feasibility`).
Writes OUT/<problem-name>/check/check.json.
"""

from __future__ import annotations

import textwrap

import numpy as np

from mountopt import report
from mountopt.cli import EXIT_INFEASIBLE, EXIT_NOT_MET, EXIT_OK
from mountopt.common import add_file_arguments, load, print_json, results_dir
from mountopt.model import units


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--design", metavar="DESIGN.yaml",
                        help="the problem with only its design variables changed (rates, "
                        "declared positions/angles), e.g. the design.yaml of `mountopt solve`; "
                        "default: the baseline rates")
    parser.add_argument("--solver", choices=["clarabel", "scs"], default="clarabel",
                        help="conic solver of the relaxation (default clarabel)")


def design_from_file(dp, path):
    """(k (N/m), geometry or None) of the design variables, read from a problem file.

    The file must be the problem's model with only the design changed: the same bodies,
    elements, damping, excitation, DSR point and load cases (`same_model`), and every rate the
    problem fixes (constants, linked rates) as the problem fixes it. The checked design is then
    exactly the file's design. Its `name`, `description` and `design` section are not read
    (the problem's variables, bounds and constraints apply).
    """
    from mountopt.model.problem import ProblemError, load_problem
    from mountopt.model.system import LOCAL_AXES
    from mountopt.optim.design import rates_off_design

    other = load_problem(path)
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


def run(args) -> int:
    import sys

    from mountopt.optim.design import design_problem
    from mountopt.optim.feasibility import assess

    problem = load(args)
    dp = design_problem(problem)
    if args.design:
        k, geometry = design_from_file(dp, args.design)
        source = str(args.design)
    else:
        k, geometry, source = dp.baseline, None, "baseline"
    out = results_dir(args, problem, "check", outputs=("check.json",))
    result = assess(dp, k, geometry, solver=args.solver.upper())
    rel = result.relaxation
    if result.infeasible:
        code = EXIT_INFEASIBLE
    else:
        code = EXIT_OK if result.design_ok else EXIT_NOT_MET
    if result.internal_error:
        print(result.internal_error, file=sys.stderr)
    payload = {
        "problem": problem.name,
        "file": str(problem.path),
        "design_source": source,
        "design": dp.variables_n_per_mm(k),
        "design_feasible": result.design_ok,
        "constraints": [c.to_dict() for c in result.checks],
        "max_violation": result.verification.max_violation,
        "verify_tol": dp.spec.solver.verify_tol,
        "verdict": result.verdict,
        "proofs": list(result.proofs),
        "internal_error": result.internal_error,
        "screen": result.screen.to_dict(),
        "relaxation": rel.to_dict(),
        "exit_code": code,
        "notes": list(result.notes),
    }
    report.write_json(out / "check.json", payload)
    if args.json:
        print_json(payload)
    else:
        print_text(dp, payload, rel, out)
    return code


def print_screen(dp, screen) -> None:
    model = f"declared {dp.system.n}-DOF model"
    head = f"eigenvalue screen ({model}, Weyl bounds at the softest and stiffest rates)"
    if not screen["applies"]:
        print(f"{head}: not run ({screen['reason']})")
        return
    ruled_out = [c for c in screen["cases"] if c["reason"]]
    print(f"{head}: {screen['verdict']}")
    if screen["reason"]:
        print(f"  {screen['reason']}")
    if screen["infeasible"]:
        print("  no design within the declared rate bounds can meet the targets, even within "
              "the verification tolerance: every case is ruled out")
    for c in ruled_out:
        print(f"  case {c['case']}: {c['reason']}")
    if ruled_out:
        print("  proof (assumptions):")
        for a in screen["assumptions"]:
            print(textwrap.fill(a, 100, initial_indent="    - ", subsequent_indent="      "))


def _hz(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def print_text(dp, payload, rel, out) -> None:
    name = payload["problem"]
    print(f"{name}: check of the {payload['design_source']} design")
    rows = report.constraint_rows(payload["constraints"])
    print(report.format_table(["constraint", "value", "limit", "margin", ""], rows, "lrrrl"))
    if any(r[3].startswith(report.TOLERANCE_MARK) for r in rows):
        print(textwrap.fill(report.tolerance_note(dp.spec.solver.verify_tol),
                            report.TERMINAL_WIDTH))
    bad = sum(not c["satisfied"] for c in payload["constraints"])
    print(f"design meets every declared constraint: "
          f"{'yes' if payload['design_feasible'] else f'no ({bad} violated)'}")
    print()
    print_screen(dp, payload["screen"])
    print(f"convex relaxation ({rel.model}; {rel.stats.name}): {rel.verdict}")
    if rel.feasible is True:
        print("  the covered statements can be met within the rate bounds (a necessary "
              "condition; the uncovered constraints below are not checked by it)")
    elif rel.certified_infeasible:
        print("  no design within the declared rate bounds can meet the targets")
        print(f"  {rel.certificate['summary']}")
    elif rel.feasible is False:
        print("  the rigid-base statements are infeasible (certificate checked), which does "
              "not certify the declared coupled problem")
    else:
        print("  neither certified infeasible nor shown feasible: see the cases")
    for c in rel.cases:
        extra = f", margin {c['margin']:.4g}" if c.get("margin") is not None else ""
        why = f" ({c['reason']})" if c.get("reason") else ""
        print(f"  case {c['name']}: {c['verdict']}{extra}{why}")
    print(f"  relaxed bounds ({rel.bounds_source}):")
    rows = [[nm, f"[{lo:g}, {hi:g}]", f"[{rlo:.2f}, {rhi:.2f}]"]
            for nm, (lo, hi), (rlo, rhi) in zip(
                rel.names, ((units.to_n_per_mm(a), units.to_n_per_mm(b))
                            for a, b in zip(rel.declared_lower, rel.declared_upper, strict=True)),
                rel.bounds.values(), strict=True)]
    print(_indent(report.format_table(["variable", "declared N/mm", "relaxed N/mm"], rows,
                                      "lrr")))
    if rel.max_margin_design is not None:
        print(f"  max-margin design (margin {rel.margin:.4g} in (f/f_ref)^2, f_ref "
              f"{rel.f_ref_hz:.3f} Hz; meets every declared constraint: "
              f"{'yes' if rel.max_margin_verified else 'no'}):")
        rows = [[nm, f"{units.to_n_per_mm(v):.2f}"]
                for nm, v in zip(rel.names, rel.max_margin_design, strict=True)]
        print(_indent(report.format_table(["variable", "N/mm"], rows, "lr")))
        rows = [[g["mode"], _hz(g["rigid_base_hz"]), _hz(g["declared_hz"])] for g in rel.gap]
        print(_indent(report.format_table(["mode", "rigid base Hz", "declared model Hz"],
                                          rows, "lrr")))
    print("  covers:")
    for c in rel.covers:
        print(f"    - {c}")
    print("  does not cover:")
    for c in rel.does_not_cover or ["(nothing else declared)"]:
        print(f"    - {c}")
    for n in rel.notes + payload["notes"]:
        print(f"  note: {n}")
    print(f"wrote {out}/check.json")


def _indent(text: str, pad: str = "    ") -> str:
    return "\n".join(pad + line for line in text.splitlines())
