"""`mountopt respond FILE`: harmonic response at idle, DSR acceleration over rpm, load cases.

Runs the parts the file supports. The harmonic part (needs `excitation` and `dsr`): the
excitation frequency at idle, the DSR acceleration at idle (mm/s², root-sum-square over the
declared orders, each order listed), the modes contributing most at idle, the mount forces and
the rpm sweep (at least one point per 5 rpm inside every declared speed band: the idle band
of tolerances.idle_rpm_band, the speeds exciting the isolation band, each with its worst DSR,
shaded in the plot); it writes sweep.csv and dsr_sweep.png. The load-case part (needs `load_cases`):
the static load-case table with pass/fail per declared limit; it writes load_cases.csv and
load_cases.png. response.json says which parts ran (`parts`) and why one did not (`notes`).
Exit 0 (the limit verdicts are reported, not judged); 2 on invalid input, or when the file
supports neither part.
"""

from __future__ import annotations

import textwrap

from mountopt import report
from mountopt.analysis import order_key
from mountopt.common import (
    add_file_arguments,
    add_no_plots_argument,
    clear_stale,
    load,
    print_json,
    results_dir,
)

TOP_MODES = 5
SHOWN_LIMITS = 12  # a longer deflection-limit table prints its smallest margins first
OUTPUTS = ("response.json", "sweep.csv", "dsr_sweep.png", "dsr_iso2631.png", "campbell.png",
           "mount_forces_vs_rpm.png",
           "transmissibility.csv", "transmissibility.png", "dsr_frf.png", "load_cases.csv",
           "load_cases.png", "dynamic_rates.png")


def add_arguments(parser):
    add_file_arguments(parser)
    add_no_plots_argument(parser)
    parser.add_argument("--method", choices=("auto", "modal", "direct"),
                        help="override damping.method of the problem file")


def _sweep_csv(path, sw) -> None:
    orders = sw["orders"]
    mounts = list(sw["mount_force_n"])
    has_dsr = sw["dsr_acceleration_mm_s2"] is not None
    headers = ["rpm"]
    if has_dsr:
        headers += ["dsr_acceleration_mm_s2",
                    *(f"dsr_order_{order_key(o)}_mm_s2" for o in orders)]
    if "direct_dsr_acceleration_mm_s2" in sw:
        headers.append("direct_dsr_acceleration_mm_s2")
    headers += [f"{m}_force_{a}_n" for m in mounts for a in "uvw"]
    rows = []
    for i, rpm in enumerate(sw["rpm"]):
        row = [rpm]
        if has_dsr:
            row += [sw["dsr_acceleration_mm_s2"][i], *(sw["per_order"][o][i] for o in orders)]
        if "direct_dsr_acceleration_mm_s2" in sw:
            row.append(sw["direct_dsr_acceleration_mm_s2"][i])
        row += [sw["mount_force_n"][m][i, j] for m in mounts for j in range(3)]
        rows.append(row)
    report.write_csv(path, headers, rows)


def run(args) -> int:
    from mountopt.analysis import required_parts, response

    problem = load(args)
    required_parts(problem)  # a file with neither part is refused before any folder is made
    out = results_dir(args, problem, outputs=OUTPUTS)
    result, harmonic, missing = response(problem, args.method)
    payload = result.to_dict()
    written = ["response.json"]
    if harmonic:
        written += _write_harmonic(out, problem, *harmonic, plots=not args.no_plots)
    cases, limits = payload["load_cases"], payload["limits"]
    if "load_cases" not in missing:
        _warn_linear_range(problem, cases)
        _write_load_cases(out, problem, cases, limits, plots=not args.no_plots)
        written += ["load_cases.csv"] + ([] if args.no_plots else ["load_cases.png"])
    else:
        cases = None
    report.write_json(out / "response.json", payload)
    clear_stale(out, OUTPUTS, set(written))  # e.g. an older run's load cases, none declared now
    if args.json:
        print_json(payload)
        return 0
    if harmonic:
        _print_harmonic(problem, *harmonic)
    else:
        print(f"{problem.name}: {problem.system.n} DOF; harmonic response not run: "
              f"{missing['harmonic']}")
    if cases is not None:
        _print_load_cases(problem, cases, limits)
    else:
        print(f"\nload cases not run: {missing['load_cases']}")
    print(f"\nwrote {out}/{', '.join(written)}")
    return 0


