"""Structured closed-loop eigen-analysis (flexctl.verification.modes.structured_loop_eig) on small
modal loops with known answers: a zero controller leaves exactly the plant's modes (shares 1); a
rank-one feedback agrees with numpy's dense eig (eigenvalues, eigenvectors, shares) where modes are
repeated, a rigid double pole at z = 1 is not seen and a mode is not driven; its trace certificate
against the dense matrix powers; the closed-loop summary is the dense method's."""
import control
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

import flexctl.verification.modes as modes_mod
from flexctl.plant.modal import modal_state_matrices
from flexctl.synthesis.controller import Controller
from flexctl.verification import closed_loop_modes
from flexctl.verification.linear import zoh_discretize
from flexctl.verification.modes import structured_loop_eig

DT = 1e-3
#: rigid, rigid, 30 rad/s, two equal modes at 80 rad/s, 300 rad/s, one above the Nyquist frequency
OMEGA = np.array([0.0, 0.0, 30.0, 80.0, 80.0, 300.0, 5000.0])
ZETA = 0.02
RIGID_UNSEEN, EQUAL, UNDRIVEN = 1, (3, 4), 5


def _plant(outputs=1, inputs=1, seed=5):
    """The small modal plant: the second rigid mode is not measured, the 300 rad/s mode not driven."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.5, 1.5, (OMEGA.size, inputs)) * rng.choice([-1, 1], (OMEGA.size, inputs))
    Om = rng.uniform(0.5, 1.5, (outputs, OMEGA.size))
    f[UNDRIVEN] = 0.0
    Om[:, RIGID_UNSEEN] = 0.0
    A, B, C, D = modal_state_matrices(OMEGA, np.where(OMEGA > 0, ZETA, 0.0), f, Om)
    names = [f"y{i}" for i in range(outputs)]
    return control.ss(A, B, C, D, outputs=names, inputs=[f"u{i}" for i in range(inputs)])


def _controller(plant, lti):
    return Controller("lqg", DT, tuple(plant.output_labels), plant, lti=lti)


def _open_loop_poles():
    """exp(s dt) of each mode, s = -zeta w +- i w sqrt(1 - zeta^2) (rigid: 1, twice)."""
    out = []
    for w in OMEGA:
        z = ZETA if w > 0 else 0.0
        s = -z * w + 1j * w * np.sqrt(1 - z**2)
        out += [np.exp(s * DT), np.exp(np.conj(s) * DT)]
    return np.array(out)


def _matched(z_ref, z):
    """Index pairs of a one-to-one matching of two spectra and their largest relative distance."""
    d = np.abs(z_ref[:, None] - z[None, :])
    i, j = linear_sum_assignment(d)
    return i, j, float(np.max(d[i, j] / np.abs(z_ref[i])))


def _loop(plant, K):
    """Dense discrete loop matrix of the ZOH plant with the controller as run (u = K(r - y))."""
    zm = zoh_discretize(plant, DT)
    Kd = K.discrete()
    nk, m, p = Kd.nstates, Kd.noutputs, Kd.ninputs
    Ak, Bk, Ck, Dk = (np.asarray(v, float).reshape(shape) for v, shape in
                      ((Kd.A, (nk, nk)), (Kd.B, (nk, p)), (Kd.C, (m, nk)), (Kd.D, (m, p))))
    A = np.block([[zm.dense() - zm.Bd @ Dk @ zm.C, zm.Bd @ Ck], [-Bk @ zm.C, Ak]])
    return A, zm, (Ak, Bk, Ck, Dk)


def _structured(K, plant, monkeypatch):
    """closed_loop_modes(K, plant) with the dense fallback refused: the structured path certified."""
    def fail(*args):
        raise AssertionError("the structured eigen-analysis fell back to the dense one")

    with monkeypatch.context() as m:
        m.setattr(modes_mod, "_dense_loop_eig", fail)
        return closed_loop_modes(K, plant)


def test_zero_controller_leaves_exactly_the_plant_modes(monkeypatch):
    """No feedback (two inputs, three outputs, no controller state): every plant block is fixed, so
    the eigenvalues are the blocks' own (the closed form exp(s dt), rigid modes exactly 1), each
    eigenvector lies in one block (share 1), and the summary is the dense method's."""
    plant = _plant(outputs=3, inputs=2)
    K = _controller(plant, control.ss([], [], [], np.zeros((2, 3)), DT))
    cl = _structured(K, plant, monkeypatch)
    i, j, rel = _matched(_open_loop_poles(), cl.z)
    assert rel < 1e-14
    assert np.count_nonzero(cl.z == 1.0) == 4                       # both rigid modes, exactly
    np.testing.assert_allclose(cl.share, 1.0, rtol=0, atol=1e-14)
    assert sorted(cl.plant_mode.tolist()) == sorted(2 * list(range(OMEGA.size)))
    flex = (cl.plant_mode >= 2) & (cl.s.imag > 0)
    np.testing.assert_allclose(cl.damping[flex], ZETA, rtol=1e-9)
    np.testing.assert_allclose(cl.frequency_hz[flex], OMEGA[cl.plant_mode[flex]] * np.sqrt(1 - ZETA**2) / (2 * np.pi),
                               rtol=1e-9)
    dense = closed_loop_modes(K, plant, method="dense")
    assert dense.spectral_radius == cl.spectral_radius == 1.0
    np.testing.assert_allclose(dense.share, 1.0, rtol=0, atol=1e-14)
    assert dense.min_damping == pytest.approx(cl.min_damping, rel=1e-12)


