"""`mountopt solve FILE`: optimise the declared design problem with CasADi + IPOPT.

The policy is the library's (`optim.solve_policy.solve_declared`): the convex relaxation first
(unless --no-relaxation), then every side case. This module parses the options, writes the
files and prints. Every IPOPT design is re-verified with the numpy model; exit 0 only if
optimal and verified.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from mountopt import report
from mountopt.cli import EXIT_NOT_MET, EXIT_OK
from mountopt.common import (
    add_file_arguments,
    clear_stale,
    load,
    print_json,
    progress_bar,
    results_dir,
)
from mountopt.design_search import design_returned, scatter_line


def add_arguments(parser):
    add_file_arguments(parser)
    parser.add_argument("--tol", type=float, help="IPOPT tolerance (overrides design.solver.tol)")
    parser.add_argument("--max-iter", type=int, help="IPOPT iteration limit")
    parser.add_argument("--print-level", type=int, help="IPOPT print level 0-12")
    parser.add_argument("--no-relaxation", action="store_true",
                        help="skip the convex relaxation (declared bounds, declared start)")
    parser.add_argument("--convex-start", action="store_true",
                        help="start from the relaxation's max-margin design")
    parser.add_argument("--robust", action="store_true",
                        help="hold the constraints over the file's tolerances, as "
                             "design.robust: true (the file is not changed)")
    parser.add_argument("--starts", type=_positive_int, metavar="N",
                        help="starts per side case (multistart; default "
                             "optim.multistart.DEFAULT_STARTS, 1 = one start per case)")


def _positive_int(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def solver_overrides(problem, args):
    """The problem with the command line's solver options applied (the file is never
    modified); an invalid option is reported as the flag."""
    from mountopt.design_search import with_solver_options

    return with_solver_options(problem, tol=args.tol, max_iter=args.max_iter,
                               print_level=args.print_level,
                               relaxation=not getattr(args, "no_relaxation", False),
                               convex_start=getattr(args, "convex_start", False),
                               robust=getattr(args, "robust", False),
                               source="(command line)",
                               name=lambda key: f"--{key.replace('_', '-')}")


def check_arguments(args, problem):
    """The options checked before any work (also by the service, at submit): the problem
    with the solver options applied."""
    from mountopt.arguments import MAX_STARTS
    from mountopt.design_search import check_options

    if args.starts is not None:
        check_options((("--starts", args.starts, 1, MAX_STARTS),), "(command line)")
    return solver_overrides(problem, args)


def run(args) -> int:
    from mountopt.design_search import solve_run
    from mountopt.variant_solve import declares_variants, run_cli

    if args.variant is None and declares_variants(args.file):
        return run_cli(args)  # one design for every variant
    problem = check_arguments(args, load(args))
    if problem.catalogue is not None:  # parts from a catalogue: branch-and-bound
        from mountopt.catalogue_solve import run as run_catalogue

        return run_catalogue(args, problem)
    out = results_dir(args, problem, "solve", outputs=OUTPUTS)
    progress = progress_bar("IPOPT cases")
    solved, dp, solution = solve_run(problem, relaxation=not args.no_relaxation,
                                     starts=args.starts, progress=progress.update)
    progress.close()
    payload = solved.to_dict()
    relaxation, result = solution.relaxation, solution.result
    if solution.infeasible_by_relaxation:
        report.write_json(out / "result.json", payload)
        write_reports(out, dp, infeasible_md(dp, relaxation), with_design=False)
        clear_stale(out, OUTPUTS, {"result.json", "report.md", "report.html"})
        if args.json:
            print_json(payload)
        else:
            print(f"{problem.name}: infeasible (certified by the convex relaxation); IPOPT not run")
            print(relaxation.certificate.get("summary", "") if relaxation.certificate else "")
        return EXIT_NOT_MET
    written = write_outputs(out, dp, result, payload)
    clear_stale(out, OUTPUTS, written)
    if args.json:
        print_json(payload)
    else:
        print_summary(dp, result, payload, out, written)
    return EXIT_OK if solved.optimal else EXIT_NOT_MET


# ---------------------------------------------------------------------------- payloads


TRACKING_NOTE = {
    "solver": "label: the DOF label each {body} mode has at the start (one per mode, by "
              "maximum total KEF: usually its dominant DOF), the labels windows and "
              "decouplings name; tracked as: the label of the start mode the solver followed "
              "to this mode. A mode's name is its dominant DOF.",
    "kinetic energy": "label: the DOF label each {body} mode has at the start (one per mode, "
                      "by maximum total KEF: usually its dominant DOF); tracked as: the label "
                      "the same assignment gives it at the {design} design (no mode "
                      "constraint: the solver tracked no modes). A mode's name is its "
                      "dominant DOF.",
}


def infeasible_md(dp, relaxation) -> str:
    cert = relaxation.certificate or {}
    return "\n".join([
        f"# {dp.problem.name}: mount-rate optimisation", "",
        "- status: **infeasible**, certified by the convex relaxation "
        f"({relaxation.model}); IPOPT was not run and no design is written", "",
        cert.get("summary", ""), ""])


def _label(result) -> str:
    """The column heading of the returned design: an optimum only when it is one."""
    return "optimum" if str(result.status) == "optimal" else "returned"


def _solver_phrase(result) -> str:
    """IPOPT's status, or that it never ran (every case ruled out before it)."""
    stats = result.stats
    if stats is not None and (stats.return_status == "not run" or all(
            str(c["return_status"]).startswith("Phase_One_Infeasible")
            for c in stats.cases.case_results)):
        return "IPOPT not run"  # every case ruled out (Weyl bounds) or left by phase 1
    return f"IPOPT {result.solver_status}"


