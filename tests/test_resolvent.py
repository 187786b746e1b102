"""flexctl.lti.resolvent: (s_k I - A)^-1 B over many frequencies, a chunk at a time."""
from __future__ import annotations

import numpy as np
import pytest

from flexctl.lti.resolvent import CHUNK_ENTRIES, resolvent_solve


def test_scalar_closed_form():
    s = np.array([1j, 2.0, -3.0 + 4j])
    X = resolvent_solve(s, np.array([[-1.0]]), np.array([[2.0, -4.0]]))
    assert X.shape == (3, 1, 2)
    np.testing.assert_allclose(X[:, 0, 0], 2.0 / (s + 1.0), rtol=1e-15)
    np.testing.assert_allclose(X[:, 0, 1], -4.0 / (s + 1.0), rtol=1e-15)


def test_chunks_give_the_one_batched_solve_bit_for_bit(monkeypatch):
    """Several chunks (n = 30: 72 frequencies each) against one solve per frequency, and the
    shifted matrices never exceed CHUNK_ENTRIES entries at once."""
    rng = np.random.default_rng(3)
    n, m = 30, 2
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    s = 1j * np.geomspace(0.1, 1e4, 1000)
    want = np.stack([np.linalg.solve(sk * np.eye(n) - A, B.astype(complex)) for sk in s])
    sizes = []
    solve = np.linalg.solve

    def recording(M, b):
        sizes.append(M.size)
        return solve(M, b)

    monkeypatch.setattr(np.linalg, "solve", recording)
    got = resolvent_solve(s, A, B)
    assert np.array_equal(got, want)
    assert len(sizes) == -(-s.size // (CHUNK_ENTRIES // n ** 2)) > 1 and max(sizes) <= CHUNK_ENTRIES


def test_residual_of_a_lightly_damped_mode():
    """A 2x2 mode at 10 Hz with damping 0.001: (s I - A) X = B to rounding at its resonance."""
    w0, z = 2 * np.pi * 10.0, 1e-3
    A = np.array([[0.0, 1.0], [-w0 ** 2, -2 * z * w0]])
    B = np.array([[0.0], [1.0]])
    s = 1j * np.array([0.5, 1.0, 2.0]) * w0
    X = resolvent_solve(s, A, B)
    res = [np.abs((sk * np.eye(2) - A) @ X[k] - B).max() for k, sk in enumerate(s)]
    assert max(res) < 1e-15 * 1e3
    assert abs(X[1, 0, 0]) == pytest.approx(1.0 / (2 * z * w0 ** 2), rel=1e-12)


def test_complex_state_matrix():
    """A complex A keeps its imaginary part: (s - a)^-1 b with a = -1 + 2j."""
    X = resolvent_solve(np.array([1j, 3.0]), np.array([[-1.0 + 2.0j]]), np.array([[1.0]]))
    np.testing.assert_allclose(X[:, 0, 0], [1.0 / (1j + 1.0 - 2.0j), 1.0 / (4.0 - 2.0j)], rtol=1e-15)


def test_no_states_and_no_frequencies():
    X = resolvent_solve(np.array([1j, 2j]), np.zeros((0, 0)), np.zeros((0, 3)))
    assert X.shape == (2, 0, 3) and X.dtype == complex
    assert resolvent_solve(np.zeros(0), np.eye(2), np.ones((2, 1))).shape == (0, 2, 1)
