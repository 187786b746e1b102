"""Typed settings of the three syntheses: :class:`LQGSettings`, :class:`HinfSettings`, :class:`MPCSettings`.

Each is a frozen dataclass with one field per key of the design file's controller table
(``[lqg]``, ``[hinf]``, ``[mpc]``; ``designs/README.md``).  The dataclass is the one statement
of every key: its name, type, default, the check of its values (``_key``) and its docstring.
The Kalman filter's keys that ``[lqg]`` and ``[mpc]`` share are stated once, in ``_FilterKeys``,
which both classes inherit after their own keys (``_LQGKeys``, ``_MPCKeys``), so each table keeps
its key order.
The table's schema, the :class:`~flexctl._validate.Field` mapping the design-file loader and
the syntheses validate with (:meth:`_Settings.schema`), is derived from it, so construction in
Python and a design file run the same rules: the design file's table through ``from_mapping``
(a :class:`~flexctl.exceptions.DesignError` naming the file and the dotted key, ``lqg.r``), a
record built or changed in Python as the records of :mod:`flexctl.spec` are
(:func:`~flexctl._validate.check_record`: a :class:`~flexctl.exceptions.DesignError` naming the
class and the field, ``<LQGSettings>`` and ``r``; numpy numbers and sequences taken as the Python
numbers and tuples they hold).

Settings are also read-only mappings (``settings["r"]``, ``dict(settings)``), the form the
synthesis code reads.  Units are SI; per-channel values are tuples (one value for every
channel, or one per channel).

This module imports nothing of the numerical packages: the choices of the solver and method
keys are stated here (:data:`SDP_SOLVERS`, :data:`QP_SOLVERS`, ...) and the synthesis modules
take them from here.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar, TypeVar

from ._validate import Check, Field, check_record, in_range, int_at_least, nonnegative, one_of, positive, read_table

__all__ = ["LQGSettings", "HinfSettings", "MPCSettings", "SETTINGS", "LQG_SCHEMA", "HINF_SCHEMA", "MPC_SCHEMA",
           "SDP_SOLVERS", "HINF_METHODS", "HINF_REBUILDS", "W3_SHAPES", "UNCERTAINTIES", "W3_PLANTS", "QP_SOLVERS",
           "MPC_FORMULATIONS"]

S = TypeVar("S", bound="_Settings")

#: SDP solvers of cvxpy the H-infinity synthesis runs (``hinf.solver``)
SDP_SOLVERS = ("CLARABEL", "SCS")
#: how gamma is minimized (``hinf.method``)
HINF_METHODS = ("direct", "bisection")
#: when the controller is rebuilt from the backed-off SDP (``hinf.rebuild``)
HINF_REBUILDS = ("if_needed", "always")
#: shapes of the measured W3 (``hinf.w3_shape``)
W3_SHAPES = ("rising", "plateau")
#: what the measured W3 bounds (``hinf.uncertainty``)
UNCERTAINTIES = ("output", "additive")
#: the full plants whose error against the design model the measured W3 bounds (``hinf.w3_plants``)
W3_PLANTS = ("nominal", "uncertainty")
#: QP solvers of ``casadi.conic`` the MPC runs (``mpc.solver``; the tests check each is reachable)
QP_SOLVERS = ("daqp", "qpoases", "osqp", "hpipm", "proxqp", "qrqp")
#: MPC problem forms (``mpc.formulation``)
MPC_FORMULATIONS = ("condensed", "sparse")

#: schema kind of each field annotation (``tuple[float, ...]`` is a TOML list of numbers)
_KINDS = {"float": "float", "int": "int", "str": "str", "bool": "bool", "tuple[float, ...]": "list[float]"}


def _key(default: Any, check: Check | None = None) -> Any:
    """A settings field: its default and the check of its values (``flexctl._validate``)."""
    return dataclasses.field(default=default, metadata={"check": check})


class _Settings(Mapping):
    """Shared behaviour of the settings dataclasses: validation, mapping access, conversion."""

    #: the design-file table the settings come from (the prefix of error messages)
    TABLE: ClassVar[str] = ""

    def __post_init__(self) -> None:
        check_record(self, self.schema(), f"<{type(self).__name__}>")

    @classmethod
    def schema(cls) -> dict[str, Field]:
        """The table's schema: key -> ``Field`` (kind, default, check), in field order.

        Returns
        -------
        dict
            Derived from the dataclass fields, once per class; the validation of the design
            file's table and of this class.

        Examples
        --------
        >>> from flexctl import LQGSettings
        >>> LQGSettings.schema()["rolloff_hz"].kind
        'float'
        """
        found = cls.__dict__.get("_schema")
        if found is None:
            found = {f.name: Field(_KINDS[f.type], f.default, f.metadata.get("check"))
                     for f in dataclasses.fields(cls)}
            cls._schema = found
        return found

    @classmethod
    def from_mapping(cls: type[S], table: Mapping[str, Any], *, file: str = "<input>") -> S:
        """Validate a controller table (a parsed TOML table, or another settings object).

        Parameters
        ----------
        table : mapping
            Keys of the table; missing keys take their defaults.
        file : str
            Named in error messages.

        Returns
        -------
        settings
            An instance of this class.

        Raises
        ------
        DesignError
            For an unknown key, a wrong type or a value out of range, naming ``file`` and the key.

        Examples
        --------
        >>> from flexctl import MPCSettings
        >>> MPCSettings.from_mapping({"horizon": 20}).horizon
        20
        """
        return cls(**read_table(_plain(table), cls.schema(), file=file, prefix=cls.TABLE))

    def _values(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self: S, **changes: Any) -> S:
        """A copy with ``changes`` applied, validated.

        Parameters
        ----------
        **changes
            New values of fields.

        Returns
        -------
        settings
            A new instance of this class.

        Raises
        ------
        DesignError
            For a bad value.
        TypeError
            For an unknown field.

        Examples
        --------
        >>> from flexctl import LQGSettings
        >>> LQGSettings().replace(q_tip=1e5).q_tip
        100000.0
        """
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain values (tuples as lists), ready for JSON or a TOML table.

        Returns
        -------
        dict
            Field name -> value; ``from_mapping(to_dict())`` gives equal settings.

        Examples
        --------
        >>> from flexctl import LQGSettings
        >>> LQGSettings().to_dict()["r"]
        [1.0, 1.0]
        """
        return _plain(self._values())

    def __getitem__(self, key: str) -> Any:
        if key in self.schema():
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (f.name for f in dataclasses.fields(self))

    def __len__(self) -> int:
        return len(dataclasses.fields(self))


