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

from mountopt import report
from mountopt.common import add_file_arguments, load, print_json, results_dir


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--design", metavar="DESIGN.yaml",
                        help="the problem with only its design variables changed (rates, "
                        "declared positions/angles), e.g. the design.yaml of `mountopt solve`; "
                        "default: the baseline rates")
    parser.add_argument("--solver", choices=["clarabel", "scs"], default="clarabel",
                        help="conic solver of the relaxation (default clarabel)")


def run(args) -> int:
    import sys

    from mountopt.analysis import check_input, checked

    problem = load(args)
    inp = check_input(problem, args.design)  # a design file is refused before any folder
    out = results_dir(args, problem, "check", outputs=("check.json",))
    result, dp, _ = checked(inp, solver=args.solver)
    if result.internal_error:
        print(result.internal_error, file=sys.stderr)
    payload = result.to_dict()
    report.write_json(out / "check.json", payload)
    if args.json:
        print_json(payload)
    else:
        print_text(dp, payload, out)
    return result.exit_code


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


def print_text(dp, payload, out) -> None:
    name = payload["problem"]
    rel = payload["relaxation"]
    print(f"{name}: check of the {payload['design_source']} design")
    rows = report.constraint_rows(payload["constraints"])
    print(report.format_table(["constraint", "value", "limit", "margin", ""], rows, "lrrrl"))
    if any(r[3].startswith(report.TOLERANCE_MARK) for r in rows):
        print(textwrap.fill(report.tolerance_note(dp.spec.solver.verify_tol),
                            report.TERMINAL_WIDTH))
    bad = sum(not c["satisfied"] for c in payload["constraints"])
    parts = payload.get("catalogue_parts")
    if parts is not None:
        print("catalogue parts: " + ", ".join(
            f"{e} {p}" if p is not None else f"{e} NONE (its rates are no part of the "
            "catalogue: not a buyable design)" for e, p in parts.items()))
        bad += sum(p is None for p in parts.values())
    print(f"design meets every declared constraint: "
          f"{'yes' if payload['design_feasible'] else f'no ({bad} violated)'}")
    print()
    print_screen(dp, payload["screen"])
    from mountopt.optim.convex import NOT_RUN

    if rel["model"] == NOT_RUN:  # a problem it does not bound (dynamic rates)
        print(f"convex relaxation: {NOT_RUN}; {rel['notes'][0]}")
        for n in payload["notes"]:
            print(f"  note: {n}")
        print(f"wrote {out}/check.json")
        return
    print(f"convex relaxation ({rel['model']}; {rel['stats']['name']}): {rel['verdict']}")
    if rel["feasible"] is True:
        print("  the covered statements can be met within the rate bounds (a necessary "
              "condition; the uncovered constraints below are not checked by it)")
    elif rel["certified_infeasible"]:
        print("  no design within the declared rate bounds can meet the targets")
        print(f"  {rel['certificate']['summary']}")
    elif rel["feasible"] is False:
        print("  the rigid-base statements are infeasible (certificate checked), which does "
              "not certify the declared coupled problem")
    else:
        print("  neither certified infeasible nor shown feasible: see the cases")
    for c in rel["cases"]:
        extra = f", margin {c['margin']:.4g}" if c.get("margin") is not None else ""
        why = f" ({c['reason']})" if c.get("reason") else ""
        print(f"  case {c['name']}: {c['verdict']}{extra}{why}")
    print(f"  relaxed bounds ({rel['bounds_source']}):")
    rows = [[nm, f"[{lo:g}, {hi:g}]", f"[{rlo:.2f}, {rhi:.2f}]"]
            for (nm, (lo, hi)), (rlo, rhi) in zip(rel["declared_bounds"].items(),
                                                  rel["bounds"].values(), strict=True)]
    print(_indent(report.format_table(["variable", "declared N/mm", "relaxed N/mm"], rows,
                                      "lrr")))
    if rel["max_margin_design"] is not None:
        print(f"  max-margin design (margin {rel['margin']:.4g} in (f/f_ref)^2, f_ref "
              f"{rel['f_ref_hz']:.3f} Hz; meets every declared constraint: "
              f"{'yes' if rel['max_margin_verified'] else 'no'}):")
        rows = [[nm, f"{v:.2f}"] for nm, v in rel["max_margin_design"].items()]
        print(_indent(report.format_table(["variable", "N/mm"], rows, "lr")))
        rows = [[g["mode"], _hz(g["rigid_base_hz"]), _hz(g["declared_hz"])] for g in rel["gap"]]
        print(_indent(report.format_table(["mode", "rigid base Hz", "declared model Hz"],
                                          rows, "lrr")))
    print("  covers:")
    for c in rel["covers"]:
        print(f"    - {c}")
    print("  does not cover:")
    for c in rel["does_not_cover"] or ["(nothing else declared)"]:
        print(f"    - {c}")
    for n in rel["notes"] + payload["notes"]:
        print(f"  note: {n}")
    print(f"wrote {out}/check.json")


def _indent(text: str, pad: str = "    ") -> str:
    return "\n".join(pad + line for line in text.splitlines())
