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


def check_arguments(args, problem) -> None:
    """The options checked before any work (also by the service, at submit)."""
    from mountopt.design_search import check_sweep

    check_sweep(problem, args.lo, args.hi, args.steps, "(command line)",
                ("--steps", "--from/--to/--steps"))


def run(args) -> int:
    from mountopt.design_search import sweep_run
    from mountopt.optim.design import design_problem

    problem = load(args)
    check_arguments(args, problem)
    dp = design_problem(problem)
    # refused before any work when an output would replace an input
    folder = results_dir(args, problem, "sweep", outputs=("sweep.json", "sweep.csv", "sweep.png"))
    bar = progress_bar("sweep", args.steps)
    out = sweep_run(problem, lo=args.lo, hi=args.hi, steps=args.steps, rates=args.rates,
                    progress=bar.update).to_dict()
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
    print(report.format_table(*terminal_table(rows, has_dsr, has_defl)))
    print(f"(engine mode frequencies in ascending order; their names and KEF at each scale are in "
          f"{folder}/sweep.csv)")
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


def terminal_table(rows, has_dsr: bool, has_defl: bool):
    """The sweep for the terminal (within 100 columns): the engine modes as one list of
    frequencies; sweep.csv has each mode's name and KEF."""
    headers = ["scale", "ok", "rate bounds", "objective", "engine modes Hz"]
    headers += (["DSR mm/s²"] if has_dsr else []) + (["max defl mm"] if has_defl else [])
    table = []
    for r in rows:
        cells = [f"{r['scale']:.3f}", "yes" if r["feasible"] else "no",
                 f"{len(r['outside_bounds'])} outside" if r["outside_bounds"] else "ok",
                 f"{r['objective']:.4g}",
                 " ".join(f"{m['frequency_hz']:.2f}" for m in r["engine_modes"])]
        cells += ([f"{r['dsr_idle_mm_s2']:.2f}"] if has_dsr else [])
        cells += ([f"{r['max_deflection_mm']:.2f}"] if has_defl else [])
        table.append(cells)
    return headers, table, "rllrl" + "r" * (has_dsr + has_defl)


SCALE_TICKS = (0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.5, 2, 3, 5, 7, 10)


def _scale_axis(ax, s) -> None:
    """A log rate-scale axis with a few plain labels (no overlapping minor labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    ax.set_xscale("log")
    ticks = [t for t in SCALE_TICKS if s.min() * 0.999 <= t <= s.max() * 1.001]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(lambda v, _: f"×{v:g}")
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("rate scale s (every swept rate × s)")


def baseline_line(ax, s):
    """The declared rates (×1), where the sweep's scale axis includes it."""
    if s.min() <= 1.0 <= s.max():
        return ax.axvline(1.0, color="black", lw=1.0, ls=":", label="baseline (×1)")
    return ax.plot([], [], color="black", ls=":", label="baseline (×1) outside the sweep")[0]


def deflection_limits_met(rows):
    """Per scale: every declared deflection limit holds (None without deflection limits)."""
    names = [n for n in rows[0]["checks"] if n.startswith("deflection ")]
    if not names:
        return None
    return np.array([all(r["checks"][n] for n in names) for r in rows])


def runs(s, mask) -> list[tuple[float, float]]:
    """(first, last) scale of each run of consecutive scales where `mask` holds."""
    out, start = [], None
    for k, ok in enumerate(mask):
        if ok and start is None:
            start = k
        if start is not None and (not ok or k == len(mask) - 1):
            out.append((float(s[start]), float(s[k if ok else k - 1])))
            start = None
    return out