def test_zero_controller_structured_eigenvectors_are_the_blocks_own():
    """The raw eigenvectors of the zero loop: each one non-zero in a single 2x2 block only."""
    plant = _plant(outputs=3, inputs=2)
    zm = zoh_discretize(plant, DT)
    out = structured_loop_eig(zm.Ad, zm.Bd, zm.C, np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((2, 0)),
                              np.zeros((2, 3)), OMEGA, DT)
    assert out is not None
    z, V = out
    energy = np.abs(V.reshape(OMEGA.size, 2, -1)) ** 2
    per_block = energy.sum(axis=1)
    assert np.all(np.sort(per_block, axis=0)[-2] == 0.0)             # one block only, exactly
    A = zm.dense()
    np.testing.assert_allclose(A @ V, V * z[None, :], rtol=0, atol=1e-15)


@pytest.mark.parametrize("dynamic", [False, True])
def test_rank_one_feedback_against_numpy_eig(dynamic, monkeypatch):
    """One input, one output: a static gain (U V^T of rank one) or a lead-lag controller.  The
    eigenvalues are numpy's dense ones to 1e-12; known answers: the rigid mode the output does not see
    stays a double pole at exactly z = 1, the undriven mode keeps its open-loop pair exactly, and of
    the two equal modes the combination the loop does not read keeps their pole.  Eigenvectors are
    numpy's directions where the eigenvalue is simple, shares the dense method's to its own error
    (eps |A| / gap), and the residual |A x - z x| is at rounding."""
    plant = _plant()
    lti = (control.ss(control.tf([4.0, 40.0], [1.0, 200.0])) if dynamic else control.ss([], [], [], [[3.0]]))
    K = _controller(plant, lti)
    A, zm, (Ak, Bk, Ck, Dk) = _loop(plant, K)
    z_ref, V_ref = np.linalg.eig(A)
    out = structured_loop_eig(zm.Ad, zm.Bd, zm.C, Ak, Bk, Ck, Dk, OMEGA, DT)
    assert out is not None
    z, V = out
    i, j, rel = _matched(z_ref, z)
    assert z.size == A.shape[0] and rel < 1e-12
    np.testing.assert_allclose(A @ V, V * z[None, :], rtol=0, atol=1e-13 * np.abs(A).max())
    poles = _open_loop_poles()
    assert np.count_nonzero(z == 1.0) == 2                           # the unseen rigid mode
    for k in (2 * UNDRIVEN, 2 * UNDRIVEN + 1, 2 * EQUAL[0], 2 * EQUAL[0] + 1):
        assert np.min(np.abs(z - poles[k])) < 1e-15
    for a in range(z.size):
        if np.sum(np.abs(z - z[a]) < 1e-8) == 1:                     # simple eigenvalue: numpy's direction
            b = int(np.argmin(np.abs(z_ref - z[a])))
            assert abs(np.vdot(V_ref[:, b], V[:, a])) == pytest.approx(1.0, abs=1e-9)
    # shares: numpy's eigenvector of a simple eigenvalue is exact to eps |A| / gap (the distance to
    # the nearest other eigenvalue; 3e-5 between the two equal modes' loop poles), the share as well
    fast, dense = _structured(K, plant, monkeypatch), closed_loop_modes(K, plant, method="dense")
    i, j, rel = _matched(dense.z, fast.z)
    gap = np.sort(np.abs(dense.z[i][:, None] - dense.z[None, :]), axis=1)[:, 1]
    simple = gap > 1e-8
    bound = 100 * np.finfo(float).eps * np.linalg.norm(A, 2) / gap[simple]
    assert np.all(np.abs(fast.share[j][simple] - dense.share[i][simple]) <= np.maximum(bound, 1e-13))
    assert np.array_equal(fast.plant_mode[j][simple], dense.plant_mode[i][simple])
    assert fast.spectral_radius == pytest.approx(dense.spectral_radius, rel=1e-12)
    # the unseen rigid mode's eigenvectors lie in its block; the undriven mode's start there
    rigid = np.flatnonzero(z == 1.0)
    np.testing.assert_allclose(np.abs(V[2 * RIGID_UNSEEN, rigid]), 1.0, rtol=1e-14)
    undriven = [int(np.argmin(np.abs(z - poles[2 * UNDRIVEN + s]))) for s in (0, 1)]
    assert np.all(fast.plant_mode[undriven] == UNDRIVEN)


