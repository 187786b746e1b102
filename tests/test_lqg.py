"""LQG building blocks against known answers, and the separation principle."""
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.synthesis.lqg import (care_residual, dare_residual, dkalman, dlqr, flexible_input, kalman, lqr,
                                   rigid_projector, rolloff_filter)

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def lqg_spec():
    from flexctl.design import load_design

    return load_design(ROOT / "designs" / "lqg.toml")


@pytest.fixture(scope="module")
def lqg_reduced(lqg_spec):
    from flexctl.pipeline import reduce_for

    return reduce_for(lqg_spec, CACHE)


def test_first_order_lqr_known_answer():
    # harold's case: 1/(s+1), Q = 3, R = 1 -> K = 1, closed-loop pole at -2
    K, P, poles = lqr([[-1.0]], [[1.0]], [[3.0]], [[1.0]])
    assert K[0, 0] == pytest.approx(1.0, rel=1e-12)
    assert P[0, 0] == pytest.approx(1.0, rel=1e-12)
    assert poles[0].real == pytest.approx(-2.0, rel=1e-12)


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (100.0, 0.5), (3e4, 7.0)])
def test_double_integrator_lqr_closed_form(q, r):
    # x'' = u, cost q x^2 + r u^2: K = [sqrt(q/r), sqrt(2 sqrt(q/r))],
    # P = [[sqrt(2) q^(3/4) r^(1/4), sqrt(q r)], [sqrt(q r), sqrt(2) q^(1/4) r^(3/4)]]
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    K, P, poles = lqr(A, B, np.diag([q, 0.0]), np.array([[r]]))
    k1 = np.sqrt(q / r)
    np.testing.assert_allclose(K, [[k1, np.sqrt(2 * k1)]], rtol=1e-10)
    P_exact = np.array([[np.sqrt(2) * q**0.75 * r**0.25, np.sqrt(q * r)],
                        [np.sqrt(q * r), np.sqrt(2) * q**0.25 * r**0.75]])
    np.testing.assert_allclose(P, P_exact, rtol=1e-10)
    # Butterworth poles: w = (q/r)^(1/4), damping 1/sqrt(2)
    w = (q / r) ** 0.25
    np.testing.assert_allclose(np.abs(poles), w, rtol=1e-10)
    np.testing.assert_allclose(-poles.real / np.abs(poles), 1 / np.sqrt(2), rtol=1e-10)


def test_scalar_random_walk_kalman_closed_form():
    # x+ = x + w (W), y = x + v (V): prior P = (W + sqrt(W^2 + 4 W V)) / 2, gain M = P / (P + V)
    W, V = 0.3, 2.0
    M, P, poles = dkalman(np.array([[1.0]]), np.array([[1.0]]), np.array([[W]]), np.array([[V]]))
    P_exact = (W + np.sqrt(W * W + 4 * W * V)) / 2
    assert P[0, 0] == pytest.approx(P_exact, rel=1e-12)
    assert M[0, 0] == pytest.approx(P_exact / (P_exact + V), rel=1e-12)
    assert poles[0].real == pytest.approx(1 - P_exact / (P_exact + V), rel=1e-12)


def _random_system(seed, n=6, m=2, p=3):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 0.5 * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    return A, B, C


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_riccati_residuals_and_python_control(seed):
    A, B, C = _random_system(seed)
    Q = C.T @ C + 1e-3 * np.eye(6)
    R = np.diag([0.5, 2.0])
    K, P, _ = lqr(A, B, Q, R)
    assert care_residual(A, B, Q, R, P) < 1e-10
    Kc, _, _ = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(K, Kc, rtol=1e-8, atol=1e-10)
    Ad = la_expm(A * 0.05)
    Bd = B * 0.05
    Kd, Pd, _ = dlqr(Ad, Bd, Q, R)
    assert dare_residual(Ad, Bd, Q, R, Pd) < 1e-10
    Kdc, _, _ = control.dlqr(Ad, Bd, Q, R)
    np.testing.assert_allclose(Kd, Kdc, rtol=1e-8, atol=1e-10)
    # Kalman-Bucy filter is the dual LQR: A'S + SA - SC'V^-1CS + W = 0
    W, Vn = B @ B.T + 1e-3 * np.eye(6), np.diag([1.0, 0.5, 2.0])
    L, S, est = kalman(A, C, W, Vn)
    res = A @ S + S @ A.T - S @ C.T @ np.linalg.solve(Vn, C @ S) + W
    assert np.linalg.norm(res) < 1e-10 * np.linalg.norm(W)
    assert np.all(est.real < 0)


def la_expm(M):
    import scipy.linalg as la

    return la.expm(M)


def test_rigid_flexible_split_of_the_design_model(lqg_spec, lqg_reduced):
    G = lqg_reduced.system
    A, B = np.asarray(G.A), np.asarray(G.B)
    P = rigid_projector(A)
    np.testing.assert_allclose(P @ P, P, atol=1e-12)          # a projector
    np.testing.assert_allclose(A @ P, P @ A, atol=1e-10)      # onto an invariant subspace
    Bf = flexible_input(A, B)
    # modal model: rigid states are the first 4 (z0, dz0, z1, dz1); flexible input leaves them
    np.testing.assert_allclose(Bf[:4], 0.0, atol=1e-12)
    np.testing.assert_allclose(Bf[4:], B[4:], rtol=1e-12)


def test_rolloff_filter_is_butterworth():
    A, B, C = rolloff_filter(2, 10.0)
    F = control.ss(A, B, C, 0)
    w = 2 * np.pi * 10.0
    H = F(1j * w)
    np.testing.assert_allclose(np.abs(np.diag(H)), 1 / np.sqrt(2), rtol=1e-12)    # -3 dB at the corner
    np.testing.assert_allclose(np.abs(H[0, 1]), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.abs(np.diag(F(0j))), 1.0, rtol=1e-12)


