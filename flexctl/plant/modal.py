"""Global vibration modes, modal form and the full linear plant (paper eqs. 31-36).

Rigid-body modes are not left to the eigen-solver: for the ``free`` arm the two
rigid-body fields are known exactly (:attr:`FEModel.rigid_basis`), so they are
M-orthonormalized directly and the eigenproblem is solved only on their
M-orthogonal complement.  That keeps the rigid frequencies at exactly zero and
the flexible ones accurate at any mesh (a plain dense solve of the 400-element
model gives rigid "frequencies" near 0.01 Hz).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._validate import check_arguments, count_argument
from ..params import ARM_SCHEMA
from .fe import FEModel

if TYPE_CHECKING:
    import control

__all__ = ["ModalModel", "modal_analysis", "full_plant", "frequency_response", "DEFAULT_OUTPUTS"]

DEFAULT_OUTPUTS = ("theta1", "theta2", "tip")


@dataclass(frozen=True, eq=False)
class ModalModel:
    """Mass-normalized modal model ``z'' + 2 zeta w z' + w^2 z = f tau``, ``q = Phi z``.

    Attributes
    ----------
    fe : FEModel
    omega : ndarray, shape (m,)
        Natural frequencies (rad/s), ascending; the first ``n_rigid`` are exactly 0.
    Phi : ndarray, shape (n, m)
        Mass-normalized mode shapes (Phi' M Phi = I, Phi' K Phi = diag(omega^2)).
    n_rigid : int
        Number of rigid-body modes (2 for ``free``, 0 for ``ccc``/``ccf``).
    zeta : float
        Modal damping ratio on every vibration mode.
    complete : bool
        True when all n modes were computed (m == n).
    """

    fe: FEModel
    omega: np.ndarray
    Phi: np.ndarray
    n_rigid: int
    zeta: float
    complete: bool

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies (Hz), rigid ones included (0)."""
        return self.omega / (2 * np.pi)

    @property
    def n_modes(self) -> int:
        return self.omega.shape[0]

    @property
    def f(self) -> np.ndarray:
        """Modal input matrix Phi' F, shape (m, 2)."""
        return self.Phi.T @ self.fe.F

    def Omega(self, outputs: Sequence[str] = DEFAULT_OUTPUTS) -> np.ndarray:
        """Modal output matrix C Phi, shape (len(outputs), m)."""
        return self.fe.output_matrix(tuple(outputs)) @ self.Phi

    @property
    def damping(self) -> np.ndarray:
        """Modal damping 2 zeta omega per mode (1/s); 0 on rigid-body modes."""
        return 2.0 * self.zeta * self.omega


def _m_orthonormalize(V: np.ndarray, M: sp.spmatrix) -> np.ndarray:
    """Columns of V made M-orthonormal (Cholesky of V'MV)."""
    G = V.T @ (M @ V)
    L = np.linalg.cholesky(0.5 * (G + G.T))
    return la.solve_triangular(L, V.T, lower=True).T


def modal_analysis(fe: FEModel, n_modes: int | None = None, *, zeta: float | None = None) -> ModalModel:
    """Global vibration modes of the FE model.

    Parameters
    ----------
    fe : FEModel
    n_modes : int, optional
        Number of lowest modes (rigid ones included).  ``None``: all n modes by a
        dense solve on the flexible subspace.  Otherwise a sparse shift-invert
        Lanczos solve (cost linear in the mesh size).
    zeta : float, optional
        Modal damping ratio (default ``fe.params.zeta``), in the arm file's ``[arm] zeta`` range.

    Returns
    -------
    ModalModel

    Raises
    ------
    DesignError
        For ``n_modes`` that is not a whole number above the rigid-body modes, or ``zeta``
        outside [0, 1).
    """
    M, K = fe.M, fe.K
    n = fe.dof
    R = fe.rigid_basis
    nr = R.shape[1]
    if n_modes is not None:
        n_modes = count_argument("n_modes", n_modes, lambda v: None if v > nr else
                                 f"must be an integer >= {nr + 1} (the {nr} rigid-body modes and at least one more)")
    zeta = fe.params.zeta if zeta is None else check_arguments({"zeta": zeta}, {"zeta": ARM_SCHEMA["zeta"]})["zeta"]
    Rn = _m_orthonormalize(R, M) if nr else R

    if n_modes is None or n_modes >= n - 1:
        # complement of the rigid subspace in the M inner product: Q' M R = 0
        if nr:
            Qfull, _ = np.linalg.qr(np.asarray(M @ Rn), mode="complete")
            Q = Qfull[:, nr:]
        else:
            Q = np.eye(n)
        Md = M.toarray()
        Kd = K.toarray()
        Kq = Q.T @ Kd @ Q
        Mq = Q.T @ Md @ Q
        lam, V = la.eigh(0.5 * (Kq + Kq.T), 0.5 * (Mq + Mq.T))
        Phi_f = Q @ V
        complete = True
    else:
        k = n_modes - nr
        # shift-invert about a negative shift: K - sigma M is positive definite
        d = K.diagonal() / np.maximum(M.diagonal(), 1e-300)
        sigma = -1e-6 * float(np.min(d[d > 0])) if np.any(d > 0) else -1.0
        A = (K - sigma * M).tocsc()
        lu = spla.splu(A)
        # deflate the rigid subspace: operator P (K - sigma M)^{-1} M restricted to the complement
        def op(x: np.ndarray) -> np.ndarray:
            y = lu.solve(np.asarray(x).ravel())
            if nr:
                y = y - Rn @ (Rn.T @ (M @ y))
            return y
        OPinv = spla.LinearOperator((n, n), matvec=op, dtype=float)
        rng = np.random.default_rng(0)
        v0 = rng.standard_normal(n)
        if nr:
            v0 = v0 - Rn @ (Rn.T @ (M @ v0))
        lam, Phi_f = spla.eigsh(K, k=k, M=M, sigma=sigma, OPinv=OPinv, v0=v0, which="LM", tol=0)
        order = np.argsort(lam)
        lam, Phi_f = lam[order], Phi_f[:, order]
        if nr:
            Phi_f = Phi_f - Rn @ (Rn.T @ (M @ Phi_f))
        Phi_f = _m_orthonormalize(Phi_f, M)
        complete = False
    lam = np.maximum(lam, 0.0)
    omega = np.concatenate([np.zeros(nr), np.sqrt(lam)])
    Phi = np.hstack([Rn, Phi_f])
    # sign convention: largest entry of each mode positive (deterministic reports)
    idx = np.argmax(np.abs(Phi), axis=0)
    Phi = Phi * np.sign(Phi[idx, np.arange(Phi.shape[1])])
    return ModalModel(fe=fe, omega=omega, Phi=Phi, n_rigid=nr, zeta=zeta, complete=complete)


