"""Shared output helpers: mode tables, JSON/CSV writers and plots (matplotlib, imported lazily)."""

from __future__ import annotations

import csv
import json
import math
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


def modes_dict(system: System, modes: Modes, f_exc: float | None,
               ratio: float = ISOLATION_RATIO, body: str = "engine",
               tol: float | None = None) -> dict:
    """Machine-readable modal results (the `mountopt modes --json` payload); `ratio` is the
    isolation ratio r of the band (f_exc/r, f_exc·r) that `near_excitation` marks, on the
    modes of the excited `body` only (those the isolation constraint covers), with the
    verification tolerance `tol` of `check`."""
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
        if tra is not None:
            entry["tra_angle_deg"] = None if np.isnan(tra[j]) else float(tra[j])
        out_modes.append(entry)
    return {
        "problem": system.name,
        "excitation_hz": f_exc,
        "isolation_ratio": ratio,
        "isolation_band_hz": isolation_band(f_exc, ratio),
        "dofs": list(modes.dof_labels),
        "modes": out_modes,
        "notes": KEF_NOTE,
    }


def format_table(headers: Sequence[str], rows: Sequence[Sequence], aligns: str | None = None
                 ) -> str:
    """Plain-text table; numbers right-aligned, text left-aligned."""
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(headers)]
    aligns = aligns or "".join("r" if rows and isinstance(rows[0][i], (int, float, np.floating))
                               else "l" for i in range(len(headers)))

    def line(vals):
        return "  ".join(v.rjust(w) if a == "r" else v.ljust(w)
                         for v, w, a in zip(vals, widths, aligns, strict=True)).rstrip()

    # an unlabelled column (marks such as "<- within √2") gets no rule under its empty header
    rules = ("-" * w if h else " " * w for w, h in zip(widths, headers, strict=True))
    sep = "  ".join(rules).rstrip()
    return "\n".join([line(headers), sep, *(line(r) for r in cells)])


def modes_table(report: dict) -> str:
    """A table like the paper's Table II, with energy per body and the TRA angle."""
    bodies = list(report["modes"][0]["body_energy"]) if report["modes"] else []
    has_tra = bool(report["modes"]) and "tra_angle_deg" in report["modes"][0]
    headers = ["#", "Hz", "mode", "dominant DOF", "KEF %"] + [f"{b} %" for b in bodies]
    if has_tra:
        headers.append("TRA angle")
    headers.append("")
    # a factor, not Hz: "×1.5" (f/1.5 … 1.5 f), which "within 1.5" misread as ±1.5 Hz
    near = f"<- within ×{ratio_label(report.get('isolation_ratio', ISOLATION_RATIO))} of excitation"
    rows = []
    for m in report["modes"]:
        row = [m["number"], f"{m['frequency_hz']:.3f}", m["name"], m["dominant_dof"],
               f"{m['decoupling_percent']:.1f}"]
        row += [f"{m['body_energy'][b]:.1f}" for b in bodies]
        if has_tra:
            a = m["tra_angle_deg"]
            row.append("-" if a is None else f"{a:.1f}°")
        row.append(near if m["near_excitation"] else "")
        rows.append(row)
    aligns = "rrllr" + "r" * len(bodies) + ("r" if has_tra else "") + "l"
    return format_table(headers, rows, aligns)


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
    headers = ["mode", "frequency_hz", "name", "dominant_dof", "decoupling_percent"]
    headers += [f"energy_{b}_percent" for b in bodies] + [f"kef_{d}_percent" for d in dofs]
    rows = [[m["number"], m["frequency_hz"], m["name"], m["dominant_dof"], m["decoupling_percent"],
             *(m["body_energy"][b] for b in bodies), *(m["kef"][d] for d in dofs)]
            for m in report["modes"]]
    write_csv(path, headers, rows)


