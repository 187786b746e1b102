"""Bad arguments to the Python API are refused up front with one line naming the argument, its value
and what is allowed, by the same rules as the design file's keys: the records a design is built
from (``DesignSpec``, ``ReductionSpec``, ``MeasurementSpec``, ``ManeuverSpec``, ``Requirements``,
``VerificationSettings``, the controller settings ``LQGSettings``, ``HinfSettings``, ``MPCSettings``) and the arm (``LinkParams``, ``ArmParams``), the element and mode counts of
the model builders, and the simple arguments of the pipeline's entry points."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import flexctl
from flexctl.exceptions import DesignError

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "designs" / "seed_arm.toml"
LQG = ROOT / "designs" / "lqg.toml"

QUINTIC = dict(kind="quintic", theta1=(0.0, math.pi / 2), alpha=(0.0, 0.0), times=(0.0, 1.0), duration=1.0, hold=1.0)


def _refused(call, where: str, key: str, *fragments: str) -> str:
    """``call()`` raises a DesignError (a ValueError) of one line naming ``where`` and ``key``."""
    with pytest.raises(DesignError) as info:
        call()
    text = str(info.value)
    assert isinstance(info.value, ValueError)
    assert info.value.file == where and info.value.key == key, text
    assert "\n" not in text, text
    for f in fragments:
        assert f in text, (f, text)
    return text


# -- ManeuverSpec -----------------------------------------------------------------------------------

@pytest.mark.parametrize("change, key, fragments", [
    (dict(duration=-1.0), "duration", ("value -1.0", "must be > 0")),
    (dict(duration=0.0), "duration", ("value 0.0", "must be > 0")),
    (dict(duration=1e-4, times=(0.0, 1e-4)), "duration", ("must be >= 0.001 s and <= 3600 s",)),
    (dict(hold=-0.5), "hold", ("value -0.5", "must be >= 0 s and <= 3600 s")),
    (dict(theta1=(0.0, float("nan"))), "theta1", ("value nan", "finite")),
    (dict(alpha=(0.0, float("inf"))), "alpha", ("finite",)),
    (dict(theta1=(0.0, 7.0)), "theta1", ("value [0.0, 7.0]", "must lie in [-360, 360] deg (at most one turn either way)",
                                         "7 rad is 401.07 deg")),
    (dict(theta1=(0.0, 1.0, 2.0)), "theta1", ("value [0.0, 1.0, 2.0]", "two values [start, end] (rad) for kind = 'quintic'")),
    (dict(alpha=(0.0,)), "alpha", ("two values [start, end] (rad)",)),
    (dict(kind="cubic"), "kind", ("value 'cubic'", "must be one of 'quintic', 'minimum_jerk', 'waypoints'")),
    (dict(times=(0.0, 2.0)), "times", ("value [0.0, 2.0]", "2 increasing times from 0 to duration = 1.0 s")),
    (dict(duration="1"), "duration", ("value '1'", "must be a number")),
    (dict(theta1=()), "theta1", ("must be a non-empty list of numbers",)),
    (dict(kind="waypoints", theta1=(0.0,), alpha=(0.0,), times=(0.0,)), "theta1", ("at least 2 waypoints",)),
    (dict(kind="waypoints", theta1=(0.0, 0.5, 1.0), alpha=(0.0, 0.0), times=(0.0, 0.5, 1.0)), "alpha",
     ("3 values, one per waypoint",)),
    (dict(kind="waypoints", theta1=(0.0, 0.5, 1.0), alpha=(0.0, 0.0, 0.0), times=(0.0, 0.7, 0.5)), "times",
     ("3 increasing times from 0 to duration = 1.0 s",)),
])
def test_a_bad_maneuver_is_refused_naming_the_argument(change, key, fragments):
    _refused(lambda: flexctl.ManeuverSpec(**{**QUINTIC, **change}), "<ManeuverSpec>", key, *fragments)


def test_a_changed_maneuver_is_checked_too():
    from dataclasses import replace

    move = flexctl.ManeuverSpec(**QUINTIC)
    _refused(lambda: replace(move, hold=-1.0), "<ManeuverSpec>", "hold", "must be >= 0 s")


def test_a_maneuver_takes_numpy_values_as_python_numbers():
    move = flexctl.ManeuverSpec("waypoints", np.array([0.0, 0.5, 1.0]), [0, 0, 0], (0, 0.5, 1), np.float64(1.0), 1)
    assert move.theta1 == (0.0, 0.5, 1.0) and move.alpha == (0.0, 0.0, 0.0) and move.times == (0.0, 0.5, 1.0)
    assert type(move.theta1[0]) is float and type(move.duration) is float and type(move.hold) is float
    assert move.t_final == 2.0


def test_a_maneuver_allows_what_a_design_file_allows():
    """The ends of the design file's ranges, in radians: one turn either way, the shortest motion, no hold."""
    move = flexctl.ManeuverSpec("quintic", (math.radians(-360.0), math.radians(360.0)), (0.0, math.radians(360.0)),
                                (0.0, 1e-3), 1e-3, 0.0)
    assert move.theta1 == (-2 * math.pi, 2 * math.pi) and move.hold == 0.0


# -- Requirements -----------------------------------------------------------------------------------

