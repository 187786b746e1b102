"""The geometrically exact (co-rotational) plant: linearization, exact statics, the spin-up
beam, energy balance and the linear limit."""
import numpy as np
import pytest
import scipy.linalg as la
from scipy.special import ellipeinc, ellipkinc

from flexctl.dynamics import (GeneralizedAlpha, RigidArm, build_nonlinear_arm, feedforward_torque, minimum_jerk,
                              pulse_torque)
from flexctl.dynamics.corotational import (CorotationalAlpha, CorotationalArm, build_corotational_arm, build_plant,
                                           cantilever, integrator_for, simulate_exact, straight_configuration)
from flexctl.plant import build_fe_model, modal_analysis
from flexctl.plant.fe import element_mass, element_stiffness
from nonlinear_helpers import rel, NAMES



@pytest.fixture(scope="module")
def co50(loaded_arm):
    return build_corotational_arm(loaded_arm)


# -- linearization ---------------------------------------------------------------------------------

def test_linearization_is_the_lumped_fe_model(co50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    P = co50.fe_selection
    assert co50.ndof == 302 and P.shape == (202, 302)
    M, C, K, F = co50.linearize()
    assert rel(P @ K @ P.T, fe.K.toarray()) < 1e-9
    assert rel(P @ M @ P.T, fe.M.toarray()) < 1e-9
    np.testing.assert_array_equal(P @ F, fe.F)
    # the axial block (every node's x) is decoupled at the straight arm
    ax, b = co50.axial_index, np.flatnonzero(P.sum(axis=0))
    assert ax.size == 100 and np.intersect1d(ax, b).size == 0
    for A in (M, C, K):
        assert np.abs(A[np.ix_(ax, b)]).max() <= 1e-9 * np.abs(A).max()
    np.testing.assert_array_equal(F[ax], 0.0)
    # damping: the FE model's modal damping on the bending block, rigid modes undamped
    modal = modal_analysis(fe, zeta=loaded_arm.zeta)
    Phi = P.T @ modal.Phi
    np.testing.assert_allclose(Phi.T @ M @ Phi, np.eye(202), atol=1e-9)
    np.testing.assert_allclose(Phi.T @ K @ Phi, np.diag(modal.omega**2), atol=1e-9 * modal.omega[-1]**2)
    np.testing.assert_allclose(np.diag(Phi.T @ C @ Phi), 2 * loaded_arm.zeta * modal.omega, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(C @ Phi[:, :2], 0.0, atol=1e-12)


def test_linearized_frequencies_are_modal_analysis_plus_axial(co50, loaded_arm):
    M, _, K, _ = co50.linearize()
    lam = la.eigh(K, M, eigvals_only=True)
    omega = np.sqrt(np.clip(lam, 0.0, None))
    modal = modal_analysis(build_fe_model(loaded_arm, mass="lumped"))
    both = np.sort(np.concatenate([modal.omega, co50.axial_omega]))
    np.testing.assert_allclose(omega[2:], both[2:], rtol=1e-7)
    assert np.abs(omega[:2]).max() < 1e-3 * modal.omega[2]
    # the first axial mode: a fixed-free bar of both links with the joint and tip masses, far above bending
    assert co50.axial_omega[0] > 20 * modal.omega[2]
    # objectivity: about a turned arm (same shape) the frequencies are the same
    M1, C1, K1, _ = co50.linearize(theta1=0.8, alpha=0.0)
    np.testing.assert_allclose(np.sqrt(np.clip(la.eigh(K1, M1, eigvals_only=True), 0, None))[2:], omega[2:],
                               rtol=1e-7)


def test_consistent_mass_linearizes_to_the_consistent_fe_model(loaded_arm):
    co = build_corotational_arm(loaded_arm, mass="consistent")
    assert co.mass_model == "consistent" and co.beams.consistent
    fe = build_fe_model(loaded_arm, mass="consistent")
    P = co.fe_selection
    M, C, K, F = co.linearize()
    assert rel(P @ M @ P.T, fe.M.toarray()) < 1e-9
    assert rel(P @ K @ P.T, fe.K.toarray()) < 1e-9
    np.testing.assert_array_equal(P @ F, fe.F)
    ax, b = co.axial_index, np.flatnonzero(P.sum(axis=0))
    for A in (M, C, K):
        assert np.abs(A[np.ix_(ax, b)]).max() <= 1e-9 * np.abs(A).max()
    # the axial block: the linear bar's consistent mass rhoA le / 6 [[2, 1], [1, 2]] per element,
    # assembled here independently, plus the joint-2 and payload masses
    ne = co.n_elements
    Ma = np.zeros((2 * ne + 1, 2 * ne + 1))            # link 1's nodes 0..ne, then link 2's 1..ne
    for j, link in ((0, loaded_arm.link1), (1, loaded_arm.link2)):
        le = link.length / ne
        for e in range(ne):
            i = j * ne + e
            Ma[i:i + 2, i:i + 2] += link.mass_per_length * le / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    Ma[ne, ne] += loaded_arm.joint2_mass
    Ma[-1, -1] += loaded_arm.payload_mass
    assert rel(M[np.ix_(ax, ax)], Ma[1:, 1:]) < 1e-12
    # frequencies: the consistent FE model's plus the axial ones; damping: its modal damping
    modal = modal_analysis(fe, zeta=loaded_arm.zeta)
    lam = la.eigh(K, M, eigvals_only=True)
    both = np.sort(np.concatenate([modal.omega, co.axial_omega]))
    np.testing.assert_allclose(np.sqrt(np.clip(lam, 0.0, None))[2:], both[2:], rtol=1e-7)
    np.testing.assert_allclose(co.modal_omega, modal.omega)
    Phi = P.T @ modal.Phi
    np.testing.assert_allclose(np.diag(Phi.T @ C @ Phi), 2 * loaded_arm.zeta * modal.omega, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(C @ Phi[:, :2], 0.0, atol=1e-12)
    # the consistent and the lumped frequencies differ (by the known mesh error of each)
    lumped = modal_analysis(build_fe_model(loaded_arm, mass="lumped"))
    assert not np.allclose(modal.omega[2:6], lumped.omega[2:6], rtol=1e-6)
    # the arm file's mass model is the default
    assert build_corotational_arm(loaded_arm.with_(mass="consistent"), 2).mass_model == "consistent"
    assert build_corotational_arm(loaded_arm, 2).mass_model == loaded_arm.mass == "lumped"
    with pytest.raises(ValueError, match="mass='diagonal'"):
        build_corotational_arm(loaded_arm, 2, mass="diagonal")


def test_consistent_inertial_force_is_lagranges_equation(loaded_arm):
    """``M(q) q'' + g(q, q') = d/dt dT/dq' - dT/dq`` with ``T = q' M(q) q' / 2`` at a large,
    deformed, moving state; the mass matrix is symmetric positive definite and invariant under
    a rigid rotation of the arm."""
    arm = build_corotational_arm(loaded_arm, 4, mass="consistent")
    rng = np.random.default_rng(3)
    q = arm.configuration(0.4, 1.9) + rng.normal(size=arm.ndof) * 3e-2
    v, qdd = rng.normal(size=arm.ndof) * 5.0, rng.normal(size=arm.ndof) * 100.0
    b = arm.beams
    T = lambda q_, v_: arm.kinetic_energy(q_, v_)                                      # noqa: E731
    Mq = b.mass_matrix(q)
    assert T(q, v) == pytest.approx(0.5 * v @ Mq @ v, rel=1e-12)
    assert np.allclose(Mq, Mq.T, rtol=0, atol=1e-15 * np.abs(Mq).max()) and np.linalg.eigvalsh(Mq).min() > 0
    err = []
    for h in (1e-5, 1e-6):
        ddt = (b.mass_matrix(q + h * v) @ (v + h * qdd) - b.mass_matrix(q - h * v) @ (v - h * qdd)) / (2 * h)
        dTq = np.array([(T(q + h * e, v) - T(q - h * e, v)) / (2 * h) for e in np.eye(arm.ndof)])
        err.append(rel(b.inertial_force(q, v, qdd), ddt - dTq))
    assert err[1] < 1e-7 and err[0] / err[1] > 50.0                  # the central differences' h^2
    # forward dynamics inverts the residual
    tau = np.array([0.3, -0.1])
    a = b.acceleration(q, v, tau)
    assert np.abs(b.residual(q, v, a, tau)).max() < 1e-9 * np.abs(b.internal_force(q)).max()
    # objectivity: the same shape turned by 1.1 rad has the same kinetic energy for the turned rates
    q0 = arm.configuration(0.4, 1.9)
    q1 = arm.configuration(1.5, 1.9)
    R = _rotation_map(arm, 1.1)
    assert T(q1, R @ v) == pytest.approx(T(q0, v), rel=1e-12)


def _rotation_map(arm, angle):
    """The linear map of rates (and deviations) under a rigid rotation of the arm by ``angle``:
    every node's (x, y) turned, rotations unchanged."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.eye(arm.ndof)
    for i in arm.axial_index:
        R[np.ix_([i, i + 1], [i, i + 1])] = [[c, -s], [s, c]]
    return R


def _rigid_rate(arm, q, link):
    """Unit-rate rigid rotation of the whole arm about joint 1 (link=1) or of link 2 about joint 2."""
    v = np.zeros(arm.ndof)
    ax = arm.axial_index
    ne = arm.n_elements
    th = np.setdiff1d(np.flatnonzero(arm.fe_selection.sum(axis=0)), ax + 1)
    cx, cy = (0.0, 0.0) if link == 1 else (q[arm.index(1, -1, "x")], q[arm.index(1, -1, "y")])
    sel = ax if link == 1 else ax[ne:]
    v[sel], v[sel + 1] = -(q[sel + 1] - cy), q[sel] - cx
    v[th if link == 1 else th[th > arm.index(1, -1, "theta")]] = 1.0
    return v


def test_tangent_and_forces_are_exact_derivatives(loaded_arm):
    arm = build_corotational_arm(loaded_arm, 4)
    rng = np.random.default_rng(1)
    q = arm.configuration(0.4, 1.9) + rng.normal(size=arm.ndof) * 2e-2
    h = 1e-6
    E = np.eye(arm.ndof)
    fd_K = np.column_stack([(arm.internal_force(q + h * e) - arm.internal_force(q - h * e)) / (2 * h) for e in E])
    assert rel(arm.tangent(q), fd_K) < 1e-7
    fd_f = np.array([(arm.strain_energy(q + h * e) - arm.strain_energy(q - h * e)) / (2 * h) for e in E])
    assert rel(arm.internal_force(q), fd_f) < 1e-6
    # rigid motions cost nothing, at any angle: no strain energy, force, or damping
    q0 = arm.configuration(2.5, -1.2)
    EA = loaded_arm.link1.youngs_modulus * loaded_arm.link1.area
    assert abs(arm.strain_energy(q0)) < 1e-20 and np.abs(arm.internal_force(q0)).max() < 1e-14 * EA
    for w in (_rigid_rate(arm, q0, 1), _rigid_rate(arm, q0, 2)):
        assert np.abs(arm.damping_force(q0, 30.0 * w)).max() < 1e-12 * np.abs(arm.beams.Cd).max()
        assert np.abs(arm.damping_force(q0 + 1e-3 * w, 30.0 * w)).max() > 1e-6 * np.abs(arm.beams.Cd).max()


def test_outputs_keep_their_meaning(co50, loaded_arm):
    fe = build_fe_model(loaded_arm, mass="lumped")
    Cfe = fe.output_matrix(NAMES)
    q0 = co50.configuration()
    d = np.random.default_rng(5).normal(size=co50.ndof) * 1e-9
    y0, y1 = co50.outputs(q0), co50.outputs(q0 + d)
    np.testing.assert_allclose(np.array([y1[k] - y0[k] for k in NAMES]), Cfe @ (co50.fe_selection @ d),
                               rtol=1e-5, atol=1e-15)
    # a turned, bent, undeformed arm: motor angles, tip across the reference line, no deflection
    q = co50.configuration(0.7, -0.4)
    out = co50.outputs(q, reference_angle=0.7)
    L1, L2 = loaded_arm.link1.length, loaded_arm.link2.length
    assert out["theta1"] == pytest.approx(0.7) and out["alpha"] == pytest.approx(-0.4)
    assert out["tip"] == pytest.approx(L2 * np.sin(-0.4), rel=1e-12)
    assert abs(out["tip_deflection"]) < 1e-15 and abs(out["strain1"]) < 1e-15 and abs(out["strain2"]) < 1e-15
    np.testing.assert_allclose(out["tip_xy"], [L1 * np.cos(0.7) + L2 * np.cos(0.3), L1 * np.sin(0.7) + L2 * np.sin(0.3)])
    np.testing.assert_allclose(co50.node_positions(q)[1, -1], out["tip_xy"])
    # only the named outputs: the same numbers, the root strains left out unless named
    qd = q + np.random.default_rng(6).normal(size=co50.ndof) * 1e-3
    full = co50.outputs(qd, reference_angle=0.7)
    some = co50.outputs(qd, reference_angle=0.7, names=("theta1", "alpha", "tip_deflection", "strain2"))
    assert "strain1" not in some and abs(full["strain2"]) > 1e-6
    for k, v in some.items():
        np.testing.assert_array_equal(v, full[k])


def test_output_reader_reads_the_outputs_of_one_configuration(co50):
    """The sampled loop's reader: the floats of ``outputs`` for the names given, in their order,
    then the tip's x and y; a name that is not a scalar output is one clear error."""
    names = ("tip", "theta1", "strain2", "alpha", "tip_deflection", "tip_transverse", "theta2", "tip_x", "tip_y",
             "strain1")
    read = co50.output_reader(names)
    rng = np.random.default_rng(7)
    for theta1, alpha, ref in rng.uniform(-3.0, 3.0, (50, 3)):
        q = co50.configuration(theta1, alpha) + rng.normal(size=co50.ndof) * 1e-2
        full = co50.outputs(q, reference_angle=ref)
        assert read(q, ref) == (*[float(full[k]) for k in names], *full["tip_xy"].tolist())
    assert co50.output_reader(("alpha",))(q, ref) == (float(full["alpha"]), *full["tip_xy"].tolist())
    with pytest.raises(ValueError, match=r"^names: 'tip_xy' is not one of \('theta1', 'theta2'"):
        co50.output_reader(("theta1", "tip_xy"))


def test_configuration_and_node_positions_of_arrays(co50, loaded_arm):
    """Arrays of angles give the stacked configurations, stacked configurations their node
    positions: the numbers of one angle pair, one configuration at a time."""
    th, al = np.array([0.0, 0.7, -1.2]), np.array([0.3, -0.4, 0.0])
    Q = co50.configuration(th, al)
    P = co50.node_positions(Q)
    assert Q.shape == (3, co50.ndof) and P.shape == (3, 2, co50.n_elements + 1, 2)
    for i in range(3):
        np.testing.assert_array_equal(Q[i], co50.configuration(float(th[i]), float(al[i])))
        np.testing.assert_array_equal(P[i], co50.node_positions(Q[i]))
    L1, L2 = loaded_arm.link1.length, loaded_arm.link2.length
    np.testing.assert_allclose(P[1, 1, -1], [L1 * np.cos(0.7) + L2 * np.cos(0.3), L1 * np.sin(0.7) + L2 * np.sin(0.3)])
    np.testing.assert_array_equal(P[:, 0, 0], 0.0)
    assert co50.configuration(0.7, th).shape == (3, co50.ndof)


@pytest.mark.parametrize("n, p", [(302, 6), (40, 1), (5, 0), (4, 7), (30, 8), (60, 11)])    # 11: wider than _BAND
def test_banded_ldl_reconstructs_and_solves(n, p):
    from flexctl.dynamics import _corot_kernels as _k
    from flexctl.dynamics.corotational import _band_to_dense

    rng = np.random.default_rng(n + p)
    ab = rng.normal(size=(p + 1, n))
    ab[0] = np.where(rng.random(n) < 0.3, -1.0, 1.0) * (2.0 * (p + 1) + rng.random(n))   # indefinite, regular
    A = _band_to_dense(ab, min(p, n - 1)) if p < n else _band_to_dense(ab[:n], n - 1)
    L = np.empty((n, p + 1))
    kept = ab.copy()
    full = _k.envelope(np.maximum(np.arange(n) - p, 0), p)       # the whole band
    np.testing.assert_array_equal(full, np.minimum(p, n - 1 - np.arange(n)))
    assert _k.ldl_factor(ab, L, full)
    np.testing.assert_array_equal(ab, kept)                       # the assembled matrix is left as it is
    Lu = np.eye(n)
    for m in range(1, min(p, n - 1) + 1):
        Lu[np.arange(m, n), np.arange(n - m)] = L[:n - m, m]
    assert rel(Lu @ np.diag(L[:, 0]) @ Lu.T, A) < 1e-14
    b = rng.normal(size=n)
    x = b.copy()
    _k.ldl_solve(L, x, full)
    assert rel(A @ x, b) < 1e-13
    ab[0, n // 2] = 0.0                                          # a zero pivot is refused
    ab[1:, :] = 0.0
    assert not _k.ldl_factor(ab, L, full)


def test_arm_envelope_gives_the_full_band_factor_and_solution(co50):
    """The arm's banded matrices couple a node's three coordinates with its neighbours' only:
    the factor's columns reach 3, 4 and 5 rows down (6 at the joint), not the bandwidth 6,
    and factoring and solving within that envelope gives the full band's numbers exactly."""
    from flexctl.dynamics import _corot_kernels as _k

    b = co50.beams
    n, p = b.ndof, b.bandwidth
    env = b.envelope
    assert p == 6 and env.max() == 6
    np.testing.assert_array_equal(np.bincount(env), [1, 1, 1, 100, 99, 99, 1])
    np.testing.assert_array_equal(env[1:13], [5, 4, 3] * 4)       # link 1's nodes 1-4 (x, y, theta)
    rng = np.random.default_rng(3)
    q = co50.configuration(0.4, -0.3) + 1e-3 * rng.normal(size=n)
    ab = np.zeros((p + 1, n))
    ab[0] = b.mass
    _k.forces(q, q, b.dofs, b.fixed, b.fixed, b.l0, b.EA, b.EI, *b.damping_blocks, 2e-7, np.zeros(n), ab, True)
    full = np.minimum(p, n - 1 - np.arange(n))
    L_env, L_full = np.empty((n, p + 1)), np.empty((n, p + 1))
    assert _k.ldl_factor(ab, L_env, env) and _k.ldl_factor(ab, L_full, full)
    for j in range(n):                                            # outside the envelope: exact zeros
        assert not L_full[j, env[j] + 1:].any()
    L_env[np.arange(p + 1) > env[:, None]] = 0.0                   # entries the envelope's factor skips
    np.testing.assert_array_equal(L_env, L_full)
    x_env, x_full = rng.normal(size=n), None
    x_full = x_env.copy()
    _k.ldl_solve(L_env, x_env, env)
    _k.ldl_solve(L_full, x_full, full)
    np.testing.assert_array_equal(x_env, x_full)


def test_element_tangent_is_the_whole_sum_on_every_entry():
    """The element tangent written out on its rows' structure equals the full sum
    ``ka r r' + m2 b2' + m3 b3' + gN z z' + gM (r z' + z r')`` on all 36 entries exactly."""
    from flexctl.dynamics import _corot_kernels as _k

    rng = np.random.default_rng(5)
    r, b2, b3, m2, m3 = (np.empty(6) for _ in range(5))
    kt = np.empty((6, 6))
    for trial in range(200):
        u = rng.normal(size=6)
        if trial % 10 == 0:
            u[4] = u[1]                                            # a horizontal chord: s = 0
        ln, c, s, _, _, _ = _k._geometry(u, 0.9 * np.hypot(u[3] - u[0], u[4] - u[1]), r, b2, b3)
        z = np.array([s, -c, 0.0, -s, c, 0.0])
        ka, kb, gN, gM = 10.0 ** rng.uniform(-3, 9, size=4) * rng.choice([-1.0, 1.0], size=4)
        _k._element_tangent(ka, kb, gN, gM, r, b2, b3, z, m2, m3, kt)
        m2f, m3f = kb * (4.0 * b2 + 2.0 * b3), kb * (2.0 * b2 + 4.0 * b3)
        for a in range(6):
            for c_ in range(6):
                whole = (ka * r[a] * r[c_] + m2f[a] * b2[c_] + m3f[a] * b3[c_] + gN * z[a] * z[c_]
                         + gM * (r[a] * z[c_] + z[a] * r[c_]))
                assert kt[a, c_] == whole, (trial, a, c_)


# -- exact statics ---------------------------------------------------------------------------------

def _elastica_tip(phi_tip: float):
    """Closed-form cantilever elastica under a tip load perpendicular to the undeformed axis:
    (P L^2 / EI, x_tip / L, y_tip / L) for the tip rotation ``phi_tip`` (rad)."""
    m = (1.0 + np.sin(phi_tip)) / 2.0                     # k^2
    phi0 = np.arcsin(1.0 / np.sqrt(2.0 * m))
    Kd = ellipkinc(np.pi / 2, m) - ellipkinc(phi0, m)
    Ed = ellipeinc(np.pi / 2, m) - ellipeinc(phi0, m)
    return Kd**2, np.sqrt(2.0 * np.sin(phi_tip)) / Kd, 1.0 - 2.0 * Ed / Kd


def test_elastica_closed_form_is_the_quadrature():
    from scipy.integrate import quad

    phi = np.radians(70.0)
    p, x, y = _elastica_tip(phi)
    # arc length and tip by quadrature of ds = sqrt(EI / 2P) dphi / sqrt(sin phi_L - sin phi)
    g = lambda f: quad(lambda t: f(t) / np.sqrt(np.sin(phi) - np.sin(t)), 0, phi, limit=200)[0]  # noqa: E731
    s = np.sqrt(1.0 / (2.0 * p))
    assert s * g(lambda t: 1.0) == pytest.approx(1.0, rel=1e-8)
    assert s * g(np.cos) == pytest.approx(x, rel=1e-8)
    assert s * g(np.sin) == pytest.approx(y, rel=1e-8)


@pytest.mark.parametrize("tip_deg", [70.0])
def test_cantilever_tip_load_matches_the_elastica(seed_arm, tip_deg):
    link = seed_arm.link1
    L, EI = link.length, link.EI
    p, xL, yL = _elastica_tip(np.radians(tip_deg))
    P = p * EI / L**2
    errors = []
    for ne in (8, 16, 32):
        beam = cantilever(L, link.youngs_modulus * link.area, EI, link.mass_per_length, ne)
        load = np.zeros(beam.ndof)
        load[-2] = P
        q = beam.static_equilibrium(load, straight_configuration(ne, L), increments=8)
        errors.append(np.hypot(q[-3] / L - xL, q[-2] / L - yL))
        if ne == 32:
            assert np.degrees(q[-1]) == pytest.approx(tip_deg, abs=0.1)
    assert errors[-1] < 5e-3                               # tip within 0.5 % of L
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0   # converging ~ h^2


def test_end_moment_bends_a_circular_arc_up_to_a_half_circle(seed_arm):
    link = seed_arm.link2
    L, EI, ne = link.length, link.EI, 20
    beam = cantilever(L, link.youngs_modulus * link.area, EI, link.mass_per_length, ne)
    errs = []
    for frac in (0.5, 1.0):
        M = frac * np.pi * EI / L                          # curvature M/EI: the tip turns by frac * pi
        load = np.zeros(beam.ndof)
        load[-1] = M
        q = beam.static_equilibrium(load, straight_configuration(ne, L), increments=10)
        kappa, le = M / EI, L / ne
        # exact for the discretization: every node rotation kappa s, chords of length le on the arc
        np.testing.assert_allclose(q[2::3], kappa * le * np.arange(1, ne + 1), rtol=1e-9)
        phis = kappa * le * (np.arange(ne) + 0.5)
        nodes = np.cumsum(np.column_stack([np.cos(phis), np.sin(phis)]) * le, axis=0)
        np.testing.assert_allclose(q[0::3], nodes[:, 0], atol=1e-9 * L)
        np.testing.assert_allclose(q[1::3], nodes[:, 1], atol=1e-9 * L)
        R = 1.0 / kappa
        errs.append(np.hypot(q[-3] - R * np.sin(kappa * L), q[-2] - R * (1 - np.cos(kappa * L))) / L)
    assert q[-1] == pytest.approx(np.pi, rel=1e-9)           # half circle: the tip points back
    assert errs[-1] < 1e-3                                    # on the continuous arc to O(le^2)


# -- the spin-up beam (Kane, Ryan and Banerjee 1987) ---------------------------------------------------

KANE = dict(L=10.0, E=7e10, rho=3000.0, A=4e-4, I=2e-7, Ts=15.0, Om=6.0)


def kane_angle(t):
    """Prescribed hub angle (rad), rate and acceleration of the spin-up maneuver."""
    Ts, Om = KANE["Ts"], KANE["Om"]
    t = np.asarray(t, float)
    w = 2 * np.pi / Ts
    up = t < Ts
    th = np.where(up, Om / Ts * (t**2 / 2 + (Ts / (2 * np.pi))**2 * (np.cos(w * t) - 1)), Om * t - Om * Ts / 2)
    om = np.where(up, Om / Ts * (t - np.sin(w * t) / w), Om)
    al = np.where(up, Om / Ts * (1 - np.cos(w * t)), 0.0)
    return th, om, al


def kane_exact(ne: int, dt: float, T: float):
    """Tip deflection across the hub's rotating axis (m) of the co-rotational beam, root
    rotation prescribed."""
    k = KANE
    beam = cantilever(k["L"], k["E"] * k["A"], k["E"] * k["I"], k["rho"] * k["A"], ne)
    integ = CorotationalAlpha(beam, dt, 1.0, tol=1e-10)
    integ.reset(straight_configuration(ne, k["L"]), np.zeros(beam.ndof))
    n = int(round(T / dt))
    w = np.empty(n + 1)
    w[0] = 0.0
    for j in range(1, n + 1):
        th = float(kane_angle(j * dt)[0])
        integ.fixed[0, 2] = th
        assert integ.step(np.zeros(beam.ndof))
        x, y = integ.q[-3], integ.q[-2]
        w[j] = -np.sin(th) * x + np.cos(th) * y
    return np.arange(n + 1) * dt, w


def kane_floating_frame(ne: int, t_eval):
    """The linear-strain floating-frame model of the same beam (clamped in the hub frame, lumped
    masses at the undeformed abscissae, strain energy of the Hermite elements in that frame):
    m (w'' - Omega^2 w + Omega' x) + K w = 0; tip w (m)."""
    k = KANE
    le = k["L"] / ne
    ke = element_stiffness(k["E"] * k["I"], le)
    me = np.diag(element_mass(k["rho"] * k["A"], le, "lumped"))
    n = 2 * ne + 2
    Kf, mf = np.zeros((n, n)), np.zeros(n)
    for e in range(ne):
        Kf[2 * e:2 * e + 4, 2 * e:2 * e + 4] += ke
        mf[2 * e:2 * e + 4] += me
    K, m = Kf[2:, 2:], mf[2:]
    x = np.repeat(np.arange(1, ne + 1) * le, 2)
    w_rows = np.arange(n - 2) % 2 == 0
    load = -m * np.where(w_rows, x, 1.0)                   # w rows: -m x Omega'; psi rows: -J Omega'
    # average-acceleration Newmark, the textbook scheme, on this linear time-varying system
    dt = t_eval[1] - t_eval[0]
    q, v = np.zeros(n - 2), np.zeros(n - 2)
    a = np.zeros(n - 2)
    out = [0.0]
    for t in t_eval[1:]:
        _, om, al = kane_angle(t)
        Kt = K - np.diag(np.where(w_rows, m * om**2, 0.0))
        qp = q + dt * v + 0.25 * dt**2 * a
        a_new = np.linalg.solve(np.diag(m) + 0.25 * dt**2 * Kt, load * al - Kt @ qp)
        v = v + 0.5 * dt * (a + a_new)
        q, a = qp + 0.25 * dt**2 * a_new, a_new
        out.append(q[-2])
    return np.array(out)


def test_kane_spin_up_linear_strain_diverges_exact_stays_bounded():
    t, w = kane_exact(8, 5e-3, 20.0)
    ts, w_s = t, w
    w_ff = kane_floating_frame(8, t)
    # slow start: both models agree while the spin is far below the first frequency
    early = ts <= 2.0
    assert np.abs(w_s[early] - w_ff[early]).max() < 2e-3 * np.abs(w_s[early]).max()
    # the exact beam lags the accelerating hub (peak near mid spin-up) and comes back: centrifugal
    # stiffening keeps it within L/10, and within 1 cm of the spinning axis at 6 rad/s
    assert np.all(w[(t > 1.0) & (t < 12.0)] < 0.0)
    assert 0.3 < np.abs(w).max() < 1.0 and 5.0 < t[np.argmax(np.abs(w))] < 9.0
    assert np.abs(w[t > 15.0]).max() < 0.01
    # the linear-strain floating-frame beam feels the centrifugal softening but not the
    # stiffening: it diverges once the spin exceeds its first frequency (3.8 rad/s)
    assert np.abs(w_ff[ts >= 10.0]).min() > 10.0
    assert np.abs(w_ff[-1]) > 1e6


@pytest.mark.slow
def test_kane_spin_up_exact_converges_in_mesh_and_step():
    t, w_ref = kane_exact(32, 1e-3, 20.0)
    t2, w = kane_exact(8, 5e-3, 20.0)
    ref_on = np.interp(t2, t, w_ref)
    assert np.abs(w - ref_on).max() < 0.05 * np.abs(w_ref).max()


# -- energy balance --------------------------------------------------------------------------------

def _spinning_start(arm: CorotationalArm, rates=(8.0, -25.0)):
    """The straight arm turning rigidly: link 1 at rates[0], link 2 at rates[0] + rates[1] (rad/s)."""
    q0 = arm.configuration()
    return q0, rates[0] * _rigid_rate(arm, q0, 1) + rates[1] * _rigid_rate(arm, q0, 2)


def _zero(t, q, v):
    return np.zeros(2)


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_energy_conserved_in_a_large_fast_free_motion(seed_arm, mass):
    arm = build_corotational_arm(seed_arm, 6, zeta=0.0, mass=mass)
    q0, v0 = _spinning_start(arm, (15.0, -40.0))
    drift, mom = [], []
    for dt in (2e-4, 1e-4):
        r = simulate_exact(arm, q0, v0, _zero, 0.3, dt, rho_inf=1.0, tol=1e-12)
        assert r.completed
        drift.append(np.abs(r.energy / r.energy[0] - 1).max())
        mom.append(np.abs(r.angular_momentum / r.angular_momentum[0] - 1).max())
    out = arm.outputs(r.q)
    assert np.abs(out["tip_deflection"]).max() > 0.15 * seed_arm.link2.length     # large elastic motion
    assert drift[1] < 1e-4 and drift[0] / drift[1] > 3.0              # second order
    # no torque: the angular momentum about joint 1 is conserved, to the same order
    assert mom[1] < 1e-4 and mom[0] / mom[1] > 3.0


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_work_of_the_motor_torques_is_the_energy_change(seed_arm, mass):
    arm = build_corotational_arm(seed_arm, 6, zeta=0.0, mass=mass)

    def tau(t, q, v):
        return np.array([0.3 * np.sin(2 * np.pi * t / 0.4), -0.2 * np.sin(2 * np.pi * t / 0.3)])

    mismatch = []
    for dt in (2e-4, 1e-4):
        r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), tau, 0.4, dt, rho_inf=1.0, tol=1e-12)
        assert r.completed
        f = r.tau @ arm.F.T                                       # f[k] acts at the end of step k
        f_prev = np.vstack([np.zeros(arm.ndof), f[:-1]])
        dq = np.diff(r.q, axis=0)
        work = np.concatenate([[0.0], np.cumsum(np.einsum("ki,ki->k", 0.5 * (f_prev[:-1] + f[:-1]), dq))])
        dE = r.energy - r.energy[0]
        mismatch.append(np.abs(dE - work).max() / np.abs(work).max())
    assert np.abs(work).max() > 0.1 and np.abs(r.outputs if False else arm.outputs(r.q)["alpha"]).max() > 0.5
    assert mismatch[1] < 1e-4
    assert mismatch[0] / mismatch[1] > 3.0


@pytest.mark.parametrize("mass", ["lumped", "consistent"])
def test_integrator_energy_is_the_arms(seed_arm, mass):
    # the energy the step test compares is T + U of the arm, at a deformed moving state
    arm = build_corotational_arm(seed_arm, 6, mass=mass)
    q, v = _spinning_start(arm, (15.0, -40.0))
    rng = np.random.default_rng(3)
    q = q + 1e-3 * rng.standard_normal(arm.ndof)
    integ = integrator_for(arm, 5e-4, 0.9)
    assert integ.energy(q, v) == pytest.approx(arm.energy(q, v), rel=1e-13)
    assert arm.strain_energy(q) > 1e-3 * arm.energy(q, v)
    with pytest.raises(ValueError, match="energy_tol=-1.0"):
        integrator_for(arm, 5e-4, 0.9, energy_tol=-1.0)


def test_step_takes_any_torque_form_and_keeps_earlier_states(seed_arm):
    # a list, an int array and a strided view give the same step to the bit as a contiguous
    # float array; a state read before a step is not overwritten by it; a wrong input count is refused
    arm = build_corotational_arm(seed_arm, 4)
    q0 = arm.configuration(0.3, -0.2)
    runs = []
    for tau in ([2, -1], np.array([2, -1]), np.array([[2.0, 0.0], [-1.0, 0.0]])[:, 0], np.array([2.0, -1.0])):
        integ = integrator_for(arm, 5e-4, 0.9)
        integ.reset(q0, np.zeros(arm.ndof))
        first = integ.q
        kept = first.copy()
        for _ in range(3):
            assert integ.step(tau)
        assert np.array_equal(first, kept) and not np.array_equal(integ.q, kept)
        runs.append(np.concatenate([integ.q, integ.v]))
    assert all(np.array_equal(r, runs[-1]) for r in runs)
    assert integ.iterations >= 3 and integ.factorizations >= 3 and integ.steps == 3
    with pytest.raises(ValueError, match="3 inputs; expected 2"):
        integ.step([1.0, 0.0, 0.0])


# -- linear limit and large motions --------------------------------------------------------------

def test_small_torques_give_the_linear_plant(seed_arm):
    """A 1e-5 N m pulse: the exact plant and the linear FE plant (the chord model's
    linearization, same integrator and step) agree to 1e-3 of the response."""
    co = build_corotational_arm(seed_arm, 6)
    lin = build_nonlinear_arm(seed_arm, 6, frame="chord").linearized()
    dt, T = 5e-4, 0.2
    n = int(round(T / dt))
    rel_err = []
    for amp in (1e-5, 1e-4):
        fn = pulse_torque((amp, -0.5 * amp), 0.1)
        r = simulate_exact(co, co.configuration(), np.zeros(co.ndof), fn, T, dt, rho_inf=0.9)
        g = GeneralizedAlpha(lin, dt, 0.9)
        g.reset(np.zeros(lin.ndof), np.zeros(lin.ndof))
        Q = [np.zeros(lin.ndof)]
        for k in range(n):
            assert g.step(fn(k * dt, None, None))
            Q.append(g.q)
        y_lin = lin.arm.outputs(np.array(Q))
        y = co.outputs(r.q)
        rel_err.append(max(rel(y[k], y_lin[k]) for k in ("tip", "theta1", "alpha", "tip_deflection", "strain1")))
    assert rel_err[0] < 1e-3
    assert rel_err[1] > 3.0 * rel_err[0]                       # the difference is the nonlinearity (~ amplitude)


def test_no_guard_stops_a_violent_run_and_failures_are_reported_cleanly(seed_arm):
    arm = build_corotational_arm(seed_arm, 4)
    # 1e4 N m (10^4 times the limit): the arm whirls, every state is integrated
    r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), lambda t, q, v: np.array([1e4, 0.0]), 0.2, 5e-4)
    assert r.completed and not r.diverged and np.all(np.isfinite(r.q))
    assert np.abs(r.qd[:, 0]).max() > 100.0
    # a non-finite input stops the run with a message, the history up to it intact
    bad = lambda t, q, v: np.array([np.nan if t >= 0.01 else 0.01, 0.0])          # noqa: E731
    r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), bad, 0.1, 5e-4)
    assert not r.completed and r.diverged and "not finite" in r.message
    assert r.t[-1] == pytest.approx(0.01) and np.all(np.isfinite(r.q))


