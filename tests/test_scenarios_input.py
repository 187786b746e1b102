"""Bad [uncertainty] tables, robust requirements and expected outcomes: one line on stderr naming the
file, the key, the value and what is allowed, exit 2; the report's exit code follows the expected
outcome of every design."""
import re
from pathlib import Path

import pytest

from flexctl.cli import main
from flexctl.design import load_design
from flexctl.report import pipeline

ROOT = Path(__file__).resolve().parents[1]

UNC = """
[uncertainty]
samples = 2
[uncertainty.payload_mass]
range = [0.0, 0.05]
known = true
[uncertainty.link1_E_pct]
range = [-15.0, 15.0]
"""


def _design(tmp_path, extra="", requirements="", design_keys="", sub=("", "")):
    text = (ROOT / "designs" / "lqg.toml").read_text().replace(*sub)
    text = re.sub(r"(?m)^(expected|reason) = .*\n", "", text)           # the shipped declaration removed
    text = re.sub(r"(?ms)^\[uncertainty.*?(?=^\[lqg\])", "", text)          # the shipped set removed
    text = text.replace('plant = "seed_arm.toml"', f'plant = "{ROOT / "designs" / "seed_arm.toml"}"')
    text = text.replace('controller = "lqg"\n', 'controller = "lqg"\n' + design_keys)
    text = text.replace("max_torque_fraction = 1.0\n", "max_torque_fraction = 1.0\n" + requirements)
    p = tmp_path / "d.toml"
    p.write_text(text + extra)
    return p


