"""The sweep with the real evaluation: perturbed design files, exact single-sample re-runs."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from flexctl import design  # noqa: E402
from flexctl.cli import main  # noqa: E402
from flexctl.sweep import SweepSample, apply_to_arm, read_rows, sample_id  # noqa: E402
from flexctl.sweep.evaluate import apply_to_spec, check_margin  # noqa: E402
from flexctl.sweep.files import write_sample_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LQG = ROOT / "designs" / "lqg.toml"


def test_perturbed_design_file_loads_to_the_perturbed_spec(tmp_path):
    nominal = design.load_design(LQG)
    v = {"payload_mass": 0.03, "link1_E_pct": -7.5, "zeta": 0.004, "noise_seed": 5,
         "maneuver_amplitude_pct": -20.0, "maneuver_duration": 1.5, "elements_per_link": 20}
    s = SweepSample(sample_id(v), 0, v)
    f, _ = write_sample_files(LQG, nominal.arm, s, tmp_path)
    loaded = design.load_design(f)
    want = apply_to_spec(nominal, v)
    assert loaded.arm == want.arm == apply_to_arm(nominal.arm, v)
    assert loaded.measurements == want.measurements and want.measurements.seed == 5
    assert loaded.maneuver.duration == want.maneuver.duration == 1.5
    assert loaded.maneuver.times == pytest.approx(want.maneuver.times)
    assert loaded.maneuver.theta1 == pytest.approx(want.maneuver.theta1)
    assert want.maneuver.theta1[1] - want.maneuver.theta1[0] == pytest.approx(0.8 * math.pi / 2)
    assert loaded.requirements == nominal.requirements and loaded.controller_settings == nominal.controller_settings
    assert replace(want, arm=nominal.arm, measurements=nominal.measurements, maneuver=nominal.maneuver) == nominal


def test_check_margins():
    assert check_margin("residual_vibration_mm", 0.75, 0.5) == pytest.approx(-0.5)
    assert check_margin("min_damping", 0.0005, 0.001) == pytest.approx(-0.5)
    assert check_margin("min_damping", 0.002, 0.0) == 0.002
    assert check_margin("settling_time", None, 0.8) is None


SWEEP = """[sweep]
name = "real"
design = "{design}"
seed = 5
samples = 1
plants = ["nonlinear", "linear"]
worst = 2
[parameters.payload_mass]
distribution = "grid"
values = [0.0, 0.05]
[parameters.link2_E_pct]
distribution = "uniform"
low = -10.0
high = 10.0
"""


def _coarse_lqg(tmp_path: Path) -> Path:
    """designs/lqg.toml on the seed arm at 4 elements per link with a 0.2 s hold: the sweep's
    mechanics on the real evaluation (both plants, the exact plant included) at a small cost."""
    import re

    arm = (ROOT / "designs" / "seed_arm.toml").read_text()
    (tmp_path / "arm.toml").write_text(re.sub(r"^elements_per_link = .*$", "elements_per_link = 4", arm, flags=re.M))
    text = LQG.read_text().replace('plant = "seed_arm.toml"', 'plant = "arm.toml"')
    text = re.sub(r"^hold = .*$", "hold = 0.2", text, flags=re.M)
    text = re.sub(r"^residual_window = .*$", "residual_window = [0.1, 0.2]", text, flags=re.M)
    (tmp_path / "lqg.toml").write_text(text)
    return tmp_path / "lqg.toml"


@pytest.mark.slow
def test_small_real_sweep_report_and_exact_rerun(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(design=_coarse_lqg(tmp_path)))
    out = tmp_path / "out"
    rc = main(["sweep", str(f), "--workers", "2", "--out", str(out), "--no-progress", "--json"])
    info = json.loads(capsys.readouterr().out)
    rows = read_rows(out / "results.jsonl")
    assert rc in (0, 1) and len(rows) == 2 and info["samples"] == 2 and info["missing"] == 0
    assert {r["params"]["payload_mass"] for r in rows} == {0.0, 0.05}
    for r in rows:
        assert "linear.closed_loop.min_damping" in r["metrics"] and "pass.linear.min_damping" in r["metrics"]
        assert "pass.nonlinear.no_divergence" in r["metrics"] and "nonlinear.tip_error_max_m" in r["metrics"]
        assert (r["status"] == "failed") == (r["metrics"]["pass.nonlinear.no_divergence"] is False
                                              or r["metrics"]["pass.linear.no_divergence"] is False)
        assert (out / "samples" / r["id"] / "design.toml").exists()
    html = (out / "report.html").read_text()
    assert f"--only {rows[0]['id']}" in html and "data:image/png;base64," in html
    assert f"<a href='samples/{rows[0]['id']}/design.toml'>" in html
    # the exact single-sample re-run gives the sweep's row
    rc1 = main(["sweep", str(f), "--only", rows[0]["id"], "--out", str(out)])
    again = json.loads(capsys.readouterr().out)
    assert again["metrics"].keys() == rows[0]["metrics"].keys() and rc1 == (0 if rows[0]["passed"] else 1)
    for k, v in rows[0]["metrics"].items():
        assert again["metrics"][k] == (pytest.approx(v, rel=1e-9, abs=1e-15) if isinstance(v, float) else v), k
    # resuming finds everything done
    assert main(["sweep", str(f), "--workers", "2", "--out", str(out), "--no-progress", "--json"]) == rc
    assert json.loads(capsys.readouterr().out)["skipped"] == 2


@pytest.mark.slow
def test_several_designs_prefix_metrics_and_pass_together(tmp_path):
    from flexctl.sweep import evaluate_row
    from flexctl.sweep.evaluate import MultiDesignContext, build_contexts, evaluate_verification

    twin = tmp_path / "twin.toml"
    twin.write_text(LQG.read_text().replace('name = "lqg"', 'name = "twin"')
                    .replace('plant = "seed_arm.toml"', f'plant = "{ROOT / "designs" / "seed_arm.toml"}"'))
    ctx = build_contexts([LQG, twin], ("linear",))
    assert isinstance(ctx, MultiDesignContext) and [k for k, _ in ctx.contexts] == ["lqg", "twin"]
    v = {"payload_mass": 0.01}
    row, _, _ = evaluate_row(SweepSample(sample_id(v), 0, v), evaluate_verification, ctx)
    m = row["metrics"]
    a = {k.replace("lqg/", ""): x for k, x in m.items() if "lqg/" in k}
    b = {k.replace("twin/", ""): x for k, x in m.items() if "twin/" in k}
    assert a == b and len(a) + len(b) == len(m) and "pass.linear.min_damping" in a   # the same controller twice
    single, _, _ = evaluate_row(SweepSample(sample_id(v), 0, v), evaluate_verification, ctx.contexts[0][1])
    assert single["metrics"] == a and single["passed"] == row["passed"]


def test_cli_modal_sweep_without_requirements_exits_0(tmp_path, capsys):
    f = tmp_path / "m.toml"
    f.write_text(f'[sweep]\nname = "m"\ndesign = "{LQG}"\n[parameters.link1_E_pct]\ndistribution = "grid"\n'
                 'values = [-19.0, 0.0, 21.0]\n[parameters.link2_E_pct]\ndistribution = "grid"\n'
                 'values = [-19.0, 0.0, 21.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--workers", "0", "--out", str(out), "--evaluate", "flexctl.sweep.modes:evaluate",
                 "--no-progress", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["samples"] == 9 and info["requirements"] == {}
    rows = {(r["params"]["link1_E_pct"], r["params"]["link2_E_pct"]): r["metrics"] for r in read_rows(out / "results.jsonl")}
    assert rows[(0.0, 0.0)]["f1_shift_pct"] == pytest.approx(0.0, abs=1e-9)
    assert rows[(21.0, 21.0)]["f2_shift_pct"] == pytest.approx(10.0, rel=1e-8)     # sqrt(1.21) = 1.1
    assert rows[(-19.0, -19.0)]["f3_shift_pct"] == pytest.approx(-10.0, rel=1e-8)  # sqrt(0.81) = 0.9
    assert "no requirement checked" in (out / "report.html").read_text()
