"""HTML writer: sections to one self-contained page (inline CSS, images as base64).

A design page opens with one screen a reviewer can decide on: the verdict, the
requirements table and the key figure (the blocks the sections put in their ``lead``),
then a table of contents, then the sections, results first and the plant's evidence
after.  Tables longer than :data:`~flexctl.report._section.COLLAPSE_ROWS` rows are
collapsed (``<details>``) under a one-line summary; every table sits in a box that
scrolls sideways rather than widening the page.

The page needs no network: no external stylesheet, script or font.  A short inline
script counts the figures that decoded (``naturalWidth > 0``) and writes the count to
``<body data-figures-loaded>``, which the headless-browser test reads.
"""
from __future__ import annotations

import base64
import html
import math
from typing import Any, Mapping, Sequence

from ._section import STATUSES, Cell, Figure, Heading, Paragraph, Section, Table

__all__ = ["render_page", "render_index", "format_cell", "CSS", "PAGE_ORDER", "VERDICT_WORDS"]

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1100px;
padding:1em 2em;color:#1b1f24;line-height:1.4;overflow-wrap:break-word}
h1{font-size:1.6em;margin:0.2em 0} h2{border-bottom:1px solid #ccd;padding-bottom:0.2em;margin-top:1.6em}
h3{font-size:1.05em;margin:1.2em 0 0.3em 0}
table{border-collapse:collapse;margin:0.3em 0 0.6em 0;font-size:0.9em}
.table-wrap{max-width:100%;overflow-x:auto;margin-bottom:0.6em}
th,td{border:1px solid #ccd;padding:0.25em 0.6em;text-align:left;vertical-align:top}
th{background:#eef1f5;overflow-wrap:normal} td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
caption{caption-side:top;text-align:left;font-weight:600;padding-bottom:0.3em}
.badge{display:inline-block;padding:0.05em 0.5em;border-radius:0.6em;font-size:0.75em;
font-weight:700;vertical-align:middle;margin-left:0.5em;color:#fff;white-space:nowrap}
.ok{background:#5a6b7d} .pass{background:#1a7f37} .fail{background:#cf222e} .missing{background:#9a6700}
.error{background:#82071e} .skipped{background:#8c959f} .incomplete{background:#9a6700}
td.pass{color:#1a7f37;font-weight:700;background:none} td.fail{color:#cf222e;font-weight:700;background:none}
td.num.fail,td.num.pass{font-weight:600}
td.never{color:#cf222e;font-style:italic;background:none}
#requirements td:nth-child(n+2){white-space:nowrap}
figure{margin:0.8em 0} figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:0.85em;color:#444;max-width:60em} .muted{color:#57606a;font-size:0.85em}
#verdict{border:2px solid #8c959f;border-radius:0.5em;padding:0.6em 1em;margin:0.6em 0 1em 0}
#verdict.pass{border-color:#1a7f37;background:#f0fff4} #verdict.fail,#verdict.error{border-color:#cf222e;
background:#fff5f5} #verdict.incomplete{border-color:#9a6700;background:#fffbea}
#verdict .word{font-size:1.5em;font-weight:800;margin-right:0.5em}
#verdict.pass .word{color:#1a7f37} #verdict.fail .word,#verdict.error .word{color:#cf222e}
#verdict.incomplete .word{color:#9a6700}
.lead{display:flex;flex-wrap:wrap;gap:0 1.5em;align-items:flex-start}
.lead>*{min-width:0;max-width:100%}
nav#contents{background:#f6f8fa;border:1px solid #ccd;border-radius:0.4em;padding:0.3em 1em}
nav#contents ol{columns:2;margin:0.3em 0;padding-left:1.4em} nav#contents li{break-inside:avoid}
details.table{margin:0.3em 0 0.8em 0} details.table>summary{cursor:pointer;font-weight:600;color:#24292f}
details.table>summary .muted{font-weight:400}
.interpret{border-left:4px solid #9a6700;background:#fffbea;padding:0.3em 0.8em}
body.index{max-width:1500px} #designs th{font-size:0.85em;min-width:5em} #designs td{font-size:0.95em}
"""

_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) { if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++; }
  document.body.setAttribute('data-figures-loaded', ok + '/' + imgs.length);
});
</script>"""

#: Order of the sections on a design page (results first); sections not listed come before
#: the inputs, in the order the pipeline produced them.
PAGE_ORDER = ("requirements", "verification", "scenarios", "stress", "synthesis", "export", "reduction", "plant",
              "convergence", "inputs", "versions", "run")

#: Overall status -> the word shown in the verdict block and the index.
VERDICT_WORDS = {"pass": "PASS", "fail": "FAIL", "incomplete": "NOT VERIFIED", "error": "ERROR"}


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def format_cell(value: Any, fmt: str = ".6g") -> tuple[str, str]:
    """``(text, css class)`` of one table cell."""
    if isinstance(value, Cell):
        return value.text, value.cls
    if value is None:
        return "\u2014", ""
    if isinstance(value, bool):
        return ("PASS", "pass") if value else ("FAIL", "fail")
    if isinstance(value, int):
        return str(value), "num"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan", "num"
        if math.isinf(value):
            return ("inf" if value > 0 else "-inf"), "num"
        return format(value, fmt), "num"
    return str(value), ""


def _cells(row: Sequence[Any], fmt: str) -> str:
    cells = []
    for v in row:
        text, cls = format_cell(v, fmt)
        inner = f'<a href="{_e(v.href)}">{_e(text)}</a>' if isinstance(v, Cell) and v.href else _e(text)
        cells.append(f'<td class="{_e(cls)}">{inner}</td>' if cls else f"<td>{inner}</td>")
    return "<tr>" + "".join(cells) + "</tr>"


def _table(t: Table) -> str:
    out = [f'<table id="{_e(t.id)}">' if t.id else "<table>"]
    if t.caption and not t.collapsed:
        out.append(f"<caption>{_e(t.caption)}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{_e(c)}</th>" for c in t.columns) + "</tr></thead><tbody>")
    out += [_cells(row, t.fmt) for row in t.rows]
    out.append("</tbody></table>")
    body = f'<div class="table-wrap">{"".join(out)}</div>'
    if not t.collapsed:
        return body
    line = t.summary or t.caption or "Table"
    return (f'<details class="table"><summary>{_e(line)} <span class="muted">({len(t.rows)} rows; '
            f"click to show)</span></summary>{body}</details>")


def _img(data: bytes, mime: str, alt: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:{_e(mime)};base64,{b64}">'


def _figure(f: Figure) -> str:
    return (f'<figure id="fig-{_e(f.name)}">{_img(f.data(), f.mime, f.alt or f.caption or f.name)}'
            f"<figcaption>{_e(f.caption)}</figcaption></figure>")


def _badge(status: str, title: str | None = None) -> str:
    title = STATUSES.get(status, status) if title is None else title
    return f'<span class="badge {_e(status)}" title="{_e(title)}">{_e(status.upper())}</span>'


def _blocks(blocks: Sequence[Any]) -> list[str]:
    out = []
    for b in blocks:
        if isinstance(b, Paragraph):
            cls = ' class="interpret"' if b.text.startswith(("Reading ", "Note:")) else ""
            out.append(f"<p{cls}>{_e(b.text)}</p>")
        elif isinstance(b, Heading):
            out.append(f"<h3>{_e(b.text)}</h3>")
        elif isinstance(b, Table):
            out.append(_table(b))
        elif isinstance(b, Figure):
            out.append(_figure(b))
    return out


def _section(s: Section) -> str:
    out = [f'<section id="{_e(s.key)}"><h2>{_e(s.title)}{_badge(s.status)}</h2>']
    out += _blocks(s.blocks)
    out.append("</section>")
    return "\n".join(out)


def _page(title: str, body: str, body_class: str = "") -> str:
    cls = f' class="{_e(body_class)}"' if body_class else ""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{_e(title)}</title>"
            f"<style>{CSS}</style></head>\n<body{cls}>\n{body}\n{_SCRIPT}\n</body></html>\n")


def page_order(sections: Sequence[Section]) -> list[Section]:
    """``sections`` in :data:`PAGE_ORDER` (unlisted ones before the inputs, in their own order)."""
    known = {k: i for i, k in enumerate(PAGE_ORDER)}
    before_inputs = known["inputs"] - 0.5
    ranked = [(known.get(s.key, before_inputs), i, s) for i, s in enumerate(sections)]
    return [s for _, _, s in sorted(ranked, key=lambda r: (r[0], r[1]))]


def render_page(title: str, status: str, summary: str, sections: Sequence[Section]) -> str:
    """The design report page.

    Parameters
    ----------
    title : str
        Design name.
    status : str
        Overall status (``pass``, ``fail``, ``incomplete``, ``error``).
    summary : str
        The verdict sentence.
    sections : sequence of Section
        In pipeline order; shown in :data:`PAGE_ORDER`, their ``lead`` blocks on the opening screen.
    """
    ordered = page_order(sections)
    lead = [b for s in ordered for b in s.lead]
    word = VERDICT_WORDS.get(status, status.upper())
    head = [f'<h1>{_e(title)}</h1>',
            f'<section id="verdict" class="{_e(status)}" data-status="{_e(status)}">'
            f'<p><span class="word">{_e(word)}</span>{_e(summary)}</p>']
    lead_tables = [b for b in lead if not isinstance(b, Figure)]
    lead_figs = [b for b in lead if isinstance(b, Figure)]
    head += _blocks(lead_tables)
    if lead_figs:
        head.append('<div class="lead">' + "".join(_blocks(lead_figs)) + "</div>")
    head.append("</section>")
    shown = [s for s in ordered if s.blocks]
    toc = "".join(f'<li><a href="#{_e(s.key)}">{_e(s.title)}</a> {_badge(s.status)}</li>' for s in shown)
    head.append(f'<nav id="contents"><strong>Contents</strong><ol>{toc}</ol></nav>')
    body = head + [_section(s) for s in shown]
    return _page(f"flexctl report: {title}", "\n".join(body))


def render_index(rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str, str]],
                 notes: Sequence[str] = (), figures: Sequence[Figure] = (), header: str = "") -> str:
    """``reports/index.html``: one row per design, then the comparison figures.

    ``columns`` are ``(key in row, heading, format spec)``; a row's ``name`` links to
    ``<folder>/index.html`` (``folder`` key); ``status`` is shown as its short verdict word
    linking to the design page's verdict (the full sentence as the tooltip).  A row value may
    be a :class:`Cell`.  ``header``: one line under the title (run date, commit).
    """
    head = "".join(f"<th>{_e(h)}</th>" for _, h, _ in columns)
    body = []
    for r in rows:
        cells = []
        for key, _, fmt in columns:
            v = r.get(key)
            if key == "name":
                cells.append(f'<td><a href="{_e(r["folder"])}/index.html">{_e(v)}</a></td>')
                continue
            if key == "status":
                st = str(v)
                word = VERDICT_WORDS.get(st, st.upper())
                cells.append(f'<td><a class="badge {_e(st)}" title="{_e(r.get("verdict") or "")}" '
                             f'href="{_e(r["folder"])}/index.html#verdict">{_e(word)}</a></td>')
                continue
            text, cls = format_cell(v, fmt)
            cells.append(f'<td class="{_e(cls)}">{_e(text)}</td>' if cls else f"<td>{_e(text)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    notes_html = "".join(f'<p class="muted">{_e(n)}</p>' for n in notes)
    figs = "".join(_blocks(figures))
    content = ("<h1>flexctl design reports</h1>" + (f"<p>{_e(header)}</p>" if header else "")
               + f'<div class="table-wrap"><table id="designs"><thead><tr>{head}</tr></thead>'
               f"<tbody>{''.join(body)}</tbody></table></div>{notes_html}{figs}")
    return _page("flexctl design reports", content, "index")
