"""Reduction section: the reduced model, kept modes or Hankel singular values, error norms."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._mpl import figure, legend_outside, to_png
from .._section import Figure, Paragraph, Section, Table

if TYPE_CHECKING:
    from ...reduction import ReductionResult
    from ...spec import DesignSpec

__all__ = ["section_reduction", "plot_hsv"]

_ERRORS = (("hinf_error", "||E||inf, whole frequency range", "output units / (N m)"),
           ("hinf_error_hz", "frequency of ||E||inf", "Hz"),
           ("hinf_error_rel", "||E||inf / ||G_flex||inf", "1"),
           ("band_error", "peak |E| in the band", "output units / (N m)"),
           ("band_error_hz", "frequency of the in-band peak", "Hz"),
           ("band_error_rel", "in-band peak / in-band peak of |G_flex|", "1"),
           ("flexible_norm", "||G_flex||inf", "output units / (N m)"),
           ("dc_error", "sigma_max(E(0))", "output units / (N m)"),
           ("rtol", "certified relative accuracy of the norms", "1"))


_RANKING = {"hinf": "the H-infinity norm of each mode's term",
            "band": "the peak of each mode's term inside the design band"}


def plot_hsv(hsv: np.ndarray, order_flex: int, title: str) -> bytes:
    """Bar plot of the Hankel singular values, kept ones highlighted."""
    with figure(height=3.2) as (fig, ax):
        k = np.arange(1, hsv.size + 1)
        ax.bar(k[:order_flex], hsv[:order_flex], color="C0", label="kept")
        ax.bar(k[order_flex:], hsv[order_flex:], color="C7", label="discarded")
        ax.set_yscale("log")
        ax.set_xlabel("index of the Hankel singular value")
        ax.set_ylabel("Hankel singular value (output units / (N m))")
        ax.set_title(title)
        legend_outside(ax)
        return to_png(fig)


def _error_rows(e: Any, label: str) -> list[tuple]:
    return [(f"{label}: {text}", float(getattr(e, key)), unit) for key, text, unit in _ERRORS]


def section_reduction(red: ReductionResult, spec: DesignSpec, figures: list | tuple = ()) -> Section:
    """The :class:`flexctl.reduction.ReductionResult` of a design.

    ``figures`` are extra :class:`Figure` objects the reduction stage drew.
    """
    summ = red.summary()
    rows: list[tuple] = [("method", red.method, ""), ("order (states)", int(red.order), ""),
                         ("rigid-body modes (kept exactly)", int(red.n_rigid), ""),
                         ("outputs", ", ".join(red.outputs), ""), ("inputs", ", ".join(red.inputs), ""),
                         ("band low", float(red.band_hz[0]), "Hz"), ("band high", float(red.band_hz[1]), "Hz")]
    status = "ok"
    if red.hinf_bound is not None:
        rows.append(("a priori bound 2 sum(discarded HSV)", float(red.hinf_bound), "output units / (N m)"))
    if red.errors is not None:
        rows += _error_rows(red.errors, "error")
    if red.hinf_bound is not None and red.errors is not None:
        ok = bool(red.errors.hinf_error <= red.hinf_bound * (1 + 2 * red.errors.rtol))
        rows.append(("measured ||E||inf <= bound", ok, ""))
        status = "pass" if ok else "fail"
    if red.static_correction is not None and red.static_correction.errors_uncorrected is not None:
        rows += _error_rows(red.static_correction.errors_uncorrected, "without static correction")
    blocks: list[Any] = [
        Paragraph(f"The {red.order}-state design model keeps the {red.n_rigid} rigid-body modes exactly"
                  + (f" and {len(red.kept_modes) - red.n_rigid} vibration modes ranked by {_RANKING.get(red.ranking_method, red.ranking_method)}"
                     if red.kept_modes is not None else "; the damped flexible part is balanced and truncated")
                  + f". Errors are those of E = G_flex - G_flex,reduced on the channels {', '.join(red.outputs)}"
                  " from tau1, tau2."),
        Table(("quantity", "value", "unit"), tuple(rows), "Reduction result", "reduction-result"),
    ]
    if red.ranking:
        blocks.append(Table(("rank", "mode index", "frequency (Hz)", "H-infinity norm of its term", "in band",
                             "kept"),
                            tuple((r.rank, r.index, r.frequency_hz, r.hinf_norm, "yes" if r.in_band else "no",
                                   "yes" if r.kept else "no") for r in red.ranking[:16]),
                            "Vibration-mode ranking (first 16)", "reduction-ranking",
                            summary="Vibration-mode ranking: which modes the reduction keeps (first 16)"))
    if red.hsv is not None:
        hsv = np.asarray(red.hsv, float)
        n_flex = red.order - 2 * red.n_rigid
        blocks.append(Table(("index", "Hankel singular value", "kept"),
                            tuple((i + 1, float(h), "yes" if i < n_flex else "no") for i, h in enumerate(hsv[:24])),
                            "Hankel singular values of the flexible part (first 24)", "reduction-hsv"))
        blocks.append(Figure("hsv", plot_hsv(hsv[:40], n_flex, f"Hankel singular values ({red.method})"),
                             "Hankel singular values of the flexible part"))
    blocks += list(figures)
    return Section("reduction", "Reduction", status, tuple(blocks), summ)
