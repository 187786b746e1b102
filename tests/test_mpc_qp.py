"""The parametric MPC QP (flexctl.synthesis.mpc_qp): known answers and independent solves."""
import control
import cvxpy as cp
import numpy as np
import pytest

from flexctl.synthesis.mpc_qp import (FORMULATIONS, SOLVERS, MPCProblem, augmented_model, available_solvers,
                                      build_qp, lqr_gain, terminal_cost)

#: (formulation, solver) pairs that are meaningful (daqp: dense PD; hpipm: staged)
COMBOS = [(f, s) for f in FORMULATIONS for s in SOLVERS
          if not (s == "hpipm" and f == "condensed") and not (s == "daqp" and f == "sparse")]
#: the exact solvers (active set / interior point); osqp and proxqp are first-order / proximal
TOL = {"osqp": 1e-5, "proxqp": 1e-6}


def random_problem(seed=1, N=10, soft=False, nx=4, nu=2):
    rng = np.random.default_rng(seed)
    A = 0.5 * rng.standard_normal((nx, nx))
    A[0, 0] = 1.2                                     # one unstable direction
    B = rng.standard_normal((nx, nu))
    C = rng.standard_normal((2, nx))
    kw = dict(Cs=C[:1], s_max=np.array([0.4])) if soft else {}
    return MPCProblem(A, B, C, np.diag([1.0, 2.0]), 0.1 * np.eye(nu), 0.05 * np.eye(nu), N=N, **kw), rng


def test_all_listed_solvers_load():
    assert set(available_solvers()) == set(SOLVERS)


