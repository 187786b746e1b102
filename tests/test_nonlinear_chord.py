"""The chord (pinned-pinned) floating frame: same physics as the root-clamped frame, checked the same way."""
import numpy as np
import pytest
import scipy.linalg as la

from flexctl.dynamics import build_nonlinear_arm, pulse_torque, simulate_nonlinear
from flexctl.plant import build_fe_model, modal_analysis
from nonlinear_helpers import random_state, rel, NAMES



@pytest.fixture(scope="module")
def ch50(loaded_arm):
    return build_nonlinear_arm(loaded_arm, frame="chord")


@pytest.fixture(scope="module")
def ch6(loaded_arm):
    return build_nonlinear_arm(loaded_arm, 6, frame="chord")


def test_frame_is_validated(seed_arm):
    with pytest.raises(ValueError, match="frame='tip'.*root.*chord"):
        build_nonlinear_arm(seed_arm, 2, frame="tip")


def test_linearization_at_alpha0_is_the_lumped_fe_model(ch50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    T = ch50.T_fe
    assert ch50.ndof == 202 and T.shape == (202, 202) and ch50.frame == "chord"
    M, C, K, F = ch50.linearize(theta1=0.0, alpha=0.0)
    assert rel(M, T.T @ fe.M.toarray() @ T) < 1e-9
    assert rel(K, T.T @ fe.K.toarray() @ T) < 1e-9
    np.testing.assert_array_equal(F, T.T @ fe.F)
    # the same plant as the root frame: identical frequencies and damping
    root = build_nonlinear_arm(loaded_arm)
    np.testing.assert_allclose(ch50.modal_omega, root.modal_omega, rtol=1e-12)
    Phi = np.linalg.solve(T, modal_analysis(fe).Phi)
    np.testing.assert_allclose(Phi.T @ M @ Phi, np.eye(202), atol=1e-9)
    np.testing.assert_allclose(np.diag(Phi.T @ C @ Phi), 2 * loaded_arm.zeta * root.modal_omega, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(C @ Phi[:, :2], 0, atol=1e-12)


def test_outputs_keep_their_meaning(ch50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    Cfe = fe.output_matrix(NAMES) @ ch50.T_fe
    d = np.random.default_rng(5).normal(size=ch50.ndof) * 1e-7
    y0, y1 = ch50.outputs(np.zeros(ch50.ndof)), ch50.outputs(d)
    np.testing.assert_allclose(np.array([y1[k] - y0[k] for k in NAMES]), Cfe @ d, rtol=1e-6, atol=1e-16)
    # a large configuration: the motor angles are the root tangents, the tip deflection is
    # measured across link 2's root tangent, both from the node geometry
    q, _, _ = random_state(ch50, 7, 3e-2)
    P = ch50.node_positions(q)
    y = ch50.outputs(q)
    _, ip1, _, ip2 = ch50.floating_frame.cidx
    chord = lambda p: np.arctan2(p[-1, 1] - p[0, 1], p[-1, 0] - p[0, 0])   # noqa: E731
    # the frame angles are the link chords; motor angles = chord + end rotation
    assert chord(P[0]) == pytest.approx(q[0], rel=1e-12) and chord(P[1]) == pytest.approx(q[1], rel=1e-12)
    assert y["theta1"] == pytest.approx(q[0] + q[ip1[0]], rel=1e-14)
    assert y["alpha"] == pytest.approx(q[1] + q[ip2[0]] - q[0] - q[ip1[-1]], rel=1e-14)
    t2 = y["theta2"]
    rel = P[1][-1] - P[1][0]
    assert y["tip_deflection"] == pytest.approx(-np.sin(t2) * rel[0] + np.cos(t2) * rel[1], rel=1e-12)
    np.testing.assert_allclose(y["tip_xy"], P[1][-1], rtol=1e-14)


def test_mass_matrix_is_kinetic_energy_of_node_kinematics(ch6):
    q, v, _ = random_state(ch6)
    eps = 1e-6
    rd = (ch6.node_positions(q + eps * v) - ch6.node_positions(q - eps * v)) / (2 * eps)
    l1, l2 = ch6.links
    _, ip1, _, ip2 = ch6.floating_frame.cidx
    T = 0.5 * (l1.m @ np.sum(rd[0] ** 2, 1) + l2.m @ np.sum(rd[1] ** 2, 1))
    T += 0.5 * (l1.J @ (v[0] + v[ip1]) ** 2 + l2.J @ (v[1] + v[ip2]) ** 2)
    assert ch6.kinetic_energy(q, v) == pytest.approx(T, rel=1e-8)
    M = ch6.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


def test_velocity_terms_and_tangent_by_finite_differences(ch6):
    q, v, a = random_state(ch6, 1)
    n, eps = ch6.ndof, 1e-6
    Mdot = (ch6.mass_matrix(q + eps * v) - ch6.mass_matrix(q - eps * v)) / (2 * eps)
    dT = np.array([(ch6.kinetic_energy(q + eps * e, v) - ch6.kinetic_energy(q - eps * e, v)) / (2 * eps)
                   for e in np.eye(n)])
    h = ch6.inertial_force(q, v, np.zeros_like(a))
    assert rel(h, Mdot @ v - dT) < 1e-6
    np.testing.assert_allclose(ch6.inertial_force(q, v, a) - h, ch6.mass_matrix(q) @ a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ch6._inertial_1d(q, v, a), ch6.inertial_force(q, v, a), rtol=1e-13, atol=1e-13)
    tau = np.array([0.1, -0.05])
    Kt, Ct = ch6.tangent(q, v, a)
    R = lambda q_, v_: ch6.residual(q_, v_, a, tau)  # noqa: E731
    fdq = np.column_stack([(R(q + eps * e, v) - R(q - eps * e, v)) / (2 * eps) for e in np.eye(n)])
    fdv = np.column_stack([(R(q, v + eps * e) - R(q, v - eps * e)) / (2 * eps) for e in np.eye(n)])
    assert rel(Kt, fdq) < 1e-6 and rel(Ct, fdv) < 1e-6
    cq, cv = 3e-4, 2e-2
    b, rows, cols, diag = ch6.iteration_parts(q, v, a, cq, cv)
    S = np.diag(diag)
    S[b, :] += rows
    S[:, b] += cols
    assert rel(S, ch6.mass_matrix(q) + cq * (Kt - ch6.K) + cv * (Ct - ch6.C)) < 1e-12
    rhs = np.random.default_rng(4).normal(size=(n, 3))
    assert rel(ch6.mass_matrix(q) @ ch6.solve_mass(q, rhs), rhs) < 1e-11


def _zero(t, q, v):
    return np.zeros(2)


def _mode_start(arm, amp=5e-3, spin=2.0, alpha=0.3):
    """First vibration mode of the linearization, tip amplitude ``amp`` m, bent by alpha, spinning."""
    lam, V = la.eigh(arm.K, arm.mass_matrix(arm.configuration()))
    q0 = arm.configuration(0.0, alpha) + amp * V[:, 2] / np.abs(arm.outputs(V[:, 2])["tip_deflection"])
    qd0 = np.zeros(arm.ndof)
    qd0[:2] = spin
    return q0, qd0


def test_energy_conserved_and_momentum_rate_is_tau1(seed_arm):
    arm = build_nonlinear_arm(seed_arm, 4, zeta=0.0, frame="chord")
    q0, qd0 = _mode_start(arm)
    r = simulate_nonlinear(arm, q0, qd0, _zero, 2.0, 5e-4, rho_inf=1.0)
    assert r.completed and r.full_retries == 0
    assert np.abs(r.energy / r.energy[0] - 1).max() < 1e-4
    # tau2 is internal: the momentum about joint 1 changes by the tau1 impulse only
    arm = build_nonlinear_arm(seed_arm, 2, frame="chord")
    errs = {}
    for dt in (5e-4, 2.5e-4):
        fn = lambda t, q, v: np.array([0.02 * np.sin(5 * t), 0.05 * np.sin(13 * t)])  # noqa: E731
        qd1 = np.zeros(arm.ndof)
        qd1[:2] = (1.0, -0.5)
        r = simulate_nonlinear(arm, arm.configuration(0.0, 0.3), qd1, fn, 1.0, dt)
        assert np.ptp(r.alpha) > 0.5                           # tau2 does drive joint 2
        t1 = r.tau[:, 0]
        prev = np.concatenate([[t1[0]], t1[:-1]])
        impulse = np.concatenate([[0.0], np.cumsum(dt * 0.5 * (prev[:-1] + t1[:-1]))])
        errs[dt] = np.abs(r.angular_momentum - r.angular_momentum[0] - impulse).max() / np.abs(impulse).max()
    assert errs[2.5e-4] < 1e-4
    assert errs[5e-4] / errs[2.5e-4] > 3.0


def test_second_order_convergence(seed_arm):
    arm = build_nonlinear_arm(seed_arm, 2, zeta=0.0, frame="chord")
    q0, qd0 = _mode_start(arm)
    T = 0.1
    ref = simulate_nonlinear(arm, q0, qd0, _zero, T, 3.125e-5, rho_inf=0.8)
    dts = np.array([1e-3, 5e-4, 2.5e-4])
    err = [np.abs(simulate_nonlinear(arm, q0, qd0, _zero, T, dt, rho_inf=0.8).q[-1] - ref.q[-1]).max() for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert 1.85 < slope < 2.3


@pytest.mark.slow
def test_energy_conserved_202_dof_two_seconds(seed_arm):
    arm = build_nonlinear_arm(seed_arm, zeta=0.0, frame="chord")
    q0, qd0 = _mode_start(arm)
    r = simulate_nonlinear(arm, q0, qd0, _zero, 2.0, 5e-4, rho_inf=1.0)
    assert r.completed
    assert np.abs(r.energy / r.energy[0] - 1).max() < 1e-4


def test_small_pulse_agrees_with_root_frame(seed_arm):
    """1e-4 N m pulse: both frames integrate the same physics (tip, motor angles) to 1e-3."""
    out = {}
    for frame in ("root", "chord"):
        arm = build_nonlinear_arm(seed_arm, 10, frame=frame)
        r = simulate_nonlinear(arm, arm.configuration(), np.zeros(arm.ndof), pulse_torque((1e-4, 0.0), 0.1), 0.25,
                               5e-4, rho_inf=0.9)
        assert r.completed
        out[frame] = arm.outputs(r.q)
    for name in ("tip", "theta1", "alpha", "tip_deflection"):
        assert rel(out["chord"][name], out["root"][name]) < 1e-3, name


def test_divergence_stops_cleanly_in_the_chord_frame(seed_arm):
    """50 N m (50x the limit) on the chord-frame arm: stopped by the |w| > L/2 or |psi| > pi/2
    guard or the integrator, never NaN; the default maneuver stays far inside the guard."""
    arm = build_nonlinear_arm(seed_arm, 4, frame="chord")
    r = simulate_nonlinear(arm, arm.configuration(), np.zeros(arm.ndof), lambda t, q, v: np.array([50.0, 0.0]),
                           1.0, 5e-4)
    assert not r.completed and r.diverged
    assert "exceeded" in r.message or "converge" in r.message
    assert len(r.t) < 2001 and np.all(np.isfinite(r.q))
