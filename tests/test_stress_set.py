"""The harder, reported ``[stress]`` scenario set: its table is validated like ``[uncertainty]`` (one
line, exit 2), its scenarios are the ``scenario_set`` of the equivalent uncertainty spec and run
through the same scenario verification (every one on the full linear plant, the worst ones on the
nonlinear plant, no heat map), its fractions are those recomputed scenario by scenario, its
feed-forward knows the [stress] set's parameters (not the [uncertainty] set's), no verdict depends on
it, the report's cache keys it on its own, and metrics.json carries it under ``stress``."""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexctl.cli import main
from flexctl.design import load_design
from flexctl.exceptions import DesignError
from flexctl.pipeline import ModelCache, modal_for, reduce_for, synthesize
from flexctl.plant import full_plant
from flexctl.uncertainty import UncertainParameter, UncertaintySpec, scenario_set
from flexctl.verification import closed_loop_modes
from flexctl.verification.harness import linear_form
from flexctl.verification.scenarios import set_spec, verify_scenario, verify_scenarios

ROOT = Path(__file__).resolve().parents[1]

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

from test_scenarios_input import UNC  # noqa: E402  (the [uncertainty] table those tests use)

STRESS = """
[stress]
samples = 2
seed = 1
nonlinear_worst = 1
[stress.payload_mass]
range = [0.0, 0.02]
known = false
[stress.link1_E_pct]
range = [-15.0, 15.0]
"""

#: the set STRESS declares, built directly
STRESS_SPEC = UncertaintySpec((UncertainParameter("payload_mass", 0.0, 0.02, False),
                               UncertainParameter("link1_E_pct", -15.0, 15.0, False)),
                              samples=2, seed=1, nonlinear_worst=1)


def _design(tmp_path: Path, extra: str = "", base: str = "lqg.toml", arm: str | None = None) -> Path:
    """``designs/<base>`` without its declared outcome and its own scenario sets, plus ``extra``; on
    ``arm`` (an arm file's text) when given."""
    text = (ROOT / "designs" / base).read_text()
    text = re.sub(r"(?m)^(expected|reason) = .*\n", "", text)
    text = re.sub(r"(?m)^robust_(stable|pass_fraction) = .*\n", "", text)
    text = re.sub(r"(?ms)^\[(uncertainty|stress|tune)[\].].*?(?=^\[(?!uncertainty|stress|tune)|\Z)", "", text)
    plant = ROOT / "designs" / "seed_arm.toml"
    if arm is not None:
        plant = tmp_path / "arm.toml"
        plant.write_text(arm)
    text = text.replace('plant = "seed_arm.toml"', f'plant = "{plant}"')
    p = tmp_path / "d.toml"
    p.write_text(text + extra)
    return p


