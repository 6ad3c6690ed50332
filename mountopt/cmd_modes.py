"""`mountopt modes FILE`: natural frequencies, KEF, mode names, energy per body, TRA angles,
mode shapes and the torque-roll and elastic axes."""

from __future__ import annotations

import sys
import textwrap

from mountopt import report
from mountopt.common import (
    add_file_arguments,
    add_no_plots_argument,
    clear_stale,
    load,
    print_json,
    results_dir,
)

OUTPUTS = ("modes.json", "modes.csv", "mode_shapes.csv", "kef_heatmap.png", "mode_map.png",
           "mode_shapes/mode_*.png")  # the last only with --shapes
PLOTS = ("kef_heatmap.png", "mode_map.png")


def add_arguments(parser):
    add_file_arguments(parser)
    plots = parser.add_mutually_exclusive_group()
    add_no_plots_argument(plots)
    # opt-in (issue 26): six three-view figures cost more than the rest of `modes` together
    plots.add_argument("--shapes", action="store_true",
                       help="also draw a three-view mode-shape figure per mode of the excited "
                       "body (mode_shapes/mode_NN.png); without it an older run's are removed")


def run(args) -> int:
    from mountopt.analysis import excited_body, modes

    problem = load(args)
    out = results_dir(args, problem, outputs=OUTPUTS)
    rep = modes(problem).to_dict()
    ratio, source = rep["isolation_ratio"], rep["isolation_ratio_source"]
    body = excited_body(problem)
    report.write_json(out / "modes.json", rep)
    report.write_modes_csv(out / "modes.csv", rep)
    report.write_mode_shapes_csv(out / "mode_shapes.csv", rep)
    # the table first: drawing takes longer than the analysis
    if args.json:
        print_json(rep)
    else:
        _print_table(problem, rep, ratio, source)
    sys.stdout.flush()
    written = [name for name in OUTPUTS if name not in PLOTS and "*" not in name]
    figures = []
    if not args.no_plots:
        report.plot_kef_heatmap(out / "kef_heatmap.png", rep,
                                f"{problem.name}: which DOFs each mode moves (kinetic energy "
                                "fraction per DOF, %)")
        report.plot_mode_map(out / "mode_map.png", {"modes": rep},
                             f"{problem.name}: {report.frequencies_phrase(problem)} of each "
                             "body against "
                             "the idle excitation and its isolation band",
                             report.declared_windows(problem.spec))
        written += PLOTS
    # an older run's mode-shape figures are removed unless this run draws them again
    figures = write_mode_figures(out, problem, rep, body if args.shapes else None)
    clear_stale(out, OUTPUTS, set(written))  # no older plot beside the new tables
    if not args.json:
        print(f"wrote {out}/{', '.join(written)}"
              + (f", mode_shapes/ ({len(figures)} figures)" if figures else ""))
        if not args.no_plots and not args.shapes and has_shape_figures(problem, body):
            print("mode-shape figures (mode_shapes/mode_NN.png): add --shapes")
    return 0


def has_shape_figures(problem, body: str | None) -> bool:
    """`--shapes` would draw figures: the excited body has all six DOFs."""
    return body is not None and len(problem.system.body(body).dofs) == 6


def _print_table(problem, rep, ratio, source) -> None:
    f_exc = problem.excitation_hz
    print(f"{problem.name}: {problem.system.n} DOF, {len(problem.system.elements)} elements")
    if f_exc:
        ex = problem.spec.excitation
        lo, hi = rep["isolation_band_hz"]
        print(f"excitation: {ex.idle_rpm:g} rpm, order {ex.order:g} -> {f_exc:.2f} Hz")
        print(f"isolation band {lo:.2f}-{hi:.2f} Hz (ratio {report.ratio_label(ratio)}, "
              f"{source})")
    print(report.modes_table(rep))
    print("\n" + textwrap.fill(report.KEF_NOTE, report.TERMINAL_WIDTH))
    if rep.get("axes"):
        cg = ", ".join(f"{v:.1f}" for v in rep["axes"]["cg_mm"])
        print(f"\naxes of the {rep['axes']['body']} (CG [{cg}] mm):")
        print(report.format_table(report.AXES_HEADERS, report.axes_rows(rep["axes"]),
                                  "lllrrr"))
        print(textwrap.fill(rep["axes"]["note"], report.TERMINAL_WIDTH))


def write_mode_figures(out, problem, rep: dict, body: str | None) -> list[str]:
    """A mode-shape figure per mode of `body` (mode_shapes/mode_NN.png); older ones of the
    same folder that this run did not write are removed. Returns the names written."""
    from mountopt.mode_figure import ModeShapeFigure

    folder = out / "mode_shapes"
    written = []
    if has_shape_figures(problem, body):
        # a mode of another body (most kinetic energy elsewhere) gets no figure
        own = [m for m in rep["modes"] if max(m["body_energy"], key=m["body_energy"].get) == body]
        figure = ModeShapeFigure(problem.system, body, rep.get("axes"), problem.name) \
            if own else None
        try:
            for m in own:  # one figure, its background drawn once
                name = f"mode_{m['number']:02d}.png"
                figure.save(folder / name, m)
                written.append(name)
        finally:
            if figure is not None:
                figure.close()
    if folder.is_dir():
        clear_stale(folder, tuple(p.name for p in folder.glob("mode_*.png")), set(written))
    return written
