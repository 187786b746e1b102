"""The sweep report: one self-contained HTML file (figures embedded as base64 PNG).

Draws a :class:`~flexctl.sweep.summary.SweepSummary` and the re-run commands it is
given; computes nothing.
"""
from __future__ import annotations

import base64
import html
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .figures import figure_png, histogram_figure, scatter_figure
from ..variation import PARAMETERS
from .summary import SweepSummary

__all__ = ["render_sweep_report", "write_sweep_report"]

_CSS = """body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222;overflow-wrap:anywhere}
table{border-collapse:collapse;margin:0.5em 0;display:block;max-width:100%;overflow-x:auto}td,th{border:1px solid #bbb;padding:2px 6px;font-size:13px}
.table-wrap{max-width:100%;overflow-x:auto}
th{background:#eee}.pass{color:#2b8a3e;font-weight:bold}.fail{color:#c92a2a;font-weight:bold}
.never{color:#c92a2a;font-style:italic}
code{background:#f4f4f4;padding:1px 3px;font-size:12px;white-space:pre-wrap;overflow-wrap:anywhere}
img{max-width:100%;height:auto}"""


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "pass" if v else "fail"
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.6g}"
    return html.escape(str(v))


def _value_cell(value: Any, passed: bool, check: str) -> str:
    """A requirement's measured value; one never reached (None on a failed check) in words."""
    if value is None and not passed:
        return f"<td class='never'>{'never settled' if 'settl' in check else 'not measured'}</td>"
    return f"<td>{_fmt(value)}</td>"


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _unit(p: str) -> str:
    u = PARAMETERS[p].unit
    return f" ({u})" if u not in ("-", "") else ""


