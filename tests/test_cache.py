"""On-disk cache: keys follow the inputs exactly, entries are reused, --no-cache bypasses."""
import pickle

import numpy as np
import pytest

from flexctl.report.cache import Cache, canonical, input_hash
from flexctl.report.stages import STAGES


def test_key_changes_with_every_parameter(seed_arm):
    base = input_hash("plant", seed_arm)
    assert input_hash("plant", seed_arm) == base                      # stable
    assert input_hash("convergence", seed_arm) != base                # stage is part of the key
    assert input_hash("plant", seed_arm.with_(zeta=0.003)) != base
    assert input_hash("plant", seed_arm.with_(payload_mass=0.02)) != base
    link = seed_arm.link2
    from dataclasses import replace
    assert input_hash("plant", seed_arm.with_(link2=replace(link, thickness=link.thickness * (1 + 1e-12)))) != base
    # the file the arm was read from is a label, not an input
    assert input_hash("plant", seed_arm.with_(source="elsewhere.toml")) == base


def test_canonical_is_exact_and_order_free():
    assert canonical({"b": 1, "a": 0.1}) == canonical({"a": 0.1, "b": 1})
    assert canonical(0.1) != canonical(float(np.nextafter(0.1, 1.0)))   # one ulp apart
    a = np.arange(6.0).reshape(2, 3)
    assert canonical(a) != canonical(a.T.copy())
    a, b = object(), object()
    assert canonical(a) != canonical(b)          # unknown objects: by repr (address), never a wrong hit


def test_get_or_compute_hits_and_bypass(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(3.0)}

    c = Cache(tmp_path / "c")
    v1, hit1 = c.get_or_compute("stage", (1, 2.5), compute)
    v2, hit2 = c.get_or_compute("stage", (1, 2.5), compute)
    assert (hit1, hit2) == (False, True) and len(calls) == 1
    np.testing.assert_array_equal(v1["x"], v2["x"])
    _, hit3 = c.get_or_compute("stage", (1, 2.5000001), compute)
    assert not hit3 and len(calls) == 2
    off = Cache(tmp_path / "off", enabled=False)
    off.get_or_compute("stage", (1, 2.5), compute)
    off.get_or_compute("stage", (1, 2.5), compute)
    assert len(calls) == 4 and not (tmp_path / "off").exists()


def test_corrupt_entry_is_recomputed(tmp_path):
    c = Cache(tmp_path)
    c.get_or_compute("s", 1, lambda: 41)
    (entry,) = list((tmp_path / "s").glob("*.pkl"))
    entry.write_bytes(b"not a pickle")
    v, hit = c.get_or_compute("s", 1, lambda: 42)
    assert (v, hit) == (42, False)
    assert pickle.loads(entry.read_bytes()) == 42


def test_unpicklable_value_is_not_cached(tmp_path):
    c = Cache(tmp_path)
    v, hit = c.get_or_compute("s", 1, lambda: (lambda: 0))
    assert callable(v) and not hit
    assert not list(tmp_path.rglob("*.pkl"))


def test_statespace_results_are_cached_exactly(tmp_path):
    import control

    sys = control.ss([[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]], [[0]], inputs=["tau1"], outputs=["tip"],
                     states=["z", "dz"], name="plant")
    c = Cache(tmp_path)
    c.get_or_compute("s", 1, lambda: {"system": sys, "dt": control.c2d(sys, 0.01)})
    got, hit = c.get_or_compute("s", 1, lambda: None)
    assert hit
    for a, b in ((got["system"], sys), (got["dt"], control.c2d(sys, 0.01))):
        for m in "ABCD":
            np.testing.assert_array_equal(getattr(a, m), getattr(b, m))
        assert a.dt == b.dt and a.input_labels == b.input_labels and a.state_labels == b.state_labels


