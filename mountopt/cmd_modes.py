"""`mountopt modes FILE`: natural frequencies, KEF, mode names, energy per body, TRA angles."""

from __future__ import annotations

import textwrap

from mountopt import report
from mountopt.common import add_file_arguments, load, print_json, results_dir

OUTPUTS = ("modes.json", "modes.csv", "mode_shapes.csv", "kef_heatmap.png", "mode_map.png",
           "mode_shapes/mode_*.png")


def add_arguments(parser):
    add_file_arguments(parser)


def run(args) -> int:
    from mountopt.model.modal import solve_modes

    problem = load(args)
    out = results_dir(args, problem, outputs=OUTPUTS)
    modes = solve_modes(problem.system)
    ratio, source = report.isolation_ratio(problem.spec)
    body = excited_body(problem)
    rep = report.modes_dict(problem.system, modes, problem.excitation_hz, ratio, shapes=True,
                            axes_body=body)
    rep["isolation_ratio_source"] = source
    report.write_json(out / "modes.json", rep)
    report.write_modes_csv(out / "modes.csv", rep)
    report.write_mode_shapes_csv(out / "mode_shapes.csv", rep)
    figures = write_mode_figures(out, problem, rep, body)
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
    print("\n" + textwrap.fill(report.KEF_NOTE, report.TERMINAL_WIDTH))
    if rep.get("axes"):
        cg = ", ".join(f"{v:.1f}" for v in rep["axes"]["cg_mm"])
        print(f"\naxes of the {rep['axes']['body']} (CG [{cg}] mm):")
        print(report.format_table(report.AXES_HEADERS, report.axes_rows(rep["axes"]),
                                  "lllrrr"))
        print(textwrap.fill(rep["axes"]["note"], report.TERMINAL_WIDTH))
    written = [n for n in OUTPUTS if "*" not in n]
    print(f"wrote {out}/{', '.join(written)}"
          + (f", mode_shapes/ ({len(figures)} figures)" if figures else ""))
    return 0


def excited_body(problem) -> str | None:
    """The body whose modes get figures and axes: the excited body, else `engine`."""
    ex = problem.spec.excitation
    names = [b.name for b in problem.system.bodies]
    body = ex.body if ex is not None else "engine"
    return body if body in names else None


def write_mode_figures(out, problem, rep: dict, body: str | None) -> list[str]:
    """A mode-shape figure per mode of `body` (mode_shapes/mode_NN.png); older ones of the
    same folder that this run did not write are removed. Returns the names written."""
    from mountopt.common import clear_stale
    from mountopt.mode_figure import plot_mode_shape

    folder = out / "mode_shapes"
    written = []
    if body is not None and len(problem.system.body(body).dofs) == 6:
        for m in rep["modes"]:
            if max(m["body_energy"], key=m["body_energy"].get) != body:
                continue  # a mode of another body (most kinetic energy elsewhere)
            name = f"mode_{m['number']:02d}.png"
            plot_mode_shape(folder / name, problem.system, m, body, rep.get("axes"),
                            problem.name)
            written.append(name)
    if folder.is_dir():
        clear_stale(folder, tuple(p.name for p in folder.glob("mode_*.png")), set(written))
    return written
