"""flexctl tune on a small known problem: one flexible mode in the design model, two tuned weights.

The arm has a stiff first link (E = 2e12 Pa) and 10 elements per link, so that its first
flexible mode (12.1 Hz) is the one the 3-mode design model keeps and the next (34 Hz) is far
above the move's content; the uncertainty set is the payload 0-5 g known to the
feed-forward (two vertices, plus the nominal arm).  Tuned: the tip-error weight ``q_tip``
and the filter's assumed measurement noise.  The start point (q_tip = 1e5, noise 0.1) is
unstable on the full linear plant (the 34 Hz mode, spillover); a band around noise ~1
meets every requirement.
"""
from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from conftest import SEED

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

DESIGN = """
[design]
name = "small"
plant = "arm.toml"
controller = "lqg"
sample_time = 0.001

[reduction]
method = "modal"
modes = 3

[measurements]
outputs = ["theta1", "alpha", "tip_deflection"]
noise_std = [0.0, 0.0, 0.0]

[maneuver]
kind = "quintic"
theta1_deg = [0.0, 90.0]
theta2_deg = [0.0, 0.0]
duration = 1.0
hold = 1.0

[limits]
torque = [1.0, 0.5]

[requirements]
residual_vibration_mm = {residual}
settling_time = 1.5
settling_band_mm = 2.0
final_tip_error_mm = 1.0

[lqg]
q_joint = [100.0, 100.0]     # comment kept
q_joint_rate = [0.0, 0.0]
q_tip_deflection = 0.0
r = [100.0, 100.0]
process_noise = [1e-8, 1e-8]
measurement_noise = [0.1]
q_tip = 1e5
rolloff_hz = 10.0
process_noise_states = 0.0
feedforward_disturbance = 1.0

[uncertainty]
samples = 0
map = [2, 2]
[uncertainty.payload_mass]
range = [0.0, 0.005]
known = true

[tune]
budget = 16
seed = 3
popsize = 4
confirm_worst = 0
[tune.q_tip]
range = [1e3, 1e7]
[tune.measurement_noise]
range = [0.01, 10.0]
"""


def _write(folder: Path, residual: float = 0.6, extra: str = "") -> Path:
    arm = SEED.read_text()
    arm = arm.replace("elements_per_link = 50", "elements_per_link = 10")
    head, tail = arm.split("[link2]")
    head = head.replace("youngs_modulus = 70e9", "youngs_modulus = 2e12")
    (folder / "arm.toml").write_text(head + "[link2]" + tail)
    p = folder / "small.toml"
    p.write_text(DESIGN.replace("{residual}", str(residual)) + extra)
    return p


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from flexctl.design import load_design
    from flexctl.tune.problem import build_problem

    folder = tmp_path_factory.mktemp("tune")
    spec = load_design(_write(folder))
    return folder, build_problem(spec)


@pytest.fixture(scope="module")
def tuned(small):
    from flexctl.tune.run import Executor, run_tune

    _, problem = small
    with Executor(problem, workers=1) as ex:
        return run_tune(problem, executor=ex, confirm_candidates=False)


def test_arm_has_one_modelled_flexible_mode(small):
    from flexctl.pipeline import modal_for

    _, problem = small
    f = modal_for(problem.spec.arm, CACHE).frequencies_hz
    assert f[2] == pytest.approx(12.1, abs=0.1) and f[3] > 30.0


def test_tuner_finds_a_point_the_start_fails(small, tuned):
    from flexctl.tune.problem import candidate_spec
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.verification.scenarios import verify_scenario

    _, problem = small
    assert tuned.start.values == {"q_tip": 1e5, "measurement_noise": 0.1}
    assert tuned.start.status == "unstable" and tuned.start.rho_max > 1.0
    assert tuned.best.feasible and tuned.best.worst <= 1.0
    assert len(tuned.history) == 16
    # independent check: every scenario of the tuned settings passes every requirement, stable
    p = problem.tune.parameters
    spec = candidate_spec(problem.spec, {q.name: q.setting(tuned.best.values[q.name]) for q in p})
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    for sc in problem.scenarios:
        run = verify_scenario(spec, ctrl, sc, ("linear",), reduced=red, keep_series=False)
        assert run.stable and run.passed("linear"), sc


@pytest.mark.slow
def test_same_seed_same_result(small, tuned):
    from flexctl.tune.run import Executor, run_tune

    _, problem = small
    with Executor(problem, workers=1) as ex:
        again = run_tune(problem, executor=ex, confirm_candidates=False)
    assert [e.values for e in again.history] == [e.values for e in tuned.history]
    assert [e.objective for e in again.history] == [e.objective for e in tuned.history]



