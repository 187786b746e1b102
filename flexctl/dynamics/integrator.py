"""Generalized-alpha time integration of the nonlinear arm (Chung & Hulbert 1993, in the
form of Arnold & Bruls 2007 that satisfies the equations of motion at every step end).

For ``M(q) q'' + h(q, q') + K q + C q' = F tau`` with the torque held over each step
(zero-order hold), one step from (q_n, v_n, q''_n, a_n) solves for q''_{n+1}::

    (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) q''_{n+1} + alpha_f q''_n
    q_{n+1} = q_n + h v_n + h^2 (1/2 - beta) a_n + h^2 beta a_{n+1}
    v_{n+1} = v_n + h (1 - gamma) a_n + h gamma a_{n+1}
    M(q_{n+1}) q''_{n+1} + h(q_{n+1}, v_{n+1}) + K q_{n+1} + C v_{n+1} = F tau_n

with alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1), gamma = 1/2 + alpha_f - alpha_m,
beta = (gamma + 1/2)^2 / 4: second order, unconditionally stable for linear problems,
high-frequency spectral radius ``rho_inf`` (1: average acceleration, no numerical damping).
The torque enters the equation at the step end, so a torque held over [t_n, t_{n+1}) acts
like a ZOH delayed by half a step (for rho_inf = 1 each step sees the mean of the previous
and the new torque).  Re-evaluating q''_n with the new torque at every change (an exact
ZOH) was tried and rejected: without a hub inertia the root node's rotary inertia is tiny
(~3e-9 kg m^2 for the seed arm), so every torque step kicks the unresolved ~20 kHz FE modes
with accelerations ~1e5 rad/s^2 and the Newton iterations fail.

Newton iterations solve with the exact iteration matrix
``S = M + c_q dQ/dq + c_v dQ/dq' + c_q K + c_v C`` (``c_q = h^2 beta (1 - alpha_f)/(1 - alpha_m)``,
``c_v = h gamma (1 - alpha_f)/(1 - alpha_m)``, Q = M q'' + h).  Off the border coordinates
b = (theta1, theta2, w_N,1) S is ``c_q K + c_v C`` plus a diagonal that only changes through the
tiny centrifugal term, so its non-border block is inverted once per run and the border rows
and columns (:meth:`NonlinearArm.iteration_parts`) enter each step through a 3x3 Schur
complement: every step uses the exact tangent at its first iterate for O(n^2) work.
``newton="full"`` re-inverts the whole matrix at every iteration (a check, slow).

Recovery: when the iterations of a step fail, the step is retried from the same state
with a fresh iteration matrix rebuilt at every iteration (full Newton), then split into
2, 4, ... ``2**max_halvings`` sub-steps with the same held torque (each sub-step again
modified then full Newton) before the step is declared failed.  ``full_retries`` and
``halved_steps`` count how often this happened; a step that converges after either is
as accurate as any other (same tolerance), and sub-steps only make it more accurate.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la

from .nonlinear import NonlinearArm

__all__ = ["GeneralizedAlpha", "NEWTON_METHODS", "generalized_alpha_parameters"]

NEWTON_METHODS = ("modified", "full")


def generalized_alpha_parameters(rho_inf: float) -> tuple[float, float, float, float]:
    """(alpha_m, alpha_f, gamma, beta) of the generalized-alpha method for rho_inf in [0, 1]."""
    r = float(rho_inf)
    if not (0.0 <= r <= 1.0):
        raise ValueError(f"rho_inf={rho_inf!r}: must lie in [0, 1]")
    am = (2 * r - 1) / (r + 1)
    af = r / (r + 1)
    g = 0.5 + af - am
    return am, af, g, 0.25 * (g + 0.5) ** 2


class GeneralizedAlpha:
    """Fixed-step implicit integrator of a :class:`NonlinearArm`.

    Parameters
    ----------
    arm : NonlinearArm
    dt : float
        Step (s).
    rho_inf : float
        High-frequency spectral radius in [0, 1]; 1 = average acceleration (energy
        conserving for linear problems), < 1 damps the unresolved FE modes.
    newton : {'modified', 'full'}
    tol, atol : float
        Newton stops when the position correction ``c_q |dq''|`` is below
        ``tol * |q_{n+1} - q_n| + atol`` (infinity norms; m or rad).
    max_iter : int
        Iterations allowed per step before the iteration matrix is rebuilt (once) and then
        the step is declared failed.
    refresh_ratio : float
        Rebuild the constant block at the next step when the second iteration contracted
        by less than this (its centrifugal diagonal has drifted).
    max_halvings : int
        On a failed step, retry with full Newton, then with up to ``2**max_halvings``
        sub-steps (0: no retry at all, the step just fails).

    Attributes
    ----------
    iterations : int
        Newton iterations so far.  ``factorizations``: inversions of the constant block;
        ``updates``: border (Schur) updates.
    full_retries : int
        Steps whose first attempt failed and that were retried with full Newton.
    halved_steps : int
        Steps that needed sub-steps (after the full-Newton retry failed too).
    substeps : int
        Sub-steps taken by those steps in total.
    """

    def __init__(self, arm: NonlinearArm, dt: float = 5e-4, rho_inf: float = 1.0, *, newton: str = "modified",
                 tol: float = 1e-8, atol: float = 1e-15, max_iter: int = 25, refresh_ratio: float = 0.05,
                 max_halvings: int = 4):
        if newton not in NEWTON_METHODS:
            raise ValueError(f"newton={newton!r}: must be one of {NEWTON_METHODS}")
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt={dt!r}: must be a finite number > 0 (s)")
        if int(max_halvings) < 0:
            raise ValueError(f"max_halvings={max_halvings!r}: must be an integer >= 0")
        self.arm, self.rho_inf, self.newton = arm, float(rho_inf), newton
        self.am, self.af, self.gamma, self.beta = generalized_alpha_parameters(rho_inf)
        self._set_dt(dt)
        self.max_halvings = int(max_halvings)
        self.full_retries = 0
        self.halved_steps = 0
        self.substeps = 0
        self.tol, self.atol, self.max_iter, self.refresh_ratio = float(tol), float(atol), int(max_iter), float(refresh_ratio)
        self._KC = np.hstack([arm.K, arm.C])
        self.iterations = 0
        self.factorizations = 0
        self._Srr_inv: np.ndarray | None = None
        self._refresh = True
        self.updates = 0

    def _set_dt(self, dt: float) -> None:
        self.dt = dt
        r = (1 - self.af) / (1 - self.am)
        self.cq, self.cv = dt * dt * self.beta * r, dt * self.gamma * r

    # -- state ------------------------------------------------------------------------------
    def reset(self, q0: np.ndarray, qd0: np.ndarray, t0: float = 0.0, tau0: np.ndarray | None = None) -> None:
        """Start at (q0, qd0) (shape (n,)) at time ``t0`` (s) with the consistent acceleration
        under ``tau0`` (default zero torque)."""
        n = self.arm.ndof
        q0, qd0 = np.array(q0, float).ravel(), np.array(qd0, float).ravel()
        if q0.shape != (n,) or qd0.shape != (n,):
            raise ValueError(f"q0, qd0: shapes {q0.shape}, {qd0.shape}; expected ({n},)")
        self._tau = np.zeros(2) if tau0 is None else np.array(tau0, float).ravel()
        self.t, self.q, self.v = float(t0), q0, qd0
        self.qdd = self.arm.acceleration(q0, qd0, self._tau)
        self.a = self.qdd.copy()
        self._refresh = True
        self.steps = 0

    @property
    def state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(t, q, qd): time (s), coordinates and rates (copies)."""
        return self.t, self.q.copy(), self.v.copy()

    # -- Newton ------------------------------------------------------------------------------
    def _build(self, q: np.ndarray, v: np.ndarray, x: np.ndarray) -> None:
        """Invert the non-border block S_rr of the iteration matrix (constant but for the tiny
        centrifugal diagonal ``-c_q m omega^2``, taken at the build point)."""
        arm = self.arm
        bidx, rows, cols, diag = arm.iteration_parts(q, v, x, self.cq, self.cv)
        r = np.setdiff1d(np.arange(arm.ndof), bidx)
        S = self.cv * arm.C + self.cq * arm.K
        S[np.diag_indices_from(S)] += diag
        self._Srr_inv = la.inv(S[np.ix_(r, r)], check_finite=False)
        self._b, self._r = bidx, r
        self._border = None
        self._CK_br = (self.cv * arm.C + self.cq * arm.K)[bidx, :]
        self._CK_rb = (self.cv * arm.C + self.cq * arm.K)[:, bidx]
        self.factorizations += 1
        self._update(q, v, x)

    def _update(self, q: np.ndarray, v: np.ndarray, x: np.ndarray) -> None:
        """Exact border rows/columns of the iteration matrix at (q, v, x): Schur complement
        on (theta1, theta2, w_N,1) with the stored inverse of the constant block, O(n^2)."""
        bidx, rows, cols, _ = self.arm.iteration_parts(q, v, x, self.cq, self.cv)
        r = self._r
        Sb = rows + self._CK_br                      # S[b, :]
        Sc = cols + self._CK_rb                      # S[:, b] (rows b: C, K parts only, not used)
        S_br, S_rb, S_bb = Sb[:, r], Sc[r, :], Sb[:, bidx]
        W = self._Srr_inv @ S_rb                     # (n-3, 3)
        schur = S_bb - S_br @ W
        self._border = (S_br, W, np.linalg.inv(schur))
        self.updates += 1

    def _solve(self, R: np.ndarray) -> np.ndarray:
        S_br, W, Sinv = self._border
        b, r = self._b, self._r
        y = self._Srr_inv @ R[r]
        xb = Sinv @ (R[b] - S_br @ y)
        out = np.empty_like(R)
        out[b] = xb
        out[r] = y - W @ xb
        return out

    def step(self, tau: np.ndarray) -> bool:
        """Advance one step with ``tau`` (N m, shape (2,)) held.  Returns True on convergence;
        on failure the state is left at the last converged step.  (Drivers that step many times
        run inside :func:`~flexctl._blas.single_threaded_blas`.)"""
        if self._step(tau):
            return True
        if self.max_halvings == 0:
            return False
        saved = (self.t, self.q, self.v, self.qdd, self.a, self._tau, self.steps)
        self.full_retries += 1
        if self._step(tau, full=True):
            self._refresh = True
            return True
        dt = self.dt
        ok = False
        for level in range(1, self.max_halvings + 1):
            m = 2 ** level
            self.t, self.q, self.v, self.qdd, self.a, self._tau, self.steps = saved
            self._set_dt(dt / m)
            self._refresh = True
            ok = True
            for _ in range(m):
                self.substeps += 1
                if not (self._step(tau) or self._step(tau, full=True)):
                    ok = False
                    break
            if ok:
                break
        self._set_dt(dt)
        self._refresh = True
        if not ok:
            self.t, self.q, self.v, self.qdd, self.a, self._tau, self.steps = saved
            return False
        self.halved_steps += 1
        self.t, self.steps = saved[0] + dt, saved[6] + 1
        return True

    def advance(self, tau: np.ndarray, m: int) -> bool:
        """``m`` calls of :meth:`step` with ``tau`` held; False at the first that fails."""
        return all(self.step(tau) for _ in range(int(m)))

    def _step(self, tau: np.ndarray, full: bool = False) -> bool:
        arm = self.arm
        tau = np.asarray(tau, float).ravel()
        q, v, qdd, a = self.q, self.v, self.qdd, self.a
        q_guess = q + self.dt * v + 0.5 * self.dt**2 * qdd      # predictor: Taylor
        h, am, af, g, b = self.dt, self.am, self.af, self.gamma, self.beta
        abase = (af * qdd - am * a) / (1 - am)
        qb = q + h * v + h * h * ((0.5 - b) * a + b * abase)
        vb = v + h * ((1 - g) * a + g * abase)
        Ftau = arm.F @ tau
        KC = self._KC
        cq, cv = self.cq, self.cv
        x = (q_guess - qb) / cq
        inertial = arm._inertial_1d
        full = full or self.newton == "full"
        rebuilt = False
        prev, ratio, ratio12, k, ks = np.inf, 0.0, 0.0, 0, 0
        while True:
            qn = qb + cq * x
            vn = vb + cv * x
            if self._Srr_inv is None or self._refresh or full:
                self._build(qn, vn, x)
                self._refresh = False
            elif (ks == 0 and k > 0) or k == 1:
                # first iteration with the previous step's border, then the exact one at the
                # first iterate (the predictor's stiff-mode accelerations are poor)
                self._update(qn, vn, x)
            R = inertial(qn, vn, x) + KC @ np.concatenate([qn, vn]) - Ftau
            dx = self._solve(R)
            x -= dx
            k += 1
            ks += 1
            err = float(np.max(np.abs(dx)))
            if not np.isfinite(err):
                self.iterations += k
                return False
            ratio = err / prev if np.isfinite(prev) and prev > 0 else 0.0
            prev = err
            if ks == 2:
                ratio12 = ratio
            dq = cq * err                       # size of the position correction
            if dq <= self.tol * float(np.max(np.abs(qn - q))) + self.atol or err == 0.0:
                break
            if k >= 2 and ratio > 0.5 and dq <= 1e-9 * float(np.max(np.abs(qn))):
                break                           # stalled at the round-off floor of K q
            if ks >= 2 and ratio > 0.01 and not full:
                ks = 0                          # slow: refresh the border tangent at this iterate
            if k >= self.max_iter or (k >= 4 and ratio > 0.5):
                if rebuilt or full:
                    self.iterations += k
                    return False
                self._refresh, rebuilt, prev, ks = True, True, np.inf, 0
        self.iterations += k
        if k > 1 and ratio12 > self.refresh_ratio:
            self._refresh = True
        a_new = abase + (1 - af) / (1 - am) * x
        self.q = qb + cq * x
        self.v = vb + cv * x
        self.qdd, self.a, self._tau = x, a_new, tau
        self.t += h
        self.steps += 1
        return True
