"""Versions of flexctl, Python and the dependencies, and the git commit of the flexctl source:
the provenance the report page, the export bundle and the benchmarks record.

Imports no other flexctl module, so every layer that records provenance can use it."""
from __future__ import annotations

import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["versions", "git_commit", "DISTRIBUTIONS"]

#: The folder holding the flexctl package (a git checkout's top level when flexctl is run from one).
SOURCE_ROOT = Path(__file__).resolve().parents[1]

#: Distributions whose versions are reported (optional ones shown as "not installed").
DISTRIBUTIONS = ("flexctl", "numpy", "scipy", "control", "cvxpy", "clarabel", "casadi",
                 "matplotlib", "dask", "pyarrow", "slycot")


def versions() -> dict[str, str]:
    """``{name: version}`` for Python, the platform and :data:`DISTRIBUTIONS`."""
    out = {"python": platform.python_version(), "platform": f"{sys.platform} {platform.machine()}"}
    for d in DISTRIBUTIONS:
        try:
            out[d] = metadata.version(d)
        except metadata.PackageNotFoundError:
            out[d] = "not installed"
    return out


def _git_dir(root: Path) -> Path | None:
    """The repository folder of the checkout at ``root`` (``.git`` folder, or the one a ``.git``
    file of a worktree or submodule names), or None."""
    dot = root / ".git"
    if dot.is_dir():
        return dot
    if dot.is_file():
        text = dot.read_text(encoding="utf-8", errors="replace").strip()
        if text.startswith("gitdir:"):
            d = Path(text[7:].strip())
            return d if d.is_absolute() else (root / d).resolve()
    return None


def _head_from_files(git_dir: Path) -> str | None:
    """The commit HEAD points to, read from the repository's files (loose or packed ref)."""
    try:
        head = (git_dir / "HEAD").read_text(encoding="utf-8").strip()
        if not head.startswith("ref:"):
            return head or None
        ref = head[4:].strip()
        for base in (git_dir, _common_dir(git_dir)):
            loose = base / ref
            if loose.is_file():
                return loose.read_text(encoding="utf-8").strip() or None
            packed = base / "packed-refs"
            if packed.is_file():
                for line in packed.read_text(encoding="utf-8").splitlines():
                    parts = line.split()
                    if len(parts) == 2 and parts[1] == ref:
                        return parts[0]
    except OSError:
        return None
    return None


def _common_dir(git_dir: Path) -> Path:
    f = git_dir / "commondir"
    if f.is_file():
        d = Path(f.read_text(encoding="utf-8").strip())
        return d if d.is_absolute() else (git_dir / d).resolve()
    return git_dir


def git_commit(root: Path | None = None) -> str | None:
    """The commit of the flexctl source checkout: ``git describe --always --dirty`` (12-digit
    hash, ``-dirty`` when the tree has changes), or, where git cannot be run or refuses the
    folder, the commit its ``HEAD`` file names (without the dirty mark); None outside a checkout."""
    root = SOURCE_ROOT if root is None else Path(root)
    git_dir = _git_dir(root)
    if git_dir is None:
        return None
    try:            # safe.directory: a checkout owned by another user is still read, never changed
        out = subprocess.run(["git", "-c", f"safe.directory={root}", "-C", str(root), "describe", "--always",
                              "--dirty", "--abbrev=12"], capture_output=True, text=True, timeout=60)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    head = _head_from_files(git_dir)
    return head[:12] if head else None
