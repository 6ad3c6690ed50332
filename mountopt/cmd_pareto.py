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
from mountopt.model import units


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--points", type=int, default=30, help="points on the front")
    parser.add_argument("--no-sweep", action="store_true",
                        help="do not draw the soft-to-hard sweep on the plot")


def run(args) -> int:
    from mountopt.optim.design import design_problem
    from mountopt.optim.tradeoff import pareto, sweep

    problem = load(args)
    if args.points < 2:
        raise problem.error("--points", args.points, "expected at least 2 points")
    dp = design_problem(problem)
    folder = results_dir(args, problem, "pareto", outputs=(  # refused before any solve
        "pareto.json", "pareto.csv", "pareto.png", "designs/point_*.yaml"))
    bar = progress_bar("pareto solves", 2 * args.points)
    out = pareto(dp, args.points, progress=bar.update)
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


def plot(path, problem, out, sw) -> None:
    plt = report.pyplot()
    term = out["term"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    pts = [p for p in out["points"] if p["verified"]]
    ax.plot([p["max_deflection_mm"] for p in pts], [p["nvh"] for p in pts], "o-",
            color="tab:blue", ms=4, label="Pareto front (verified IPOPT)")
    bad = [p for p in out["points"] if not p["verified"]]
    if bad:
        for p in bad:
            ax.axvline(p["epsilon_mm"], color="tab:red", lw=0.6, alpha=0.5)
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
    ax.set_ylabel(term)
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(f"{problem.name}: NVH vs durability", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


class _Point:
    """The parts of a solve Result that `design_yaml` reads, for one front point."""

    def __init__(self, dp, variables: dict[str, float]):
        k = np.array([units.rate(variables[v.name]) for v in dp.variables])
        geometry = {gv.name: gv.from_entries(variables) for gv in dp.geometry}
        self.k, self.geometry = k, geometry
        self.variables = variables


def point_yaml(dp, point: dict, index: int, term: str) -> str:
    """A problem file with the point's design filled in: `mountopt modes`, `respond` and
    `check` run on it as on solve's design.yaml."""
    import yaml

    from mountopt.cmd_solve import design_yaml

    data = design_yaml(dp, _Point(dp, point["variables"]))
    data["name"] = f"{dp.problem.name}_pareto_{index:02d}"
    nvh = "–" if point["nvh"] is None else f"{point['nvh']:.4g}"
    header = (f"# Pareto point {index} written by `mountopt pareto {dp.problem.path}`: max static "
              f"deflection <= {point['epsilon_mm']:.4g} mm, {term} {nvh}, status "
              f"{point['status']}, verified {point['verified']}.\n# The original problem file "
              "is unchanged; this copy has the point's design filled in.\n")
    return header + yaml.safe_dump(data, sort_keys=False)