# ----------------------------------------------------------------------------- outputs


OUTPUTS = ("result.json", "design.yaml", "report.md", "report.html", "mode_map.png",
           "dsr_vs_rpm.png")


def write_outputs(out, dp, result, payload) -> set[str]:
    """Write the solve's files into `out`; returns the names written. Without a verified
    design only result.json and the reports (which say why)."""
    from mountopt.design import Design

    report.write_json(out / "result.json", payload)
    if not design_returned(result):
        write_reports(out, dp, report_md(dp, result, payload), with_design=False)
        return {"result.json", "report.md", "report.html"}
    what = ("the optimal rates" if _label(result) == "optimum" else
            "the rates of a design that meets every constraint but is NOT a converged optimum")
    header = (f"# Design written by `mountopt solve {dp.problem.path}`: status {result.status}, "
              f"verified {result.verified}.\n# The original problem file is unchanged; this "
              f"copy has {what} filled in.\n")
    Design.of(dp, result.k, result.geometry).write(out / "design.yaml", dp.problem, header,
                                                   name=f"{dp.problem.name}_design")
    before = {"modes": payload["modes_start"], "excitation_hz": dp.f_exc,
              "isolation_band_hz": _band(dp)}
    after = dict(before, modes=payload["modes_optimum"])
    report.plot_mode_map(out / "mode_map.png", {_start_label(dp): before,
                                                 _label(result): after},
                         f"{dp.problem.name}: {report.frequencies_phrase(dp.problem)}, "
                         f"{_start_label(dp)} and "
                         f"{_label(result)}, against the isolation band",
                         report.declared_windows(dp.problem.spec))
    written = {"result.json", "design.yaml", "report.md", "report.html", "mode_map.png"}
    curves = None
    if _has_dsr(dp):
        curves = _dsr_curves(dp, result)
        _plot_dsr(out / "dsr_vs_rpm.png", dp, curves,
                  payload["objective_terms"].get("dsr_band", {}).get("worst_at"))
        written.add("dsr_vs_rpm.png")
    write_reports(out, dp, report_md(dp, result, payload, curves))  # after the plots
    return written


def _has_dsr(dp) -> bool:
    spec = dp.problem.spec
    return spec.dsr is not None and spec.excitation is not None and (
        spec.excitation.engine is not None or bool(spec.excitation.harmonics))


def write_reports(out, dp, md: str, with_design: bool = True) -> None:
    """report.md and report.html: the same report, the HTML one self-contained (its plots
    inlined, the problem file and the design written beside it appended verbatim)."""
    from mountopt.html_report import write_html_report

    (out / "report.md").write_text(md)
    files = {f"problem file ({dp.problem.path})": Path(dp.problem.path).read_text()}
    if with_design:
        files["design.yaml (this run's design)"] = (out / "design.yaml").read_text()
    write_html_report(out / "report.html", md, f"{dp.problem.name}: mountopt solve", files)


