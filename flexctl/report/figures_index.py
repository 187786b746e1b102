"""The index page's comparison of designs, read from each report folder: the cells of the table
(a value coloured by its requirement, a settling time that was never reached in words), the
overlaid nonlinear-plant responses (``series.json``) and the chart of key metrics against their
limits (``metrics.json``).  Reads files; computes nothing.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from ..spec import REQUIREMENT_TEXT
from ._section import Figure
from .sections.requirements import measured_cell
from .summary import COMPARED_ON, REQUIREMENT_COLUMNS

if TYPE_CHECKING:
    from .cache import Cache

__all__ = ["index_extras", "CHART_CHECKS", "COLUMN_CHECKS"]

#: requirement key -> (label of the limits chart, plant it is read on): the requirements a reviewer
#: compares designs on (:data:`~flexctl.report.summary.COMPARED_ON`)
CHART_CHECKS = {k: (REQUIREMENT_TEXT[k].short + (" (linear plant)" if p == "linear" else ""), p)
                for k, p in COMPARED_ON.items()}

#: summary column -> (requirement key, plant whose verdict colours it)
COLUMN_CHECKS = {col: (k, COMPARED_ON[k]) for col, k in REQUIREMENT_COLUMNS.items()}


def _read(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _checks(metrics: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    req = metrics.get("sections", {}).get("requirements", {}).get("metrics", {})
    return {c["key"]: c for c in req.get("checks", []) or []}


def _drawn(cache: Cache | None, plot: str, data: Any) -> bytes:
    """``flexctl.report.figures.<plot>(data)``, through ``cache`` when given (keyed by ``data`` and
    the code of the plot function; matplotlib is loaded only to draw)."""
    def draw() -> bytes:
        from . import figures

        return getattr(figures, plot)(data)

    if cache is None:
        return draw()
    return cache.get_or_compute(f"index-{plot}", data, draw, f"{__package__}.figures:{plot}")[0]


def index_extras(out_dir: str | Path, rows: Sequence[Mapping[str, Any]], formats: Mapping[str, str],
                 cache: Cache | None = None) -> tuple[list[dict[str, Any]], list[Figure], str]:
    """``(display rows, figures, header line)`` of the index page.

    ``formats``: column key -> float format of the summary table; ``cache``: where the figures
    are kept (:func:`_drawn`; default: drawn every time).
    """
    out = Path(out_dir)
    display, series, chart = [], {}, []
    dates, commits = set(), set()
    for r in rows:
        m = _read(out / r["folder"] / "metrics.json") or {}
        checks = _checks(m)
        d = dict(r)
        for col, (key, plant) in COLUMN_CHECKS.items():
            c = checks.get(key)
            if c is not None and plant in c.get("passed", {}):
                d[col] = measured_cell(key, r.get(col), c["passed"][plant], formats.get(col, ".4g") or ".4g",
                                        c.get("limit"))
        display.append(d)
        s = _read(out / r["folder"] / "series.json")
        if s:
            series[r["name"]] = s
        chart.append({"design": r["name"], "checks": [
            {"key": k, "label": CHART_CHECKS[k][0], "value": c["measured"].get(CHART_CHECKS[k][1]),
             "limit": c["limit"], "passed": c["passed"].get(CHART_CHECKS[k][1])}
            for k, c in checks.items() if k in CHART_CHECKS and c.get("limit")]})
        run = m.get("sections", {}).get("run", {}).get("metrics", {})
        if run.get("date_utc"):
            dates.add(run["date_utc"])
        commit = m.get("sections", {}).get("inputs", {}).get("metrics", {}).get("git_commit")
        if commit:
            commits.add(commit)
    figures = []
    if series:
        figures.append(Figure("overlay", _drawn(cache, "plot_design_overlay", series),
                              "Every design's elastic tip deflection and tip tracking error on the full nonlinear "
                              "plant, the same maneuver where the designs share it (grey: residual window).",
                              alt="tip responses of every design on the full nonlinear plant"))
    if any(c["checks"] for c in chart):
        figures.append(Figure("limits", _drawn(cache, "plot_limits_chart", chart),
                              "Each design's measured value of each key requirement divided by its limit (full "
                              "nonlinear plant; least damping on the full linear plant). Past the dashed line a "
                              "maximum is missed; a minimum (damping) must reach it.",
                              alt="key metrics of every design against their limits"))
    header = []
    if dates:
        header.append("reports run " + (min(dates) if len(dates) == 1 else f"{min(dates)} to {max(dates)}"))
    if commits:
        header.append("flexctl commit " + ", ".join(sorted(commits)))
    return display, figures, "; ".join(header) + ("." if header else "")

