"""The MPC controller (flexctl.synthesis.mpc) on the seed arm's 12-state model."""
import control
import numpy as np
import pytest

from flexctl.exceptions import DesignError
from flexctl.synthesis.mpc import SCHEMA, mpc_controller, solve_time_statistics
from flexctl.synthesis.mpc_qp import QPResult
from flexctl._validate import read_table

OUTPUTS = ("theta1", "theta2", "alpha", "tip", "tip_deflection")
MEAS = ("theta1", "theta2", "tip_deflection")
DT = 0.005
LIMIT = (1.0, 0.5)


@pytest.fixture(scope="module")
def design(seed_modal):
    from flexctl.plant import full_plant

    return full_plant(seed_modal, OUTPUTS, modes=range(6))


def settings(**kw):
    return read_table(kw, SCHEMA, file="<test>", prefix="mpc")


def make(design, **kw):
    return mpc_controller(design, MEAS, settings(**kw), DT, LIMIT, (1e-5, 1e-5, 1e-5))


def zoh(design):
    Gd = control.sample_system(design, DT, method="zoh")
    labels = list(design.output_labels)
    Cm = np.asarray(Gd.C)[[labels.index(o) for o in MEAS]]
    return np.asarray(Gd.A), np.asarray(Gd.B), Cm


def simulate(ctrl, design, n, x0=None, d=np.zeros(2), tau_ff=None, known_x0=True):
    """Closed loop on the ZOH design model; returns outputs (n, 3) and corrections (n, 2).

    The state is the deviation from the rigid motion: a feed-forward ``tau_ff`` (consistent with
    that motion) drives only the flexible states.  ``known_x0``: the estimator starts at the true
    initial state (else at zero).
    """
    A, B, Cm = zoh(design)
    Bf = B.copy()
    Bf[:4] = 0.0                                     # two rigid modes: 4 states
    x = np.zeros(A.shape[0]) if x0 is None else x0.copy()
    rt = ctrl.runtime()
    if known_x0:
        rt.xe[:A.shape[0]] = x
    Y, U = [], []
    for k in range(n):
        y = Cm @ x
        if tau_ff is not None:
            rt.set_feedforward(tau_ff[k:k + rt.N])
        u = rt.step(y, np.zeros(3))
        x = A @ x + B @ (u + d) + (Bf @ tau_ff[k] if tau_ff is not None else 0.0)
        Y.append(y)
        U.append(u)
    return np.array(Y), np.array(U), rt


@pytest.mark.parametrize("offset_free", [False, True])
def test_unconstrained_runtime_equals_its_linear_equivalent(design, offset_free):
    ctrl = make(design, horizon=20, offset_free=offset_free)
    K = ctrl.factory.linear_equivalent
    rt = ctrl.runtime()
    rng = np.random.default_rng(0)
    xk = np.zeros(K.nstates)
    for _ in range(60):
        y = 1e-4 * rng.standard_normal(3)          # small: no bound is reached
        e = -y
        u_lin = np.asarray(K.C) @ xk + np.asarray(K.D) @ e
        xk = np.asarray(K.A) @ xk + np.asarray(K.B) @ e
        u = rt.step(y, np.zeros(3))
        np.testing.assert_allclose(u, u_lin, atol=1e-9 * max(1.0, np.max(np.abs(u_lin))))
    assert rt.statistics()["bound_active_steps"] == 0
    # the unconstrained loop on the design model is stable
    assert np.max(np.abs(ctrl.info["closed_loop_poles"])) < 1.0


def test_total_torque_bounds_hold_with_feed_forward(design):
    ctrl = make(design, horizon=40)
    n = 300
    t = np.arange(n + 40) * DT
    tau_ff = np.column_stack([0.5 * np.sin(2 * np.pi * t), 0.25 * np.cos(3 * np.pi * t)])
    x0 = np.zeros(design.nstates)
    x0[1], x0[3] = 1.5, -1.5                         # rigid-mode rate errors (~10 rad/s): the bounds bind
    Y, U, rt = simulate(ctrl, design, n, x0=x0, tau_ff=tau_ff)
    total = U + tau_ff[:n]
    assert np.all(np.abs(total) <= np.asarray(LIMIT) + 1e-12)
    st = rt.statistics()
    assert st["bound_active_steps"] > 10 and st["failures"] == 0
    assert np.max(np.abs(Y[-50:, :2])) < 0.5 * np.max(np.abs(Y[:, :2]))   # and it still regulates
    assert np.max(np.abs(U[-50:])) < np.max(np.abs(U))


