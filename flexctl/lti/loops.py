"""Feedback loops of LTI systems: linear fractional transformations, closed-loop norms and margins.

* :func:`lower_lft` closes a generalized plant with a controller (:meth:`control.StateSpace.lft`)
  and :func:`closed_loop_norm` gives the H-infinity norm of the result.
* Margins of a loop ``L`` (negative feedback) sampled on a frequency grid: per loop, with the
  other loops closed (:func:`loop_at_a_time`), the gain, phase and stability margins with
  python-control's conventions (:func:`siso_margins`); the return-difference margin
  ``alpha = min_w sigma_min(I + L)`` and what it guarantees for simultaneous gain and phase
  changes in every loop (:func:`disk_margins`).  Grids put points around every pole
  (:func:`frequency_grid`), where the Nyquist curve moves fast; crossings and minima are then
  refined locally.
* :class:`DiscreteResponse` evaluates a discrete system on the unit circle (2x2 blocks of a modal
  realization in closed form) and :func:`feedback_state_matrix` is the state matrix of a plant
  in feedback with a controller.

References
----------
S. Skogestad, I. Postlethwaite, *Multivariable Feedback Control*, 2nd ed., Wiley 2005
(LFTs: appendix A.7); J. D. Blight, R. L. Dailey, D. Gangsaas,
"Practical control law design for aircraft using multivariable techniques", Int. J. Control 59
(1994) (the symmetric disk margin from ``sigma_min(I + L)``).
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .norms import _NotStable, hinf_norm
from .resolvent import resolvent_solve

__all__ = ["LoopMargins", "ClosedLoopNorm", "DiscreteResponse", "lower_lft", "closed_loop_norm",
           "frequency_grid", "feedback_state_matrix", "loop_at_a_time", "refined_minimum", "siso_margins",
           "disk_margins", "FREQ_MIN_HZ"]

#: lowest frequency searched for crossings (Hz)
FREQ_MIN_HZ = 1e-3


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one plant-input loop (the other loops closed).

    Attributes
    ----------
    loop : str
        Input name (``tau1``, ``tau2``).
    gain_margin : float
        Factor (1) by which the loop gain can grow (or shrink, when < 1) before
        instability; ``inf`` when no phase crossover.
    phase_margin_deg : float
        Degrees (report surface); ``inf`` when no gain crossover.
    stability_margin : float
        Least ``|1 + L_j(e^{jw dt})|`` over frequency.
    gain_crossover_hz, phase_crossover_hz : float
        Frequencies (Hz) of the phase margin and of the gain margin (nan if none).
    stability_margin_hz : float
        Frequency (Hz) of the stability margin.
    """

    loop: str
    gain_margin: float
    phase_margin_deg: float
    stability_margin: float
    gain_crossover_hz: float
    phase_crossover_hz: float
    stability_margin_hz: float = float("nan")


@dataclass(frozen=True)
class ClosedLoopNorm:
    """``||T_zw||_inf`` of a generalized plant closed with a controller.

    Attributes
    ----------
    gamma : float
        The peak gain (scaled units of the generalized plant).
    peak_hz : float
        Frequency of the peak (Hz; ``inf`` when the peak is the feedthrough).
    closed_loop_states : int
    stable : bool
        False: the loop is unstable and ``gamma`` is ``inf``.
    """

    gamma: float
    peak_hz: float
    closed_loop_states: int
    stable: bool = True


