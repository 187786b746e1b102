"""The lifted closed loop (flexctl.verification.lifted) against the sample-by-sample recursion:
block powers and Toeplitz matrices with known answers, a synthetic loop against an explicit
recursion and python-control, and the shipped designs (plain, saturating, diverging) against
``run_loop(method="stepwise")``."""
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.design import load_design
from flexctl.spec import design_outputs
from flexctl.pipeline import modal_for, reduce_for, synthesize
from flexctl.plant import full_plant
from flexctl.synthesis.controller import Controller, LTIRuntime
from flexctl.synthesis.hinf import HinfFactory, quasi_static_compliance
from flexctl.verification import build_reference
from flexctl.verification.lifted import _powers, _toeplitz, lift_loop, run_lifted
from flexctl.verification.linear import LinearPlant
from flexctl.verification.loop import LOOP_METHODS, lifted_form, measurement_noise, run_loop
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3


def test_block_powers_are_matrix_powers():
    rng = np.random.default_rng(0)
    for b, s in ((7, 2), (1, 5)):
        Phi = rng.standard_normal((b, s, s)) * 0.6
        W = _powers(Phi, 17)
        assert W.shape == (18, b, s, s)
        for j in (0, 1, 2, 5, 16, 17):
            ref = np.stack([np.linalg.matrix_power(P, j) for P in Phi])
            np.testing.assert_allclose(W[j], ref, rtol=1e-12, atol=1e-14)


def test_block_toeplitz_known_layout():
    h = np.arange(1.0, 4.0).reshape(3, 1, 1)          # h0, h1, h2 = 1, 2, 3
    np.testing.assert_array_equal(_toeplitz(h, 0), [[1, 0, 0], [2, 1, 0], [3, 2, 1]])
    np.testing.assert_array_equal(_toeplitz(h, 1), [[0, 0, 0], [1, 0, 0], [2, 1, 0]])
    T = _toeplitz(np.arange(12.0).reshape(3, 2, 2), 0)
    assert T.shape == (6, 6)
    np.testing.assert_array_equal(T[2:4, 0:2], [[4, 5], [6, 7]])   # block (1, 0) = h1
    np.testing.assert_array_equal(T[0:2, 2:4], 0)


def _modal_system(D_scale=0.0):
    """Rigid, under-damped and over-damped 2x2 blocks; 3 outputs (positions, a rate, feedthrough)."""
    blocks = [np.array([[0.0, 1.0], [0.0, 0.0]]),
              np.array([[0.0, 1.0], [-(2 * np.pi * 30) ** 2, -2 * 0.01 * 2 * np.pi * 30]]),
              np.array([[0.0, 1.0], [-(2 * np.pi * 5) ** 2, -2 * 2.0 * 2 * np.pi * 5]])]
    A = np.zeros((6, 6))
    for i, blk in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = blk
    B = np.zeros((6, 2))
    B[1::2] = [[1.0, 0.2], [0.5, -1.0], [-0.3, 0.8]]
    C = np.array([[1.0, 0, 0.5, 0, 1.0, 0], [0, 0, 1.0, 0.02, 0, 0], [0.3, 0, -1.0, 0, 0.2, 0.01]])
    D = D_scale * np.array([[0.0, 0.0], [0.1, 0.0], [0.0, -0.2]])
    return control.ss(A, B, C, D, outputs=["a", "b", "c"], inputs=["tau1", "tau2"])


