"""`mountopt modes FILE`: natural frequencies, KEF, mode names, energy per body, TRA angles."""

from __future__ import annotations

from mountopt import report
from mountopt.common import add_file_arguments, load, print_json, results_dir

OUTPUTS = ("modes.json", "modes.csv", "kef_heatmap.png", "mode_map.png")


def add_arguments(parser):
    add_file_arguments(parser)


def run(args) -> int:
    from mountopt.model.modal import solve_modes

    problem = load(args)
    out = results_dir(args, problem, outputs=OUTPUTS)
    modes = solve_modes(problem.system)
    ratio, source = report.isolation_ratio(problem.spec)
    rep = report.modes_dict(problem.system, modes, problem.excitation_hz, ratio)
    rep["isolation_ratio_source"] = source
    report.write_json(out / "modes.json", rep)
    report.write_modes_csv(out / "modes.csv", rep)
    title = f"{problem.name}: kinetic energy fractions"
    report.plot_kef_heatmap(out / "kef_heatmap.png", rep, title)
    report.plot_mode_map(out / "mode_map.png", {"modes": rep}, f"{problem.name}: mode map",
                         report.declared_windows(problem.spec))
    if args.json:
        print_json(rep)
        return 0
    f_exc = problem.excitation_hz
    print(f"{problem.name}: {problem.system.n} DOF, {len(problem.system.elements)} elements")
    if f_exc:
        ex = problem.spec.excitation
        lo, hi = rep["isolation_band_hz"]
        print(f"excitation: {ex.idle_rpm:g} rpm, order {ex.order:g} -> {f_exc:.2f} Hz; "
              f"isolation band {lo:.2f}-{hi:.2f} Hz (ratio {report.ratio_label(ratio)}, "
              f"{source})")
    print(report.modes_table(rep))
    print(f"\n{report.KEF_NOTE}")
    print(f"wrote {out}/{', '.join(OUTPUTS)}")
    return 0
