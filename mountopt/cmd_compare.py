"""`mountopt compare FILE`: one declared problem, several optimisers, one verified table."""

from __future__ import annotations

import numpy as np

from mountopt import report
from mountopt.cli import EXIT_NOT_MET, EXIT_OK
from mountopt.common import (
    add_file_arguments,
    clear_stale,
    load,
    print_json,
    progress_bar,
    results_dir,
)
from mountopt.design_search import SEED_MAX

OUTPUTS = ("compare.json", "compare.csv", "compare.md", "compare.png", "design.yaml")
HEADERS = ["method", "status", "objective", "verified", "max violation", "evaluations",
           "iterations", "wall time s", "vs IPOPT", "best"]


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--de-maxiter", type=int, default=50,
                        help="differential_evolution generations, >= 1 (default 50)")
    parser.add_argument("--de-popsize", type=int, default=10,
                        help="differential_evolution population factor, >= 1 (default 10)")
    parser.add_argument("--seed", type=int, default=0,
                        help=f"differential_evolution seed, 0 to {SEED_MAX} (default 0)")


def check_arguments(args, problem=None) -> None:
    """The differential_evolution options, checked before any solve (scipy would reject a
    seed outside numpy's range with a traceback, and run with maxiter 0 or popsize 0)."""
    from mountopt.design_search import check_options, compare_options

    check_options(compare_options(args.de_maxiter, args.de_popsize, args.seed),
                  "(command line)", lambda option: f"--{option.replace('_', '-')}")


def _cells(r) -> list:
    def num(v, fmt):
        return "–" if v is None else format(v, fmt)

    # a bound is not a design: nothing to verify ("–"), never "no"
    verified = "–" if r["max_violation"] is None else ("yes" if r["verified"] else "no")
    return [r["method"], r["status"], num(r["objective"], ".6g"), verified,
            num(r["max_violation"], ".3g"),
            num(r["evaluations"], "d"), num(r["iterations"], "d"), num(r["wall_time_s"], ".3f"),
            r["vs_ipopt"] or "–", "*" if r["best"] else ""]


def _csv_cells(r) -> list:
    """The table's columns as full-precision numbers for a spreadsheet (empty: not applicable;
    verified empty for the bound row, which is not a design)."""
    def num(v):
        return "" if v is None else v

    verified = "" if r["max_violation"] is None else r["verified"]
    return [r["method"], r["status"], num(r["objective"]), verified, num(r["max_violation"]),
            num(r["evaluations"]), num(r["iterations"]), num(r["wall_time_s"]),
            r["vs_ipopt"] or "", r["best"]]


def run(args) -> int:
    from mountopt.design import Design
    from mountopt.design_search import compare_run

    check_arguments(args)
    problem = load(args)
    folder = results_dir(args, problem, "compare", outputs=OUTPUTS)  # refused before any work
    bar = progress_bar("compare", 6)
    result, dp, rows, method_notes = compare_run(problem, de_maxiter=args.de_maxiter,
                                                 de_popsize=args.de_popsize, seed=args.seed,
                                                 progress=bar.update)
    bar.close()
    payload = result.to_dict()
    best = next((r for r in rows if r["best"]), None)
    if best is not None:
        header = (f"# Best verified design of `mountopt compare {problem.path}`: "
                  f"{best['method']} (rates{' and geometry' if best['geometry'] else ''} "
                  "filled in; the original problem file is unchanged).\n")
        Design.of(dp, best["k"], best["geometry"]).write(folder / "design.yaml", problem,
                                                         header, name=f"{problem.name}_design")
    else:  # no verified design this time: an older best design must not stay beside it
        clear_stale(folder, ("design.yaml",), set())
    report.write_json(folder / "compare.json", payload)
    table = [_cells(r) for r in rows]
    report.write_csv(folder / "compare.csv", HEADERS, [_csv_cells(r) for r in rows])
    (folder / "compare.md").write_text(_markdown(problem.name, table, _notes(rows, method_notes)))
    _bar_chart(folder / "compare.png", problem.name, rows)
    if args.json:
        print_json(payload)
    else:
        print(report.format_table(HEADERS, table, "llrlrrrrll"))
        print("\nnotes:\n" + "\n".join(f"  {n}" for n in _notes(rows, method_notes)))
        print(f"\nbest verified: {result.best or 'none'}")
        print(f"wrote {folder}/compare.json, compare.csv, compare.md, compare.png"
              + (", design.yaml" if best is not None else ""))
    return EXIT_OK if result.best else EXIT_NOT_MET


def _notes(rows, method_notes) -> list[str]:
    """Each row's note (what the method solved, where it started) and the table's notes."""
    return [f"{r['method']}: {r['note']}" for r in rows if r["note"]] + list(method_notes)


def _markdown(name, table, notes) -> str:
    lines = [f"# {name}: solver comparison", "", "| " + " | ".join(HEADERS) + " |",
             "|" + "---|" * len(HEADERS)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in table]
    lines += ["", "Notes:", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def _bar_chart(path, name, rows) -> None:
    from matplotlib.patches import Patch
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    plt = report.pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    labels = [r["method"].replace(" (", "\n(") for r in rows]
    colors = ["tab:gray" if r["status"] == "bound" else "tab:green" if r["verified"]
              else "tab:red" for r in rows]
    objectives = [r["objective"] or 0 for r in rows]
    a1.bar(range(len(rows)), objectives, color=colors)
    a1.set_ylim(0, max(max(objectives), 1e-12) * 1.6)  # room for the legend above the bars
    a1.set_ylabel("objective (terms ÷ baseline, weighted)")
    a1.set_title("objective of each method's design (lower is better)", fontsize=9)
    a1.legend(handles=[Patch(color="tab:green", label="verified by numpy: meets every "
                             "constraint"),
                       Patch(color="tab:red", label="not verified: violates a constraint"),
                       Patch(color="tab:gray", label="certified lower bound (no design)")],
              fontsize=7, loc="upper left", framealpha=0.9)
    # a wall time the method did not measure (0 s: the bound row) has no bar on a log axis
    times = [r["wall_time_s"] if r["wall_time_s"] and r["wall_time_s"] > 0 else np.nan
             for r in rows]
    a2.bar(range(len(rows)), times, color="tab:blue")
    for i, t in enumerate(times):
        if np.isnan(t):
            a2.annotate("not timed", (i, 0), xycoords=("data", "axes fraction"),
                        xytext=(0, 4), textcoords="offset points", ha="center", fontsize=7,
                        rotation=90, va="bottom")
    a2.set_yscale("log")
    a2.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    a2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a2.yaxis.set_minor_formatter(NullFormatter())
    valid = [t for t in times if not np.isnan(t)]
    if valid:
        a2.set_ylim(min(valid) / 3, max(valid) * 3)
    a2.set_ylabel("wall time (s)")
    a2.set_title("wall time of one run (log scale)", fontsize=9)
    for ax in (a1, a2):
        ax.set_xlim(-0.6, len(rows) - 0.4)
        ax.set_xticks(range(len(rows)), labels, fontsize=6.5, rotation=30, ha="right")
        ax.grid(axis="y", alpha=0.3, which="both")
    fig.suptitle(f"{name}: which method finds the best verified design, and at what cost?",
                 fontsize=10)
    fig.tight_layout()
    report.save_figure(fig, path, 120)
