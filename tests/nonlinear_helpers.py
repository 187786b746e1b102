"""Shared helpers of the nonlinear-arm tests (both floating frames)."""
import numpy as np


def random_state(arm, seed=0, scale=1e-2):
    """A reproducible (q, qd, qdd) of ``arm``: elastic coordinates ~ ``scale``, frame angles (0.3, 1.4) rad."""
    rng = np.random.default_rng(seed)
    n = arm.ndof
    q = rng.normal(size=n) * scale
    q[:2] = [0.3, 1.4]
    return q, rng.normal(size=n), rng.normal(size=n) * 10


def rel(a, b):
    """Max-norm relative difference ``max|a - b| / max|b|``."""
    return np.abs(a - b).max() / np.abs(b).max()