@pytest.mark.parametrize("change, key, fragments", [
    (dict(residual_vibration_mm=-1.0), "residual_vibration_mm", ("value -1.0", "must be > 0")),
    (dict(residual_window=(1.0, 0.5)), "residual_window", ("value [1.0, 0.5]", "two values [start, end] with end > start (s)")),
    (dict(residual_window=(0.5, 0.5)), "residual_window", ("end > start",)),
    (dict(residual_window=(0.5,)), "residual_window", ("two values [start, end]",)),
    (dict(residual_window=(-0.5, 1.0)), "residual_window", ("must be >= 0 s and <= 3600 s",)),
    (dict(settling_time=-1.0), "settling_time", ("must be >= 0 s and <= 3600 s",)),
    (dict(settling_band_mm=0.0), "settling_band_mm", ("value 0.0", "must be > 0")),
    (dict(settling_band_mm=-2.0), "settling_band_mm", ("must be > 0",)),
    (dict(min_damping=1.5), "min_damping", ("value 1.5", "must lie in [0, 1] (a damping ratio: 1 is critical damping)")),
    (dict(min_damping=-0.1), "min_damping", ("must lie in [0, 1]",)),
    (dict(min_damping=True), "min_damping", ("must be a number",)),
    (dict(robust_pass_fraction=2.0), "robust_pass_fraction", ("value 2.0", "must lie in (0, 1]")),
    (dict(robust_pass_fraction=0.0), "robust_pass_fraction", ("must lie in (0, 1]",)),
    (dict(max_torque_fraction=0.0), "max_torque_fraction", ("value 0.0", "must be > 0")),
    (dict(max_torque_fraction=-1.0), "max_torque_fraction", ("must be > 0",)),
    (dict(final_tip_error_mm=float("nan")), "final_tip_error_mm", ("finite",)),
    (dict(overshoot_mm=-1.0), "overshoot_mm", ("must be >= 0",)),
    (dict(robust_stable=False), "robust_stable", ("must be true",)),
])
def test_a_bad_requirement_is_refused_naming_the_argument(change, key, fragments):
    _refused(lambda: flexctl.Requirements(**change), "<Requirements>", key, *fragments)


def test_requirements_take_numpy_values_and_leave_absent_ones_unchecked():
    req = flexctl.Requirements(residual_vibration_mm=np.float32(0.5), residual_window=np.array([0.25, 0.5]),
                               min_damping=1)
    assert req.residual_vibration_mm == 0.5 and type(req.residual_vibration_mm) is float
    assert req.residual_window == (0.25, 0.5) and req.min_damping == 1.0 and req.settling_time is None
    assert flexctl.Requirements() == flexctl.Requirements(residual_window=(0.5, 1.0))


# -- one definition for the design file and the records ----------------------------------------------

def test_the_design_file_and_the_records_share_their_rules():
    from dataclasses import fields

    import flexctl.design as design
    import flexctl.spec as spec

    for name in ("DESIGN_SCHEMA", "REDUCTION_SCHEMA", "MEASUREMENTS_SCHEMA", "MANEUVER_SCHEMA", "LIMITS_SCHEMA",
                 "REQUIREMENTS_SCHEMA", "VERIFICATION_SCHEMA"):
        assert getattr(design, name) is getattr(spec, name), name
    for record, schema in ((flexctl.Requirements, spec.REQUIREMENTS_SCHEMA),
                           (spec.ReductionSpec, spec.REDUCTION_SCHEMA), (spec.MeasurementSpec, spec.MEASUREMENTS_SCHEMA),
                           (flexctl.VerificationSettings, spec.VERIFICATION_SCHEMA)):
        assert set(schema) == {f.name for f in fields(record)}, record


def _design(**maneuver) -> dict:
    from flexctl._validate import load_toml

    data = load_toml(LQG)
    data["maneuver"] = {**data["maneuver"], **maneuver}
    return data


@pytest.mark.parametrize("maneuver, key, value, allowed", [
    (dict(theta1_deg=[0.0, 45.0, 90.0]), "maneuver.theta1_deg", [0.0, 45.0, 90.0],
     "two values [start, end] (deg) for kind = 'quintic'"),
    (dict(kind="waypoints", theta1_deg=[0.0, 45.0, 90.0], theta2_deg=[0.0, 0.0], times=[0.0, 0.5, 1.0]),
     "maneuver.theta2_deg", [0.0, 0.0], "3 values, one per waypoint"),
    (dict(kind="waypoints", theta1_deg=[0.0, 45.0, 90.0], theta2_deg=[0.0, 0.0, 0.0], times=[0.0, 0.5]),
     "maneuver.times", [0.0, 0.5], "3 increasing times from 0 to duration = 1.0 s"),
    (dict(times=[0.0, 1.0]), "maneuver.times", [0.0, 1.0], "only for kind = 'waypoints'"),
])
def test_the_design_file_keeps_its_messages(maneuver, key, value, allowed):
    from flexctl.design import design_from_mapping

    with pytest.raises(DesignError) as info:
        design_from_mapping(_design(**maneuver), file="lqg.toml", base=LQG.parent)
    assert str(info.value) == f"lqg.toml: key '{key}': value {value!r}: {allowed}"


def test_a_design_file_at_the_ends_of_the_ranges_still_loads():
    from flexctl.design import design_from_mapping

    spec = design_from_mapping(_design(theta1_deg=[-360.0, 360.0], theta2_deg=[360.0, -360.0]), file="lqg.toml",
                               base=LQG.parent)
    assert spec.maneuver.theta1 == (-2 * math.pi, 2 * math.pi)


# -- element and mode counts of the model builders --------------------------------------------------

@pytest.fixture(scope="module")
def arm():
    return flexctl.load_arm(SEED).with_(elements_per_link=4)


@pytest.fixture(scope="module")
def modal(arm):
    return flexctl.modal_analysis(flexctl.build_fe_model(arm))


