"""H-infinity synthesis by linear matrix inequalities: the LMI formulation and the synthesis driver.

Output feedback (:func:`hinfsyn_lmi`) solves the change-of-variables form of the bounded-real
lemma (Scherer, Gahinet & Chilali 1997) with the controller's state matrix eliminated
(Gahinet & Apkarian 1994): two LMIs ``L_X, L_Y < 0`` and the coupling ``[X I; I Y] > 0``,
all linear in ``gamma``, which is minimized directly (one SDP; ``method="bisection"`` is
offered as a check).  The controller is rebuilt from the minimizing solution when it meets
``(1 + backoff) gamma`` (checked by an independent closed-loop norm,
:func:`flexctl.lti.norms.hinf_norm`), otherwise from a margin-maximizing SDP at the
backed-off level.  State feedback (:func:`hinf_state_feedback`) solves the bounded-real
lemma in ``Q = P^-1``, ``W = K Q``.

The derivation, the elimination, the choice of ``Ahat`` and the numerics (plant scaling,
Riccati-balanced coordinates, backoff, reconstruction) are in ``docs/theory/hinf_lmi.md``.
The plant is prepared by :mod:`flexctl.synthesis.hinf_scaling` (partition, assumptions,
scaling, coordinates) and the SDPs are solved by :mod:`flexctl.synthesis.sdp`.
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
from ..lti.loops import lower_lft
from ..lti.norms import hinf_norm
from ..settings import HINF_METHODS as METHODS
from ..settings import HINF_REBUILDS as REBUILDS
from .hinf_scaling import (check_assumptions, lmi_coordinates, partition, riccati_coordinates, scale_plant,
                           transform_states, unstable_uncontrollable_modes)
from .sdp import FEAS_TOL, OK, SOLVERS, SDPLog, solve_sdp, sym

__all__ = ["HinfResult", "StateFeedbackResult", "hinfsyn_lmi", "hinf_state_feedback", "METHODS", "REBUILDS"]

_MARGIN = 100 * FEAS_TOL   # strict-inequality margin on the scaled LMIs
_MAX_BACKOFF_STEPS = 4     # backoff, 4x, 16x, 64x before giving up (1 % -> 64 %)
_BACKOFF_GROWTH = 4.0
_CAP_FACTOR = 10.0         # backed-off SDP: X, Y <= 10 x the norms of the minimizing solution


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


def _check_method_solver(method: str, solver: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method={method!r}: valid methods are " + ", ".join(map(repr, METHODS)))
    if solver not in SOLVERS:
        raise ValueError(f"solver={solver!r}: valid solvers are " + ", ".join(map(repr, SOLVERS)))


# ----------------------------------------------------------------------------- output feedback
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
        return [sym(LX) << -margin * np.eye(N), sym(LY) << -margin * np.eye(N),
                sym(cpl) >> margin * np.eye(2 * n)]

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
    """``F_l(P, K)`` of the partitioned plant with ``D22 = 0`` (the true plant's ``D22`` is handled
    by the loop shift ``K = (I + K0 D22)^-1 K0``)."""
    B = np.hstack([parts["B1"], parts["B2"]])
    C = np.vstack([parts["C1"], parts["C2"]])
    D = np.block([[parts["D11"], parts["D12"]], [parts["D21"], np.zeros_like(parts["D22"])]])
    return lower_lft(control.ss(parts["A"], B, C, D), K, C.shape[0] - parts["C1"].shape[0], parts["B2"].shape[1])


def _min_gamma(lmi: _OutputFeedbackLMI, solver: str, tol: float, method: str,
               gamma_max: float | None, log: SDPLog) -> tuple[float, str]:
    """The minimized gamma (direct SDP or bisection on feasibility SDPs); the LMI holds its variables."""
    if method == "direct":
        gam = cp.Variable(nonneg=True)
        cons = lmi.constraints(gam)
        if gamma_max is not None:
            cons.append(gam <= gamma_max)
        prob = cp.Problem(cp.Minimize(gam), cons)
        status = log.solve(prob, solver, tol, "minimize gamma")
        if status not in OK:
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
        return status in OK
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
        backed-off level (``docs/theory/hinf_lmi.md``).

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
    parts = partition(P, nmeas, ncon)
    g, sc = scale_plant(parts)
    TT = riccati_coordinates(g)
    coordinates = "diagonal"
    if TT is not None:
        g, coordinates = transform_states(g, *TT), "riccati_balanced"
    lmi = _OutputFeedbackLMI(g, strictly_proper)
    n = lmi.dims[0]
    log = SDPLog()
    gamma_lmi, status = _min_gamma(lmi, solver, gamma_tol, method, gamma_max, log)
    v0 = lmi.values(gamma_lmi)
    if method == "direct" and (coordinates == "diagonal"
                               or np.linalg.cond(np.eye(n) - v0["X"] @ v0["Y"]) > cond_limit):
        # poorly balanced: minimize again in coordinates balancing this solution's X and Y
        TT = lmi_coordinates(v0["X"], v0["Y"])
        if TT is not None:
            g2 = transform_states(g, *TT)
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
                if st not in OK + ("optimal_inaccurate",):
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
    parts = partition(Pz, 1, ncon)
    bad = unstable_uncontrollable_modes(parts["A"], parts["B2"])
    if bad:
        raise SynthesisError(f"(A, B2) is not stabilizable: modes {np.round(bad, 6).tolist()}")
    parts["C2"] = np.eye(n)
    parts["D21"] = np.zeros((n, parts["B1"].shape[1]))
    g, sc = scale_plant({**parts, "D22": np.zeros((n, ncon))})
    d = sc["state"]
    A, B1, B2, C1, D11, D12 = g["A"], g["B1"], g["B2"], g["C1"], g["D11"], g["D12"]
    m1, p1 = B1.shape[1], C1.shape[0]
    Q = cp.Variable((n, n), symmetric=True)
    W = cp.Variable((ncon, n))

    def cons(gamma: Any) -> list:
        L = cp.bmat([[A @ Q + Q @ A.T + B2 @ W + (B2 @ W).T, B1, (C1 @ Q + D12 @ W).T],
                     [B1.T, -gamma * np.eye(m1), D11.T],
                     [C1 @ Q + D12 @ W, D11, -gamma * np.eye(p1)]])
        return [sym(L) << -_MARGIN * np.eye(L.shape[0]), Q >> _MARGIN * np.eye(n)]

    gam = cp.Variable(nonneg=True)
    status, _, _ = solve_sdp(cp.Problem(cp.Minimize(gam), cons(gam)), solver, gamma_tol)
    if status not in OK:
        raise SynthesisError(f"state-feedback H-infinity LMI: solver {solver} status '{status}' "
                             "minimizing gamma over [0, inf)")
    gamma_lmi = float(gam.value)
    gd = gamma_lmi * (1 + backoff)
    if backoff > 0:  # most-stable-Q solution at the backed-off level: minimize ||Q|| with Q >= I
        r = cp.Variable()
        st, _, _ = solve_sdp(cp.Problem(cp.Minimize(r), cons(gd) + [Q >> np.eye(n) * 1e-3, Q << r * np.eye(n)]),
                       solver, gamma_tol)
        if st not in OK + ("optimal_inaccurate",):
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
