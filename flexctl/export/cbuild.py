"""Build a generated controller with the system C compiler and run it through ``ctypes``.

Used by the proof-in-the-loop tests and the benchmark; the generated module itself needs
nothing of this (any C99 compiler builds it; an MPC's also needs the daqp library, here the one the
casadi wheel ships, linked statically).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["c_compiler", "compile_shared", "module_sources", "build_args", "daqp_library", "CController",
           "CFLAGS"]

#: flags of the shared library: strict C99, optimized, no fast-math (IEEE arithmetic as numpy's)
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-pedantic")


def c_compiler() -> str | None:
    """``$CC``, else ``cc`` or ``gcc`` on the PATH, else None."""
    cc = os.environ.get("CC")
    if cc and shutil.which(cc):
        return cc
    return shutil.which("cc") or shutil.which("gcc")


def module_sources(files: Sequence[Path]) -> list[Path]:
    """The ``.c`` files of the controller module among ``files`` (not the replay check program)."""
    return [Path(f) for f in files if str(f).endswith(".c") and not str(f).endswith("_check.c")]


def daqp_library() -> tuple[Path, Path]:
    """``(include directory, static library)`` of the daqp the casadi wheel ships: the directory holding
    ``daqp/api.h`` (what a generated MPC's ``<p>_qp.c`` includes) and ``libdaqpstat.a``; raises
    ``RuntimeError`` naming what is missing."""
    import casadi

    root = Path(casadi.__file__).resolve().parent
    inc, lib = root / "include", root / "libdaqpstat.a"
    for need in (inc / "daqp" / "api.h", lib):
        if not need.is_file():
            raise RuntimeError(f"{need} not found: the casadi wheel ships daqp's headers and static library")
    return inc, lib


def build_args(sources: Sequence[Path]) -> list[str]:
    """The compiler arguments after the flags for a generated module's ``sources``: the sources, and for
    an MPC (a CasADi-generated ``<p>_qp.c`` among them) daqp's headers before and its static library
    after them, then ``-lm``."""
    srcs = [str(f) for f in sources]
    if not any(f.endswith("_qp.c") for f in srcs):
        return [*srcs, "-lm"]
    inc, lib = daqp_library()
    return [f"-I{inc}", *srcs, str(lib), "-lm"]


def compile_shared(sources: Sequence[Path], out: Path, extra: Sequence[str] = ()) -> Path:
    """Compile ``sources`` into the shared library ``out`` (:func:`build_args`: an MPC's with daqp linked
    in); raises ``RuntimeError`` with the compiler's messages on failure."""
    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found ($CC, cc, gcc)")
    cmd = [cc, *CFLAGS, *extra, "-shared", "-o", str(out), *build_args(sources)]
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
