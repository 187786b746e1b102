"""Figures of a sweep, drawn from a :class:`~flexctl.sweep.summary.SweepSummary` only.

Deterministic PNGs (no timestamps in the metadata), Agg backend.
"""
from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..variation import PARAMETERS  # noqa: E402
from .summary import SweepSummary  # noqa: E402

__all__ = ["histogram_figure", "scatter_figure", "figure_png", "write_figures"]

_PASS, _FAIL = "#2b8a3e", "#c92a2a"
_METADATA = {"Software": None}


def _grid(n: int) -> tuple[int, int]:
    cols = min(3, max(1, n))
    return int(math.ceil(n / cols)), cols


def _label(p: str) -> str:
    unit = PARAMETERS[p].unit
    return f"{p} ({unit})" if unit not in ("-", "") else p


def histogram_figure(summary: SweepSummary) -> plt.Figure:
    """One histogram per metric, passing and non-passing samples stacked."""
    names = summary.figure_metrics or ("(no metrics)",)
    rows, cols = _grid(len(names))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    ok = summary.columns["passed"]
    for ax, m in zip(axes.flat, names):
        x = summary.columns.get(f"metric.{m}", np.full(ok.shape, np.nan))
        good, bad = x[ok & np.isfinite(x)], x[~ok & np.isfinite(x)]
        if good.size + bad.size:
            ax.hist([good, bad], bins=20, stacked=True, color=[_PASS, _FAIL], label=["pass", "fail"])
        ax.set_title(m.removeprefix("value."), fontsize=9)
        ax.set_ylabel("samples")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    if axes.flat[0].get_legend_handles_labels()[0]:
        axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{summary.name}: metrics over {summary.n_samples} samples", fontsize=10)
    fig.tight_layout()
    return fig


def scatter_figure(summary: SweepSummary, parameter: str) -> plt.Figure:
    """Every metric against one varied parameter; passing green, non-passing red."""
    names = summary.figure_metrics or ("(no metrics)",)
    rows, cols = _grid(len(names))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    p = summary.columns[f"param.{parameter}"]
    ok = summary.columns["passed"]
    for ax, m in zip(axes.flat, names):
        y = summary.columns.get(f"metric.{m}", np.full(p.shape, np.nan))
        ax.scatter(p[ok], y[ok], s=12, color=_PASS, label="pass")
        ax.scatter(p[~ok], y[~ok], s=12, color=_FAIL, marker="x", label="fail")
        ax.set_xlabel(_label(parameter), fontsize=8)
        ax.set_title(m.removeprefix("value."), fontsize=9)
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    b = summary.boundary_of(parameter)
    if b is not None and b.pass_up_to is not None and b.first_failure_above is not None:
        for ax in list(axes.flat)[:len(names)]:
            ax.axvline(b.pass_up_to, color="0.4", lw=0.8, ls="--")
    if axes.flat[0].get_legend_handles_labels()[0]:
        axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{summary.name}: metrics vs {parameter}", fontsize=10)
    fig.tight_layout()
    return fig


def figure_png(fig: plt.Figure) -> bytes:
    """The figure as PNG bytes (deterministic); the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata=_METADATA)
    plt.close(fig)
    return buf.getvalue()


def write_figures(summary: SweepSummary, folder: str | Path) -> dict[str, Path]:
    """Write ``hist_metrics.png`` and ``scatter_<parameter>.png`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {"histograms": folder / "hist_metrics.png"}
    out["histograms"].write_bytes(figure_png(histogram_figure(summary)))
    for p in summary.parameters:
        out[f"scatter_{p}"] = folder / f"scatter_{p}.png"
        out[f"scatter_{p}"].write_bytes(figure_png(scatter_figure(summary, p)))
    return out
