"""`mountopt modes FILE`: natural frequencies, KEF, mode names, energy per body, TRA angles."""

from __future__ import annotations

from mountopt import report
from mountopt.common import add_file_arguments, load, print_json, results_dir


def add_arguments(parser):
    add_file_arguments(parser)


def run(args) -> int:
    from model.modal import solve_modes

    problem = load(args)
    modes = solve_modes(problem.system)
    rep = report.modes_dict(problem.system, modes, problem.excitation_hz)
    out = results_dir(args, problem)
    report.write_json(out / "modes.json", rep)
    report.write_modes_csv(out / "modes.csv", rep)
    title = f"{problem.name}: kinetic energy fractions"
    report.plot_kef_heatmap(out / "kef_heatmap.png", rep, title)
    report.plot_mode_map(out / "mode_map.png", {"modes": rep}, f"{problem.name}: mode map")
    if args.json:
        print_json(rep)
        return 0
    f_exc = problem.excitation_hz
    print(f"{problem.name}: {problem.system.n} DOF, {len(problem.system.elements)} elements")
    if f_exc:
        ex = problem.spec.excitation
        print(f"excitation: {ex.idle_rpm:g} rpm, order {ex.order:g} -> {f_exc:.2f} Hz; "
              f"isolation band {f_exc / report.ISOLATION_RATIO:.2f}-"
              f"{f_exc * report.ISOLATION_RATIO:.2f} Hz")
    print(report.modes_table(rep))
    print(f"\n{report.KEF_NOTE}")
    print(f"wrote {out}/modes.json, modes.csv, kef_heatmap.png, mode_map.png")
    return 0