def modal_state_matrices(omega: np.ndarray, zeta: np.ndarray | float, f: np.ndarray, Omega: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First-order modal matrices with states ordered (z_1, z_1', z_2, z_2', ...).

    Returns ``A (2m x 2m), B (2m x 2), C (p x 2m), D (p x 2)``.
    """
    m = omega.shape[0]
    zeta = np.broadcast_to(np.asarray(zeta, float), (m,))
    A = np.zeros((2 * m, 2 * m))
    B = np.zeros((2 * m, f.shape[1]))
    C = np.zeros((Omega.shape[0], 2 * m))
    i = np.arange(m)
    A[2 * i, 2 * i + 1] = 1.0
    A[2 * i + 1, 2 * i] = -omega**2
    A[2 * i + 1, 2 * i + 1] = -2.0 * zeta * omega
    B[2 * i + 1, :] = f
    C[:, 2 * i] = Omega
    return A, B, C, np.zeros((Omega.shape[0], f.shape[1]))


def full_plant(modal: ModalModel, outputs: Sequence[str] = DEFAULT_OUTPUTS,
               modes: Sequence[int] | None = None) -> control.StateSpace:
    """The linear plant as a python-control ``StateSpace`` in modal coordinates.

    Parameters
    ----------
    modal : ModalModel
    outputs : sequence of str
        Names from :data:`~flexctl.plant.fe.OUTPUT_NAMES` (default theta1, theta2, tip).
    modes : sequence of int, optional
        Indices of the modes to keep (default all computed ones).  States are
        ``z_p, z_p'`` for each kept mode in order: 404 states for the full
        50-element seed arm.

    Returns
    -------
    control.StateSpace
        Inputs ``tau1, tau2`` (N m); outputs as named (rad, m).
    """
    import control      # here, not at the top: the modal analysis alone does not load it

    sel = np.arange(modal.n_modes) if modes is None else np.asarray(modes, int)
    zeta = np.where(modal.omega[sel] > 0, modal.zeta, 0.0)
    A, B, C, D = modal_state_matrices(modal.omega[sel], zeta, modal.f[sel], modal.Omega(outputs)[:, sel])
    states = [f"{v}{p}" for p in sel for v in ("z", "dz")]
    return control.ss(A, B, C, D, inputs=["tau1", "tau2"], outputs=list(outputs), states=states)


def frequency_response(modal: ModalModel, freqs_hz: np.ndarray, outputs: Sequence[str] = DEFAULT_OUTPUTS,
                       modes: Sequence[int] | None = None) -> np.ndarray:
    """Transfer matrix G(j w) by the modal sum (receptance), shape (p, 2, len(freqs)).

    ``G(s) = sum_p Omega_p f_p' / (s^2 + 2 zeta w_p s + w_p^2)``; rigid modes give 1/s^2.
    """
    sel = np.arange(modal.n_modes) if modes is None else np.asarray(modes, int)
    s = 2j * np.pi * np.asarray(freqs_hz, float)
    w = modal.omega[sel]
    z = np.where(w > 0, modal.zeta, 0.0)
    den = s[None, :] ** 2 + 2 * z[:, None] * w[:, None] * s[None, :] + w[:, None] ** 2   # (m, nf)
    Om = modal.Omega(outputs)[:, sel]
    f = modal.f[sel]
    return np.einsum("pm,mj,mf->pjf", Om, f, 1.0 / den)