# ----------------------------------------------------------------------------------- plots


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_kef_heatmap(path: Path, report: dict, title: str) -> None:
    plt = pyplot()
    dofs = report["dofs"]
    kef = np.array([[m["kef"][d] for m in report["modes"]] for d in dofs])
    n_modes = kef.shape[1]
    fig, ax = plt.subplots(figsize=(max(5, 0.55 * n_modes + 2), max(3.5, 0.35 * len(dofs) + 1.5)))
    im = ax.imshow(kef, cmap="viridis", vmin=0, vmax=100, aspect="auto")
    ax.set_yticks(range(len(dofs)), dofs, fontsize=8)
    ax.set_xticks(range(n_modes),
                  [f"{m['number']}\n{m['frequency_hz']:.2f}" for m in report["modes"]], fontsize=7)
    ax.set_xlabel("mode / frequency (Hz)")
    if n_modes <= 20:
        for i in range(len(dofs)):
            for j in range(n_modes):
                if kef[i, j] >= 5:
                    ax.text(j, i, f"{kef[i, j]:.0f}", ha="center", va="center", fontsize=6,
                            color="white" if kef[i, j] < 60 else "black")
    fig.colorbar(im, ax=ax, label="KEF %")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_mode_map(path: Path, reports: dict[str, dict], title: str) -> None:
    """Frequencies by dominant body against the excitation and its isolation band
    (f_exc/r, f_exc·r); r is read off the band, so it is the one the reports were built with.

    `reports` maps a label (e.g. 'baseline', 'optimum') to a modes report; several labels are
    drawn side by side within each body's column.
    """
    plt = pyplot()
    first = next(iter(reports.values()))
    bodies = sorted({m["name"].split(" ")[0] for r in reports.values() for m in r["modes"]},
                    key=lambda b: ["engine", "chassis", "wheel"].index(b)
                    if b in ("engine", "chassis", "wheel") else 9)
    fig, ax = plt.subplots(figsize=(max(5, 1.8 * len(bodies) + 2), 4.5))
    f_exc = first["excitation_hz"]
    if f_exc:
        lo, hi = first["isolation_band_hz"]
        ax.axhspan(lo, hi, color="tab:red", alpha=0.12,
                   label=f"isolation band, ratio {ratio_label(math.sqrt(hi / lo))}")
        ax.axhline(f_exc, color="tab:red", lw=1.2, label=f"excitation {f_exc:.2f} Hz")
    colors = ["tab:blue", "tab:green", "tab:orange", "tab:purple"]
    width = 0.7 / max(len(reports), 1)
    for k, (label, rep) in enumerate(reports.items()):
        for m in rep["modes"]:
            b = m["name"].split(" ")[0]
            x = bodies.index(b) - 0.35 + width * (k + 0.5)
            ax.hlines(m["frequency_hz"], x - width * 0.45, x + width * 0.45,
                      color=colors[k % len(colors)], lw=2,
                      label=label if m is rep["modes"][0] else None)
            if b == "engine":
                ax.annotate(" ".join(m["name"].split(" ")[1:]), (x + width * 0.45,
                            m["frequency_hz"]), fontsize=6, va="center")
    ax.set_xticks(range(len(bodies)), bodies)
    ax.set_xlim(-0.6, len(bodies) - 0.2)
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -------------------------------------------------------------- forced response (respond)


