"""Mesh convergence study (paper section III.D, Figs. 4-6).

For each element count: the first vibration frequencies, the receptance G31
(torque 1 to tip displacement) on a frequency grid, and the open-loop tip response
to the paper's pulse (0.01 N m for 0.1 s on torque 1).

Criterion (stated in the result): the recommended element count is the smallest
mesh ``n`` of the sweep such that, from ``n`` to the next mesh of the sweep,

* each of the first ``n_freqs`` vibration frequencies changes by less than
  ``freq_tol`` (relative; default 0.1 %), and
* the G31 magnitude on a log grid of the band (default 0.5-50 Hz) changes by less than
  ``db_tol`` (default 0.5 dB), away from resonances: grid points within
  ``notch`` (default 2 %) of a resonance of either mesh are left out, because with
  zeta = 0.002 a 0.1 % frequency shift moves a peak's flank by several dB;

and both conditions hold for every larger mesh of the sweep as well.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .._validate import count_argument
from ..params import ArmParams
from .fe import build_fe_model
from .modal import ModalModel, frequency_response, modal_analysis

__all__ = ["ConvergenceStudy", "convergence_study", "pulse_response", "DEFAULT_ELEMENTS",
           "PAPER_PULSE_ELEMENTS"]

DEFAULT_ELEMENTS = (2, 3, 4, 5, 6, 7, 8, 9, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100)
PAPER_PULSE_ELEMENTS = (4, 6, 10, 40, 50, 100)


@dataclass(frozen=True, eq=False)
class ConvergenceStudy:
    """Result of :func:`convergence_study`.

    Attributes
    ----------
    elements : ndarray of int, shape (m,)
        Element counts per link, ascending.
    frequencies_hz : ndarray, shape (m, n_freqs)
        First vibration frequencies per mesh.
    freq_change : ndarray, shape (m - 1, n_freqs)
        Relative change of each frequency from mesh i to mesh i+1.
    grid_hz : ndarray, shape (nf,)
        Frequency grid of the G31 magnitude.
    g31_db : ndarray, shape (m, nf)
        |G31| in dB (m/(N m)) per mesh.
    g31_change_db : ndarray, shape (m - 1,)
        Max |dB| change of G31 to the next mesh, off resonance.
    recommended : int or None
        Recommended elements per link (None if the sweep never converges).
    criterion : str
        The criterion in words, with its thresholds.
    reason : str
        How the recommendation was reached.
    wide_grid_hz, g31_wide_db : ndarray
        A wider grid (0.1-200 Hz) and |G31| on it per mesh, for the Bode figures.
    pulse_t : ndarray, shape (nt,)
        Time (s) of the pulse responses.
    pulse_tip : dict[int, ndarray]
        Tip displacement (m) for the pulse, per element count.
    """

    elements: np.ndarray
    frequencies_hz: np.ndarray
    freq_change: np.ndarray
    grid_hz: np.ndarray
    g31_db: np.ndarray
    g31_change_db: np.ndarray
    recommended: int | None
    criterion: str
    reason: str
    freq_tol: float
    db_tol: float
    wide_grid_hz: np.ndarray
    g31_wide_db: np.ndarray
    pulse_t: np.ndarray
    pulse_tip: dict

    def table(self) -> list[dict]:
        """Rows (elements, dof, frequencies, changes) for reports and JSON."""
        rows = []
        for i, n in enumerate(self.elements):
            rows.append({
                "elements_per_link": int(n), "dof": int(4 * (n + 1) - 2),
                "frequencies_hz": self.frequencies_hz[i].tolist(),
                "max_freq_change_to_next": float(np.max(np.abs(self.freq_change[i]))) if i < len(self.elements) - 1 else None,
                "g31_change_db_to_next": float(self.g31_change_db[i]) if i < len(self.elements) - 1 else None,
            })
        return rows


def pulse_response(modal: ModalModel, t: np.ndarray, amplitude: float = 0.01, width: float = 0.1,
                   input_index: int = 0, output: str = "tip") -> np.ndarray:
    """Exact response of one output to a rectangular torque pulse (modal superposition).

    Parameters
    ----------
    modal : ModalModel
    t : ndarray, shape (nt,)
        Times (s), starting at the pulse onset t = 0.
    amplitude : float
        Pulse torque (N m).
    width : float
        Pulse duration (s).

    Returns
    -------
    ndarray, shape (nt,)
        The output (m or rad) for zero initial conditions.
    """
    t = np.asarray(t, float)
    w = modal.omega
    z = modal.zeta
    gain = modal.Omega((output,))[0] * modal.f[:, input_index] * amplitude      # (m,)

    def step(tt: np.ndarray) -> np.ndarray:
        tt = np.maximum(tt, 0.0)[None, :]
        out = np.empty((w.shape[0], tt.shape[1]))
        rigid = w == 0
        out[rigid] = 0.5 * tt**2
        wf = w[~rigid][:, None]
        wd = wf * np.sqrt(1 - z**2)
        env = np.exp(-z * wf * tt)
        out[~rigid] = (1 - env * (np.cos(wd * tt) + z * wf / wd * np.sin(wd * tt))) / wf**2
        return out

    return gain @ (step(t) - step(t - width))


def _resonance_mask(grid: np.ndarray, f_a: np.ndarray, f_b: np.ndarray, notch: float) -> np.ndarray:
    res = np.concatenate([f_a, f_b])
    res = res[res > 0]
    near = np.any(np.abs(grid[:, None] - res[None, :]) <= notch * res[None, :], axis=1)
    return ~near


def convergence_study(params: ArmParams, elements: Sequence[int] = DEFAULT_ELEMENTS, *,
                      mass: str | None = None, n_freqs: int = 4, freq_tol: float = 1e-3,
                      db_tol: float = 0.5, band_hz: tuple[float, float] = (0.5, 50.0),
                      notch: float = 0.02, n_grid: int = 600,
                      pulse_elements: Sequence[int] = PAPER_PULSE_ELEMENTS,
                      pulse_duration: float = 1.0, pulse_dt: float = 1e-3,
                      on_mesh: Callable[[int, int], None] | None = None) -> ConvergenceStudy:
    """Sweep element counts per link and recommend one (criterion in the module docstring).

    ``on_mesh(done, total)`` is called after each mesh's modal analysis (a progress bar).

    Returns
    -------
    ConvergenceStudy
    """
    els = np.array(sorted(set(count_argument("elements", e) for e in elements)))
    if els.size < 2 or els[0] < 1:
        raise ValueError(f"elements={list(elements)}: need at least two element counts >= 1")
    grid = np.geomspace(band_hz[0], band_hz[1], n_grid)
    wide_grid = np.geomspace(0.1, 200.0, 1200)
    pulse_set = set(count_argument("pulse_elements", e) for e in pulse_elements) | set(els.tolist())
    pulse_t = np.arange(0.0, pulse_duration + 0.5 * pulse_dt, pulse_dt)

    freqs, g31, g31_wide, pulses = [], [], [], {}
    for done, n in enumerate(sorted(pulse_set), 1):
        modal = modal_analysis(build_fe_model(params, n, mass=mass))
        if on_mesh is not None:
            on_mesh(done, len(pulse_set))
        if n in pulse_elements:
            pulses[n] = pulse_response(modal, pulse_t)
        if n not in els:
            continue
        vib = modal.frequencies_hz[modal.n_rigid:]
        f = np.full(n_freqs, np.nan)
        f[: min(n_freqs, vib.size)] = vib[:n_freqs]
        freqs.append(f)
        G = frequency_response(modal, np.concatenate([grid, wide_grid]), outputs=("tip",))[0, 0]
        g31.append(20 * np.log10(np.abs(G[:n_grid])))
        g31_wide.append(20 * np.log10(np.abs(G[n_grid:])))
    F = np.vstack(freqs)
    G31 = np.vstack(g31)
    dF = (F[1:] - F[:-1]) / F[1:]
    dG = np.empty(len(els) - 1)
    for i in range(len(els) - 1):
        mask = _resonance_mask(grid, F[i], F[i + 1], notch)
        dG[i] = np.max(np.abs(G31[i + 1, mask] - G31[i, mask])) if mask.any() else np.inf
    ok = np.all(np.abs(np.nan_to_num(dF, nan=np.inf)) < freq_tol, axis=1) & (dG < db_tol)
    recommended, reason = None, ""
    for i in range(len(ok)):
        if ok[i:].all():
            recommended = int(els[i])
            reason = (f"{recommended} elements per link is the smallest mesh from which every step of the "
                      f"sweep changes the first {n_freqs} vibration frequencies by less than "
                      f"{100 * freq_tol:g} % (here at most {100 * np.max(np.abs(dF[i])):.3f} % to "
                      f"{int(els[i + 1])}) and |G31| in {band_hz[0]:g}-{band_hz[1]:g} Hz by less than "
                      f"{db_tol:g} dB (here {dG[i]:.3f} dB)")
            if i > 0:
                reason += (f"; {int(els[i - 1])} elements fails (frequency change "
                           f"{100 * np.max(np.abs(dF[i - 1])):.3f} %, G31 change {dG[i - 1]:.3f} dB)")
            break
    if recommended is None:
        reason = "no mesh of the sweep meets the criterion; extend the sweep"
    criterion = (f"first {n_freqs} vibration frequencies change < {100 * freq_tol:g} % and |G31| "
                 f"({band_hz[0]:g}-{band_hz[1]:g} Hz, points within {100 * notch:g} % of a resonance "
                 f"left out) changes < {db_tol:g} dB to the next mesh, for this and every finer mesh")
    return ConvergenceStudy(elements=els, frequencies_hz=F, freq_change=dF, grid_hz=grid, g31_db=G31,
                            g31_change_db=dG, recommended=recommended, criterion=criterion,
                            reason=reason, freq_tol=freq_tol, db_tol=db_tol, wide_grid_hz=wide_grid,
                            g31_wide_db=np.vstack(g31_wide), pulse_t=pulse_t,
                            pulse_tip=pulses)
