"""Controller design files: ``load_design(path) -> DesignSpec``.

A pure loader: it parses and validates a design file into the records of
:mod:`flexctl.spec` (and the controller table into its :mod:`flexctl.settings` dataclass)
and computes nothing: its cross-checks are arithmetic on the file's values (sizes and
resource estimates of the run).  The pipeline that builds the plant, reduces, synthesizes
and verifies a loaded design, and checks what needs the plant's modes
(:func:`flexctl.pipeline.check_design`), is :mod:`flexctl.pipeline`.

The schema (every key, unit and default) is documented in ``designs/README.md``
and mirrored by the ``*_SCHEMA`` tables (those of the ``[design]``, ``[reduction]``, ``[measurements]``,
``[maneuver]``, ``[limits]``, ``[requirements]`` and ``[verification]`` tables are :mod:`flexctl.spec`'s,
stated with the records they check; the ``[tune]`` tables' are below); every user error is a
:class:`~flexctl.exceptions.DesignError` naming the file, key, value and what is
allowed.  Angles are degrees in the file and radians in :class:`DesignSpec`.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Mapping

from ._validate import (RUN_BUDGET, SAMPLE_BUDGET, Field, check_budget, int_at_least, int_in_range, load_named_file,
                        load_toml, one_of, read_table, same_length)
from ._validate import channels as _channels
from .exceptions import DesignError
from .params import ArmParams, arm_from_mapping, fe_coordinates
from .settings import SETTINGS
from .spec import (DESIGN_SCHEMA, LIMITS_SCHEMA, MANEUVER_SCHEMA, MEASUREMENTS_SCHEMA, REDUCTION_SCHEMA,
                   REQUIREMENTS_SCHEMA, TORQUES, VERIFICATION_SCHEMA, DesignSpec, ManeuverSpec, MeasurementSpec,
                   ReductionSpec, Requirements, TuneParameter, TuneSpec, VerificationSettings, expected_reason_error,
                   interval_error, maneuver_shape_error, outputs_error, per_torque, residual_window_error, tunable_keys)

__all__ = ["load_design", "design_from_mapping", "DESIGN_SCHEMA", "REDUCTION_SCHEMA", "MEASUREMENTS_SCHEMA",
           "MANEUVER_SCHEMA", "LIMITS_SCHEMA", "REQUIREMENTS_SCHEMA", "VERIFICATION_SCHEMA", "TUNE_SCHEMA",
           "TUNE_PARAMETER_SCHEMA", "tune_from_mapping", "check_tune_start", "DesignSpec",
           "ReductionSpec", "MeasurementSpec", "ManeuverSpec", "Requirements", "VerificationSettings"]

TUNE_SCHEMA = {
    "budget": Field("int", 120, int_in_range(1, RUN_BUDGET, "candidate evaluations of one run"),
                    doc="candidate evaluations of the optimizer"),
    "seed": Field("int", 1, int_at_least(0), doc="seed of the optimizer"),
    "popsize": Field("int", 5, int_at_least(2), doc="differential-evolution population per tuned key"),
    "confirm_worst": Field("int", 2, int_at_least(0),
                           doc="worst interior scenarios of the linear pass confirmed on the nonlinear plant"),
}
TUNE_PARAMETER_SCHEMA = {
    "range": Field("list[float]", doc="[low, high] in the key's unit"),
    "scale": Field("str", "log", one_of("log", "linear"), doc="search scale"),
}


#: the arm's two joints and their torques: the channels of the per-joint and per-torque keys
_JOINTS = ("theta1", "alpha")
#: rigid-body modes of the free arm (one per joint): the modes of a modal reduction that are
#: not vibration modes
_RIGID_MODES = 2
#: the measured joint angles LQG integral action integrates, in order (``lqg.integral``; the
#: synthesis's ``flexctl.synthesis.lqg.INTEGRAL_OUTPUTS``, which the loader may not import)
_INTEGRATED = ("theta1", "alpha", "theta2")


def _per_channel_keys(kind: str, settings: Mapping[str, Any], outputs: tuple[str, ...],
                      reduction: ReductionSpec) -> list[tuple[str, int, str]]:
    """The per-channel keys of the ``[kind]`` table that its synthesis reads with these settings,
    measurements and reduction, each with its number of channels and their names
    (:mod:`flexctl.synthesis`: ``per_channel`` and the q_modal weight); a key the synthesis does
    not read (W1's corner keys under a W1 transfer function, ``q_integral`` without integral
    action) is not listed."""
    s = settings
    joint, torque, output = _channels("joint", _JOINTS), _channels("torque", TORQUES), \
        _channels("measured output", outputs)
    keys: list[tuple[str, tuple[int, str]]] = []
    if kind in ("lqg", "mpc"):
        keys += [("q_joint", joint), ("q_joint_rate", joint), ("r", torque), ("process_noise", torque)]
        if s["measurement_noise"] != (0.0,):          # 0 stands for measurements.noise_std
            keys.append(("measurement_noise", output))
    if kind == "lqg":
        if any(s["q_modal"]):
            modes = reduction.modes - _RIGID_MODES
            keys.append(("q_modal", (modes, f"one per vibration mode of the design model: reduction.modes = "
                                            f"{reduction.modes} less the {_RIGID_MODES} rigid-body modes")))
        if s["integral"]:
            integrated = [o for o in _INTEGRATED if o in outputs]
            if "alpha" in integrated and "theta2" in integrated:
                integrated.remove("theta2")           # one integrator on joint 2
            keys.append(("q_integral", _channels("integrated joint error", integrated)))
    if kind == "mpc":
        keys.append(("r_rate", torque))
        if s["offset_free"]:
            keys.append(("disturbance_noise", output if s["disturbance"] == "output" else
                         _channels(f"disturbance of disturbance = {s['disturbance']!r}", TORQUES)))
    if kind == "hinf":
        keys += [("output_scale", output), ("disturbance_gain", torque)]
        for weight, channels in (("w1", output), ("w2", torque)):
            if s[f"{weight}_num"] == (0.0,) and s[f"{weight}_den"] == (0.0,):    # no transfer function
                keys += [(f"{weight}_{k}", channels) for k in ("dc_gain", "crossover_hz", "hf_gain")]
    return [(key, n, what) for key, (n, what) in keys]


def _check_channels(file: str, kind: str, settings: Mapping[str, Any], table: Mapping[str, Any],
                    outputs: tuple[str, ...], reduction: ReductionSpec) -> None:
    """Each per-channel key of the controller table holds one value, or one value per channel
    (:func:`_per_channel_keys`); what the synthesis refuses about those channels is refused here,
    before anything is computed."""
    if kind == "lqg" and any(settings["q_modal"]) and reduction.method != "modal":
        raise DesignError(file, "lqg.q_modal", list(settings["q_modal"]),
                          "nonzero modal weights need a modal design model (reduction.method = 'modal')")
    if kind == "lqg" and settings["integral"] and not any(o in outputs for o in _INTEGRATED):
        raise DesignError(file, "lqg.integral", True,
                          "integral action needs a measured joint angle (theta1, alpha or theta2)")
    for key, n, what in _per_channel_keys(kind, settings, outputs, reduction):
        same_length(file, f"{kind}.{key}", settings[key], n, what, written=key in table)


def _arm_file(file: str, written: str, path: Path) -> ArmParams:
    """The arm of ``design.plant``: a file of another kind (a sweep file, a controller design,
    TOML with none of an arm file's tables) is refused naming the design file and the key."""
    return arm_from_mapping(load_named_file(path, "arm", file=file, key="design.plant", written=written),
                            file=str(path))


def _check_sizes(file: str, arm: ArmParams, reduction: ReductionSpec, maneuver: ManeuverSpec, dt: float,
                 verification: VerificationSettings, kind: str, settings: Mapping[str, Any]) -> None:
    """Cross-checks of one design: what the keys mean together, and resource estimates of the
    run against the budgets of :mod:`flexctl._validate` (before anything is computed).  The
    check that needs the arm's natural frequencies is :func:`flexctl.pipeline.check_design`."""
    n_dof = fe_coordinates(arm.elements_per_link)
    if reduction.method == "modal" and reduction.modes > n_dof:
        raise DesignError(file, "reduction.modes", reduction.modes,
                          f"must be an integer in [3, {n_dof}] (the arm file's FE model has {n_dof} modes)")
    if reduction.method != "modal" and reduction.order > 2 * n_dof:
        raise DesignError(file, "reduction.order", reduction.order,
                          f"must be an integer in [4, {2 * n_dof}] (the full plant has {2 * n_dof} states)")
    if dt > maneuver.duration / 10:
        raise DesignError(file, "design.sample_time", dt,
                          f"must be at most maneuver.duration / 10 = {maneuver.duration / 10:g} s (at least "
                          "10 controller samples during the motion)")
    samples = maneuver.t_final / dt
    substeps = verification.substeps(dt)
    # the message names the key that makes the run long: a fast sample time, a short integrator
    # step, or the longer of the motion and the hold
    if dt < 1e-4:
        key, value = "design.sample_time", dt
    elif verification.max_step < VerificationSettings.max_step and samples <= SAMPLE_BUDGET:
        key, value = "verification.max_step", verification.max_step
    else:
        key, value = ("maneuver.hold", maneuver.hold) if maneuver.hold >= maneuver.duration else \
            ("maneuver.duration", maneuver.duration)
    check_budget(file, key, value, f"a run of maneuver.duration + maneuver.hold = {maneuver.t_final:g} s at "
                 f"design.sample_time = {dt:g} s with {substeps} nonlinear integrator steps per sample "
                 f"(verification.max_step = {verification.max_step:g} s)", samples=samples,
                 steps=samples * substeps,
                 allowed="a shorter maneuver, a longer sample time or a longer verification.max_step")
    nyquist = 0.5 / dt
    rolloff = settings.get("rolloff_hz", 0.0)
    if rolloff and rolloff >= nyquist:
        raise DesignError(file, f"{kind}.rolloff_hz", rolloff,
                          f"must be below the Nyquist frequency 1 / (2 design.sample_time) = {nyquist:g} Hz "
                          "(0 = no roll-off)")
    states = 2 * reduction.modes if reduction.method == "modal" else reduction.order
    if "horizon" in settings:           # predictive control: the condensed prediction matrices
        N = settings["horizon"]
        nz = states + 4                 # design-model states, offset-free disturbances, previous torques
        check_budget(file, f"{kind}.horizon", N, f"the prediction matrices of a {N}-step horizon on a "
                     f"{states}-state design model", nbytes=8.0 * (N + 1) * nz * (nz + N * states),
                     allowed="a shorter horizon")


def design_from_mapping(data: Mapping[str, Any], *, file: str = "<input>", base: Path | None = None) -> DesignSpec:
    """Validate a parsed design-file mapping; ``base`` resolves ``design.plant`` (default: cwd)."""
    base = Path(".") if base is None else base
    top_spec = {k: Field("table", {}) for k in ("reduction", "measurements", "maneuver", "limits",
                                                 "requirements", "verification")}
    top_spec["design"] = Field("table")
    top_spec["uncertainty"] = Field("table", None)
    top_spec["stress"] = Field("table", None)
    top_spec["tune"] = Field("table", None)
    for kind in SETTINGS:
        top_spec[kind] = Field("table", {})
    top = read_table(data, top_spec, file=file, prefix="")
    d = read_table(top["design"], DESIGN_SCHEMA, file=file, prefix="design")
    kind = d["controller"]
    for other in SETTINGS:
        if other != kind and other in data:
            raise DesignError(file, other, "<table>", f"settings table of another controller; this design "
                              f"uses controller = {kind!r}, whose table is [{kind}]")
    if (allowed := expected_reason_error(d["expected"], d["reason"])) is not None:
        raise DesignError(file, "design.reason", d["reason"] or "<missing>", allowed)
    plant_path = (base / d["plant"]).resolve()
    if not plant_path.is_file():
        raise DesignError(file, "design.plant", d["plant"], f"an existing arm file (looked for {plant_path})")
    arm = _arm_file(file, d["plant"], plant_path)

    r = read_table(top["reduction"], REDUCTION_SCHEMA, file=file, prefix="reduction")
    band = r["band_hz"]
    if (allowed := interval_error(band, ("lo", "hi"), "Hz")) is not None:
        raise DesignError(file, "reduction.band_hz", list(band), allowed)
    reduction = ReductionSpec(method=r["method"], modes=r["modes"], order=r["order"], ranking=r["ranking"],
                              band_hz=(band[0], band[1]), static_correction=r["static_correction"])

    m = read_table(top["measurements"], MEASUREMENTS_SCHEMA, file=file, prefix="measurements")
    outs = m["outputs"]
    if (allowed := outputs_error(outs)) is not None:
        raise DesignError(file, "measurements.outputs", list(outs), allowed)
    std = same_length(file, "measurements.noise_std", m["noise_std"], *_channels("measured output", outs))
    measurements = MeasurementSpec(outputs=outs, noise_std=std, seed=m["seed"])

    mv = read_table(top["maneuver"], MANEUVER_SCHEMA, file=file, prefix="maneuver")
    th1, th2 = mv["theta1_deg"], mv["theta2_deg"]
    times = mv["times"] if mv["kind"] == "waypoints" else (0.0, mv["duration"])
    bad = maneuver_shape_error(mv["kind"], th1, th2, times, mv["duration"], unit="deg")
    if bad is not None:
        key = {"theta1": "theta1_deg", "alpha": "theta2_deg", "times": "times"}[bad[0]]
        raise DesignError(file, f"maneuver.{key}", list(mv[key]), bad[1])
    if mv["kind"] != "waypoints" and mv["times"] != (0.0,):
        raise DesignError(file, "maneuver.times", list(mv["times"]), "only for kind = 'waypoints'")
    maneuver = ManeuverSpec(kind=mv["kind"], theta1=tuple(math.radians(v) for v in th1),
                            alpha=tuple(math.radians(v) for v in th2), times=tuple(times),
                            duration=mv["duration"], hold=mv["hold"])

    lim = read_table(top["limits"], LIMITS_SCHEMA, file=file, prefix="limits")
    torque = per_torque(lim["torque"], file=file, key="limits.torque")

    q = read_table(top["requirements"], REQUIREMENTS_SCHEMA, file=file, prefix="requirements")
    win = q["residual_window"]
    if (allowed := residual_window_error(win)) is not None:
        raise DesignError(file, "requirements.residual_window", list(win), allowed)
    if win[1] > maneuver.hold + 1e-12:
        raise DesignError(file, "requirements.residual_window", list(win),
                          f"a window inside the hold time (maneuver.hold = {maneuver.hold} s)")
    requirements = Requirements(**{**q, "residual_window": (win[0], win[1])})

    verification = VerificationSettings(**read_table(top["verification"], VERIFICATION_SCHEMA, file=file,
                                                     prefix="verification"))
    settings = SETTINGS[kind].from_mapping(top.get(kind, {}), file=file)
    _check_channels(file, kind, settings, top.get(kind, {}), outs, reduction)
    _check_sizes(file, arm, reduction, maneuver, d["sample_time"], verification, kind, settings)
    uncertainty = None
    if top["uncertainty"] is not None:
        from .uncertainty import uncertainty_from_mapping

        uncertainty = uncertainty_from_mapping(top["uncertainty"], arm, file=file)
    stress = None
    if top["stress"] is not None:
        from .uncertainty import uncertainty_from_mapping

        stress = uncertainty_from_mapping(top["stress"], arm, file=file, prefix="stress", heat_map=False)
    tune = None
    if top["tune"] is not None:
        tune = tune_from_mapping(top["tune"], kind, SETTINGS[kind].schema(), settings, file=file)
    for key in ("robust_pass_fraction", "robust_stable"):
        if getattr(requirements, key) is not None and uncertainty is None:
            raise DesignError(file, f"requirements.{key}", q[key], "needs an [uncertainty] table (the scenarios)")
    return DesignSpec(file=file, name=d["name"], plant_file=str(plant_path), arm=arm, controller=kind,
                      sample_time=d["sample_time"], reduction=reduction, measurements=measurements,
                      maneuver=maneuver, torque_limit=(torque[0], torque[1]), requirements=requirements,
                      verification=verification, controller_settings=settings,
                      expected=d["expected"], expected_reason=d["reason"].strip(), uncertainty=uncertainty,
                      stress=stress, tune=tune)


def tune_from_mapping(table: Any, kind: str, schema: Mapping[str, Field], settings: Mapping[str, Any], *,
                      file: str, prefix: str = "tune") -> TuneSpec:
    """Validate a ``[tune]`` table (:class:`~flexctl.spec.TuneSpec`) against the controller's table schema.

    Parameters
    ----------
    table : mapping
        The parsed ``[tune]`` table.
    kind : str
        The design's controller (``lqg``, ``hinf``, ``mpc``): its table holds the tuned keys.
    schema : mapping
        That table's schema (:meth:`flexctl.settings.LQGSettings.schema` and the others): a tuned key must be a number
        or a list of numbers there, and both ends of its range must pass the key's own check.
    settings : mapping
        The design's validated controller settings (the sizes of list-valued keys).

    A subtable names a key (``[tune.q_joint]``: every element of a list-valued key takes the
    candidate's one value) or one element of a list-valued key as a quoted key with a 0-based
    index (``[tune."output_scale[1]"]``; the other elements keep the design's values).  Naming
    both a key and one of its elements, an index on a scalar key, an index out of range or a
    malformed name is refused.  Whether the design's own settings are a point of the search is
    :func:`check_tune_start`'s question, asked when it is tuned.

    Raises
    ------
    DesignError
        Naming the file, the key as written, the value and what is allowed.
    """
    if not isinstance(table, Mapping):
        raise DesignError(file, prefix, table, "must be a table")
    top = read_table({k: v for k, v in table.items() if not isinstance(v, Mapping)}, TUNE_SCHEMA,
                     file=file, prefix=prefix)
    numeric = tunable_keys(schema)
    lists = [k for k, f in schema.items() if f.kind == "list[float]"]
    params = []
    tuned: dict[str, list[int | None]] = {}          # controller key -> tuned elements (None: the whole key)
    for written, sub in table.items():
        if not isinstance(sub, Mapping):
            continue
        name, index, key = _tune_target(written, file=file, prefix=prefix, kind=kind, lists=lists)
        if name not in numeric:
            raise DesignError(file, key, "<table>", f"a numeric key of the [{kind}] table: " + ", ".join(numeric))
        if index is not None:
            if schema[name].kind != "list[float]":
                raise DesignError(file, key, index, f"{kind}.{name} is a number, not a list: tune it as "
                                  f"[{prefix}.{name}] without an index; an index is allowed on the list-valued "
                                  f"keys of [{kind}]: " + ", ".join(lists))
            n = len(settings[name])
            if index >= n:
                raise DesignError(file, key, index, f"an index 0 to {n - 1}: {kind}.{name} has {n} element"
                                  + ("s" if n != 1 else " (write one value per element to tune one of them)"))
        earlier = tuned.setdefault(name, [])
        if earlier and (index is None or None in earlier):
            raise DesignError(file, key, "<table>", f"either [{prefix}.{name}] (every element of {kind}.{name} "
                              f'takes one value) or [{prefix}."{name}[i]"] tables (one element each), not both')
        earlier.append(index)
        t = read_table(sub, TUNE_PARAMETER_SCHEMA, file=file, prefix=key)
        lo_hi = t["range"]
        if len(lo_hi) != 2 or not lo_hi[1] > lo_hi[0]:
            raise DesignError(file, f"{key}.range", list(sub["range"]), "two values [low, high] with high > low")
        if t["scale"] == "log" and lo_hi[0] <= 0:
            raise DesignError(file, f"{key}.range", list(sub["range"]), "low > 0 with scale = 'log'")
        field = schema[name]
        for v in lo_hi:
            if field.kind == "int" and v != int(v):
                raise DesignError(file, f"{key}.range", list(sub["range"]), f"whole numbers ({kind}.{name} is an integer)")
            msg = None if field.check is None else field.check(int(v) if field.kind == "int" else v)
            if msg is not None:
                raise DesignError(file, f"{key}.range", list(sub["range"]), f"{kind}.{name} {msg}")
        size = len(settings[name]) if field.kind == "list[float]" else 1
        params.append(TuneParameter(name if index is None else f"{name}[{index}]", float(lo_hi[0]),
                                    float(lo_hi[1]), t["scale"], field.kind, size, index))
    if not params:
        raise DesignError(file, prefix, "<no key>", f"name at least one key to tune, e.g. [{prefix}.r]; "
                          f"numeric keys of [{kind}]: " + ", ".join(numeric))
    return TuneSpec(parameters=tuple(params), budget=top["budget"], seed=top["seed"], popsize=top["popsize"],
                    confirm_worst=top["confirm_worst"])


def check_tune_start(spec: "DesignSpec") -> None:
    """Refuse to tune a design whose own settings are not a point of its search.

    The tuner starts from the design's settings: each tuned key's value must lie in its ``[tune]``
    range (its ends as the tuner rounds them count as inside), and a list-valued key tuned as one
    number must hold one value in every element.  Loading and reporting such a design is fine; it
    is refused only when it is to be tuned.

    Raises
    ------
    DesignError
        Naming the file, the controller key as the design writes it, its value and the range.
    """
    if spec.tune is None:
        return
    kind, settings = spec.controller, spec.controller_settings
    for p in spec.tune.parameters:
        table = f'tune."{p.name}"' if p.index is not None else f"tune.{p.name}"
        current = settings[p.key]
        if p.index is not None:
            value, values = current[p.index], [current[p.index]]
        elif isinstance(current, (tuple, list)):
            value = values = list(current)
            if len(set(values)) > 1:
                raise DesignError(spec.file, f"{kind}.{p.key}", value, f"one value in every element: [{table}] "
                                  f'tunes {kind}.{p.key} as one number (tune its elements with [tune."{p.key}[0]"] '
                                  "tables, one each)")
        else:
            value, values = current, [current]
        low, high = min(p.low, p.value(0.0)), max(p.high, p.value(1.0))
        if not all(low <= v <= high for v in values):
            ends = [int(p.low), int(p.high)] if p.kind == "int" else [p.low, p.high]
            raise DesignError(spec.file, f"{kind}.{p.name}", value, f"a value within [{table}] range = {ends}: "
                              "the tuner starts from the design's own settings (move the value into the range, "
                              "or widen it)")


#: ``key[i]`` of a ``[tune]`` subtable: one element (0-based, no leading zeros) of a list-valued key
_ELEMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[(0|[1-9][0-9]*)\]")


def _tune_target(written: str, *, file: str, prefix: str, kind: str,
                 lists: list[str]) -> tuple[str, int | None, str]:
    """``(controller key, element index or None, the subtable's key for messages)`` of a ``[tune]``
    subtable named ``written`` (``q_tip`` or ``output_scale[1]``)."""
    if "[" not in written and "]" not in written:
        return written, None, f"{prefix}.{written}"
    key = f'{prefix}."{written}"'
    m = _ELEMENT.fullmatch(written)
    if m is None:
        raise DesignError(file, key, "<table>", f'a numeric key of the [{kind}] table, or one element of a '
                          f'list-valued one as a quoted key with a 0-based whole-number index, e.g. '
                          f'[{prefix}."{(lists or ["key"])[0]}[0]"]; list-valued keys: ' + ", ".join(lists))
    return m.group(1), int(m.group(2)), key


def load_design(path: str | Path) -> DesignSpec:
    """Load and validate a controller design file (TOML).

    Raises
    ------
    DesignError
        Naming the file, key, value and what is allowed.
    """
    p = Path(path)
    return design_from_mapping(load_toml(p, kind="design"), file=str(path), base=p.parent)
