"""`mountopt calibrate FILE --measured M.yaml`: fit the problem's `calibration.parameters`
(rates, masses, CG and point coordinates, inertia) to measured modes (mountopt.calibration).

Writes OUT/<problem-name>/calibrate/: calibration.json (the --json payload), calibrated.yaml
(FILE with only the calibrated values changed, comments kept, a header saying so; with
--posterior-tolerances its `tolerances:` carries the posterior), report.txt (the tables),
frequencies.png (measured vs model, before and after), mac.png (when shapes are measured) and
frf.png (transfer FRF points: measured, start and calibrated per path).
Exit codes: 0 calibrated, 1 not calibrated (not converged, not verified, a poor fit, or some
parameter combination the measurements cannot determine), 2 invalid input.
"""

from __future__ import annotations

import sys

from mountopt import report
from mountopt.cli import EXIT_NOT_MET, EXIT_OK
from mountopt.common import (
    add_file_arguments,
    add_no_plots_argument,
    clear_stale,
    load,
    print_json,
    results_dir,
)

OUTPUTS = ("calibration.json", "calibrated.yaml", "report.txt", "frequencies.png", "mac.png",
           "frf.png")
PLOTS = ("frequencies.png", "mac.png", "frf.png")


def add_arguments(parser):
    add_file_arguments(parser)
    add_no_plots_argument(parser)
    parser.add_argument("--measured", required=True, metavar="M.yaml",
                        help="measured modes: YAML `modes: [{frequency_hz, std_hz?, shape?}]` "
                        "(and FRF points `frf: [{rpm|frequency_hz, output: dsr, value, std}]` "
                        "or `[{frequency_hz, output: accelerance|mobility|receptance, "
                        "response: {body, direction, point_mm?}, reference: ..., value, std}]`,"
                        " and FRFs from a universal file's datasets 58: `uff: {file, nodes, "
                        "std_rel}`), a CSV with columns frequency_hz[, std_hz], or a universal "
                        "file (.uff, .unv: dataset 55, with pyuff)")
    parser.add_argument("--starts", type=int, default=8,
                        help="further seeded starts when the fit from the file's values leaves "
                        "a residual (default 8)")
    parser.add_argument("--seed", type=int, default=0, help="seed of those starts (default 0)")
    parser.add_argument("--posterior-tolerances", action="store_true",
                        help="write the posterior into calibrated.yaml's `tolerances:` "
                        "(± k std of each calibrated rate, mass and inertia factor) for "
                        "`robust` and `design.robust`")
    parser.add_argument("--tolerance-sigmas", type=float, default=3.0, metavar="K",
                        help="k of --posterior-tolerances (default 3)")


def run(args) -> int:
    from mountopt.calibration import calibration, check_options

    problem = load(args)
    check_options(args.starts, args.seed, args.tolerance_sigmas, "(command line)",
                  lambda option: f"--{option.replace('_', '-')}")
    folder = results_dir(args, problem, "calibrate", outputs=OUTPUTS)
    result = calibration(problem, args.measured, starts=args.starts, seed=args.seed,
                         posterior_tolerances=args.posterior_tolerances,
                         tolerance_sigmas=args.tolerance_sigmas).result
    payload = result.to_dict()
    from mountopt.calibration_report import (
        plot_frequencies,
        plot_frf,
        plot_mac,
        text_report,
        transfer_paths,
    )

    text = text_report(payload)
    report.write_json(folder / "calibration.json", payload)
    (folder / "calibrated.yaml").write_text(result.calibrated_yaml, encoding="utf-8")
    (folder / "report.txt").write_text(text + "\n", encoding="utf-8")
    written = {"calibration.json", "calibrated.yaml", "report.txt"}
    for w in payload["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    if args.json:
        print_json(payload)
    else:
        print(text)
    sys.stdout.flush()
    if not args.no_plots:
        plot_frequencies(folder / "frequencies.png", payload,
                         [p["start_hz"] for p in payload["pairs"]],
                         f"{problem.name}: calibration")
        written.add("frequencies.png")
        if payload["mac_matrix"] is not None:
            plot_mac(folder / "mac.png", payload, f"{problem.name}: calibration")
            written.add("mac.png")
        if transfer_paths(payload):
            plot_frf(folder / "frf.png", payload, f"{problem.name}: calibration")
            written.add("frf.png")
    clear_stale(folder, OUTPUTS, written)
    if not args.json:
        print(f"wrote {folder}/{', '.join(sorted(written))}")
    return EXIT_OK if payload["status"] == "calibrated" else EXIT_NOT_MET
