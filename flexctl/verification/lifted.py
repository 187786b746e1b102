"""The sampled-data loop of an LTI controller and a linear plant, lifted over blocks of samples.

While no torque saturates, the loop of :func:`flexctl.verification.loop.run_loop` is linear
and time invariant, so ``N`` consecutive samples are one linear map of the state at the
block start (plant ``x``, controller ``xc``, held torque ``tau_-``) and of the block's
feed-forward, reference and noise.  With the plant's Markov parameters ``h_m = C Phi^m Gamma``
(+ ``D`` for ``m = 0``), the controller's ``K_0 = Dc``, ``K_m = Cc Ac^(m-1) Bc`` and the block
Toeplitz matrices ``H``, ``K`` they form, the block's torques solve the unit lower-triangular

    (I + K H) tau = ff + O xc + K (r - v - P x - D tau_-),     O = [Cc Ac^j],  P = [C Phi^j],

once for all blocks (``S = (I + K H)^-1`` by forward substitution); every block then costs a
few matrix-vector products, with the exogenous part of all blocks in one product ahead of the
loop.  The result is the step-by-step recursion re-associated: exact up to rounding.

A block in which a torque would reach its limit (or a value is not finite) is recomputed
sample by sample from its start state with the saturation, so saturating loops stay exact too.
``Phi`` is block diagonal (the modal plant's 2x2 ZOH blocks, or one dense block): its powers
are formed block by block and the 404-state plant never becomes a dense matrix.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from .linear import LinearPlant

__all__ = ["LiftedLoop", "lift_loop", "run_lifted", "BLOCK"]

#: default samples per lifted block: the set-up grows like N^2 and the per-block overhead like 1/N,
#: so a short block is cheapest on the 404-state plant (benchmarks/bench_verification.py times it); the
#: lifted run is exact, equal to the stepwise one to rounding (tested)
BLOCK = 16


def _powers(Phi: np.ndarray, n: int) -> np.ndarray:
    """``Phi^0 .. Phi^n`` of a stack of square blocks ``Phi`` (b, s, s) -> (n + 1, b, s, s), by doubling."""
    b, s, _ = Phi.shape
    W = np.empty((n + 1, b, s, s))
    W[0] = np.eye(s)
    if n >= 1:
        W[1] = Phi
    done = 2
    while done <= n:
        c = min(done - 1, n + 1 - done)
        np.matmul(W[done - 1][None], W[1:1 + c], out=W[done:done + c])
        done += c
    return W


def _toeplitz(blocks: np.ndarray, shift: int) -> np.ndarray:
    """Block lower-triangular Toeplitz matrix: block (j, i) = ``blocks[j - i - shift]`` where that
    index is >= 0, else 0; ``blocks`` (N, p, q) -> (N p, N q)."""
    N, p, q = blocks.shape
    d = np.arange(N)[:, None] - np.arange(N)[None, :] - shift
    ext = np.concatenate([blocks, np.zeros((1, p, q))])
    T = ext[np.where(d >= 0, d, N)]                    # (N, N, p, q)
    return T.transpose(0, 2, 1, 3).reshape(N * p, N * q)


def _blockmul(Phi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``blockdiag(Phi) @ x`` for Phi (b, s, s), x (b s,)."""
    b, s, _ = Phi.shape
    if s == 2:
        x2 = x.reshape(b, 2)
        return (Phi[:, :, 0] * x2[:, 0, None] + Phi[:, :, 1] * x2[:, 1, None]).reshape(-1)
    return np.matmul(Phi, x.reshape(b, s, 1)).reshape(-1)


@dataclass(frozen=True, eq=False)
class LiftedLoop:
    """The loop's matrices for blocks of ``N`` samples (see the module docstring).

    ``Z = [x (n), xc (nc), tau_- (2)]`` is the state at a block start.

    Attributes
    ----------
    N : int
        Samples per block.
    MZ : ndarray, shape (2N + pN + nc, n + nc + 2)
        ``[u; y; xc_N] = MZ @ Z + (exogenous) + MT @ tau`` (u without its exogenous part,
        ``y`` the p plant outputs of the N samples, sample-major).
    MT : ndarray, shape (pN + nc, 2N)
        Effect of the block's applied torques on ``y`` and ``xc_N``.
    SU, SR : ndarray, shape (2N, 2N), (2N, mN)
        ``u`` from the block's feed-forward and ``r - v`` (exogenous part).
    RC : ndarray, shape (nc, mN)
        ``xc_N`` from the block's ``r - v``.
    PhiN : ndarray, shape (b, s, s)
        ``Phi^N`` blocks; ``GN`` (n, 2N): ``x_N = Phi^N x + GN @ tau``.
    Phi, Gam, C, D : plant ZOH blocks (b, s, s), (n, 2), outputs (p, n), (p, 2).
    Ac, Bc, Cc, Dc : the discrete controller ``e -> u``.
    mi : tuple of int
        Rows of ``C`` the controller measures.
    """

    N: int
    MZ: np.ndarray
    MT: np.ndarray
    SU: np.ndarray
    SR: np.ndarray
    RC: np.ndarray
    PhiN: np.ndarray
    GN: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    mi: tuple[int, ...]


