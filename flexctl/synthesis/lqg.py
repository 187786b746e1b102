"""LQG on the reduced model: LQR + Kalman filter, continuous or discrete.

The controller acts on the deviation from the rigid-body reference: the plant
state ``x`` of the design model is the deviation of the reduced model from the
rigid trajectory, the measured deviation is ``y - r = -e`` and the output is the
torque correction ``u`` added to the feed-forward (see
:mod:`flexctl.synthesis.controller`).

Weights (``[lqg]`` table of a design file, see ``designs/README.md``)
---------------------------------------------------------------------
``Q = sum_i w_i c_i' c_i + Q_modal``: ``c_i`` are rows of the design model's
outputs: the joint errors (theta1 and the relative joint-2 angle alpha), their
rates (``c A``), the elastic tip deflection, the tip tracking error (the ``tip``
output of the linear model minus its rigid reference) and their rates; ``Q_modal`` weighs the
energy ``omega_p^2 z_p^2 + z_p'^2`` of each kept vibration mode (modal design
models only).  Optional integral action integrates the measured joint errors.

Variants
--------
``continuous``: continuous LQR and Kalman-Bucy filter (measurement noise of
standard deviation ``s`` sampled at ``dt`` has intensity ``s^2 dt``); the harness
runs the Tustin discretization at ``dt``.
``discrete``: LQR and the current-estimate Kalman filter on the ZOH model at
``dt`` (measurement covariance ``s^2``).

Feed-forward prefilter
----------------------
The rigid-body feed-forward bends the links, so the measured motor angles and tip deflection
hold a quasi-static elastic part ``C_ff tau_ff`` that the rigid reference does not
(:func:`flexctl.synthesis.hinf.quasi_static_compliance`).  With ``feedforward_prefilter =
"quasi_static"`` the controller runs on ``e = r + C_ff tau_ff - y`` (the H-infinity design's
prefilter, :class:`flexctl.synthesis.hinf.HinfFactory`): the filter then reads the deviation from
the expected bent shape, and its rigid-body estimate can follow the encoders without taking that
bending for a rigid-body error.  The prefilter is outside the loop: the closed-loop modes are the
LQG's.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import control
import numpy as np
import scipy.linalg as la

from ..exceptions import DesignError, SynthesisError
from ..lti.loops import feedback_state_matrix
from ..lti.modal import modal_coefficients
from ..settings import LQG_SCHEMA as SCHEMA
from ..settings import LQGSettings
from .controller import Controller

if TYPE_CHECKING:
    from ..plant.modal import ModalModel
    from ..reduction import ReductionResult
    from ..spec import DesignSpec

__all__ = ["SCHEMA", "synthesize", "lqg_controller", "lqg_weights", "LQGWeights", "estimator_model",
           "EstimatorModel", "lqr", "dlqr", "kalman", "dkalman", "lqg_regulator", "flexible_input", "rigid_projector", "rolloff_filter",
           "performance_rows", "care_residual", "dare_residual", "INTEGRAL_OUTPUTS"]

#: joint outputs that integral action may integrate, in this order
INTEGRAL_OUTPUTS = ("theta1", "alpha", "theta2")



# --------------------------------------------------------------------------- Riccati
def _check_weights(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
    n, m = B.shape
    if A.shape != (n, n):
        raise ValueError(f"A has shape {A.shape}; expected ({n}, {n}) to match B {B.shape}")
    if Q.shape != (n, n):
        raise ValueError(f"Q has shape {Q.shape}; expected ({n}, {n})")
    if R.shape != (m, m):
        raise ValueError(f"R has shape {R.shape}; expected ({m}, {m})")


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous LQR: ``u = -K x`` minimizing ``int x'Qx + u'Ru dt``.

    Returns
    -------
    K : ndarray, shape (m, n)
    P : ndarray, shape (n, n)
        Stabilizing solution of ``A'P + PA - P B R^-1 B'P + Q = 0``.
    poles : ndarray, shape (n,)
        Eigenvalues of ``A - B K`` (1/s).
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(v, float)) for v in (A, B, Q, R))
    _check_weights(A, B, Q, R)
    try:
        P = la.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"continuous LQR Riccati equation has no stabilizing solution: {exc}") from None
    K = np.linalg.solve(R, B.T @ P)
    return K, P, np.linalg.eigvals(A - B @ K)


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete LQR: ``u_k = -K x_k`` minimizing ``sum x'Qx + u'Ru``.

    Returns ``K (m, n)``, ``P (n, n)`` solving
    ``A'PA - P - A'PB (R + B'PB)^-1 B'PA + Q = 0``, and the eigenvalues of ``A - B K``.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(v, float)) for v in (A, B, Q, R))
    _check_weights(A, B, Q, R)
    try:
        P = la.solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"discrete LQR Riccati equation has no stabilizing solution: {exc}") from None
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P, np.linalg.eigvals(A - B @ K)


def kalman(A: np.ndarray, C: np.ndarray, W: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kalman-Bucy filter gain for ``x' = Ax + w``, ``y = Cx + v`` (intensities W, V).

    Returns ``L (n, p)``, the error covariance ``S (n, n)`` solving
    ``AS + SA' - S C'V^-1 C S + W = 0``, and the estimator poles ``eig(A - L C)``.
    """
    L, S, _ = lqr(np.asarray(A, float).T, np.asarray(C, float).T, W, V)
    L = L.T
    return L, S, np.linalg.eigvals(A - L @ C)


