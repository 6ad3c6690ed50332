"""Shared output helpers: mode tables, JSON/CSV writers and plots (matplotlib, imported lazily)."""

from __future__ import annotations

import csv
import json
import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mountopt.model.modal import Modes, tra_angles_deg
from mountopt.model.system import System

ISOLATION_RATIO = math.sqrt(2.0)  # the band drawn when the problem declares no isolation
KEF_NOTE = (
    "KEF in percent per DOF with the full mass matrix; each mode's entries sum to 100. With "
    "products of inertia a small negative entry can appear: it is that DOF's share of a cross "
    "term, not an error."
)


def isolation_ratio(spec) -> tuple[float, str]:
    """(r, where it comes from): the ratio of design.constraints.isolation when the problem
    declares one (the band the optimiser keeps modes out of), else √2, the usual rule."""
    iso = spec.design.constraints.isolation if spec.design is not None else None
    if iso is not None:
        return float(iso.ratio), "declared in design.constraints.isolation"
    return ISOLATION_RATIO, "the default: no isolation declared"


def verify_tol(spec=None) -> float:
    """The tolerance `check` judges constraints with: design.solver.verify_tol (its default
    without a design section)."""
    from mountopt.model.schema import SolverSpec

    if spec is not None and spec.design is not None:
        return spec.design.solver.verify_tol
    return SolverSpec.model_fields["verify_tol"].default


def isolation_band(f_exc: float | None, ratio: float) -> list[float] | None:
    from mountopt.model.excitation import isolation_band_hz

    return None if f_exc is None else list(isolation_band_hz(f_exc, ratio))


def ratio_label(ratio: float) -> str:
    return "√2" if math.isclose(ratio, ISOLATION_RATIO) else f"{ratio:g}"


def near_excitation(freq_hz: float, f_exc: float | None, ratio: float = ISOLATION_RATIO,
                    tol: float | None = None) -> bool:
    """Inside the isolation band (f_exc/r, f_exc·r) by more than `check` tolerates: the mode
    violates the isolation constraint."""
    from mountopt.optim.constraints import band_margin, holds

    band = isolation_band(f_exc, ratio)
    if band is None:
        return False
    margin, limit = band_margin(freq_hz, max(band[0], 0.0), band[1])
    return not holds(margin, limit, verify_tol() if tol is None else tol, "Hz")


def separation_margins(modes: Sequence[dict], band: Sequence[float] | None,
                       body: str) -> list[dict]:
    """Per mode of the excited `body` (the body with most of its kinetic energy): how far it
    lies from the nearer edge of the band (lo, hi), in Hz (positive outside the band, negative
    inside) and in percent of that edge."""
    from mountopt.optim.constraints import band_margin

    if band is None:
        return []
    lo, hi = max(band[0], 0.0), band[1]
    out = []
    for m in modes:
        energy = m["body_energy"]
        if max(energy, key=energy.get) != body:
            continue
        margin, edge = band_margin(m["frequency_hz"], lo, hi)
        out.append({"number": m["number"], "name": m["name"], "frequency_hz": m["frequency_hz"],
                    "edge": "lower" if edge == lo else "upper", "edge_hz": edge,
                    "margin_hz": margin, "margin_percent": 100.0 * margin / edge if edge else None})
    return out


def separation_rows(rows: Sequence[dict]) -> list[list[str]]:
    return [[r["number"], r["name"], f"{r['frequency_hz']:.3f}",
             f"{r['edge']} {r['edge_hz']:.3f}", f"{r['margin_hz']:+.3f}",
             "–" if r["margin_percent"] is None else f"{r['margin_percent']:+.1f}"]
            for r in rows]


SEPARATION_HEADERS = ("#", "mode", "Hz", "nearer band edge Hz", "margin Hz", "margin %")


SHAPE_NOTE = (
    "shape: the mass-normalised mode shape (φᵀMφ = 1) per DOF, translations in 1/√kg, "
    "rotations in rad/(m·√kg) (SI: multiply by a modal amplitude in √kg·m); at_elements: in "
    "the same normalisation, the motion of each element's point on its `body` in global x y z "
    "and the element's deflection in its local u v w, both in mm/(√kg·m). Signs: the largest "
    "mass-weighted entry of each mode is positive."
)


def element_motion(system: System, shape: np.ndarray) -> dict[str, dict]:
    """Per element: its point's global displacement on `body` and its local deflection (mm
    per unit modal coordinate, SI shape)."""
    from mountopt.model import units
    from mountopt.model.system import element_deflection_map, point_kinematics

    return {e.name: {"body_point_xyz": units.to_mm(
                         point_kinematics(system, e.body_a, e.point) @ shape).tolist(),
                     "deflection_uvw": units.to_mm(
                         element_deflection_map(system, e) @ shape).tolist()}
            for e in system.elements}