def _fast_move(arm, params, duration, T, rho_inf=0.9):
    traj = minimum_jerk([0.0, 0.0], [np.pi / 2, 0.0], duration)
    fn = feedforward_torque(RigidArm.from_params(params, arm.n_elements), traj)
    return simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), fn, T, 5e-4, rho_inf=rho_inf)


def test_half_second_move_runs_to_the_end_coarse_mesh(seed_arm):
    arm = build_corotational_arm(seed_arm, 10)
    r = _fast_move(arm, seed_arm, 0.5, 0.6)
    assert r.completed, r.message
    root = np.abs(arm.outputs(r.q)["strain1"]).max() / (seed_arm.link1.thickness / 2)
    assert root * seed_arm.link1.length > 0.5                    # curvature x length: large rotations in link 1


def _work(arm, r):
    """Work of the held torques from the start, per step end (J)."""
    dW = np.einsum("ij,ij->i", r.tau[:-1] @ arm.F.T, np.diff(r.q, axis=0))
    return np.concatenate([[0.0], np.cumsum(dW)])


@pytest.mark.slow
def test_half_second_move_runs_to_the_end(seed_arm):
    # the verification's integrator settings (rho_inf = 0.9, dt = 5e-4 s): after the move the
    # links are curled and whip; the steps that would create energy are reduced
    arm = build_corotational_arm(seed_arm)
    r = _fast_move(arm, seed_arm, 0.5, 1.0)
    assert r.completed and not r.diverged, r.message
    assert r.halved_steps > 0
    # a passive arm never holds more energy than its motors did work on it
    assert np.max(r.energy - _work(arm, r)) <= 1e-9 * r.energy.max()
    assert r.energy[-1] < 0.5 * r.energy.max()                  # and the damping takes energy out
    # without the energy test the same run gains energy on steps without torque until Newton fails
    integ = integrator_for(arm, 5e-4, 0.9, energy_tol=np.inf)
    integ.reset(arm.configuration(), np.zeros(arm.ndof))
    k = 0
    while k < 2000 and integ.step(r.tau[k]):
        k += 1
    assert 0.55 < (k + 1) * 5e-4 < 0.65
    assert integ.energy(integ.q, integ.v) > 2.0 * r.energy.max()


