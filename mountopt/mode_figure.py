"""Mode-shape figure of one mode of a body: outline and mounts, undeformed and deformed, in three
views (side x–z, front y–z, top x–y), with the torque-roll and elastic axes drawn through it.

The outline is the box around the body's element points and its CG (no geometry of the
powertrain is declared): it shows the body's rigid motion, not its shape. The deformation is
scaled for display so the largest corner or mount displacement is DISPLAY_FRACTION of the box.
"""

from __future__ import annotations

from itertools import product
from pathlib import Path

import numpy as np

from mountopt.model import units
from mountopt.model.system import AXES, System, point_transfer

DISPLAY_FRACTION = 0.15
VIEWS = (("side view (x–z)", 0, 2), ("front view (y–z)", 1, 2), ("top view (x–y)", 0, 1))
EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def body_motion(system: System, body: str, shape: np.ndarray) -> np.ndarray:
    """The body's six CG coordinates (x y z rx ry rz, SI) in a mode shape over all DOFs."""
    return system.placement[body] @ shape


def outline(system: System, body: str, pad: float = 0.1) -> np.ndarray:
    """8 × 3 corners (m) of the box around the body's element points and CG, padded."""
    b = system.body(body)
    pts = np.array([e.point for e in system.elements if body in (e.body_a, e.body_b)]
                   + [b.cg])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = np.maximum(hi - lo, 0.1 * max(float((hi - lo).max()), 0.1))
    lo, hi = lo - pad * size, hi + pad * size
    return np.array([[(lo, hi)[k][i] for i, k in enumerate(bits)]
                     for bits in product((0, 1), repeat=3)])


def moved(points: np.ndarray, cg, q6: np.ndarray) -> np.ndarray:
    """Displacement (same unit as q6's translations) of each point for the CG motion q6."""
    return np.array([point_transfer(p - np.asarray(cg)) @ q6 for p in points])


def plot_mode_shape(path: Path, system: System, mode: dict, body: str, axes: dict | None,
                    problem_name: str) -> None:
    """One PNG: three views of mode `mode` (a modes_dict entry with its `shape`)."""
    from mountopt.report import pyplot

    plt = pyplot()
    b = system.body(body)
    shape = np.array([mode["shape"][lab] for lab in system.dof_labels])
    q6 = body_motion(system, body, shape)
    corners = outline(system, body)
    mounts = [e for e in system.elements if body in (e.body_a, e.body_b)]
    mpts = np.array([e.point for e in mounts])
    d_corners, d_mounts = moved(corners, b.cg, q6), moved(mpts, b.cg, q6)
    box = float((corners.max(axis=0) - corners.min(axis=0)).max())
    largest = max(np.abs(d_corners).max(), np.abs(d_mounts).max(), 1e-300)
    scale = DISPLAY_FRACTION * box / largest
    mm = units.to_mm
    fig, axs = plt.subplots(1, 3, figsize=(15, 5.4))
    cg = np.asarray(b.cg)
    deformed = corners + scale * d_corners
    for ax, (title, i, j) in zip(axs, VIEWS, strict=True):
        ax.plot(*_edges(mm(corners), i, j), color="0.6", lw=0.9, ls="--",
                label="undeformed outline")
        ax.plot(*_edges(mm(deformed), i, j), color="tab:blue", lw=1.4,
                label="deformed (scaled for display)")
        ax.plot(mm(mpts[:, i]), mm(mpts[:, j]), "^", color="0.4", ms=7, mfc="white",
                label="mount, undeformed")
        dm = mpts + scale * d_mounts
        ax.plot(mm(dm[:, i]), mm(dm[:, j]), "^", color="tab:red", ms=7, label="mount, moved")
        for k, p in enumerate(mpts, 1):
            ax.annotate(str(k), (mm(p[i]), mm(p[j])), xytext=(4, -8),
                        textcoords="offset points", fontsize=7, color="0.25")
        ax.plot([mm(cg[i])], [mm(cg[j])], "+", color="black", ms=10, label="CG")
        _draw_axes(ax, axes, cg, box, i, j)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(f"{'xyz'[i]} (mm)")
        ax.set_ylabel(f"{'xyz'[j]} (mm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.25)
    handles, labels = axs[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 7), fontsize=7,
               frameon=False, bbox_to_anchor=(0.5, 0.035))
    fig.text(0.5, 0.012, "mounts: " + ", ".join(f"{k} {e.name}" for k, e in
                                                enumerate(mounts, 1)),
             ha="center", fontsize=7, color="0.25")
    # the CG motion scaled so the largest outline or mount displacement is 1 mm
    unit = units.mm(1.0) / largest
    t, r = units.to_mm(q6[:3] * unit), units.to_mrad(q6[3:] * unit)
    motion = (", ".join(f"{a} {v:+.2f}" for a, v in zip(AXES[:3], t, strict=True)) + " mm; "
              + ", ".join(f"{a} {v:+.2f}" for a, v in zip(AXES[3:], r, strict=True)) + " mrad")
    fig.suptitle(f"{problem_name}: mode {mode['number']}, {mode['frequency_hz']:.2f} Hz, "
                 f"{mode['name']}; KEF {mode['decoupling_percent']:.1f} % in "
                 f"{mode['dominant_dof']}\n{body} CG motion when the largest point moves "
                 f"1 mm: {motion}", fontsize=9)
    # fixed margins: tight_layout would draw every figure twice
    fig.subplots_adjust(left=0.05, right=0.99, top=0.83, bottom=0.2, wspace=0.22)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _edges(corners: np.ndarray, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """The box's 12 edges projected on axes i, j as one polyline (NaN between edges)."""
    x, y = [], []
    for a, c in EDGES:
        x += [corners[a, i], corners[c, i], np.nan]
        y += [corners[a, j], corners[c, j], np.nan]
    return np.array(x), np.array(y)


def _draw_axes(ax, axes: dict | None, cg, box: float, i: int, j: int) -> None:
    """The torque-roll axis (through the CG) and the elastic axes (through their points),
    projected on the view, each a line of the box's size."""
    if not axes:
        return
    half = 0.6 * box
    lines = []
    if axes.get("torque_roll_axis"):
        lines.append((np.asarray(axes["torque_roll_axis"]["direction"]), cg, "tab:green", "-",
                      "torque-roll axis"))
    for k, a in enumerate(axes.get("elastic_axes", [])):
        lines.append((np.asarray(a["direction"]), units.mm(np.asarray(a["point_mm"])),
                      "tab:orange", ":", "elastic axes" if k == 0 else None))
    for d, p, color, ls, label in lines:
        ends = np.array([p - half * d, p + half * d])
        ax.plot(units.to_mm(ends[:, i]), units.to_mm(ends[:, j]), color=color, ls=ls, lw=1.3,
                label=label)
