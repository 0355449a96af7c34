"""One self-contained HTML report from the study's stage sections (opens offline).

:func:`build_report` reads ``stages/<key>/section.json`` of each stage in the order
given (see :mod:`footfe.studies.pipeline`: a title, a status and blocks of text, notes,
PNG figures and CSV tables, paths relative to the output folder), embeds every figure as
base64 PNG and every table from its CSV, links the PNG and CSV files beside it, appends
the provenance block and writes ``report.html`` atomically. A report with a failed
section says so at its top. Nothing is fetched: no
scripts, fonts or style sheets from elsewhere.

Example
-------
>>> import json, tempfile, pathlib
>>> out = pathlib.Path(tempfile.mkdtemp()); (out / "stages" / "a").mkdir(parents=True)
>>> _ = (out / "stages" / "a" / "t.csv").write_text("x,y\\n1,2\\n")
>>> sec = {"key": "a", "title": "Section A", "status": "done",
...        "blocks": [{"kind": "table", "path": "stages/a/t.csv", "caption": "a table"}]}
>>> _ = (out / "stages" / "a" / "section.json").write_text(json.dumps(sec))
>>> html = build_report(out, ["a"], {"footfe version": "0"}, title="Demo").read_text()
>>> "<h2 id=\\"a\\">1. Section A</h2>" in html and "<td>2</td>" in html
True
"""

from __future__ import annotations

import base64
import csv
import html
import json
import os
from pathlib import Path

