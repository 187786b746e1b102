"""Batched resolvent solves ``(s_k I - A)^-1 B`` over many frequencies.

The shifted matrices are built and solved a chunk of frequencies at a time, so that no block of
them exceeds :data:`CHUNK_ENTRIES` complex entries (the ``(nf, n, m)`` result is allocated
whole): one ``(nf, n, n)`` array for thousands of frequencies is hundreds of megabytes, and numpy
asks the kernel to back such arrays with transparent huge pages, whose first touch is slow on
virtual machines.  Each matrix is solved by its own LAPACK call as
in one batched :func:`numpy.linalg.solve`, so the chunking does not change a single bit.
"""
from __future__ import annotations

import numpy as np

__all__ = ["CHUNK_ENTRIES", "resolvent_solve"]

#: complex entries of the shifted matrices per chunk (1 MiB; numpy asks for huge pages from 4 MiB)
CHUNK_ENTRIES = 2 ** 16


def resolvent_solve(s: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``X_k = (s_k I - A)^-1 B`` for every ``s_k``.

    Parameters
    ----------
    s : array_like, complex, shape (nf,)
        The shifts (``j w`` of a continuous system, ``exp(j w dt)`` of a discrete one).
    A : ndarray, shape (n, n), real or complex
    B : ndarray, shape (n, m)

    Returns
    -------
    ndarray, complex, shape (nf, n, m)

    Examples
    --------
    >>> import numpy as np
    >>> from flexctl.lti.resolvent import resolvent_solve
    >>> resolvent_solve(np.array([1j, 2.0]), np.array([[-1.0]]), np.array([[2.0]]))[:, 0, 0]
    array([1.        -1.j, 0.66666667+0.j])
    """
    s = np.atleast_1d(np.asarray(s, complex))
    A = np.asarray(A)
    n, m = A.shape[0], B.shape[1]
    out = np.empty((s.size, n, m), complex)
    if n == 0:
        out[...] = 0.0
        return out
    step = max(1, CHUNK_ENTRIES // (n * n))
    d = np.arange(n)
    Bc = np.asarray(B).astype(complex)
    for i in range(0, s.size, step):
        sk = s[i:i + step]
        M = np.empty((sk.size, n, n), complex)
        M[...] = -A
        M[:, d, d] += sk[:, None]
        out[i:i + step] = np.linalg.solve(M, np.broadcast_to(Bc, (sk.size, n, m)))
    return out