BAD_COUNTS = [(2.5, "must be an integer"), (0, "must be an integer >= 1"), (-3, "must be an integer >= 1"),
              (True, "must be an integer"), (np.float64(4.0), "must be an integer"), ("4", "must be an integer")]


def _builders():
    from flexctl.dynamics.corotational import build_corotational_arm, build_plant, cantilever, straight_configuration
    from flexctl.plant.convergence import convergence_study
    from flexctl.plant.fe import build_fe_model

    return {
        "api.build_fe_model": lambda arm, n: flexctl.build_fe_model(arm, n),
        "plant.fe.build_fe_model": lambda arm, n: build_fe_model(arm, n),
        "build_corotational_arm": lambda arm, n: build_corotational_arm(arm, n),
        "build_plant corotational": lambda arm, n: build_plant(arm, "corotational", n),
        "build_plant floating-frame": lambda arm, n: build_plant(arm, "floating-frame-chord", n),
        "cantilever": lambda arm, n: cantilever(0.4, 1e4, 1.0, 0.1, n),
        "straight_configuration": lambda arm, n: straight_configuration(n, 0.4),
        "convergence_study": lambda arm, n: convergence_study(arm, (2, n)),
    }


@pytest.mark.parametrize("builder", sorted(_builders()))
@pytest.mark.parametrize("count, allowed", BAD_COUNTS, ids=[repr(c) for c, _ in BAD_COUNTS])
def test_an_element_count_is_a_whole_number_of_at_least_one(arm, builder, count, allowed):
    key = "elements" if builder == "convergence_study" else "n_elements"
    shown = float(count) if isinstance(count, np.floating) else count          # numpy numbers shown as Python's
    _refused(lambda: _builders()[builder](arm, count), "<input>", key, f"value {shown!r}", allowed)


def test_an_arm_built_in_python_with_a_bad_element_count_is_named(arm):
    from flexctl.dynamics.corotational import build_corotational_arm

    for build in (flexctl.build_fe_model, build_corotational_arm):
        _refused(lambda: build(arm.with_(elements_per_link=1.5)), "<ArmParams>", "elements_per_link", "value 1.5",
                 "must be an integer")


def test_numpy_integer_counts_are_taken_and_give_the_same_model(arm):
    a = flexctl.build_fe_model(arm, np.int64(3))
    b = flexctl.build_fe_model(arm, 3)
    assert a.n_elements == 3 and type(a.n_elements) is int
    assert (a.K != b.K).nnz == 0 and (a.M != b.M).nnz == 0
    m = flexctl.modal_analysis(b, np.int32(5))
    assert m.n_modes == 5 and np.array_equal(m.omega, flexctl.modal_analysis(b, 5).omega)


@pytest.mark.parametrize("n_modes, allowed", [
    (3.5, "must be an integer"), (2, "must be an integer >= 3 (the 2 rigid-body modes and at least one more)"),
    (-1, "must be an integer >= 3"), (True, "must be an integer"), ("6", "must be an integer"),
])
def test_the_modes_of_a_modal_analysis_are_a_whole_number_above_the_rigid_ones(arm, n_modes, allowed):
    fe = flexctl.build_fe_model(arm)
    _refused(lambda: flexctl.modal_analysis(fe, n_modes), "<input>", "n_modes", f"value {n_modes!r}", allowed)


@pytest.mark.parametrize("zeta, allowed", [(-0.1, "must lie in [0, 1) (a damping ratio below critical)"),
                                           (1.0, "must lie in [0, 1)"), (float("nan"), "finite"),
                                           ("0.01", "must be a number")])
def test_the_damping_of_a_modal_analysis_is_the_arm_files(arm, zeta, allowed):
    fe = flexctl.build_fe_model(arm)
    _refused(lambda: flexctl.modal_analysis(fe, zeta=zeta), "<input>", "zeta", allowed)


@pytest.mark.parametrize("kwargs, key, allowed", [
    (dict(n_modes=6.0), "n_modes", "must be an integer"),
    (dict(n_modes=True), "n_modes", "must be an integer"),
    (dict(n_modes=1), "n_modes", "must be an integer in [2, 18] (rigid modes included)"),
    (dict(method="balanced", order=12.0), "order", "must be an integer"),
    (dict(method="balanced", order=40), "order", "must be an integer in [4, 36] (4 exact rigid-body states included)"),
])
def test_the_reducers_counts_are_checked_by_the_same_helper(modal, kwargs, key, allowed):
    from flexctl.reduction import reduce_model

    _refused(lambda: reduce_model(modal, measure=False, **kwargs), "<input>", key, allowed)
    assert reduce_model(modal, n_modes=np.int64(6), measure=False).kept_modes == (0, 1, 2, 3, 4, 5)


# -- the pipeline's entry points --------------------------------------------------------------------

MEAS = ("theta1", "alpha", "tip_deflection")


@pytest.fixture(scope="module")
def loop(arm, modal):
    """The design model of the coarse arm, an LQG on it and a short reference."""
    red = flexctl.reduce_model(modal, measure=False)
    K = flexctl.lqg(red.system, MEAS, flexctl.LQGSettings(q_tip=1e5), 1e-3)
    move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
    return red, K, flexctl.reference(arm, move, 1e-3)