def lift_loop(plant: LinearPlant, Kd, mi: tuple[int, ...], N: int = BLOCK) -> LiftedLoop:
    """The lifted matrices of ``plant`` in loop with a discrete controller, blocks of ``N`` samples.

    Parameters
    ----------
    plant : LinearPlant
        Its ZOH model (2x2 modal blocks or dense) and selected outputs ``C``, ``D``.
    Kd : control.StateSpace
        Discrete controller ``e = r - y[mi] - v -> u`` (2 outputs) at the plant's hold interval.
    mi : tuple of int
        Plant outputs the controller measures, in its input order.
    N : int
        Samples per block (>= 1).

    Returns
    -------
    LiftedLoop
    """
    if N < 1:
        raise ValueError(f"N={N}: the block length must be >= 1")
    m_ = plant.model
    Phi = m_.Ad if m_.blocks else m_.Ad[None]
    b, s, _ = Phi.shape
    n = b * s
    Gam = np.asarray(m_.Bd, float)
    C, D = np.asarray(plant.C, float), np.asarray(plant.D, float)
    p = C.shape[0]
    Ac, Bc, Cc, Dc = (np.asarray(v, float) for v in (Kd.A, Kd.B, Kd.C, Kd.D))
    nc, m = Bc.shape
    mi = tuple(int(i) for i in mi)

    W = _powers(Phi, N)                                            # Phi^0..Phi^N
    # C Phi^j (N, p, n), block by block
    P = np.matmul(C.reshape(p, b, s).transpose(1, 0, 2)[None], W[:N]).transpose(0, 2, 1, 3).reshape(N, p, n)
    h = P @ Gam                                                    # (N, p, 2): C Phi^j Gamma
    h[0] += D
    H = _toeplitz(h, 1)                                            # (pN, 2N), y from the block's tau
    rows_m = (np.arange(N)[:, None] * p + np.asarray(mi)[None, :]).ravel()
    Hm, Pm = H[rows_m], P[:, list(mi)].reshape(N * m, n)
    Dm = D[list(mi)]
    GB = np.matmul(W[:N], Gam.reshape(b, s, 2)[None]).reshape(N, n, 2)   # Phi^j Gamma
    GN = GB[::-1].transpose(1, 0, 2).reshape(n, 2 * N)

    A = _powers(Ac[None], N)[:, 0]                                 # Ac^0..Ac^N
    Oc = np.einsum("ak,jkl->jal", Cc, A[:N]).reshape(2 * N, nc)
    Kk = np.empty((N, 2, m))
    Kk[0] = Dc
    if N > 1:
        Kk[1:] = np.einsum("ak,jkl,lm->jam", Cc, A[:N - 1], Bc)
    K = _toeplitz(Kk, 0)                                           # (2N, mN)
    RC = (A[:N] @ Bc)[::-1].transpose(1, 0, 2).reshape(nc, N * m)  # xc_N from the block's e

    S = la.solve_triangular(np.eye(2 * N) + K @ Hm, np.eye(2 * N), lower=True, unit_diagonal=True)
    SK = S @ K
    d0 = np.zeros((N * m, 2))
    d0[:m] = Dm                                                    # D tau_- enters y at j = 0 only
    MZ = np.zeros((2 * N + p * N + nc, n + nc + 2))
    MZ[:2 * N, :n] = -SK @ Pm
    MZ[:2 * N, n:n + nc] = S @ Oc
    MZ[:2 * N, n + nc:] = -SK @ d0
    MZ[2 * N:2 * N + p * N, :n] = P.reshape(N * p, n)
    MZ[2 * N:2 * N + p, n + nc:] = D
    MZ[2 * N + p * N:, :n] = -RC @ Pm
    MZ[2 * N + p * N:, n:n + nc] = A[N]
    MZ[2 * N + p * N:, n + nc:] = -RC @ d0
    MT = np.vstack([H, -RC @ Hm])
    return LiftedLoop(N=N, MZ=MZ, MT=MT, SU=S - np.eye(2 * N), SR=SK, RC=RC, PhiN=W[N], GN=GN, Phi=Phi,
                      Gam=Gam, C=C, D=D, Ac=Ac, Bc=Bc, Cc=Cc, Dc=Dc, mi=mi)


