"""`mountopt respond FILE`: harmonic response at idle, DSR acceleration over rpm, load cases.

Runs the parts the file supports. The harmonic part (needs `excitation` and `dsr`): the
excitation frequency at idle, the DSR acceleration at idle (mm/s², root-sum-square over the
declared orders, each order listed), the modes contributing most at idle, the mount forces and
the rpm sweep; it writes sweep.csv and dsr_sweep.png. The load-case part (needs `load_cases`):
the static load-case table with pass/fail per declared limit; it writes load_cases.csv and
load_cases.png. response.json says which parts ran (`parts`) and why one did not (`notes`).
Exit 0 (the limit verdicts are reported, not judged); 2 on invalid input, or when the file
supports neither part.
"""

from __future__ import annotations

from mountopt import report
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
OUTPUTS = ("response.json", "sweep.csv", "dsr_sweep.png", "mount_forces_vs_rpm.png",
           "transmissibility.csv", "transmissibility.png", "dsr_frf.png", "load_cases.csv",
           "load_cases.png")


def add_arguments(parser):
    add_file_arguments(parser)
    add_no_plots_argument(parser)
    parser.add_argument("--method", choices=("auto", "modal", "direct"),
                        help="override damping.method of the problem file")


def _key(order: float) -> str:
    return f"{order:g}"


def _harmonic_payload(idle, sw, res) -> dict:
    return {
        "idle": idle,
        "sweep": {
            "rpm": sw["rpm"],
            "orders": sw["orders"],
            "method": sw["method"],
            "dsr_acceleration_mm_s2": sw["dsr_acceleration_mm_s2"],
            "per_order": {_key(o): v for o, v in sw["per_order"].items()},
            **({"direct_dsr_acceleration_mm_s2": sw["direct_dsr_acceleration_mm_s2"]}
               if "direct_dsr_acceleration_mm_s2" in sw else {}),
            "mount_force_n": {m: (v**2).sum(axis=1) ** 0.5
                              for m, v in sw["mount_force_n"].items()},
            "mount_force_note": "magnitude: root-sum-square over local axes and orders (N)",
        },
        "resonances": res,
    }


def _harmonic_notes(idle) -> list[str]:
    notes = [f"dsr_acceleration_mm_s2: {idle['definition']}." if idle["dsr"] is not None else
             "No `dsr` section (an engine on a rigid base): no seat-rail acceleration; the "
             "mount forces are the force each mount transmits to the base.",
             "Mount forces: amplitudes (N) in each mount's local axes u, v, w, of the force it "
             "transmits to its `to` body; root-sum-square over orders."]
    if idle["damping"]["undamped"]:
        notes.append("No damping declared (no dampers, loss factors or modal ratio): the "
                     "response is undamped and unbounded at resonance.")
    if idle["reference_method"] != idle["method"]:
        notes.append("Damping is not proportional: the modal values are an approximation; the "
                     "direct solve (direct_*) is the reference.")
    return notes


def missing_parts(spec) -> dict[str, str]:
    """part → why the file does not support it (the sections it lacks)."""
    out = {}
    if spec.excitation is None or (spec.excitation.engine is None
                                   and not spec.excitation.harmonics):
        what = ("no `excitation` section" if spec.excitation is None else
                "`excitation` declares no forces (no `engine`, no `harmonics`)")
        out["harmonic"] = (f"{what}: the harmonic response needs the engine's excitation "
                           "forces; a `dsr` point adds the seat-rail acceleration")
    if spec.load_cases is None or not spec.load_cases.cases:
        out["load_cases"] = "no `load_cases` declared"
    return out


def _sweep_csv(path, sw) -> None:
    orders = sw["orders"]
    mounts = list(sw["mount_force_n"])
    has_dsr = sw["dsr_acceleration_mm_s2"] is not None
    headers = ["rpm"]
    if has_dsr:
        headers += ["dsr_acceleration_mm_s2", *(f"dsr_order_{_key(o)}_mm_s2" for o in orders)]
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
    problem = load(args)
    missing = missing_parts(problem.spec)
    if len(missing) == len(PARTS):
        raise _nothing_to_run(problem)
    out = results_dir(args, problem, outputs=OUTPUTS)
    # every key present whichever parts run: a part not run has null (harmonic) or [] (load
    # cases, as for a file without them before)
    payload = {"problem": problem.name, "dofs": problem.system.n,
               "parts": {part: part not in missing for part in PARTS},
               "idle": None, "sweep": None, "resonances": None, "load_cases": [], "limits": []}
    written = ["response.json"]
    harmonic = cases = limits = None
    if "harmonic" not in missing:
        harmonic = _run_harmonic(problem, args.method)
        payload.update(_harmonic_payload(*harmonic))
        written += _write_harmonic(out, problem, *harmonic, plots=not args.no_plots)
    if "load_cases" not in missing:
        cases, limits = _run_load_cases(problem)
        payload.update(load_cases=cases, limits=limits)
        _write_load_cases(out, problem, cases, limits, plots=not args.no_plots)
        written += ["load_cases.csv"] + ([] if args.no_plots else ["load_cases.png"])
    payload["notes"] = ((_harmonic_notes(harmonic[0]) if harmonic else [])
                        + [f"{part} part not run: {why}" for part, why in missing.items()])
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