@pytest.mark.parametrize("call, key, fragments", [
    (lambda m, r: flexctl.full_plant(m, []), "outputs", ("value []", "a non-empty sequence of output names")),
    (lambda m, r: flexctl.reduce_model(m, outputs=(), measure=False), "outputs", ("a non-empty sequence",)),
    (lambda m, r: flexctl.lqg(r.system, [], flexctl.LQGSettings(), 1e-3), "measurements",
     ("value []", "a non-empty sequence of output names")),
    (lambda m, r: flexctl.lqg(r.system, 3, flexctl.LQGSettings(), 1e-3), "measurements",
     ("value 3", "a sequence (tuple or list) of output names")),
    (lambda m, r: flexctl.run_report([], "/nonexistent/reports"), "designs",
     ("value []", "a non-empty sequence of design files")),
    (lambda m, r: flexctl.reduce_model(m, static_correction="no", measure=False), "static_correction",
     ("value 'no'", "must be true or false")),
    (lambda m, r: flexctl.reduce_model(m, measure="yes"), "measure", ("value 'yes'", "must be true or false")),
])
def test_an_empty_sequence_or_a_non_bool_flag_is_refused(modal, loop, call, key, fragments):
    _refused(lambda: call(modal, loop[0]), "<input>", key, *fragments)


@pytest.mark.parametrize("kwargs, key, fragments", [
    (dict(seed=-1), "seed", ("value -1", "must be an integer in [0, 9223372036854775807]")),
    (dict(seed=2.5), "seed", ("value 2.5", "must be an integer")),
    (dict(seed="a"), "seed", ("value 'a'", "must be an integer")),
    (dict(name=3), "name", ("value 3", "must be a string")),
    (dict(name=""), "name", ("must be a non-empty name",)),
    (dict(kept_modes=(0, 1, 99)), "kept_modes",
     ("value [0, 1, 99]", "6 different mode numbers, one per 2x2 block of the plant's 12 states")),
    (dict(kept_modes=(0, 1, 2, 3, 4, 4)), "kept_modes", ("6 different mode numbers",)),
    (dict(kept_modes=(0, 1, 2, 3, 4, -5)), "kept_modes", ("value -5", "must be an integer >= 0")),
    (dict(kept_modes="012345"), "kept_modes", ("value '012345'", "a sequence of mode numbers")),
    (dict(kept_modes=(0, 1, 2, 3, 4, 5.5)), "kept_modes", ("value 5.5", "must be an integer")),
])
def test_a_bad_argument_of_verify_is_named(loop, kwargs, key, fragments):
    red, K, ref = loop
    _refused(lambda: flexctl.verify(K, red.system, ref, (1.0, 0.5), **kwargs), "<input>", key, *fragments)


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(baseline=3), "verify: baseline must be Verification (flexctl.verify on the design model), not int"),
    (dict(cache={}), "verify: cache must be ModelCache (flexctl.pipeline.ModelCache()), not dict"),
])
def test_a_baseline_or_cache_of_another_type_is_named(loop, kwargs, fragment):
    red, K, ref = loop
    with pytest.raises(TypeError) as info:
        flexctl.verify(K, red.system, ref, (1.0, 0.5), **kwargs)
    assert str(info.value) == fragment


def test_verify_takes_numpy_numbers_and_the_reductions_modes(loop):
    red, K, ref = loop
    a = flexctl.verify(K, red.system, ref, (1.0, 0.5), seed=np.int64(3), kept_modes=np.array(red.kept_modes),
                       name="reduced")
    b = flexctl.verify(K, red.system, ref, (1.0, 0.5), seed=3, kept_modes=red.kept_modes, name="reduced")
    assert a.plant == "reduced" and np.array_equal(a.series.tip_deflection, b.series.tip_deflection)


@pytest.mark.parametrize("synthesis", ["hinf", "mpc"])
@pytest.mark.parametrize("kept, key_fragments", [
    ((0, 1, 2, 3, 4, 99), ("value 99", "must be an integer in [0, 17] (the modes of modal, 18 in all)")),
    ((0, 1, 2), ("value [0, 1, 2]", "6 different mode numbers, one per 2x2 block of the plant's 12 states")),
])
def test_the_kept_modes_of_a_static_correction_are_modes_of_the_arm(modal, loop, synthesis, kept, key_fragments):
    red = loop[0]
    if synthesis == "hinf":
        call = lambda: flexctl.hinf(red.system, MEAS, flexctl.HinfSettings(static_correction=True), 1e-3,  # noqa: E731
                                    modal=modal, kept_modes=kept)
    else:
        call = lambda: flexctl.mpc(red.system, MEAS, flexctl.MPCSettings(horizon=5, static_correction=True),  # noqa: E731
                                   1e-3, (1.0, 0.5), modal=modal, kept_modes=kept)
    _refused(call, "<input>", "kept_modes", *key_fragments)


# -- VerificationSettings ---------------------------------------------------------------------------

@pytest.mark.parametrize("change, key, fragments", [
    (dict(max_step=0), "max_step", ("value 0", "must be > 0")),
    (dict(max_step=-1.0), "max_step", ("value -1.0", "must be > 0")),
    (dict(max_step=float("nan")), "max_step", ("value nan", "finite")),
    (dict(max_step=float("inf")), "max_step", ("finite",)),
    (dict(max_step=5e-324), "max_step", ("value 5e-324", "must be >= 2.5e-13 s (a 1e-06 s sample in at most 4e+06 "
                                                         "integrator steps, the budget of a whole run)")),
    (dict(max_step="1e-4"), "max_step", ("value '1e-4'", "must be a number")),
    (dict(step_check=1), "step_check", ("value 1", "must be true or false")),
    (dict(step_check="no"), "step_check", ("must be true or false",)),
    (dict(rho_inf=1.5), "rho_inf", ("value 1.5", "must lie in [0, 1]")),
    (dict(rho_inf=-0.1), "rho_inf", ("must lie in [0, 1]",)),
    (dict(divergence_tip=0.0), "divergence_tip", ("value 0.0", "must be > 0")),
    (dict(divergence_tip=True), "divergence_tip", ("must be a number",)),
    (dict(divergence_joint=-1.0), "divergence_joint", ("must be > 0",)),
    (dict(divergence_joint=1e3), "divergence_joint", ("must be > 0 rad and <= 100 rad",)),
])
def test_bad_verification_settings_are_refused_naming_the_field(change, key, fragments):
    _refused(lambda: flexctl.VerificationSettings(**change), "<VerificationSettings>", key, *fragments)


