"""Sweep amplitudes of a design's default maneuver, tune's --out name, all-or-nothing export, the C
prefix, contradictory sweep options and lists, numpy booleans in the Python records.

The command-line cases run ``flexctl.cli.main`` in this process, in the empty working folder of
``tests/test_cli_more.py`` (``work``), and are refused before anything is synthesized or simulated.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import one_line_error
import test_cli_more
from test_cli_more import _START, _files, _small_lqg, _sweep_file

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"
work = test_cli_more.work               # the fixture: an empty working folder with copies of the designs


# --------------------------------------------------------------------------- maneuver amplitude

def _without_angles(folder: Path) -> Path:
    """lqg.toml without its theta1_deg and theta2_deg: the design runs the [maneuver] defaults."""
    text = (folder / "lqg.toml").read_text()
    lines = [ln for ln in text.splitlines(keepends=True) if not ln.startswith(("theta1_deg", "theta2_deg"))]
    assert len(lines) == len(text.splitlines()) - 2
    (folder / "default_angles.toml").write_text("".join(lines))
    return folder / "default_angles.toml"


def test_amplitude_scales_the_default_angles_of_a_design():
    """A design leaving theta1_deg / theta2_deg out runs the schema's (0, 90) and (0, 0) degrees: the
    amplitude scaled nothing (a 50 % sample moved 90 degrees)."""
    from flexctl.sweep import apply_to_design_mapping

    out = apply_to_design_mapping({"maneuver": {"duration": 2.0}}, {"maneuver_amplitude_pct": 50.0})
    assert out["maneuver"] == {"duration": 2.0, "theta1_deg": [0.0, 135.0], "theta2_deg": [0.0, 0.0]}
    assert apply_to_design_mapping({}, {"maneuver_amplitude_pct": -50.0})["maneuver"]["theta1_deg"] == [0.0, 45.0]


def test_sample_design_of_default_angles_moves_the_scaled_amplitude(work):
    """The design a sample runs, loaded: its joint-1 move is 1.5 x the default 90 degrees."""
    from flexctl.design import design_from_mapping
    from flexctl.sweep import apply_to_design_mapping
    import tomllib

    path = _without_angles(work)
    data = tomllib.loads(path.read_text())
    spec = design_from_mapping(apply_to_design_mapping(data, {"maneuver_amplitude_pct": 50.0}), file=str(path))
    assert spec.maneuver.theta1 == pytest.approx((0.0, math.radians(135.0)), abs=1e-15)


def test_sweep_amplitude_end_beyond_a_turn_of_the_default_angles_is_refused(work, capsys):
    """The range end 400 % makes the default 90-degree move 450 degrees: refused as the design file
    refuses it: the default angles are scaled too."""
    design = _without_angles(work)
    path = _sweep_file(work, 'design = "default_angles.toml"',
                       '[parameters.maneuver_amplitude_pct]\ndistribution = "grid"\nvalues = [0.0, 400.0]\n')
    one_line_error(capsys, ["design", "--check", str(path)],
                   f"{path}: key 'parameters.maneuver_amplitude_pct': value 400.0: within what {design} "
                   "allows: at maneuver_amplitude_pct = 400 its key 'maneuver.theta1_deg' would be [0.0, 450.0]: "
                   "must lie in [-360, 360] deg (at most one turn either way)")


# --------------------------------------------------------------------------- tune --out

@pytest.mark.parametrize("name", ["x.txt", "tuned", "x.toml.bak", ".toml"])
def test_tune_out_that_is_not_a_toml_file_name(name, work, capsys, monkeypatch):
    """--out x.txt, not a design file name, is refused before the arm's modes
    are computed (and before the missing [tune] table of lqg.toml is found)."""
    import flexctl.pipeline

    def no_work(*args, **kwargs):
        raise AssertionError("the design's arm was analysed before --out was checked")

    monkeypatch.setattr(flexctl.pipeline, "check_design", no_work)
    one_line_error(capsys, ["tune", "lqg.toml", "--out", name, "--budget", "1", "--workers", "1"],
                   f"<cli>: key '--out': value '{name}': a design file name: a design file ends in .toml")
    assert _files(work) == _START


# --------------------------------------------------------------------------- export: all or nothing

def _fail_third_write(monkeypatch, exc: BaseException) -> list[str]:
    """``Path.write_bytes`` raising ``exc`` on its third call; returns the names it was called with."""
    calls: list[str] = []
    write = Path.write_bytes

    def failing(self, data):
        calls.append(self.name)
        if len(calls) == 3:
            raise exc
        return write(self, data)

    monkeypatch.setattr(Path, "write_bytes", failing)
    return calls


@pytest.fixture(scope="module")
def small_lqg(tmp_path_factory):
    """lqg.toml on the 4-element seed arm, loaded, with its controller and model cache."""
    from flexctl.design import load_design
    from flexctl.pipeline import ModelCache, reduce_for, synthesize

    folder = tmp_path_factory.mktemp("small")
    (folder / "lqg.toml").write_text((DESIGNS / "lqg.toml").read_text())
    spec = load_design(_small_lqg(folder))
    cache = ModelCache()
    return spec, synthesize(spec, reduce_for(spec, cache), cache), cache


_C_FILES = ["lqg_controller.c", "lqg_controller.h", "lqg_controller_check.c"]


def test_export_error_on_the_third_file_writes_none(small_lqg, tmp_path, monkeypatch):
    """A write error on the third C file: neither the folder nor a temporary folder is left."""
    from flexctl.export import export_design

    spec, controller, cache = small_lqg
    calls = _fail_third_write(monkeypatch, OSError(28, "No space left on device"))
    with pytest.raises(OSError, match="No space left"):
        export_design(spec, "c", tmp_path / "new" / "lqg", controller=controller, cache=cache)
    assert len(calls) == 3 and _files(tmp_path) == []


def test_export_error_leaves_an_existing_folder_as_it_was(small_lqg, tmp_path, monkeypatch):
    """Into a folder holding another format's file and an earlier header: both stay as they were."""
    from flexctl.export import export_design

    spec, controller, cache = small_lqg
    out = tmp_path / "lqg"
    out.mkdir()
    (out / "lqg.json").write_text("{}")
    (out / "lqg_controller.h").write_text("/* earlier */")
    _fail_third_write(monkeypatch, OSError(5, "Input/output error"))
    with pytest.raises(OSError):
        export_design(spec, "c", out, controller=controller, cache=cache)
    assert _files(tmp_path) == ["lqg"] and _files(out) == ["lqg.json", "lqg_controller.h"]
    assert (out / "lqg_controller.h").read_text() == "/* earlier */"
    monkeypatch.undo()
    paths = export_design(spec, "c", out, controller=controller, cache=cache)
    assert sorted(p.name for p in paths) == _C_FILES and _files(tmp_path) == ["lqg"]
    assert _files(out) == sorted(["lqg.json"] + _C_FILES)
    assert (out / "lqg_controller.h").read_text().startswith("/* ")
    assert (out / "lqg_controller.h").read_text() != "/* earlier */"


