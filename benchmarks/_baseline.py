"""The one way the benchmarks get another revision's package for a same-run comparison."""
from __future__ import annotations

import subprocess
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract_revision(rev: str, folder: Path) -> Path:
    """``flexctl/`` of git revision ``rev`` of this repository (``git archive``), extracted into
    ``folder / "tree"``; returns that tree (put it on ``PYTHONPATH`` to import its flexctl)."""
    tar = folder / "baseline.tar"
    subprocess.run(["git", "archive", "--format=tar", "-o", str(tar), rev, "flexctl"], cwd=str(ROOT), check=True)
    with tarfile.open(tar) as t:
        t.extractall(folder / "tree", filter="data")
    return folder / "tree"
