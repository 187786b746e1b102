"""The generalized plant as the H-infinity LMIs see it: partition, assumptions, scaling, coordinates.

* :func:`partition` splits a generalized plant into ``A, B1, B2, C1, C2, D11, D12, D21, D22``;
  :func:`check_assumptions` checks the standard assumptions of the output-feedback problem.
* :func:`scale_plant` balances the state coordinates (diagonal similarity, Osborne/TB01ID
  style, powers of 2, :func:`balance_plant`) and normalizes the control and measurement
  channels (the controller absorbs those scalings); the closed-loop map ``w -> z`` is unchanged.
* :func:`riccati_coordinates` and :func:`lmi_coordinates` are full state transformations that
  balance the two Riccati (or LMI) solutions, so that the LMI variables ``X`` and ``Y`` of
  :mod:`flexctl.synthesis.hinf_lmi` span few decades (see ``docs/theory/hinf_lmi.md``).
"""
from __future__ import annotations

import control
import numpy as np
import scipy.linalg as la

from ..exceptions import SynthesisError

__all__ = ["partition", "check_assumptions", "balance_plant", "balanced_system", "scale_plant",
           "unstable_uncontrollable_modes", "riccati_coordinates", "lmi_coordinates", "transform_states",
           "RIC_REG"]

#: relative regularization of the H2 Riccati solutions used as coordinates
RIC_REG = 1e-9


def partition(P: control.StateSpace, nmeas: int, ncon: int) -> dict[str, np.ndarray]:
    """The blocks ``A, B1, B2, C1, C2, D11, D12, D21, D22`` of a continuous generalized plant.

    The last ``ncon`` inputs are the controls, the last ``nmeas`` outputs the measurements;
    a discrete plant, sizes that do not fit or non-finite entries raise :class:`SynthesisError`.
    """
    if P.dt not in (0, None):
        raise SynthesisError(f"the generalized plant must be continuous-time (dt={P.dt})")
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    p, m = D.shape
    if not (0 <= nmeas < p) or not (0 < ncon < m):
        raise SynthesisError(f"nmeas={nmeas}, ncon={ncon} do not fit a plant with {p} outputs and "
                             f"{m} inputs (need 0 <= nmeas < outputs and 0 < ncon < inputs)")
    if not np.all(np.isfinite(np.hstack([np.vstack([A, C]), np.vstack([B, D])]))):
        raise SynthesisError("the generalized plant has non-finite entries")
    p1, m1 = p - nmeas, m - ncon
    return {"A": A, "B1": B[:, :m1], "B2": B[:, m1:], "C1": C[:p1], "C2": C[p1:],
            "D11": D[:p1, :m1], "D12": D[:p1, m1:], "D21": D[p1:, :m1], "D22": D[p1:, m1:]}


def balance_plant(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, n_iter: int = 20
                  ) -> np.ndarray:
    """Diagonal state scaling ``d`` (powers of 2) balancing ``[[A, B], [C, 0]]``.

    The new coordinates are ``x = diag(d) x_new``: ``A -> D^-1 A D``,
    ``B -> D^-1 B``, ``C -> C D``; the transfer function is unchanged.  For each
    state the 2-norm of its row (in ``[A, B]``, off-diagonal) and of its column
    (in ``[A; C]``, off-diagonal) are equalized (Osborne iteration, as SLICOT
    TB01ID does for the system matrix).

    Returns
    -------
    d : ndarray, shape (n,)
    """
    n = A.shape[0]
    d = np.ones(n)
    Ab, Bb, Cb = A.copy(), B.copy(), C.copy()
    for _ in range(n_iter):
        changed = False
        for i in range(n):
            row = np.hypot(np.linalg.norm(np.delete(Ab[i], i)), np.linalg.norm(Bb[i]))
            col = np.hypot(np.linalg.norm(np.delete(Ab[:, i], i)), np.linalg.norm(Cb[:, i]))
            if row == 0 or col == 0:
                continue
            f = 2.0 ** np.round(0.5 * np.log2(row / col))
            if f != 1.0:
                changed = True
                d[i] *= f
                Ab[i, :] /= f
                Bb[i, :] /= f
                Ab[:, i] *= f
                Cb[:, i] *= f
        if not changed:
            break
    return d