def _worker_state(problem, _item):
    """(process id, the problem's token, Ctrl-C handler) in the process that runs a task."""
    import os
    import signal

    return os.getpid(), problem.token, signal.getsignal(signal.SIGINT)


def test_two_workers_give_the_serial_search(small, tuned):
    """--workers 2 evaluates on the scenario stage's pool: two forked processes that hold the problem
    (inherited, only the point is sent), ignore Ctrl-C, and return in order: the same seeded search,
    evaluation for evaluation, as one process."""
    import os
    import signal

    from flexctl.tune.run import Executor, run_tune
    from flexctl.verification.scenarios import _ScenarioPool

    _, problem = small
    with Executor(problem, workers=2) as ex:
        assert isinstance(ex._pool, _ScenarioPool)
        par = run_tune(problem, executor=ex, confirm_candidates=False)
        states = ex.map(_worker_state, range(4))
    assert {pid for pid, _, _ in states} - {os.getpid()} == {pid for pid, _, _ in states}
    assert {tok for _, tok, _ in states} == {problem.token}
    assert {h for _, _, h in states} == {signal.SIG_IGN}
    assert par.workers == 2 and len(par.history) == len(tuned.history) == 16
    assert [e.u for e in par.history] == [e.u for e in tuned.history]
    assert [e.objective for e in par.history] == [e.objective for e in tuned.history]
    assert [e.per_scenario for e in par.history] == [e.per_scenario for e in tuned.history]
    assert par.best.values == tuned.best.values

def test_tuned_file_round_trips(small, tuned):
    """Loading the tuned file and verifying it gives the metrics the tuner measured."""
    from flexctl.cli import main
    from flexctl.design import load_design
    from flexctl.tune.output import write_tuned_design
    from flexctl.tune.problem import build_problem, evaluate_candidate

    folder, problem = small
    out = folder / "sub" / "small_tuned.toml"
    out.parent.mkdir()
    p = problem.tune.parameters
    write_tuned_design(problem.spec, {q.name: q.setting(tuned.best.values[q.name]) for q in p}, out,
                       command="flexctl tune small.toml")
    text = out.read_text()
    assert "# comment kept" in text and 'name = "small_tuned"' in text and 'plant = "../arm.toml"' in text
    spec = load_design(out)
    assert spec.name == "small_tuned" and spec.expected == "pass"
    assert spec.controller_settings["q_tip"] == tuned.best.values["q_tip"]
    assert spec.controller_settings["measurement_noise"] == (tuned.best.values["measurement_noise"],)
    # the tuned file's own start point is the tuned candidate: the same evaluation, bit for bit
    again = evaluate_candidate(build_problem(spec), spec.tune.start(spec.controller_settings))
    assert again.values == tuned.best.values
    assert [w for _, w, _ in again.per_scenario] == [w for _, w, _ in tuned.best.per_scenario]
    # flexctl verify (the nominal arm, and scenario 1 alone) reports the tuner's worst normalized values
    from flexctl.tune.problem import normalized_value

    per = {i: w for i, w, _ in tuned.best.per_scenario}
    for index, extra in ((-1, []), (1, ["--scenario", "1"])):
        buf = io.StringIO()
        with redirect_stdout(buf):
            rc = main(["verify", str(out), "--plant", "linear", "--json"] + extra)
        assert rc == 0
        checks = json.loads(buf.getvalue())["plants"]["linear"]["checks"]
        worst = max(r for r in (normalized_value(c) for c in checks) if r is not None)
        assert worst == pytest.approx(per[index], abs=1e-12)


@pytest.mark.slow
def test_infeasible_requirements_exit_1_name_the_binding_one(tmp_path):
    from flexctl.cli import main
    from flexctl.design import load_design

    design = _write(tmp_path, residual=0.001)
    out = tmp_path / "small_tuned.toml"
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(out), "--budget", "4", "--workers", "1",
                   "--report", str(tmp_path / "report")])
    assert rc == 1
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and "infeasible within 4 evaluations" in lines[0]
    assert ("scenario" in lines[0] or "nominal arm" in lines[0])
    assert "residual_vibration_mm" in lines[0] or "unstable" in lines[0]
    spec = load_design(out)
    assert spec.expected == "fail" and spec.expected_reason.startswith("tuned:")
    summary = json.loads((tmp_path / "report" / "tune.json").read_text())
    assert summary["evaluations"] == 4 and summary["confirmed"] is False
    assert (tmp_path / "report" / "index.html").read_text().count("<img") == 5