def test_export_interrupted_on_the_third_file(work, monkeypatch, capsys):
    """Ctrl-C while the C module is written: exit 130 and no export folder; the command run from
    Python gives its caller back the caller's own Ctrl-C handler (not one that ignores Ctrl-C, which
    every process it starts afterwards would inherit)."""
    import signal

    from flexctl.cli import main

    design = _small_lqg(work)
    _fail_third_write(monkeypatch, KeyboardInterrupt())
    before = signal.getsignal(signal.SIGINT)
    assert main(["export", str(design), "--format", "c", "--out", "exp/lqg"]) == 130
    assert signal.getsignal(signal.SIGINT) is before
    assert capsys.readouterr().err == "flexctl export: interrupted\n"
    assert _files(work) == _START


# --------------------------------------------------------------------------- the C prefix

@pytest.mark.parametrize("name, prefix", [
    ("__x", "d__x"), ("_X", "d_x"), ("_lqg", "d_lqg"), ("_", "d_"), ("int", "dint"), ("for", "dfor"),
    ("while", "dwhile"), ("2link", "d2link"), ("strain", "dstrain"), ("isolated", "disolated"),
    ("tolerant", "dtolerant"), ("memo", "dmemo"), ("atomic", "datomic"), ("error", "derror"),
    ("sigma", "dsigma"), ("lc", "dlc"), ("efault", "ddefault"),
])
def test_c_prefix_is_never_reserved_nor_a_keyword(name, prefix):
    """A leading ``_`` (``__x``, ``_X``: C11 7.1.3), C keywords, and names that make
    the generated ``<p>_step`` or ``<P>_NU`` reserved (``strain_step``, ``ERROR_NU``) get a leading ``d``; ``efault``
    gets a ``d`` twice (``default`` is a keyword)."""
    from flexctl.export._ctext import c_identifier

    assert c_identifier(name) == prefix


