"""The parametric quadratic program of linear MPC, built once with ``casadi.conic``.

Plant-independent: any discrete LTI model ``x+ = A x + B u``.  To penalize input
rates the prediction model is augmented with the previous input,
``z = [x; u_prev]``::

    z+ = Az z + Bz u,   Az = [[A, 0], [0, 0]],   Bz = [[B], [I]]

and the finite-horizon cost is (sum over k = 0..N-1)::

    J = sum_k  y_k' Qy y_k + u_k' R u_k + (u_k - u_{k-1})' S (u_k - u_{k-1})
               + rho1 * sum(s_k) + rho2 * s_k' s_k                  (soft constraints)
        + z_N' P z_N,           y_k = Cy x_k

with ``P`` the solution of the discrete algebraic Riccati equation of the
augmented problem (cross term from the rate penalty), so that the unconstrained
MPC *is* the infinite-horizon LQR (:func:`lqr_gain`).

Constraints, all parameters of the QP (nothing is rebuilt between steps):

* hard input bounds per step ``lb_k <= u_k <= ub_k`` (N x nu each, may vary
  along the horizon: the feed-forward torque does);
* optional soft output bounds ``|Cs x_{k+1}| <= s_max + s_k``, ``s_k >= 0``
  (k = 0..N-1), with an exact L1 penalty ``rho1`` plus a small quadratic one:
  the QP is feasible for every initial state.

Two formulations: ``condensed`` (decision variables u and s only: dense, small;
for active-set solvers) and ``sparse`` (states kept as variables, dynamics as
equality constraints, staged ``[z0 u0 z1 u1 ... zN]``: for OSQP and HPIPM's
Riccati-based interior point).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from ..settings import MPC_FORMULATIONS as FORMULATIONS
from ..settings import QP_SOLVERS as SOLVERS

__all__ = ["MPCProblem", "QPResult", "QPData", "ParametricQP", "build_qp", "lqr_gain", "terminal_cost",
           "augmented_model", "SOLVERS", "FORMULATIONS", "available_solvers", "QRQP_CHECK_FACTOR",
           "RETRY_COST_SCALE", "CALLED_SOLVERS", "INITIAL_GUESS_IGNORED"]

_INF = np.inf

#: a ``qrqp`` answer reported successful is accepted only within this many times its own tolerances
#: (primal ``constr_viol_tol``, dual ``dual_inf_tol``): ``qrqp`` can report success at a point that
#: violates a bound by orders of magnitude more
QRQP_CHECK_FACTOR = 10.0

#: the plugins a solve calls by the conic's ordinary call instead of a reused ``casadi.FunctionBuffer``:
#: casadi's hpipm interface answers wrongly from the buffer's second evaluation on, where its ordinary
#: call with the same inputs answers right (tests/test_mpc_qp.py compares the two for every solver)
CALLED_SOLVERS = frozenset({"hpipm"})

#: the plugins whose casadi interface ignores an initial guess (``x0``, ``lam_x0``, ``lam_a0``; daqp
#: starts every solve from an empty active set): their solves do not prepare a warm start
INITIAL_GUESS_IGNORED = frozenset({"daqp"})

#: the vector inputs of the conic that :meth:`ParametricQP._call` passes
_CALL_INPUTS = ("g", "lba", "uba", "lbx", "ubx", "x0", "lam_x0", "lam_a0")

#: the attributes of a :class:`ParametricQP` that its solves write (:meth:`ParametricQP._bind`,
#: :meth:`ParametricQP.reset`): everything else is the built QP, which :meth:`ParametricQP.fresh` shares
_RUN_STATE = frozenset({"_in", "_out", "_buffer", "_evaluate", "_stats", "_h_scale", "_theta", "_g",
                        "_shift_lb", "_x_prev", "_lam_x_prev", "_lam_a_prev", "_have_prev", "_nx", "_nz"})

#: the last attempt of a checked solve: the cost scaled by this power of two (exact in binary
#: floating point, the same minimizer), which shifts the balance of the solver's primal and dual
#: errors and so its path
RETRY_COST_SCALE = 2.0 ** -7


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """Data of a linear MPC problem (discrete time).

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
    B : ndarray, shape (nx, nu)
        Prediction model ``x+ = A x + B u``.
    Cy : ndarray, shape (ny, nx)
        Cost outputs ``y = Cy x``.
    Qy : ndarray, shape (ny, ny)
        Output weight (symmetric, positive semidefinite).
    R : ndarray, shape (nu, nu)
        Input weight (symmetric positive definite).
    S : ndarray, shape (nu, nu)
        Input-rate weight on ``u_k - u_{k-1}`` (symmetric, positive semidefinite).
    N : int
        Horizon (steps).
    Cs : ndarray, shape (ns, nx)
        Soft-constrained outputs (``ns = 0``: none).
    s_max : ndarray, shape (ns,)
        Their bounds ``|Cs x| <= s_max`` (same units as ``Cs x``).
    rho1, rho2 : float
        Exact L1 penalty (per unit of violation and step) and quadratic penalty on
        the slacks.  ``rho1`` above the largest constraint multiplier makes the
        soft solution equal the hard one whenever the hard problem is feasible.
    """

    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Qy: np.ndarray
    R: np.ndarray
    S: np.ndarray
    N: int
    Cs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    s_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rho1: float = 1e4
    rho2: float = 1e2

    def __post_init__(self) -> None:
        A, B = np.atleast_2d(self.A), np.atleast_2d(self.B)
        nx, nu = B.shape
        if A.shape != (nx, nx):
            raise ValueError(f"A has shape {A.shape}, expected ({nx}, {nx}) from B {B.shape}")
        Cy = np.atleast_2d(self.Cy)
        if Cy.shape[1] != nx:
            raise ValueError(f"Cy has shape {Cy.shape}, expected (ny, {nx})")
        ny = Cy.shape[0]
        for name, M, shape in (("Qy", self.Qy, (ny, ny)), ("R", self.R, (nu, nu)), ("S", self.S, (nu, nu))):
            if np.shape(M) != shape:
                raise ValueError(f"{name} has shape {np.shape(M)}, expected {shape}")
        if int(self.N) < 1:
            raise ValueError(f"N={self.N}: the horizon must be >= 1 step")
        Cs = np.asarray(self.Cs, float).reshape(-1, nx) if np.size(self.Cs) else np.zeros((0, nx))
        s_max = np.asarray(self.s_max, float).reshape(-1)
        if s_max.shape != (Cs.shape[0],):
            raise ValueError(f"s_max has shape {s_max.shape}, expected ({Cs.shape[0]},) from Cs {Cs.shape}")
        if np.any(s_max < 0):
            raise ValueError("s_max must be >= 0")
        if self.rho1 < 0 or self.rho2 <= 0:
            raise ValueError("rho1 must be >= 0 and rho2 > 0")
        np.linalg.cholesky(0.5 * (np.asarray(self.R) + np.asarray(self.R).T))  # R > 0 or LinAlgError
        for name, val in (("A", A), ("B", B), ("Cy", Cy), ("Cs", Cs)):
            object.__setattr__(self, name, np.asarray(val, float))
        object.__setattr__(self, "s_max", s_max)
        object.__setattr__(self, "N", int(self.N))
        for name in ("Qy", "R", "S"):
            M = np.asarray(getattr(self, name), float)
            object.__setattr__(self, name, 0.5 * (M + M.T))

    @property
    def nx(self) -> int:
        return self.B.shape[0]

    @property
    def nu(self) -> int:
        return self.B.shape[1]

    @property
    def ns(self) -> int:
        return self.Cs.shape[0]


def augmented_model(p: MPCProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rate-augmented model and stage weights.

    Returns
    -------
    Az : ndarray, shape (nz, nz)
    Bz : ndarray, shape (nz, nu)
        ``z = [x; u_prev]``, ``nz = nx + nu``.
    Qz : ndarray, shape (nz, nz)
        State weight ``blkdiag(Cy' Qy Cy, 0) + E' S E``.
    Rz : ndarray, shape (nu, nu)
        Input weight ``R + S``.
    Nz : ndarray, shape (nz, nu)
        Cross weight ``-E' S`` (stage cost ``z'Qz z + u'Rz u + 2 z'Nz u``).
    """
    nx, nu = p.nx, p.nu
    Az = np.zeros((nx + nu, nx + nu))
    Az[:nx, :nx] = p.A
    Bz = np.vstack([p.B, np.eye(nu)])
    E = np.hstack([np.zeros((nu, nx)), np.eye(nu)])
    Qz = la.block_diag(p.Cy.T @ p.Qy @ p.Cy, np.zeros((nu, nu))) + E.T @ p.S @ E
    return Az, Bz, 0.5 * (Qz + Qz.T), p.R + p.S, -E.T @ p.S


