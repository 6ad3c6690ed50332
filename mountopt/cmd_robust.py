"""`mountopt robust FILE [--design DESIGN.yaml]`: Monte Carlo of a design over the production
tolerances declared under `tolerances:` (optim.monte_carlo).

Reports the yield, P(every declared constraint met), with its 95 % Wilson interval and the
samples a given interval half-width needs; each constraint's violation probability, its worst
sampled margin and the worst corner of the tolerance box; each engine mode's frequency
percentiles (5/50/95) and histogram against the isolation band and windows; and the
elasticities ∂ln f/∂ln k of the engine modes to every rate at the nominal design.

The chunks of samples run on local processes (default), here (--serial) or on a Dask cluster
(--dask-scheduler); each chunk has its own seed from (--seed, chunk index), so all three give
the same numbers. Writes OUT/<problem-name>/robust/: robust.json, constraints.csv, modes.csv,
elasticities.csv, mode_histograms.png and elasticities.png (not with --no-plots).
Exit codes: 0 the Monte Carlo ran (whatever the yield), 2 invalid input.
"""

from __future__ import annotations

import numpy as np

from mountopt import report
from mountopt.cli import EXIT_OK
from mountopt.common import (
    add_file_arguments,
    add_no_plots_argument,
    clear_stale,
    load,
    print_json,
    results_dir,
)

OUTPUTS = ("robust.json", "constraints.csv", "modes.csv", "elasticities.csv",
           "mode_histograms.png", "elasticities.png")
PLOTS = ("mode_histograms.png", "elasticities.png")


def add_arguments(parser):
    add_file_arguments(parser)
    add_no_plots_argument(parser)
    parser.add_argument("--design", metavar="DESIGN.yaml",
                        help="the problem with only its design variables changed, as for "
                        "`check --design` (e.g. the design.yaml of `mountopt solve`); default: "
                        "the baseline rates")
    parser.add_argument("--samples", type=int, default=10_000,
                        help="Monte Carlo samples (default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--half-width", type=float, default=1.0, metavar="PERCENT",
                        help="yield interval half-width (percentage points) for the "
                        "samples-needed estimate (default 1)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--dask-scheduler", metavar="ADDRESS",
                       help="run the chunks on this Dask scheduler (tcp://host:8786)")
    where.add_argument("--serial", action="store_true",
                       help="run the chunks in this process, one after the other")


def _executor(args):
    from mountopt.executor import Dask, LocalProcesses, Serial

    if args.serial:
        return Serial(), "serial"
    if args.dask_scheduler:
        from mountopt.cmd_serve import _check_scheduler
        from mountopt.model.problem import ProblemError

        _check_scheduler(args.dask_scheduler, ProblemError)
        return Dask(args.dask_scheduler), f"dask {args.dask_scheduler}"
    ex = LocalProcesses()
    return ex, f"local processes ({ex.workers})"


def run(args) -> int:
    from mountopt.analysis import check_input, check_robust_options, robustness

    problem = load(args)
    check_robust_options(problem, args.samples, args.seed, args.half_width, "(command line)",
                         lambda option: f"--{option.replace('_', '-')}")
    inp = check_input(problem, args.design)  # a design file is refused before any folder
    folder = results_dir(args, problem, "robust", outputs=OUTPUTS)
    executor, where = _executor(args)
    with executor:
        out, dp, mc = robustness(inp, samples=args.samples, seed=args.seed,
                                 half_width=args.half_width, executor=executor, where=where)
    result = mc.result
    payload = out.to_dict()
    report.write_json(folder / "robust.json", payload)
    _write_csvs(folder, result)
    written = {"robust.json", "constraints.csv", "modes.csv", "elasticities.csv"}
    if not args.no_plots:
        plot_histograms(folder / "mode_histograms.png", problem, dp, mc)
        plot_elasticities(folder / "elasticities.png", problem, result.elasticities,
                          result.tolerances)
        written |= set(PLOTS)
    clear_stale(folder, OUTPUTS, written)
    if args.json:
        print_json(payload)
    else:
        print_text(payload, result, folder, written)
    return EXIT_OK


# ------------------------------------------------------------------------------- tables