def _coarse_arm(elements: int = 10) -> str:
    return re.sub(r"(?m)^elements_per_link = .*$", f"elements_per_link = {elements}",
                  (ROOT / "designs" / "seed_arm.toml").read_text())


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("change, key, allowed", [
    (("link1_E_pct", "link3_E_pct"), "stress.link3_E_pct", "unknown parameter; allowed: payload_mass"),
    (("[-15.0, 15.0]", "[15.0, -15.0]"), "stress.link1_E_pct.range", "high > low"),
    (("[-15.0, 15.0]", "[-15.0]"), "stress.link1_E_pct.range", "two values [low, high]"),
    (("[0.0, 0.02]", "[-0.01, 0.02]"), "stress.payload_mass.range", "payload_mass must be >= 0.0"),
    (("[-15.0, 15.0]", "[-99.9999, 15.0]"), "stress.link1_E_pct.range", "non-physical arm"),
    (("known = false", "known = 0"), "stress.payload_mass.known", "true or false"),
    (("samples = 2", "sample = 2"), "stress.sample", "unknown key"),
    (("samples = 2", "samples = -1"), "stress.samples", ">= 0"),
    (("nonlinear_worst = 1", "nonlinear_worst = 1.5"), "stress.nonlinear_worst", "integer"),
    (("samples = 2", "samples = 2\nmap = [5, 5]"), "stress.map", "this set has no heat map"),
    (("[stress.payload_mass]\nrange = [0.0, 0.02]\nknown = false\n[stress.link1_E_pct]\nrange = [-15.0, 15.0]\n",
      ""), "stress", "vary at least one parameter, e.g. [stress.payload_mass]"),
])
def test_bad_stress_tables_are_one_line_exit_2(tmp_path, capsys, change, key, allowed):
    p = _design(tmp_path, UNC + STRESS.replace(*change))
    assert main(["verify", str(p), "--plant", "reduced"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(p) in err and f"'{key}'" in err and allowed in err, err


def test_a_stress_key_that_is_not_a_table_is_named(tmp_path):
    p = _design(tmp_path, UNC)
    p.write_text(p.read_text().replace("[design]\n", "stress = 3\n[design]\n"))
    with pytest.raises(DesignError) as exc:
        load_design(p)
    assert exc.value.key == "stress" and exc.value.file == str(p)


def test_the_stress_scenario_argument_is_checked_before_any_computation(tmp_path, capsys):
    p = _design(tmp_path, UNC + STRESS)
    assert main(["verify", str(p), "--stress-scenario", "6"]) == 2          # 4 vertices + 2 interior: 0..5
    err = capsys.readouterr().err.strip()
    assert "'--stress-scenario'" in err and "0 to 5 of the [stress] set" in err and len(err.splitlines()) == 1
    assert main(["verify", str(p), "--scenario", "0", "--stress-scenario", "0"]) == 2
    assert "not with --scenario" in capsys.readouterr().err
    assert main(["verify", str(_design(tmp_path, UNC)), "--stress-scenario", "0"]) == 2
    assert "needs a [stress] table" in capsys.readouterr().err


def test_the_table_is_the_equivalent_uncertainty_spec_and_its_scenario_set(tmp_path):
    spec = load_design(_design(tmp_path, UNC + STRESS))
    assert spec.stress == STRESS_SPEC
    assert scenario_set(spec.stress) == scenario_set(STRESS_SPEC)
    assert len(scenario_set(spec.stress)) == 6
    # the [uncertainty] set is read as before: the [stress] table changes nothing of it
    assert spec.uncertainty == load_design(_design(tmp_path, UNC)).uncertainty
    assert load_design(_design(tmp_path, UNC)).stress is None


def test_the_robust_designs_declare_the_harder_set():
    """The three robust designs (and their starting designs, which ``flexctl tune`` copies): the default
    set with the payload unknown to the feed-forward over 0-20 g, the [uncertainty] table's samples and seed."""
    for name in ("lqg_robust", "hinf_robust", "mpc_robust"):
        for f in (f"{name}.toml", f"{name}_start.toml"):
            spec = load_design(ROOT / "designs" / f)
            st, unc = spec.stress, spec.uncertainty
            assert {p.name: (p.low, p.high, p.known) for p in st.parameters} == {
                "payload_mass": (0.0, 0.02, False), "link1_E_pct": (-15.0, 15.0, False),
                "link2_E_pct": (-15.0, 15.0, False), "zeta": (0.001, 0.005, False)}, f
            assert (st.samples, st.seed, st.nonlinear_worst) == (unc.samples, unc.seed, 2), f


# ----------------------------------------------------------------------------- the study
@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """designs/lqg_robust.toml on a 10-element arm with the two small sets: on it some [stress]
    scenarios pass and some fail on the full linear plant."""
    tmp = tmp_path_factory.mktemp("stress")
    spec = load_design(_design(tmp, UNC + STRESS, base="lqg_robust.toml", arm=_coarse_arm()))
    red = reduce_for(spec, CACHE)
    K = synthesize(spec, red, CACHE)
    study = verify_scenarios(spec, K, reduced=red, workers=1, models=CACHE, which="stress")
    return spec, red, K, study


def test_the_study_runs_the_set_linear_everywhere_nonlinear_on_the_worst(coarse):
    spec, red, K, study = coarse
    assert study.which == "stress" and study.uncertainty == STRESS_SPEC
    assert [r.scenario for r in study.runs] == list(scenario_set(STRESS_SPEC))
    assert all("linear" in r.records for r in study.runs)
    assert study.map_runs == () and study.map_payloads == ()                  # no heat map
    # the nonlinear runs: the nonlinear_worst scenarios of least linear margin (vertices included; of
    # equal margins, such as the -inf of runs that stop, the larger spectral radius, then the first),
    # nothing else
    ranked = sorted((r.margin("linear"), -r.spectral_radius, i) for i, r in enumerate(study.runs))
    assert ranked[0][0] == ranked[1][0] == -math.inf and ranked[0][1] < ranked[1][1]   # a tie the radius breaks
    assert [i for i, r in enumerate(study.runs) if "nonlinear" in r.records] == [ranked[0][2]]
    assert study.commands[3] == f"flexctl verify {spec.file} --stress-scenario 3"


def test_the_fractions_are_those_of_the_scenarios_run_one_by_one(coarse):
    """Every scenario re-run alone (``flexctl verify --stress-scenario K``'s path) on the full linear
    plant: the pass fraction and the stable fraction of the study are the fractions of those runs;
    each stability cross-checked by the dense eigen-analysis of the scenario's loop; the nonlinear
    pass fraction is that of the one worst scenario run there."""
    spec, red, K, study = coarse
    sspec = set_spec(spec, "stress")
    passed, stable = [], []
    for sc in scenario_set(spec.stress):
        run = verify_scenario(sspec, K, sc, ("linear",), reduced=red, modal_of=CACHE.modal)
        passed.append(run.passed("linear"))
        arm = replace(spec.arm, payload_mass=sc.values["payload_mass"],
                      link1=replace(spec.arm.link1, youngs_modulus=spec.arm.link1.youngs_modulus
                                    * (1 + sc.values["link1_E_pct"] / 100)))
        dense = closed_loop_modes(linear_form(K), full_plant(modal_for(arm, CACHE), K.measurements), method="dense")
        assert dense.spectral_radius == pytest.approx(run.spectral_radius, rel=1e-12)
        stable.append(dense.spectral_radius < 1.0)
    s = study.summary()
    assert 0 < sum(passed) < len(passed)                   # a case that tells the fractions apart
    assert s["pass_fraction_by_plant"]["linear"] == sum(passed) / len(passed)
    assert s["stable_fraction"] == sum(stable) / len(stable)
    worst = next(r for r in study.runs if "nonlinear" in r.records)
    assert s["pass_fraction_by_plant"]["nonlinear"] == float(worst.passed("nonlinear"))
    assert s["pass_fraction"] == min(s["pass_fraction_by_plant"].values())


def test_the_binding_requirement_is_the_least_margin_of_the_worst_scenario(coarse):
    from flexctl.verification.scenarios import check_margin

    _, _, _, study = coarse
    for plant in ("linear", "nonlinear"):
        b = study.binding(plant)
        i = study.worst_overall(plant)
        assert b["scenario"] == study.runs[i].scenario.index
        margins = {c["name"]: check_margin(c["name"], c["value"], float(c["limit"]), c["passed"])
                   for c in study.runs[i].checks(plant)}
        assert margins[b["requirement"]] == min(margins.values()) == b["margin"]
        assert all(study.runs[i].margin(plant) <= r.margin(plant) for r in study.runs if plant in r.records)


def _run(k, kind, lin, nl=None, rho=0.99):
    """A ScenarioRun with given per-plant checks: lin/nl = {check: (value, limit, passed)}."""
    from flexctl.uncertainty import Scenario
    from flexctl.verification.scenarios import ScenarioRun

    def rec(checks):
        cs = [{"name": n, "value": v, "limit": lim, "unit": "mm", "passed": ok} for n, (v, lim, ok) in checks.items()]
        return {"passed": all(c["passed"] for c in cs), "checks": cs, "metrics": {}}
    records = {"linear": rec(lin), **({"nonlinear": rec(nl)} if nl is not None else {})}
    return ScenarioRun(Scenario(k, kind, {"payload_mass": 0.005 * k, "link1_E_pct": 5.0 * k}), records, rho,
                       [] if rho < 1 else [{"origin": "plant mode 5", "abs_z": rho}])


def test_the_stress_summary_of_a_known_study(coarse):
    """Four scenarios, the two worst also on the nonlinear plant: stable 3 of 4, every requirement met
    in 3 of 4 on the linear plant and 1 of the 2 nonlinear runs; the binding requirement on both
    plants is scenario 1's residual vibration (margin 1 - value / limit)."""
    from flexctl.report.sections.scenarios import section_stress, stress_summary
    from flexctl.verification.scenarios import ScenarioStudy

    spec = coarse[0]
    R, S = "residual_vibration_mm", "settling_time"
    runs = (_run(0, "vertex", {R: (0.2, 0.5, True), S: (1.0, 1.5, True)}),
            _run(1, "vertex", {R: (0.6, 0.5, False), S: (1.4, 1.5, True)}, {R: (0.9, 0.5, False), S: (1.4, 1.5, True)}),
            _run(2, "interior", {R: (0.45, 0.5, True), S: (1.45, 1.5, True)}, {R: (0.4, 0.5, True), S: (1.2, 1.5, True)},
                 rho=1.01),
            _run(3, "interior", {R: (0.1, 0.5, True), S: (0.9, 1.5, True)}))
    study = ScenarioStudy(STRESS_SPEC, runs, (), (), (), tuple(f"cmd {i}" for i in range(4)), "stress")
    s = stress_summary(study)
    assert s["stable_fraction"] == 0.75 and s["pass_fraction_by_plant"] == {"linear": 0.75, "nonlinear": 0.5}
    assert s["pass_fraction"] == 0.5 and s["scenarios"] == 4 and s["runs_by_plant"] == {"linear": 4, "nonlinear": 2}
    for plant, value in (("linear", 0.6), ("nonlinear", 0.9)):
        b = s["binding"][plant]
        assert (b["scenario"], b["requirement"], b["value"], b["passed"], b["command"]) == (1, R, value, False, "cmd 1")
        assert b["margin"] == pytest.approx(1 - value / 0.5, rel=1e-15)
    sec = section_stress(study, spec)
    assert sec.status == "ok" and sec.metrics["stress"] == s
    text = " ".join(b.text for b in sec.blocks if hasattr(b, "text"))
    assert "every requirement met in 3 of 4 scenarios" in text and "1 of 2 worst scenarios" in text
    assert "stable in 3 of 4 scenarios" in text and "Unstable scenarios: 2 (plant mode 5" in text


def test_the_feedforward_knows_the_stress_sets_parameters_not_the_uncertainty_sets(tmp_path, capsys):
    """Vertex 3 of both sets has payload > 0; [uncertainty] declares it known, [stress] unknown:
    ``--stress-scenario 3`` drives the design model with the nominal arm's feed-forward (that of the
    nominal run), ``--scenario 3`` with the payload arm's (another one)."""
    p = _design(tmp_path, UNC + STRESS)
    ff = {}
    for opt in ((), ("--scenario", "3"), ("--stress-scenario", "3")):
        out = tmp_path / ("nominal" if not opt else opt[0].strip("-"))
        main(["verify", str(p), *opt, "--plant", "reduced", "--out", str(out), "--json"])
        doc = json.loads(capsys.readouterr().out)
        if opt:
            assert doc["scenario"]["set"] == ("stress" if opt[0] == "--stress-scenario" else "uncertainty")
            assert doc["scenario"]["values"]["payload_mass"] > 0
        with open(out / "reduced_series.csv") as f:
            rows = list(csv.DictReader(f))
        ff[opt[:1]] = np.array([[float(r["tau1_ff_Nm"]), float(r["tau2_ff_Nm"])] for r in rows])
    np.testing.assert_array_equal(ff[("--stress-scenario",)], ff[()])
    n = ff[("--scenario",)].shape[0]            # that run may stop early (the payload arm's feed-forward)
    assert np.max(np.abs(ff[("--scenario",)] - ff[()][:n])) > 1e-3 * np.max(np.abs(ff[()][:n]))


# ----------------------------------------------------------------------------- report
def test_the_section_never_fails_and_no_verdict_depends_on_it(coarse):
    """A [stress] set that every requirement fails on: its section is ``ok``; the verdict of the
    same sections with and without it is the same; the robust requirements read [uncertainty] only."""
    from flexctl.report._section import Section
    from flexctl.report.designs import ReportInput
    from flexctl.report.pipeline import _verdict
    from flexctl.report.sections.scenarios import section_stress

    spec, red, K, study = coarse
    failing = replace(study, runs=tuple(replace(r, records={p: {**rec, "passed": False}
                                                             for p, rec in r.records.items()})
                                        for r in study.runs))
    # and scenario 2 made unstable: named with its mode, the stable fraction one less
    failing = replace(failing, runs=tuple(replace(r, spectral_radius=1.01, unstable=[{"origin": "plant mode 5",
                                                                                      "abs_z": 1.01}])
                                          if i == 2 else r for i, r in enumerate(failing.runs)))
    sec = section_stress(failing, spec)
    assert sec.status == "ok" and sec.metrics["stress"]["pass_fraction"] == 0.0
    assert sec.metrics["stress"]["stable_fraction"] == study.stable_fraction() - 1 / 6
    text = " ".join(b.text for b in sec.blocks if hasattr(b, "text"))
    assert "Unstable scenarios: 2 (plant mode 5, |z| = 1.010000)." in text
    assert section_stress(study, spec).status == "ok"
    inp = ReportInput(Path(spec.file), "d", spec.arm, spec)
    for status in ("pass", "fail"):
        body = [Section("requirements", "Requirements", status), Section("scenarios", "Scenarios", "pass")]
        assert _verdict(inp, body + [sec]) == _verdict(inp, body)
    no_stress = replace(spec, stress=None)
    unc_study = replace(study, uncertainty=spec.uncertainty, which="uncertainty")
    assert unc_study.robust_checks(spec.requirements) == unc_study.robust_checks(no_stress.requirements)
    assert spec.requirements == no_stress.requirements


def test_the_cache_keys_the_stress_stage_alone(tmp_path):
    """One design file without a [stress] table, then with one, then with it changed: each edit changes
    the key of the harder set's stage (its result and section) and of no other stage; the inputs of
    the scenario study (and of the synthesis and verification) stay, the harder set's study's change."""
    from flexctl.report import stages
    from flexctl.report.cache import Cache
    from flexctl.report.designs import ReportInput

    cache = Cache(tmp_path / "cache")
    seen = []
    for extra in (UNC, UNC + STRESS, UNC + STRESS.replace("samples = 2", "samples = 3")):
        p = _design(tmp_path, extra)
        spec = load_design(p)
        ctx = stages.Context(ReportInput(p, "d", spec.arm, spec), cache)
        seen.append(({st.key: stages.stage_key(ctx, st) for st in stages.STAGES}, ctx.spec_key(), ctx.stress_key()))
    assert {st.key for st in stages.STAGES} >= {"synthesis", "verification", "scenarios", "stress", "export"}
    for (ka, spec_a, stress_a), (kb, spec_b, stress_b) in zip(seen, seen[1:]):
        assert {k for k in ka if ka[k] != kb[k]} == {"stress"}
        assert spec_a == spec_b and stress_a != stress_b


@pytest.mark.slow
def test_report_metrics_and_verdict_with_and_without_the_harder_set(tmp_path, monkeypatch):
    """A whole report of a coarse design, then the same design with a [stress] table, then with that
    table changed, in one cache: the verdict and the requirements are the same; the second and third
    runs compute the harder set's stage alone; metrics.json carries the set under ``stress`` with the
    section's numbers, summary.json its two fractions."""
    from flexctl.report import run_report, stages

    monkeypatch.setattr(stages, "CONVERGENCE_ELEMENTS", (5, 10, 20))
    monkeypatch.setattr(stages, "CONVERGENCE_PULSE_ELEMENTS", (10,))
    light = STRESS.replace("nonlinear_worst = 1", "nonlinear_worst = 0")
    out, docs = tmp_path / "reports", []
    for extra in ("", light, light.replace("samples = 2", "samples = 3")):
        p = _design(tmp_path, extra, base="lqg_robust.toml", arm=_coarse_arm())
        run_report([p], out, cache_dir=tmp_path / "cache", quiet=True)
        docs.append(json.loads((out / "lqg_robust" / "metrics.json").read_text()))     # [design] name
    none, first, changed = docs
    assert none["stress"] is None and none["sections"]["stress"]["status"] == "ok"
    for d in (first, changed):
        assert (d["status"], d["verdict"]) == (none["status"], none["verdict"])
        assert d["sections"]["requirements"]["metrics"] == none["sections"]["requirements"]["metrics"]
        computed = {s["stage"] for s in d["sections"]["run"]["metrics"]["stages"] if not s["cached"]}
        assert computed == {"stress"}
        assert d["stress"] == d["sections"]["stress"]["metrics"]["stress"]
        assert d["stress"]["runs_by_plant"] == {"linear": d["stress"]["scenarios"]}
    assert (first["stress"]["scenarios"], changed["stress"]["scenarios"]) == (6, 7)
    runs = first["sections"]["stress"]["metrics"]["scenarios"]
    assert first["stress"]["pass_fraction"] == sum(r["plants"]["linear"]["passed"] for r in runs) / 6
    assert first["stress"]["stable_fraction"] == sum(bool(r["stable"]) for r in runs) / 6
    row = json.loads((out / "summary.json").read_text())["designs"][0]
    assert row["stress.pass_fraction"] == changed["stress"]["pass_fraction"]
    assert row["stress.stable_fraction"] == changed["stress"]["stable_fraction"]


def test_among_runs_that_never_settle_the_unstable_one_is_the_worst(coarse):
    """Three runs whose settling time was never reached (margin -inf): the worst is the one whose loop
    with the full linear plant has the largest spectral radius (the unstable one), not the first in
    scenario order; a run with a finite margin ranks after all of them."""
    from flexctl.verification.scenarios import ScenarioStudy

    S = "settling_time"
    runs = (_run(0, "given", {S: (1.0, 1.5, True)}),
            _run(1, "vertex", {S: (None, 1.5, False)}, rho=0.995),
            _run(2, "vertex", {S: (None, 1.5, False)}, rho=1.002),
            _run(3, "interior", {S: (None, 1.5, False)}, rho=0.999))
    study = ScenarioStudy(STRESS_SPEC, runs, (), (), (), tuple(f"cmd {i}" for i in range(4)), "stress")
    assert [r.margin("linear") for r in runs] == [pytest.approx(1 / 3), -math.inf, -math.inf, -math.inf]
    assert study.worst_overall("linear") == 2
    assert sorted(range(4), key=lambda i: runs[i].severity("linear")) == [2, 3, 1, 0]
