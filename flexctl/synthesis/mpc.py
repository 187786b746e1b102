"""Linear MPC on the reduced model, with a Kalman filter and an offset-free disturbance model.

Like :mod:`flexctl.synthesis.lqg`, the controller acts on the deviation from the
rigid-body reference: the design-model state ``x`` is the deviation of the
reduced model from the rigid trajectory, the measured deviation is ``y - r`` and
the output is the torque correction ``u`` added to the feed-forward.

Per sample (``dt``, ZOH model ``x+ = Ad x + Bd u``), :meth:`MPCRuntime.step`:

1. Kalman measurement update of ``[x; d]`` from ``y - r`` (``d``: the integrating
   disturbances of :class:`DisturbanceModel` when ``offset_free``; current-estimate form,
   gain of :func:`flexctl.synthesis.lqg.dkalman`); with ``static_correction`` the measured
   deviation first loses ``D tau_prev``, the static compliance of the modes the
   reduction discarded times the held total torque;
2. the steady target ``(x_s, u_s) = (Tx d, Tu d)`` that holds the tracked joint outputs at
   their references against ``d`` (:func:`disturbance_model`), and the parametric QP of
   :mod:`flexctl.synthesis.mpc_qp` in the deviations from it, ``x - x_s`` and ``u - u_s`` (so
   the steady correction ``u_s`` is free of cost: no tracking offset), with the hard bounds
   ``-limit_j <= tau_ff_j,k + u_j,k <= limit_j`` over the horizon (``tau_ff`` from
   :meth:`MPCRuntime.set_feedforward`) and the soft tip-deflection bound; with
   ``feedforward_preview`` the prediction carries the known
   excitation ``Bf tau_ff,k`` of the flexible states (``Bf``: ``Bd`` with the rigid
   rows zeroed, since the rigid motion the feed-forward causes is the reference);
3. on a failed solve applies the fallback: the previous plan shifted by the steps
   elapsed since it was computed, else the unconstrained LQR gain (the MPC's own
   terminal Riccati solution), both clipped to the bounds; each is counted;
4. Kalman time update with the applied ``u`` (and ``Bf tau_ff,0``).

With ``feedforward_disturbance > 0`` (as :mod:`flexctl.synthesis.lqg`) the model also carries
``nu`` first-order torque disturbances ``d_f`` on the flexible states (``x+ = Ad x + Bd u + Bf d_f``,
``d_f+ = exp(-2 pi f dt) d_f``): they are part of the prediction model (uncontrollable, stable), so
the Kalman filter estimates what the preview mispredicts (unmodelled and nonlinear response to the
feed-forward), the QP predicts its decay, and the terminal Riccati gain and the linear equivalent
include it.

With ``feedforward_gain_std > 0`` the filter also estimates the gain error ``Theta`` (2 x 2, constant)
of the rigid-body feed-forward, ``x+ = Ad x + Bd u + Br Theta tau_ff`` (``Br``: ``Bd``'s rigid-body rows,
:class:`FeedforwardGain`): with an unknown payload (rigid-body inertia ``J_true`` instead of ``J_nom``)
the feed-forward ``tau_ff = J_nom q''_ref`` leaves the rigid-body acceleration error
``(J_true^-1 - J_nom^-1) tau_ff = J_nom^-1 Theta tau_ff``, ``Theta = J_nom J_true^-1 - I``: proportional
to the reference acceleration, which an integrating disturbance follows only with the lag of its
(necessarily slow) estimate.  The term
is bilinear in ``(Theta, tau_ff)`` with ``tau_ff`` known, so the filter of ``[x; d; Theta]`` is the
time-varying Kalman filter of that model (its covariance propagated every sample), and the QP predicts
``Br Theta tau_ff,k`` over the horizon from the previewed feed-forward, as it predicts ``Bf tau_ff,k``.
Without feed-forward the ``Theta`` columns decouple: the covariance's cross terms decay with the
estimator's poles, the gain returns to the steady one and the loop at rest becomes the linear
equivalent (whose closed-loop eigenvalues therefore say nothing about the estimate of ``Theta``
during a move and the seconds after it; the simulations do).  What the nominal design model
mispredicts while the feed-forward acts (the flexible response of a different arm) also enters the
estimate of ``Theta``.

Weights (``[mpc]``) have the meaning of the LQG ones (continuous-time cost rates,
multiplied by ``dt``): joint errors theta1 and alpha, their rates, the elastic tip
deflection and its rate, torques and torque rates.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import control
import numpy as np

from ..exceptions import DesignError, SynthesisError
from ..lti.modal import modal_coefficients
from ..settings import MPC_SCHEMA as SCHEMA
from ..settings import MPCSettings
from .controller import Controller
from .lqg import dkalman, filter_noise_std, per_channel, performance_rows
from .mpc_qp import MPCProblem, ParametricQP, build_qp

if TYPE_CHECKING:
    from ..plant.modal import ModalModel
    from ..reduction import ReductionResult
    from ..spec import DesignSpec

__all__ = ["SCHEMA", "synthesize", "DisturbanceModel", "FeedforwardGain", "disturbance_model", "with_static_correction", "MPCRuntime", "MPCFactory", "mpc_controller", "solve_time_statistics",
           "FALLBACKS"]

#: fallbacks in the order they are tried after a failed solve
FALLBACKS = ("shifted_plan", "lqr")



def solve_time_statistics(times: Sequence[float], dt: float) -> dict[str, Any]:
    """Median, 99th percentile and max of per-step solve times (s), and as fractions of ``dt``."""
    t = np.asarray(times, float)
    if t.size == 0:
        return {"steps": 0, "median_s": None, "p99_s": None, "max_s": None,
                "median_fraction": None, "p99_fraction": None, "max_fraction": None}
    med, p99, mx = float(np.median(t)), float(np.percentile(t, 99)), float(np.max(t))
    return {"steps": int(t.size), "median_s": med, "p99_s": p99, "max_s": mx,
            "median_fraction": med / dt, "p99_fraction": p99 / dt, "max_fraction": mx / dt}


@dataclass(frozen=True, eq=False)
class DisturbanceModel:
    """Integrating disturbances ``d`` (``d+ = d``) of the MPC's estimator and their steady target.

    The estimator's model is ``x+ = A x + B u + Bd d``, ``y = Cm x + Cd d``; the target
    ``x_s = Tx d``, ``u_s = Tu d`` solves ``(A - I) x_s + B u_s = -Bd d``, ``Ct x_s = -Ctd d``
    (``Ct``: the tracked outputs, ``Ctd``: their disturbances), the steady state that holds the
    tracked outputs at their references.

    Attributes
    ----------
    kind : str
        ``none``, ``input``, ``rigid`` or ``output`` (:func:`disturbance_model`).
    Bd : ndarray, shape (nx, nd)
    Cd : ndarray, shape (p, nd)
    Tx : ndarray, shape (nx, nd)
    Tu : ndarray, shape (nu, nd)
    """

    kind: str
    Bd: np.ndarray
    Cd: np.ndarray
    Tx: np.ndarray
    Tu: np.ndarray

    @property
    def nd(self) -> int:
        return self.Bd.shape[1]

    @classmethod
    def none(cls, nx: int, nu: int, p: int) -> "DisturbanceModel":
        """No disturbance states (``nd = 0``)."""
        return cls("none", np.zeros((nx, 0)), np.zeros((p, 0)), np.zeros((nx, 0)), np.zeros((nu, 0)))


def disturbance_model(kind: str, A: np.ndarray, B: np.ndarray, Cm: np.ndarray, Ct: np.ndarray,
                      tracked_measurement: Sequence[int | None], n_rigid: int, file: str = "<input>",
                      key: str = "mpc.disturbance") -> DisturbanceModel:
    """The disturbance model ``kind`` of the discrete model ``(A, B, Cm)`` and its target map.

    Parameters
    ----------
    kind : {"none", "input", "rigid", "output"}
        ``input``: ``Bd = B`` (a torque on each input); ``rigid``: ``B`` with every row but the
        first ``n_rigid`` zeroed (the torque error acts on the rigid-body states only);
        ``output``: ``Cd = I`` (an offset on every measured output).
    A, B, Cm : ndarray
        Discrete prediction model and its measured outputs.
    Ct : ndarray, shape (nt, nx)
        Tracked outputs, held at their references in steady state.
    tracked_measurement : sequence of int or None, length nt
        The measured output each tracked output is (its output disturbance adds to it), or None.
    n_rigid : int
        Leading rigid-body states of the model.

    Raises
    ------
    DesignError
        ``(A, Bd, Cm, Cd)`` is not detectable: ``[[A - I, Bd], [Cm, Cd]]`` has a column rank below
        ``nx + nd`` (the measurements cannot tell the disturbances from the states), or no steady
        target holds the tracked outputs at their references against every disturbance.
    """
    nx, nu = B.shape
    p = Cm.shape[0]
    if kind == "none":
        return DisturbanceModel.none(nx, nu, p)
    if kind == "input":
        Bd, Cd = B.copy(), np.zeros((p, nu))
    elif kind == "rigid":
        Bd, Cd = B.copy(), np.zeros((p, nu))
        Bd[n_rigid:] = 0.0
    elif kind == "output":
        Bd, Cd = np.zeros((nx, p)), np.eye(p)
    else:
        raise DesignError(file, key, kind, "one of 'input', 'rigid', 'output'")
    nd = Bd.shape[1]
    obs = np.block([[A - np.eye(nx), Bd], [Cm, Cd]])
    rank = int(np.linalg.matrix_rank(obs))
    if rank < nx + nd:
        raise DesignError(file, key, kind, f"the {nd} disturbances are not detectable from the {p} measurements "
                          f"(rank {rank} of [[A - I, Bd], [C, Cd]] < {nx + nd} = states + disturbances)")
    nt = Ct.shape[0]
    Ctd = np.zeros((nt, nd))
    for i, m in enumerate(tracked_measurement):
        if m is not None:
            Ctd[i] = Cd[m]
    T = np.block([[A - np.eye(nx), B], [Ct, np.zeros((nt, nu))]])
    rhs = -np.vstack([Bd, Ctd])
    sol = np.linalg.lstsq(T, rhs, rcond=None)[0]
    resid = np.linalg.norm(T @ sol - rhs) / max(np.linalg.norm(rhs), 1e-300)
    if resid > 1e-8:
        raise DesignError(file, key, kind, f"no steady state holds the {nt} tracked joint outputs at their references "
                          f"against these disturbances (relative residual {resid:.2g} of the target equations)")
    return DisturbanceModel(kind, Bd, Cd, sol[:nx], sol[nx:])


@dataclass(frozen=True, eq=False)
class FeedforwardGain:
    """The estimated gain error ``Theta`` (nu x nu) of the rigid-body feed-forward (``feedforward_gain_std``).

    The estimator's model gains ``x+ = ... + Br Theta tau_ff`` (``Br``: the input matrix's rigid-body rows,
    ``Theta`` constant, ``theta = Theta.ravel()``): the rigid-body torque the feed-forward misses, which for
    an unknown payload scales with the reference acceleration (``Theta = J_nom J_true^-1 - I``).  The term
    is bilinear in ``(theta, tau_ff)``: the filter of ``[x; d; theta]`` is the time-varying Kalman filter of
    the model with ``tau_ff`` known, its covariance ``P`` propagated every sample from ``P0`` (the steady
    prior covariance of ``[x; d]``, ``std^2 I`` for ``theta``, uncorrelated).  Without feed-forward the
    ``theta`` columns decouple and the filter converges back to the steady gain of ``[x; d]`` (the
    controller's linear equivalent); at ``tau_ff = 0`` with ``P = P0`` it is that gain exactly.

    Attributes
    ----------
    Br : ndarray, shape (nx, nu)
    P0 : ndarray, shape (nx + nd + nu^2, nx + nd + nu^2)
    W : ndarray, shape (nx + nd, nx + nd)
        Process-noise covariance of ``[x; d]`` per sample (``theta`` has none).
    V : ndarray, shape (p, p)
        Measurement-noise covariance.
    """

    Br: np.ndarray
    P0: np.ndarray
    W: np.ndarray
    V: np.ndarray

    @property
    def n(self) -> int:
        return self.Br.shape[1] ** 2

    def regressor(self, tau: np.ndarray) -> np.ndarray:
        """``Br kron(I, tau')`` (nx, nu^2): ``Br Theta tau`` as a linear map of ``theta``."""
        nu = self.Br.shape[1]
        return self.Br @ np.kron(np.eye(nu), np.asarray(tau, float).reshape(1, nu))


class MPCRuntime:
    """The running MPC (a :class:`~flexctl.synthesis.controller.ControllerRuntime`): ``reset()``,
    ``set_feedforward(tau_ff)`` before each ``step(y, r) -> u``, ``statistics()`` of its solves.

    Parameters
    ----------
    qp : ParametricQP
        Built once; horizon ``N``; prediction model ``(Ad, Bd)`` of the design model.
    Cm : ndarray, shape (p, nx)
        Measured outputs of the design model.
    M : ndarray, shape (nx + nd, p)
        Kalman measurement-update gain of the (disturbance-augmented) model.
    disturbance : DisturbanceModel
        The estimated disturbances and their steady target (``nd = 0``: none).
    limit : ndarray, shape (nu,)
        |total torque| limits (N m).
    dt : float
        Sample time (s).
    gain : FeedforwardGain, optional
        The feed-forward gain error to estimate (its time-varying filter replaces the gain ``M``
        while the feed-forward moves the arm).
    """

    def __init__(self, qp: ParametricQP, Cm: np.ndarray, M: np.ndarray, disturbance: DisturbanceModel,
                 limit: np.ndarray, dt: float, warm_start: bool = True, Dm: np.ndarray | None = None,
                 Bf: np.ndarray | None = None, gain: FeedforwardGain | None = None):
        p = qp.problem
        self.disturbance = disturbance
        nd = disturbance.nd
        self.Tx, self.Tu = disturbance.Tx, disturbance.Tu
        self.Dm = np.zeros((Cm.shape[0], p.nu)) if Dm is None else np.asarray(Dm, float)
        self.Bf = None if Bf is None or not np.any(Bf) else np.asarray(Bf, float)
        self._BfT = None if self.Bf is None else self.Bf.T
        self.qp, self.dt, self.warm_start = qp, float(dt), bool(warm_start)
        self.N, self.nx, self.nu, self.nd = p.N, p.nx, p.nu, int(nd)
        self.limit = np.asarray(limit, float).reshape(self.nu)
        self.Ae, self.Be, self.Ce = _estimator_model(p, Cm, disturbance)
        self.M = np.asarray(M, float)
        self.gain = gain
        if gain is not None:
            ne, ng = self.nx + self.nd, gain.n
            self._H = np.hstack([self.Ce, np.zeros((self.Ce.shape[0], ng))])
            self._F = np.block([[self.Ae, np.zeros((ne, ng))], [np.zeros((ng, ne)), np.eye(ng)]])
            self._Q = np.zeros((ne + ng, ne + ng))
            self._Q[:ne, :ne] = gain.W
        self.reset()

    def reset(self) -> None:
        """Zero the estimate, the previous input, the plan and the statistics."""
        self.xe = np.zeros(self.nx + self.nd)       # prior estimate of [x; d]
        if self.gain is not None:
            self.theta = np.zeros(self.gain.n)         # prior estimate of the feed-forward gain error
            self.P = self.gain.P0.copy()              # prior covariance of [x; d; theta]
        self.u_prev = np.zeros(self.nu)
        self.tau_prev = np.zeros(self.nu)             # total torque held over the last sample
        self.tau_ff = np.zeros((self.N, self.nu))     # the feed-forward over the horizon, written in place
        self.plan: np.ndarray | None = None          # last successful plan of v = u - u_s, (N, nu)
        self.plan_age = 0
        self.qp.reset()
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self.statuses: dict[str, int] = {}
        self.fallbacks = {k: 0 for k in FALLBACKS}
        self.failures = 0
        self.steps = 0
        self.max_slack = 0.0
        self.bound_active_steps = 0
        self._us0 = np.zeros(self.nu)                 # the steady correction without offset_free
        self._lb = np.empty((self.N, self.nu))        # the horizon's bounds on v = u - u_s
        self._ub = np.empty((self.N, self.nu))

    def set_feedforward(self, tau_ff_future: np.ndarray) -> None:
        """Feed-forward torque (N m) for the coming samples, shape (k, nu), row 0 = this step.

        Call before :meth:`step`; ``k < N`` rows are padded with the last row, rows beyond
        ``N`` are ignored.  Without it the feed-forward is taken as zero.
        """
        f = np.asarray(tau_ff_future).reshape(-1, self.nu)
        k = f.shape[0]
        if k == 0:
            raise ValueError("tau_ff_future has no rows")
        if k >= self.N:
            self.tau_ff[:] = f[:self.N]
        else:
            self.tau_ff[:k] = f
            self.tau_ff[k:] = f[-1]

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample: measured outputs ``y`` and references ``r`` (p,) -> torque correction (nu,)."""
        ff = self.tau_ff
        # measured deviation; the model's feedthrough (static correction) acts on the held total torque
        dev = np.asarray(y, float) - np.asarray(r, float) - self.Dm @ self.tau_prev
        if self.gain is None:
            xe = self.xe + self.M @ (dev - self.Ce @ self.xe)
        else:
            xe = self._gain_update(dev)
        x, us = xe[:self.nx], self._us0
        if self.nd:                                  # the deviation from the steady target (x_s, u_s)
            d = xe[self.nx:]
            x, us = x - self.Tx @ d, self.Tu @ d
        lb, ub = self._lb, self._ub
        np.subtract(-self.limit, ff, out=lb)
        lb -= us
        np.subtract(self.limit, ff, out=ub)
        ub -= us
        w = None if self.Bf is None else ff @ self._BfT                     # (N, nx) feed-forward excitation
        if self.gain is not None:                    # + the rigid-body torque the feed-forward misses
            wg = ff @ self.theta.reshape(self.nu, self.nu).T @ self.gain.Br.T
            w = wg if w is None else w + wg
        res = self.qp.solve(x, self.u_prev - us, lb, ub, warm_start=self.warm_start, w=w)
        self.steps += 1
        self.solve_times.append(res.solve_time)
        if res.iterations is not None:
            self.iterations.append(res.iterations)
        self.statuses[res.status] = self.statuses.get(res.status, 0) + 1
        if res.success:
            self.plan, self.plan_age = res.u, 0
            v = res.u[0]
            if res.slack.size:
                self.max_slack = max(self.max_slack, float(res.slack.max()))
        else:
            self.failures += 1
            self.plan_age += 1
            if self.plan is not None and self.plan_age < self.N:
                v = self.plan[self.plan_age]
                self.fallbacks["shifted_plan"] += 1
            else:
                v = -self.qp.K @ np.concatenate([x, self.u_prev - us])
                self.fallbacks["lqr"] += 1
        lo, hi = lb[0], ub[0]
        v = np.minimum(np.maximum(v, lo), hi)       # hard bounds exactly (removes solver tolerances)
        # a bound is active when a torque is within 1e-9 N m of it (a few floats: Python is cheaper here)
        if any(abs(a - b) <= 1e-9 or abs(a - c) <= 1e-9 for a, b, c in zip(v.tolist(), lo.tolist(), hi.tolist())):
            self.bound_active_steps += 1
        u = v + us
        self.u_prev = u
        self.tau_prev = ff[0] + u
        self.xe = self.Ae @ xe + self.Be @ u
        if self.Bf is not None:
            self.xe[:self.nx] += self.Bf @ ff[0]
        if self.gain is not None:
            self._gain_predict(ff[0])
        # the horizon moves on: without a new set_feedforward the last profile is shifted
        ff[:-1] = ff[1:]
        return u

    def _gain_update(self, dev: np.ndarray) -> np.ndarray:
        """Measurement update of ``[x; d; theta]`` (Joseph form); the posterior ``[x; d]``."""
        P, H = self.P, self._H
        PH = P @ H.T
        K = np.linalg.solve(H @ PH + self.gain.V, PH.T).T
        innovation = dev - self.Ce @ self.xe
        ne = self.nx + self.nd
        xe = self.xe + K[:ne] @ innovation
        self.theta = self.theta + K[ne:] @ innovation
        IKH = np.eye(P.shape[0]) - K @ H
        self.P = IKH @ P @ IKH.T + K @ self.gain.V @ K.T
        return xe

    def _gain_predict(self, tau_ff: np.ndarray) -> None:
        """Time update of the covariance and of the state's feed-forward gain term (``self.xe`` already holds
        the rest of the time update)."""
        G = self.gain.regressor(tau_ff)
        self.xe[:self.nx] += G @ self.theta
        F = self._F
        F[:self.nx, self.nx + self.nd:] = G
        self.P = F @ self.P @ F.T + self._Q

    def statistics(self) -> dict[str, Any]:
        """JSON-ready solver statistics of the run since :meth:`reset`."""
        it = np.asarray(self.iterations, float)
        return {
            "solver": self.qp.solver, "formulation": self.qp.formulation, "horizon": self.N,
            "solve_time": solve_time_statistics(self.solve_times, self.dt),
            "iterations": {"median": float(np.median(it)) if it.size else None,
                           "max": int(np.max(it)) if it.size else None},
            "statuses": dict(self.statuses), "failures": self.failures, "fallbacks": dict(self.fallbacks),
            "bound_active_steps": self.bound_active_steps, "max_slack": self.max_slack, "steps": self.steps,
        }


class MPCFactory:
    """``factory() -> MPCRuntime``: the QP is built once, with the factory, and every runtime solves a
    :meth:`~flexctl.synthesis.mpc_qp.ParametricQP.fresh` copy of it (shared matrices and conic, its own
    solve arrays and warm start); ``.linear_equivalent`` is the
    unconstrained controller as a discrete ``StateSpace`` from ``e = r - y`` to ``u``
    (what the MPC is while no bound or soft constraint is active)."""

    def __init__(self, problem: MPCProblem, formulation: str, solver: str, Cm: np.ndarray, M: np.ndarray,
                 disturbance: DisturbanceModel, limit: np.ndarray, dt: float, warm_start: bool,
                 Dm: np.ndarray | None = None, Bf: np.ndarray | None = None, gain: FeedforwardGain | None = None):
        self.problem, self.formulation, self.solver = problem, formulation, solver
        self.Bf, self.gain = Bf, gain
        self.Dm = np.zeros((Cm.shape[0], problem.nu)) if Dm is None else np.asarray(Dm, float)
        self.Cm, self.M, self.limit, self.dt, self.warm_start = Cm, M, limit, dt, warm_start
        self.disturbance, self.nd = disturbance, disturbance.nd
        self._template = build_qp(problem, formulation, solver)
        self.linear_equivalent = self._linear_equivalent()

    def __call__(self) -> MPCRuntime:
        return MPCRuntime(self._template.fresh(), self.Cm, self.M, self.disturbance, self.limit, self.dt,
                          self.warm_start, self.Dm, self.Bf, self.gain)

    def _linear_equivalent(self) -> control.StateSpace:
        p, K, dm = self.problem, self._template.K, self.disturbance
        nx, nd = p.nx, self.nd
        ne = nx + nd
        Ae, Be, Ce = _estimator_model(p, self.Cm, dm)
        Sx = np.hstack([np.eye(nx), np.zeros((nx, nd))])
        Sd = np.hstack([np.zeros((nd, nx)), np.eye(nd)])
        Kx, Ku = K[:, :nx], K[:, nx:]
        # state xi = [xe_prior; u_prev]; input dev = y - r (no feed-forward in the linear analysis):
        # xe = G xe_prior + M (dev - Dm u_prev);  u = u_s - Kx (x - x_s) - Ku (u_prev - u_s) = Fx xe - Ku u_prev
        G = np.eye(ne) - self.M @ Ce
        Fx = -Kx @ Sx + (Kx @ dm.Tx + Ku @ dm.Tu + dm.Tu) @ Sd
        H2 = -Ku - Fx @ self.M @ self.Dm
        Cc = np.hstack([Fx @ G, H2])
        Dc = Fx @ self.M
        Ac = np.block([[Ae @ G + Be @ Fx @ G, -Ae @ self.M @ self.Dm + Be @ H2], [Fx @ G, H2]])
        Bc = np.vstack([Ae @ self.M + Be @ Dc, Dc])
        # e = r - y = -dev
        return control.ss(Ac, -Bc, Cc, -Dc, self.dt)


def _estimator_model(p: MPCProblem, Cm: np.ndarray, dm: DisturbanceModel) -> tuple[np.ndarray, np.ndarray,
                                                                                    np.ndarray]:
    """``(Ae, Be, Ce)`` of the estimator's model of ``[x; d]``: ``x+ = A x + B u + Bd d``, ``d+ = d``,
    ``y = Cm x + Cd d``."""
    nd = dm.nd
    Ae = np.block([[p.A, dm.Bd], [np.zeros((nd, p.nx)), np.eye(nd)]])
    Be = np.vstack([p.B, np.zeros((nd, p.nu))])
    Ce = np.hstack([np.asarray(Cm, float), dm.Cd])
    return Ae, Be, Ce


def mpc_controller(design: control.StateSpace, measurements: Sequence[str], settings: Mapping[str, Any],
                   dt: float, torque_limit: Sequence[float], noise_std: Sequence[float],
                   file: str = "<input>", n_rigid_states: int | None = None) -> Controller:
    """Build the MPC for a continuous design model (inputs tau1, tau2).

    Parameters
    ----------
    design : control.StateSpace
        Continuous reduced model; outputs include ``measurements`` and theta1,
        theta2 or alpha, tip_deflection.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : mapping
        Validated ``[mpc]`` table (:data:`SCHEMA`).
    dt : float
        Sample time (s).
    torque_limit : sequence of float, length 2
        |total torque| limits (N m).
    noise_std : sequence of float
        Measurement noise standard deviations (output units), one per measurement.
    n_rigid_states : int, optional
        Number of leading rigid-body states (default: detected from a modal ``A``, else 4).
        With ``feedforward_preview`` the feed-forward enters the prediction only through
        the other (flexible) states: the rigid motion it causes is the reference itself.
    """
    t0 = time.perf_counter()
    s = settings
    labels = list(design.output_labels)
    meas = tuple(measurements)
    missing = [o for o in meas if o not in labels]
    if missing:
        raise SynthesisError(f"the design model has no output {missing[0]!r} (outputs: {labels})")
    n, m = design.nstates, design.ninputs
    p = len(meas)
    Gd = control.sample_system(control.ss(design.A, design.B, np.eye(n), np.zeros((n, m))), dt, method="zoh")
    Ad, Bd = np.asarray(Gd.A, float), np.asarray(Gd.B, float)
    Cm = np.asarray(design.C, float)[[labels.index(o) for o in meas]]
    Dm = np.asarray(design.D, float)[[labels.index(o) for o in meas]]     # static correction, if any
    nr = _rigid_states(np.asarray(design.A, float)) if n_rigid_states is None else int(n_rigid_states)
    Bf = Bd.copy()
    Bf[:nr] = 0.0
    # optional feed-forward disturbance d_f (LQG-style): x+ = Ad x + Bd u + Bf d_f, d_f+ = a d_f; its
    # states join the prediction model (uncontrollable, stable), so the QP, the terminal Riccati gain
    # and the linear equivalent all account for the estimated d_f
    qff = s["feedforward_disturbance"]
    nf = m if qff > 0 else 0
    n0 = n

    rows = performance_rows(design, rigid_joints=s["joint_weights"] == "rigid")
    qj = per_channel(s["q_joint"], 2, file, "mpc.q_joint")
    qjr = per_channel(s["q_joint_rate"], 2, file, "mpc.q_joint_rate")
    names = ("theta1", "alpha", "theta1_rate", "alpha_rate", "tip_deflection", "tip_deflection_rate")
    weights = np.array([qj[0], qj[1], qjr[0], qjr[1], s["q_tip_deflection"], s["q_tip_rate"]])
    Cy = np.vstack([rows[k] for k in names])
    if s["q_tip"] > 0:
        if "tip" not in labels:
            raise SynthesisError(f"mpc.q_tip > 0 needs a 'tip' output in the design model (outputs: {labels})")
        Cy = np.vstack([Cy, np.asarray(design.C, float)[labels.index("tip")]])
        weights = np.append(weights, s["q_tip"])
    Qy = np.diag(weights * dt)
    R = np.diag(per_channel(s["r"], 2, file, "mpc.r") * dt)
    S = np.diag(per_channel(s["r_rate"], 2, file, "mpc.r_rate") / dt)
    lim_tip = s["tip_deflection_limit"]
    Cs = rows["tip_deflection"][None, :] if lim_tip > 0 else np.zeros((0, n))
    if nf:
        a_f = float(np.exp(-2 * np.pi * s["feedforward_bandwidth_hz"] * dt))
        Ad = np.block([[Ad, Bf], [np.zeros((nf, n)), a_f * np.eye(nf)]])
        Bd = np.vstack([Bd, np.zeros((nf, m))])
        Bf = np.vstack([Bf, np.zeros((nf, m))])
        Cy, Cs, Cm = (np.hstack([c, np.zeros((c.shape[0], nf))]) for c in (Cy, Cs, Cm))
        n = n + nf
    problem = MPCProblem(Ad, Bd, Cy, Qy, R, S, N=s["horizon"], Cs=Cs,
                         s_max=np.array([lim_tip]) if lim_tip > 0 else np.zeros(0),
                         rho1=s["soft_penalty"], rho2=s["soft_penalty_quadratic"])

    # integrating disturbances and their steady target: the tracked outputs are the weighted joint errors
    tracked = [meas.index(k) if k in meas else None for k in ("theta1", "alpha")]
    Ct = np.vstack([rows["theta1"], rows["alpha"]])
    if nf:
        Ct = np.hstack([Ct, np.zeros((2, nf))])
    dist = disturbance_model(s["disturbance"] if s["offset_free"] else "none", Ad, Bd, Cm, Ct, tracked, nr, file)
    nd = dist.nd
    # Kalman filter of the (disturbance-augmented) ZOH model
    std = filter_noise_std(s, noise_std, p, file, "mpc")
    Wtau = np.diag(per_channel(s["process_noise"], 2, file, "mpc.process_noise"))
    Wd = np.diag(per_channel(s["disturbance_noise"], nd, file, "mpc.disturbance_noise")) if nd else None
    Ae, _, Ce = _estimator_model(problem, Cm, dist)
    We = np.zeros((n + nd, n + nd))
    We[:n, :n] = Bd @ Wtau @ Bd.T / dt
    We[:n0, :n0] += s["state_noise"] * dt * np.eye(n0)
    We[n0:n, n0:n] += qff * dt * np.eye(nf)
    if nd:
        We[n:, n:] = Wd * dt
    We += 1e-14 * np.trace(We) * np.eye(n + nd)
    Mk, Pk, est_poles = dkalman(Ae, Ce, We, np.diag(std**2))
    gain = None
    if s["feedforward_gain_std"] > 0:
        Br = Bd - Bf                                 # the input matrix's rigid-body rows (d_f rows: zero)
        ng = m * m
        P0 = np.zeros((n + nd + ng, n + nd + ng))
        P0[:n + nd, :n + nd] = Pk
        P0[n + nd:, n + nd:] = s["feedforward_gain_std"] ** 2 * np.eye(ng)
        gain = FeedforwardGain(Br, P0, We, np.diag(std**2))

    try:
        factory = MPCFactory(problem, s["formulation"], s["solver"], Cm, Mk, dist,
                             np.asarray(torque_limit, float), dt, s["warm_start"], Dm,
                             Bf if s["feedforward_preview"] else None, gain)
    except ValueError as exc:       # solver / formulation combination
        raise DesignError(file, "mpc.solver", s["solver"], str(exc)) from None
    K = factory._template.K
    lin = factory.linear_equivalent
    Acl = _closed_loop(Ad[:n0, :n0], Bd[:n0], Cm[:, :n0], lin, Dm)
    cl = np.linalg.eigvals(Acl)
    if np.max(np.abs(cl)) >= 1.0:
        raise SynthesisError("unconstrained MPC closed loop on the design model is not stable (check the weights)")
    info = {
        "order": n + nd + m, "horizon": problem.N, "solver": s["solver"], "formulation": s["formulation"],
        "offset_free": bool(nd), "disturbance": dist.kind, "feedforward_gain": gain is not None, "qp_variables": factory._template.n_var,
        "qp_constraints": factory._template.n_con, "soft_tip_deflection_limit_m": lim_tip,
        "K_lqr": K, "K_norm": float(np.linalg.norm(K, 2)), "kalman_gain": Mk,
        "estimator_poles": est_poles, "closed_loop_poles": cl, "pole_domain": f"z (dt = {dt} s)",
        "synthesis_time_s": time.perf_counter() - t0, "measurement_std": std,
        "fallbacks": list(FALLBACKS),
    }
    return Controller(kind="mpc", dt=dt, measurements=meas, design_model=design, factory=factory,
                      settings=dict(s), info=info)


def _rigid_states(A: np.ndarray) -> int:
    """Number of leading rigid-body states of a modal ``A`` (blocks with ``omega = 0`` and no damping).

    Raises
    ------
    SynthesisError
        ``A`` is not in modal form (:func:`flexctl.lti.modal.modal_coefficients`), so the rigid-body
        states cannot be read from it: pass ``n_rigid_states``.
    """
    mc = modal_coefficients(A)
    if mc is None:
        raise SynthesisError("the MPC design model is not in modal form: give n_rigid_states")
    rigid = (mc[0] == 0.0) & (mc[1] == 0.0)
    return 2 * int(np.argmin(rigid)) if not rigid.all() else 2 * rigid.size


def _closed_loop(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, K: control.StateSpace,
                 Dp: np.ndarray | None = None) -> np.ndarray:
    """State matrix of the discrete plant ``(Ap, Bp, Cp, Dp)`` in feedback with ``K`` (``e = -y``).

    ``y_k = Cp x_k + Dp u_{k-1}`` (the feedthrough acts on the held input, as in the harness);
    states ``[x; xk; u_prev]``.
    """
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in (K.A, K.B, K.C, K.D))
    Dp = np.zeros((Cp.shape[0], Bp.shape[1])) if Dp is None else Dp
    # u = Ck xk - Dk (Cp x + Dp w), w = u_prev
    Ux, Uk, Uw = -Dk @ Cp, Ck, -Dk @ Dp
    return np.block([[Ap + Bp @ Ux, Bp @ Uk, Bp @ Uw],
                     [-Bk @ Cp, Ak, -Bk @ Dp],
                     [Ux, Uk, Uw]])


def synthesize(spec: "DesignSpec", reduced: "ReductionResult", modal: "ModalModel") -> Controller:
    """MPC for ``spec`` on ``reduced`` (:func:`flexctl.pipeline.synthesize` calls it).

    Uses ``spec.controller_settings`` (:data:`SCHEMA`), ``spec.measurements``,
    ``spec.sample_time`` (s) and ``spec.torque_limit`` (N m); ``reduced`` is the design
    model (``reduced.system``, ``kept_modes``, ``n_rigid``), ``modal`` the arm's complete
    modal model (the static correction of the modes ``reduced`` discards).

    Returns
    -------
    Controller
        ``kind="mpc"``, ``factory`` an :class:`MPCFactory`.
    """
    settings = MPCSettings.from_mapping(spec.controller_settings, file=spec.file)
    design = reduced.system
    kept = reduced.kept_modes
    if settings["static_correction"] and not np.any(np.asarray(design.D)) and kept is not None:
        design = with_static_correction(design, modal, kept)
    return mpc_controller(design, spec.measurements.outputs, settings, float(spec.sample_time),
                          spec.torque_limit, spec.measurements.noise_std, file=spec.file,
                          n_rigid_states=2 * int(reduced.n_rigid))


def with_static_correction(design: control.StateSpace, modal: ModalModel,
                           kept_modes: Sequence[int]) -> control.StateSpace:
    """``design`` with ``D = sum Omega_p f_p' / w_p^2`` over the vibration modes of ``modal`` (all
    computed modes of the arm) that the modal truncation ``design`` (modes ``kept_modes``) discarded."""
    from .hinf import static_residual

    labels = list(design.output_labels)
    D = static_residual(modal, labels, kept_modes)
    return control.ss(design.A, design.B, design.C, D, inputs=list(design.input_labels), outputs=labels,
                      states=list(design.state_labels))
