"""``reports/index.html`` and ``reports/summary.json``: every design side by side.

Rebuilt from the ``metrics.json`` of every report folder under the reports folder,
so a run on one design keeps the others in the comparison.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._json import to_jsonable
from ..spec import REQUIREMENT_TEXT
from .atomic import atomic_write_text
from .html import render_index
from .sections.requirements import PLANT_LABEL

if TYPE_CHECKING:
    from .cache import Cache

__all__ = ["write_summary", "collect_summary", "SUMMARY_COLUMNS", "COMPARED_ON", "REQUIREMENT_COLUMNS"]

#: requirement key -> the plant on which the index page compares the designs' values of it
COMPARED_ON = {"residual_vibration_mm": "nonlinear", "settling_time": "nonlinear", "max_tip_error_mm": "nonlinear",
               "max_torque_fraction": "nonlinear", "min_damping": "linear"}

#: column of the comparison table (a key of each report's ``summary`` block) -> the requirement
#: it shows, on its :data:`COMPARED_ON` plant
REQUIREMENT_COLUMNS = {"residual_vibration_mm": "residual_vibration_mm", "settling_time_s": "settling_time",
                       "peak_torque_fraction": "max_torque_fraction", "min_damping": "min_damping"}


def requirement_heading(key: str) -> str:
    """Heading of a requirement's column: its words, the plant, the unit (``(mm)``; none for a ratio)."""
    t = REQUIREMENT_TEXT[key]
    unit = f" ({t.unit})" if t.unit not in ("", "1") else ""
    return f"{t.short}, {PLANT_LABEL[COMPARED_ON[key]]}{unit}"


#: (key, heading, format) of the comparison table; keys of each report's ``summary`` block.
SUMMARY_COLUMNS = (
    ("name", "design", ""),
    ("status", "status", ""),
    ("controller", "controller", ""),
    ("plant", "plant", ""),
    ("requirements_met", "requirements met", ""),
    *((col, requirement_heading(key), ".4g") for col, key in REQUIREMENT_COLUMNS.items()),
    ("synthesis_time_s", "synthesis time (s)", ".3g"),
    ("solve_time_s", "controller solve time per sample, max (s)", ".3g"),
    ("outcome", "outcome (against [design] expected)", ""),
    ("robust.pass_fraction", "robust: fraction of scenarios meeting every requirement (least over plants)", ".3g"),
    ("robust.stable_fraction", "robust: fraction of scenarios with a stable full linear loop", ".3g"),
    ("robust.worst", "robust: worst scenario per requirement (scenario K, value)", ""),
    ("stress.pass_fraction", "harder [stress] set, reported: fraction of scenarios meeting every requirement "
     "(least over plants; nonlinear: its worst scenarios)", ".3g"),
    ("stress.stable_fraction", "harder [stress] set, reported: fraction of scenarios with a stable full linear loop",
     ".3g"),
    ("run_date", "run (UTC)", ""),
    ("commit", "flexctl commit", ""),
)


def worst_text(worst: dict | None) -> str | None:
    """One cell: ``requirement: K value unit`` of the worst scenario of each requirement."""
    if not worst:
        return None
    def val(w: dict) -> str:
        return "not measured" if w.get("value") is None else f"{w['value']:.4g} {w.get('unit', '')}".strip()
    return "; ".join(f"{name}: {w['scenario']} {val(w)}" + ("" if w.get("passed") else " (fails)")
                     for name, w in worst.items())


def collect_summary(out_dir: str | Path) -> list[dict[str, Any]]:
    """One row per finished report folder (a readable ``metrics.json``), sorted by name; hidden
    folders (a report being written, ``.<name>.tmp-*``, or any other) are not reports."""
    rows = []
    for p in sorted(Path(out_dir).glob("*/metrics.json")):
        if p.parent.name.startswith("."):
            continue
        try:
            m = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        row = {k: None for k, _, _ in SUMMARY_COLUMNS}
        row.update(m.get("summary", {}))
        robust = row.get("robust") or {}
        row["robust.pass_fraction"] = robust.get("pass_fraction")
        row["robust.stable_fraction"] = robust.get("stable_fraction")
        row["robust.worst"] = worst_text(robust.get("worst"))
        stress = row.get("stress") or {}
        row["stress.pass_fraction"] = stress.get("pass_fraction")
        row["stress.stable_fraction"] = stress.get("stable_fraction")
        row.update(name=m.get("design", p.parent.name), status=m.get("status"), folder=p.parent.name,
                   verdict=m.get("verdict"),
                   run_date=m.get("sections", {}).get("run", {}).get("metrics", {}).get("date_utc"),
                   commit=m.get("sections", {}).get("inputs", {}).get("metrics", {}).get("git_commit"))
        rows.append(row)
    return rows


def write_summary(out_dir: str | Path, cache: Cache | None = None) -> list[dict[str, Any]]:
    """Write ``index.html`` and ``summary.json`` in ``out_dir`` (atomically); returns the rows.

    ``cache``: where the index page's figures are kept, keyed by what they are drawn from and
    the code that draws them (default: drawn every time)."""
    rows = collect_summary(out_dir)
    notes = ("Requirement values are those measured on the full nonlinear plant unless stated; each design's "
             "page has every plant. Synthesis and solve times are wall times on the machine that ran them.",)
    from .figures_index import index_extras

    display, figures, header = index_extras(out_dir, rows, {k: f for k, _, f in SUMMARY_COLUMNS}, cache)
    notes += ("The status word links to each design's verdict; a requirement value is red where it misses its "
              "limit, and a settling time that was never reached reads 'never settled'.",)
    atomic_write_text(Path(out_dir) / "index.html", render_index(display, SUMMARY_COLUMNS, notes, figures, header))
    atomic_write_text(Path(out_dir) / "summary.json",
                      json.dumps(to_jsonable({"designs": rows}), indent=2) + "\n")
    return rows
