"""`mountopt check FILE [--design DESIGN.yaml]`: evaluate a design, certify feasibility.

1. Every declared constraint (and the declared rate bounds) at the baseline design, or at the
   design read from DESIGN.yaml (a problem file whose element rates are the design, e.g. the
   design.yaml written by `mountopt solve`), re-evaluated with the numpy model
   (`optim.verify.verify`): value, limit, margin, pass/fail.
2. The eigenvalue screen solve runs first (`optim.cases`): each side case of the bands and
   separations, and whether the Weyl bounds of the declared model at the softest and stiffest
   rates rule it out; every case ruled out certifies the problem infeasible.
3. The convex relaxation (`optim.convex.relax`): feasible / infeasible (certified) / unknown,
   the tightest rate bounds (declared → relaxed, N/mm), the max-margin design, and what the
   relaxation covers and does not cover.

Exit codes: 0 the design meets every constraint; 1 it violates one; 3 the problem is
certified infeasible within the declared bounds (by the screen or the relaxation); 2 invalid
input.
Writes OUT/<problem-name>/check/check.json.
"""

from __future__ import annotations

import numpy as np

from model import units
from mountopt import report
from mountopt.cli import EXIT_INFEASIBLE, EXIT_NOT_MET, EXIT_OK
from mountopt.common import add_file_arguments, load, print_json, results_dir


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--design", metavar="DESIGN.yaml",
                        help="problem file whose element rates are the design to check (e.g. "
                        "the design.yaml of `mountopt solve`); default: the baseline rates")
    parser.add_argument("--solver", choices=["clarabel", "scs"], default="clarabel",
                        help="conic solver of the relaxation (default clarabel)")


def design_from_file(dp, path):
    """(k (N/m), geometry or None) of the design variables, read from a problem file.

    Every rate the problem fixes (constants, linked rates) must agree with the file: the
    checked design is then exactly the file's design.
    """
    from model.problem import ProblemError, load_problem
    from model.system import LOCAL_AXES
    from optim.design import rates_off_design

    other = load_problem(path)
    file = str(path)
    names = {e.name for e in other.system.elements}
    for e in dp.system.elements:
        if e.name not in names:
            raise ProblemError(file, f"elements.{e.name}", "(missing)",
                               f"expected the element {e.name} of {dp.problem.path}")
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
    for e in dp.system.elements:
        o = other.system.element(e.name)
        for kind, attr, key in (("position", "point", "point_mm"),
                                ("angles", "angles", "angles_deg")):
            if f"{e.name}.{kind}" not in geometry and not np.allclose(
                    getattr(o, attr), getattr(e, attr), rtol=0, atol=1e-9):
                raise ProblemError(file, f"elements.{e.name}.{key}", "(changed)",
                                   f"expected the geometry of {dp.problem.path}: {e.name} "
                                   f"{kind} is not a design variable")
    return k, (geometry or None)


def run(args) -> int:
    from optim.cases import screen_declared_box
    from optim.constraints import declared_constraints
    from optim.convex import relax
    from optim.design import bound_checks, design_problem
    from optim.verify import verify

    problem = load(args)
    dp = design_problem(problem)
    if args.design:
        k, geometry = design_from_file(dp, args.design)
        source = str(args.design)
    else:
        k, geometry, source = dp.baseline, None, "baseline"
    out = results_dir(args, problem, "check", outputs=("check.json",))
    ver = verify(dp, k, geometry)
    checks = ver.checks + bound_checks(dp, k)
    design_ok = all(c.satisfied for c in checks)
    # solve's first step: the Weyl eigenvalue bounds of the declared model at the box corners
    # can prove the box infeasible where the rigid-base relaxation only says "feasible"
    screen = screen_declared_box(dp, declared_constraints(dp))
    rel = relax(dp, solver=args.solver.upper())
    proofs = [name for name, proved in (("the eigenvalue screen", screen["infeasible"]),
                                        ("the relaxation", rel.certified_infeasible)) if proved]
    if proofs:
        code = EXIT_INFEASIBLE
    else:
        code = EXIT_OK if design_ok else EXIT_NOT_MET
    notes = []
    if proofs and design_ok:
        notes.append("the design passes the numpy verification (tolerance "
                     f"{dp.spec.solver.verify_tol:g}) although {' and '.join(proofs)} "
                     f"{'certifies' if len(proofs) == 1 else 'certify'} the problem "
                     "infeasible: the design meets the constraints only within the "
                     "verification tolerance")
    if screen["infeasible"] and rel.feasible:
        notes.append("the relaxation's 'feasible' is a necessary condition on its rigid-base "
                     "statements only; the eigenvalue screen of the declared model rules out "
                     "every case, so no design in the box meets the targets")
    if geometry:
        notes.append("the design changes mount positions/angles; the relaxation uses the "
                     "declared geometry")
    payload = {
        "problem": problem.name,
        "file": str(problem.path),
        "design_source": source,
        "design": dp.variables_n_per_mm(k),
        "design_feasible": design_ok,
        "constraints": [c.to_dict() for c in checks],
        "max_violation": ver.max_violation,
        "screen": screen,
        "relaxation": rel.to_dict(),
        "exit_code": code,
        "notes": notes,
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
    if screen["infeasible"]:
        print(f"{head}: infeasible (certified)")
        print("  no design within the declared rate bounds can meet the targets: every case is "
              "ruled out")
    else:
        print(f"{head}: {len(ruled_out)} of {len(screen['cases'])} case(s) ruled out")
    for c in ruled_out:
        print(f"  case {c['case']}: {c['reason']}")


def _hz(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def print_text(dp, payload, rel, out) -> None:
    name = payload["problem"]
    print(f"{name}: check of the {payload['design_source']} design")
    rows = [[c["name"], f"{c['value']:.4g} {c['unit']}", f"{c['limit']:.4g}",
             f"{c['margin']:.4g}", "ok" if c["satisfied"] else "VIOLATED"]
            for c in payload["constraints"]]
    print(report.format_table(["constraint", "value", "limit", "margin", ""], rows, "lrrrl"))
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
