"""Measured modes from a universal file (UFF/UNV, read with pyuff): dataset 55 (data at
nodes: real normal modes, analysis type 2, or complex eigenvalues, type 3), with node
coordinates (dataset 15 or 2411) and units (dataset 164).

Frequencies in dataset 55 are in Hz by the format (type 3: |λ| / 2π of the complex
eigenvalue). Shapes: the nodes' measured translations (global axes, the file's length unit)
are fitted, by least squares, to the rigid-body motion of the model's body, d = T(r − c)·q
(model.system.point_transfer), giving the body's CG DOFs as the measured shape; this needs
one body in the model, at least three non-collinear nodes, and dataset 164 so that the
coordinates' unit is known (its length factor: file units per metre). Without node
coordinates only the frequencies are read.

FRFs (dataset 58) are not read: a dataset 58 is a response per unit force (or a spectrum)
without a standard deviation, while a calibration FRF point is the response under the
problem's own excitation with its std (model.frf_points). A file with only datasets 58 is
refused naming them; next to dataset 55 they are skipped with a warning (FRF_NOTE).
"""

from __future__ import annotations

import numpy as np
from mountopt.model.problem import ProblemError
from mountopt.model.system import AXES, System, point_transfer

NORMAL_MODE, COMPLEX_MODE = 2, 3
FRF_DATASET = 58
FRF_NOTE = ("FRFs from a universal file are not read (a dataset 58 is a response per unit "
            "force or a spectrum, without a standard deviation): write the measured points as "
            "`frf: [{rpm, output: dsr, value, std}]` entries of a YAML measurement file")


def read_universal_file(path, file: str, system: System) -> tuple[dict, list[str]]:
    """The file's modes in the YAML form {modes: [{frequency_hz, shape?}]}, and warnings
    (the datasets skipped)."""
    sets = _datasets(path, file)
    modal = [s for s in sets if s.get("type") == 55]
    frfs = [k for k, s in enumerate(sets) if s.get("type") == FRF_DATASET]
    if not modal:
        found = sorted({s.get("type") for s in sets})
        if frfs:
            raise ProblemError(file, f"dataset {FRF_DATASET} (record {frfs[0] + 1})", found,
                               "expected dataset 55 (modal results at nodes); " + FRF_NOTE)
        raise ProblemError(file, "(datasets)", found,
                           "expected dataset 55 (modal results at nodes)")
    notes = [f"{file}: {len(frfs)} dataset(s) {FRF_DATASET} skipped (records "
             f"{', '.join(str(k + 1) for k in frfs)}): {FRF_NOTE}"] if frfs else []
    nodes = _nodes(sets)
    factor = _length_factor(file, sets) if nodes else None
    body = system.bodies[0] if len(system.bodies) == 1 else None
    modes = []
    for k, s in enumerate(modal):
        entry = {"frequency_hz": _frequency(file, k, s)}
        if nodes and body is not None:
            entry["shape"] = _rigid_fit(file, k, s, nodes, factor, body)
        modes.append(entry)
    return {"modes": modes}, notes


def _datasets(path, file) -> list[dict]:
    try:
        import pyuff
    except ImportError:
        raise ProblemError(file, "(file)", file, "reading a universal file needs pyuff "
                           "(pip install 'mountopt[uff]'); or write the modes as YAML or "
                           "CSV") from None
    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # noqa: BLE001 - pyuff raises anything on a malformed file
        raise ProblemError(file, "(file)", file, f"is not a readable universal file "
                           f"({type(exc).__name__}: {exc})") from None
    return [sets] if isinstance(sets, dict) else list(sets)


def _nodes(sets) -> dict[int, np.ndarray]:
    """node number → coordinates (file units), from datasets 15 or 2411."""
    out = {}
    for s in sets:
        if s.get("type") in (15, 2411):
            for n, x, y, z in zip(s["node_nums"], s["x"], s["y"], s["z"], strict=True):
                out[int(n)] = np.array([x, y, z], dtype=float)
    return out


def _length_factor(file, sets) -> float:
    units = [s for s in sets if s.get("type") == 164]
    if not units:
        raise ProblemError(file, "(datasets)", "no dataset 164",
                           "expected a units dataset 164 beside the node coordinates: "
                           "without it their unit (mm, m, in) cannot be checked")
    factor = float(units[0]["length"])
    if not np.isfinite(factor) or factor <= 0:
        raise ProblemError(file, "dataset 164.length", factor,
                           "expected a positive length factor (file units per metre: 1000 "
                           "for mm)")
    return factor


def _frequency(file, k, s) -> float:
    kind = int(s.get("analysis_type", 0))
    if kind == NORMAL_MODE:
        f = float(s["freq"])
    elif kind == COMPLEX_MODE:
        f = float(abs(complex(s["eig"])) / (2 * np.pi))
    else:
        raise ProblemError(file, f"dataset 55 #{k}.analysis_type", kind,
                           "expected 2 (normal mode) or 3 (complex eigenvalue)")
    return f  # judged by the schema (finite, positive), naming modes[k].frequency_hz


def _rigid_fit(file, k, s, nodes, factor, body) -> dict[str, float]:
    """The body's CG DOFs that best explain the nodes' translations (least squares)."""
    rows, values = [], []
    motion = np.array([s["r1"], s["r2"], s["r3"]])  # 3 × nodes
    if np.iscomplexobj(motion):  # a complex mode: turned so its largest entry is real
        big = motion.flat[np.argmax(np.abs(motion))]
        motion = (motion * np.conj(big) / abs(big)).real
    keep = [AXES.index(a) for a in body.dofs]
    for j, n in enumerate(s["node_nums"]):
        if int(n) not in nodes:
            raise ProblemError(file, f"dataset 55 #{k}.node_nums", int(n),
                               "expected a node with coordinates (dataset 15 or 2411)")
        offset = nodes[int(n)] / factor - np.asarray(body.cg)
        rows.append(point_transfer(offset)[:, keep])
        values.append(motion[:, j] / factor)
    a, b = np.vstack(rows), np.concatenate(values)
    if np.linalg.matrix_rank(a) < len(keep):
        raise ProblemError(file, f"dataset 55 #{k}.node_nums", len(s["node_nums"]),
                           f"expected nodes that fix the {len(keep)} DOFs of body "
                           f"{body.name!r} (at least three, not on one line)")
    q = np.linalg.lstsq(a, b, rcond=None)[0]
    return {f"{body.name}.{a}": float(v) for a, v in zip(body.dofs, q, strict=True)}
