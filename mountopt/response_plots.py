"""Response plots of `respond`: transmissibility and DSR FRF per unit load (against Hz, with
the rpm of the main order on a second axis and the orders at idle marked) and the mount forces
against rpm. matplotlib is imported lazily (report.pyplot)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mountopt import report
from mountopt.model import units


def _hz_axis(ax, problem, band) -> None:
    """Log Hz axis, rpm of `excitation.order` on top, the orders at idle and the isolation band
    marked."""
    ex = problem.spec.excitation
    order = float(ex.order)
    from matplotlib.ticker import LogLocator, NullLocator

    # few ticks: every tick label is measured on each draw (the title sits above the top axis)
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(_plain())
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xlabel("frequency (Hz)")
    top = ax.secondary_xaxis("top", functions=(lambda f: units.hz_to_rpm(f, order),
                                               lambda r: units.rpm_to_hz(r, order)))
    top.set_xlabel(f"engine speed for order {order:g} (rpm)", fontsize=8)
    top.tick_params(labelsize=7)
    top.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    top.xaxis.set_major_formatter(_plain())
    top.xaxis.set_minor_locator(NullLocator())
    if band is not None:
        ax.axvspan(*band, color="tab:red", alpha=0.08)
    for k, o in enumerate(_orders(problem)):
        f = units.rpm_to_hz(ex.idle_rpm, o)
        ax.axvline(f, color="tab:red", lw=0.9, ls=("--", ":", "-.")[k % 3],
                   label=f"order {o:g} at idle: {f:.1f} Hz")


def _plain():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: f"{v:g}")


def _orders(problem) -> list[float]:
    from mountopt.model.excitation import orders

    return orders(problem)


def _log_y(ax) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, numticks=12))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_locator(LogLocator(base=10, subs=(2.0, 5.0), numticks=12))
    ax.yaxis.set_minor_formatter(NullFormatter())


def plot_transmissibility(path: Path, tr: dict, problem, band) -> None:
    """Per unit load (one panel each): the force each mount transmits and their resultant."""
    plt = report.pyplot()
    loads = tr["loads"]
    hz = tr["frequency_hz"]
    n = len(loads)
    ncol = 2
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(12, 4.1 * nrow + 0.8), squeeze=False)
    for k, (label, d) in enumerate(loads.items()):
        ax = axes[k // ncol, k % ncol]
        for m, f in d["mount_force_n"].items():
            ax.plot(hz, f, lw=1.0, label=m)
        ax.plot(hz, d["total_force_n"], color="black", lw=1.6,
                label="resultant of the mount forces (vector sum)")
        _hz_axis(ax, problem, band)
        _log_y(ax)
        ax.set_ylabel(f"transmitted force (N per {d['unit']})")
        ax.set_title(f"unit {label} at the {tr['body']} CG", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for k in range(n, nrow * ncol):
        axes[k // ncol, k % ncol].axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), fontsize=7,
               frameon=False)
    fig.suptitle(f"{problem.name}: force transmissibility per unit load ({tr['method']} "
                 "solve; shaded: isolation band)", fontsize=10)
    # fixed margins: tight_layout on log axes with a second x axis doubles the drawing time
    height = 4.1 * nrow + 0.8
    fig.subplots_adjust(left=0.07, right=0.98, top=1 - 0.95 / height, bottom=0.75 / height + 0.03,
                        hspace=0.62, wspace=0.2)
    report.save_figure(fig, path, 110)


def plot_dsr_frf(path: Path, tr: dict, problem, band) -> None:
    """DSR acceleration per unit load against frequency (accelerance at the seat rail)."""
    plt = report.pyplot()
    hz = tr["frequency_hz"]
    groups = [(p, u) for p, u in (("force", "N"), ("crank torque", "N·m"))
              if any(label.startswith(p) for label in tr["loads"])]
    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.6), squeeze=False)
    for ax, (prefix, unit) in zip(axes[0], groups, strict=True):
        for label, d in tr["loads"].items():
            if label.startswith(prefix):
                ax.plot(hz, d["dsr_acceleration_mm_s2"], lw=1.2, label=f"unit {label}")
        _hz_axis(ax, problem, band)
        _log_y(ax)
        ax.set_ylabel(f"DSR acceleration (mm/s² per {unit})")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="lower left", framealpha=0.9)
    d = problem.spec.dsr
    fig.suptitle(f"{problem.name}: DSR {d.direction} acceleration per unit load at the "
                 f"{tr['body']} CG ({tr['method']} solve; shaded: isolation band)", fontsize=10)
    fig.subplots_adjust(left=0.08 if len(groups) > 1 else 0.14, right=0.98, top=0.8,
                        bottom=0.12, wspace=0.25)
    report.save_figure(fig, path, 110)


def plot_mount_forces_rpm(path: Path, sw: dict, idle: dict, resonances: Sequence[dict],
                          title: str) -> None:
    """Amplitude of each mount's force (RSS over its local axes and the orders) against rpm,
    from the sweep (the data of sweep.csv)."""
    plt = report.pyplot()
    rpm = np.asarray(sw["rpm"])
    fig, ax = plt.subplots(figsize=(10, 4.6))
    for m, f in sw["mount_force_n"].items():
        mag = np.sqrt((np.asarray(f) ** 2).sum(axis=1))
        line, = ax.plot(rpm, mag, lw=1.2, label=m)
        at_idle = float(np.linalg.norm(idle["mount_force_n"][m]))
        ax.plot([idle["rpm"]], [at_idle], "o", color=line.get_color(), ms=4)
    ax.axvline(idle["rpm"], color="black", lw=1, label=f"idle {idle['rpm']:g} rpm (dots)")
    for k, r in enumerate(resonances):
        ax.axvline(r["rpm"], color="tab:gray", lw=0.6, ls="--",
                   label="resonance of an engine mode with an order" if k == 0 else None)
    _log_y(ax)
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("mount force amplitude (N)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9)
    fig.tight_layout()
    report.save_figure(fig, path, 110)


def transmissibility_csv(path: Path, tr: dict) -> None:
    """One row per frequency: every load's mount forces, resultant and DSR acceleration."""
    headers, cols = ["frequency_hz"], [tr["frequency_hz"]]
    for label, d in tr["loads"].items():
        key = label.replace(" ", "_")
        per = "n_per_n" if d["unit"] == "N" else "n_per_n_m"
        for m, f in d["mount_force_n"].items():
            headers.append(f"{key}_{m}_force_{per}")
            cols.append(f)
        headers.append(f"{key}_resultant_force_{per}")
        cols.append(d["total_force_n"])
        if d["dsr_acceleration_mm_s2"] is not None:
            headers.append(f"{key}_dsr_mm_s2_per_{d['unit'].replace('·', '_').lower()}")
            cols.append(d["dsr_acceleration_mm_s2"])
    report.write_csv(path, headers, np.column_stack(cols).tolist())