def render_sweep_report(summary: SweepSummary, *, header: Mapping[str, Any],
                        commands: Mapping[str, Sequence[str]], figures: bool = True,
                        links: Mapping[str, Sequence[str]] | None = None) -> str:
    """HTML text of the report.

    Parameters
    ----------
    summary : SweepSummary
    header : mapping
        Label -> value lines shown at the top (sweep file, design, seed, plants...).
    commands : mapping
        Sample id -> command lines that re-run that sample alone.
    figures : bool
        Embed the histograms and scatter plots.
    links : mapping, optional
        Sample id -> files written for it (paths relative to the report), linked.
    """
    s = summary
    h = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>sweep {html.escape(s.name)}</title>",
         "<meta name='viewport' content='width=device-width, initial-scale=1'>"
         f"<style>{_CSS}</style></head><body><h1>Robustness sweep: {html.escape(s.name)}</h1>"
         "<div class='table-wrap'><table>"]
    h += [f"<tr><th>{html.escape(str(k))}</th><td>{_fmt(v)}</td></tr>" for k, v in header.items()]
    h.append("</table></div>")
    if s.requirements:
        cls = "pass" if s.n_passed == s.n_samples and s.n_samples else "fail"
        h.append(f"<p class='{cls}'>{s.n_passed} of {s.n_samples} samples pass every requirement "
                 f"({100 * s.pass_rate:.1f} %); {s.n_failed} failed (solver error or divergence).</p>")
    else:
        h.append(f"<p>{s.n_samples} samples, no requirement checked; {s.n_failed} failed.</p>")
    pay = s.boundary_of("payload_mass")
    if pay is not None:
        if pay.pass_up_to is None:
            h.append(f"<p class='fail'>Even the smallest sampled payload ({1e3 * pay.sampled[0]:.4g} g) fails.</p>")
        elif pay.first_failure_above is None:
            h.append(f"<p class='pass'>Every sampled payload passes, up to {1e3 * pay.pass_up_to:.4g} g "
                     "(the largest sampled).</p>")
        else:
            h.append(f"<p><b>Largest payload that still passes: {1e3 * pay.pass_up_to:.4g} g</b> (every sample "
                     f"up to it passes, whatever the other parameters); the first failure is at "
                     f"{1e3 * pay.first_failure_above:.4g} g.</p>")
    h.append("<h2>Pass rate per requirement</h2><table><tr><th>requirement</th><th>passed</th>"
             "<th>checked</th><th>rate</th><th>not checked</th></tr>")
    for r in s.requirements:
        h.append(f"<tr><td>{html.escape(r.name)}</td><td>{r.passed}</td><td>{r.evaluated}</td>"
                 f"<td>{100 * r.rate:.1f} %</td><td>{r.not_evaluated}</td></tr>")
    h.append("</table>")
    h.append("<h2>Boundaries</h2><p>For each varied parameter: every sample at or below <i>passes up to</i> "
             "passes whatever the other parameters; the first non-passing value above it; and the same "
             "from above.</p><table><tr><th>parameter</th><th>sampled range</th><th>passes up to</th>"
             "<th>first failure</th><th>passes down to</th><th>last failure</th></tr>")
    for b in s.boundaries:
        u = _unit(b.parameter)
        h.append(f"<tr><td>{html.escape(b.parameter)}{html.escape(u)}</td><td>{_fmt(b.sampled[0])} .. "
                 f"{_fmt(b.sampled[1])}</td><td>{_fmt(b.pass_up_to)}</td><td>{_fmt(b.first_failure_above)}</td>"
                 f"<td>{_fmt(b.pass_down_to)}</td><td>{_fmt(b.last_failure_below)}</td></tr>")
    h.append("</table>")
    if s.design_boundaries:
        h.append("<h3>Per design</h3><table><tr><th>design</th><th>parameter</th><th>passes up to</th>"
                 "<th>first failure</th></tr>")
        for label, bs in s.design_boundaries.items():
            for b in bs:
                h.append(f"<tr><td>{html.escape(label)}</td><td>{html.escape(b.parameter)}{html.escape(_unit(b.parameter))}"
                         f"</td><td>{_fmt(b.pass_up_to)}</td><td>{_fmt(b.first_failure_above)}</td></tr>")
        h.append("</table>")
    h.append(f"<h2>Worst {len(s.worst)} samples</h2><p>Failed first, then non-passing, then by least "
             "requirement margin. Each command re-runs the sample alone.</p>")
    for r in s.worst:
        status = "failed" if r["status"] == "failed" else ("pass" if r["passed"] else "fail")
        params = ", ".join(f"{k}{_unit(k)} = {_fmt(v)}" for k, v in r["params"].items())
        h.append(f"<h3>sample <code>{r['id']}</code>: <span class='{'pass' if status == 'pass' else 'fail'}'>"
                 f"{status}</span></h3><p>{html.escape(params)}</p>")
        if r["reason"]:
            h.append(f"<p>reason: {html.escape(r['reason'])}</p>")
        if r.get("warnings"):
            h.append("<p>warnings: " + "; ".join(html.escape(w) for w in r["warnings"]) + "</p>")
        checks = {k[5:]: v for k, v in r["metrics"].items() if k.startswith("pass.")}
        if checks:       # one requirement per row: as many rows as checks, never wider than the page
            h.append("<div class='table-wrap'><table><tr><th>requirement</th><th>result</th><th>value</th></tr>"
                     + "".join(f"<tr><td>{html.escape(k)}</td><td class='{'pass' if v else 'fail'}'>{_fmt(v)}</td>"
                               f"{_value_cell(r['metrics'].get('value.' + k), v, k)}</tr>" for k, v in checks.items())
                     + "</table></div>")
        for c in commands.get(r["id"], ()):
            h.append(f"<p><code>{html.escape(c)}</code></p>")
        files = (links or {}).get(r["id"], ())
        if files:
            h.append("<p>files: " + ", ".join(f"<a href='{html.escape(f)}'>{html.escape(f)}</a>" for f in files) + "</p>")
    if s.failures:
        h.append(f"<h2>Failed samples ({len(s.failures)})</h2><table><tr><th>id</th><th>parameters</th>"
                 "<th>reason</th></tr>")
        for r in s.failures:
            params = ", ".join(f"{k} = {_fmt(v)}" for k, v in r["params"].items())
            h.append(f"<tr><td><code>{r['id']}</code></td><td>{html.escape(params)}</td>"
                     f"<td>{html.escape(str(r['reason']))}</td></tr>")
        h.append("</table>")
    if figures and s.n_samples:
        h.append("<h2>Metric histograms</h2>" + _img(figure_png(histogram_figure(s)), "histograms"))
        for p in s.parameters:
            h.append(f"<h2>Metrics vs {html.escape(p)}</h2>" + _img(figure_png(scatter_figure(s, p)), p))
    h.append("</body></html>\n")
    return "\n".join(h)


def write_sweep_report(summary: SweepSummary, path: str | Path, *, header: Mapping[str, Any],
                       commands: Mapping[str, Sequence[str]], figures: bool = True,
                       links: Mapping[str, Sequence[str]] | None = None) -> Path:
    """Write :func:`render_sweep_report` to ``path`` (atomically)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(render_sweep_report(summary, header=header, commands=commands, figures=figures, links=links),
                   encoding="utf-8")
    os.replace(tmp, p)
    return p
