"""A self-contained HTML report: one file with inline CSS and the images embedded.

The page needs no server, no script and no other file: every PNG is embedded as a base64
``data:`` URI, so the report can be mailed or archived as it is. All text given by the
caller is escaped.

Examples
--------
>>> from meshsmooth.viz.report import write_report
>>> write_report("report.html", title="Fandisk", sections=[  # doctest: +SKIP
...     {"heading": "Errors at \u03c4", "text": "E_v and E_n (eqs. 4, 5).",
...      "table": {"columns": ["method", "E_v", "E_n"],
...                "rows": [["Laplacian", 0.0123, 0.31], ["Taubin", 0.0101, 0.22]],
...                "highlight": {"E_v": "min", "E_n": "min"}},
...      "images": [{"path": "curves.png", "caption": "Error curves"}]},
... ])
"""

from __future__ import annotations

import base64
import html
import math
import numbers
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..errors import MeshsmoothError

__all__ = ["write_report", "render_report", "format_cell", "PNG_SIGNATURE", "PAGE_WIDTH_PX",
           "CONTENT_WIDTH_PX"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

_SECTION_KEYS = {"heading", "text", "table", "images", "verdicts"}

#: Verdicts a ``verdicts`` section colours (green, red, amber).
VERDICTS = ("holds", "does not hold", "too close to call")
_TABLE_KEYS = {"columns", "rows", "highlight", "mark_rows", "caption"}

#: The widest page the reports are laid out for, and the width of their content there: the
#: body is at most ``CONTENT_WIDTH_PX`` wide; a table wider than that scrolls in its own box
#: (``div.table-wrap``), never the page.
PAGE_WIDTH_PX = 1400
CONTENT_WIDTH_PX = 1200

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: #1d1f23;
       max-width: @CONTENT_WIDTH@px; margin: 2em auto; padding: 0 1.2em; line-height: 1.45; }
