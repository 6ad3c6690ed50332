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
    figure = ModeShapeFigure(system, body, axes, problem_name)
    try:
        figure.save(path, mode)
    finally:
        figure.close()


class ModeShapeFigure:
    """The three views of a body, drawn once; `save(path, mode)` writes one mode's PNG.

    Everything but the moved outline, the moved mounts and the title is the same for every
    mode of the body: it is rendered once (the undeformed outline, the mounts, the CG, the
    axes, the ticks, the legend) and each mode draws only its own artists over a copy of that
    background (Agg blitting). Drawing the whole figure per mode was most of `modes`'s time.
    The view limits are fixed for all modes: the undeformed box and axes plus the largest
    display displacement (DISPLAY_FRACTION of the box) on every side, so no mode leaves them.
    The PNG files are encoded on a thread (zlib releases the GIL) while the next mode is
    drawn; `close()` waits for them and raises what writing one raised.
    """

    DPI = 110
    PNG_LEVEL = 3  # zlib level: as fast as 1 here, files within 10 % of level 6

    def __init__(self, system: System, body: str, axes: dict | None, problem_name: str):
        from mountopt.report import pyplot

        self.plt = pyplot()
        self.system, self.body, self.problem_name = system, body, problem_name
        b = system.body(body)
        self.cg = np.asarray(b.cg)
        self.corners = outline(system, body)
        self.mounts = [e for e in system.elements if body in (e.body_a, e.body_b)]
        self.mpts = np.array([e.point for e in self.mounts])
        self.box = float((self.corners.max(axis=0) - self.corners.min(axis=0)).max())
        # 12 in wide: shown ~1000 px wide (README, report), the 7.5 pt labels stay ≥ 7 px
        self.fig, self.axs = self.plt.subplots(1, 3, figsize=(12, 4.8), dpi=self.DPI)
        self.deformed, self.moved_mounts = [], []
        for ax, view in zip(self.axs, VIEWS, strict=True):
            self._view(ax, view, axes)
        handles, labels = self.axs[0].get_legend_handles_labels()
        self.fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 7),
                        fontsize=7.5, frameon=False, bbox_to_anchor=(0.5, 0.04),
                        handlelength=1.6, columnspacing=1.2)
        self.fig.text(0.5, 0.012, "mounts: " + ", ".join(
            f"{k} {e.name}" for k, e in enumerate(self.mounts, 1)),
            ha="center", fontsize=7.5, color="0.25")
        self.title = self.fig.suptitle("", fontsize=9.5)
        # fixed margins: tight_layout would draw every figure twice
        self.fig.subplots_adjust(left=0.06, right=0.99, top=0.82, bottom=0.22, wspace=0.25)
        # the legend copied the moving artists' looks above; from here they are drawn only
        # by save(), over the background
        for artist in (*self.deformed, *self.moved_mounts, self.title):
            artist.set_animated(True)
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)
        self._writes, self._writer = [], None

    def _view(self, ax, view, axes) -> None:
        title, i, j = view
        mm = units.to_mm
        ax.plot(*_edges(mm(self.corners), i, j), color="0.6", lw=0.9, ls="--",
                label="undeformed outline")
        self.deformed.append(ax.plot(*_edges(mm(self.corners), i, j), color="tab:blue",
                                     lw=1.4, label="deformed (scaled for display)")[0])
        ax.plot(mm(self.mpts[:, i]), mm(self.mpts[:, j]), "^", color="0.4", ms=7,
                mfc="white", label="mount, undeformed")
        self.moved_mounts.append(ax.plot(mm(self.mpts[:, i]), mm(self.mpts[:, j]), "^",
                                         color="tab:red", ms=7, label="mount, moved")[0])
        for k, p in enumerate(self.mpts, 1):
            ax.annotate(str(k), (mm(p[i]), mm(p[j])), xytext=(4, -8),
                        textcoords="offset points", fontsize=7.5, color="0.25")
        ax.plot([mm(self.cg[i])], [mm(self.cg[j])], "+", color="black", ms=10, label="CG")
        _draw_axes(ax, axes, self.cg, self.box, i, j)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(f"{'xyz'[i]} (mm)")
        ax.set_ylabel(f"{'xyz'[j]} (mm)")
        # the data limits: every static artist, grown by the largest display displacement
        # (the moving artists' own data is never read again: set_data does not touch them)
        grow = mm(DISPLAY_FRACTION * self.box)
        lim = ax.dataLim
        ax.update_datalim([[lim.x0 - grow, lim.y0 - grow], [lim.x1 + grow, lim.y1 + grow]])
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.25)

    def save(self, path: Path, mode: dict) -> None:
        from concurrent.futures import ThreadPoolExecutor

        shape = np.array([mode["shape"][lab] for lab in self.system.dof_labels])
        q6 = body_motion(self.system, self.body, shape)
        d_corners, d_mounts = moved(self.corners, self.cg, q6), moved(self.mpts, self.cg, q6)
        largest = max(np.abs(d_corners).max(), np.abs(d_mounts).max(), 1e-300)
        scale = DISPLAY_FRACTION * self.box / largest
        mm = units.to_mm
        deformed, dm = self.corners + scale * d_corners, self.mpts + scale * d_mounts
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        for ax, (_, i, j), line, marks in zip(self.axs, VIEWS, self.deformed,
                                              self.moved_mounts, strict=True):
            line.set_data(*_edges(mm(deformed), i, j))
            marks.set_data(mm(dm[:, i]), mm(dm[:, j]))
            ax.draw_artist(line)
            ax.draw_artist(marks)
        self.title.set_text(self._title(mode, q6, largest))
        self.fig.draw_artist(self.title)
        path.parent.mkdir(parents=True, exist_ok=True)
        pixels = np.array(canvas.buffer_rgba())  # a copy: the next mode draws over the buffer
        if self._writer is None:
            self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="png")
        self._writes.append(self._writer.submit(_write_png, path, pixels, self.DPI,
                                                self.PNG_LEVEL))

    def _title(self, mode: dict, q6: np.ndarray, largest: float) -> str:
        # the CG motion scaled so the largest outline or mount displacement is 1 mm
        unit = units.mm(1.0) / largest
        t, r = units.to_mm(q6[:3] * unit), units.to_mrad(q6[3:] * unit)
        motion = (", ".join(f"{a} {v:+.2f}" for a, v in zip(AXES[:3], t, strict=True))
                  + " mm; "
                  + ", ".join(f"{a} {v:+.2f}" for a, v in zip(AXES[3:], r, strict=True))
                  + " mrad")
        return (f"{self.problem_name}: mode {mode['number']}, {mode['frequency_hz']:.2f} Hz, "
                f"{mode['name']}; KEF {mode['decoupling_percent']:.1f} % in "
                f"{mode['dominant_dof']}\n{self.body} CG motion when the largest point moves "
                f"1 mm: {motion}")

    def close(self) -> None:
        self.plt.close(self.fig)
        if self._writer is not None:
            self._writer.shutdown(wait=True)
        for done in self._writes:
            done.result()  # an error writing a file is raised here


def _write_png(path: Path, pixels: np.ndarray, dpi: int, level: int) -> None:
    from PIL import Image

    Image.fromarray(pixels).save(path, format="png", dpi=(dpi, dpi), compress_level=level)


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
