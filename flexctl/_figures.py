"""The one way a figure is saved: a deterministic PNG cropped to what is drawn, rendered once.

``savefig(bbox_inches="tight")`` draws a figure twice: once, without rendering, to run its layout
engine and place its text, then again to render the image cropped to the tight bounding box.
:func:`save_png` runs the layout engine itself, removes it, measures the tight bounding box at the
saving dpi and passes that box to ``savefig``, which then renders the figure once: the PNG
``savefig(bbox_inches="tight")`` gives (same size, pixels and bytes) without its first draw.

The PNG holds no software version or timestamp, so the same figure gives the same bytes on every
run.  Only matplotlib is imported here (the figure's canvas must be an Agg one), so every layer of
the package can save its figures with it.
"""
from __future__ import annotations

from typing import IO

import matplotlib as mpl

__all__ = ["save_png"]

#: no "Software" entry (matplotlib's version) in the PNG, so the bytes depend on the figure alone
PNG_METADATA = {"Software": None}


def save_png(fig, target: str | IO[bytes], *, dpi: float, pad_inches: float | None = None) -> None:
    """Write ``fig`` as a PNG to ``target`` (a path or a binary file object) at ``dpi``, cropped to
    the tight bounding box of everything drawn (legends outside the axes included) padded by
    ``pad_inches`` (default :rc:`savefig.pad_inches`, as ``savefig``).

    The figure's layout engine, if it has one (e.g. ``layout="constrained"``), lays it out once at
    ``dpi`` and is then removed from the figure; the figure is rendered once.
    """
    pad = mpl.rcParams["savefig.pad_inches"] if pad_inches is None else pad_inches
    dpi0 = fig.dpi
    fig.dpi = dpi                           # lay out and measure at the dpi the image is rendered at
    try:
        engine = fig.get_layout_engine()
        if engine is not None:
            engine.execute(fig)
        with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)     # laid out: nothing for savefig to lay out again
        box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(pad)
        fig.savefig(target, format="png", dpi=dpi, bbox_inches=box, metadata=PNG_METADATA)
    finally:
        fig.dpi = dpi0