@pytest.mark.parametrize("offset_free", [True, False])
def test_offset_free_model_removes_a_steady_torque_offset(design, offset_free):
    ctrl = make(design, offset_free=offset_free, horizon=10)
    d = np.array([0.05, -0.02])                       # constant torque disturbance (N m)
    Y, U, rt = simulate(ctrl, design, 2000, d=d)
    # steady state of the linear loop (no bound is active): plant + linear equivalent
    A, B, Cm = zoh(design)
    K = ctrl.factory.linear_equivalent
    Ak, Bk, Ck, Dk = (np.asarray(v) for v in (K.A, K.B, K.C, K.D))
    Acl = np.block([[A - B @ Dk @ Cm, B @ Ck], [-Bk @ Cm, Ak]])
    Bcl = np.vstack([B, np.zeros((Ak.shape[0], 2))])
    xs = np.linalg.solve(np.eye(Acl.shape[0]) - Acl, Bcl @ d)
    y_ss = Cm @ xs[:A.shape[0]]
    # the slowest closed-loop pole (|z| ~ 0.9991: a lightly damped plant zero the Kalman filter
    # converges to) leaves a known fraction of the transient after 10 s
    decay = np.max(np.abs(ctrl.info["closed_loop_poles"])) ** 2000
    assert np.max(np.abs(Y[-1] - y_ss)) < 2 * decay * np.max(np.abs(Y))
    if offset_free:
        assert np.max(np.abs(y_ss)) < 1e-10                 # closed form: no offset
        np.testing.assert_allclose(U[-1], -d, atol=1e-2 * np.max(np.abs(d)))   # u cancels d
    else:
        assert np.max(np.abs(y_ss[:2])) > 1e-2              # a large joint offset remains


class _FailingQP:
    """Wraps a ParametricQP; the solves listed in ``fail`` report failure."""

    def __init__(self, qp, fail):
        self.qp, self.fail, self.k = qp, set(fail), 0
        self.problem, self.K, self.solver, self.formulation = qp.problem, qp.K, qp.solver, qp.formulation

    def reset(self):
        self.qp.reset()
        self.k = 0

    def solve(self, *args, **kw):
        res = self.qp.solve(*args, **kw)
        self.k += 1
        if self.k - 1 in self.fail:
            return QPResult(u=np.full_like(res.u, np.nan), slack=res.slack, cost=np.nan, success=False,
                            status="forced failure", iterations=None, solve_time=res.solve_time)
        return res


def test_failed_solves_fall_back_to_the_shifted_plan_then_lqr(design):
    ctrl = make(design, horizon=5, offset_free=False)
    f = ctrl.factory
    inner = f()
    plans = []
    orig = inner.qp.solve

    def spy(*a, **kw):
        r = orig(*a, **kw)
        plans.append(r.u.copy())
        return r

    inner.qp.solve = spy
    inner.qp = _FailingQP(inner.qp, fail={0, 3, 4, 5, 6, 7, 8, 9})
    inner.reset()
    rng = np.random.default_rng(2)
    us = []
    for k in range(10):
        us.append(inner.step(1e-4 * rng.standard_normal(3), np.zeros(3)))
    st = inner.statistics()
    assert st["failures"] == 8
    # step 0: no plan yet -> LQR; steps 3..6: shifted plan of step 2 (ages 1..4); 7..9: LQR (plan too old)
    assert st["fallbacks"] == {"shifted_plan": 4, "lqr": 4}
    for k, age in zip(range(3, 7), range(1, 5)):
        np.testing.assert_allclose(us[k], plans[2][age], atol=1e-12)
    assert st["statuses"]["forced failure"] == 8


def test_solve_time_statistics():
    st = solve_time_statistics(np.arange(1, 101) * 1e-5, 0.005)
    assert st["median_s"] == pytest.approx(50.5e-5)
    assert st["max_s"] == pytest.approx(1e-3) and st["max_fraction"] == pytest.approx(0.2)
    assert st["p99_s"] == pytest.approx(np.percentile(np.arange(1, 101) * 1e-5, 99))


