"""The orchestrator's model cache: a caller's ModelCache keeps each arm's modal model; without
one every call computes its own."""
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexctl.params import load_arm
from flexctl.pipeline import ModelCache, modal_for
from flexctl.plant import build_fe_model, modal_analysis

ROOT = Path(__file__).resolve().parents[1]


def test_a_cache_keeps_one_model_per_arm_and_none_computes_afresh():
    arm = load_arm(ROOT / "designs" / "seed_arm.toml")
    direct = modal_analysis(build_fe_model(arm))
    fresh = modal_for(arm)
    assert fresh is not modal_for(arm, None)                    # no cache: a model of its own each call
    np.testing.assert_array_equal(fresh.omega, direct.omega)
    np.testing.assert_array_equal(fresh.Phi, direct.Phi)
    cache = ModelCache(maxsize=1)
    kept = modal_for(arm, cache)
    assert kept is modal_for(arm, cache) and len(cache) == 1
    np.testing.assert_array_equal(kept.Phi, direct.Phi)
    heavier = modal_for(replace(arm, payload_mass=arm.payload_mass + 0.02), cache)
    assert heavier.frequencies_hz[heavier.n_rigid] < kept.frequencies_hz[kept.n_rigid]   # a tip mass lowers mode 1
    assert len(cache) == 1 and modal_for(arm, cache) is not kept     # maxsize 1: the first arm was dropped
