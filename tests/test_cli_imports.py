"""``flexctl --help`` and every ``flexctl CMD --help`` load none of the heavy libraries.

Each case runs in a fresh interpreter (the test session itself has them loaded) and reads
``sys.modules`` after the help text is printed; no timing is asserted.
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from flexctl.cli import COMMANDS

HEAVY = ("control", "scipy.signal", "matplotlib", "cvxpy", "casadi", "dask")

_PROBE = """
import contextlib, io, json, sys
from flexctl.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        main(sys.argv[1:])
    except SystemExit as exc:
        code = exc.code
print(json.dumps({"code": code, "help": out.getvalue(), "modules": sorted(sys.modules),
                  "loaded": sorted(m for m in sys.modules if m.split(".")[0] in {h.split(".")[0] for h in %r})}))
""" % (HEAVY,)


def _help(*argv: str) -> dict:
    r = subprocess.run([sys.executable, "-c", _PROBE, *argv], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _heavy(loaded: list[str]) -> list[str]:
    return [m for m in HEAVY if m in loaded]


def test_top_level_help_loads_no_heavy_library():
    out = _help("--help")
    assert out["code"] == 0
    for name in COMMANDS:                     # every sub-command is listed without importing it
        assert name in out["help"]
    assert _heavy(out["loaded"]) == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_help_loads_no_heavy_library(command):
    out = _help(command, "--help")
    assert out["code"] == 0
    assert f"usage: flexctl {command}" in out["help"]
    assert "--" in out["help"].split("options:", 1)[-1]      # the command's own options were added
    assert _heavy(out["loaded"]) == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_help_loads_no_numpy(command):
    """Not even numpy or scipy: a command's options come from light modules (its constants)."""
    r = subprocess.run([sys.executable, "-c", _PROBE.replace("%r" % (HEAVY,), "('numpy', 'scipy')"), command, "--help"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    loaded = json.loads(r.stdout.strip().splitlines()[-1])["loaded"]
    assert not [m for m in loaded if m.split(".")[0] in ("numpy", "scipy")]


def test_probe_sees_a_heavy_import():
    """The probe reports a heavy module when one is loaded (so the cases above can fail)."""
    r = subprocess.run([sys.executable, "-c", "import control\n" + _PROBE, "--help"], capture_output=True,
                       text=True, timeout=300)
    assert "control" in _heavy(json.loads(r.stdout.strip().splitlines()[-1])["loaded"])


#: the flexctl modules a ``--help`` may load: the command line, its shared helpers, the lazy-export
#: helper and the exceptions
_HELP_MODULES = {"flexctl", "flexctl.cli", "flexctl.cli._common", "flexctl._interrupt", "flexctl._json",
                 "flexctl._lazy", "flexctl.exceptions"}

#: the modules a command's options are read from, beyond those (constants: choices, defaults)
_OPTIONS_FROM = {
    "modes": {"flexctl._validate"},                             # the boundary conditions and mass models
    "export": {"flexctl.export", "flexctl.export.formats"},    # the formats, from the export package
    "verify": {"flexctl.verification"},                         # the plants (the package's lazy exports)
}

#: standard-library modules only a run needs (package metadata, subprocesses, source inspection)
_RUN_ONLY_STDLIB = ("importlib.metadata", "subprocess", "inspect", "platform", "email", "csv")


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_help_loads_only_its_options_modules(command):
    """No orchestrator, loader or numerical package: only the modules its options come from."""
    out = _help(command, "--help")
    loaded = {m for m in out["modules"] if m.split(".")[0] == "flexctl"}
    assert f"flexctl.cli.{command}" in loaded
    assert sorted(loaded - _HELP_MODULES - {f"flexctl.cli.{command}"} - _OPTIONS_FROM.get(command, set())) == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_help_loads_no_run_only_stdlib(command):
    out = _help(command, "--help")
    assert [m for m in _RUN_ONLY_STDLIB if m in out["modules"]] == []


def test_modes_help_lists_the_fe_kinds_without_the_arm_loader():
    """``modes`` reads its choices from the validation constants the arm-file schema checks
    against, not from flexctl.params (the arm loader: dataclasses, inspect, tomllib)."""
    out = _help("modes", "--help")
    from flexctl.params import ARM_SCHEMA, MASS_MODELS
    from flexctl.plant.fe import BOUNDARY_CONDITIONS

    assert "{" + ",".join(MASS_MODELS) + "}" in out["help"] and "{" + ",".join(BOUNDARY_CONDITIONS) + "}" in out["help"]
    assert [m for m in MASS_MODELS + ("rigid",) if ARM_SCHEMA["mass"].check(m) is None] == list(MASS_MODELS)
    assert not {"flexctl.params", "dataclasses", "inspect", "tomllib"} & set(out["modules"])


def test_export_help_lists_the_formats_without_the_orchestrator():
    out = _help("export", "--help")
    from flexctl.export.formats import FORMATS

    assert "{" + ",".join(FORMATS) + "}" in out["help"]
    assert not {"flexctl.pipeline", "flexctl.spec", "numpy"} & set(out["modules"])