@pytest.mark.parametrize("extra_tune, key, allowed", [
    ('[tune.nope]\nrange = [1.0, 2.0]\n', "tune.nope", "numeric key of the [lqg] table"),
    ('[tune.variant]\nrange = [1.0, 2.0]\n', "tune.variant", "numeric key"),
    ('[tune.r]\nrange = [2.0, 1.0]\n', "tune.r.range", "high > low"),
    ('[tune.r]\nrange = [0.0, 1.0]\n', "tune.r.range", "low > 0 with scale = 'log'"),
    ('[tune.r]\nrange = [1.0, 2.0]\nscale = "cubic"\n', "tune.r.scale", "'log', 'linear'"),
    ('[tune.r]\nrange = [-1.0, 2.0]\nscale = "linear"\n', "tune.r.range", "lqg.r must be > 0"),
])
def test_bad_tune_table_is_one_line_exit_2(tmp_path, extra_tune, key, allowed):
    from flexctl.cli import main

    design = _write(tmp_path, extra=extra_tune)
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(tmp_path / "o.toml")])
    assert rc == 2
    line = err.getvalue().strip()
    assert "\n" not in line and f"key '{key}'" in line and allowed in line, line


def test_design_without_tune_table_is_exit_2(tmp_path):
    from flexctl.cli import main

    design = _write(tmp_path)
    design.write_text(design.read_text().split("[tune]")[0])
    err = io.StringIO()
    with redirect_stderr(err):
        rc = main(["tune", str(design)])
    assert rc == 2 and "key 'tune'" in err.getvalue() and err.getvalue().count("\n") == 1


def test_log_scale_mapping_and_rounding():
    from flexctl.spec import TuneParameter

    p = TuneParameter("q_tip", 1e3, 1e7, "log", "float")
    assert p.value(0.0) == 1e3 and p.value(1.0) == 1e7 and p.value(0.5) == 1e5
    assert p.value(0.3) == float(f"{10 ** 4.2:.4g}")
    assert p.unit(1e5) == pytest.approx(0.5, abs=1e-15)
    lin = TuneParameter("horizon", 10, 50, "linear", "int")
    assert lin.value(0.26) == 20.0 and lin.setting(lin.value(0.26)) == 20
    lst = TuneParameter("r", 1.0, 100.0, "log", "list[float]", 2)
    assert lst.setting(10.0) == (10.0, 10.0)



def test_the_binding_check_is_the_worst_and_a_stopped_run_before_a_capped_value():
    from flexctl.tune.problem import RATIO_CAP, worst_check

    def check(name, value, limit, passed):
        return {"name": name, "value": value, "limit": limit, "unit": "", "passed": passed}

    resid = check("residual_vibration_mm", 6.0, 0.5, False)      # 12 x the limit: capped at 10
    damp = check("min_damping", 0.0009, 0.001, False)             # 2 - 0.9 = 1.1
    settle = check("settling_time", None, 1.5, False)             # never settled: 10
    stop = check("no_divergence", 1.0, 0.0, False)                # the run stopped: 10
    stable = check("closed_loop_stable", 0.9999, 1.0, True)       # the hard constraint: not ranked
    assert worst_check([damp, stable]) == ((pytest.approx(1.1, abs=1e-12), False), damp)
    assert worst_check([damp, resid]) == ((RATIO_CAP, False), resid)
    assert worst_check([resid, settle, damp]) == ((RATIO_CAP, True), settle)
    assert worst_check([stop, settle])[1] is stop                 # the first of equal rank
    assert worst_check([stable]) == ((-math.inf, False), None)

def test_unstable_objective_counts_scenarios_then_radius():
    from flexctl.tune.problem import FAILED, RATIO_CAP, UNSTABLE, unstable_objective

    assert unstable_objective(1, 25, 1.0) == UNSTABLE
    assert unstable_objective(3, 25, 1.0004) == pytest.approx(100.0 * (1.0 + 2.0002 / 25.0), rel=1e-14)
    assert unstable_objective(25, 25, 1e6) == pytest.approx(100.0 * (1.0 + 24.5 / 25.0), rel=1e-14)
    # fewer unstable scenarios rank first whatever the radius; at equal count the smaller radius
    assert unstable_objective(1, 25, 1.9) < unstable_objective(2, 25, 1.0) < unstable_objective(2, 25, 1.01)
    # above every stable infeasible value (at most 1 + RATIO_CAP + RATIO_CAP / RATIO_CAP^2), below FAILED
    assert 1.0 + RATIO_CAP + 1.0 / RATIO_CAP < unstable_objective(1, 25, 1.0)
    assert unstable_objective(25, 25, 1e6) < 2 * UNSTABLE < FAILED


