"""Sweep machinery: validation, reproducible samples, store, rows, summary, report (fast)."""
from __future__ import annotations

import base64
import hashlib
import json
import math
import re
import tomllib
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexctl.cli import main
from flexctl.exceptions import DesignError
from flexctl.params import load_arm
from flexctl.sweep import (ResultStore, SweepSample, apply_to_arm, apply_to_design_mapping, draw_samples,
                           evaluate_row, read_rows, run_serial, sample_id, sweep_from_mapping)
from flexctl.sweep.files import dump_toml, write_sample_files
from flexctl.sweep.report import render_sweep_report
from flexctl.sweep.summary import boundary, summarize

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"


@pytest.fixture()
def design_dir(tmp_path):
    """A minimal controller design file next to a copy of the seed arm."""
    (tmp_path / "arm.toml").write_text((DESIGNS / "seed_arm.toml").read_text())
    (tmp_path / "design.toml").write_text(
        '[design]\nname = "t"\nplant = "arm.toml"\ncontroller = "lqg"\n'
        '[measurements]\nseed = 1\n[maneuver]\nkind = "quintic"\ntheta1_deg = [10.0, 90.0]\n'
        'theta2_deg = [0.0, 20.0]\nduration = 1.0\n')
    return tmp_path


def sweep(design_dir, params, **top):
    data = {"sweep": {k: v for k, v in {"design": "design.toml", "seed": 7, **top}.items() if v is not None},
            "parameters": params}
    return sweep_from_mapping(data, file="s.toml", base=design_dir)


UNI = {"distribution": "uniform", "low": -10.0, "high": 10.0}


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("params, key, text", [
    ({"payload": UNI}, "parameters.payload", "unknown parameter"),
    ({"payload_mass": {"distribution": "beta"}}, "parameters.payload_mass.distribution", "must be one of"),
    ({"payload_mass": {"low": 0.0}}, "parameters.payload_mass.distribution", "required"),
    ({"link1_E_pct": {"distribution": "uniform", "low": 5.0, "high": 1.0}}, "parameters.link1_E_pct.high", "> low"),
    ({"link1_E_pct": {"distribution": "uniform", "low": 0.0}}, "parameters.link1_E_pct.high", "required"),
    ({"link1_E_pct": {**UNI, "std": 1.0}}, "parameters.link1_E_pct.std", "unknown key"),
    ({"payload_mass": {"distribution": "uniform", "low": -0.01, "high": 0.05}}, "parameters.payload_mass", ">= 0.0"),
    ({"payload_mass": {"distribution": "normal", "mean": 0.02, "std": 0.01, "low": -1.0}}, "parameters.payload_mass",
     ">= 0.0"),
    ({"elements_per_link": {"distribution": "grid", "values": [10, 20.5]}}, "parameters.elements_per_link.values",
     "integer"),
    ({"noise_seed": {"distribution": "normal", "mean": 3.0, "std": 1.0}}, "parameters.noise_seed.distribution",
     "integer"),
    ({"zeta": {"distribution": "grid", "values": [0.001, 1.5]}}, "parameters.zeta", "< 1"),
    ({"payload_mass": {"distribution": "grid", "low": 0.0, "high": 0.05}}, "parameters.payload_mass.count",
     "required"),
    ({"payload_mass": {"distribution": "grid", "values": [0.0, 0.0]}}, "parameters.payload_mass.values", "distinct"),
    ({"maneuver_duration": {"distribution": "choice", "values": [1.0, 0.0]}}, "parameters.maneuver_duration", "> 0"),
    ({}, "parameters", "at least one"),
])
def test_bad_parameters_name_the_key(design_dir, params, key, text):
    with pytest.raises(DesignError) as e:
        sweep(design_dir, params)
    assert e.value.file == "s.toml" and e.value.key == key and text in e.value.allowed


@pytest.mark.parametrize("top, key", [({"samples": 0}, "sweep.samples"), ({"plants": ["full"]}, "sweep.plants"),
                                      ({"design": "missing.toml"}, "sweep.design"), ({"sed": 1}, "sweep.sed")])
def test_bad_sweep_table(design_dir, top, key):
    with pytest.raises(DesignError) as e:
        sweep(design_dir, {"link1_E_pct": UNI}, **top)
    assert e.value.key == key