def _plain(table: Mapping[str, Any]) -> dict[str, Any]:
    """``table`` with tuples as lists (the TOML form ``read_table`` validates)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in table.items()}


@dataclasses.dataclass(frozen=True)
class _FilterKeys(_Settings):
    """The Kalman filter's keys that ``[lqg]`` and ``[mpc]`` share, the last keys of both tables."""

    feedforward_bandwidth_hz: float = _key(1.0, positive)
    """Corner frequency (Hz) of the first-order model of the feed-forward disturbance
    (``feedforward_disturbance``).
    """
    measurement_noise: tuple[float, ...] = _key((0.0,), nonnegative)
    """Measurement standard deviations assumed by the filter (output units); 0 uses the measurement noise given
    to the synthesis, floored at ``noise_floor``.
    """
    noise_floor: float = _key(1e-06, positive)
    """Smallest measurement standard deviation the filter assumes (output units)."""


@dataclasses.dataclass(frozen=True)
class _LQGKeys(_Settings):
    """The keys of ``[lqg]`` before the shared filter keys (:class:`LQGSettings` has both)."""

    variant: str = _key('discrete', one_of("continuous", "discrete"))
    """``continuous`` (run Tustin-discretized at the sample time) or ``discrete`` (designed on the ZOH model at
    the sample time).
    """
    q_joint: tuple[float, ...] = _key((100.0, 100.0), nonnegative)
    """Weights on the joint errors theta1, alpha (1/rad^2)."""
    joint_weights: str = _key('rigid', one_of("rigid", "measured"))
    """``q_joint`` and ``q_joint_rate`` weigh the rigid-body joint angles (default) or the measured motor
    angles (rigid + elastic root slope).
    """
    q_joint_rate: tuple[float, ...] = _key((1.0, 1.0), nonnegative)
    """Weights on the joint-rate errors (s^2/rad^2)."""
    q_tip_deflection: float = _key(10000.0, nonnegative)
    """Weight on the elastic tip deflection (1/m^2)."""
    q_tip_rate: float = _key(0.0, nonnegative)
    """Weight on the tip-deflection rate (s^2/m^2)."""
    q_tip: float = _key(0.0, nonnegative)
    """Weight on the tip tracking error (the 'tip' output minus its rigid reference, 1/m^2)."""
    q_tip_error_rate: float = _key(0.0, nonnegative)
    """Weight on the tip tracking-error rate (s^2/m^2)."""
    q_modal: tuple[float, ...] = _key((0.0,), nonnegative)
    """Weight on each kept vibration mode's energy w^2 z^2 + z'^2 (one value for all, or one per vibration
    mode); modal reductions only.
    """
    r: tuple[float, ...] = _key((1.0, 1.0), positive)
    """Weights on the torques tau1, tau2 (1/(N m)^2)."""
    integral: bool = _key(False)
    """Integral action on the measured joint errors (theta1, alpha or theta2)."""
    q_integral: tuple[float, ...] = _key((100.0,), nonnegative)
    """Weights on the integrated joint errors (1/(rad s)^2), one or one per integrator."""
    process_noise: tuple[float, ...] = _key((0.0001, 0.0001), positive)
    """Torque-disturbance intensities on tau1, tau2 ((N m)^2 s) of the Kalman filter."""
    process_noise_states: float = _key(1e-06, nonnegative)
    """White-noise intensity added on every design-model state (state^2/s): unmodelled dynamics; keeps the
    filter well posed.
    """
    estimator: str = _key('current', one_of("current", "predictor"))
    """Discrete filter: current estimate (u_k uses y_k) or one-step predictor (no feedthrough from y_k)."""
    feedforward_disturbance: float = _key(0.0, nonnegative)
    """Noise intensity ((N m)^2 s) driving an estimated torque disturbance on the flexible modes: the feed-
    forward's excitation, unknown to the controller; 0 = off.
    """
    rolloff_hz: float = _key(0.0, nonnegative)
    """Corner (Hz) of a 2nd-order Butterworth roll-off on each torque command, included in the design model; 0
    = none.
    """
    feedforward_prefilter: str = _key('none', one_of("quasi_static", "none"))
    """Feed back ``r + C_ff tau_ff - y``, the deviation from the arm's quasi-static elastic response to the
    feed-forward torque (quasi_static, as hinf.feedforward_prefilter), or ``r - y`` (none, the default).
    """