def terminal_cost(p: MPCProblem) -> np.ndarray:
    """Riccati terminal weight ``P`` (nz x nz) of the augmented problem (``solve_discrete_are``)."""
    Az, Bz, Qz, Rz, Nz = augmented_model(p)
    P = la.solve_discrete_are(Az, Bz, Qz, Rz, s=Nz)
    return 0.5 * (P + P.T)


def lqr_gain(p: MPCProblem, P: np.ndarray | None = None) -> np.ndarray:
    """Infinite-horizon LQR gain ``K`` (nu x nz): ``u = -K [x; u_prev]`` (``P``: the problem's
    :func:`terminal_cost` when already solved)."""
    Az, Bz, Qz, Rz, Nz = augmented_model(p)
    P = terminal_cost(p) if P is None else P
    return np.linalg.solve(Rz + Bz.T @ P @ Bz, Bz.T @ P @ Az + Nz.T)


@dataclass(frozen=True)
class QPResult:
    """One MPC solve.

    Attributes
    ----------
    u : ndarray, shape (N, nu)
        Planned inputs (the first row is applied).
    slack : ndarray, shape (N, ns)
        Soft-constraint violations at steps 1..N.
    cost : float
        QP objective (without the constant terms in ``z0``).
    success : bool
    status : str
        The solver's own return status.
    iterations : int or None
        Solver iterations (``None`` when the solver does not report them).
    solve_time : float
        Wall time of the solver call (s).
    """

    u: np.ndarray
    slack: np.ndarray
    cost: float
    success: bool
    status: str
    iterations: int | None
    solve_time: float


