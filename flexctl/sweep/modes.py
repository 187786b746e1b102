"""A cheap sweep evaluation: the vibration frequencies of each sample's arm.

``flexctl sweep SWEEP.toml --evaluate flexctl.sweep.modes:evaluate`` tabulates how far the
first vibration modes move over the sampled plants (no controller, no requirement); the
benchmark uses it as a fixed-cost workload.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..params import ArmParams
from ..pipeline import ModelCache
from ..variation import apply_to_arm
from .samples import SweepSample

__all__ = ["ModesContext", "make_context", "evaluate", "N_MODES"]

#: vibration modes reported per sample
N_MODES = 4


@dataclass(frozen=True)
class ModesContext:
    """The nominal arm, its first vibration frequencies (Hz), shape (N_MODES,), and the cache of
    the modal models a worker computes (a sample that leaves the arm as it is reuses its model)."""

    arm: ArmParams
    nominal_hz: tuple[float, ...]
    models: ModelCache = field(default_factory=ModelCache, compare=False, repr=False)


def _frequencies(arm: ArmParams, cache: ModelCache | None = None) -> np.ndarray:
    from ..pipeline import modal_for

    modal = modal_for(arm, cache)
    return modal.frequencies_hz[modal.n_rigid:modal.n_rigid + N_MODES]


def make_context(sweep: Any) -> ModesContext:
    """Context of a sweep file: the arm of its (first) design and its frequencies."""
    from ..design import load_design

    arm = load_design(sweep.design).arm
    models = ModelCache()
    return ModesContext(arm=arm, nominal_hz=tuple(float(f) for f in _frequencies(arm, models)), models=models)


def evaluate(sample: SweepSample, context: ModesContext) -> dict[str, float]:
    """``f<k>_hz`` and ``f<k>_shift_pct`` (change from nominal, %) of vibration modes k = 1..4."""
    f = _frequencies(apply_to_arm(context.arm, sample.values), context.models)
    out: dict[str, float] = {}
    for k, (fk, f0) in enumerate(zip(f, context.nominal_hz), 1):
        out[f"f{k}_hz"] = float(fk)
        out[f"f{k}_shift_pct"] = 100.0 * (float(fk) / f0 - 1.0)
    return out
