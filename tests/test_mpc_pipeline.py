"""MPC designs through the verification harness (slow: full linear plant, 404 states).

The harness passes the feed-forward preview itself (``set_feedforward(ref.tau_ff[k:])`` before
each step, docs/CONTRACTS.md, MPC section); the factory below only records the runtimes it makes,
so a test can read their solver statistics.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


def _setup(name):
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.verification.reference import build_reference

    spec = load_design(ROOT / "designs" / name)
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    ref = build_reference(spec)
    runtimes = []

    def factory():
        rt = ctrl.factory()
        runtimes.append(rt)
        return rt

    return spec, red, ctrl, ref, dataclasses.replace(ctrl, factory=factory), runtimes


@pytest.mark.slow
def test_default_mpc_is_stable_on_the_full_linear_plant_and_holds_the_limits():
    from flexctl.pipeline import modal_for
    from flexctl.plant.modal import full_plant
    from flexctl.verification.harness import verify
    from flexctl.verification.modes import closed_loop_modes

    spec, red, ctrl, ref, wrapped, runtimes = _setup("mpc.toml")
    assert ctrl.dt == spec.sample_time and ctrl.info["horizon"] == spec.controller_settings["horizon"]
    assert red.system.nstates == 2 * spec.reduction.modes
    lin = dataclasses.replace(ctrl, lti=ctrl.factory.linear_equivalent, factory=None)
    modes = closed_loop_modes(lin, full_plant(modal_for(spec.arm, CACHE), ctrl.measurements))
    assert modes.stable and modes.min_damping >= spec.requirements.min_damping    # 404-state plant
    res = verify(spec, wrapped, "linear", reduced=red, modal=modal_for(spec.arm, CACHE), reference=ref)
    assert not res.diverged, res.reason
    cmd = np.abs(res.tau_ff + res.tau_fb)
    assert np.all(cmd <= np.asarray(spec.torque_limit) + 1e-12)                    # never saturated
    st = runtimes[0].statistics()              # the linear-plant run (verify then runs the reduced baseline)
    assert st["failures"] == 0 and st["steps"] == ref.n
    assert st["solve_time"]["median_s"] > 0


@pytest.mark.slow
def test_aggressive_maneuver_mpc_holds_the_limits_its_linear_equivalent_saturates():
    from flexctl.pipeline import modal_for
    from flexctl.verification.harness import verify

    spec, red, ctrl, ref, wrapped, runtimes = _setup("mpc_aggressive.toml")
    lim = np.asarray(spec.torque_limit)
    assert np.max(np.abs(ref.tau_ff) / lim) > 0.9                   # the feed-forward nearly uses the limits
    res = verify(spec, wrapped, "linear", reduced=red, modal=modal_for(spec.arm, CACHE), reference=ref)
    assert not res.diverged, res.reason
    assert np.all(np.abs(res.tau_ff + res.tau_fb) <= lim + 1e-12)
    # the default LQG design (designs/lqg.toml) on the same maneuver and limits commands more than
    # the limits (the harness saturates it)
    import tomllib

    from flexctl.design import design_from_mapping
    from flexctl.pipeline import reduce_for, synthesize

    lqg = tomllib.loads((ROOT / "designs" / "lqg.toml").read_text())
    agg = tomllib.loads((ROOT / "designs" / "mpc_aggressive.toml").read_text())
    lqg["maneuver"], lqg["limits"] = agg["maneuver"], agg["limits"]
    lspec = design_from_mapping(lqg, file="lqg_aggressive", base=ROOT / "designs")
    res_lqg = verify(lspec, synthesize(lspec, cache=CACHE), "reduced", reduced=reduce_for(lspec, CACHE))
    assert np.max(np.abs(res_lqg.tau_ff + res_lqg.tau_fb) / lim) > 1.0


def _check_mpc_on(plants):
    # the harness itself passes the feed-forward preview (runtime.set_feedforward before each step)
    from flexctl.design import load_design
    from flexctl.pipeline import synthesize, verify_design

    spec = load_design(ROOT / "designs" / "mpc.toml")
    res = verify_design(spec, synthesize(spec, cache=CACHE), plants, cache=CACHE)
    for plant, r in res.items():
        failed = [(c["name"], c["value"]) for c in r.checks if not c["passed"]]
        assert r.passed, (plant, failed)
        stats = r.metrics["controller"]
        assert stats["failures"] == 0 and stats["steps"] == r.t.size
        assert 1e3 * r.metrics["residual_vibration_m"] <= spec.requirements.residual_vibration_mm


@pytest.mark.slow
def test_default_mpc_passes_every_requirement_on_the_reduced_and_full_linear_plants():
    _check_mpc_on(("reduced", "linear"))


def test_default_mpc_fails_on_the_nonlinear_plant_as_it_declares(golden_designs):
    """The design, not the plant: on the exact nonlinear plant the rigid feed-forward leaves joint 2
    turning after the move (geometric nonlinearity; the linear plant's rigid modes stop), the encoders
    measure it, but the MPC's slow estimator (process noise 1e-12) hardly answers a joint-angle error
    on any plant: alpha ends 0.247 rad off with feedback near 1e-4 N m, residual vibration 5.22 mm,
    final tip error 57.3 mm (docs/theory/corotational.md).  The exact plant's run is the design's
    golden entry, which tests/test_golden.py recomputes; designs/mpc.toml declares the failure."""
    from flexctl.design import load_design

    spec = load_design(ROOT / "designs" / "mpc.toml")
    assert spec.expected == "fail"
    r = golden_designs["mpc.toml"]["nonlinear"]
    failed = {c["name"]: c["value"] for c in r["checks"] if not c["passed"]}
    assert not r["diverged"] and set(failed) == {"residual_vibration_mm", "settling_time", "final_tip_error_mm"}
    assert failed["final_tip_error_mm"] > 50.0 and failed["residual_vibration_mm"] > 5.0
    assert abs(r["metrics"]["joint_error_final_rad"][1]) > 0.2
    stats = r["metrics"]["controller"]
    assert stats["failures"] == 0 and stats["steps"] == r["metrics"]["samples"]