def run_lifted(L: LiftedLoop, ff: np.ndarray, rv: np.ndarray, lim: np.ndarray,
               stop=None) -> tuple[np.ndarray, np.ndarray, int]:
    """Run the loop from rest over ``n`` samples.

    Parameters
    ----------
    L : LiftedLoop
    ff : ndarray, shape (n, 2)
        Feed-forward torque (N m).
    rv : ndarray, shape (n, m)
        Reference minus measurement noise of the measured outputs.
    lim : ndarray, shape (2,)
        Torque limits (N m), applied to ``ff + u``.
    stop : callable, optional
        ``stop(k0, y, u) -> bool`` called after each block with the block's outputs (L, p)
        and corrections (L, 2) starting at sample ``k0``; True ends the run there.

    Returns
    -------
    y : ndarray, shape (n_run, p)
        Plant outputs at the samples.
    u : ndarray, shape (n_run, 2)
        Controller corrections (before the feed-forward and the saturation).
    n_run : int
        Samples computed (``n`` unless ``stop`` ended the run).
    """
    N, n_s = L.N, ff.shape[0]
    p, n = L.C.shape
    nc, m = L.Bc.shape
    nblk = -(-n_s // N)
    pad = nblk * N - n_s
    FF = np.vstack([ff, np.zeros((pad, 2))]).reshape(nblk, 2 * N)
    RV = np.vstack([rv, np.zeros((pad, m))]).reshape(nblk, N * m)
    EU = FF @ L.SU.T + RV @ L.SR.T                       # u from the exogenous inputs, all blocks
    EC = RV @ L.RC.T                                     # xc_N from r - v, all blocks
    Y = np.empty((nblk, N * p))
    U = np.empty((nblk, 2 * N))
    Z = np.zeros(n + nc + 2)
    limb = np.tile(lim, N)
    MZ, MT, PhiN, GN = L.MZ, L.MT, L.PhiN, L.GN
    i_y, i_c = slice(2 * N, 2 * N + p * N), slice(2 * N + p * N, None)
    n_run = n_s
    for bk in range(nblk):
        out = MZ @ Z
        u = out[:2 * N]
        u += EU[bk]
        tot = FF[bk] + u
        if np.all(np.abs(tot) <= limb):                 # linear block (also False on NaN)
            tt = MT @ tot
            Y[bk] = out[i_y] + tt[:p * N]
            U[bk] = u
            if bk < nblk - 1:
                xc = out[i_c] + EC[bk] + tt[p * N:]
                x = _blockmul(PhiN, Z[:n])
                x += GN @ tot
                Z[:n], Z[n:n + nc], Z[n + nc:] = x, xc, tot[-2:]
        else:
            Y[bk], U[bk] = _steps(L, Z, ff[bk * N:(bk + 1) * N], rv[bk * N:(bk + 1) * N], lim, N)
        k0 = bk * N
        if stop is not None:
            kl = min(N, n_s - k0)
            if stop(k0, Y[bk].reshape(N, p)[:kl], U[bk].reshape(N, 2)[:kl]):
                n_run = k0 + kl
                break
    y = Y.reshape(nblk * N, p)[:n_run]
    return y, U.reshape(nblk * N, 2)[:n_run], n_run


def _steps(L: LiftedLoop, Z: np.ndarray, ff: np.ndarray, rv: np.ndarray, lim: np.ndarray, N: int):
    """One block sample by sample with the saturation, from (and updating) ``Z``; (pN,), (2N,)."""
    p, n = L.C.shape
    nc = L.Ac.shape[0]
    x, xc, tp = Z[:n].copy(), Z[n:n + nc].copy(), Z[n + nc:].copy()
    Y = np.zeros((N, p))
    U = np.zeros((N, 2))
    mi = list(L.mi)
    lo = -lim
    for j in range(ff.shape[0]):
        y = L.C @ x + L.D @ tp
        e = rv[j] - y[mi]
        u = L.Cc @ xc + L.Dc @ e
        tau = np.minimum(np.maximum(ff[j] + u, lo), lim)
        xc = L.Ac @ xc + L.Bc @ e
        x = _blockmul(L.Phi, x) + L.Gam @ tau
        tp = tau
        Y[j], U[j] = y, u
    Z[:n], Z[n:n + nc], Z[n + nc:] = x, xc, tp
    return Y.reshape(-1), U.reshape(-1)
