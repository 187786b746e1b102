"""Time simulation of the nonlinear arm: the loop, its result and torque inputs."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .._blas import single_threaded_blas
from .feedforward import feedforward
from .integrator import GeneralizedAlpha
from .nonlinear import NonlinearArm
from .rigid import RigidArm
from .trajectory import JointReference

__all__ = ["SimulationResult", "simulate_nonlinear", "pulse_torque", "feedforward_torque", "TorqueFunction"]

#: ``torque_fn(t, q, qd) -> tau``: motor torques (2,) in N m held over [t, t + dt).
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A nonlinear-arm time history (K samples at t = 0, dt, ..., possibly cut short).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time (s).
    q, qd : ndarray, shape (K, n)
        Generalized coordinates and rates (see :mod:`flexctl.dynamics.nonlinear`).
    tau : ndarray, shape (K, 2)
        Torques (N m) held from t[k] to t[k+1] (the last row repeats the last torque).
    theta : ndarray, shape (K, 2)
        Absolute joint angles (theta1, theta2) (rad).
    alpha : ndarray, shape (K,)
        Relative joint-2 angle theta2 - theta1 - psi_N,1 (rad).
    tip_xy : ndarray, shape (K, 2)
        Cartesian tip position (m).
    tip : ndarray, shape (K,)
        Tip displacement across the ground x axis (m): the linear model's ``tip``.
    tip_transverse : ndarray, shape (K,)
        Tip distance from the line of the straight arm at angle theta1 (m).
    tip_deflection : ndarray, shape (K,)
        Elastic tip deflection of link 2 in its root-clamped frame (m).
    energy : ndarray, shape (K,)
        Kinetic plus strain energy (J).
    angular_momentum : ndarray, shape (K,)
        Total angular momentum about joint 1 (kg m^2/s).
    completed : bool
        True when the run reached ``t_final``.
    diverged : bool
        True when it stopped because the integration failed or blew up.
    message : str
        Why it stopped (empty when completed).
    wall_time : float
        Seconds of wall time in the time loop.
    newton_iterations, factorizations : int
        Integrator work.
    dt, rho_inf : float
    full_retries, halved_steps : int
        Steps whose Newton iterations failed at first and were retried with full Newton,
        and those that then needed sub-steps (:class:`~flexctl.dynamics.integrator.GeneralizedAlpha`).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    tip_xy: np.ndarray
    tip: np.ndarray
    tip_transverse: np.ndarray
    tip_deflection: np.ndarray
    energy: np.ndarray
    angular_momentum: np.ndarray
    completed: bool
    diverged: bool
    message: str
    wall_time: float
    newton_iterations: int
    factorizations: int
    dt: float
    rho_inf: float
    full_retries: int = 0
    halved_steps: int = 0

    def output(self, arm: NonlinearArm, name: str) -> np.ndarray:
        """Any output of :data:`~flexctl.dynamics.nonlinear.NL_OUTPUT_NAMES` along the run."""
        return arm.outputs(self.q, self.qd)[name]


def pulse_torque(amplitude: Sequence[float] = (0.01, 0.0), duration: float = 0.1, start: float = 0.0
                 ) -> TorqueFunction:
    """Rectangular torque pulse ``amplitude`` (N m, (tau1, tau2)) on ``[start, start + duration)`` (s)."""
    amp = np.asarray(amplitude, float).ravel()
    zero = np.zeros(2)
    t0, t1 = float(start), float(start) + float(duration)

    def fn(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        # half-step guard so that a pulse on the step grid covers exactly round(duration/dt) steps
        return amp if t0 - 1e-12 <= t < t1 - 1e-12 else zero
    return fn


def feedforward_torque(rigid: RigidArm, traj: JointReference) -> TorqueFunction:
    """Open-loop rigid-body feed-forward along ``traj`` (sampled at the step start)."""
    def fn(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return feedforward(rigid, traj, float(t))
    return fn


def simulate_nonlinear(arm: NonlinearArm, q0: np.ndarray, qd0: np.ndarray, torque_fn: TorqueFunction,
                       t_final: float, dt: float = 5e-4, *, rho_inf: float = 1.0, newton: str = "modified",
                       tol: float = 1e-8, max_deflection: float | None = None) -> SimulationResult:
    """Integrate the nonlinear arm with torques from ``torque_fn`` (zero-order hold per step).

    Parameters
    ----------
    arm : NonlinearArm
    q0, qd0 : ndarray, shape (n,)
        Initial coordinates and rates.
    torque_fn : callable
        ``torque_fn(t, q, qd) -> tau`` (N m, shape (2,)), called at the start of every step.
    t_final : float
        End time (s).
    dt : float
        Step (s).
    rho_inf, newton, tol
        Passed to :class:`~flexctl.dynamics.integrator.GeneralizedAlpha`.
    max_deflection : float, optional
        Stop as diverged when any elastic displacement w exceeds this (m; default half
        of the shorter link) or any elastic rotation psi exceeds pi/2.  In the chord frame
        this is a hard geometric bound: a point of an inextensible link at arc length s lies
        within min(s, L - s) <= L/2 of the chord through its ends, so |w| > L/2 can only
        come from a diverging run.  In the root frame it marks the end of the model's
        validity (linear strain, no axial shortening: the link is then stretched by
        ~sqrt(1 + (2 w / L)^2) - 1 = 40 %); use ``frame="chord"`` for large motions.

    Returns
    -------
    SimulationResult
        Cut short (``completed=False, diverged=True`` and a message) if the Newton
        iterations fail or the state blows up; never raises for that.
    """
    n_steps = int(round(float(t_final) / dt))
    if n_steps < 1:
        raise ValueError(f"t_final={t_final!r}: must be at least one step dt={dt}")
    integ = GeneralizedAlpha(arm, dt, rho_inf, newton=newton, tol=tol)
    lim = 0.5 * min(arm.params.link1.length, arm.params.link2.length) if max_deflection is None \
        else float(max_deflection)
    n = arm.ndof
    Q = np.empty((n_steps + 1, n))
    V = np.empty((n_steps + 1, n))
    TAU = np.empty((n_steps + 1, 2))
    Q[0], V[0] = q0, qd0
    # the torque enters each step at its end (see GeneralizedAlpha): start from the acceleration
    # of the untorqued state, as if the torque had been zero before t = 0
    integ.reset(Q[0], V[0], 0.0)
    tau = np.zeros(2)
    last, message, diverged = 0, "", False
    t_start = time.perf_counter()
    with single_threaded_blas():         # one BLAS thread for the whole run (shared cores)
        for k in range(n_steps):
            tau = np.asarray(torque_fn(k * dt, Q[k], V[k]), float).ravel()
            TAU[k] = tau
            if not np.all(np.isfinite(tau)):
                message, diverged = f"torque not finite at t={k * dt:.6g} s", True
                break
            ok = integ.step(tau)
            if not ok:
                message, diverged = f"Newton iterations failed to converge at t={(k + 1) * dt:.6g} s", True
                break
            q, v = integ.q, integ.v
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                message, diverged = f"state not finite at t={(k + 1) * dt:.6g} s", True
                break
            w, psi = arm.elastic_parts(q)
            wmax, pmax = np.max(np.abs(w), initial=0.0), np.max(np.abs(psi))
            if wmax > lim or pmax > 0.5 * np.pi:
                message, diverged = (f"elastic deflection {wmax:.3g} m (limit {lim:.3g}) or rotation {pmax:.3g} rad "
                                     f"(limit pi/2) exceeded at t={(k + 1) * dt:.6g} s"), True
                break
            Q[k + 1], V[k + 1] = q, v
            last = k + 1
    wall = time.perf_counter() - t_start
    K = last + 1
    Q, V, TAU = Q[:K], V[:K], TAU[:K]
    TAU[-1] = TAU[max(K - 2, 0)] if K > 1 else tau
    return _result(arm, Q, V, TAU, dt, rho_inf, completed=last == n_steps, diverged=diverged, message=message,
                   wall=wall, iterations=integ.iterations, factorizations=integ.factorizations,
                   full_retries=integ.full_retries, halved_steps=integ.halved_steps)


def _result(arm, Q, V, TAU, dt, rho_inf, *, completed, diverged, message, wall, iterations, factorizations,
            full_retries=0, halved_steps=0) -> SimulationResult:
    out = arm.outputs(Q, V)
    MV = arm.inertial_force(Q, np.zeros_like(V), V)            # M(q) q' per sample (h vanishes at zero rate)
    T = 0.5 * np.einsum("ki,ki->k", V, MV)
    U = 0.5 * np.einsum("ki,ki->k", Q, Q @ arm.K)
    return SimulationResult(
        t=np.arange(Q.shape[0]) * dt, q=Q, qd=V, tau=TAU, theta=Q[:, :2].copy(), alpha=out["alpha"],
        tip_xy=out["tip_xy"], tip=out["tip"], tip_transverse=out["tip_transverse"],
        tip_deflection=out["tip_deflection"], energy=T + U, angular_momentum=MV[:, 0] + MV[:, 1],
        completed=bool(completed), diverged=bool(diverged), message=message, wall_time=float(wall),
        newton_iterations=int(iterations), factorizations=int(factorizations), dt=float(dt),
        rho_inf=float(rho_inf), full_retries=int(full_retries), halved_steps=int(halved_steps))