@pytest.mark.slow
def test_half_second_move_converges_with_the_step(seed_arm):
    # the smooth feed-forward at each step end (so that the input does not change with the
    # step): the tip deflection over the move at dt = 5e-4 s and three halvings.  After the
    # move the free motion is chaotic (docs/theory/corotational.md): no step converges there.
    arm = build_corotational_arm(seed_arm)
    traj = minimum_jerk([0.0, 0.0], [np.pi / 2, 0.0], 0.5)
    ff = feedforward_torque(RigidArm.from_params(seed_arm, arm.n_elements), traj)
    tips = []
    for j in range(4):
        dt = 5e-4 / 2 ** j
        r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), lambda t, q, v, dt=dt: ff(t + dt, q, v),
                           0.5, dt, rho_inf=0.9)
        assert r.completed, r.message
        tips.append(r.tip_deflection[::2 ** j])
    d = [np.abs(a - b).max() for a, b in zip(tips, tips[1:])]
    peak = np.abs(tips[-1]).max()
    assert peak > 0.3                                           # 0.44 m links: the move curls them
    # second order once the step resolves the modes the move excites: the ratio of successive
    # differences rises towards 4 (2.75, 3.30 here; 3.92 at the next halving)
    assert d[0] / d[1] > 2.5 and d[1] / d[2] > 3.0
    assert d[2] < 0.01 * peak


