"""The flexctl command's own process runs numpy without transparent huge pages (NUMPY_MADVISE_HUGEPAGE),
unless the user set the switch; a command run from Python leaves the caller's numpy alone."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

#: runs the console script's entry point (``main()`` on this process's command line), then reports
#: numpy's huge-page advice and the variable as the command left them
PROBE = """
import os, sys
sys.argv = ["flexctl"] + sys.argv[1:]
from flexctl.cli import main
{call}
import numpy._core.multiarray as m
print(m._get_madvise_hugepage(), os.environ.get("NUMPY_MADVISE_HUGEPAGE"))
"""


def _probe(call: str, args: list[str], env_value: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if env_value is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = env_value
    out = subprocess.run([sys.executable, "-c", PROBE.format(call=call), *args], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="numpy advises huge pages on Linux only")
@pytest.mark.parametrize("call, env_value, want", [
    ("main()", None, "False 0"),                         # the command's own process: off
    ("main()", "1", "True 1"),                           # the user's choice is kept
    ("main(['--version'])", None, "True None"),          # from Python: the caller's numpy untouched
])
def test_huge_page_advice(call, env_value, want):
    call = f"try:\n    {call}\nexcept SystemExit:\n    pass"
    assert _probe(call, ["--version"], env_value) == want


def test_benchmarks_record_the_advice():
    """Every benchmark's machine description says whether numpy advised huge pages in its process."""
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    code = ("from flexctl.cli.bench import machine_description; d = machine_description()['numpy_huge_pages']; "
            "print(d['numpy_advises'], d['NUMPY_MADVISE_HUGEPAGE'])")
    for value, want in (("0", "False 0"), ("1", "True 1")):
        out = subprocess.run([sys.executable, "-c", code], env={**env, "NUMPY_MADVISE_HUGEPAGE": value},
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0 and out.stdout.split("\n")[-2] == want, out.stderr
