"""The API reference builds with Sphinx from the docstrings with warnings as errors.

Sphinx is in the ``test`` extra (the one CI installs), so in CI a missing Sphinx fails the test
instead of skipping it.
"""
from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _sphinx_or_fail():
    if importlib.util.find_spec("sphinx") is None:
        if os.environ.get("CI"):
            pytest.fail("sphinx is not installed: CI installs the test extra, which includes it")
        pytest.skip("sphinx is not installed (python3 -m pip install '.[test]')")


@pytest.mark.slow
def test_api_reference_builds_without_warnings(tmp_path):
    _sphinx_or_fail()
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        str(ROOT / "docs"), str(tmp_path / "html")], capture_output=True, text=True, cwd=ROOT,
                       timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-6000:]
    page = (tmp_path / "html" / "api.html").read_text()
    for name in ("flexctl.api.lqg", "flexctl.api.verify", "flexctl.settings.LQGSettings.rolloff_hz",
                 "flexctl.settings.LQGSettings.noise_floor", "flexctl.settings.MPCSettings.noise_floor",
                 "flexctl.results.Verification"):
        assert f'id="{name}"' in page, name
    text = re.sub(r"<[^>]+>", "", page)
    assert "Corner (Hz) of a 2nd-order Butterworth roll-off" in text      # a field's own docstring
    assert text.count("Smallest measurement standard deviation the filter assumes") == 2   # shared, under both
    assert 'id="flexctl.settings.LQGSettings.keys"' not in page             # the Mapping methods are not fields


def test_docs_extra_and_test_extra_carry_sphinx():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(d.startswith("sphinx") for d in extras["docs"])
    assert any(d.startswith("sphinx") for d in extras["test"])           # CI installs only this extra
