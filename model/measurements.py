"""Measured modes for `mountopt calibrate`: the measurement file (YAML or CSV), validated at
the edge into frozen objects.

YAML: `modes: [{frequency_hz, std_hz?, shape?: {<body>.<dof>: value}}]` (frequencies in Hz,
shapes as measured displacement/rotation amplitudes of the model's DOFs, any scale), and
optionally `frf: [{rpm | frequency_hz, output, value, std, order?, response?, reference?}]`,
measured response points (model.frf_points: the outputs and what each means), and `uff: {file,
nodes, std_rel, frequencies_hz? | max_lines?, band_hz?}`: FRF points (and modes) from a
universal file's datasets 58 (and 55), read into those two lists (model.universal_file).
CSV: a header row with `frequency_hz` and optionally `std_hz`, one mode per row.
Universal files (.uff, .unv: dataset 55 with nodes and units): model.universal_file.
Every defect raises ProblemError naming the file, the entry, the value and what was expected.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from mountopt.model.frf_points import FrfPoint, frf_point
from mountopt.model.problem import ProblemError, read_yaml, source_label, validate_model
from mountopt.model.schema import Number, Positive, Strict, Vec3
from mountopt.model.system import System
from pydantic import Field

UNIVERSAL_SUFFIXES = (".uff", ".unv")


class MeasuredModeSpec(Strict):
    frequency_hz: Positive = Field(description="measured natural frequency (Hz)")
    std_hz: Positive | None = Field(
        None, description="its standard deviation (Hz); default: every mode weighted by "
        "1/frequency and the scatter estimated from the residual")
    shape: dict[str, Number] | None = Field(
        None, description="measured mode shape: DOF label (e.g. engine.z, engine.rx) → "
        "amplitude (any scale; rotations in rad per unit of the translations' metres)")


class FrfLocationSpec(Strict):
    body: str = Field(description="a body of the model")
    direction: Literal["x", "y", "z"] = Field(description="global direction of the response "
                                              "or the force")
    point_mm: Vec3 | None = Field(None, description="a point on the body (mm, global); "
                                  "default: the body's CG")


class MeasuredFrfSpec(Strict):
    output: Literal["dsr", "accelerance", "mobility", "receptance"] = Field(
        description="dsr: the seat-rail acceleration amplitude (mm/s²) under the problem's "
        "excitation: RSS over the orders at `rpm` (or order `order` only); at `frequency_hz` "
        "the amplitude of order `order` (default excitation.order) there. accelerance, "
        "mobility, receptance: |response / force| from `reference` to `response` at "
        "`frequency_hz`, in (mm/s²)/N, (mm/s)/N, mm/N")
    rpm: Positive | None = Field(None, description="engine speed (rpm), inside sweep_rpm")
    frequency_hz: Positive | None = Field(
        None, description="instead of rpm: the frequency of order `order` (Hz); a transfer "
        "FRF's frequency")
    order: Positive | None = Field(None, description="one engine order (default: RSS over the "
                                   "orders with rpm, excitation.order with frequency_hz)")
    response: FrfLocationSpec | None = Field(None, description="transfer FRF: where the "
                                             "response is measured")
    reference: FrfLocationSpec | None = Field(None, description="transfer FRF: where the unit "
                                              "force acts, and its direction")
    value: Positive = Field(description="the measured value (a magnitude), in the output's "
                            "unit")
    std: Positive = Field(description="its standard deviation, same unit")


class UniversalNodeSpec(Strict):
    body: str = Field(description="the body the node is on")
    point_mm: Vec3 | None = Field(None, description="the node's point (mm, global); default: "
                                  "the body's CG")


class UniversalSpec(Strict):
    file: str = Field(description="a universal file (.uff/.unv), relative to the measurement "
                      "file: its datasets 58 (FRFs) become `frf:` points, its datasets 55 "
                      "the modes when `modes:` is not given")
    nodes: dict[int, str | UniversalNodeSpec] = Field(
        default_factory=dict, description="UFF node number → a body (its CG) or {body, "
        "point_mm}: where each dataset 58's response and reference nodes are in the model")
    std_rel: Positive | None = Field(None, description="each FRF line's std as a fraction "
                                     "of its magnitude (required: a dataset 58 has no std)")
    frequencies_hz: tuple[Positive, ...] | None = Field(
        None, description="the lines nearest these frequencies (Hz), per dataset")
    max_lines: int | None = Field(None, ge=1, description="instead: at most this many lines "
                                  "per dataset, evenly spaced over band_hz (default 20)")
    band_hz: tuple[Positive, Positive] | None = Field(
        None, description="only lines within [lo, hi] Hz (default: every line above 0 Hz)")
    mode_std_rel: Positive | None = Field(
        None, description="the std_hz of the file's modes (datasets 55) as a fraction of "
        "their frequency (needed with FRF points, whose stds are absolute)")


class MeasuredSpec(Strict):
    description: str = Field("", description="free text: the test, its date, the rig")
    modes: tuple[MeasuredModeSpec, ...] = Field(
        (), description="measured modes (at least one, here or from `uff`)")
    frf: tuple[MeasuredFrfSpec, ...] = Field(
        (), description="measured response points (e.g. the DSR at idle), fitted with the modes")
    uff: UniversalSpec | None = Field(None, description="FRFs (datasets 58) and modes (55) "
                                      "from a universal file (pyuff)")


@dataclass(frozen=True)
class MeasuredMode:
    frequency_hz: float
    std_hz: float | None
    shape: dict[str, float] | None  # DOF label → amplitude


@dataclass(frozen=True)
class Measurements:
    file: str
    modes: tuple[MeasuredMode, ...]
    frf: tuple[FrfPoint, ...] = ()
    notes: tuple[str, ...] = ()  # what the reader skipped (warnings)

    @property
    def count(self) -> int:
        """Measured quantities: the modes' frequencies and the FRF points."""
        return len(self.modes) + len(self.frf)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return np.array([m.frequency_hz for m in self.modes])

    @property
    def has_shapes(self) -> bool:
        return any(m.shape for m in self.modes)

    @property
    def has_stds(self) -> bool:
        return all(m.std_hz is not None for m in self.modes)

    def shape_rows(self, j: int, labels: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray] | None:
        """Mode j's measured shape as (indices into `labels`, amplitudes), or None."""
        shape = self.modes[j].shape
        if not shape:
            return None
        return (np.array([labels.index(k) for k in shape]),
                np.array(list(shape.values()), dtype=float))


