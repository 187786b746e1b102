"""On-disk cache of expensive intermediate results, keyed by a hash of their inputs.

The key of an entry is the SHA-256 of (stage name, a canonical text of the inputs,
a fingerprint of the flexctl source code).  Any change of a parameter, of a setting
or of any flexctl module gives a new key, so a stale result is never returned.
Entries are pickles written atomically (temporary file + ``os.replace``); an entry
that cannot be read is recomputed.  Results that cannot be pickled are simply not
cached.
"""
from __future__ import annotations

import copyreg
import dataclasses
import hashlib
import io
import os
import pickle
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np

__all__ = ["Cache", "canonical", "input_hash", "source_fingerprint", "DEFAULT_CACHE_DIR"]

DEFAULT_CACHE_DIR = Path(".flexctl-cache")

T = TypeVar("T")


def _rebuild_statespace(A, B, C, D, dt, inputs, outputs, states, name):
    import control

    return control.ss(A, B, C, D, dt, inputs=inputs, outputs=outputs, states=states, name=name)


def _reduce_statespace(sys: Any) -> tuple:
    # python-control's StateSpace holds local lambdas (not picklable): store its matrices and names
    return (_rebuild_statespace, (sys.A, sys.B, sys.C, sys.D, sys.dt, list(sys.input_labels),
                                  list(sys.output_labels), list(sys.state_labels), sys.name))


def _dumps(value: Any) -> bytes:
    """Pickle ``value``; python-control StateSpace objects by their matrices, dt and signal names
    (a private dispatch table: pickling elsewhere in the process is unchanged)."""
    import control

    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
    p.dispatch_table = copyreg.dispatch_table.copy()
    p.dispatch_table[control.StateSpace] = _reduce_statespace
    p.dump(value)
    return buf.getvalue()


def canonical(obj: Any) -> str:
    """A canonical, exact text of ``obj`` for hashing.

    Dataclasses (their compared fields, by name), mappings (sorted keys), sequences, sets,
    numpy arrays (dtype, shape and bytes digest), floats by ``repr`` (exact); any other
    object by its type and ``repr``.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        parts = [f"{f.name}={canonical(getattr(obj, f.name))}" for f in dataclasses.fields(obj) if f.compare]
        return f"{type(obj).__name__}({','.join(parts)})"
    if isinstance(obj, dict):
        return "{" + ",".join(f"{canonical(k)}:{canonical(obj[k])}" for k in sorted(obj, key=str)) + "}"
    if isinstance(obj, (list, tuple)):
        return "[" + ",".join(canonical(v) for v in obj) + "]"
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return f"ndarray({a.dtype.str},{a.shape},{hashlib.sha256(a.tobytes()).hexdigest()})"
    if isinstance(obj, (bool, np.bool_)):
        return "true" if obj else "false"
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))
    if isinstance(obj, (int, np.integer)):
        return str(int(obj))
    if obj is None or isinstance(obj, str):
        return repr(obj)
    if isinstance(obj, Path):
        return repr(str(obj))
    if isinstance(obj, (set, frozenset)):
        return "{" + ",".join(sorted(canonical(v) for v in obj)) + "}"
    # anything else by type and repr: an object whose repr holds its address never hits the
    # cache (a miss, never a wrong hit)
    return f"{type(obj).__module__}.{type(obj).__qualname__}:{obj!r}"


#: Parts of flexctl that cannot change a computed result (writing, command line, sweeps);
#: left out of the fingerprint, except the report's adapter that computes the plant checks.
_NOT_COMPUTATION = ("report/", "cli/", "sweep/")
_COMPUTATION_IN_REPORT = ("report/plant_checks.py", "report/cache.py")


@lru_cache(maxsize=32)
def source_fingerprint(deps: tuple[str, ...] | None = None) -> str:
    """SHA-256 over the computational ``.py`` files of flexctl (path and bytes).

    ``deps=None``: every module that computes a result (plant, reduction, synthesis,
    verification, dynamics, ...); the report writer, the command line and the sweeps
    are left out, so that editing a figure does not invalidate a cached convergence
    study.  ``deps``: only the files whose path (relative to the package) starts with
    one of these prefixes, e.g. ``("plant/", "params.py")`` for a stage that uses no more.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel.startswith(_NOT_COMPUTATION) and rel not in _COMPUTATION_IN_REPORT:
            continue
        if deps is not None and not rel.startswith(deps):
            continue
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


#: flexctl source each cached stage depends on (path prefixes); a stage not listed depends on all of it.
_BASE = ("__init__.py", "params.py", "_validate.py", "exceptions.py", "plant/", "report/cache.py")
_REDUCTION = _BASE + ("reduction/", "lti/", "design.py")
STAGE_SOURCES: dict[str, tuple[str, ...]] = {
    "plant": _BASE + ("report/plant_checks.py",),
    "convergence": _BASE,
    "reduction": _REDUCTION,
    "reduction-curves": _REDUCTION,
    "reduction-fallback": _BASE + ("design.py",),
    "synthesis": _REDUCTION + ("synthesis/",),
    "robustness": _REDUCTION + ("synthesis/", "verification/"),
}


def input_hash(stage: str, inputs: Any) -> str:
    """The cache key (hex SHA-256) of ``stage`` run on ``inputs`` with the current source of the
    modules it depends on (:data:`STAGE_SOURCES`; every computational module otherwise)."""
    text = f"{stage}\n{canonical(inputs)}\n{source_fingerprint(STAGE_SOURCES.get(stage))}"
    return hashlib.sha256(text.encode()).hexdigest()


class Cache:
    """A folder of cached stage results.

    Parameters
    ----------
    root : path
        Cache folder (created on first write).
    enabled : bool
        False: :meth:`get_or_compute` always computes and never writes (``--no-cache``).
    """

    def __init__(self, root: str | Path = DEFAULT_CACHE_DIR, enabled: bool = True):
        self.root = Path(root)
        self.enabled = bool(enabled)
        self.hits: list[str] = []
        self.misses: list[str] = []

    def path(self, stage: str, key: str) -> Path:
        return self.root / stage / f"{key}.pkl"

    def load(self, stage: str, key: str) -> tuple[bool, Any]:
        """``(True, value)`` when a readable entry exists, else ``(False, None)``."""
        if not self.enabled:
            return False, None
        p = self.path(stage, key)
        try:
            with p.open("rb") as fh:
                return True, pickle.load(fh)
        except FileNotFoundError:
            return False, None
        except Exception:       # truncated or incompatible entry: recompute
            return False, None

    def store(self, stage: str, key: str, value: Any) -> bool:
        """Write an entry atomically; False when the value cannot be pickled."""
        if not self.enabled:
            return False
        try:
            data = _dumps(value)
        except Exception:
            return False
        p = self.path(stage, key)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return True

    def get_or_compute(self, stage: str, inputs: Any, compute: Callable[[], T]) -> tuple[T, bool]:
        """The cached result of ``stage`` on ``inputs``, or ``compute()`` stored.

        Returns
        -------
        (value, hit) : tuple
            ``hit`` is True when the value came from disk.
        """
        key = input_hash(stage, inputs)
        hit, value = self.load(stage, key)
        if hit:
            self.hits.append(stage)
            return value, True
        value = compute()
        self.store(stage, key, value)
        self.misses.append(stage)
        return value, False