def test_a_changed_verification_setting_is_checked_too():
    from dataclasses import replace

    _refused(lambda: replace(flexctl.VerificationSettings(), max_step=0.0), "<VerificationSettings>", "max_step",
             "must be > 0")


def test_verification_settings_allow_any_step_the_harness_and_a_caller_use():
    """The design file's 0.01 s is the file's: the step check's copy runs at twice the run's step,
    and a caller may take one step per sample."""
    from dataclasses import replace

    coarse = flexctl.VerificationSettings(max_step=1.0, step_check=False)
    assert coarse.substeps(1e-3) == 1
    run = flexctl.VerificationSettings(max_step=8e-3)
    assert replace(run, max_step=2.0 * 8e-3, step_check=False).max_step == 0.016
    s = flexctl.VerificationSettings(max_step=np.float64(1e-4), step_check=False, rho_inf=1)
    assert type(s.max_step) is float and s.step_check is False and s.rho_inf == 1.0 and s.substeps(1e-3) == 10
    assert flexctl.VerificationSettings(max_step=2.5e-13, step_check=False).substeps(1.0) == 4_000_000_000_000


def test_a_range_with_no_upper_end_states_its_lower_end_only():
    from flexctl._validate import bounded

    assert bounded(2.5e-13, math.inf, "s", lo_open=False, why="the why")(0.0) == "must be >= 2.5e-13 s (the why)"
    assert bounded(0.0, math.inf, "m")(0.0) == "must be > 0 m"
    assert bounded(0.0, math.inf)(1e300) is None and bounded(0.0, 1.0, "m")(2.0) == "must be > 0 m and <= 1 m"


@pytest.mark.parametrize("max_step, allowed", [
    (0.02, "must be > 0 s and <= 0.01 s"),
    (0.0, "must be > 0 s and <= 0.01 s"),
    (5e-324, "must be >= 2.5e-13 s (a 1e-06 s sample in at most 4e+06 integrator steps, the budget of a whole run)"),
])
def test_the_design_file_keeps_its_step_range(max_step, allowed):
    from flexctl.design import design_from_mapping

    data = _design()
    data["verification"] = {"max_step": max_step}
    with pytest.raises(DesignError) as info:
        design_from_mapping(data, file="lqg.toml", base=LQG.parent)
    assert str(info.value) == f"lqg.toml: key 'verification.max_step': value {max_step!r}: {allowed}"


# -- ReductionSpec, MeasurementSpec ------------------------------------------------------------------

@pytest.mark.parametrize("change, key, fragments", [
    (dict(method="pod"), "method", ("value 'pod'", "must be one of 'modal', 'balanced', 'balanced-band'")),
    (dict(modes=2), "modes", ("value 2", "must be an integer >= 3")),
    (dict(modes=6.0), "modes", ("value 6.0", "must be an integer")),
    (dict(order=3), "order", ("must be an integer >= 4",)),
    (dict(ranking="lowest"), "ranking", ("must be one of 'band', 'hinf'",)),
    (dict(band_hz=(50.0, 0.0)), "band_hz", ("value [50.0, 0.0]", "two values [lo, hi] with hi > lo (Hz)")),
    (dict(band_hz=(0.0,)), "band_hz", ("two values [lo, hi]",)),
    (dict(band_hz=(-1.0, 50.0)), "band_hz", ("must be >= 0 Hz and <= 1e+06 Hz",)),
    (dict(static_correction="no"), "static_correction", ("value 'no'", "must be true or false")),
])
def test_a_bad_reduction_is_refused_naming_the_field(change, key, fragments):
    _refused(lambda: flexctl.spec.ReductionSpec(**change), "<ReductionSpec>", key, *fragments)


M2 = dict(outputs=("theta1", "alpha"), noise_std=(1e-5, 1e-5))


@pytest.mark.parametrize("change, key, fragments", [
    (dict(outputs=("theta1", "elbow")), "outputs", ("value ['theta1', 'elbow']", "must be one of 'theta1', 'theta2'")),
    (dict(outputs=("theta1", "theta1")), "outputs", ("value ['theta1', 'theta1']", "each output at most once")),
    (dict(outputs="theta1"), "outputs", ("must be a non-empty list of strings",)),
    (dict(noise_std=(1e-5,) * 3), "noise_std",
     ("value [1e-05, 1e-05, 1e-05]", "one value or 2 values (one per measured output: theta1, alpha)")),
    (dict(noise_std=(-1e-5, 0.0)), "noise_std", ("must be >= 0 (rad, m or strain)",)),
    (dict(seed=-1), "seed", ("value -1", "must be an integer in [0, 9223372036854775807]")),
    (dict(seed=1.5), "seed", ("must be an integer",)),
])
def test_bad_measurements_are_refused_naming_the_field(change, key, fragments):
    _refused(lambda: flexctl.spec.MeasurementSpec(**{**M2, **change}), "<MeasurementSpec>", key, *fragments)