@dataclasses.dataclass(frozen=True)
class LQGSettings(_FilterKeys, _LQGKeys):
    """LQG synthesis settings (the ``[lqg]`` table): LQR weights, Kalman filter, options.

    The cost weighs the design model's joint errors, their rates, the elastic tip deflection
    and the tip tracking error, and the torques (:mod:`flexctl.synthesis.lqg`); weights are
    continuous-time cost rates.  The keys are those of ``_LQGKeys`` then the filter keys
    ``feedforward_bandwidth_hz``, ``measurement_noise`` and ``noise_floor`` (``_FilterKeys``,
    shared with :class:`MPCSettings`), in that order.

    Raises
    ------
    DesignError
        When a value is out of range (as in a design file).

    Examples
    --------
    >>> from flexctl import LQGSettings
    >>> s = LQGSettings(q_tip=1e5, r=(100.0, 100.0), rolloff_hz=10.0)
    >>> s.variant, s["r"]
    ('discrete', (100.0, 100.0))
    """

    TABLE: ClassVar[str] = "lqg"


@dataclasses.dataclass(frozen=True)
class HinfSettings(_Settings):
    """H-infinity synthesis settings (the ``[hinf]`` table): weights W1, W2, W3, disturbance, solver.

    Mixed-sensitivity design on the scaled design model (:mod:`flexctl.synthesis.hinf`): W1 on
    the measured errors, W2 on the torques, W3 bounding the measured model error.  Gains are per
    unit of scaled error (``output_scale``) and per N m.

    Raises
    ------
    DesignError
        When a value is out of range (as in a design file).

    Examples
    --------
    >>> from flexctl import HinfSettings
    >>> s = HinfSettings(uncertainty="additive")
    >>> s.w3, s.uncertainty
    ('measured', 'additive')
    """

    TABLE: ClassVar[str] = "hinf"

    output_scale: tuple[float, ...] = _key((0.0,), nonnegative)
    """Size of one unit of each measured error (output units); 0 = default (1e-3 rad, 1e-3 m, 1e-6 strain).
    """
    w1_dc_gain: tuple[float, ...] = _key((100.0, 100.0, 10.0), positive)
    """W1 low-frequency gain per measured output (1 per unit scaled error; one value or one per output)."""
    w1_crossover_hz: tuple[float, ...] = _key((3.0, 3.0, 1.0), positive)
    """W1 unity-gain frequency (Hz)."""
    w1_hf_gain: tuple[float, ...] = _key((0.5, 0.5, 10.0), positive)
    """W1 high-frequency gain (1); equal to ``w1_dc_gain`` gives a static weight."""
    w1_gain: float = _key(1.0, positive)
    """Factor on every W1 channel (1)."""
    w1_num: tuple[float, ...] = _key((0.0,))
    """W1 as a transfer function (every output): numerator."""
    w1_den: tuple[float, ...] = _key((0.0,))
    """W1 as a transfer function: denominator."""
    w2_dc_gain: tuple[float, ...] = _key((0.1,), positive)
    """W2 low-frequency gain on each torque (1 per N m)."""
    w2_crossover_hz: tuple[float, ...] = _key((20.0,), positive)
    """W2 unity-gain frequency (Hz)."""
    w2_hf_gain: tuple[float, ...] = _key((10.0,), positive)
    """W2 high-frequency gain (1 per N m; > 0 makes D12 full rank)."""
    w2_gain: float = _key(1.0, positive)
    """Factor on every W2 channel (torque per unit error)."""
    w2_num: tuple[float, ...] = _key((0.0,))
    """W2 as a transfer function: numerator."""
    w2_den: tuple[float, ...] = _key((0.0,))
    """W2 as a transfer function: denominator."""
    w3: str = _key('measured', one_of("measured", "none", "tf"))
    """W3: fitted to the measured multiplicative error, none, or w3_num/w3_den."""
    uncertainty: str = _key('output', one_of(*UNCERTAINTIES))
    """What W3 bounds: the output multiplicative error (z3 = W3 y, certificate ``||W3 T|| < 1``) or the additive
    error G_full - G_red (z3 = W3 u, certificate ``||W3 K S|| < 1``; one W3 channel per torque instead of per
    output).
    """
    w3_num: tuple[float, ...] = _key((0.0,))
    """W3 transfer function numerator (w3 = 'tf')."""
    w3_den: tuple[float, ...] = _key((0.0,))
    """W3 transfer function denominator (w3 = 'tf')."""
    w3_from_hz: float = _key(45.0, positive)
    """Lower edge of the band where W3 bounds the error (Hz)."""
    w3_to_hz: float = _key(500.0, positive)
    """Upper edge of the error grid (Hz)."""
    w3_shape: str = _key('rising', one_of(*W3_SHAPES))
    """Measured W3: levels off above the truncated modes (plateau, upper corner fitted) or keeps rising up to 2
    w3_to_hz (rising).
    """
    w3_band_hz: float = _key(20.0, positive)
    """Plateau W3: the fit makes ``|W3|`` smallest on average below this frequency (Hz), the band where the loop
    needs ``|T|`` near 1.
    """
    w3_order: int = _key(2, int_at_least(1))
    """Order of the fitted W3 (integer)."""
    w3_margin: float = _key(1.1, in_range(1.0, 10.0))
    """W3 over the measured error (factor)."""
    w3_scale: float = _key(1.0, positive)
    """Factor on W3 in the design (1 = the bound itself)."""
    w3_plants: str = _key('nominal', one_of(*W3_PLANTS))
    """Full plants whose error against the nominal design model the measured W3 bounds: the nominal arm's
    (nominal) or the envelope, the largest error at each frequency, over the nominal arm and every scenario plant
    of [uncertainty] (uncertainty; with uncertainty = 'additive' only for a set that varies link1_E_pct,
    link2_E_pct and zeta alone, which leave the rigid-body inertia unchanged).
    """
    disturbance_gain: tuple[float, ...] = _key((1.0,), nonnegative)
    """Input-disturbance weight per torque (N m); 0 removes the channel."""
    disturbance_feedthrough: bool = _key(True)
    """The disturbance also reaches y through the static correction D (false: it drives the design model's
    states only, so W3 D Wd, which no controller can reduce, does not bound gamma).
    """
    disturbance_below_hz: float = _key(0.0, nonnegative)
    """The disturbance channel drives only the modes below this frequency (Hz; 0 = every mode); modes above it
    are left to be gain-stabilized.
    """
    performance: str = _key('rigid', one_of("rigid", "measured"))
    """W1 weighs the rigid-body part of the measured joint angles (rigid) or the measured errors themselves
    (measured).
    """
    static_correction: bool = _key(True)
    """Add the static compliance of the truncated modes to the design model (a feedthrough D on the
    measurements).
    """
    static_correction_fraction: float = _key(1.0, in_range(0.0, 1.0))
    """Fraction of the truncated modes' static compliance added: the controller must also hold the bare model
    (fraction 0).
    """
    rigid_shift: float = _key(0.0, nonnegative)
    """Rigid poles moved to -rigid_shift (rad/s) in the design model only."""
    strictly_proper: bool = _key(True)
    """Constrain the controller's feedthrough DK = 0 (roll-off)."""
    backoff: float = _key(0.01, in_range(0.0, 1.0))
    """Gamma backoff before reconstruction (fraction)."""
    gamma_tol: float = _key(0.0001, in_range(1e-9, 0.1))
    """Relative tolerance on gamma (fraction)."""
    solver: str = _key('CLARABEL', one_of(*SDP_SOLVERS))
    """SDP solver of cvxpy."""
    method: str = _key('direct', one_of(*HINF_METHODS))
    """Gamma minimized directly (``direct``) or by bisection."""
    rebuild: str = _key('if_needed', one_of(*HINF_REBUILDS))
    """Controller from the minimizing solution when it meets (1 + backoff) gamma (if_needed, one SDP) or always
    from the backed-off margin-maximizing SDP (always).
    """
    feedforward_prefilter: str = _key('quasi_static', one_of("quasi_static", "none"))
    """Add the quasi-static elastic response to the feed-forward torque to the reference (quasi_static) or feed
    back r - y as is (none).
    """