def plot(path, problem, dp, out) -> None:
    plt = report.pyplot()
    rows = out["rows"]
    s = np.array(out["scales"])
    has_dsr, has_defl = "dsr_idle_mm_s2" in rows[0], "max_deflection_mm" in rows[0]
    two = has_dsr or has_defl  # no NVH or durability data: no empty right-hand panel
    windows = report.declared_windows(problem.spec)
    ratios = [5] + ([0.32 * len(windows) + 0.2] if windows else []) + ([5] if two else [])
    fig, axes = plt.subplots(1, len(ratios), figsize=(2.6 * sum(ratios) / 2 + 1, 4.8),
                             squeeze=False, gridspec_kw={"width_ratios": ratios})
    a1 = axes[0, 0]
    n_eng = max(len(r["engine_modes"]) for r in rows)
    near_one = int(np.argmin(np.abs(np.log(s))))
    for i in range(n_eng):
        f = [r["engine_modes"][i]["frequency_hz"] if i < len(r["engine_modes"]) else np.nan
             for r in rows]
        # named at the scale nearest ×1 where it exists (the engine's mode count can change)
        at = min((k for k, r in enumerate(rows) if i < len(r["engine_modes"])),
                 key=lambda k: abs(k - near_one))
        name = rows[at]["engine_modes"][i]["name"].split(" ", 1)[1]
        a1.plot(s, f, lw=1.4, label=f"engine mode {i + 1} ({name} at ×{s[at]:.2g})")
    f_exc = dp.f_exc
    if f_exc:
        ratio = report.isolation_ratio(problem.spec)[0]
        lo, hi = report.isolation_band(f_exc, ratio)
        a1.axhspan(lo, hi, color="tab:red", alpha=0.12,
                   label=f"isolation band {lo:.2f}–{hi:.2f} Hz (ratio "
                         f"{report.ratio_label(ratio)})")
        a1.axhline(f_exc, color="tab:red", lw=1, label=f"excitation {f_exc:.2f} Hz")
    top = max(np.nanmax([m["frequency_hz"] for r in rows for m in r["engine_modes"]]),
              f_exc * 1.5 if f_exc else 0) * 1.1
    if windows:  # per-mode windows: bars in a strip of their own beside the modes
        aw = axes[0, 1]
        for k, (labs, wlo, whi) in enumerate(windows):
            aw.plot([k, k], [wlo, min(whi, top)], color="tab:purple", lw=6, alpha=0.45,
                    solid_capstyle="butt")
            aw.text(k + 0.12, wlo, f"{labs}: {wlo:g}–{whi:g} Hz", rotation=90, fontsize=7.5,
                    va="bottom", ha="left", color="tab:purple")
        aw.set_xlim(-0.5, len(windows))
        aw.set_ylim(0, top)
        aw.set_xticks([])
        aw.tick_params(labelleft=False)
        aw.set_title("declared\nwindows", fontsize=8)
    feas = np.array([r["feasible"] for r in rows])
    for k, (x, ok) in enumerate(zip(s, feas, strict=True)):
        if ok:
            a1.axvline(x, color="tab:green", alpha=0.12, lw=4,
                       label="all constraints met" if k == int(np.argmax(feas)) else None)
    if not feas.any():
        a1.text(0.98, 0.03, "no scale meets every constraint", transform=a1.transAxes,
                ha="right", va="bottom", fontsize=8, color="tab:red")
    baseline_line(a1, s)
    a1.set_ylim(0, top)
    _scale_axis(a1, s)
    a1.set_ylabel("engine mode frequency (Hz)")
    a1.legend(fontsize=7.5, loc="upper left", framealpha=0.9)
    a1.set_title("engine modes against the rate scale", fontsize=9)
    if two:
        a2 = axes[0, -1]
        handles = []
        if has_dsr:
            handles += a2.plot(s, [r["dsr_idle_mm_s2"] for r in rows], color="tab:blue",
                               label="DSR acceleration at idle")
            a2.set_ylabel("DSR acceleration at idle (mm/s²)", color="tab:blue")
        a3 = a2.twinx() if has_dsr and has_defl else a2
        if has_defl:
            handles += a3.plot(s, [r["max_deflection_mm"] for r in rows], color="tab:orange",
                               label="max static mount deflection")
            a3.set_ylabel("max static mount deflection (mm)", color="tab:orange")
        met = deflection_limits_met(rows)
        if met is not None:
            for lo, hi in runs(s, met):
                a2.axvspan(lo, hi, color="tab:orange", alpha=0.1, lw=0, zorder=0)
            handles.append(plt.Rectangle((0, 0), 1, 1, color="tab:orange", alpha=0.1,
                                         label="every deflection limit met" if met.any() else
                                         "no scale meets every deflection limit"))
        handles.append(baseline_line(a2, s))
        if out["recommended"] is not None:
            handles.append(a2.axvline(out["recommended"], color="tab:green", ls="--",
                                      label=f"recommended ×{out['recommended']:.3g}"))
        a2.legend(handles=handles, fontsize=7.5, loc="upper center", framealpha=0.9)
        _scale_axis(a2, s)
        a2.set_title("NVH (soft is better) against durability (hard is better)" if has_dsr
                     and has_defl else "durability" if has_defl else "NVH", fontsize=9)
    verdict = (f"yes, ×{s[feas].min():.3g} to ×{s[feas].max():.3g}" if feas.any() else
               f"no scale in ×{s.min():.3g} to ×{s.max():.3g} does")
    fig.suptitle(f"{problem.name}: can scaling every rate together meet every constraint? "
                 f"{verdict}", fontsize=10)
    fig.tight_layout()
    report.save_figure(fig, path, 120)
