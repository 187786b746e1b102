"""Robustness of an LTI controller on the reduced design model and on the full linear plant.

Two groups of figures, each computed once with the reduced design model and once with
the full linear plant (:func:`flexctl.plant.full_plant`, 404 states for the seed arm)
in its place:

* **Plant-input margins**, sampled-data as the harness runs the loop: the plant
  discretized exactly with a zero-order hold at the controller's ``dt``
  (:func:`flexctl.verification.linear.zoh_discretize`) and the controller as run
  (:meth:`Controller.discrete`).  With ``u = K e``, ``e = r - y`` the loop at the
  plant input is ``L(z) = K(z) G(z)`` (negative feedback).  Per torque loop ``j``
  (the other loop closed) ``L_j = L_jj - L_jo (I + L_oo)^-1 L_oj`` gives the gain
  margin, phase margin and stability margin ``min |1 + L_j|`` with python-control's
  conventions (:func:`control.stability_margins`: the gain margin nearest to 1 in
  log, the phase margin smallest in magnitude); the MIMO figure is
  ``alpha = min_w sigma_min(I + L(e^{jw dt}))``, the return-difference (symmetric
  disk) margin: every simultaneous, independent change of the loop gains in
  ``(1/(1 + alpha), 1/(1 - alpha))`` or of their phases within
  ``+-2 arcsin(alpha/2)`` keeps the loop stable.  For a diagonal loop ``alpha`` is
  the worst loop-at-a-time stability margin.
* **Closed-loop H-infinity norm** (H-infinity designs only), continuous time like the
  design's gamma: the same weighted generalized plant (same weights ``W1, W2, W3``,
  disturbance scaling and output scaling, :func:`flexctl.synthesis.hinf.design_generalized_plant`)
  closed with the controller, once around the reduced design model (this reproduces
  ``Controller.info["gamma"]``) and once around the full linear plant, computed by
  :func:`flexctl.lti.norms.hinf_norm` (Hamiltonian iteration, certified to its
  relative tolerance; ~1 s for the 428-state loop of the seed design).

Frequencies are searched on a grid (3000 log-spaced points from 1 mHz to Nyquist, plus
24 points across +-5 |Re s| of every pole of the plant and the controller, and for a
loop-at-a-time margin of the loop with the other loops closed, where the Nyquist curve
moves fast) and refined locally: crossings by Brent's method, minima by a bounded scalar
search.  A margin is only meaningful for a stable nominal loop: ``closed_loop_stable``
(spectral radius of the discrete loop < 1) is reported with it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..lti.modal import state_frequencies_hz
from ..synthesis.weights import JOINT_OUTPUTS
from .linear import zoh_discretize

__all__ = ["LoopMargins", "MarginReport", "ClosedLoopNorm", "RobustnessComparison", "loop_margins",
           "feedback_controller", "lower_lft", "closed_loop_norm", "hinf_generalized_plants",
           "disk_margins", "compare_robustness", "JOINT_OUTPUTS"]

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
class MarginReport:
    """Plant-input margins of one sampled-data loop.

    Attributes
    ----------
    plant : str
        Which plant (a label: ``reduced``, ``full``).
    plant_states : int
        States of the plant.
    dt : float
        Sample time (s) of the loop (ZOH plant, discrete controller).
    loops : tuple of LoopMargins
        One per plant input, loop-at-a-time.
    mimo_margin : float
        ``alpha = min_w sigma_min(I + L(e^{jw dt}))`` at the plant input (1).
    mimo_margin_hz : float
        Frequency (Hz) of that minimum.
    disk_gain_margin : tuple of float
        ``(1/(1 + alpha), 1/(1 - alpha))``: simultaneous gain changes tolerated in
        every loop (upper ``inf`` when ``alpha >= 1``).
    disk_phase_margin_deg : float
        ``2 arcsin(alpha/2)`` in degrees: simultaneous phase changes tolerated.
    closed_loop_stable : bool
        Spectral radius of the discrete closed loop below 1.
    spectral_radius : float
        Largest ``|z|`` of the discrete closed loop.
    frequency_hz, sigma_min : ndarray, shape (nf,), optional
        The search grid (Hz) and ``sigma_min(I + L)`` on it (for the report's figure).
    """

    plant: str
    plant_states: int
    dt: float
    loops: tuple[LoopMargins, ...]
    mimo_margin: float
    mimo_margin_hz: float
    disk_gain_margin: tuple[float, float]
    disk_phase_margin_deg: float
    closed_loop_stable: bool
    spectral_radius: float
    frequency_hz: np.ndarray | None = None
    sigma_min: np.ndarray | None = None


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


@dataclass(frozen=True)
class RobustnessComparison:
    """Margins (and for H-infinity designs the closed-loop norm) on the reduced model and the full plant.

    Attributes
    ----------
    kind : str
        Controller kind.
    reduced, full : MarginReport
        Plant-input margins on the reduced design model and on the full linear plant.
    reduced_model : str
        What the reduced model is (for H-infinity: with the static correction, as designed).
    norm_reduced, norm_full : ClosedLoopNorm or None
        ``||T_zw||`` with the reduced model / the full plant in the generalized plant.
    gamma_design : float or None
        ``Controller.info["gamma"]`` (the design's own independent closed-loop norm).
    notes : tuple of str
    bare_reduced : MarginReport or None
        H-infinity with ``static_correction``: the margins on the bare reduced model (without the
        truncated modes' static compliance), the plant the harness verifies as ``reduced``.
    """

    kind: str
    reduced: MarginReport
    full: MarginReport
    reduced_model: str
    norm_reduced: ClosedLoopNorm | None = None
    norm_full: ClosedLoopNorm | None = None
    gamma_design: float | None = None
    notes: tuple[str, ...] = ()
    bare_reduced: MarginReport | None = None


# ----------------------------------------------------------------------------- frequency responses
class _DiscreteResponse:
    """``H(e^{jw dt})`` of a discrete system ``x+ = A x + B u, y = C x + D u``; 2x2 blocks in closed form.

    ``held``: the feedthrough acts on the input held over the previous sample, ``y_k = C x_k + D u_(k-1)``
    (how the harness reads a plant with a feedthrough, e.g. a static correction): ``D z^-1``.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float, blocks: bool,
                 held: bool = False):
        self.B, self.C, self.D, self.dt, self.blocks, self.held = B, C, D, dt, blocks, held
        self.A = A
        if blocks:                                    # A: (k, 2, 2)
            self.poles = np.concatenate([np.linalg.eigvals(a) for a in A]) if len(A) else np.zeros(0)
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
            det = (zz - a) * (zz - d) - b * c                 # (nf, k)
            B2, C2 = self.B.reshape(k, 2, m), self.C.reshape(p, k, 2)
            # (zI - A_k)^-1 B_k = [[z - d, b], [c, z - a]] B_k / det
            x0 = ((zz - d)[:, :, None] * B2[None, :, 0, :] + b[None, :, None] * B2[None, :, 1, :]) / det[:, :, None]
            x1 = (c[None, :, None] * B2[None, :, 0, :] + (zz - a)[:, :, None] * B2[None, :, 1, :]) / det[:, :, None]
            return (np.einsum("pk,fkm->fpm", C2[:, :, 0], x0) + np.einsum("pk,fkm->fpm", C2[:, :, 1], x1)
                    + Dz)
        n = self.A.shape[0]
        if n == 0:
            return np.broadcast_to(Dz, (w.size, p, m)).astype(complex)
        M = z[:, None, None] * np.eye(n)[None] - self.A[None]
        X = np.linalg.solve(M, np.broadcast_to(self.B.astype(complex), (w.size, n, m)))
        return np.einsum("pn,fnm->fpm", self.C, X) + Dz


def _plant_response(plant: control.StateSpace, rows: Sequence[int], dt: float) -> tuple[_DiscreteResponse, Any]:
    zm = zoh_discretize(plant, dt)
    C = np.asarray(zm.C, float)[list(rows)]
    D = np.asarray(zm.D, float)[list(rows)]
    return _DiscreteResponse(zm.Ad, zm.Bd, C, D, dt, zm.blocks, held=True), zm


def _grid(dt: float, poles: np.ndarray, n_log: int = 3000, per_pole: int = 24) -> np.ndarray:
    """Log grid from FREQ_MIN_HZ to Nyquist plus clusters around every discrete pole's frequency."""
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


def _discrete_loop(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, Dp: np.ndarray, Ak: np.ndarray,
                   Bk: np.ndarray, Ck: np.ndarray, Dk: np.ndarray) -> np.ndarray:
    """State matrix of ``x+ = Ap x + Bp u, y = Cp x + Dp u`` with ``xk+ = Ak xk - Bk y, u = Ck xk - Dk y``."""
    m = Bp.shape[1]
    E = np.linalg.inv(np.eye(m) + Dk @ Dp)                # u = E (Ck xk - Dk Cp x)
    F = np.eye(Cp.shape[0]) - Dp @ E @ Dk                 # y = F Cp x + Dp E Ck xk
    return np.block([[Ap - Bp @ E @ Dk @ Cp, Bp @ E @ Ck],
                     [-Bk @ F @ Cp, Ak - Bk @ Dp @ E @ Ck]])


def _loop_at_a_time(L: np.ndarray, j: int) -> np.ndarray:
    """``L_j = L_jj - L_jo (I + L_oo)^-1 L_oj`` for each frequency; ``L`` (nf, m, m)."""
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


def _minimum(f, w: np.ndarray, v: np.ndarray, n_best: int = 8) -> tuple[float, float]:
    """Least value of ``f`` near the ``n_best`` smallest local minima of ``v = f(w)``."""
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


def _siso_margins(name: str, Lj, w: np.ndarray, lw: np.ndarray) -> LoopMargins:
    """python-control's conventions on one loop ``Lj(w)`` (callable) with grid values ``lw``."""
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
    ws, sm = _minimum(lambda x: abs(1.0 + Lj(x)), w, np.abs(1.0 + lw))
    return LoopMargins(name, gm, pm, float(sm), float(fgc), float(fpc), ws / (2 * np.pi))


def disk_margins(alpha: float) -> tuple[tuple[float, float], float]:
    """Simultaneous gain-factor range and phase margin (deg) guaranteed by ``min sigma_min(I + L) = alpha``."""
    a = float(alpha)
    upper = 1.0 / (1.0 - a) if a < 1.0 else float("inf")
    phase = float(np.degrees(2.0 * np.arcsin(min(a, 2.0) / 2.0)))
    return (1.0 / (1.0 + a), upper), phase


def loop_margins(K: control.StateSpace, plant: control.StateSpace, measurements: Sequence[str], dt: float,
                 *, label: str = "plant") -> MarginReport:
    """Sampled-data plant-input margins of the loop ``u = K (r - y)`` around ``plant``.

    Parameters
    ----------
    K : control.StateSpace
        Controller ``e -> u``, ``len(measurements)`` inputs, ``m`` outputs (N m);
        continuous (Tustin-discretized at ``dt``, as the harness runs it) or discrete at ``dt``.
    plant : control.StateSpace
        Continuous plant, ``m`` inputs (torques), outputs including ``measurements``
        (by label); 2x2-block modal plants are discretized block by block.
    measurements : sequence of str
        The controller's inputs, in order.
    dt : float
        Sample time (s): ZOH on the plant input.
    label : str
        Name of the plant in the report (``reduced``, ``full``).

    Returns
    -------
    MarginReport
    """
    from ..synthesis.controller import discretize_controller

    labels = list(plant.output_labels)
    missing = [o for o in measurements if o not in labels]
    if missing:
        raise ValueError(f"plant has no output {missing[0]!r} (outputs: {labels})")
    rows = [labels.index(o) for o in measurements]
    Gr, zm = _plant_response(plant, rows, dt)
    Kd = discretize_controller(K, dt)
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (Kd.A, Kd.B, Kd.C, Kd.D))
    Kr = _DiscreteResponse(Ak, Bk, Ck, Dk, dt, False)
    m = Gr.B.shape[1]
    if Ck.shape[0] != m or Bk.shape[1] != len(rows):
        raise ValueError(f"controller is {Ck.shape[0]}x{Bk.shape[1]}; the loop needs {m}x{len(rows)}")

    def Lf(w: np.ndarray) -> np.ndarray:
        return Kr(w) @ Gr(w)                              # (nf, m, m)

    Ap, Bp = zm.dense(), np.asarray(zm.Bd, float)

    def closed(S: np.ndarray) -> np.ndarray:
        """Discrete loop matrix with the loops selected by the diagonal ``S`` closed (u_plant = S u)."""
        if not np.any(Gr.D):
            return _discrete_loop(Ap, Bp @ S, Gr.C, Gr.D @ S, Ak, Bk, Ck, Dk)
        # feedthrough on the held torque h: x+ = Ap x + Bp S u, h+ = S u, y = C x + D h
        n = Ap.shape[0]
        Aa = np.zeros((n + m, n + m))
        Aa[:n, :n] = Ap
        return _discrete_loop(Aa, np.vstack([Bp @ S, S]), np.hstack([Gr.C, Gr.D]), np.zeros_like(Gr.D),
                              Ak, Bk, Ck, Dk)

    w = _grid(dt, np.concatenate([Gr.poles, Kr.poles]))
    L = Lf(w)
    names = list(plant.input_labels)
    loops = []
    for j in range(m):
        def Lj(x, j=j):
            return _loop_at_a_time(Lf(np.atleast_1d(x)), j)[0]
        # L_j also has the poles of the other loops closed: cluster grid points around them too
        S = np.eye(m)
        S[j, j] = 0.0
        wj = np.union1d(w, _grid(dt, np.linalg.eigvals(closed(S)), n_log=0)) if m > 1 else w
        loops.append(_siso_margins(names[j] if j < len(names) else f"u{j + 1}", Lj, wj,
                                   _loop_at_a_time(Lf(wj), j)))

    def smin(x):
        return float(np.linalg.svd(np.eye(m) + Lf(np.atleast_1d(x))[0], compute_uv=False)[-1])
    sv = np.linalg.svd(np.eye(m)[None] + L, compute_uv=False)[:, -1]
    wm, alpha = _minimum(smin, w, sv)
    gm_range, pm_disk = disk_margins(alpha)
    rho = float(np.max(np.abs(np.linalg.eigvals(closed(np.eye(m))))))
    return MarginReport(plant=label, plant_states=int(plant.nstates), dt=float(dt), loops=tuple(loops),
                        mimo_margin=float(alpha), mimo_margin_hz=wm / (2 * np.pi), disk_gain_margin=gm_range,
                        disk_phase_margin_deg=pm_disk, closed_loop_stable=bool(rho < 1.0), spectral_radius=rho,
                        frequency_hz=w / (2 * np.pi), sigma_min=sv)


# ----------------------------------------------------------------------------- closed-loop H-infinity norm
def lower_lft(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower linear fractional transformation ``F_l(P, K)``: ``w -> z`` with ``u = K y``.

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
    """
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    p, m = D.shape
    nz, nw = p - nmeas, m - ncon
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (K.A, K.B, K.C, K.D))
    if Ck.shape[0] != ncon or Bk.shape[1] != nmeas or Dk.shape != (ncon, nmeas):
        raise ValueError(f"K must be {ncon}x{nmeas} (got {Dk.shape[0]}x{Dk.shape[1]})")
    E = np.linalg.inv(np.eye(ncon) - Dk @ D22)            # u = E (Ck xk + Dk C2 x + Dk D21 w)
    F = np.linalg.inv(np.eye(nmeas) - D22 @ Dk)           # y = F (C2 x + D22 Ck xk + D21 w)
    Acl = np.block([[A + B2 @ E @ Dk @ C2, B2 @ E @ Ck], [Bk @ F @ C2, Ak + Bk @ F @ D22 @ Ck]])
    Bcl = np.vstack([B1 + B2 @ E @ Dk @ D21, Bk @ F @ D21])
    Ccl = np.hstack([C1 + D12 @ E @ Dk @ C2, D12 @ E @ Ck])
    Dcl = D11 + D12 @ E @ Dk @ D21
    return control.ss(Acl, Bcl, Ccl, Dcl, dt=P.dt)


def closed_loop_norm(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int, *,
                     rtol: float = 1e-6) -> ClosedLoopNorm:
    """``||F_l(P, K)||_inf`` (continuous time) by :func:`flexctl.lti.norms.hinf_norm`; ``inf`` when unstable."""
    from ..lti.norms import hinf_norm

    cl = lower_lft(P, K, nmeas, ncon)
    if np.max(np.linalg.eigvals(np.asarray(cl.A)).real) >= 0:
        return ClosedLoopNorm(float("inf"), float("nan"), int(cl.nstates), stable=False)
    g, w = hinf_norm(cl, rtol=rtol)
    return ClosedLoopNorm(float(g), float(w) / (2 * np.pi), int(cl.nstates))


def feedback_controller(controller: Any) -> control.StateSpace:
    """The LTI feedback part ``e -> u`` of a controller: ``lti``, or ``factory.linear_equivalent``
    (H-infinity with the feed-forward prefilter: exact, the prefilter is outside the loop; MPC: the
    unconstrained equivalent)."""
    if controller.lti is not None:
        return controller.lti
    lin = getattr(controller.factory, "linear_equivalent", None)
    if lin is None:
        raise TypeError(f"{controller.kind} controller has no LTI form (no linear_equivalent): no margins")
    return lin


def _weighted_plant(G: control.StateSpace, hd: Any, settings: Any, meas: Sequence[str], n_rigid: int,
                    file: str) -> tuple[control.StateSpace, int, int]:
    """The mixed-sensitivity plant of the design ``hd`` around ``G`` (scaled outputs ``meas``)."""
    from ..synthesis.lqg import per_channel
    from ..synthesis.weights import mixed_sensitivity_plant

    C, D = np.asarray(G.C, float), np.asarray(G.D, float)
    perf = None
    if settings["performance"] == "rigid":
        nr = 2 * n_rigid                          # rigid modes first (modal truncation / full plant)
        Cz, Dz = C.copy(), D.copy()
        for i, o in enumerate(meas):
            if o in JOINT_OUTPUTS:
                Cz[i, nr:] = 0.0
                Dz[i] = 0.0
        perf = (Cz, Dz)
    dg = per_channel(settings["disturbance_gain"], G.ninputs, file, "hinf.disturbance_gain")
    Wd = np.diag(dg) if np.any(dg > 0) else None
    mask = None
    below = float(settings.get("disturbance_below_hz", 0.0))
    if below > 0:                                 # d drives only the modes below this frequency, as designed
        f = state_frequencies_hz(np.asarray(G.A, float))
        if f is None:
            raise ValueError("disturbance_below_hz > 0 needs a plant in modal form")
        mask = f < below
    return mixed_sensitivity_plant(G, hd.W1, hd.W2, hd.W3, Wd, perf,
                                   disturbance_feedthrough=bool(settings.get("disturbance_feedthrough", True)),
                                   disturbance_states=mask,
                                   w3_input="u" if getattr(hd, "uncertainty", "output") == "additive" else "y")


def hinf_generalized_plants(spec: Any, controller: Any, reduced: Any, modal: Any) -> dict[str, Any]:
    """The H-infinity design's generalized plant around the reduced model and around the full plant.

    The reduced one is :func:`flexctl.synthesis.hinf.design_generalized_plant` itself; the full
    one is :func:`flexctl.synthesis.weights.mixed_sensitivity_plant` with the same ``W1, W2, W3``,
    disturbance scaling ``Wd``, output scaling and performance outputs (``performance = "rigid"``:
    the rigid-mode part of the joint angles, the first ``2 n_rigid`` states of both plants), the
    full plant (all modes, so no static correction) in place of the design model.  The same
    construction applied to the design model must reproduce the design's plant exactly
    (checked: otherwise ``P_full`` is None and ``mismatch`` says why).

    Returns
    -------
    dict
        ``P_reduced``, ``P_full`` (StateSpace or None), ``nmeas``, ``ncon``, ``K_scaled`` (the
        controller from scaled errors), ``design_model`` (reduced model as designed, SI outputs, true
        rigid poles), ``design`` (the HinfDesign), ``mismatch`` (None or the reason ``P_full`` is None).
    """
    from ..plant import full_plant
    from ..synthesis.hinf import design_generalized_plant

    s = spec.controller_settings
    meas = tuple(controller.measurements)
    design = getattr(reduced, "system", reduced)
    kept = getattr(reduced, "kept_modes", None)
    hd = design_generalized_plant(design, meas, s, modal=modal, file=spec.file, kept=kept)
    again, _, _ = _weighted_plant(hd.design_model, hd, s, meas, modal.n_rigid, spec.file)
    mismatch = None
    for name in "ABCD":
        a, b = np.asarray(getattr(again, name)), np.asarray(getattr(hd.plant, name))
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-12, atol=1e-12 * max(np.abs(b).max(), 1.0)):
            mismatch = (f"the generalized plant rebuilt around the design model differs from the design's "
                        f"({name} matrix): the full-plant plant would not carry the same weights")
            break
    sc = np.asarray(hd.output_scale, float)
    K = feedback_controller(controller)
    Ks = control.ss(K.A, np.asarray(K.B) * sc[None, :], K.C, np.asarray(K.D) * sc[None, :])
    Gf = full_plant(modal, meas)
    G = control.ss(Gf.A, Gf.B, np.asarray(Gf.C, float) / sc[:, None], np.asarray(Gf.D, float) / sc[:, None])
    P_full, _, _ = _weighted_plant(G, hd, s, meas, modal.n_rigid, spec.file)
    Gd = hd.design_model
    Gm = control.ss(design.A, Gd.B, np.asarray(Gd.C) * sc[:, None], np.asarray(Gd.D) * sc[:, None],
                    inputs=list(design.input_labels), outputs=list(meas))
    return {"P_reduced": hd.plant, "P_full": None if mismatch else P_full, "nmeas": hd.nmeas, "ncon": hd.ncon,
            "K_scaled": Ks, "design_model": Gm, "design": hd, "mismatch": mismatch}


def compare_robustness(spec: Any, controller: Any, reduced: Any, modal: Any) -> RobustnessComparison:
    """Margins on the reduced design model and on the full linear plant; for H-infinity designs
    also ``||T_zw||`` of the weighted loop with each.

    Parameters
    ----------
    spec : DesignSpec
    controller : Controller
        LTI, or with a ``factory.linear_equivalent`` (H-infinity with prefilter, MPC).
    reduced : ReductionResult or control.StateSpace
        The design model (``.system``).
    modal : ModalModel
        The complete modal model of ``spec.arm`` (:func:`flexctl.pipeline.modal_for`).

    Returns
    -------
    RobustnessComparison
    """
    from ..plant import full_plant

    K = feedback_controller(controller)
    meas = tuple(controller.measurements)
    dt = float(controller.dt)
    notes = []
    if controller.lti is None:
        notes.append("feedback part: factory.linear_equivalent"
                     + (" (the feed-forward prefilter is outside the loop)" if controller.kind == "hinf"
                        else " (unconstrained, no bound active)"))
    nr = nf = gamma = bare = None
    if controller.kind == "hinf":
        gp = hinf_generalized_plants(spec, controller, reduced, modal)
        red_model = gp["design_model"]
        n = int(getattr(reduced, "system", reduced).nstates)
        desc = (f"the {n}-state design model with the static compliance of the truncated modes, as designed"
                if spec.controller_settings.get("static_correction") else f"the {n}-state design model")
        nr = closed_loop_norm(gp["P_reduced"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
        if gp["P_full"] is not None:
            nf = closed_loop_norm(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
        else:
            notes.append(f"full-plant norm not computed: {gp['mismatch']}")
        gamma = controller.info.get("gamma")
        gamma = None if gamma is None else float(gamma)
        if spec.controller_settings.get("static_correction"):
            bare = loop_margins(K, getattr(reduced, "system", reduced), meas, dt, label="reduced (bare)")
    else:
        red_model = getattr(reduced, "system", reduced)
        desc = f"the {red_model.nstates}-state design model"
    red = loop_margins(K, red_model, meas, dt, label="reduced")
    full = loop_margins(K, full_plant(modal, meas), meas, dt, label="full")
    return RobustnessComparison(kind=controller.kind, reduced=red, full=full, reduced_model=desc,
                                norm_reduced=nr, norm_full=nf, gamma_design=gamma, notes=tuple(notes),
                                bare_reduced=bare)
