"""A mount supplier's dynamic-stiffness data sheet (CSV) → a `dynamic: {table: ...}` law.

The CSV's first row names its columns, units in the names: `f_hz`, then the stiffness as one
of the pairs

- `k_storage_<unit>` and `k_loss_<unit>` (K′ and K″),
- `k_storage_<unit>` and `loss_factor` (K′ and η = K″/K′),
- `k_abs_<unit>` and `loss_angle_deg` (|K*| and δ, K* = |K*|·e^{iδ}),

<unit> `n_per_mm` or `n_per_m` (converted by model.units). The table's rows are
[f_hz, K′/k, K″/K′] with k the element's rate (N/mm) on the measured axis: rates_n_per_mm stay
the rates at scale 1, as the schema says. Rows must have strictly ascending frequencies and
K′ > 0, K″ ≥ 0 (a data sheet's passive mount); a defect names the file, the column, the row
(its line in the file) and the value.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from mountopt.model import units
from mountopt.model.problem import ProblemError

RATE_UNITS = {"n_per_mm": 1.0, "n_per_m": units.to_n_per_mm(1.0)}  # factor to N/mm
PAIRS = (("k_storage", "k_loss"), ("k_storage", "loss_factor"), ("k_abs", "loss_angle_deg"))


def read_datasheet(path, rate_n_per_mm: float) -> list[list[float]]:
    """[[f_hz, scale, loss_factor], ...] of the CSV at `path` against the rate k (N/mm)."""
    file = str(path)
    if not (math.isfinite(rate_n_per_mm) and rate_n_per_mm > 0):
        raise ProblemError("(command line)", "--rate-n-per-mm", rate_n_per_mm,
                           "expected the element's rate on the measured axis, N/mm > 0")
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ProblemError(file, "(file)", file, f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ProblemError(file, "(file)", f"byte {exc.start}",
                           "expected a UTF-8 text (CSV) file") from None
    rows = [r for r in csv.reader(text.splitlines()) if any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ProblemError(file, "(file)", f"{len(rows)} non-empty lines",
                           "expected a header row and at least one data row")
    header = [c.strip().lower() for c in rows[0]]
    freq, stiff, second, factor = _columns(file, header)
    second_factor = factor if header[second].startswith("k_loss") else 1.0
    table = []
    for line, row in enumerate(rows[1:], start=2):
        f = _value(file, header, row, freq, line)
        a = _value(file, header, row, stiff, line) * factor
        b = _value(file, header, row, second, line) * second_factor
        table.append([f, *_scale_and_loss(file, header[stiff], header[second], a, b, line,
                                          rate_n_per_mm)])
    _check_rows(file, table)
    return table


def _columns(file, header) -> tuple[int, int, int, float]:
    """(f, stiffness, second) column indices and the stiffness unit's factor to N/mm."""
    if "f_hz" not in header:
        raise ProblemError(file, "header", ",".join(header),
                           "expected a column f_hz (frequency in Hz)")
    for first, second in PAIRS:
        for unit, factor in RATE_UNITS.items():
            a = f"{first}_{unit}"
            b = f"{second}_{unit}" if second == "k_loss" else second
            if a in header and b in header:
                return header.index("f_hz"), header.index(a), header.index(b), factor
    raise ProblemError(file, "header", ",".join(header),
                       "expected f_hz and one pair of stiffness columns: k_storage_<u> with "
                       "k_loss_<u> or loss_factor, or k_abs_<u> with loss_angle_deg; <u> "
                       "n_per_mm or n_per_m")


def _value(file, header, row, col, line) -> float:
    text = row[col].strip() if col < len(row) else ""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise ProblemError(file, f"column {header[col]}, line {line}", text,
                           "expected a finite number")
    return v


def _scale_and_loss(file, stiff_name, second_name, a, b, line, k) -> list[float]:
    """[K′/k, η] from the row's stiffness pair (a in N/mm; b as its column says)."""
    if stiff_name.startswith("k_abs"):
        if not 0 <= b < 90:
            raise ProblemError(file, f"column {second_name}, line {line}", b,
                               "expected a loss angle in degrees, 0 ≤ δ < 90")
        storage, eta = a * math.cos(units.rad(b)), math.tan(units.rad(b))
    elif second_name == "loss_factor":
        storage, eta = a, b
    else:
        storage, eta = a, (b / a if a > 0 else math.nan)
    if not storage > 0:
        raise ProblemError(file, f"column {stiff_name}, line {line}", a,
                           "expected a stiffness > 0")
    if not eta >= 0:
        raise ProblemError(file, f"column {second_name}, line {line}", b,
                           "expected a loss (K″, η or δ) ≥ 0")
    return [storage / k, eta]


def _check_rows(file, table) -> None:
    for j, row in enumerate(table):
        if row[0] < 0:
            raise ProblemError(file, f"column f_hz, line {j + 2}", row[0],
                               "expected a frequency ≥ 0 Hz")
        if j and not row[0] > table[j - 1][0]:
            raise ProblemError(file, f"column f_hz, line {j + 2}", row[0],
                               f"expected frequencies in strictly ascending order (line {j + 1} "
                               f"has {table[j - 1][0]:g})")