def balanced_system(P: control.StateSpace) -> control.StateSpace:
    """``P`` in the state coordinates of :func:`balance_plant` (same transfer function, same D)."""
    A, B, C = (np.asarray(M, float) for M in (P.A, P.B, P.C))
    d = balance_plant(A, B, C)
    return control.ss(A * (1 / d)[:, None] * d[None, :], B / d[:, None], C * d[None, :], P.D)


def scale_plant(parts: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Balanced states (:func:`balance_plant`), then unit-norm control and measurement channels.

    Returns
    -------
    (dict, dict)
        The scaled blocks (as :func:`partition`) and the scalings ``{"state": d, "u": su, "y": sy}``:
        ``x = diag(d) x_s``, ``u = su * u_s``, ``y_s = sy * y``.
    """
    A, B1, B2, C1, C2 = parts["A"], parts["B1"], parts["B2"], parts["C1"], parts["C2"]
    d = balance_plant(A, np.hstack([B1, B2]), np.vstack([C1, C2]))
    A, B1, B2 = A * d[None, :] / d[:, None], B1 / d[:, None], B2 / d[:, None]
    C1, C2 = C1 * d[None, :], C2 * d[None, :]
    D12, D21 = parts["D12"], parts["D21"]
    su = np.linalg.norm(np.vstack([B2, D12]), axis=0)
    su = np.where(su > 0, 1.0 / su, 1.0)
    sy = np.linalg.norm(np.hstack([C2, D21]), axis=1)
    sy = np.where(sy > 0, 1.0 / sy, 1.0)
    out = {"A": A, "B1": B1, "B2": B2 * su, "C1": C1, "C2": C2 * sy[:, None], "D11": parts["D11"],
           "D12": D12 * su, "D21": D21 * sy[:, None], "D22": parts["D22"] * sy[:, None] * su[None, :]}
    return out, {"state": d, "u": su, "y": sy}


def unstable_uncontrollable_modes(A: np.ndarray, B: np.ndarray, tol: float = 1e-10) -> list[complex]:
    """Eigenvalues of A with Re >= 0 that fail the PBH rank test for (A, B).

    The test runs on the balanced pair; a mode counts as unstable when
    ``Re(lambda) >= -1e-9 max(1, |lambda|)`` and as uncontrollable when
    ``sigma_min([A - lambda I, B]) <= tol ||[A, B]||``.
    """
    n = A.shape[0]
    d = balance_plant(A, B, np.zeros((0, n)))
    Ab, Bb = A * d[None, :] / d[:, None], B / d[:, None]
    scale = max(1.0, np.linalg.norm(np.hstack([Ab, Bb]), 2))
    bad = []
    for lam in la.eigvals(Ab):
        if lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        s = la.svdvals(np.hstack([Ab - lam * np.eye(n), Bb]))
        if s[-1] <= tol * scale:
            bad.append(complex(lam))
    return bad


def check_assumptions(P: control.StateSpace, nmeas: int, ncon: int, *, require_regular: bool = True
                      ) -> None:
    """Raise :class:`SynthesisError` naming the failed standard assumption.

    Checks ``(A, B2)`` stabilizable, ``(C2, A)`` detectable and, when
    ``require_regular``, ``D12`` full column rank and ``D21`` full row rank
    (a regular problem: the optimum is attained by a proper controller).
    """
    g = partition(P, nmeas, ncon)
    bad = unstable_uncontrollable_modes(g["A"], g["B2"])
    if bad:
        raise SynthesisError(f"(A, B2) is not stabilizable: modes {np.round(bad, 6).tolist()} cannot be "
                             "moved by the control inputs")
    bad = unstable_uncontrollable_modes(g["A"].T, g["C2"].T)
    if bad:
        raise SynthesisError(f"(C2, A) is not detectable: modes {np.round(bad, 6).tolist()} are not seen "
                             "by the measurements")
    if require_regular:
        D12, D21 = g["D12"], g["D21"]
        r12 = np.linalg.matrix_rank(D12) if D12.size else 0
        if r12 < ncon:
            raise SynthesisError(f"D12 (shape {D12.shape}) has rank {r12} < ncon={ncon}: the problem is "
                                 "singular (some control is not penalized at high frequency); weight u "
                                 "with a nonzero high-frequency gain")
        r21 = np.linalg.matrix_rank(D21) if D21.size else 0
        if nmeas and r21 < nmeas:
            raise SynthesisError(f"D21 (shape {D21.shape}) has rank {r21} < nmeas={nmeas}: the problem is "
                                 "singular (some measurement is noise-free at high frequency); add a "
                                 "measurement-noise input")


def riccati_coordinates(g: dict[str, np.ndarray], rel_reg: float = RIC_REG
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """State transformation ``x = T x_new`` balancing the two H2 Riccati solutions.

    ``X2`` (control ARE of ``(A, B2, C1, D12)``) and ``Y2`` (filter ARE of
    ``(A, C2, B1, D21)``), both regularized by ``rel_reg`` times the largest
    eigenvalue of the two (``Y2`` vanishes when ``w`` can be read off ``y``),
    become equal and diagonal: ``T' X2 T = T^-1 Y2 T^-T = Sigma``.
    The LMI variables behave like ``gamma X_inf^-1`` and ``gamma Y_inf^-1``, so in
    these coordinates both are balanced (``docs/theory/hinf_lmi.md``).

    Returns
    -------
    (T, T_inv) : tuple of ndarray, shape (n, n), or None
        ``None`` when a Riccati equation has no stabilizing solution (singular
        ``D12'D12`` / ``D21 D21'``, no measurement, ...): the caller keeps the
        diagonal scaling.
    """
    A, B1, B2, C1, C2 = g["A"], g["B1"], g["B2"], g["C1"], g["C2"]
    D12, D21 = g["D12"], g["D21"]
    n = A.shape[0]
    if C2.shape[0] == 0:
        return None
    try:
        X2 = la.solve_continuous_are(A, B2, C1.T @ C1, D12.T @ D12, s=C1.T @ D12)
        Y2 = la.solve_continuous_are(A.T, C2.T, B1 @ B1.T, D21 @ D21.T, s=B1 @ D21.T)
        X2, Y2 = 0.5 * (X2 + X2.T), 0.5 * (Y2 + Y2.T)
        top = max(np.linalg.eigvalsh(X2)[-1], np.linalg.eigvalsh(Y2)[-1])
        if not (np.isfinite(top) and top > 0):
            return None
        Lo = np.linalg.cholesky(X2 + rel_reg * top * np.eye(n))
        Lc = np.linalg.cholesky(Y2 + rel_reg * top * np.eye(n))
        U, s, Vt = la.svd(Lo.T @ Lc)
    except (la.LinAlgError, ValueError):
        return None
    r = 1.0 / np.sqrt(s)
    return (Lc @ Vt.T) * r[None, :], r[:, None] * (U.T @ Lo.T)


def lmi_coordinates(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``x = T x_new`` making a solution's ``X`` and ``Y`` equal and diagonal (``None`` if not definite)."""
    try:
        Lx, Ly = np.linalg.cholesky(X), np.linalg.cholesky(Y)
    except np.linalg.LinAlgError:
        return None
    U, s, Vt = la.svd(Ly.T @ Lx)
    if not np.all(s > 0):
        return None
    r = 1.0 / np.sqrt(s)
    return (Lx @ Vt.T) * r[None, :], r[:, None] * (U.T @ Ly.T)


def transform_states(g: dict[str, np.ndarray], T: np.ndarray, Ti: np.ndarray) -> dict[str, np.ndarray]:
    """The plant in coordinates ``x = T x_new`` (``Ti = T^-1``)."""
    return {**g, "A": Ti @ g["A"] @ T, "B1": Ti @ g["B1"], "B2": Ti @ g["B2"],
            "C1": g["C1"] @ T, "C2": g["C2"] @ T}