def modes_dict(system: System, modes: Modes, f_exc: float | None,
               ratio: float = ISOLATION_RATIO, body: str = "engine",
               tol: float | None = None, shapes: bool = False,
               axes_body: str | None = None, nominal_hz=None) -> dict:
    """Machine-readable modal results (the `mountopt modes --json` payload); `ratio` is the
    isolation ratio r of the band (f_exc/r, f_exc·r) that `near_excitation` marks, on the
    modes of the excited `body` only (those the isolation constraint covers), with the
    verification tolerance `tol` of `check`. With `shapes`, each mode's shape per DOF and at
    each element; with `axes_body`, that body's torque-roll and elastic axes (model.axes).
    nominal_hz: with dynamic rates, each (self-consistent) mode's nominal frequency (the
    rates at scale 1), reported as `nominal_frequency_hz` so the shift is visible."""
    tra = tra_angles_deg(system, modes)
    out_modes = []
    names, dom, dec = modes.names, modes.dominant_dofs, modes.decoupling
    bodies = modes.dominant_bodies
    for j, f in enumerate(modes.frequencies_hz):
        entry = {
            "number": j + 1,
            "frequency_hz": float(f),
            "name": names[j],
            "dominant_dof": dom[j],
            "decoupling_percent": float(dec[j]),
            "kef": {lab: float(modes.kef[i, j]) for i, lab in enumerate(modes.dof_labels)},
            "body_energy": {b: float(modes.body_energy[i, j])
                            for i, b in enumerate(modes.body_names)},
            "near_excitation": bodies[j] == body and near_excitation(f, f_exc, ratio, tol),
        }
        if nominal_hz is not None:
            entry["nominal_frequency_hz"] = float(nominal_hz[j])
        if tra is not None:
            entry["tra_angle_deg"] = None if np.isnan(tra[j]) else float(tra[j])
        if shapes:
            phi = modes.shapes[:, j]
            entry["shape"] = {lab: float(phi[i]) for i, lab in enumerate(modes.dof_labels)}
            entry["at_elements"] = element_motion(system, phi)
        out_modes.append(entry)
    out = {
        "problem": system.name,
        "excitation_hz": f_exc,
        "isolation_ratio": ratio,
        "isolation_band_hz": isolation_band(f_exc, ratio),
        "dofs": list(modes.dof_labels),
        "modes": out_modes,
        "notes": KEF_NOTE + (" " + SHAPE_NOTE if shapes else ""),
    }
    if axes_body is not None:
        from mountopt.model.axes import axes_report

        out["axes"] = axes_report(system, axes_body)
    return out


TERMINAL_WIDTH = 100  # terminal tables wrap their widest text column to stay within this


def format_table(headers: Sequence[str], rows: Sequence[Sequence], aligns: str | None = None,
                 width: int | None = TERMINAL_WIDTH) -> str:
    """Plain-text table; numbers right-aligned, text left-aligned. When a line would exceed
    `width` columns, the widest text column is wrapped (continuation lines leave the other
    columns blank); None: never wrap."""
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(headers)]
    aligns = aligns or "".join("r" if rows and isinstance(rows[0][i], (int, float, np.floating))
                               else "l" for i in range(len(headers)))
    cells = _wrap_widest(headers, cells, widths, aligns, width)

    def line(vals):
        return "  ".join(v.rjust(w) if a == "r" else v.ljust(w)
                         for v, w, a in zip(vals, widths, aligns, strict=True)).rstrip()

    # an unlabelled column (marks such as "<- within √2") gets no rule under its empty header
    rules = ("-" * w if h else " " * w for w, h in zip(widths, headers, strict=True))
    sep = "  ".join(rules).rstrip()
    return "\n".join([line(headers), sep, *(line(r) for r in cells)])


def _wrap_widest(headers, cells, widths, aligns, width) -> list[list[str]]:
    """Rows (one per printed line) with the widest text column wrapped to fit `width`."""
    import textwrap

    total = sum(widths) + 2 * (len(widths) - 1)
    text_cols = [i for i, a in enumerate(aligns) if a == "l" and headers[i]]
    if width is None or total <= width or not text_cols:
        return cells
    i = max(text_cols, key=lambda c: widths[c])
    widths[i] = max(len(headers[i]), 24, widths[i] - (total - width))
    out = []
    for r in cells:
        parts = textwrap.wrap(r[i], widths[i]) or [""]
        out.append([*r[:i], parts[0], *r[i + 1:]])
        out += [["" if c != i else p for c in range(len(r))] for p in parts[1:]]
    widths[i] = max(len(headers[i]), *(len(r[i]) for r in out)) if out else widths[i]
    return out


