"""Objects made JSON-ready: the one conversion every JSON file flexctl writes goes through.

Kept free of heavy imports at module level (the command line imports it for ``--help``).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["to_jsonable", "json_default", "dump_json"]


def to_jsonable(obj: Any) -> Any:
    """A copy of ``obj`` in plain JSON types.

    Mappings become dicts with string keys, lists, tuples and arrays become lists (recursively),
    numpy scalars become Python numbers and booleans, a complex number becomes the pair
    ``[real, imag]`` (so a complex array becomes a list of pairs), non-finite floats become
    ``None`` and paths their text; anything else is returned as it is.

    Parameters
    ----------
    obj : object
        A tree of mappings, sequences, arrays and scalars.

    Returns
    -------
    object
        The converted tree.

    Examples
    --------
    >>> import numpy as np
    >>> to_jsonable({"a": np.arange(2), "b": float("nan"), 3: np.bool_(True)})
    {'a': [0, 1], 'b': None, '3': True}
    >>> to_jsonable(np.array([0.5 + 2j, 1.0]))
    [[0.5, 2.0], [1.0, 0.0]]
    """
    import numpy as np

    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _array_jsonable(obj, np)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _array_jsonable(a: Any, np: Any) -> Any:
    """:func:`to_jsonable` of an array: whole-array conversions for the numeric kinds (what a
    controller's matrices are), the element-wise conversion for anything else."""
    kind = a.dtype.kind
    if kind in "biu":
        return a.tolist()
    if kind == "c":
        return _array_jsonable(np.stack([a.real, a.imag], axis=-1), np)
    if kind == "f" and a.dtype.itemsize <= 8:
        finite = np.isfinite(a)
        if finite.all():
            return a.tolist()
        out = a.astype(object)
        out[~finite] = None
        return out.tolist()
    return to_jsonable(a.tolist())


def json_default(obj: Any) -> Any:
    """``default`` hook of :func:`json.dumps` for what :func:`to_jsonable` leaves: an object by its text."""
    return str(obj)


def dump_json(obj: Any) -> str:
    """Indented JSON text of :func:`to_jsonable` of ``obj`` (what the commands print and write)."""
    import json

    return json.dumps(to_jsonable(obj), indent=2, sort_keys=False)