def test_soft_tip_limit_reduces_the_deflection_peak(design):
    x0 = np.zeros(design.nstates)
    x0[0] = 0.002                                         # rigid error: the correction excites vibration
    ctrl = make(design, q_tip_deflection=0.0)
    Y, _, _ = simulate(ctrl, design, 100, x0=x0)
    free_peak = np.max(np.abs(Y[:, 2]))
    lim = 0.3 * free_peak
    ctrl = make(design, tip_deflection_limit=lim, q_tip_deflection=0.0)
    Y, _, rt = simulate(ctrl, design, 100, x0=x0)
    st = rt.statistics()
    # feasible on the exact model: the exact penalty holds the bound with zero slack
    assert st["failures"] == 0 and st["max_slack"] < 1e-9
    assert np.max(np.abs(Y[:, 2])) <= lim * (1 + 1e-6)
    assert np.max(np.abs(Y[:, 2])) >= 0.99 * lim              # and it is active


def test_bad_settings_are_design_errors(design):
    with pytest.raises(DesignError, match="mpc.solver"):
        settings(solver="gurobi")
    with pytest.raises(DesignError, match="mpc.solver"):
        make(design, solver="hpipm", formulation="condensed")
    with pytest.raises(DesignError, match="mpc.r"):
        make(design, r=[1.0, 2.0, 3.0])
    with pytest.raises(DesignError, match="mpc.horizon"):
        settings(horizon=0)


@pytest.mark.parametrize("preview", [True, False])
def test_feedforward_preview_makes_the_estimator_exact_on_the_model(design, preview):
    # noiseless model whose flexible states are driven by the feed-forward: with the preview the
    # Kalman prediction includes that excitation, so the estimate equals the state (zero innovation)
    ctrl = make(design, feedforward_preview=preview, offset_free=False)
    A, B, Cm = zoh(design)
    Bf = B.copy()
    Bf[:4] = 0.0
    t = np.arange(200) * DT
    tau_ff = np.column_stack([0.3 * np.sin(2 * np.pi * t), 0.1 * np.sin(3 * np.pi * t)])
    rt = ctrl.runtime()
    x = np.zeros(A.shape[0])
    err = 0.0
    for k in range(150):
        rt.set_feedforward(tau_ff[k:k + rt.N])
        u = rt.step(Cm @ x, np.zeros(3))
        x = A @ x + B @ u + Bf @ tau_ff[k]
        err = max(err, np.max(np.abs(rt.xe[:A.shape[0]] - x)))
    if preview:
        assert err < 1e-9 * max(1.0, np.max(np.abs(x)))
    else:
        assert err > 1e-4


def test_feedforward_disturbance_runtime_equals_its_linear_equivalent(design):
    # the d_f states live in the prediction model, so the unconstrained MPC stays an LTI controller
    ctrl = make(design, horizon=20, feedforward_disturbance=1e-2, offset_free=True)
    assert ctrl.info["order"] == 12 + 2 + 2 + 2          # x, d_f, d, u_prev
    a_f = np.exp(-2 * np.pi * 1.0 * DT)
    A_pred = ctrl.factory.problem.A
    np.testing.assert_allclose(A_pred[12:, 12:], a_f * np.eye(2), rtol=1e-14)
    A, B, _ = zoh(design)
    np.testing.assert_allclose(A_pred[4:12, 12:], B[4:], rtol=1e-12)   # flexible rows of the ZOH input
    np.testing.assert_array_equal(A_pred[:4, 12:], 0.0)
    K = ctrl.factory.linear_equivalent
    rt = ctrl.runtime()
    rng = np.random.default_rng(1)
    xk = np.zeros(K.nstates)
    for _ in range(60):
        y = 1e-4 * rng.standard_normal(3)
        u_lin = np.asarray(K.C) @ xk - np.asarray(K.D) @ y
        xk = np.asarray(K.A) @ xk - np.asarray(K.B) @ y
        u = rt.step(y, np.zeros(3))
        np.testing.assert_allclose(u, u_lin, atol=1e-9 * max(1.0, np.max(np.abs(u_lin))))
    assert np.max(np.abs(ctrl.info["closed_loop_poles"])) < 1.0