def test_riccati_terminal_cost_matches_python_control_dlqr():
    p, _ = random_problem()
    Az, Bz, Qz, Rz, Nz = augmented_model(p)
    K_ref, P_ref, _ = control.dlqr(Az, Bz, Qz, Rz, Nz)
    np.testing.assert_allclose(terminal_cost(p), P_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lqr_gain(p), K_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("formulation,solver", COMBOS)
def test_unconstrained_mpc_is_the_lqr_gain(formulation, solver):
    p, rng = random_problem()
    K = lqr_gain(p)
    qp = build_qp(p, formulation, solver)
    for _ in range(3):
        x0, up = rng.standard_normal(p.nx), rng.standard_normal(p.nu)
        res = qp.solve(x0, up, -np.inf, np.inf)
        assert res.success, res.status
        u_lqr = -K @ np.concatenate([x0, up])
        tol = TOL.get(solver, 1e-8)
        assert np.max(np.abs(res.u[0] - u_lqr)) <= tol * max(1.0, np.max(np.abs(u_lqr)))


def cvxpy_plan(p, x0, up, lb, ub, hard_soft=False, w=None):
    """Independent formulation: states, inputs and slacks as cvxpy variables, Clarabel."""
    N, nx, nu = p.N, p.nx, p.nu
    P = terminal_cost(p)
    x = cp.Variable((N + 1, nx))
    u = cp.Variable((N, nu))
    cons = [x[0] == x0]
    cost = 0
    u_last = up
    w = np.zeros((N, nx)) if w is None else w
    for k in range(N):
        cons.append(x[k + 1] == p.A @ x[k] + p.B @ u[k] + w[k])
        cons += [u[k] >= lb[k], u[k] <= ub[k]]
        cost += cp.quad_form(p.Cy @ x[k], p.Qy) + cp.quad_form(u[k], p.R) + cp.quad_form(u[k] - u_last, p.S)
        u_last = u[k]
    z_N = cp.hstack([x[N], u[N - 1]])
    cost += cp.quad_form(z_N, P)
    s = None
    if p.ns:
        if hard_soft:
            cons += [cp.abs(p.Cs @ x[k + 1]) <= p.s_max for k in range(N)]
        else:
            s = cp.Variable((N, p.ns), nonneg=True)
            for k in range(N):
                cons += [p.Cs @ x[k + 1] - s[k] <= p.s_max, p.Cs @ x[k + 1] + s[k] >= -p.s_max]
            cost += p.rho1 * cp.sum(s) + p.rho2 * cp.sum_squares(s)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert prob.status == "optimal"
    return u.value, (None if s is None else s.value)


@pytest.mark.parametrize("formulation,solver", COMBOS)
def test_constrained_plan_matches_cvxpy_clarabel(formulation, solver):
    p, rng = random_problem(seed=3, N=8, soft=True)
    x0, up = 2.0 * rng.standard_normal(p.nx), rng.standard_normal(p.nu)
    lb = -0.3 - 0.1 * np.sin(np.arange(p.N))[:, None] * np.ones(p.nu)        # bounds vary along the horizon
    ub = 0.25 + 0.05 * np.arange(p.N)[:, None] * np.ones(p.nu)
    w = 0.3 * rng.standard_normal((p.N, p.nx))                                # known prediction offsets
    u_ref, s_ref = cvxpy_plan(p, x0, up, lb, ub, w=w)
    res = build_qp(p, formulation, solver).solve(x0, up, lb, ub, w=w)
    assert res.success, res.status
    active = np.isclose(u_ref, lb, atol=1e-6) | np.isclose(u_ref, ub, atol=1e-6)
    assert active.sum() >= 2                                                  # the bounds matter here
    tol = 10 * TOL.get(solver, 1e-6)
    np.testing.assert_allclose(res.u, u_ref, atol=tol)
    np.testing.assert_allclose(res.slack, s_ref, atol=tol)
    assert np.all(res.u >= lb - 1e-6) and np.all(res.u <= ub + 1e-6)


def test_soft_constraint_is_exact_when_the_hard_problem_is_feasible():
    p, rng = random_problem(seed=5, N=8, soft=True)
    x0, up = 3.0 * rng.standard_normal(p.nx), np.zeros(p.nu)
    lb, ub = -np.full((p.N, p.nu), 5.0), np.full((p.N, p.nu), 5.0)
    u_hard, _ = cvxpy_plan(p, x0, up, lb, ub, hard_soft=True)
    res = build_qp(p, "condensed", "daqp").solve(x0, up, lb, ub)
    # the soft constraint is active in the hard solution, and the exact penalty reproduces it
    u_free = build_qp(MPCProblem(p.A, p.B, p.Cy, p.Qy, p.R, p.S, N=p.N), "condensed", "daqp").solve(
        x0, up, lb, ub).u
    assert np.max(np.abs(u_free - u_hard)) > 1e-3
    assert np.max(res.slack) < 1e-9
    np.testing.assert_allclose(res.u, u_hard, atol=1e-6)


@pytest.mark.parametrize("formulation,solver", [("condensed", "daqp"), ("condensed", "qpoases"),
                                                ("sparse", "hpipm"), ("sparse", "osqp")])
def test_soft_constraint_keeps_the_qp_feasible(formulation, solver):
    # Cs B = 0: the first predicted output C A x0 cannot be changed by any input;
    # with |C A x0| > s_max the hard problem is infeasible, the soft one solves with
    # the slack equal to the unavoidable violation.
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.0], [0.1]])
    C = np.array([[1.0, 0.0]])
    p = MPCProblem(A, B, C, np.eye(1), 0.01 * np.eye(1), np.zeros((1, 1)), N=10,
                   Cs=C, s_max=np.array([0.5]), rho1=1e3, rho2=1.0)
    x0 = np.array([1.0, 0.2])
    res = build_qp(p, formulation, solver).solve(x0, np.zeros(1), -1.0, 1.0)
    assert res.success, res.status
    violation = abs((C @ A @ x0)[0]) - 0.5
    assert violation > 0.1
    assert res.slack[0, 0] == pytest.approx(violation, abs=1e-5)
    assert np.all(res.u >= -1.0 - 1e-7) and np.all(res.u <= 1.0 + 1e-7)


@pytest.mark.parametrize("formulation,solver", [("sparse", "qpoases"), ("sparse", "hpipm"),
                                                ("condensed", "qrqp")])
def test_warm_start_reduces_iterations(formulation, solver):
    p, rng = random_problem(seed=7, N=20)
    qp = build_qp(p, formulation, solver)
    K = lqr_gain(p)
    x, up = 3.0 * rng.standard_normal(p.nx), np.zeros(p.nu)
    cold, warm = [], []
    for k in range(15):
        res = qp.solve(x, up, -0.4, 0.4, warm_start=True)
        cold_res = build_qp(p, formulation, solver).solve(x, up, -0.4, 0.4, warm_start=False)
        assert res.success and cold_res.success
        np.testing.assert_allclose(res.u[0], cold_res.u[0], atol=1e-6)     # the applied move
        np.testing.assert_allclose(res.u, cold_res.u, atol=1e-4)
        warm.append(res.iterations)
        cold.append(cold_res.iterations)
        up = res.u[0]
        x = p.A @ x + p.B @ up
    assert sum(warm[1:]) < 0.8 * sum(cold[1:])
    assert K.shape == (p.nu, p.nx + p.nu)


