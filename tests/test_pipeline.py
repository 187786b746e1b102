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


def test_a_model_built_elsewhere_is_kept_and_held_models_are_read_without_building():
    """keep() holds a model as the one modal()/nonlinear() returns for that arm; kept() returns it
    (None before, and for another arm or kind) and builds nothing; the least recently used one of
    keep() and modal() alike is dropped beyond maxsize; an unknown kind is refused."""
    import pytest

    arm = load_arm(ROOT / "designs" / "seed_arm.toml").with_(elements_per_link=4)
    other = replace(arm, payload_mass=arm.payload_mass + 0.02)
    built = ModelCache().modal(arm)
    cache = ModelCache(maxsize=2)
    assert cache.kept("modal", arm) is None and len(cache) == 0
    cache.keep("modal", arm, built)
    assert cache.kept("modal", arm) is built and cache.modal(arm) is built
    assert cache.kept("nonlinear", arm) is None and cache.kept("modal", other) is None and len(cache) == 1
    cache.modal(other)
    cache.keep("modal", arm, built)                 # arm is now the most recently used
    cache.modal(replace(arm, zeta=0.004))
    assert cache.kept("modal", other) is None and cache.kept("modal", arm) is built and len(cache) == 2
    plant = ModelCache().nonlinear(arm)
    cache.keep("nonlinear", arm, plant)
    assert cache.nonlinear(arm) is plant and cache.kept("nonlinear", arm) is plant
    with pytest.raises(ValueError, match="kind"):
        cache.kept("linear", arm)
