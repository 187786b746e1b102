"""The one JSON cleaner (:mod:`flexctl._json`): every complex number is written as
``[real, imag]``, wherever it sits in the tree, and reads back to the same value."""
from __future__ import annotations

import json

import numpy as np

from flexctl._json import dump_json, to_jsonable


def test_complex_numbers_are_real_imag_pairs():
    z = np.array([-0.5 + 2.0j, 0.25 - 1e-3j, 1.0])
    tree = {"poles": z, "one": np.complex128(3 - 4j), "python": 1j, "bad": complex(float("nan"), 1.0)}
    out = to_jsonable(tree)
    assert out == {"poles": [[-0.5, 2.0], [0.25, -1e-3], [1.0, 0.0]], "one": [3.0, -4.0], "python": [0.0, 1.0],
                   "bad": [None, 1.0]}
    back = np.asarray(json.loads(dump_json(tree))["poles"], float)
    np.testing.assert_array_equal(back[:, 0] + 1j * back[:, 1], z)          # exact round trip


def test_real_values_are_unchanged():
    assert to_jsonable({"a": np.float64(0.1), "b": np.arange(3), "c": [np.int64(2), (1.5,)]}) == \
        {"a": 0.1, "b": [0, 1, 2], "c": [2, [1.5]]}


def _types(tree):
    return [_types(v) for v in tree] if isinstance(tree, list) else type(tree)


def test_arrays_convert_as_their_elements_do():
    """The whole-array conversion of numeric arrays gives exactly the element-by-element one of
    their ``tolist()``: the same values and Python types, non-finite values as None (real and
    imaginary parts alike)."""
    rng = np.random.default_rng(3)
    arrays = [rng.normal(size=(3, 4)), np.array([1.0, np.nan, np.inf, -np.inf]), np.float32([1.5, np.nan]),
              rng.normal(size=5) + 1j * rng.normal(size=5), np.array([[1 + 1j * np.nan], [np.inf + 0j]]),
              np.arange(4, dtype=np.int32), np.array([True, False]), np.zeros((0, 3)), np.array(np.nan),
              np.array(2.5)]
    for a in arrays:
        got, one_by_one = to_jsonable(a), to_jsonable(a.tolist())
        assert json.dumps(got) == json.dumps(one_by_one) and _types(got) == _types(one_by_one), a