def test_bad_choices_list_the_valid_ones():
    p, _ = random_problem()
    with pytest.raises(ValueError, match="daqp, qpoases, osqp, hpipm, proxqp, qrqp"):
        build_qp(p, "condensed", "gurobi")
    with pytest.raises(ValueError, match="condensed, sparse"):
        build_qp(p, "banded", "osqp")
    with pytest.raises(ValueError, match="sparse"):
        build_qp(p, "condensed", "hpipm")
    with pytest.raises(ValueError, match="expected"):
        MPCProblem(np.eye(2), np.ones((3, 1)), np.eye(3), np.eye(3), np.eye(1), np.eye(1), N=5)


@pytest.mark.parametrize("soft", [False, True])
@pytest.mark.parametrize("formulation,solver", COMBOS)
def test_solve_on_bound_arrays_equals_the_conics_ordinary_call(formulation, solver, soft):
    # every evaluation of a warm-started run with active bounds: the conic's answer from the solve's
    # preallocated, bound arrays against its ordinary call (DM arguments) on the same inputs
    import casadi as ca

    p, rng = random_problem(seed=3, N=12, soft=soft)
    qp = build_qp(p, formulation, solver)
    real, diffs = qp._evaluate, []

    def compared():
        args = {k: v.copy() for k, v in qp._in.items() if k not in ("h", "a", "q", "p")}
        sol = qp._conic(h=ca.DM(qp._H.sparsity(), qp._in["h"]), a=qp._A, **args)
        real()
        diffs.append(max(float(np.max(np.abs(np.asarray(sol[k], float).ravel() - qp._out[k]), initial=0.0))
                         for k in ("x", "lam_x", "lam_a", "cost")))

    qp._evaluate = compared
    x, up, active = 3.0 * rng.standard_normal(p.nx), np.zeros(p.nu), 0
    for k in range(8):
        res = qp.solve(x, up, -0.4, 0.4)
        active += bool(np.any(np.abs(np.abs(res.u) - 0.4) < 1e-6))
        up = res.u[0]
        x = p.A @ x + p.B @ up
    assert active > 0 and len(diffs) >= 8
    assert max(diffs) <= 1e-12


@pytest.mark.parametrize("formulation,solver", [("condensed", "daqp"), ("sparse", "osqp")])
def test_a_pickled_qp_solves_on_its_own_arrays(formulation, solver):
    import pickle

    p, rng = random_problem(seed=5, N=8)
    qp = build_qp(p, formulation, solver)
    x, up = 3.0 * rng.standard_normal(p.nx), np.zeros(p.nu)
    first = qp.solve(x, up, -0.4, 0.4)
    x1 = p.A @ x + p.B @ first.u[0]
    other = pickle.loads(pickle.dumps(qp))
    assert other.solve(x1, first.u[0], -0.3, 0.3).success
    np.testing.assert_array_equal(qp._in["lbx"][qp._iu], np.full((p.N, p.nu), -0.4))   # not the copy's
    twin = pickle.loads(pickle.dumps(qp))               # with the warm start of the first solve
    a = twin.solve(x1, first.u[0], -0.4, 0.4)
    b = qp.solve(x1, first.u[0], -0.4, 0.4)
    np.testing.assert_array_equal(a.u, b.u)
    assert a.success and np.max(np.abs(a.u)) > 0.4 - 1e-6                # a bound is active


