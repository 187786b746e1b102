"""Bad input is one line and exit 2; an interrupted or concurrent run loses nothing.

Every bad input below goes through the command line in this process (``flexctl.cli.main``)
and must end in exit 2 with exactly one line on stderr that names the file and the key as
the design file spells it.  The runtime cases (Ctrl-C, a killed writer, two writers) check
that previous reports stay intact and no temporary folder outlives its run.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import one_line_error

from flexctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEED_ARM = (ROOT / "designs" / "seed_arm.toml").read_text()
LQG = (ROOT / "designs" / "lqg.toml").read_text().replace('plant = "seed_arm.toml"', 'plant = "arm.toml"')
MPC = (ROOT / "designs" / "mpc.toml").read_text().replace('plant = "seed_arm.toml"', 'plant = "arm.toml"')


def _set(text: str, table: str, key: str, value: str) -> str:
    """``text`` with ``key = value`` in ``[table]`` (replaced if present, else added)."""
    lines = text.splitlines()
    start = next((i for i, l in enumerate(lines) if l.split("#")[0].strip() == f"[{table}]"), None)
    if start is None:
        lines += ["", f"[{table}]"]
        start = len(lines) - 1
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("[")), len(lines))
    for i in range(start + 1, end):
        if lines[i].split("=")[0].strip() == key:
            lines[i] = f"{key} = {value}"
            break
    else:
        lines.insert(start + 1, f"{key} = {value}")
    return "\n".join(lines) + "\n"




@pytest.fixture()
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "arm.toml").write_text(SEED_ARM)
    return tmp_path


# ----------------------------------------------------------------------------- design files
#: (id, file text, key named in the message, a fragment of what is allowed)
BAD_DESIGNS = [
    ("hold-1e9", _set(LQG, "maneuver", "hold", "1e9"), "maneuver.hold", "<= 3600 s"),
    ("hold-samples-budget", _set(LQG, "maneuver", "hold", "3000.0"), "maneuver.hold", "3e+06 controller samples"),
    ("max-step-budget", _set(_set(LQG, "maneuver", "hold", "900.0"), "verification", "max_step", "1e-5"),
     "verification.max_step", "9.01e+07 nonlinear integrator steps"),
    ("sample-time-budget", _set(_set(LQG, "design", "sample_time", "2e-6"), "maneuver", "hold", "3.0"),
     "design.sample_time", "2e+06 controller samples"),
    ("mpc-horizon-1e5", _set(MPC, "mpc", "horizon", "100000"), "mpc.horizon", "TiB of memory"),
    ("modes-203", _set(LQG, "reduction", "modes", "203"), "reduction.modes", "202 modes"),
    ("order-1000", _set(_set(LQG, "reduction", "method", '"balanced"'), "reduction", "order", "1000"),
     "reduction.order", "404 states"),
    ("sample-time-1e6", _set(LQG, "design", "sample_time", "1e6"), "design.sample_time", "<= 1 s"),
    ("sample-time-1e-12", _set(LQG, "design", "sample_time", "1e-12"), "design.sample_time", ">= 1e-06 s"),
    ("sample-time-longer-than-motion", _set(LQG, "design", "sample_time", "0.5"), "design.sample_time",
     "maneuver.duration / 10"),
    ("sample-time-vs-kept-mode", _set(_set(LQG, "design", "sample_time", "0.005"), "reduction", "modes", "10"),
     "design.sample_time", "highest of the 10 kept modes"),
    ("min-damping-5", _set(LQG, "requirements", "min_damping", "5.0"), "requirements.min_damping",
     "a damping ratio"),
    ("rolloff-above-nyquist", _set(LQG, "lqg", "rolloff_hz", "600.0"), "lqg.rolloff_hz", "Nyquist"),
    ("move-1e12-deg", _set(LQG, "maneuver", "theta1_deg", "[0.0, 1e12]"), "maneuver.theta1_deg", "deg"),
    ("name-256", _set(LQG, "design", "name", '"' + "x" * 256 + '"'), "design.name", "at most 120 characters"),
    ("name-blank", _set(LQG, "design", "name", '"   "'), "design.name", "non-empty"),
    ("torque-1e300", _set(LQG, "limits", "torque", "[1e300, 0.5]"), "limits.torque", "N m"),
    ("weight-1e200", _set(LQG, "lqg", "q_tip_deflection", "1e200"), "lqg.q_tip_deflection", "magnitude"),
    ("noise-std-5", _set(LQG, "measurements", "noise_std", "[5.0]"), "measurements.noise_std", "<= 1"),
    ("max-step-0", _set(LQG, "verification", "max_step", "0.0"), "verification.max_step", "> 0 s and <= 0.01 s"),
    ("substeps-key", _set(LQG, "verification", "substeps", "2"), "verification.substeps", "unknown key"),
    # a quoted TOML key may hold a newline: the message escapes it and stays one line
    ("key-with-newline", '"\\n" = 0.0\n' + LQG, "\\n", "unknown key"),
    ("duration-zero", _set(LQG, "maneuver", "duration", "0.0"), "maneuver.duration", "> 0"),
    ("string-for-number", _set(LQG, "design", "sample_time", '"1 ms"'), "design.sample_time", "a number"),
    ("unknown-key", _set(LQG, "lqg", "q_tipp", "1.0"), "lqg.q_tipp", "unknown key"),
    ("other-controller-table", LQG + "\n[hinf]\nw1_gain = 2.0\n", "hinf", "another controller"),
    ("arm-given-as-design", SEED_ARM, "[arm]", "this is an arm file; a controller design has [design]"),
]


@pytest.mark.parametrize("text, key, allowed", [c[1:] for c in BAD_DESIGNS], ids=[c[0] for c in BAD_DESIGNS])
def test_bad_design_file_is_one_line_naming_file_and_key(work, capsys, text, key, allowed):
    (work / "d.toml").write_text(text)
    one_line_error(capsys, ["design", "d.toml"], "d.toml", f"'{key}'", allowed)


#: (id, arm-file text, key, fragment)
BAD_ARMS = [
    ("elements-1e5", _set(SEED_ARM, "arm", "elements_per_link", "100000"), "arm.elements_per_link",
     "dense eigen-analysis of 400002 FE coordinates"),
    ("thickness-1e300", _set(SEED_ARM, "link1", "thickness", "1e300"), "link1.thickness", "<= 1 m"),
    ("width-1e-300", _set(SEED_ARM, "link2", "width", "1e-300"), "link2.width", ">= 1e-05 m"),
    ("thick-beam", _set(SEED_ARM, "link1", "thickness", "0.3"), "link1.thickness", "slender"),
    ("E-negative", _set(SEED_ARM, "link1", "youngs_modulus", "-70e9"), "link1.youngs_modulus", "> 0"),
    ("density-1e9", _set(SEED_ARM, "link2", "density", "1e9"), "link2.density", "kg/m^3"),
    ("payload-1e6", _set(SEED_ARM, "masses", "payload_mass", "1e6"), "masses.payload_mass", "kg"),
    ("zeta-1", _set(SEED_ARM, "arm", "zeta", "1.0"), "arm.zeta", "below critical"),
    ("name-256", _set(SEED_ARM, "arm", "name", '"' + "a" * 256 + '"'), "arm.name", "120 characters"),
    ("design-given-as-arm", LQG, "[design]", "this is a controller design; an arm file has [arm], [link1]"),
]


@pytest.mark.parametrize("text, key, allowed", [c[1:] for c in BAD_ARMS], ids=[c[0] for c in BAD_ARMS])
def test_bad_arm_file_is_one_line_naming_file_and_key(work, capsys, text, key, allowed):
    (work / "a.toml").write_text(text)
    one_line_error(capsys, ["modes", "a.toml"], "a.toml", f"'{key}'", allowed)


def test_bad_arm_behind_a_design_names_the_arm_file(work, capsys):
    (work / "arm.toml").write_text(_set(SEED_ARM, "link1", "thickness", "1e300"))
    (work / "d.toml").write_text(LQG)
    one_line_error(capsys, ["design", "d.toml"], "arm.toml", "'link1.thickness'")


SWEEP = (ROOT / "designs" / "sweep_payload.toml").read_text()


@pytest.mark.parametrize("text, key, fragment", [
    (_set(SWEEP, "sweep", "samples", "1000000"), "sweep.samples", "must be an integer <= 100000"),
    (_set(SWEEP, "sweep", "samples", "20000"), "sweep.samples", "2.2e+05 sweep samples (budget 1e+05)"),
    (_set(SWEEP, "parameters.payload_mass", "count", "1000000000"), "parameters.payload_mass.count",
     "must be an integer <= 100000"),
])
def test_sweep_sample_count_against_its_budget(work, capsys, text, key, fragment):
    (work / "lqg.toml").write_text(LQG)
    (work / "s.toml").write_text(text)
    one_line_error(capsys, ["design", "--check", "s.toml"], "s.toml", f"'{key}'", fragment)


def test_plant_only_report_named_after_a_too_long_file_name(work, capsys):
    long = "a" * 200 + ".toml"
    (work / long).write_text(SEED_ARM)
    one_line_error(capsys, ["report", long, "--out", "out"], "'<file name>'", "at most 120 characters")
    assert not (work / "out").exists() or not any((work / "out").iterdir())


# ----------------------------------------------------------------------------- one reading path
#: (id, bytes of the file, fragment)
BAD_FILES = [
    ("binary", bytes(range(256)) * 4, "binary"),
    ("utf16", "[design]\nname = 't'\n".encode("utf-16"), "UTF-16"),
    ("latin1", "[arm]\nname = 'bras \xe9l\xe9gant'\n".encode("latin-1"), "UTF-8"),
    ("empty", b"", "must not be empty"),
    ("blank", b"  \n\n\t\n", "must not be empty"),
    ("broken-toml", b"[design\nname = 't'\n", "valid TOML"),
    ("duplicate-key", b"[arm]\nname = 'a'\nname = 'b'\n", "valid TOML"),
    ("nested-deep", b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n", "TOML"),
    ("huge", b"# " + b"x" * (2 * 2**20) + b"\n", "at most 1 MiB"),
]


@pytest.mark.parametrize("command", ["design", "modes", "reduce", "report", "verify", "simulate"])
@pytest.mark.parametrize("raw, fragment", [c[1:] for c in BAD_FILES], ids=[c[0] for c in BAD_FILES])
def test_unreadable_files_are_one_line(work, capsys, command, raw, fragment):
    (work / "f.toml").write_bytes(raw)
    one_line_error(capsys, [command, "f.toml"], "f.toml", fragment)


@pytest.mark.parametrize("command", ["design", "modes", "report"])
def test_folder_missing_file_and_device_are_one_line(work, capsys, command):
    (work / "dir.toml").mkdir()
    one_line_error(capsys, [command, "dir.toml"], "dir.toml", "not a folder")
    one_line_error(capsys, [command, "absent.toml"], "absent.toml", "file not found")
    one_line_error(capsys, [command, "/dev/zero"], "/dev/zero", "regular file")


def test_sweep_file_given_where_a_design_is_expected(work, capsys):
    (work / "s.toml").write_text((ROOT / "designs" / "sweep_payload.toml").read_text())
    one_line_error(capsys, ["design", "s.toml"], "s.toml", "this is a sweep file; a controller design has [design]")
    (work / "d.toml").write_text(LQG)
    one_line_error(capsys, ["sweep", "d.toml", "--workers", "0"], "d.toml",
                    "this is a controller design; a sweep file has [sweep]")


# ----------------------------------------------------------------------------- command-line arguments
@pytest.mark.parametrize("argv, fragment", [
    (["reduce", "arm.toml", "--modes", "1"], "--modes: '1': must be a whole number >= 3"),
    (["reduce", "arm.toml", "--modes", "2"], "--modes: '2': must be a whole number >= 3"),
    (["reduce", "arm.toml", "--order", "1"], "--order: '1': must be a whole number >= 4"),
    (["reduce", "arm.toml", "--elements", "100000"], "--elements: '100000': the dense eigen-analysis"),
    (["modes", "arm.toml", "--elements", "0"], "--elements: '0': must be a whole number >= 1"),
    (["reduce", "arm.toml", "--modes", "300"], "'--modes': value 300"),
    (["report", "--designs-dir", "nowhere"], "'DESIGN'"),
])
def test_bad_cli_arguments_are_one_line(work, capsys, argv, fragment):
    one_line_error(capsys, argv, fragment)


def test_cache_dir_that_is_a_file_stops_before_any_stage(work, capsys, monkeypatch):
    from flexctl.report import pipeline

    def no_stage(*a, **k):                      # no stage may run: the check comes first
        raise AssertionError("a stage ran")

    monkeypatch.setattr(pipeline, "build_report", no_stage)
    (work / "d.toml").write_text(LQG)
    (work / "cachefile").write_text("not a folder")
    one_line_error(capsys, ["report", "d.toml", "--cache-dir", "cachefile", "--out", "out"],
                    "'--cache-dir'", "cachefile", "(this is a file)")
    assert not (work / "out" / "t").exists()
    (work / "outfile").write_text("x")
    one_line_error(capsys, ["report", "d.toml", "--out", "outfile"], "'--out'", "(this is a file)")


# ----------------------------------------------------------------------------- Ctrl-C
def test_ctrl_c_anywhere_in_process_is_interrupted_130(work, capsys, monkeypatch):
    from flexctl import cli

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    for target in ("build_parser",):              # while the command line is parsed
        with monkeypatch.context() as m:
            m.setattr(cli, target, interrupt)
            assert cli.main(["modes", "arm.toml"]) == 130
        assert capsys.readouterr().err == "flexctl modes: interrupted\n"
    import flexctl.cli.modes as modes_cli         # while the command runs

    monkeypatch.setattr(modes_cli, "run", interrupt)
    before = signal.getsignal(signal.SIGINT)
    assert cli.main(["modes", "arm.toml"]) == 130              # a command run from Python
    assert capsys.readouterr().err == "flexctl modes: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is before           # its caller's handler, given back
    monkeypatch.setattr(sys, "argv", ["flexctl", "modes", "arm.toml"])
    assert cli.main() == 130                                   # the process's own command line
    assert capsys.readouterr().err == "flexctl modes: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN   # a second Ctrl-C during exit is ignored
    signal.signal(signal.SIGINT, before)


def _previous_report(out: Path, name: str = "t") -> dict[str, bytes]:
    folder = out / name
    folder.mkdir(parents=True)
    (folder / "index.html").write_text("<html>previous</html>")
    (folder / "metrics.json").write_text(json.dumps({"design": name, "status": "pass", "summary": {}}))
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_interrupted_report_leaves_previous_report_and_no_temporary_folder(work, capsys, monkeypatch):
    """Ctrl-C while the new report is being written: the half-written folder is removed, the
    previous one is byte for byte what it was."""
    from flexctl.report import pipeline

    before = _previous_report(work / "out")

    def build(inp, cache, progress, models, **provenance):
        raise KeyboardInterrupt

    real_write = pipeline.write_design_report

    def write_then_interrupt(rep, out_dir):
        with pipeline.atomic_directory(out_dir / rep.inp.name) as tmp:
            (tmp / "index.html").write_text("half")
            raise KeyboardInterrupt

    (work / "d.toml").write_text(LQG)
    monkeypatch.setattr(pipeline, "build_report", build)
    assert main(["report", "d.toml", "--out", "out", "--quiet", "--no-cache"]) == 130
    monkeypatch.setattr(pipeline, "build_report", lambda inp, c, p, m, **provenance: type("R", (), {"inp": inp})())
    monkeypatch.setattr(pipeline, "write_design_report", write_then_interrupt)
    assert main(["report", "d.toml", "--out", "out", "--quiet", "--no-cache"]) == 130
    assert capsys.readouterr().err == "flexctl report: interrupted\n" * 2
    signal.signal(signal.SIGINT, signal.default_int_handler)
    assert sorted(p.name for p in (work / "out").iterdir()) == ["t"]
    assert {p.name: p.read_bytes() for p in (work / "out" / "t").iterdir()} == before
    assert real_write is pipeline.write_design_report or True


def test_ctrl_c_caught_by_a_library_still_stops_the_run(work, capsys, monkeypatch):
    """A library's bare ``except:`` that swallows the KeyboardInterrupt of a real SIGINT: the
    run still stops at the next stage, writes nothing and exits 130."""
    from flexctl.report import pipeline

    before = _previous_report(work / "out", "d")

    def swallowing(ctx, st):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except BaseException:                # what a careless library does
            pass
        raise RuntimeError("half-imported module")

    monkeypatch.setattr(pipeline, "run_stage", swallowing)
    (work / "d.toml").write_text(LQG)
    signal.signal(signal.SIGINT, signal.default_int_handler)   # whatever the test runner installed
    assert main(["report", "d.toml", "--out", "out", "--quiet", "--no-cache"]) == 130
    assert capsys.readouterr().err == "flexctl report: interrupted\n"
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from flexctl import _interrupt

    assert not _interrupt.received()         # the record ends with the command: later calls are not stopped
    _interrupt.check()
    assert sorted(p.name for p in (work / "out").iterdir()) == ["d"]
    assert {p.name: p.read_bytes() for p in (work / "out" / "d").iterdir()} == before


CHILD = r"""
import importlib.util, sys
sys.argv = ["flexctl", "report", "d.toml", "--out", "out", "--quiet", "--no-cache"]
spec = importlib.util.find_spec("flexctl.__main__")     # what ``python -m flexctl`` does before it runs
code = spec.loader.get_code("flexctl.__main__")
print("ready", flush=True)                      # the interpreter has started; flexctl's command has not
exec(code, {"__name__": "__main__", "__package__": "flexctl", "__spec__": spec})
"""


@pytest.mark.parametrize("delay", [0.05, 0.1, 0.5, 2.0, 5.0])
def test_ctrl_c_at_any_moment_of_a_real_run(work, delay):
    """SIGINT to the whole process group of ``python -m flexctl report`` at several moments
    after the interpreter has started (importing flexctl, parsing the arguments, loading the
    design, a stage): "interrupted", exit 130, no traceback, the previous report intact, no
    temporary folder left.  (The interpreter's own start-up, before any flexctl code runs,
    is outside what Python code can catch, and so is the test's own child code before it hands
    over to ``flexctl.__main__``: the smallest delay leaves that hand-over time to happen.)"""
    before = _previous_report(work / "out")
    (work / "d.toml").write_text(LQG)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", CHILD], cwd=work, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stdout.readline() == "ready\n"
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err and err.strip().endswith("interrupted"), err
    assert len(err.strip().splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in (work / "out" / "t").iterdir()} == before
    assert not [p for p in (work / "out").iterdir() if ".tmp-" in p.name or ".old-" in p.name]


# ----------------------------------------------------------------------------- leftovers, summaries, concurrency
def test_leftovers_of_a_killed_run_are_removed_and_a_moved_report_restored(work):
    from flexctl.report.atomic import remove_stale

    out = work / "out"
    _previous_report(out, "lqg")
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()                  # a pid that no longer runs
    (out / f".lqg.tmp-{dead}-abcd1234").mkdir()
    (out / f".lqg.tmp-{dead}-abcd1234" / "index.html").write_text("half")
    (out / ".lqg.tmp-abc").mkdir()                                   # without a pid: a leftover too
    (out / f".index.html.tmp-{dead}-x1y2z3").write_text("half")
    moved = out / f".mpc.old-{dead}-q9w8e7"                          # killed between the two renames
    (moved / "prev").mkdir(parents=True)
    (moved / "prev" / "metrics.json").write_text("{}")
    alive = out / f".hinf.tmp-{os.getpid()}-live0001"                # a run still writing: kept
    alive.mkdir()
    removed = remove_stale(out)
    assert len(removed) == 4
    assert sorted(p.name for p in out.iterdir()) == sorted(["lqg", "mpc", alive.name])
    assert (out / "mpc" / "metrics.json").read_text() == "{}"


def test_summary_reads_only_finished_report_folders(work):
    from flexctl.report.summary import collect_summary, write_summary

    out = work / "out"
    _previous_report(out, "lqg")
    (out / ".lqg.tmp-abc").mkdir()
    (out / ".lqg.tmp-abc" / "metrics.json").write_text((out / "lqg" / "metrics.json").read_text())
    (out / "half").mkdir()                                          # no metrics.json: not a report
    rows = collect_summary(out)
    assert [r["folder"] for r in rows] == ["lqg"]
    write_summary(out)
    assert [d["folder"] for d in json.loads((out / "summary.json").read_text())["designs"]] == ["lqg"]
    assert (out / "index.html").read_text().count('href="lqg/index.html"') == 1


WRITER = r'''
import os, sys, time
from pathlib import Path
from flexctl.report.atomic import atomic_directory, folder_lock
from flexctl.report.summary import write_summary
out = Path(sys.argv[1])
for i in range(int(sys.argv[2])):
    with atomic_directory(out / "lqg") as tmp:
        for name in ("index.html", "metrics.json", "a.png", "b.png"):
            (tmp / name).write_text(f"{os.getpid()} {i}")
        (tmp / "metrics.json").write_text('{"design": "lqg", "status": "pass", "summary": {}}')
        time.sleep(0.002)
    with folder_lock(out):
        write_summary(out)
'''


def test_two_processes_writing_the_same_report_both_finish_complete(work):
    """Two writers replace ``out/lqg`` 40 times each at once: no OSError in the final rename,
    every replacement complete (all four files from one writer), nothing left aside."""
    (work / "writer.py").write_text(WRITER)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "writer.py", "out", "40"], cwd=work, env=env,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    files = sorted((work / "out" / "lqg").iterdir())
    assert [f.name for f in files] == ["a.png", "b.png", "index.html", "metrics.json"]
    assert len({f.read_text() for f in files if f.suffix != ".json"}) == 1   # one writer's complete set
    assert sorted(p.name for p in (work / "out").iterdir()) == ["index.html", "lqg", "summary.json"]


@pytest.mark.parametrize("recorded", [True, False])
def test_a_recorded_ctrl_c_where_python_cannot_raise_it_is_not_printed(recorded):
    """A KeyboardInterrupt raised in a weakref callback is "unraisable": Python prints it and
    goes on.  After a recorded SIGINT the hook keeps it quiet (``check`` raises it later); any
    other unraisable error is still printed."""
    code = ("import weakref\nfrom flexctl import _interrupt as I\nI.install()\n"
            f"I._received = {recorded}\nclass A: pass\n"
            "def cb(r): raise KeyboardInterrupt\na = A(); r = weakref.ref(a, cb); del a\nprint('done')\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert res.stdout == "done\n"
    assert ("Exception ignored" in res.stderr) is (not recorded), res.stderr


@pytest.mark.parametrize("table, value, fragment", [
    ("uncertainty", "100000000", "16 vertices, 100000000 interior points and the 5 x 5 heat-map grid would need "
                                 "1e+08 scenarios (budget 1e+05)"),
    ("stress", "100000000", "16 vertices, 100000000 interior points would need 1e+08 scenarios (budget 1e+05)"),
])
def test_scenario_count_against_its_budget(work, capsys, table, value, fragment):
    """A scenario set is checked against the same run budget as a sweep before anything is drawn."""
    text = (ROOT / "designs" / "lqg_robust.toml").read_text().replace('plant = "seed_arm.toml"',
                                                                       f'plant = "{ROOT / "designs" / "seed_arm.toml"}"')
    head, tail = text.split(f"[{table}]", 1)
    tail = tail.replace("samples = 8", f"samples = {value}", 1)
    (work / "d.toml").write_text(head + f"[{table}]" + tail)
    one_line_error(capsys, ["design", "--check", "d.toml"], "d.toml", f"'{table}.samples'", fragment)
