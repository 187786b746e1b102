"""The sampled-data closed loop: controller + feed-forward + saturation + plant.

Every sample ``k``: read the plant's outputs at ``t_k``, add the measurement noise,
``u_k = controller.step(y_k + v_k, r_k)``, ``tau_k = sat(tau_ff[k] + u_k)`` held over
``[t_k, t_{k+1})`` (zero-order hold), step the plant.  The run stops cleanly at the
first sample where the state is not finite or a deviation exceeds the divergence
bounds; the series then end at that sample.

Two methods give the same series (to rounding): ``stepwise`` calls the plant's and the
controller's ``step`` every sample (any :class:`PlantRunner`, any controller);
``lifted`` (:mod:`flexctl.verification.lifted`) runs an LTI controller on a
:class:`~flexctl.verification.linear.LinearPlant` a block of samples per matrix product,
sample by sample only in blocks where a torque saturates.  ``auto`` picks ``lifted``
when it applies.  An LTI controller is ``controller.lti``, or an H-infinity controller with
the quasi-static feed-forward prefilter (:class:`flexctl.synthesis.hinf.HinfFactory`): its
runtime is the discrete LTI controller acting on ``r + C_ff tau_ff - y``, a static map of the
feed-forward added to the reference, which the lifted run adds to the reference of every
sample ahead of the loop (:func:`lifted_form`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..synthesis.controller import Controller, discretize_controller
from .lifted import lift_loop, run_lifted
from .linear import LinearPlant
from .reference import Reference

if TYPE_CHECKING:
    import control

__all__ = ["PlantRunner", "LoopRecord", "run_loop", "measurement_noise", "lifted_form", "LOOP_METHODS"]

#: valid ``method=`` values of :func:`run_loop`
LOOP_METHODS = ("auto", "stepwise", "lifted")


class PlantRunner(Protocol):
    """A plant the loop can drive: :meth:`reset`, then every sample :meth:`read` and
    :meth:`step`; :meth:`failure` says why a run that left the divergence bounds stopped.

    Attributes
    ----------
    outputs : tuple of str
        Names of the values :meth:`read` returns, in that order.
    """

    outputs: tuple[str, ...]

    def reset(self) -> None:
        """Back to the initial state at rest."""

    def step(self, tau: np.ndarray) -> None:
        """Advance one sample with the torque ``tau`` (N m, shape (2,)) held."""

    def read(self) -> np.ndarray:
        """The outputs at the current sample, shape (len(outputs),)."""

    def failure(self) -> str:
        """Why the plant could not be stepped on ('' when it could: the loop then names the
        bound that was crossed)."""


@dataclass(frozen=True, eq=False)
class LoopRecord:
    """Raw series of one closed-loop run (``n`` recorded samples; ``n`` < reference length
    when the run diverged).

    y : (n, len(outputs)) plant outputs in the plant's coordinates; r : the reference of
    the same outputs; tau_ff, u, tau : (n, 2) feed-forward, correction, applied (saturated)
    torque (N m); saturated : (n, 2) bool; extra : per-sample plant extras (e.g. tip_xy).
    """

    outputs: tuple[str, ...]
    t: np.ndarray
    y: np.ndarray
    r: np.ndarray
    tau_ff: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    extra: dict
    diverged: bool
    reason: str
    controller_stats: dict | None = None


def measurement_noise(std: tuple[float, ...], n: int, seed: int) -> np.ndarray:
    """White Gaussian noise, shape (n, len(std)), from ``seed`` (the same for every plant)."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, len(std))) * np.asarray(std, float)


def lifted_form(controller: Controller) -> tuple[control.StateSpace, np.ndarray | None] | None:
    """The controller as the lifted loop runs it: ``(Kd, C_ff)`` with its runtime's correction
    ``u`` the discrete LTI controller ``Kd`` of ``e = r + C_ff tau_ff - y`` (``C_ff`` None: no
    feed-forward term), or None for a controller that is not LTI (MPC).

    ``controller.lti`` gives ``(controller.discrete(), None)``; a controller behind the
    quasi-static prefilter (:attr:`~flexctl.synthesis.controller.Controller.feedforward_compliance`,
    H-infinity or LQG) its ``linear_equivalent`` discretized as its runtime runs it and its ``C_ff``.
    """
    if controller.lti is not None:
        return controller.discrete(), None
    C_ff = controller.feedforward_compliance
    if C_ff is not None:
        return discretize_controller(controller.factory.linear_equivalent, controller.dt), C_ff
    return None


