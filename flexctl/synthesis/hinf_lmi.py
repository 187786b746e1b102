"""H-infinity synthesis by linear matrix inequalities (cvxpy + Clarabel).

Output feedback uses the change-of-variables form of the bounded-real lemma
(Scherer, Gahinet & Chilali, IEEE TAC 42(7), 1997; Gahinet 1996): for the
generalized plant::

    x' = A x  + B1 w  + B2 u
    z  = C1 x + D11 w + D12 u
    y  = C2 x + D21 w + D22 u

a full-order controller with ``||T_zw||_inf < gamma`` exists if and only if
there are symmetric ``X, Y`` and matrices ``Ahat, Bhat, Chat, Dhat`` with::

    [ AX + XA' + B2 Chat + (.)'       *                        *         *    ]
    [ Ahat + (A + B2 Dhat C2)'   A'Y + YA + Bhat C2 + (.)'      *         *    ]  < 0,
    [ (B1 + B2 Dhat D21)'        (Y B1 + Bhat D21)'          -gamma I     *    ]
    [ C1 X + D12 Chat            C1 + D12 Dhat C2    D11 + D12 Dhat D21 -gamma I]

    [ X  I ]
    [ I  Y ]  > 0.

Both are linear in ``gamma``, so gamma is **minimized directly** (one SDP), not
by bisection (``method="bisection"`` is offered as a check; it solves
feasibility SDPs with gamma a cvxpy Parameter, compiled once).  Strict
inequalities are imposed as ``<= -margin I`` with ``margin = 100 x`` the solver
feasibility tolerance, on the scaled problem.

``Ahat`` is eliminated (Gahinet & Apkarian 1994): it enters only the (2, 1)
block, and the LMI holds for some ``Ahat`` iff the two LMIs obtained by deleting
the second or the first block row and column hold::

    L_X = [ AX + XA' + B2 Chat + (.)'   *                     *       ]
          [ (B1 + B2 Dhat D21)'         -gamma I              *       ]  < 0,
          [ C1 X + D12 Chat             D11 + D12 Dhat D21   -gamma I ]

    L_Y = [ A'Y + YA + Bhat C2 + (.)'   *                     *       ]
          [ (Y B1 + Bhat D21)'          -gamma I              *       ]  < 0;
          [ C1 + D12 Dhat C2            D11 + D12 Dhat D21   -gamma I ]

``Ahat`` is then explicit (:func:`_ahat`: the choice that decouples the two in
the Schur complement of the ``(w, z)`` block).  The SDP has two
``(n + m1 + p1)``-square cones instead of one ``(2n + m1 + p1)``-square one and
no ``n x n`` free variable: on the 18-state seed problem a Clarabel iteration
costs ~0.03 s instead of ~0.2 s (faer KKT solver; ~0.1 s instead of ~0.6 s
with QDLDL).

Numerics
--------
* Scaling: the state coordinates of the generalized plant are balanced
  (diagonal similarity, Osborne/TB01ID-style, powers of 2), the control inputs
  ``u`` and measurements ``y`` are normalized (the controller absorbs those
  scalings); the closed-loop map ``w -> z`` is unchanged.
* Coordinates: the LMI variables behave like ``X ~ gamma X_inf^-1`` and
  ``Y ~ gamma Y_inf^-1`` (the H-infinity Riccati solutions), which span many
  decades on a lightly damped plant with weights from 0.5 to 10^4 rad/s; the
  interior-point method then stops at "optimal" points far from the optimum.
  The states are therefore transformed (full similarity,
  :func:`_riccati_coordinates`) so that the two H2 Riccati solutions -- the
  ``gamma -> inf`` limits, from ``scipy.linalg.solve_continuous_are`` -- are
  equal and diagonal (balanced).  If those Riccati equations have no solution,
  or the minimizing ``I - XY`` is worse conditioned than ``cond_limit``, gamma is
  minimized once more in coordinates balancing that solution's ``X`` and ``Y``
  and the smaller value kept.
* The controller is first rebuilt from the minimizing solution (``rebuild =
  "if_needed"``, the default) and kept when it stabilizes, ``cond(I - XY) <=
  cond_limit`` and its closed-loop norm, computed independently, is at most
  ``gamma_design = (1 + backoff) gamma_lmi``: one SDP in all (on the seed design
  the interior-point method stops inside the feasible set, at a gamma 0.4 %
  above the closed-loop norm it reaches).  Otherwise (and always with
  ``rebuild = "always"``) the minimizing solution is taken to sit on the
  boundary of the feasible set, where ``I - XY`` is close to singular and the
  LMIs hold only to the solver tolerance, and the controller is rebuilt from a
  second SDP at the backed-off level ``gamma_design`` (1 % by default) that
  **maximizes the margin** ``s`` in ``L_X, L_Y <= -s I``, ``[X I; I Y] >= s I``
  with ``X, Y`` capped at ten times the norms of the minimizing solution (a
  well-centred, robustly feasible point; compiled once, gamma a Parameter).  If
  the rebuilt controller does not stabilize, its closed-loop norm exceeds
  ``gamma_design`` or ``cond(I - XY)`` exceeds ``cond_limit``, the backoff is
  multiplied by 4 (at most three times: 1 % grows to 64 %) and the step
  repeated.  The backoff, the solution the controller came from
  (``scaling["rebuilt_from"]``: ``minimum`` or ``max_margin``), ``cond(X)``,
  ``cond(Y)`` and ``cond(I - XY)`` are stated in the result.
* ``M N' = I - XY`` is factored by an SVD (balanced factors), ``D22`` is
  handled by the loop shift ``K = (I + K0 D22)^-1 K0``.
* The closed-loop H-infinity norm is computed afterwards, independently of the
  LMI, by :func:`flexctl.lti.norms.hinf_norm` (Hamiltonian iteration).
* Clarabel runs single-threaded (bit-reproducible) with its faer KKT solver
  (supernodal LDL) when available; per-SDP wall, solver and compile times are
  in ``HinfResult.timings``.

State feedback (:func:`hinf_state_feedback`) solves ``Q > 0``, ``W`` with::

    [ AQ + QA' + B2 W + (.)'   B1      (C1 Q + D12 W)' ]
    [ B1'                    -gamma I   D11'           ]  < 0,   K = W Q^-1.
    [ C1 Q + D12 W            D11      -gamma I        ]
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import control
import cvxpy as cp
import numpy as np
import scipy.linalg as la

from ..exceptions import SynthesisError
from ..lti.norms import hinf_norm

__all__ = ["HinfResult", "StateFeedbackResult", "hinfsyn_lmi", "hinf_state_feedback",
           "balance_plant", "balanced_system", "check_assumptions", "METHODS", "SOLVERS", "REBUILDS"]

METHODS = ("direct", "bisection")
REBUILDS = ("if_needed", "always")
SOLVERS = ("CLARABEL", "SCS")
_FEAS_TOL = 1e-8           # solver primal/dual feasibility tolerance (Clarabel tol_feas)
_MARGIN = 100 * _FEAS_TOL  # strict-inequality margin on the scaled LMIs
_OK = ("optimal",)
_MAX_BACKOFF_STEPS = 4     # backoff, 4x, 16x, 64x before giving up (1 % -> 64 %)
_BACKOFF_GROWTH = 4.0
_CAP_FACTOR = 10.0         # backed-off SDP: X, Y <= 10 x the norms of the minimizing solution
_CLARABEL_THREADS = 1      # single-threaded: bit-reproducible factorizations
_RIC_REG = 1e-9            # relative regularization of the H2 Riccati solutions used as coordinates


@dataclass(frozen=True, eq=False)
class HinfResult:
    """Result of an output-feedback H-infinity synthesis.

    Attributes
    ----------
    controller : control.StateSpace
        ``K``: ``nmeas`` measurements ``y`` -> ``ncon`` controls ``u`` (full order ``n``).
    gamma : float
        Closed-loop H-infinity norm of ``T_zw`` with ``controller``, computed
        independently of the LMIs (Hamiltonian iteration).
    gamma_lmi : float
        The minimized LMI bound (the optimal gamma to the solver tolerance).
    gamma_design : float
        ``(1 + backoff) gamma_lmi``, the level the controller was built for and
        checked against (its closed-loop norm is at most this).
    backoff : float
        The backoff actually used (fraction).  The controller may still come from
        the minimizing solution (``scaling["rebuilt_from"] == "minimum"``) when
        that one meets ``gamma_design``.
    closed_loop : control.StateSpace
        ``T_zw`` (``2n`` states).
    w_peak : float
        Frequency of the closed-loop peak (rad/s).
    cond_X, cond_Y, cond_IXY : float
        2-norm condition numbers of ``X``, ``Y`` and ``I - XY`` (scaled coordinates).
    lmi_margin : float
        The largest margin ``s`` with ``LMI <= -s I`` and ``[X I; I Y] >= s I`` found at
        ``gamma_design`` (0 when the controller was built from the minimizing solution).
    method : str
        ``"direct"`` (gamma minimized as the SDP objective) or ``"bisection"``.
    solver, status : str
        SDP solver and the status of the gamma-minimization SDP.
    solve_time : float
        Wall time of the whole synthesis (s), SDPs and reconstruction.
    n_sdp : int
        Number of SDPs solved.
    scaling : dict
        The state, input and output scalings applied before solving, and the
        state ``coordinates`` the LMIs were solved in (``"riccati_balanced"`` or
        ``"diagonal"``) and ``rebuilt_from`` (``"minimum"``: the minimizing
        solution; ``"max_margin"``: the backed-off margin SDP).
    timings : dict
        Per SDP: wall, solver and compile (wall - solver) times (s), iterations,
        status; and their sums ``sdp_wall_s``, ``sdp_solver_s``, ``sdp_compile_s``.
    """

    controller: control.StateSpace
    gamma: float
    gamma_lmi: float
    gamma_design: float
    backoff: float
    closed_loop: control.StateSpace
    w_peak: float
    cond_X: float
    cond_Y: float
    cond_IXY: float
    lmi_margin: float
    method: str
    solver: str
    status: str
    solve_time: float
    n_sdp: int
    scaling: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready numbers (no systems)."""
        return {"gamma": self.gamma, "gamma_lmi": self.gamma_lmi, "gamma_design": self.gamma_design,
                "backoff": self.backoff, "w_peak_rad_s": self.w_peak, "cond_X": self.cond_X,
                "cond_Y": self.cond_Y, "cond_I_minus_XY": self.cond_IXY, "lmi_margin": self.lmi_margin,
                "method": self.method, "solver": self.solver, "status": self.status,
                "solve_time_s": self.solve_time, "n_sdp": self.n_sdp,
                "sdp_solver_time_s": self.timings.get("sdp_solver_s", float("nan")),
                "sdp_compile_time_s": self.timings.get("sdp_compile_s", float("nan")),
                "lmi_coordinates": self.scaling.get("coordinates", ""),
                "rebuilt_from": self.scaling.get("rebuilt_from", ""),
                "gamma_lmi_consistent": bool(self.gamma >= self.gamma_lmi * (1 - 1e-3)),
                "order": int(self.controller.nstates)}


