"""The robustness section in a rendered report (headless Chromium, as tests/test_browser.py drives it):
both heat maps and the nominal vs worst-case figure decode, the robustness table and the per-scenario
tables are there with the re-run command; metrics.json, summary.json and the index page carry
robust.pass_fraction, robust.stable_fraction and robust.worst.

The design is the default LQG on a coarse (10-element) arm with a small uncertainty set: payload
0-50 g known to the feed-forward and link 1's E +-15 % (4 vertices, 1 interior point), a 3 x 2 heat map."""
import json
import re

import pytest
from test_browser import CHROMIUM, _dump_dom, _probe, coarse_lqg_design

SMALL_SET = """[uncertainty]
samples = 1
seed = 1
nonlinear_worst = 0
map = [3, 2]

[uncertainty.payload_mass]
range = [0.0, 0.050]
known = true

[uncertainty.link1_E_pct]
range = [-15.0, 15.0]

"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import flexctl.report.stages as stages
    from flexctl.report import run_report

    tmp = tmp_path_factory.mktemp("robust")
    design = coarse_lqg_design(tmp)
    text = re.sub(r"(?ms)^\[uncertainty.*?(?=^\[lqg\])", SMALL_SET, design.read_text())
    design.write_text(text)
    old = (stages.CONVERGENCE_ELEMENTS, stages.CONVERGENCE_PULSE_ELEMENTS)
    stages.CONVERGENCE_ELEMENTS, stages.CONVERGENCE_PULSE_ELEMENTS = (5, 10, 20), (10,)
    try:
        code = run_report([design], tmp / "reports", cache_dir=tmp / "cache", quiet=True)
    finally:
        stages.CONVERGENCE_ELEMENTS, stages.CONVERGENCE_PULSE_ELEMENTS = old
    return tmp, tmp / "reports", code


@pytest.mark.slow
def test_robustness_numbers_in_metrics_summary_and_index(report):
    tmp, out, code = report
    m = json.loads((out / "lqg_coarse" / "metrics.json").read_text())
    sec = m["sections"]["scenarios"]
    robust = sec["metrics"]["robust"]
    assert robust["scenarios"] == 5 and len(sec["metrics"]["scenarios"]) == 5
    runs = sec["metrics"]["scenarios"]
    nl = [r for r in runs if "nonlinear" in r["plants"]]
    assert [r["kind"] for r in nl] == ["vertex"] * 4                  # every vertex, no interior (worst = 0)
    lin_pass = sum(r["plants"]["linear"]["passed"] for r in runs) / 5
    nl_pass = sum(r["plants"]["nonlinear"]["passed"] for r in nl) / 4
    assert robust["pass_fraction_by_plant"] == {"linear": lin_pass, "nonlinear": nl_pass}
    assert robust["pass_fraction"] == min(lin_pass, nl_pass)
    assert robust["stable_fraction"] == sum(r["stable"] for r in runs) / 5
    assert set(robust["worst"]) >= {"residual_vibration_mm", "settling_time", "final_tip_error_mm", "closed_loop_stable"}
    for w in robust["worst"].values():
        assert w["command"] == f"flexctl verify {tmp / 'lqg_coarse.toml'} --scenario {w['scenario']}"
    assert m["robust"] == m["summary"]["robust"]
    assert {k: m["robust"][k] for k in ("pass_fraction", "stable_fraction")} == \
        {k: robust[k] for k in ("pass_fraction", "stable_fraction")}
    row = json.loads((out / "summary.json").read_text())["designs"][0]
    assert row["robust"]["pass_fraction"] == robust["pass_fraction"]
    assert row["robust.stable_fraction"] == robust["stable_fraction"]
    assert "residual_vibration_mm: " in row["robust.worst"]
    heat = sec["metrics"]["map"]
    assert len(heat["payload_kg"]) == 3 and len(heat["stiffness_pct"]) == 2
    assert len(heat["spectral_radius"]) == 2 and len(heat["spectral_radius"][0]) == 3
    # the design expects to pass: the exit code says whether it does
    assert code == (0 if m["status"] == "pass" else 1) and m["outcome"] in ("as expected", "fail (expected to pass)")


@pytest.mark.slow
def test_heat_maps_and_robustness_table_render_in_headless_chromium(report):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    tmp, out, _ = report
    page = out / "lqg_coarse" / "index.html"
    dom = _dump_dom(page, tmp / "profile")
    n = page.read_text(encoding="utf-8").count("<img ")
    assert _probe(dom, "images") == f"{n}/{n}"                      # every figure decoded
    sec = re.search(r'<section id="scenarios"[^>]*>(.*?)</section>', dom, flags=re.S)
    assert sec, "no robustness section in the rendered page"
    body = sec.group(1)
    for name in ("heatmap-residual", "heatmap-spectral-radius", "tip-nominal-vs-worst"):
        assert re.search(rf'<figure id="fig-{name}"><img alt="[^"]+" src="data:image/png;base64,', body), name
    table = re.search(r'<table id="robustness">(.*?)</table>', body, flags=re.S)
    assert table, "no robustness table"
    rows = table.group(1)
    assert rows.count("<tr>") >= 8 and "residual_vibration_mm" in rows and "final_tip_error_mm" in rows
    assert "--scenario" in rows and "every requirement" in rows
    for plant in ("linear", "nonlinear"):
        t = re.search(rf'<table id="scenarios-{plant}">(.*?)</table>', body, flags=re.S)
        assert t, f"no scenario table for the {plant} plant"
    assert re.search(r'<table id="scenarios-linear">.*?unstable mode', body, flags=re.S)
    overview = _dump_dom(out / "index.html", tmp / "profile2")
    for head in ("robust: fraction of scenarios meeting every requirement",
                 "robust: fraction of scenarios with a stable full linear loop", "robust: worst scenario"):
        assert head in overview
