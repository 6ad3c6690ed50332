"""`mountopt sweep FILE`: scale rates from soft to hard (the paper's optimisation programme)."""

from __future__ import annotations

import numpy as np

from mountopt import report
from mountopt.cli import EXIT_NOT_MET, EXIT_OK
from mountopt.common import add_file_arguments, load, print_json, progress_bar, results_dir


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--from", dest="lo", type=float, default=0.3, help="softest scale")
    parser.add_argument("--to", dest="hi", type=float, default=3.0, help="hardest scale")
    parser.add_argument("--steps", type=int, default=50, help="number of scales (log spaced)")
    parser.add_argument("--rates", help="comma list of variables or elements to scale "
                        "(default: every design variable)")


def run(args) -> int:
    from mountopt.model.problem import ProblemError
    from mountopt.model.schema import MAX_SWEEP_POINTS
    from mountopt.optim.design import design_problem
    from mountopt.optim.tradeoff import sweep

    problem = load(args)
    if args.steps > MAX_SWEEP_POINTS:  # the cap of excitation.sweep_points
        raise ProblemError("(command line)", "--steps", args.steps,
                           f"expected at most {MAX_SWEEP_POINTS} scales (the limit of "
                           "excitation.sweep_points)")
    if not (0 < args.lo < args.hi) or args.steps < 2:
        raise problem.error("--from/--to/--steps", [args.lo, args.hi, args.steps],
                            "expected 0 < from < to and at least 2 steps")
    dp = design_problem(problem)
    # refused before any work when an output would replace an input
    folder = results_dir(args, problem, "sweep", outputs=("sweep.json", "sweep.csv", "sweep.png"))
    scales = np.geomspace(args.lo, args.hi, args.steps)
    bar = progress_bar("sweep", len(scales))
    out = sweep(dp, scales, args.rates, progress=bar.update)
    bar.close()
    report.write_json(folder / "sweep.json", out)
    rows = out["rows"]
    n_eng = max(len(r["engine_modes"]) for r in rows)
    headers = ["scale", "feasible", "rate bounds", "objective"] + [f"engine mode {i + 1} Hz"
                                                                   for i in range(n_eng)]
    has_dsr, has_defl = "dsr_idle_mm_s2" in rows[0], "max_deflection_mm" in rows[0]
    headers += (["DSR mm/s2"] if has_dsr else []) + (["max defl mm"] if has_defl else [])
    table = []
    for r in rows:
        outside = r["outside_bounds"]
        cells = [f"{r['scale']:.3f}", "yes" if r["feasible"] else "no",
                 f"{len(outside)} outside" if outside else "ok", f"{r['objective']:.4g}"]
        f = [f"{m['frequency_hz']:.2f} {m['name'].split(' ', 1)[1]} "
             f"({m['decoupling_percent']:.0f}%)" for m in r["engine_modes"]]
        cells += f + [""] * (n_eng - len(f))
        cells += ([f"{r['dsr_idle_mm_s2']:.2f}"] if has_dsr else [])
        cells += ([f"{r['max_deflection_mm']:.2f}"] if has_defl else [])
        table.append(cells)
    report.write_csv(folder / "sweep.csv", headers, table)
    plot(folder / "sweep.png", problem, dp, out)
    # no scale meets every constraint within the bounds: a target not met, as for check
    code = EXIT_OK if out["recommended"] is not None else EXIT_NOT_MET
    if args.json:
        print_json(out)
        return code
    print(report.format_table(headers, table))
    print()
    for t in out["transitions"]:
        print(f"{t['constraint']}: {t['event']} between scale {t['between'][0]:.3f} and "
              f"{t['between'][1]:.3f}")
    rec = out["recommended"]
    print(f"\nrecommended scale: {'none feasible' if rec is None else f'{rec:.3f}'} "
          f"(the scale with the best objective among those meeting every constraint with "
          f"every rate within its bounds); {len(rows)} scales in "
          f"{out['wall_time_s']:.2f} s")
    print(f"wrote {folder}/sweep.json, sweep.csv, sweep.png")
    return code


def plot(path, problem, dp, out) -> None:
    plt = report.pyplot()
    rows = out["rows"]
    s = np.array(out["scales"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    n_eng = max(len(r["engine_modes"]) for r in rows)
    for i in range(n_eng):
        f = [r["engine_modes"][i]["frequency_hz"] if i < len(r["engine_modes"]) else np.nan
             for r in rows]
        a1.plot(s, f, lw=1.3)
    f_exc = dp.f_exc
    if f_exc:
        ratio = report.isolation_ratio(problem.spec)[0]
        a1.axhspan(*report.isolation_band(f_exc, ratio), color="tab:red", alpha=0.12,
                   label=f"isolation band, ratio {report.ratio_label(ratio)}")
        a1.axhline(f_exc, color="tab:red", lw=1, label=f"excitation {f_exc:.2f} Hz")
    feas = np.array([r["feasible"] for r in rows])
    for x, ok in zip(s, feas, strict=True):
        if ok:
            a1.axvline(x, color="tab:green", alpha=0.08, lw=4)
    a1.set_xscale("log")
    a1.set_xlabel("rate scale")
    a1.set_ylabel("engine mode frequency (Hz)")
    a1.legend(fontsize=7)
    a1.set_title("engine modes (green: all constraints met)", fontsize=9)
    if "dsr_idle_mm_s2" in rows[0]:
        a2.plot(s, [r["dsr_idle_mm_s2"] for r in rows], color="tab:blue")
        a2.set_ylabel("DSR acceleration at idle (mm/s²)", color="tab:blue")
    if "max_deflection_mm" in rows[0]:
        a3 = a2.twinx()
        a3.plot(s, [r["max_deflection_mm"] for r in rows], color="tab:orange")
        a3.set_ylabel("max static mount deflection (mm)", color="tab:orange")
    if out["recommended"] is not None:
        a2.axvline(out["recommended"], color="tab:green", ls="--", label="recommended")
        a2.legend(fontsize=7)
    a2.set_xscale("log")
    a2.set_xlabel("rate scale")
    a2.set_title("NVH (soft) vs durability (hard)", fontsize=9)
    fig.suptitle(f"{problem.name}: soft-to-hard sweep", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
