"""H-infinity design of the flexible arm: the ``[hinf]`` design-file table and ``synthesize``.

:func:`design_generalized_plant` builds the scaled design model ``G`` (measured outputs,
optionally with the truncated modes' static compliance as a feedthrough and shifted rigid
poles), the weights ``W1`` (errors), ``W2`` (torques) and ``W3`` (by default fitted to the
measured error between the full plant and ``G``, :func:`measured_w3`; with ``w3_plants =
"uncertainty"`` to the envelope of the errors of the nominal arm and every scenario plant of the
design's ``[uncertainty]`` set, :func:`uncertainty_plants`), the input-disturbance
channel and the performance outputs, as one
:class:`~flexctl.synthesis.weights.MixedSensitivityWeights`, and the generalized plant
:func:`~flexctl.synthesis.weights.generalized_plant` of those weights around ``G``.
:func:`hinf_design_controller` solves it by LMIs
(:func:`flexctl.synthesis.hinf_lmi.hinfsyn_lmi`), rescales the controller to SI units
(``e = r - y -> u``, N m, run Tustin-discretized at the sample time), checks it on the design
model, computes the robust-stability certificate (:func:`robust_stability_index`) and wraps it
with the quasi-static feed-forward prefilter (:class:`HinfFactory`) unless
``feedforward_prefilter = "none"``.  :func:`envelope_small_gain` measures the small-gain condition
on given full plants directly (the report's scenario section).

Why each weight and option is there, and what the certificate proves, is in
``docs/theory/hinf_design.md``; the LMIs in ``docs/theory/hinf_lmi.md``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import control
import numpy as np

from ..exceptions import DesignError, SynthesisError
from ..lti.modal import block_coefficients, diagonal_blocks, state_frequencies_hz
from ..settings import HINF_SCHEMA as SCHEMA
from ..settings import UNCERTAINTIES, W3_SHAPES, HinfSettings
from .controller import Controller, LTIRuntime, discretize_controller
from .lqg import per_channel
from .hinf_lmi import hinfsyn_lmi
from .weights import (JOINT_OUTPUTS, MixedSensitivityWeights, UncertaintyWeight, additive_error, diag_weight,
                      fit_uncertainty_weight, frequency_response, generalized_plant, makeweight,
                      multiplicative_error, tf_weight)

if TYPE_CHECKING:
    from ..params import ArmParams
    from ..plant.modal import ModalModel
    from ..reduction import ReductionResult
    from ..spec import DesignSpec

__all__ = ["SCHEMA", "synthesize", "hinf_design_controller", "HinfDesign", "design_generalized_plant", "measured_w3",
           "OUTPUT_SCALE_DEFAULT", "HinfRuntime", "HinfFactory", "quasi_static_compliance", "error_envelope",
           "scaled_responses",
           "envelope_small_gain", "uncertainty_plants", "RIGID_INVARIANT_PARAMETERS"]

#: default scale of one unit of each measured error (rad -> mrad, m -> mm, strain -> 1e-6)
OUTPUT_SCALE_DEFAULT = {"theta1": 1e-3, "theta2": 1e-3, "alpha": 1e-3, "tip": 1e-3,
                        "tip_deflection": 1e-3, "strain1": 1e-6, "strain2": 1e-6}


@dataclass(frozen=True, eq=False)
class HinfDesign:
    """Everything the arm's H-infinity design built: the synthesized controller carries it as
    ``Controller.hinf_design``, and the robustness comparison puts its weights around the full plant.

    Attributes
    ----------
    plant : control.StateSpace
        The generalized plant (scaled units), inputs ``[r; d; u]``, outputs ``[z1; z2; z3; e]``:
        :func:`~flexctl.synthesis.weights.generalized_plant` of ``weights`` around ``design_model``.
    nmeas, ncon : int
    design_model : control.StateSpace
        ``G`` in scaled units (measured outputs only).
    output_scale : ndarray, shape (p,)
        One unit of each scaled error, in the output's SI unit.
    weights : MixedSensitivityWeights
        ``W1, W2, W3``, the disturbance channel and the performance outputs; put around the
        scaled full plant they give the design's generalized plant with the full plant.
    w3_fit : UncertaintyWeight or None
        The measured error curve and its bound (``w3 = "measured"``).
    """

    plant: control.StateSpace
    nmeas: int
    ncon: int
    design_model: control.StateSpace
    output_scale: np.ndarray
    weights: MixedSensitivityWeights
    w3_fit: UncertaintyWeight | None

    @property
    def uncertainty(self) -> str:
        """``"output"`` (W3 on ``y``, bounds the output multiplicative error) or ``"additive"``
        (W3 on ``u``, bounds ``G_full - G_red``)."""
        return "additive" if self.weights.w3_input == "u" else "output"


def _siso_weight(dc: float, wc_hz: float, hf: float, file: str, key: str) -> control.StateSpace:
    if np.isclose(dc, hf):
        return control.ss([], [], [], [[dc]])
    try:
        return makeweight(dc, 2 * np.pi * wc_hz, hf)
    except ValueError as exc:
        raise DesignError(file, key, [dc, wc_hz, hf], "dc and hf gains on opposite sides of 1 (or equal, "
                          "for a static weight)") from exc


def _tf_weight(s: Mapping[str, Any], name: str, n: int, file: str) -> control.StateSpace | None:
    num, den = s[f"{name}_num"], s[f"{name}_den"]
    if num == (0.0,) and den == (0.0,):
        return None
    try:
        w = tf_weight(num, den)
    except (ValueError, ZeroDivisionError) as exc:
        raise DesignError(file, f"hinf.{name}_num", list(num), f"a proper, stable transfer function with "
                          f"hinf.{name}_den ({exc})") from None
    return diag_weight([w] * n)


def _gain_weight(s: Mapping[str, Any], name: str, n: int, file: str) -> control.StateSpace:
    w = _tf_weight(s, name, n, file)
    if w is not None:
        return w * s[f"{name}_gain"]
    dc = per_channel(s[f"{name}_dc_gain"], n, file, f"hinf.{name}_dc_gain")
    wc = per_channel(s[f"{name}_crossover_hz"], n, file, f"hinf.{name}_crossover_hz")
    hf = per_channel(s[f"{name}_hf_gain"], n, file, f"hinf.{name}_hf_gain")
    W = diag_weight([_siso_weight(dc[i], wc[i], hf[i], file, f"hinf.{name}") for i in range(n)])
    return W * s[f"{name}_gain"]


#: parameters of an ``[uncertainty]`` set that leave the arm's mass matrix, hence its rigid-body modes,
#: unchanged (stiffness and damping): the only ones whose scenario plants have a bounded, stable additive
#: error against the nominal design model
RIGID_INVARIANT_PARAMETERS = ("link1_E_pct", "link2_E_pct", "zeta")


def scaled_responses(plants: Sequence[ModalModel], outputs: Sequence[str], scale: np.ndarray,
                     fhz: np.ndarray) -> list[np.ndarray]:
    """Each full plant's frequency response at ``fhz`` (Hz) in scaled output units, (p, m, nf) each."""
    from ..plant import frequency_response as modal_response

    S = np.diag(1.0 / scale)
    return [np.einsum("ij,jkf->ikf", S, modal_response(modal, fhz, tuple(outputs))) for modal in plants]