def test_several_designs(design_dir):
    (design_dir / "other.toml").write_text((design_dir / "design.toml").read_text())
    sp = sweep(design_dir, {"link1_E_pct": UNI}, design=None, designs=["design.toml", "other.toml"])
    assert [d.name for d in sp.designs] == ["design.toml", "other.toml"] and sp.design.name == "design.toml"
    one = sweep(design_dir, {"link1_E_pct": UNI})
    assert one.designs == (one.design,) and one.fingerprint() != sp.fingerprint()
    for top, key in (({"designs": ["design.toml"]}, "sweep.design"), ({"design": None}, "sweep.design"),
                     ({"design": None, "designs": ["design.toml", "design.toml"]}, "sweep.designs"),
                     ({"design": None, "designs": ["nope.toml"]}, "sweep.designs")):
        with pytest.raises(DesignError) as e:
            sweep(design_dir, {"link1_E_pct": UNI}, **top)
        assert e.value.key == key


def test_cli_bad_sweep_file_is_one_line_exit_2(design_dir, capsys):
    f = design_dir / "bad.toml"
    f.write_text('[sweep]\ndesign = "design.toml"\n[parameters.payload_mass]\ndistribution = "uniform"\n'
                 'low = 0.0\nhigh = "heavy"\n')
    assert main(["sweep", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "parameters.payload_mass.high" in err and "must be a number" in err


# ------------------------------------------------------------------ samples
def test_sample_id_is_sha256_of_canonical_json():
    v = {"payload_mass": 0.025, "noise_seed": 3, "link1_E_pct": -1.5}
    text = '{"link1_E_pct":-1.5,"noise_seed":3,"payload_mass":0.025}'
    assert sample_id(v) == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert sample_id(dict(reversed(list(v.items())))) == sample_id(v)
    assert sample_id({**v, "payload_mass": 0.025000000000000001}) == sample_id(v)  # same double
    assert sample_id({**v, "payload_mass": np.nextafter(0.025, 1)}) != sample_id(v)


def test_samples_reproducible_extendable_and_independent_per_parameter(design_dir):
    p = {"link1_E_pct": UNI, "payload_mass": {"distribution": "uniform", "low": 0.0, "high": 0.05}}
    a = draw_samples(sweep(design_dir, p, samples=30))
    b = draw_samples(sweep(design_dir, p, samples=30))
    assert [s.id for s in a] == [s.id for s in b] and len(a) == 30
    longer = draw_samples(sweep(design_dir, p, samples=50))
    assert [s.id for s in longer[:30]] == [s.id for s in a]          # extending keeps the first samples
    more = draw_samples(sweep(design_dir, {**p, "zeta": {"distribution": "choice", "values": [0.001, 0.003]}},
                             samples=30))
    assert [s.values["link1_E_pct"] for s in more] == [s.values["link1_E_pct"] for s in a]
    other = draw_samples(sweep(design_dir, p, samples=30, seed=8))
    assert not {s.id for s in other} & {s.id for s in a}


def test_distribution_moments_and_bounds(design_dir):
    n = 4000
    sp = sweep(design_dir, {"link1_E_pct": UNI,
                            "link2_E_pct": {"distribution": "normal", "mean": 2.0, "std": 3.0},
                            "link1_rho_pct": {"distribution": "normal", "mean": 0.0, "std": 5.0, "low": -2.0,
                                              "high": 4.0},
                            "elements_per_link": {"distribution": "uniform", "low": 4, "high": 6}}, samples=n)
    s = draw_samples(sp)
    u = np.array([x.values["link1_E_pct"] for x in s])
    g = np.array([x.values["link2_E_pct"] for x in s])
    t = np.array([x.values["link1_rho_pct"] for x in s])
    e = np.array([x.values["elements_per_link"] for x in s])
    # uniform on [-10, 10]: mean 0, std 20/sqrt(12); 4-sigma bounds on the sample mean
    assert abs(u.mean()) < 4 * (20 / math.sqrt(12)) / math.sqrt(n) and u.min() >= -10 and u.max() <= 10
    assert abs(u.std() - 20 / math.sqrt(12)) < 0.1
    assert abs(g.mean() - 2.0) < 4 * 3.0 / math.sqrt(n) and abs(g.std() - 3.0) < 0.15
    assert t.min() >= -2.0 and t.max() <= 4.0
    pay = draw_samples(sweep(design_dir, {"payload_mass": {"distribution": "normal", "mean": 0.0, "std": 0.01}},
                             samples=500))
    assert min(x.values["payload_mass"] for x in pay) >= 0.0               # truncated at the physical bound
    assert set(e) == {4, 5, 6}                                          # both ends included
    assert all(type(x.values["elements_per_link"]) is int for x in s)


def test_grid_is_cartesian_times_draws(design_dir):
    sp = sweep(design_dir, {"payload_mass": {"distribution": "grid", "low": 0.0, "high": 0.05, "count": 6},
                            "zeta": {"distribution": "grid", "values": [0.001, 0.002]},
                            "link1_E_pct": UNI}, samples=3)
    s = draw_samples(sp)
    assert sp.n_grid_points == 12 and len(s) == 36
    assert sorted({x.values["payload_mass"] for x in s}) == pytest.approx(np.linspace(0, 0.05, 6))
    only_grid = draw_samples(sweep(design_dir, {"payload_mass": {"distribution": "grid", "values": [0.0, 0.01]}},
                                   samples=4))
    assert len(only_grid) == 2                                          # identical samples dropped


# ------------------------------------------------------------------ applying samples
def test_stiffness_and_density_scale_frequencies_exactly(seed_arm):
    from flexctl.plant import build_fe_model, modal_analysis

    arm = replace(seed_arm, elements_per_link=8)
    f0 = modal_analysis(build_fe_model(arm)).frequencies_hz[2:6]
    stiff = apply_to_arm(arm, {"link1_E_pct": 10.0, "link2_E_pct": 10.0})
    heavy = apply_to_arm(arm, {"link1_rho_pct": 21.0, "link2_rho_pct": 21.0})
    assert stiff.link1.youngs_modulus == pytest.approx(77e9) and arm.link1.youngs_modulus == 70e9
    f1 = modal_analysis(build_fe_model(stiff)).frequencies_hz[2:6]
    f2 = modal_analysis(build_fe_model(heavy)).frequencies_hz[2:6]
    np.testing.assert_allclose(f1 / f0, math.sqrt(1.1), rtol=1e-9)     # omega ~ sqrt(E I / rho A)
    np.testing.assert_allclose(f2 / f0, 1 / 1.1, rtol=1e-9)
    pay = apply_to_arm(arm, {"payload_mass": 0.03, "elements_per_link": 5, "joint2_mass": 0.1, "zeta": 0.01})
    assert (pay.payload_mass, pay.elements_per_link, pay.joint2_mass, pay.zeta) == (0.03, 5, 0.1, 0.01)


def test_design_mapping_maneuver_and_seed():
    d = {"design": {"plant": "a.toml"}, "maneuver": {"kind": "waypoints", "theta1_deg": [10.0, 50.0, 90.0],
                                                      "theta2_deg": [0.0, 10.0, 0.0], "times": [0.0, 0.5, 1.0],
                                                      "duration": 1.0}}
    out = apply_to_design_mapping(d, {"maneuver_amplitude_pct": 50.0, "maneuver_duration": 2.0, "noise_seed": 9})
    assert out["maneuver"]["theta1_deg"] == [10.0, 70.0, 130.0] and out["maneuver"]["theta2_deg"] == [0.0, 15.0, 0.0]
    assert out["maneuver"]["times"] == [0.0, 1.0, 2.0] and out["measurements"]["seed"] == 9
    assert d["maneuver"]["theta1_deg"] == [10.0, 50.0, 90.0]           # nominal untouched


def test_dump_toml_round_trips():
    data = {"a": {"x": 1, "y": 2.5e-7, "s": 'q"uote', "l": [1.0, 2.0], "b": True, "n": {"deep": [1, 2]}},
            "top": -3}
    assert tomllib.loads(dump_toml(data, "header\nline")) == data


def test_sample_files_reload_to_the_perturbed_arm(design_dir, seed_arm):
    s = SweepSample("abc", 0, {"payload_mass": 0.03, "link2_rho_pct": -5.0, "noise_seed": 4,
                               "maneuver_amplitude_pct": -50.0})
    d, a = write_sample_files(design_dir / "design.toml", seed_arm, s, design_dir / "s1")
    assert load_arm(a) == apply_to_arm(seed_arm, s.values)
    data = tomllib.loads(d.read_text())
    assert data["design"]["plant"] == "arm.toml" and data["measurements"]["seed"] == 4
    assert data["maneuver"]["theta1_deg"] == [10.0, 50.0] and data["maneuver"]["theta2_deg"] == [0.0, 10.0]


# ------------------------------------------------------------------ rows and store
def _s(i, **v):
    v = v or {"payload_mass": 0.01 * i}
    return SweepSample(sample_id(v), i, v)


def cheap(sample, ctx):
    m = sample.values["payload_mass"]
    if m > 0.035:
        warnings.warn("ill-conditioned", RuntimeWarning)
    if m > 0.085:
        raise np.linalg.LinAlgError("singular matrix")
    f = ctx / math.sqrt(1 + 10 * m)
    out = {"f_hz": f, "pass.f_min": f > 0.8, "margin.f_min": f / 0.8 - 1}
    if m > 0.065:
        out["failure"] = "diverged at t = 0.3 s"
    return out


def test_rows_record_errors_and_divergence_with_reasons():
    ok, _, worker = evaluate_row(_s(1), cheap, 1.0)
    assert ok["status"] == "ok" and ok["passed"] is True and worker == "local"
    assert ok["metrics"]["f_hz"] == pytest.approx(1 / math.sqrt(1.1))
    bad, _, _ = evaluate_row(_s(6), cheap, 1.0)
    assert bad["status"] == "ok" and bad["passed"] is False              # 1/sqrt(1.6) < 0.8
    assert ok["warnings"] == [] and bad["warnings"] == ["RuntimeWarning: ill-conditioned"]
    div, _, _ = evaluate_row(_s(7), cheap, 1.0)
    assert div["status"] == "failed" and div["reason"] == "diverged at t = 0.3 s" and "f_hz" in div["metrics"]
    err, _, _ = evaluate_row(_s(9), cheap, 1.0)
    assert err["status"] == "failed" and err["reason"] == "LinAlgError: singular matrix" and err["passed"] is False


def test_store_writes_once_repairs_torn_line_and_retries_failed(tmp_path):
    rows = [evaluate_row(_s(i), cheap, 1.0)[0] for i in range(10)]
    with ResultStore.open(tmp_path) as st:
        assert all(st.write(r) for r in rows[:6])
        assert not st.write(rows[0])                                      # a retried task: written once
    path = tmp_path / "results.jsonl"
    with open(path, "a") as fh:
        fh.write(json.dumps(rows[6])[:40])                                # killed while writing
    with ResultStore.open(tmp_path) as st:
        assert st.done == {r["id"] for r in rows[:6]}
        st.write(rows[6])
    assert [r["id"] for r in read_rows(path)] == [r["id"] for r in rows[:7]]
    assert all(line.startswith("{") for line in path.read_text().splitlines())
    run = run_serial([_s(i) for i in range(10)], cheap, 1.0, tmp_path)
    assert (run.ran, run.skipped) == (3, 7)
    got = read_rows(path)
    assert sorted(r["id"] for r in got) == sorted(r["id"] for r in rows)
    assert [r for r in got if r["status"] == "failed"][0]["reason"].startswith("diverged")
    run = run_serial([_s(i) for i in range(10)], cheap, 1.0, tmp_path, retry_failed=True)
    assert (run.ran, run.skipped) == (3, 7) and len(read_rows(path)) == 10


# ------------------------------------------------------------------ summary and report
def test_boundary_known_answers():
    b = boundary("payload_mass", [0.03, 0.0, 0.01, 0.02, 0.04], [True, True, True, False, False])
    assert (b.pass_up_to, b.first_failure_above, b.pass_down_to, b.last_failure_below) == (0.01, 0.02, None, 0.04)
    assert boundary("zeta", [1.0, 2.0], [True, True]).pass_up_to == 2.0
    assert boundary("zeta", [1.0, 2.0], [False, True]).pass_up_to is None


def test_summary_and_self_contained_report(tmp_path):
    samples = [_s(i) for i in range(10)]
    run_serial(samples, cheap, 1.0, tmp_path)
    s = summarize(read_rows(tmp_path / "results.jsonl"), parameters=["payload_mass"], name="t", worst=3)
    # f = 1/sqrt(1 + 10 m) > 0.8  <=>  m < 0.05625: samples 0..5 pass, 6 fails, 7..9 failed
    assert (s.n_samples, s.n_ok, s.n_failed, s.n_passed) == (10, 7, 3, 6)
    (req,) = s.requirements
    assert (req.name, req.passed, req.evaluated, req.not_evaluated) == ("f_min", 6, 9, 1)  # 7, 8 diverged
    b = s.boundary_of("payload_mass")
    assert b.pass_up_to == pytest.approx(0.05) and b.first_failure_above == pytest.approx(0.06)
    assert [r["index"] for r in s.worst] == [8, 7, 9]     # failed first, least margin first
    s2 = summarize(read_rows(tmp_path / "results.jsonl"), parameters=["payload_mass"], worst=5)
    assert [r["index"] for r in s2.worst] == [8, 7, 9, 6, 5]             # then non-passing, then least margin
    text = render_sweep_report(s, header={"seed": 7}, commands={s.worst[0]["id"]: ["flexctl sweep x --only y"]})
    pngs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(pngs) == 2 and all(base64.b64decode(p).startswith(b"\x89PNG") for p in pngs)
    assert "http" not in text.replace("http-equiv", "") and "flexctl sweep x --only y" in text
    assert "LinAlgError: singular matrix" in text and "6 of 10 samples" in text
    assert "Largest payload that still passes: 50 g" in text and "first failure is at 60 g" in text
    assert render_sweep_report(s, header={}, commands={}) == render_sweep_report(s, header={}, commands={})


# ------------------------------------------------------------------ CLI (serial, cheap evaluation)
CHEAP_MOD = '''
import math
def evaluate(sample, ctx):
    m = sample.values["payload_mass"]
    f = 1.0 / math.sqrt(1.0 + 10.0 * m)
    return {"f": f, "pass.f": f > 0.8, "margin.f": f / 0.8 - 1.0, "value.f": f}
'''


@pytest.fixture()
def cli_sweep(design_dir, monkeypatch):
    (design_dir / "cheap_eval_mod.py").write_text(CHEAP_MOD)
    monkeypatch.syspath_prepend(str(design_dir))
    f = design_dir / "s.toml"
    f.write_text('[sweep]\nname = "c"\ndesign = "design.toml"\nseed = 3\n[parameters.payload_mass]\n'
                 'distribution = "grid"\nlow = 0.0\nhigh = 0.1\ncount = 11\n')
    return f


def test_cli_serial_sweep_resume_report_and_manifest(cli_sweep, capsys):
    out = cli_sweep.parent / "out"
    args = ["sweep", str(cli_sweep), "--workers", "0", "--out", str(out), "--evaluate", "cheap_eval_mod:evaluate",
            "--no-progress", "--json"]
    assert main(args) == 1                                               # some samples fail: exit 1
    info = json.loads(capsys.readouterr().out)
    # f > 0.8 <=> m < 0.05625: payloads 0..50 g pass, 60..100 g fail
    assert (info["samples"], info["passed"], info["ran"]) == (11, 6, 11)
    assert info["boundaries"]["payload_mass"]["pass_up_to"] == pytest.approx(0.05)
    assert info["boundaries"]["payload_mass"]["first_failure_above"] == pytest.approx(0.06)
    assert (out / "results.parquet").exists() and (out / "report.html").exists()
    import pyarrow.parquet as pq
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert len(t["id"]) == 11 and t["metric.f"][0] == pytest.approx(1.0)
    assert main(args) == 1 and json.loads(capsys.readouterr().out)["skipped"] == 11
    assert main(args[:-1] + ["--report-only"]) == 1
    assert "6/11 samples pass" in capsys.readouterr().out
    cli_sweep.write_text(cli_sweep.read_text().replace("seed = 3", "seed = 4"))
    assert main(args) == 2                                               # another sweep in the same folder
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep.json" in err and "--restart" in err
    assert main(args + ["--restart"]) == 1 and json.loads(capsys.readouterr().out)["ran"] == 11
    mod = cli_sweep.parent / "cheap_eval_mod.py"
    mod.write_text(mod.read_text() + "\n# changed\n")                  # other code computed these rows
    assert main(args) == 2 and "'code'" in capsys.readouterr().err


def test_cli_only_and_bad_id(cli_sweep, capsys):
    from flexctl.sweep import load_sweep

    sid = draw_samples(load_sweep(cli_sweep))[6].id
    base = ["sweep", str(cli_sweep), "--workers", "0", "--evaluate", "cheap_eval_mod:evaluate"]
    assert main(base + ["--only", sid]) == 1
    row = json.loads(capsys.readouterr().out)
    assert row["params"]["payload_mass"] == pytest.approx(0.06) and row["metrics"]["f"] == pytest.approx(1 / 1.6**0.5)
    assert main(base + ["--only", "deadbeef"]) == 2 and "--only" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:                                 # argparse: one line, exit 2
        main(["sweep", str(cli_sweep), "--workers", "-1"])
    assert e.value.code == 2 and "--workers" in capsys.readouterr().err


def test_progress_line_counts():
    import io

    from flexctl._progress import Progress

    buf = io.StringIO()
    p = Progress(5, skipped=2, stream=buf, interval=0.0)
    for status, ok in (("ok", True), ("failed", False), ("ok", False)):
        p.update(status, ok)
    assert "3/5 (+2 on disk): 2 completed (1 pass), 1 failed, 2 remaining" in buf.getvalue().splitlines()[-1]


def test_flatten_results_keys_margins_and_divergence():
    from types import SimpleNamespace

    from flexctl.sweep.evaluate import _prefixed, flatten_results

    ok = SimpleNamespace(
        metrics={"tip_error_max_m": 0.002, "torque_peak_Nm": [0.8, 0.3], "residual_window_s": [1.5, 2.0],
                 "complete": True, "closed_loop": {"min_damping": 0.004, "spectral_radius": 0.99, "least_damped": []}},
        checks=[{"name": "residual_vibration_mm", "value": 0.2, "limit": 0.5, "unit": "mm", "passed": True},
                {"name": "min_damping", "value": 0.004, "limit": 0.001, "unit": "1", "passed": True},
                {"name": "settling_time", "value": None, "limit": 0.8, "unit": "s", "passed": False},
                {"name": "no_divergence", "value": 0.0, "limit": 0.0, "unit": "", "passed": True}],
        diverged=False, reason="")
    bad = SimpleNamespace(metrics={}, checks=[{"name": "no_divergence", "value": 1.0, "limit": 0.0, "unit": "",
                                               "passed": False}], diverged=True, reason="|tip| > 0.2 m at t = 0.1 s")
    m = flatten_results({"linear": ok, "nonlinear": bad})
    assert m["linear.tip_error_max_m"] == 0.002 and m["linear.torque_peak_Nm.2"] == 0.3
    assert "linear.residual_window_s.1" not in m and "linear.complete" not in m
    assert m["linear.closed_loop.min_damping"] == 0.004 and m["linear.closed_loop.spectral_radius"] == 0.99
    assert m["margin.linear.residual_vibration_mm"] == pytest.approx(0.6)     # 1 - 0.2/0.5
    assert m["margin.linear.min_damping"] == pytest.approx(3.0)            # 0.004/0.001 - 1
    assert m["margin.linear.settling_time"] is None and m["value.linear.settling_time"] is None
    assert "margin.linear.no_divergence" not in m and m["pass.nonlinear.no_divergence"] is False
    assert m["failure"] == "nonlinear: diverged: |tip| > 0.2 m at t = 0.1 s"
    p = _prefixed("lqg", {"pass.linear.x": True, "margin.linear.x": 0.5, "linear.y": 1.0})
    assert p == {"pass.lqg/linear.x": True, "margin.lqg/linear.x": 0.5, "lqg/linear.y": 1.0}


def test_per_design_boundaries():
    rows = []
    for i in range(6):
        m = 0.01 * i
        rows.append({"id": str(i), "index": i, "status": "ok", "params": {"payload_mass": m}, "reason": None,
                     "metrics": {"pass.lqg/linear.x": m <= 0.04, "pass.hinf/linear.x": m <= 0.02},
                     "passed": m <= 0.02, "warnings": []})
    s = summarize(rows, parameters=["payload_mass"])
    assert s.boundary_of("payload_mass").pass_up_to == pytest.approx(0.02)              # every design
    assert s.design_boundaries["lqg"][0].pass_up_to == pytest.approx(0.04)
    assert s.design_boundaries["hinf"][0].first_failure_above == pytest.approx(0.03)
    assert "<td>lqg</td><td>payload_mass (kg)</td><td>0.04</td>" in render_sweep_report(s, header={}, commands={},
                                                                                          figures=False)


def test_modes_evaluation_known_scaling(seed_arm):
    from flexctl.sweep import modes

    arm = replace(seed_arm, elements_per_link=8)
    ctx = modes.ModesContext(arm, tuple(float(f) for f in modes._frequencies(arm)))
    v = {"link1_E_pct": 21.0, "link2_E_pct": 21.0}
    m = modes.evaluate(SweepSample(sample_id(v), 0, v), ctx)
    for k in range(1, 5):                                                 # omega ~ sqrt(E): +10 % exactly
        assert m[f"f{k}_shift_pct"] == pytest.approx(10.0, rel=1e-8)
    assert m["f1_hz"] == pytest.approx(1.1 * ctx.nominal_hz[0], rel=1e-10)
