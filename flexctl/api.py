"""The public Python API: one function per step of the pipeline, systems in, systems out.

::

    arm = load_arm("designs/seed_arm.toml")                      # ArmParams
    modal = modal_analysis(build_fe_model(arm))                  # ModalModel (all modes)
    G = full_plant(modal)                                        # control.StateSpace, 404 states
    red = reduce_model(modal, n_modes=6)                         # ReductionResult; red.system: 12 states
    K = lqg(red.system, ("theta1", "alpha", "tip_deflection"), LQGSettings(), 1e-3)
    ref = reference(arm, maneuver, 1e-3)                         # rigid reference + feed-forward
    res = verify(K, G, ref, (1.0, 0.5))                          # Verification (requirement units)

Every synthesis function takes the continuous design model as a ``control.StateSpace``
(inputs ``tau1, tau2`` in N m, named outputs), the measured outputs, its frozen settings
dataclass (:mod:`flexctl.settings`) and the sample time, and returns a
:class:`~flexctl.synthesis.controller.Controller`.  Design files are a layer on top:
:func:`load_design` validates one, and :func:`run_report` runs every step of it and writes
its report.  Units are SI (rad, m, N m, s).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from .spec import DESIGN_OUTPUTS as _DESIGN_OUTPUTS

if TYPE_CHECKING:
    import control

    from .spec import DesignSpec, ManeuverSpec, Requirements, VerificationSettings
    from ._validate import Field
    from .params import ArmParams
    from .plant.fe import FEModel
    from .plant.modal import ModalModel
    from .pipeline import ModelCache
    from .reduction import ReductionResult
    from .results import Verification
    from .settings import HinfSettings, LQGSettings, MPCSettings
    from .synthesis.controller import Controller
    from .verification.reference import Reference

__all__ = ["load_arm", "build_fe_model", "modal_analysis", "full_plant", "reduce_model", "lqg", "hinf", "mpc",
           "reference", "verify", "load_design", "run_report", "DESIGN_OUTPUTS"]

#: outputs of the plants the API builds by default: the joint angles, the relative joint-2
#: angle, the tip and the elastic tip deflection (what synthesis and verification read)
DESIGN_OUTPUTS = _DESIGN_OUTPUTS


def load_arm(path: str | Path) -> "ArmParams":
    """Load and validate an arm file (TOML): the two links, the masses, the mesh.

    Parameters
    ----------
    path : str or Path
        An arm file such as ``designs/seed_arm.toml`` (schema in ``designs/README.md``).

    Returns
    -------
    ArmParams
        The arm in SI units.

    Raises
    ------
    DesignError
        For an unreadable file or a bad key, naming the file, key, value and what is allowed.

    Examples
    --------
    >>> import flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml")
    >>> arm.elements_per_link
    50
    """
    from .params import load_arm as _load_arm

    return _load_arm(path)


def build_fe_model(arm: "ArmParams", n_elements: int | None = None, *, mass: str | None = None,
                   bc: str = "free") -> "FEModel":
    """Assemble the arm's finite-element model: sparse mass ``M``, stiffness ``K`` and input ``F``.

    Parameters
    ----------
    arm : ArmParams
        The arm.
    n_elements : int, optional
        Euler-Bernoulli elements per link (default ``arm.elements_per_link``).
    mass : {'lumped', 'consistent'}, optional
        Mass matrix (default ``arm.mass``).
    bc : {'free', 'ccc', 'ccf'}
        ``free`` is the manipulator (joints free to rotate); ``ccc`` and ``ccf`` are
        clamped checks.

    Returns
    -------
    FEModel
        ``4 n_elements + 2`` generalized coordinates for ``free`` (202 at 50 elements per link).

    Raises
    ------
    TypeError
        When ``arm`` is not an ``ArmParams``.
    ValueError
        For ``n_elements < 1`` or an unknown ``mass`` or ``bc``.

    Examples
    --------
    >>> import flexctl
    >>> fe = flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml"), 10)
    >>> fe.dof
    42
    """
    from .params import ArmParams
    from .plant.fe import build_fe_model as _build

    _expect("build_fe_model", "arm", arm, ArmParams, "flexctl.load_arm(path)")
    return _build(arm, n_elements, mass=mass, bc=bc)


def modal_analysis(fe: "FEModel", n_modes: int | None = None, *, zeta: float | None = None) -> "ModalModel":
    """Natural frequencies, mass-normalized mode shapes and modal input/output maps of ``fe``.

    Parameters
    ----------
    fe : FEModel
        From :func:`build_fe_model`.
    n_modes : int, optional
        Number of lowest modes (default all: the complete modal model, whose modal sum is
        the FE plant exactly).
    zeta : float, optional
        Modal damping ratio of every vibration mode (default the arm's).

    Returns
    -------
    ModalModel
        ``frequencies_hz`` (ascending, the two rigid modes at 0 Hz first), ``omega`` (rad/s),
        ``zeta``, the modal input matrix ``f`` and output maps.

    Raises
    ------
    TypeError
        When ``fe`` is not an ``FEModel``.
    ValueError
        For ``n_modes`` out of range.

    Examples
    --------
    >>> import flexctl
    >>> fe = flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml"))
    >>> modal = flexctl.modal_analysis(fe)
    >>> len(modal.frequencies_hz)                     # every mode of the 202-coordinate model
    202
    """
    from .plant.fe import FEModel
    from .plant.modal import modal_analysis as _modal

    _expect("modal_analysis", "fe", fe, FEModel, "flexctl.build_fe_model(arm)")
    return _modal(fe, n_modes, zeta=zeta)


def full_plant(modal: "ModalModel", outputs: Sequence[str] = DESIGN_OUTPUTS) -> "control.StateSpace":
    """The full linear plant of ``modal`` in modal coordinates (404 states for the seed arm).

    Parameters
    ----------
    modal : ModalModel
        From :func:`modal_analysis`.
    outputs : sequence of str
        Output names (:data:`flexctl.plant.fe.OUTPUT_NAMES`: theta1, theta2, alpha, tip,
        tip_deflection, strain1, strain2); default :data:`DESIGN_OUTPUTS`.

    Returns
    -------
    control.StateSpace
        Continuous; inputs ``tau1, tau2`` (N m), outputs as named (rad, m, strain), states
        ``z_p, dz_p`` per mode.

    Raises
    ------
    TypeError
        When ``modal`` is not a ``ModalModel``.
    ValueError
        For an unknown output name.
    DesignError
        For one string or an empty sequence as ``outputs`` instead of a sequence of names.

    Examples
    --------
    >>> import flexctl
    >>> modal = flexctl.modal_analysis(flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml")))
    >>> flexctl.full_plant(modal).nstates
    404
    """
    from .plant.modal import ModalModel, full_plant as _full

    _expect("full_plant", "modal", modal, ModalModel, "flexctl.modal_analysis(fe)")
    return _full(modal, _names("outputs", outputs))


def reduce_model(modal: "ModalModel", method: str = "modal", *, n_modes: int = 6, order: int | None = None,
                 outputs: Sequence[str] = DESIGN_OUTPUTS, ranking: str = "band",
                 band_hz: Sequence[float] = (0.0, 50.0), static_correction: bool = False,
                 measure: bool = True) -> "ReductionResult":
    """Reduce the full plant of ``modal`` to a design model, its rigid-body part kept exactly.

    Parameters
    ----------
    modal : ModalModel
        The complete modal model (the reference plant of every error).
    method : {'modal', 'balanced', 'balanced-band'}
        Modal truncation, balanced truncation of the flexible part, or frequency-limited
        balanced truncation over ``band_hz``.
    n_modes : int
        Modal truncation: modes kept, the two rigid ones included (6 gives 12 states).
    order : int, optional
        Balanced methods: number of states (default 12).
    outputs : sequence of str
        Output names (default :data:`DESIGN_OUTPUTS`).
    ranking : {'band', 'hinf'}
        Modal truncation: vibration modes ranked by frequency band or by H-infinity norm.
    band_hz : (float, float)
        Band (Hz) of the ranking, of the frequency-limited balancing and of the in-band error.
    static_correction : bool
        Add the truncated part's static compliance as a feedthrough ``D``.
    measure : bool
        Compute the certified H-infinity errors (``hinf_error``, ``band_error``, ...).

    Returns
    -------
    ReductionResult
        ``.system`` is the design model (``control.StateSpace``); ``.kept_modes`` the modes of
        a modal truncation; the errors when measured.

    Raises
    ------
    TypeError
        When ``modal`` is not a ``ModalModel``.
    DesignError
        For an unknown method or ranking, ``n_modes`` or ``order`` that is not a whole number in
        range, one string or an empty sequence as ``outputs``, or a ``static_correction`` or
        ``measure`` that is not a bool.

    Examples
    --------
    >>> import flexctl
    >>> modal = flexctl.modal_analysis(flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml")))
    >>> red = flexctl.reduce_model(modal, n_modes=6, measure=False)
    >>> red.system.nstates, red.kept_modes
    (12, (0, 1, 2, 3, 4, 5))
    """
    from ._validate import Field
    from .design import REDUCTION_SCHEMA
    from .plant.modal import ModalModel
    from .reduction import reduce_model as _reduce

    _expect("reduce_model", "modal", modal, ModalModel, "flexctl.modal_analysis(fe)")
    return _reduce(modal, method, n_modes=n_modes, order=order, outputs=_names("outputs", outputs), ranking=ranking,
                   band_hz=tuple(band_hz),
                   static_correction=_argument("static_correction", static_correction,
                                               REDUCTION_SCHEMA["static_correction"]),
                   measure=_argument("measure", measure, Field("bool")))


def _expect(function: str, arg: str, value: object, kind: type, source: str) -> None:
    """A ``TypeError`` naming the function, the argument, the type it takes and where one comes from."""
    if not isinstance(value, kind):
        raise TypeError(f"{function}: {arg} must be {kind.__name__} ({source}), not {type(value).__name__}")


def _check_types(plant: object, settings: object, settings_type: type, function: str) -> None:
    import control

    if not isinstance(plant, control.StateSpace):
        hint = " (a ReductionResult's design model is its .system)" if hasattr(plant, "kept_modes") else ""
        raise TypeError(f"{function}: plant must be a control.StateSpace, not {type(plant).__name__}{hint}")
    if not isinstance(settings, settings_type):
        raise TypeError(f"{function}: settings must be {settings_type.__name__}, not {type(settings).__name__}")


def _argument(name: str, value: object, field: "Field") -> object:
    """``value`` of the argument ``name`` checked as the design file's key of schema ``field``
    (a :class:`DesignError` naming the argument otherwise); numpy numbers and sequences are taken
    as the Python numbers and lists they hold."""
    from ._validate import check_arguments

    return check_arguments({name: value}, {name: field})[name]


def _names(name: str, value: object) -> tuple:
    """A sequence argument (``measurements``, ``designs``) as a tuple; one string is refused, not
    read letter by letter."""
    from .exceptions import DesignError

    what = "design files" if name == "designs" else "output names"
    if isinstance(value, (str, bytes, Path)):
        raise DesignError("<input>", name, str(value) if isinstance(value, Path) else value,
                          f"a sequence (tuple or list) of {what}, not one {'path' if isinstance(value, Path) else 'string'}: "
                          f"({str(value)!r},)")
    if not hasattr(value, "__iter__"):
        raise DesignError("<input>", name, value, f"a sequence (tuple or list) of {what}")
    names = tuple(value)                # type: ignore[arg-type]
    if not names:
        raise DesignError("<input>", name, list(names), f"a non-empty sequence of {what}")
    return names


def _kept_modes(kept_modes: object, plant: "control.StateSpace", modal: object = None) -> tuple[int, ...] | None:
    """The ``kept_modes`` argument: the plant-mode number of each 2x2 block of ``plant`` (a modal
    truncation's ``kept_modes``), each once, each a mode of ``modal`` when that is a ``ModalModel``."""
    from ._validate import count_argument, int_at_least, int_in_range
    from .exceptions import DesignError
    from .plant.modal import ModalModel

    if kept_modes is None:
        return None
    if isinstance(kept_modes, (str, bytes)) or not hasattr(kept_modes, "__iter__"):
        raise DesignError("<input>", "kept_modes", kept_modes, "a sequence of mode numbers (a ReductionResult's "
                          ".kept_modes)")
    top = modal.n_modes - 1 if isinstance(modal, ModalModel) else None
    check = int_at_least(0) if top is None else int_in_range(0, top, f"the modes of modal, {top + 1} in all")
    modes = tuple(count_argument("kept_modes", k, check) for k in kept_modes)      # type: ignore[union-attr]
    blocks = plant.nstates // 2
    if len(modes) != blocks or len(set(modes)) != len(modes):
        raise DesignError("<input>", "kept_modes", list(modes), f"{blocks} different mode numbers, one per 2x2 block "
                          f"of the plant's {plant.nstates} states (a ReductionResult's .kept_modes)")
    return modes


def _sample_time(dt: object) -> float:
    """The sample time argument ``dt`` (s), with the design file's ``[design] sample_time`` checks."""
    from .design import DESIGN_SCHEMA

    return _argument("dt", dt, DESIGN_SCHEMA["sample_time"])


def _torque_limit(torque_limit: object) -> tuple[float, float]:
    """The ``torque_limit`` argument: one limit (N m) per joint torque, or one for both, with
    ``[limits] torque``'s checks (:func:`flexctl.spec.per_torque`)."""
    from .spec import LIMITS_SCHEMA, per_torque

    return per_torque(_argument("torque_limit", torque_limit, LIMITS_SCHEMA["torque"]), file="<input>",
                      key="torque_limit")


def _noise(noise_std: Sequence[float] | None, measurements: Sequence[str]) -> tuple[float, ...]:
    """The ``noise_std`` argument: one standard deviation per measurement, with ``[measurements]
    noise_std``'s checks (default 0)."""
    from .design import MEASUREMENTS_SCHEMA
    from .exceptions import DesignError

    if noise_std is None:
        return (0.0,) * len(measurements)
    std = _argument("noise_std", noise_std, MEASUREMENTS_SCHEMA["noise_std"])
    if len(std) != len(measurements):
        raise DesignError("<input>", "noise_std", list(std),
                          f"{len(measurements)} values, one per measurement ({', '.join(measurements)})")
    return std


def lqg(plant: "control.StateSpace", measurements: Sequence[str], settings: "LQGSettings", dt: float, *,
        noise_std: Sequence[float] | None = None, modal: "ModalModel | None" = None) -> "Controller":
    """LQG controller (LQR + Kalman filter, optional roll-off and integral action) on ``plant``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous design model: inputs ``tau1, tau2`` (N m); outputs include
        ``measurements`` and theta1, alpha (or theta2), tip_deflection, tip.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : LQGSettings
        Weights and filter settings.
    dt : float
        Sample time (s).
    noise_std : sequence of float, optional
        Measurement noise standard deviations (output units), one per measurement: what
        the Kalman filter assumes when ``settings.measurement_noise`` is 0 (default 0,
        floored at ``settings.noise_floor``).
    modal : ModalModel, optional
        The arm's complete modal model; needed by ``settings.feedforward_prefilter =
        "quasi_static"`` (its quasi-static compliance), unused otherwise.

    Returns
    -------
    Controller
        ``kind="lqg"``; ``lti`` maps the error ``e = r - y`` to the torque correction ``u``
        (N m) added to the feed-forward (with the prefilter: ``factory`` runs the same ``e -> u``
        map on ``r + C_ff tau_ff - y``, ``lti`` is None).

    Raises
    ------
    TypeError
        When ``plant`` is not a ``StateSpace`` or ``settings`` not an ``LQGSettings``.
    ValueError
        ``settings.feedforward_prefilter = "quasi_static"`` without ``modal``.
    SynthesisError
        When a Riccati equation has no stabilizing solution or the loop is unstable.
    DesignError
        For settings inconsistent with the model (e.g. per-channel lengths), a sample time
        outside the design file's ``sample_time`` range, one string or an empty sequence as
        ``measurements``, or ``noise_std`` not one value in [0, 1] per measurement.

    Examples
    --------
    >>> import flexctl
    >>> modal = flexctl.modal_analysis(flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml")))
    >>> red = flexctl.reduce_model(modal, measure=False)
    >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"),
    ...                 flexctl.LQGSettings(q_tip=1e5, r=(100.0, 100.0)), 1e-3)
    >>> K.kind
    'lqg'
    """
    from .settings import LQGSettings
    from .synthesis.lqg import lqg_controller

    _check_types(plant, settings, LQGSettings, "lqg")
    meas = _names("measurements", measurements)
    return lqg_controller(plant, meas, settings, _sample_time(dt), _noise(noise_std, meas), modal=modal)


def hinf(plant: "control.StateSpace", measurements: Sequence[str], settings: "HinfSettings", dt: float, *,
         modal: "ModalModel", kept_modes: Sequence[int] | None = None) -> "Controller":
    """H-infinity mixed-sensitivity controller (bounded-real LMIs) on ``plant``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous design model: inputs ``tau1, tau2`` (N m); outputs include ``measurements``.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : HinfSettings
        Weights, uncertainty bound and solver settings.
    dt : float
        Sample time (s) at which the controller runs (Tustin).
    modal : ModalModel
        The complete modal model of the arm: W3 is fitted to the error between its full
        plant and ``plant``; it gives the static correction and the feed-forward prefilter.
    kept_modes : sequence of int, optional
        Modes of ``modal`` that ``plant`` keeps (``ReductionResult.kept_modes``; default the
        lowest ``nstates / 2``), for ``settings.static_correction``, which applies to a modal
        truncation only.

    Returns
    -------
    Controller
        ``kind="hinf"``; continuous ``e -> u`` controller, run with the quasi-static
        feed-forward prefilter unless ``settings.feedforward_prefilter == "none"``.

    Raises
    ------
    TypeError
        When ``plant`` is not a ``StateSpace`` or ``settings`` not an ``HinfSettings``.
    SynthesisError
        When the LMIs are infeasible or the controller does not stabilize ``plant``.
    DesignError
        For settings inconsistent with the model (``settings.static_correction`` with a ``plant``
        that already has a feedthrough), a sample time outside the design file's ``sample_time``
        range, one string or an empty sequence as ``measurements``, or ``kept_modes`` that are not
        one mode of ``modal`` per 2x2 block of ``plant``, each once.

    Examples
    --------
    >>> import flexctl
    >>> modal = flexctl.modal_analysis(flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml")))
    >>> red = flexctl.reduce_model(modal, measure=False)
    >>> K = flexctl.hinf(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.HinfSettings(), 1e-3,
    ...                  modal=modal, kept_modes=red.kept_modes)
    >>> K.info["gamma"] > 0
    True
    """
    import numpy as np

    from .settings import HinfSettings
    from .synthesis.hinf import hinf_design_controller

    from .exceptions import DesignError

    _check_types(plant, settings, HinfSettings, "hinf")
    meas = _names("measurements", measurements)
    if settings.static_correction and np.any(np.asarray(plant.D)):
        raise DesignError("<HinfSettings>", "static_correction", True,
                          "false when plant already has a feedthrough D (a statically corrected reduction): the "
                          "setting adds the truncated modes' static compliance a second time")
    return hinf_design_controller(plant, meas, settings, _sample_time(dt), modal,
                                  kept_modes=_kept_modes(kept_modes, plant, modal))


def mpc(plant: "control.StateSpace", measurements: Sequence[str], settings: "MPCSettings", dt: float,
        torque_limit: Sequence[float], *, noise_std: Sequence[float] | None = None,
        modal: "ModalModel | None" = None, kept_modes: Sequence[int] | None = None) -> "Controller":
    """Linear MPC (CasADi QP, hard total-torque bounds, offset-free Kalman filter) on ``plant``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous design model: inputs ``tau1, tau2`` (N m); outputs include
        ``measurements`` and theta1, alpha (or theta2), tip_deflection.
    measurements : sequence of str
        Measured outputs, the order of ``y`` and ``r``.
    settings : MPCSettings
        Horizon, solver, weights and filter settings.
    dt : float
        Sample time (s) of the prediction model and the controller.
    torque_limit : sequence of float
        Limits (N m) on ``|tau_ff + u|`` per joint (one value for both joints, as the design
        file's ``[limits] torque``), hard constraints of the QP.
    noise_std : sequence of float, optional
        Measurement noise standard deviations (output units), as for :func:`lqg`.
    modal, kept_modes : ModalModel and sequence of int, optional
        With both (and ``settings.static_correction``, and ``plant`` without a feedthrough):
        the estimator model gets the static compliance of the modes of ``modal`` that
        ``plant`` does not keep.

    Returns
    -------
    Controller
        ``kind="mpc"``; ``factory()`` builds a running MPC, ``factory.linear_equivalent``
        is its unconstrained discrete ``e -> u`` equivalent.

    Raises
    ------
    TypeError
        When ``plant`` is not a ``StateSpace`` or ``settings`` not an ``MPCSettings``.
    SynthesisError
        When the unconstrained loop on ``plant`` is not stable.
    DesignError
        For a solver that does not support the formulation, inconsistent settings, a
        ``torque_limit`` that is not one limit > 0 per joint or one for both, ``noise_std`` of the
        wrong length or range, a sample time outside the design file's range, one string or an empty
        sequence as ``measurements``, or ``kept_modes`` that are not one mode of ``modal`` per 2x2
        block of ``plant``, each once.

    Examples
    --------
    >>> import flexctl
    >>> modal = flexctl.modal_analysis(flexctl.build_fe_model(flexctl.load_arm("designs/seed_arm.toml")))
    >>> red = flexctl.reduce_model(modal, measure=False)
    >>> K = flexctl.mpc(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.MPCSettings(horizon=20),
    ...                 1e-3, (1.0, 0.5), modal=modal, kept_modes=red.kept_modes)
    >>> K.info["horizon"]
    20
    """
    import numpy as np

    from .settings import MPCSettings
    from .synthesis.mpc import mpc_controller, with_static_correction

    _check_types(plant, settings, MPCSettings, "mpc")
    meas = _names("measurements", measurements)
    design = plant
    kept = _kept_modes(kept_modes, plant, modal)
    if settings.static_correction and not np.any(np.asarray(plant.D)) and modal is not None and kept is not None:
        design = with_static_correction(plant, modal, kept)
    return mpc_controller(design, meas, settings, _sample_time(dt), _torque_limit(torque_limit),
                          _noise(noise_std, meas))


def reference(arm: "ArmParams", maneuver: "ManeuverSpec", dt: float) -> "Reference":
    """The maneuver's rigid-body reference and feed-forward, sampled at the controller's rate.

    Parameters
    ----------
    arm : ArmParams
        The arm whose rigid-body inverse dynamics give the feed-forward torque (a payload
        known to the feed-forward belongs here).
    maneuver : ManeuverSpec
        The motion: kind (``quintic``, ``minimum_jerk``, ``waypoints``), joint angles (rad),
        times, duration and hold (s).
    dt : float
        Sample time (s).

    Returns
    -------
    Reference
        Samples ``t``, joint reference ``q`` (rad), feed-forward ``tau_ff`` (N m, held over
        each sample), rigid tip path ``tip_xy`` (m).

    Raises
    ------
    TypeError
        When ``arm`` is not an ``ArmParams`` or ``maneuver`` not a ``ManeuverSpec``.
    ValueError
        For a maneuver the trajectory generator rejects (e.g. times not increasing).
    DesignError
        For a sample time outside the design file's ``sample_time`` range (a ``ValueError`` too).

    Examples
    --------
    >>> import math, flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml")
    >>> move = flexctl.ManeuverSpec(kind="quintic", theta1=(0.0, math.pi / 2), alpha=(0.0, 0.0),
    ...                             times=(0.0, 1.0), duration=1.0, hold=1.0)
    >>> ref = flexctl.reference(arm, move, 1e-3)
    >>> ref.n, ref.tau_ff.shape
    (2001, (2001, 2))
    """
    from .params import ArmParams
    from .spec import ManeuverSpec
    from .verification.reference import reference_for

    _expect("reference", "arm", arm, ArmParams, "flexctl.load_arm(path)")
    _expect("reference", "maneuver", maneuver, ManeuverSpec, "flexctl.ManeuverSpec(...) or a design's .maneuver")
    return reference_for(arm, maneuver, _sample_time(dt))


def verify(controller: "Controller", plant: "control.StateSpace | ArmParams", reference: "Reference",
           torque_limit: Sequence[float], *, requirements: "Requirements | None" = None,
           noise_std: Sequence[float] | None = None, seed: int = 1,
           settings: "VerificationSettings | None" = None, name: str | None = None,
           kept_modes: Sequence[int] | None = None, baseline: "Verification | None" = None,
           cache: "ModelCache | None" = None) -> "Verification":
    """Run ``controller`` with the feed-forward in closed loop on ``plant`` and check the requirements.

    The loop is sampled-data: zero-order hold on the torque, saturation of the total torque
    at ``torque_limit``, seeded white measurement noise.

    Parameters
    ----------
    controller : Controller
        From :func:`lqg`, :func:`hinf` or :func:`mpc`.
    plant : control.StateSpace or ArmParams
        A linear plant (the design model or :func:`full_plant`; its outputs include
        :data:`DESIGN_OUTPUTS` and the measurements), simulated by exact ZOH, or an arm,
        simulated as the geometrically exact nonlinear plant.
    reference : Reference
        From :func:`reference`, at the controller's sample time.
    torque_limit : sequence of float
        Saturation (N m) of the total torque per joint (one value for both joints, as the design
        file's ``[limits] torque``).
    requirements : Requirements, optional
        What to check (default: only stability and divergence).
    noise_std : sequence of float, optional
        Measurement noise standard deviations (output units), one per measurement (default 0).
    seed : int
        Seed of the noise.
    settings : VerificationSettings, optional
        Nonlinear integrator and divergence settings (default ``VerificationSettings()``).
    name : str, optional
        The plant's name in the result: default ``linear`` for a ``StateSpace``, ``nonlinear``
        for an arm; ``reduced`` for the design model.
    kept_modes : sequence of int, optional
        Plant-mode number of each 2x2 block of a linear ``plant`` (a modal truncation's
        ``kept_modes``), naming the closed-loop modes.
    baseline : Verification, optional
        The run on the design model, for the spillover metric
        (``series.metrics["discrepancy_tip_deflection_m"]``).
    cache : ModelCache, optional
        Where the arm's modal model (an arm ``plant`` needs it for the closed-loop modes) and its
        nonlinear plant are kept between calls; without one they are built for this call.

    Returns
    -------
    Verification
        Requirement values in the requirement keys' units, the checks, the time series.

    Raises
    ------
    TypeError
        For a ``plant`` that is neither a ``StateSpace`` nor an ``ArmParams``, or a
        ``controller``, ``reference``, ``requirements``, ``settings``, ``baseline`` or ``cache`` of
        another type.
    DesignError
        When ``reference`` is not at ``controller.dt``, for a ``torque_limit`` that is not one
        limit > 0 per joint or one for both, ``noise_std`` of the wrong length or range, a ``seed``
        that is not a whole number in the design file's ``[measurements] seed`` range, a ``name``
        that is not a label, or ``kept_modes`` that are not one mode number per 2x2 block of a
        linear ``plant``, each once.

    Examples
    --------
    An LQG on the design model of a coarse (4 elements per link) seed arm, run on that model:

    >>> import flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
    >>> red = flexctl.reduce_model(flexctl.modal_analysis(flexctl.build_fe_model(arm)), measure=False)
    >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.LQGSettings(q_tip=1e5), 1e-3)
    >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
    >>> res = flexctl.verify(K, red.system, flexctl.reference(arm, move, 1e-3), (1.0, 0.5), name="reduced",
    ...                      requirements=flexctl.Requirements(max_torque_fraction=1.0))
    >>> res.plant, res.diverged, [c.name for c in res.checks]
    ('reduced', False, ['no_divergence', 'closed_loop_stable', 'max_torque_fraction'])
    """
    import control
    import numpy as np

    from ._validate import Field, name_check
    from .design import MEASUREMENTS_SCHEMA
    from .params import ArmParams
    from .pipeline import ModelCache, modal_for
    from .results import Verification
    from .verification.harness import linear_form, run_verification
    from .verification.modes import closed_loop_modes
    from .plant.modal import full_plant as _full
    from .exceptions import DesignError
    from .spec import Requirements, VerificationSettings
    from .synthesis.controller import Controller
    from .verification.reference import Reference

    for arg, value, kind, source in (("controller", controller, Controller, "flexctl.lqg, hinf or mpc"),
                                     ("reference", reference, Reference, "flexctl.reference"),
                                     ("requirements", requirements, Requirements, "flexctl.Requirements(...)"),
                                     ("settings", settings, VerificationSettings, "flexctl.VerificationSettings(...)"),
                                     ("baseline", baseline, Verification, "flexctl.verify on the design model"),
                                     ("cache", cache, ModelCache, "flexctl.pipeline.ModelCache()")):
        if value is not None and not isinstance(value, kind):
            raise TypeError(f"verify: {arg} must be {kind.__name__} ({source}), not {type(value).__name__}")
    if not isinstance(plant, (control.StateSpace, ArmParams)):
        raise TypeError(f"verify: plant must be a control.StateSpace or an ArmParams, not {type(plant).__name__}")
    if not np.isclose(reference.dt, controller.dt, rtol=1e-12, atol=0.0):
        raise DesignError("<input>", "reference.dt", reference.dt,
                          f"the controller's sample time: the controller runs at {controller.dt:g} s "
                          f"(flexctl.reference(arm, maneuver, {controller.dt:g}))")
    limit = _torque_limit(torque_limit)
    seed = _argument("seed", seed, MEASUREMENTS_SCHEMA["seed"])
    if name is not None:
        name = _argument("name", name, Field("str", check=name_check))
    meas = tuple(controller.measurements)
    nonlinear = isinstance(plant, ArmParams)
    kept = None if nonlinear else _kept_modes(kept_modes, plant)
    models = ModelCache.or_new(cache)
    linear = linear_form(controller)
    modes = None
    if linear is not None:
        model = _full(modal_for(plant, models), meas) if nonlinear else plant
        modes = closed_loop_modes(linear, model, kept)
    model = models.nonlinear(plant) if nonlinear else plant
    res = run_verification(controller, model, reference, plant=name or ("nonlinear" if nonlinear else "linear"),
                           torque_limit=limit, noise_std=_noise(noise_std, meas),
                           seed=seed, requirements=Requirements() if requirements is None else requirements,
                           settings=VerificationSettings() if settings is None else settings, modes=modes,
                           baseline_tip_deflection=None if baseline is None else baseline.series.tip_deflection)
    return Verification.from_result(res)


def load_design(path: str | Path) -> "DesignSpec":
    """Load and validate a controller design file (TOML).

    Parameters
    ----------
    path : str or Path
        A design file such as ``designs/lqg.toml`` (schema in ``designs/README.md``).

    Returns
    -------
    DesignSpec
        The validated design in SI units; ``controller_settings`` is its
        :class:`~flexctl.settings.LQGSettings`, :class:`~flexctl.settings.HinfSettings` or
        :class:`~flexctl.settings.MPCSettings`.

    Raises
    ------
    DesignError
        Naming the file, key, value and what is allowed.

    Examples
    --------
    >>> import flexctl
    >>> spec = flexctl.load_design("designs/lqg.toml")
    >>> spec.controller, spec.controller_settings.rolloff_hz
    ('lqg', 10.0)
    """
    from .design import load_design as _load

    return _load(path)


def run_report(designs: Sequence[str | Path] | None = None, out_dir: str | Path = "reports", *,
               cache: bool = True, quiet: bool = False) -> int:
    """Run every step of each design file and write its report (what ``flexctl report`` does).

    Parameters
    ----------
    designs : sequence of path, optional
        Design files (default every controller design in ``designs/``).
    out_dir : str or Path
        Reports folder: ``<out>/<design>/index.html`` and ``metrics.json``, the index
        ``<out>/index.html`` and ``<out>/summary.json``.
    cache : bool
        Reuse and fill the on-disk cache of stage results.
    quiet : bool
        No progress output.

    Returns
    -------
    int
        0 when every design's outcome is the expected one, 1 otherwise.

    Raises
    ------
    DesignError
        For bad input (nothing is written), one path or an empty sequence as ``designs`` among
        them.

    Examples
    --------
    ``flexctl.run_report(["designs/lqg.toml"], "reports")`` writes ``reports/lqg/index.html``
    (the full pipeline: minutes).  Bad input stops it before anything is computed or written:

    >>> import flexctl, tempfile
    >>> flexctl.run_report(["designs/no_such.toml"], tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    flexctl.exceptions.DesignError: designs/no_such.toml: key '<file>': value 'designs/no_such.toml': file not found
    """
    from .report.pipeline import run_report as _run

    return _run(None if designs is None else _names("designs", designs), out_dir, cache=cache, quiet=quiet)