def test_one_noise_value_stands_for_every_output_as_in_the_file():
    m = flexctl.spec.MeasurementSpec(outputs=["theta1", "alpha", "tip"], noise_std=np.array([1e-5]), seed=np.int64(2))
    assert m.outputs == ("theta1", "alpha", "tip") and m.noise_std == (1e-5,) * 3 and type(m.seed) is int


# -- controller settings (LQGSettings, HinfSettings, MPCSettings) ------------------------------------

@pytest.mark.parametrize("record, change, key, fragments", [
    ("LQGSettings", dict(r=(-1.0, 1.0)), "r", ("value [-1.0, 1.0]", "must be > 0")),
    ("LQGSettings", dict(r=-1.0), "r", ("value -1.0", "must be a non-empty list of numbers")),
    ("LQGSettings", dict(q_tip=float("nan")), "q_tip", ("value nan", "must be a finite number (no nan or inf)")),
    ("LQGSettings", dict(variant="tustin"), "variant", ("value 'tustin'", "must be one of 'continuous', 'discrete'")),
    ("LQGSettings", dict(integral="yes"), "integral", ("value 'yes'", "must be true or false")),
    ("MPCSettings", dict(horizon=0), "horizon", ("value 0", "must be an integer >= 1")),
    ("MPCSettings", dict(horizon=2.5), "horizon", ("value 2.5", "must be an integer")),
    ("MPCSettings", dict(solver="gurobi"), "solver", ("value 'gurobi'", "must be one of 'daqp', 'qpoases'")),
    ("MPCSettings", dict(measurement_noise=(-1e-5,)), "measurement_noise", ("value [-1e-05]", "must be >= 0")),
    ("HinfSettings", dict(w3_margin=0.5), "w3_margin", ("value 0.5", "must lie in [1, 10]")),
    ("HinfSettings", dict(w1_dc_gain=()), "w1_dc_gain", ("value []", "must be a non-empty list of numbers")),
])
def test_bad_controller_settings_are_refused_naming_the_field(record, change, key, fragments):
    _refused(lambda: getattr(flexctl, record)(**change), f"<{record}>", key, *fragments)


def test_a_changed_controller_setting_is_checked_too():
    from dataclasses import replace

    _refused(lambda: flexctl.LQGSettings().replace(rolloff_hz=-1.0), "<LQGSettings>", "rolloff_hz",
             "value -1.0", "must be >= 0")
    _refused(lambda: replace(flexctl.MPCSettings(), horizon=-3), "<MPCSettings>", "horizon",
             "value -3", "must be an integer >= 1")


def test_controller_settings_take_numpy_values_as_python_numbers():
    s = flexctl.LQGSettings(r=np.array([10.0, 20.0]), q_tip=np.float32(1e5), integral=np.bool_(True))
    assert s.r == (10.0, 20.0) and type(s.r[0]) is float and s.q_tip == 1e5 and type(s.q_tip) is float
    assert s.integral is True
    m = flexctl.MPCSettings(horizon=np.int64(20), q_joint=[1000, 1000])
    assert m.horizon == 20 and type(m.horizon) is int and m.q_joint == (1000.0, 1000.0)
    assert m == flexctl.MPCSettings(horizon=20)


@pytest.mark.parametrize("kind, key, value, allowed", [
    ("lqg", "r", [-1.0, 1.0], "must be > 0"),
    ("lqg", "variant", "tustin", "must be one of 'continuous', 'discrete'"),
    ("lqg", "q_tipp", 1.0, "unknown key; allowed keys here: "),
])
def test_the_design_file_keeps_its_controller_messages(kind, key, value, allowed):
    from flexctl.design import design_from_mapping

    data = _design()
    data[kind] = {**data[kind], key: value}
    with pytest.raises(DesignError) as info:
        design_from_mapping(data, file="lqg.toml", base=LQG.parent)
    assert str(info.value).startswith(f"lqg.toml: key '{kind}.{key}': value {value!r}: {allowed}")


# -- DesignSpec ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def lqg_spec():
    return flexctl.load_design(LQG)


@pytest.mark.parametrize("change, key, fragments", [
    (dict(sample_time=0.0), "sample_time", ("value 0.0", "must be > 0")),
    (dict(sample_time=2.0), "sample_time", ("must be >= 1e-06 s and <= 1 s (a digital controller of 1 MHz to 1 Hz)",)),
    (dict(controller="pid"), "controller", ("value 'pid'", "must be one of 'lqg', 'hinf', 'mpc'")),
    (dict(name=""), "name", ("must be a non-empty name",)),
    (dict(expected="maybe"), "expected", ("must be one of 'pass', 'fail'",)),
    (dict(expected_reason=" "), "expected_reason", ("value ' '", "required with expected = 'fail': why the design "
                                                                  "is kept although it fails")),
    (dict(expected_reason=""), "expected_reason", ("value '<missing>'", "required with expected = 'fail'")),
    (dict(expected="pass"), "expected_reason", ("value \"the paper's LQG weights with a slow estimator ",
                                                "... (431 characters)", "only with expected = 'fail'")),
    (dict(torque_limit=(1.0, -0.5)), "torque_limit", ("value [1.0, -0.5]", "must be > 0")),
    (dict(torque_limit=(1.0, 0.5, 0.5)), "torque_limit",
     ("value [1.0, 0.5, 0.5]", "one value or 2 values (one per torque: tau1, tau2)")),
    (dict(torque_limit=float("nan")), "torque_limit", ("must be a non-empty list of numbers",)),
])
def test_a_bad_design_is_refused_naming_the_field(lqg_spec, change, key, fragments):
    from dataclasses import replace

    _refused(lambda: replace(lqg_spec, **change), "<DesignSpec>", key, *fragments)


