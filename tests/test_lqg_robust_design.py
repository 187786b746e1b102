"""The LQG's quasi-static feed-forward prefilter (``[lqg] feedforward_prefilter``) and designs/lqg_robust.toml.

The feed-forward bends the links; without the prefilter the LQG's error ``r - y`` holds that bending, and a
filter whose rigid-body estimate follows the encoders reads it as a rigid-body error.  With
``feedforward_prefilter = "quasi_static"`` the LQG runs on ``r + C_ff tau_ff - y`` (the H-infinity design's
prefilter): the quasi-static bending of the feed-forward is no error, and the loop is the LQG's own.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexctl.api import lqg, reduce_model
from flexctl.design import load_design
from flexctl.exceptions import DesignError
from flexctl.pipeline import ModelCache, synthesize, verify_design
from flexctl.settings import LQGSettings
from flexctl.synthesis.hinf import quasi_static_compliance
from flexctl.verification.harness import linear_form

ROOT = Path(__file__).resolve().parents[1]
MEAS = ("theta1", "alpha", "tip_deflection")
DT = 1e-3
SETTINGS = LQGSettings(q_joint=(300.0, 300.0), q_joint_rate=(0.0, 0.0), q_tip=6e4, q_tip_deflection=0.0,
                       r=(400.0, 400.0), rolloff_hz=8.0, process_noise=(1e-6, 1e-6), process_noise_states=0.0,
                       feedforward_disturbance=1.0, feedforward_bandwidth_hz=0.1, measurement_noise=(8.0, 8.0, 20.0))


@pytest.fixture(scope="module")
def design(seed_modal):
    return reduce_model(seed_modal, n_modes=6, measure=False).system


def test_the_prefilter_is_off_by_default():
    assert LQGSettings().feedforward_prefilter == "none"
    spec = load_design(ROOT / "designs" / "lqg.toml")
    ctrl = synthesize(spec, cache=ModelCache())
    assert ctrl.lti is not None and ctrl.factory is None and "feedforward_prefilter" not in ctrl.info


def test_the_quasi_static_bending_of_the_feedforward_is_no_error(design, seed_modal):
    """Measurements that are exactly the quasi-static bending of the feed-forward give no correction
    with the prefilter (u = 0 to the bit: e = 0), and a correction without it."""
    C_ff = quasi_static_compliance(seed_modal, MEAS)
    plain = lqg(design, MEAS, SETTINGS, DT).runtime()
    pre = lqg(design, MEAS, SETTINGS.replace(feedforward_prefilter="quasi_static"), DT, modal=seed_modal).runtime()
    tau = np.array([[0.02, 0.006]])                         # N m: the seed arm's feed-forward mid-move
    u_plain, u_pre = [], []
    for rt, out in ((plain, u_plain), (pre, u_pre)):
        rt.reset()
        for _ in range(50):
            rt.set_feedforward(tau)
            out.append(rt.step(C_ff @ tau[0], np.zeros(3)))
    assert np.array_equal(np.array(u_pre), np.zeros((50, 2)))
    assert np.max(np.abs(np.array(u_plain))) > 1e-4                     # N m


def test_the_prefilter_leaves_the_loop_unchanged(design, seed_modal):
    plain = lqg(design, MEAS, SETTINGS, DT)
    pre = lqg(design, MEAS, SETTINGS.replace(feedforward_prefilter="quasi_static"), DT, modal=seed_modal)
    assert pre.lti is None and pre.info["feedforward_prefilter"] == "quasi_static"
    lin = linear_form(pre).lti
    for a, b in zip((lin.A, lin.B, lin.C, lin.D), (plain.lti.A, plain.lti.B, plain.lti.C, plain.lti.D)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.array_equal(pre.info["feedforward_compliance"], quasi_static_compliance(seed_modal, MEAS))
    # the full linear plant's fast loop and the export read the same LTI loop and the prefilter's C_ff
    from flexctl.export._systems import controller_form
    from flexctl.verification.loop import lifted_form

    Kd, C_ff = lifted_form(pre)
    Kx, form, Cx = controller_form(pre)
    assert form == "lti+prefilter" and np.array_equal(C_ff, Cx) and np.array_equal(C_ff, pre.info["feedforward_compliance"])
    for sys in (Kd, Kx):
        for a, b in zip((sys.A, sys.B, sys.C, sys.D), (plain.discrete().A, plain.discrete().B, plain.discrete().C,
                                                       plain.discrete().D)):
            assert np.array_equal(np.asarray(a), np.asarray(b))


def test_the_api_asks_for_the_modal_model(design):
    with pytest.raises(ValueError, match=r"^lqg: settings.feedforward_prefilter = 'quasi_static' needs modal="):
        lqg(design, MEAS, SETTINGS.replace(feedforward_prefilter="quasi_static"), DT)


def test_a_bad_prefilter_is_one_line():
    with pytest.raises(DesignError) as err:
        LQGSettings.from_mapping({"feedforward_prefilter": "static"}, file="x.toml")
    assert str(err.value) == ("x.toml: key 'lqg.feedforward_prefilter': value 'static': "
                              "must be one of 'quasi_static', 'none'")


@pytest.mark.slow
def test_lqg_robust_positions_the_nonlinear_arm():
    """The tuned design on the nominal arm's exact nonlinear plant: the tip ends within the requirement."""
    spec = load_design(ROOT / "designs" / "lqg_robust.toml")
    assert spec.controller_settings["feedforward_prefilter"] == "quasi_static"
    cache = ModelCache()
    res = verify_design(spec, synthesize(spec, cache=cache), ("nonlinear",), cache=cache)["nonlinear"]
    checks = {c["name"]: c for c in res.checks}
    assert checks["final_tip_error_mm"]["value"] < spec.requirements.final_tip_error_mm
    assert checks["settling_time"]["passed"] and res.passed