class DiscreteResponse:
    """``H(e^{jw dt})`` of a discrete system ``x+ = A x + B u, y = C x + D u``; 2x2 blocks in closed form.

    Parameters
    ----------
    A : ndarray, shape (n, n), or (n/2, 2, 2) with ``blocks``
        State matrix, dense or as its 2x2 diagonal blocks.
    B, C, D : ndarray
        Shapes (n, m), (p, n), (p, m).
    dt : float
        Sample time (s).
    blocks : bool
        ``A`` is given as its 2x2 diagonal blocks.
    held : bool
        The feedthrough acts on the input held over the previous sample, ``y_k = C x_k + D u_(k-1)``
        (a sampled-data loop reading a plant with a feedthrough, e.g. a static correction): ``D z^-1``.

    Attributes
    ----------
    poles : ndarray
        Eigenvalues of ``A``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float, blocks: bool,
                 held: bool = False):
        self.B, self.C, self.D, self.dt, self.blocks, self.held = B, C, D, dt, blocks, held
        self.A = A
        if blocks:                                    # A: (k, 2, 2)
            self.poles = np.concatenate([np.linalg.eigvals(a) for a in A]) if len(A) else np.zeros(0)
            k, (p, m) = A.shape[0], D.shape
            B2, C2 = B.reshape(k, 2, m), C.reshape(p, k, 2)
            # C_k [[z - d, b], [c, z - a]] B_k = sum_ij (entry ij) C_k[:, i] B_k[j, :]: the four outer
            # products per block, (k, p m) each, so the sum over the blocks is a matrix product
            self._outer = [np.einsum("pk,km->kpm", C2[:, :, i], B2[:, j, :]).reshape(k, p * m)
                           .astype(complex) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1))]
        else:
            self.poles = np.linalg.eigvals(A) if A.size else np.zeros(0)

    def __call__(self, w: np.ndarray) -> np.ndarray:
        """Shape (nf, p, m); ``w`` in rad/s."""
        w = np.atleast_1d(np.asarray(w, float))
        z = np.exp(1j * w * self.dt)
        p, m = self.D.shape
        Dz = self.D[None] / z[:, None, None] if self.held else self.D[None]
        if self.blocks:
            k = self.A.shape[0]
            if k == 0:
                return np.broadcast_to(Dz, (w.size, p, m)).astype(complex)
            a, b, c, d = self.A[:, 0, 0], self.A[:, 0, 1], self.A[:, 1, 0], self.A[:, 1, 1]
            zz = z[:, None]
            za, zd = zz - a, zz - d
            r = 1.0 / (za * zd - b * c)                        # 1 / det(zI - A_k), (nf, k)
            # C_k (zI - A_k)^-1 B_k = C_k [[z - d, b], [c, z - a]] B_k / det
            o00, o01, o10, o11 = self._outer
            H = (zd * r) @ o00 + (b * r) @ o01 + (c * r) @ o10 + (za * r) @ o11
            return H.reshape(w.size, p, m) + Dz
        n = self.A.shape[0]
        if n == 0:
            return np.broadcast_to(Dz, (w.size, p, m)).astype(complex)
        return np.einsum("pn,fnm->fpm", self.C, resolvent_solve(z, self.A, self.B)) + Dz


def frequency_grid(dt: float, poles: np.ndarray, n_log: int = 3000, per_pole: int = 24) -> np.ndarray:
    """Log grid (rad/s) from :data:`FREQ_MIN_HZ` to Nyquist plus clusters around every discrete pole's frequency.

    Parameters
    ----------
    dt : float
        Sample time (s).
    poles : ndarray
        Discrete poles (``z``) of the loop's parts; ``per_pole`` points are put across
        ``+-5 |Re s|`` of each one's continuous equivalent ``s = log(z) / dt``.
    n_log, per_pole : int
        Log-spaced points (0: the clusters only) and points per pole.

    Returns
    -------
    ndarray
        Sorted, unique frequencies (rad/s).
    """
    wn = np.pi / dt
    w = [np.geomspace(2 * np.pi * FREQ_MIN_HZ, wn, n_log)] if n_log else [np.zeros(0)]
    p = poles[np.abs(poles) > 1e-12]
    if p.size:
        s = np.log(p.astype(complex)) / dt                  # continuous equivalents (principal branch)
        wp, sig = np.abs(s.imag), np.abs(s.real)
        keep = (wp > 2 * np.pi * FREQ_MIN_HZ) & (wp < wn)
        wp, half = wp[keep], np.maximum(5.0 * sig[keep], 1e-6 * wp[keep])
        offs = np.linspace(-1.0, 1.0, per_pole)
        w.append((wp[:, None] + half[:, None] * offs[None, :]).ravel())
    g = np.concatenate(w)
    return np.unique(g[(g >= 2 * np.pi * FREQ_MIN_HZ) & (g <= wn)])


def feedback_state_matrix(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, Dp: np.ndarray, Ak: np.ndarray,
                   Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray) -> np.ndarray:
    """State matrix of ``x+ = Ap x + Bp u, y = Cp x + Dp u`` with ``xk+ = Ak xk - Bk y, u = Ck xk - Dk y``.

    The negative-feedback loop ``u = K e``, ``e = -y``; continuous (``x'``) or discrete (``x+``) alike.

    Returns
    -------
    ndarray, shape (n + nk, n + nk)
        States ``[x; xk]``.
    """
    m = Bp.shape[1]
    E = np.linalg.inv(np.eye(m) + Dk @ Dp)                # u = E (Ck xk - Dk Cp x)
    F = np.eye(Cp.shape[0]) - Dp @ E @ Dk                 # y = F Cp x + Dp E Ck xk
    return np.block([[Ap - Bp @ E @ Dk @ Cp, Bp @ E @ Ck],
                     [-Bk @ F @ Cp, Ak - Bk @ Dp @ E @ Ck]])


def loop_at_a_time(L: np.ndarray, j: int) -> np.ndarray:
    """Loop ``j`` with the other loops closed: ``L_j = L_jj - L_jo (I + L_oo)^-1 L_oj``.

    Parameters
    ----------
    L : ndarray, shape (nf, m, m)
        Loop transfer matrix at each frequency (negative feedback).
    j : int

    Returns
    -------
    ndarray, shape (nf,)
    """
    m = L.shape[1]
    o = [k for k in range(m) if k != j]
    if not o:
        return L[:, j, j]
    Loo = L[:, o][:, :, o]
    X = np.linalg.solve(np.eye(len(o))[None] + Loo, L[:, o, j][:, :, None])[:, :, 0]
    return L[:, j, j] - np.einsum("fk,fk->f", L[:, j, o], X)


def _crossings(f, w: np.ndarray, v: np.ndarray) -> list[float]:
    """Roots of the scalar function ``f`` bracketed by sign changes of ``v = f(w)`` on the grid."""
    idx = np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]
    out = []
    for i in idx:
        try:
            out.append(brentq(f, w[i], w[i + 1], xtol=1e-12 * w[i + 1], rtol=1e-12))
        except ValueError:
            continue
    return out


def refined_minimum(f, w: np.ndarray, v: np.ndarray, n_best: int = 8) -> tuple[float, float]:
    """Least value of ``f`` near the ``n_best`` smallest local minima of ``v = f(w)`` on the grid ``w``.

    Each candidate is refined by a bounded scalar search between its grid neighbours.

    Returns
    -------
    (w_min, f_min) : tuple of float
    """
    loc = np.nonzero((v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:]))[0] + 1
    cand = np.concatenate([loc, [0, len(w) - 1]])
    cand = cand[np.argsort(v[cand])][:n_best]
    best_w, best_v = float(w[cand[0]]), float(v[cand[0]])
    for i in cand:
        lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        if hi <= lo:
            continue
        res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * hi})
        if res.fun < best_v:
            best_w, best_v = float(res.x), float(res.fun)
    return best_w, best_v


def siso_margins(name: str, Lj, w: np.ndarray, lw: np.ndarray) -> LoopMargins:
    """Gain, phase and stability margins of one loop with python-control's conventions.

    The gain margin nearest to 1 in log, the phase margin smallest in magnitude
    (:func:`control.stability_margins`), the least ``|1 + L|``; crossings refined by
    Brent's method, the minimum by a bounded search.

    Parameters
    ----------
    name : str
        The loop's label.
    Lj : callable
        ``Lj(w)``: the loop's complex gain at ``w`` (rad/s, a scalar).
    w, lw : ndarray, shape (nf,)
        Grid (rad/s) and ``Lj`` on it.

    Returns
    -------
    LoopMargins
    """
    wgc = _crossings(lambda x: np.abs(Lj(x)) - 1.0, w, np.abs(lw) - 1.0)
    wpc = [x for x in _crossings(lambda x: Lj(x).imag, w, lw.imag) if Lj(x).real < 0]
    if wpc:
        gms = np.array([1.0 / abs(Lj(x)) for x in wpc])
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, fpc = float(gms[k]), wpc[k] / (2 * np.pi)
    else:
        gm, fpc = float("inf"), float("nan")
    if wgc:
        pms = np.array([np.remainder(np.degrees(np.angle(Lj(x))), 360.0) - 180.0 for x in wgc])
        k = int(np.argmin(np.abs(pms)))
        pm, fgc = float(pms[k]), wgc[k] / (2 * np.pi)
    else:
        pm, fgc = float("inf"), float("nan")
    ws, sm = refined_minimum(lambda x: abs(1.0 + Lj(x)), w, np.abs(1.0 + lw))
    return LoopMargins(name, gm, pm, float(sm), float(fgc), float(fpc), ws / (2 * np.pi))


def disk_margins(alpha: float) -> tuple[tuple[float, float], float]:
    """Simultaneous gain-factor range and phase margin (deg) guaranteed by ``min sigma_min(I + L) = alpha``.

    Parameters
    ----------
    alpha : float
        The return-difference margin.

    Returns
    -------
    ((float, float), float)
        ``(1/(1 + alpha), 1/(1 - alpha))`` (upper ``inf`` for ``alpha >= 1``) and
        ``2 arcsin(alpha/2)`` in degrees.

    Examples
    --------
    >>> disk_margins(0.5)
    ((0.6666666666666666, 2.0), 28.95502437185985)
    """
    a = float(alpha)
    upper = 1.0 / (1.0 - a) if a < 1.0 else float("inf")
    phase = float(np.degrees(2.0 * np.arcsin(min(a, 2.0) / 2.0)))
    return (1.0 / (1.0 + a), upper), phase


def lower_lft(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower linear fractional transformation ``F_l(P, K)``: ``w -> z`` with ``u = K y``.

    :meth:`control.StateSpace.lft` (Skogestad and Postlethwaite's ``F_l``, positive feedback
    ``u = K y``), with the sizes checked.

    Parameters
    ----------
    P : control.StateSpace
        Inputs ``[w; u]`` (``ncon`` last), outputs ``[z; y]`` (``nmeas`` last); ``D22`` may be nonzero.
    K : control.StateSpace
        ``y -> u`` (``nmeas`` inputs, ``ncon`` outputs), same time domain as ``P``.

    Returns
    -------
    control.StateSpace
        States ``[x_P; x_K]``.

    Raises
    ------
    ValueError
        ``K`` is not ``ncon x nmeas``, or the loop is not well posed (``I - D22 DK`` singular).

    Examples
    --------
    >>> import control
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> cl = lower_lft(P, control.ss([], [], [], [[-2.0]]), 1, 1)
    >>> float(cl.A[0, 0])
    -3.0
    """
    if K.ninputs != nmeas or K.noutputs != ncon:
        raise ValueError(f"K must be {ncon}x{nmeas} (got {K.noutputs}x{K.ninputs})")
    return P.lft(K, nu=ncon, ny=nmeas)


def closed_loop_norm(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int, *,
                     rtol: float = 1e-6) -> ClosedLoopNorm:
    """``||F_l(P, K)||_inf`` (continuous time) by :func:`flexctl.lti.norms.hinf_norm`; ``inf`` when unstable
    (a closed-loop pole with real part above ``-100 eps ||A||``, the norm's own stability test).

    Parameters
    ----------
    P, K, nmeas, ncon
        As :func:`lower_lft`.
    rtol : float
        Relative tolerance of the norm.

    Returns
    -------
    ClosedLoopNorm
    """
    cl = lower_lft(P, K, nmeas, ncon)
    try:
        g, w = hinf_norm(cl, rtol=rtol)          # its poles decide stability (one eigen-solve)
    except _NotStable:
        return ClosedLoopNorm(float("inf"), float("nan"), int(cl.nstates), stable=False)
    return ClosedLoopNorm(float(g), float(w) / (2 * np.pi), int(cl.nstates))