def _write_harmonic(out, problem, idle, sw, res, plots=True) -> list[str]:
    """sweep.csv and transmissibility.csv, and the plots unless switched off; returns the
    names written."""
    from mountopt import response_plots as rp
    from mountopt.model.transmissibility import transmissibility

    _sweep_csv(out / "sweep.csv", sw)
    tr = transmissibility(problem)
    rp.transmissibility_csv(out / "transmissibility.csv", tr)
    written = ["sweep.csv", "transmissibility.csv"]
    if not plots:
        return written
    if idle["dsr"] is not None:
        report.plot_dsr_sweep(out / "dsr_sweep.png", sw, idle, res,
                              f"{problem.name}: seat-rail (DSR) {problem.spec.dsr.direction} "
                              "acceleration against engine speed, per order "
                              f"({idle['method']} solve)")
        written.append("dsr_sweep.png")
    rp.plot_mount_forces_rpm(out / "mount_forces_vs_rpm.png", sw, idle, res,
                             f"{problem.name}: force each mount transmits, against engine "
                             f"speed (all orders; {sw['mount_force_method']} solve)")
    band = report.isolation_band(problem.excitation_hz, report.isolation_ratio(problem.spec)[0])
    rp.plot_transmissibility(out / "transmissibility.png", tr, problem, band)
    from mountopt.model.dynamic_modes import self_consistent_modes
    from mountopt.model.dynamic_rates import has_dynamic
    from mountopt.model.modal import solve_modes

    written += ["mount_forces_vs_rpm.png", "transmissibility.png", "campbell.png"]
    if has_dynamic(problem.system):  # self-consistent modes, the nominal ones beside them
        sc = self_consistent_modes(problem.system)
        rp.plot_campbell(out / "campbell.png", problem, sc.modes, res, band,
                         nominal_hz=sc.nominal_frequencies_hz)
        rp.plot_dynamic_rates(out / "dynamic_rates.png", problem, sc.modes, band)
        written.append("dynamic_rates.png")
    else:
        rp.plot_campbell(out / "campbell.png", problem, solve_modes(problem.system), res, band)
    if idle["dsr"] is not None:
        rp.plot_dsr_frf(out / "dsr_frf.png", tr, problem, band)
        written.append("dsr_frf.png")
        from mountopt.analysis import iso2631_idle, iso2631_sweep

        iso = iso2631_idle(idle)
        rp.plot_dsr_iso2631(out / "dsr_iso2631.png", sw["rpm"],
                            iso2631_sweep(sw, idle["dsr"]["direction"]), idle, iso,
                            f"{problem.name}: DSR {problem.spec.dsr.direction} acceleration, "
                            f"ISO 2631-1 {iso['weighting']} weighted, and the comfort reactions")
        written.append("dsr_iso2631.png")
    return written


def _warn_linear_range(problem, cases) -> None:
    import sys

    from mountopt.model.problem import source_label

    for case in cases:
        for warning in case["linear_range_warnings"]:
            print(f"warning: {source_label(problem.path)}: {warning}", file=sys.stderr)


def _write_load_cases(out, problem, cases, limits, plots=True) -> None:
    report.write_csv(out / "load_cases.csv",
                     ["load_case", "element", "axis", "deflection_mm", "limit_mm",
                      "margin_mm", "satisfied"],
                     [[r[k] for k in ("load_case", "element", "axis", "deflection_mm",
                                      "limit_mm", "margin_mm", "satisfied")]
                      for r in limits])
    if plots:
        report.plot_load_cases(out / "load_cases.png", cases, limits,
                               f"{problem.name}: static mount deflection per load case against "
                               "its limits")


