"""A parts catalogue (`design.catalogue`): the mounts a purchaser can buy, read and validated once.

Each part has an id, its three local rates u, v, w (N/mm in the file, N/m here), its static ratio
(static / dynamic rate, as an element's `static_ratio`), its loss factor η and its cost (any
currency, ≥ 0). The parts come from a CSV file (`file:`, a path relative to the problem file)
with the columns of COLUMNS in a header row (other columns are ignored, e.g. a supplier name),
or inline as `parts:`, a list of maps with the same keys (for a problem sent to the service,
whose files do not travel with it). Every element of `design.variables` picks a part: all three
of its axes must be variables, and a part is a candidate for the element when its rates lie in
the element's variable bounds.

Errors name the file, the row (the CSV line number) and column, the value and what was expected.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from mountopt.model import units

COLUMNS = ("part_id", "u_n_per_mm", "v_n_per_mm", "w_n_per_mm", "static_ratio", "loss_factor",
           "cost")
RATE_COLUMNS = COLUMNS[1:4]
AXES = ("u", "v", "w")


@dataclass(frozen=True)
class Part:
    part_id: str
    rates: tuple[float, float, float]  # N/m, local axes u, v, w
    static_ratio: float
    loss_factor: float
    cost: float

    @property
    def rates_n_per_mm(self) -> list[float]:
        return [float(units.to_n_per_mm(r)) for r in self.rates]

    def to_dict(self) -> dict:
        return {"part_id": self.part_id, "rates_n_per_mm": self.rates_n_per_mm,
                "static_ratio": self.static_ratio, "loss_factor": self.loss_factor,
                "cost": self.cost}


@dataclass(frozen=True)
class Catalogue:
    """The parts, which element picks from which candidates, and how cost counts."""

    source: str  # the CSV file as named in messages, or "design.catalogue.parts"
    parts: tuple[Part, ...]
    elements: tuple[str, ...]  # the elements that pick a part, as design.variables lists them
    candidates: dict  # element → tuple of indices into parts (rates within its bounds)
    budget: float | None
    cost_weight: float
    max_nodes: int
    relaxation_depth: int | None = 0

    def part(self, part_id: str) -> Part:
        return next(p for p in self.parts if p.part_id == part_id)


def _number(text, where, error, column: str) -> float:
    try:
        value = float(text) if not isinstance(text, bool) else math.nan
    except (TypeError, ValueError):
        raise error(where, text, f"expected a number in column {column}") from None
    if not math.isfinite(value):
        raise error(where, text, f"expected a finite number in column {column}")
    return value


def _part(row: dict, where: str, error) -> Part:
    """One part from a row (CSV or inline map) whose keys are COLUMNS."""
    part_id = str(row["part_id"] if row["part_id"] is not None else "").strip()
    if not part_id:
        raise error(f"{where}, column part_id", row["part_id"], "expected a part id (not empty)")
    values = {}
    for col in COLUMNS[1:]:
        at = f"{where}, column {col}"
        v = _number(row[col], at, error, col)
        if col in RATE_COLUMNS and v <= 0:
            raise error(at, row[col], "expected a rate > 0 N/mm")
        if col == "static_ratio" and v <= 0:
            raise error(at, row[col], "expected a static ratio > 0 (static / dynamic rate)")
        if col in ("loss_factor", "cost") and v < 0:
            raise error(at, row[col], f"expected a {col.replace('_', ' ')} >= 0")
        values[col] = v
    return Part(part_id, tuple(float(units.rate(values[c])) for c in RATE_COLUMNS),
                values["static_ratio"], values["loss_factor"], values["cost"])


def _unique(parts: list[Part], wheres: list[str], error) -> None:
    seen: dict[str, str] = {}
    for p, where in zip(parts, wheres, strict=True):
        if p.part_id in seen:
            raise error(f"{where}, column part_id", p.part_id,
                        f"expected each part id once (also at {seen[p.part_id]})")
        seen[p.part_id] = where


def read_csv(path: Path, shown: str) -> list[Part]:
    """The parts of a CSV file; `shown`: how messages name it."""
    from mountopt.model.problem import ProblemError

    def error(where, value, expected):
        return ProblemError(shown, where, value, expected)

    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error("design.catalogue.file", str(path), "the parts file does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error("design.catalogue.file", str(path),
                    f"expected a readable UTF-8 CSV file ({exc})") from None
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        first = text.splitlines()[0] if text.strip() else ""
        hint = (" (this header is separated by ';': the file must use ',')"
                if ";" in first and "," not in first else "")
        raise error("header (line 1)", ",".join(header) or "(empty)",
                    f"expected the column(s) {', '.join(missing)}; the columns are "
                    f"{', '.join(COLUMNS)}{hint}")
    reader.fieldnames = header
    parts, wheres = [], []
    for row in reader:
        line = reader.line_num
        if not any((v or "").strip() for v in row.values() if isinstance(v, str)):
            continue  # a blank line
        where = f"row {len(parts) + 1} (line {line})"
        parts.append(_part({c: (row.get(c) or "").strip() or None for c in COLUMNS}, where,
                           error))
        wheres.append(where)
    if not parts:
        raise error("rows", "(none)", "expected at least one part after the header")
    _unique(parts, wheres, error)
    return parts


def inline_parts(rows, file: str) -> list[Part]:
    """The parts of `design.catalogue.parts` (maps with the keys COLUMNS)."""
    from mountopt.model.problem import ProblemError

    def error(where, value, expected):
        return ProblemError(file, where, value, expected)

    parts, wheres = [], []
    for i, row in enumerate(rows):
        where = f"design.catalogue.parts[{i}]"
        if not isinstance(row, dict):
            raise error(where, row, f"expected a map with the keys {', '.join(COLUMNS)}")
        unknown = [k for k in row if k not in COLUMNS]
        missing = [c for c in COLUMNS if c not in row]
        if unknown or missing:
            raise error(where, unknown[0] if unknown else "(missing)",
                        f"expected the keys {', '.join(COLUMNS)}"
                        + (f"; missing {', '.join(missing)}" if missing else ""))
        parts.append(_part(row, where, error))
        wheres.append(where)
    if not parts:
        raise error("design.catalogue.parts", [], "expected at least one part")
    _unique(parts, wheres, error)
    return parts


def _on_disk(problem_path: Path) -> bool:
    try:
        return problem_path.is_file()
    except OSError:
        return False


def catalogue_file(problem_path: Path, file: str) -> Path:
    """The parts file, relative to the problem file's folder (an absolute path as written)."""
    p = Path(file).expanduser()
    return p if p.is_absolute() else problem_path.parent / p