def run_loop(plant: PlantRunner, controller: Controller, ref: Reference, r_all: np.ndarray, *,
             torque_limit: tuple[float, float], noise: np.ndarray, divergence_tip: float,
             divergence_joint: float, extra=None, method: str = "auto") -> LoopRecord:
    """Run the closed loop over the reference.

    Parameters
    ----------
    plant : PlantRunner
        Outputs must include ``controller.measurements``, ``tip_deflection``, ``theta1``, ``alpha``.
    r_all : ndarray, shape (n, len(plant.outputs))
        Reference of every plant output in the plant's coordinates.
    noise : ndarray, shape (n, len(controller.measurements))
    divergence_tip : float
        |tip deflection| (m) declared divergence.
    divergence_joint : float
        |theta1 - ref| or |alpha - ref| (rad) declared divergence.
    extra : callable, optional
        ``extra() -> dict of arrays`` recorded each sample (plant-specific signals).
    method : {'auto', 'stepwise', 'lifted'}
        ``lifted`` needs an LTI controller (:func:`lifted_form`) and a :class:`LinearPlant`
        without ``extra``; ``auto`` uses it then and ``stepwise`` otherwise (module docstring).
        The lifted run does not step ``plant``: it is left at rest.

    Returns
    -------
    LoopRecord
    """
    if method not in LOOP_METHODS:
        raise ValueError(f"method={method!r}: must be one of {LOOP_METHODS}")
    form = lifted_form(controller) if method != "stepwise" and isinstance(plant, LinearPlant) and extra is None \
        else None
    if method == "lifted" and form is None:
        raise ValueError("method='lifted' needs an LTI controller (Controller.lti, or an H-infinity controller "
                         "with its feed-forward prefilter) and a LinearPlant without extra signals")
    if form is not None:
        return _run_lifted(plant, controller, form, ref, r_all, torque_limit=torque_limit, noise=noise,
                           divergence_tip=divergence_tip, divergence_joint=divergence_joint)
    names = plant.outputs
    mi = [names.index(o) for o in controller.measurements]
    i_def, i_th1, i_al = names.index("tip_deflection"), names.index("theta1"), names.index("alpha")
    n = ref.n
    lim = np.asarray(torque_limit, float)
    Y = np.zeros((n, len(names)))
    U = np.zeros((n, 2))
    TAU = np.zeros((n, 2))
    SAT = np.zeros((n, 2), bool)
    extras: dict[str, list] = {}
    rt = controller.runtime()            # a ControllerRuntime, reset
    plant.reset()
    diverged, reason, k_end = False, "", n
    step, read, ctl = plant.step, plant.read, rt.step
    # the feed-forward preview: an MPC enforces its limits on the total torque, an H-infinity
    # runtime prefilters the reference with it; an LTI runtime ignores it
    preview = rt.set_feedforward
    r_meas = r_all[:, mi]
    ff = ref.tau_ff
    # the per-sample scalar work on Python floats (the same IEEE operations as on the arrays'
    # elements): the bounds' references, the feed-forward and the torque limits
    meas = np.array(mi, np.intp)
    r_th1, r_al, ff_rows = r_all[:, i_th1].tolist(), r_all[:, i_al].tolist(), ff.tolist()
    (hi1, hi2), (lo1, lo2) = lim.tolist(), (-lim).tolist()
    isfinite = math.isfinite
    done = 0                             # samples whose torque was applied
    for k in range(n):
        y = read()
        Y[k] = y
        if extra is not None:
            for key, v in extra().items():
                extras.setdefault(key, []).append(v)
        yk = y.tolist()
        if not (abs(yk[i_def]) <= divergence_tip and abs(yk[i_th1] - r_th1[k]) <= divergence_joint
                and abs(yk[i_al] - r_al[k]) <= divergence_joint):
            why = plant.failure() or _divergence(y, r_all[k], i_def, i_th1, i_al, divergence_tip,
                                                  divergence_joint)
            # keep the offending sample only when it is finite (the series stay finite)
            k_end = k + 1 if np.all(np.isfinite(y)) else k
            diverged, reason = True, f"{why} at t = {ref.t[k]:.4f} s"
            break
        preview(ff[k:])
        u = ctl(y[meas] + noise[k], r_meas[k])
        u1, u2 = u[0], u[1]
        if not (isfinite(u1) and isfinite(u2)):
            diverged, reason, k_end = True, f"controller output not finite at t = {ref.t[k]:.4f} s", k + 1
            break
        U[k] = u
        f1, f2 = ff_rows[k]
        TAU[k] = min(max(f1 + u1, lo1), hi1), min(max(f2 + u2, lo2), hi2)
        done = k + 1
        if k < n - 1:
            step(TAU[k])                 # a row written once: a plant may keep it as its held torque
    SAT[:done] = TAU[:done] != ff[:done] + U[:done]
    sl = slice(0, k_end)
    return LoopRecord(outputs=names, t=ref.t[sl], y=Y[sl], r=r_all[sl], tau_ff=ref.tau_ff[sl], u=U[sl],
                      tau=TAU[sl], saturated=SAT[sl], extra={k: np.asarray(v) for k, v in extras.items()},
                      diverged=diverged, reason=reason,
                      controller_stats=rt.statistics())


