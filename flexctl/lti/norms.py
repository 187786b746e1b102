"""H-infinity norm of a stable continuous-time system (Hamiltonian two-step iteration).

The norm is computed by the Boyd-Balakrishnan / Bruinsma-Steinbuch iteration:

1. a lower bound ``gamma_lb`` from the gain at every pole frequency (where the
   peaks of a lightly damped system sit), refined by a bounded scalar search;
2. at ``gamma = (1 + rtol) gamma_lb`` the eigenvalues of the Hamiltonian
   ``H(gamma)`` on the imaginary axis are exactly the frequencies where a
   singular value of ``G(jw)`` equals ``gamma``; the gain is evaluated between
   consecutive crossings (and refined there), which raises ``gamma_lb``;
3. when ``H((1 + rtol) gamma_lb)`` has no imaginary eigenvalue, no frequency
   has a gain above it: the returned peak is exact to the relative tolerance
   ``rtol`` (a certificate, not a grid estimate): ``(1 + rtol) gamma`` is an upper
   bound of every gain the system reaches.

With ``band=(w1, w2)`` the same certificate is restricted to the frequencies in
the band (crossings are clipped to it and the band edges are always evaluated).

References
----------
S. Boyd, V. Balakrishnan, P. Kabamba, "A bisection method for computing the
H-infinity norm of a transfer matrix", MCSS 2 (1989); N. A. Bruinsma, M. Steinbuch,
"A fast algorithm to compute the H-infinity norm of a transfer function matrix",
Systems & Control Letters 14 (1990).
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as la
from scipy.optimize import minimize_scalar

from ..exceptions import FlexctlNumericalError

__all__ = ["hinf_norm", "sigma_max"]

_EPS = np.finfo(float).eps


def _block_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Eigen-decomposition of ``A`` block by block: ``(lam, V, blocks)`` with ``A V = V diag(lam)``.

    ``blocks`` are the index sets of the connected components of the sparsity pattern of
    ``A`` (one 2x2 block per mode in a modal realization), so ``V`` is block diagonal and
    the decomposition costs the sum of the blocks' cubes instead of the cube of ``n``.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = A.shape[0]
    if n == 0:
        return np.zeros(0, complex), np.zeros((0, 0), complex), []
    k, label = connected_components(csr_matrix(A != 0), directed=True, connection="weak")
    order = np.argsort(label, kind="stable")
    blocks = np.split(order, np.cumsum(np.bincount(label, minlength=k))[:-1])
    lam = np.empty(n, complex)
    V = np.zeros((n, n), complex)
    for b in blocks:
        lb, vb = la.eig(A[np.ix_(b, b)])
        lam[b] = lb
        V[np.ix_(b, b)] = vb
    return lam, V, blocks


@dataclass(frozen=True)
class _Evaluator:
    """Largest singular value of ``G(jw) = C (jwI - A)^-1 B + D`` at many frequencies.

    By the eigen-decomposition of ``A`` (block by block, :func:`_block_eig`) when its eigenvectors
    are well conditioned (``cond(V) < 1e8``); otherwise (a defective or nearly defective ``A``, e.g.
    a weight's repeated poles) in the complex Schur form ``A = Z T Z^H``: one triangular solve of
    ``(jw I - T)`` per frequency, ``O(n^2)`` instead of a dense ``O(n^3)`` factorization, backward
    stable (``Z`` is unitary).  ``exact=True`` evaluates by a dense LU solve with ``A`` itself.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    poles: np.ndarray             # eigenvalues of A
    lam: np.ndarray | None        # eigenvalues (diagonal route) or None (Schur route)
    Bv: np.ndarray | None         # V^-1 B (diagonal route) or Z^H B (Schur route)
    Cv: np.ndarray | None         # C V or C Z
    T: np.ndarray | None = None   # upper-triangular Schur factor (Schur route)

    @classmethod
    def build(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> "_Evaluator":
        lam, V, blocks = _block_eig(A)
        if A.shape[0] == 0:
            return cls(A, B, C, D, lam, None, None, None)
        sv = np.concatenate([np.linalg.svd(V[np.ix_(b, b)], compute_uv=False) for b in blocks])
        if sv.min() > 0 and sv.max() / sv.min() < 1e8:
            Bv = np.zeros(B.shape, complex)
            for b in blocks:
                Bv[b] = la.solve(V[np.ix_(b, b)], B[b].astype(complex))
            return cls(A, B, C, D, lam, lam, Bv, C @ V)
        T, Z = la.schur(A.astype(complex), output="complex")
        return cls(A, B, C, D, lam, None, Z.conj().T @ B, C @ Z, T)

    def response(self, w: np.ndarray, exact: bool = False) -> np.ndarray:
        """G(jw), shape (len(w), p, m)."""
        w = np.atleast_1d(np.asarray(w, float))
        if self.lam is not None and not exact:
            R = 1.0 / (1j * w[:, None] - self.lam[None, :])
            return np.einsum("pn,fn,nm->fpm", self.Cv, R, self.Bv) + self.D[None]
        n = self.A.shape[0]
        out = np.empty((w.size, self.C.shape[0], self.B.shape[1]), complex)
        if n == 0:
            out[:] = self.D[None]
            return out
        if self.T is not None and not exact:
            M = -self.T
            diag = np.diag_indices(n)
            d0 = M[diag].copy()
            for k, wk in enumerate(w):
                M[diag] = d0 + 1j * wk                    # jw I - T
                out[k] = self.Cv @ la.solve_triangular(M, self.Bv, check_finite=False) + self.D
            return out
        for k, wk in enumerate(w):
            out[k] = self.C @ la.solve(1j * wk * np.eye(n) - self.A, self.B) + self.D
        return out

    def sigma(self, w: np.ndarray, exact: bool = False) -> np.ndarray:
        w = np.atleast_1d(np.asarray(w, float))
        out = np.empty(w.size)
        fin = np.isfinite(w)
        if np.any(fin):
            out[fin] = np.linalg.svd(self.response(w[fin], exact), compute_uv=False)[:, 0]
        if np.any(~fin):
            out[~fin] = _smax(self.D)
        return out


def _smax(M: np.ndarray) -> float:
    return float(np.linalg.norm(M, 2)) if M.size else 0.0


def _as_statespace(sys: object) -> control.StateSpace:
    if isinstance(sys, control.TransferFunction):
        for i in range(sys.noutputs):
            for j in range(sys.ninputs):
                num, den = np.trim_zeros(sys.num[i][j], "f"), np.trim_zeros(sys.den[i][j], "f")
                if num.size > den.size:
                    raise ValueError("hinf_norm: the system is improper (numerator degree exceeds "
                                     "denominator degree); its H-infinity norm is infinite")
        sys = control.ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise TypeError(f"hinf_norm: expected a control.StateSpace, got {type(sys).__name__}")
    if sys.dt not in (0, None):
        raise ValueError(f"hinf_norm: continuous-time systems only (dt={sys.dt})")
    return sys


def _hamiltonian(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, g: float) -> np.ndarray:
    """H(gamma): its imaginary eigenvalues jw are the w where gamma is a singular value of G(jw)."""
    m, p = B.shape[1], C.shape[0]
    R = D.T @ D - g**2 * np.eye(m)
    S = D @ D.T - g**2 * np.eye(p)
    RiDtC = la.solve(R, D.T @ C)
    RiBt = la.solve(R, B.T)
    return np.block([[A - B @ RiDtC, -g * B @ RiBt],
                     [g * C.T @ la.solve(S, C), -A.T + C.T @ D @ RiBt]])


def _refine(ev: _Evaluator, lo: float, hi: float, w0: float, s0: float) -> tuple[float, float]:
    """Bounded scalar maximization of sigma_max on [lo, hi]; never returns less than (w0, s0)."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo <= 1e-14 * max(abs(hi), 1.0):
        return w0, s0
    res = minimize_scalar(lambda w: -ev.sigma(np.array([w]))[0], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10 * max(abs(hi), 1e-12), "maxiter": 100})
    if -res.fun > s0:
        return float(res.x), float(-res.fun)
    return w0, s0


def hinf_norm(sys: control.StateSpace, *, rtol: float = 1e-6, return_frequency: bool = True,
              band: tuple[float, float] | None = None, max_iter: int = 60
              ) -> tuple[float, float] | float:
    """Peak gain ``max_w sigma_max(G(jw))`` of a stable continuous-time system.

    Parameters
    ----------
    sys : control.StateSpace
        Stable, proper, continuous-time; ``p`` outputs, ``m`` inputs, ``n`` states.
        A ``TransferFunction`` is converted (improper ones are rejected).
    rtol : float
        Relative accuracy: the true peak lies in ``[gamma, (1 + rtol) gamma]``,
        certified by the Hamiltonian test at the level ``(1 + rtol) gamma``.
    return_frequency : bool
        Return ``(gamma, w_peak)`` (default); ``False`` returns ``gamma`` alone.
    band : (float, float), optional
        Restrict the peak to ``w1 <= w <= w2`` (rad/s, ``w2`` may be ``inf``):
        the frequency-limited norm.  ``None``: all frequencies including infinity.
    max_iter : int
        Hamiltonian iterations allowed (convergence is quadratic: 2-4 are typical).

    Returns
    -------
    gamma : float
        The peak gain (units of the outputs over units of the inputs).
    w_peak : float
        Frequency of the peak (rad/s); ``inf`` when the peak is the feedthrough ``D``.

    Raises
    ------
    ValueError
        For an unstable system or one with poles on the imaginary axis (infinite
        norm), an improper or discrete-time system, or a bad ``band``/``rtol``.

    Notes
    -----
    Cost: one dense eigenvalue problem of size ``2n`` per iteration, plus cheap
    gain evaluations by the eigen-decomposition of ``A`` (triangular solves in its
    complex Schur form when its eigenvectors are ill-conditioned); the value at the
    peak is evaluated again by a dense solve (and returned, after Schur-form gains).  ``A`` is first balanced by a diagonal
    similarity (``scipy.linalg.matrix_balance``) which does not change ``G``.
    """
    if not (0.0 < rtol < 0.1):
        raise ValueError(f"hinf_norm: rtol={rtol}: must lie in (0, 0.1)")
    sys = _as_statespace(sys)
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    lo, hi = (0.0, np.inf) if band is None else (float(band[0]), float(band[1]))
    if not (0.0 <= lo < hi):
        raise ValueError(f"hinf_norm: band={band}: must satisfy 0 <= w1 < w2 (rad/s)")
    n = A.shape[0]
    if n == 0 or not B.size or not C.size:
        g = _smax(D)
        return (g, np.inf if band is None else hi) if return_frequency else g

    _, (scale, _) = la.matrix_balance(A, permute=False, separate=True)
    A = A * scale[None, :] / scale[:, None]
    B = B / scale[:, None]
    C = C * scale[None, :]
    ev = _Evaluator.build(A, B, C, D)
    poles = ev.poles
    anorm = max(np.abs(A).sum(axis=0).max(), 1e-300)
    unstable = poles.real >= -100 * _EPS * anorm
    if np.any(unstable):
        worst = poles[unstable][np.argmax(poles[unstable].real)]
        raise ValueError(f"hinf_norm: the system is not stable (pole at {worst:.6g}); "
                         "its H-infinity norm is infinite. Split off the unstable part first")

    # 1. lower bound: gain at the band edges, at every pole frequency and at infinity
    cand = np.concatenate([[lo, hi], np.abs(poles.imag), np.abs(poles)])
    cand = np.unique(cand[(cand >= lo) & (cand <= hi)])
    sig = ev.sigma(cand)
    order = np.argsort(sig)[::-1]
    k0 = order[0]
    w_pk, g_lb = float(cand[k0]), float(sig[k0])
    for k in order[:3]:
        wk = cand[k]
        if not np.isfinite(wk):
            continue
        # a resonance is a few |Re(pole)| wide: refine inside that bracket
        half = 5.0 * abs(poles[np.argmin(np.abs(np.abs(poles.imag) - wk))].real) + 1e-9 * wk
        w_pk, g_lb = _refine(ev, max(lo, wk - half), min(hi, wk + half),
                             *((w_pk, g_lb) if g_lb >= sig[k] else (wk, sig[k])))
    if g_lb <= 0.0:
        return (0.0, 0.0) if return_frequency else 0.0

    # 2. Hamiltonian iteration at the level (1 + rtol) gamma_lb: the certificate is the tolerance
    for _ in range(max_iter):
        g = (1.0 + rtol) * g_lb
        H = _hamiltonian(A, B, C, D, g)
        lam = la.eigvals(H)
        hn = np.abs(H).sum(axis=0).max()
        on_axis = np.abs(lam.real) <= 1e-8 * np.abs(lam) + 1e3 * _EPS * hn
        w_x = np.unique(np.abs(lam.imag[on_axis]))
        w_x = w_x[(w_x > lo) & (w_x < hi)]
        if w_x.size == 0:
            break                                  # certified: no gain above g in the band
        pts = np.concatenate([[lo], w_x, [hi if np.isfinite(hi) else 2.0 * w_x[-1] + 1.0]])
        mids = 0.5 * (pts[:-1] + pts[1:])
        smid = ev.sigma(mids)
        best = int(np.argmax(smid))
        w_new, g_new = _refine(ev, pts[best], pts[best + 1], float(mids[best]), float(smid[best]))
        if g_new <= g:
            # a crossing pair closer than the midpoint grid resolves (a near-tangency blurred
            # by round-off): search a narrow bracket around every crossing
            for wc in w_x:
                half = 1e-3 * wc
                w_c, g_c = _refine(ev, max(lo, wc - half), min(hi, wc + half), float(wc),
                                   float(ev.sigma(np.array([wc]))[0]))
                if g_c > g_new:
                    w_new, g_new = w_c, g_c
        improved = g_new > g_lb * (1.0 + 0.5 * rtol)
        if g_new > g_lb:
            w_pk, g_lb = w_new, g_new
        if not improved:
            break          # no gain above g around the crossings: they were tangencies / round-off
    else:
        raise FlexctlNumericalError(f"hinf_norm: no convergence in {max_iter} Hamiltonian iterations")

    if np.isfinite(w_pk):                          # final value by a direct solve
        direct = float(ev.sigma(np.array([w_pk]), exact=True)[0])
        # the Schur route's gains near a defective pole carry its conditioning: the direct value is
        # the one returned (the peak's frequency is flat to first order, so it is the peak's value)
        g_lb = direct if ev.T is not None else max(g_lb, direct)
    return (g_lb, w_pk) if return_frequency else g_lb


def sigma_max(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """Largest singular value of ``G(jw)`` at the frequencies ``w`` (rad/s), shape (len(w),)."""
    sys = _as_statespace(sys)
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    return _Evaluator.build(A, B, C, D).sigma(np.asarray(w, float))
