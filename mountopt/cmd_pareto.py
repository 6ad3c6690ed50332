"""`mountopt pareto FILE`: the NVH–durability front by the ε-constraint method."""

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


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--points", type=int, default=30, help="points on the front")
    parser.add_argument("--no-sweep", action="store_true",
                        help="do not draw the soft-to-hard sweep on the plot")


def check_arguments(args, problem) -> None:
    """The options checked before any work (also by the service, at submit)."""
    from mountopt.design_search import check_points

    check_points(problem, args.points, "--points")


def run(args) -> int:
    from mountopt.design_search import pareto
    from mountopt.optim.design import design_problem
    from mountopt.optim.tradeoff import sweep

    problem = load(args)
    check_arguments(args, problem)
    dp = design_problem(problem)
    folder = results_dir(args, problem, "pareto", outputs=(  # refused before any solve
        "pareto.json", "pareto.csv", "pareto.png", "designs/point_*.yaml"))
    bar = progress_bar("pareto solves", 2 * args.points)
    out = pareto(problem, points=args.points, progress=bar.update).to_dict()
    bar.close()
    report.write_json(folder / "pareto.json", out)
    term = out["term"]
    rows = [[f"{p['epsilon_mm']:.3f}", p["status"], "yes" if p["verified"] else "no",
             "–" if p["nvh"] is None else f"{p['nvh']:.4g}",
             "–" if p["max_deflection_mm"] is None else f"{p['max_deflection_mm']:.3f}",
             "end point" if p.get("solved_at_epsilon_mm") is None
             else f"{p['solved_at_epsilon_mm']:.3f}"]
            for p in out["points"]]
    headers = ["epsilon mm", "status", "verified", term, "max deflection mm", "solved at eps"]
    report.write_csv(folder / "pareto.csv", headers, rows)
    designs = folder / "designs"
    designs.mkdir(exist_ok=True)
    written = set()
    for i, p in enumerate(out["points"]):
        if not p["verified"]:
            continue  # as solve: only a verified design is offered as a problem file
        name = f"point_{i:02d}.yaml"
        (designs / name).write_text(point_yaml(dp, p, i, term))
        written.add(name)
    clear_stale(designs, tuple(sorted(q.name for q in designs.glob("point_*.yaml"))), written)
    sw = None if args.no_sweep else sweep(dp, np.geomspace(0.3, 3.0, 40))
    plot(folder / "pareto.png", problem, out, sw)
    if args.json:
        print_json(out)
    else:
        print(report.format_table(headers, rows, "rllrrr"))
        if out.get("message"):
            print(out["message"])
        bad = out.get("infeasible_epsilon_mm", [])
        if bad:
            print(f"\nnot verified at epsilon = {', '.join(f'{e:.3f}' for e in bad)} mm")
        unconverged = [p["epsilon_mm"] for p in out["points"]
                       if p["verified"] and p["status"] != "optimal"]
        if unconverged:
            print(f"\nverified but not converged (IPOPT stopped first) at epsilon = "
                  f"{', '.join(f'{e:.3f}' for e in unconverged)} mm: feasible designs that may "
                  "lie above the true front there")
        print(f"\n{len(out['points'])} points in {out['wall_time_s']:.2f} s; wrote "
              f"{folder}/pareto.json, pareto.csv, pareto.png, designs/")
    return EXIT_OK if out["points"] and all(p["verified"] for p in out["points"]) \
        else EXIT_NOT_MET


TERM_AXIS = {"dsr_idle": "DSR acceleration at idle (mm/s²)",
             "mount_force_peak": "largest mount force at idle (N)",
             "mount_force_sum": "sum of the mount forces at idle (N)"}


