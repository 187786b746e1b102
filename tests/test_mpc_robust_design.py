"""designs/mpc_robust.toml on the uncertainty set's binding scenario: the filter's state noise damps the
payload's modes.

A 50 g payload lowers the arm's first two flexible modes from 8.2 and 14.2 Hz to 6.7-7.8 and 10.4-12.1 Hz.
A filter that trusts the nominal design model (``state_noise = 0``) estimates the nominal modes, not the
plant's, and the payload's first mode keeps almost its structural damping: on the full linear plant of the
scenario with 50 g, link 1 E -15 %, link 2 E +15 %, zeta = 0.001 the tip rings 2-3 mm in the residual window.
The tuned design's state noise lets the estimate follow the measured flexible motion.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from flexctl.design import load_design
from flexctl.pipeline import ModelCache, reduce_for, synthesize
from flexctl.tune.problem import candidate_spec
from flexctl.uncertainty import scenario_set
from flexctl.verification.scenarios import verify_scenario

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]

#: the scenario the tuned design's residual vibration binds on
BINDING = {"payload_mass": 0.05, "link1_E_pct": -15.0, "link2_E_pct": 15.0, "zeta": 0.001}


@pytest.fixture(scope="module")
def binding():
    spec = load_design(ROOT / "designs" / "mpc_robust.toml")
    red = reduce_for(spec, CACHE)
    sc = next(s for s in scenario_set(spec.uncertainty) if s.values == BINDING)
    return spec, red, sc


def _tuner_reported(spec, sc) -> float:
    """The residual vibration (mm) the tuner wrote into the design's reason for its binding scenario."""
    m = re.search(r"residual_vibration_mm = ([0-9.]+) mm \(limit [0-9.]+\) on scenario (\d+) ", spec.expected_reason)
    assert m is not None and int(m.group(2)) == sc.index, spec.expected_reason
    return float(m.group(1))


def _linear_checks(spec, red, sc):
    ctl = synthesize(spec, red, CACHE)
    run = verify_scenario(spec, ctl, sc, ("linear",), reduced=red, keep_series=False, modal_of=CACHE.modal)
    return run.spectral_radius, {c["name"]: c["value"] for c in run.checks("linear")}


def test_the_tuned_filter_damps_the_payload_modes(binding):
    spec, red, sc = binding
    assert spec.controller_settings["state_noise"] > 0
    rho, v = _linear_checks(spec, red, sc)
    assert rho < 1.0
    assert v["residual_vibration_mm"] == pytest.approx(_tuner_reported(spec, sc), rel=1e-2)   # the file round-trips
    assert v["final_tip_error_mm"] < spec.requirements.final_tip_error_mm
    assert v["settling_time"] < spec.requirements.settling_time


def test_without_state_noise_the_payload_mode_rings(binding):
    spec, red, sc = binding
    rho, v = _linear_checks(candidate_spec(spec, {"state_noise": 0.0}), red, sc)
    assert rho < 1.0
    assert v["residual_vibration_mm"] > 2.0