@dataclass(frozen=True, eq=False)
class StateFeedbackResult:
    """Result of a state-feedback H-infinity synthesis ``u = K x``.

    Attributes
    ----------
    K : ndarray, shape (ncon, n)
        Static state-feedback gain.
    gamma : float
        Closed-loop H-infinity norm (independent check).
    gamma_lmi, gamma_design, backoff : float
        As in :class:`HinfResult`.
    closed_loop : control.StateSpace
    cond_Q : float
        Condition number of the Lyapunov matrix ``Q`` (scaled coordinates).
    solver, status : str
    solve_time : float
        Wall time (s).
    """

    K: np.ndarray
    gamma: float
    gamma_lmi: float
    gamma_design: float
    backoff: float
    closed_loop: control.StateSpace
    cond_Q: float
    solver: str
    status: str
    solve_time: float


# ----------------------------------------------------------------------------- plumbing
def _partition(P: control.StateSpace, nmeas: int, ncon: int) -> dict[str, np.ndarray]:
    if P.dt not in (0, None):
        raise SynthesisError(f"the generalized plant must be continuous-time (dt={P.dt})")
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    p, m = D.shape
    if not (0 <= nmeas < p) or not (0 < ncon < m):
        raise SynthesisError(f"nmeas={nmeas}, ncon={ncon} do not fit a plant with {p} outputs and "
                             f"{m} inputs (need 0 <= nmeas < outputs and 0 < ncon < inputs)")
    if not np.all(np.isfinite(np.hstack([np.vstack([A, C]), np.vstack([B, D])]))):
        raise SynthesisError("the generalized plant has non-finite entries")
    p1, m1 = p - nmeas, m - ncon
    return {"A": A, "B1": B[:, :m1], "B2": B[:, m1:], "C1": C[:p1], "C2": C[p1:],
            "D11": D[:p1, :m1], "D12": D[:p1, m1:], "D21": D[p1:, :m1], "D22": D[p1:, m1:]}