def test_code_closure_follows_imports_and_module_names():
    from flexctl.report.cache import module_closure

    conv = module_closure(["flexctl.plant.convergence"])
    assert {"flexctl.plant.fe", "flexctl.plant.modal", "flexctl.params", "flexctl.plant"} <= set(conv)
    assert not any(m.startswith(("flexctl.synthesis", "flexctl.reduction", "flexctl.report")) for m in conv)
    design = set(module_closure(["flexctl.pipeline"]))
    # loaded by controller kind, lazily inside functions
    assert {"flexctl.synthesis.hinf", "flexctl.synthesis.mpc_qp", "flexctl.reduction._reduce"} <= design
    assert module_closure(["flexctl.no_such_module"]) == ()


def _copy_package(tmp_path, monkeypatch):
    """A copy of the flexctl sources for the fingerprint to read (the real tree is not edited)."""
    import shutil

    from flexctl.report import cache

    root = tmp_path / "flexctl"
    shutil.copytree(cache._ROOT, root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(cache, "_ROOT", root)
    cache._direct_dependencies.cache_clear()
    cache._lazy_exports.cache_clear()
    cache._closure_digest.cache_clear()
    monkeypatch.setattr(cache, "_closure_digest", cache._closure_digest.__wrapped__)
    return root, cache


def test_code_fingerprint_changes_with_the_code_that_computes_the_stage(tmp_path, monkeypatch):
    root, cache = _copy_package(tmp_path, monkeypatch)
    try:
        conv = cache.code_fingerprint("flexctl.plant.convergence")
        synth = cache.code_fingerprint("flexctl.pipeline")
        (root / "synthesis" / "hinf.py").write_text((root / "synthesis" / "hinf.py").read_text() + "\n# edit\n")
        assert cache.code_fingerprint("flexctl.plant.convergence") == conv      # not a dependency
        assert cache.code_fingerprint("flexctl.pipeline") != synth              # imported by the dispatch
        (root / "plant" / "modal.py").write_text((root / "plant" / "modal.py").read_text() + "\n# edit\n")
        assert cache.code_fingerprint("flexctl.plant.convergence") != conv      # imported by it
        k = cache.input_hash("convergence", (1, 2), "flexctl.plant.convergence")
        assert k == cache.input_hash("convergence", (1, 2), "flexctl.plant.convergence") != \
            cache.input_hash("convergence", (1, 3), "flexctl.plant.convergence")
    finally:
        cache._direct_dependencies.cache_clear()
        cache._lazy_exports.cache_clear()


def test_closure_follows_names_a_package_loads_on_first_use():
    """``from .sections import section_plant`` loads sections/plant.py through the package's
    lazy exports: the renderer is part of the stage's code."""
    from flexctl.report.cache import _lazy_exports, module_closure

    assert _lazy_exports("flexctl.report.sections")["section_plant"] == "flexctl.report.sections.plant"
    assert _lazy_exports("flexctl.report")["Progress"] == "flexctl._progress"        # "._progress": one level up
    assert _lazy_exports("flexctl.plant")["modal_analysis"] == "flexctl.plant.modal"   # a dict.fromkeys-free entry
    assert _lazy_exports("flexctl")["LQGSettings"] == "flexctl.settings"            # a **dict.fromkeys spread
    closure = set(module_closure(["flexctl.report.stages"]))
    assert {"flexctl.report.sections.plant", "flexctl.report.sections.convergence"} <= closure
    # ``from ... import verification`` uses the package's names unseen: every module they load
    assert {"flexctl.verification.reference", "flexctl.verification.modes"} <= \
        set(module_closure(["flexctl.report.sections.verification"]))
    # the root package's docstring ("import flexctl") does not make it load its own exports
    assert "flexctl.api" not in module_closure(["flexctl.plant.convergence"])


def test_function_fingerprint_holds_the_code_it_can_run_only(tmp_path, monkeypatch):
    root, cache = _copy_package(tmp_path, monkeypatch)
    try:
        from flexctl.report import stages

        def keys():
            return {st.key: cache.code_fingerprint(st.run) for st in stages.STAGES}

        base = keys()
        assert len(set(base.values())) == len(base)                 # every stage has its own code
        sec = root / "report" / "sections" / "plant.py"
        sec.write_text(sec.read_text() + "\n# edit\n")            # the plant section's renderer
        after = keys()
        assert {k for k in base if base[k] != after[k]} == {"plant"}
        st = root / "report" / "stages.py"
        text = st.read_text()
        assert '"hsv": "Hankel singular values' in text
        st.write_text(text.replace('"hsv": "Hankel singular values', '"hsv": "Hankel singular values:', 1))
        again = keys()                                             # a value only the reduction stage names
        assert {k for k in after if after[k] != again[k]} == {"reduction"}
        st.write_text(st.read_text().replace("class Context:", "class Context:  # shared", 1))
        shared = keys()                                            # a class every stage can use
        assert all(shared[k] != again[k] for k in again)
    finally:
        cache._direct_dependencies.cache_clear()
        cache._lazy_exports.cache_clear()


class _Stop(Exception):
    pass


def _stage_keys(design_path) -> dict[str, str]:
    """The cache key every stage of a design asks for (each stage stops before computing)."""
    from flexctl.report import stages
    from flexctl.report.cache import Cache, input_hash
    from flexctl.report.designs import resolve_inputs

    (inp,) = resolve_inputs([design_path])
    keys: dict[str, str] = {}

    class Recorder(Cache):
        def get_or_compute(self, stage, inputs, compute, code=None, keep=None):
            keys[stage] = input_hash(stage, inputs, code)
            raise _Stop

    ctx = stages.Context(inp, Recorder(enabled=False))
    ctx.results["reduction"] = object()           # the design model the synthesis stage reads
    for st in stages.STAGES:
        try:                                      # the whole stage's key (result and sections)
            stages.run_stage(ctx, st)
        except _Stop:
            pass
        if st.key in ("plant", "convergence", "reduction", "synthesis"):
            try:                                  # the key of the result it computes
                st.run(ctx)
            except _Stop:
                pass
    return keys


def _design_copy(tmp_path):
    import shutil
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "designs"
    d = tmp_path / "designs"
    d.mkdir(parents=True)
    for name in ("seed_arm.toml", "payload_arm.toml", "lqg.toml", "hinf_payload.toml"):
        shutil.copy(src / name, d / name)
    return d


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_a_weight_change_invalidates_only_that_designs_synthesis_onward(tmp_path):
    d = _design_copy(tmp_path)
    base, other = _stage_keys(d / "lqg.toml"), _stage_keys(d / "hinf_payload.toml")
    assert set(base) == {"plant", "convergence", "reduction", "synthesis", *(f"stage-{st.key}" for st in STAGES)}
    _edit(d / "lqg.toml", "q_tip = 1e5", "q_tip = 2e5")
    edited = _stage_keys(d / "lqg.toml")
    # the controller and every stage that reads it; the plant, mesh study and design model are kept
    assert {k for k in base if base[k] != edited[k]} == {"synthesis", "stage-synthesis", "stage-verification",
                                                          "stage-scenarios", "stage-stress", "stage-export"}
    assert _stage_keys(d / "hinf_payload.toml") == other          # another design: nothing


def test_an_arm_change_invalidates_what_depends_on_that_arm_only(tmp_path):
    d = _design_copy(tmp_path)
    a, pa = _stage_keys(d / "lqg.toml"), _stage_keys(d / "hinf_payload.toml")
    _edit(d / "seed_arm.toml", "zeta = 0.002", "zeta = 0.003")
    b, pb = _stage_keys(d / "lqg.toml"), _stage_keys(d / "hinf_payload.toml")
    assert all(a[k] != b[k] for k in a)                       # every stage of a seed-arm design
    assert pa == pb                                           # a design on another arm file: nothing
