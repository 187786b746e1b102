"""The MPC's estimate of the rigid-body feed-forward's gain error (``[mpc] feedforward_gain_std``).

Plant: two rigid modes (double integrators, joint angles theta1, alpha) and one vibration mode (5 Hz, 2 %
damping), torques tau1, tau2, measured theta1, alpha, tip_deflection, sampled at 10 ms, in the
controller's coordinates (the deviation from the rigid reference).  The known feed-forward ``tau_ff``
excites the vibration mode through the input matrix's flexible rows (the preview predicts it) and, as on
an arm with an unknown payload, the rigid-body states through ``Br Theta tau_ff``: a torque error
proportional to the feed-forward, which the filter of ``[x; d; theta]`` identifies.
"""
import control
import numpy as np
import pytest

from test_mpc_offset_free import DT, plant as offset_free_plant

from flexctl.exceptions import DesignError
from flexctl.synthesis.mpc import SCHEMA, mpc_controller
from flexctl._validate import read_table

MEAS = ("theta1", "alpha", "tip_deflection")
#: the injected gain error: the rigid-body torque error is THETA @ tau_ff
THETA = np.array([[-0.35, 0.10], [-0.20, -0.55]])


def plant() -> control.StateSpace:
    """States [q1, q1', q2, q2', z, z'] (modal): the offset-free tests' plant with its rigid joints."""
    return offset_free_plant(rigid=True)


def settings(**kw):
    base = dict(horizon=15, q_joint=[1e4, 1e4], q_joint_rate=[1.0, 1.0], r=[1.0, 1.0], r_rate=[0.0, 0.0],
                q_tip_deflection=1e3, static_correction=False, feedforward_preview=True,
                process_noise=[1e-4, 1e-4], measurement_noise=[1e-4])
    return read_table({**base, **kw}, SCHEMA, file="<test>", prefix="mpc")


def make(**kw):
    return mpc_controller(plant(), MEAS, settings(**kw), DT, (100.0, 100.0), (1e-5,) * 3, n_rigid_states=4)


def feedforward(k: np.ndarray) -> np.ndarray:
    """A persistently exciting feed-forward (N m) at samples ``k``: two sines per joint, shape (len(k), 2)."""
    t = np.asarray(k, float) * DT
    return np.column_stack([0.05 * np.sin(2 * np.pi * 0.7 * t) + 0.03 * np.sin(2 * np.pi * 1.9 * t),
                            0.04 * np.sin(2 * np.pi * 1.1 * t + 0.5) + 0.02 * np.sin(2 * np.pi * 2.6 * t)])


def run(ctrl, n, theta=THETA, ff=True, oracle=False):
    """The MPC on the ZOH plant in deviation coordinates, the feed-forward previewed over the horizon:
    ``x+ = A x + B u + Bf tau_ff + Br theta tau_ff`` (``Bf``, ``Br``: the flexible, rigid rows of ``B``).
    ``oracle``: the runtime starts knowing ``theta`` exactly (estimate ``theta``, no covariance).
    Returns the joint deviations (n, 2) and the runtime."""
    G = control.sample_system(plant(), DT, method="zoh")
    A, B = np.asarray(G.A), np.asarray(G.B)
    Bf, Br = B.copy(), B.copy()
    Bf[:4], Br[4:] = 0.0, 0.0
    Cm = np.asarray(G.C)[[0, 1, 3]]
    rt = ctrl.runtime()
    if oracle:
        rt.theta = theta.ravel().copy()
        rt.P[-4:, :] = 0.0
        rt.P[:, -4:] = 0.0
    x = np.zeros(6)
    horizon = ctrl.factory.problem.N
    E = []
    for k in range(n):
        tau = feedforward(np.arange(k, k + horizon)) if ff else np.zeros((horizon, 2))
        rt.set_feedforward(tau)
        u = rt.step(Cm @ x, np.zeros(3))
        x = A @ x + B @ u + Bf @ tau[0] + Br @ theta @ tau[0]
        E.append(x[[0, 2]])
    return np.array(E), rt


def test_off_by_default_and_no_gain_state():
    ctrl = make()
    assert settings()["feedforward_gain_std"] == 0.0
    assert ctrl.info["feedforward_gain"] is False
    assert ctrl.runtime().gain is None