@pytest.mark.parametrize("name, prefix", [
    ("lqg", "lqg"), ("LQG robust", "lqg_robust"), ("hinf-payload", "hinf_payload"), ("lqg_spillover", "lqg_spillover"),
    ("is", "is"), ("e", "e"), ("", "design"),
])
def test_c_prefix_of_a_name_the_standard_leaves_free(name, prefix):
    """``is_step`` and ``E_NU`` are not reserved: those names keep their prefix."""
    from flexctl.export._ctext import c_identifier

    assert c_identifier(name) == prefix


# --------------------------------------------------------------------------- sweep options and lists

def test_sweep_scheduler_with_report_only(work, capsys):
    """--scheduler with --report-only is refused (no sample runs, so it would be ignored)."""
    one_line_error(capsys, ["sweep", "sweep_payload.toml", "--scheduler", "tcp://127.0.0.1:9", "--report-only"],
                   "<cli>: key '--scheduler': value 'with --report-only': not with --report-only, which rebuilds "
                   "the report from the results on disk, running no sample")
    assert _files(work) == _START


@pytest.mark.parametrize("parameter, kind, values, shown", [
    ("payload_mass", "choice", "[0.0, 0.01, 0.0]", "0.0"),
    ("noise_seed", "choice", "[1, 2, 3, 2]", "2"),
    ("payload_mass", "grid", "[0.0, 0.01, 0.01]", "0.01"),
], ids=["choice-float", "choice-int", "grid"])
def test_sweep_list_repeating_a_value(parameter, kind, values, shown, work, capsys):
    """A choice listing a value twice (it would be drawn twice as often) is refused, naming the value."""
    path = _sweep_file(work, 'design = "lqg.toml"', f'[parameters.{parameter}]\ndistribution = "{kind}"\n'
                                                    f'values = {values}\n')
    one_line_error(capsys, ["design", "--check", str(path)],
                   f"{path}: key 'parameters.{parameter}.values': value {shown}: distinct values (this one is "
                   "listed more than once)")


def test_sweep_grid_of_one_value(work, capsys):
    """A grid needs at least 2 values, as a grid by count needs count >= 2."""
    path = _sweep_file(work, 'design = "lqg.toml"', '[parameters.payload_mass]\ndistribution = "grid"\n'
                                                    'values = [0.01]\n')
    one_line_error(capsys, ["design", "--check", str(path)],
                   f"{path}: key 'parameters.payload_mass.values': value [0.01]: at least 2 values for a grid "
                   "(as count >= 2); a value every sample takes belongs in the arm or design file")


# --------------------------------------------------------------------------- numpy booleans

def test_records_take_numpy_booleans_as_bools():
    """np.bool_ for a bool field is taken as a bool."""
    from flexctl.spec import Requirements, VerificationSettings

    v = VerificationSettings(step_check=np.bool_(False))
    assert v.step_check is False and v == VerificationSettings(step_check=False)
    r = Requirements(robust_stable=np.True_)
    assert r.robust_stable is True and r == Requirements(robust_stable=True)


def test_numpy_boolean_keeps_the_checks_of_a_bool():
    """A numpy boolean is a bool: refused for a number, and checked as the key's bool is."""
    from flexctl.exceptions import DesignError
    from flexctl.spec import ReductionSpec, Requirements

    with pytest.raises(DesignError, match=r"^<Requirements>: key 'robust_stable': value False: must be true"):
        Requirements(robust_stable=np.False_)
    with pytest.raises(DesignError, match=r"^<ReductionSpec>: key 'modes': value True: must be an integer"):
        ReductionSpec(modes=np.True_)