def build_catalogue(spec, problem_path: Path, file_label: str) -> Catalogue | None:
    """The validated catalogue of a problem spec (None without `design.catalogue`)."""
    from mountopt.model.problem import ProblemError

    design = spec.design
    cat = None if design is None else design.catalogue
    if cat is None:
        return None
    if cat.parts is not None:
        parts, source = inline_parts(cat.parts, file_label), "design.catalogue.parts"
    else:
        if not _on_disk(problem_path):  # e.g. a service job: no file of the server is read
            raise ProblemError(file_label, "design.catalogue.file", cat.file,
                               "a parts file needs a problem read from a file; for a problem "
                               "sent as text or data (a service job) give the parts inline as "
                               "design.catalogue.parts (`mountopt submit` does this itself)")
        path = catalogue_file(problem_path, cat.file)
        parts, source = read_csv(path, str(path)), str(path)
    elements, candidates = _candidates(design, parts, file_label)
    return Catalogue(source, tuple(parts), elements, candidates, cat.budget, cat.cost_weight,
                     cat.max_nodes, cat.relaxation_depth)


def _candidates(design, parts: list[Part], file_label: str) -> tuple[tuple[str, ...], dict]:
    """Which parts fit each element: every element of design.variables picks a part, so its
    three axes must all be variables; a part fits when its rates are within their bounds."""
    from mountopt.model.problem import ProblemError

    def error(where, value, expected):
        return ProblemError(file_label, where, value, expected)

    if design.positions or design.angles:
        raise error("design.positions" if design.positions else "design.angles", "(declared)",
                    "a catalogue problem picks parts only: no position or angle variables")
    if design.links:
        raise error("design.links", "(declared)",
                    "a catalogue problem picks whole parts: no links between rates")
    boxes: dict[str, dict[str, tuple[float, float]]] = {}
    for v in design.variables:
        boxes.setdefault(v.element, {})[v.axis] = (v.lower_n_per_mm, v.upper_n_per_mm)
    candidates = {}
    for element, box in boxes.items():
        missing = [a for a in AXES if a not in box]
        if missing:
            raise error("design.variables", element,
                        f"an element picking a catalogue part needs all three axes as "
                        f"variables; missing {', '.join(element + '.' + a for a in missing)}")
        fit = tuple(i for i, p in enumerate(parts)
                    if all(box[a][0] <= r <= box[a][1]
                           for a, r in zip(AXES, p.rates_n_per_mm, strict=True)))
        if not fit:
            raise error("design.variables", element,
                        "no catalogue part has all three rates within this element's bounds "
                        + ", ".join(f"{a} [{box[a][0]:g}, {box[a][1]:g}]" for a in AXES)
                        + " N/mm")
        candidates[element] = fit
    return tuple(boxes), candidates


