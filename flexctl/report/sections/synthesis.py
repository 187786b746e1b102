"""Controller section: type, order, sample time, settings, gains or gamma, poles."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .._mpl import figure, to_png
from .._section import Figure, Paragraph, Section, Table
from ._generic import result_rows

__all__ = ["section_controller", "plot_poles"]

MAX_MATRIX = 40        # largest matrix (rows x cols) shown cell by cell


def _pole_arrays(info: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k, v in info.items():
        if "pole" in k and isinstance(v, (np.ndarray, list, tuple)) and np.ndim(v) == 1 and len(v) \
                and not isinstance(v[0], str):
            out[k] = np.asarray(v, complex)
    return out


def plot_poles(poles: Mapping[str, np.ndarray], domain: str) -> bytes:
    """Pole map of the named pole sets (s- or z-plane, as given)."""
    with figure(width=5.5, height=4.2) as (fig, ax):
        for (name, p), marker in zip(poles.items(), "xo+sd^v"):
            ax.plot(p.real, p.imag, marker, ls="none", ms=6, mfc="none", label=name.replace("_", " "))
        if domain.startswith("z"):
            th = np.linspace(0, 2 * np.pi, 361)
            ax.plot(np.cos(th), np.sin(th), "k-", lw=0.6, label="unit circle")
        else:
            ax.axvline(0.0, color="k", lw=0.6)
        ax.set_xlabel("real part")
        ax.set_ylabel("imaginary part")
        ax.set_title(f"Poles on the design model ({domain})")
        ax.legend(fontsize=7)
        return to_png(fig)


def section_controller(ctrl: Any, spec: Any, margins_note: str = "", robustness: Any = None) -> Section:
    """The synthesized :class:`~flexctl.synthesis.controller.Controller`.

    ``margins_note``: why the margins are missing ('' when shown).
    ``robustness``: :class:`flexctl.verification.robustness.RobustnessComparison` (or None): the
    reduced-vs-full table of margins (and, for H-infinity, closed-loop norms).
    """
    info = dict(ctrl.info)
    scalar_info = {k: v for k, v in info.items() if not isinstance(v, (np.ndarray, list, tuple, Mapping))}
    # wall times are shown in the run section only (the rest of the page is deterministic)
    shown = {k: v for k, v in scalar_info.items() if not k.endswith("time_s")}
    rows, _ = result_rows(shown)
    _, info_metrics = result_rows(scalar_info)
    head = [("type", ctrl.kind), ("sample time (s)", float(ctrl.dt)), ("order (states)", int(ctrl.order)),
            ("measurements", ", ".join(ctrl.measurements)),
            ("design model states", int(ctrl.design_model.nstates))]
    set_rows, set_metrics = result_rows(dict(ctrl.settings))
    blocks: list[Any] = [
        Paragraph(f"{ctrl.kind.upper()} controller designed on the {ctrl.design_model.nstates}-state reduced "
                  f"model, run sampled-data at {1.0 / ctrl.dt:g} Hz."),
        Table(("quantity", "value"), tuple(head + rows), "Controller summary", "controller-summary"),
        Table(("setting", "value"), tuple(set_rows), f"[{ctrl.kind}] settings", "controller-settings"),
    ]
    metrics: dict[str, Any] = {"kind": ctrl.kind, "dt": float(ctrl.dt), "order": int(ctrl.order),
                               "measurements": list(ctrl.measurements), **info_metrics,
                               "settings": set_metrics}
    for k, v in info.items():
        a = np.asarray(v) if isinstance(v, (np.ndarray, list, tuple)) else None
        if a is None or a.ndim != 2 or a.size > MAX_MATRIX or not np.isrealobj(a):
            continue
        cols = ("row", *[str(j + 1) for j in range(a.shape[1])])
        blocks.append(Table(cols, tuple((i + 1, *map(float, a[i])) for i in range(a.shape[0])),
                            f"{k} ({a.shape[0]} x {a.shape[1]})", f"controller-{k}", ".4g"))
        metrics[k] = a.tolist()
    if margins_note:
        blocks.append(Paragraph(f"Loop margins {margins_note}."))
    if robustness is not None:
        from .robustness import robustness_blocks

        rb, metrics["robustness"] = robustness_blocks(robustness)
        blocks.extend(rb)
    poles = _pole_arrays(info)
    domain = str(info.get("pole_domain", "s"))
    for k, p in poles.items():
        blocks.append(Table(("pole", "real part", "imaginary part", "modulus"),
                            tuple((i + 1, float(z.real), float(z.imag), float(abs(z))) for i, z in enumerate(p)),
                            f"{k.replace('_', ' ')} ({domain})", f"controller-{k}", ".6g"))
        metrics[k] = {"real": p.real.tolist(), "imag": p.imag.tolist()}
    if poles:
        blocks.append(Figure("poles", plot_poles(poles, domain), f"Poles on the design model ({domain})"))
    return Section("synthesis", "Controller", "ok", tuple(blocks), metrics)