@dataclasses.dataclass(frozen=True)
class _MPCKeys(_Settings):
    """The keys of ``[mpc]`` before the shared filter keys (:class:`MPCSettings` has both)."""

    horizon: int = _key(40, int_at_least(1))
    """Prediction horizon N (samples)."""
    solver: str = _key('daqp', one_of(*QP_SOLVERS))
    """QP solver of ``casadi.conic``."""
    formulation: str = _key('condensed', one_of(*MPC_FORMULATIONS))
    """Condensed (inputs only) or sparse (states kept; osqp, hpipm)."""
    warm_start: bool = _key(True)
    """Start each solve from the shifted previous solution, for solvers that take an initial
    guess (CasADi's daqp interface ignores one: with ``daqp`` every solve starts cold)."""
    q_joint: tuple[float, ...] = _key((1000.0, 1000.0), nonnegative)
    """Weights on the joint errors theta1, alpha (1/(rad^2 s))."""
    q_joint_rate: tuple[float, ...] = _key((1.0, 1.0), nonnegative)
    """Weights on the joint-rate errors (s/rad^2)."""
    joint_weights: str = _key('measured', one_of("rigid", "measured"))
    """``q_joint`` and ``q_joint_rate`` weigh the measured motor angles (rigid + elastic root slope) or only
    their rigid-body part (as lqg.joint_weights).
    """
    q_tip_deflection: float = _key(100000.0, nonnegative)
    """Weight on the elastic tip deflection (1/(m^2 s))."""
    q_tip_rate: float = _key(0.0, nonnegative)
    """Weight on the tip-deflection rate (s/m^2)."""
    q_tip: float = _key(0.0, nonnegative)
    """Weight on the tip tracking error (output 'tip' of the design model) (1/(m^2 s))."""
    r: tuple[float, ...] = _key((1.0, 1.0), positive)
    """Weights on the torque corrections (1/((N m)^2 s))."""
    r_rate: tuple[float, ...] = _key((0.0, 0.0), nonnegative)
    """Weights on the torque rates (s/(N m)^2); cost r_rate * (du/dt)^2 dt."""
    tip_deflection_limit: float = _key(0.0, nonnegative)
    """Soft bound on ``|tip deflection|`` over the horizon (m); 0 = none."""
    soft_penalty: float = _key(10000.0, positive)
    """Exact L1 penalty per m of tip-deflection violation and sample (1/m)."""
    soft_penalty_quadratic: float = _key(1000000.0, positive)
    """Quadratic penalty per m^2 of violation and sample (1/m^2)."""
    feedforward_preview: bool = _key(True)
    """Predict (and estimate) the flexible-mode motion the known feed-forward excites over the horizon; false:
    feed-forward only in the torque bounds.
    """
    static_correction: bool = _key(True)
    """Give the estimator the static compliance of the modes the reduction discarded (a feedthrough on the held
    torque), unless the model has one.
    """
    offset_free: bool = _key(False)
    """Estimate constant disturbances (``disturbance``) and regulate to the steady target that holds the
    joints at their references against them (no steady offset).  Off unless asked for: the disturbance
    estimate's speed (``disturbance_noise``) trades the offset it removes against the spillover into the
    vibration modes the design model leaves out, and on the seed arm the default ``input`` disturbances
    at the default ``disturbance_noise`` destabilize the full linear loop; a design that turns it on
    chooses ``disturbance`` and ``disturbance_noise`` for its arm (``flexctl tune``)."""
    disturbance: str = _key('input', one_of("input", "rigid", "output"))
    """The integrating disturbances of ``offset_free``: ``input`` (on the torques tau1, tau2, through the
    model's input matrix), ``rigid`` (on the torques, acting on the rigid-body states only: the rigid-body
    torque error of an unknown payload or of the large rotations) or ``output`` (on every measured output);
    refused when the measurements do not make them detectable.  With fewer disturbances than measurements
    (``input``, ``rigid``: two, against three measurements) the joints settle without offset for the
    disturbances the model describes.
    """
    process_noise: tuple[float, ...] = _key((0.0001, 0.0001), positive)
    """Torque white-noise intensities on tau1, tau2 ((N m)^2 s) of the Kalman filter."""
    disturbance_noise: tuple[float, ...] = _key((0.0001, 0.0001), positive)
    """Random-walk intensities of the disturbances (torques: (N m)^2 / s; outputs: output units^2 / s), one
    value for all or one per disturbance; used with ``offset_free`` only."""
    feedforward_disturbance: float = _key(0.0, nonnegative)
    """Noise intensity ((N m)^2 s) driving estimated torque disturbances on the flexible states (as
    lqg.feedforward_disturbance): the part of the feed-forward's excitation the preview mispredicts; kept in
    the prediction model (decaying at the bandwidth); 0 = off.
    """
    state_noise: float = _key(0.0, nonnegative)
    """White-noise intensity on every design-model state (state units^2 / s) of the Kalman filter; > 0 speeds
    up the estimation of the lightly damped modes.
    """
    feedforward_gain_std: float = _key(0.0, nonnegative)
    """Prior standard deviation (1) of the estimated gain error of the rigid-body feed-forward: the
    rigid-body torque ``Theta tau_ff`` it misses (an unknown payload: ``Theta = J_nom J_true^-1 - I``), a
    constant 2 x 2 matrix the filter estimates from the measurements while the feed-forward moves the arm
    and the QP predicts over the horizon from the previewed feed-forward; 0 = off.
    """