def _print_band_worst(worst: dict | None) -> None:
    """The operating conditions' band-worst DSR (the dsr_band objective's value)."""
    if worst is None:
        return
    print(f"  band-worst over the operating conditions: {worst['dsr_acceleration_mm_s2']:.3f} "
          f"mm/s² ({worst['condition']}, {worst['rpm']:.1f} rpm) = {worst['definition']}")
    for c in worst["per_condition"]:
        lo, hi = c["rpm_band"]
        print(f"    {c['condition']} {lo:g}–{hi:g} rpm: {c['dsr_acceleration_mm_s2']:.3f} mm/s² "
              f"at {c['rpm']:.1f} rpm")


def _print_harmonic(problem, idle, sw, res) -> None:
    from mountopt.model.response import BAND_RPM_STEP

    spec = problem.spec
    ex, d = spec.excitation, spec.dsr
    print(f"{problem.name}: {problem.system.n} DOF, excitation on {ex.body}, method "
          f"{idle['method']} (reference: {idle['reference_method']})")
    print(f"idle: {idle['rpm']:g} rpm, order {ex.order:g} -> {idle['frequency_hz']:.2f} Hz")
    if d is None:
        _print_forces_only(idle, sw, res)
        return
    line = (f"DSR acceleration at idle ({d.body} point {list(d.point_mm)} mm, {d.direction}): "
            f"{idle['dsr_acceleration_mm_s2']:.2f} mm/s²")
    if "direct_dsr_acceleration_mm_s2" in idle:
        line += f" (modal); direct solve, the reference: " \
                f"{idle['direct_dsr_acceleration_mm_s2']:.2f} mm/s²"
    print(line)
    print(f"  = {idle['definition']}")
    for band in sw.get("bands", []):
        lo, hi = band["rpm"]
        if "worst_dsr_mm_s2" in band:
            n = band["points"]
            print(f"  worst over the {band['label']} {lo:.0f}–{hi:.0f} rpm ({n} "
                  f"sweep point{'' if n == 1 else 's'}, at most {BAND_RPM_STEP:g} rpm apart): "
                  f"{band['worst_dsr_mm_s2']:.3f} mm/s² at {band['worst_rpm']:.0f} rpm")
    _print_band_worst(sw.get("band_worst"))
    from mountopt.analysis import iso2631_idle

    iso = iso2631_idle(idle)
    print(f"ISO 2631-1 {iso['weighting']} weighted at idle: {iso['weighted_rms_m_s2']:.4g} m/s² "
          f"r.m.s.: {iso['comfort']} (ISO 2631-1 Annex C)")
    if idle["damping"]["undamped"]:
        print("  note: no damping declared; the response is unbounded at resonance")
    rows = [[order_key(e["order"]), f"{e['frequency_hz']:.2f}",
             f"{e['dsr_acceleration_mm_s2']:.3f}",
             *([f"{e['direct_dsr_acceleration_mm_s2']:.3f}"]
               if "direct_dsr_acceleration_mm_s2" in e else []),
             f"{e['phase_deg']:.1f}", e["method"], "; ".join(e["sources"])]
            for e in idle["per_order"]]
    has_ref = "direct_dsr_acceleration_mm_s2" in idle
    print(report.format_table(
        ["order", "Hz", "mm/s²", *(["direct mm/s²"] if has_ref else []), "phase °", "method",
         "sources"], rows, "rrr" + ("r" if has_ref else "") + "rll"))

    top = idle["top_modes"]
    print(f"\ntop contributing modes at idle (order {order_key(top['order'])}; share of the DSR "
          "acceleration, signed projection, sums to 100 over all modes):")
    print(report.format_table(
        ["mode", "name", "Hz", "share %", "|a_r| mm/s²"],
        [[m["mode"], m["name"], f"{m['frequency_hz']:.2f}", f"{m['share_percent']:.1f}",
          f"{m['magnitude_mm_s2']:.3f}"] for m in top["modes"][:TOP_MODES]], "rlrrr"))
    note = cancellation_note(top)
    if note:
        print(note)

    _print_forces_only(idle, sw, res, dsr=True)


