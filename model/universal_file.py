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

FRFs (dataset 58) are read through a measurement YAML's `uff:` section
(read_universal_frfs), which says what the file cannot: which body each node is on
(`nodes: {101: engine}`: at the node's coordinates in dataset 15 or 2411, global axes, their
unit from dataset 164, as for dataset 55 shapes; without coordinates at the body's CG, with a
warning; `{101: {body, point_mm}}`: at that point) and the lines' std
(`std_rel`: a dataset 58 has none). Each dataset must be an FRF (function type 4; others,
e.g. coherence, are skipped with a warning) with a complex ordinate over frequency in Hz
(abscissa data type 18, unit label Hz or none), a response per excitation force (ordinate data
type 8, 11, 12: receptance, mobility, accelerance; denominator type 13, length exponents 1
and 0, force exponents 0 and 1) in translational directions (1-3, any sign: magnitudes are
fitted). The response unit comes from the ordinate's unit label (m, mm, in, each optionally
/s or /s^2, or g; its time power must fit the data type), or without a label from dataset 164,
and must agree with dataset 164 when both are there; the force is N (label N, or none with
dataset 164's force factor 1). Any mismatch is refused naming the dataset and the field.
Lines above 0 Hz (and within `band_hz`) are subsampled: the lines nearest `frequencies_hz`,
or `max_lines` (default 20) evenly spaced ones per dataset. A file of datasets 58 given
directly as --measured is refused (no mapping, no std), pointing to `uff:`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mountopt.model import units
from mountopt.model.problem import ProblemError, source_label
from mountopt.model.system import AXES, System, point_transfer

NORMAL_MODE, COMPLEX_MODE = 2, 3
FRF_DATASET = 58
FRF_NOTE = ("a universal file's FRFs are read through a YAML measurement file's `uff: {file, "
            "nodes: {<node>: <body>}, std_rel}` section (a dataset 58 names nodes, not the "
            "model's bodies, and has no standard deviation)")
FRF_FUNCTION = 4
COMPLEX_ORDINATES = (5, 6)  # ord_data_type: complex single, complex double
ORDINATES = {8: "receptance", 11: "mobility", 12: "accelerance"}  # spec data type → output
TIME_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}  # response unit: length/s^k
EXCITATION_FORCE, FREQUENCY = 13, 18  # spec data types
DIRECTIONS = {1: "x", 2: "y", 3: "z"}
DEFAULT_LINES = 20
LENGTHS = {"m": 1.0, "mm": units.MM, "in": units.INCH}  # unit label → m


def _response_units() -> dict[str, tuple[float, int]]:
    """Ordinate unit label (normalised) → (SI factor, time power)."""
    out = {"g": (units.G, 2)}
    for name, factor in LENGTHS.items():
        out.update({name: (factor, 0), f"{name}/s": (factor, 1), f"{name}/s^2": (factor, 2)})
    return out


RESPONSE_UNITS = _response_units()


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
    return {"modes": _modes(file, sets, system)}, notes


def _modes(file, sets, system: System) -> list[dict]:
    """The datasets 55 as modes {frequency_hz, shape?}."""
    modal = [s for s in sets if s.get("type") == 55]
    nodes = _nodes(sets)
    factor = _length_factor(file, sets) if nodes and modal else None
    body = system.bodies[0] if len(system.bodies) == 1 else None
    modes = []
    for k, s in enumerate(modal):
        entry = {"frequency_hz": _frequency(file, k, s)}
        if nodes and body is not None:
            entry["shape"] = _rigid_fit(file, k, s, nodes, factor, body)
        modes.append(entry)
    return modes