def balance_plant(A: np.ndarray, B: np.ndarray, C: np.ndarray, *, n_iter: int = 20
                  ) -> np.ndarray:
    """Diagonal state scaling ``d`` (powers of 2) balancing ``[[A, B], [C, 0]]``.

    The new coordinates are ``x = diag(d) x_new``: ``A -> D^-1 A D``,
    ``B -> D^-1 B``, ``C -> C D``; the transfer function is unchanged.  For each
    state the 2-norm of its row (in ``[A, B]``, off-diagonal) and of its column
    (in ``[A; C]``, off-diagonal) are equalized (Osborne iteration, as SLICOT
    TB01ID does for the system matrix).

    Returns
    -------
    d : ndarray, shape (n,)
    """
    n = A.shape[0]
    d = np.ones(n)
    Ab, Bb, Cb = A.copy(), B.copy(), C.copy()
    for _ in range(n_iter):
        changed = False
        for i in range(n):
            row = np.hypot(np.linalg.norm(np.delete(Ab[i], i)), np.linalg.norm(Bb[i]))
            col = np.hypot(np.linalg.norm(np.delete(Ab[:, i], i)), np.linalg.norm(Cb[:, i]))
            if row == 0 or col == 0:
                continue
            f = 2.0 ** np.round(0.5 * np.log2(row / col))
            if f != 1.0:
                changed = True
                d[i] *= f
                Ab[i, :] /= f
                Bb[i, :] /= f
                Ab[:, i] *= f
                Cb[:, i] *= f
        if not changed:
            break
    return d


def balanced_system(P: control.StateSpace) -> control.StateSpace:
    """``P`` in the state coordinates of :func:`balance_plant` (same transfer function, same D)."""
    A, B, C = (np.asarray(M, float) for M in (P.A, P.B, P.C))
    d = balance_plant(A, B, C)
    return control.ss(A * (1 / d)[:, None] * d[None, :], B / d[:, None], C * d[None, :], P.D)