def test_an_unstable_candidate_counts_every_unstable_scenario(small):
    """After its first unstable scenario the evaluation computes only the other loops' spectral
    radii: the count and the largest radius equal those of the full scenario runs."""
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.tune.problem import candidate_spec, evaluate_candidate, unstable_objective
    from flexctl.verification.scenarios import verify_scenario

    _, problem = small
    u = problem.tune.start(problem.spec.controller_settings)
    ev = evaluate_candidate(problem, u)
    spec = candidate_spec(problem.spec, {q.name: q.setting(ev.values[q.name]) for q in problem.tune.parameters})
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    rho = [verify_scenario(spec, ctrl, sc, ("linear",), reduced=red, keep_series=False).spectral_radius
           for sc in problem.scenarios]
    # the start's 34 Hz spillover: unstable on the nominal arm and on both payload vertices
    assert [r >= 1.0 for r in rho] == [True, True, True]
    assert ev.status == "unstable" and ev.unstable_count == 3
    assert [p[2] for p in ev.per_scenario] == pytest.approx(rho, rel=1e-12)
    assert [p[1] is None for p in ev.per_scenario] == [False, True, True]
    assert ev.objective == pytest.approx(unstable_objective(3, 3, max(rho)), rel=1e-12)


def test_output_sets_keys_in_their_table_only():
    from flexctl.tune.output import _set_keys

    lines = ["[design]", 'name = "a"  # n', "", "[lqg]", "r = [1.0, 1.0]   # weights", "q_tip = 1.0", "",
             "[tune.r]", "range = [1.0, 2.0]"]
    out = _set_keys(lines, "lqg", {"r": (5.0, 5.0), "rolloff_hz": 3.0})
    assert out[4] == "r = [5.0, 5.0]   # weights"
    assert out[6] == "rolloff_hz = 3.0" and out[8] == "[tune.r]" and out[9] == "range = [1.0, 2.0]"
    assert _set_keys(["[design]", "name = 1"], "lqg", {"r": 2.0})[-2:] == ["[lqg]", "r = 2.0"]


@pytest.mark.slow
def test_dask_client_gives_the_same_evaluations(small):
    """--scheduler: the candidates evaluated on Dask workers (the sweep's client) equal the in-process ones."""
    from flexctl.sweep.runner import make_client
    from flexctl.tune.problem import evaluate_candidate
    from flexctl.tune.run import Executor

    _, problem = small
    pts = [(0.5, 0.5), (0.3, 0.7)]
    client = make_client(None, workers=1)
    try:
        with Executor(problem, client=client) as ex:
            remote = ex.map(evaluate_candidate, pts)
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    local = [evaluate_candidate(problem, p) for p in pts]
    assert [e.objective for e in remote] == [e.objective for e in local]
    assert [e.values for e in remote] == [e.values for e in local]


@pytest.mark.slow
def test_only_a_confirmed_candidate_is_written_as_passing(tmp_path):
    """The small problem's feasible candidates (full linear plant) miss the final tip error on the
    nonlinear plant (the stiff-link arm's large-rotation geometry): exit 1, the line names the
    nonlinear check, the file is marked expected = 'fail'."""
    from flexctl.cli import main
    from flexctl.design import load_design

    design = _write(tmp_path)
    out = tmp_path / "small_tuned.toml"
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(out), "--workers", "1", "--report", str(tmp_path / "r")])
    line = err.getvalue().strip()
    assert rc == 1 and "\n" not in line
    assert "on the full linear plants but fails on the nonlinear plant" in line, line
    spec = load_design(out)
    assert spec.expected == "fail" and "nonlinear" in spec.expected_reason
    summary = json.loads((tmp_path / "r" / "tune.json").read_text())
    assert summary["best"]["status"] == "feasible" and summary["confirmed"] is False
    assert 1 <= len(summary["attempts"]) <= 2     # the best feasible candidates, at most two
    plants = {p for a in summary["attempts"] for r in a["runs"] for p in r["records"]}
    assert plants == {"reduced", "nonlinear"}


def test_a_start_whose_synthesis_fails_gets_a_report_without_its_heat_maps(tmp_path):
    """Measuring the tip deflection alone leaves the LQR without a stabilizing solution: every candidate
    fails, the run is infeasible (exit 1), and the tuning report is written with one sentence per
    candidate instead of heat maps it cannot have."""
    from flexctl.cli import main

    design = _write(tmp_path)
    text = design.read_text().replace('outputs = ["theta1", "alpha", "tip_deflection"]', 'outputs = ["tip_deflection"]')
    design.write_text(text.replace("noise_std = [0.0, 0.0, 0.0]", "noise_std = [0.0]"))
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(tmp_path / "t.toml"), "--budget", "2", "--workers", "1",
                   "--report", str(tmp_path / "report")])
    assert rc == 1
    assert "every candidate's synthesis failed" in err.getvalue()
    page = (tmp_path / "report" / "index.html").read_text()
    assert page.count("has no heat map: its synthesis fails (SynthesisError") == 2
    assert "<img" in page and page.count("<img") == 1        # the objective figure only