def worst_first(rows: Sequence, key, keep: int) -> tuple[list, int]:
    """A long table's `keep` worst rows (smallest `key` first) and how many were left out;
    a short table comes back whole, in its own order."""
    if len(rows) <= keep:
        return list(rows), 0
    return sorted(rows, key=key)[:keep], len(rows) - keep


def axes_rows(rep: dict) -> list[list[str]]:
    """[axis, direction, through (mm), rate N/mm, pitch mm, angle to the crank axis] rows."""
    def vec(v, fmt):
        return "[" + ", ".join(format(x, fmt) for x in v) + "]"

    def ang(a):
        return "-" if a is None else f"{a:.1f}"

    rows = []
    if rep["crank_axis"] is not None:
        rows.append(["crank axis", vec(rep["crank_axis"], "+.3f"), "", "", "", "0.0"])
    if rep["torque_roll_axis"] is not None:
        t = rep["torque_roll_axis"]
        rows.append(["torque-roll axis", vec(t["direction"], "+.3f"), "the CG", "", "",
                     ang(t["angle_to_crank_deg"])])
    for i, a in enumerate(rep["elastic_axes"], 1):
        rows.append([f"elastic axis {i}", vec(a["direction"], "+.3f"),
                     vec(a["point_mm"], ".0f"), f"{a['rate_n_per_mm']:.1f}",
                     f"{a['pitch_mm']:.1f}", ang(a["angle_to_crank_deg"])])
    return rows


AXES_HEADERS = ["axis", "direction", "through (mm)", "rate N/mm", "pitch mm", "° to crank"]


TOLERANCE_MARK = "0*"


def tolerance_note(tol: float) -> str:
    """What a margin shown as 0* means (solve's and check's constraint tables)."""
    return (f"0*: within the verification tolerance (design.solver.verify_tol = {tol:g}): short "
            f"of the limit by less than {tol:g} × max(|limit|, 1) (mm limits: "
            f"{tol:g} × max(|limit|, 0.001 mm)), which counts as met; exact margin in the "
            "JSON")


def margin_cell(c: dict, fmt: str = ".4g") -> str:
    """A constraint's margin with its unit; a met constraint whose margin is below 0 only
    by round-off (within the verification tolerance) reads 0*, never a negative number."""
    unit = f" {c['unit']}" if c.get("unit") else ""
    if c["satisfied"] and c["margin"] < 0:
        return f"{TOLERANCE_MARK}{unit}"
    return f"{format(c['margin'], fmt)}{unit}"


def constraint_rows(constraints: Sequence[dict], fmt: str = ".4g") -> list[list[str]]:
    """[constraint, value, limit, margin, status] cells, value, limit and margin with units."""
    def num(v, c):
        return f"{format(v, fmt)}{' ' + c['unit'] if c.get('unit') else ''}"

    return [[c["name"], num(c["value"], c), num(c["limit"], c), margin_cell(c, fmt),
             "ok" if c["satisfied"] else "VIOLATED"] for c in constraints]


def relative_margin(c: dict) -> float:
    """Margin over |limit| (unit-free), to put the tightest constraints first."""
    return c["margin"] / max(abs(c["limit"]), 1e-12) if c["satisfied"] else -np.inf


def energy_groups(bodies: Sequence[str]) -> dict[str, list[str]]:
    """Columns of energy per body for the terminal: with more than three bodies, bodies that
    share a name before '_' (wheel_FL, wheel_FR, ...) share one column (their sum)."""
    if len(bodies) <= 3:
        return {b: [b] for b in bodies}
    groups: dict[str, list[str]] = {}
    for b in bodies:
        groups.setdefault(b.split("_")[0], []).append(b)
    return {(g if len(members) > 1 else members[0]): members
            for g, members in groups.items()}


