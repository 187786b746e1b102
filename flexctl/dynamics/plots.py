"""Figures of open-loop simulations, drawn from :class:`SimulationSeries` (no computation here)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["SimulationSeries", "plot_simulation"]


@dataclass(frozen=True, eq=False)
class SimulationSeries:
    """One plant's time history in display units.

    Attributes
    ----------
    plant : str
        Label ("linear", "nonlinear").
    t : ndarray, shape (K,)
        Time (s).
    theta1_deg, alpha_deg : ndarray, shape (K,)
        Joint-1 angle and relative joint-2 angle (degrees).
    tip_deflection_mm : ndarray, shape (K,)
        Elastic tip deflection of link 2 (mm).
    tau : ndarray, shape (K, 2)
        Motor torques (N m).
    """

    plant: str
    t: np.ndarray
    theta1_deg: np.ndarray
    alpha_deg: np.ndarray
    tip_deflection_mm: np.ndarray
    tau: np.ndarray


def plot_simulation(series: list[SimulationSeries], out_dir: str | Path, title: str = "") -> list[Path]:
    """Write ``simulate_tip.png``, ``simulate_joints.png`` and ``simulate_torque.png`` to ``out_dir``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, axes, name: str) -> None:
        for a in axes:
            a.grid(True, alpha=0.3)
            a.legend()
        fig.tight_layout()
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110, metadata={"Software": None})
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for s in series:
        ax.plot(s.t, s.tip_deflection_mm, label=s.plant, lw=1)
    ax.set(xlabel="time (s)", ylabel="tip deflection (mm)", title=title)
    save(fig, [ax], "simulate_tip.png")

    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for s in series:
        axs[0].plot(s.t, s.theta1_deg, label=s.plant, lw=1)
        axs[1].plot(s.t, s.alpha_deg, label=s.plant, lw=1)
    axs[0].set(ylabel="theta1 (deg)", title=title)
    axs[1].set(xlabel="time (s)", ylabel="alpha (deg)")
    save(fig, axs, "simulate_joints.png")

    fig, ax = plt.subplots(figsize=(7, 3))
    s = series[0]
    ax.step(s.t, s.tau[:, 0], where="post", label="tau1")
    ax.step(s.t, s.tau[:, 1], where="post", label="tau2")
    ax.set(xlabel="time (s)", ylabel="torque (N m)", title=title)
    save(fig, [ax], "simulate_torque.png")
    return paths
