"""Bad command-line input found before any work: one line, exit 2, nothing written.

Each case runs ``flexctl.cli.main`` in this process.  An output location that cannot be
written (a file where a folder is wanted, a folder under a file, a folder where a file is
wanted) and an unreachable ``--scheduler`` are refused before the command computes or writes
anything, and the refusal leaves no file or folder behind.
"""
from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest

from conftest import one_line_error

from flexctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "designs" / "seed_arm.toml")
LQG = str(ROOT / "designs" / "lqg.toml")
TUNE_START = str(ROOT / "designs" / "lqg_robust_start.toml")
SWEEP = str(ROOT / "designs" / "sweep_payload.toml")




@pytest.fixture()
def blocker(tmp_path, monkeypatch):
    """A plain file ``blocker`` in an otherwise empty working folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker").write_text("not a folder\n")
    return tmp_path / "blocker"


def _left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


#: commands with a ``--out DIR`` folder, each as cheap as it gets
_FOLDER_COMMANDS = {
    "converge": ["converge", SEED, "--elements", "2,3"],
    "reduce": ["reduce", SEED, "--elements", "4", "--method", "modal", "--modes", "3"],
    "simulate": ["simulate", SEED, "--input", "pulse", "--plant", "linear", "--elements", "4",
                 "--duration", "0.01"],
    "verify": ["verify", LQG, "--plant", "reduced"],
    "sweep": ["sweep", SWEEP, "--workers", "0"],
}


@pytest.mark.parametrize("command", sorted(_FOLDER_COMMANDS))
def test_out_folder_that_is_a_file(command, blocker, capsys):
    one_line_error(capsys, [*_FOLDER_COMMANDS[command], "--out", "blocker"],
                    f"flexctl {command}: error:", "'--out'", "'blocker'", "a writable folder (this is a file)")
    assert _left(blocker.parent) == ["blocker"]


@pytest.mark.parametrize("command", sorted(_FOLDER_COMMANDS))
def test_out_folder_under_a_file(command, blocker, capsys):
    one_line_error(capsys, [*_FOLDER_COMMANDS[command], "--out", "blocker/figs"],
                    "'--out'", "'blocker/figs'", "a writable folder (blocker is a file)")
    assert _left(blocker.parent) == ["blocker"]


def _bench_dir(tmp_path: Path) -> Path:
    """A benchmarks folder whose one script leaves a marker file when it runs."""
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    (folder / "bench_marker.py").write_text(
        "from pathlib import Path\n"
        "Path(__file__).with_name('ran').write_text('1')\n"
        "print('{\"ratio\": 1.0}')\n")
    return folder


def test_bench_out_folder_is_refused_before_any_benchmark(blocker, capsys):
    folder = _bench_dir(blocker.parent)
    (blocker.parent / "results").mkdir()
    one_line_error(capsys, ["bench", "--dir", str(folder), "--out", "results"],
                    "'--out'", "'results'", "a file to write (this is a folder)")
    assert not (folder / "ran").exists()
    assert _left(blocker.parent / "results") == []


def test_bench_out_under_a_file_is_refused_before_any_benchmark(blocker, capsys):
    folder = _bench_dir(blocker.parent)
    one_line_error(capsys, ["bench", "--dir", str(folder), "--out", "blocker/bench.json"],
                    "'--out'", "a file in a writable folder (blocker is a file)")
    assert not (folder / "ran").exists()


def test_bench_out_in_a_new_folder_is_written(blocker, capsys):
    """The check refuses only what cannot be written: a missing folder is made by the run."""
    folder = _bench_dir(blocker.parent)
    assert main(["bench", "--dir", str(folder), "--out", "new/bench.json"]) == 0
    assert (folder / "ran").exists()
    assert (blocker.parent / "new" / "bench.json").is_file()
    assert (blocker.parent / "new" / "bench.md").is_file()


def test_tune_out_that_is_a_folder(blocker, capsys):
    (blocker.parent / "tuned").mkdir()
    one_line_error(capsys, ["tune", TUNE_START, "--out", "tuned", "--budget", "1", "--workers", "1"],
                    "flexctl tune: error:", "'--out'", "'tuned'", "a file to write (this is a folder)")
    assert _left(blocker.parent) == ["blocker", "tuned"]
    assert _left(blocker.parent / "tuned") == []


@pytest.mark.parametrize("report, allowed", [
    ("blocker", "a writable folder (this is a file)"),
    ("blocker/tune", "a writable folder (blocker is a file)"),
])
def test_tune_report_folder_that_cannot_be_written(report, allowed, blocker, capsys):
    one_line_error(capsys, ["tune", TUNE_START, "--out", "t.toml", "--report", report, "--budget", "1",
                             "--workers", "1"], "'--report'", f"'{report}'", allowed)
    assert _left(blocker.parent) == ["blocker"]          # no tuned design written either


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_tune_unreachable_scheduler(blocker, capsys):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    one_line_error(capsys, ["tune", TUNE_START, "--out", "t.toml", "--scheduler", address, "--budget", "1"],
                    "'--scheduler'", f"'{address}'", "a reachable Dask scheduler address",
                    "nothing accepts connections")
    assert _left(blocker.parent) == ["blocker"]


@pytest.mark.skipif(sys.platform != "linux", reason="/proc refuses new files only on Linux")
def test_out_folder_where_no_file_can_be_created(blocker, capsys):
    one_line_error(capsys, [*_FOLDER_COMMANDS["converge"], "--out", "/proc/flexctl-figures"],
                    "'--out'", "'/proc/flexctl-figures'", "a writable folder (no file can be created in /proc")


@pytest.mark.parametrize("source, old, new, key, allowed", [
    ("lqg.toml", "[lqg]", "[lqgg]", "'lqgg'", "allowed keys here: design, hinf, limits, lqg,"),
    ("lqg.toml", "[maneuver]", "[maneuver]\n[maneuver.x]", "'maneuver.x'", "allowed keys here: duration, hold,"),
    ("seed_arm.toml", "[link2]", "[link3]", "'link3'", "allowed keys here: arm, link1, link2, masses"),
    ("lqg.toml", "[lqg]", "[[lqgg]]", "'lqgg'", "allowed keys here:"),
])
def test_misspelt_table_is_named_not_dumped(source, old, new, key, allowed, tmp_path, capsys):
    """A misspelt [section] is an unknown key holding a whole table: the line shows it as a table,
    not the section's every key and value."""
    text = (ROOT / "designs" / source).read_text()
    assert text.count(old) == 1
    (tmp_path / "seed_arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    path = tmp_path / "typo.toml"
    path.write_text(text.replace(old, new))
    shown = "'<array of tables>'" if new.startswith("[[") else "'<table>'"
    err = one_line_error(capsys, ["design", "--check", str(path)], f"{path}: key {key}: value {shown}: unknown key",
                          allowed)
    assert "{" not in err and len(err) < 300, err


def test_bench_only_names_the_benchmark_as_written(blocker, capsys):
    folder = _bench_dir(blocker.parent)
    one_line_error(capsys, ["bench", "--dir", str(folder), "--only", "nope", "--out", "b.json"],
                    "key '--only': value 'nope': one of marker")
    assert not (folder / "ran").exists()


@pytest.mark.parametrize("out", ["never_ran", "empty"])
def test_sweep_report_only_without_results(out, blocker, capsys):
    """--report-only on a folder with no results of the sweep reports nothing (it wrote an empty
    report of 0/0 samples, 'passes up to None', and exit 1)."""
    (blocker.parent / "empty").mkdir()
    one_line_error(capsys, ["sweep", SWEEP, "--report-only", "--out", out],
                    "key '--report-only'", f"value '{out}'", "results.jsonl has none; run the sweep first")
    assert _left(blocker.parent) == ["blocker", "empty"] and _left(blocker.parent / "empty") == []


def _unsynthesizable(folder: Path) -> Path:
    """lqg.toml measuring the tip deflection alone: the rigid-body modes are unobservable, so the
    filter's Riccati equation has no stabilizing solution (a SynthesisError within seconds)."""
    text = (ROOT / "designs" / "lqg.toml").read_text()
    for old, new in (('outputs = ["theta1", "alpha", "tip_deflection"]', 'outputs = ["tip_deflection"]'),
                     ("noise_std = [1e-5, 1e-5, 1e-5]", "noise_std = [1e-5]")):
        assert text.count(old) == 1
        text = text.replace(old, new)
    (folder / "seed_arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    (folder / "blind.toml").write_text(text)
    return folder / "blind.toml"


def test_export_of_a_design_without_a_controller(blocker, capsys):
    design = _unsynthesizable(blocker.parent)
    one_line_error(capsys, ["export", str(design), "--format", "json", "--out", "exported"],
                    "flexctl export: error:", "blind.toml: synthesis failed:", "no stabilizing solution")
    assert not (blocker.parent / "exported").exists()           # no empty output folder either


def test_sweep_of_a_design_without_a_controller(blocker, capsys):
    _unsynthesizable(blocker.parent)
    (blocker.parent / "sweep.toml").write_text(
        '[sweep]\nname = "blind"\ndesign = "blind.toml"\nseed = 1\nsamples = 1\nplants = ["linear"]\n'
        '[parameters.payload_mass]\ndistribution = "uniform"\nlow = 0.0\nhigh = 0.01\n')
    one_line_error(capsys, ["sweep", "sweep.toml", "--workers", "0", "--out", "out", "--no-progress"],
                    "flexctl sweep: error:", "blind.toml: synthesis failed:")
    assert not (blocker.parent / "out").exists()


@pytest.mark.parametrize("argv, key, value, need", [
    (["--plant", "linear", "--dt", "1e-7", "--duration", "0.2"], "--dt", "1e-07", "2e+06 controller samples (budget 1e+06)"),
    (["--plant", "both", "--duration", "1e6"], "--duration", "1000000.0", "2e+09 nonlinear integrator steps (budget 4e+06)"),
    (["--plant", "nonlinear", "--dt", "1e-12"], "--dt", "1e-12", "2e+12 nonlinear integrator steps (budget 4e+06)"),
])
def test_simulate_beyond_the_step_budget_is_refused_before_it_starts(argv, key, value, need, capsys):
    """Refused before the time grid and the input are allocated (2e12 steps would be 16 TB)."""
    one_line_error(capsys, ["simulate", SEED, "--input", "pulse", "--elements", "4", *argv],
                    f"key '{key}': value {value}:", need, "a longer --dt or a shorter --duration")


def test_converge_meshes_are_held_to_the_fe_size_budget_as_modes_is(capsys):
    """Each mesh of the study is refused as ``modes --elements`` refuses it (the study ran a
    2000-element dense eigen-analysis, 5e12 operations, before)."""
    modes = one_line_error(capsys, ["modes", SEED, "--elements", "2000"], "5.1e+12 floating-point operations")
    conv = one_line_error(capsys, ["converge", SEED, "--elements", "2,3,2000"],
                           "argument --elements: '2,3,2000': 2000 elements per link:")
    assert modes.split("'2000': ", 1)[1] == conv.split("2000 elements per link: ", 1)[1]


def test_reduce_of_a_sweep_file_names_both_kinds_it_takes(capsys):
    """reduce takes an arm file or a controller design: the line says so (it said 'an arm file
    has [arm], ...' as if only an arm file were taken)."""
    one_line_error(capsys, ["reduce", SWEEP], "key '[sweep]'",
                    "this is a sweep file; flexctl reduce takes an arm file ([arm], [link1], [link2] and [masses]) "
                    "or a controller design ([design]")


# --------------------------------------------------------------------------- the Python API
# Wrong arguments to the documented entry points raise the project's DesignError (a ValueError)
# naming the argument, the value and what is allowed, or a TypeError naming the type wanted,
# before anything is computed: no numpy error from deep inside, no silent nonsense.

@pytest.fixture(scope="module")
def coarse():
    import flexctl

    arm = flexctl.load_arm(SEED).with_(elements_per_link=4)
    modal = flexctl.modal_analysis(flexctl.build_fe_model(arm))
    red = flexctl.reduce_model(modal, n_modes=6, measure=False)
    spec = flexctl.load_design(LQG)
    K = flexctl.lqg(red.system, spec.measurements.outputs, spec.controller_settings, 1e-3)
    return arm, modal, red, spec, K


def _design_error(call, key: str, *fragments: str) -> str:
    from flexctl.exceptions import DesignError

    with pytest.raises(DesignError) as info:
        call()
    text = str(info.value)
    assert info.value.key == key and "\n" not in text, text
    for f in fragments:
        assert f in text, (f, text)
    return text


@pytest.mark.parametrize("dt, allowed", [
    (0.0, "must be > 0"), (-1e-3, "must be > 0"), (float("nan"), "finite"), (10.0, "<= 1 s"), ("1e-3", "a number"),
])
def test_sample_time_is_checked_as_in_a_design_file(coarse, dt, allowed):
    import flexctl

    arm, _, red, spec, _ = coarse
    _design_error(lambda: flexctl.lqg(red.system, ("theta1", "alpha"), spec.controller_settings, dt), "dt", allowed)
    _design_error(lambda: flexctl.reference(arm, spec.maneuver, dt), "dt", allowed)


def test_sample_time_as_a_numpy_number_is_taken(coarse):
    import numpy as np

    import flexctl

    arm, _, _, spec, K = coarse
    assert flexctl.reference(arm, spec.maneuver, np.float32(1e-3)).dt == pytest.approx(1e-3, rel=1e-7)


@pytest.mark.parametrize("limit, allowed", [
    ((-1.0, 0.5), "must be > 0"), ((1.0, 0.0), "must be > 0"), (1.0, "non-empty list of numbers"),
    ((1.0, 0.5, 0.5), "value [1.0, 0.5, 0.5]: one value or 2 values (one per torque: tau1, tau2)"),
])
def test_torque_limit_is_one_positive_limit_per_joint(coarse, limit, allowed):
    import flexctl

    arm, _, red, spec, K = coarse
    ref = flexctl.reference(arm, spec.maneuver, 1e-3)
    _design_error(lambda: flexctl.verify(K, red.system, ref, limit), "torque_limit", allowed)
    _design_error(lambda: flexctl.mpc(red.system, ("theta1", "alpha"), flexctl.MPCSettings(), 5e-3, limit),
                  "torque_limit", allowed)


def test_torque_limit_as_a_numpy_array_is_taken(coarse):
    import numpy as np

    import flexctl

    arm, _, red, spec, K = coarse
    ref = flexctl.reference(arm, spec.maneuver, 1e-3)
    a = flexctl.verify(K, red.system, ref, np.array([1.0, 0.5]), name="reduced")
    b = flexctl.verify(K, red.system, ref, (1.0, 0.5), name="reduced")
    assert a.final_tip_error_mm == b.final_tip_error_mm


def test_negative_noise_is_refused(coarse):
    import flexctl

    _, _, red, spec, _ = coarse
    _design_error(lambda: flexctl.lqg(red.system, ("theta1", "alpha"), spec.controller_settings, 1e-3,
                                      noise_std=(-1e-5, 1e-5)), "noise_std", "must be >= 0")
    _design_error(lambda: flexctl.lqg(red.system, ("theta1", "alpha"), spec.controller_settings, 1e-3,
                                      noise_std=(1e-5,) * 3), "noise_std", "2 values, one per measurement (theta1, alpha)")


def test_one_string_is_not_read_letter_by_letter(coarse, tmp_path):
    import flexctl

    _, modal, red, spec, _ = coarse
    _design_error(lambda: flexctl.lqg(red.system, "theta1", spec.controller_settings, 1e-3), "measurements",
                  "not one string: ('theta1',)")
    _design_error(lambda: flexctl.full_plant(modal, "tip"), "outputs", "not one string")
    _design_error(lambda: flexctl.run_report(LQG, tmp_path / "r"), "designs",
                  "a sequence (tuple or list) of design files, not one string")
    assert _left(tmp_path) == []


def test_reference_at_another_rate_names_both_rates(coarse):
    import flexctl

    arm, _, red, spec, K = coarse
    text = _design_error(lambda: flexctl.verify(K, red.system, flexctl.reference(arm, spec.maneuver, 2e-3), (1.0, 0.5)),
                         "reference.dt", "value 0.002", "the controller runs at 0.001 s")
    assert "flexctl.reference(arm, maneuver, 0.001)" in text


@pytest.mark.parametrize("call, fragment", [
    (lambda flexctl, c: flexctl.build_fe_model(SEED), "build_fe_model: arm must be ArmParams (flexctl.load_arm(path)), not str"),
    (lambda flexctl, c: flexctl.modal_analysis(c[0]), "modal_analysis: fe must be FEModel"),
    (lambda flexctl, c: flexctl.full_plant(flexctl.build_fe_model(c[0])), "full_plant: modal must be ModalModel"),
    (lambda flexctl, c: flexctl.reduce_model(c[0]), "reduce_model: modal must be ModalModel"),
    (lambda flexctl, c: flexctl.reference(SEED, c[3].maneuver, 1e-3), "reference: arm must be ArmParams"),
    (lambda flexctl, c: flexctl.reference(c[0], {"kind": "quintic"}, 1e-3), "reference: maneuver must be ManeuverSpec"),
    (lambda flexctl, c: flexctl.verify(c[4], c[2].system, flexctl.reference(c[0], c[3].maneuver, 1e-3), (1.0, 0.5),
                                       requirements={"settling_time": 1.0}),
     "verify: requirements must be Requirements (flexctl.Requirements(...)), not dict"),
    (lambda flexctl, c: flexctl.verify(c[4].lti, c[2].system, flexctl.reference(c[0], c[3].maneuver, 1e-3), (1.0, 0.5)),
     "verify: controller must be Controller"),
])
def test_an_argument_of_the_wrong_type_is_named(coarse, call, fragment):
    import flexctl

    with pytest.raises(TypeError) as info:
        call(flexctl, coarse)
    assert fragment in str(info.value), str(info.value)


@pytest.mark.parametrize("old, new, key, shown, allowed", [
    ("r = [100.0, 100.0]", "r = [" + ", ".join(["1.0"] * 1001) + "]", "lqg.r",
     "'[1.0, 1.0, 1.0, 1.0, ... (1001 values)]'", "must be a list of at most 1000 numbers"),
    ("r = [100.0, 100.0]", "r = [" + ", ".join(["1.0"] * 20 + ["-1.0"]) + "]", "lqg.r",
     "'-1.0 at index 20 of 21'", "must be > 0"),
    ('name = "lqg"', 'name = "' + "a" * 300 + '"', "design.name",
     "'" + "a" * 60 + "... (300 characters)'", "must be at most 120 characters (this one has 300)"),
    ("sample_time = 0.001 ", "sample_time = {a = 1} ", "design.sample_time", "'<table>'", "must be a number"),
], ids=["1001-numbers", "bad-element-21", "name-300-chars", "table-for-number"])
def test_long_or_nested_values_keep_the_line_short(old, new, key, shown, allowed, tmp_path, capsys):
    text = (ROOT / "designs" / "lqg.toml").read_text()
    assert text.count(old) == 1
    (tmp_path / "seed_arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    path = tmp_path / "long.toml"
    path.write_text(text.replace(old, new))
    err = one_line_error(capsys, ["design", "--check", str(path)], f"key '{key}': value {shown}: {allowed}")
    assert len(err) < 300, err


# --------------------------------------------------------------------------- design-file checks

def _edited(folder: Path, source: str, *changes: tuple[str, str]) -> Path:
    """``designs/<source>`` with each ``(old, new)`` text replaced (each ``old`` once), written with
    the seed arm into ``folder``."""
    text = (ROOT / "designs" / source).read_text()
    for old, new in changes:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (folder / "seed_arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    path = folder / "edited.toml"
    path.write_text(text)
    return path


_JOINTS = "one value or 2 values (one per joint: theta1, alpha)"
_TORQUES = "one value or 2 values (one per torque: tau1, tau2)"
_LQG_OUTPUTS = "one value or 3 values (one per measured output: theta1, alpha, tip_deflection)"
_THREE = "[1.0, 2.0, 3.0]"


#: (design, edits, key, value shown, what is allowed) of every per-channel key
_PER_CHANNEL = [
    ("lqg.toml", [("r = [100.0, 100.0]", f"r = {_THREE}")], "lqg.r", _THREE, _TORQUES),
    ("lqg.toml", [("q_joint = [100.0, 100.0]", f"q_joint = {_THREE}")], "lqg.q_joint", _THREE, _JOINTS),
    ("lqg.toml", [("r = [100.0, 100.0]", "r = [" + ", ".join(["1.0"] * 20) + "]")], "lqg.r",
     "'[1.0, 1.0, 1.0, 1.0, ... (20 values)]'", _TORQUES),
    ("lqg.toml", [("q_joint_rate = [0.0, 0.0]", f"q_joint_rate = {_THREE}")], "lqg.q_joint_rate", _THREE, _JOINTS),
    ("lqg.toml", [("process_noise = [1e-8, 1e-8]", f"process_noise = {_THREE}")], "lqg.process_noise", _THREE,
     _TORQUES),
    ("lqg.toml", [("measurement_noise = [0.1]", "measurement_noise = [0.1, 0.1]")], "lqg.measurement_noise",
     "[0.1, 0.1]", _LQG_OUTPUTS),
    ("lqg.toml", [("measurement_noise = [0.1]", "q_modal = [1.0, 2.0]")], "lqg.q_modal", "[1.0, 2.0]",
     "one value or 4 values (one per vibration mode of the design model: reduction.modes = 6 less the 2 "
     "rigid-body modes)"),
    ("lqg.toml", [("measurement_noise = [0.1]", f"integral = true\nq_integral = {_THREE}")], "lqg.q_integral",
     _THREE, "one value or 2 values (one per integrated joint error: theta1, alpha)"),
    ("lqg.toml", [("noise_std = [1e-5, 1e-5, 1e-5]", "noise_std = [1e-5, 1e-5]")], "measurements.noise_std",
     "[1e-05, 1e-05]", "one value or 3 values (one per measured output: theta1, alpha, tip_deflection)"),
    ("lqg.toml", [("torque = [1.0, 0.5]", "torque = [1.0, 0.5, 0.5]")], "limits.torque", "[1.0, 0.5, 0.5]",
     _TORQUES),
    ("mpc.toml", [("q_joint = [100.0, 100.0]", f"q_joint = {_THREE}")], "mpc.q_joint", _THREE, _JOINTS),
    ("mpc.toml", [("q_joint_rate = [0.0, 0.0]", f"q_joint_rate = {_THREE}")], "mpc.q_joint_rate", _THREE, _JOINTS),
    ("mpc.toml", [("r = [100.0, 100.0]", f"r = {_THREE}")], "mpc.r", _THREE, _TORQUES),
    ("mpc.toml", [("r_rate = [1.5, 1.5]", f"r_rate = {_THREE}")], "mpc.r_rate", _THREE, _TORQUES),
    ("mpc.toml", [("process_noise = [1e-12, 1e-12]", f"process_noise = {_THREE}")], "mpc.process_noise", _THREE,
     _TORQUES),
    ("mpc.toml", [("measurement_noise = [0.1]", "measurement_noise = [0.1, 0.1]")], "mpc.measurement_noise",
     "[0.1, 0.1]", _LQG_OUTPUTS),
    ("mpc_robust.toml", [("disturbance_noise = [1.137e-09, 1.137e-09]", f"disturbance_noise = {_THREE}")],
     "mpc.disturbance_noise", _THREE,
     "one value or 2 values (one per disturbance of disturbance = 'rigid': tau1, tau2)"),
    ("mpc_robust.toml", [('disturbance = "rigid"', 'disturbance = "output"'),
                         ("disturbance_noise = [1.137e-09, 1.137e-09]", "disturbance_noise = [1.0, 2.0]")],
     "mpc.disturbance_noise", "[1.0, 2.0]", "one value or 3 values (one per measured output: theta1, alpha, tip)"),
    ("hinf.toml", [("output_scale = [1e-3, 1e-3, 1e-4]", "output_scale = [1e-3, 1e-3]")], "hinf.output_scale",
     "[0.001, 0.001]", "one value or 3 values (one per measured output: theta1, alpha, tip)"),
    ("hinf.toml", [("w1_dc_gain = [10.0, 10.0, 0.5]", "w1_dc_gain = [10.0, 0.5]")], "hinf.w1_dc_gain", "[10.0, 0.5]",
     "one value or 3 values (one per measured output: theta1, alpha, tip)"),
    ("hinf.toml", [("w1_crossover_hz = [1.0, 1.0, 1.0]", "w1_crossover_hz = [1.0, 1.0]")], "hinf.w1_crossover_hz",
     "[1.0, 1.0]", "one value or 3 values (one per measured output: theta1, alpha, tip)"),
    ("hinf.toml", [("w1_hf_gain = [0.5, 0.5, 0.5]", "w1_hf_gain = [0.5, 0.5]")], "hinf.w1_hf_gain",
     "[0.5, 0.5]", "one value or 3 values (one per measured output: theta1, alpha, tip)"),
    ("hinf.toml", [("w2_num = [0.31831, 10.0]", f"w2_dc_gain = {_THREE}"), ("w2_den = [1.061e-4, 1.0]", "")],
     "hinf.w2_dc_gain", _THREE, _TORQUES),
    ("hinf.toml", [("w2_num = [0.31831, 10.0]", f"w2_crossover_hz = {_THREE}"), ("w2_den = [1.061e-4, 1.0]", "")],
     "hinf.w2_crossover_hz", _THREE, _TORQUES),
    ("hinf.toml", [("w2_num = [0.31831, 10.0]", f"w2_hf_gain = {_THREE}"), ("w2_den = [1.061e-4, 1.0]", "")],
     "hinf.w2_hf_gain", _THREE, _TORQUES),
    ("hinf.toml", [("disturbance_gain = [0.0003]", f"disturbance_gain = {_THREE}")], "hinf.disturbance_gain",
     _THREE, _TORQUES),
]


@pytest.mark.parametrize("source, changes, key, value, allowed", _PER_CHANNEL,
                         ids=[f"{c[0].removesuffix('.toml')}-{c[2]}" for c in _PER_CHANNEL])
def test_per_channel_list_of_the_wrong_length(source, changes, key, value, allowed, tmp_path, capsys):
    """Every per-channel key holds one value or one per channel of what the synthesis reads it for:
    refused when the file is checked, not accepted (nor left to a numpy error of the synthesis)."""
    path = _edited(tmp_path, source, *changes)
    one_line_error(capsys, ["design", "--check", str(path)], f"{path}: key '{key}': value {value}: {allowed}")


def test_per_channel_default_that_does_not_fit_says_so(tmp_path, capsys):
    """W1's corner keys left out on a design measuring two outputs: their 3-value defaults do not fit."""
    path = _edited(tmp_path, "hinf.toml", ('outputs = ["theta1", "alpha", "tip"]', 'outputs = ["theta1", "alpha"]'),
                   ("output_scale = [1e-3, 1e-3, 1e-4]", "output_scale = [1e-3]"),
                   ("noise_std = [1e-5, 1e-5, 1e-5]", "noise_std = [1e-5]"),
                   ("w1_dc_gain = [10.0, 10.0, 0.5]", ""), ("w1_crossover_hz = [1.0, 1.0, 1.0]", ""),
                   ("w1_hf_gain = [0.5, 0.5, 0.5]", ""))
    one_line_error(capsys, ["design", "--check", str(path)],
                   "key 'hinf.w1_dc_gain': value [100.0, 100.0, 10.0]: one value or 2 values (one per measured "
                   "output: theta1, alpha); the key is left out and its default has 3 values: write it")


@pytest.mark.parametrize("changes, key, allowed", [
    ([('method = "modal"', 'method = "balanced"'), ("measurement_noise = [0.1]", "q_modal = [1.0]")], "lqg.q_modal",
     "nonzero modal weights need a modal design model (reduction.method = 'modal')"),
    ([('outputs = ["theta1", "alpha", "tip_deflection"]', 'outputs = ["tip_deflection"]'),
      ("noise_std = [1e-5, 1e-5, 1e-5]", "noise_std = [1e-5]"), ("measurement_noise = [0.1]", "integral = true")],
     "lqg.integral", "integral action needs a measured joint angle (theta1, alpha or theta2)"),
])
def test_what_the_synthesis_refuses_about_the_channels_is_refused_by_the_check(changes, key, allowed, tmp_path,
                                                                               capsys):
    path = _edited(tmp_path, "lqg.toml", *changes)
    one_line_error(capsys, ["design", "--check", str(path)], f"key '{key}'", allowed)


@pytest.mark.parametrize("changes", [
    [("w1_dc_gain = [10.0, 10.0, 0.5]", "w1_dc_gain = [10.0, 0.5]\nw1_num = [1.0]\nw1_den = [1.0, 1.0]")],
    [("disturbance_gain = [0.0003]", "disturbance_gain = [0.0003, 0.0003]"),
     ("output_scale = [1e-3, 1e-3, 1e-4]", "output_scale = [1e-3]")],
], ids=["w1-corners-unused-under-a-transfer-function", "one-value-or-one-per-channel"])
def test_per_channel_lists_the_synthesis_takes_pass_the_check(changes, tmp_path, capsys):
    path = _edited(tmp_path, "hinf.toml", *changes)
    assert main(["design", "--check", str(path)]) == 0
    assert "valid: a controller design" in capsys.readouterr().out


def test_per_channel_lengths_of_the_check_are_those_the_synthesis_takes(tmp_path, capsys):
    """One value per channel of each list, as the check counts them (4 vibration modes, 2 integrated
    joint errors, 3 measured outputs), synthesizes; integral action off leaves q_integral unread."""
    from flexctl.design import _INTEGRATED
    from flexctl.synthesis.lqg import INTEGRAL_OUTPUTS

    assert _INTEGRATED == INTEGRAL_OUTPUTS          # the loader's copy of the synthesis's integrated outputs
    path = _edited(tmp_path, "lqg.toml", ("measurement_noise = [0.1]",
                                          "measurement_noise = [0.1, 0.1, 0.1]\nq_modal = [1e-3, 1e-3, 1e-3, 1e-3]\n"
                                          "integral = true\nq_integral = [1.0, 1.0]"))
    assert main(["design", "--json", str(path)]) == 0
    assert '"order": 24' in capsys.readouterr().out
    unread = _edited(tmp_path, "lqg.toml", ("measurement_noise = [0.1]", f"q_integral = {_THREE}"))
    assert main(["design", "--check", str(unread)]) == 0


@pytest.mark.parametrize("plant, what", [
    ("sweep_payload.toml", "is a sweep file)"),
    ("lqg.toml", "is a controller design)"),
    ("other.toml", "is a file with none of these tables)"),
])
def test_plant_that_is_not_an_arm_file_names_the_design_key(plant, what, tmp_path, capsys):
    """design.plant naming a sweep file, a design or other TOML: the line names the design file and
    its key, not a key of the other file."""
    for name in ("sweep_payload.toml", "lqg.toml"):
        (tmp_path / name).write_text((ROOT / "designs" / name).read_text())
    (tmp_path / "other.toml").write_text("[notes]\ntext = 'not an arm'\n")
    path = _edited(tmp_path, "lqg.toml", ('plant = "seed_arm.toml"', f'plant = "{plant}"'))
    err = one_line_error(capsys, ["design", "--check", str(path)],
                         f"flexctl design: error: {path}: key 'design.plant': value '{plant}': an arm file: [arm], "
                         f"[link1], [link2] and [masses] ({tmp_path / plant} {what}")
    assert "'[sweep]'" not in err and "unknown key" not in err


def test_error_inside_the_arm_file_names_the_arm_file(tmp_path, capsys):
    path = _edited(tmp_path, "lqg.toml")
    arm = tmp_path / "seed_arm.toml"
    text = arm.read_text()
    assert text.count("[link1]\n") == 1
    arm.write_text(text.replace("[link1]\n", "[link1]\nwidth_typo = 1.0\n"))
    one_line_error(capsys, ["design", "--check", str(path)], f"{arm}: key 'link1.width_typo'", "unknown key")


@pytest.mark.parametrize("argv, option, value, allowed", [
    (["reduce", SEED, "--band-hz", "-5,10"], "--band-hz", "-5,10", "must satisfy 0 <= lo < hi (Hz)"),
    (["reduce", SEED, "--band-hz=-5,10"], "--band-hz", "-5,10", "must satisfy 0 <= lo < hi (Hz)"),
    (["reduce", SEED, "--band-hz", "-.5,10"], "--band-hz", "-.5,10", "must satisfy 0 <= lo < hi (Hz)"),
    (["reduce", SEED, "--method", "balanced", "--tol", "-1e-6"], "--tol", "-1e-6", "must be a number > 0"),
    (["simulate", SEED, "--dt", "-1e-3"], "--dt", "-1e-3", "must be a number > 0"),
    (["simulate", SEED, "--duration", "-2e0"], "--duration", "-2e0", "must be a number > 0"),
    (["converge", SEED, "--elements", "-2,3"], "--elements", "-2,3",
     "must be a comma-separated list of whole numbers >= 1"),
    (["tune", TUNE_START, "--budget", "-1e3"], "--budget", "-1e3", "must be a whole number >= 1"),
], ids=["band-space", "band-equals", "band-dot", "tol", "dt", "duration", "elements", "budget"])
def test_negative_number_is_the_options_own_message(argv, option, value, allowed, capsys):
    """A value starting with '-' and a digit is the option's value (argparse read '-5,10' and
    '-1e-3' as unknown options: 'expected one argument')."""
    err = one_line_error(capsys, argv, f"argument {option}: '{value}': {allowed}")
    assert "expected one argument" not in err


@pytest.mark.parametrize("argv, text", [
    (["reduce", SEED, "--modes", "2"], "argument --modes: '2': must be a whole number >= 3"),
    (["reduce", SEED, "--order", "four"], "argument --order: 'four': must be a whole number >= 4"),
    (["verify", LQG, "--scenario", "-1"], "argument --scenario: '-1': must be a whole number >= 0"),
    (["modes", SEED, "--elements", "1.5"], "argument --elements: '1.5': must be a whole number >= 1"),
], ids=["modes", "order", "scenario", "elements"])
def test_whole_number_options_state_their_lower_end(argv, text, capsys):
    one_line_error(capsys, argv, text)


def test_a_whole_number_with_no_upper_end_is_the_range_parser_without_one():
    """``whole_number_in(n)`` without an upper end (``positive_int`` is ``n = 1``): the message
    with the upper end only when there is one."""
    import argparse

    from flexctl.cli._common import positive_int, whole_number_in

    assert positive_int("1") == 1 and positive_int.__name__ == "whole number >= 1"
    parse = whole_number_in(3)
    assert parse("3") == 3 and parse("40000") == 40000 and parse.__name__ == "whole number >= 3"
    for bad in ("2", "3.0", "x", ""):
        with pytest.raises(argparse.ArgumentTypeError) as info:
            parse(bad)
        assert str(info.value) == f"{bad!r}: must be a whole number >= 3"
    ranged = whole_number_in(1, 10, "at most ten")
    assert ranged("10") == 10 and ranged.__name__ == "whole number in [1, 10]"
    for bad in ("0", "11", "ten"):
        with pytest.raises(argparse.ArgumentTypeError) as info:
            ranged(bad)
        assert str(info.value) == f"{bad!r}: must be a whole number in [1, 10] (at most ten)"