def plot_dsr_sweep(path: Path, sweep: dict, idle: dict, resonances: Sequence[dict],
                   title: str) -> None:
    """DSR acceleration (mm/s²) against rpm, total and per order, with the idle point and the
    rpm of each resonance of an excited-body mode with an order marked (like the paper's
    Fig. 4). `sweep` holds numpy arrays (model.response.sweep)."""
    plt = pyplot()
    rpm = np.asarray(sweep["rpm"])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.semilogy(rpm, sweep["dsr_acceleration_mm_s2"], color="black", lw=1.6,
                label="root-sum-square of orders")
    if len(sweep["per_order"]) > 1:
        for order, acc in sweep["per_order"].items():
            ax.semilogy(rpm, acc, lw=0.9, alpha=0.8, label=f"order {order:g}")
    ax.plot([idle["rpm"]], [idle["dsr_acceleration_mm_s2"]], "o", color="tab:red", zorder=5,
            label=f"idle {idle['rpm']:g} rpm: {idle['dsr_acceleration_mm_s2']:.2f} mm/s²")
    for r in resonances:
        ax.axvline(r["rpm"], color="tab:gray", lw=0.7, ls="--")
        ax.annotate(f"{r['name']} ×{r['order']:g}", (r["rpm"], 1.0),
                    xycoords=("data", "axes fraction"), rotation=90, fontsize=6,
                    ha="right", va="top", color="tab:gray")
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("DSR acceleration (mm/s²)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_load_cases(path: Path, rows: Sequence[dict], limits: Sequence[dict], title: str
                    ) -> None:
    """|deflection| (mm) of each mount and local axis per load case, limits marked."""
    plt = pyplot()
    cases = [r["name"] for r in rows]
    mounts = list(rows[0]["mount_deflection_mm"]) if rows else []
    fig, axes = plt.subplots(1, max(len(mounts), 1), figsize=(3.2 * max(len(mounts), 1) + 1, 4),
                             sharey=True, squeeze=False)
    width = 0.8 / max(len(cases), 1)
    for k, m in enumerate(mounts):
        ax = axes[0, k]
        for c, r in enumerate(rows):
            vals = np.abs(r["mount_deflection_mm"][m])
            ax.bar(np.arange(3) - 0.4 + width * (c + 0.5), vals, width,
                   label=r["name"] if k == 0 else None)
        for lim in limits:
            if lim["element"] == m:
                j = "uvw".index(lim["axis"])
                ax.hlines(lim["limit_mm"], j - 0.45, j + 0.45, color="tab:red", lw=1.5)
        ax.set_xticks(range(3), ["u", "v", "w"])
        ax.set_title(m, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylabel("|deflection| (mm), red: limit")
    if cases:
        fig.legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def load_case_table(rows: Sequence[dict]) -> str:
    """Per load case and mount: local deflection (mm) and force (N)."""
    table = []
    for r in rows:
        for m, d in r["mount_deflection_mm"].items():
            f = r["mount_force_n"][m]
            table.append([r["name"], m, *(f"{v:.3f}" for v in d), *(f"{v:.1f}" for v in f)])
    return format_table(["case", "mount", "u mm", "v mm", "w mm", "Fu N", "Fv N", "Fw N"],
                        table, "llrrrrrr")


def limits_table(limits: Sequence[dict]) -> str:
    """Declared deflection limits per load case with margin and pass/fail."""
    table = [[r["load_case"], r["element"], r["axis"], f"{r['deflection_mm']:.3f}",
              f"{r['limit_mm']:.3f}", f"{r['margin_mm']:.3f}",
              "pass" if r["satisfied"] else "FAIL"] for r in limits]
    return format_table(["case", "element", "axis", "deflection mm", "limit mm", "margin mm",
                         ""], table, "lllrrrl")


WITHIN_TOL = "ok (within tol)"


def constraint_table(constraints: list[dict], tol: float) -> str:
    """The constraint rows of check and solve (Check.to_dict), a note under them when a row is
    met only within the verification tolerance."""
    def status(c):
        if not c["satisfied"]:
            return "VIOLATED"
        return WITHIN_TOL if c.get("within_tolerance") else "ok"

    rows = [[c["name"], f"{c['value']:.4g} {c['unit']}", f"{c['limit']:.4g}",
             f"{c['margin']:.4g}", status(c)] for c in constraints]
    text = format_table(["constraint", "value", "limit", "margin", ""], rows, "lrrrl")
    if any(r[-1] == WITHIN_TOL for r in rows):
        text += (f"\n{WITHIN_TOL}: the margin is negative but smaller than the verification "
                 f"tolerance (solver.verify_tol = {tol:g} × the limit, at least {tol:g} in the "
                 "check's unit; 1e-3 mm for deflections), which the verification accepts")
    return text
