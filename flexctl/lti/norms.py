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
from .resolvent import resolvent_solve

__all__ = ["hinf_norm", "sigma_max"]

_EPS = np.finfo(float).eps

#: a system whose state matrix has a connected block larger than this is evaluated through its
#: border (:class:`_Bordered`) when one exists
_BORDER_MIN_BLOCK = 64
#: least damping ratio of a 2x2 block that the border route eliminates
_BLOCK_DAMPING = 1e-4
#: a system with ill-conditioned eigenvectors and at most this many states (and no border) is
#: evaluated by dense LU solves, above it in its complex Schur form
_DENSE_MAX_STATES = 128


class _NotStable(ValueError):
    """:func:`hinf_norm` of a system with a pole on or right of the imaginary axis (infinite norm)."""


def _components(A: np.ndarray) -> list[np.ndarray]:
    """Index sets of the connected components of the sparsity pattern of ``A`` (one 2x2 block per
    mode of a modal realization): ``A`` is block diagonal on them."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    k, label = connected_components(csr_matrix(A != 0), directed=True, connection="weak")
    order = np.argsort(label, kind="stable")
    return np.split(order, np.cumsum(np.bincount(label, minlength=k))[:-1])


def _block_eig(A: np.ndarray, blocks: list[np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Eigen-decomposition of ``A`` block by block: ``(lam, V, blocks)`` with ``A V = V diag(lam)``.

    ``blocks`` are the index sets of the connected components of the sparsity pattern of
    ``A`` (:func:`_components`, or as given), so ``V`` is block diagonal and the decomposition costs
    the sum of the blocks' cubes instead of the cube of ``n``.
    """
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, complex), np.zeros((0, 0), complex), []
    blocks = _components(A) if blocks is None else blocks
    lam = np.empty(n, complex)
    V = np.zeros((n, n), complex)
    for b in blocks:
        lb, vb = la.eig(A[np.ix_(b, b)])
        lam[b] = lb
        V[np.ix_(b, b)] = vb
    return lam, V, blocks