@pytest.mark.parametrize("change, key, allowed", [
    (("link1_E_pct", "link3_E_pct"), "uncertainty.link3_E_pct", "unknown parameter; allowed: payload_mass"),
    (("[-15.0, 15.0]", "[15.0, -15.0]"), "uncertainty.link1_E_pct.range", "high > low"),
    (("[-15.0, 15.0]", "[-15.0]"), "uncertainty.link1_E_pct.range", "two values [low, high]"),
    (("[0.0, 0.05]", "[-0.01, 0.05]"), "uncertainty.payload_mass.range", "payload_mass must be >= 0.0"),
    (("[-15.0, 15.0]", "[-100.0, 15.0]"), "uncertainty.link1_E_pct.range", "link1_E_pct must be > -100.0"),
    (("[-15.0, 15.0]", "[-99.9999, 15.0]"), "uncertainty.link1_E_pct.range", "non-physical arm"),
    (("known = true", "known = 1"), "uncertainty.payload_mass.known", "true or false"),
    (("samples = 2", "samples = 2\nmap = [5]"), "uncertainty.map", "two whole numbers >= 2"),
    (("samples = 2", "sample = 2"), "uncertainty.sample", "unknown key"),
    (("[uncertainty.payload_mass]\nrange = [0.0, 0.05]\nknown = true\n[uncertainty.link1_E_pct]\n"
      "range = [-15.0, 15.0]\n", ""), "uncertainty", "vary at least one parameter"),
])
def test_bad_uncertainty_tables_are_one_line_exit_2(tmp_path, capsys, change, key, allowed):
    p = _design(tmp_path, UNC.replace(*change))
    assert main(["verify", str(p), "--plant", "reduced"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(p) in err and f"'{key}'" in err and allowed in err


@pytest.mark.parametrize("kw, key, allowed", [
    (dict(requirements="robust_stable = true\n"), "requirements.robust_stable", "needs an [uncertainty] table"),
    (dict(requirements="robust_pass_fraction = 0.9\n"), "requirements.robust_pass_fraction", "[uncertainty]"),
    (dict(extra=UNC, requirements="robust_stable = false\n"), "requirements.robust_stable", "must be true"),
    (dict(extra=UNC, requirements="robust_pass_fraction = 0.0\n"), "requirements.robust_pass_fraction",
     "must lie in (0, 1]"),
    (dict(sub=("settling_band_mm = 2.0", "settling_band_mm = -2.0")), "requirements.settling_band_mm", "> 0"),
    (dict(design_keys='expected = "fail"\n'), "design.reason", "required with expected = 'fail'"),
    (dict(design_keys='reason = "why"\n'), "design.reason", "only with expected = 'fail'"),
    (dict(design_keys='expected = "maybe"\n'), "design.expected", "'pass', 'fail'"),
])
def test_bad_robust_and_expected_keys_are_one_line_exit_2(tmp_path, capsys, kw, key, allowed):
    p = _design(tmp_path, **kw)
    assert main(["verify", str(p), "--plant", "reduced"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"'{key}'" in err and allowed in err, err


def test_scenario_argument_is_checked_before_any_computation(tmp_path, capsys):
    p = _design(tmp_path, UNC)
    assert main(["verify", str(p), "--scenario", "6"]) == 2          # 4 vertices + 2 interior: 0..5
    err = capsys.readouterr().err.strip()
    assert "'--scenario'" in err and "0 to 5" in err and len(err.splitlines()) == 1
    assert main(["verify", str(_design(tmp_path)), "--scenario", "0"]) == 2
    assert "needs an [uncertainty] table" in capsys.readouterr().err


def test_shipped_designs_declare_the_default_uncertainty_set_and_tight_requirements():
    fails = set()
    for f in sorted((ROOT / "designs").glob("*.toml")):
        text = f.read_text()
        if "[design]" not in text:
            continue
        spec = load_design(f)
        unc = {p.name: (p.low, p.high, p.known) for p in spec.uncertainty.parameters}
        assert unc == {"payload_mass": (0.0, 0.05, True), "link1_E_pct": (-15.0, 15.0, False),
                       "link2_E_pct": (-15.0, 15.0, False), "zeta": (0.001, 0.005, False)}, f
        r = spec.requirements
        assert (r.final_tip_error_mm, r.settling_band_mm, r.residual_vibration_mm) == (1.0, 2.0, 0.5), f
        assert r.settling_time == pytest.approx(spec.maneuver.duration + 0.5), f
        if spec.expected == "fail":
            assert spec.expected_reason
            fails.add(spec.name)
    assert {"lqg_aggressive", "mpc_aggressive", "lqg_spillover"} <= fails        # the deliberate failures


class _Spec:
    def __init__(self, expected):
        self.expected, self.expected_reason = expected, "a reason"


@pytest.mark.parametrize("expected, status, ok, outcome", [
    ("pass", "pass", True, "as expected"),
    ("pass", "fail", False, "fail (expected to pass)"),
    ("fail", "fail", True, "fails as expected"),
    ("fail", "pass", False, "unexpected: pass (expected to fail)"),
    ("fail", "error", False, "unexpected: error (expected to fail)"),
    ("fail", "incomplete", False, "unexpected: incomplete (expected to fail)"),
])
def test_expected_outcome(expected, status, ok, outcome):
    got_ok, got_outcome, verdict = pipeline.expected_outcome(_Spec(expected), status, "Some verdict.")
    assert (got_ok, got_outcome) == (ok, outcome)
    if expected == "fail":
        assert verdict.startswith("Fails as expected (a reason)." if ok else "UNEXPECTED")


@pytest.mark.parametrize("outcomes, code", [((True, True), 0), ((True, False), 1), ((False,), 1)])
def test_report_exit_code_follows_the_expected_outcomes(tmp_path, monkeypatch, outcomes, code):
    """run_report: 0 when every design's outcome is the expected one, 1 otherwise."""
    it = iter(outcomes)

    class Rep:
        def __init__(self):
            self.status, self.metrics = "fail", {"as_expected": next(it)}

    monkeypatch.setattr(pipeline, "resolve_inputs", lambda paths, d, models: list(range(len(outcomes))))
    monkeypatch.setattr(pipeline, "build_report", lambda inp, cache, prog, models, **provenance: Rep())
    monkeypatch.setattr(pipeline, "write_design_report", lambda rep, out: out)
    monkeypatch.setattr(pipeline, "write_summary", lambda out, cache=None: [])
    assert pipeline.run_report(None, tmp_path / "out", cache=False, quiet=True) == code


def test_verify_scenario_json_names_the_scenario(tmp_path, capsys):
    """``flexctl verify FILE --scenario K --json``: the run of scenario K (here on the design model,
    driven by the scenario's feed-forward) with its values and stability in the JSON."""
    import json

    p = _design(tmp_path, UNC)
    code = main(["verify", str(p), "--scenario", "3", "--plant", "reduced", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["passed"] else 1)
    assert out["scenario"]["index"] == 3 and out["scenario"]["kind"] == "vertex"
    assert out["scenario"]["values"] == {"payload_mass": 0.05, "link1_E_pct": 15.0}
    assert list(out["plants"]) == ["reduced"] and out["scenario"]["spectral_radius"] is None