def inline_catalogue(data: dict, problem_path: Path) -> bool:
    """Replace `design.catalogue.file` in a problem's data by the parts inline (for a problem
    sent to the service, whose other files do not travel). True if it changed the data."""
    cat = (data.get("design") or {}).get("catalogue") if isinstance(data, dict) else None
    if not isinstance(cat, dict) or "file" not in cat or not isinstance(cat["file"], str):
        return False
    path = catalogue_file(problem_path, cat["file"])
    parts = read_csv(path, str(path))
    del cat["file"]
    cat["parts"] = part_rows(parts)
    return True


def part_rows(parts) -> list[dict]:
    """The parts as `design.catalogue.parts` entries (the CSV's columns as keys)."""
    return [{"part_id": p.part_id, **dict(zip(RATE_COLUMNS, p.rates_n_per_mm, strict=True)),
             "static_ratio": p.static_ratio, "loss_factor": p.loss_factor, "cost": p.cost}
            for p in parts]


def inline_catalogue_text(text: str, problem_path: Path) -> str:
    """A problem file's text with its catalogue file's parts inline (`inline_catalogue`), for
    sending to the service; the text unchanged when it has no `design.catalogue.file` (or does
    not parse: the service then reports that)."""
    import yaml
    from mountopt.model.problem import ProblemError, parse_yaml

    try:
        data = parse_yaml(text, str(problem_path))
    except (ProblemError, ValueError):
        return text
    if not inline_catalogue(data, Path(problem_path)):
        return text
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def refuse_file_reference(data, file: str) -> None:
    """A problem received as text (a service job) may not name a parts file: no file of the
    server is read for it. The parts travel inline (`inline_catalogue`)."""
    from mountopt.model.problem import ProblemError

    design = data.get("design") if isinstance(data, dict) else None
    cat = design.get("catalogue") if isinstance(design, dict) else None
    if isinstance(cat, dict) and "file" in cat:
        raise ProblemError(file, "design.catalogue.file", cat["file"],
                           "a problem sent to the service cannot name a parts file (the "
                           "server reads none of its files): give the parts inline as "
                           "design.catalogue.parts (`mountopt submit` and Client.submit(Path) "
                           "do this themselves)")