def _write_csvs(folder, result) -> None:
    report.write_csv(folder / "constraints.csv",
                     ["constraint", "violations", "violation_probability", "nominal_margin",
                      "worst_sampled_margin", "worst_corner_margin", "worst_corner_satisfied",
                      "worst_corner"],
                     [[c.name, c.violations, c.violation_probability, c.nominal_margin,
                       c.worst_sampled_margin, c.worst_corner.margin, c.worst_corner.satisfied,
                       " ".join(f"{n}{'+' if e > 0 else '-'}" for n, e in c.worst_corner.ends)]
                      for c in result.constraints])
    report.write_csv(folder / "modes.csv",
                     ["mode", "nominal_hz", "p5_hz", "p50_hz", "p95_hz", "min_hz", "max_hz",
                      "unidentified"],
                     [[m.label, m.nominal_hz, m.p5, m.p50, m.p95, m.low, m.high, m.unidentified]
                      for m in result.modes])
    el = result.elasticities
    report.write_csv(folder / "elasticities.csv", ["mode", "frequency_hz", *el.rates, "sum"],
                     [[m, f, *row, sum(row)] for m, f, row in
                      zip(el.modes, el.frequencies_hz, el.values, strict=True)])


def print_text(payload, result, folder, written) -> None:
    y = result.yield_estimate
    print(f"{payload['problem']}: Monte Carlo of the {payload['design_source']} design, "
          f"{y.samples} samples (seed {result.seed}, {payload['executor']}, "
          f"{payload['wall_time_s']:.1f} s)")
    print(f"tolerances: {_tolerance_summary(result.tolerances)}")
    print(f"yield (every declared constraint met): {100 * y.value:.2f} % "
          f"(95 % Wilson interval {100 * y.low:.2f}-{100 * y.high:.2f} %)")
    need = payload["samples_needed"]
    print(f"samples for a ±{need['half_width_percent']:g} % interval at this yield: "
          f"{need['samples']}")
    print()
    rows = sorted(result.constraints, key=lambda c: (-c.violations, c.worst_corner.margin))
    shown = [c for c in rows if c.violations or not c.worst_corner.satisfied][:15] or rows[:5]
    table = [[c.name, f"{100 * c.violation_probability:.2f}", f"{c.nominal_margin:+.3f}",
              f"{c.worst_sampled_margin:+.3f}", f"{c.worst_corner.margin:+.3f}"]
             for c in shown]
    print(report.format_table(["constraint", "P(violated) %", "nominal", "worst sample",
                               "worst corner"], table, "lrrrr"))
    rest = len(result.constraints) - len(shown)
    print(f"(margins relative to the limit; {rest} more constraint(s) in constraints.csv; "
          f"{result.constraints[0].corner_method})" if result.constraints else "")
    print()
    print(report.format_table(
        ["engine mode", "nominal Hz", "p5", "p50", "p95", "unidentified"],
        [[m.label, f"{m.nominal_hz:.3f}", f"{m.p5:.3f}", f"{m.p50:.3f}", f"{m.p95:.3f}",
          m.unidentified] for m in result.modes], "lrrrrr"))
    if result.dsr_percentiles:
        p5, p50, p95 = result.dsr_percentiles
        print(f"DSR at idle (worst over {len(result.speeds_rpm)} speed(s)): p5 {p5:.2f}, "
              f"p50 {p50:.2f}, p95 {p95:.2f} mm/s²")
    print()
    el = result.elasticities
    print("largest elasticities ∂ln f/∂ln k (each mode's sum over all rates is 1/2 with "
          "constant rates, more where mounts stiffen with frequency):")
    for m, f, row in zip(el.modes, el.frequencies_hz, el.values, strict=True):
        top = sorted(zip(el.rates, row, strict=True), key=lambda t: -abs(t[1]))[:3]
        print(f"  {m} ({f:.2f} Hz): " + ", ".join(f"{r} {v:.3f}" for r, v in top))
    for n in result.notes:
        print(f"note: {n}")
    print(f"wrote {folder}/{', '.join(sorted(written))}")


def _tolerance_summary(tol) -> str:
    rates = tol.rates[tol.rates > 0]
    lo, hi = (100 * rates.min(), 100 * rates.max()) if rates.size else (0, 0)
    spread = f"{lo:g} %" if lo == hi else f"{lo:g}-{hi:g} %"
    text = f"{len(rates)} rates at ±{spread}" if rates.size else "no rate"
    text += f", {tol.correlation}"
    if tol.varies_bodies:
        text += ", body masses/inertias"
    if tol.idle_rpm_band:
        text += f", idle ±{tol.idle_rpm_band:g} rpm"
    return text + " (uniform)"


# -------------------------------------------------------------------------------- plots


