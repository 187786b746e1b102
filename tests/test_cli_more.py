"""Bad input to sweep, export, tune, simulate and bench, and bad sweep files: one line naming the
file (for files), the key as written, the value and what is allowed, exit 2, nothing written.

Each case runs ``flexctl.cli.main`` in this process, in an otherwise empty working folder, and is
refused before anything is synthesized or simulated.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import one_line_error

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"
SEED = str(DESIGNS / "seed_arm.toml")
LQG = str(DESIGNS / "lqg.toml")
SWEEP = str(DESIGNS / "sweep_payload.toml")

_DESIGN = "a controller design: [design] (name, plant, controller), [reduction], [maneuver], ..."
_PAYLOAD = '[parameters.payload_mass]\ndistribution = "uniform"\nlow = 0.0\nhigh = 0.01\n'


@pytest.fixture()
def work(tmp_path, monkeypatch):
    """An empty working folder holding copies of the seed arm, lqg.toml and sweep_payload.toml,
    and ``other.toml``, TOML with none of a design file's tables."""
    monkeypatch.chdir(tmp_path)
    for name in ("seed_arm.toml", "lqg.toml", "sweep_payload.toml"):
        (tmp_path / name).write_text((DESIGNS / name).read_text())
    (tmp_path / "other.toml").write_text("[notes]\ntext = 'not a design'\n")
    return tmp_path


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


_START = ["lqg.toml", "other.toml", "seed_arm.toml", "sweep_payload.toml"]


