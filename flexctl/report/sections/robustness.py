"""Controller-section blocks: robustness on the reduced design model and on the full linear plant.

Reads a :class:`flexctl.verification.robustness.RobustnessComparison`; computes nothing
(the decibel column is a unit conversion of the stored gain margin).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from .._section import Paragraph, Table

__all__ = ["robustness_blocks"]


def _db(gm: float) -> float | None:
    return 20.0 * math.log10(gm) if gm > 0 else None


def _hz(v: float) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


def robustness_blocks(rc: Any) -> tuple[list[Any], dict[str, Any]]:
    """The comparison table ``quantity | reduced model | full plant`` and its one-line explanation.

    Returns
    -------
    blocks : list of Paragraph and Table
    metrics : dict
        JSON-ready copy of ``rc`` (SI; degrees where the key says so).
    """
    red, full = rc.reduced, rc.full
    rows: list[tuple[Any, ...]] = [
        ("plant states", red.plant_states, full.plant_states),
        ("sampled-data closed loop", "stable" if red.closed_loop_stable else "UNSTABLE",
         "stable" if full.closed_loop_stable else "UNSTABLE"),
        ("spectral radius max|z| of the closed loop", red.spectral_radius, full.spectral_radius),
    ]
    if rc.norm_reduced is not None and rc.norm_full is not None:
        rows += [("closed-loop ||T_zw||_inf (weighted, scaled)", rc.norm_reduced.gamma, rc.norm_full.gamma),
                 ("frequency of the peak (Hz)", _hz(rc.norm_reduced.peak_hz), _hz(rc.norm_full.peak_hz))]
    for a, b in zip(red.loops, full.loops):
        rows += [(f"{a.loop}: gain margin (factor)", a.gain_margin, b.gain_margin),
                 (f"{a.loop}: gain margin (dB)", _db(a.gain_margin), _db(b.gain_margin)),
                 (f"{a.loop}: phase crossover (Hz)", _hz(a.phase_crossover_hz), _hz(b.phase_crossover_hz)),
                 (f"{a.loop}: phase margin (deg)", a.phase_margin_deg, b.phase_margin_deg),
                 (f"{a.loop}: gain crossover (Hz)", _hz(a.gain_crossover_hz), _hz(b.gain_crossover_hz)),
                 (f"{a.loop}: stability margin min|1+L|", a.stability_margin, b.stability_margin),
                 (f"{a.loop}: at (Hz)", _hz(a.stability_margin_hz), _hz(b.stability_margin_hz))]
    rows += [("MIMO margin min sigma_min(I+L)", red.mimo_margin, full.mimo_margin),
             ("MIMO margin at (Hz)", red.mimo_margin_hz, full.mimo_margin_hz),
             ("simultaneous gain factors, lower", red.disk_gain_margin[0], full.disk_gain_margin[0]),
             ("simultaneous gain factors, upper", red.disk_gain_margin[1], full.disk_gain_margin[1]),
             ("simultaneous phase margin (deg)", red.disk_phase_margin_deg, full.disk_phase_margin_deg)]
    text = (f"Robustness at the plant input, reduced model ({rc.reduced_model}) vs the full "
            f"{full.plant_states}-state linear plant: sampled-data loop as the harness runs it (plant ZOH at "
            f"dt = {red.dt:g} s, controller as run); loop-at-a-time gain, phase and stability margins with the "
            "other torque loop closed; the MIMO margin alpha = min over frequency of sigma_min(I + L) "
            "guarantees stability for simultaneous, independent gain changes in (1/(1+alpha), 1/(1-alpha)) "
            "or phase changes of +-2 asin(alpha/2) in every loop.  Margins only mean something for a stable "
            "closed loop (row 2).")
    if rc.norm_reduced is not None:
        text += ("  ||T_zw||_inf: the design's weighted generalized plant (same W1, W2, W3, scalings) closed with "
                 "the controller, continuous time, with the reduced model and with the full plant in its place"
                 + (f" (the design's gamma: {rc.gamma_design:.6g})" if rc.gamma_design is not None else "") + ".")
    if rc.notes:
        text += "  " + "; ".join(rc.notes) + "."
    blocks = [Paragraph(text),
              Table(("quantity", "reduced model", "full plant"), tuple(rows),
                    "Robustness: reduced design model vs full linear plant", "controller-robustness", ".4g")]
    metrics = _jsonable(dataclasses.asdict(rc))
    return blocks, metrics


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v
