"""The data behind the reduction figures (paper Figs. 7-10, HSV bars), computed once.

:func:`reduction_curves` evaluates everything the figures draw: exact modal-sum
frequency responses on a log grid refined at every resonance, and exact pulse
responses (closed-form step responses of each mode).  The plotting module only
draws these arrays.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..lti.resolvent import resolvent_solve
from ..plant.modal import ModalModel, frequency_response
from ._result import ReductionResult

__all__ = ["ReductionCurves", "reduction_curves", "pulse_response", "frequency_grid"]


@dataclass(frozen=True, eq=False)
class ReductionCurves:
    """Arrays for the reduction figures of one channel ``output <- input``.

    Attributes
    ----------
    output, input : str
    freqs_hz : ndarray, shape (nf,)
    full_db : ndarray, shape (nf,)
        ``20 log10 |G(j 2 pi f)|`` of the full plant (dB re 1 output unit per N m).
    mode_hz : ndarray, shape (k,)
        Frequencies of the first k vibration modes.
    rigid_plus_mode_db : ndarray, shape (k, nf)
        Rigid part plus one vibration mode each (Fig. 7).
    k_mode_db : ndarray, shape (k, nf)
        Rigid part plus the first 1, 2, ..., k vibration modes (Figs. 8, 9; Fig. 8 is the last).
    rigid_db : ndarray, shape (nf,)
    compare_db : tuple of (str, ndarray)
        Label and response of each given reduced model (e.g. balanced, balanced-band).
    t : ndarray, shape (nt,)
    pulse : (float, float)
        Torque amplitude (N m) and duration (s).
    pulse_full, pulse_rigid : ndarray, shape (nt,)
        Response of the full plant and of its rigid part alone (output units).
    pulse_k : tuple of int
        Vibration-mode counts of the reduced pulse responses.
    pulse_reduced : ndarray, shape (len(pulse_k), nt)
    hsv, hsv_kept, hsv_label : ndarray or None, int, str
        Hankel singular values of a balanced result and how many were kept.
    """

    output: str
    input: str
    freqs_hz: np.ndarray
    full_db: np.ndarray
    mode_hz: np.ndarray
    rigid_plus_mode_db: np.ndarray
    k_mode_db: np.ndarray
    rigid_db: np.ndarray
    compare_db: tuple[tuple[str, np.ndarray], ...]
    t: np.ndarray
    pulse: tuple[float, float]
    pulse_full: np.ndarray
    pulse_rigid: np.ndarray
    pulse_k: tuple[int, ...]
    pulse_reduced: np.ndarray
    hsv: np.ndarray | None
    hsv_kept: int
    hsv_label: str


def frequency_grid(modal: ModalModel, f_lo: float = 1.0, f_hi: float = 200.0, n: int = 1500,
                   per_peak: int = 41) -> np.ndarray:
    """Log grid on ``[f_lo, f_hi]`` Hz plus ``per_peak`` points within +-5 half-power widths of each resonance."""
    grid = [np.logspace(np.log10(f_lo), np.log10(f_hi), n)]
    z = modal.zeta
    for f in modal.frequencies_hz[modal.n_rigid:]:
        if f_lo <= f <= f_hi:
            grid.append(f * (1.0 + 5.0 * z * np.linspace(-1.0, 1.0, per_peak)))
    g = np.unique(np.concatenate(grid))
    return g[(g >= f_lo) & (g <= f_hi)]


def _db(h: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.maximum(np.abs(h), 1e-300))


def pulse_response(modal: ModalModel, t: np.ndarray, modes: Sequence[int], output: str, input: str,
                   amplitude: float, duration: float) -> np.ndarray:
    """Exact response of ``output`` to a rectangular torque pulse on ``input`` (from rest).

    Each mode's unit-step response is closed-form: ``t^2/2`` for a rigid mode and
    ``(1 - e^{-zeta w t}(cos w_d t + zeta w / w_d sin w_d t)) / w^2`` for a vibration
    mode; the pulse is a step minus a delayed step.  Shape (len(t),).
    """
    modes = np.asarray(modes, int)
    j = ("tau1", "tau2").index(input)
    gain = modal.Omega((output,))[0, modes] * modal.f[modes, j]           # (k,)
    w = modal.omega[modes]
    z = np.where(w > 0, modal.zeta, 0.0)

    def step(tt: np.ndarray) -> np.ndarray:
        tt = np.maximum(tt, 0.0)[None, :]
        ww, zz = w[:, None], z[:, None]
        wd = ww * np.sqrt(1.0 - zz**2)
        with np.errstate(divide="ignore", invalid="ignore"):
            flex = (1.0 - np.exp(-zz * ww * tt) * (np.cos(wd * tt) + zz * ww / wd * np.sin(wd * tt))) / ww**2
        return np.where(ww > 0, flex, 0.5 * tt**2)

    return amplitude * gain @ (step(t) - step(t - duration))


def _response_of(system, freqs_hz: np.ndarray, output: str, input: str) -> np.ndarray | None:
    if output not in system.output_labels or input not in system.input_labels:
        return None
    i, j = list(system.output_labels).index(output), list(system.input_labels).index(input)
    A, B, C, D = (np.asarray(M, float) for M in (system.A, system.B, system.C, system.D))
    s = 2j * np.pi * freqs_hz
    X = resolvent_solve(s, A, B[:, j:j + 1])
    return (X[..., 0] @ C[i]) + D[i, j]


def reduction_curves(modal: ModalModel, results: Sequence[ReductionResult] = (), *, output: str = "tip",
                     input: str = "tau1", n_vibration: int = 4, pulse: tuple[float, float] = (0.01, 0.1),
                     t_end: float = 1.0, nt: int = 2001, pulse_k: Sequence[int] = (2, 4),
                     freqs_hz: np.ndarray | None = None) -> ReductionCurves:
    """Compute every curve of the reduction figures.

    Parameters
    ----------
    modal : ModalModel
        The full modal model (all modes).
    results : sequence of ReductionResult
        Reduced models to overlay (compared in one Bode plot); the first balanced one
        also gives the HSV bar plot.
    output, input : str
        The channel (default the paper's G31: tau1 -> tip displacement).
    n_vibration : int
        Vibration modes of Figs. 7 and 9 (4: the six-mode model).
    pulse : (float, float)
        Torque amplitude (N m) and duration (s) of Fig. 10 (paper: 0.01 N m, 0.1 s).
    t_end, nt : float, int
        Time span (s) and samples of the pulse responses.
    pulse_k : sequence of int
        Vibration-mode counts of the reduced models in Fig. 10 (paper: 2 and 4).
    freqs_hz : ndarray, optional
        Frequency grid (default :func:`frequency_grid`).
    """
    f = frequency_grid(modal) if freqs_hz is None else np.asarray(freqs_hz, float)
    nr = modal.n_rigid
    rigid = list(range(nr))
    j = ("tau1", "tau2").index(input)
    H = frequency_response(modal, f, (output,))[0, j]
    Hr = frequency_response(modal, f, (output,), modes=rigid)[0, j] if nr else np.zeros(f.size, complex)
    single = np.stack([Hr + frequency_response(modal, f, (output,), modes=[p])[0, j]
                       for p in range(nr, nr + n_vibration)])
    cum = np.stack([frequency_response(modal, f, (output,), modes=range(nr + k))[0, j]
                    for k in range(1, n_vibration + 1)])
    compare = []
    for r in results:
        h = _response_of(r.system, f, output, input)
        if h is not None:
            compare.append((f"{r.method}, {r.order} states", _db(h)))
    t = np.linspace(0.0, t_end, nt)
    amp, dur = pulse
    y_full = pulse_response(modal, t, range(modal.n_modes), output, input, amp, dur)
    y_rigid = pulse_response(modal, t, rigid, output, input, amp, dur)
    y_k = np.stack([pulse_response(modal, t, range(nr + k), output, input, amp, dur) for k in pulse_k])
    bal = next((r for r in results if r.hsv is not None), None)
    return ReductionCurves(
        output=output, input=input, freqs_hz=f, full_db=_db(H), mode_hz=modal.frequencies_hz[nr:nr + n_vibration],
        rigid_plus_mode_db=_db(single), k_mode_db=_db(cum), rigid_db=_db(Hr), compare_db=tuple(compare),
        t=t, pulse=(float(amp), float(dur)), pulse_full=y_full, pulse_rigid=y_rigid, pulse_k=tuple(pulse_k),
        pulse_reduced=y_k, hsv=None if bal is None else bal.hsv,
        hsv_kept=0 if bal is None else bal.order - 2 * bal.n_rigid,
        hsv_label="" if bal is None else bal.method)