def modes_table(report: dict) -> str:
    """A table like the paper's Table II, with energy per body (bodies of one kind summed,
    e.g. the four wheels, so the table fits 100 columns) and the TRA angle."""
    bodies = list(report["modes"][0]["body_energy"]) if report["modes"] else []
    groups = energy_groups(bodies)
    has_tra = bool(report["modes"]) and "tra_angle_deg" in report["modes"][0]
    nominal = bool(report["modes"]) and "nominal_frequency_hz" in report["modes"][0]
    headers = ["#", "Hz"] + (["nominal Hz"] if nominal else []) + [
        "mode", "dominant DOF", "KEF %"] + [
        f"{g} %" if len(m) == 1 else f"{g}s %" for g, m in groups.items()]
    if has_tra:
        headers.append("TRA angle")
    headers.append("")
    near = BAND_MARK
    rows = []
    for m in report["modes"]:
        row = [m["number"], f"{m['frequency_hz']:.3f}"] + (
            [f"{m['nominal_frequency_hz']:.3f}"] if nominal else []) + [
            m["name"], m["dominant_dof"], f"{m['decoupling_percent']:.1f}"]
        row += [f"{sum(m['body_energy'][b] for b in members):.1f}"
                for members in groups.values()]
        if has_tra:
            a = m["tra_angle_deg"]
            row.append("-" if a is None else f"{a:.1f}°")
        row.append(near if m["near_excitation"] else "")
        rows.append(row)
    aligns = ("rrrllr" if nominal else "rrllr") + "r" * len(groups) + ("r" if has_tra else "") + "l"
    table = format_table(headers, rows, aligns)
    if any(m["near_excitation"] for m in report["modes"]):
        # a factor, not Hz: "×1.5" (f/1.5 … 1.5 f), which "within 1.5" misread as ±1.5 Hz
        ratio = ratio_label(report.get("isolation_ratio", ISOLATION_RATIO))
        table += "\n" + textwrap.fill(
            f"{BAND_MARK}: within ×{ratio} of the excitation, inside the isolation band by "
            "more than check's tolerance: the isolation constraint rejects this mode",
            TERMINAL_WIDTH)
    return table


BAND_MARK = "<-"  # a mode the isolation constraint rejects (explained under the table)


def write_json(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def write_csv(path: Path, headers: Sequence[str], rows: Sequence[Sequence]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(headers)
        w.writerows(rows)


def write_modes_csv(path: Path, report: dict) -> None:
    dofs = report["dofs"]
    bodies = list(report["modes"][0]["body_energy"]) if report["modes"] else []
    nominal = bool(report["modes"]) and "nominal_frequency_hz" in report["modes"][0]
    headers = ["mode", "frequency_hz"] + (["nominal_frequency_hz"] if nominal else []) + [
        "name", "dominant_dof", "decoupling_percent"]
    headers += [f"energy_{b}_percent" for b in bodies] + [f"kef_{d}_percent" for d in dofs]
    rows = [[m["number"], m["frequency_hz"],
             *([m["nominal_frequency_hz"]] if nominal else []),
             m["name"], m["dominant_dof"], m["decoupling_percent"],
             *(m["body_energy"][b] for b in bodies), *(m["kef"][d] for d in dofs)]
            for m in report["modes"]]
    write_csv(path, headers, rows)


def write_mode_shapes_csv(path: Path, report: dict) -> None:
    """One row per mode and entry: the DOFs' shape, then each element's point motion (global
    x y z) and deflection (local u v w); units as SHAPE_NOTE says."""
    rows = []
    for m in report["modes"]:
        head = [m["number"], m["frequency_hz"], m["name"]]
        rows += [[*head, "dof", dof, "", v, "1/sqrt(kg) | rad/(m sqrt(kg))"]
                 for dof, v in m["shape"].items()]
        for el, mo in m["at_elements"].items():
            rows += [[*head, "element point", el, a, v, "mm/(sqrt(kg) m)"]
                     for a, v in zip("xyz", mo["body_point_xyz"], strict=True)]
            rows += [[*head, "element deflection", el, a, v, "mm/(sqrt(kg) m)"]
                     for a, v in zip("uvw", mo["deflection_uvw"], strict=True)]
    write_csv(path, ["mode", "frequency_hz", "name", "kind", "where", "component", "value",
                     "unit"], rows)


# ----------------------------------------------------------------------------------- plots


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# A figure is judged legible when its smallest text is at least MIN_TEXT_PX pixels tall with
# the PNG shown REVIEW_WIDTH_PX wide: the content width of report.html (max-width 1100 px less
# its padding) and of a README on GitHub.
REVIEW_WIDTH_PX = 980
MIN_TEXT_PX = 7.0


def smallest_text_px(fig, dpi: float, width_px: float = REVIEW_WIDTH_PX) -> float:
    """The font size (px) of the smallest visible, non-empty text of `fig`, saved at `dpi`,
    when its PNG is shown `width_px` wide, or at its own size when it is narrower (a page does
    not enlarge it)."""
    from matplotlib.text import Text

    inches = fig.get_size_inches()[0]
    scale = min(width_px, inches * dpi) / (inches * 72.0)  # px per point as shown
    sizes = [t.get_fontsize() for t in fig.findobj(Text)
             if t.get_visible() and t.get_text().strip()]
    return scale * min(sizes)


def save_figure(fig, path: Path, dpi: int) -> None:
    """Write `fig` as PNG (its folder made) and close it; the one place every plot is saved."""
    plt = pyplot()
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        # zlib level 3: a third less time than the default 6, files about 20 % larger
        fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 3})
    finally:
        plt.close(fig)


