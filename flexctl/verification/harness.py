"""``verify``: one controller, one plant, one maneuver -> :class:`VerificationResult`.

Plants
------
``reduced``   the design model (12 states), exact ZOH;
``linear``    the full linear plant (404 states for the seed arm) about the straight arm
              at rest, exact ZOH mode by mode;
``nonlinear`` the geometrically exact co-rotational plant (302 DOF for the seed arm,
              :mod:`flexctl.dynamics.corotational`; :data:`NONLINEAR_MODEL`), generalized-alpha
              integrator at steps of at most ``verification.max_step``, a whole number per controller
              sample; the nominal run is repeated at twice the step for its step-error
              estimate (:func:`step_error`).

All three run the same sampled reference, feed-forward, noise sequence (seeded) and
torque saturation (:mod:`flexctl.verification.loop`).  Outputs and references are in
each plant's own coordinates (:mod:`flexctl.verification.reference`), so the
controller sees the deviation from the rigid motion on every plant.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .._blas import single_threaded_blas
from ..params import ArmParams
from ..plant import build_fe_model, modal_analysis
from ..plant.modal import ModalModel, full_plant
from ..spec import DESIGN_OUTPUTS, DesignSpec, Requirements, VerificationSettings
from ..synthesis.controller import Controller
from .linear import LinearPlant
from .loop import LoopRecord, measurement_noise, run_loop
from .metrics import FINAL_WINDOW_S, requirement_checks, run_metrics
from . import PLANTS
from .modes import ClosedLoopModes, closed_loop_modes
from .reference import Reference, build_reference

if TYPE_CHECKING:
    import control

    from ..dynamics.corotational import CorotationalArm
    from ..dynamics.nonlinear import NonlinearArm
    from ..reduction import ReductionResult

__all__ = ["VerificationResult", "verify", "verify_all", "run_verification", "linear_form", "build_nonlinear_plant",
           "PLANTS"]

#: absolute Newton tolerance (m, rad) of the nonlinear integrator: position corrections below
#: 1e-12 are far below every reported quantity
NEWTON_ATOL = 1e-12

#: floating frame of the nonlinear plant's links (:mod:`flexctl.dynamics.nonlinear`): the chord
#: frame keeps the elastic coordinates small during the seed arm's fast moves (the root-clamped
#: frame's reach 0.2 m = L/2 in the default maneuver and the run is lost)
NONLINEAR_FRAME = "chord"

#: nonlinear plant model (:data:`flexctl.dynamics.corotational.PLANT_MODELS`): geometrically
#: exact co-rotational beams; ``"floating-frame-chord"`` is the cheaper model with small elastic
#: deformation in each link's chord frame
NONLINEAR_MODEL = "corotational"

#: about this many node-position snapshots are kept from each nonlinear run (the report's
#: pictures of the arm's motion are drawn from them)
NODE_SNAPSHOTS = 300


@dataclass(frozen=True, eq=False)
class VerificationResult:
    """One closed-loop verification (time series for the report, metrics, checks).

    Attributes
    ----------
    plant : str
        ``reduced``, ``linear`` or ``nonlinear``.
    t : ndarray, shape (n,)
        Sample instants (s); shorter than the maneuver when the run diverged.
    tip_deflection : ndarray, shape (n,)
        Elastic tip deflection of link 2 in its root-clamped frame (m).
    tip, tip_ref : ndarray, shape (n,)
        The plant's ``tip`` output and its rigid reference (m; coordinates in
        :mod:`flexctl.verification.reference`).
    tip_error : ndarray, shape (n,)
        Tip tracking error across the reference line (the straight arm at theta1_ref) (m).
    tip_xy, tip_xy_ref : ndarray, shape (n, 2)
        Tip position and rigid reference position (m); for linear plants the
        reference position plus the tip error along that line's normal.
    theta, theta_ref : ndarray, shape (n, 2)
        Joint angles (theta1, alpha) and their reference (rad).
    tau_ff, tau_fb, tau : ndarray, shape (n, 2)
        Feed-forward, feedback correction and applied (saturated) total torque (N m).
    torque_limit : tuple of float
        (N m).
    metrics : dict
        JSON-ready (:func:`flexctl.verification.metrics.run_metrics`).
    checks : list of dict
        ``{name, value, limit, unit, passed}`` per requirement.
    passed : bool
        Every check passed.
    diverged : bool
    reason : str
        Why the run stopped early ('' when complete).
    node_sample : ndarray of int, shape (F,), or None
        Nonlinear plant only: the samples at which the node positions were kept (about
        :data:`NODE_SNAPSHOTS` spread over the run, the last sample included).
    nodes, nodes_rigid : ndarray, shape (F, 2, N, 2), or None
        Node positions (m) of the nonlinear plant at ``node_sample``, and of the straight arm at
        the reference angles there.
    """

    plant: str
    t: np.ndarray
    tip_deflection: np.ndarray
    tip: np.ndarray
    tip_ref: np.ndarray
    tip_error: np.ndarray
    tip_xy: np.ndarray
    tip_xy_ref: np.ndarray
    theta: np.ndarray
    theta_ref: np.ndarray
    tau_ff: np.ndarray
    tau_fb: np.ndarray
    tau: np.ndarray
    torque_limit: tuple[float, float]
    metrics: dict
    checks: list
    passed: bool
    diverged: bool
    reason: str
    info: dict = field(default_factory=dict)
    node_sample: np.ndarray | None = None
    nodes: np.ndarray | None = None
    nodes_rigid: np.ndarray | None = None

    def summary(self) -> dict:
        """JSON-ready: plant, passed, diverged, reason, metrics, checks."""
        return {"plant": self.plant, "passed": self.passed, "diverged": self.diverged, "reason": self.reason,
                "metrics": self.metrics, "checks": self.checks, **self.info}


class _NonlinearRunner:
    """The nonlinear arm (:data:`NONLINEAR_MODEL`) stepped by generalized-alpha,
    ``settings.substeps(ref.dt)`` steps per held sample.

    ``tip`` is read across the reference line at the current reference angle theta1_ref(t_k)
    (:meth:`NonlinearArm.outputs` ``reference_angle``), so that its rigid reference is
    ``L2 sin(alpha_ref)`` and its deviation linearizes to the linear plant's.

    Each sample's outputs and tip position go into one row of a table made at :meth:`reset`, read
    by the plant's ``output_reader`` (:meth:`CorotationalArm.output_reader`; other plants through
    their :meth:`outputs`); at about :data:`NODE_SNAPSHOTS` samples the configuration is kept,
    and the node positions of those samples are computed after the run (:meth:`snapshots`).  The
    loop calls :meth:`read` once per sample of a run of thousands, so it builds no dictionary.
    """

    def __init__(self, spec: DesignSpec, ref: Reference, outputs: tuple[str, ...]):
        self._build(build_nonlinear_plant(spec.arm), spec.verification, ref, outputs)

    @classmethod
    def for_arm(cls, arm: "ArmParams | CorotationalArm | NonlinearArm", settings: VerificationSettings,
                ref: Reference, outputs: tuple[str, ...]) -> "_NonlinearRunner":
        """The runner of ``arm`` (an arm, or its plant from :func:`build_nonlinear_plant`) with the
        integrator settings ``settings`` (no design file)."""
        runner = cls.__new__(cls)
        runner._build(build_nonlinear_plant(arm) if isinstance(arm, ArmParams) else arm, settings, ref, outputs)
        return runner

    def _build(self, plant: "CorotationalArm | NonlinearArm", settings: VerificationSettings, ref: Reference,
               outputs: tuple[str, ...]) -> None:
        from ..dynamics.corotational import integrator_for

        self.arm: CorotationalArm | NonlinearArm = plant        # both name their .frame
        self.n_sub = settings.substeps(ref.dt)
        self.sim = integrator_for(self.arm, dt=ref.dt / self.n_sub, rho_inf=settings.rho_inf,
                                  atol=NEWTON_ATOL)
        self.ref = ref
        self.outputs = outputs
        self.q0 = self.arm.configuration(float(ref.q[0, 0]), float(ref.q[0, 1]))
        self._failure = ""
        self.snapshot_every = max(1, ref.n // NODE_SNAPSHOTS)
        reader = getattr(self.arm, "output_reader", None)
        self._read_outputs = reader(outputs) if reader is not None else self._dict_reader()
        self._n, self._m = ref.n, len(outputs)
        self._angle = ref.q[:, 0].tolist()            # the reference angle of ``tip`` at each sample

    def _dict_reader(self):
        """``read(q, reference_angle)`` from the plant's :meth:`outputs` (a plant without an
        ``output_reader``): the values of ``self.outputs``, then the tip's x and y."""
        arm, names = self.arm, self.outputs

        def read(q: np.ndarray, reference_angle: float) -> tuple:
            out = arm.outputs(q, reference_angle=reference_angle, names=names)
            return (*[float(out[o]) for o in names], *np.asarray(out["tip_xy"], float).tolist())

        return read

    def reset(self) -> None:
        self.sim.reset(self.q0, np.zeros(self.arm.ndof))
        self.k = 0
        self._failure = ""
        n, m = self._n, self._m
        # row k: the outputs read at sample k, then the tip's x, y; rows are written once, so the
        # outputs :meth:`read` returns (a view of its row) stay valid
        self._rows = np.zeros((n, m + 2))
        self._snap_k: list[int] = []
        self._snap_q: list[np.ndarray] = []

    def step(self, tau: np.ndarray) -> None:
        if not self.sim.advance(tau, self.n_sub):
            self._failure = "integrator did not converge"
        self.k += 1

    def read(self) -> np.ndarray:
        n, k = self._n, self.k
        j = k if k < n else n - 1
        q = self.sim.q                            # a view: read at once, copied when kept
        row = self._rows[j]
        row[:] = self._read_outputs(q, self._angle[j])
        if self._failure:
            return np.full(self._m, np.nan)
        if k % self.snapshot_every == 0 or k == n - 1:
            self._snap_k.append(k)
            self._snap_q.append(q.copy())
        return row[:self._m]

    def failure(self) -> str:
        """Why the plant stopped ('' while the integrator converges)."""
        return self._failure

    def tip_xy(self, n: int) -> np.ndarray:
        """The tip position (m) read at the first ``n`` samples, shape (n, 2)."""
        return self._rows[:n, self._m:].copy()

    def snapshots(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(node_sample, nodes, nodes_rigid)`` of :class:`VerificationResult`: the node positions
        kept in the first ``n`` samples, of the plant and of the straight arm at the reference
        angles there."""
        k = np.array([s for s in self._snap_k if s < n], int)
        if k.size == 0:
            return k, np.array([]), np.array([])
        from ..dynamics.corotational import CorotationalArm

        arm, q = self.arm, np.array(self._snap_q[:k.size])
        angles = self.ref.q[np.minimum(k, self.ref.n - 1)]
        if isinstance(arm, CorotationalArm):             # its configurations and node positions stack
            return k, arm.node_positions(q), arm.node_positions(arm.configuration(angles[:, 0], angles[:, 1]))
        return (k, np.array([arm.node_positions(x) for x in q]),
                np.array([arm.node_positions(arm.configuration(a, b)) for a, b in angles.tolist()]))

    def integrator_info(self) -> dict:
        """Integrator work and recoveries (JSON-ready)."""
        s = self.sim
        return {"integrator": {"frame": self.arm.frame, "dt_s": s.dt, "steps": s.steps,
                               "newton_iterations": s.iterations, "factorizations": s.factorizations,
                               "full_newton_retries": s.full_retries, "halved_steps": s.halved_steps,
                               "substeps": s.substeps}}


def build_nonlinear_plant(arm: ArmParams) -> "CorotationalArm | NonlinearArm":
    """The full nonlinear plant of ``arm`` (:data:`NONLINEAR_MODEL`), built with one BLAS thread
    (its modal damping then does not depend on the machine's thread count).

    The plant holds only constant matrices: the integrator holds each run's state, so runs may
    share one plant (:meth:`flexctl.pipeline.ModelCache.nonlinear` keeps it per arm).
    """
    from ..dynamics.corotational import build_plant

    with single_threaded_blas():
        return build_plant(arm, NONLINEAR_MODEL)


def _is_nonlinear_plant(model: Any) -> bool:
    """``model`` is a plant from :func:`build_nonlinear_plant`."""
    from ..dynamics.corotational import CorotationalArm
    from ..dynamics.nonlinear import NonlinearArm

    return isinstance(model, (CorotationalArm, NonlinearArm))


def _modal(spec: DesignSpec, modal: ModalModel | None) -> ModalModel:
    """``modal``, or the complete modal model of ``spec.arm`` when none is given."""
    return modal_analysis(build_fe_model(spec.arm)) if modal is None else modal


def verify(spec: DesignSpec, controller: Controller, plant: str = "linear", *, reduced: ReductionResult,
           modal: ModalModel | None = None, baseline: "VerificationResult | None" = None, modes: ClosedLoopModes | None = None,
           reference: Reference | None = None,
           model: "control.StateSpace | LinearPlant | CorotationalArm | NonlinearArm | None" = None,
           step_check: bool = True) -> VerificationResult:
    """Verify ``controller`` in closed loop with feed-forward on one plant.

    Parameters
    ----------
    spec : DesignSpec
    controller : Controller
    plant : {'reduced', 'linear', 'nonlinear'}
    reduced : ReductionResult
        The design model (:func:`flexctl.pipeline.reduce_for`).
    modal : ModalModel, optional
        The complete modal model of ``spec.arm``, whose full plant is the ``linear`` plant
        and the loop of the eigen-analysis (computed when needed and not given).
    baseline : VerificationResult, optional
        The reduced-plant result for the discrepancy metric; computed when omitted
        (and ``plant`` is not ``reduced``).
    modes : ClosedLoopModes, optional
        Precomputed closed-loop eigen-analysis of this plant's linear loop (the
        design model's for ``reduced``, the full linear plant's otherwise).
    reference : Reference, optional
        Precomputed :func:`build_reference` of ``spec``.
    model : control.StateSpace, LinearPlant, CorotationalArm or NonlinearArm, optional
        The ``plant`` already built (``linear``: ``full_plant(modal, verified_outputs(controller))``,
        or that plant's :class:`LinearPlant` at the sample time; ``nonlinear``:
        :func:`build_nonlinear_plant` of ``spec.arm``), run as :func:`run_verification` runs it;
        built from ``spec`` when omitted.
    step_check : bool, default True
        Run the nonlinear plant's step check (:func:`step_error`) when ``spec.verification``
        asks for it; False never does (the scenario and sweep runs: the same step, one run).

    Returns
    -------
    VerificationResult
    """
    if plant not in PLANTS:
        raise ValueError(f"plant={plant!r}: must be one of {PLANTS}")
    ref = build_reference(spec) if reference is None else reference
    if len(controller.measurements) != len(spec.measurements.noise_std):
        raise ValueError("controller measurements differ from the design's measurements")
    outputs = verified_outputs(controller)
    if model is None:
        if plant == "nonlinear":
            model = spec.arm
        elif plant == "reduced":
            model = reduced.system
        else:
            modal = _modal(spec, modal)
            model = full_plant(modal, outputs)
    elif plant == "nonlinear" and not (_is_nonlinear_plant(model) and model.params == spec.arm):
        raise ValueError("model: the nonlinear plant must be build_nonlinear_plant(spec.arm)")
    linear = linear_form(controller)
    if modes is None and linear is not None:
        if plant == "reduced":
            modes = closed_loop_modes(linear, reduced.system, reduced.kept_modes)
        else:
            modal = _modal(spec, modal)
            modes = closed_loop_modes(linear, full_plant(modal, controller.measurements))
    base_def = None
    if plant != "reduced":
        if baseline is None:
            baseline = verify(spec, controller, "reduced", reduced=reduced, reference=ref)
        base_def = baseline.tip_deflection
    m = spec.measurements

    def run(settings: VerificationSettings) -> VerificationResult:
        return run_verification(controller, model, ref, plant=plant, torque_limit=spec.torque_limit,
                                noise_std=m.noise_std, seed=m.seed, requirements=spec.requirements,
                                settings=settings, modes=modes, baseline_tip_deflection=base_def)

    result = run(spec.verification)
    if plant != "nonlinear" or not (step_check and spec.verification.step_check) or result.diverged:
        return result
    check = run(replace(spec.verification, max_step=2.0 * result.info["integrator"]["dt_s"], step_check=False))
    return step_error(result, check, spec.requirements.residual_window, ref.t_motion_end)


#: order in the step that :func:`step_error` assumes.  Generalized-alpha is of second order for a
#: smooth input; in the closed loops each held torque's jump excites root modes that no affordable
#: step resolves, which keeps the observed order below two (docs/theory/corotational.md), so the
#: estimate takes the first order: it overstates the error there rather than understating it
STEP_ORDER = 1


def step_error(result: VerificationResult, check: VerificationResult, window: tuple[float, float],
               t_motion_end: float) -> VerificationResult:
    """``result`` (a nonlinear run at the step ``h``) with the estimated error of its step, from
    ``check``, the same run at ``2 h``, and its verdicts made good for that error.

    Richardson's estimate for an error of order ``p`` in the step (:data:`STEP_ORDER`): the
    error of a quantity ``x_h`` is about ``|x_h - x_2h| / (2^p - 1)``.  It is taken for the
    tip deflection at every sample (its largest value over the run and over the residual
    ``window``, s after ``t_motion_end``, in ``result.info["step_check"]``) and for every checked
    value (``check["step_error"]``).  A value that is the peak of a signal over a window is
    within the signal's largest error there of its own value at the other step, so its estimate
    is the signal's: the residual vibration (tip deflection in the residual window), the final tip
    error (tip position over the final window), the peak tip error (the whole run); any other
    value's is its own difference (a distance's error is within its point's, Euclidean).  A
    check that passes by no more than its estimate is not verified at this step: it fails, with a
    note that says so and what to change.
    When ``check`` diverged, the info says so and the verdicts stand without an estimate.
    """
    info: dict[str, Any] = {"step_s": result.info["integrator"]["dt_s"],
                            "check_step_s": check.info["integrator"]["dt_s"], "order": STEP_ORDER}
    if check.diverged:
        info["check_diverged"] = check.reason
        return replace(result, info={**result.info, "step_check": info})
    scale = 2.0 ** STEP_ORDER - 1.0
    n = min(result.t.size, check.t.size)
    t = result.t[:n]

    def sup(a: np.ndarray, b: np.ndarray, where: np.ndarray | None = None) -> float:
        d = np.linalg.norm(a[:n] - b[:n], axis=1) if a.ndim > 1 else np.abs(a[:n] - b[:n])
        if where is not None:
            d = d[where]
        return float(d.max()) / scale if d.size else 0.0

    w0, w1 = t_motion_end + window[0], t_motion_end + window[1]
    in_window = (t >= w0 - 1e-12) & (t <= w1 + 1e-12)
    final = t >= result.t[-1] - FINAL_WINDOW_S - 1e-12
    info["tip_deflection_error_m"] = sup(result.tip_deflection, check.tip_deflection)
    info["tip_deflection_error_window_m"] = (sup(result.tip_deflection, check.tip_deflection, in_window)
                                             if in_window.any() else None)
    signal = {"residual_vibration_mm": 1e3 * info["tip_deflection_error_window_m"]
              if info["tip_deflection_error_window_m"] is not None else None,
              "final_tip_error_mm": 1e3 * sup(result.tip_xy, check.tip_xy, final),
              "max_tip_error_mm": 1e3 * sup(result.tip_error, check.tip_error)}
    coarse = {c["name"]: c for c in check.checks}
    checks, within = [], []
    for c in result.checks:
        other = coarse.get(c["name"])
        c = dict(c)
        if c["value"] is not None and other is not None and other["value"] is not None \
                and c["name"] not in ("no_divergence", "closed_loop_stable", "min_damping"):
            own = abs(float(c["value"]) - float(other["value"])) / scale
            err = max(own, signal.get(c["name"]) or 0.0)
            c["step_error"] = err
            margin = float(c["limit"]) - float(c["value"])
            if abs(margin) <= err:
                within.append(c["name"])
                unit = f" {c['unit']}" if c["unit"] and c["unit"] != "1" else ""
                what = (f"passes by {margin:.2g}{unit}, within the nonlinear plant's estimated step error "
                        f"({err:.2g}{unit}): not verified at this step (a shorter verification.max_step decides it)"
                        if c["passed"] else f"fails by {-margin:.2g}{unit}, within the nonlinear plant's estimated "
                        f"step error ({err:.2g}{unit})")
                c["passed"] = False
                c["note"] = "; ".join(x for x in (c.get("note", ""), what) if x)
        checks.append(c)
    info["within_step_error"] = within
    return replace(result, checks=checks, passed=all(c["passed"] for c in checks),
                   info={**result.info, "step_check": info})


def verified_outputs(controller: Controller) -> tuple[str, ...]:
    """Outputs a verified plant carries: :data:`~flexctl.spec.DESIGN_OUTPUTS`, then the
    controller's other measurements."""
    return tuple(dict.fromkeys(DESIGN_OUTPUTS + tuple(controller.measurements)))


def run_verification(controller: Controller,
                     model: "control.StateSpace | LinearPlant | ArmParams | CorotationalArm | NonlinearArm",
                     ref: Reference, *,
                     plant: str, torque_limit: tuple[float, float], noise_std: tuple[float, ...], seed: int,
                     requirements: Requirements, settings: VerificationSettings,
                     modes: ClosedLoopModes | None = None,
                     baseline_tip_deflection: np.ndarray | None = None) -> VerificationResult:
    """The closed loop of ``controller`` with ``model`` on ``ref`` (the core of :func:`verify`).

    ``model`` is a linear ``StateSpace`` (inputs tau1, tau2; outputs include
    :func:`verified_outputs`), run by exact ZOH, that plant already discretized (a
    :class:`LinearPlant` at ``ref.dt`` reading :func:`verified_outputs`), an ``ArmParams``, run
    as its nonlinear plant, or that plant already built (:func:`build_nonlinear_plant`);
    ``plant`` names it in the result (``reduced``, ``linear`` or ``nonlinear``).
    ``modes`` is the eigen-analysis of the linear loop reported with the metrics;
    ``baseline_tip_deflection`` the reduced-plant tip deflection of the discrepancy metric.
    """
    if len(noise_std) != len(controller.measurements):
        raise ValueError(f"{len(noise_std)} noise standard deviations for {len(controller.measurements)} "
                         "measurements")
    from control import StateSpace        # imported with LinearPlant

    outputs = verified_outputs(controller)
    coords = "nonlinear" if plant == "nonlinear" else "linear"
    r_all = ref.outputs(outputs, coords)
    noise = measurement_noise(noise_std, ref.n, seed)
    if isinstance(model, LinearPlant):
        if model.outputs != outputs or model.model.dt != ref.dt:
            raise ValueError(f"model: a LinearPlant reading {model.outputs} at dt = {model.model.dt} s; the loop "
                             f"reads {outputs} at dt = {ref.dt} s")
        runner = model
    elif isinstance(model, StateSpace):
        runner = LinearPlant(model, ref.dt, outputs)
    else:                                 # an arm, or its nonlinear plant already built
        runner = _NonlinearRunner.for_arm(model, settings, ref, outputs)
    with single_threaded_blas():        # one BLAS thread for the whole run (shared cores)
        rec = run_loop(runner, controller, ref, r_all, torque_limit=torque_limit, noise=noise,
                       divergence_tip=settings.divergence_tip, divergence_joint=settings.divergence_joint)
    if isinstance(runner, _NonlinearRunner):
        rec = replace(rec, extra={"tip_xy": runner.tip_xy(rec.t.size)})
    res = _result(plant, rec, ref, modes, baseline_tip_deflection, stateful=linear_form(controller) is None,
                  requirements=requirements, torque_limit=torque_limit)
    if rec.controller_stats is not None:
        res = replace(res, metrics={**res.metrics, "controller": rec.controller_stats})
    if isinstance(runner, _NonlinearRunner):
        node_sample, nodes, nodes_rigid = runner.snapshots(res.t.size)
        res = replace(res, info={**res.info, **runner.integrator_info()}, node_sample=node_sample, nodes=nodes,
                      nodes_rigid=nodes_rigid)
    return res


def linear_form(controller: Controller) -> Controller | None:
    """The controller as an LTI one for the eigen-analysis: itself, or for a stateful
    controller its documented unconstrained linear equivalent (MPC: ``factory.linear_equivalent``,
    exact while no bound is active), or None."""
    if controller.lti is not None:
        return controller
    lin = getattr(controller.factory, "linear_equivalent", None)
    if lin is None:
        return None
    return Controller(kind=controller.kind, dt=controller.dt, measurements=controller.measurements,
                      design_model=controller.design_model, lti=lin, settings=controller.settings,
                      info=controller.info)


def arrival_direction(ref: Reference) -> np.ndarray | None:
    """Unit direction (shape (2,)) in which the rigid tip arrives at its final target: from the
    last point of the rigid tip path that is 1 % of the tip travel away from the target; None
    when the tip does not travel."""
    if ref.tip_travel <= 0.0:
        return None
    target = ref.tip_xy[-1]
    d = np.linalg.norm(ref.tip_xy - target, axis=1)
    far = np.flatnonzero(d >= 0.01 * ref.tip_travel)
    if far.size == 0:
        return None
    v = target - ref.tip_xy[far[-1]]
    return v / np.linalg.norm(v)


def _result(plant: str, rec: LoopRecord, ref: Reference, modes, base_def, stateful, *, requirements: Requirements,
            torque_limit: tuple[float, float]) -> VerificationResult:
    n = rec.t.shape[0]
    o = rec.outputs
    col = {name: i for i, name in enumerate(o)}
    tip_def = rec.y[:, col["tip_deflection"]]
    tip, tip_ref = rec.y[:, col["tip"]], rec.r[:, col["tip"]]
    theta = rec.y[:, [col["theta1"], col["alpha"]]]
    theta_ref = ref.q[:n]
    xy_ref = ref.tip_xy[:n]
    normal = np.column_stack([-np.sin(theta_ref[:, 0]), np.cos(theta_ref[:, 0])])
    if plant == "nonlinear":
        xy = rec.extra["tip_xy"][:n]
        err = np.einsum("ij,ij->i", xy - xy_ref, normal)
    else:
        err = tip - tip_ref
        xy = xy_ref + err[:, None] * normal
    joint_err = theta - theta_ref
    tau_cmd = rec.tau_ff + rec.u
    to_target = np.linalg.norm(xy - ref.tip_xy[-1], axis=1)
    arrival = arrival_direction(ref)
    past = None if arrival is None else (xy - ref.tip_xy[-1]) @ arrival
    band = requirements.settling_band_mm
    metrics = run_metrics(rec.t, err, tip_def, rec.tau, tau_cmd, rec.saturated, joint_err,
                          tip_to_target=to_target, dt=ref.dt,
                          settling_band=None if band is None else 1e-3 * band, tip_past_target=past,
                          t_motion_end=ref.t_motion_end, t_final=ref.t_final,
                          window=requirements.residual_window, tip_travel=ref.tip_travel,
                          torque_limit=torque_limit, diverged=rec.diverged, reduced_tip_deflection=base_def,
                          modes=modes)
    checks = requirement_checks(requirements, metrics, diverged=rec.diverged, reason=rec.reason,
                                modes=modes, stateful=stateful)
    return VerificationResult(plant=plant, t=rec.t, tip_deflection=tip_def, tip=tip, tip_ref=tip_ref, tip_error=err,
                              tip_xy=xy, tip_xy_ref=xy_ref, theta=theta, theta_ref=theta_ref, tau_ff=rec.tau_ff,
                              tau_fb=rec.u, tau=rec.tau, torque_limit=torque_limit, metrics=metrics,
                              checks=checks, passed=all(c["passed"] for c in checks), diverged=rec.diverged,
                              reason=rec.reason)


def verify_all(spec: DesignSpec, controller: Controller, plants: tuple[str, ...] = PLANTS, *,
               reduced: ReductionResult, modal: ModalModel | None = None,
               nonlinear: "CorotationalArm | NonlinearArm | None" = None) -> dict[str, VerificationResult]:
    """Verify on several plants sharing the reference, the reduced baseline and the eigen-analysis
    (``reduced`` and ``modal`` as for :func:`verify`; ``nonlinear``: the nonlinear plant of
    ``spec.arm`` already built, :func:`verify`'s ``model`` of that plant)."""
    bad = [p for p in plants if p not in PLANTS]
    if bad:
        raise ValueError(f"plant={bad[0]!r}: must be one of {PLANTS}")
    ref = build_reference(spec)
    base = verify(spec, controller, "reduced", reduced=reduced, reference=ref)
    full_modes = None
    linear = linear_form(controller)
    if linear is not None and any(p != "reduced" for p in plants):
        modal = _modal(spec, modal)
        full_modes = closed_loop_modes(linear, full_plant(modal, controller.measurements))
    out: dict[str, VerificationResult] = {}
    for p in plants:
        out[p] = base if p == "reduced" else verify(spec, controller, p, reduced=reduced, modal=modal,
                                                     baseline=base, modes=full_modes, reference=ref,
                                                     model=nonlinear if p == "nonlinear" else None)
    return out