def plot_histograms(path, problem, dp, mc) -> None:
    """One histogram per engine mode, with the isolation band and the mode's windows."""
    from mountopt.optim.constraints import Band, Window, declared_constraints

    plt = report.pyplot()
    labels = mc.labels
    cols = 3
    rows = -(-len(labels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.0 * rows + 0.6), squeeze=False)
    constraints = declared_constraints(dp)
    bands = [c for c in constraints if isinstance(c, Band)]
    modes = {m.label: m for m in mc.result.modes}
    for ax, (j, label) in zip(axes.flat, enumerate(labels), strict=False):
        f = mc.frequencies[:, j]
        f = f[~np.isnan(f)]
        spread = modes[label]
        if f.size:
            counts, _, _ = ax.hist(f, bins=50, color="tab:blue", alpha=0.75)
            ax.set_ylim(0, 1.45 * counts.max())  # headroom: the legend clear of the bars
        for b in bands:
            ax.axvspan(b.lo_hz, b.hi_hz, color="tab:red", alpha=0.12,
                       label=f"{b.source} band {b.lo_hz:.2f}–{b.hi_hz:.2f} Hz")
        for w in (c for c in constraints if isinstance(c, Window) and c.label == label):
            for edge in (w.lo_hz, w.hi_hz):
                if edge < 1e5:
                    ax.axvline(edge, color="tab:purple", lw=1.5)
            ax.plot([], [], color="tab:purple", label=f"window {w.lo_hz:g}–{w.hi_hz:g} Hz")
        for q, ls in ((spread.p5, ":"), (spread.p50, "-"), (spread.p95, ":")):
            ax.axvline(q, color="k", lw=1, ls=ls)
        ax.plot([], [], color="k", ls=":", label="p5 / p95")
        # the spread itself, widened to a band or window edge only where one is near it
        span = max(spread.high - spread.low, 1e-3 * max(spread.high, 1.0)) if f.size else 1.0
        lo, hi = (spread.low, spread.high) if f.size else (0.0, 1.0)
        edges = [e for b in bands for e in (b.lo_hz, b.hi_hz)] + [
            e for c in constraints if isinstance(c, Window) and c.label == label
            for e in (c.lo_hz, c.hi_hz)]
        near = [e for e in edges if lo - 2 * span <= e <= hi + 2 * span]
        lo, hi = min([lo, *near]), max([hi, *near])
        pad = max(0.15 * (hi - lo), 1e-3 * max(abs(hi), 1.0))  # no scatter: a visible span
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_title(f"{label}: p50 {spread.p50:.2f} Hz (nominal {spread.nominal_hz:.2f})",
                     fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("samples")
        ax.legend(fontsize=6.5, loc="upper right", framealpha=0.9)
    for ax in list(axes.flat)[len(labels):]:
        ax.set_visible(False)
    y = mc.result.yield_estimate
    fig.suptitle(f"{problem.name}: do the engine modes stay clear of the band and windows "
                 f"under production tolerances? ({y.samples} samples; yield of every "
                 f"constraint {100 * y.value:.1f} %)", fontsize=10)
    fig.tight_layout()
    report.save_figure(fig, path, 110)


def plot_elasticities(path, problem, el, tol) -> None:
    """Heat map ∂ln f/∂ln k: engine modes × the toleranced rates (all rates if none is)."""
    plt = report.pyplot()
    values = np.array(el.values)
    keep = np.flatnonzero(tol.rates > 0)
    if keep.size == 0:
        keep = np.arange(len(el.rates))
    keep = keep[np.abs(values[:, keep]).max(axis=0) > 0] if values.size else keep
    data = values[:, keep]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.42 * len(keep) + 2.5), 0.5 * len(el.modes) + 2.2))
    top = float(np.abs(data).max()) if data.size else 1.0
    im = ax.imshow(data, cmap="viridis", vmin=0, vmax=max(top, 1e-12), aspect="auto")
    ax.set_xticks(range(len(keep)), [el.rates[i] for i in keep], rotation=70, ha="right",
                  fontsize=7)
    ax.set_yticks(range(len(el.modes)), [f"{m} ({f:.2f} Hz)" for m, f in
                                         zip(el.modes, el.frequencies_hz, strict=True)],
                  fontsize=8)
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            if data[i, j] >= 0.005:
                ax.text(j, i, f"{data[i, j]:.2f}", ha="center", va="center", fontsize=6,
                        color="w" if data[i, j] < 0.6 * top else "k")
    fig.colorbar(im, ax=ax, label="∂ln f / ∂ln k")
    ax.set_title(f"{problem.name}: elasticity of the engine modes to the toleranced rates "
                 "(a row sums to 1/2 over all rates with constant rates)", fontsize=9)
    fig.tight_layout()
    report.save_figure(fig, path, 120)