def plot_kef_heatmap(path: Path, report: dict, title: str) -> None:
    """Kinetic energy fraction per DOF and mode; the modes the isolation constraint rejects
    (inside the band, `near_excitation`) have their column labels in red and boxed."""
    plt = pyplot()
    dofs = report["dofs"]
    kef = np.array([[m["kef"][d] for m in report["modes"]] for d in dofs])
    n_modes = kef.shape[1]
    fig, ax = plt.subplots(figsize=(max(5, 0.55 * n_modes + 2), max(3.5, 0.35 * len(dofs) + 1.5)))
    im = ax.imshow(kef, cmap="viridis", vmin=0, vmax=100, aspect="auto")
    ax.set_yticks(range(len(dofs)), dofs, fontsize=8)
    ax.set_xticks(range(n_modes),
                  [f"{m['number']}\n{m['frequency_hz']:.2f}" for m in report["modes"]], fontsize=7)
    inside = [j for j, m in enumerate(report["modes"]) if m["near_excitation"]]
    for j in inside:
        ax.get_xticklabels()[j].set_color("tab:red")
        ax.add_patch(plt.Rectangle((j - 0.5, -0.5), 1, len(dofs), fill=False,
                                   edgecolor="tab:red", lw=1.6, zorder=3))
    band = report.get("isolation_band_hz")
    ax.set_xlabel("mode number / natural frequency (Hz)" + (
        f"; red: inside the isolation band {band[0]:.2f}–{band[1]:.2f} Hz"
        if inside and band else ""), fontsize=9)
    if n_modes <= 20:
        for i in range(len(dofs)):
            for j in range(n_modes):
                if kef[i, j] >= 5:
                    ax.text(j, i, f"{kef[i, j]:.0f}", ha="center", va="center", fontsize=6,
                            color="white" if kef[i, j] < 60 else "black")
    fig.colorbar(im, ax=ax, label="KEF %")
    lines = textwrap.wrap(title, TITLE_CHARS) or [""]
    ax.set_title("\n".join(lines), fontsize=10, y=1.0, pad=6)  # fixed: no top axis to clear
    # fixed margins (inches; the DOF labels' length on the left, the colour bar's labels on the
    # right), as tight_layout chose them: it lays every text out once more, a third of the time
    fixed_margins(fig, left=0.3 + 0.062 * max(len(d) for d in dofs), right=0.75,
                  bottom=0.7, top=0.36)
    save_figure(fig, path, 120)


