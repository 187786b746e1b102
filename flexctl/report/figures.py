"""Report figures drawn from stored results: the key response of the opening screen, pole and
mode maps in damping-vs-frequency coordinates, the H-infinity W3 figure, and the index page's
comparisons of designs.  Nothing here computes a result; the only arithmetic is unit
conversion and the continuous equivalent ``s = log(z) / dt`` of a discrete pole.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ._mpl import figure, legend_outside, to_png
from .sections.requirements import PLANT_LABEL

__all__ = ["PLANT_STYLE", "plot_key_response", "continuous_equivalent", "plot_mode_map",
           "plot_w3", "plot_design_overlay", "plot_limits_chart", "DAMPING_FLOOR"]

PLANT_STYLE = {"reduced": dict(color="C2", ls=":"), "linear": dict(color="C0", ls="--"),
               "nonlinear": dict(color="C3", ls="-")}

#: smallest damping ratio drawn on the log damping axis (smaller and negative ones sit on it, marked)
DAMPING_FLOOR = 1e-4


def plot_key_response(results: Mapping[str, Any], window: Sequence[float] | None,
                      limit_mm: float | None = None) -> bytes:
    """Tip deflection (mm) and tip tracking error (mm) on every plant, residual window shaded,
    the residual-vibration limit drawn in the window and each plant's settling time marked."""
    with figure(2, 1, width=7.6, height=4.9, sharex=True) as (fig, axes):
        ax_d, ax_e = axes
        w = window
        for ax in axes:
            if w:
                ax.axvspan(w[0], w[1], color="0.88", zorder=0)
        for p, r in results.items():
            ax_d.plot(r.t, 1e3 * r.tip_deflection, label=PLANT_LABEL[p], **PLANT_STYLE[p])
            ax_e.plot(r.t, 1e3 * r.tip_error, **PLANT_STYLE[p])
            ts = r.metrics.get("settling_time_s")
            if ts is not None:
                ax_e.axvline(ts, color=PLANT_STYLE[p]["color"], lw=0.7, ls="-.")
        handles, labels = ax_d.get_legend_handles_labels()
        from matplotlib.patches import Patch
        from matplotlib.lines import Line2D

        if w:
            handles.append(Patch(color="0.88"))
            labels.append(f"residual window {w[0]:g}-{w[1]:g} s")
        if limit_mm is not None and w:
            for sgn in (1, -1):
                ax_d.hlines(sgn * limit_mm, w[0], w[1], colors="k", lw=0.9, linestyles="--")
            handles.append(Line2D([], [], color="k", lw=0.9, ls="--"))
            labels.append(f"limit +-{limit_mm:g} mm")
        handles.append(Line2D([], [], color="0.3", lw=0.7, ls="-."))
        labels.append("settling time")
        ax_d.set_ylabel("elastic tip deflection (mm)")
        ax_e.set_ylabel("tip tracking error (mm)")
        ax_e.set_xlabel("time from the start of the motion (s)")
        ax_d.set_title("Tip deflection and tip tracking error on the three plants")
        legend_outside(ax_d, handles=handles, labels=labels, ncol=3, where="bottom")
        return to_png(fig)


def continuous_equivalent(poles: np.ndarray, dt: float | None) -> np.ndarray:
    """``s`` of each pole: itself for a continuous pole (``dt`` None), ``log(z)/dt`` on the
    principal branch (``|Im s| <= pi/dt``) for a discrete one."""
    p = np.asarray(poles, complex)
    if dt is None:
        return p
    with np.errstate(divide="ignore"):
        return np.log(np.where(p == 0, 1e-300, p)) / dt


def _damping(s: np.ndarray) -> np.ndarray:
    mag = np.abs(s)
    return np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)