def distinct_designs(points: list[dict]) -> list[dict]:
    """The verified designs as found, one per distinct (deflection, NVH) pair, each with the
    ε values that returned it (several ε often return one design)."""
    out: list[dict] = []
    for p in points:
        if not p["verified"]:
            continue
        for d in out:
            if np.isclose(d["max_deflection_mm"], p["max_deflection_mm"], rtol=1e-6) and \
                    np.isclose(d["nvh"], p["nvh"], rtol=1e-6):
                d["epsilons"].append(p["epsilon_mm"])
                break
        else:
            out.append({"max_deflection_mm": p["max_deflection_mm"], "nvh": p["nvh"],
                        "epsilons": [p["epsilon_mm"]]})
    return sorted(out, key=lambda d: d["max_deflection_mm"])


def envelope(designs: list[dict]) -> tuple[list[float], list[float]]:
    """The best NVH found with deflection ≤ x, as a step (no design between found ones)."""
    xs, ys, best = [], [], np.inf
    for d in designs:
        if d["nvh"] < best:
            best = d["nvh"]
            xs.append(d["max_deflection_mm"])
            ys.append(best)
    return xs, ys


def plot(path, problem, out, sw) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    plt = report.pyplot()
    term = out["term"]
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    designs = distinct_designs(out["points"])
    if designs:
        xs, ys = envelope(designs)
        right = max(d["max_deflection_mm"] for d in designs)
        ax.step(xs + [right], ys + [ys[-1]], where="post", color="tab:blue", lw=1.2,
                label="best verified design with deflection ≤ x (step: nothing found between)")
        for d in designs:
            n = len(d["epsilons"])
            ax.plot(d["max_deflection_mm"], d["nvh"], "o", color="tab:blue",
                    ms=4 + 1.5 * min(n, 8) ** 0.5 * 2, mfc="white" if n > 1 else "tab:blue")
            if n > 1:
                ax.annotate(f"{n} ε", (d["max_deflection_mm"], d["nvh"]), xytext=(6, 4),
                            textcoords="offset points", fontsize=7, color="tab:blue")
        ax.plot([], [], "o", color="tab:blue", ms=5,
                label="verified design as found (hollow: returned for several ε)")
    bad = [p for p in out["points"] if not p["verified"]]
    for p in bad:
        ax.axvline(p["epsilon_mm"], color="tab:red", lw=0.6, alpha=0.5)
    if bad:
        ax.plot([], [], color="tab:red", lw=0.6, label="ε with no verified design")
    if sw is not None:
        key = "dsr_idle_mm_s2" if term == "dsr_idle" else None
        if key and key in sw["rows"][0]:
            ax.plot([r["max_deflection_mm"] for r in sw["rows"]], [r[key] for r in sw["rows"]],
                    "--", color="tab:gray", label="soft-to-hard sweep (all rates × s)")
    if out.get("baseline"):
        b = out["baseline"]
        ax.plot([b["max_deflection_mm"]], [b["nvh"]], "s", color="tab:orange", label="baseline")
    ax.set_xlabel("max static mount deflection over the load cases (mm)")
    ax.set_ylabel(TERM_AXIS.get(term, term))
    ax.set_yscale("log")
    # labelled ticks at 1, 2, 5 × 10^k: a log axis with one decade still reads
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best", framealpha=0.9)  # clear of the points
    ax.set_title(f"{problem.name}: the lowest NVH for each allowed static deflection ε\n"
                 "(ε-constraint; every point verified; the baseline for reference)", fontsize=10)
    fig.tight_layout()
    report.save_figure(fig, path, 120)


def point_yaml(dp, point: dict, index: int, term: str) -> str:
    """A problem file with the point's design filled in: `mountopt modes`, `respond` and
    `check` run on it as on solve's design.yaml."""
    from mountopt.design import Design

    nvh = "–" if point["nvh"] is None else f"{point['nvh']:.4g}"
    header = (f"# Pareto point {index} written by `mountopt pareto {dp.problem.path}`: max static "
              f"deflection <= {point['epsilon_mm']:.4g} mm, {term} {nvh}, status "
              f"{point['status']}, verified {point['verified']}.\n# The original problem file "
              "is unchanged; this copy has the point's design filled in.\n")
    return Design.from_variables(point["variables"]).problem_text(
        dp.problem, header, name=f"{dp.problem.name}_pareto_{index:02d}")