def read_universal_frfs(path: Path, measured: str, spec, system: System
                        ) -> tuple[list[dict], list[dict], list[str]]:
    """A `uff:` section (`spec`, of the measurement file `measured`): the file's modes and
    its FRF lines as `frf:` entries (the YAML form), and warnings."""
    file = source_label(path)
    if not path.is_file():
        raise ProblemError(measured, "uff.file", spec.file, f"expected a universal file "
                           f"({path} does not exist)")
    sets = _datasets(path, file)
    modes = _modes(file, sets, system)
    if modes and spec.mode_std_rel is not None:
        modes = [{**m, "std_hz": spec.mode_std_rel * m["frequency_hz"]} for m in modes]
    records = [(k, s) for k, s in enumerate(sets) if s.get("type") == FRF_DATASET]
    if not records:
        raise ProblemError(file, "(datasets)", sorted({s.get("type") for s in sets}),
                           f"expected datasets {FRF_DATASET} (FRFs) for `uff:` in {measured}")
    frfs = [(k, s) for k, s in records if int(s.get("func_type", 0)) == FRF_FUNCTION]
    if not frfs:
        k, s = records[0]
        raise ProblemError(file, f"dataset 58 (record {k + 1}).func_type", s.get("func_type"),
                           f"expected {FRF_FUNCTION} (frequency response function)")
    notes = []
    skipped = [k for k, s in records if (k, s) not in frfs]
    if skipped:
        notes.append(f"{file}: dataset(s) 58 at records {', '.join(str(k + 1) for k in skipped)}"
                     f" skipped: function type not {FRF_FUNCTION} (FRF)")
    if spec.std_rel is None:
        raise ProblemError(measured, "uff.std_rel", "(missing)", "expected each FRF line's "
                           "std as a fraction of its magnitude (e.g. 0.05): a dataset 58 "
                           "carries no standard deviation")
    if spec.frequencies_hz is not None and spec.max_lines is not None:
        raise ProblemError(measured, "uff", "frequencies_hz and max_lines",
                           "expected at most one of frequencies_hz, max_lines")
    if spec.band_hz is not None and not spec.band_hz[0] < spec.band_hz[1]:
        raise ProblemError(measured, "uff.band_hz", list(spec.band_hz),
                           "expected [lo, hi] with lo < hi (Hz)")
    unit_sets = [s for s in sets if s.get("type") == 164]
    geometry = _Geometry(file, sets)
    frf = []
    for k, s in frfs:
        where = f"dataset 58 (record {k + 1})"
        output, factor = _frf_units(file, where, s, unit_sets)
        response = _node(file, measured, where, "rsp", s, spec.nodes, system, geometry)
        reference = _node(file, measured, where, "ref", s, spec.nodes, system, geometry)
        for f, h in _lines(file, measured, where, s, spec):
            value = float(units.frf_to_file(abs(h) * factor))
            frf.append({"frequency_hz": f, "output": output, "response": response,
                        "reference": reference, "value": value, "std": spec.std_rel * value})
    if geometry.at_cg:
        notes.append(f"{file}: node(s) {', '.join(map(str, sorted(geometry.at_cg)))} have no "
                     "coordinates (dataset 15 or 2411) and no uff.nodes point_mm: placed at "
                     "their body's CG")
    return modes, frf, notes


class _Geometry:
    """The file's node coordinates, read once, in mm; which nodes fell back to the CG."""

    def __init__(self, file, sets):
        self.file, self.sets = file, sets
        self.coordinates = _nodes(sets)
        self._mm_per_unit = None
        self.at_cg: set[int] = set()

    def point_mm(self, node: int) -> list[float] | None:
        if node not in self.coordinates:
            self.at_cg.add(node)
            return None
        if self._mm_per_unit is None:  # dataset 164 says the coordinates' unit
            self._mm_per_unit = units.to_mm(1.0 / _length_factor(self.file, self.sets))
        return [float(x * self._mm_per_unit) for x in self.coordinates[node]]


def _frf_units(file, where, s, unit_sets) -> tuple[str, float]:
    """The dataset's output and the factor of its ordinate to SI (per N)."""
    def refuse(field, expected):
        raise ProblemError(file, f"{where}.{field}", s.get(field), expected)

    if int(s.get("ord_data_type", 0)) not in COMPLEX_ORDINATES:
        refuse("ord_data_type", "expected a complex ordinate (5 or 6)")
    if int(s.get("abscissa_spec_data_type", 0)) != FREQUENCY:
        refuse("abscissa_spec_data_type", f"expected {FREQUENCY} (frequency)")
    if _label(s.get("abscissa_axis_units_lab")) not in ("hz", ""):
        refuse("abscissa_axis_units_lab", "expected Hz (the abscissa of a frequency "
               "dataset 58 is in Hz)")
    kind = int(s.get("ordinate_spec_data_type", 0))
    if kind not in ORDINATES:
        refuse("ordinate_spec_data_type", "expected 8 (displacement: receptance), 11 "
               "(velocity: mobility) or 12 (acceleration: accelerance)")
    output = ORDINATES[kind]
    for field, want in (("ordinate_len_unit_exp", 1), ("ordinate_force_unit_exp", 0),
                        ("orddenom_len_unit_exp", 0), ("orddenom_force_unit_exp", 1)):
        if int(s.get(field, 0)) != want:
            refuse(field, f"expected {want} (a response per unit force: length^1 / force^1)")
    if int(s.get("orddenom_spec_data_type", 0)) != EXCITATION_FORCE:
        refuse("orddenom_spec_data_type", f"expected {EXCITATION_FORCE} (excitation force)")
    length = float(unit_sets[0]["length"]) if unit_sets else None
    label = _label(s.get("ordinate_axis_units_lab"))
    if label:
        if label not in RESPONSE_UNITS:
            refuse("ordinate_axis_units_lab", "expected a response unit: m, mm or in, "
                   "with /s or /s^2 (or g)")
        factor, power = RESPONSE_UNITS[label]
        if power != TIME_POWER[output]:
            refuse("ordinate_axis_units_lab", f"expected a unit of "
                   f"{('displacement', 'velocity', 'acceleration')[TIME_POWER[output]]}: "
                   f"ordinate_spec_data_type {kind} is {output}")
        if length is not None and label != "g" and not np.isclose(factor * length, 1.0):
            refuse("ordinate_axis_units_lab", f"expected the length unit of dataset 164 "
                   f"({length:g} per metre)")
    elif length is not None:
        factor = 1.0 / length
    else:
        refuse("ordinate_axis_units_lab", "expected a unit label (e.g. m/s^2) or a units "
               "dataset 164: otherwise the unit cannot be checked")
    force = _label(s.get("orddenom_axis_units_lab"))
    force_factor = float(unit_sets[0].get("force", 1.0)) if unit_sets else None
    if force not in ("n", "") or (force == "" and force_factor is None):
        refuse("orddenom_axis_units_lab", "expected N (or no label with a units dataset 164)")
    if force_factor is not None and not np.isclose(force_factor, 1.0):
        raise ProblemError(file, "dataset 164.force", force_factor,
                           "expected 1 (force in N) for FRFs per N")
    return output, factor