@pytest.mark.parametrize("change, text", [
    (dict(arm={}), "<DesignSpec>: arm must be ArmParams, not dict"),
    (dict(reduction=None), "<DesignSpec>: reduction must be ReductionSpec, not NoneType"),
    (dict(verification={"max_step": 1e-4}), "<DesignSpec>: verification must be VerificationSettings, not dict"),
    (dict(uncertainty=3), "<DesignSpec>: uncertainty must be UncertaintySpec, not int"),
    (dict(controller_settings=flexctl.MPCSettings()),
     "<DesignSpec>: controller_settings must be LQGSettings (controller = 'lqg'), not MPCSettings"),
    (dict(controller="hinf"),
     "<DesignSpec>: controller_settings must be HinfSettings (controller = 'hinf'), not LQGSettings"),
    (dict(controller_settings={"r": (1.0, 1.0)}),
     "<DesignSpec>: controller_settings must be LQGSettings (controller = 'lqg'), not dict"),
    (dict(controller_settings=None),
     "<DesignSpec>: controller_settings must be LQGSettings (controller = 'lqg'), not NoneType"),
])
def test_a_design_of_other_records_is_a_type_error(lqg_spec, change, text):
    from dataclasses import replace

    with pytest.raises(TypeError) as info:
        replace(lqg_spec, **change)
    assert str(info.value) == text


def test_a_design_tunes_only_numeric_keys_of_its_controller_table(lqg_spec):
    """A [tune] record built in Python is checked against the design's controller table, as the
    file's loader checks a [tune] table: the key is a numeric key of that table, of its kind and size."""
    from dataclasses import replace

    from flexctl.spec import TuneParameter, TuneSpec

    robust = flexctl.load_design(ROOT / "designs" / "lqg_robust.toml")
    assert robust.tune is not None and replace(robust, tune=robust.tune).tune == robust.tune
    ok = TuneSpec(parameters=(TuneParameter("q_tip", 1e3, 1e7, "log", "float"),))
    assert replace(lqg_spec, tune=ok).tune == ok
    for prm, fragment in [
        (TuneParameter("horizon", 5, 50, "linear", "int"), "value 'horizon': a numeric key of the [lqg] table: "),
        (TuneParameter("variant", 0, 1, "linear", "float"), "value 'variant': a numeric key of the [lqg] table: "),
        (TuneParameter("r", 1.0, 1e3, "log", "list[float]", size=3),
         "value 'r': kind 'list[float]' and size 2, as lqg.r has in controller_settings (not 'list[float]', size 3)"),
        (TuneParameter("q_tip", 1e3, 1e7, "log", "int"),
         "value 'q_tip': kind 'float' and size 1, as lqg.q_tip has in controller_settings (not 'int', size 1)"),
    ]:
        _refused(lambda: replace(lqg_spec, tune=TuneSpec(parameters=(prm,))), "<DesignSpec>", "tune", fragment)


def test_a_design_takes_one_torque_limit_for_both_and_leaves_the_cross_checks_to_the_loader(lqg_spec):
    from dataclasses import replace

    from flexctl.spec import ReductionSpec

    assert replace(lqg_spec, torque_limit=np.array([0.8])).torque_limit == (0.8, 0.8)
    assert replace(lqg_spec, torque_limit=[2, 1]).torque_limit == (2.0, 1.0)
    assert replace(lqg_spec, expected="pass", expected_reason="").expected == "pass"
    # more modes than the arm's FE model has, a sample time of more than a tenth of the motion: the
    # loader's checks across the tables (and the reducer's), not the record's
    assert replace(lqg_spec, reduction=ReductionSpec(modes=500), sample_time=0.5).sample_time == 0.5


# -- ArmParams and LinkParams ------------------------------------------------------------------------

@pytest.mark.parametrize("change, key, fragments", [
    (dict(zeta=1.0), "zeta", ("value 1.0", "must lie in [0, 1) (a damping ratio below critical)")),
    (dict(zeta=-0.1), "zeta", ("must lie in [0, 1)",)),
    (dict(zeta=float("nan")), "zeta", ("value nan", "finite")),
    (dict(mass="hybrid"), "mass", ("value 'hybrid'", "must be one of 'lumped', 'consistent'")),
    (dict(payload_mass=-0.01), "payload_mass",
     ("value -0.01", "must be >= 0 kg and <= 10000 kg (a motor or payload of a table-top arm)")),
    (dict(hub_inertia=float("inf")), "hub_inertia", ("finite",)),
    (dict(rotary_inertia=0.0), "rotary_inertia", ("must be > 0",)),
    (dict(elements_per_link=0), "elements_per_link", ("value 0", "must be an integer >= 1")),
    (dict(elements_per_link=True), "elements_per_link", ("must be an integer",)),
    (dict(elements_per_link=10**6), "elements_per_link",
     ("value 1000000", "the dense eigen-analysis of 4000002 FE coordinates would need")),
    (dict(name=""), "name", ("must be a non-empty name",)),
])
def test_an_arm_changed_in_python_is_checked_by_the_arm_files_rules(arm, change, key, fragments):
    _refused(lambda: arm.with_(**change), "<ArmParams>", key, *fragments)