def test_without_feedforward_the_filter_is_the_steady_one():
    """At tau_ff = 0 the theta columns decouple and P0 is the steady prior covariance of [x; d]: the torques
    equal those of the controller without the gain estimate, and the covariance stays at P0."""
    rng = np.random.default_rng(3)
    Y = 1e-3 * rng.standard_normal((60, 3))
    runs = []
    for std in (0.0, 0.5):
        rt = make(offset_free=True, disturbance="rigid", disturbance_noise=[1e-3], feedforward_gain_std=std).runtime()
        runs.append(np.array([rt.step(y, np.zeros(3)) for y in Y]))
        if std:
            assert np.allclose(rt.P, rt.gain.P0, rtol=1e-9, atol=1e-12 * np.abs(rt.gain.P0).max())
            assert np.array_equal(rt.theta, np.zeros(4))
    np.testing.assert_allclose(runs[1], runs[0], rtol=1e-9, atol=1e-12)


def test_linear_equivalent_does_not_change():
    """The loop at rest (no feed-forward) is the LTI controller without the gain estimate."""
    a, b = make(offset_free=True, disturbance="rigid").factory.linear_equivalent, \
        make(offset_free=True, disturbance="rigid", feedforward_gain_std=1.0).factory.linear_equivalent
    for m in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(a, m), getattr(b, m))


#: a filter that trusts the model (as the shipped designs' do): the deviations are explained by theta
TRUSTING = dict(process_noise=[1e-8, 1e-8])


def test_estimates_the_injected_gain_error():
    """With an exact model and no noise the estimate converges to the injected THETA (to 1e-6 after 30 s of
    excitation; with the filter's process noise as its only other explanation the error shrinks like 1/t)."""
    _, rt = run(make(feedforward_gain_std=1.0, **TRUSTING), 3000)
    np.testing.assert_allclose(rt.theta.reshape(2, 2), THETA, atol=1e-6)


def test_rejects_the_torque_error_the_feedforward_misses():
    """Once the estimate holds THETA the loop is the one that knows THETA (the QP predicts the missed torque
    over the horizon): its joint deviations match that loop's to 1e-4 of their size, and are a 30th of those
    without the estimate."""
    E_off, _ = run(make(**TRUSTING), 3000)
    E_on, _ = run(make(feedforward_gain_std=1.0, **TRUSTING), 3000)
    E_oracle, _ = run(make(feedforward_gain_std=1.0, **TRUSTING), 3000, oracle=True)
    on, off = np.abs(E_on[-500:]).max(), np.abs(E_off[-500:]).max()
    np.testing.assert_allclose(E_on[-500:], E_oracle[-500:], atol=1e-4 * on)   # the estimate is 2e-7 off
    assert on < off / 30


def test_no_error_no_estimate():
    """Without a gain error (theta = 0) the estimate stays at 0 and the torques equal the plain MPC's."""
    E0, rt0 = run(make(), 400, theta=np.zeros((2, 2)))
    E1, rt1 = run(make(feedforward_gain_std=1.0), 400, theta=np.zeros((2, 2)))
    assert np.abs(rt1.theta).max() < 1e-9
    np.testing.assert_allclose(E1, E0, atol=1e-9 * max(np.abs(E0).max(), 1e-12))


def test_negative_std_is_refused():
    with pytest.raises(DesignError, match="feedforward_gain_std"):
        settings(feedforward_gain_std=-1.0)


def test_the_bundle_carries_the_gain_filter_and_c_export_is_refused(tmp_path, capsys):
    """The json/mat record of such an MPC holds the filter's matrices (the ones the runtime uses); the C,
    which runs the steady gain, is refused up front (one line naming the key, exit 2, nothing written)."""
    from pathlib import Path

    from flexctl.cli import main
    from flexctl.export._systems import mpc_record

    ctrl = make(feedforward_gain_std=0.5)
    rec = mpc_record(ctrl)
    g = ctrl.factory.gain
    assert rec["ffgain_std"] == 0.5
    for key, value in (("ffgain_Br", g.Br), ("ffgain_P0", g.P0), ("ffgain_W", g.W), ("ffgain_V", g.V)):
        assert np.array_equal(rec[key], value)
    assert rec["ffgain_P0"][-4:, -4:] == pytest.approx(0.25 * np.eye(4), abs=0)
    assert "ffgain_Br" not in mpc_record(make())

    design = Path(__file__).resolve().parents[1] / "designs" / "mpc_robust_start.toml"
    out = tmp_path / "c"
    rc = main(["export", str(design), "--format", "c", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "'mpc.feedforward_gain_std'" in err[0] and "steady Kalman gain" in err[0]
    assert not out.exists()