def _label(text) -> str:
    """A unit label normalised: lower case, no spaces or parentheses, "/N" and ² spelled."""
    t = str(text or "").strip().lower().replace(" ", "").replace("²", "^2").replace("**", "^")
    if t in ("none", "nan"):
        return ""
    t = t.replace("(", "").replace(")", "")
    t = t[:-2] if t.endswith("/n") else t  # "(m/s^2)/N": the numerator's label
    return t[:-1] + "^2" if t.endswith("/s2") else t


def _node(file, measured, where, side, s, nodes, system: System, geometry) -> dict:
    node, direction = int(s.get(f"{side}_node", 0)), int(s.get(f"{side}_dir", 0))
    if node not in nodes:
        raise ProblemError(file, f"{where}.{side}_node", node, f"expected a node of "
                           f"uff.nodes in {measured} (mapped: "
                           f"{', '.join(map(str, nodes)) or 'none'})")
    if abs(direction) not in DIRECTIONS:
        raise ProblemError(file, f"{where}.{side}_dir", direction, "expected a translation, "
                           "±1, ±2 or ±3 (x, y, z)")
    target = nodes[node]
    body = target if isinstance(target, str) else target.body
    names = [b.name for b in system.bodies]
    if body not in names:
        raise ProblemError(measured, f"uff.nodes.{node}", body,
                           f"expected a body of the model ({', '.join(names)})")
    out = {"body": body, "direction": DIRECTIONS[abs(direction)]}
    if not isinstance(target, str) and target.point_mm is not None:
        out["point_mm"] = [float(x) for x in target.point_mm]
    else:  # the node's own coordinates (global axes, as for dataset 55), else the CG
        point = geometry.point_mm(node)
        if point is not None:
            out["point_mm"] = point
    return out


def _lines(file, measured, where, s, spec) -> list[tuple[float, complex]]:
    """The dataset's lines kept for the fit: (Hz, complex ordinate)."""
    x = np.asarray(s["x"], dtype=float)
    h = np.asarray(s["data"])
    lo, hi = spec.band_hz if spec.band_hz is not None else (0.0, np.inf)
    keep = np.flatnonzero((x > 0) & (x >= lo) & (x <= hi) & (np.abs(h) > 0)
                          & np.isfinite(np.abs(h)))
    if not keep.size:
        raise ProblemError(file, f"{where}.x", f"{x.min():g}-{x.max():g} Hz",
                           "expected lines above 0 Hz with a non-zero ordinate"
                           + (f" within uff.band_hz [{lo:g}, {hi:g}]" if spec.band_hz else ""))
    if spec.frequencies_hz is not None:
        picked = []
        for i, f in enumerate(spec.frequencies_hz):
            if not x[keep[0]] <= f <= x[keep[-1]]:
                raise ProblemError(measured, f"uff.frequencies_hz[{i}]", f,
                                   f"expected a frequency within {file} {where}'s lines "
                                   f"[{x[keep[0]]:g}, {x[keep[-1]]:g}] Hz")
            picked.append(keep[np.argmin(np.abs(x[keep] - f))])
        chosen = np.unique(picked)
    else:
        count = spec.max_lines or DEFAULT_LINES
        chosen = keep[np.unique(np.round(np.linspace(0, keep.size - 1,
                                                     min(count, keep.size))).astype(int))]
    return [(float(x[j]), complex(h[j])) for j in chosen]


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