@dataclasses.dataclass(frozen=True)
class MPCSettings(_FilterKeys, _MPCKeys):
    """Linear MPC settings (the ``[mpc]`` table): horizon, QP solver, weights, constraints, filter.

    Weights are continuous-time cost rates (multiplied by the sample time in the QP,
    :mod:`flexctl.synthesis.mpc`); the hard bounds are the torque limits given to the synthesis.
    The keys are those of ``_MPCKeys`` then the filter keys ``feedforward_bandwidth_hz``,
    ``measurement_noise`` and ``noise_floor`` (``_FilterKeys``, shared with
    :class:`LQGSettings`), in that order.

    Raises
    ------
    DesignError
        When a value is out of range (as in a design file).

    Examples
    --------
    >>> from flexctl import MPCSettings
    >>> s = MPCSettings(horizon=20, solver="daqp")
    >>> s.horizon, s.formulation
    (20, 'condensed')
    """

    TABLE: ClassVar[str] = "mpc"


#: controller kind -> its settings class
SETTINGS: dict[str, type[_Settings]] = {"lqg": LQGSettings, "hinf": HinfSettings, "mpc": MPCSettings}

#: the schema of each controller table (:meth:`_Settings.schema`)
LQG_SCHEMA = LQGSettings.schema()
HINF_SCHEMA = HinfSettings.schema()
MPC_SCHEMA = MPCSettings.schema()