def dkalman(A: np.ndarray, C: np.ndarray, W: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete Kalman filter (current-estimate form) for covariances W (process), V (measurement).

    Returns ``M (n, p)`` the measurement-update gain ``P C'(C P C' + V)^-1``, the
    prior covariance ``P (n, n)`` (DARE of the dual problem) and the estimator poles
    ``eig(A (I - M C))`` (= eig(A - A M C)).
    """
    A, C = np.asarray(A, float), np.atleast_2d(np.asarray(C, float))
    _, P, _ = dlqr(A.T, C.T, W, V)
    M = np.linalg.solve(C @ P @ C.T + V, C @ P).T
    return M, P, np.linalg.eigvals(A - A @ M @ C)


def care_residual(A, B, Q, R, P) -> float:
    """Relative residual of the continuous algebraic Riccati equation."""
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    return float(np.linalg.norm(res) / max(np.linalg.norm(Q), np.linalg.norm(A.T @ P), 1e-300))


def dare_residual(A, B, Q, R, P) -> float:
    """Relative residual of the discrete algebraic Riccati equation."""
    res = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q
    return float(np.linalg.norm(res) / max(np.linalg.norm(Q), np.linalg.norm(P), 1e-300))


# --------------------------------------------------------------------------- controller assembly
def lqg_regulator(A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, L: np.ndarray, *,
                  dt: float = 0.0, Ki: np.ndarray | None = None, S: np.ndarray | None = None,
                  predictor: bool = False) -> control.StateSpace:
    """The LQG controller from the error ``e = r - y = -y_dev`` to the torque ``u``.

    Continuous (``dt = 0``): ``xh' = (A - BK - LC) xh - B Ki xi - L e``,
    ``xi' = S e``, ``u = -K xh - Ki xi``.
    Discrete (``dt > 0``, current estimator, ``L`` = measurement-update gain M):
    ``xm = xh + M(y_dev - C xh)``, ``u = -K xm - Ki xi``,
    ``xh+ = A xm + B u``, ``xi+ = xi + dt S e``.

    Discrete predictor (``predictor=True``, ``L`` = the update gain M): ``u = -K xh - Ki xi``,
    ``xh+ = A xh + B u + A M (y_dev - C xh)`` (no feedthrough from the current sample).

    ``Ki (m, ni)`` and ``S (ni, p)`` select integral action on some errors.
    States: ``xh`` (n) then ``xi`` (ni).
    """
    n, m = B.shape
    p = C.shape[0]
    ni = 0 if Ki is None else Ki.shape[1]
    Ki = np.zeros((m, 0)) if Ki is None else Ki
    S = np.zeros((0, p)) if S is None else S
    if dt == 0:
        Ac = np.block([[A - B @ K - L @ C, -B @ Ki], [np.zeros((ni, n)), np.zeros((ni, ni))]])
        Bc = np.vstack([-L, S])
        Cc = np.hstack([-K, -Ki])
        Dc = np.zeros((m, p))
        return control.ss(Ac, Bc, Cc, Dc)
    M = L
    if predictor:
        # y_dev = -e
        Ac = np.block([[A - B @ K - A @ M @ C, -B @ Ki], [np.zeros((ni, n)), np.eye(ni)]])
        Bc = np.vstack([-A @ M, dt * S])
        return control.ss(Ac, Bc, np.hstack([-K, -Ki]), np.zeros((m, p)), dt)
    IMC = np.eye(n) - M @ C
    # xm = IMC xh - M e ; u = -K IMC xh - Ki xi + K M e
    Cc = np.hstack([-K @ IMC, -Ki])
    Dc = K @ M
    Ax = A @ IMC - B @ K @ IMC
    Ac = np.block([[Ax, -B @ Ki], [np.zeros((ni, n)), np.eye(ni)]])
    Bc = np.vstack([-A @ M + B @ K @ M, dt * S])
    return control.ss(Ac, Bc, Cc, Dc, dt)


def performance_rows(design: control.StateSpace, rigid_joints: bool = False) -> dict[str, np.ndarray]:
    """Rows (over the design model's states) of the weighted signals.

    Keys: ``theta1``, ``alpha`` (joint errors), ``tip_deflection`` (elastic), ``tip``
    (tip tracking error: the absolute transverse tip displacement of the linear model),
    and their rates ``<key>_rate``.  Rates are ``c A`` (exact for
    position outputs of a modal model, where ``c B = 0``).  ``alpha`` is taken from
    the model's ``alpha`` output, or ``theta2 - theta1`` when absent.  ``rigid_joints``
    keeps only the rigid-body part of the joint rows (the motor angles of a very flexible
    arm are dominated by the elastic root slope, whose weight would ask for high-frequency
    control).
    """
    labels = list(design.output_labels)
    C = np.asarray(design.C, float)
    A = np.asarray(design.A, float)

    def row(name: str) -> np.ndarray:
        if name in labels:
            return C[labels.index(name)]
        if name == "alpha" and "theta1" in labels and "theta2" in labels:
            return C[labels.index("theta2")] - C[labels.index("theta1")]
        raise SynthesisError(f"the design model has no output {name!r} (outputs: {labels})")

    rows = {k: row(k) for k in ("theta1", "alpha", "tip_deflection", "tip")}
    if rigid_joints:
        P = rigid_projector(A)
        rows["theta1"], rows["alpha"] = rows["theta1"] @ P, rows["alpha"] @ P
    rows.update({f"{k}_rate": rows[k] @ A for k in list(rows)})
    return rows


def rigid_projector(A: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Spectral projector (n, n) onto the rigid (generalized null space of ``A``) invariant
    subspace along the flexible (nonzero-eigenvalue) one; ``I - P`` is the flexible projector."""
    n = A.shape[0]
    A2 = A @ A
    U, sv, _ = np.linalg.svd(A2)
    r = int(np.sum(sv > tol * max(sv[0], 1e-300)))
    V = U[:, :r]                                   # range(A^2): flexible invariant subspace
    N = la.null_space(A2, rcond=tol)               # rigid generalized null space
    if V.shape[1] + N.shape[1] != n:
        raise SynthesisError("cannot split the design model into rigid and flexible parts")
    T = np.hstack([N, V])
    E = np.zeros((n, n))
    E[: N.shape[1], : N.shape[1]] = np.eye(N.shape[1])
    return T @ E @ np.linalg.inv(T)


def flexible_input(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """``B`` projected on the flexible invariant subspace of ``A`` along the rigid one, (n, m).

    The rigid part of the feed-forward is the reference itself; only its flexible part
    disturbs the deviation from the rigid motion.
    """
    return B - rigid_projector(A, tol) @ B


def rolloff_filter(m: int, f_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Second-order Butterworth low-pass per channel, ``w^2/(s^2 + sqrt(2) w s + w^2)``.

    Returns continuous ``(A (2m, 2m), B (2m, m), C (m, 2m))``; empty matrices when ``f_hz == 0``.
    """
    if f_hz <= 0:
        return np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0))
    w = 2 * np.pi * f_hz
    a = np.array([[0.0, 1.0], [-w * w, -np.sqrt(2.0) * w]])
    A = np.kron(np.eye(m), a)
    B = np.kron(np.eye(m), np.array([[0.0], [w * w]]))
    C = np.kron(np.eye(m), np.array([[1.0, 0.0]]))
    return A, B, C


def _modal_weight(A: np.ndarray, weights: Sequence[float], file: str) -> np.ndarray:
    """``Q_modal``: ``q_p (w_p^2 z_p^2 + z_p'^2)`` per vibration mode of a design model in modal form.

    Modal form is the structure of ``A`` (:func:`flexctl.lti.modal.modal_coefficients`: one
    ``[[0, 1], [-w^2, -2 zeta w]]`` block per mode, states ``z_p, z_p'``), as a modal truncation
    builds it; the vibration modes are the blocks with ``w > 0``.
    """
    n = A.shape[0]
    Q = np.zeros((n, n))
    if not any(weights):
        return Q
    mc = modal_coefficients(A)
    if mc is None:
        raise DesignError(file, "lqg.q_modal", list(weights),
                          "nonzero modal weights need a modal design model (reduction.method = 'modal')")
    flex = np.flatnonzero(mc[0] > 0)
    if len(weights) not in (1, len(flex)):
        raise DesignError(file, "lqg.q_modal", list(weights),
                          f"one value, or one per vibration mode of the design model ({len(flex)})")
    w = np.broadcast_to(np.asarray(weights, float), (len(flex),))
    for q, k in zip(w, flex):
        Q[2 * k, 2 * k] += q * mc[0][k]       # omega^2
        Q[2 * k + 1, 2 * k + 1] += q
    return Q


def per_channel(values: Sequence[float], n: int, file: str, key: str) -> np.ndarray:
    """``values`` as an array of ``n``: one value for all, or exactly ``n`` (else DesignError)."""
    if len(values) == n:
        return np.asarray(values, float)
    if len(values) == 1:
        return np.full(n, float(values[0]))
    raise DesignError(file, key, list(values), f"one value or {n} values")


def filter_noise_std(settings: Mapping[str, Any], noise_std: Sequence[float], p: int, file: str,
                     table: str) -> np.ndarray:
    """Measurement standard deviations the Kalman filter assumes (p,): the table's
    ``measurement_noise`` (0 = the design's ``noise_std``), floored at ``noise_floor``."""
    std = settings["measurement_noise"]
    if len(std) == 1 and std[0] == 0.0:
        std = tuple(noise_std)
    return np.maximum(per_channel(std, p, file, f"{table}.measurement_noise"), settings["noise_floor"])


def synthesize(spec: DesignSpec, reduced: ReductionResult, modal: ModalModel) -> Controller:
    """LQG controller for ``spec`` on ``reduced`` (:func:`flexctl.pipeline.synthesize` calls it).

    Parameters
    ----------
    spec : DesignSpec
        Uses ``spec.controller_settings`` (validated by :data:`SCHEMA`),
        ``spec.measurements``, ``spec.sample_time`` (s).
    reduced : ReductionResult
        The design model (``reduced.system``), inputs tau1, tau2 (N m); outputs must
        include the measurements and theta1, theta2 or alpha, tip_deflection.
    modal : ModalModel
        The arm's complete modal model (the synthesis registry's common signature): read only by
        the feed-forward prefilter (its quasi-static compliance).

    Returns
    -------
    Controller
        As :func:`lqg_controller`.
    """
    settings = LQGSettings.from_mapping(spec.controller_settings, file=spec.file)
    return lqg_controller(reduced.system, spec.measurements.outputs, settings, float(spec.sample_time),
                          spec.measurements.noise_std, file=spec.file, modal=modal)


@dataclass(frozen=True, eq=False)
class LQGWeights:
    """The regulator's weights on the design model (:func:`lqg_weights`).

    Attributes
    ----------
    Q : ndarray, shape (n, n)
        State weight on the design model's states (continuous-time units).
    R : ndarray, shape (m, m)
        Torque weight (1/(N m)^2).
    integrators : tuple of str
        The measured joint errors integrated (integral action), in order.
    selector : ndarray, shape (ni, p)
        Picks the integrated errors from the measurement vector.
    q_integral : ndarray, shape (ni,)
        Weights on the integrated errors (1/(rad s)^2).
    """

    Q: np.ndarray
    R: np.ndarray
    integrators: tuple[str, ...]
    selector: np.ndarray
    q_integral: np.ndarray


def lqg_weights(design: control.StateSpace, measurements: Sequence[str], settings: Mapping[str, Any],
                file: str = "<input>") -> LQGWeights:
    """``Q``, ``R`` and the integral action of the ``[lqg]`` settings on ``design`` (module notes).

    Parameters
    ----------
    design : control.StateSpace
        The continuous design model; outputs include theta1, theta2 or alpha, tip_deflection, tip.
    measurements : sequence of str
        Measured outputs, the order of ``y``.
    settings : LQGSettings
    file : str
        Named in error messages.

    Returns
    -------
    LQGWeights

    Raises
    ------
    DesignError
        Per-channel lists of the wrong length, modal weights on a model not in modal form,
        integral action without a measured joint angle.
    """
    s = settings
    meas = tuple(measurements)
    p = len(meas)
    rows = performance_rows(design, rigid_joints=s["joint_weights"] == "rigid")
    qj = per_channel(s["q_joint"], 2, file, "lqg.q_joint")
    qjr = per_channel(s["q_joint_rate"], 2, file, "lqg.q_joint_rate")
    Q = (qj[0] * np.outer(rows["theta1"], rows["theta1"]) + qj[1] * np.outer(rows["alpha"], rows["alpha"])
         + qjr[0] * np.outer(rows["theta1_rate"], rows["theta1_rate"])
         + qjr[1] * np.outer(rows["alpha_rate"], rows["alpha_rate"])
         + s["q_tip_deflection"] * np.outer(rows["tip_deflection"], rows["tip_deflection"])
         + s["q_tip_rate"] * np.outer(rows["tip_deflection_rate"], rows["tip_deflection_rate"])
         + s["q_tip"] * np.outer(rows["tip"], rows["tip"])
         + s["q_tip_error_rate"] * np.outer(rows["tip_rate"], rows["tip_rate"])
         + _modal_weight(np.asarray(design.A, float), s["q_modal"], file))
    Q = 0.5 * (Q + Q.T)
    R = np.diag(per_channel(s["r"], 2, file, "lqg.r"))

    # integral action on the measured joint errors
    integ = [o for o in INTEGRAL_OUTPUTS if o in meas] if s["integral"] else []
    if s["integral"] and not integ:
        raise DesignError(file, "lqg.integral", True,
                          "integral action needs a measured joint angle (theta1, alpha or theta2)")
    if s["integral"] and "theta2" in integ and "alpha" in integ:
        integ.remove("theta2")
    ni = len(integ)
    Sel = np.zeros((ni, p))
    for k, o in enumerate(integ):
        Sel[k, meas.index(o)] = 1.0
    qi = per_channel(s["q_integral"], ni, file, "lqg.q_integral") if ni else np.zeros(0)
    return LQGWeights(Q=Q, R=R, integrators=tuple(integ), selector=Sel, q_integral=qi)


@dataclass(frozen=True, eq=False)
class EstimatorModel:
    """The model the Kalman filter runs (:func:`estimator_model`), continuous or ZOH at ``dt``.

    States ``[x (n); d (nd); x_f (nf)]``: the design model, the feed-forward disturbance on its
    flexible part (``nd = m`` when ``feedforward_disturbance > 0``, else 0) and the roll-off
    filter on the torque command (``nf = 2 m`` when ``rolloff_hz > 0``, else 0).

    Attributes
    ----------
    A, B, C : ndarray
        ``(ne, ne)``, ``(ne, m)``, ``(p, ne)`` with ``ne = n + nd + nf``; ``B`` drives the
        filter's input (the command) when there is a filter, the plant otherwise.
    W : ndarray, shape (ne, ne)
        Process-noise intensity (continuous) or covariance (discrete).
    n, nd, nf : int
    filter : (ndarray, ndarray, ndarray)
        The roll-off filter ``(Af, Bf, Cf)`` (continuous or ZOH, like the model).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    W: np.ndarray
    n: int
    nd: int
    nf: int
    filter: tuple[np.ndarray, np.ndarray, np.ndarray]


def estimator_model(A: np.ndarray, B: np.ndarray, Cm: np.ndarray, settings: Mapping[str, Any], dt: float,
                    file: str = "<input>") -> EstimatorModel:
    """The estimator model of the ``[lqg]`` settings around the design model ``(A, B, Cm)``.

    The feed-forward disturbance ``d`` acts on the flexible part, first-order Gauss-Markov:
    ``x' = A x + B u + B_f d``, ``d' = -w_d d + noise`` (:func:`flexible_input`); the roll-off
    filter ``F`` (:func:`rolloff_filter`) sits on the torque command, ``tau = F u_c``.  The
    ``discrete`` variant samples plant and filter with a zero-order hold at ``dt`` and turns the
    intensities into covariances.

    Parameters
    ----------
    A, B, Cm : ndarray
        The continuous design model and its measured rows.
    settings : LQGSettings
    dt : float
        Sample time (s).
    file : str
        Named in error messages.

    Returns
    -------
    EstimatorModel
    """
    s = settings
    n, m = B.shape
    p = Cm.shape[0]
    Wtau = np.diag(per_channel(s["process_noise"], 2, file, "lqg.process_noise"))
    qd = s["feedforward_disturbance"]
    nd = m if qd > 0 else 0
    Bdist = flexible_input(A, B) if nd else np.zeros((n, 0))
    wd = 2 * np.pi * s["feedforward_bandwidth_hz"]
    Ap = np.block([[A, Bdist], [np.zeros((nd, n)), -wd * np.eye(nd)]])
    Bp = np.vstack([B, np.zeros((nd, m))])
    Af, Bfl, Cf = rolloff_filter(m, s["rolloff_hz"])
    nf = Af.shape[0]
    Wp = la.block_diag(B @ Wtau @ B.T + s["process_noise_states"] * np.eye(n), qd * np.eye(nd))
    if s["variant"] == "discrete":
        Pd = control.sample_system(control.ss(Ap, Bp, np.eye(n + nd), 0), dt, method="zoh")
        Ap, Bp = np.asarray(Pd.A), np.asarray(Pd.B)
        if nf:
            Fd = control.sample_system(control.ss(Af, Bfl, Cf, 0), dt, method="zoh")
            Af, Bfl = np.asarray(Fd.A), np.asarray(Fd.B)
        Wp = la.block_diag(Bp[:n] @ Wtau @ Bp[:n].T / dt + s["process_noise_states"] * dt * np.eye(n),
                           qd * dt * np.eye(nd))
    if nf:       # tau = Cf x_f: the plant is driven through the filter
        Ae = np.block([[Ap, Bp @ Cf], [np.zeros((nf, n + nd)), Af]])
        Be = np.vstack([np.zeros((n + nd, m)), Bfl])
    else:
        Ae, Be = Ap, Bp
    Ce = np.hstack([Cm, np.zeros((p, nd + nf))])
    We = la.block_diag(Wp, np.zeros((nf, nf)))
    return EstimatorModel(A=Ae, B=Be, C=Ce, W=We, n=n, nd=nd, nf=nf, filter=(Af, Bfl, Cf))


def _lqg_gains(em: EstimatorModel, w: LQGWeights, std: np.ndarray, variant: str, dt: float
               ) -> dict[str, Any]:
    """Regulator (plant and filter states, integrators) and Kalman filter (the estimator model) gains."""
    n, nd, nf = em.n, em.nd, em.nf
    ni = w.selector.shape[0]
    # regulator model: plant states and filter states (not the disturbance)
    keep = np.r_[0:n, n + nd:n + nd + nf]
    Ar, Br, Cr = em.A[np.ix_(keep, keep)], em.B[keep], em.C[:, keep]
    nr = n + nf
    Qr = la.block_diag(w.Q, np.zeros((nf, nf)))
    m = Br.shape[1]
    if variant == "continuous":
        Aa = np.block([[Ar, np.zeros((nr, ni))], [-w.selector @ Cr, np.zeros((ni, ni))]])
        Ba = np.vstack([Br, np.zeros((ni, m))])
        Qa = la.block_diag(Qr, np.diag(w.q_integral))
        Ka, P, reg_poles = lqr(Aa, Ba, Qa, w.R)
        residual = care_residual(Aa, Ba, Qa, w.R, P)
        V = np.diag(std**2 * dt)
        L, _, est_poles = kalman(em.A, em.C, em.W + 1e-14 * np.trace(em.W) * np.eye(em.W.shape[0]), V)
    else:
        Aa = np.block([[Ar, np.zeros((nr, ni))], [-dt * w.selector @ Cr, np.eye(ni)]])
        Ba = np.vstack([Br, np.zeros((ni, m))])
        Qa = la.block_diag(Qr, np.diag(w.q_integral)) * dt
        Rd = w.R * dt
        Ka, P, reg_poles = dlqr(Aa, Ba, Qa, Rd)
        residual = dare_residual(Aa, Ba, Qa, Rd, P)
        V = np.diag(std**2)
        L, _, est_poles = dkalman(em.A, em.C, em.W + 1e-14 * np.trace(em.W) * np.eye(em.W.shape[0]), V)
    return {"Ka": Ka, "L": L, "nr": nr, "regulator_poles": reg_poles, "estimator_poles": est_poles,
            "riccati_residual": residual}


def lqg_controller(design: control.StateSpace, measurements: Sequence[str], settings: Mapping[str, Any],
                   dt: float, noise_std: Sequence[float], *, file: str = "<input>",
                   modal: ModalModel | None = None) -> Controller:
    """The LQG controller on the continuous design model ``design``.

    The weights (:func:`lqg_weights`), the estimator model (:func:`estimator_model`), then the
    regulator and Kalman gains and the controller (:func:`lqg_regulator`, followed by the roll-off
    filter when there is one), checked on the design model.

    Parameters
    ----------
    design : control.StateSpace
        Inputs tau1, tau2 (N m); outputs include ``measurements`` and theta1, theta2 or
        alpha, tip_deflection, tip.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : LQGSettings
        Validated ``[lqg]`` settings.
    dt : float
        Sample time (s).
    noise_std : sequence of float
        Measurement noise standard deviations (output units), one per measurement (the
        filter's default ``measurement_noise``).
    file : str
        Named in error messages.
    modal : ModalModel, optional
        The arm's complete modal model: needed by ``feedforward_prefilter = "quasi_static"`` (its
        quasi-static compliance), unused otherwise.

    Returns
    -------
    Controller
        ``kind="lqg"``, ``lti`` from ``e = r - y`` to ``u``; ``info`` holds the gains,
        the regulator and estimator poles and the closed-loop poles on the design model.  With the
        prefilter, the same loop run by :func:`flexctl.synthesis.hinf.with_feedforward_prefilter`
        (``lti`` None, ``factory`` set).

    Raises
    ------
    ValueError
        ``feedforward_prefilter = "quasi_static"`` without ``modal``.
    """
    t0 = time.perf_counter()
    s: Mapping[str, Any] = settings
    prefilter = s["feedforward_prefilter"] == "quasi_static"
    if prefilter and modal is None:
        raise ValueError("lqg: settings.feedforward_prefilter = 'quasi_static' needs modal= (the arm's ModalModel, "
                         "whose quasi-static compliance the prefilter adds to the reference)")
    dt = float(dt)
    meas = tuple(measurements)
    labels = list(design.output_labels)
    missing = [o for o in meas if o not in labels]
    if missing:
        raise SynthesisError(f"the design model has no output {missing[0]!r} (outputs: {labels})")
    A = np.asarray(design.A, float)
    B = np.asarray(design.B, float)
    Cm = np.asarray(design.C, float)[[labels.index(o) for o in meas]]
    n, m = B.shape
    p = len(meas)
    variant = s["variant"]

    w = lqg_weights(design, meas, s, file)
    std = filter_noise_std(s, noise_std, p, file, "lqg")
    em = estimator_model(A, B, Cm, s, dt, file)
    g = _lqg_gains(em, w, std, variant, dt)
    Ka, L, nr = g["Ka"], g["L"], g["nr"]
    ni = w.selector.shape[0]
    Kx, Ki = Ka[:, :nr], Ka[:, nr:]
    Ke = np.hstack([Kx[:, :n], np.zeros((m, em.nd)), Kx[:, n:]])
    Kc = lqg_regulator(em.A, em.B, em.C, Ke, L, dt=0.0 if variant == "continuous" else dt,
                       Ki=Ki if ni else None, S=w.selector if ni else None,
                       predictor=variant == "discrete" and s["estimator"] == "predictor")
    if em.nf:    # the controller's output goes through the same filter: tau = F u_c
        Af, Bfl, Cf = em.filter
        F = control.ss(Af, Bfl, Cf, np.zeros((m, m)), 0 if variant == "continuous" else dt)
        K = control.series(Kc, F)
    else:
        K = Kc
    if variant == "continuous":
        Acl_design = _closed_loop(A, B, Cm, K)
    else:
        Gd = control.sample_system(control.ss(A, B, Cm, 0), dt, method="zoh")
        Acl_design = _closed_loop(np.asarray(Gd.A), np.asarray(Gd.B), Cm, K)

    cl = np.linalg.eigvals(Acl_design)
    if variant == "continuous":
        unstable = np.max(cl.real) >= 0
    else:
        unstable = np.max(np.abs(cl)) >= 1
    if unstable:
        raise SynthesisError("LQG closed loop on the design model is not stable (check the weights)")
    elapsed = time.perf_counter() - t0
    info = {
        "variant": variant,
        "order": int(K.nstates),
        "integrators": list(w.integrators),
        "K": Ka,
        "L": L,
        "K_norm": float(np.linalg.norm(Ka, 2)),
        "L_norm": float(np.linalg.norm(L, 2)),
        "regulator_poles": g["regulator_poles"],
        "estimator_poles": g["estimator_poles"],
        "closed_loop_poles": cl,
        "pole_domain": "s (1/s)" if variant == "continuous" else f"z (dt = {dt} s)",
        "riccati_residual": g["riccati_residual"],
        "measurement_std": std,
        "synthesis_time_s": elapsed,
    }
    ctrl = Controller(kind="lqg", dt=dt, measurements=meas, design_model=design, lti=K, settings=dict(s), info=info)
    if not prefilter:
        return ctrl
    from .hinf import with_feedforward_prefilter     # (loads the LMI solver's modules)

    return with_feedforward_prefilter(ctrl, modal)


def _closed_loop(Ap: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, K: control.StateSpace) -> np.ndarray:
    """State matrix of the strictly proper plant ``(Ap, Bp, Cp)`` in feedback with ``K`` (``e = -y``)."""
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in (K.A, K.B, K.C, K.D))
    return feedback_state_matrix(Ap, Bp, Cp, np.zeros((Cp.shape[0], Bp.shape[1])), Ak, Bk, Ck, Dk)
