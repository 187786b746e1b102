"""The spillover example: designs/_lqg_spillover.toml is stable and well damped on the design
model and destabilizes the full plant; the harness names the modes and stops cleanly."""
from pathlib import Path

import numpy as np
import pytest

from flexctl.design import load_design
from flexctl.pipeline import reduce_for, synthesize, verify_design
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def results():
    spec = load_design(ROOT / "designs" / "_lqg_spillover.toml")
    red = reduce_for(spec, CACHE)
    return spec, verify_design(spec, synthesize(spec, red, CACHE), ("reduced", "linear"), reduced=red, cache=CACHE)


def test_spillover_is_stable_and_damped_on_reduced(results):
    """On its design model the loop is stable, well damped and within its torque limits (its slow
    positioning misses the 2 mm band there too); the full plant is where it breaks."""
    _, res = results
    r = res["reduced"]
    checks = {c["name"]: c for c in r.checks}
    for name in ("no_divergence", "closed_loop_stable", "residual_vibration_mm", "min_damping", "max_torque_fraction"):
        assert checks[name]["passed"], checks[name]
    assert r.metrics["closed_loop"]["stable"]


def test_spillover_fails_on_full_linear_and_names_truncated_modes(results):
    spec, res = results
    r = res["linear"]
    assert not r.passed and r.diverged
    assert "divergence_tip" in r.reason
    # stopped cleanly: finite, shorter series
    assert r.t.shape[0] < round(spec.maneuver.t_final / spec.sample_time)
    for a in (r.tip_deflection, r.tip, r.theta, r.tau, r.tau_fb):
        assert np.all(np.isfinite(a))
    cl = r.metrics["closed_loop"]
    assert not cl["stable"] and cl["unstable"]
    kept = spec.reduction.modes
    # the unstable modes are truncated ones (index >= kept), named in the check's note
    assert all(u["plant_mode"] >= kept for u in cl["unstable"][:2])
    stab = next(c for c in r.checks if c["name"] == "closed_loop_stable")
    assert not stab["passed"] and "plant mode" in stab["note"]
    json_ready = r.summary()
    assert json_ready["diverged"] is True
