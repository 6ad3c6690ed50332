"""design.yaml: the user's problem file with only the design filled in.

The file is round-tripped with ruamel.yaml, so its comments, key order, anchors, flow style
and layout stay as the user wrote them; only the design variables change (element rates,
positions and angles that the design sets, each variable's start), and `name` gets a
`_design` suffix so its results go to their own folder. A header comment says what changed and
where it came from. Vectors stay on one line; unicode is written as is.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

WIDTH = 100  # the problem files' line length: vectors stay on one line


def users_document(problem, y) -> tuple[str | None, object | None]:
    """(text, round-trip document) of the problem's own file, as the edits start from it;
    the document is None when the file changed since it was read (or there is no file)."""
    path = Path(problem.path)
    if not path.is_file():
        return None, None
    text = path.read_text(encoding="utf-8")
    doc = y.load(text)
    return text, (doc if _plain(doc) == _plain(problem.raw) else None)


def _yaml():
    from ruamel.yaml import YAML

    y = YAML(typ="rt")
    y.preserve_quotes = True
    y.allow_unicode = True
    y.width = WIDTH
    y.indent(mapping=2, sequence=4, offset=2)
    return y


def _flow(values: list):
    from ruamel.yaml.comments import CommentedSeq

    seq = CommentedSeq(values)
    seq.fa.set_flow_style()
    return seq


def _changed(old, new: float) -> bool:
    """A value the design changed (beyond round-off): only those are written, so a number the
    user wrote with more digits than design.yaml keeps stays exactly as written."""
    return not np.isclose(float(old), float(new), rtol=1e-9, atol=0)


def _set_vector(mapping, key: str, new: list[float]) -> bool:
    """Replace the changed entries of a vector (its flow style and comments stay); True if
    any changed."""
    old = mapping.get(key)
    if old is not None and len(old) == len(new):
        hits = [i for i, v in enumerate(new) if _changed(old[i], v)]
        for i in hits:
            old[i] = _compact(new[i])
        return bool(hits)
    mapping[key] = _flow([_compact(v) for v in new])
    return True


def _shown(vector) -> list:
    return [_compact(v) for v in vector]


def _compact(v: float):
    """6 decimals, and an integer written as one (91.0 → 91)."""
    v = round(float(v), 6)
    return int(v) if v == int(v) else v


NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
PLAIN = re.compile(r"[^\s#,\]}]+")


def design_file(problem, data: dict, header: str) -> str:
    """The text of design.yaml: `data` (`problem.with_design(design).raw`: the user's data
    with the design filled in) applied to the user's own file. The file's text is edited in
    place, value by value (its layout stays exactly as written); when it cannot be (a vector of
    another length, the file changed since it was read), the round-trip document is written
    instead (comments and order kept). A problem without a file on disk is written from `data`."""
    y = _yaml()
    text, doc = users_document(problem, y)
    changes: list[str] = []
    if doc is None:
        body = _dump(y, _flow_vectors(data))
    else:
        edits, changes = _edits(doc, data, text.splitlines(keepends=True))
        body = _apply_edits(text, edits) if edits is not None else None
        if body is None or _plain(y.load(body)) != _plain(data):
            changes = _apply(doc, data)
            body = _dump(y, doc)
    lines = [*header.rstrip("\n").splitlines(), f"Changed from {problem.path}:"]
    lines += [f"  {c}" for c in changes] or ["  nothing (the design is the file's own)"]
    return "\n".join(_comment(ln) for ln in lines) + "\n\n" + body


def _dump(y, doc) -> str:
    buf = io.StringIO()
    y.dump(doc, buf)
    return buf.getvalue()


def _comment(line: str) -> str:
    return line if line.startswith("#") else f"# {line}"


def _fmt(v) -> str:
    return repr(_compact(v))


def _token(lines, ln: int, col: int, pattern=NUMBER) -> tuple[int, int] | None:
    m = pattern.match(lines[ln], col)
    return None if m is None else (col, m.end())


def _design_vectors(doc, data: dict):
    """(element, key, the file's element, the design's vector) of every rate, point and angle
    vector the design gives."""
    for name, el in data["elements"].items():
        for key in ("rates_n_per_mm", "point_mm", "angles_deg"):
            if key in el:
                yield name, key, doc["elements"][name], [float(v) for v in el[key]]


def _edits(doc, data: dict, lines: list[str]):
    """(line, start, end, new text) replacements that write the design of `data` into the
    file's text, and what changed; None when an entry cannot be edited in place."""
    edits, changes = [], []
    for name, key, target, new in _design_vectors(doc, data):
        old = target.get(key)
        if old is None or len(old) != len(new):
            return None, []
        hits = [i for i, v in enumerate(new) if _changed(old[i], v)]
        if not hits:
            continue
        for i in hits:
            ln, col = old.lc.item(i)
            span = _token(lines, ln, col)
            if span is None:
                return None, []
            edits.append((ln, *span, _fmt(new[i])))
        changes.append(f"elements.{name}.{key}: {_shown(old)} -> "
                       f"{_shown([new[i] if i in hits else old[i] for i in range(len(new))])}")
    for i, var in enumerate(data.get("design", {}).get("variables", [])):
        if "start_n_per_mm" not in var:
            continue
        target = doc["design"]["variables"][i]
        value = _compact(var["start_n_per_mm"])
        if "start_n_per_mm" in target:
            if _compact(target["start_n_per_mm"]) == value:
                continue
            ln, col = target.lc.value("start_n_per_mm")
            span = _token(lines, ln, col)
            if span is None:
                return None, []
            edits.append((ln, *span, _fmt(value)))
        elif target.fa.flow_style():
            last = list(target)[-1]
            ln, col = target.lc.value(last)
            span = _token(lines, ln, col, PLAIN)
            if span is None:
                return None, []
            edits.append((ln, span[1], span[1], f", start_n_per_mm: {_fmt(value)}"))
        else:
            return None, []
    if any(c.startswith("elements.") for c in changes):
        changes.append("design.variables: start_n_per_mm = the design's rate (a re-solve "
                       "starts there)")
    if doc.get("name") != data["name"]:
        if "name" in doc:
            ln, col = doc.lc.value("name")
            span = _token(lines, ln, col, PLAIN)
            if span is None:
                return None, []
            edits.append((ln, *span, data["name"]))
        else:
            ln, _ = doc.lc.key(next(iter(doc)))
            edits.append((ln, 0, 0, f"name: {data['name']}\n"))
        changes.append(f"name: {data['name']} (its results go to their own folder)")
    return edits, changes


