"""A self-contained HTML report: the Markdown report's tables and text, its plots inlined as
base64 PNG, and the problem file itself, in one file that opens offline (no scripts, no
external style sheets, fonts or images).

The Markdown converter covers what the report writers produce: headings, paragraphs, bullet
lists, pipe tables, images, **bold** and `code`.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto;
       max-width: 1100px; padding: 0 1.5em; color: #1d1d1f; }
h1 { font-size: 1.6em; border-bottom: 2px solid #1f77b4; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; color: #1f4e79; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: 12.5px; }
th, td { border: 1px solid #c8cdd3; padding: .25em .6em; text-align: left; }
th { background: #eef2f6; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr:nth-child(even) td { background: #fafbfc; }
img { max-width: 100%; border: 1px solid #ddd; margin: .4em 0; }
figure { margin: 1em 0; } figcaption { color: #555; font-size: 12px; }
pre { background: #f6f8fa; border: 1px solid #ddd; padding: .8em; overflow-x: auto;
      font-size: 12px; line-height: 1.35; }
code { background: #f3f3f3; padding: 0 .2em; }
.meta { color: #666; font-size: 12px; }
"""

NUMBER = re.compile(r"^[−\-+]?[\d.,]+(e[−\-+]?\d+)?\*?( ?[%a-zA-Z/^.·²0-9*]+)?$")


def _inline(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def _image(alt: str, src: str, folder: Path) -> str:
    path = folder / src
    if not path.is_file():
        return f"<p>(missing plot {html.escape(src)})</p>"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(alt)} ({html.escape(src)})</figcaption></figure>")


def _table(lines: list[str]) -> str:
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines]
    head, body = rows[0], rows[2:]
    out = ["<table><thead><tr>", *(f"<th>{_inline(h)}</th>" for h in head), "</tr></thead>",
           "<tbody>"]
    for r in body:
        out.append("<tr>" + "".join(
            f'<td class="num">{_inline(c)}</td>' if NUMBER.match(c) else f"<td>{_inline(c)}</td>"
            for c in r) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def markdown_to_html(md: str, folder: Path) -> str:
    """The HTML body of the report's Markdown; images are read from `folder` and inlined."""
    out, lines, i = [], md.splitlines(), 0
    para: list[str] = []

    def flush():
        if para:
            out.append(f"<p>{_inline(' '.join(para))}</p>")
            para.clear()

    while i < len(lines):
        ln = lines[i]
        img = re.fullmatch(r"!\[(.*?)\]\((.+?)\)", ln.strip())
        if not ln.strip():
            flush()
        elif ln.startswith("#"):
            flush()
            level = len(ln) - len(ln.lstrip("#"))
            out.append(f"<h{level}>{_inline(ln[level:].strip())}</h{level}>")
        elif img:
            flush()
            out.append(_image(img.group(1), img.group(2), folder))
        elif ln.lstrip().startswith("|"):
            flush()
            block = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                block.append(lines[i])
                i += 1
            out.append(_table(block))
            continue
        elif ln.startswith("- "):
            flush()
            items = []
            while i < len(lines) and lines[i].startswith("- "):
                items.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            out.append("<ul>" + "".join(items) + "</ul>")
            continue
        else:
            para.append(ln.strip())
        i += 1
    flush()
    return "\n".join(out)


def write_html_report(path: Path, md: str, title: str, files: dict[str, str]) -> None:
    """report.html beside the Markdown report: its body, then each of `files` (a caption →
    the text of a file, e.g. the problem file) verbatim."""
    body = markdown_to_html(md, path.parent)
    extra = "".join(f"<h2>{html.escape(cap)}</h2><pre>{html.escape(text)}</pre>"
                    for cap, text in files.items())
    path.write_text(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
        f"{body}{extra}<p class=\"meta\">Written by mountopt; self-contained (plots inlined), "
        "opens offline.</p></body></html>\n", encoding="utf-8")