def load_measurements(path, problem) -> Measurements:
    """The measurement file at `path` (.csv as CSV, .uff/.unv as a universal file, anything
    else as YAML), checked against the problem (its DOFs; FRF points: its excitation)."""
    data, notes, file = measured_data(path, problem)
    return replace(measurements_from_dict(data, problem, file), notes=tuple(notes))


def measured_data(path, problem) -> tuple[dict, list[str], str]:
    """The file at `path` in the YAML form, a YAML file's `uff:` read into its `modes` and
    `frf` (the file relative to the YAML's folder); the reader's warnings; the file's label."""
    path = Path(path)
    file = source_label(path)
    suffix = path.suffix.lower()
    if suffix in UNIVERSAL_SUFFIXES:
        from mountopt.model.universal_file import read_universal_file

        data, notes = read_universal_file(path, file, problem.system)
        return data, notes, file
    data = read_csv(path, file) if suffix == ".csv" else read_yaml(path)
    data, notes = with_universal_file(data, problem, file, path.parent)
    return data, notes, file


def with_universal_file(data, problem, file: str, folder: Path | None
                        ) -> tuple[dict, list[str]]:
    """`data` with its `uff:` section (if any) read into `modes` and `frf`; folder None: the
    caller may not read files (the service), so a `uff:` section is refused."""
    if not isinstance(data, dict) or data.get("uff") is None:
        return data, []
    spec = validate_model(MeasuredSpec, data, file)
    if folder is None:
        raise ProblemError(file, "uff.file", spec.uff.file, "expected `frf:` entries: the "
                           "service reads no files (`mountopt submit --measured M.yaml` reads "
                           "the universal file on the client and sends its points)")
    from mountopt.model.universal_file import read_universal_frfs

    target = Path(spec.uff.file)
    target = target if target.is_absolute() else folder / target
    modes, frf, notes = read_universal_frfs(target, file, spec.uff, problem.system)
    out = {k: v for k, v in data.items() if k != "uff"}
    if modes and spec.modes:
        notes.append(f"{file}: uff.file {spec.uff.file}: its {len(modes)} dataset(s) 55 "
                     "skipped (the file's `modes:` are used)")
    elif modes:
        if spec.uff.mode_std_rel is None:
            raise ProblemError(file, "uff.mode_std_rel", "(missing)", f"expected the std of "
                               f"{spec.uff.file}'s {len(modes)} modes (datasets 55) as a "
                               "fraction of their frequency (e.g. 0.01): with FRF points the "
                               "modes need absolute stds; or give them under `modes:`")
        out["modes"] = modes
    out["frf"] = [*(data.get("frf") or []), *frf]
    return out, notes