def _variant(spec, **changes):
    return replace(spec, controller_settings=spec.controller_settings.replace(**changes))


@pytest.mark.parametrize("changes", [
    {"variant": "continuous"},
    {"variant": "discrete", "estimator": "current"},
    {"variant": "discrete", "estimator": "predictor"},
    {"variant": "discrete", "integral": True, "q_integral": [10.0]},
    {"variant": "continuous", "integral": True, "q_integral": [10.0], "rolloff_hz": 0.0},
    {"variant": "discrete", "feedforward_disturbance": 0.0, "rolloff_hz": 0.0},
])
def test_separation_principle_on_the_design_model(lqg_spec, lqg_reduced, changes):
    """Closed-loop poles (controller + design model) = regulator poles + estimator poles."""
    from flexctl.pipeline import synthesize

    c = synthesize(_variant(lqg_spec, **changes), lqg_reduced, CACHE)
    cl = np.sort_complex(np.asarray(c.info["closed_loop_poles"]))
    sep = np.sort_complex(np.concatenate([c.info["regulator_poles"], c.info["estimator_poles"]]))
    assert cl.shape == sep.shape
    # match each pole to its nearest partner (sorting alone is fragile for close pairs)
    dist = np.abs(cl[:, None] - sep[None, :])
    scale = np.maximum(np.abs(sep), 1.0)
    assert np.max(np.min(dist / scale[None, :], axis=1)) < 1e-6
    assert np.max(np.min(dist / scale[None, :], axis=0)) < 1e-6
    assert c.info["riccati_residual"] < 1e-8
    assert c.order == c.lti.nstates


def test_integral_action_removes_steady_joint_error(lqg_spec, lqg_reduced):
    """With integral action a constant torque disturbance leaves no steady rigid joint error."""
    from flexctl.pipeline import synthesize

    G = lqg_reduced.system
    labels = list(G.output_labels)

    def dc_gain(integral: bool) -> np.ndarray:
        spec = _variant(lqg_spec, variant="continuous", integral=integral, q_integral=[10.0], rolloff_hz=0.0)
        c = synthesize(spec, lqg_reduced, CACHE)
        Gm = G[[labels.index(o) for o in c.measurements], :]
        loop = control.feedback(Gm, c.lti, sign=-1)      # u = K(-y) + d
        idx = [c.measurements.index(o) for o in ("theta1", "alpha") if o in c.measurements]
        return np.asarray(loop.dcgain())[idx]

    with_int, without = dc_gain(True), dc_gain(False)
    assert np.max(np.abs(without)) > 1e-3                # a real steady error without integrators
    assert np.max(np.abs(with_int)) < 1e-6 * np.max(np.abs(without))


def test_bad_weights_are_design_errors(lqg_spec, lqg_reduced):
    from flexctl.exceptions import DesignError
    from flexctl.pipeline import synthesize

    with pytest.raises(DesignError, match="lqg.q_joint"):
        synthesize(_variant(lqg_spec, q_joint=(1.0, 2.0, 3.0)), lqg_reduced, CACHE)
    with pytest.raises(DesignError, match="lqg.integral"):
        spec = replace(lqg_spec, measurements=replace(lqg_spec.measurements, outputs=("tip_deflection",),
                                                      noise_std=(1e-5,)))
        synthesize(_variant(spec, integral=True), lqg_reduced, CACHE)


def test_modal_weight_is_the_energy_of_each_vibration_mode(lqg_spec, lqg_reduced):
    """q_modal alone (every other weight 0): Q = q_p diag(omega_p^2, 1) on each vibration mode's
    (z_p, z_p') of the modal design model, 0 on the rigid modes, with omega_p from the arm's modal
    analysis; one value per vibration mode weighs each mode by its own; a design model in other
    coordinates (a rotation of the same model) or a wrong count is a DesignError."""
    from flexctl.pipeline import modal_for
    from flexctl.exceptions import DesignError
    from flexctl.synthesis.lqg import lqg_weights

    G = lqg_reduced.system
    meas = tuple(lqg_spec.measurements.outputs)
    zero = {k: (0.0,) * len(v) if isinstance(v, tuple) else 0.0 for k, v in lqg_spec.controller_settings.items()
            if k.startswith("q_")}
    kept = list(lqg_reduced.kept_modes)
    om = modal_for(lqg_spec.arm, CACHE).omega[kept]
    nflex = int(np.sum(om > 0))
    q = np.arange(1.0, nflex + 1.0)
    s = {**lqg_spec.controller_settings, **zero, "q_modal": tuple(q)}
    Q = lqg_weights(G, meas, s).Q
    expect = np.zeros(G.nstates)
    expect[0::2][om > 0] = q * om[om > 0] ** 2
    expect[1::2][om > 0] = q
    assert np.allclose(Q, np.diag(expect), rtol=1e-12, atol=0)
    T = np.linalg.qr(np.random.default_rng(1).standard_normal((G.nstates,) * 2))[0]
    Gb = control.ss(T @ np.asarray(G.A) @ T.T, T @ np.asarray(G.B), np.asarray(G.C) @ T.T, G.D,
                    outputs=list(G.output_labels), inputs=list(G.input_labels))
    with pytest.raises(DesignError, match="lqg.q_modal"):
        lqg_weights(Gb, meas, s)
    with pytest.raises(DesignError, match="lqg.q_modal"):
        lqg_weights(G, meas, {**s, "q_modal": (1.0, 2.0)} if nflex != 2 else {**s, "q_modal": (1.0, 2.0, 3.0)})