def _solver_options(solver: str, formulation: str, p: MPCProblem, extra: dict | None) -> dict:
    opts: dict = {"error_on_fail": False}
    if solver == "osqp":
        opts["osqp"] = {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True,
                        "max_iter": 10000}
    elif solver == "qpoases":
        opts.update({"printLevel": "none", "sparse": formulation == "sparse"})
    elif solver == "hpipm":
        nz, nv = p.nx + p.nu, p.nu + p.ns
        opts.update({"N": p.N, "nx": [nz] * (p.N + 1), "nu": [nv] * p.N + [0], "ng": [2 * p.ns] * p.N + [0],
                     "hpipm": {"iter_max": 200, "res_g_max": 1e-6, "res_b_max": 1e-6, "res_d_max": 1e-6,
                               "res_m_max": 1e-6, "mode": "robust", "warm_start": 1}})
    elif solver == "proxqp":
        opts["proxqp"] = {"eps_abs": 1e-10, "max_iter": 10000}
    elif solver == "qrqp":
        # the dual tolerance is on the gradient, whose scale is the Hessian's times the torques': for
        # the arm's MPC 1e-6 there is finer than 1e-8 N m on the torques, and qrqp's balancing of
        # primal against dual error no longer stops it with a bound violated as often as at 1e-8
        opts.update({"print_iter": False, "print_header": False, "print_info": False, "max_iter": 2000,
                     "constr_viol_tol": 1e-8, "dual_inf_tol": 1e-6})
    elif solver == "daqp":
        opts["daqp"] = {"primal_tol": 1e-10}
    for k, v in (extra or {}).items():
        if isinstance(v, dict) and isinstance(opts.get(k), dict):
            opts[k] = {**opts[k], **v}
        else:
            opts[k] = v
    return opts


def _dm(M: sp.spmatrix | np.ndarray) -> ca.DM:
    M = sp.csc_matrix(M)
    M.eliminate_zeros()
    M.sort_indices()
    nr, nc = M.shape
    sparsity = ca.Sparsity(nr, nc, M.indptr.tolist(), M.indices.tolist())
    return ca.DM(sparsity, M.data.tolist())


@dataclass(frozen=True, eq=False)
class QPData:
    """The arrays of a :class:`ParametricQP` (what a code generator needs to rebuild its solve).

    With ``theta = [z0; w_0 ... w_{N-1}]`` (``z0 = [x0; u_prev]``, ``w_k`` the known offsets of
    the prediction), one solve is the ``casadi.conic`` QP

        min 1/2 v' H v + g' v,  g = g0 + Gz theta,
        lba0 - Az_lb theta <= A v <= uba0 - Az_lb theta,   lbx <= v <= ubx,

    with ``lbx, ubx = lbx0, ubx0`` except at ``iu`` (the input bounds of each step) and at ``iz0``
    (sparse formulation: the initial state, pinned to ``z0``).

    Attributes
    ----------
    H, A : casadi.DM
        Hessian and constraint matrix, with the conic's sparsity.
    g0, Gz, lba0, uba0, Az_lb, lbx0, ubx0 : ndarray
    iu : ndarray of int, shape (N, nu)
        QP index of input j at step k.
    iz0 : ndarray of int or None
        QP indices of ``z0`` (sparse formulation), None (condensed).
    shift_x, shift_a : ndarray of int
        Warm start: each variable / constraint multiplier taken from this index of the previous
        solution (the plan shifted one step, the last step repeated).
    options : dict
        The conic's plugin options.
    check_tolerances : tuple of float or None
        ``(primal, dual)`` bounds on the residuals of an answer reported successful, beyond which
        it is rejected (``qrqp``: :data:`QRQP_CHECK_FACTOR` times its tolerances); None: no check.
        A rejected answer is solved again from the cold start, then from the cold start with the
        cost scaled by ``retry_cost_scale``; one still rejected is a failed solve.
    retry_cost_scale : float or None
        :data:`RETRY_COST_SCALE` with a check, None without.
    """

    H: ca.DM
    A: ca.DM
    g0: np.ndarray
    Gz: np.ndarray
    lba0: np.ndarray
    uba0: np.ndarray
    Az_lb: np.ndarray
    lbx0: np.ndarray
    ubx0: np.ndarray
    iu: np.ndarray
    iz0: np.ndarray | None
    shift_x: np.ndarray
    shift_a: np.ndarray
    options: dict
    check_tolerances: tuple[float, float] | None
    retry_cost_scale: float | None