def plot_mode_map(sets: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str,
                  nyquist_hz: float | None = None, marks: Sequence[tuple[float, str]] = ()) -> bytes:
    """Damping ratio (log) against natural frequency (Hz, log) of named mode sets.

    ``sets``: label -> (natural frequency in Hz, damping ratio).  Damping below
    :data:`DAMPING_FLOOR` (and negative, unstable, damping) is drawn on the floor in red.
    ``marks``: (frequency in Hz, label) vertical reference lines.
    """
    with figure(width=7.6, height=3.9) as (fig, ax):
        fmin, fmax = np.inf, 0.0
        for (name, (f, z)), marker in zip(sets.items(), "xo+sd^v"):
            f, z = np.asarray(f, float), np.asarray(z, float)
            f = np.maximum(f, 1e-3)
            fmin, fmax = min(fmin, float(f.min())), max(fmax, float(f.max()))
            ok = z >= DAMPING_FLOOR
            ax.plot(f[ok], z[ok], marker, ls="none", ms=6, mfc="none", label=f"{name} ({f.size})")
            if np.any(~ok):
                ax.plot(f[~ok], np.full((~ok).sum(), DAMPING_FLOOR), marker, ls="none", ms=7, color="C3",
                        label=f"{name}: damping below {DAMPING_FLOOR:g} or unstable")
        if nyquist_hz:
            ax.axvline(nyquist_hz, color="k", lw=0.8, ls="--", label=f"Nyquist frequency {nyquist_hz:g} Hz")
            fmax = max(fmax, nyquist_hz)
        for f0, lab in marks:
            ax.axvline(f0, color="0.5", lw=0.7, ls=":", label=lab)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(DAMPING_FLOOR / 2, 1.5)
        if np.isfinite(fmin):
            ax.set_xlim(fmin / 2, fmax * 2)
        ax.set_xlabel("natural frequency |s| / 2 pi (Hz)")
        ax.set_ylabel("damping ratio  -Re(s) / |s|")
        ax.set_title(title)
        legend_outside(ax)
        return to_png(fig)