def test_the_trace_certificate():
    """trace(A^k), k = 1..3, from the structure equals numpy's trace of the dense matrix power; the
    eigenvalues pass the check and a spectrum with one root found twice and another missed fails."""
    from flexctl.verification.modes import _loop_traces, _power_sums_match

    rng = np.random.default_rng(11)
    b, nc, r = 5, 3, 4
    Ps = rng.standard_normal((b, 2, 2))
    lam = rng.standard_normal(nc) + 1j * rng.standard_normal(nc)
    U = rng.standard_normal((2 * b + nc, r)) + 1j * rng.standard_normal((2 * b + nc, r))
    Vt = rng.standard_normal((r, 2 * b + nc)) + 1j * rng.standard_normal((r, 2 * b + nc))
    A0 = np.zeros((2 * b + nc, 2 * b + nc), complex)
    for k in range(b):
        A0[2 * k:2 * k + 2, 2 * k:2 * k + 2] = Ps[k]
    A0[2 * b:, 2 * b:] = np.diag(lam)
    A = A0 + U @ Vt
    traces = _loop_traces(Ps, lam, U, Vt)
    for k, t in enumerate(traces, start=1):
        ref = np.trace(np.linalg.matrix_power(A, k))
        assert abs(t - ref) <= 1e-12 * np.abs(A).sum() ** k
    z = np.linalg.eigvals(A)
    assert _power_sums_match(z, traces)
    twice = z.copy()
    twice[np.argmin(np.abs(z))] = z[np.argmax(np.abs(z))]
    assert not _power_sums_match(twice, traces)


def test_an_uncertified_result_takes_the_dense_eigen_analysis(monkeypatch):
    """A search that cannot converge (one Aberth step) is refused, and closed_loop_modes then gives
    exactly the dense method's eigen-analysis."""
    plant = _plant()
    K = _controller(plant, control.ss(control.tf([4.0, 40.0], [1.0, 200.0])))
    A, zm, (Ak, Bk, Ck, Dk) = _loop(plant, K)
    assert structured_loop_eig(zm.Ad, zm.Bd, zm.C, Ak, Bk, Ck, Dk, OMEGA, DT, max_iter=1) is None
    dense = closed_loop_modes(K, plant, method="dense")
    real = modes_mod.structured_loop_eig
    monkeypatch.setattr(modes_mod, "structured_loop_eig", lambda *a: real(*a, max_iter=1))
    fallback = closed_loop_modes(K, plant)
    for x, y in ((dense.z, fallback.z), (dense.s, fallback.s), (dense.share, fallback.share),
                 (dense.plant_mode, fallback.plant_mode)):
        assert np.array_equal(x, y)
