"""Exact ZOH of modal systems (flexctl.lti.zoh) against the matrix exponential of the augmented
matrix (scipy.linalg.expm, scipy.signal.cont2discrete), one block class at a time."""
import control
import numpy as np
import pytest
import scipy.linalg as la
from scipy.signal import cont2discrete

from flexctl.lti.modal import block_coefficients, closed_form_blocks, diagonal_blocks, modal_coefficients
from flexctl.lti.zoh import block_zoh, zoh_discretize
from flexctl.synthesis.hinf import _shift_rigid

DT = 1e-3


def _mode(w, zeta):
    return np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])


def _expm_zoh(A, B, dt):
    n, m = B.shape
    E = la.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return E[:n, :n], E[:n, n:]


def _close(a, b, tol=1e-13):
    np.testing.assert_allclose(a, b, rtol=tol, atol=tol * np.abs(b).max())


B1 = np.array([[0.0, 0.0], [0.7, -1.3]])          # two inputs acting on z' only

CASES = {                                          # A, expected class
    "underdamped": (_mode(2 * np.pi * 30, 0.01), "underdamped"),
    "rigid": (np.array([[0.0, 1.0], [0.0, 0.0]]), "rigid"),
    "overdamped zeta=2": (_mode(2 * np.pi * 5, 2.0), "other"),
    "critically damped zeta=1": (_mode(2 * np.pi * 5, 1.0), "other"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_one_block_matches_expm_of_the_augmented_matrix(name):
    A, kind = CASES[name]
    Phi, Gam, cls = block_zoh(A[None], B1[None], DT)
    assert (bool(cls.rigid[0]), bool(cls.underdamped[0])) == (kind == "rigid", kind == "underdamped")
    Ad, Bd = _expm_zoh(A, B1, DT)
    _close(Phi[0], Ad)
    _close(Gam[0], Bd)
    Ad2, Bd2, *_ = cont2discrete((A, B1, np.eye(2), np.zeros((2, 2))), DT, method="zoh")
    _close(Phi[0], Ad2)
    _close(Gam[0], Bd2)


def test_closed_forms_are_exact_values():
    # rigid: [[1, h], [0, 1]], (h^2/2, h) B ; underdamped free decay: e^{-sigma h} (cos, sin/wd)
    h, w, zeta = 0.25, 3.0, 0.1
    Phi, Gam, _ = block_zoh(np.stack([CASES["rigid"][0], _mode(w, zeta)]), np.stack([B1, B1]), h)
    np.testing.assert_array_equal(Phi[0], [[1.0, h], [0.0, 1.0]])
    np.testing.assert_allclose(Gam[0], np.outer([h * h / 2, h], B1[1]), rtol=1e-15)
    s, wd = zeta * w, w * np.sqrt(1 - zeta**2)
    np.testing.assert_allclose(Phi[1, 0], np.exp(-s * h) * np.array([np.cos(wd * h) + s / wd * np.sin(wd * h),
                                                                      np.sin(wd * h) / wd]), rtol=1e-14)


def test_wide_range_of_modes_against_expm():
    w = np.array([0.0, 3.0, 51.6, 2e3, 1.1e5])
    z = np.array([0.0, 0.002, 0.3, 0.002, 0.9])
    A = np.stack([_mode(wi, zi) for wi, zi in zip(w, z)])
    Phi, Gam, cls = block_zoh(A, np.repeat(B1[None], len(w), axis=0), DT)
    assert cls.rigid.tolist() == [True, False, False, False, False]
    assert cls.underdamped.tolist() == [False, True, True, True, True]
    for i in range(len(w)):
        Ad, Bd = _expm_zoh(A[i], B1, DT)
        np.testing.assert_allclose(Phi[i], Ad, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(Gam[i], Bd, rtol=1e-9, atol=1e-18)


def _mixed_modal():
    """Every block class, and blocks outside standard form: input on z, a diagonal block."""
    blocks = [CASES[k][0] for k in CASES] + [_mode(40.0, 0.05), np.array([[-2.0, 0.0], [0.0, -7.0]])]
    k = len(blocks)
    A = np.zeros((2 * k, 2 * k))
    for i, b in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = b
    B = np.zeros((2 * k, 2))
    B[1::2] = np.random.default_rng(4).normal(size=(k, 2))
    B[8] = [0.4, 0.0]                              # block 4: input on z -> not closed form
    B[10] = [1.0, 2.0]
    return A, B


def test_modal_system_blockwise_matches_dense_expm():
    A, B = _mixed_modal()
    C = np.random.default_rng(5).normal(size=(3, A.shape[0]))
    z = zoh_discretize(control.ss(A, B, C, 0), DT)
    assert z.blocks and z.Ad.shape == (6, 2, 2)
    assert z.classes.rigid.tolist() == [False, True, False, False, False, False]
    assert z.classes.underdamped.tolist() == [True, False, False, False, False, False]
    Ad, Bd = _expm_zoh(A, B, DT)
    _close(z.dense(), Ad)
    _close(z.Bd, Bd)


def test_non_modal_system_takes_one_dense_expm():
    A, B = _mixed_modal()
    T = np.random.default_rng(6).normal(size=A.shape) + 3 * np.eye(A.shape[0])
    An, Bn = np.linalg.solve(T, A @ T), np.linalg.solve(T, B)
    z = zoh_discretize(control.ss(An, Bn, np.eye(A.shape[0]), 0), DT)
    assert not z.blocks and z.classes is None
    Ad, Bd = _expm_zoh(An, Bn, DT)
    _close(z.Ad, Ad)
    _close(z.Bd, Bd)
    Ad2, Bd2, *_ = cont2discrete((An, Bn, np.eye(A.shape[0]), np.zeros((A.shape[0], 2))), DT, method="zoh")
    _close(z.Ad, Ad2)
    _close(z.Bd, Bd2)


def test_block_classes_and_modal_coefficients():
    A, B = _mixed_modal()
    w2, c, std = block_coefficients(diagonal_blocks(A))
    assert std.tolist() == [True, True, True, True, True, False]
    np.testing.assert_array_equal(w2[:5], -A[2 * np.arange(5) + 1, 2 * np.arange(5)])
    assert modal_coefficients(A) is None            # the last block is not [[0, 1], [., .]]
    w2m, cm = modal_coefficients(A[:10, :10])
    np.testing.assert_array_equal(w2m, w2[:5])
    np.testing.assert_array_equal(cm, c[:5])
    cls = closed_form_blocks(diagonal_blocks(A), B.reshape(6, 2, 2))
    np.testing.assert_allclose(cls.omega[[0, 2]], [2 * np.pi * 30, 2 * np.pi * 5], rtol=1e-15)
    np.testing.assert_allclose(cls.sigma[[0, 2]], [0.01 * 2 * np.pi * 30, 2.0 * 2 * np.pi * 5], rtol=1e-15)


def test_shift_rigid_moves_exactly_the_rigid_blocks():
    A, _ = _mixed_modal()
    S = _shift_rigid(A, 0.5)
    np.testing.assert_array_equal(S[2:4, 2:4], [[0.0, 1.0], [-0.25, -1.0]])   # double pole at -0.5
    S[2:4, 2:4] = A[2:4, 2:4]
    np.testing.assert_array_equal(S, A)


@pytest.mark.parametrize("module", ["flexctl.lti.modal", "flexctl.lti.zoh"])
def test_docstring_examples_run(module):
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(module))
    assert res.failed == 0 and res.attempted > 0