def _band(dp):
    """The isolation band the problem declares (√2 when it declares none), as in `modes`."""
    return report.isolation_band(dp.f_exc, report.isolation_ratio(dp.problem.spec)[0])


def _start_label(dp) -> str:
    """What the solve started from: the baseline unless the file declares other starts."""
    return "baseline" if np.allclose(dp.start, dp.baseline) else "start"


def _dsr_curves(dp, result) -> dict:
    """The DSR rpm sweep at the start and at the design, by label, each with its value at idle
    itself ("idle_mm_s2": a design's notch at idle can lie between two sweep points)."""
    from mountopt.model.response import sweep
    from mountopt.optim.verify import design_problem_at

    idle = dp.problem.spec.excitation.idle_rpm
    curves = {}
    for label, problem in ((_start_label(dp), design_problem_at(dp, dp.start)),
                           (_label(result), design_problem_at(dp, result.k, result.geometry))):
        curves[label] = sweep(problem)
        curves[label]["idle_mm_s2"] = float(sweep(problem, rpm=[idle])
                                            ["dsr_acceleration_mm_s2"][0])
    return curves


def _plot_dsr(path, dp, curves: dict, worst_at: dict | None = None) -> None:
    """The DSR against rpm of the start and the design, over the declared speed bands (the
    isolation band's speeds, the idle band). Each curve's legend gives the value the
    objective holds: its band-worst and where (worst_at, a `dsr_band` objective's), else its
    value at idle; the point is marked."""
    from mountopt.model.response import declared_rpm_bands

    plt = report.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    idle = dp.problem.spec.excitation.idle_rpm
    for band, colour in zip(declared_rpm_bands(dp.problem), report.BAND_COLOURS,
                            strict=False):
        ax.axvspan(band.lo, band.hi, color=colour, alpha=0.18, lw=0, zorder=0,
                   label=f"{band.label} {band.lo:.0f}–{band.hi:.0f} rpm")
    ax.axvline(idle, color="tab:red", ls="--", lw=1, label=f"idle {idle:g} rpm")
    worst = dict(zip(curves, ("start", "optimum"), strict=True)) if worst_at else {}
    for (label, sw), colour in zip(curves.items(), ("tab:gray", "tab:blue"), strict=True):
        at = worst_at.get(worst[label]) if worst else None
        if at is not None:
            rpm, value = float(at["rpm"]), float(at["dsr_acceleration_mm_s2"])
            text = f"{label}: band-worst {value:.3g} mm/s² at {rpm:.0f} rpm"
        else:
            rpm, value = idle, float(sw["idle_mm_s2"])
            text = f"{label}: {value:.3g} mm/s² at idle"
        ax.semilogy(sw["rpm"], sw["dsr_acceleration_mm_s2"], color=colour, lw=1.5, label=text)
        ax.plot([rpm], [value], "o", color=colour, ms=5, zorder=4)
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("DSR acceleration (mm/s², RSS of the orders)")
    ax.set_title(f"{dp.problem.name}: seat-rail (DSR) acceleration against engine speed, "
                 f"{' and '.join(curves)}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.92)
    report.save_figure(fig, path, 120)


def report_md(dp, result, payload, dsr_curves: dict | None = None) -> str:
    """The report: the answer first (status, objective, the rates with their change from the
    baseline, every constraint's margin, the worst DSR over the rpm sweep, the warnings), then
    the modes and plots, and the solver's own details under a heading of their own."""
    lines = [f"# {dp.problem.name}: mount-rate optimisation", "", "## The answer", "",
             f"- status: **{result.status}** ({_solver_phrase(result)}, verified by the "
             f"numpy model: {result.verified})"]
    if result.message:
        lines.append(f"- {result.message}")
    if not design_returned(result):
        lines += ["- **no design returned** (no design.yaml, no plots). The constraints below are "
                  "those of the least-violating point the cases reached, for diagnosis."]
        lines += _warning_lines(dp) + [""]
        lines += _constraint_lines(payload, dp.spec.solver.verify_tol)
        return "\n".join(lines + ["", *_solver_lines(result, payload), ""])
    label = _label(result)
    start, end = payload["objective_start"], payload["objective"]
    lines.append(f"- objective (weighted, baseline-normalised): {start:.6g} → {end:.6g}"
                 + (f" ({_change(end, start)})" if start else ""))
    lines.append(f"- constraints: {_constraint_summary(payload['constraints'])}")
    band = payload["objective_terms"].get("dsr_band")
    if band and band.get("worst_at"):
        o, b = band["worst_at"]["optimum"], band["worst_at"]["start"]
        lines.append(f"- band-worst DSR (the objective's speed bands): baseline "
                     f"{b['dsr_acceleration_mm_s2']:.4g} mm/s² at {b['rpm']:.0f} rpm → {label} "
                     f"**{o['dsr_acceleration_mm_s2']:.4g} mm/s²** at {o['rpm']:.0f} rpm "
                     f"({o['condition']})")
    if dsr_curves:
        lines.append(f"- {_dsr_worst_line(dp, dsr_curves)}")
    scatter = scatter_line(payload.get("scatter"))
    if scatter:
        y = payload["scatter"]["yield"]["value"]
        lines.append(f"- {'**warning: low yield** ' if y < LOW_YIELD else ''}{scatter}")
    lines += _warning_lines(dp)
    lines += ["", f"### Rates: baseline → {label}", "",
              f"| variable | baseline | {label} | change | bounds | unit |",
              "|---|---|---|---|---|---|"]
    unit = dp.variable_units()
    baseline = dp.variables_n_per_mm(dp.baseline)
    for name, value in payload["variables"].items():
        b = payload["bounds"].get(name)
        base = baseline.get(name)
        at = "" if b is None else (" (lower bound)" if math.isclose(value, b[0], rel_tol=1e-4)
                                   else " (upper bound)" if math.isclose(value, b[1],
                                                                         rel_tol=1e-4)
                                   else "")
        lines.append(f"| {name} | {_fmt(base)} | {value:.3f}{at} | "
                     f"{_change(value, base) if base else '–'} | "
                     f"{'' if b is None else f'{b[0]:g}–{b[1]:g}'} | {unit[name]} |")
    lines += ["", "### Objective terms", "", f"| term | baseline | {label} | change | unit | "
              "weight |", "|---|---|---|---|---|---|"]
    for t, v in payload["objective_terms"].items():
        change = _change(v["optimum"], v["start"]) if v["start"] and v["optimum"] is not None \
            else "–"
        lines.append(f"| {t} | {_fmt(v['start'])} | {_fmt(v['optimum'])}{_where(v)} | "
                     f"{change} | {v['unit']} | {v['weight']:g} |")

    lines += ["", *_constraint_lines(payload, dp.spec.solver.verify_tol, level="###")]
    lines += ["", "## Modes before → after", "", f"| # | start Hz | start mode | label | "
              f"{label} Hz | {label} mode | tracked as | KEF % |",
              "|---|---|---|---|---|---|---|---|"]
    for a, b in zip(payload["modes_start"], payload["modes_optimum"], strict=True):
        lines.append(f"| {a['number']} | {a['frequency_hz']:.3f} | {a['name']} | "
                     f"{a.get('label', '')} | {b['frequency_hz']:.3f} | {b['name']} | "
                     f"{b.get('tracked_as', '')} | {b['decoupling_percent']:.1f} |")
    lines += ["", _tracking_note(dp, payload, label)]
    lines += _separation_md(dp, payload)
    lines += ["", "## Plots", "", f"![modes, {_start_label(dp)} and design](mode_map.png)", ""]
    if _has_dsr(dp):
        lines += [f"![DSR acceleration against engine speed, {_start_label(dp)} and design]"
                  "(dsr_vs_rpm.png)",
                  ""]
    return "\n".join(lines + _solver_lines(result, payload) + [""])


LOW_YIELD = 0.9  # a yield under the tolerances below this is flagged in the answer


def _where(term: dict) -> str:
    """' (at 900.0 rpm, idle band; baseline at 800.0 rpm)' for a band term, else ''."""
    at = term.get("worst_at")
    if not at or at.get("optimum") is None:
        return ""
    o, s = at["optimum"], at["start"]
    return f" (at {o['rpm']:.1f} rpm, {o['condition']}; baseline at {s['rpm']:.1f} rpm)"


def _change(value: float, base: float) -> str:
    """The change from `base` as a signed percentage."""
    return f"{100 * (value - base) / base:+.1f} %"


def _constraint_summary(constraints: list[dict]) -> str:
    """'N of N met; tightest: …' (the smallest margin relative to its limit)."""
    if not constraints:
        return "none declared"
    met = sum(bool(c["satisfied"]) for c in constraints)
    tightest = report.worst_first(constraints, report.relative_margin, 1)[0][0]
    row = report.constraint_rows([tightest])[0]
    return (f"{met} of {len(constraints)} met"
            + ("" if met == len(constraints) else f", **{len(constraints) - met} violated**")
            + f"; tightest: {row[0]}, margin {row[3]}")


def _dsr_worst_line(dp, curves: dict) -> str:
    """The largest DSR acceleration over the declared rpm sweep, before and after."""
    parts = []
    for label, sw in curves.items():
        a = np.asarray(sw["dsr_acceleration_mm_s2"])
        i = int(np.argmax(a))
        parts.append(f"{label} {a[i]:.4g} mm/s² at {sw['rpm'][i]:.0f} rpm")
    lo, hi = dp.problem.spec.excitation.sweep_rpm
    return f"worst DSR acceleration over {lo:g}–{hi:g} rpm: " + " → ".join(parts)


def _warning_lines(dp) -> list[str]:
    from mountopt.model.plausibility import unit_warnings

    found = unit_warnings(dp.problem)
    return ([f"- input warning: {w}" for w in found] if found
            else ["- input warnings (values that look like a unit slip): none"])


def _solver_lines(result, payload) -> list[str]:
    """The solver's own account (cases, iterations, multistart, notes): after the answer."""
    s = payload["solver"]
    lines = ["## Solver details", "",
             f"- IPOPT: {s.get('cases_run')} case(s), {s.get('iterations')} iterations, "
             f"build {s.get('build_time_s', 0):.3f} s, wall {s.get('wall_time_s', 0):.3f} s"]
    lines += [f"- {n}" for n in payload["notes"]]
    lines += [f"- {n}" for n in multistart_lines(result)]
    return lines


def separation_note(dp) -> str:
    """What the separation table measures against, and the margin the problem asks for."""
    lo, hi = _band(dp)
    ratio, where = report.isolation_ratio(dp.problem.spec)
    iso = dp.spec.constraints.isolation
    text = (f"distance of each {dp.body} mode from the nearer edge of the isolation band "
            f"({lo:.3f}, {hi:.3f}) Hz, ratio {report.ratio_label(ratio)} ({where}); positive "
            "outside the band")
    if iso is not None and iso.margin_hz:
        text += (f"; margin_hz {iso.margin_hz:g}: the solver and the verification keep every "
                 f"mode at least {iso.margin_hz:g} Hz outside it")
    return text


def _separation_md(dp, payload) -> list[str]:
    rows = payload.get("separation_margins") or []
    if not rows:
        return []
    out = ["", "## Frequency separation from the isolation band", "",
           "| " + " | ".join(report.SEPARATION_HEADERS) + " |",
           "|" + "---|" * len(report.SEPARATION_HEADERS)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in report.separation_rows(rows)]
    return out + ["", separation_note(dp) + "."]


def _tracking_note(dp, payload, label: str, width: int | None = None) -> str:
    text = TRACKING_NOTE[payload["mode_tracking"]].format(body=dp.body, design=label)
    return textwrap.fill(text, width) if width else text


def _constraint_lines(payload, tol: float | None = None, level: str = "##") -> list[str]:
    lines = [f"{level} Constraints (numpy verification): value, limit and margin of each", "",
             "| constraint | value | limit | margin | ok |", "|---|---|---|---|---|"]
    rows = report.constraint_rows(payload["constraints"])
    for row, c in zip(rows, payload["constraints"], strict=True):
        lines.append(f"| {row[0]} | {row[1]} | {row[2]} | {row[3]} | "
                     f"{'yes' if c['satisfied'] else '**NO**'} |")
    if tol is not None and any(r[3].startswith(report.TOLERANCE_MARK) for r in rows):
        lines += ["", report.tolerance_note(tol)]
    if any(c["unit"] == "MAC" for c in payload["constraints"]):
        lines += ["", IDENTITY_NOTE + "."]
    return lines


def multistart_lines(result) -> list[str]:
    from mountopt.optim.multistart import report_lines

    robust = result.robust.lines() if result.robust is not None else []
    return report_lines(result.stats) + robust


def _fmt(v) -> str:
    return "–" if v is None else f"{v:.4g}"


def print_summary(dp, result, payload, out, written) -> None:
    print(f"{dp.problem.name}: status {result.status} ({_solver_phrase(result)}, "
          f"verified {result.verified})")
    if result.message:
        print(f"  {result.message}")
    for n in payload["notes"]:
        print(f"  note: {n}")
    constraints = constraints_text(dp, payload["constraints"])
    if not design_returned(result):
        print("no design returned; constraints at the least-violating point reached:")
        print(constraints)
    else:
        _print_design(dp, result, payload, constraints)
    s = payload["solver"]
    print(f"\nIPOPT: {s.get('cases_run')} case(s), {s.get('iterations')} iterations, build "
          f"{s.get('build_time_s', 0):.3f} s, wall {s.get('wall_time_s', 0):.3f} s")
    for line in multistart_lines(result):
        print(line)
    print(f"wrote {out}/" + ", ".join(n for n in OUTPUTS if n in written))


SHOWN_CONSTRAINTS = 20  # a longer constraint table prints its tightest rows (all in report.md)
IDENTITY_NOTE = ("mode identity rows: the value is the MAC (modal assurance criterion, 0 to 1: "
                 "1 = the same shape) between the mode IPOPT followed from the start and the "
                 "numpy mode it matches now; at least 0.5 and a mode of the same body means "
                 "the mode kept its identity (no swap with a chassis or wheel mode)")


def constraints_text(dp, constraints: list[dict]) -> str:
    """The constraint table for the terminal: units on value, limit and margin, margins
    within the verification tolerance as 0*, a long table cut to its tightest rows."""
    shown, left = report.worst_first(constraints, report.relative_margin, SHOWN_CONSTRAINTS)
    rows = report.constraint_rows(shown)
    lines = [report.format_table(["constraint", "value", "limit", "margin", ""], rows,
                                 "lrrrl")]
    if left:
        bad = sum(not c["satisfied"] for c in constraints) - sum(r[4] != "ok" for r in rows)
        lines.append(f"({len(constraints)} constraints: the {len(shown)} tightest shown, "
                     f"smallest margin relative to its limit first; {left} more "
                     f"({'all met' if not bad else f'{bad} violated'}) in report.md and "
                     "result.json)")
    if any(r[3].startswith(report.TOLERANCE_MARK) for r in rows):
        lines.append(report.tolerance_note(dp.spec.solver.verify_tol))
    if any(c["unit"] == "MAC" for c in shown):
        lines.append(IDENTITY_NOTE)
    return "\n".join(textwrap.fill(t, report.TERMINAL_WIDTH) if i else t
                     for i, t in enumerate(lines))


def _print_design(dp, result, payload, constraints: str) -> None:
    label = _label(result)
    print(f"objective: {payload['objective_start']:.6g} -> {payload['objective']:.6g}")
    for t, v in payload["objective_terms"].items():
        print(f"  {t}: {_fmt(v['start'])} -> {_fmt(v['optimum'])} {v['unit']}{_where(v)}")
    scatter = scatter_line(payload.get("scatter"))
    if scatter:
        low = payload["scatter"]["yield"]["value"] < LOW_YIELD
        print(textwrap.fill(("warning: low yield: " if low else "") + scatter,
                            report.TERMINAL_WIDTH, subsequent_indent="  "))
    unit = dp.variable_units()
    rows = [[name, _fmt(payload["variables_start"].get(name)), f"{value:.3f}", unit[name]]
            for name, value in payload["variables"].items()]
    print(report.format_table(["variable", "start", label, "unit"], rows, "lrrl"))
    print()
    print(constraints)
    print()
    rows = [[a["number"], f"{a['frequency_hz']:.2f}", a["name"], a.get("label", ""),
             f"{b['frequency_hz']:.2f}", b["name"], b.get("tracked_as", ""),
             f"{b['decoupling_percent']:.1f}"]
            for a, b in zip(payload["modes_start"], payload["modes_optimum"], strict=True)]
    short = "opt" if label == "optimum" else "ret"
    print(report.format_table(["#", "start Hz", "start mode", "label", f"{short} Hz",
                               f"{short} mode", "tracked as", "KEF %"], rows, "rrllrllr"))
    print(_tracking_note(dp, payload, label, width=100))
    rows = payload.get("separation_margins") or []
    if rows:
        print()
        print(report.format_table(report.SEPARATION_HEADERS, report.separation_rows(rows),
                                  "rlrrrr"))
        print(textwrap.fill(separation_note(dp), report.TERMINAL_WIDTH))