def plot_dsr_iso2631(path: Path, rpm, a_w, idle: dict, iso: dict, title: str) -> None:
    """The ISO 2631-1 weighted r.m.s. DSR acceleration against rpm, the idle point and the
    standard's comfort reactions (Annex C) drawn as bands from the lower limit of each."""
    from mountopt.model.iso2631 import COMFORT

    plt = report.pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.6))
    rpm, a_w = np.asarray(rpm, dtype=float), np.asarray(a_w, dtype=float)
    top = max(3.2, 1.5 * float(np.nanmax(a_w)))
    bottom = min(0.1, 0.5 * float(np.nanmin(a_w[a_w > 0])) if (a_w > 0).any() else 0.1)
    shades = plt.get_cmap("OrRd")(np.linspace(0.05, 0.75, len(COMFORT)))
    for (lo, _, label), color in zip(COMFORT, shades, strict=True):
        ax.axhspan(max(lo, bottom), top, color=color, alpha=0.35, lw=0, zorder=0)
        if lo > 0:
            ax.axhline(lo, color="0.45", lw=0.6, ls=":", zorder=1)
        text = f"from {lo:g} m/s²: {label}" if lo > 0 else \
            f"below {COMFORT[1][0]:g} m/s²: {label}"
        ax.text(rpm[-1], max(lo, bottom) * 1.04, text + "  ", fontsize=7, ha="right",
                va="bottom", color="0.2", zorder=4)
    ax.semilogy(rpm, a_w, color="tab:blue", lw=1.5, zorder=3,
                label=f"DSR, {iso['weighting']} weighted (r.m.s. over the orders)")
    ax.plot([idle["rpm"]], [iso["weighted_rms_m_s2"]], "o", color="tab:red", zorder=5,
            label=f"idle {idle['rpm']:g} rpm: {iso['weighted_rms_m_s2']:.3g} m/s², "
                  f"{iso['comfort']}")
    ax.set_ylim(bottom, top)
    ax.set_xlim(rpm[0], rpm[-1])
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel(f"a_w, {iso['weighting']} weighted (m/s² r.m.s.)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, zorder=2)
    ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
    fig.subplots_adjust(left=0.1, right=0.98, bottom=0.12, top=0.92)
    report.save_figure(fig, path, 110)


def plot_campbell(path: Path, problem, modes, resonances: Sequence[dict], band,
                  nominal_hz=None) -> None:
    """Campbell diagram: the natural frequencies against engine speed with a line f = order ×
    rpm / 60 per declared order; a crossing inside the sweep is a resonance (marked and
    numbered as in the rpm plots). A mode's frequency does not depend on the engine speed, so
    every mode is a horizontal line; the excited body's modes are drawn solid, the other
    bodies' dotted. With dynamic rates `modes` are the self-consistent ones and `nominal_hz`
    (per mode) the frequencies at scale 1, drawn dashed so the shift is visible."""
    from mountopt.model.excitation import orders

    plt = report.pyplot()
    ex = problem.spec.excitation
    lo, hi = ex.sweep_rpm
    rpm = np.array([lo, hi], dtype=float)
    fig, ax = plt.subplots(figsize=(9, 5.8))
    # up to a little above the modes and the band: the order lines leave through the top; the
    # speeds shown end a little after the lowest order has left (no crossing above)
    top = 1.3 * max(float(np.max(modes.frequencies_hz)), band[1] if band is not None else 0.0)
    hi = min(hi, max(1.15 * units.hz_to_rpm(top, min(orders(problem))), ex.idle_rpm * 1.2))
    rpm = np.array([lo, hi], dtype=float)
    if band is not None:
        ax.axhspan(*band, color="tab:red", alpha=0.08,
                   label=f"isolation band {band[0]:.2f}–{band[1]:.2f} Hz at idle")
    ax.axvline(ex.idle_rpm, color="tab:red", lw=1.0, ls="--", label=f"idle {ex.idle_rpm:g} rpm")
    own = []
    for f, body, name in zip(modes.frequencies_hz, modes.dominant_bodies, modes.names,
                             strict=True):
        mine = body == ex.body
        ax.plot(rpm, [f, f], color="tab:blue" if mine else "0.6", lw=1.2 if mine else 0.8,
                ls="-" if mine else ":", zorder=2)
        if mine:
            own.append((float(f), name.split(" ", 1)[1]))
    if nominal_hz is not None:
        for f, body in zip(nominal_hz, modes.dominant_bodies, strict=True):
            if body == ex.body:
                ax.plot(rpm, [f, f], color="tab:cyan", lw=0.9, ls="--", zorder=1)
        ax.plot([], [], color="tab:cyan", ls="--",
                label=f"{ex.body} modes, nominal rates (scale 1)")
    for (f, name), y in zip(own, report.spread_labels([f for f, _ in own], 0.035 * top),
                            strict=True):  # names at the right, spread so none overlap
        ax.annotate(f"{name} {f:.1f} Hz", (hi, f), xytext=(hi + 0.03 * (hi - lo), y),
                    fontsize=6.5, va="center", ha="left", color="tab:blue",
                    annotation_clip=False,
                    arrowprops={"arrowstyle": "-", "color": "tab:blue", "lw": 0.4})
    for order in orders(problem):
        ax.plot(rpm, units.rpm_to_hz(rpm, order), color="black", lw=1.1, zorder=3)
        r_end = min(hi, units.hz_to_rpm(top, order))
        ax.text(r_end, 0.985 * min(units.rpm_to_hz(r_end, order), top), f"order {order:g} ",
                fontsize=7, ha="right", va="top")
    for i, r in enumerate(resonances, 1):
        ax.plot([r["rpm"]], [r["frequency_hz"]], "o", ms=5, mfc="white", color="tab:red",
                zorder=4)
        ax.annotate(str(i), (r["rpm"], r["frequency_hz"]), xytext=(3, 3),
                    textcoords="offset points", fontsize=6.5, color="tab:red")
    ax.plot([], [], color="tab:blue", label=f"{ex.body} modes" + (
        " (self-consistent, dynamic rates)" if nominal_hz is not None else ""))
    ax.plot([], [], color="0.6", ls=":", label="other bodies' modes")
    ax.plot([], [], "o", mfc="white", color="tab:red",
            label="resonance: an order meets a mode (numbered as in the rpm plots)")
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, top)
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    shown = "" if hi >= ex.sweep_rpm[1] else \
        f"\nshown to {hi:.0f} rpm: no order meets a mode above it (sweep to " \
        f"{ex.sweep_rpm[1]:g} rpm)"
    ax.set_title(f"{problem.name}: Campbell diagram, natural frequencies and engine "
                 f"orders{shown}", fontsize=9)
    ax.grid(alpha=0.3)
    # below the axes: inside, it hid the modes under it (a 13-DOF case's 8–12 Hz modes)
    # two columns with the dynamic entries (longer labels): three ran off the left edge
    two = nominal_hz is not None
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2 if two else 3,
              frameon=False)
    fig.subplots_adjust(left=0.08, right=0.82, bottom=0.24 if two else 0.2,
                        top=0.9)  # mode names at right
    report.save_figure(fig, path, 110)


