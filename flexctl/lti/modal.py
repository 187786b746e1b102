"""Modal realizations: ``A`` block diagonal with one 2x2 block per mode.

A mode in the coordinates of :func:`flexctl.plant.full_plant` (states ``z, z'``) has the block
``[[0, 1], [-omega^2, -2 zeta omega]]``; a rigid-body mode has ``omega = 0``.  These functions
recognise that structure wherever a stage exploits it (closed-form discretization, state
frequencies, rigid-body blocks): :func:`is_modal` for the block-diagonal pattern,
:func:`block_coefficients` for the form of each block, :func:`closed_form_blocks` for the blocks
:func:`mode_zoh` discretizes in closed form.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["is_modal", "diagonal_blocks", "block_coefficients", "modal_coefficients", "state_frequencies_hz",
           "BlockClasses", "closed_form_blocks", "mode_zoh"]


def is_modal(A: np.ndarray) -> bool:
    """Whether ``A`` is block diagonal with 2x2 blocks.

    Parameters
    ----------
    A : ndarray, shape (n, n)

    Returns
    -------
    bool
        False for odd ``n`` or any nonzero entry outside the 2x2 diagonal blocks.

    Examples
    --------
    >>> import numpy as np
    >>> is_modal(np.kron(np.eye(3), [[0.0, 1.0], [-4.0, -0.1]]))
    True
    """
    n = A.shape[0]
    if n % 2:
        return False
    k = n // 2
    off = np.array(A, dtype=bool).reshape(k, 2, k, 2)
    off[np.arange(k), :, np.arange(k), :] = False
    return not off.any()


def diagonal_blocks(A: np.ndarray) -> np.ndarray:
    """The 2x2 diagonal blocks of ``A`` (shape ``(n/2, 2, 2)``), for an even ``n``."""
    k = A.shape[0] // 2
    idx = np.arange(k)
    return np.asarray(A).reshape(k, 2, k, 2)[idx, :, idx, :]


def block_coefficients(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(omega^2, c, standard)`` of each 2x2 block ``[[a, b], [-omega^2, -c]]``.

    Parameters
    ----------
    blocks : ndarray, shape (k, 2, 2)
        The blocks (:func:`diagonal_blocks` of a modal ``A``).

    Returns
    -------
    omega2, c : ndarray, shape (k,)
        ``-blocks[:, 1, 0]`` and ``-blocks[:, 1, 1]``.
    standard : ndarray of bool, shape (k,)
        Block ``k`` is exactly ``[[0, 1], [-omega^2, -c]]`` with ``omega^2 >= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> w2, c, std = block_coefficients(np.array([[[0.0, 1.0], [-4.0, -0.1]], [[1.0, 0.0], [0.0, 2.0]]]))
    >>> w2.tolist(), c.tolist(), std.tolist()
    ([4.0, -0.0], [0.1, -2.0], [True, False])
    """
    b = np.asarray(blocks)
    w2, c = -b[:, 1, 0], -b[:, 1, 1]
    return w2, c, (b[:, 0, 0] == 0) & (b[:, 0, 1] == 1) & (w2 >= 0)