def error_envelope(plants: Sequence[ModalModel], outputs: Sequence[str], scale: np.ndarray, fhz: np.ndarray,
                   Gr: np.ndarray, kind: str, *,
                   responses: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The largest error of the full ``plants`` against the reduced response ``Gr`` at each frequency.

    Parameters
    ----------
    plants : sequence of ModalModel
        Complete modal models (each full plant is its modal sum, all modes).
    outputs : sequence of str
    scale : ndarray, shape (p,)
        Output scaling (errors in scaled units, ``y_s = y / scale``).
    fhz : ndarray, shape (nf,)
        Frequencies (Hz).
    Gr : ndarray, complex, shape (p, m, nf)
        The reduced model's response at ``fhz``, scaled.
    kind : {'output', 'additive'}
        :func:`~flexctl.synthesis.weights.multiplicative_error` or
        :func:`~flexctl.synthesis.weights.additive_error`.
    responses : sequence of ndarray, optional
        The plants' :func:`scaled_responses` at ``fhz``, when already computed.

    Returns
    -------
    envelope : ndarray, shape (nf,)
        ``max_i sigma_max(error_i(j 2 pi fhz))`` over the plants.
    which : ndarray of int, shape (nf,)
        The index in ``plants`` of the plant attaining it (the first on a tie).
    """
    if kind not in UNCERTAINTIES:
        raise ValueError(f"kind={kind!r}: must be one of {UNCERTAINTIES}")
    if responses is None:
        responses = scaled_responses(plants, outputs, scale, fhz)
    error = multiplicative_error if kind == "output" else additive_error
    errs = np.asarray([error(Gf, Gr) for Gf in responses])
    which = np.argmax(errs, axis=0)
    return errs[which, np.arange(errs.shape[1])], which


def measured_w3(modal: ModalModel, design: control.StateSpace, outputs: Sequence[str], scale: np.ndarray, *,
                from_hz: float, to_hz: float, order: int = 2, margin: float = 1.1, n_freq: int = 3000,
                shape: str = "rising", band_hz: float | None = None, kind: str = "output",
                plants: Sequence[ModalModel] = ()) -> UncertaintyWeight:
    """Fit ``w3`` to the output multiplicative (or additive) error between the full plant and ``design``
    (with ``plants``: to the envelope of the errors of the full plant and of each of ``plants``).

    The grid is ``n_freq`` log-spaced points plus the natural frequency of every
    vibration mode of the full plant (and of each of ``plants``) in the band: the truncated modes are damped
    by ``zeta = 0.002`` only, so the error peaks there are a fraction of a percent
    wide, and a grid point on each peak keeps the bound from missing it.

    Which error means what with a parameter set (``plants`` the scenario plants of an ``[uncertainty]``
    set, ``design`` the nominal design model): a change of a mass or inertia (payload, joint-2 motor,
    densities) changes the rigid-body modes, so ``G_full - G_red`` keeps the difference of the rigid
    terms ``(R_i - R_0) / s^2``: the additive error has a double pole at ``s = 0``, grows as
    ``1 / f^2`` towards DC, is no stable perturbation and no stable proper W3 bounds it.  The output
    multiplicative error ``(G_full - G_red) G_red^+`` tends to the finite ``(R_i - R_0) R_0^+`` there.
    With stiffness and damping changes only (:data:`RIGID_INVARIANT_PARAMETERS`) the rigid terms are
    equal and both errors are finite.  :func:`synthesize` refuses the additive kind with any other
    varied parameter.

    Parameters
    ----------
    modal : ModalModel
        The complete modal model (the full plant is its modal sum, all modes).
    design : control.StateSpace
        The reduced model, outputs ``outputs`` (SI), inputs tau1, tau2.
    scale : ndarray, shape (p,)
        Output scaling (errors are measured in scaled units, ``y_s = y / scale``).
    from_hz, to_hz : float
        Band (Hz) where the weight must bound the error.
    order, margin : int, float
        See :func:`~flexctl.synthesis.weights.fit_uncertainty_weight`.
    shape : {'rising', 'plateau'}
        ``rising``: upper corner fixed at ``2 to_hz``; ``plateau``: the upper corner
        is fitted too, so the weight levels off above the first truncated modes.
    band_hz : float, optional
        Plateau shape: the band (Hz, from ``from_hz``) where ``|w3|`` is made smallest
        on average (default the whole grid).
    kind : {'output', 'additive'}
        ``sigma_max((G_full - G_red) G_red^+)`` or ``sigma_max(G_full - G_red)`` (scaled units).
    plants : sequence of ModalModel
        Further complete modal models (e.g. the scenario plants of an uncertainty set): the weight then
        bounds ``max_i sigma_max(error_i)`` over ``modal`` and these at every grid frequency
        (:func:`error_envelope`).  Empty: ``modal``'s error alone.

    Returns
    -------
    UncertaintyWeight
        ``w`` in rad/s; ``error`` (the envelope with ``plants``) and ``bound`` on that grid.
    """
    if shape not in W3_SHAPES:
        raise ValueError(f"shape={shape!r}: must be one of {W3_SHAPES}")
    if kind not in UNCERTAINTIES:
        raise ValueError(f"kind={kind!r}: must be one of {UNCERTAINTIES}")
    fhz = np.geomspace(from_hz, to_hz, n_freq)
    for m in (modal, *plants):
        fm = np.asarray(m.frequencies_hz, float)
        fhz = np.union1d(fhz, fm[(fm > from_hz) & (fm < to_hz)])
    S = np.diag(1.0 / scale)
    Gr = np.einsum("ij,jkf->ikf", S, frequency_response(design, 2 * np.pi * fhz))
    err, _ = error_envelope((modal, *plants), outputs, scale, fhz, Gr, kind)
    if shape == "plateau":
        band = None if band_hz is None else 2 * np.pi * band_hz
        return fit_uncertainty_weight(2 * np.pi * fhz, err, order=order, margin=margin, fit_wp=True, band=band)
    return fit_uncertainty_weight(2 * np.pi * fhz, err, order=order, margin=margin, wp=2 * np.pi * to_hz * 2)


def static_residual(modal: ModalModel, outputs: Sequence[str], kept: Sequence[int]) -> np.ndarray:
    """Static compliance of the vibration modes not in ``kept``: ``sum_p Omega_p f_p' / omega_p^2``.

    Returns
    -------
    ndarray, shape (len(outputs), 2)
        Output units per N m.
    """
    keep = set(int(k) for k in kept)
    idx = [p for p in range(modal.n_modes) if modal.omega[p] > 0 and p not in keep]
    Om = modal.Omega(tuple(outputs))[:, idx]
    return (Om / modal.omega[idx] ** 2) @ modal.f[idx]


def design_generalized_plant(design: control.StateSpace, measurements: Sequence[str], settings: Mapping[str, Any],
                             *, modal: ModalModel | None = None, file: str = "<input>",
                             kept: Sequence[int] | None = None, plants: Sequence[ModalModel] = ()) -> HinfDesign:
    """Build the scaled design model, the weights and the generalized plant from ``[hinf]`` settings.

    Parameters
    ----------
    design : control.StateSpace
        Reduced model (inputs tau1, tau2; outputs named, including ``measurements``).
    measurements : sequence of str
    settings : mapping
        Validated ``[hinf]`` table (:data:`SCHEMA`).
    modal : ModalModel, optional
        Needed for ``w3 = "measured"`` and ``static_correction``.
    kept : sequence of int, optional
        Modes kept in ``design`` (default the first ``nstates / 2``: modal truncation).
    plants : sequence of ModalModel
        Further full plants whose error the measured W3 bounds with ``modal``'s (the envelope,
        :func:`measured_w3`): the scenario plants with ``w3_plants = "uncertainty"``.
    """
    if kept is None:
        kept = range(design.nstates // 2)
    s = settings
    labels = list(design.output_labels)
    missing = [o for o in measurements if o not in labels]
    if missing:
        raise SynthesisError(f"the design model has no output {missing[0]!r} (outputs: {labels})")
    p = len(measurements)
    rows = [labels.index(o) for o in measurements]
    scale = per_channel(s["output_scale"], p, file, "hinf.output_scale")
    scale = np.array([OUTPUT_SCALE_DEFAULT.get(o, 1.0) if v == 0 else v for o, v in zip(measurements, scale)])
    A = np.asarray(design.A, float).copy()
    B = np.asarray(design.B, float)
    C = np.asarray(design.C, float)[rows]
    D = np.asarray(design.D, float)[rows]
    if s["static_correction"] and modal is not None:
        D = D + s["static_correction_fraction"] * static_residual(modal, measurements, kept)
    Gsi = control.ss(A, B, C, D, inputs=list(design.input_labels), outputs=list(measurements))
    if s["rigid_shift"] > 0:
        A = _shift_rigid(A, s["rigid_shift"])
    G = control.ss(A, B, C / scale[:, None], D / scale[:, None])
    m = G.ninputs
    W1 = _gain_weight(s, "w1", p, file)
    W2 = _gain_weight(s, "w2", m, file)
    if s["w3_to_hz"] <= s["w3_from_hz"]:
        raise DesignError(file, "hinf.w3_to_hz", s["w3_to_hz"], f"> w3_from_hz = {s['w3_from_hz']}")
    if s["w3_shape"] == "plateau" and s["w3_band_hz"] <= s["w3_from_hz"]:
        raise DesignError(file, "hinf.w3_band_hz", s["w3_band_hz"], f"> w3_from_hz = {s['w3_from_hz']}")
    fit = None
    if modal is not None:      # the measured bound, for the design (w3 = 'measured') and the report
        fit = measured_w3(modal, Gsi, measurements, scale, from_hz=s["w3_from_hz"], to_hz=s["w3_to_hz"],
                          order=s["w3_order"], margin=s["w3_margin"], shape=s["w3_shape"],
                          band_hz=s["w3_band_hz"], kind=s["uncertainty"], plants=plants)
    n3 = p if s["uncertainty"] == "output" else m
    if s["w3"] == "none":
        W3 = None
    elif s["w3"] == "tf":
        W3 = _tf_weight(s, "w3", n3, file)
        if W3 is None:
            raise DesignError(file, "hinf.w3_num", "<missing>", "w3 = 'tf' needs w3_num and w3_den")
    else:
        if fit is None:
            raise SynthesisError("w3 = 'measured' needs the full modal model")
        W3 = diag_weight([fit.system * s["w3_scale"]] * n3)
    dg = per_channel(s["disturbance_gain"], m, file, "hinf.disturbance_gain")
    if s["disturbance_below_hz"] > 0 and state_frequencies_hz(A) is None:
        raise DesignError(file, "hinf.disturbance_below_hz", s["disturbance_below_hz"],
                          "0 for a design model that is not in modal form (balanced reduction)")
    weights = MixedSensitivityWeights(
        W1=W1, W2=W2, W3=W3, Wd=np.diag(dg) if np.any(dg > 0) else None,
        w3_input="y" if s["uncertainty"] == "output" else "u",
        disturbance_feedthrough=bool(s["disturbance_feedthrough"]),
        disturbance_below_hz=float(s["disturbance_below_hz"]),
        rigid_rows=tuple(o in JOINT_OUTPUTS for o in measurements) if s["performance"] == "rigid" else (),
        rigid_states=2 * (modal.n_rigid if modal is not None else 2))   # rigid states first (modal truncation)
    P, nmeas, ncon = generalized_plant(G, weights)
    return HinfDesign(plant=P, nmeas=nmeas, ncon=ncon, design_model=G, output_scale=scale, weights=weights,
                      w3_fit=fit)


def quasi_static_compliance(modal: ModalModel, outputs: Sequence[str]) -> np.ndarray:
    """Quasi-static elastic response of ``outputs`` to the torques: ``sum_p Omega_p f_p' / omega_p^2``
    over every vibration mode (the mode-acceleration method's static term).

    Returns
    -------
    ndarray, shape (len(outputs), 2)
        Output units per N m.
    """
    return static_residual(modal, outputs, kept=())


class HinfRuntime:
    """The H-infinity controller running with the feed-forward: ``e = r + C_ff tau_ff - y -> u``.

    The rigid-body feed-forward torque accelerates the arm and so bends it: the
    measured joint angles and tip deflection then contain a quasi-static elastic
    part ``C_ff tau_ff`` (:func:`quasi_static_compliance`) that the rigid
    reference ``r`` does not.  Fed back, it makes the controller fight the
    feed-forward; this runtime adds it to the reference (a static two-degree-of-
    freedom prefilter on the feed-forward), so the loop acts on the deviation from
    the arm's expected quasi-static shape: the vibration.  The feedback loop
    itself is the discrete LTI controller (``linear_equivalent`` of the factory),
    so the closed-loop modes are those of ``Kd``.
    """

    def __init__(self, Kd: control.StateSpace, C_ff: np.ndarray):
        self._lti = LTIRuntime(Kd)
        self.C_ff = np.asarray(C_ff, float)
        self._ff = np.zeros(2)

    def reset(self) -> None:
        self._lti.reset()
        self._ff = np.zeros(2)

    def set_feedforward(self, tau_ff_future: np.ndarray) -> None:
        """The feed-forward torque from this sample on, shape (n, 2) (N m); only ``[0]`` is used."""
        ff = np.asarray(tau_ff_future, float)
        self._ff = ff[0] if ff.shape[0] else np.zeros(2)

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        return self._lti.step(y, np.asarray(r, float) + self.C_ff @ self._ff)

    def statistics(self) -> None:
        """None: an LTI controller and a static prefilter, no solver work to report."""
        return None


class HinfFactory:
    """``factory() -> HinfRuntime``; ``.linear_equivalent`` is the continuous ``e -> u`` controller
    (exact: the feed-forward prefilter does not enter the loop)."""

    def __init__(self, K: control.StateSpace, dt: float, C_ff: np.ndarray):
        self.linear_equivalent = K
        self.dt = float(dt)
        self.C_ff = np.asarray(C_ff, float)
        self._Kd = discretize_controller(K, self.dt)

    def __call__(self) -> HinfRuntime:
        return HinfRuntime(self._Kd, self.C_ff)


def _shift_rigid(A: np.ndarray, shift: float) -> np.ndarray:
    """Move every double-integrator diagonal block ``[[0, 1], [0, 0]]`` to a double pole at ``-shift``."""
    A = A.copy()
    w2, c, standard = block_coefficients(diagonal_blocks(A))
    rigid = np.flatnonzero(standard & (w2 == 0) & (c == 0))
    A[2 * rigid + 1, 2 * rigid] = -shift**2
    A[2 * rigid + 1, 2 * rigid + 1] = -2.0 * shift
    return A


def _loop_summary(G: control.StateSpace, K: control.StateSpace) -> dict[str, Any]:
    """Poles and least damping of ``G`` (e = -y, ``G`` may have a feedthrough) in feedback with ``K``."""
    ev = np.linalg.eigvals(np.asarray(control.feedback(G * K, np.eye(G.noutputs)).A))
    zeta = -ev.real / np.maximum(np.abs(ev), 1e-300)
    return {"max_real_part": float(np.max(ev.real)), "min_damping": float(np.min(zeta)), "poles": ev}


def robust_stability_index(hd: HinfDesign, Ks: control.StateSpace, *, modal: ModalModel | None = None,
                           outputs: Sequence[str] | None = None, n_freq: int = 400,
                           plants: Sequence[ModalModel] = ()) -> dict[str, Any]:
    """``||w3 T||_inf`` (or ``||w3 K S||_inf``) with the *measured* bound ``w3`` (whatever W3 the design used).

    ``T = G K (I + G K)^-1`` is the output complementary sensitivity on the
    (scaled) design model; below 1 the small-gain theorem certifies stability
    against every output multiplicative perturbation bounded by ``|w3|``, in
    particular the truncated modes.  With ``hd.uncertainty == "additive"`` the
    bound is on the additive error ``E = G_full - G_red`` and the map is
    ``K S = K (I + G K)^-1`` (the loop ``E K S``; the same small-gain argument,
    ``E`` is stable since both models carry the same rigid-body modes).  The peak
    is taken over the band where the bound was fitted (``w3_from_hz .. w3_to_hz``).
    With ``modal`` and ``outputs``, the frequencies outside that band are checked
    directly: ``max sigma(Delta(jw)) sigma(T(jw))`` (``sigma(E) sigma(K S)``) on a
    log grid from 0.01 Hz to the band and from the band to 1.2 x the highest modal
    frequency, plus every modal frequency there (``error_T_outside``; below 1: the
    small-gain condition holds there too, and the certificate covers the whole
    frequency axis the full plant has modes on).  With ``plants`` (the further full plants the
    measured bound was fitted to, :func:`measured_w3`) that check is on the envelope of the errors
    of ``modal`` and every one of ``plants``, and the grid holds their modal frequencies too.

    Returns
    -------
    dict
        ``w3T_hinf`` (the certificate norm, ``||w3 T||`` or ``||w3 K S||``: see
        ``certificate``), ``w3T_peak_hz``, ``robust_stability_certified`` and, with
        ``modal``, ``error_T_outside`` and ``error_T_outside_hz``.
    """
    from ..lti.norms import hinf_norm

    G = hd.design_model
    L = G * Ks
    T = control.feedback(L, np.eye(G.noutputs))
    additive = hd.uncertainty == "additive"
    if additive:
        # K S = K (I + G K)^-1 as the feedback of K with G: its states are the loop's, so its poles are the
        # closed-loop poles even when K itself is unstable (K in series with S would carry K's own poles)
        M = control.feedback(Ks, G)
    else:
        M = T
    W = diag_weight([hd.w3_fit.system] * M.noutputs)
    band = (float(hd.w3_fit.w[0]), float(hd.w3_fit.w[-1]))
    try:
        val, w = hinf_norm(W * M, band=band)
    except (ValueError, ArithmeticError) as exc:
        return {"w3T_hinf": None, "w3T_note": str(exc)}
    out: dict[str, Any] = {"w3T_hinf": float(val), "w3T_peak_hz": float(w / (2 * np.pi)),
                           "uncertainty": hd.uncertainty, "certificate": "||W3 K S||" if additive else "||W3 T||"}
    ok = val < 1.0
    if modal is not None and outputs is not None:
        lo, hi = band[0] / (2 * np.pi), band[1] / (2 * np.pi)
        fm = np.concatenate([np.asarray(m.frequencies_hz, float) for m in (modal, *plants)])
        top = 1.2 * max(float(fm.max()), hi)
        fhz = np.concatenate([np.geomspace(0.01, lo, n_freq, endpoint=False),
                              np.geomspace(hi, top, n_freq)[1:], fm[(fm > 0) & ((fm < lo) | (fm > hi))]])
        Gr = frequency_response(G, 2 * np.pi * fhz)
        err, _ = error_envelope((modal, *plants), outputs, hd.output_scale, fhz, Gr, hd.uncertainty)
        Tf = np.moveaxis(frequency_response(M, 2 * np.pi * fhz), -1, 0)
        prod = err * np.linalg.svd(Tf, compute_uv=False)[:, 0]
        i = int(np.argmax(prod))
        out.update(error_T_outside=float(prod[i]), error_T_outside_hz=float(fhz[i]))
        ok = ok and prod[i] < 1.0
    out["robust_stability_certified"] = bool(ok)
    return out


def envelope_small_gain(controller: Controller, plants: Sequence[ModalModel], *,
                        kinds: Sequence[str] | None = None, n_freq: int = 400) -> list[dict[str, Any]]:
    """``max_f sigma(envelope(f)) sigma(T(f))`` (or ``sigma(K S(f))``) of an H-infinity ``controller``
    over the full ``plants``: the small-gain condition measured directly, without a fitted weight.

    ``envelope`` is the largest error of the ``plants`` against the controller's scaled design model at
    each frequency (:func:`error_envelope`), ``T`` and ``K S`` are the continuous loop's on that model
    (as :func:`robust_stability_index`).  The grid: ``n_freq`` log-spaced points from 0.01 Hz to 1.2 x
    the highest modal frequency of the plants, plus every modal frequency of every plant.  Below 1 the
    condition ``sigma(Delta_i) sigma(T) < 1`` holds at every grid point for each plant ``i``; the
    plants have the design model's rigid-body poles and no unstable one, so ``det(I + G_i K) =
    det(I + G K) det(I + Delta_i T)`` then winds as the nominal loop's and the continuous loop with each
    of them is stable, as far as the grid resolves it.  Above 1 it proves nothing (the condition is
    sufficient only).

    Parameters
    ----------
    controller : Controller
        ``kind="hinf"`` (its ``hinf_design`` and continuous ``e -> u`` controller are read).
    plants : sequence of ModalModel
        Complete modal models (e.g. the nominal arm's and every scenario arm's).
    kinds : sequence of {'output', 'additive'}, optional
        The errors measured: output multiplicative with ``T``, additive with ``K S`` (default the
        design's ``uncertainty`` alone); the plants' responses are computed once for all.
    n_freq : int

    Returns
    -------
    list of dict
        One per kind: ``kind``, ``map`` (``"T"`` or ``"K S"``), ``value``, ``peak_hz``, ``plant`` (index in ``plants``
        of the plant attaining the envelope there), ``error`` and ``gain`` (``sigma(envelope)`` and
        ``sigma(T)`` or ``sigma(K S)`` there), ``envelope_max`` and ``envelope_max_hz``, ``n_plants``,
        ``grid_hz`` ``[low, high]`` and ``n_grid``.
    """
    hd = controller.hinf_design
    if hd is None:
        raise ValueError("the controller carries no H-infinity design (controller.hinf_design is None)")
    kinds = (hd.uncertainty,) if kinds is None else tuple(kinds)
    for kind in kinds:
        if kind not in UNCERTAINTIES:
            raise ValueError(f"kind={kind!r}: must be one of {UNCERTAINTIES}")
    K = controller.lti if controller.lti is not None else controller.factory.linear_equivalent
    sc = hd.output_scale
    Ks = control.ss(K.A, np.asarray(K.B) * sc[None, :], K.C, np.asarray(K.D) * sc[None, :])
    # the model run (rigid poles unshifted), scaled: as the certificate of hinf_design_controller
    G = control.ss(np.asarray(controller.design_model.A, float), hd.design_model.B, hd.design_model.C,
                   hd.design_model.D)
    fm = np.concatenate([np.asarray(m.frequencies_hz, float) for m in plants])
    top = 1.2 * float(fm.max())
    fhz = np.union1d(np.geomspace(0.01, top, n_freq), fm[fm > 0])
    Gr = frequency_response(G, 2 * np.pi * fhz)
    responses = scaled_responses(plants, controller.measurements, sc, fhz)
    out = []
    for kind in kinds:
        M = control.feedback(Ks, G) if kind == "additive" else control.feedback(G * Ks, np.eye(G.noutputs))
        env, which = error_envelope(plants, controller.measurements, sc, fhz, Gr, kind, responses=responses)
        gain = np.linalg.svd(np.moveaxis(frequency_response(M, 2 * np.pi * fhz), -1, 0), compute_uv=False)[:, 0]
        prod = env * gain
        i, j = int(np.argmax(prod)), int(np.argmax(env))
        out.append({"kind": kind, "map": "K S" if kind == "additive" else "T", "value": float(prod[i]),
                    "peak_hz": float(fhz[i]), "plant": int(which[i]), "error": float(env[i]),
                    "gain": float(gain[i]), "envelope_max": float(env[j]), "envelope_max_hz": float(fhz[j]),
                    "n_plants": len(plants), "grid_hz": [float(fhz[0]), float(fhz[-1])],
                    "n_grid": int(fhz.size)})
    return out


def synthesize(spec: "DesignSpec", reduced: "ReductionResult", modal: "ModalModel", *,
               modal_of: Callable[["ArmParams"], "ModalModel"] | None = None) -> Controller:
    """H-infinity controller for ``spec`` on ``reduced`` (:func:`flexctl.pipeline.synthesize` calls it).

    Parameters
    ----------
    spec : DesignSpec
        Uses ``spec.controller_settings`` (validated by :data:`SCHEMA`),
        ``spec.measurements.outputs`` and ``spec.sample_time`` (s); with ``w3_plants = "uncertainty"``
        also ``spec.uncertainty`` (its :func:`~flexctl.uncertainty.scenario_set`, vertices and interior
        points, not the heat-map grid).
    reduced : ReductionResult
        The design model (``reduced.system``; ``kept_modes`` of a modal truncation).
    modal : ModalModel
        The arm's complete modal model (the measured W3, the static correction).
    modal_of : callable, optional
        ``modal_of(arm)``: the complete modal model of a scenario arm (a cache's, e.g.
        :meth:`flexctl.pipeline.ModelCache.modal`), read with ``w3_plants = "uncertainty"`` only;
        computed from the arm when omitted.

    Returns
    -------
    Controller
        As :func:`hinf_design_controller`.

    Raises
    ------
    DesignError
        ``w3_plants = "uncertainty"`` without an ``[uncertainty]`` table, or with
        ``uncertainty = "additive"`` and a set varying a parameter outside
        :data:`RIGID_INVARIANT_PARAMETERS` (its scenario plants' additive error is unbounded towards
        DC, :func:`measured_w3`); settings inconsistent with the design model.
    """
    s = HinfSettings.from_mapping(spec.controller_settings, file=spec.file)
    plants = uncertainty_plants(spec, s, modal_of)
    kept = reduced.kept_modes
    if kept is None and s["static_correction"] and reduced.method != "modal":
        raise DesignError(spec.file, "hinf.static_correction", True,
                          "false for a balanced design model (the residual is defined for modal truncation)")
    if s["static_correction"] and reduced.static_correction is not None:
        raise DesignError(spec.file, "hinf.static_correction", True,
                          "false when [reduction] static_correction = true (the design model already "
                          "carries the truncated modes' static compliance)")
    return hinf_design_controller(reduced.system, spec.measurements.outputs, s,
                                  float(spec.sample_time), modal, kept_modes=kept, file=spec.file, plants=plants)


def uncertainty_plants(spec: "DesignSpec", settings: Mapping[str, Any],
                       modal_of: Callable[["ArmParams"], "ModalModel"] | None = None) -> tuple["ModalModel", ...]:
    """The scenario plants the measured W3 of ``spec`` bounds besides the nominal arm's: the complete
    modal model of every scenario of ``spec.uncertainty`` (``w3_plants = "uncertainty"``), none with
    ``w3_plants = "nominal"``.

    Raises
    ------
    DesignError
        As :func:`synthesize`, checked before any model is built.
    """
    from ..uncertainty import scenario_arm, scenario_set

    if settings["w3_plants"] == "nominal":
        return ()
    unc = spec.uncertainty
    if unc is None:
        raise DesignError(spec.file, "hinf.w3_plants", settings["w3_plants"],
                          "'nominal' for a design without an [uncertainty] table ('uncertainty' bounds the "
                          "error envelope over its scenario plants)")
    inertia = [p.name for p in unc.parameters if p.name not in RIGID_INVARIANT_PARAMETERS]
    if settings["uncertainty"] == "additive" and inertia:
        raise DesignError(spec.file, "hinf.uncertainty", "additive",
                          f"'output' with w3_plants = 'uncertainty' and [uncertainty] varying {', '.join(inertia)}: "
                          f"it changes the rigid-body inertia, so the additive error of those plants has a double "
                          f"pole at s = 0 (unbounded towards DC, not a stable perturbation); 'additive' only for a "
                          f"set varying {', '.join(RIGID_INVARIANT_PARAMETERS)} alone")
    if modal_of is None:
        from ..plant import build_fe_model, modal_analysis

        def modal_of(arm: "ArmParams") -> "ModalModel":
            return modal_analysis(build_fe_model(arm))

    return tuple(modal_of(scenario_arm(spec.arm, sc)) for sc in scenario_set(unc))


def hinf_design_controller(design: control.StateSpace, measurements: Sequence[str], settings: Mapping[str, Any],
                           dt: float, modal: ModalModel, *, kept_modes: Sequence[int] | None = None,
                           file: str = "<input>", plants: Sequence[ModalModel] = ()) -> Controller:
    """The H-infinity controller on the continuous design model ``design``.

    Parameters
    ----------
    design : control.StateSpace
        Inputs tau1, tau2 (N m); outputs include ``measurements``.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : HinfSettings
        Validated ``[hinf]`` settings.
    dt : float
        Sample time (s) at which the controller runs (Tustin).
    modal : ModalModel
        The complete modal model of the arm: the full plant of the measured W3, the static
        correction and the feed-forward prefilter.
    kept_modes : sequence of int, optional
        Modes of ``modal`` kept in ``design`` (default the first ``nstates / 2``).
    file : str
        Named in error messages.
    plants : sequence of ModalModel
        Further full plants (the scenario plants of ``w3_plants = "uncertainty"``): the measured W3
        and the certificate's check outside its band bound the envelope of their errors and the
        nominal one (:func:`measured_w3`, :func:`robust_stability_index`).

    Returns
    -------
    Controller
        ``kind="hinf"``, continuous ``lti`` from ``e = r - y`` (SI) to ``u`` (N m);
        ``info``: gamma (independent closed-loop norm), gamma_lmi, solver time,
        condition numbers, order, ``||W3 T||``, the W3 curves, design-model poles;
        ``hinf_design``: the :class:`HinfDesign` synthesized on (generalized plant, weights, W3 fit).
    """
    t0 = time.perf_counter()
    s = settings
    meas = tuple(measurements)
    kept = kept_modes
    hd = design_generalized_plant(design, meas, s, modal=modal, file=file, kept=kept, plants=plants)
    res = hinfsyn_lmi(hd.plant, hd.nmeas, hd.ncon, gamma_tol=s["gamma_tol"], backoff=s["backoff"],
                      solver=s["solver"], method=s["method"], strictly_proper=s["strictly_proper"],
                      rebuild=s["rebuild"])
    Ks = res.controller
    # e (SI) -> e_s = e / scale -> u
    K = control.ss(Ks.A, np.asarray(Ks.B) / hd.output_scale[None, :], Ks.C,
                   np.asarray(Ks.D) / hd.output_scale[None, :], inputs=[f"e_{o}" for o in meas],
                   outputs=["tau1", "tau2"])
    # checked and certified on the model that is run: with rigid_shift > 0 the unshifted one
    # (W3 was fitted to it)
    hd_run = hd if s["rigid_shift"] == 0 else replace(
        hd, design_model=control.ss(design.A, hd.design_model.B, hd.design_model.C, hd.design_model.D))
    sc = hd.output_scale
    G_run = hd_run.design_model
    Gm = control.ss(G_run.A, G_run.B, np.asarray(G_run.C) * sc[:, None], np.asarray(G_run.D) * sc[:, None])
    loop = _loop_summary(Gm, K)
    if loop["max_real_part"] >= 0:
        raise SynthesisError("H-infinity controller does not stabilize the design model "
                             f"(max real part {loop['max_real_part']:.3g})")
    info: dict[str, Any] = {**res.summary(), "synthesis_time_s": time.perf_counter() - t0,
                            "generalized_plant_states": int(hd.plant.nstates),
                            "output_scale": hd.output_scale,
                            "closed_loop_poles": loop["poles"], "min_damping_design": loop["min_damping"],
                            "pole_domain": "s (1/s), continuous controller on the design model"}
    if hd.w3_fit is not None:
        info.update(robust_stability_index(hd_run, Ks, modal=modal, outputs=meas, plants=plants))
        info.update(w3_plants=s["w3_plants"], w3_plant_count=1 + len(plants))
        f = hd.w3_fit
        k = max(1, len(f.w) // 300)
        info["w3_curve"] = {"freq_hz": f.w[::k] / (2 * np.pi), "error": f.error[::k], "bound": f.bound[::k],
                            "k": f.k, "wz_hz": f.wz / (2 * np.pi), "wp_hz": f.wp / (2 * np.pi),
                            "order": f.order, "zeta": f.zeta}
    return lti_controller(K, meas, dt, design, s, info, modal, hinf_design=hd)


def hinf_controller(K: control.StateSpace, spec: DesignSpec, design: control.StateSpace, settings: Mapping[str, Any],
                    info: Mapping[str, Any], modal: ModalModel, *, hinf_design: HinfDesign | None = None) -> Controller:
    """:func:`lti_controller` with the measurements and sample time of ``spec`` (a ``DesignSpec``)."""
    return lti_controller(K, spec.measurements.outputs, spec.sample_time, design, settings, info, modal,
                          hinf_design=hinf_design)


def lti_controller(K: control.StateSpace, measurements: Sequence[str], dt: float, design: control.StateSpace,
                   settings: Mapping[str, Any], info: Mapping[str, Any], modal: ModalModel, *,
                   hinf_design: HinfDesign | None = None) -> Controller:
    """Wrap ``K`` (``e -> u``, continuous) as the design's :class:`Controller`: with the quasi-static
    feed-forward prefilter (:class:`HinfFactory`) unless ``feedforward_prefilter = "none"`` (plain LTI);
    ``hinf_design`` (what ``K`` was synthesized on) travels with it as ``Controller.hinf_design``."""
    ctrl = Controller(kind="hinf", dt=float(dt), measurements=tuple(measurements), design_model=design, lti=K,
                      settings=dict(settings), info=dict(info), hinf_design=hinf_design)
    return ctrl if settings["feedforward_prefilter"] == "none" else with_feedforward_prefilter(ctrl, modal)


def with_feedforward_prefilter(ctrl: Controller, modal: ModalModel) -> Controller:
    """``ctrl`` (an LTI controller, ``e -> u``) run on ``e = r + C_ff tau_ff - y``: its runtime is
    :class:`HinfFactory`'s, ``C_ff`` the quasi-static compliance of ``modal`` at the measurements
    (:func:`quasi_static_compliance`); ``linear_equivalent`` is ``ctrl.lti``, so the loop is unchanged.
    The H-infinity and the LQG designs' ``feedforward_prefilter = "quasi_static"``."""
    C_ff = quasi_static_compliance(modal, ctrl.measurements)
    return replace(ctrl, lti=None, factory=HinfFactory(ctrl.lti, ctrl.dt, C_ff),
                   info={**ctrl.info, "feedforward_prefilter": "quasi_static", "feedforward_compliance": C_ff})