def test_solvers_that_ignore_an_initial_guess_answer_the_same_from_any():
    # INITIAL_GUESS_IGNORED: their solves prepare no warm start, which is right only if the answer
    # from an arbitrary guess is the cold one to the bit
    from flexctl.synthesis.mpc_qp import INITIAL_GUESS_IGNORED

    p, rng = random_problem(seed=4, N=10, soft=True)
    for solver in INITIAL_GUESS_IGNORED:
        qp = build_qp(p, "condensed", solver)
        cold = qp.solve(3.0 * rng.standard_normal(p.nx), np.zeros(p.nu), -0.4, 0.4, warm_start=False)
        assert cold.success and np.max(np.abs(cold.u)) > 0.4 - 1e-9                 # a bound is active
        args = {k: v.copy() for k, v in qp._in.items() if k not in ("h", "a", "q", "p")}
        for k in ("x0", "lam_x0", "lam_a0"):
            args[k] = rng.standard_normal(args[k].shape)
        sol = qp._conic(h=qp._H, a=qp._A, **args)
        np.testing.assert_array_equal(np.asarray(sol["x"], float).ravel()[qp._iu], cold.u)


def _closed_loop_plans(p, qps, x0, steps):
    """Warm-started runs with active bounds, one per QP of ``qps``, advanced one step each in turn (so
    that they interleave on whatever the QPs share): the plans and statuses of every run."""
    xs, ups = [x0.copy() for _ in qps], [np.zeros(p.nu) for _ in qps]
    plans, statuses = [[] for _ in qps], [[] for _ in qps]
    for _ in range(steps):
        for i, qp in enumerate(qps):
            res = qp.solve(xs[i], ups[i], -0.4, 0.4)
            plans[i].append(res.u.copy())
            statuses[i].append((res.success, res.status))
            ups[i] = res.u[0]
            xs[i] = p.A @ xs[i] + p.B @ ups[i]
    return np.array(plans), statuses


@pytest.mark.parametrize("formulation,solver", COMBOS)
def test_fresh_copies_share_the_built_qp_and_solve_as_one_built_anew(formulation, solver):
    # a fresh copy per run instead of a rebuild: the matrices and the conic are the template's, the
    # solve arrays its own; two copies run interleaved, after the template has solved (and so holds
    # a warm start), answer to the bit what a QP built anew from the problem answers in the same run
    p, rng = random_problem(seed=6, N=10, soft=True)
    x0 = 3.0 * rng.standard_normal(p.nx)
    template = build_qp(p, formulation, solver)
    template.solve(-x0, np.zeros(p.nu), -0.4, 0.4)
    a, b = template.fresh(), template.fresh()
    assert a._conic is template._conic and a._Gz is template._Gz and a._H is template._H
    for q in (a, b):
        for arrays in ("_in", "_out"):
            for name, arr in getattr(q, arrays).items():
                assert not np.shares_memory(arr, getattr(template, arrays)[name]), name
    assert not np.shares_memory(a._in["g"], b._in["g"]) and not np.shares_memory(a._out["x"], b._out["x"])
    plans, statuses = _closed_loop_plans(p, [a, b], x0, 8)
    ref_plans, ref_statuses = _closed_loop_plans(p, [build_qp(p, formulation, solver)], x0, 8)
    assert ref_statuses[0][0][0]                       # the cold first solve succeeds
    assert np.max(np.abs(ref_plans[0])) > 0.4 - 1e-6                       # a bound is active
    np.testing.assert_array_equal(plans[0], ref_plans[0])
    np.testing.assert_array_equal(plans[1], ref_plans[0])
    assert statuses[0] == statuses[1] == ref_statuses[0]


def test_a_pickled_fresh_copy_continues_its_run_on_arrays_of_its_own():
    # a worker may receive a runtime by pickle: the copy of a fresh QP answers the next solve as the QP
    # it was copied from, without writing into the template's arrays (daqp, the shipped designs'
    # solver, keeps nothing between solves but what the QP's arrays hold; a solver with memory of
    # its own, such as osqp, starts its copy's memory anew)
    import pickle

    p, rng = random_problem(seed=7, N=8)
    template = build_qp(p, "condensed", "daqp")
    qp = template.fresh()
    x, up = 3.0 * rng.standard_normal(p.nx), np.zeros(p.nu)
    first = qp.solve(x, up, -0.4, 0.4)
    x1 = p.A @ x + p.B @ first.u[0]
    twin = pickle.loads(pickle.dumps(qp))
    a = twin.solve(x1, first.u[0], -0.3, 0.3)
    b = qp.solve(x1, first.u[0], -0.3, 0.3)
    assert a.success and np.max(np.abs(a.u)) > 0.3 - 1e-6                # a bound is active
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(template._in["lbx"][template._iu], np.zeros((p.N, p.nu)))  # never solved