def _sweep_file(folder: Path, sweep_keys: str, parameters: str = _PAYLOAD, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(f"[sweep]\n{sweep_keys}\nseed = 1\nsamples = 1\nplants = [\"linear\"]\n{parameters}")
    return path


# --------------------------------------------------------------------------- the sweep file's designs

@pytest.mark.parametrize("key, written", [
    ("design", '"seed_arm.toml"'), ("design", '"sweep_payload.toml"'), ("design", '"other.toml"'),
    ("designs", '["lqg.toml", "seed_arm.toml"]'),
], ids=["arm-file", "sweep-file", "other-toml", "designs-list"])
@pytest.mark.parametrize("command", ["sweep", "check"])
def test_sweep_design_key_that_is_not_a_design_names_the_sweep_key(key, written, command, work, capsys):
    """sweep.design naming an arm file, a sweep file or other TOML: the line names the sweep file and
    its key (it named a key of the other file: '[arm]', '[sweep]', 'notes'), as design.plant does."""
    other = written.strip('[]"').split('", "')[-1]
    what = {"seed_arm.toml": "is an arm file", "sweep_payload.toml": "is a sweep file",
            "other.toml": "is a file with none of these tables"}[other]
    path = _sweep_file(work, f"{key} = {written}")
    argv = ["sweep", str(path), "--workers", "0", "--out", "out"] if command == "sweep" else \
        ["design", "--check", str(path)]
    err = one_line_error(capsys, argv, f"{path}: key 'sweep.{key}': value '{other}': {_DESIGN} "
                                       f"({work / other} {what})")
    assert "'[arm]'" not in err and "'[sweep]'" not in err and "unknown key" not in err
    assert _files(work) == sorted(_START + ["s.toml"])


@pytest.mark.parametrize("command", ["sweep", "check"])
def test_error_inside_a_sweeps_design_names_the_design_and_makes_no_folder(command, work, capsys):
    """A bad key in the design a sweep names is found when the sweep file is read: the results
    folder is not made, and design --check of the sweep file refuses it."""
    text = (work / "lqg.toml").read_text()
    assert text.count("r = [100.0, 100.0]") == 1
    (work / "bad.toml").write_text(text.replace("r = [100.0, 100.0]", "r = [-1.0, 100.0]"))
    path = _sweep_file(work, 'design = "bad.toml"')
    argv = ["sweep", str(path), "--workers", "0", "--out", "out"] if command == "sweep" else \
        ["design", "--check", str(path)]
    one_line_error(capsys, argv, f"{work / 'bad.toml'}: key 'lqg.r': value [-1.0, 100.0]: must be > 0")
    assert _files(work) == sorted(_START + ["bad.toml", "s.toml"])


@pytest.mark.parametrize("written", ['""', '"."'])
def test_sweep_design_that_is_a_folder_says_so(written, work, capsys):
    path = _sweep_file(work, f"design = {written}")
    one_line_error(capsys, ["design", "--check", str(path)],
                   f"key 'sweep.design': value {written.replace(chr(34), chr(39))}: must name an existing design "
                   f"file ({work} is a folder)")


# --------------------------------------------------------------------------- other sweep-file keys

@pytest.mark.parametrize("name, shown, allowed", [
    ('""', "''", "must be a non-empty name"),
    ('"../../elsewhere"', "'../../elsewhere'", "must not hold / or \\ (it names one folder of the default output location)"),
    ('"a\\\\b"', "'a\\\\b'", "must not hold / or \\"),
    ('"' + "a" * 300 + '"', "'" + "a" * 60 + "... (300 characters)'", "must be at most 120 characters"),
], ids=["empty", "slashes", "backslash", "300-chars"])
def test_sweep_name_is_one_folder_name(name, shown, allowed, work, capsys):
    """sweep.name names the default results folder sweeps/<name>: an empty name wrote into sweeps/
    itself, '../../elsewhere' outside it."""
    path = _sweep_file(work, f'name = {name}\ndesign = "lqg.toml"')
    one_line_error(capsys, ["sweep", str(path), "--workers", "0"], f"{path}: key 'sweep.name': value {shown}: {allowed}")
    assert _files(work) == sorted(_START + ["s.toml"])


@pytest.mark.parametrize("table, bounds, share", [
    ("mean = 10.0\nstd = 0.001\nlow = 0.0\nhigh = 0.05", "[0, 0.05]", "0 %"),
    ("mean = -0.05\nstd = 0.01", "[0, inf]", "2.9e-05 %"),
], ids=["outside-the-file's-bounds", "below-the-physical-bound"])
def test_normal_distribution_its_truncation_all_but_removes(table, bounds, share, work, capsys):
    """A truncated normal distribution that keeps (almost) no draw is refused where it is written
    by the file and key, not at draw time."""
    path = _sweep_file(work, 'design = "lqg.toml"',
                       f'[parameters.payload_mass]\ndistribution = "normal"\n{table}\n')
    one_line_error(capsys, ["sweep", str(path), "--workers", "0"],
                   f"{path}: key 'parameters.payload_mass.mean':",
                   "a mean that leaves at least 1 % of the draws", f"within the truncation {bounds} (it leaves {share})")
    assert _files(work) == sorted(_START + ["s.toml"])


def test_normal_distribution_keeping_enough_draws_loads(work):
    from flexctl.sweep import draw_samples, load_sweep

    path = _sweep_file(work, 'design = "lqg.toml"',
                       '[parameters.payload_mass]\ndistribution = "normal"\nmean = -0.02\nstd = 0.01\n')
    values = [s.values["payload_mass"] for s in draw_samples(load_sweep(path))]
    assert len(values) == 1 and values[0] >= 0.0


# --------------------------------------------------------------------------- sweep options

@pytest.mark.parametrize("evaluate", ["os:path", "os:sep"])
def test_sweep_evaluate_that_is_not_a_function(evaluate, work, capsys):
    """--evaluate naming a module or a constant: refused (os:path ran the sweep, every sample a
    failed row 'module object is not callable', and wrote the report)."""
    one_line_error(capsys, ["sweep", "sweep_payload.toml", "--workers", "0", "--evaluate", evaluate],
                   f"key '--evaluate': value '{evaluate}': MODULE:FUNCTION naming an importable function")
    assert _files(work) == _START


@pytest.mark.parametrize("first, second, does", [
    ("--report-only", "--restart", "rebuilds the report from the results on disk, discarding none"),
    ("--report-only", "--retry-failed", "rebuilds the report from the results on disk, running no sample"),
    ("--only", "--restart", "verifies one sample and leaves the results folder as it is"),
    ("--only", "--retry-failed", "verifies one sample and leaves the results folder as it is"),
    ("--only", "--report-only", "verifies one sample and writes no report"),
])
def test_sweep_options_that_contradict_each_other(first, second, does, work, capsys):
    """Each pair is refused: the second option would be ignored."""
    argv = ["sweep", "sweep_payload.toml", "--workers", "0", second]
    argv += [first, "64f9d8fc71dd69b3"] if first == "--only" else [first]
    one_line_error(capsys, argv, f"key '{second}': value 'with {first}': not with {first}, which {does}")
    assert _files(work) == _START


# --------------------------------------------------------------------------- empty output names

_EMPTY = "must be a file or folder name (this one is empty)"


@pytest.mark.parametrize("argv, option", [
    (["sweep", "sweep_payload.toml", "--workers", "0", "--out", ""], "--out"),
    (["export", "lqg.toml", "--format", "json", "--out", ""], "--out"),
    (["simulate", SEED, "--plant", "linear", "--elements", "2", "--duration", "0.01", "--out", ""], "--out"),
    (["tune", "start.toml", "--out", "", "--budget", "1", "--workers", "1"], "--out"),
    (["tune", "start.toml", "--out", "t.toml", "--report", " ", "--budget", "1", "--workers", "1"], "--report"),
    (["bench", "--out", ""], "--out"),
    (["bench", "--dir", ""], "--dir"),
    (["converge", SEED, "--elements", "2,3", "--out", ""], "--out"),
    (["reduce", SEED, "--elements", "4", "--method", "modal", "--modes", "3", "--out", ""], "--out"),
    (["verify", LQG, "--plant", "reduced", "--out", ""], "--out"),
    (["report", LQG, "--out", ""], "--out"),
], ids=["sweep", "export", "simulate", "tune-out", "tune-report", "bench-out", "bench-dir", "converge", "reduce",
        "verify", "report"])
def test_empty_output_name_is_refused(argv, option, work, capsys):
    """An empty name is no output location (export --out '' wrote into the working folder,
    simulate --out '' wrote no figures, sweep --out '' used sweeps/<name>)."""
    if "start.toml" in argv:        # a copy: the default --out of the shipped start design is a shipped design
        (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    value = argv[argv.index(option) + 1]
    one_line_error(capsys, argv, f"argument {option}: {value!r}: {_EMPTY}")
    assert _files(work) == sorted(_START + (["start.toml"] if "start.toml" in argv else []))


def test_bench_out_named_like_its_markdown_table(work, capsys):
    """bench writes the table next to --out as <name>.md: an --out the table would overwrite is refused."""
    folder = work / "benchmarks"
    folder.mkdir()
    (folder / "bench_marker.py").write_text("from pathlib import Path\nPath(__file__).with_name('ran').write_text('1')\n"
                                            "print('{\"ratio\": 1.0}')\n")
    one_line_error(capsys, ["bench", "--dir", str(folder), "--out", "b.md"],
                   "key '--out': value 'b.md': a JSON file name not ending in .md (the Markdown table is written "
                   "next to it as b.md)")
    assert _files(folder) == ["bench_marker.py"]
    assert _files(work) == sorted(_START + ["benchmarks"])


# --------------------------------------------------------------------------- ranges the designs cannot run

@pytest.mark.parametrize("table, key, value, allowed", [
    ('[parameters.elements_per_link]\ndistribution = "choice"\nvalues = [2, 2000]', "elements_per_link", "2000",
     "at elements_per_link = 2000 its key 'elements_per_link' would be 2000: the dense eigen-analysis of 8002 "
     "FE coordinates would need an estimated 5.1e+12 floating-point operations (budget 2e+12); fewer elements per "
     "link"),
    ('[parameters.payload_mass]\ndistribution = "uniform"\nlow = 0.0\nhigh = 1e10', "payload_mass",
     "10000000000.0", "at payload_mass = 1e+10 its key 'payload_mass' would be 10000000000.0: must be >= 0 kg "
     "and <= 10000 kg (a motor or payload of a table-top arm)"),
    ('[parameters.link1_E_pct]\ndistribution = "grid"\nvalues = [0.0, 1e12]', "link1_E_pct", "1000000000000.0",
     "at link1_E_pct = 1e+12 its key 'youngs_modulus' would be 7.0000000007e+20: must be >= 100000 Pa and "
     "<= 2e+12 Pa"),
    ('[parameters.maneuver_duration]\ndistribution = "uniform"\nlow = 0.001\nhigh = 1.0', "maneuver_duration",
     "0.001", "at maneuver_duration = 0.001 its key 'design.sample_time' would be 0.001: must be at most "
     "maneuver.duration / 10 = 0.0001 s (at least 10 controller samples during the motion)"),
    ('[parameters.maneuver_duration]\ndistribution = "grid"\nvalues = [1.0, 1e9]', "maneuver_duration",
     "1000000000.0", "its key 'maneuver.duration' would be 1000000000.0: must be >= 0.001 s and <= 3600 s"),
    ('[parameters.maneuver_amplitude_pct]\ndistribution = "uniform"\nlow = -50.0\nhigh = 1000.0',
     "maneuver_amplitude_pct", "1000.0", "its key 'maneuver.theta1_deg' would be [0.0, 990.0]: must lie in "
     "[-360, 360] deg"),
], ids=["elements-over-the-fe-budget", "payload-over-the-arm-files-range", "stiffness-over-diamond",
        "duration-under-10-samples", "duration-over-an-hour", "amplitude-over-a-turn"])
def test_sweep_range_end_the_design_cannot_run(table, key, value, allowed, work, capsys):
    """The end of a range is checked as the arm or design file's own value would be, so that no sample
    becomes a failed row, a plant outside the arm file's physical ranges, or a dense eigen-analysis of
    8002 coordinates on a worker."""
    path = _sweep_file(work, 'design = "lqg.toml"', table + "\n")
    from flexctl.variation import PARAMETERS

    where = f"within what {work / ('seed_arm.toml' if PARAMETERS[key].target == 'arm' else 'lqg.toml')} allows: "
    one_line_error(capsys, ["sweep", str(path), "--workers", "0"],
                   f"{path}: key 'parameters.{key}': value {value}: {where}", allowed)
    assert _files(work) == sorted(_START + ["s.toml"])


@pytest.mark.parametrize("table", [
    '[parameters.elements_per_link]\ndistribution = "grid"\nvalues = [20, 50]',
    '[parameters.link1_E_pct]\ndistribution = "uniform"\nlow = -10.0\nhigh = 10.0',
    '[parameters.maneuver_duration]\ndistribution = "uniform"\nlow = 0.5\nhigh = 2.0',
    '[parameters.maneuver_amplitude_pct]\ndistribution = "uniform"\nlow = -50.0\nhigh = 50.0',
    '[parameters.maneuver_duration]\ndistribution = "normal"\nmean = 1.0\nstd = 0.1',
])
def test_sweep_ranges_the_design_runs_load(table, work):
    from flexctl.sweep import load_sweep

    assert load_sweep(_sweep_file(work, 'design = "lqg.toml"', table + "\n")).samples == 1


@pytest.mark.parametrize("table, key, shown, allowed", [
    ('[[parameters.payload_mass]]\ndistribution = "uniform"', "parameters.payload_mass", "'<array of tables>'",
     "must be a table with a distribution key"),
    ('[parameters.mass_payload]\ndistribution = "uniform"\nlow = 0.0\nhigh = 0.01', "parameters.mass_payload",
     "'<table>'", "unknown parameter; allowed: payload_mass, payload_inertia,"),
], ids=["array-of-tables", "misspelt-parameter"])
def test_sweep_parameter_table_is_named_not_dumped(table, key, shown, allowed, work, capsys):
    """A misspelt or doubled [parameters.<name>] table is shown as a table, as a design file's is."""
    path = _sweep_file(work, 'design = "lqg.toml"', table + "\n")
    err = one_line_error(capsys, ["design", "--check", str(path)], f"key '{key}': value {shown}: {allowed}")
    assert "{" not in err


# --------------------------------------------------------------------------- export

def _small_lqg(folder: Path) -> Path:
    """lqg.toml on the seed arm with 4 elements per link (a synthesis of a second or less)."""
    arm = (DESIGNS / "seed_arm.toml").read_text()
    assert arm.count("elements_per_link = 50") == 1
    (folder / "seed_arm.toml").write_text(arm.replace("elements_per_link = 50", "elements_per_link = 4"))
    return folder / "lqg.toml"


def test_export_default_folder_of_a_name_with_slashes(work, capsys):
    """The default --out export/<design name>: a name '../../escaped' wrote outside export/."""
    design = _small_lqg(work)
    text = design.read_text()
    assert text.count('name = "lqg"') == 1
    design.write_text(text.replace('name = "lqg"', 'name = "../../escaped"'))
    one_line_error(capsys, ["export", str(design), "--format", "json"],
                   f"{design}: key 'design.name': value '../../escaped': must not hold / or \\ (it names one folder of "
                   "the default output location); or give --out DIR")
    assert _files(work) == _START


def test_export_into_a_folder_holding_a_folder_of_a_files_name(work, capsys):
    """A folder where an exported file goes: refused before the first file is written (an
    IsADirectoryError traceback)."""
    design = _small_lqg(work)
    (work / "out" / "lqg.json").mkdir(parents=True)
    one_line_error(capsys, ["export", str(design), "--format", "json", "--out", "out"],
                   "key '--out': value 'out': a folder lqg.json can be written in (out/lqg.json is a folder or a "
                   "special file)")
    assert _files(work / "out") == ["lqg.json"] and _files(work / "out" / "lqg.json") == []


# --------------------------------------------------------------------------- worker processes

@pytest.mark.parametrize("command, low", [("sweep", 0), ("tune", 1)])
def test_more_local_workers_than_the_machine_can_run(command, low, work, capsys):
    """Each worker is a Python process holding the models: at most 4 per usable CPU."""
    from flexctl._validate import usable_cpus

    cpus = usable_cpus()
    (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    design = "sweep_payload.toml" if command == "sweep" else "start.toml"
    for value in (str(4 * cpus + 1), "100000", str(low - 1)):
        one_line_error(capsys, [command, design, "--workers", value],
                       f"argument --workers: '{value}': must be a whole number in [{low}, {4 * cpus}] (at most 4 "
                       f"worker processes per usable CPU; this machine has {cpus})")
    assert _files(work) == sorted(_START + ["start.toml"])


# --------------------------------------------------------------------------- tune --out

@pytest.mark.parametrize("out", ["seed_arm.toml", "./start.toml"])
def test_tune_out_that_is_the_start_design_or_its_arm_file(out, work, capsys):
    """--out naming the start design's arm file: the tuned design replaced the arm file it names."""
    (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    arm = (work / "seed_arm.toml").read_text()
    one_line_error(capsys, ["tune", "start.toml", "--out", out, "--budget", "1", "--workers", "1"],
                   f"key '--out': value '{out.removeprefix('./')}': a file other than the start design and its arm "
                   "file (seed_arm.toml, which the tuned design names)")
    assert (work / "seed_arm.toml").read_text() == arm
    assert _files(work) == sorted(_START + ["start.toml"])


# --------------------------------------------------------------------------- simulate steps

@pytest.mark.parametrize("argv, key, value, allowed", [
    (["--duration", "0.01", "--dt", "0.003"], "--dt", "0.003",
     "a step that divides --duration 0.01 s into whole steps (0.01 s / 0.003 s = 3.33333; the run would end at "
     "0.009 s)"),
    (["--duration", "0.0123"], "--duration", "0.0123",
     "a whole number of steps of 0.0005 s (the default --dt) (0.0123 s / 0.0005 s = 24.6; the run would end at "
     "0.0125 s)"),
    (["--duration", "0.0003"], "--duration", "0.0003", "longer than one step of 0.0005 s (the default --dt)"),
], ids=["dt-not-dividing", "duration-not-a-multiple-of-the-default-dt", "duration-under-the-default-dt"])
def test_simulate_duration_in_whole_steps(argv, key, value, allowed, work, capsys):
    """A --duration the step does not divide: both plants ran round(duration / dt) steps (0.009 s of
    the 0.01 s asked for) and the summary still said 0.01 s; the default step is named as such."""
    one_line_error(capsys, ["simulate", SEED, "--plant", "both", "--elements", "2", "--out", "figs", *argv],
                   f"key '{key}': value {value}: {allowed}")
    assert _files(work) == _START


def test_simulate_in_whole_steps_runs(work, capsys):
    from flexctl.cli import main

    assert main(["simulate", SEED, "--plant", "linear", "--elements", "2", "--duration", "0.01", "--dt", "0.002",
                 "--json"]) == 0
    assert '"duration_s": 0.01' in capsys.readouterr().out


# --------------------------------------------------------------------------- sweep --report-only

_CHEAP = '''
def evaluate(sample, context):
    m = sample.values["payload_mass"]
    return {"f": m, "pass.f": m < 0.005, "margin.f": 0.005 - m, "value.f": m}
'''


def test_sweep_report_only_of_another_sweeps_results(work, monkeypatch, capsys):
    """--report-only on a folder holding another sweep's results (here another seed: the grid's
    sample ids are the same) reported those rows as this sweep's."""
    from flexctl.cli import main

    (work / "cheap_more.py").write_text(_CHEAP)
    monkeypatch.syspath_prepend(str(work))
    grid = '[parameters.payload_mass]\ndistribution = "grid"\nvalues = [0.0, 0.01]\n'
    first = _sweep_file(work, 'design = "lqg.toml"', grid, name="first.toml")
    second = work / "second.toml"
    second.write_text(first.read_text().replace("seed = 1", "seed = 2"))
    cheap = ["--evaluate", "cheap_more:evaluate", "--workers", "0", "--no-progress", "--out", "out"]
    assert main(["sweep", str(first), *cheap]) == 1
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in (work / "out").iterdir() if p.is_file()}
    one_line_error(capsys, ["sweep", str(second), *cheap, "--report-only"],
                   f"{Path('out') / 'sweep.json'}: key 'fingerprint':", "(this folder holds the results of another "
                   "sweep: seed, distributions, plants, evaluation or design files differ); use another --out\n")
    assert {p.name: p.read_bytes() for p in (work / "out").iterdir() if p.is_file()} == before


@pytest.mark.parametrize("argv, key, value, allowed", [
    (["--plant", "linear", "--model", "floating-frame"], "--model", "'floating-frame'",
     "only with --plant nonlinear or both (the linear plant has no integrator, model or frame)"),
    (["--plant", "linear", "--rho-inf", "0.5"], "--rho-inf", "0.5", "only with --plant nonlinear or both"),
    (["--frame", "root"], "--frame", "'root'", "only with --model floating-frame (the corotational model follows "
     "each element, not a link frame)"),
    (["--model", "corotational", "--frame", "root"], "--frame", "'root'", "only with --model floating-frame"),
], ids=["model-on-the-linear-plant", "rho-inf-on-the-linear-plant", "frame-of-the-default-model",
        "frame-of-corotational"])
def test_simulate_option_the_run_would_ignore(argv, key, value, allowed, work, capsys):
    """A nonlinear-plant option where it is not used is refused: --model with --plant linear, --frame
    with the corotational model."""
    one_line_error(capsys, ["simulate", SEED, "--elements", "2", "--duration", "0.01", "--out", "figs", *argv],
                   f"key '{key}': value {value}: {allowed}")
    assert _files(work) == _START


def test_simulate_frame_of_the_floating_frame_model_is_used(work, capsys):
    import json

    from flexctl.cli import main

    assert main(["simulate", SEED, "--elements", "2", "--duration", "0.01", "--plant", "nonlinear", "--model",
                 "floating-frame", "--frame", "root", "--json"]) == 0
    run = json.loads(capsys.readouterr().out)["plants"]["nonlinear"]
    assert (run["model"], run["frame"], run["rho_inf"]) == ("floating-frame", "root", 0.9)


@pytest.mark.parametrize("report", ["t.toml", "./t.toml/report"])
def test_tune_report_folder_that_is_the_tuned_design_file(report, work, capsys):
    """--report naming --out (or a folder inside it): the tuning ran, wrote the tuned design, then
    failed with a FileExistsError traceback making the report folder."""
    (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    one_line_error(capsys, ["tune", "start.toml", "--out", "t.toml", "--report", report, "--budget", "1",
                            "--workers", "1"],
                   f"key '--report': value '{report}': a folder that is not, and is not inside, the tuned design "
                   "file --out t.toml")
    assert _files(work) == sorted(_START + ["start.toml"])


@pytest.mark.parametrize("value", ["100000000000000000000", "604801", "0"])
def test_bench_timeout_out_of_range(value, work, capsys):
    """--timeout at most one week (1e20 would overflow subprocess's timeout)."""
    folder = work / "benchmarks"
    folder.mkdir()
    (folder / "bench_marker.py").write_text("print('{\"ratio\": 1.0}')\n")
    one_line_error(capsys, ["bench", "--dir", str(folder), "--out", "b.json", "--timeout", value],
                   f"argument --timeout: '{value}': must be a whole number in [1, 604800] (seconds: at most one week)")
    assert _files(work) == sorted(_START + ["benchmarks"])


@pytest.mark.parametrize("where", ["--budget", "tune.budget"])
def test_tune_budget_over_the_run_budget(where, work, capsys):
    """A budget of 1e30 evaluations ran (differential evolution until convergence, for hours); the
    command line's --budget is held to the [tune] budget key's range."""
    text = (DESIGNS / "lqg_robust_start.toml").read_text()
    assert text.count("budget = 60 ") == 1
    if where == "tune.budget":
        text = text.replace("budget = 60 ", "budget = 1000000 ")
    (work / "start.toml").write_text(text)
    argv = ["tune", "start.toml", "--workers", "1"] + (["--budget", "1000000"] if where == "--budget" else [])
    one_line_error(capsys, argv, f"key '{where}': value 1000000: must be an integer in [1, 100000] (candidate "
                                 "evaluations of one run)")
    assert _files(work) == sorted(_START + ["start.toml"])


@pytest.mark.parametrize("argv, key, value", [
    (["--duration", "1e308"], "--duration", "1e+308"),
    (["--duration", "1", "--dt", "1e-320"], "--dt", "1e-320"),
])
def test_simulate_step_count_beyond_a_float(argv, key, value, work, capsys):
    """duration / dt overflowing to inf is refused by the step budget, not by int() of it."""
    one_line_error(capsys, ["simulate", SEED, "--elements", "2", *argv],
                   f"key '{key}': value {value}:", "would need inf controller samples (budget 1e+06) and inf "
                   "nonlinear integrator steps (budget 4e+06); a longer --dt or a shorter --duration")


# --------------------------------------------------------------------------- a results folder's files

@pytest.fixture()
def cheap_results(work, monkeypatch, capsys):
    """The results folder ``out`` of a 2-sample sweep ``s.toml`` with a cheap evaluation, and the
    command that resumes it."""
    from flexctl.cli import main

    (work / "cheap_more.py").write_text(_CHEAP)
    monkeypatch.syspath_prepend(str(work))
    _sweep_file(work, 'design = "lqg.toml"', '[parameters.payload_mass]\ndistribution = "grid"\n'
                'values = [0.0, 0.01, 0.02]\n')
    argv = ["sweep", "s.toml", "--evaluate", "cheap_more:evaluate", "--workers", "0", "--no-progress", "--out", "out"]
    assert main(argv) == 1
    capsys.readouterr()
    return work / "out", argv


@pytest.mark.parametrize("text", [b"garbage\n", b"[1, 2]\n", b"\xff\xfe{}\n"], ids=["not-json", "not-an-object",
                                                                                    "not-utf8"])
@pytest.mark.parametrize("report_only", [False, True])
def test_sweep_manifest_that_is_not_one(text, report_only, cheap_results, capsys):
    """A sweep.json that is not the manifest: a JSONDecodeError, AttributeError or UnicodeDecodeError
    traceback."""
    out, argv = cheap_results
    (out / "sweep.json").write_bytes(text)
    before = _files(out)
    one_line_error(capsys, argv + (["--report-only"] if report_only else []),
                   f"{Path('out') / 'sweep.json'}: key '<file>': value '{Path('out') / 'sweep.json'}': the manifest "
                   "flexctl sweep writes (a JSON object); this one is not: use another --out"
                   + ("\n" if report_only else " or --restart\n"))
    assert _files(out) == before


@pytest.mark.parametrize("line, shown", [(b"garbage", "'garbage'"), (b"[1, 2]", "'[1, 2]'"), (b'{"x": 1}', "'{\"x\": 1}'"),
                                         (b"\xff{}", "'\ufffd{}'")],
                         ids=["not-json", "not-an-object", "no-id", "not-utf8"])
def test_sweep_results_row_that_is_not_one(line, shown, cheap_results, capsys):
    """A line before the last of results.jsonl that is not a row: resuming dropped it and every row
    after it (or a traceback), silently."""
    from flexctl.cli import main

    out, argv = cheap_results
    rows = (out / "results.jsonl").read_bytes().splitlines(keepends=True)
    assert len(rows) == 3
    (out / "results.jsonl").write_bytes(rows[0] + line + b"\n" + rows[2])
    kept = (out / "results.jsonl").read_bytes()
    for extra in ([], ["--report-only"]):
        one_line_error(capsys, argv + extra, f"{Path('out') / 'results.jsonl'}: key '<line 2>': value {shown}: a "
                       "results row written by flexctl sweep (a JSON object with an id); remove the line, or start "
                       "over with --restart")
        assert (out / "results.jsonl").read_bytes() == kept
    assert main(argv + ["--restart"]) == 1 and len((out / "results.jsonl").read_bytes().splitlines()) == 3



def test_sweep_workers_with_a_scheduler(work, capsys):
    """--workers with --scheduler is refused (the scheduler's workers run the sweep), as tune refuses it."""
    one_line_error(capsys, ["sweep", "sweep_payload.toml", "--scheduler", "tcp://127.0.0.1:1", "--workers", "4"],
                   "argument --workers: not allowed with argument --scheduler")
    assert _files(work) == _START


@pytest.mark.parametrize("out, what", [
    ("sweep_payload.toml", "is a sweep file"),
    ("other.toml", "is a file with none of a design file's tables"),
    ("notes.txt", "is not a design file"),
])
def test_tune_out_that_would_replace_another_kind_of_file(out, what, work, capsys):
    """An existing --out is replaced only when it is a controller design: a sweep file or a text file
    is refused before the run."""
    (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    (work / "notes.txt").write_bytes(b"\x00notes")
    before = {p.name: p.read_bytes() for p in work.iterdir()}
    one_line_error(capsys, ["tune", "start.toml", "--out", out, "--budget", "1", "--workers", "1"],
                   f"key '--out': value '{out}': a new file or a controller design to replace ({out} {what})")
    assert {p.name: p.read_bytes() for p in work.iterdir()} == before


@pytest.mark.parametrize("module, text, cause", [
    ("..", None, "'..' cannot be imported: TypeError: the 'package' argument is required to perform a relative "
     "import for '..'"),
    ("brokenmod", "def evaluate(sample, context)\n", "'brokenmod' cannot be imported: SyntaxError: expected ':'"),
    ("raisemod", "raise RuntimeError('no license\\nsecond line')\n",
     "'raisemod' cannot be imported: RuntimeError: no license)"),
], ids=["relative-name", "syntax-error", "error-at-import"])
def test_sweep_evaluate_module_that_cannot_be_imported(module, text, cause, work, monkeypatch, capsys):
    """A relative module name, or an error inside the user's module, is one line."""
    if text is not None:
        (work / f"{module}.py").write_text(text)
    monkeypatch.syspath_prepend(str(work))
    one_line_error(capsys, ["sweep", "sweep_payload.toml", "--workers", "0", "--evaluate", f"{module}:evaluate"],
                   f"key '--evaluate': value '{module}:evaluate': MODULE:FUNCTION naming an importable function "
                   f"({cause}")
    assert _files(work) == sorted(_START + ([f"{module}.py"] if text is not None else []))


def test_sweep_evaluate_function_of_a_frozen_module(work, capsys):
    """os.path:join has no source file ('<frozen posixpath>'): a FileNotFoundError traceback from the
    code fingerprint; the sweep now runs it (each sample a failed row of its TypeError)."""
    import json

    from flexctl.cli import main

    path = _sweep_file(work, 'design = "lqg.toml"')
    assert main(["sweep", str(path), "--workers", "0", "--evaluate", "os.path:join", "--no-progress", "--out", "out",
                 "--json"]) == 1
    info = json.loads(capsys.readouterr().out)
    assert (info["ran"], info["failed"]) == (1, 1)


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_scheduler_address_that_is_not_a_url(command, work, capsys):
    """An unclosed IPv6 bracket is one line (urlsplit raises ValueError on it)."""
    (work / "start.toml").write_text((DESIGNS / "lqg_robust_start.toml").read_text())
    design = "sweep_payload.toml" if command == "sweep" else "start.toml"
    one_line_error(capsys, [command, design, "--scheduler", "tcp://[::1"],
                   "key '--scheduler': value 'tcp://[::1': a reachable Dask scheduler address such as tcp://host:8786")
    assert _files(work) == sorted(_START + ["start.toml"])


def test_simulate_shorter_than_its_input_says_there_is_no_residual(work, capsys):
    """A run ending before the 0.1 s pulse does printed 'residual None mm'."""
    from flexctl.cli import main

    assert main(["simulate", SEED, "--plant", "linear", "--elements", "2", "--duration", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "residual n/a (the run ends before the input does), final energy" in out and "None" not in out


@pytest.mark.parametrize("command, metavar, what", [
    ("modes", "ARM", "arm file (TOML)"), ("converge", "ARM", "arm file (TOML)"),
    ("simulate", "ARM", "arm file (TOML)"), ("reduce", "ARM|DESIGN", "arm file, or a controller design"),
    ("verify", "DESIGN", "controller design file"), ("tune", "DESIGN", "controller design file"),
    ("export", "DESIGN", "controller design file"), ("design", "FILE", "arm file, controller design or sweep file")])
def test_file_argument_says_which_kinds_of_file_the_command_reads(command, metavar, what, capsys):
    """The help names the kinds of file the command takes: modes, converge and simulate refuse a
    controller design (an arm file is what they read), reduce takes either."""
    from flexctl.cli import main

    with pytest.raises(SystemExit) as e:
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    usage = out.split("positional arguments:")[0]
    assert e.value.code == 0 and re.search(rf"[ \[]{re.escape(metavar)}[\] ]", usage) and what in out
    if metavar == "ARM":
        one_line_error(capsys, [command, LQG] + (["--plant", "linear"] if command == "simulate" else []),
                       "this is a controller design; an arm file has")
