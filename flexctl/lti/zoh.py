"""Exact zero-order-hold discretization, block by block for modal systems.

``x[k+1] = Ad x[k] + Bd u[k]`` with ``Ad = e^{A h}``, ``Bd = int_0^h e^{A s} ds B``: the top
blocks of ``expm([[A, B], [0, 0]] h)``.  When ``A`` is block diagonal with 2x2 blocks
(:func:`flexctl.lti.modal.is_modal`) the blocks decouple, so each is discretized on its own:

* rigid-body and under-damped blocks in standard form with the input on ``z'`` in closed form
  (:func:`flexctl.lti.modal.mode_zoh`; classes from :func:`flexctl.lti.modal.closed_form_blocks`),
* every other block (over- or critically damped, not in standard form) by the exponential of its
  own ``(2 + m) x (2 + m)`` augmented matrix ``[[A_k, B_k], [0, 0]]``.

A non-modal ``A`` (a balanced reduction) takes one exponential of the full augmented matrix.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as la

from .modal import BlockClasses, closed_form_blocks, diagonal_blocks, is_modal, mode_zoh

__all__ = ["ZOHModel", "block_zoh", "zoh_discretize"]


@dataclass(frozen=True, eq=False)
class ZOHModel:
    """``x+ = Ad x + Bd u``, ``y = C x + D u``; for modal plants ``Ad`` is kept as blocks.

    Attributes
    ----------
    Ad : ndarray, shape (n, n) or (n/2, 2, 2)
    Bd : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
    D : ndarray, shape (p, m)
    dt : float
        Sample time (s).
    blocks : bool
        True when ``Ad`` holds the 2x2 diagonal blocks.
    classes : BlockClasses or None
        For blocks: which were discretized in closed form, with their ``omega`` and ``sigma``.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    blocks: bool
    classes: BlockClasses | None = None

    def dense(self) -> np.ndarray:
        """``Ad`` as a dense (n, n) matrix."""
        if not self.blocks:
            return self.Ad
        k = self.Ad.shape[0]
        out = np.zeros((k, 2, k, 2))
        out[np.arange(k), :, np.arange(k), :] = self.Ad
        return out.reshape(2 * k, 2 * k)


def block_zoh(blocks: np.ndarray, B_blocks: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, BlockClasses]:
    """Exact ZOH of decoupled 2x2 blocks ``x_k' = A_k x_k + B_k u``.

    Parameters
    ----------
    blocks : ndarray, shape (k, 2, 2)
        ``A_k`` (:func:`flexctl.lti.modal.diagonal_blocks` of a modal ``A``).
    B_blocks : ndarray, shape (k, 2, m)
        ``B_k`` (``B.reshape(k, 2, m)``).
    dt : float
        Hold interval (s).

    Returns
    -------
    Phi : ndarray, shape (k, 2, 2)
        ``e^{A_k dt}``.
    Gamma : ndarray, shape (k, 2, m)
        ``int_0^dt e^{A_k s} ds B_k``.
    classes : BlockClasses
        The blocks done in closed form; the others took a ``(2 + m)``-square exponential.

    Examples
    --------
    >>> import numpy as np
    >>> Phi, Gam, _ = block_zoh(np.array([[[0.0, 1.0], [0.0, 0.0]]]), np.array([[[0.0], [2.0]]]), 0.5)
    >>> Phi[0].tolist(), Gam[0, :, 0].tolist()
    ([[1.0, 0.5], [0.0, 1.0]], [0.25, 1.0])
    """
    Ab = np.asarray(blocks, float)
    Bb = np.asarray(B_blocks, float)
    k, m = Ab.shape[0], Bb.shape[2]
    cls = closed_form_blocks(Ab, Bb)
    Phi, Gam = np.empty((k, 2, 2)), np.empty((k, 2, m))
    closed = cls.closed
    if closed.any():
        P, g = mode_zoh(cls.omega[closed], cls.sigma[closed], dt)
        Phi[closed] = P
        Gam[closed] = g[:, :, None] * Bb[closed, 1, None, :]
    rest = ~closed
    if rest.any():
        aug = np.zeros((int(rest.sum()), 2 + m, 2 + m))
        aug[:, 0:2, 0:2] = Ab[rest]
        aug[:, 0:2, 2:] = Bb[rest]
        E = la.expm(aug * dt)
        Phi[rest], Gam[rest] = E[:, 0:2, 0:2], E[:, 0:2, 2:]
    return Phi, Gam, cls


def zoh_discretize(sys: control.StateSpace, dt: float) -> ZOHModel:
    """Exact ZOH discretization of a continuous ``sys`` at ``dt`` (s).

    Block by block (:func:`block_zoh`) when ``sys.A`` is 2x2 block diagonal, one exponential of
    the augmented matrix otherwise.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time system.
    dt : float
        Hold interval (s).

    Returns
    -------
    ZOHModel

    Examples
    --------
    >>> import control
    >>> z = zoh_discretize(control.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0]], 0), 0.1)
    >>> z.blocks, bool(z.classes.underdamped[0])
    (True, True)
    """
    A, B, C, D = (np.asarray(v, float) for v in (sys.A, sys.B, sys.C, sys.D))
    n, m = B.shape
    if is_modal(A):
        Phi, Gam, cls = block_zoh(diagonal_blocks(A), B.reshape(n // 2, 2, m), dt)
        return ZOHModel(Ad=Phi, Bd=Gam.reshape(n, m), C=C, D=D, dt=dt, blocks=True, classes=cls)
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = la.expm(aug * dt)
    return ZOHModel(Ad=E[:n, :n], Bd=E[:n, n:], C=C, D=D, dt=dt, blocks=False)