def _same_law_groups(elements, f: np.ndarray) -> list[tuple[list[str], str, np.ndarray]]:
    """(names, axes, K*(f)/k) per distinct curve: elements whose laws give the same factor on
    the same axes share one line (five rubber mounts on one table are one curve, not five
    drawn over one another)."""
    groups: list[tuple[list[str], str, np.ndarray]] = []
    for e in elements:
        k = e.dynamic.law.factor(f)
        axes = "".join(a for a, on in zip("uvw", e.dynamic.axes, strict=True) if on)
        same = next((g for g in groups if g[1] == axes and np.allclose(g[2], k, rtol=1e-12,
                                                                       atol=0.0)), None)
        if same is None:
            groups.append(([e.name], axes, k))
        else:
            same[0].append(e.name)
    return groups


def _law_label(names: list[str], axes: str) -> str:
    """'engine_mount_RH (w)', or for a shared law 'the same law on 5 mounts (uvw):' and the
    names wrapped under it."""
    if len(names) == 1:
        return f"{names[0]} ({axes})"
    return f"the same law on {len(names)} mounts ({axes}):\n" + textwrap.fill(
        ", ".join(names), 44)


def plot_dynamic_rates(path: Path, problem, modes, band) -> None:
    """K′(f)/k and η(f) of every element with dynamic rates (its law's axes), with the
    excited body's self-consistent modes (vertical lines), the orders' frequencies at idle
    and the isolation band marked."""
    from mountopt.model.dynamic_rates import dynamic_elements
    from mountopt.model.excitation import orders

    plt = report.pyplot()
    ex = problem.spec.excitation
    own = [f for f, b in zip(modes.frequencies_hz, modes.dominant_bodies, strict=True)
           if b == ex.body and f > 0]
    idle = [units.rpm_to_hz(ex.idle_rpm, o) for o in orders(problem)]
    hi = 1.6 * max([*own, *idle, band[1] if band is not None else 0.0, 1.0])
    f = np.linspace(0.0, hi, 800)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True)
    for names, axes, k in _same_law_groups(dynamic_elements(problem.system), f):
        line, = top.plot(f, k.real, lw=1.3, label=_law_label(names, axes))
        bottom.plot(f, k.imag / k.real, lw=1.3, color=line.get_color())
    for ax in (top, bottom):
        if band is not None:
            ax.axvspan(*band, color="tab:red", alpha=0.08)
        for fi in idle:
            ax.axvline(fi, color="tab:red", lw=1.0, ls="--")
        for fm in own:
            ax.axvline(fm, color="tab:blue", lw=0.7, ls=":")
        ax.grid(alpha=0.3)
    top.plot([], [], color="tab:red", ls="--", label="orders at idle")
    top.plot([], [], color="tab:blue", ls=":", label=f"{ex.body} modes (self-consistent)")
    if band is not None:
        top.fill_between([], [], color="tab:red", alpha=0.08,
                         label=f"isolation band {band[0]:.2f}–{band[1]:.2f} Hz")
    top.set_ylabel("K′(f) / k  (storage rate ÷ declared rate)")
    bottom.set_ylabel("loss factor η(f) = K″/K′")
    bottom.set_xlabel("frequency (Hz)")
    top.set_xlim(0, hi)
    top.set_title(f"{problem.name}: frequency-dependent mount rates", fontsize=9)
    top.legend(fontsize=7, loc="best", framealpha=0.9)
    fig.tight_layout()
    report.save_figure(fig, path, 110)