class ParametricQP:
    """The MPC quadratic program, built once; :meth:`solve` every sample, warm-started.

    Use :func:`build_qp`.  Parameters of each solve: the augmented initial state
    ``z0 = [x0; u_prev]`` and the per-step input bounds.  A solve writes them into arrays allocated
    once and evaluates the conic on those (:meth:`_bind`).
    """

    def __init__(self, problem: MPCProblem, formulation: str, solver: str, options: dict | None = None):
        if formulation not in FORMULATIONS:
            raise ValueError(f"formulation={formulation!r}: must be one of {', '.join(FORMULATIONS)}")
        if solver not in SOLVERS:
            raise ValueError(f"solver={solver!r}: must be one of {', '.join(SOLVERS)}")
        if solver == "hpipm" and formulation != "sparse":
            raise ValueError("solver='hpipm' needs formulation='sparse' (it exploits the stage structure)")
        if solver == "daqp" and formulation != "condensed":
            raise ValueError("solver='daqp' needs formulation='condensed' (it needs a positive definite "
                             "Hessian; the sparse one is only semidefinite in the states)")
        self.problem = problem
        self.formulation = formulation
        self.solver = solver
        self.P = terminal_cost(problem)
        self.K = lqr_gain(problem, self.P)
        build = self._build_condensed if formulation == "condensed" else self._build_sparse
        H, A, self._g0, self._Gz, self._lba0, self._uba0, self._Az_lb, self._lbx0, self._ubx0 = build()
        self._H, self._A = _dm(H), _dm(A)
        self._Hs, self._As = sp.csr_matrix(H), sp.csr_matrix(A)
        self.n_var, self.n_con = H.shape[0], A.shape[0]
        self._opts = _solver_options(solver, formulation, problem, options)
        self._conic = ca.conic("mpc_qp", solver, {"h": self._H.sparsity(), "a": self._A.sparsity()}, self._opts)
        self._check = None
        if solver == "qrqp":
            self._check = (QRQP_CHECK_FACTOR * self._opts["constr_viol_tol"],
                           QRQP_CHECK_FACTOR * self._opts["dual_inf_tol"])
        self._h = np.asarray(self._H.nonzeros(), float)          # in the order of the conic's sparsity of h
        self._a = np.asarray(self._A.nonzeros(), float)
        self._bind()
        self.reset()

    def fresh(self) -> ParametricQP:
        """A QP of the same problem for another run: this one's matrices, options and conic (shared,
        never written to), its own solve arrays, ``FunctionBuffer`` and warm start (none).

        What a run changes lives only in the arrays :meth:`_bind` allocates, so the fresh QP solves
        exactly as one built anew from the problem, without the Riccati solutions, the condensing and
        the conic's construction.  Copies may solve in separate processes (forked or unpickled) and,
        each on its own buffer, in separate threads, except for :data:`CALLED_SOLVERS`, whose solves read
        the shared conic's statistics of its last call.
        """
        new = object.__new__(type(self))
        new.__dict__.update({k: v for k, v in self.__dict__.items() if k not in _RUN_STATE})
        new._bind()
        new.reset()
        return new

    def data(self) -> QPData:
        """The QP's arrays, sparsity and solver options (:class:`QPData`: the QP's own arrays, not
        copies; do not modify them)."""
        return QPData(H=self._H, A=self._A, g0=self._g0, Gz=self._Gz, lba0=self._lba0, uba0=self._uba0,
                      Az_lb=self._Az_lb, lbx0=self._lbx0, ubx0=self._ubx0, iu=self._iu, iz0=self._iz0,
                      shift_x=self._shift_x, shift_a=self._shift_a, options=dict(self._opts),
                      check_tolerances=self._check,
                      retry_cost_scale=None if self._check is None else RETRY_COST_SCALE)

    # -- construction -------------------------------------------------------------------------------------
    def _build_condensed(self):
        p = self.problem
        N, nu, ns = p.N, p.nu, p.ns
        Az, Bz, Qz, Rz, Nz = augmented_model(p)
        nz = Az.shape[0]
        nx = p.nx
        # Zfull = [z_0..z_N] = Phi theta + Gam U,  theta = [z0; w_0..w_{N-1}] (known state offsets)
        Phi = np.zeros(((N + 1) * nz, nz + N * nx))
        Gam = np.zeros(((N + 1) * nz, N * nu))
        Phi[:nz, :nz] = np.eye(nz)
        for k in range(1, N + 1):
            Phi[k * nz:(k + 1) * nz] = Az @ Phi[(k - 1) * nz:k * nz]
            Phi[k * nz:k * nz + nx, nz + (k - 1) * nx:nz + k * nx] += np.eye(nx)
            Gam[k * nz:(k + 1) * nz] = Az @ Gam[(k - 1) * nz:k * nz]
            Gam[k * nz:(k + 1) * nz, (k - 1) * nu:k * nu] = Bz
        Qbar = la.block_diag(*([Qz] * N + [self.P]))
        Nbar = np.zeros(((N + 1) * nz, N * nu))
        for k in range(N):
            Nbar[k * nz:(k + 1) * nz, k * nu:(k + 1) * nu] = Nz
        Rbar = np.kron(np.eye(N), Rz)
        # J = Z'Qbar Z + U'Rbar U + 2 Z'Nbar U,  Z = Phi z0 + Gam U
        Huu = Gam.T @ Qbar @ Gam + Rbar + Gam.T @ Nbar + Nbar.T @ Gam
        Guz = Gam.T @ Qbar @ Phi + Nbar.T @ Phi            # g_u = 2 Guz z0
        nv = N * nu + N * ns
        H = np.zeros((nv, nv))
        H[:N * nu, :N * nu] = 2.0 * 0.5 * (Huu + Huu.T)
        H[N * nu:, N * nu:] = 2.0 * p.rho2 * np.eye(N * ns)
        g0 = np.concatenate([np.zeros(N * nu), p.rho1 * np.ones(N * ns)])
        Gz = np.vstack([2.0 * Guz, np.zeros((N * ns, Phi.shape[1]))])
        # soft rows at k = 1..N: Cs x_k - s <= s_max ; Cs x_k + s >= -s_max
        Csz = np.hstack([p.Cs, np.zeros((ns, nu))])
        rows_u = np.vstack([Csz @ Gam[k * nz:(k + 1) * nz] for k in range(1, N + 1)]) if ns else np.zeros((0, N * nu))
        rows_z = (np.vstack([Csz @ Phi[k * nz:(k + 1) * nz] for k in range(1, N + 1)]) if ns
                  else np.zeros((0, Phi.shape[1])))
        Is = np.eye(N * ns)
        A = np.block([[rows_u, -Is], [rows_u, Is]]) if ns else np.zeros((0, nv))
        smax = np.tile(p.s_max, N)
        lba0 = np.concatenate([-_INF * np.ones(N * ns), -smax])
        uba0 = np.concatenate([smax, _INF * np.ones(N * ns)])
        Az_lb = np.vstack([rows_z, rows_z]) if ns else np.zeros((0, Phi.shape[1]))  # shift by -rows_z theta
        lbx0 = np.concatenate([np.zeros(N * nu), np.zeros(N * ns)])
        ubx0 = np.concatenate([np.zeros(N * nu), _INF * np.ones(N * ns)])
        # index maps: inputs, slacks; stage shifts for warm starts
        self._iu = np.arange(N * nu).reshape(N, nu)
        self._is = (N * nu + np.arange(N * ns)).reshape(N, ns)
        self._shift_x = np.concatenate([self._iu[np.minimum(np.arange(N) + 1, N - 1)].ravel(),
                                        self._is[np.minimum(np.arange(N) + 1, N - 1)].ravel()])
        ia = np.arange(N * ns).reshape(N, ns)
        sh = ia[np.minimum(np.arange(N) + 1, N - 1)].ravel()
        self._shift_a = np.concatenate([sh, N * ns + sh]) if ns else np.zeros(0, int)
        self._iz0 = None
        return H, A, g0, Gz, lba0, uba0, Az_lb, lbx0, ubx0

    def _build_sparse(self):
        p = self.problem
        N, nu, ns = p.N, p.nu, p.ns
        Az, Bz, Qz, Rz, Nz = augmented_model(p)
        nz = Az.shape[0]
        nv_stage = nz + nu + ns
        nvar = N * nv_stage + nz
        iz = np.array([k * nv_stage + np.arange(nz) for k in range(N + 1)])           # (N+1, nz)
        iu = np.array([k * nv_stage + nz + np.arange(nu) for k in range(N)])          # (N, nu)
        is_ = np.array([k * nv_stage + nz + nu + np.arange(ns) for k in range(N)]).reshape(N, ns)
        Hs = [2.0 * np.block([[Qz, Nz, np.zeros((nz, ns))],
                              [Nz.T, Rz, np.zeros((nu, ns))],
                              [np.zeros((ns, nz + nu)), p.rho2 * np.eye(ns)]])] * N + [2.0 * self.P]
        H = sp.block_diag(Hs, format="csc")
        g0 = np.zeros(nvar)
        g0[is_.ravel()] = p.rho1
        # constraints, staged: [gap_k (nz rows); soft_k (2 ns rows)] for k = 0..N-1
        Csz = np.hstack([p.Cs, np.zeros((ns, nu))])
        CA, CB = Csz @ Az, Csz @ Bz
        lba, uba = [], []
        ncon_stage = nz + 2 * ns
        A = sp.lil_matrix((N * ncon_stage, nvar))
        for k in range(N):
            r0 = k * ncon_stage
            A[r0:r0 + nz, iz[k][0]:iz[k][0] + nz] = Az
            A[r0:r0 + nz, iu[k][0]:iu[k][0] + nu] = Bz
            A[r0:r0 + nz, iz[k + 1][0]:iz[k + 1][0] + nz] = -np.eye(nz)
            lba.append(np.zeros(nz))
            uba.append(np.zeros(nz))
            if ns:
                r1 = r0 + nz
                A[r1:r1 + ns, iz[k][0]:iz[k][0] + nz] = CA
                A[r1:r1 + ns, iu[k][0]:iu[k][0] + nu] = CB
                A[r1:r1 + ns, is_[k][0]:is_[k][0] + ns] = -np.eye(ns)
                A[r1 + ns:r1 + 2 * ns, iz[k][0]:iz[k][0] + nz] = CA
                A[r1 + ns:r1 + 2 * ns, iu[k][0]:iu[k][0] + nu] = CB
                A[r1 + ns:r1 + 2 * ns, is_[k][0]:is_[k][0] + ns] = np.eye(ns)
                lba += [-_INF * np.ones(ns), -p.s_max]
                uba += [p.s_max, _INF * np.ones(ns)]
        lba0, uba0 = np.concatenate(lba), np.concatenate(uba)
        lbx0 = -_INF * np.ones(nvar)
        ubx0 = _INF * np.ones(nvar)
        lbx0[is_.ravel()] = 0.0
        self._iu, self._is, self._iz0 = iu, is_, iz[0]
        nxt = np.minimum(np.arange(N) + 1, N - 1)
        shift = np.arange(nvar)
        for k in range(N):
            shift[k * nv_stage:(k + 1) * nv_stage] = nxt[k] * nv_stage + np.arange(nv_stage)
            if k == N - 1:   # last stage: keep its own u, s; state from z_N
                shift[iz[k]] = iz[N]
        shift[iz[N]] = iz[N]
        self._shift_x = shift
        ia = np.arange(N * ncon_stage).reshape(N, ncon_stage)
        self._shift_a = ia[nxt].ravel()
        nx = p.nx
        ntheta = nz + N * nx
        Gz = np.zeros((nvar, ntheta))
        # bounds shift by -Az_lb theta: gap rows z_{k+1} = Az z_k + Bz u_k + [w_k; 0]; soft rows by Cs w_k
        Az_lb = np.zeros((A.shape[0], ntheta))
        for k in range(N):
            r0 = k * ncon_stage
            Az_lb[r0:r0 + nx, nz + k * nx:nz + (k + 1) * nx] = np.eye(nx)
            if ns:
                Az_lb[r0 + nz:r0 + nz + ns, nz + k * nx:nz + (k + 1) * nx] = p.Cs
                Az_lb[r0 + nz + ns:r0 + nz + 2 * ns, nz + k * nx:nz + (k + 1) * nx] = p.Cs
        return H.tocsc(), A.tocsc(), g0, Gz, lba0, uba0, Az_lb, lbx0, ubx0

    # -- runtime ------------------------------------------------------------------------------------------
    def _bind(self) -> None:
        """Preallocate every array of a solve and bind them to a ``casadi.FunctionBuffer`` of the conic.

        A solve writes its parameters into these arrays in place and evaluates the conic on them, so
        nothing is converted to ``casadi.DM`` and back; what does not change between solves (the
        Hessian's and the constraint matrix's nonzeros, the entries of the variable bounds that are
        not input bounds) is written here once.
        """
        f = self._conic
        p = self.problem
        self._in = {name: np.zeros(f.nnz_in(i)) for i, name in enumerate(f.name_in())}
        self._out = {name: np.zeros(f.nnz_out(i)) for i, name in enumerate(f.name_out())}
        self._bind_buffer()
        self._in["h"][:] = self._h
        self._in["a"][:] = self._a
        self._in["lbx"][:] = self._lbx0
        self._in["ubx"][:] = self._ubx0
        self._in["lba"][:] = self._lba0
        self._in["uba"][:] = self._uba0
        self._h_scale = 1.0                                       # the cost scale the "h" input holds
        self._theta = np.zeros(self._Gz.shape[1])                 # [z0; w_0 .. w_{N-1}]
        self._g = np.zeros(self.n_var)                            # g0 + Gz theta (unscaled)
        self._shift_lb = np.zeros(self.n_con)                     # Az_lb theta
        self._x_prev = np.zeros(self.n_var)                       # the last accepted solution
        self._lam_x_prev = np.zeros(self.n_var)
        self._lam_a_prev = np.zeros(self.n_con)
        self._nx, self._nz = p.nx, p.nx + p.nu

    def _bind_buffer(self) -> None:
        """The conic's ``FunctionBuffer`` on the arrays ``self._in`` / ``self._out`` (or its ordinary
        call, :data:`CALLED_SOLVERS`) as ``self._evaluate`` and where its statistics are read."""
        f = self._conic
        self._buffer, self._evaluate = f.buffer()
        self._stats = self._buffer.stats
        if self.solver in CALLED_SOLVERS:
            self._evaluate, self._stats = self._call, f.stats
        for i, name in enumerate(f.name_in()):
            self._buffer.set_arg(i, memoryview(self._in[name]))
        for i, name in enumerate(f.name_out()):
            self._buffer.set_res(i, memoryview(self._out[name]))

    def __getstate__(self) -> dict:
        # the buffer holds pointers into this object's arrays: bound again after a copy or unpickling
        state = self.__dict__.copy()
        for k in ("_buffer", "_evaluate", "_stats"):
            state.pop(k)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_buffer()

    def reset(self) -> None:
        """Forget the warm start."""
        self._have_prev = False

    def solve(self, x0: np.ndarray, u_prev: np.ndarray, lb: np.ndarray, ub: np.ndarray,
              warm_start: bool = True, w: np.ndarray | None = None) -> QPResult:
        """Solve the QP for one sample.

        Parameters
        ----------
        x0 : ndarray, shape (nx,)
            Current (estimated) state.
        u_prev : ndarray, shape (nu,)
            Input applied at the previous sample (for the rate penalty).
        lb, ub : ndarray, shape (N, nu) or (nu,)
            Input bounds per step (``-inf``/``inf`` allowed).
        warm_start : bool
            Start from the previous solution shifted by one step (not for the solvers of
            :data:`INITIAL_GUESS_IGNORED`).
        w : ndarray, shape (N, nx), optional
            Known additive terms of the prediction, ``x_{k+1} = A x_k + B u_k + w_k``
            (e.g. the feed-forward's excitation of the flexible modes); default zero.
        """
        nx, nz = self._nx, self._nz
        th, g, inp = self._theta, self._g, self._in
        th[:nx] = x0
        th[nx:nz] = u_prev
        th[nz:] = 0.0 if w is None else np.asarray(w).reshape(-1)     # (N, nx) row-major: w_0 .. w_{N-1}
        np.matmul(self._Gz, th, out=g)
        np.add(self._g0, g, out=g)
        lbx, ubx = inp["lbx"], inp["ubx"]
        lbx[self._iu] = lb                      # (N, nu), (nu,) or a scalar: broadcast to the horizon
        ubx[self._iu] = ub
        if self._iz0 is not None:
            lbx[self._iz0] = th[:nz]
            ubx[self._iz0] = th[:nz]
        if self.n_con:
            np.matmul(self._Az_lb, th, out=self._shift_lb)
            np.subtract(self._lba0, self._shift_lb, out=inp["lba"])
            np.subtract(self._uba0, self._shift_lb, out=inp["uba"])
        attempts = [(False, 1.0)]                   # (from the warm start, cost scale)
        if warm_start and self._have_prev and self.solver not in INITIAL_GUESS_IGNORED:
            attempts = [(True, 1.0)] + (attempts if self._check is not None else [])
        if self._check is not None:       # the attempts after a rejected answer (QPData.check_tolerances)
            attempts.append((False, RETRY_COST_SCALE))
        out = self._out
        x, lam_x, lam_a = out["x"], out["lam_x"], out["lam_a"]
        t0 = time.perf_counter()
        iterations: int | None = 0
        for warm, scale in attempts:
            st = self._attempt(warm, scale)
            if scale != 1.0:
                lam_x /= scale
                lam_a /= scale
            # finite answer: the sum is finite exactly when every entry is (or, for entries near the
            # float range, which no solve within the bounds gives, the sum overflows: not finite either)
            ok = bool(st.get("success", False)) and math.isfinite(x.sum())
            status = str(st.get("return_status", ""))
            it = st.get("iter_count", -1)
            iterations = None if iterations is None or it is None or int(it) < 0 else iterations + int(it)
            if ok and self._check is not None and not self._within_check(x, lam_x, lam_a, g, lbx, ubx,
                                                                         inp["lba"], inp["uba"]):
                ok, status = False, f"{status}, outside tolerances"
            if ok:
                break
        elapsed = time.perf_counter() - t0
        if ok:
            np.copyto(self._x_prev, x)
            np.copyto(self._lam_x_prev, lam_x)
            np.copyto(self._lam_a_prev, lam_a)
            self._have_prev = True
        else:
            self.reset()
        return QPResult(u=x[self._iu], slack=x[self._is], cost=float(out["cost"][0]) / scale, success=ok,
                        status=status, iterations=iterations, solve_time=elapsed)

    def _attempt(self, warm: bool, scale: float) -> dict:
        """One evaluation of the conic on the bound arrays: from the previous solution shifted by one
        step (``warm``, clipped to the bounds) or from zero, with the cost scaled by ``scale``; the
        answer is left in ``self._out``.  Returns the conic's statistics."""
        inp = self._in
        x0, lam_x0, lam_a0 = inp["x0"], inp["lam_x0"], inp["lam_a0"]
        if warm:
            np.take(self._x_prev, self._shift_x, out=x0)
            if self._iz0 is not None:
                x0[self._iz0] = self._theta[:self._nz]
            np.clip(x0, inp["lbx"], inp["ubx"], out=x0)
            np.take(self._lam_x_prev, self._shift_x, out=lam_x0)
            if self.n_con:
                np.take(self._lam_a_prev, self._shift_a, out=lam_a0)
        else:
            x0.fill(0.0)
            lam_x0.fill(0.0)
            lam_a0.fill(0.0)
        if scale != self._h_scale:                  # scale is a power of two: exact
            np.multiply(self._h, scale, out=inp["h"])
            self._h_scale = scale
        if scale == 1.0:
            np.copyto(inp["g"], self._g)
        else:
            np.multiply(self._g, scale, out=inp["g"])
        self._evaluate()
        return self._stats()

    def _call(self) -> None:
        """The conic's ordinary call on the values of the bound input arrays (:data:`CALLED_SOLVERS`),
        its answer copied into the bound output arrays."""
        inp = self._in
        h = self._H if self._h_scale == 1.0 else ca.DM(self._H.sparsity(), inp["h"])
        sol = self._conic(h=h, a=self._A, **{k: inp[k] for k in _CALL_INPUTS})
        for k, v in self._out.items():
            v[:] = np.asarray(sol[k], float).ravel()

    def _within_check(self, x, lam_x, lam_a, g, lbx, ubx, lba, uba) -> bool:
        """The answer's largest bound or constraint violation and dual residual
        ``|H x + g + A' lam_a + lam_x|`` within :attr:`QPData.check_tolerances`."""
        pr_tol, du_tol = self._check
        ax = self._As @ x
        pr = max(np.max(lbx - x, initial=0.0), np.max(x - ubx, initial=0.0),
                 np.max(lba - ax, initial=0.0), np.max(ax - uba, initial=0.0))
        du = np.max(np.abs(self._Hs @ x + g + self._As.T @ lam_a + lam_x), initial=0.0)
        return bool(pr <= pr_tol and du <= du_tol)


def build_qp(problem: MPCProblem, formulation: str = "condensed", solver: str = "daqp",
             options: dict | None = None) -> ParametricQP:
    """Build the parametric MPC QP once.

    Parameters
    ----------
    problem : MPCProblem
    formulation : {"condensed", "sparse"}
    solver : {"daqp", "qpoases", "osqp", "hpipm", "proxqp", "qrqp"}
        A ``casadi.conic`` plugin; ``hpipm`` needs ``formulation="sparse"``.
    options : dict, optional
        Extra plugin options, merged into the defaults (nested dicts merged).

    Raises
    ------
    ValueError
        Unknown formulation or solver (the message lists the valid ones).
    """
    return ParametricQP(problem, formulation, solver, options)


def available_solvers() -> tuple[str, ...]:
    """The solvers of :data:`SOLVERS` whose CasADi plugin loads here."""
    out = []
    for s in SOLVERS:
        try:
            if ca.has_conic(s):
                ca.load_conic(s)
                out.append(s)
        except Exception:  # noqa: BLE001 - a plugin that fails to load is simply unavailable
            pass
    return tuple(out)