@pytest.mark.parametrize("change, key, fragments", [
    (dict(length=-1.0), "length", ("value -1.0", "must be > 0")),
    (dict(length=500.0), "length", ("must be >= 0.001 m and <= 100 m (a link of 1 mm to 100 m)",)),
    (dict(youngs_modulus=0.0), "youngs_modulus", ("value 0.0", "must be > 0")),
    (dict(density=float("nan")), "density", ("value nan", "finite")),
    (dict(width="0.06"), "width", ("value '0.06'", "must be a number")),
    (dict(thickness=0.1), "thickness",
     ("value 0.1", "at most a tenth of length = 0.4437 m (a slender Euler-Bernoulli beam)")),
])
def test_a_link_built_in_python_is_checked_by_the_arm_files_rules(arm, change, key, fragments):
    from dataclasses import replace

    _refused(lambda: replace(arm.link1, **change), "<LinkParams>", key, *fragments)


def test_an_arm_of_something_else_than_links_is_a_type_error(arm):
    with pytest.raises(TypeError) as info:
        flexctl.ArmParams(link1=arm.link1, link2={"length": 0.4})
    assert str(info.value) == "<ArmParams>: link2 must be LinkParams, not dict"


def test_an_arm_takes_numpy_values_as_python_numbers(arm):
    heavy = arm.with_(elements_per_link=np.int64(3), payload_mass=np.float64(0.02), zeta=0)
    assert heavy.elements_per_link == 3 and type(heavy.elements_per_link) is int
    assert type(heavy.payload_mass) is float and heavy.zeta == 0.0 and type(heavy.zeta) is float
    assert heavy.with_(elements_per_link=4, payload_mass=0.0, zeta=arm.zeta) == arm


#: an arm file's errors, byte for byte as its loader words them (the records' rules are these)
ARM_FILE_ERRORS = [
    ("link1", "length", -1.0, "key 'link1.length': value -1.0: must be > 0"),
    ("link2", "youngs_modulus", 0.0, "key 'link2.youngs_modulus': value 0.0: must be > 0"),
    ("link1", "density", float("nan"), "key 'link1.density': value nan: must be a finite number (no nan or inf)"),
    ("arm", "zeta", 1.0, "key 'arm.zeta': value 1.0: must lie in [0, 1) (a damping ratio below critical)"),
    ("arm", "mass", "hybrid", "key 'arm.mass': value 'hybrid': must be one of 'lumped', 'consistent'"),
    ("link1", "thickness", 0.2, "key 'link1.thickness': value 0.2: at most a tenth of link1.length = 0.4437 m "
                                "(a slender Euler-Bernoulli beam)"),
    ("link2", "thickness", 0.5, "key 'link2.thickness': value 0.5: at most a tenth of link2.length = 0.4437 m "
                                "(a slender Euler-Bernoulli beam)"),
    ("masses", "payload_mass", -0.01, "key 'masses.payload_mass': value -0.01: must be >= 0 kg and <= 10000 kg "
                                      "(a motor or payload of a table-top arm)"),
    ("arm", "elements_per_link", 2.5, "key 'arm.elements_per_link': value 2.5: must be an integer"),
    ("arm", "elements_per_link", 10**6, "key 'arm.elements_per_link': value 1000000: the dense eigen-analysis of "
     "4000002 FE coordinates would need an estimated 466 TiB of memory (budget 4 GiB) and an estimated 6.4e+20 "
     "floating-point operations (budget 2e+12); fewer elements per link (50 gives 202 coordinates and converged "
     "frequencies)"),
    ("arm", "name", "", "key 'arm.name': value '': must be a non-empty name"),
    ("link1", "width", True, "key 'link1.width': value True: must be a number"),
    ("arm", "rotary_inertia", 0.0, "key 'arm.rotary_inertia': value 0.0: must be > 0"),
    ("masses", "hub_inertia", 1e4, "key 'masses.hub_inertia': value 10000.0: must be >= 0 kg m^2 and <= 1000 kg m^2 "
                                   "(a motor or payload of a table-top arm)"),
    ("link1", "colour", 1, "key 'link1.colour': value 1: unknown key; allowed keys here: density, length, thickness, "
                           "width, youngs_modulus"),
]


@pytest.mark.parametrize("table, key, value, text", ARM_FILE_ERRORS, ids=[f"{t}.{k}" for t, k, _, _ in ARM_FILE_ERRORS])
def test_the_arm_file_keeps_its_messages(table, key, value, text):
    from flexctl._validate import load_toml
    from flexctl.params import arm_from_mapping

    data = load_toml(SEED)
    data.setdefault(table, {})[key] = value
    with pytest.raises(DesignError) as info:
        arm_from_mapping(data, file="seed_arm.toml")
    assert str(info.value) == f"seed_arm.toml: {text}"


def test_the_arm_file_and_the_records_share_their_rules():
    from dataclasses import fields

    from flexctl.params import ARM_SCHEMA, LINK_SCHEMA, MASSES_SCHEMA, ArmParams, LinkParams

    assert set(LINK_SCHEMA) == {f.name for f in fields(LinkParams)}
    assert set(ARM_SCHEMA) | set(MASSES_SCHEMA) == {f.name for f in fields(ArmParams)} - {"link1", "link2", "source"}


# -- torque limits of the entry points ---------------------------------------------------------------

def test_one_torque_limit_stands_for_both_joints_as_in_the_design_file(loop):
    red, K, ref = loop
    one = flexctl.verify(K, red.system, ref, (0.05,), name="reduced")
    two = flexctl.verify(K, red.system, ref, (0.05, 0.05), name="reduced")
    assert np.array_equal(one.series.tau, two.series.tau) and np.max(np.abs(one.series.tau)) == pytest.approx(0.05)
    _refused(lambda: flexctl.verify(K, red.system, ref, np.array([1.0, 0.5, 0.5])), "<input>", "torque_limit",
             "value [1.0, 0.5, 0.5]", "one value or 2 values (one per torque: tau1, tau2)")