def _controller(seed=1):
    """A stable discrete controller from 2 measurements to 2 torques (4 states)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((4, 4))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    return control.ss(A, rng.standard_normal((4, 2)), rng.standard_normal((2, 4)),
                      rng.standard_normal((2, 2)), DT)


def _reference_loop(plant, Kd, mi, ff, rv, lim):
    """The loop written out sample by sample on the dense ZOH model (the definition)."""
    Ad, Bd, C, D = plant.model.dense(), plant.model.Bd, plant.C, plant.D
    Ac, Bc, Cc, Dc = (np.asarray(v, float) for v in (Kd.A, Kd.B, Kd.C, Kd.D))
    x, xc, tp = np.zeros(Ad.shape[0]), np.zeros(Ac.shape[0]), np.zeros(2)
    Y, U = [], []
    for k in range(ff.shape[0]):
        y = C @ x + D @ tp
        e = rv[k] - y[list(mi)]
        u = Cc @ xc + Dc @ e
        tau = np.clip(ff[k] + u, -lim, lim)
        xc, x, tp = Ac @ xc + Bc @ e, Ad @ x + Bd @ tau, tau
        Y.append(y)
        U.append(u)
    return np.array(Y), np.array(U)


def _signals(n, seed=2):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    ff = np.column_stack([np.sin(2 * np.pi * 3 * t), 0.5 * np.cos(2 * np.pi * 7 * t)])
    rv = np.column_stack([0.01 * np.sin(2 * np.pi * t), 0.02 * t]) + 1e-4 * rng.standard_normal((n, 2))
    return ff, rv


@pytest.mark.parametrize("D_scale, N", [(0.0, 16), (1.0, 7), (1.0, 1)])
def test_lifted_equals_the_recursion_without_saturation(D_scale, N):
    plant = LinearPlant(_modal_system(D_scale), DT, ("a", "b", "c"))
    assert plant.model.blocks
    Kd, mi = _controller(), (0, 2)
    ff, rv = _signals(301)                               # 301 = 18 blocks of 16 + 13 (or 43 x 7)
    lim = np.array([10.0, 10.0])
    y, u, n_run = run_lifted(lift_loop(plant, Kd, mi, N), ff, rv, lim)
    Y, U = _reference_loop(plant, Kd, mi, ff, rv, lim)
    assert n_run == 301 and np.max(np.abs(ff + U)) < 10.0      # never saturates
    np.testing.assert_allclose(y, Y, rtol=0, atol=1e-11 * np.max(np.abs(Y)))
    np.testing.assert_allclose(u, U, rtol=0, atol=1e-11 * np.max(np.abs(U)))


def test_lifted_saturating_blocks_are_exact():
    plant = LinearPlant(_modal_system(1.0), DT, ("a", "b", "c"))
    Kd, mi = _controller(), (0, 2)
    ff, rv = _signals(400)
    lim = np.array([0.8, 0.3])                          # the feed-forward alone exceeds both limits
    y, u, _ = run_lifted(lift_loop(plant, Kd, mi, 16), ff, rv, lim)
    Y, U = _reference_loop(plant, Kd, mi, ff, rv, lim)
    sat = np.abs(ff + U) > lim
    assert sat[:, 0].mean() > 0.1 and sat[:, 1].sum() > 5 and not sat.all()
    np.testing.assert_allclose(y, Y, rtol=0, atol=1e-11 * np.max(np.abs(Y)))
    np.testing.assert_allclose(u, U, rtol=0, atol=1e-11 * np.max(np.abs(U)))


def test_lifted_dense_plant_open_loop_is_python_controls_forced_response():
    """Zero controller: the outputs are the ZOH plant's forced response to the feed-forward
    (python-control's ``sample_system`` + ``forced_response``); a non-modal (dense) plant."""
    G = _modal_system(1.0)
    T = np.linalg.qr(np.random.default_rng(3).standard_normal((6, 6)))[0]
    Gd = control.ss(T.T @ G.A @ T, T.T @ G.B, G.C @ T, G.D, outputs=["a", "b", "c"], inputs=["tau1", "tau2"])
    plant = LinearPlant(Gd, DT, ("a", "b", "c"))
    assert not plant.model.blocks
    K0 = control.ss([], [], [], np.zeros((2, 2)), DT)
    ff, rv = _signals(250)
    y, u, _ = run_lifted(lift_loop(plant, K0, (0, 1), 16), ff, rv, np.array([5.0, 5.0]))
    np.testing.assert_array_equal(u, 0.0)
    # y_k = C x_k + D tau_{k-1}: x_k driven by tau_0..tau_{k-1}; D on the held (previous) torque,
    # as in LinearPlant.read
    Gz = control.sample_system(control.ss(G.A, G.B, G.C, 0 * G.D), DT, "zoh")
    resp = control.forced_response(Gz, T=np.arange(250) * DT, U=ff.T)
    ffd = np.vstack([np.zeros((1, 2)), ff[:-1]])
    np.testing.assert_allclose(y, resp.outputs.T + ffd @ np.asarray(G.D).T, rtol=0, atol=1e-10 * np.max(np.abs(y)))


def test_method_is_validated():
    plant = LinearPlant(_modal_system(), DT, ("a", "b", "c"))
    with pytest.raises(ValueError, match="must be one of"):
        run_loop(plant, None, None, None, torque_limit=(1, 1), noise=None, divergence_tip=1,
                 divergence_joint=1, method="fused")
    assert LOOP_METHODS == ("auto", "stepwise", "lifted")
    with pytest.raises(ValueError, match="block length"):
        lift_loop(plant, _controller(), (0, 2), 0)


# --------------------------------------------------------------------------- shipped designs

def _setup(name):
    spec = load_design(ROOT / "designs" / name)
    red = reduce_for(spec, CACHE)
    ctl = synthesize(spec, red, CACHE)
    ref = build_reference(spec)
    outputs = tuple(dict.fromkeys(design_outputs(spec) + tuple(ctl.measurements)))
    noise = measurement_noise(spec.measurements.noise_std, ref.n, spec.measurements.seed)
    return spec, red, ctl, ref, outputs, noise


def _both(spec, system, ctl, ref, outputs, noise):
    r_all = ref.outputs(outputs, "linear")
    kw = dict(torque_limit=spec.torque_limit, noise=noise, divergence_tip=spec.verification.divergence_tip,
              divergence_joint=spec.verification.divergence_joint)
    step = run_loop(LinearPlant(system, ref.dt, outputs), ctl, ref, r_all, method="stepwise", **kw)
    fast = run_loop(LinearPlant(system, ref.dt, outputs), ctl, ref, r_all, **kw)     # auto -> lifted
    return step, fast


def _assert_same(step, fast, rtol=1e-9):
    assert fast.y.shape == step.y.shape and fast.diverged == step.diverged and fast.reason == step.reason
    for f in ("y", "u", "tau", "r", "tau_ff", "t"):
        a, b = getattr(step, f), getattr(fast, f)
        assert np.all(np.isfinite(b))
        np.testing.assert_allclose(b, a, rtol=0, atol=rtol * max(np.max(np.abs(a)), 1e-300), err_msg=f)
    np.testing.assert_array_equal(fast.saturated, step.saturated)
    assert fast.extra == {} and fast.controller_stats is None


@pytest.fixture(scope="module")
def lqg():
    return _setup("lqg.toml")


def test_default_lqg_lifted_equals_stepwise_on_full_and_reduced(lqg):
    spec, red, ctl, ref, outputs, noise = lqg
    full = full_plant(modal_for(spec.arm, CACHE), outputs)
    assert full.nstates == 404
    for system in (full, red.system):
        step, fast = _both(spec, system, ctl, ref, outputs, noise)
        assert not fast.diverged and fast.y.shape == (ref.n, len(outputs))
        _assert_same(step, fast)


def test_continuous_controller_runs_lifted(lqg):
    """A continuous LTI controller is run at its Tustin discretization on both paths."""
    spec, red, ctl, ref, outputs, noise = lqg
    Kc = control.ss(-50 * np.eye(2), np.eye(2, 3), -np.diag([2.0, 1.0]), np.zeros((2, 3)))
    cont = Controller("lqg", ctl.dt, ctl.measurements, ctl.design_model, lti=Kc)
    step, fast = _both(spec, red.system, cont, ref, outputs, noise)
    assert np.max(np.abs(fast.u)) > 1e-3
    _assert_same(step, fast)


def test_non_finite_controller_output_stops_both_paths_alike(lqg):
    """A controller state that overflows while the plant stays bounded: 'controller output not
    finite', the series end at that sample with no torque recorded there."""
    spec, red, ctl, ref, outputs, noise = lqg
    K = control.ss([[1e10]], [[1.0, 0.0, 0.0]], [[1e-300], [0.0]], np.zeros((2, 3)), ctl.dt)
    bad = Controller("lqg", ctl.dt, ctl.measurements, ctl.design_model, lti=K)
    with np.errstate(over="ignore", invalid="ignore"):
        step, fast = _both(spec, red.system, bad, ref, outputs, noise)
    assert step.diverged and "controller output not finite" in step.reason
    assert fast.reason == step.reason and fast.y.shape == step.y.shape
    np.testing.assert_array_equal(fast.u[-1], 0.0)
    assert np.all(np.isfinite(fast.y)) and np.all(np.isfinite(fast.u))


def test_saturating_design_lifted_equals_stepwise():
    spec, red, ctl, ref, outputs, noise = _setup("lqg_aggressive.toml")
    step, fast = _both(spec, full_plant(modal_for(spec.arm, CACHE), outputs), ctl, ref, outputs, noise)
    assert step.saturated.sum() > 50 and not step.diverged
    _assert_same(step, fast)


def test_diverging_design_lifted_stops_like_stepwise():
    """The spillover design destabilizes the full plant: both stop at the same sample with the same
    reason and finite series; on its design model it runs to the end (its controller is itself
    unstable and high-gain: the loosest agreement, still 1e-9)."""
    spec, red, ctl, ref, outputs, noise = _setup("_lqg_spillover.toml")
    step, fast = _both(spec, full_plant(modal_for(spec.arm, CACHE), outputs), ctl, ref, outputs, noise)
    assert step.diverged and "exceeds verification.divergence_tip" in step.reason
    assert step.y.shape[0] < ref.n
    _assert_same(step, fast)
    step, fast = _both(spec, red.system, ctl, ref, outputs, noise)
    assert not step.diverged
    _assert_same(step, fast)


def test_hinf_feedforward_prefilter_runs_lifted(lqg):
    """An H-infinity controller with the quasi-static feed-forward prefilter (a factory whose runtime
    adds ``C_ff tau_ff`` to the reference) runs lifted and gives the stepwise run of its runtime, on
    the full and the reduced plant; the prefilter is not ignored (the run differs from the same
    controller without it by far more than the agreement)."""
    spec, red, ctl, ref, outputs, noise = lqg
    C_ff = quasi_static_compliance(modal_for(spec.arm, CACHE), ctl.measurements)
    assert np.max(np.abs(C_ff)) > 0
    hinf = Controller("hinf", ctl.dt, ctl.measurements, ctl.design_model, factory=HinfFactory(ctl.lti, ctl.dt, C_ff))
    Kd, C = lifted_form(hinf)
    np.testing.assert_array_equal(C, C_ff)
    np.testing.assert_array_equal(Kd.A, ctl.discrete().A)
    for system in (full_plant(modal_for(spec.arm, CACHE), outputs), red.system):
        step, fast = _both(spec, system, hinf, ref, outputs, noise)
        assert not fast.diverged and fast.y.shape == (ref.n, len(outputs))
        _assert_same(step, fast)
        _, plain = _both(spec, system, ctl, ref, outputs, noise)
        assert np.max(np.abs(plain.u - fast.u)) > 1e-3 * np.max(np.abs(fast.u))


def test_other_stateful_controllers_run_stepwise(lqg):
    """A factory that is not the H-infinity prefilter's (an MPC's) has no lifted form: ``auto`` runs it
    stepwise (its statistics kept), ``lifted`` is refused."""
    spec, red, ctl, ref, outputs, noise = lqg
    Kd = ctl.discrete()
    other = Controller("mpc", ctl.dt, ctl.measurements, ctl.design_model, factory=lambda: LTIRuntime(Kd))
    assert lifted_form(other) is None
    plant = LinearPlant(red.system, ref.dt, outputs)
    kw = dict(torque_limit=spec.torque_limit, noise=noise, divergence_tip=spec.verification.divergence_tip,
              divergence_joint=spec.verification.divergence_joint)
    with pytest.raises(ValueError, match="needs an LTI controller"):
        run_loop(plant, other, ref, ref.outputs(outputs, "linear"), method="lifted", **kw)
    auto = run_loop(plant, other, ref, ref.outputs(outputs, "linear"), **kw)
    step = run_loop(plant, ctl, ref, ref.outputs(outputs, "linear"), method="stepwise", **kw)
    np.testing.assert_array_equal(auto.y, step.y)