CANCELLING = 10.0  # Σ|a_r| over the order's own DSR at which the modes are said to cancel


def cancellation_note(top: dict) -> str | None:
    """A note when the modes' contributions largely cancel (a notch): the shares are then
    several hundred or thousand percent, and the DSR is a small remainder of large opposing
    terms, so it moves a lot with any of those modes' frequencies."""
    total, summed = top["order_dsr_mm_s2"], top["sum_of_magnitudes_mm_s2"]
    if summed < CANCELLING * total:
        return None
    return textwrap.fill(
        f"note: the modes cancel here: their contributions' magnitudes sum to {summed:.3g} "
        f"mm/s², {summed / total:.0f}× the order's {total:.3g} mm/s²; the DSR is a small "
        "remainder of large opposing terms, so a small change of any of these modes moves it "
        "a lot (see `mountopt robust` for its spread)", width=100, subsequent_indent="  ")


def _print_forces_only(idle, sw, res, dsr: bool = False) -> None:
    """Mount forces at idle and the sweep summary (all of the harmonic part without a DSR)."""
    if not dsr:
        print("no `dsr` section (rigid base): mount forces only")
    print("\nmount forces at idle (N amplitudes, local u v w, to the `to` body):")
    print(report.format_table(["mount", "Fu", "Fv", "Fw"],
                              [[m, *(f"{v:.2f}" for v in f)]
                               for m, f in idle["mount_force_n"].items()], "lrrr"))

    rpm, acc = sw["rpm"], sw["dsr_acceleration_mm_s2"]
    head = (f"\nsweep {rpm[0]:g}-{rpm[-1]:g} rpm ({len(rpm)} points, orders "
            f"{', '.join(order_key(o) for o in sw['orders'])})")
    if acc is not None:
        i = int(acc.argmax())
        print(f"{head}: peak {acc[i]:.2f} mm/s² at {rpm[i]:.0f} rpm")
    else:
        peak = {m: (f**2).sum(axis=1) ** 0.5 for m, f in sw["mount_force_n"].items()}
        m = max(peak, key=lambda k: peak[k].max())
        i = int(peak[m].argmax())
        print(f"{head}: largest mount force {peak[m][i]:.1f} N ({m}) at {rpm[i]:.0f} rpm")
    if res:
        print("resonances of excited-body modes in the sweep: " + "; ".join(
            f"{r['name']} {r['frequency_hz']:.2f} Hz x order {r['order']:g} at {r['rpm']:.0f} rpm"
            for r in res))


def _print_load_cases(problem, cases, limits) -> None:
    lc = problem.spec.load_cases
    print(f"\nstatic load cases on {lc.body} (static/dynamic rate {lc.static_ratio:g} unless an "
          "element sets its own):")
    print(report.format_table(
        ["case", "CG x mm", "y", "z", "rx mrad", "ry", "rz"],
        [[r["name"], *(f"{v:.3f}" for v in r["cg_displacement_mm"]),
          *(f"{v:.3f}" for v in r["cg_rotation_mrad"])] for r in cases], "lrrrrrr"))
    print()
    print(report.load_case_table(cases))
    if limits:
        n_fail = sum(not r["satisfied"] for r in limits)
        print(f"\ndeflection limits: {len(limits) - n_fail} pass, {n_fail} fail")
        print(report.limits_table(limits, keep=SHOWN_LIMITS))
        if len(limits) > SHOWN_LIMITS:
            print(f"({SHOWN_LIMITS} smallest margins of {len(limits)}, worst first; the full "
                  "table is in load_cases.csv and response.json)")
    else:
        print("\nno deflection limits declared")