__all__ = ["MAX_COLUMNS", "build_report", "column_parts", "section_html"]

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;max-width:1180px;margin:0 auto;
padding:1.2em 2em;color:#222;line-height:1.45}
h1{font-size:1.7em;margin-bottom:.2em}h2{border-bottom:2px solid #4c72b0;padding-bottom:.2em;margin-top:2em}
nav ol{columns:2;font-size:.95em}figure{margin:1em 0}
figure img{max-width:100%;box-sizing:border-box;border:1px solid #ddd}
figcaption,caption{font-size:.9em;color:#555;text-align:left;padding:.3em 0}
table{border-collapse:collapse;margin:.8em 0;font-size:.85em;max-width:100%}
td,th{border:1px solid #ccc;padding:.2em .45em;text-align:right;overflow-wrap:break-word}
th{background:#eef2f8;font-weight:600}td:first-child,th:first-child,td.t{text-align:left}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.5em .9em}
.na{background:#f3f3f3;border-left:4px solid #999;padding:.6em .9em;color:#444}
.failed{background:#fdecea;border-left:4px solid #c62828;padding:.6em .9em;font-weight:bold}
.status{font-size:.8em;color:#777;font-weight:normal}.files{font-size:.8em;color:#666}
"""

_STATUS = {"done": "computed", "cached": "from the cache", "not available": "not available in this version",
           "disabled": "switched off", "failed": "FAILED"}


#: Most columns of one printed table: wider CSV tables are split into parts of at most this
#: many columns, each repeating the first (label) column, so that every part fits a 1280 px
#: page at the report's table font without scrolling.
MAX_COLUMNS = 9


def column_parts(header: list, max_columns: int = MAX_COLUMNS) -> list[list[int]]:
    """Column indices of each printed part of a table with ``header``: column 0 (the label)
    in every part, the others in order, at most ``max_columns`` per part. A column whose
    header starts with an earlier header and ``":"`` (``"skin +10 %: change %"`` after
    ``"skin +10 %"``) stays in that column's part.

    Example
    -------
    >>> column_parts(["variable", "base", "a", "a: change %", "b", "b: change %"], max_columns=4)
    [[0, 1, 2, 3], [0, 4, 5]]
    """
    if max_columns < 2:
        raise ValueError(f"a table part needs at least 2 columns (the label and one more), got {max_columns}")
    groups = []
    for i, name in enumerate(header[1:], start=1):
        if groups and str(name).startswith(str(header[groups[-1][0]]) + ":"):
            groups[-1].append(i)
        else:
            groups.append([i])
    parts, cur = [], [0]
    for g in groups:
        if len(cur) > 1 and len(cur) + len(g) > max_columns:
            parts.append(cur)
            cur = [0]
        cur = cur + g
    parts.append(cur)
    return parts


def _table(out: Path, path: str, caption: str) -> str:
    with open(out / path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        rows = [[]]
    width = max(len(r) for r in rows)
    rows = [r + [""] * (width - len(r)) for r in rows]
    parts = column_parts(rows[0]) if width > 1 else [list(range(width))]
    html_parts = []
    for k, cols in enumerate(parts, start=1):
        head = "".join(f"<th>{html.escape(rows[0][c])}</th>" for c in cols)
        body = "".join("<tr>" + "".join(_cell(r[c]) for c in cols) + "</tr>" for r in rows[1:])
        # a continued part names the table briefly; the first carries the whole caption
        cap = html.escape(caption if k == 1 or len(caption) <= 60 else caption[:60] + "...")
        if len(parts) > 1:
            span = f"{cols[1] + 1}" if len(cols) == 2 else f"{cols[1] + 1}-{cols[-1] + 1}"
            cap += f" (part {k} of {len(parts)}: columns {span} of {width}, each with column 1)"
        link = f" <span class=files>(<a href=\"{html.escape(path)}\">CSV</a>)</span>" if k == 1 else ""
        html_parts.append(f"<table><caption>{cap}{link}</caption><thead><tr>{head}</tr></thead>"
                          f"<tbody>{body}</tbody></table>")
    return "\n".join(html_parts)


def _cell(cell: str) -> str:
    """A table cell: numbers right-aligned (shortened), words left-aligned."""
    text = _short(cell)
    try:
        float(cell)
    except ValueError:
        return f"<td class=t>{html.escape(text)}</td>" if cell.strip() else "<td></td>"
    return f"<td>{html.escape(text)}</td>"


def _short(cell: str) -> str:
    """A number with 4 significant digits for reading (the CSV keeps them all)."""
    try:
        v = float(cell)
    except ValueError:
        return cell
    return cell if v.is_integer() and "." not in cell and "e" not in cell.lower() else f"{v:.4g}"


def _figure(out: Path, path: str, caption: str) -> str:
    data = base64.b64encode((out / path).read_bytes()).decode()
    return (f"<figure><img alt=\"{html.escape(caption)}\" src=\"data:image/png;base64,{data}\">"
            f"<figcaption>{html.escape(caption)} <span class=files>(<a href=\"{html.escape(path)}\">PNG</a>)"
            f"</span></figcaption></figure>")


def section_html(out, section: dict, number: int) -> str:
    """HTML of one stage section (see the module docstring)."""
    out = Path(out)
    status = section.get("status", "done")
    parts = [f"<section class=\"stage {html.escape(status.replace(' ', '-'))}\">",
             f"<h2 id=\"{html.escape(section['key'])}\">{number}. {html.escape(section['title'])}</h2>",
             f"<p class=status>{_STATUS.get(status, html.escape(status))}</p>"]
    for b in section.get("blocks", []):
        kind = b.get("kind")
        if kind == "figure":
            parts.append(_figure(out, b["path"], b.get("caption", "")))
        elif kind == "table":
            parts.append(_table(out, b["path"], b.get("caption", "")))
        elif kind == "note":
            cls = {"not available": "na", "disabled": "na", "failed": "failed"}.get(status, "note")
            parts.append(f"<p class={cls}>"
                         f"{html.escape(b['text'])}</p>")
        else:
            parts.append(f"<p>{html.escape(b.get('text', ''))}</p>")
    parts.append("</section>")
    return "\n".join(parts)


def _provenance_html(prov: dict) -> str:
    rows = []
    for k, v in prov.items():
        if isinstance(v, dict):
            inner = "".join(f"<tr><td>{html.escape(str(a))}</td><td>{html.escape(_fmt(b))}</td></tr>" for a, b in v.items())
            rows.append(f"<tr><td>{html.escape(k)}</td><td><table>{inner}</table></td></tr>")
        else:
            rows.append(f"<tr><td>{html.escape(k)}</td><td>{html.escape(_fmt(v))}</td></tr>")
    return "<table class=prov><tbody>" + "".join(rows) + "</tbody></table>"


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, dict):
        return "; ".join(f"{a}: {_fmt(b)}" for a, b in v.items())
    return str(v)


def build_report(out, keys, provenance: dict, title: str = "footfe study") -> Path:
    """Write ``<out>/report.html`` from the sections of the stages ``keys`` (in order) and
    the ``provenance`` dict (one row per entry; dict values as sub-tables)."""
    out = Path(out)
    sections, toc, failed = [], [], []
    for n, key in enumerate(keys, start=1):
        sec = json.loads((out / "stages" / key / "section.json").read_text())
        sections.append(section_html(out, sec, n))
        if sec.get("status") == "failed":
            failed.append(f"{n}. {sec['title']}")
        toc.append(f"<li><a href=\"#{html.escape(key)}\">{html.escape(sec['title'])}</a></li>")
    n = len(keys) + 1
    toc.append("<li><a href=\"#provenance\">Provenance</a></li>")
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{html.escape(title)}</title>"
           f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"
           + (f"<p class=failed>This report is incomplete: {len(failed)} section(s) failed ("
              f"{html.escape('; '.join(failed))}); each says why, the log is study.log.</p>" if failed else "") +
           "<p>footfe study report. Units: mm, N, MPa, s (pressures in kPa where so labelled). "
           "Figures and tables are also in the output folder as PNG and CSV; the fields as VTU for ParaView.</p>"
           f"<nav><ol>{''.join(toc)}</ol></nav>" + "\n".join(sections) +
           f"<section class=\"stage provenance\"><h2 id=\"provenance\">{n}. Provenance</h2>"
           f"{_provenance_html(provenance)}</section></body></html>\n")
    path = out / "report.html"
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(doc, encoding="utf-8")
    os.replace(tmp, path)
    return path