def modal_coefficients(A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(omega^2, 2 zeta omega)`` of each block when every block is ``[[0, 1], [-omega^2, -c]]``.

    Parameters
    ----------
    A : ndarray, shape (n, n)

    Returns
    -------
    (ndarray, ndarray) or None
        ``omega^2 >= 0`` and ``c`` per block, shape ``(n/2,)`` each; ``None`` when ``A`` is not
        block diagonal, a block is not of that form or has ``omega^2 < 0``
        (:func:`block_coefficients`).

    Examples
    --------
    >>> import numpy as np
    >>> modal_coefficients(np.kron(np.eye(2), [[0.0, 1.0], [-4.0, -0.1]]))
    (array([4., 4.]), array([0.1, 0.1]))
    """
    if not is_modal(A):
        return None
    w2, c, standard = block_coefficients(diagonal_blocks(A))
    if not standard.all():
        return None
    return w2, c


@dataclass(frozen=True, eq=False)
class BlockClasses:
    """Which 2x2 blocks of a modal system :func:`mode_zoh` discretizes in closed form.

    Attributes
    ----------
    omega, sigma : ndarray, shape (k,)
        Natural frequency (rad/s; 0 for blocks not in standard form, :func:`block_coefficients`)
        and decay rate ``c / 2 = zeta omega`` (1/s) of each block.
    rigid : ndarray of bool, shape (k,)
        Standard form with ``omega = sigma = 0`` and the input on ``z'`` only.
    underdamped : ndarray of bool, shape (k,)
        Standard form with ``0 <= sigma < omega`` and the input on ``z'`` only.
    """

    omega: np.ndarray
    sigma: np.ndarray
    rigid: np.ndarray
    underdamped: np.ndarray

    @property
    def closed(self) -> np.ndarray:
        """Blocks with a closed-form ZOH (rigid or under-damped)."""
        return self.rigid | self.underdamped


def closed_form_blocks(blocks: np.ndarray, B_blocks: np.ndarray) -> BlockClasses:
    """Classify the blocks of ``x' = A x + B u`` with ``A`` modal for a closed-form ZOH.

    Parameters
    ----------
    blocks : ndarray, shape (k, 2, 2)
        The diagonal blocks of ``A`` (:func:`diagonal_blocks`).
    B_blocks : ndarray, shape (k, 2, m)
        The rows of ``B`` of each block (``B.reshape(k, 2, m)``).

    Returns
    -------
    BlockClasses
        Rigid-body and under-damped blocks; every other block (over- or critically damped, not in
        standard form, input on ``z``) is in neither.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0], [-4.0, -0.4]], [[0.0, 1.0], [-4.0, -8.0]]])
    >>> bc = closed_form_blocks(A, np.array([[[0.0], [1.0]]] * 3))
    >>> bc.rigid.tolist(), bc.underdamped.tolist()
    ([True, False, False], [False, True, False])
    """
    w2, c2, std = block_coefficients(blocks)
    std = std & (np.asarray(B_blocks)[:, 0, :] == 0).all(axis=1)
    w = np.sqrt(np.where(std, w2, 0.0))
    sig = 0.5 * c2
    return BlockClasses(omega=w, sigma=sig, rigid=std & (w2 == 0) & (c2 == 0),
                        underdamped=std & (w > 0) & (sig < w))


def state_frequencies_hz(A: np.ndarray) -> np.ndarray | None:
    """Natural frequency (Hz) of the mode each state belongs to, for ``A`` in modal form.

    Parameters
    ----------
    A : ndarray, shape (n, n)

    Returns
    -------
    ndarray, shape (n,), or None
        ``omega / 2 pi`` of each state's block (0 for rigid-body modes); ``None`` when
        :func:`modal_coefficients` does not recognise ``A``.

    Examples
    --------
    >>> import numpy as np
    >>> state_frequencies_hz(np.array([[0.0, 1.0], [-(2 * np.pi) ** 2, 0.0]]))
    array([1., 1.])
    """
    mc = modal_coefficients(np.asarray(A, float))
    if mc is None:
        return None
    return np.repeat(np.sqrt(mc[0]) / (2 * np.pi), 2)


def mode_zoh(omega: np.ndarray, sigma: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``z'' + 2 sigma z' + omega^2 z = v``, mode by mode.

    Closed form for rigid-body modes (``omega = sigma = 0``: ``[[1, h], [0, 1]]``,
    ``(h^2/2, h)``) and under-damped ones (``0 <= sigma < omega``: ``e^{-sigma h}`` times a
    rotation at the damped frequency).

    Parameters
    ----------
    omega : ndarray, shape (k,)
        Natural frequencies (rad/s), 0 for rigid-body modes.
    sigma : ndarray, shape (k,)
        Decay rates ``zeta omega`` (1/s), 0 for rigid-body modes and below ``omega`` otherwise.
    dt : float
        Hold interval (s).

    Returns
    -------
    Phi : ndarray, shape (k, 2, 2)
        Transition matrix of each block (states ``z, z'``).
    gamma : ndarray, shape (k, 2)
        Response of ``(z, z')`` over one interval to a unit modal force ``v`` held over it.

    Examples
    --------
    >>> import numpy as np
    >>> Phi, gamma = mode_zoh(np.array([0.0]), np.array([0.0]), 0.5)
    >>> Phi[0].tolist(), gamma[0].tolist()
    ([[1.0, 0.5], [0.0, 1.0]], [0.125, 0.5])
    """
    w, s = np.asarray(omega, float), np.asarray(sigma, float)
    Phi, gamma = np.empty((w.size, 2, 2)), np.empty((w.size, 2))
    rigid = w == 0
    Phi[rigid] = np.array([[1.0, dt], [0.0, 1.0]])
    gamma[rigid] = np.array([0.5 * dt * dt, dt])
    f = ~rigid
    if f.any():
        wu, su = w[f], s[f]
        wd = np.sqrt(wu**2 - su**2)
        e, cs, sn = np.exp(-su * dt), np.cos(wd * dt), np.sin(wd * dt)
        P = np.empty((wu.size, 2, 2))
        P[:, 0, 0] = e * (cs + su / wd * sn)
        P[:, 0, 1] = e * sn / wd
        P[:, 1, 0] = -e * wu**2 / wd * sn
        P[:, 1, 1] = e * (cs - su / wd * sn)
        Phi[f] = P
        # gamma = A^-1 (Phi - I) [0; 1],  A^-1 = [[-2 zeta/w, -1/w^2], [1, 0]]
        g0 = -(2 * su / wu**2) * P[:, 0, 1] - (P[:, 1, 1] - 1.0) / wu**2
        gamma[f] = np.stack([g0, P[:, 0, 1]], axis=1)
    return Phi, gamma