def mode_map_sets(poles: Mapping[str, np.ndarray], dt: float | None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(natural frequency in Hz, damping) of each pole set, one per conjugate pair; discrete poles
    at ``z = 0`` (deadbeat) have no continuous equivalent and are left out."""
    out = {}
    for name, p in poles.items():
        p = np.asarray(p, complex)
        s = continuous_equivalent(p[p != 0] if dt is not None else p, dt)
        s = s[s.imag >= -1e-12 * np.maximum(np.abs(s), 1.0)]
        out[name] = (np.abs(s) / (2 * np.pi), _damping(s))
    return out


def plot_w3(curve: Mapping[str, Any], certificate: str, value: float | None, peak_hz: float | None,
            uncertainty: str) -> bytes:
    """The measured model error, the W3 bound fitted over it, and the robust-stability certificate."""
    f = np.asarray(curve["freq_hz"], float)
    err = np.asarray(curve["error"], float)
    bound = np.asarray(curve["bound"], float)
    what = ("additive error |G_full - G_reduced| on the torques" if uncertainty == "additive"
            else "multiplicative error of the measured outputs")
    with figure(1, 2, width=9.0, height=3.6) as (fig, (ax, ax2)):
        ax.loglog(f, err, "k-", lw=1.0, label=f"measured {what}")
        ax.loglog(f, bound, "C3--", lw=1.2, label=f"|W3|, order {curve.get('order', '?')} fit (the bound)")
        if peak_hz:
            ax.axvline(peak_hz, color="C0", lw=0.8, ls=":", label=f"peak of {certificate}: {peak_hz:.3g} Hz")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("error magnitude (1)" if uncertainty != "additive" else "error magnitude (output units / (N m))")
        ax.set_title("Model error and its bound W3")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), frameon=False)
        if value is not None:
            ax2.barh([0], [value], color="C2" if value < 1 else "C3", height=0.5)
            ax2.axvline(1.0, color="k", lw=1.0, ls="--")
            ax2.text(1.0, 0.4, " certified when below 1", fontsize=8, va="bottom")
            ax2.text(value, 0, f" {value:.3g}", va="center", fontsize=9)
            ax2.set_xlim(0, max(1.3, 1.25 * value))
        ax2.set_ylim(-0.8, 0.8)
        ax2.set_yticks([0])
        ax2.set_yticklabels([certificate])
        ax2.set_xlabel("H-infinity norm (1)")
        ax2.set_title("Robust-stability certificate (small gain)")
        return to_png(fig)


# ----------------------------------------------------------------------------- index page
def plot_design_overlay(series: Mapping[str, Mapping[str, Any]]) -> bytes:
    """Tip deflection and tip tracking error of every design on the full nonlinear plant."""
    with figure(2, 1, width=7.6, height=5.2, sharex=True) as (fig, (ax_d, ax_e)):
        windows = set()
        for i, (name, s) in enumerate(series.items()):
            style = dict(color=f"C{i % 10}", ls=("-", "--", "-.", ":")[(i // 10) % 4], lw=1.1)
            t = np.asarray(s["t"], float)
            ax_d.plot(t, np.asarray(s["tip_deflection_mm"], float), label=name, **style)
            ax_e.plot(t, np.asarray(s["tip_error_mm"], float), **style)
            if s.get("residual_window_s"):
                windows.add(tuple(s["residual_window_s"]))
        for w in windows:
            for ax in (ax_d, ax_e):
                ax.axvspan(w[0], w[1], color="0.9", zorder=0)
        ax_d.set_ylabel("elastic tip deflection (mm)")
        ax_e.set_ylabel("tip tracking error (mm)")
        ax_e.set_xlabel("time from the start of the motion (s)")
        ax_d.set_title("Every design on the full nonlinear plant (grey: residual window)")
        legend_outside(ax_d)
        return to_png(fig)


def plot_limits_chart(rows: Sequence[Mapping[str, Any]]) -> bytes:
    """Each design's nonlinear-plant value of each requirement as a fraction of its limit.

    ``rows``: ``{"design": name, "checks": [{key, label, value, limit, sense, passed}]}``.  A bar
    past 1 (or, for a minimum, below 1) misses the limit; a value that was never reached
    (a settling time) is drawn as a hatched bar at the right edge.
    """
    keys: list[tuple[str, str]] = []
    for r in rows:
        for c in r["checks"]:
            if (c["key"], c["label"]) not in keys:
                keys.append((c["key"], c["label"]))
    n_d = max(len(rows), 1)
    with figure(width=7.6, height=0.5 + 0.28 * n_d * max(len(keys), 1) + 0.3 * len(keys)) as (fig, ax):
        y = 0.0
        ticks, tick_labels = [], []
        cap = 3.0
        for key, label in keys:
            ys = []
            for i, r in enumerate(rows):
                c = next((c for c in r["checks"] if c["key"] == key), None)
                if c is None:
                    continue
                yy = y + i * 0.8 / n_d
                ys.append(yy)
                color = f"C{i % 10}"
                if c["value"] is None:
                    if c["passed"] is False:
                        ax.barh(yy, cap, height=0.7 / n_d, color="none", edgecolor="C3", hatch="//")
                        ax.text(cap, yy, " never reached", va="center", fontsize=7, color="C3")
                    continue
                v, lim = float(c["value"]), float(c["limit"])
                frac = v / lim if lim else math.inf
                shown = min(frac, cap)
                ax.barh(yy, shown, height=0.7 / n_d, color=color, label=r["design"] if key == keys[0][0] else None)
                mark = "ok" if c["passed"] else "MISSES"
                ax.text(shown, yy, f" {v:.3g} ({mark})", va="center", fontsize=7,
                        color="k" if c["passed"] else "C3")
            if ys:
                ticks.append(float(np.mean(ys)))
                tick_labels.append(label)
            y += 1.0
        ax.axvline(1.0, color="k", lw=1.0, ls="--")
        ax.set_yticks(ticks)
        ax.set_yticklabels(tick_labels, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, cap * 1.35)
        ax.set_xlabel("value / limit on the full nonlinear plant (dashed: the limit; a minimum is met above it)")
        ax.set_title("Key requirements against their limits")
        handles = [h for h in ax.get_legend_handles_labels()[0]]
        if handles:
            legend_outside(ax)
        return to_png(fig)