def measurements_from_dict(data, problem, file: str = "<measured>",
                           folder: Path | None = None) -> Measurements:
    """The measurements in `data` (the YAML form) checked against `problem`; a `uff:`
    section's file is read relative to `folder` (None: refused)."""
    data, notes = with_universal_file(data, problem, file, folder)
    system: System = problem.system
    spec = validate_model(MeasuredSpec, data, file)
    if not spec.modes:
        raise ProblemError(file, "modes", [], "expected at least one measured mode")
    if len(spec.modes) > system.n:
        raise ProblemError(file, "modes", f"{len(spec.modes)} modes",
                           f"expected at most {system.n}: the model has {system.n} DOF "
                           f"({system.n} modes)")
    given = [m.std_hz is not None for m in spec.modes]
    if any(given) and not all(given):
        i = given.index(False)
        raise ProblemError(file, f"modes[{i}].std_hz", "(missing)",
                           "expected std_hz for every mode or for none (without stds the "
                           "modes are weighted by 1/frequency and the scatter is estimated "
                           "from the residual)")
    if spec.frf and not all(given):
        raise ProblemError(file, f"modes[{given.index(False)}].std_hz", "(missing)",
                           "expected std_hz for every mode when `frf:` points are given (their "
                           "stds are absolute, so the modes' must be too)")
    frf = tuple(frf_point(file, i, f, problem) for i, f in enumerate(spec.frf))
    modes = []
    for i, m in enumerate(spec.modes):
        shape = None
        if m.shape is not None:
            shape = _checked_shape(file, f"modes[{i}].shape", m.shape, system)
        modes.append(MeasuredMode(float(m.frequency_hz), m.std_hz, shape))
    return Measurements(file, tuple(modes), frf, tuple(notes))


def _checked_shape(file, path, shape: dict, system: System) -> dict[str, float]:
    for label in shape:
        if label not in system.dof_labels:
            raise ProblemError(file, f"{path}.{label}", label,
                               f"expected a DOF of the model ({', '.join(system.dof_labels)})")
    if not any(abs(v) > 0 for v in shape.values()):
        raise ProblemError(file, path, shape, "expected at least one non-zero amplitude")
    return {k: float(v) for k, v in shape.items()}


CSV_COLUMNS = ("frequency_hz", "std_hz")


def read_csv(path: Path, file: str) -> dict:
    """A CSV of modes as the YAML form {modes: [...]}; numbers parsed here, judged by the
    schema (an empty std_hz cell: none given)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemError(file, "(file)", file, f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ProblemError(file, "(file)", f"byte {exc.start}",
                           "expected a UTF-8 text (CSV) file") from None
    rows = csv.DictReader(io.StringIO(text))
    header = [h.strip() for h in rows.fieldnames or []]
    if "frequency_hz" not in header:
        raise ProblemError(file, "line 1 (header)", ",".join(header),
                           f"expected the columns {', '.join(CSV_COLUMNS)} (std_hz optional)")
    extra = [h for h in header if h not in CSV_COLUMNS]
    if extra:
        raise ProblemError(file, "line 1 (header)", extra[0],
                           f"unknown column; expected {', '.join(CSV_COLUMNS)}")
    modes = []
    for line, row in enumerate(rows, start=2):
        entry = {}
        for key, cell in row.items():
            cell = (cell or "").strip()
            if key is None or (key.strip() == "std_hz" and not cell):
                continue
            entry[key.strip()] = _csv_number(file, line, key.strip(), cell)
        modes.append(entry)
    return {"modes": modes}


def _csv_number(file, line, key, cell):
    try:
        value = float(cell)
    except ValueError:
        raise ProblemError(file, f"line {line}, {key}", cell, "expected a number") from None
    if not math.isfinite(value):
        raise ProblemError(file, f"line {line}, {key}", cell, "expected a finite number")
    return value