PARTS = ("harmonic", "load_cases")


def _nothing_to_run(problem):
    """The error for a file that supports neither part."""
    ex = problem.spec.excitation
    return problem.error("excitation", "(missing)" if ex is None else "(no forces)",
                         "respond needs an `excitation` section with its forces (`engine` or "
                         "`harmonics`; a `dsr` point adds the seat-rail acceleration) or a "
                         "`load_cases` section (the static load cases); this file declares "
                         "neither")


def _run_harmonic(problem, method):
    from mountopt.model.modal import solve_modes
    from mountopt.model.response import dsr_idle, resonances, sweep

    idle = dsr_idle(problem, method=method)
    sw = sweep(problem, method=method)
    return idle, sw, resonances(problem, solve_modes(problem.system))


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
                              f"{problem.name}: DSR {problem.spec.dsr.direction} acceleration "
                              f"({idle['method']})")
        written.append("dsr_sweep.png")
    rp.plot_mount_forces_rpm(out / "mount_forces_vs_rpm.png", sw, idle, res,
                             f"{problem.name}: force each mount transmits, against engine "
                             f"speed (all orders; {sw['mount_force_method']} solve)")
    band = report.isolation_band(problem.excitation_hz, report.isolation_ratio(problem.spec)[0])
    rp.plot_transmissibility(out / "transmissibility.png", tr, problem, band)
    written += ["mount_forces_vs_rpm.png", "transmissibility.png"]
    if idle["dsr"] is not None:
        rp.plot_dsr_frf(out / "dsr_frf.png", tr, problem, band)
        written.append("dsr_frf.png")
    return written


def _run_load_cases(problem):
    import sys

    from mountopt.model.loads import evaluate_limits, load_case_report
    from mountopt.model.problem import source_label

    cases = load_case_report(problem)
    for case in cases:
        for warning in case["linear_range_warnings"]:
            print(f"warning: {source_label(problem.path)}: {warning}", file=sys.stderr)
    return cases, evaluate_limits(problem)


def _write_load_cases(out, problem, cases, limits, plots=True) -> None:
    report.write_csv(out / "load_cases.csv",
                     ["load_case", "element", "axis", "deflection_mm", "limit_mm",
                      "margin_mm", "satisfied"],
                     [[r[k] for k in ("load_case", "element", "axis", "deflection_mm",
                                      "limit_mm", "margin_mm", "satisfied")]
                      for r in limits])
    if plots:
        report.plot_load_cases(out / "load_cases.png", cases, limits,
                               f"{problem.name}: mount deflections per load case (static)")


def _print_harmonic(problem, idle, sw, res) -> None:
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
    if idle["damping"]["undamped"]:
        print("  note: no damping declared; the response is unbounded at resonance")
    rows = [[_key(e["order"]), f"{e['frequency_hz']:.2f}", f"{e['dsr_acceleration_mm_s2']:.3f}",
             *([f"{e['direct_dsr_acceleration_mm_s2']:.3f}"]
               if "direct_dsr_acceleration_mm_s2" in e else []),
             f"{e['phase_deg']:.1f}", e["method"], "; ".join(e["sources"])]
            for e in idle["per_order"]]
    has_ref = "direct_dsr_acceleration_mm_s2" in idle
    print(report.format_table(
        ["order", "Hz", "mm/s²", *(["direct mm/s²"] if has_ref else []), "phase °", "method",
         "sources"], rows, "rrr" + ("r" if has_ref else "") + "rll"))

    top = idle["top_modes"]
    print(f"\ntop contributing modes at idle (order {_key(top['order'])}; share of the DSR "
          "acceleration, signed projection, sums to 100 over all modes):")
    print(report.format_table(
        ["mode", "name", "Hz", "share %", "|a_r| mm/s²"],
        [[m["mode"], m["name"], f"{m['frequency_hz']:.2f}", f"{m['share_percent']:.1f}",
          f"{m['magnitude_mm_s2']:.3f}"] for m in top["modes"][:TOP_MODES]], "rlrrr"))

    _print_forces_only(idle, sw, res, dsr=True)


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
            f"{', '.join(_key(o) for o in sw['orders'])})")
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
