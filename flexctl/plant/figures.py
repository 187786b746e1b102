"""Figures of the plant stage, drawn only from result objects (no computation here)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .._figures import save_png  # noqa: E402
from .convergence import ConvergenceStudy  # noqa: E402

__all__ = ["convergence_figures", "save_figure"]


#: resolution of the plant and reduction figures (dots per inch)
DPI = 110


def save_figure(fig, path: Path) -> Path:
    """Save as a PNG at :data:`DPI`, cropped to what is drawn, deterministic (no timestamps or
    software metadata; :func:`flexctl._figures.save_png`), and close."""
    try:
        save_png(fig, path, dpi=DPI)
    finally:
        plt.close(fig)
    return path


def _bode(study: ConvergenceStudy, chosen: list[int], title: str, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    for n in chosen:
        i = int(list(study.elements).index(n))
        ax.semilogx(study.wide_grid_hz, study.g31_wide_db[i], lw=1.0, label=f"{n} elements")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|tip displacement / joint-1 torque| (dB re 1 m/(N m))")
    ax.set_title(title)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    return save_figure(fig, path)


def convergence_figures(study: ConvergenceStudy, out_dir: str | Path) -> list[Path]:
    """The paper's Figs. 4-6 plus the frequency-change plot; returns the PNG paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    els = list(study.elements)
    paths = []
    low = [n for n in els if 2 <= n <= 10 and n % 2 == 0]
    high = [n for n in els if 20 <= n <= 70]
    if low:
        paths.append(_bode(study, low, "Tip response to joint-1 torque (G31), coarse meshes (paper Fig. 5)",
                           out / "g31_coarse.png"))
    if high:
        paths.append(_bode(study, high, "Tip response to joint-1 torque (G31), fine meshes (paper Fig. 6)",
                           out / "g31_fine.png"))
    if study.pulse_tip:
        fig, ax = plt.subplots(figsize=(7, 4))
        for n, y in sorted(study.pulse_tip.items()):
            ax.plot(study.pulse_t, 1e3 * y, lw=1.0, label=f"{n} elements")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tip displacement (mm)")
        ax.set_title("Tip response to a 0.01 N m, 0.1 s pulse of the joint-1 torque (paper Fig. 4)")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
        paths.append(save_figure(fig, out / "pulse_convergence.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    for k in range(study.freq_change.shape[1]):
        ax.loglog(study.elements[:-1], 100 * abs(study.freq_change[:, k]), "o-", ms=3, label=f"vibration mode {k + 1}")
    ax.axhline(100 * study.freq_tol, color="k", ls="--", lw=0.8, label="criterion")
    if study.recommended:
        ax.axvline(study.recommended, color="r", ls=":", lw=1.0, label=f"recommended: {study.recommended}")
    ax.set_xlabel("elements per link")
    ax.set_ylabel("frequency change to the next finer mesh (%)")
    ax.set_title("Convergence of the first vibration frequencies with the mesh")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    paths.append(save_figure(fig, out / "frequency_convergence.png"))
    return paths