def test_model_choice_and_harness_default(seed_arm):
    from flexctl.verification import harness

    assert harness.NONLINEAR_MODEL == "corotational"
    assert isinstance(build_plant(seed_arm, "corotational", 2), CorotationalArm)
    assert build_plant(seed_arm, "floating-frame-chord", 2).frame == "chord"
    with pytest.raises(ValueError, match="model='exact'"):
        build_plant(seed_arm, "exact", 2)


_COUNTERS = ("t", "steps", "iterations", "factorizations", "halved_steps", "substeps", "energy_rejections")


def _advance_and_step(a, b, m, blocks):
    """Drive ``a`` by ``advance(tau, m)`` and ``b`` by ``m`` calls of ``step(tau)`` over ``blocks``
    of (tau, prescribed support slots or None); both must end in the same state, bit for bit."""
    for tau, support in blocks:
        for integ in (a, b):
            if support is not None:
                integ.fixed[0, 2] = support
        ok_a = a.advance(tau, m)
        ok_b = True
        for _ in range(m):
            if not b.step(tau):
                ok_b = False
                break
        assert ok_a == ok_b
        if not ok_a:
            break
    assert [getattr(a, n) for n in _COUNTERS] == [getattr(b, n) for n in _COUNTERS]
    np.testing.assert_array_equal(a._x, b._x)
    assert a._E == b._E