@pytest.mark.slow
def test_lqg_robust_positions_the_50g_nonlinear_arm():
    """With 50 g and both links' E -15 % (zeta = 0.005) the move leaves the exact nonlinear arm
    rotated as a whole: measuring the tip position, with a joint-1 estimate that follows, the loop
    brings the tip within the requirement (with the tip deflection measured it ends 3.4 mm off)."""
    from flexctl.tune.problem import _reduced, build_problem
    from flexctl.verification.scenarios import verify_scenario

    spec = load_design(ROOT / "designs" / "lqg_robust.toml")
    assert spec.measurements.outputs[2] == "tip"
    problem = build_problem(spec)
    scenario = next(sc for sc in problem.scenarios if sc.index == 9)
    assert scenario.values == {"payload_mass": 0.05, "link1_E_pct": -15.0, "link2_E_pct": -15.0, "zeta": 0.005}
    ctrl = synthesize(spec, _reduced(problem))
    run = verify_scenario(spec, ctrl, scenario, ("nonlinear",), reduced=_reduced(problem), keep_series=False,
                          modal_of=problem.models.modal)
    checks = {c["name"]: c for c in run.checks("nonlinear")}
    assert checks["final_tip_error_mm"]["value"] < 0.5 * spec.requirements.final_tip_error_mm
    assert all(c["passed"] for c in checks.values()), checks


def test_the_margins_of_a_prefiltered_lqg_are_its_loops_and_say_so():
    """The robustness comparison of the seed LQG run with the prefilter: the same margins as without it
    (the prefilter is outside the loop), and the note names the prefilter (not an MPC's unconstrained
    equivalent)."""
    from flexctl.pipeline import modal_for, reduce_for
    from flexctl.synthesis.hinf import with_feedforward_prefilter
    from flexctl.verification.robustness import compare_robustness

    spec = load_design(ROOT / "designs" / "lqg.toml")
    cache = ModelCache()
    red, modal = reduce_for(spec, cache), modal_for(spec.arm, cache)
    plain = synthesize(spec, red, cache)
    pre = with_feedforward_prefilter(plain, modal)
    a, b = compare_robustness(spec, plain, red, modal), compare_robustness(spec, pre, red, modal)
    assert a.notes == ()
    assert b.notes == ("feedback part: factory.linear_equivalent (the feed-forward prefilter is outside the loop)",)
    assert (b.full.spectral_radius, b.full.mimo_margin) == (a.full.spectral_radius, a.full.mimo_margin)
    from flexctl.report.sections.verification import linear_form_note
    assert linear_form_note(pre).startswith("Closed-loop eigenvalues and damping are those of the LQG controller alone")
