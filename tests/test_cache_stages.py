"""A whole stage (result and sections) from the cache: what a warm re-run reads instead of
drawing every figure again; and what is not kept."""
from __future__ import annotations

from pathlib import Path

from flexctl.report import stages
from flexctl.report._section import Figure, Section
from flexctl.report.cache import Cache
from flexctl.report.designs import ReportInput

SEED = Path(__file__).resolve().parents[1] / "designs" / "seed_arm.toml"

CALLS: list[str] = []
STATUS = {"value": "ok"}


def _stage_run(ctx):
    CALLS.append(ctx.inp.name)
    sec = Section("probe", "Probe", STATUS["value"], (Figure("f", b"\x89PNG fake", "a figure"),), {"n": 1})
    return {"zeta": ctx.inp.arm.zeta}, [sec]


PROBE = stages.Stage("probe", "Probe", _stage_run)
PROBES = (PROBE,)           # a module-level table of stages (its functions print their address)


def _ctx(cache, arm, name="seed"):
    return stages.Context(ReportInput(SEED, name, arm), cache)


def test_stage_output_is_read_back_without_running_the_stage(tmp_path, seed_arm):
    CALLS.clear()
    STATUS["value"] = "ok"
    cache = Cache(tmp_path)
    first = stages.run_stage(_ctx(cache, seed_arm), PROBE)
    ctx = _ctx(cache, seed_arm)
    again = stages.run_stage(ctx, PROBE)
    assert CALLS == ["seed"]                                   # the second run did not draw anything
    assert "probe" in ctx.results["_hits"]
    assert again[0] == first[0] and again[1][0].figures[0].data() == b"\x89PNG fake"
    stages.run_stage(_ctx(cache, seed_arm.with_(zeta=0.003)), PROBE)       # another input: computed
    stages.run_stage(_ctx(cache, seed_arm, name="renamed"), PROBE)         # the page shows the name
    assert CALLS == ["seed", "seed", "renamed"]


def test_stage_settings_are_part_of_the_key(tmp_path, seed_arm, monkeypatch):
    CALLS.clear()
    STATUS["value"] = "ok"
    cache = Cache(tmp_path)
    stages.run_stage(_ctx(cache, seed_arm), PROBE)
    monkeypatch.setattr(__import__(__name__), "PROBE_MESHES", (2, 3), raising=False)
    stages.run_stage(_ctx(cache, seed_arm), PROBE)
    assert CALLS == ["seed", "seed"]


def test_failed_sections_are_not_kept(tmp_path, seed_arm):
    CALLS.clear()
    STATUS["value"] = "error"
    cache = Cache(tmp_path)
    try:
        stages.run_stage(_ctx(cache, seed_arm), PROBE)
        stages.run_stage(_ctx(cache, seed_arm), PROBE)
    finally:
        STATUS["value"] = "ok"
    assert CALLS == ["seed", "seed"]


def test_stage_keys_are_the_same_in_every_process():
    """No setting of the stage modules enters the key by an address (a new key every run)."""
    from flexctl.report.cache import canonical

    for st in (*stages.STAGES, PROBE):
        text = canonical(stages._module_settings(st.run))
        assert " at 0x" not in text and "object at" not in text
    assert "PROBES" not in stages._module_settings(PROBE.run)


def test_whole_report_is_read_back_without_its_stages_or_results(tmp_path, seed_arm, monkeypatch):
    """Every stage unchanged: the report's sections come from one entry; neither a stage nor the
    stored stage outputs (results that load python-control) are needed."""
    from flexctl._progress import Progress
    from flexctl.pipeline import ModelCache
    from flexctl.report import pipeline

    CALLS.clear()
    STATUS["value"] = "ok"
    monkeypatch.setattr(pipeline, "STAGES", PROBES)
    cache, quiet = Cache(tmp_path), Progress(quiet=True)
    inp = ReportInput(SEED, "seed", seed_arm)
    first = pipeline.build_report(inp, cache, quiet, ModelCache())
    assert CALLS == ["seed"]
    for entry in (tmp_path / "stage-probe").glob("*.pkl"):
        entry.unlink()                                           # the stage's own output is gone
    again = pipeline.build_report(inp, cache, quiet, ModelCache())
    assert CALLS == ["seed"]                                     # nothing ran
    body = [s.key for s in again.sections]
    assert body == [s.key for s in first.sections] == ["inputs", "probe", "versions", "run"]
    probe = next(s for s in again.sections if s.key == "probe")
    assert probe.metrics == {"n": 1} and probe.figures[0].data() == b"\x89PNG fake"
    assert again.metrics["sections"]["run"]["metrics"]["stages"][0]["cached"] is True
    assert first.metrics["sections"]["run"]["metrics"]["stages"][0]["cached"] is False
    assert (again.status, again.verdict) == (first.status, first.verdict)
    pipeline.build_report(ReportInput(SEED, "seed", seed_arm.with_(zeta=0.003)), cache, quiet, ModelCache())
    assert CALLS == ["seed", "seed"]                             # another arm: its stage ran


def test_an_incomplete_report_is_not_read_back(tmp_path, seed_arm, monkeypatch):
    from flexctl._progress import Progress
    from flexctl.pipeline import ModelCache
    from flexctl.report import pipeline

    CALLS.clear()
    monkeypatch.setattr(pipeline, "STAGES", PROBES)
    monkeypatch.setitem(STATUS, "value", "error")
    cache, quiet = Cache(tmp_path), Progress(quiet=True)
    inp = ReportInput(SEED, "seed", seed_arm)
    pipeline.build_report(inp, cache, quiet, ModelCache())
    pipeline.build_report(inp, cache, quiet, ModelCache())
    assert CALLS == ["seed", "seed"] and not (tmp_path / "design").exists()


def test_stored_models_are_read_from_disk(tmp_path, seed_arm, monkeypatch):
    """The designs' checks on a later run read each arm's modal model instead of solving it again."""
    import numpy as np

    import flexctl.plant

    arm = seed_arm.with_(elements_per_link=4)
    first = stages.StoredModels(Cache(tmp_path))
    model = first.modal(arm)
    assert first.modal(arm) is model and len(list((tmp_path / "modal").glob("*.pkl"))) == 1

    def no_solve(*a, **k):
        raise AssertionError("the eigenproblem was solved again")

    monkeypatch.setattr(flexctl.plant, "modal_analysis", no_solve)
    later = stages.StoredModels(Cache(tmp_path))
    got = later.modal(arm)
    assert got is not model and got is later.modal(arm)           # read once, then kept in memory
    np.testing.assert_array_equal(got.frequencies_hz, model.frequencies_hz)
    assert len(got.frequencies_hz) == 18                          # 4 elements per link: 4 * 4 + 2 modes
