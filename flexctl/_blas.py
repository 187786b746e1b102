"""Run dense linear algebra single-threaded, and describe the BLAS in use.

The integrator factors and multiplies 200x200 matrices thousands of times, and the
reduction's certificates solve a few dense 800x800 eigenvalue problems: on a machine
whose cores are shared, a multi-threaded BLAS spends far longer synchronizing its
threads than computing.  :func:`single_threaded_blas` limits the
BLAS libraries loaded in the process (numpy's and scipy's OpenBLAS, MKL, BLIS) to one
thread inside a ``with`` block, through threadpoolctl, and restores them afterwards.  A block
entered inside another one finds the libraries again only when a module was imported since the
outer block found them (an import is what loads a library); otherwise they are limited already
and it costs nothing, so a task may wrap its whole run while the simulations inside wrap theirs.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Iterator

__all__ = ["single_threaded_blas", "blas_info"]


def _loaded() -> None:
    import numpy  # noqa: F401  (load the libraries threadpoolctl inspects)
    import scipy.linalg  # noqa: F401


#: ``len(sys.modules)`` when each open block (outermost first) last found the libraries
_open: list[int] = []


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Context manager: the BLAS libraries loaded in the process use one thread inside the block.

    Entering it finds the libraries (threadpoolctl reads the process's memory map), which costs
    milliseconds: wrap a whole simulation, not each of its steps.  Inside another block with no
    module imported since that one found them, entering is free (module docstring).
    """
    from threadpoolctl import threadpool_limits

    _loaded()
    if _open and _open[-1] == len(sys.modules):
        _open.append(_open[-1])
        try:
            yield
        finally:
            _open.pop()
        return
    with threadpool_limits(limits=1, user_api="blas"):
        _open.append(len(sys.modules))
        try:
            yield
        finally:
            _open.pop()


def blas_info() -> list[dict[str, Any]]:
    """The BLAS libraries loaded in this process: API, kernel (architecture), version, threads."""
    from threadpoolctl import threadpool_info

    _loaded()
    return [{k: d.get(k) for k in ("internal_api", "architecture", "version", "num_threads", "threading_layer")}
            | {"library": d.get("filepath", "").rsplit("/", 1)[-1]}
            for d in threadpool_info() if d.get("user_api") == "blas"]