def fixed_margins(fig, *, left: float, right: float, bottom: float, top: float) -> None:
    """The axes area of `fig` with these margins in inches."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h)


def spread_labels(ys: Sequence[float], gap: float) -> list[float]:
    """Label positions near ys (any order) at least `gap` apart, in the same order."""
    order = np.argsort(ys)
    out = np.array(ys, dtype=float)
    for prev, cur in zip(order[:-1], order[1:], strict=True):
        out[cur] = max(out[cur], out[prev] + gap)
    return out.tolist()


def declared_windows(spec) -> list[tuple[str, float, float]]:
    """(labels, lo Hz, hi Hz) of design.constraints.windows, equal windows merged."""
    if spec is None or spec.design is None:
        return []
    merged: dict[tuple[float, float], list[str]] = {}
    for w in spec.design.constraints.windows:
        merged.setdefault((float(w.lo_hz), float(w.hi_hz)), []).append(w.mode)
    return [(", ".join(labs), lo, hi) for (lo, hi), labs in merged.items()]


TITLE_CHARS = 100  # a mode map's title wraps beyond this (it would run off the figure)
TITLE_LINE_IN = 0.18  # inches of top margin per extra title line


def plot_mode_map(path: Path, reports: dict[str, dict], title: str,
                  windows: Sequence[tuple[str, float, float]] = ()) -> None:
    """Frequencies by dominant body against the excitation and its isolation band
    (f_exc/r, f_exc·r); r is read off the band, so it is the one the reports were built with.
    Declared per-mode frequency windows are drawn in a column of their own.

    `reports` maps a label (e.g. 'baseline', 'optimum') to a modes report; several labels are
    drawn side by side within each body's column.
    """
    plt = pyplot()
    first = next(iter(reports.values()))
    bodies = sorted({m["name"].split(" ")[0] for r in reports.values() for m in r["modes"]},
                    key=lambda b: ["engine", "chassis", "wheel"].index(b)
                    if b in ("engine", "chassis", "wheel") else 9)
    step = 0.5  # x spacing of the window bars, each with its label beside it
    span = step * len(windows)
    fig, ax = plt.subplots(figsize=(max(6, 2.2 * len(bodies) + 2.2 * span + 2.5), 5.6))
    f_exc = first["excitation_hz"]
    if f_exc:
        lo, hi = first["isolation_band_hz"]
        ax.axhspan(lo, hi, color="tab:red", alpha=0.12,
                   label=f"isolation band {lo:.2f}–{hi:.2f} Hz (ratio "
                         f"{ratio_label(math.sqrt(hi / lo))})")
        ax.axhline(f_exc, color="tab:red", lw=1.2, label=f"excitation {f_exc:.2f} Hz")
    colors = ["tab:blue", "tab:green", "tab:orange", "tab:purple"]
    width = 0.6 / max(len(reports), 1)
    fmax = max(m["frequency_hz"] for r in reports.values() for m in r["modes"])
    fmax = max(fmax, *(lo for _, lo, _ in windows), f_exc * 1.5 if f_exc else 0) * 1.15
    gap = 0.035 * fmax
    for k, (label, rep) in enumerate(reports.items()):
        color = colors[k % len(colors)]
        engine = []
        xs = []
        for m in rep["modes"]:
            b = m["name"].split(" ")[0]
            xs.append(bodies.index(b) - 0.3 + width * (k + 0.5))
            if b == "engine":
                engine.append((xs[-1], m))
        # one collection for all the modes of a set: an artist per mode doubled the time
        xs = np.array(xs)
        ax.hlines([m["frequency_hz"] for m in rep["modes"]], xs - width * 0.45,
                  xs + width * 0.45, color=color, lw=2,
                  label=label if label == "modes" else f"{label} modes")
        # engine mode names: left of the first set, right of the last, spread so none overlap
        side = -1 if k == 0 and len(reports) > 1 else 1
        ys = spread_labels([m["frequency_hz"] for _, m in engine], gap)
        for (x, m), y in zip(engine, ys, strict=True):
            xe = x + side * width * 0.45
            ax.annotate(" ".join(m["name"].split(" ")[1:]), (xe, m["frequency_hz"]),
                        xytext=(xe + side * 0.12, y), fontsize=7, va="center",
                        ha="left" if side > 0 else "right", color=color,
                        arrowprops={"arrowstyle": "-", "color": color, "lw": 0.5})
    for i, (labs, lo, hi) in enumerate(windows):
        x = len(bodies) - 0.3 + step * i
        top = min(hi, fmax)
        ax.plot([x, x], [lo, top], color="tab:purple", lw=5, alpha=0.45, solid_capstyle="butt",
                label="declared frequency window" if i == 0 else None)
        reach = f"{hi:g} Hz" if hi <= fmax else f"{hi:g} Hz (beyond the axis)"
        ax.text(x + 0.06, lo, f"{labs}: {lo:g} to {reach}", rotation=90, fontsize=6.5,
                ha="left", va="bottom", color="tab:purple")
    ticks = list(range(len(bodies))) + ([len(bodies) - 0.3 + step * (len(windows) - 1) / 2]
                                        if windows else [])
    ax.set_xticks(ticks, [f"{b} modes" for b in bodies] + (["declared windows"] if windows
                                                            else []))
    ax.set_xlim(-0.7, len(bodies) - 0.3 + (span + 0.1 if windows else 0))
    ax.set_ylim(0, fmax)
    ax.set_ylabel("frequency (Hz)")
    lines = textwrap.wrap(title, TITLE_CHARS) or [""]
    ax.set_title("\n".join(lines), fontsize=10, y=1.0, pad=6)  # fixed: no top axis to clear
    # below the axes: inside, the legend hid the modes under it (a design's 22 Hz mode)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=3,
              frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fixed_margins(fig, left=0.65, right=0.15, bottom=1.0,
                  top=0.36 + TITLE_LINE_IN * (len(lines) - 1))  # as tight_layout chose
    save_figure(fig, path, 120)


# -------------------------------------------------------------- forced response (respond)


BAND_COLOURS = ("gold", "tab:purple", "tab:cyan")  # not among the order lines' colours


def plot_dsr_sweep(path: Path, sweep: dict, idle: dict, resonances: Sequence[dict],
                   title: str) -> None:
    """DSR acceleration (mm/s²) against rpm, total and per order, with the idle point and the
    rpm of each resonance of an excited-body mode with an order, numbered at the top and
    listed beside the plot (like the paper's Fig. 4), and each declared speed band shaded
    with its worst DSR (sweep["bands"]). `sweep` holds numpy arrays (model.response.sweep)."""
    plt = pyplot()
    rpm = np.asarray(sweep["rpm"])
    bands = list(zip(sweep.get("bands", []), BAND_COLOURS, strict=False))
    if bands:  # a second panel: the narrowest band, every sweep point in it
        fig, (ax, zoom) = plt.subplots(2, 1, figsize=(11, 7.4),
                                       gridspec_kw={"height_ratios": [3.0, 1.6]})
    else:
        fig, ax = plt.subplots(figsize=(11, 4.8))
    for band, colour in bands:
        lo, hi = band["rpm"]
        text = f"{band['label']} {lo:.0f}–{hi:.0f} rpm"
        if "worst_dsr_mm_s2" in band:
            text += (f"\n  worst {band['worst_dsr_mm_s2']:.3g} mm/s² at "
                     f"{band['worst_rpm']:.0f} rpm")
        ax.axvspan(lo, hi, color=colour, alpha=0.18, zorder=0, label=text)
    total = np.asarray(sweep["dsr_acceleration_mm_s2"])
    # the total underneath, wide and pale: an order that makes up most of it stays visible
    if len(sweep["per_order"]) == 1:
        ax.semilogy(rpm, total, color="black", lw=1.3,
                    label=f"order {next(iter(sweep['per_order'])):g} (the only order)")
    else:
        ax.semilogy(rpm, total, color="0.55", lw=4.5, alpha=0.45, zorder=1,
                    label="root-sum-square of the orders")
        for order, acc in sweep["per_order"].items():
            ax.semilogy(rpm, acc, lw=1.1, zorder=3, label=f"order {order:g}")
    ax.plot([idle["rpm"]], [idle["dsr_acceleration_mm_s2"]], "o", color="tab:red", zorder=5,
            label=f"idle {idle['rpm']:g} rpm: {idle['dsr_acceleration_mm_s2']:.2f} mm/s²")
    lo = max(float(np.nanmin([np.nanmin(a) for a in sweep["per_order"].values()])), 1e-6)
    hi = float(np.nanmax(total))
    ax.set_ylim(lo / 2, hi * 6)  # headroom above the curves for the resonance numbers
    xs = spread_labels([r["rpm"] for r in resonances], 0.022 * (rpm[-1] - rpm[0]))
    listing = []
    for i, (r, x) in enumerate(zip(resonances, xs, strict=True), 1):
        ax.axvline(r["rpm"], color="tab:gray", lw=0.6, ls="--", zorder=0)
        ax.annotate(str(i), (r["rpm"], hi * 2.2), xytext=(x, hi * 3.6), fontsize=7,
                    ha="center", va="center", color="0.25",
                    arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.5})
        listing.append(f"{i}: {r['name']} {r['frequency_hz']:.1f} Hz × order {r['order']:g}"
                       f" at {r['rpm']:.0f} rpm")
    if listing:
        ax.text(1.02, 1.0, "resonances (dashed lines)\n" + "\n".join(listing),
                transform=ax.transAxes, fontsize=6.5, va="top", ha="left", family="monospace")
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("DSR acceleration (mm/s²)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(1.02, 0.0), framealpha=0.9)
    if bands:
        wide = [b for b in bands if b[0]["rpm"][1] > b[0]["rpm"][0]] or bands  # not one speed
        _band_zoom(zoom, rpm, total, min(wide, key=lambda b: b[0]["rpm"][1] - b[0]["rpm"][0]))
        fig.subplots_adjust(left=0.07, right=0.7, bottom=0.07, top=0.95, hspace=0.3)
    else:
        fig.subplots_adjust(left=0.07, right=0.7, bottom=0.11, top=0.93)  # the lists at right
    save_figure(fig, path, 120)


def _band_zoom(ax, rpm: np.ndarray, total: np.ndarray, band_colour) -> None:
    """The narrowest declared band and half its width each side: the total DSR at every
    sweep point, so the spacing and the band's worst point can be seen."""
    band, colour = band_colour
    lo, hi = band["rpm"]
    pad = max(0.5 * (hi - lo), 25.0)  # a one-speed band still gets a span around it
    near = (rpm >= lo - pad) & (rpm <= hi + pad)
    ax.axvspan(lo, hi, color=colour, alpha=0.18)
    ax.semilogy(rpm[near], total[near], ".-", color="black", lw=0.8, ms=3,
                label="root-sum-square at each sweep point")
    if "worst_dsr_mm_s2" in band:
        ax.plot([band["worst_rpm"]], [band["worst_dsr_mm_s2"]], "v", color="tab:red", ms=6,
                label=f"band worst {band['worst_dsr_mm_s2']:.3g} mm/s² at "
                f"{band['worst_rpm']:.0f} rpm")
    ax.set_xlim(lo - pad, hi + pad)
    from matplotlib.ticker import FormatStrFormatter

    for axis in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):
        axis(FormatStrFormatter("%.3g"))  # plain numbers: a narrow range in log scale
    ax.tick_params(axis="y", which="both", labelsize=7)
    points = band["points"]
    ax.set_title(f"{band['label']} {lo:.0f}–{hi:.0f} rpm ({points} sweep "
                 f"point{'' if points == 1 else 's'} in it)", fontsize=9)
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("mm/s²")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), framealpha=0.9)


