"""Robustness of an LTI controller on the reduced design model and on the full linear plant.

Two groups of figures, each computed once with the reduced design model and once with
the full linear plant (:func:`flexctl.plant.full_plant`, 404 states for the seed arm)
in its place:

* **Plant-input margins**, sampled-data as the harness runs the loop: the plant
  discretized exactly with a zero-order hold at the controller's ``dt``
  (:func:`flexctl.verification.linear.zoh_discretize`) and the controller as run
  (:meth:`Controller.discrete`).  With ``u = K e``, ``e = r - y`` the loop at the
  plant input is ``L(z) = K(z) G(z)`` (negative feedback).  Per torque loop ``j``
  (the other loop closed) ``L_j = L_jj - L_jo (I + L_oo)^-1 L_oj`` gives the gain
  margin, phase margin and stability margin ``min |1 + L_j|`` with python-control's
  conventions (:func:`control.stability_margins`: the gain margin nearest to 1 in
  log, the phase margin smallest in magnitude); the MIMO figure is
  ``alpha = min_w sigma_min(I + L(e^{jw dt}))``, the return-difference (symmetric
  disk) margin: every simultaneous, independent change of the loop gains in
  ``(1/(1 + alpha), 1/(1 - alpha))`` or of their phases within
  ``+-2 arcsin(alpha/2)`` keeps the loop stable.  For a diagonal loop ``alpha`` is
  the worst loop-at-a-time stability margin.
* **Closed-loop H-infinity norm** (H-infinity designs only), continuous time like the
  design's gamma: the design's weights (``W1, W2, W3``, disturbance scaling, performance
  outputs, :class:`flexctl.synthesis.weights.MixedSensitivityWeights`) and output scaling
  put around the reduced design model (the design's own generalized plant, which the
  controller carries as ``Controller.hinf_design``: this reproduces
  ``Controller.info["gamma"]``) and around the full linear plant by the one function
  :func:`flexctl.synthesis.weights.generalized_plant`, closed with the controller
  (:func:`flexctl.lti.loops.closed_loop_norm`, certified to its relative tolerance).

The margin arithmetic is :mod:`flexctl.lti.loops`: frequencies are searched on a grid
(3000 log-spaced points from 1 mHz to Nyquist, plus 24 points across +-5 |Re s| of every
pole of the plant and the controller, and for a loop-at-a-time margin of the loop with the
other loops closed, where the Nyquist curve moves fast) and refined locally: crossings by
Brent's method, minima by a bounded scalar search.  A margin is only meaningful for a stable
nominal loop: ``closed_loop_stable`` (spectral radius of the discrete loop < 1) is reported
with it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import control
import numpy as np

from ..lti.loops import (ClosedLoopNorm, DiscreteResponse, LoopMargins, closed_loop_norm, disk_margins,
                         feedback_state_matrix, frequency_grid, loop_at_a_time, refined_minimum, siso_margins)
from ..lti.zoh import zoh_discretize

if TYPE_CHECKING:
    from ..plant.modal import ModalModel
    from ..reduction import ReductionResult
    from ..spec import DesignSpec
    from ..synthesis.controller import Controller

__all__ = ["MarginReport", "RobustnessComparison", "loop_margins", "feedback_controller",
           "hinf_generalized_plants", "compare_robustness"]


@dataclass(frozen=True)
class MarginReport:
    """Plant-input margins of one sampled-data loop.

    Attributes
    ----------
    plant : str
        Which plant (a label: ``reduced``, ``full``).
    plant_states : int
        States of the plant.
    dt : float
        Sample time (s) of the loop (ZOH plant, discrete controller).
    loops : tuple of LoopMargins
        One per plant input, loop-at-a-time.
    mimo_margin : float
        ``alpha = min_w sigma_min(I + L(e^{jw dt}))`` at the plant input (1).
    mimo_margin_hz : float
        Frequency (Hz) of that minimum.
    disk_gain_margin : tuple of float
        ``(1/(1 + alpha), 1/(1 - alpha))``: simultaneous gain changes tolerated in
        every loop (upper ``inf`` when ``alpha >= 1``).
    disk_phase_margin_deg : float
        ``2 arcsin(alpha/2)`` in degrees: simultaneous phase changes tolerated.
    closed_loop_stable : bool
        Spectral radius of the discrete closed loop below 1.
    spectral_radius : float
        Largest ``|z|`` of the discrete closed loop.
    frequency_hz, sigma_min : ndarray, shape (nf,), optional
        The search grid (Hz) and ``sigma_min(I + L)`` on it (for the report's figure).
    """

    plant: str
    plant_states: int
    dt: float
    loops: tuple[LoopMargins, ...]
    mimo_margin: float
    mimo_margin_hz: float
    disk_gain_margin: tuple[float, float]
    disk_phase_margin_deg: float
    closed_loop_stable: bool
    spectral_radius: float
    frequency_hz: np.ndarray | None = None
    sigma_min: np.ndarray | None = None


@dataclass(frozen=True)
class RobustnessComparison:
    """Margins (and for H-infinity designs the closed-loop norm) on the reduced model and the full plant.

    Attributes
    ----------
    kind : str
        Controller kind.
    reduced, full : MarginReport
        Plant-input margins on the reduced design model and on the full linear plant.
    reduced_model : str
        What the reduced model is (for H-infinity: with the static correction, as designed).
    norm_reduced, norm_full : ClosedLoopNorm or None
        ``||T_zw||`` with the reduced model / the full plant in the generalized plant.
    gamma_design : float or None
        ``Controller.info["gamma"]`` (the design's own independent closed-loop norm).
    notes : tuple of str
    bare_reduced : MarginReport or None
        H-infinity with ``static_correction``: the margins on the bare reduced model (without the
        truncated modes' static compliance), the plant the harness verifies as ``reduced``.
    """

    kind: str
    reduced: MarginReport
    full: MarginReport
    reduced_model: str
    norm_reduced: ClosedLoopNorm | None = None
    norm_full: ClosedLoopNorm | None = None
    gamma_design: float | None = None
    notes: tuple[str, ...] = ()
    bare_reduced: MarginReport | None = None


def _plant_response(plant: control.StateSpace, rows: Sequence[int], dt: float) -> tuple[DiscreteResponse, Any]:
    zm = zoh_discretize(plant, dt)
    C = np.asarray(zm.C, float)[list(rows)]
    D = np.asarray(zm.D, float)[list(rows)]
    return DiscreteResponse(zm.Ad, zm.Bd, C, D, dt, zm.blocks, held=True), zm


def loop_margins(K: control.StateSpace, plant: control.StateSpace, measurements: Sequence[str], dt: float,
                 *, label: str = "plant") -> MarginReport:
    """Sampled-data plant-input margins of the loop ``u = K (r - y)`` around ``plant``.

    Parameters
    ----------
    K : control.StateSpace
        Controller ``e -> u``, ``len(measurements)`` inputs, ``m`` outputs (N m);
        continuous (Tustin-discretized at ``dt``, as the harness runs it) or discrete at ``dt``.
    plant : control.StateSpace
        Continuous plant, ``m`` inputs (torques), outputs including ``measurements``
        (by label); 2x2-block modal plants are discretized block by block.
    measurements : sequence of str
        The controller's inputs, in order.
    dt : float
        Sample time (s): ZOH on the plant input.
    label : str
        Name of the plant in the report (``reduced``, ``full``).

    Returns
    -------
    MarginReport
    """
    from ..synthesis.controller import discretize_controller

    labels = list(plant.output_labels)
    missing = [o for o in measurements if o not in labels]
    if missing:
        raise ValueError(f"plant has no output {missing[0]!r} (outputs: {labels})")
    rows = [labels.index(o) for o in measurements]
    Gr, zm = _plant_response(plant, rows, dt)
    Kd = discretize_controller(K, dt)
    Ak, Bk, Ck, Dk = (np.asarray(M, float) for M in (Kd.A, Kd.B, Kd.C, Kd.D))
    Kr = DiscreteResponse(Ak, Bk, Ck, Dk, dt, False)
    m = Gr.B.shape[1]
    if Ck.shape[0] != m or Bk.shape[1] != len(rows):
        raise ValueError(f"controller is {Ck.shape[0]}x{Bk.shape[1]}; the loop needs {m}x{len(rows)}")

    def Lf(w: np.ndarray) -> np.ndarray:
        return Kr(w) @ Gr(w)                              # (nf, m, m)

    Ap, Bp = zm.dense(), np.asarray(zm.Bd, float)

    def closed(S: np.ndarray) -> np.ndarray:
        """Discrete loop matrix with the loops selected by the diagonal ``S`` closed (u_plant = S u)."""
        if not np.any(Gr.D):
            return feedback_state_matrix(Ap, Bp @ S, Gr.C, Gr.D @ S, Ak, Bk, Ck, Dk)
        # feedthrough on the held torque h: x+ = Ap x + Bp S u, h+ = S u, y = C x + D h
        n = Ap.shape[0]
        Aa = np.zeros((n + m, n + m))
        Aa[:n, :n] = Ap
        return feedback_state_matrix(Aa, np.vstack([Bp @ S, S]), np.hstack([Gr.C, Gr.D]), np.zeros_like(Gr.D),
                              Ak, Bk, Ck, Dk)

    w = frequency_grid(dt, np.concatenate([Gr.poles, Kr.poles]))
    grids = []
    for j in range(m):
        # L_j also has the poles of the other loops closed: cluster grid points around them too
        S = np.eye(m)
        S[j, j] = 0.0
        grids.append(np.union1d(w, frequency_grid(dt, np.linalg.eigvals(closed(S)), n_log=0)) if m > 1 else w)
    W = np.unique(np.concatenate([w, *grids]))          # every grid point, L evaluated once on them
    LW = Lf(W)
    L = LW[np.searchsorted(W, w)]
    names = list(plant.input_labels)
    loops = []
    for j, wj in enumerate(grids):
        def Lj(x, j=j):
            return loop_at_a_time(Lf(np.atleast_1d(x)), j)[0]
        loops.append(siso_margins(names[j] if j < len(names) else f"u{j + 1}", Lj, wj,
                                   loop_at_a_time(LW[np.searchsorted(W, wj)], j)))

    def smin(x):
        return float(np.linalg.svd(np.eye(m) + Lf(np.atleast_1d(x))[0], compute_uv=False)[-1])
    sv = np.linalg.svd(np.eye(m)[None] + L, compute_uv=False)[:, -1]
    wm, alpha = refined_minimum(smin, w, sv)
    gm_range, pm_disk = disk_margins(alpha)
    rho = float(np.max(np.abs(np.linalg.eigvals(closed(np.eye(m))))))
    return MarginReport(plant=label, plant_states=int(plant.nstates), dt=float(dt), loops=tuple(loops),
                        mimo_margin=float(alpha), mimo_margin_hz=wm / (2 * np.pi), disk_gain_margin=gm_range,
                        disk_phase_margin_deg=pm_disk, closed_loop_stable=bool(rho < 1.0), spectral_radius=rho,
                        frequency_hz=w / (2 * np.pi), sigma_min=sv)


def feedback_controller(controller: Controller) -> control.StateSpace:
    """The LTI feedback part ``e -> u`` of a controller: ``lti``, or ``factory.linear_equivalent``
    (H-infinity with the feed-forward prefilter: exact, the prefilter is outside the loop; MPC: the
    unconstrained equivalent)."""
    if controller.lti is not None:
        return controller.lti
    lin = getattr(controller.factory, "linear_equivalent", None)
    if lin is None:
        raise TypeError(f"{controller.kind} controller has no LTI form (no linear_equivalent): no margins")
    return lin


def hinf_generalized_plants(controller: Controller, modal: ModalModel) -> dict[str, Any]:
    """The H-infinity design's generalized plant around the reduced model and around the full plant.

    The synthesis's :class:`~flexctl.synthesis.hinf.HinfDesign` (``controller.hinf_design``) holds the
    design's scaled model, its weights (:class:`~flexctl.synthesis.weights.MixedSensitivityWeights`)
    and the generalized plant around the design model; :func:`flexctl.synthesis.weights.generalized_plant`
    puts the same weights around the full plant (all modes, so no static correction), scaled
    alike.  Both plants have their rigid-body modes first, which the rigid performance outputs
    rely on.

    Parameters
    ----------
    controller : Controller
        An H-infinity controller with its ``hinf_design`` (as :func:`flexctl.synthesis.hinf.synthesize`
        returns it); ``design_model`` is the reduced model it was designed on.
    modal : ModalModel
        The complete modal model of the arm (the full plant).

    Returns
    -------
    dict
        ``P_reduced``, ``P_full`` (StateSpace), ``nmeas``, ``ncon``, ``K_scaled`` (the controller
        from scaled errors), ``design_model`` (reduced model as designed, SI outputs, true rigid
        poles), ``design`` (the HinfDesign).

    Raises
    ------
    ValueError
        The controller carries no ``hinf_design``.
    """
    from ..plant import full_plant
    from ..synthesis.weights import generalized_plant

    hd = controller.hinf_design
    if hd is None:
        raise ValueError(f"the {controller.kind} controller carries no H-infinity design (Controller.hinf_design): "
                         "synthesize it with flexctl.synthesis.hinf")
    meas = tuple(controller.measurements)
    design = controller.design_model
    sc = np.asarray(hd.output_scale, float)
    K = feedback_controller(controller)
    Ks = control.ss(K.A, np.asarray(K.B) * sc[None, :], K.C, np.asarray(K.D) * sc[None, :])
    Gf = full_plant(modal, meas)
    G = control.ss(Gf.A, Gf.B, np.asarray(Gf.C, float) / sc[:, None], np.asarray(Gf.D, float) / sc[:, None])
    P_full, _, _ = generalized_plant(G, hd.weights)
    Gd = hd.design_model
    Gm = control.ss(design.A, Gd.B, np.asarray(Gd.C) * sc[:, None], np.asarray(Gd.D) * sc[:, None],
                    inputs=list(design.input_labels), outputs=list(meas))
    return {"P_reduced": hd.plant, "P_full": P_full, "nmeas": hd.nmeas, "ncon": hd.ncon,
            "K_scaled": Ks, "design_model": Gm, "design": hd}


def compare_robustness(spec: DesignSpec, controller: Controller, reduced: ReductionResult,
                       modal: ModalModel) -> RobustnessComparison:
    """Margins on the reduced design model and on the full linear plant; for H-infinity designs
    also ``||T_zw||`` of the weighted loop with each.

    Parameters
    ----------
    spec : DesignSpec
    controller : Controller
        LTI, or with a ``factory.linear_equivalent`` (H-infinity with prefilter, MPC); an H-infinity
        one with its ``hinf_design`` (the generalized plant its synthesis built, not rebuilt here).
    reduced : ReductionResult
        The reducer's result; its ``.system`` is the design model.
    modal : ModalModel
        The complete modal model of ``spec.arm`` (:func:`flexctl.pipeline.modal_for`).

    Returns
    -------
    RobustnessComparison
    """
    from ..plant import full_plant

    K = feedback_controller(controller)
    meas = tuple(controller.measurements)
    dt = float(controller.dt)
    notes = []
    if controller.lti is None:
        notes.append("feedback part: factory.linear_equivalent"
                     + (" (the feed-forward prefilter is outside the loop)"
                        if controller.feedforward_compliance is not None
                        else " (unconstrained, no bound active)"))
    nr = nf = gamma = bare = None
    if controller.kind == "hinf":
        gp = hinf_generalized_plants(controller, modal)
        red_model = gp["design_model"]
        n = int(reduced.system.nstates)
        desc = (f"the {n}-state design model with the static compliance of the truncated modes, as designed"
                if spec.controller_settings.get("static_correction") else f"the {n}-state design model")
        nr = closed_loop_norm(gp["P_reduced"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
        nf = closed_loop_norm(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
        gamma = controller.info.get("gamma")
        gamma = None if gamma is None else float(gamma)
        if spec.controller_settings.get("static_correction"):
            bare = loop_margins(K, reduced.system, meas, dt, label="reduced (bare)")
    else:
        red_model = reduced.system
        desc = f"the {red_model.nstates}-state design model"
    red = loop_margins(K, red_model, meas, dt, label="reduced")
    full = loop_margins(K, full_plant(modal, meas), meas, dt, label="full")
    return RobustnessComparison(kind=controller.kind, reduced=red, full=full, reduced_model=desc,
                                norm_reduced=nr, norm_full=nf, gamma_design=gamma, notes=tuple(notes),
                                bare_reduced=bare)
