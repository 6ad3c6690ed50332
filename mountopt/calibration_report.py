"""The calibration report: tables of parameters, pairs and residuals (text), measured vs model
frequencies (before and after, a PNG) and the MAC matrix when shapes are measured (a PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt import report


def _num(v, fmt=".4g") -> str:
    return "-" if v is None else format(v, fmt)


def parameter_table(payload: dict) -> str:
    rows = [[p["name"], p["unit"], _num(p["start"]), _num(p["value"], ".6g"), _num(p["std"]),
             _num(p["std_percent"], ".3g"), "yes" if p["at_bound"] else ""]
            for p in payload["parameters"]]
    return report.format_table(["parameter", "unit", "start", "value", "std", "std %",
                                "at bound"], rows, "llrrrrl")


def residual_table(payload: dict) -> str:
    rows = []
    for pair, res in zip(payload["pairs"], payload["residuals"], strict=True):
        rows.append([pair["measured"] + 1, f"{pair['measured_hz']:.4f}", pair["model_mode"],
                     f"{pair['model_hz']:.4f}", f"{res['error_hz']:+.4f}",
                     f"{res['error_percent']:+.3f}", _num(res["std_hz"]),
                     pair["by"] + ("" if pair["mac"] is None else f" (MAC {pair['mac']:.3f})")])
    return report.format_table(["measured", "f meas Hz", "model mode", "f model Hz",
                                "error Hz", "error %", "std Hz", "paired by"], rows, "rrrrrrrl")


def frf_table(payload: dict) -> str:
    rows, paths = [], {}
    for r in payload["frf_residuals"]:
        if r["rpm"] is None:  # a transfer FRF: its frequency and path (listed below)
            path = f"{_where(r['reference'])} → {_where(r['response'])}"
            speed = f"{r['frequency_hz']:.5g} Hz, path {paths.setdefault(path, len(paths) + 1)}"
        else:
            speed = f"{r['rpm']:.6g} rpm" + ("" if r["order"] is None else
                                             f", order {r['order']:g} ({r['frequency_hz']:.4g}"
                                             " Hz)")
        rows.append([r["measured"] + 1, r["output"], speed, r["unit"], f"{r['value']:.5g}",
                     f"{r['start']:.5g}", f"{r['model']:.5g}", f"{r['error']:+.4g}",
                     f"{r['error_percent']:+.3f}", f"{r['std']:.4g}"])
    table = report.format_table(["frf", "output", "at", "unit", "measured", "start", "model",
                                 "error", "error %", "std"], rows, "rllrrrrrrr")
    listed = [f"path {k}: {p} (force → response)" for p, k in paths.items()]
    return "\n".join([table, *listed])


def _where(loc: dict) -> str:
    at = "its CG" if loc["point_mm"] is None else "(" + ", ".join(
        f"{x:g}" for x in loc["point_mm"]) + ") mm"
    return f"{loc['body']}.{loc['direction']} at {at}"


def correlation_table(payload: dict) -> str:
    names = payload["correlation"]["names"]
    rows = [[n, *(_num(v, "+.3f") for v in row)]
            for n, row in zip(names, payload["correlation"]["matrix"], strict=True)]
    return report.format_table(["", *names], rows, "l" + "r" * len(names), width=None)


def text_report(payload: dict) -> str:
    fit = payload["fit"]
    lines = [f"{payload['problem']}: calibrated to {payload['measured_file']} — "
             f"{payload['status']} ({payload['stop']})",
             f"{fit['method']}, {fit['modes']} measured modes"
             + (f" and {fit['frf_points']} FRF point" + "s" * (fit["frf_points"] > 1)
                if fit["frf_points"] else "")
             + f", {fit['parameters']} "
             f"parameters, {fit['starts']['run']} start(s) ({fit['starts']['reached_best']} "
             f"reached the best), cost {fit['cost']:.4g}, std scale {fit['scale']:.4g} "
             f"({fit['scale_source']})", "", parameter_table(payload), "",
             residual_table(payload), "", "correlation:", correlation_table(payload)]
    if payload["frf_residuals"]:
        lines[7:7] = ["FRF points (central-difference derivatives):", frf_table(payload), ""]
    for u in payload["unidentifiable"]:
        comps = ", ".join(f"{k} {v:+.3f}" for k, v in u["direction"].items())
        lines += ["", f"unidentifiable ({u['kind']}): {comps}", f"  {u['note']}"]
    v = payload["verification"]
    lines += ["", f"verification: calibrated.yaml re-solved by the numpy model, largest relative "
              f"difference {v['max_relative_difference']:.2g} "
              f"({'verified' if v['verified'] else 'NOT verified'}, tolerance {v['tolerance']:g})"]
    if "frf_max_relative_difference" in v:
        lines.append(f"  FRF points re-computed: largest relative difference "
                     f"{v['frf_max_relative_difference']:.2g} (tolerance {v['frf_tolerance']:g})")
    return "\n".join(lines)


def plot_frequencies(path: Path, payload: dict, start_hz: list[float], title: str) -> None:
    """Measured vs model frequency per measured mode, at the start and after the fit."""
    plt = report.pyplot()
    meas = np.array([p["measured_hz"] for p in payload["pairs"]])
    after = np.array([p["model_hz"] for p in payload["pairs"]])
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    lo, hi = 0.9 * min(meas.min(), min(start_hz)), 1.1 * max(meas.max(), max(start_hz))
    ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, label="model = measured")
    ax.plot(meas, start_hz, "o", mfc="none", color="C1", label="start (file's values)")
    ax.plot(meas, after, "x", color="C0", ms=8, label="calibrated")
    ax.set(xlabel="measured frequency (Hz)", ylabel="model frequency (Hz)", xlim=(lo, hi),
           ylim=(lo, hi), title="measured vs model")
    ax.legend(fontsize=8)
    idx = np.arange(1, len(meas) + 1)
    err_start = 100 * (np.asarray(start_hz) / meas - 1)
    err_after = 100 * (after / meas - 1)
    ax2.bar(idx - 0.2, err_start, 0.4, color="C1", label="start")
    ax2.bar(idx + 0.2, err_after, 0.4, color="C0", label="calibrated")
    ax2.plot(idx + 0.2, err_after, "x", color="C0", ms=7)  # visible where the bar is ~0
    stds = [r["std_hz"] for r in payload["residuals"]]
    if all(s is not None for s in stds):
        band = 100 * np.array(stds) / meas
        ax2.errorbar(idx + 0.2, np.zeros_like(band), yerr=band, fmt="none", ecolor="k",
                     capsize=3, lw=0.8, label="± measured std")
    ax2.axhline(0, color="0.4", lw=0.8)
    ax2.set(xlabel="measured mode", ylabel="model − measured (%)", title="residuals")
    ax2.set_xticks(idx)
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def transfer_paths(payload: dict) -> dict[str, list[dict]]:
    """The transfer FRF rows of frf_residuals grouped by path (force → response), in order."""
    out: dict[str, list[dict]] = {}
    for r in payload["frf_residuals"]:
        if r["rpm"] is None:
            out.setdefault(f"{_where(r['reference'])} → {_where(r['response'])}", []).append(r)
    return out


def plot_frf(path: Path, payload: dict, title: str) -> None:
    """Each transfer path's measured lines (± std) and the model's values at them, at the
    start and calibrated (log magnitude)."""
    plt = report.pyplot()
    paths = transfer_paths(payload)
    cols = min(3, len(paths))
    rows = -(-len(paths) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows + 0.6), squeeze=False)
    for k, (ax, (name, pts)) in enumerate(zip(axes.flat, paths.items(), strict=False)):
        pts = sorted(pts, key=lambda r: r["frequency_hz"])
        f = [r["frequency_hz"] for r in pts]
        ax.errorbar(f, [r["value"] for r in pts], yerr=[r["std"] for r in pts], fmt="o",
                    color="k", ms=4, capsize=2, lw=0.8, label="measured ± std")
        ax.plot(f, [r["start"] for r in pts], ":", marker="s", mfc="none", color="C1", ms=4,
                label="start (file's values)")
        ax.plot(f, [r["model"] for r in pts], "-", marker="x", color="C0", ms=6,
                label="calibrated")
        ax.set_yscale("log")
        ax.set(xlabel="frequency (Hz)", ylabel=f"{pts[0]['output']} {pts[0]['unit']}")
        ax.set_title(f"path {k + 1}: force {name.replace(' → ', chr(10) + 'response ')}",
                     fontsize=8)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
        if k == 0:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(paths):]:
        ax.set_visible(False)
    fig.suptitle(f"{title}: transfer FRFs (force → response)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_mac(path: Path, payload: dict, title: str) -> None:
    """The MAC of every measured shape with every model mode, the pairing marked."""
    plt = report.pyplot()
    mac = np.array([[np.nan if v is None else v for v in row] for row in payload["mac_matrix"]])
    fig, ax = plt.subplots(figsize=(max(5, 0.7 * mac.shape[1] + 2.5),
                                    max(3.5, 0.5 * mac.shape[0] + 1.8)))
    im = ax.imshow(mac, cmap="viridis", vmin=0, vmax=1, aspect="auto")
    for i, row in enumerate(mac):
        for j, v in enumerate(row):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7,
                        color="w" if v < 0.6 else "k")
    for p in payload["pairs"]:
        if p["by"] == "mac":
            ax.add_patch(plt.Rectangle((p["model_mode"] - 1.5, p["measured"] - 0.5), 1, 1,
                                       fill=False, ec="r", lw=2))
    ax.set_xticks(range(mac.shape[1]), [str(j + 1) for j in range(mac.shape[1])])
    ax.set_yticks(range(mac.shape[0]),
                  [f"{p['measured'] + 1} ({p['measured_hz']:.2f} Hz)" for p in payload["pairs"]])
    ax.set(xlabel="model mode (calibrated)", ylabel="measured mode",
           title=f"{title}\nMAC (red: the pairing)")
    fig.colorbar(im, ax=ax, label="MAC")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