def _scale(parts: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Balanced states, then unit-norm control and measurement channels (see module notes)."""
    A, B1, B2, C1, C2 = parts["A"], parts["B1"], parts["B2"], parts["C1"], parts["C2"]
    d = balance_plant(A, np.hstack([B1, B2]), np.vstack([C1, C2]))
    A, B1, B2 = A * d[None, :] / d[:, None], B1 / d[:, None], B2 / d[:, None]
    C1, C2 = C1 * d[None, :], C2 * d[None, :]
    D12, D21 = parts["D12"], parts["D21"]
    su = np.linalg.norm(np.vstack([B2, D12]), axis=0)
    su = np.where(su > 0, 1.0 / su, 1.0)
    sy = np.linalg.norm(np.hstack([C2, D21]), axis=1)
    sy = np.where(sy > 0, 1.0 / sy, 1.0)
    out = {"A": A, "B1": B1, "B2": B2 * su, "C1": C1, "C2": C2 * sy[:, None], "D11": parts["D11"],
           "D12": D12 * su, "D21": D21 * sy[:, None], "D22": parts["D22"] * sy[:, None] * su[None, :]}
    return out, {"state": d, "u": su, "y": sy}


def _uncontrollable_unstable(A: np.ndarray, B: np.ndarray, tol: float = 1e-10) -> list[complex]:
    """Eigenvalues of A with Re >= 0 that fail the PBH rank test for (A, B).

    The test runs on the balanced pair; a mode counts as unstable when
    ``Re(lambda) >= -1e-9 max(1, |lambda|)`` and as uncontrollable when
    ``sigma_min([A - lambda I, B]) <= tol ||[A, B]||``.
    """
    n = A.shape[0]
    d = balance_plant(A, B, np.zeros((0, n)))
    Ab, Bb = A * d[None, :] / d[:, None], B / d[:, None]
    scale = max(1.0, np.linalg.norm(np.hstack([Ab, Bb]), 2))
    bad = []
    for lam in la.eigvals(Ab):
        if lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        s = la.svdvals(np.hstack([Ab - lam * np.eye(n), Bb]))
        if s[-1] <= tol * scale:
            bad.append(complex(lam))
    return bad


def check_assumptions(P: control.StateSpace, nmeas: int, ncon: int, *, require_regular: bool = True
                      ) -> None:
    """Raise :class:`SynthesisError` naming the failed standard assumption.

    Checks ``(A, B2)`` stabilizable, ``(C2, A)`` detectable and, when
    ``require_regular``, ``D12`` full column rank and ``D21`` full row rank
    (a regular problem: the optimum is attained by a proper controller).
    """
    g = _partition(P, nmeas, ncon)
    bad = _uncontrollable_unstable(g["A"], g["B2"])
    if bad:
        raise SynthesisError(f"(A, B2) is not stabilizable: modes {np.round(bad, 6).tolist()} cannot be "
                             "moved by the control inputs")
    bad = _uncontrollable_unstable(g["A"].T, g["C2"].T)
    if bad:
        raise SynthesisError(f"(C2, A) is not detectable: modes {np.round(bad, 6).tolist()} are not seen "
                             "by the measurements")
    if require_regular:
        D12, D21 = g["D12"], g["D21"]
        r12 = np.linalg.matrix_rank(D12) if D12.size else 0
        if r12 < ncon:
            raise SynthesisError(f"D12 (shape {D12.shape}) has rank {r12} < ncon={ncon}: the problem is "
                                 "singular (some control is not penalized at high frequency); weight u "
                                 "with a nonzero high-frequency gain")
        r21 = np.linalg.matrix_rank(D21) if D21.size else 0
        if nmeas and r21 < nmeas:
            raise SynthesisError(f"D21 (shape {D21.shape}) has rank {r21} < nmeas={nmeas}: the problem is "
                                 "singular (some measurement is noise-free at high frequency); add a "
                                 "measurement-noise input")


def _clarabel_kkt_method() -> str:
    """``"faer"`` (supernodal LDL, much faster on the dense PSD-cone blocks) when this Clarabel has it."""
    global _KKT_METHOD
    if _KKT_METHOD is None:
        x = cp.Variable()
        try:
            cp.Problem(cp.Minimize(x), [x >= 1]).solve(solver="CLARABEL", direct_solve_method="faer",
                                                      max_threads=1)
            _KKT_METHOD = "faer"
        except Exception:  # noqa: BLE001 -- older Clarabel: "Bad settings" raised as a bare Exception
            _KKT_METHOD = "qdldl"
    return _KKT_METHOD


_KKT_METHOD: str | None = None


def _solve(prob: cp.Problem, solver: str, tol: float) -> tuple[str, float, dict[str, Any]]:
    """Solve; on a numerical failure retry with looser feasibility tolerances (1e-7, then 1e-6).

    Clarabel runs single-threaded (multithreaded factorizations are not
    bit-reproducible) with the faer KKT solver when available.

    Returns the status (``"optimal"`` etc. or ``"solver_error (...)"``), the wall
    time (s) and ``{"solver_s", "iterations", "solves"}`` summed over the retries.
    """
    t0 = time.perf_counter()
    if solver == "CLARABEL":
        base = {"max_iter": 400, "max_threads": _CLARABEL_THREADS, "direct_solve_method": _clarabel_kkt_method()}
        ladder = [{**base, "tol_gap_rel": tol, "tol_gap_abs": tol * 1e-3, "tol_feas": _FEAS_TOL},
                  {**base, "tol_gap_rel": max(tol, 1e-3), "tol_gap_abs": 1e-7, "tol_feas": 1e-7},
                  {**base, "tol_gap_rel": max(tol, 1e-3), "tol_gap_abs": 1e-6, "tol_feas": 1e-6}]
    else:
        ladder = [{"eps": min(tol, 1e-6), "max_iters": 100000}]
    status, info = "", {"solver_s": 0.0, "iterations": 0, "solves": 0}
    for opts in ladder:
        info["solves"] += 1
        try:
            prob.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            status = f"solver_error ({exc})"
            continue
        finally:
            st = prob.solver_stats
            if st is not None:
                info["solver_s"] += float(st.solve_time or 0.0)
                info["iterations"] += int(st.num_iters or 0)
        status = str(prob.status)
        if status in _OK:
            break
    return status, time.perf_counter() - t0, info


def _sym(M: cp.Expression) -> cp.Expression:
    return 0.5 * (M + M.T)


def _check_method_solver(method: str, solver: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method={method!r}: valid methods are " + ", ".join(map(repr, METHODS)))
    if solver not in SOLVERS:
        raise ValueError(f"solver={solver!r}: valid solvers are " + ", ".join(map(repr, SOLVERS)))


# ----------------------------------------------------------------------------- output feedback
def _riccati_coordinates(g: dict[str, np.ndarray], rel_reg: float = _RIC_REG
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """State transformation ``x = T x_new`` balancing the two H2 Riccati solutions.

    ``X2`` (control ARE of ``(A, B2, C1, D12)``) and ``Y2`` (filter ARE of
    ``(A, C2, B1, D21)``), both regularized by ``rel_reg`` times the largest
    eigenvalue of the two (``Y2`` vanishes when ``w`` can be read off ``y``),
    become equal and diagonal: ``T' X2 T = T^-1 Y2 T^-T = Sigma``.
    The LMI variables behave like ``gamma X_inf^-1`` and ``gamma Y_inf^-1``, so in
    these coordinates both are balanced (see module notes).

    Returns
    -------
    (T, T_inv) : tuple of ndarray, shape (n, n), or None
        ``None`` when a Riccati equation has no stabilizing solution (singular
        ``D12'D12`` / ``D21 D21'``, no measurement, ...): the caller keeps the
        diagonal scaling.
    """
    A, B1, B2, C1, C2 = g["A"], g["B1"], g["B2"], g["C1"], g["C2"]
    D12, D21 = g["D12"], g["D21"]
    n = A.shape[0]
    if C2.shape[0] == 0:
        return None
    try:
        X2 = la.solve_continuous_are(A, B2, C1.T @ C1, D12.T @ D12, s=C1.T @ D12)
        Y2 = la.solve_continuous_are(A.T, C2.T, B1 @ B1.T, D21 @ D21.T, s=B1 @ D21.T)
        X2, Y2 = 0.5 * (X2 + X2.T), 0.5 * (Y2 + Y2.T)
        top = max(np.linalg.eigvalsh(X2)[-1], np.linalg.eigvalsh(Y2)[-1])
        if not (np.isfinite(top) and top > 0):
            return None
        Lo = np.linalg.cholesky(X2 + rel_reg * top * np.eye(n))
        Lc = np.linalg.cholesky(Y2 + rel_reg * top * np.eye(n))
        U, s, Vt = la.svd(Lo.T @ Lc)
    except (la.LinAlgError, ValueError):
        return None
    r = 1.0 / np.sqrt(s)
    return (Lc @ Vt.T) * r[None, :], r[:, None] * (U.T @ Lo.T)


def _lmi_coordinates(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``x = T x_new`` making a solution's ``X`` and ``Y`` equal and diagonal (``None`` if not definite)."""
    try:
        Lx, Ly = np.linalg.cholesky(X), np.linalg.cholesky(Y)
    except np.linalg.LinAlgError:
        return None
    U, s, Vt = la.svd(Ly.T @ Lx)
    if not np.all(s > 0):
        return None
    r = 1.0 / np.sqrt(s)
    return (Lx @ Vt.T) * r[None, :], r[:, None] * (U.T @ Ly.T)


def _transform_states(g: dict[str, np.ndarray], T: np.ndarray, Ti: np.ndarray) -> dict[str, np.ndarray]:
    """The plant in coordinates ``x = T x_new`` (``Ti = T^-1``)."""
    return {**g, "A": Ti @ g["A"] @ T, "B1": Ti @ g["B1"], "B2": Ti @ g["B2"],
            "C1": g["C1"] @ T, "C2": g["C2"] @ T}


class _OutputFeedbackLMI:
    """The change-of-variables LMIs of the (scaled) plant with ``Ahat`` eliminated.

    Variables ``X, Y`` (symmetric), ``Bhat, Chat`` and ``Dhat`` (absent when the
    controller is strictly proper or there is no measurement); gamma a number,
    a parameter or a variable.
    """

    def __init__(self, g: dict[str, np.ndarray], strictly_proper: bool = False):
        self.g = g
        self.strictly_proper = strictly_proper
        n = g["A"].shape[0]
        m1, m2 = g["B1"].shape[1], g["B2"].shape[1]
        p1, p2 = g["C1"].shape[0], g["C2"].shape[0]
        self.dims = (n, m1, m2, p1, p2)
        self.X = cp.Variable((n, n), symmetric=True)
        self.Y = cp.Variable((n, n), symmetric=True)
        self.Bh = cp.Variable((n, p2)) if p2 else None
        self.Ch = cp.Variable((m2, n))
        self.Dh = cp.Variable((m2, p2)) if p2 and not strictly_proper else None

    def constraints(self, gamma: Any, t: Any = 1.0, margin: Any = _MARGIN) -> list:
        """``L_X <= -margin I``, ``L_Y <= -margin I``, ``[X tI; tI Y] >= margin I``."""
        g = self.g
        A, B1, B2, C1, C2 = g["A"], g["B1"], g["B2"], g["C1"], g["C2"]
        D11, D12, D21 = g["D11"], g["D12"], g["D21"]
        n, m1, m2, p1, p2 = self.dims
        X, Y, Ch = self.X, self.Y, self.Ch
        BhC2, BhD21 = (self.Bh @ C2, self.Bh @ D21) if p2 else (np.zeros((n, n)), np.zeros((n, m1)))
        if self.Dh is not None:
            Dh = self.Dh
            B1B2DD21 = B1 + B2 @ Dh @ D21
            C1D12DC2 = C1 + D12 @ Dh @ C2
            D11D12DD21 = D11 + D12 @ Dh @ D21
        else:  # strictly proper controller (DK = 0) or no measurement
            B1B2DD21, C1D12DC2, D11D12DD21 = B1, C1, D11
        M11 = A @ X + X @ A.T + B2 @ Ch + (B2 @ Ch).T
        M22 = A.T @ Y + Y @ A + BhC2 + BhC2.T
        M31 = B1B2DD21.T
        M32 = (Y @ B1 + BhD21).T
        M41 = C1 @ X + D12 @ Ch
        M42 = C1D12DC2
        M43 = D11D12DD21
        Im1, Ip1 = np.eye(m1), np.eye(p1)
        LX = cp.bmat([[M11, M31.T, M41.T], [M31, -gamma * Im1, M43.T], [M41, M43, -gamma * Ip1]])
        LY = cp.bmat([[M22, M32.T, M42.T], [M32, -gamma * Im1, M43.T], [M42, M43, -gamma * Ip1]])
        In = np.eye(n)
        cpl = cp.bmat([[X, t * In], [t * In, Y]])
        N = n + m1 + p1
        return [_sym(LX) << -margin * np.eye(N), _sym(LY) << -margin * np.eye(N),
                _sym(cpl) >> margin * np.eye(2 * n)]

    def values(self, gamma: float) -> dict[str, np.ndarray]:
        """The variables' values and the explicit ``Ahat`` (:func:`_ahat`) at level ``gamma``."""
        n, m1, m2, p1, p2 = self.dims
        v = {"X": self.X.value, "Y": self.Y.value, "Ch": self.Ch.value,
             "Bh": self.Bh.value if p2 else np.zeros((n, 0)),
             "Dh": self.Dh.value if self.Dh is not None else np.zeros((m2, p2))}
        v = {k: np.asarray(a, float) for k, a in v.items()}
        v["X"], v["Y"] = 0.5 * (v["X"] + v["X"].T), 0.5 * (v["Y"] + v["Y"].T)
        v["Ah"] = _ahat(self.g, v, gamma)
        return v


def _ahat(g: dict[str, np.ndarray], v: dict[str, np.ndarray], gamma: float) -> np.ndarray:
    """``Ahat`` making the full change-of-variables LMI negative wherever ``L_X, L_Y`` are.

    With the blocks ordered ``(x-side, y-side, w, z)`` and ``L31, L32, L33`` the
    couplings of the first two with ``(w, z)`` and the ``(w, z)`` block, the choice
    ``Ahat + (A + B2 Dhat C2)' = L32' L33^-1 L31`` zeroes the off-diagonal block
    of the Schur complement of ``L33``; what is left are the Schur complements of
    ``L_X`` and ``L_Y`` (the elimination of ``Ahat``, Gahinet & Apkarian 1994).
    """
    A, B1, B2, C1, C2 = g["A"], g["B1"], g["B2"], g["C1"], g["C2"]
    D11, D12, D21 = g["D11"], g["D12"], g["D21"]
    X, Y, Bh, Ch, Dh = v["X"], v["Y"], v["Bh"], v["Ch"], v["Dh"]
    m1, p1 = B1.shape[1], C1.shape[0]
    L31 = np.vstack([(B1 + B2 @ Dh @ D21).T, C1 @ X + D12 @ Ch])
    L32 = np.vstack([(Y @ B1 + Bh @ D21).T, C1 + D12 @ Dh @ C2])
    M43 = D11 + D12 @ Dh @ D21
    L33 = np.block([[-gamma * np.eye(m1), M43.T], [M43, -gamma * np.eye(p1)]])
    return L32.T @ la.solve(L33, L31, assume_a="sym") - (A + B2 @ Dh @ C2).T


def _reconstruct(g: dict[str, np.ndarray], v: dict[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    """Controller (AK, BK, CK, DK) from the LMI variables, ``M N' = I - XY`` by SVD."""
    A, B2, C2 = g["A"], g["B2"], g["C2"]
    X, Y = v["X"], v["Y"]
    n = A.shape[0]
    U, s, Vt = la.svd(np.eye(n) - X @ Y)
    M = U * np.sqrt(s)
    N = Vt.T * np.sqrt(s)
    DK = v["Dh"]
    CK = la.solve(M, (v["Ch"] - DK @ C2 @ X).T).T                     # (Ch - DK C2 X) M'^-1
    BK = la.solve(N, v["Bh"] - Y @ B2 @ DK)                            # N^-1 (Bh - Y B2 DK)
    inner = v["Ah"] - N @ BK @ C2 @ X - Y @ B2 @ CK @ M.T - Y @ (A + B2 @ DK @ C2) @ X
    AK = la.solve(M, la.solve(N, inner).T).T                           # N^-1 inner M'^-1
    return AK, BK, CK, DK


def _closed_loop(parts: dict[str, np.ndarray], K: control.StateSpace) -> control.StateSpace:
    """Lower LFT F_l(P, K) for D22 = 0 (the true plant's D22 is handled by the loop shift)."""
    A, B1, B2, C1, C2 = parts["A"], parts["B1"], parts["B2"], parts["C1"], parts["C2"]
    D11, D12, D21 = parts["D11"], parts["D12"], parts["D21"]
    AK, BK, CK, DK = (np.asarray(M, float) for M in (K.A, K.B, K.C, K.D))
    Acl = np.block([[A + B2 @ DK @ C2, B2 @ CK], [BK @ C2, AK]])
    Bcl = np.vstack([B1 + B2 @ DK @ D21, BK @ D21])
    Ccl = np.hstack([C1 + D12 @ DK @ C2, D12 @ CK])
    Dcl = D11 + D12 @ DK @ D21
    return control.ss(Acl, Bcl, Ccl, Dcl)


class _SDPLog:
    """Per-SDP wall, solver and compile (wall - solver) times, and solver iterations."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def solve(self, prob: cp.Problem, solver: str, tol: float, what: str) -> str:
        status, dt, info = _solve(prob, solver, tol)
        self.rows.append({"sdp": what, "status": status, "wall_s": dt, **info})
        return status

    @property
    def n_sdp(self) -> int:
        return len(self.rows)

    def summary(self) -> dict[str, Any]:
        wall = sum(r["wall_s"] for r in self.rows)
        solver = sum(r["solver_s"] for r in self.rows)
        return {"sdp": self.rows, "sdp_wall_s": wall, "sdp_solver_s": solver,
                "sdp_compile_s": wall - solver}


def _min_gamma(lmi: _OutputFeedbackLMI, solver: str, tol: float, method: str,
               gamma_max: float | None, log: _SDPLog) -> tuple[float, str]:
    """The minimized gamma (direct SDP or bisection on feasibility SDPs); the LMI holds its variables."""
    if method == "direct":
        gam = cp.Variable(nonneg=True)
        cons = lmi.constraints(gam)
        if gamma_max is not None:
            cons.append(gam <= gamma_max)
        prob = cp.Problem(cp.Minimize(gam), cons)
        status = log.solve(prob, solver, tol, "minimize gamma")
        if status not in _OK:
            rng = f"[0, {gamma_max}]" if gamma_max is not None else "[0, inf)"
            raise SynthesisError(f"H-infinity LMI: solver {solver} status '{status}' minimizing gamma "
                                 f"over {rng}; check stabilizability/detectability and the weights")
        return float(gam.value), status
    # bisection on feasibility problems (one compiled problem, gamma a parameter)
    gpar = cp.Parameter(nonneg=True)
    prob = cp.Problem(cp.Minimize(0), lmi.constraints(gpar))
    hi = gamma_max if gamma_max is not None else 1.0
    status = ""

    def feasible(gv: float) -> bool:
        nonlocal status
        gpar.value = gv
        status = log.solve(prob, solver, tol, f"feasibility at gamma={gv:.6g}")
        return status in _OK
    if gamma_max is None:
        while not feasible(hi):
            hi *= 4.0
            if hi > 1e12:
                raise SynthesisError(f"H-infinity LMI: solver {solver} found no feasible gamma in "
                                     f"[0, {hi:g}] (last status '{status}'); check stabilizability/"
                                     "detectability and the weights")
    elif not feasible(hi):
        raise SynthesisError(f"H-infinity LMI: no controller achieves gamma <= gamma_max={gamma_max} "
                             f"(solver {solver} status '{status}')")
    lo = 0.0
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    if gpar.value != hi:        # the variables of a feasible point at the final level
        feasible(hi)
    return hi, "optimal"


def hinfsyn_lmi(P: control.StateSpace, nmeas: int, ncon: int, *, gamma_tol: float = 1e-4,
                backoff: float = 0.01, solver: str = "CLARABEL", method: str = "direct",
                gamma_max: float | None = None, cond_limit: float = 1e10,
                require_regular: bool = True, strictly_proper: bool = False,
                rebuild: str = "if_needed") -> HinfResult:
    """Full-order output-feedback H-infinity synthesis by LMIs.

    Parameters
    ----------
    P : control.StateSpace
        Continuous generalized plant, inputs ``[w; u]``, outputs ``[z; y]``; the
        last ``ncon`` inputs are controls, the last ``nmeas`` outputs measurements.
    nmeas, ncon : int
        Numbers of measurements and controls.
    gamma_tol : float
        Relative gap tolerance of the gamma minimization (or the bisection).
    backoff : float
        Fraction by which gamma is raised before the controller is built
        (``0`` builds it from the minimizing solution itself).
    solver : str
        ``"CLARABEL"`` (default, interior point) or ``"SCS"``.
    method : str
        ``"direct"`` (gamma is the SDP objective) or ``"bisection"``.
    gamma_max : float, optional
        Upper limit on gamma; no controller below it is a :class:`SynthesisError`.
    cond_limit : float
        The backoff is multiplied by 4 (at most three times: 1 % grows to 64 %)
        while the rebuilt controller does not stabilize, its closed-loop norm
        exceeds the design level, or ``cond(I - XY)`` exceeds ``cond_limit``.
    require_regular : bool
        Reject problems with rank-deficient ``D12`` / ``D21``.
    strictly_proper : bool
        Constrain ``DK = 0`` (``Dhat = 0``): the controller rolls off at high
        frequency (gamma is then the optimum over strictly proper controllers).
    rebuild : str
        ``"if_needed"`` (default): the controller is first rebuilt from the
        minimizing solution and kept (one SDP in all) when it stabilizes,
        ``cond(I - XY) <= cond_limit`` and its independently computed closed-loop
        norm is at most ``(1 + backoff) gamma_lmi``; otherwise, and always with
        ``"always"``, it is rebuilt from the margin-maximizing SDP at the
        backed-off level (see the module notes).

    Returns
    -------
    HinfResult

    Raises
    ------
    SynthesisError
        Failed assumption (stabilizability, detectability, D12/D21 rank), an
        infeasible or failed SDP (the solver status and the gamma range), or a
        controller that does not stabilize the plant.
    ValueError
        Unknown ``method`` or ``solver`` (the message lists the valid ones).
    """
    _check_method_solver(method, solver)
    if rebuild not in REBUILDS:
        raise ValueError(f"rebuild={rebuild!r}: valid values are " + ", ".join(map(repr, REBUILDS)))
    if backoff < 0:
        raise ValueError(f"backoff={backoff}: must be >= 0")
    t_start = time.perf_counter()
    check_assumptions(P, nmeas, ncon, require_regular=require_regular)
    parts = _partition(P, nmeas, ncon)
    g, sc = _scale(parts)
    TT = _riccati_coordinates(g)
    coordinates = "diagonal"
    if TT is not None:
        g, coordinates = _transform_states(g, *TT), "riccati_balanced"
    lmi = _OutputFeedbackLMI(g, strictly_proper)
    n = lmi.dims[0]
    log = _SDPLog()
    gamma_lmi, status = _min_gamma(lmi, solver, gamma_tol, method, gamma_max, log)
    v0 = lmi.values(gamma_lmi)
    if method == "direct" and (coordinates == "diagonal"
                               or np.linalg.cond(np.eye(n) - v0["X"] @ v0["Y"]) > cond_limit):
        # poorly balanced: minimize again in coordinates balancing this solution's X and Y
        TT = _lmi_coordinates(v0["X"], v0["Y"])
        if TT is not None:
            g2 = _transform_states(g, *TT)
            lmi2 = _OutputFeedbackLMI(g2, strictly_proper)
            try:
                gamma2, status2 = _min_gamma(lmi2, solver, gamma_tol, method, gamma_max, log)
            except SynthesisError:
                gamma2 = np.inf
            if gamma2 < gamma_lmi:
                g, lmi, gamma_lmi, status = g2, lmi2, gamma2, status2
                coordinates += "+solution_balanced"
                v0 = lmi.values(gamma_lmi)

    def build(vv: dict[str, np.ndarray]) -> tuple:
        """Controller from the LMI variables, with its independent checks."""
        cIXY = float(np.linalg.cond(np.eye(n) - vv["X"] @ vv["Y"]))
        AK, BK, CK, DK = _reconstruct(g, vv)
        # undo the u / y scalings: u = su * u_s, y_s = sy * y
        su, sy = sc["u"], sc["y"]
        K0 = control.ss(AK, BK * sy[None, :], su[:, None] * CK, su[:, None] * DK * sy[None, :])
        cl = _closed_loop(parts, K0)
        stable = bool(np.max(la.eigvals(np.asarray(cl.A)).real) < 0)
        gamma, w_peak = hinf_norm(cl, rtol=1e-6) if stable else (np.inf, np.nan)
        return cIXY, K0, cl, stable, gamma, w_peak

    bo, margin, vv = backoff, 0.0, v0
    accepted = False
    if rebuild == "if_needed":
        # the minimizing solution itself: kept when its controller meets the backed-off level
        gd = gamma_lmi * (1.0 + backoff)
        cIXY, K0, cl, stable, gamma, w_peak = build(v0)
        accepted = stable and cIXY <= cond_limit and gamma <= gd * (1 + 1e-6)
        if accepted:
            rebuilt_from = "minimum"
    if not accepted:
        cap = _CAP_FACTOR * max(np.linalg.norm(v0["X"], 2), np.linalg.norm(v0["Y"], 2), 1.0)
        # the backed-off, margin-maximizing SDP: compiled once, gamma a parameter (DPP)
        gpar, sm = cp.Parameter(nonneg=True), cp.Variable()
        centre = cp.Problem(cp.Maximize(sm), lmi.constraints(gpar, 1.0, sm)
                            + [lmi.X << cap * np.eye(n), lmi.Y << cap * np.eye(n)])
        for attempt in range(_MAX_BACKOFF_STEPS):
            gd = gamma_lmi * (1.0 + bo)
            if bo == 0:
                vv, margin, rebuilt_from = v0, 0.0, "minimum"
            else:
                gpar.value = gd
                st = log.solve(centre, solver, gamma_tol, f"max margin at gamma={gd:.6g}")
                if st not in _OK + ("optimal_inaccurate",):
                    raise SynthesisError(f"H-infinity LMI: solver {solver} status '{st}' at the backed-off "
                                         f"level gamma={gd:.6g} (gamma range [{gamma_lmi:.6g}, {gd:.6g}])")
                vv, margin, rebuilt_from = lmi.values(gd), float(sm.value), "max_margin"
            cIXY, K0, cl, stable, gamma, w_peak = build(vv)
            if (stable and cIXY <= cond_limit and gamma <= gd * (1 + 1e-6)) or attempt == _MAX_BACKOFF_STEPS - 1:
                break
            bo = _BACKOFF_GROWTH * bo if bo > 0 else 0.01
    if not stable:
        raise SynthesisError(f"H-infinity LMI: the reconstructed controller does not stabilize the plant "
                             f"(gamma range [{gamma_lmi:.6g}, {gd:.6g}], backoff {100 * bo:g} %, "
                             f"cond(I-XY)={cIXY:.3g}); the problem is too ill-conditioned")
    if gamma > gd * (1 + 1e-6):
        raise SynthesisError(f"H-infinity LMI: the reconstructed controller's closed-loop norm {gamma:.6g} "
                             f"exceeds the design level {gd:.6g} (gamma range [{gamma_lmi:.6g}, {gd:.6g}], "
                             f"backoff {100 * bo:g} %, cond(I-XY)={cIXY:.3g}); the problem is too ill-conditioned")
    D22 = parts["D22"]
    K = control.feedback(K0, control.ss([], [], [], D22), sign=-1) if np.any(D22) else K0
    scaling = {k: np.asarray(a).tolist() for k, a in sc.items()}
    scaling["coordinates"] = coordinates
    scaling["rebuilt_from"] = rebuilt_from
    return HinfResult(controller=K, gamma=float(gamma), gamma_lmi=gamma_lmi, gamma_design=gd, backoff=bo,
                      closed_loop=cl, w_peak=float(w_peak), cond_X=float(np.linalg.cond(vv["X"])),
                      cond_Y=float(np.linalg.cond(vv["Y"])), cond_IXY=cIXY, lmi_margin=margin,
                      method=method, solver=solver, status=status,
                      solve_time=time.perf_counter() - t_start, n_sdp=log.n_sdp,
                      scaling=scaling, timings=log.summary())


# ----------------------------------------------------------------------------- state feedback
def hinf_state_feedback(P: control.StateSpace, ncon: int, *, gamma_tol: float = 1e-4,
                        backoff: float = 0.01, solver: str = "CLARABEL") -> StateFeedbackResult:
    """State-feedback H-infinity synthesis ``u = K x`` by LMIs (gamma minimized directly).

    Parameters
    ----------
    P : control.StateSpace
        Continuous plant, inputs ``[w; u]`` (last ``ncon`` are controls), all
        outputs are ``z``; the state is measured.
    ncon : int
    gamma_tol, backoff, solver
        As in :func:`hinfsyn_lmi`.

    Returns
    -------
    StateFeedbackResult
    """
    _check_method_solver("direct", solver)
    t_start = time.perf_counter()
    n = P.nstates
    # reuse the partition with no measurement: outputs are all z
    Pz = control.ss(P.A, P.B, np.vstack([P.C, np.zeros((1, n))]), np.vstack([P.D, np.zeros((1, P.ninputs))]))
    parts = _partition(Pz, 1, ncon)
    bad = _uncontrollable_unstable(parts["A"], parts["B2"])
    if bad:
        raise SynthesisError(f"(A, B2) is not stabilizable: modes {np.round(bad, 6).tolist()}")
    parts["C2"] = np.eye(n)
    parts["D21"] = np.zeros((n, parts["B1"].shape[1]))
    g, sc = _scale({**parts, "D22": np.zeros((n, ncon))})
    d = sc["state"]
    A, B1, B2, C1, D11, D12 = g["A"], g["B1"], g["B2"], g["C1"], g["D11"], g["D12"]
    m1, p1 = B1.shape[1], C1.shape[0]
    Q = cp.Variable((n, n), symmetric=True)
    W = cp.Variable((ncon, n))

    def cons(gamma: Any) -> list:
        L = cp.bmat([[A @ Q + Q @ A.T + B2 @ W + (B2 @ W).T, B1, (C1 @ Q + D12 @ W).T],
                     [B1.T, -gamma * np.eye(m1), D11.T],
                     [C1 @ Q + D12 @ W, D11, -gamma * np.eye(p1)]])
        return [_sym(L) << -_MARGIN * np.eye(L.shape[0]), Q >> _MARGIN * np.eye(n)]

    gam = cp.Variable(nonneg=True)
    status, _, _ = _solve(cp.Problem(cp.Minimize(gam), cons(gam)), solver, gamma_tol)
    if status not in _OK:
        raise SynthesisError(f"state-feedback H-infinity LMI: solver {solver} status '{status}' "
                             "minimizing gamma over [0, inf)")
    gamma_lmi = float(gam.value)
    gd = gamma_lmi * (1 + backoff)
    if backoff > 0:  # most-stable-Q solution at the backed-off level: minimize ||Q|| with Q >= I
        r = cp.Variable()
        st, _, _ = _solve(cp.Problem(cp.Minimize(r), cons(gd) + [Q >> np.eye(n) * 1e-3, Q << r * np.eye(n)]),
                       solver, gamma_tol)
        if st not in _OK + ("optimal_inaccurate",):
            raise SynthesisError(f"state-feedback H-infinity LMI: solver {solver} status '{st}' at "
                                 f"gamma={gd:.6g} (range [{gamma_lmi:.6g}, {gd:.6g}])")
    Qv, Wv = np.asarray(Q.value), np.asarray(W.value)
    Ks = la.solve(0.5 * (Qv + Qv.T), Wv.T, assume_a="pos").T             # W Q^-1 (scaled coordinates)
    K = (sc["u"][:, None] * Ks) / d[None, :]                              # u = su Ks D^-1 x
    Acl = parts["A"] + parts["B2"] @ K
    cl = control.ss(Acl, parts["B1"], parts["C1"] + parts["D12"] @ K, parts["D11"])
    if np.max(la.eigvals(Acl).real) >= 0:
        raise SynthesisError("state-feedback H-infinity: the gain does not stabilize the plant")
    gamma, _ = hinf_norm(cl, rtol=1e-6)
    return StateFeedbackResult(K=K, gamma=float(gamma), gamma_lmi=gamma_lmi, gamma_design=gd, backoff=backoff,
                               closed_loop=cl, cond_Q=float(np.linalg.cond(Qv)), solver=solver,
                               status=status, solve_time=time.perf_counter() - t_start)