def test_advance_gives_the_numbers_of_repeated_steps(seed_arm):
    # the fast move on the coarse mesh reduces steps that fail or create energy: advance hands
    # those to step and runs the others in its compiled loop, with the same numbers
    arm = build_corotational_arm(seed_arm, 10)
    r = _fast_move(arm, seed_arm, 0.5, 0.6)
    a, b = (integrator_for(arm, 5e-4, 0.9) for _ in range(2))
    for integ in (a, b):
        integ.reset(arm.configuration(), np.zeros(arm.ndof))
    _advance_and_step(a, b, 4, [(r.tau[j], None) for j in range(0, len(r.tau) - 4, 4)])
    assert a.halved_steps > 0 and a.energy_rejections > 0 and a.steps == 1200


def test_advance_with_a_prescribed_support_motion():
    # the root rotation of the spin-up beam set before each block: the block's first step moves
    # the support (no energy test), the next ones need the energy at their start
    k = KANE
    beam = cantilever(k["L"], k["E"] * k["A"], k["E"] * k["I"], k["rho"] * k["A"], 8)
    a, b = (CorotationalAlpha(beam, 1e-3, 0.9) for _ in range(2))
    for integ in (a, b):
        integ.reset(straight_configuration(8, k["L"]), np.zeros(beam.ndof))
    blocks = [(np.zeros(beam.ndof), float(kane_angle(4e-3 * j)[0])) for j in range(1, 200)]
    _advance_and_step(a, b, 4, blocks)
    assert a.steps == 796