def _apply_edits(text: str, edits) -> str:
    lines = text.splitlines(keepends=True)
    for ln, start, end, new in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        lines[ln] = lines[ln][:start] + new + lines[ln][end:]
    return "".join(lines)


def _apply(doc, data: dict) -> list[str]:
    """Write the design of `data` into the round-trip document; returns what changed."""
    changes = []
    for name, key, target, new in _design_vectors(doc, data):
        before = None if key not in target else _shown(target[key])
        if _set_vector(target, key, new):
            changes.append(f"elements.{name}.{key}: {before} -> {_shown(target[key])}")
    for i, var in enumerate(data.get("design", {}).get("variables", [])):
        if "start_n_per_mm" not in var:
            continue
        target = doc["design"]["variables"][i]
        value = _compact(var["start_n_per_mm"])
        if target.get("start_n_per_mm") != value:
            target["start_n_per_mm"] = value
    if any(c.startswith("elements.") for c in changes):
        changes.append("design.variables: start_n_per_mm = the design's rate (a re-solve "
                       "starts there)")
    if doc.get("name") != data["name"]:
        if "name" in doc:
            doc["name"] = data["name"]
        else:
            doc.insert(0, "name", data["name"])
        changes.append(f"name: {data['name']} (its results go to their own folder)")
    return changes


def _flow_vectors(obj):
    """A plain tree as a round-trip one whose lists of numbers are flow style (one line)."""
    from ruamel.yaml.comments import CommentedMap

    if isinstance(obj, dict):
        out = CommentedMap()
        for k, v in obj.items():
            out[k] = _flow_vectors(v)
        return out
    if isinstance(obj, (list, tuple)):
        if all(isinstance(v, (int, float)) for v in obj) or all(
                isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) for x in v)
                for v in obj) and obj:
            return _flow([_flow(list(v)) if isinstance(v, (list, tuple)) else v for v in obj])
        return [_flow_vectors(v) for v in obj]
    return obj


def _plain(obj):
    """A plain Python copy of a (round-trip) YAML tree, for comparison."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    return obj
