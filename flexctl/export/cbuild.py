"""Build a generated controller with the system C compiler and run it through ``ctypes``.

Used by the proof-in-the-loop tests and the benchmark; the generated module itself needs
nothing of this (any C99 compiler builds it).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["c_compiler", "compile_shared", "module_sources", "CController", "CFLAGS", "MPC_FAST_FLAGS"]

#: flags of the shared library: strict C99, optimized, no fast-math (IEEE arithmetic as numpy's)
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-pedantic")

#: GCC flags added to :data:`CFLAGS` for an MPC's deployment build.  Nearly all of the MPC step is the
#: generated QP solve's sparse QR, whose inner loops are dot products through the sparsity pattern:
#: in IEEE order each is one chain of dependent additions, as slow as the adder's latency.
#: Reassociation (``-fassociative-math``, which needs ``-fno-signed-zeros -fno-trapping-math``) with
#: unrolling into several partial sums (``-funroll-loops -fvariable-expansion-in-unroller``) keeps the
#: adder busy, and ``-O3`` (it overrides :data:`CFLAGS`' ``-O2``) schedules those loops tighter.
#: Only the rounding of those sums changes; infinities and NaNs keep their IEEE meaning (no
#: ``-ffinite-math-only``), and the answers are held to the same tolerance as the strict build
#: (tests/test_export_loop.py).  No ``-march``: the gathered loads of the vectorized loops
#: (``-march=native`` on an AVX-512 Xeon) make the step slower than scalar code
MPC_FAST_FLAGS = ("-O3", "-funroll-loops", "-fvariable-expansion-in-unroller", "-fassociative-math",
                  "-fno-signed-zeros", "-fno-trapping-math")


def c_compiler() -> str | None:
    """``$CC``, else ``cc`` or ``gcc`` on the PATH, else None."""
    cc = os.environ.get("CC")
    if cc and shutil.which(cc):
        return cc
    return shutil.which("cc") or shutil.which("gcc")


def module_sources(files: Sequence[Path]) -> list[Path]:
    """The ``.c`` files of the controller module among ``files`` (not the replay check program)."""
    return [Path(f) for f in files if str(f).endswith(".c") and not str(f).endswith("_check.c")]


def compile_shared(sources: Sequence[Path], out: Path, extra: Sequence[str] = ()) -> Path:
    """Compile ``sources`` into the shared library ``out``; raises ``RuntimeError`` with the
    compiler's messages on failure."""
    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found ($CC, cc, gcc)")
    cmd = [cc, *CFLAGS, *extra, "-shared", "-o", str(out), *map(str, sources), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return out


class CController:
    """A compiled ``<prefix>_controller`` module: ``reset()``, ``step(y, r, tau_ff) -> (tau, flags)``.

    Parameters
    ----------
    library : path
        The shared library built by :func:`compile_shared`.
    prefix : str
        The module's symbol prefix (the design name as a C identifier).
    ny, ff_rows : int
        Measured outputs and rows of ``tau_ff`` the step reads (1 for LTI, the horizon for MPC).
    """

    def __init__(self, library: Path, prefix: str, ny: int, ff_rows: int):
        self.lib = ctypes.CDLL(str(Path(library).resolve()))
        self.prefix, self.ny, self.ff_rows = prefix, int(ny), int(ff_rows)
        size = getattr(self.lib, f"{prefix}_state_size")
        size.restype = ctypes.c_ulong
        self._state = ctypes.create_string_buffer(int(size()))
        dbl = ctypes.POINTER(ctypes.c_double)
        self._step = getattr(self.lib, f"{prefix}_step")
        self._step.argtypes = [ctypes.c_void_p, dbl, dbl, dbl, dbl]
        self._step.restype = ctypes.c_int
        getattr(self.lib, f"{prefix}_init")(self._state)
        self._reset = getattr(self.lib, f"{prefix}_reset")
        self._y = np.zeros(self.ny)
        self._r = np.zeros(self.ny)
        self._ff = np.zeros((self.ff_rows, 2))
        self._tau = np.zeros(2)
        self._ptr = [a.ctypes.data_as(dbl) for a in (self._y, self._r, self._ff, self._tau)]

    def reset(self) -> None:
        self._reset(self._state)

    def step(self, y: np.ndarray, r: np.ndarray, tau_ff: np.ndarray) -> tuple[np.ndarray, int]:
        """One sample: ``tau_ff`` has ``ff_rows`` rows (row 0 this sample); returns the applied torque
        (a copy) and the step's flags."""
        self._y[:] = y
        self._r[:] = r
        self._ff[:] = np.asarray(tau_ff, float).reshape(self.ff_rows, 2)
        flags = self._step(self._state, *self._ptr)
        return self._tau.copy(), int(flags)
