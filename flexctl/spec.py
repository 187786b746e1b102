"""What a controller design is, in SI units: the records the design-file loader
(:func:`flexctl.design.load_design`) produces and the pipeline (:mod:`flexctl.pipeline`),
synthesis and verification read.

Frozen dataclasses that compute nothing of the pipeline (the ``[tune]`` record maps its search
box to setting values, nothing more), so a design can also be built in Python without a file.
The records built in Python (:class:`DesignSpec`, :class:`ReductionSpec`, :class:`MeasurementSpec`,
:class:`ManeuverSpec`, :class:`Requirements`, :class:`VerificationSettings`) are checked as the design
file's tables they stand for are: the schemas of those tables (:data:`DESIGN_SCHEMA`,
:data:`REDUCTION_SCHEMA`, :data:`MEASUREMENTS_SCHEMA`, :data:`MANEUVER_SCHEMA`, :data:`LIMITS_SCHEMA`,
:data:`REQUIREMENTS_SCHEMA`, :data:`VERIFICATION_SCHEMA`) and the checks of a table's keys together
(:func:`interval_error`, :func:`outputs_error`, :func:`maneuver_shape_error`, :func:`residual_window_error`,
:func:`per_torque`, :func:`expected_reason_error`) are stated here, once, and the loader uses them too.
What spans records (the modes a reduction keeps against the arm's FE model, the sample time against
the maneuver, a residual window inside the hold) is the loader's (:mod:`flexctl.design`).
This module sits at the bottom of the package with the loader: it imports only
:mod:`flexctl.params`, :mod:`flexctl.settings` (the controllers' names), :mod:`flexctl._validate` and
:mod:`flexctl.exceptions` (and the uncertainty record, whose type a :class:`DesignSpec` checks), and
the packages that read these records (verification, the pipeline, tuning) import it, never the
reverse.
Angles are radians, times seconds, lengths metres (the requirement keys say ``_mm`` where the
limit is in millimetres).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ._validate import (STEP_BUDGET, Field, _shown, all_of, bounded, channels, check_record, in_range,
                        int_at_least, int_in_range, name_check, nonnegative, one_of, positive, same_length)
from .exceptions import DesignError
from .params import ArmParams
from .settings import SETTINGS

if TYPE_CHECKING:
    from .settings import HinfSettings, LQGSettings, MPCSettings
    from .uncertainty import UncertaintySpec

__all__ = ["DesignSpec", "ReductionSpec", "MeasurementSpec", "ManeuverSpec", "Requirements",
           "VerificationSettings", "TuneParameter", "TuneSpec", "SIGNIFICANT_DIGITS", "MEASURABLE", "DESIGN_OUTPUTS",
           "design_outputs", "RequirementText", "REQUIREMENT_TEXT", "RUN_CHECK_TEXT", "DESIGN_SCHEMA",
           "REDUCTION_SCHEMA", "MEASUREMENTS_SCHEMA", "MANEUVER_SCHEMA", "LIMITS_SCHEMA", "REQUIREMENTS_SCHEMA",
           "VERIFICATION_SCHEMA", "MAX_ANGLE_DEG", "MAX_RUN_S", "MIN_SAMPLE_TIME", "MIN_STEP", "TORQUES",
           "interval_error", "outputs_error", "maneuver_shape_error", "residual_window_error", "per_torque",
           "expected_reason_error"]

#: outputs a design may measure: joint angles, tip, root strains
MEASURABLE = ("theta1", "theta2", "alpha", "tip", "tip_deflection", "strain1", "strain2")

#: significant digits of every tuned value (what the tuned design file holds)
SIGNIFICANT_DIGITS = 4

#: the arm's two joint torques: the channels of a design's torque limits
TORQUES = ("tau1", "tau2")


@dataclass(frozen=True)
class ReductionSpec:
    """``[reduction]``: how the design model is obtained from the full plant.

    Attributes
    ----------
    method : str
        ``modal``, ``balanced`` or ``balanced-band``.
    modes : int
        Modal truncation: modes kept including the 2 rigid ones (6 -> 12 states).
    order : int
        Balanced methods: number of states (12 by default).
    ranking : str
        Modal ranking of the vibration modes: ``band`` (lowest in the band) or ``hinf``.
    band_hz : tuple of float
        Frequency band (Hz) of the ranking / frequency-weighted balancing.
    static_correction : bool
        Add the truncated part's exact static compliance as a feedthrough ``D``
        (:func:`flexctl.reduction.reduce_model`): the design model, and the plant the
        harness verifies as ``reduced``, is then the corrected one.

    Raises
    ------
    DesignError
        For a value the design file's ``[reduction]`` table does not allow (:data:`REDUCTION_SCHEMA`,
        :func:`interval_error`), naming the field; the modes or states against the arm's FE model are
        checked where the two meet (the loader, :func:`flexctl.reduction.reduce_model`).

    Examples
    --------
    >>> from flexctl.spec import ReductionSpec
    >>> ReductionSpec(modes=8).method, 2 * ReductionSpec(modes=8).modes      # modes -> states
    ('modal', 16)
    """

    method: str = "modal"
    modes: int = 6
    order: int = 12
    ranking: str = "band"
    band_hz: tuple[float, float] = (0.0, 50.0)
    static_correction: bool = False

    def __post_init__(self) -> None:
        values = check_record(self, REDUCTION_SCHEMA, "<ReductionSpec>")
        if (allowed := interval_error(values["band_hz"], ("lo", "hi"), "Hz")) is not None:
            raise DesignError("<ReductionSpec>", "band_hz", list(values["band_hz"]), allowed)


#: the design file's ``[reduction]`` keys: what a :class:`ReductionSpec` allows (its fields, by name)
REDUCTION_SCHEMA = {
    "method": Field("str", "modal", one_of("modal", "balanced", "balanced-band"), doc="reducer"),
    "modes": Field("int", 6, int_at_least(3), doc="modal: modes kept including the 2 rigid ones"),
    "order": Field("int", 12, int_at_least(4), doc="balanced: number of states"),
    "ranking": Field("str", "band", one_of("band", "hinf"), doc="modal ranking of vibration modes"),
    "band_hz": Field("list[float]", (0.0, 50.0), bounded(0.0, 1e6, "Hz", lo_open=False), doc="frequency band (Hz)"),
    "static_correction": Field("bool", False, doc="add the truncated modes' static compliance (feedthrough D)"),
}


def interval_error(values: Sequence[float], names: tuple[str, str], unit: str) -> str | None:
    """What an interval key (``band_hz``, ``residual_window``) does not allow, or None.

    Parameters
    ----------
    values : sequence of float
        The interval's ends.
    names : (str, str)
        What the ends are called in the message (``("lo", "hi")``).
    unit : str
        The ends' unit.

    Returns
    -------
    str or None
        What is allowed, when ``values`` is not two values, the second larger.

    Examples
    --------
    >>> from flexctl.spec import interval_error
    >>> interval_error((50.0, 0.0), ("lo", "hi"), "Hz")
    'two values [lo, hi] with hi > lo (Hz)'
    """
    first, last = names
    if len(values) != 2 or values[1] <= values[0]:
        return f"two values [{first}, {last}] with {last} > {first} ({unit})"
    return None


@dataclass(frozen=True)
class MeasurementSpec:
    """``[measurements]``: measured outputs and their white noise.

    Attributes
    ----------
    outputs : tuple of str
        Measured outputs, names from :data:`MEASURABLE`.
    noise_std : tuple of float
        One standard deviation per output in the output's unit (rad, m, strain); 0 for noiseless.
    seed : int
        Seed of the noise generator.

    Raises
    ------
    DesignError
        For a value the design file's ``[measurements]`` table does not allow
        (:data:`MEASUREMENTS_SCHEMA`, :func:`outputs_error`; one ``noise_std`` value stands for every
        output, as in the file), naming the field.

    Examples
    --------
    >>> from flexctl.spec import MeasurementSpec
    >>> MeasurementSpec(outputs=("theta1", "alpha"), noise_std=(1e-5, 1e-5)).seed
    1
    >>> MeasurementSpec(outputs=("theta1", "alpha"), noise_std=(1e-5,)).noise_std
    (1e-05, 1e-05)
    """

    outputs: tuple[str, ...]
    noise_std: tuple[float, ...]
    seed: int = 1

    def __post_init__(self) -> None:
        where = "<MeasurementSpec>"
        values = check_record(self, MEASUREMENTS_SCHEMA, where)
        outputs = values["outputs"]
        if (allowed := outputs_error(outputs)) is not None:
            raise DesignError(where, "outputs", list(outputs), allowed)
        object.__setattr__(self, "noise_std", same_length(where, "noise_std", values["noise_std"],
                                                          *channels("measured output", outputs)))


#: the design file's ``[measurements]`` keys: what a :class:`MeasurementSpec` allows (its fields, by name)
MEASUREMENTS_SCHEMA = {
    "outputs": Field("list[str]", ("theta1", "theta2", "tip_deflection"), one_of(*MEASURABLE),
                     doc="measured outputs"),
    "noise_std": Field("list[float]", (0.0,), bounded(0.0, 1.0, "(rad, m or strain)", lo_open=False),
                       doc="white-noise std per output (output units)"),
    "seed": Field("int", 1, int_in_range(0, 2**63 - 1), doc="noise seed"),
}


def outputs_error(outputs: Sequence[str]) -> str | None:
    """What a list of measured outputs does not allow together (an output named twice), or None.

    Parameters
    ----------
    outputs : sequence of str
        Measured outputs, names from :data:`MEASURABLE`.

    Returns
    -------
    str or None
        What is allowed, when an output is named more than once.

    Examples
    --------
    >>> from flexctl.spec import outputs_error
    >>> outputs_error(("theta1", "alpha", "theta1"))
    'each output at most once'
    """
    return "each output at most once" if len(set(outputs)) != len(outputs) else None


@dataclass(frozen=True)
class ManeuverSpec:
    """``[maneuver]``: the reference motion, in SI (radians).

    Attributes
    ----------
    kind : str
        ``quintic``, ``minimum_jerk`` or ``waypoints``.
    theta1 : tuple of float
        Joint-1 angles (rad): start and end, or one per waypoint.
    alpha : tuple of float
        Relative joint-2 angles (rad), same length.
    times : tuple of float
        Waypoint times (s) from 0 to ``duration`` (``(0, duration)`` otherwise).
    duration : float
        Time of motion (s).
    hold : float
        Time simulated after the motion (s).

    Raises
    ------
    DesignError
        For a value the design file's ``[maneuver]`` table does not allow (:data:`MANEUVER_SCHEMA`,
        angles converted from its degrees; :func:`maneuver_shape_error`), naming the field.

    Examples
    --------
    >>> import math
    >>> from flexctl import ManeuverSpec
    >>> ManeuverSpec(kind="quintic", theta1=(0.0, math.pi / 2), alpha=(0.0, 0.0), times=(0.0, 1.0),
    ...              duration=1.0, hold=1.0).t_final
    2.0
    """

    kind: str
    theta1: tuple[float, ...]
    alpha: tuple[float, ...]
    times: tuple[float, ...]
    duration: float
    hold: float

    def __post_init__(self) -> None:
        values = check_record(self, _MANEUVER_FIELDS, "<ManeuverSpec>")
        bad = maneuver_shape_error(values["kind"], values["theta1"], values["alpha"], values["times"],
                                   values["duration"], unit="rad")
        if bad is not None:
            raise DesignError("<ManeuverSpec>", bad[0], list(values[bad[0]]), bad[1])

    @property
    def t_final(self) -> float:
        """Simulated time (s): motion plus hold."""
        return self.duration + self.hold


@dataclass(frozen=True)
class Requirements:
    """``[requirements]``: each ``None`` when absent (not checked).

    Attributes
    ----------
    residual_vibration_mm : float or None
        Peak ``|tip deflection|`` (mm) in ``residual_window``.
    residual_window : (float, float)
        Window (s after the end of the motion) of the residual vibration.
    settling_time : float or None
        Time (s) from the start of the motion until the tip stays within
        ``settling_band_mm`` of its final target (within 2 % of the tip travel when no band
        is given).
    settling_band_mm : float or None
        Absolute settling band (mm).
    min_damping : float or None
        Least closed-loop damping ratio (1) on the full linear plant.
    max_torque_fraction : float or None
        Peak commanded ``|tau_j| / limit_j`` (1).
    max_tip_error_mm : float or None
        Peak tip tracking error (mm) over the whole run.
    final_tip_error_mm : float or None
        Largest distance (mm) of the tip to its target over the last 0.1 s of the run.
    overshoot_mm : float or None
        Tip travel (mm) past the target along the path.
    robust_pass_fraction : float or None
        Least fraction (1) of the ``[uncertainty]`` scenarios meeting every requirement,
        over the plants they are run on.
    robust_stable : bool or None
        Every scenario's full linear loop stable.

    Raises
    ------
    DesignError
        For a value the design file's ``[requirements]`` table does not allow
        (:data:`REQUIREMENTS_SCHEMA`, :func:`residual_window_error`), naming the field.

    Examples
    --------
    >>> from flexctl import Requirements
    >>> Requirements(residual_vibration_mm=0.5, settling_time=1.5, settling_band_mm=2.0).min_damping is None
    True
    """

    residual_vibration_mm: float | None = None
    residual_window: tuple[float, float] = (0.5, 1.0)
    settling_time: float | None = None
    settling_band_mm: float | None = None
    min_damping: float | None = None
    max_torque_fraction: float | None = None
    max_tip_error_mm: float | None = None
    final_tip_error_mm: float | None = None
    overshoot_mm: float | None = None
    robust_pass_fraction: float | None = None
    robust_stable: bool | None = None

    def __post_init__(self) -> None:
        given = {f: getattr(self, f) for f in REQUIREMENTS_SCHEMA if getattr(self, f) is not None}
        values = check_record(self, REQUIREMENTS_SCHEMA, "<Requirements>", given)
        if (allowed := residual_window_error(values["residual_window"])) is not None:
            raise DesignError("<Requirements>", "residual_window", list(values["residual_window"]), allowed)


@dataclass(frozen=True)
class RequirementText:
    """How a requirement reads wherever it is shown (report tables, verdict line, charts).

    Attributes
    ----------
    label : str
        What is measured, in words.
    short : str
        A few words for the verdict line, charts and table headings.
    unit : str
        Unit of the measured value and the limit (``mm``, ``s``, ``1`` for a ratio, ``|z|``, or
        empty).
    sense : str
        ``max``: passes when measured <= limit; ``min``: when measured >= limit.

    Examples
    --------
    >>> from flexctl.spec import REQUIREMENT_TEXT
    >>> t = REQUIREMENT_TEXT["residual_vibration_mm"]
    >>> t.unit, t.sense
    ('mm', 'max')
    """

    label: str
    short: str
    unit: str
    sense: str


#: every requirement key of ``[requirements]`` (a :class:`Requirements` field that is a limit),
#: in the design file's order -> how it reads; the one table the report, the results and the
#: design-file schema take their words from
REQUIREMENT_TEXT: dict[str, RequirementText] = {
    "residual_vibration_mm": RequirementText("peak |tip deflection| in the residual window", "residual vibration",
                                             "mm", "max"),
    "settling_time": RequirementText("settling time into the settling band, from the start of the motion",
                                     "settling time", "s", "max"),
    "min_damping": RequirementText("least closed-loop damping ratio", "least closed-loop damping", "1", "min"),
    "max_torque_fraction": RequirementText("peak commanded |tau_j| / limit_j", "peak torque / limit", "1", "max"),
    "max_tip_error_mm": RequirementText("peak tip tracking error", "peak tip error", "mm", "max"),
    "final_tip_error_mm": RequirementText("largest tip position error over the last 0.1 s of the run",
                                          "final tip error", "mm", "max"),
    "overshoot_mm": RequirementText("tip overshoot past the target along the path", "overshoot", "mm", "max"),
    "robust_pass_fraction": RequirementText("least fraction of the uncertainty scenarios meeting every requirement "
                                            "(robustness section)", "robust pass fraction", "1", "min"),
    "robust_stable": RequirementText("every scenario's full linear loop stable (robustness section)",
                                     "robust stability", "1", "min"),
}

#: the checks every verification run gets besides the requirements (no key of the design file)
RUN_CHECK_TEXT: dict[str, RequirementText] = {
    "no_divergence": RequirementText("run completes without divergence (1 = diverged)", "divergence", "", "max"),
    "closed_loop_stable": RequirementText("closed-loop spectral radius |z| < 1", "closed-loop stability", "|z|",
                                          "max"),
}


#: largest joint angle of a maneuver (deg) and longest motion or hold (s)
MAX_ANGLE_DEG = 360.0
MAX_RUN_S = 3600.0

#: the design file's ``[maneuver]`` keys (angles in degrees): what a :class:`ManeuverSpec` allows
MANEUVER_SCHEMA = {
    "kind": Field("str", "quintic", one_of("quintic", "minimum_jerk", "waypoints"), doc="trajectory"),
    "theta1_deg": Field("list[float]", (0.0, 90.0), in_range(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, unit="deg",
                                                             why="at most one turn either way"),
                        doc="joint-1 angles (deg)"),
    "theta2_deg": Field("list[float]", (0.0, 0.0), in_range(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, unit="deg",
                                                            why="at most one turn either way"),
                        doc="relative joint-2 angles alpha (deg)"),
    "times": Field("list[float]", (0.0,), bounded(0.0, MAX_RUN_S, "s", lo_open=False),
                   doc="waypoint times (s), waypoints only"),
    "duration": Field("float", 1.0, all_of(positive, bounded(1e-3, MAX_RUN_S, "s", lo_open=False)),
                      doc="time of motion (s)"),
    "hold": Field("float", 1.0, bounded(0.0, MAX_RUN_S, "s", lo_open=False), doc="time simulated after the motion (s)"),
}


def _requirement_doc(key: str) -> str:
    t = REQUIREMENT_TEXT[key]
    return t.label + (f" ({t.unit})" if t.unit else "")


#: the design file's ``[requirements]`` keys: what a :class:`Requirements` allows (its fields, by name)
REQUIREMENTS_SCHEMA = {
    "residual_vibration_mm": Field("float", None, all_of(positive, bounded(0.0, 1e5, "mm")),
                                   doc=_requirement_doc("residual_vibration_mm")),
    "residual_window": Field("list[float]", (0.5, 1.0), bounded(0.0, MAX_RUN_S, "s", lo_open=False),
                             doc="s after the end of the motion"),
    "settling_time": Field("float", None, bounded(0.0, MAX_RUN_S, "s", lo_open=False),
                           doc=_requirement_doc("settling_time")),
    "settling_band_mm": Field("float", None, positive,
                              doc="absolute settling band (mm); default 2 % of the tip travel"),
    "min_damping": Field("float", None, in_range(0.0, 1.0, why="a damping ratio: 1 is critical damping"),
                         doc=_requirement_doc("min_damping")),
    "max_torque_fraction": Field("float", None, all_of(positive, bounded(0.0, 1e3, "")),
                                 doc=_requirement_doc("max_torque_fraction")),
    "max_tip_error_mm": Field("float", None, all_of(positive, bounded(0.0, 1e5, "mm")),
                              doc=_requirement_doc("max_tip_error_mm")),
    "final_tip_error_mm": Field("float", None, positive, doc=_requirement_doc("final_tip_error_mm")),
    "overshoot_mm": Field("float", None, nonnegative, doc=_requirement_doc("overshoot_mm")),
    "robust_pass_fraction": Field("float", None, in_range(0.0, 1.0, lo_open=True),
                                  doc=_requirement_doc("robust_pass_fraction")),
    "robust_stable": Field("bool", None, lambda v: None if v else "must be true (leave the key out for no check)",
                           doc=_requirement_doc("robust_stable")),
}


def _in_radians(field: Field) -> Field:
    """The ``Field`` of a degree key for the same angle in radians: its check is the degree key's,
    on the angle in degrees, and its message gives the conversion."""
    deg_check = field.check
    assert deg_check is not None

    def check(v: float) -> str | None:
        msg = deg_check(math.degrees(v))
        return None if msg is None else f"{msg}; {v:g} rad is {math.degrees(v):g} deg"
    return field._replace(check=check, doc=field.doc.replace("(deg)", "(rad)"))


#: :class:`ManeuverSpec`'s fields checked as the ``[maneuver]`` keys they come from
_MANEUVER_FIELDS = {"kind": MANEUVER_SCHEMA["kind"], "theta1": _in_radians(MANEUVER_SCHEMA["theta1_deg"]),
                    "alpha": _in_radians(MANEUVER_SCHEMA["theta2_deg"]), "times": MANEUVER_SCHEMA["times"],
                    "duration": MANEUVER_SCHEMA["duration"], "hold": MANEUVER_SCHEMA["hold"]}


def maneuver_shape_error(kind: str, theta1: Sequence[float], alpha: Sequence[float], times: Sequence[float],
                         duration: float, *, unit: str) -> tuple[str, str] | None:
    """What a maneuver's angle and time lists do not allow together, or None.

    Parameters
    ----------
    kind : str
        ``quintic``, ``minimum_jerk`` or ``waypoints``.
    theta1, alpha : sequence of float
        The joint angles (in ``unit``).
    times : sequence of float
        The waypoint times (s); ``(0, duration)`` for the other kinds.
    duration : float
        Time of motion (s).
    unit : str
        The angles' unit, for the message (``deg`` in a design file, ``rad`` in Python).

    Returns
    -------
    (str, str) or None
        ``("theta1" | "alpha" | "times", what is allowed)`` for the first list at fault.

    Examples
    --------
    >>> from flexctl.spec import maneuver_shape_error
    >>> maneuver_shape_error("quintic", (0.0, 1.0), (0.0,), (0.0, 1.0), 1.0, unit="rad")
    ('alpha', "two values [start, end] (rad) for kind = 'quintic'")
    >>> maneuver_shape_error("waypoints", (0.0, 0.5, 1.0), (0.0, 0.0, 0.0), (0.0, 0.5, 1.0), 1.0, unit="rad") is None
    True
    """
    n = len(theta1)
    if kind == "waypoints":
        if n < 2:
            return "theta1", "at least 2 waypoints"
        if len(alpha) != n:
            return "alpha", f"{n} values, one per waypoint"
    else:
        for name, v in (("theta1", theta1), ("alpha", alpha)):
            if len(v) != 2:
                return name, f"two values [start, end] ({unit}) for kind = {kind!r}"
    if len(times) != n or times[0] != 0.0 or not math.isclose(times[-1], duration) or \
            any(b <= a for a, b in zip(times, times[1:])):
        return "times", f"{n} increasing times from 0 to duration = {duration} s"
    return None


def residual_window_error(window: Sequence[float]) -> str | None:
    """What ``residual_window`` (s after the end of the motion) does not allow, or None.

    Parameters
    ----------
    window : sequence of float
        ``[start, end]`` (s after the end of the motion).

    Returns
    -------
    str or None
        What is allowed, when ``window`` is not two values with end > start.

    Examples
    --------
    >>> from flexctl.spec import residual_window_error
    >>> residual_window_error((1.0, 0.5))
    'two values [start, end] with end > start (s)'
    """
    return interval_error(window, ("start", "end"), "s")


@dataclass(frozen=True)
class VerificationSettings:
    """``[verification]``: numerical settings of the harness (all optional).

    Built in Python the record requires what its readers need, by the ``[verification]`` keys'
    rules (:data:`VERIFICATION_SCHEMA`) except for the step: any finite ``max_step`` of at least
    :data:`MIN_STEP`, since the harness's step check runs a copy at twice the run's step and a
    caller may choose a coarse one; the design file also keeps a design's step within 0.01 s.

    Attributes
    ----------
    max_step : float
        Largest step (s) of the nonlinear plant's integrator.  The step divides the controller
        sample evenly: ``sample_time / n`` with ``n`` the number of substeps
        (:meth:`substeps`).  The default resolves the arm's vibration modes so that the
        integrator's error in the tip deflection is a small fraction of the residual-vibration
        limit (docs/theory/corotational.md, "The verification's step").
    step_check : bool
        Repeat the nominal nonlinear run at twice the step, estimate the step error of every
        checked value, and fail a check that passes by less than it
        (:func:`flexctl.verification.harness.step_error`); ``n`` is then rounded up to an even
        number so that the check's step is exactly twice the run's.
    rho_inf : float
        Spectral radius at infinity of the generalized-alpha integrator.
    divergence_tip : float
        ``|tip deflection|`` (m) beyond which a run is declared diverged.
    divergence_joint : float
        Joint tracking error (rad) beyond which a run is declared diverged.

    Raises
    ------
    DesignError
        For a value the record does not allow, naming the field.

    Examples
    --------
    >>> from flexctl import VerificationSettings
    >>> s = VerificationSettings()
    >>> s.substeps(0.001), s.substeps(0.005), VerificationSettings(max_step=3e-4).substeps(0.001)
    (16, 80, 4)
    >>> VerificationSettings(max_step=3e-4, step_check=False).substeps(0.001)
    4
    >>> VerificationSettings(max_step=4e-4, step_check=False).substeps(0.001)
    3
    """

    max_step: float = 6.25e-5
    step_check: bool = True
    rho_inf: float = 0.9
    divergence_tip: float = 0.2
    divergence_joint: float = 1.0

    def __post_init__(self) -> None:
        check_record(self, _VERIFICATION_FIELDS, "<VerificationSettings>")

    def substeps(self, sample_time: float) -> int:
        """Integrator steps per controller sample: the fewest whose step is at most
        :attr:`max_step`, an even number when :attr:`step_check` is set.

        Parameters
        ----------
        sample_time : float
            The controller's sample time (s).

        Returns
        -------
        int

        Examples
        --------
        >>> VerificationSettings(max_step=1e-4).substeps(0.001)
        10
        """
        if self.step_check:
            return 2 * max(1, math.ceil(sample_time / (2.0 * self.max_step) - 1e-9))
        return max(1, math.ceil(sample_time / self.max_step - 1e-9))


#: shortest sample time (s) of a design: a digital controller of at most 1 MHz
MIN_SAMPLE_TIME = 1e-6
#: shortest integrator step (s) a :class:`VerificationSettings` allows: at a shorter one a single
#: sample of the shortest sample time takes more integrator steps than a whole run may
#: (:data:`~flexctl._validate.STEP_BUDGET`), and the count of steps per sample stays finite
MIN_STEP = MIN_SAMPLE_TIME / STEP_BUDGET

#: ``max_step`` as a :class:`VerificationSettings` built in Python allows it
_MAX_STEP = Field("float", 6.25e-5, all_of(positive, bounded(MIN_STEP, math.inf, "s", lo_open=False,
                                                              why=f"a {MIN_SAMPLE_TIME:g} s sample in at most "
                                                              f"{STEP_BUDGET:.3g} integrator steps, the budget of "
                                                              "a whole run")),
                  doc="largest step (s) of the nonlinear plant's integrator (it divides the controller sample)")

#: the design file's ``[verification]`` keys: what a :class:`VerificationSettings` allows (its fields,
#: by name), the file's ``max_step`` also at most 0.01 s
VERIFICATION_SCHEMA = {
    "max_step": _MAX_STEP._replace(check=all_of(bounded(0.0, 0.01, "s"), _MAX_STEP.check)),
    "step_check": Field("bool", True,
                        doc="repeat the nominal nonlinear run at twice the step and report the step error"),
    "rho_inf": Field("float", 0.9, in_range(0.0, 1.0), doc="generalized-alpha spectral radius at infinity"),
    "divergence_tip": Field("float", 0.2, all_of(positive, bounded(0.0, 100.0, "m")),
                            doc="|tip deflection| (m) declared divergence"),
    "divergence_joint": Field("float", 1.0, all_of(positive, bounded(0.0, 100.0, "rad")),
                              doc="joint tracking error (rad) declared divergence"),
}
_VERIFICATION_FIELDS = {**VERIFICATION_SCHEMA, "max_step": _MAX_STEP}


@dataclass(frozen=True)
class TuneParameter:
    """One tuned key of the controller's table, or one element of a list-valued key: ``[low, high]``
    searched on ``scale``.

    Attributes
    ----------
    name : str
        The tuned parameter as the ``[tune]`` table names it: a key of the controller's table
        (``q_tip``, ``r``, ``horizon``, ...) or one element of a list-valued key (``output_scale[1]``).
    low, high : float
        The search range, in the key's unit.
    scale : str
        ``log`` or ``linear``: how the unit interval of the search maps onto the range.
    kind : str
        The key's schema kind: ``float``, ``int`` or ``list[float]``.
    size : int
        Number of elements a list-valued key has in the design (1 for scalars).
    index : int or None
        The tuned element (0-based) of a list-valued key; None when every element takes the
        candidate's value (and for scalar keys).  With an index, ``name`` is ``key[index]``.

    Examples
    --------
    >>> from flexctl.spec import TuneParameter
    >>> q = TuneParameter("q_tip", 1e3, 1e7, "log", "float")
    >>> q.value(0.5), q.unit(1e5)                      # the geometric mean is mid-box
    (100000.0, 0.5)
    >>> TuneParameter("output_scale[1]", 1e-3, 1e-1, "log", "list[float]", size=3, index=1).key
    'output_scale'
    """

    name: str
    low: float
    high: float
    scale: str
    kind: str
    size: int = 1
    index: int | None = None

    def __post_init__(self):
        if self.index is not None and not (self.kind == "list[float]" and 0 <= self.index < self.size
                                           and self.name.endswith(f"[{self.index}]")):
            raise ValueError(f"TuneParameter {self.name!r}: index {self.index} needs a list[float] key of more "
                             f"than {self.index} elements (size {self.size}) named key[{self.index}]")

    @property
    def key(self) -> str:
        """The key of the controller's table that holds the tuned number (``output_scale`` of
        ``output_scale[1]``)."""
        return self.name if self.index is None else self.name[:-len(f"[{self.index}]")]

    def value(self, u: float) -> float:
        """The key's value at ``u`` in [0, 1] of the search box, rounded to :data:`SIGNIFICANT_DIGITS`.

        Parameters
        ----------
        u : float
            Point of the unit interval (clipped to [0, 1]).

        Returns
        -------
        float
            In the key's unit; a whole number for an ``int`` key.

        Examples
        --------
        >>> from flexctl.spec import TuneParameter
        >>> TuneParameter("q_tip", 1e3, 1e7, "log", "float").value(0.25)
        10000.0
        >>> TuneParameter("horizon", 10, 50, "linear", "int").value(0.33)
        23.0
        """
        u = min(max(float(u), 0.0), 1.0)
        if self.scale == "log":
            v = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            v = self.low + u * (self.high - self.low)
        if self.kind == "int":
            return float(round(v))
        return float(f"{v:.{SIGNIFICANT_DIGITS}g}")

    def unit(self, value: float) -> float:
        """Inverse of :meth:`value`: the point in [0, 1] of ``value`` (clipped to the box).

        Parameters
        ----------
        value : float
            In the key's unit.

        Returns
        -------
        float
            In [0, 1].

        Examples
        --------
        >>> from flexctl.spec import TuneParameter
        >>> TuneParameter("rolloff_hz", 5.0, 25.0, "linear", "float").unit(10.0)
        0.25
        """
        v = min(max(float(value), self.low), self.high)
        if self.scale == "log":
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)

    def setting(self, value: float, current: Sequence[float] | None = None) -> int | float | tuple[float, ...]:
        """The value of :attr:`key` as the controller's table holds it: an int, a float, or ``size`` floats.

        Parameters
        ----------
        value : float
            From :meth:`value`.
        current : sequence of float, optional
            The list the key holds now; required for one element (``index`` set), whose other
            elements keep their values.

        Returns
        -------
        int, float or tuple of float
            By ``kind``; a whole list-valued key gets ``value`` in each of its ``size`` elements, one
            element ``value`` at ``index`` and ``current`` elsewhere.

        Raises
        ------
        ValueError
            For one element (``index`` set) without ``current`` of ``size`` elements.

        Examples
        --------
        >>> from flexctl.spec import TuneParameter
        >>> TuneParameter("r", 1.0, 1e3, "log", "list[float]", size=2).setting(10.0)
        (10.0, 10.0)
        >>> TuneParameter("r[1]", 1.0, 1e3, "log", "list[float]", size=2, index=1).setting(10.0, (5.0, 5.0))
        (5.0, 10.0)
        """
        if self.kind == "int":
            return int(value)
        if self.index is not None:
            if current is None or len(current) != self.size:
                raise ValueError(f"{self.name}: the key's current {self.size} elements are needed, got {current!r}")
            out = [float(x) for x in current]
            out[self.index] = float(value)
            return tuple(out)
        if self.kind == "list[float]":
            return (float(value),) * self.size
        return float(value)


@dataclass(frozen=True)
class TuneSpec:
    """``[tune]``: which controller settings ``flexctl tune`` may change, and its search.

    ::

        [tune]
        budget = 120              # candidate evaluations (each: every scenario on its full linear plant)
        seed = 1                  # seed of the optimizer (the same file and seed give the same result)
        popsize = 5               # differential-evolution population per tuned key
        confirm_worst = 2         # worst interior scenarios confirmed on the nonlinear plant, besides every vertex

        [tune.q_tip]              # a key of the controller's table ([lqg], [hinf] or [mpc])
        range = [1e3, 1e7]        # in the key's unit
        scale = "log"             # log | linear

    A list-valued key (``r = [100.0, 100.0]``) is tuned as one number: every element takes the
    candidate's value.  One element of it is tuned by a quoted key with a 0-based index,
    ``[tune."output_scale[1]"]``; the other elements keep the design's values (two elements of
    one key may both be tuned, the whole key and one of its elements not).  Integer keys
    (``horizon``) are rounded to the nearest whole number.
    Every candidate value is rounded to :data:`SIGNIFICANT_DIGITS` significant digits before it
    is evaluated, so that the tuned design file holds exactly the settings the tuner measured.

    Attributes
    ----------
    parameters : tuple of TuneParameter
        The tuned keys, in the order of the search's coordinates.
    budget : int
        Candidate evaluations.
    seed : int
        Seed of the optimizer.
    popsize : int
        Differential-evolution population per tuned key.
    confirm_worst : int
        Worst interior scenarios confirmed on the nonlinear plant, besides every vertex.

    Examples
    --------
    >>> from flexctl.spec import TuneParameter, TuneSpec
    >>> tune = TuneSpec((TuneParameter("q_tip", 1e3, 1e7, "log", "float"),
    ...                  TuneParameter("r", 1.0, 1e3, "log", "list[float]", size=2)))
    >>> tune.names, tune.settings([0.5, 0.0])
    (('q_tip', 'r'), {'q_tip': 100000.0, 'r': (1.0, 1.0)})
    >>> one = TuneSpec((TuneParameter("r[1]", 1.0, 1e3, "log", "list[float]", size=2, index=1),))
    >>> one.names, one.settings([1.0], {"r": (100.0, 100.0)})
    (('r[1]',), {'r': (100.0, 1000.0)})
    """

    parameters: tuple[TuneParameter, ...]
    budget: int = 120
    seed: int = 1
    popsize: int = 5
    confirm_worst: int = 2

    @property
    def names(self) -> tuple[str, ...]:
        """The tuned parameters as the ``[tune]`` table names them, in the order of the search's coordinates."""
        return tuple(p.name for p in self.parameters)

    def settings(self, u: np.ndarray, base: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Controller-table values of the point ``u``.

        Parameters
        ----------
        u : array_like, shape (len(parameters),)
            One coordinate in [0, 1] per tuned parameter.
        base : mapping, optional
            The design's controller table (``DesignSpec.controller_settings``); required when an
            element of a list-valued key is tuned (the other elements come from it).

        Returns
        -------
        dict
            Key -> value as the controller's table holds it (:meth:`settings_of`).

        Raises
        ------
        ValueError
            When an element is tuned and ``base`` is None.

        Examples
        --------
        >>> from flexctl.spec import TuneParameter, TuneSpec
        >>> TuneSpec((TuneParameter("horizon", 10, 50, "linear", "int"),)).settings([1.0])
        {'horizon': 50}
        """
        return self.settings_of(self.values(u), base)

    def settings_of(self, values: Mapping[str, float], base: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Controller-table values of the tuned numbers ``values`` (:meth:`values`).

        Parameters
        ----------
        values : mapping
            Tuned parameter name -> its number.
        base : mapping, optional
            The design's controller table; required when an element of a list-valued key is
            tuned: the key's other elements keep their values there.

        Returns
        -------
        dict
            Controller key -> value as the table holds it (:meth:`TuneParameter.setting`); two tuned
            elements of one key are both set in its one list.

        Raises
        ------
        ValueError
            When an element is tuned and ``base`` is None.

        Examples
        --------
        >>> from flexctl.spec import TuneParameter, TuneSpec
        >>> tune = TuneSpec((TuneParameter("s[0]", 1e-3, 1.0, "log", "list[float]", size=3, index=0),
        ...                  TuneParameter("s[2]", 1e-3, 1.0, "log", "list[float]", size=3, index=2)))
        >>> tune.settings_of({"s[0]": 0.01, "s[2]": 0.5}, {"s": (1.0, 2.0, 3.0)})
        {'s': (0.01, 2.0, 0.5)}
        """
        out: dict[str, Any] = {}
        for p in self.parameters:
            if p.index is None:
                out[p.key] = p.setting(values[p.name])
                continue
            if base is None:
                raise ValueError(f"{p.name}: the design's controller settings are needed to set one element")
            out[p.key] = p.setting(values[p.name], out.get(p.key, base[p.key]))
        return out

    def values(self, u: np.ndarray) -> dict[str, float]:
        """The tuned numbers of the point ``u`` (one per tuned parameter).

        Parameters
        ----------
        u : array_like, shape (len(parameters),)
            One coordinate in [0, 1] per tuned parameter.

        Returns
        -------
        dict
            Tuned parameter name (``q_tip``, ``output_scale[1]``) -> :meth:`TuneParameter.value` (a
            whole list-valued key's one number).

        Examples
        --------
        >>> from flexctl.spec import TuneParameter, TuneSpec
        >>> TuneSpec((TuneParameter("r", 1.0, 1e3, "log", "list[float]", size=2),)).values([1.0])
        {'r': 1000.0}
        """
        return {p.name: p.value(x) for p, x in zip(self.parameters, np.asarray(u, float))}

    def start(self, settings: Mapping[str, Any]) -> np.ndarray:
        """The point of the design's own settings (the first element of a whole list-valued key, the
        named element of ``key[i]``).

        Parameters
        ----------
        settings : mapping
            The controller's table (e.g. ``DesignSpec.controller_settings``); it holds every tuned key.

        Returns
        -------
        ndarray, shape (len(parameters),)
            In [0, 1] (a setting outside the box would be clipped to its edge; the tuner refuses
            such a design, :func:`flexctl.design.check_tune_start`).

        Examples
        --------
        >>> from flexctl import LQGSettings
        >>> from flexctl.spec import TuneParameter, TuneSpec
        >>> tune = TuneSpec((TuneParameter("r", 1.0, 1e2, "log", "list[float]", size=2),))
        >>> tune.start(LQGSettings(r=(10.0, 10.0)))
        array([0.5])
        """
        out = []
        for p in self.parameters:
            v = settings[p.key]
            out.append(p.unit(v[p.index or 0] if isinstance(v, (tuple, list)) else v))
        return np.array(out, float)


@dataclass(frozen=True)
class DesignSpec:
    """A validated controller design file (SI units).

    Attributes
    ----------
    file : str
        The design file (for error messages).
    name : str
        Report folder name.
    plant_file : str
        The arm file (resolved path).
    arm : ArmParams
    controller : str
        ``lqg``, ``hinf`` or ``mpc``.
    sample_time : float
        Controller sample time (s).
    reduction, measurements, maneuver, requirements, verification
        The tables above.
    torque_limit : tuple of float
        |tau_j| limits (N m) on the total torque.
    controller_settings : LQGSettings, HinfSettings or MPCSettings
        The controller's own table (:mod:`flexctl.settings`, the record of ``controller``), which
        checks itself by its table's schema (a keyword argument); its per-channel lists against the
        measurements and the reduction are checked by the loader.
    expected : str
        ``pass``, or ``fail`` for a design kept as a deliberate failure (``expected_reason`` says why).
    uncertainty : UncertaintySpec or None
        The ``[uncertainty]`` table (:mod:`flexctl.uncertainty`): the scenarios the report verifies.
    stress : UncertaintySpec or None
        The ``[stress]`` table (:mod:`flexctl.uncertainty`): a harder scenario set the report
        verifies and states, which no requirement judges.
    tune : TuneSpec or None
        The ``[tune]`` table (:class:`TuneSpec`): the controller keys ``flexctl tune`` may change.
    expected_reason : str
        Why a design is expected to fail (empty for ``expected = "pass"``).

    Raises
    ------
    DesignError
        For a value of its own the record does not allow, by the design file's ``[design]`` and
        ``[limits]`` rules (:data:`DESIGN_SCHEMA`, :data:`LIMITS_SCHEMA`, :func:`per_torque`: one
        torque limit stands for both, :func:`expected_reason_error`), naming the field.  What
        spans the tables (the sample time against the maneuver, the modes against the arm) is
        the loader's (:func:`flexctl.design.load_design`).
    TypeError
        For a table that is not its record (an ``arm`` that is not an :class:`ArmParams`, ...; a
        ``controller_settings`` that is not the settings record of ``controller``, :data:`flexctl.settings.SETTINGS`).

    Examples
    --------
    >>> import flexctl
    >>> spec = flexctl.load_design("designs/lqg.toml")
    >>> spec.controller, spec.sample_time, spec.measurements.outputs
    ('lqg', 0.001, ('theta1', 'alpha', 'tip_deflection'))
    >>> type(spec.controller_settings).__name__, spec.arm.elements_per_link
    ('LQGSettings', 50)
    """

    file: str
    name: str
    plant_file: str
    arm: ArmParams
    controller: str
    sample_time: float
    reduction: ReductionSpec
    measurements: MeasurementSpec
    maneuver: ManeuverSpec
    torque_limit: tuple[float, float]
    requirements: Requirements
    verification: VerificationSettings = field(default_factory=VerificationSettings)
    controller_settings: LQGSettings | HinfSettings | MPCSettings = field(kw_only=True)
    expected: str = "pass"
    expected_reason: str = ""
    uncertainty: UncertaintySpec | None = None
    stress: UncertaintySpec | None = None
    tune: TuneSpec | None = None

    def __post_init__(self) -> None:
        from .uncertainty import UncertaintySpec

        where = "<DesignSpec>"
        for name, kind in (("arm", ArmParams), ("reduction", ReductionSpec), ("measurements", MeasurementSpec),
                           ("maneuver", ManeuverSpec), ("requirements", Requirements),
                           ("verification", VerificationSettings), ("uncertainty", UncertaintySpec),
                           ("stress", UncertaintySpec), ("tune", TuneSpec)):
            value = getattr(self, name)
            if not isinstance(value, kind) and not (value is None and name in ("uncertainty", "stress", "tune")):
                raise TypeError(f"{where}: {name} must be {kind.__name__}, not {type(value).__name__}")
        values = check_record(self, _DESIGN_FIELDS, where)
        settings = SETTINGS[values["controller"]]
        if not isinstance(self.controller_settings, settings):
            raise TypeError(f"{where}: controller_settings must be {settings.__name__} (controller = "
                            f"{values['controller']!r}), not {type(self.controller_settings).__name__}")
        if self.tune is not None:
            _check_tuned_keys(self.tune, values["controller"], self.controller_settings, where)
        object.__setattr__(self, "torque_limit", per_torque(values["torque_limit"], file=where, key="torque_limit"))
        if (allowed := expected_reason_error(values["expected"], values["expected_reason"])) is not None:
            raise DesignError(where, "expected_reason", _shown(values["expected_reason"]) or "<missing>", allowed)


#: the kinds of settings key a ``[tune]`` table may tune
TUNABLE_KINDS = ("float", "int", "list[float]")


def tunable_keys(schema: Mapping[str, Any]) -> list[str]:
    """The keys of a controller table's ``schema`` that a ``[tune]`` table may tune (numeric ones)."""
    return [k for k, f in schema.items() if f.kind in TUNABLE_KINDS]


def _check_tuned_keys(tune: TuneSpec, controller: str, settings, where: str) -> None:
    """Every parameter of ``tune`` is a numeric key of the ``controller``'s table, of the kind and
    size it has in ``settings`` (what the design file's loader ensures for a ``[tune]`` table)."""
    schema = type(settings).schema()
    numeric = tunable_keys(schema)
    for prm in tune.parameters:
        field = schema.get(prm.key)
        if field is None or prm.key not in numeric:
            raise DesignError(where, "tune", prm.name, f"a numeric key of the [{controller}] table: "
                              + ", ".join(numeric))
        size = len(settings[prm.key]) if field.kind == "list[float]" else 1
        if prm.kind != field.kind or prm.size != size:
            raise DesignError(where, "tune", prm.name, f"kind {field.kind!r} and size {size}, as {controller}."
                              f"{prm.key} has in controller_settings (not {prm.kind!r}, size {prm.size})")


#: the design file's ``[design]`` keys (:class:`DesignSpec`'s ``name``, ``controller``, ``sample_time``,
#: ``expected`` and, as ``expected_reason``, ``reason``)
DESIGN_SCHEMA = {
    "name": Field("str", check=name_check, doc="report folder name"),
    "plant": Field("str", doc="arm design file, relative to this file"),
    "controller": Field("str", check=one_of(*SETTINGS), doc="lqg | hinf | mpc"),
    "sample_time": Field("float", 0.001, all_of(positive, bounded(MIN_SAMPLE_TIME, 1.0, "s", lo_open=False,
                                                                  why="a digital controller of 1 MHz to 1 Hz")),
                         doc="controller sample time (s)"),
    "expected": Field("str", "pass", one_of("pass", "fail"),
                      doc="the outcome the design is kept for: a deliberate failure says fail"),
    "reason": Field("str", "", doc="why the design is expected to fail (with expected = 'fail')"),
}
#: the design file's ``[limits]`` keys (:class:`DesignSpec`'s ``torque_limit``)
LIMITS_SCHEMA = {
    "torque": Field("list[float]", (1.0, 0.5), all_of(positive, bounded(0.0, 1e5, "N m")),
                    doc="|tau_j| limits on the total torque (N m)"),
}
#: :class:`DesignSpec`'s own fields checked as the design-file keys they come from
_DESIGN_FIELDS = {"file": Field("str"), "name": DESIGN_SCHEMA["name"], "plant_file": Field("str"),
                  "controller": DESIGN_SCHEMA["controller"], "sample_time": DESIGN_SCHEMA["sample_time"],
                  "torque_limit": LIMITS_SCHEMA["torque"], "expected": DESIGN_SCHEMA["expected"],
                  "expected_reason": DESIGN_SCHEMA["reason"]}


def per_torque(values: Sequence[float], *, file: str, key: str) -> tuple[float, float]:
    """Torque limits (N m) as one per joint torque (:data:`TORQUES`): two values, or one for both.

    Parameters
    ----------
    values : sequence of float
        Checked by ``LIMITS_SCHEMA["torque"]``.
    file, key : str
        Where the values come from, for the error (``limits.torque`` of a design file, the
        ``torque_limit`` argument or field).

    Returns
    -------
    (float, float)

    Raises
    ------
    DesignError
        For any other number of values, naming ``file`` and ``key``.

    Examples
    --------
    >>> from flexctl.spec import per_torque
    >>> per_torque((0.5,), file="<input>", key="torque_limit")
    (0.5, 0.5)
    """
    tau = same_length(file, key, tuple(values), *channels("torque", TORQUES))
    return (tau[0], tau[1])


def expected_reason_error(expected: str, reason: str) -> str | None:
    """What the reason of a design's expected outcome does not allow, or None.

    Parameters
    ----------
    expected : str
        ``pass`` or ``fail``.
    reason : str
        Why the design is kept: required with ``fail``, refused with ``pass``.

    Returns
    -------
    str or None
        What is allowed, when ``reason`` does not fit ``expected``.

    Examples
    --------
    >>> from flexctl.spec import expected_reason_error
    >>> expected_reason_error("pass", "too slow")
    "only with expected = 'fail'"
    """
    if expected == "fail" and not reason.strip():
        return "required with expected = 'fail': why the design is kept although it fails"
    if expected == "pass" and reason:
        return "only with expected = 'fail'"
    return None


#: outputs every design model carries (the harness reads them), before any others measured
DESIGN_OUTPUTS = ("theta1", "theta2", "alpha", "tip", "tip_deflection")


def design_outputs(spec: DesignSpec) -> tuple[str, ...]:
    """Outputs of the design model: :data:`DESIGN_OUTPUTS` then any other measurements.

    Parameters
    ----------
    spec : DesignSpec
        The design (its ``measurements.outputs``).

    Returns
    -------
    tuple of str
        What the reduction of the design keeps as outputs.

    Examples
    --------
    >>> import flexctl
    >>> from flexctl.spec import design_outputs
    >>> design_outputs(flexctl.load_design("designs/lqg.toml"))
    ('theta1', 'theta2', 'alpha', 'tip', 'tip_deflection')
    """
    return DESIGN_OUTPUTS + tuple(o for o in spec.measurements.outputs if o not in DESIGN_OUTPUTS)
