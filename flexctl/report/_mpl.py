"""Deterministic matplotlib set-up: Agg backend, fixed style, PNG without metadata.

The same figure object gives the same PNG bytes on every run: no timestamps, no
software version in the metadata, a fixed SVG hash salt, fixed size and dpi.
"""
from __future__ import annotations

import io
from contextlib import contextmanager
from typing import Iterator

import matplotlib

matplotlib.use("Agg", force=True)

import matplotlib.pyplot as plt  # noqa: E402

from .._figures import save_png  # noqa: E402

__all__ = ["STYLE", "figure", "to_png", "legend_outside"]

#: rcParams used for every report figure.
STYLE = {
    "svg.hashsalt": "flexctl",
    "figure.dpi": 100,
    "savefig.dpi": 100,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.2,
    "figure.autolayout": False,
    "path.simplify": True,
}

#: margin (inches) around the drawn content of a saved figure
PAD_INCHES = 0.08


@contextmanager
def figure(nrows: int = 1, ncols: int = 1, *, width: float = 7.0, height: float = 3.6,
           sharex: bool = False) -> Iterator[tuple[plt.Figure, object]]:
    """A figure with the report style; closed on exit.

    Yields ``(fig, axes)`` as :func:`matplotlib.pyplot.subplots` returns them
    (sizes in inches).
    """
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width, height), sharex=sharex, squeeze=True)
        try:
            yield fig, axes
        finally:
            plt.close(fig)


def legend_outside(ax, *, ncol: int = 1, handles=None, labels=None, where: str = "right"):
    """A legend beside the axes (``where="right"``), above them (``"top"``) or under the whole figure
    (``"bottom"``), never over the data."""
    kw = {} if handles is None else {"handles": handles, "labels": labels}
    if where == "bottom":       # under the figure, below the x label (kept by to_png's tight bounding box)
        fig = ax.figure
        return fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, fontsize=7, frameon=False, **kw)
    if where == "top":
        return ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.02, 1.0, 0.2), mode="expand", ncol=ncol,
                         fontsize=7, borderaxespad=0.0, frameon=False, **kw)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=ncol, fontsize=7, borderaxespad=0.0,
                     frameon=False, **kw)


def to_png(fig: plt.Figure) -> bytes:
    """The figure as PNG bytes, deterministic (no metadata, tight layout; legends placed outside
    the axes are kept inside the image).

    Laid out once (``tight_layout``) and saved by :func:`flexctl._figures.save_png` cropped to the
    tight bounding box of everything drawn (legends outside the axes included) padded by
    :data:`PAD_INCHES`, rendered once: the image ``savefig(bbox_inches="tight")`` gives.
    """
    buf = io.BytesIO()
    with plt.rc_context(STYLE):
        fig.tight_layout()
        save_png(fig, buf, dpi=STYLE["savefig.dpi"], pad_inches=PAD_INCHES)
    return buf.getvalue()
