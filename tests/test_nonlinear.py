"""Nonlinear 202-DOF arm: linearization = FE model, exact inertia and derivatives."""
import numpy as np
import pytest

from flexctl.dynamics import build_nonlinear_arm, linear_frequencies
from flexctl.plant import build_fe_model, modal_analysis
from nonlinear_helpers import random_state, rel



@pytest.fixture(scope="module")
def nl50(loaded_arm):
    return build_nonlinear_arm(loaded_arm)


@pytest.fixture(scope="module")
def nl6(loaded_arm):
    return build_nonlinear_arm(loaded_arm, 6)


def test_linearization_at_alpha0_is_the_lumped_fe_model(nl50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    T = nl50.T_fe
    assert nl50.ndof == 202 and T.shape == (202, 202)
    M, C, K, F = nl50.linearize(theta1=0.0, alpha=0.0)
    assert rel(M, T.T @ fe.M.toarray() @ T) < 1e-9
    assert rel(K, T.T @ fe.K.toarray() @ T) < 1e-9
    np.testing.assert_array_equal(F, T.T @ fe.F)
    # the map is the FE tie: full nodal coordinates = fe.T q_fe
    modal = modal_analysis(fe)
    Phi = np.linalg.solve(T, modal.Phi)
    np.testing.assert_allclose(Phi.T @ M @ Phi, np.eye(202), atol=1e-9)
    lam = np.diag(Phi.T @ K @ Phi)
    np.testing.assert_allclose(np.sqrt(np.maximum(lam, 0)), modal.omega, rtol=1e-9, atol=1e-6)
    # modal damping 2 zeta omega on every vibration mode, none on the rigid ones
    np.testing.assert_allclose(np.diag(Phi.T @ C @ Phi), 2 * loaded_arm.zeta * modal.omega, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(C @ Phi[:, :2], 0, atol=1e-12)
    # M does not depend on theta1 (rotating the whole arm), only on alpha
    np.testing.assert_allclose(nl50.linearize(theta1=1.0)[0], M, rtol=1e-14, atol=1e-16)


def test_mass_matrix_is_kinetic_energy_of_node_kinematics(nl6):
    q, v, _ = random_state(nl6)
    eps = 1e-6
    rd = (nl6.node_positions(q + eps * v) - nl6.node_positions(q - eps * v)) / (2 * eps)
    l1, l2 = nl6.links
    sw1, sp1, sw2, sp2 = nl6.floating_frame.slices
    T = 0.5 * (l1.m @ np.sum(rd[0] ** 2, 1) + l2.m @ np.sum(rd[1] ** 2, 1))
    T += 0.5 * (l1.J @ np.concatenate([[v[0]], v[0] + v[sp1]]) ** 2 + l2.J @ np.concatenate([[v[1]], v[1] + v[sp2]]) ** 2)
    assert nl6.kinetic_energy(q, v) == pytest.approx(T, rel=1e-8)
    M = nl6.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


def test_velocity_terms_from_lagrange_by_finite_differences(nl6):
    # h(q, v) = (dM/dq . v) v - dT/dq  (Lagrange), against the Newton-Euler evaluation
    q, v, a = random_state(nl6, 1)
    eps = 1e-6
    Mdot = (nl6.mass_matrix(q + eps * v) - nl6.mass_matrix(q - eps * v)) / (2 * eps)
    dT = np.array([(nl6.kinetic_energy(q + eps * e, v) - nl6.kinetic_energy(q - eps * e, v)) / (2 * eps)
                   for e in np.eye(nl6.ndof)])
    h = nl6.inertial_force(q, v, np.zeros_like(a))
    assert rel(h, Mdot @ v - dT) < 1e-6
    np.testing.assert_allclose(nl6.inertial_force(q, v, a) - h, nl6.mass_matrix(q) @ a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(nl6._inertial_1d(q, v, a), nl6.inertial_force(q, v, a), rtol=1e-13, atol=1e-13)


def test_tangent_matches_finite_differences_and_structured_form(nl6):
    q, v, a = random_state(nl6, 2)
    tau = np.array([0.1, -0.05])
    Kt, Ct = nl6.tangent(q, v, a)
    eps = 1e-6
    R = lambda q_, v_: nl6.residual(q_, v_, a, tau)  # noqa: E731
    fdq = np.column_stack([(R(q + eps * e, v) - R(q - eps * e, v)) / (2 * eps) for e in np.eye(nl6.ndof)])
    fdv = np.column_stack([(R(q, v + eps * e) - R(q, v - eps * e)) / (2 * eps) for e in np.eye(nl6.ndof)])
    assert rel(Kt, fdq) < 1e-6
    assert rel(Ct, fdv) < 1e-6
    cq, cv = 3e-4, 2e-2
    b, rows, cols, diag = nl6.iteration_parts(q, v, a, cq, cv)
    S = np.diag(diag)
    S[b, :] += rows
    S[:, b] += cols
    assert rel(S, nl6.mass_matrix(q) + cq * (Kt - nl6.K) + cv * (Ct - nl6.C)) < 1e-12


def test_solve_mass_and_forward_dynamics(nl50):
    q, v, _ = random_state(nl50, 3)
    rhs = np.random.default_rng(4).normal(size=(nl50.ndof, 3))
    M = nl50.mass_matrix(q)
    assert rel(M @ nl50.solve_mass(q, rhs), rhs) < 1e-11
    tau = np.array([0.2, 0.1])
    qdd = nl50.acceleration(q, v, tau)
    assert rel(nl50.residual(q, v, qdd, tau), nl50.rhs(q, v, tau)) < 1e-9 or \
        np.abs(nl50.residual(q, v, qdd, tau)).max() < 1e-9 * np.abs(nl50.rhs(q, v, tau)).max()


def test_outputs_linearize_to_fe_outputs(nl50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    names = ("theta1", "theta2", "tip", "alpha", "tip_deflection", "strain1", "strain2")
    Cfe = fe.output_matrix(names) @ nl50.T_fe
    d = np.random.default_rng(5).normal(size=nl50.ndof) * 1e-7
    y0, y1 = nl50.outputs(np.zeros(nl50.ndof)), nl50.outputs(d)
    lin = np.array([y1[k] - y0[k] for k in names])
    np.testing.assert_allclose(lin, Cfe @ d, rtol=1e-6, atol=1e-16)
    # tip_transverse removes the rigid rotation about joint 1
    q = nl50.configuration(0.7, 0.0)
    assert abs(nl50.outputs(q)["tip_transverse"]) < 1e-15
    np.testing.assert_allclose(nl50.outputs(q)["tip_xy"], 2 * 0.4437 * np.array([np.cos(0.7), np.sin(0.7)]),
                               rtol=1e-14)


def test_frequencies_versus_alpha(nl50, loaded_arm):
    res = linear_frequencies(nl50, [0.0, 0.5, -0.5, 1.0], n_modes=4)
    modal = modal_analysis(build_fe_model(loaded_arm, mass="lumped"))
    np.testing.assert_allclose(res.frequencies_hz[0], modal.frequencies_hz[2:6], rtol=1e-8)
    np.testing.assert_allclose(res.frequencies_hz[1], res.frequencies_hz[2], rtol=1e-9)   # mirror symmetry
    assert np.abs(res.change[3]).max() > 1e-3            # the bent arm is a different plant
    np.testing.assert_allclose(res.change[0], 0.0, atol=1e-15)
