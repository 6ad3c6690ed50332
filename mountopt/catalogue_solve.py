"""`mountopt solve` on a problem with `design.catalogue`: the parts chosen by branch-and-bound
(`optim.catalogue_search`), printed, and written as result.json, design.yaml, report.md and
report.html.

design.yaml is the problem file with the chosen parts' rates filled in and the catalogue's
parts inline (`parts:` instead of `file:`: the copy lives in another folder and must load
without the CSV, also as a service job); `check --design design.yaml` finds
each element's part by its rates and checks it with the part's static ratio and loss factor.
"""

from __future__ import annotations

from pathlib import Path

from mountopt import report
from mountopt.cli import EXIT_NOT_MET, EXIT_OK
from mountopt.common import clear_stale, print_json, results_dir

OUTPUTS = ("result.json", "design.yaml", "report.md", "report.html", "mode_map.png",
           "dsr_vs_rpm.png")


def solve_catalogue(problem, progress=None, relaxation: bool = True):
    """The catalogue problem solved: (`optim.catalogue_search.CatalogueResult`, the design
    problem). relaxation=False (--no-relaxation): no convex relaxation at any node."""
    import dataclasses

    from mountopt.model.dynamic_rates import refuse_dynamic
    from mountopt.optim.catalogue_search import search
    from mountopt.optim.design import design_problem

    # its pruning (the eigenvalue screen, the relaxation) is exact for constant rates only
    refuse_dynamic(problem, "`solve` with design.catalogue (branch-and-bound)")
    if problem.spec.design.robust:
        raise problem.error("design.robust", True, "not with design.catalogue (a catalogue "
                            "problem is solved at the nominal rates of its parts)")
    dp = design_problem(problem)
    cat = problem.catalogue if relaxation else dataclasses.replace(problem.catalogue,
                                                                   relaxation_depth=None)
    return search(dp, cat, progress=progress), dp


def run(args, problem) -> int:
    """The command line's `solve` for a catalogue problem (cmd_solve.run hands it over)."""
    if getattr(args, "robust", False):
        raise problem.error("(command line) --robust", True, "not with design.catalogue")
    out = results_dir(args, problem, "solve", outputs=OUTPUTS)
    result, dp = solve_catalogue(problem, relaxation=not args.no_relaxation)
    payload = result.to_dict()
    payload["problem"] = problem.name
    report.write_json(out / "result.json", payload)
    written = {"result.json", "report.md", "report.html"}
    files = {f"problem file ({problem.path})": Path(problem.path).read_text()}
    if result.verified:
        write_design(out / "design.yaml", dp, result)
        written.add("design.yaml")
        files["design.yaml (this run's design)"] = (out / "design.yaml").read_text()
    md = report_md(problem, result)
    (out / "report.md").write_text(md)
    from mountopt.html_report import write_html_report

    write_html_report(out / "report.html", md, f"{problem.name}: mountopt solve (catalogue)",
                      files)
    clear_stale(out, OUTPUTS, written)
    if args.json:
        print_json(payload)
    else:
        print(summary_text(problem, result))
        print(f"wrote {out}/" + ", ".join(sorted(written)))
    return EXIT_OK if result.optimal else EXIT_NOT_MET


def write_design(path: Path, dp, result) -> None:
    from mountopt.design import Design
    from mountopt.design_file import _yaml

    problem = dp.problem
    header = (f"# Design written by `mountopt solve {problem.path}`: status {result.status}, "
              f"parts " + ", ".join(f"{e}={p}" for e, p in result.parts.items()) +
              ".\n# The original problem file is unchanged; this copy has the chosen parts' "
              "rates filled in.\n")
    Design.of(dp, result.k).write(path, problem, header, name=f"{problem.name}_design")
    # the copy lives elsewhere and may be moved or sent on: it carries the parts inline, so it
    # loads without the CSV (and a service job accepts it as it is)
    y = _yaml()
    doc = y.load(path.read_text(encoding="utf-8"))
    cat = doc["design"]["catalogue"]
    if "file" in cat:
        _inline_parts(cat, problem.catalogue)
        y.width = 200  # a part a line
        import io

        buf = io.StringIO()
        y.dump(doc, buf)
        path.write_text(buf.getvalue(), encoding="utf-8")


def _inline_parts(cat, catalogue) -> None:
    """design.catalogue.file → design.catalogue.parts, one flow-style line per part."""
    from ruamel.yaml.comments import CommentedMap, CommentedSeq

    from mountopt.model.catalogue import part_rows

    source = cat.pop("file")
    rows = CommentedSeq()
    for row in part_rows(catalogue.parts):
        m = CommentedMap(row)
        m.fa.set_flow_style()
        rows.append(m)
    cat["parts"] = rows
    cat.yaml_set_comment_before_after_key(
        "parts", before=f"the parts of {source}, copied here so that this design stands alone",
        indent=4)


def summary_text(problem, result) -> str:
    lines = [f"{problem.name}: {result.status} (catalogue, branch-and-bound)"]
    if result.parts:
        lines.append(f"objective {result.objective:.6g}, parts' cost {result.cost:g}"
                     + (f" (budget {result.budget:g})" if result.budget is not None else ""))
        lines.append(f"gap {result.gap:.3g} (lower bound {result.bound:.6g})")
        lines.append("element       part        u       v       w   static  loss    cost")
        for e, d in result.part_details.items():
            u, v, w = d["rates_n_per_mm"]
            lines.append(f"{e:<12}  {d['part_id']:<8}  {u:6g}  {v:6g}  {w:6g}  "
                         f"{d['static_ratio']:6g}  {d['loss_factor']:5g}  {d['cost']:6g}")
        worst = min(result.checks, key=lambda c: c["margin"] / max(abs(c["limit"]), 1e-12),
                    default=None)
        lines.append(f"verified with the numpy model: {result.verified}"
                     + (f"; least relative margin {worst['name']}: {worst['margin']:.4g} "
                        f"{worst['unit']}" if worst else ""))
    lines.append(f"nodes explored {result.nodes_explored} (created {result.nodes_created}), "
                 f"leaves evaluated {result.leaves_evaluated} of {result.leaves_total} "
                 f"(the enumeration's count), {result.wall_time_s:.2f} s")
    lines.append(result.message)
    return "\n".join(lines)


def report_md(problem, result) -> str:
    lines = [f"# {problem.name}: catalogue solve", "", f"Status: **{result.status}**. "
             f"{result.message}", "", "```", summary_text(problem, result), "```", "",
             "Bounds: " + result.bound_note + ".", ""]
    if result.checks:
        lines += ["## Constraints at the chosen parts (numpy model)", "",
                  "| constraint | value | limit | margin | met |", "|---|---|---|---|---|"]
        lines += [f"| {c['name']} | {c['value']:.6g} | {c['limit']:.6g} | {c['margin']:.4g} "
                  f"{c['unit']} | {'yes' if c['satisfied'] else 'NO'} |" for c in result.checks]
    return "\n".join(lines) + "\n"