h1 { font-size: 1.7em; border-bottom: 2px solid #d0d4da; padding-bottom: .25em; }
h2 { font-size: 1.3em; margin-top: 2em; border-bottom: 1px solid #e3e6ea; padding-bottom: .15em; }
nav ol { padding-left: 1.4em; margin: .3em 0 1.5em; }
nav a, nav a:visited { color: #2454a6; text-decoration: none; }
div.table-wrap { max-width: 100%; overflow-x: auto; margin: 1em 0; }
table { border-collapse: collapse; font-size: .93em; }
caption { caption-side: top; text-align: left; color: #555; padding-bottom: .3em; }
th, td { border-bottom: 1px solid #e3e6ea; padding: .3em .8em; text-align: left; }
th { background: #f3f5f7; border-bottom: 2px solid #c9ced6; vertical-align: bottom; }
td { overflow-wrap: anywhere; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.best { font-weight: 700; }
tr.marked td { background: #fff6d6; }
tr.marked td:first-child::before { content: "\\25B6\\00a0"; color: #b07d00; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eceef1; }
figcaption { color: #555; font-size: .92em; margin-top: .3em; }
p.verdict { padding: .35em .7em; border-left: 5px solid; margin: .5em 0; }
p.verdict.holds { border-color: #2e8540; background: #eaf6ec; }
p.verdict.fails { border-color: #c0392b; background: #fbeceb; }
p.verdict.close { border-color: #c98a00; background: #fff6d6; }
p.verdict b { text-transform: uppercase; font-size: .85em; letter-spacing: .03em; }
div.generated { color: #555; font-size: .9em; margin-top: -.6em; }
""".replace("@CONTENT_WIDTH@", str(CONTENT_WIDTH_PX))


def format_cell(value) -> str:
    """Text of a table cell: floats with 4 significant digits, integers as they are.

    Non-finite floats are shown as ``nan``/``inf``/``-inf`` (never hidden), None as an
    empty cell, booleans as ``yes``/``no``.

    Examples
    --------
    >>> format_cell(0.033251), format_cell(12946), format_cell(1234567.0), format_cell(True)
    ('0.03325', '12946', '1.235e+06', 'yes')
    """
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.4g}"
    return str(value)


def _number(value) -> float | None:
    """The value as a finite float, or None for text, booleans and non-finite numbers."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _best_cells(columns, rows, highlight, where: str) -> set[tuple[int, int]]:
    """(row, column) of the best entries of the highlighted columns (ties all marked)."""
    if highlight is None:
        return set()
    if isinstance(highlight, str):  # every column that holds a number
        rule = {c: highlight for j, c in enumerate(columns)
                if any(_number(r[j]) is not None for r in rows)}
    elif isinstance(highlight, dict):
        rule = dict(highlight)
    else:
        raise MeshsmoothError(f"{where}: highlight must be 'min', 'max' or a dict column -> 'min'/'max'")
    cells = set()
    for column, how in rule.items():
        if column not in columns:
            raise MeshsmoothError(f"{where}: highlight names unknown column {column!r}")
        if how not in ("min", "max"):
            raise MeshsmoothError(f"{where}: highlight of {column!r} must be 'min' or 'max', got {how!r}")
        j = columns.index(column)
        values = [(i, _number(r[j])) for i, r in enumerate(rows)]
        values = [(i, v) for i, v in values if v is not None]
        if not values:
            continue
        best = (min if how == "min" else max)(v for _, v in values)
        cells |= {(i, j) for i, v in values if v == best}
    return cells


def _table_html(table, where: str) -> str:
    if not isinstance(table, dict):
        raise MeshsmoothError(f"{where}: table must be a dict with 'columns' and 'rows'")
    unknown = set(table) - _TABLE_KEYS
    if unknown:
        raise MeshsmoothError(f"{where}: unknown table key(s) {', '.join(sorted(map(repr, unknown)))}")
    if "columns" not in table or "rows" not in table:
        raise MeshsmoothError(f"{where}: table needs 'columns' and 'rows'")
    columns = [str(c) for c in table["columns"]]
    rows = [list(r) for r in table["rows"]]
    for i, r in enumerate(rows):
        if len(r) != len(columns):
            raise MeshsmoothError(f"{where}: table row {i} has {len(r)} cells for {len(columns)} columns")
    best = _best_cells(columns, rows, table.get("highlight"), where)
    marked = set()
    for i in table.get("mark_rows", ()) or ():
        if not isinstance(i, numbers.Integral) or not 0 <= i < len(rows):
            raise MeshsmoothError(f"{where}: mark_rows entry {i!r} is not a row index (0..{len(rows) - 1})")
        marked.add(int(i))
    e = html.escape
    out = ['<div class="table-wrap"><table>']
    if table.get("caption"):
        out.append(f"<caption>{e(str(table['caption']))}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{e(c)}</th>" for c in columns) + "</tr></thead><tbody>")
    for i, r in enumerate(rows):
        cells = []
        for j, v in enumerate(r):
            cls = ["num"] if isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) else []
            cls += ["best"] if (i, j) in best else []
            attr = f' class="{" ".join(cls)}"' if cls else ""
            cells.append(f"<td{attr}>{e(format_cell(v))}</td>")
        attr = ' class="marked"' if i in marked else ""
        out.append(f"<tr{attr}>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    return "\n".join(out)


def _paragraphs(text, where: str) -> str:
    if isinstance(text, str):
        parts = [p.strip() for p in text.replace("\r\n", "\n").split("\n\n")]
    elif isinstance(text, (list, tuple)) and all(isinstance(p, str) for p in text):
        parts = [p.strip() for p in text]
    else:
        raise MeshsmoothError(f"{where}: text must be a string or a list of strings")
    return "\n".join(
        "<p>" + "<br>".join(html.escape(line) for line in p.split("\n")) + "</p>" for p in parts if p
    )


def _image_html(item, where: str) -> str:
    if isinstance(item, dict):
        if "path" not in item:
            raise MeshsmoothError(f"{where}: image entry lacks 'path'")
        path, caption = item["path"], item.get("caption", "")
    elif isinstance(item, (tuple, list)) and len(item) == 2:
        path, caption = item
    elif isinstance(item, (str, Path)):
        path, caption = item, ""
    else:
        raise MeshsmoothError(f"{where}: image must be a path, a (path, caption) pair or a dict")
    data = Path(path).read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise MeshsmoothError(f"{path}: not a PNG file")
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    caption = str(caption or "")
    alt = html.escape(caption or Path(path).name, quote=True)
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="{uri}" alt="{alt}">{cap}</figure>'


def _verdicts_html(items, where: str) -> str:
    """``[(verdict, sentence), ...]`` as paragraphs coloured by the verdict."""
    css = dict(zip(VERDICTS, ("holds", "fails", "close")))
    out = []
    for i, item in enumerate(items):
        if not (isinstance(item, (tuple, list)) and len(item) == 2 and item[0] in css):
            raise MeshsmoothError(f"{where}: verdict {i} must be a (verdict, sentence) pair "
                                  f"with a verdict in {', '.join(VERDICTS)}")
        verdict, sentence = item
        out.append(f'<p class="verdict {css[verdict]}"><b>{html.escape(verdict)}</b> '
                   f"{html.escape(str(sentence))}</p>")
    return "\n".join(out)


def render_report(*, title: str, sections, generated=None) -> str:
    """The HTML text of :func:`write_report` (see there)."""
    e = html.escape
    body = []
    toc = []
    for k, s in enumerate(sections):
        where = f"section {k}"
        if not isinstance(s, dict):
            raise MeshsmoothError(f"{where} must be a dict, got {type(s).__name__}")
        unknown = set(s) - _SECTION_KEYS
        if unknown:
            raise MeshsmoothError(f"{where}: unknown key(s) {', '.join(sorted(map(repr, unknown)))}")
        if not s.get("heading"):
            raise MeshsmoothError(f"{where} lacks a 'heading'")
        heading = str(s["heading"])
        where = f"section {k} ({heading!r})"
        anchor = f"s{k + 1}"
        toc.append(f'<li><a href="#{anchor}">{e(heading)}</a></li>')
        parts = [f'<section id="{anchor}"><h2>{e(heading)}</h2>']
        if s.get("text"):
            parts.append(_paragraphs(s["text"], where))
        if s.get("verdicts"):
            parts.append(_verdicts_html(s["verdicts"], where))
        if s.get("table") is not None:
            parts.append(_table_html(s["table"], where))
        for item in s.get("images") or ():
            parts.append(_image_html(item, where))
        parts.append("</section>")
        body.append("\n".join(parts))
    nav = f"<nav><ol>{''.join(toc)}</ol></nav>" if len(toc) > 1 else ""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{e(str(title))}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<h1>{e(str(title))}</h1>\n{_generated_html(generated)}\n{nav}\n"
        + "\n".join(body) + "\n</body>\n</html>\n"
    )


def _generated_html(when) -> str:
    """The line under the title: the meshsmooth version and the date the page was made."""
    import datetime as dt

    from .. import __version__

    when = when or dt.datetime.now(dt.timezone.utc)
    if when.tzinfo is not None:
        when = when.astimezone(dt.timezone.utc)
    stamp = when.strftime("%Y-%m-%d %H:%M") + (" UTC" if when.tzinfo is not None else "")
    return (f'<div class="generated">made by meshsmooth {html.escape(__version__)} on '
            f'<time datetime="{when.isoformat(timespec="seconds")}">{stamp}</time></div>')


def write_report(path, *, title: str, sections, generated=None) -> Path:
    """Write one self-contained HTML page, atomically.

    Parameters
    ----------
    path : str or Path
        The HTML file.
    title : str
    sections : list of dict
        Each with ``heading`` (str) and optionally

        ``text``
            A string (paragraphs separated by blank lines) or a list of paragraphs; plain
            text, escaped.
        ``table``
            A dict with ``columns`` (list of names) and ``rows`` (list of lists); optional
            ``highlight`` ("min" or "max" for every numeric column, or a dict
            ``{column: "min" | "max"}``) to set the best entries in bold, ``mark_rows``
            (row indices drawn with a marker and a tint), and ``caption``. Floats are shown
            with 4 significant digits. Each table sits in a ``div.table-wrap`` that
            scrolls sideways when the table is wider than the page's content
            (:data:`CONTENT_WIDTH_PX`); text cells may wrap anywhere, numbers never.
        ``images``
            A list of PNG paths, ``(path, caption)`` pairs or dicts ``{"path", "caption"}``;
            each is embedded as a base64 data URI.
    generated : datetime.datetime, optional
        When the page was made, shown under the title with the meshsmooth version
        (default: now, in UTC).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    MeshsmoothError
        On a malformed section or table (the message names the section and row) or an image
        that is not a PNG.
    OSError
        When an image cannot be read or the page cannot be written.
    """
    text = render_report(title=title, sections=sections, generated=generated)
    atomic_write_text(path, text)
    return Path(path)