def test_feedforward_disturbance_is_estimated_on_the_model(design):
    # noiseless model driven by an unknown flexible-state torque that follows the disturbance model
    # exactly (d+ = a_f d): the filter tracks it (slowly: the lightly damped modes' filter poles are
    # at |z| ~ 0.998) and the state estimate is far better than without the d_f states
    bw = 0.05
    a_f = np.exp(-2 * np.pi * bw * DT)
    A, B, Cm = zoh(design)
    Bf = B.copy()
    Bf[:4] = 0.0
    errs = {}
    for q in (1.0, 0.0):
        ctrl = make(design, feedforward_disturbance=q, feedforward_bandwidth_hz=bw, offset_free=False,
                    measurement_noise=[1e-4])
        rt = ctrl.runtime()
        x, d = np.zeros(12), np.array([0.05, 0.02])
        for _ in range(3000):
            u = rt.step(Cm @ x, np.zeros(3))
            x = A @ x + B @ u + Bf @ d
            d = a_f * d
        errs[q] = np.max(np.abs(rt.xe[:12] - x)) / np.max(np.abs(x))
        assert np.max(np.abs(ctrl.info["estimator_poles"])) < 1.0     # d_f detectable
        if q:
            np.testing.assert_allclose(rt.xe[12:14], d, rtol=0.5)       # slow flexible-mode filter
    assert errs[1.0] < 0.3 * errs[0.0]


def _reference_loop(rt, design, n, x0, tau_ff):
    """The MPC's step written out directly from its QP data (``qp.data()``), solved by a conic of its own
    built with the same sparsity, solver and options and called with the whole argument dict every
    sample; the same closed loop as :func:`simulate`.  Returns the corrections (n, nu)."""
    import casadi as ca

    qp = rt.qp
    d = qp.data()
    conic = ca.conic("reference", qp.solver, {"h": d.H.sparsity(), "a": d.A.sparsity()}, d.options)
    A, B, Cm = zoh(design)
    Bf = B.copy()
    Bf[:4] = 0.0
    N, nx, nu, nd = rt.N, rt.nx, rt.nu, rt.nd
    x = x0.copy()
    xe = np.zeros(nx + nd)
    xe[:A.shape[0]] = x0
    u_prev, tau_prev, prev, U = np.zeros(nu), np.zeros(nu), None, []
    for k in range(n):
        y = Cm @ x
        ff = tau_ff[k:k + N]
        xe = xe + rt.M @ (y - rt.Dm @ tau_prev - rt.Ce @ xe)
        xk, dk = xe[:nx], (xe[nx:] if nd else np.zeros(nu))
        lb, ub = -rt.limit - ff + dk, rt.limit - ff + dk
        w = ff @ rt.Bf.T if rt.Bf is not None else np.zeros((N, nx))
        z0 = np.concatenate([xk, u_prev + dk])
        theta = np.concatenate([z0, w.ravel()])
        lbx, ubx = d.lbx0.copy(), d.ubx0.copy()
        lbx[d.iu.ravel()], ubx[d.iu.ravel()] = lb.ravel(), ub.ravel()
        if d.iz0 is not None:
            lbx[d.iz0] = ubx[d.iz0] = z0
        args = dict(h=d.H, a=d.A, g=d.g0 + d.Gz @ theta, lba=d.lba0 - d.Az_lb @ theta,
                    uba=d.uba0 - d.Az_lb @ theta, lbx=lbx, ubx=ubx)
        if prev is not None and rt.warm_start:
            x_ws = prev["x"][d.shift_x]
            if d.iz0 is not None:
                x_ws[d.iz0] = z0
            args.update(x0=np.clip(x_ws, lbx, ubx), lam_x0=prev["lam_x"][d.shift_x])
            if qp.n_con:
                args["lam_a0"] = prev["lam_a"][d.shift_a]
        sol = {key: np.asarray(v, float).ravel() for key, v in conic(**args).items()}
        assert conic.stats()["success"]
        prev = sol
        v = np.clip(sol["x"][d.iu[0]], lb[0], ub[0])
        u = v - dk
        xe = rt.Ae @ xe + rt.Be @ u
        if rt.Bf is not None:
            xe[:nx] += rt.Bf @ ff[0]
        u_prev, tau_prev = u, ff[0] + u
        U.append(u)
        x = A @ x + B @ u + Bf @ ff[0]
    return np.array(U)


@pytest.mark.parametrize("formulation,solver", [("condensed", "daqp"), ("sparse", "proxqp"), ("sparse", "hpipm"),
                                                ("condensed", "qpoases")])