def _run_lifted(plant: LinearPlant, controller: Controller, form: tuple, ref: Reference, r_all: np.ndarray, *,
                torque_limit: tuple[float, float], noise: np.ndarray, divergence_tip: float,
                divergence_joint: float) -> LoopRecord:
    """``run_loop`` by :func:`flexctl.verification.lifted.run_lifted` with the controller's
    :func:`lifted_form` ``form``: the same record, the same stop at the first diverged sample
    (found block by block, the series cut there)."""
    names = plant.outputs
    mi = [names.index(o) for o in controller.measurements]
    i_def, i_th1, i_al = names.index("tip_deflection"), names.index("theta1"), names.index("alpha")
    lim = np.asarray(torque_limit, float)
    ff = ref.tau_ff
    plant.reset()
    event: dict = {}

    def stop(k0: int, y: np.ndarray, u: np.ndarray) -> bool:
        r = r_all[k0:k0 + y.shape[0]]
        ok_y = (np.abs(y[:, i_def]) <= divergence_tip) & (np.abs(y[:, i_th1] - r[:, i_th1]) <= divergence_joint) \
            & (np.abs(y[:, i_al] - r[:, i_al]) <= divergence_joint)
        bad = ~ok_y | ~np.isfinite(u).all(axis=1)
        if not bad.any():
            return False
        j = int(np.argmax(bad))
        k = k0 + j
        if not ok_y[j]:
            why = _divergence(y[j], r_all[k], i_def, i_th1, i_al, divergence_tip, divergence_joint)
            event.update(k=k, k_end=k + 1 if np.all(np.isfinite(y[j])) else k,
                         reason=f"{why} at t = {ref.t[k]:.4f} s")
        else:
            event.update(k=k, k_end=k + 1, reason=f"controller output not finite at t = {ref.t[k]:.4f} s")
        return True

    Kd, C_ff = form
    r_meas = r_all[:, mi] if C_ff is None else r_all[:, mi] + ff @ np.asarray(C_ff, float).T
    with np.errstate(over="ignore", invalid="ignore"):
        L = lift_loop(plant, Kd, tuple(mi))
        y, u, _ = run_lifted(L, ff, r_meas - noise, lim, stop)
    k_end = event.get("k_end", ref.n)
    Y, U = y[:k_end].copy(), u[:k_end].copy()
    tot = ff[:k_end] + U
    TAU = np.minimum(np.maximum(tot, -lim), lim)
    SAT = TAU != tot
    if event and event["k"] < k_end:                   # the stopped sample: output kept, no torque
        U[event["k"]], TAU[event["k"]], SAT[event["k"]] = 0.0, 0.0, False
    sl = slice(0, k_end)
    return LoopRecord(outputs=names, t=ref.t[sl], y=Y, r=r_all[sl], tau_ff=ff[sl], u=U, tau=TAU, saturated=SAT,
                      extra={}, diverged=bool(event), reason=event.get("reason", ""), controller_stats=None)


def _divergence(y, r, i_def, i_th1, i_al, tip_max, joint_max) -> str:
    if not np.all(np.isfinite(y)):
        return "plant outputs not finite"
    if abs(y[i_def]) > tip_max:
        return f"|tip deflection| = {abs(y[i_def]):.3g} m exceeds verification.divergence_tip = {tip_max} m"
    ej = max(abs(y[i_th1] - r[i_th1]), abs(y[i_al] - r[i_al]))
    if ej > joint_max:
        return f"joint tracking error {ej:.3g} rad exceeds verification.divergence_joint = {joint_max} rad"
    return ""