def test_an_element_with_two_slots_on_one_coordinate_is_refused():
    """Each element's tangent entry is assembled once at its coordinates' position, which is the
    whole entry only when the element's slots are distinct coordinates: a system that shares one
    between two slots of an element is refused in one line, naming the element."""
    from dataclasses import replace

    from flexctl.dynamics.corotational import BeamSystem

    beam = cantilever(0.4, 1e5, 1.0, 0.1, 3)
    assert isinstance(beam, BeamSystem)
    dofs = beam.dofs.copy()
    dofs[1, 5] = dofs[1, 3]
    with pytest.raises(ValueError, match=r"^dofs: element 1 has slots \[.*\] of which two are one coordinate; "):
        replace(beam, dofs=dofs)


def test_the_tangent_does_not_depend_on_the_coordinates_numbering():
    """The cantilever with its coordinates numbered backwards (every element's slots descending, so
    the tangent's upper-triangle entries take the element's transposed entries): the same dense
    tangent and internal force, permuted, to rounding (the element matrix is symmetric in exact
    arithmetic, its two triangles sum the same products in another grouping)."""
    from dataclasses import replace

    beam = cantilever(0.4, 2e5, 1.5, 0.1, 5)
    n = beam.ndof
    back = n - 1 - np.arange(n)                                    # new index of each coordinate
    dofs = np.where(beam.dofs >= 0, back[np.maximum(beam.dofs, 0)], -1)
    rev = replace(beam, dofs=dofs, mass=beam.mass[::-1].copy(), F=beam.F[::-1].copy())
    assert (np.diff(rev.dofs[1], axis=0) < 0).all() and rev.bandwidth == beam.bandwidth
    q = straight_configuration(5, 0.4) + 1e-2 * np.random.default_rng(7).normal(size=n)
    K, Kr = beam.tangent(q), rev.tangent(q[::-1].copy())
    np.testing.assert_allclose(Kr[::-1, ::-1], K, rtol=0, atol=1e-14 * np.abs(K).max())
    np.testing.assert_allclose(rev.internal_force(q[::-1].copy())[::-1], beam.internal_force(q), rtol=1e-13)