def test_runtime_step_reproduces_the_direct_formulation(design, formulation, solver):
    # active torque bounds, the soft tip bound (constraint rows), the disturbance estimate, the
    # feed-forward preview and a feedthrough: every term of the step, against the formulation above
    D = np.zeros((design.noutputs, design.ninputs))
    D[list(design.output_labels).index("tip_deflection")] = [2e-5, -1e-5]
    plant = control.ss(design.A, design.B, design.C, D, inputs=list(design.input_labels),
                       outputs=list(design.output_labels), states=list(design.state_labels))
    ctrl = make(plant, horizon=12, formulation=formulation, solver=solver, offset_free=True,
                tip_deflection_limit=2e-4)
    n = 60
    t = np.arange(n + 12) * DT
    tau_ff = np.column_stack([0.6 * np.sin(2 * np.pi * t), 0.3 * np.cos(3 * np.pi * t)])
    x0 = np.zeros(design.nstates)
    x0[1], x0[3] = 1.5, -1.5
    rt = ctrl.runtime()
    assert rt.nd == 2 and rt.qp.n_con > 0 and rt.Bf is not None and np.any(rt.Dm)
    rt.xe[:design.nstates] = x0
    A, B, Cm = zoh(design)
    Bf = B.copy()
    Bf[:4] = 0.0
    x, U = x0.copy(), []
    for k in range(n):
        rt.set_feedforward(tau_ff[k:k + rt.N])
        u = rt.step(Cm @ x, np.zeros(3))
        U.append(u)
        x = A @ x + B @ u + Bf @ tau_ff[k]
    st = rt.statistics()
    assert st["failures"] == 0 and st["bound_active_steps"] > 5 and st["max_slack"] > 0
    ref = _reference_loop(ctrl.runtime(), design, n, x0, tau_ff)
    assert np.max(np.abs(np.array(U) - ref)) <= 1e-12


def test_runtime_without_new_feedforward_shifts_the_last_profile(design):
    ctrl = make(design, horizon=5)
    rt = ctrl.runtime()
    profile = np.arange(10.0).reshape(5, 2) * 0.01
    rt.set_feedforward(profile)
    rt.step(np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(rt.tau_ff, np.vstack([profile[1:], profile[-1:]]))
    rt.set_feedforward(profile[:2])                  # fewer rows than the horizon: the last one repeated
    np.testing.assert_array_equal(rt.tau_ff, np.vstack([profile[:2]] + [profile[1:2]] * 3))
    with pytest.raises(ValueError, match="no rows"):
        rt.set_feedforward(np.zeros((0, 2)))


def test_runtimes_of_one_factory_share_its_qp_and_run_as_on_a_qp_built_anew(design):
    # the factory builds the QP once: each runtime solves a fresh copy (the template's conic, its own
    # arrays); the second run, after the first, gives to the bit the torques of a run on a QP built
    # anew from the problem (the runtime's state before any solve is that of a new one)
    from flexctl.synthesis.mpc import MPCRuntime
    from flexctl.synthesis.mpc_qp import build_qp

    ctrl = make(design, horizon=20, offset_free=True, tip_deflection_limit=2e-4)
    f = ctrl.factory
    n = 80
    t = np.arange(n + 20) * DT
    tau_ff = np.column_stack([0.6 * np.sin(2 * np.pi * t), 0.3 * np.cos(3 * np.pi * t)])
    x0 = np.zeros(design.nstates)
    x0[1], x0[3] = 1.5, -1.5
    _, U1, rt1 = simulate(ctrl, design, n, x0=x0, tau_ff=tau_ff)
    _, U2, rt2 = simulate(ctrl, design, n, x0=x0, tau_ff=tau_ff)
    assert rt1.qp is not rt2.qp and rt1.qp._conic is rt2.qp._conic is f._template._conic
    st = rt2.statistics()
    assert st["failures"] == 0 and st["bound_active_steps"] > 5 and st["max_slack"] > 0
    anew = MPCRuntime(build_qp(f.problem, f.formulation, f.solver), f.Cm, f.M, f.disturbance, f.limit, f.dt,
                      f.warm_start, f.Dm, f.Bf)

    class _Anew:                    # simulate() asks the controller for its runtime
        def runtime(self):
            anew.reset()
            return anew

    _, U3, _ = simulate(_Anew(), design, n, x0=x0, tau_ff=tau_ff)
    np.testing.assert_array_equal(U2, U3)
    np.testing.assert_array_equal(U1, U3)
    assert rt2.statistics() == rt1.statistics() | {"solve_time": rt2.statistics()["solve_time"]}