def _border_split(A: np.ndarray, max_border: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """States of ``A`` split into independent 2x2 and 1x1 blocks and a small coupling border.

    A state is moved to the border greedily (most couplings to the states not yet in the border
    first, the lowest index on a tie) until every other state is coupled to at most one other
    non-border state: the non-border states then form pairs and singles that are coupled to each
    other only through the border (e.g. a modal plant closed with a controller and weights, the
    controller's and the weights' states the border).

    Returns
    -------
    (pairs, singles, border) or None
        Index arrays of shapes ``(k2, 2)``, ``(k1,)``, ``(n2,)``; ``None`` when the border would
        need more than ``max_border`` states.
    """
    n = A.shape[0]
    S = A != 0
    np.fill_diagonal(S, False)
    S = S | S.T
    alive = np.ones(n, bool)
    deg = S.sum(axis=1)
    border = []
    while n and deg.max() > 1:
        if len(border) >= max_border:
            return None
        i = int(np.argmax(deg))
        border.append(i)
        alive[i] = False
        deg = deg - (S[i] & alive)
        deg[i] = -1
    loc = np.flatnonzero(alive)
    partner = np.full(n, -1)
    r, c = np.nonzero(S[np.ix_(loc, loc)])
    partner[loc[r]] = loc[c]
    pairs = np.array([(i, partner[i]) for i in loc if i < partner[i]], dtype=int).reshape(-1, 2)
    singles = loc[partner[loc] < 0]
    # a block is eliminated only when (jw I - A_k) is well conditioned at every frequency: its poles
    # damped (damping ratio at least _BLOCK_DAMPING); the others (rigid-body modes, unstable or
    # undamped ones) join the border, where the border's solve treats them with the coupling
    i, j = pairs[:, 0], pairs[:, 1]
    tr, det = A[i, i] + A[j, j], A[i, i] * A[j, j] - A[i, j] * A[j, i]
    lam = 0.5 * tr[:, None] + np.array([1.0, -1.0]) * np.sqrt(0.25 * tr.astype(complex)[:, None] ** 2 - det[:, None])
    ok2 = np.all(-lam.real >= _BLOCK_DAMPING * np.abs(lam), axis=1) & (det != 0)
    a1 = A[singles, singles]
    ok1 = a1 < 0
    border = np.concatenate([np.array(border, dtype=int), pairs[~ok2].ravel(), singles[~ok1]])
    if border.size > max_border:
        return None
    return pairs[ok2], singles[ok1], np.sort(border)


def _low_rank(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``M = U V`` with ``U`` of full column rank (the SVD, singular values below ``n eps`` of the
    largest dropped): shapes ``(r, c)`` -> ``(r, k)``, ``(k, c)``."""
    if not M.size or not np.any(M):
        return np.zeros((M.shape[0], 0)), np.zeros((0, M.shape[1]))
    U, sv, Vt = np.linalg.svd(M, full_matrices=False)
    k = int(np.sum(sv > max(M.shape) * _EPS * sv[0]))
    return U[:, :k] * sv[:k], Vt[:k]


@dataclass(frozen=True, eq=False)
class _Bordered:
    """``G(jw)`` of a system whose states are independent 2x2 / 1x1 blocks coupled through a small border.

    With the states ordered ``[x1; x2]`` (``x1`` the blocks, ``A11`` block diagonal; ``x2`` the
    border, :func:`_border_split`) and the couplings factored ``A12 = U12 V12``, ``A21 = U21 W21``
    (:func:`_low_rank`), the blocks' transfer matrix ``H(s) = [C1; W21] (sI - A11)^-1 [B1, U12]``
    costs ``O(n1)`` per frequency (each 2x2 block's inverse in closed form) and eliminating ``x1``
    leaves the border's ``n2 x n2`` system for ``x2 = X w``::

        (sI - A22 - U21 H_vu V12) X = B2 + U21 H_vb,   G = D + H_cb + (H_cu V12 + C2) X

    (``H_cb, H_cu, H_vb, H_vu``: the blocks of ``H`` by rows ``C1 | W21`` and columns ``B1 | U12``).
    This is the linear fractional transformation of the blocks' system and the border's, e.g. of
    a modal plant's frequency response and a small controller's, evaluated at many frequencies at
    once.
    """

    pa: np.ndarray                # (k2,) entries a, b, c, d of each 2x2 block
    pb: np.ndarray
    pc: np.ndarray
    pd: np.ndarray
    sa: np.ndarray                # (k1,) the 1x1 blocks
    outer: np.ndarray             # (4 k2 + k1, q t): products of the rows and columns of each block
    q: int                        # rows of H: p + rank(A21)
    t: int                        # columns of H: m + rank(A12)
    A22: np.ndarray
    B2: np.ndarray
    C2: np.ndarray
    D: np.ndarray
    U21: np.ndarray
    V12: np.ndarray
    nb: int                       # border states

    @classmethod
    def build(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
              split: tuple[np.ndarray, np.ndarray, np.ndarray]) -> "_Bordered":
        pairs, singles, border = split
        loc = np.concatenate([pairs.ravel(), singles])
        U12, V12 = _low_rank(A[np.ix_(loc, border)])
        U21, W21 = _low_rank(A[np.ix_(border, loc)])
        rows = np.vstack([C[:, loc], W21])                     # (q, n1)
        cols = np.hstack([B[loc], U12])                         # (n1, t)
        k2 = pairs.shape[0]
        r0, r1 = rows[:, 0:2 * k2:2], rows[:, 1:2 * k2:2]
        c0, c1 = cols[0:2 * k2:2], cols[1:2 * k2:2]
        q, t = rows.shape[0], cols.shape[1]

        def prod(r, c):
            return np.einsum("qk,kt->kqt", r, c).reshape(-1, q * t)
        outer = np.vstack([prod(r0, c0), prod(r0, c1), prod(r1, c0), prod(r1, c1),
                           prod(rows[:, 2 * k2:], cols[2 * k2:])]).astype(complex)
        i, j = pairs[:, 0], pairs[:, 1]
        return cls(A[i, i], A[i, j], A[j, i], A[j, j], A[singles, singles], outer, q, t,
                   A[np.ix_(border, border)], B[border], C[:, border], D, U21, V12, border.size)

    def response(self, w: np.ndarray) -> np.ndarray:
        """G(jw), shape (len(w), p, m)."""
        s = 1j * np.atleast_1d(np.asarray(w, float))[:, None]
        za, zd = s - self.pa, s - self.pd
        r = 1.0 / (za * zd - self.pb * self.pc)                # 1 / det(sI - A_k)
        # (sI - A_k)^-1 = [[s - d, b], [c, s - a]] / det: four outer products per block
        coef = np.hstack([zd * r, self.pb * r, self.pc * r, za * r, 1.0 / (s - self.sa)])
        H = (coef @ self.outer).reshape(s.shape[0], self.q, self.t)
        p, m = self.D.shape
        Hcb, Hcu, Hvb, Hvu = H[:, :p, :m], H[:, :p, m:], H[:, p:, :m], H[:, p:, m:]
        if self.nb == 0:
            return Hcb + self.D[None]
        Sx = s[:, :, None] * np.eye(self.nb)[None] - self.A22[None] - self.U21 @ Hvu @ self.V12
        X = np.linalg.solve(Sx, self.B2[None] + self.U21 @ Hvb)
        return self.D[None] + Hcb + (Hcu @ self.V12 + self.C2[None]) @ X


@dataclass(frozen=True)
class _Evaluator:
    """Largest singular value of ``G(jw) = C (jwI - A)^-1 B + D`` at many frequencies.

    When a connected block of ``A`` has more than :data:`_BORDER_MIN_BLOCK` states and its states
    split into damped 2x2 / 1x1 blocks coupled through a border of at most ``n / 4`` states (a
    modal plant in a loop with a controller and weights: :func:`_border_split`), through that
    border (:class:`_Bordered`: ``O(n)`` per frequency plus the border's solve).  Otherwise by the
    eigen-decomposition of ``A`` (block by block, :func:`_block_eig`) when its eigenvectors are well
    conditioned (``cond(V) < 1e8``).  A defective or nearly defective ``A`` (e.g. a weight's repeated
    poles) with at most :data:`_DENSE_MAX_STATES` states is evaluated by dense LU solves of
    ``(jw I - A) X = B`` (the evaluation ``exact=True`` always uses, batched over the
    frequencies); a larger one in the complex Schur form ``A = Z T Z^H``: one triangular solve of
    ``(jw I - T)`` per frequency, ``O(n^2)`` instead of ``O(n^3)``.  The Schur route sums the
    terms of a non-normal ``T`` whose sizes can exceed the result by many orders (on a weighted
    loop of 48-68 states its gains differ from the dense solve's by up to 6e-6 relative, more than
    the norm's tolerance), hence dense solves wherever they are affordable.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    poles: np.ndarray             # eigenvalues of A
    lam: np.ndarray | None        # eigenvalues (diagonal route) or None (Schur or border route)
    Bv: np.ndarray | None         # V^-1 B (diagonal route) or Z^H B (Schur route)
    Cv: np.ndarray | None         # C V or C Z
    T: np.ndarray | None = None   # upper-triangular Schur factor (Schur route)
    bd: _Bordered | None = None   # the border route
    dense: bool = False           # the dense route

    @classmethod
    def build(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> "_Evaluator":
        n = A.shape[0]
        if n == 0:
            return cls(A, B, C, D, np.zeros(0, complex), None, None, None)
        blocks = _components(A)
        if max(b.size for b in blocks) > _BORDER_MIN_BLOCK:
            split = _border_split(A, n // 4)
            if split is not None:
                poles = np.concatenate([la.eigvals(A[np.ix_(b, b)]) for b in blocks])
                return cls(A, B, C, D, poles, None, None, None, bd=_Bordered.build(A, B, C, D, split))
        lam, V, blocks = _block_eig(A, blocks)
        sv = np.concatenate([np.linalg.svd(V[np.ix_(b, b)], compute_uv=False) for b in blocks])
        if sv.min() > 0 and sv.max() / sv.min() < 1e8:
            Bv = np.zeros(B.shape, complex)
            for b in blocks:
                Bv[b] = la.solve(V[np.ix_(b, b)], B[b].astype(complex))
            return cls(A, B, C, D, lam, lam, Bv, C @ V)
        if n <= _DENSE_MAX_STATES:
            return cls(A, B, C, D, lam, None, None, None, dense=True)
        T, Z = la.schur(A.astype(complex), output="complex")
        return cls(A, B, C, D, lam, None, Z.conj().T @ B, C @ Z, T)

    def response(self, w: np.ndarray, exact: bool = False) -> np.ndarray:
        """G(jw), shape (len(w), p, m)."""
        w = np.atleast_1d(np.asarray(w, float))
        if self.bd is not None and not exact:
            return self.bd.response(w)
        if self.lam is not None and not exact:
            R = 1.0 / (1j * w[:, None] - self.lam[None, :])
            return np.einsum("pn,fn,nm->fpm", self.Cv, R, self.Bv) + self.D[None]
        n = self.A.shape[0]
        if n == 0:
            return np.broadcast_to(self.D.astype(complex), (w.size, *self.D.shape)).copy()
        if self.T is not None and not exact:
            out = np.empty((w.size, self.C.shape[0], self.B.shape[1]), complex)
            M = -self.T
            diag = np.diag_indices(n)
            d0 = M[diag].copy()
            for k, wk in enumerate(w):
                M[diag] = d0 + 1j * wk                    # jw I - T
                out[k] = self.Cv @ la.solve_triangular(M, self.Bv, check_finite=False) + self.D
            return out
        return self.C @ resolvent_solve(1j * w, self.A, self.B) + self.D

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


def _axis_frequencies(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, g: float) -> np.ndarray:
    """The frequencies ``w >= 0`` (sorted) where ``jw`` is an eigenvalue of ``H(g)``: where ``g`` is a
    singular value of ``G(jw)``.

    ``H(g)`` is balanced first (a diagonal similarity, the same eigenvalues) and an eigenvalue counts
    as imaginary when its real part is within ``1e-8 |lambda| + 1e3 eps ||H||_1`` of the axis, the
    norm that of the balanced matrix: the eigensolver's error is relative to it, while the unbalanced
    norm (entries of ``B B^T`` and ``C^T C`` in a realization with widely spread state scales) can be
    so large that every eigenvalue would pass the test and the certificate would certify nothing.
    """
    H, _ = la.matrix_balance(_hamiltonian(A, B, C, D, g), permute=False)
    lam = la.eigvals(H)
    hn = np.abs(H).sum(axis=0).max()
    on_axis = np.abs(lam.real) <= 1e-8 * np.abs(lam) + 1e3 * _EPS * hn
    return np.unique(np.abs(lam.imag[on_axis]))


def _refine(ev: _Evaluator, lo: float, hi: float, w0: float, s0: float) -> tuple[float, float]:
    """Bounded scalar maximization of sigma_max on [lo, hi]; never returns less than (w0, s0).

    The search runs in the bracket's own coordinate ``u`` (``w = c + h u``, ``|u| <= 1``): Brent's
    bounded method stops at ``sqrt(eps) |u| + xatol / 3``, so the resolution is ``sqrt(eps) h``
    instead of ``sqrt(eps) |w|`` (which, on a sharp resonance, leaves the gain up to ~1e-11 below
    its peak).  When that is still coarser than ``1e-10 |w|``, a second search in a bracket of
    ``10 sqrt(eps) h`` around the first maximum brings the frequency to it.
    """
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo <= 1e-14 * max(abs(hi), 1.0):
        return w0, s0
    xatol = 1e-10 * max(abs(hi), 1e-12)
    best = (w0, s0)
    for _ in range(2):
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        res = minimize_scalar(lambda u: -ev.sigma(np.array([c + h * u]))[0], bounds=(-1.0, 1.0), method="bounded",
                              options={"xatol": xatol / h, "maxiter": 100})
        if -res.fun > best[1]:
            best = (float(c + h * res.x), float(-res.fun))
        r = 10.0 * np.sqrt(_EPS) * h
        if r <= xatol:
            break
        x = c + h * float(res.x)
        lo, hi = max(lo, x - r), min(hi, x + r)
    return best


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
    gain evaluations: through the border of a modal plant's loop (``O(n)`` per frequency,
    :class:`_Bordered`), by the eigen-decomposition of ``A``, or by triangular solves in its
    complex Schur form when its eigenvectors are ill-conditioned; the value at the
    peak is evaluated again by a dense solve (and returned, after Schur-form gains).  ``A`` is
    first balanced by a diagonal similarity (``scipy.linalg.matrix_balance``) which does not
    change ``G``.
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
        raise _NotStable(f"hinf_norm: the system is not stable (pole at {worst:.6g}); "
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
        w_x = _axis_frequencies(A, B, C, D, g)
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
