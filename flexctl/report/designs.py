"""Which files the report runs on: controller designs, or plain arm files.

A controller design has a ``[design]`` table (loaded by :func:`flexctl.design.load_design`);
an arm file (``[link1]``, ``[link2]``...) gives a plant-only report.  Every file is
validated before any report is written, so bad input (exit 2) never leaves a
half-written report.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .._validate import NAME_MAX_CHARS, load_toml
from ..design import load_design
from ..pipeline import ModelCache, check_design
from ..exceptions import DesignError
from ..params import ArmParams, load_arm
from ..spec import DesignSpec

__all__ = ["ReportInput", "resolve_inputs", "DEFAULT_DESIGNS_DIR"]

DEFAULT_DESIGNS_DIR = Path("designs")


@dataclass(frozen=True)
class ReportInput:
    """One report to write.

    Attributes
    ----------
    path : Path
        The design (or arm) file.
    name : str
        Report folder name.
    arm : ArmParams
    spec : DesignSpec or None
        The validated controller design; ``None`` for a plant-only report.
    """

    path: Path
    name: str
    arm: ArmParams
    spec: DesignSpec | None = None


def _slug(text: str) -> str:
    s = "".join(c if c.isalnum() or c in "-_." else "-" for c in text.strip())
    return s.strip("-.") or "design"


def _load_one(path: Path, models: ModelCache | None) -> ReportInput:
    data = load_toml(path)
    if "design" not in data:
        arm = load_arm(path)
        if len(_slug(path.stem)) > NAME_MAX_CHARS:     # the plant-only report is named after the file
            raise DesignError(str(path), "<file name>", path.name,
                              f"a file name of at most {NAME_MAX_CHARS} characters (it names the report folder)")
        return ReportInput(path, _slug(path.stem), arm)
    spec = load_design(path)
    check_design(spec, models)
    return ReportInput(path, _slug(spec.name), spec.arm, spec)


def resolve_inputs(paths: Sequence[str | Path] | None, designs_dir: str | Path = DEFAULT_DESIGNS_DIR,
                   models: ModelCache | None = None) -> list[ReportInput]:
    """Validate the files to report on.

    Parameters
    ----------
    paths : sequence of path, optional
        Design or arm files.  Empty or None: every controller design (a file with a
        ``[design]`` table) in ``designs_dir``; if there is none, every arm file there.
        Files whose name starts with ``_`` or ``.`` (scratch copies) are not picked up.
    designs_dir : path
        Folder searched when ``paths`` is empty.
    models : ModelCache, optional
        Where the modal models computed by the designs' checks are kept (the run's cache).

    Raises
    ------
    DesignError
        For a missing or invalid file, or two designs with the same report name.
    """
    if paths:
        files = [Path(p) for p in paths]
    else:
        d = Path(designs_dir)
        if not d.is_dir():
            raise DesignError("<cli>", "DESIGN", str(d), "a folder of design files (none given on the command line)")
        toml = sorted(p for p in d.glob("*.toml") if not p.name.startswith(("_", ".")))
        controllers = [p for p in toml if "design" in load_toml(p)]
        files = controllers or toml
        if not files:
            raise DesignError("<cli>", "DESIGN", str(d), "a folder holding at least one *.toml design file")
    inputs = [_load_one(p, models) for p in files]
    seen: dict[str, Path] = {}
    for i in inputs:
        if i.name in seen:
            raise DesignError(str(i.path), "design.name", i.name,
                              f"a report name not already used by {seen[i.name]}")
        seen[i.name] = i.path
    return inputs