def plot_load_cases(path: Path, rows: Sequence[dict], limits: Sequence[dict], title: str
                    ) -> None:
    """|deflection| (mm) of each mount and local axis per load case; each limit is drawn over
    the bars of the load cases it applies to, and only there."""
    plt = pyplot()
    cases = [r["name"] for r in rows]
    mounts = list(rows[0]["mount_deflection_mm"]) if rows else []
    n = max(len(mounts), 1)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol + 0.5, 3.3 * nrow + 1.2),
                             sharey=True, squeeze=False)
    width = 0.8 / max(len(cases), 1)
    # no red bars: red is the limit's colour
    colors = [c for c in plt.rcParams["axes.prop_cycle"].by_key()["color"] if c != "#d62728"]
    limit_drawn = False
    for k, m in enumerate(mounts):
        ax = axes[k // ncol, k % ncol]
        for c, r in enumerate(rows):
            vals = np.abs(r["mount_deflection_mm"][m])
            ax.bar(np.arange(3) - 0.4 + width * (c + 0.5), vals, width,
                   color=colors[c % len(colors)], label=r["name"] if k == 0 else None)
        for lim in limits:
            if lim["element"] != m:
                continue
            j, c = "uvw".index(lim["axis"]), cases.index(lim["load_case"])
            x = j - 0.4 + width * (c + 0.5)
            ax.hlines(lim["limit_mm"], x - width * 0.42, x + width * 0.42, color="tab:red",
                      lw=2.2, zorder=4, label=None if limit_drawn else
                      "deflection limit (over the case it applies to)")
            limit_drawn = True
            if not lim["satisfied"]:
                ax.plot([x], [abs(lim["deflection_mm"])], "x", color="tab:red", ms=6, zorder=5)
        ax.set_xticks(range(3), ["u (local)", "v (local)", "w (local)"], fontsize=8)
        ax.set_title(m, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        if k % ncol == 0:
            ax.set_ylabel("|static deflection| (mm)")
    for k in range(len(mounts), nrow * ncol):
        axes[k // ncol, k % ncol].axis("off")
    if cases:
        handles, labels = [], []
        for ax in axes.flat:
            h, lab = ax.get_legend_handles_labels()
            handles += h
            labels += lab
        fig.legend(handles, labels, fontsize=7, loc="lower center",
                   ncol=min(len(labels), 4), frameon=False)
    fig.suptitle(title + "\n(a case without a red mark carries no limit on that axis; "
                 "x: over its limit)", fontsize=9)
    legend_rows = -(-(len(cases) + 1) // 4)
    fig.tight_layout(rect=(0, (0.25 * legend_rows + 0.15) / (3.3 * nrow + 1.2), 1, 1))
    save_figure(fig, path, 120)


def load_case_table(rows: Sequence[dict]) -> str:
    """Per load case and mount: local deflection (mm) and force (N)."""
    table = []
    for r in rows:
        for m, d in r["mount_deflection_mm"].items():
            f = r["mount_force_n"][m]
            table.append([r["name"], m, *(f"{v:.3f}" for v in d), *(f"{v:.1f}" for v in f)])
    return format_table(["case", "mount", "u mm", "v mm", "w mm", "Fu N", "Fv N", "Fw N"],
                        table, "llrrrrrr")


def limits_table(limits: Sequence[dict], keep: int | None = None) -> str:
    """Declared deflection limits per load case with margin and pass/fail; with `keep`, a
    longer list is cut to its `keep` smallest margins, worst first (the caller says where the
    full table is)."""
    shown = limits if keep is None else worst_first(limits, lambda r: r["margin_mm"], keep)[0]
    table = [[r["load_case"], r["element"], r["axis"], f"{r['deflection_mm']:.3f}",
              f"{r['limit_mm']:.3f}", f"{r['margin_mm']:.3f}",
              "pass" if r["satisfied"] else "FAIL"] for r in shown]
    return format_table(["case", "element", "axis", "deflection mm", "limit mm", "margin mm",
                         ""], table, "lllrrrl")


def frequencies_phrase(problem) -> str:
    """'the natural frequencies', or with frequency-dependent rates 'the self-consistent natural
    frequencies' (each mode's at the rates of its own frequency, not the nominal ones)."""
    from mountopt.model.dynamic_rates import has_dynamic

    return ("the self-consistent natural frequencies" if has_dynamic(problem.system)
            else "the natural frequencies")
