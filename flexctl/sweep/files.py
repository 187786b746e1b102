"""Writing TOML: the perturbed design and arm files of single samples.

The standard library reads TOML but does not write it; design files only hold
strings, numbers, booleans, lists of those and nested tables, which
:func:`dump_toml` writes (and ``tomllib`` reads back to the same mapping).
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

from .._validate import load_toml
from ..exceptions import DesignError
from ..params import ArmParams
from ..variation import apply_to_arm, arm_to_mapping
from .spec import apply_to_design_mapping
from .samples import SweepSample

__all__ = ["dump_toml", "write_sample_files", "nominal_files"]


def _value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"{where}: {v} cannot be written to a design file")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x, where) for x in v) + "]"
    raise TypeError(f"{where}: cannot write {type(v).__name__} to TOML")


def dump_toml(data: Mapping[str, Any], header: str = "") -> str:
    """TOML text of a mapping of scalars, lists and nested tables (tables after scalars)."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []

    def table(d: Mapping[str, Any], path: tuple[str, ...]) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, Mapping)}
        subs = {k: v for k, v in d.items() if isinstance(v, Mapping)}
        if path and (scalars or not subs):
            lines.append("")
            lines.append("[" + ".".join(_key(k) for k in path) + "]")
        for k, v in scalars.items():
            lines.append(f"{_key(k)} = {_value(v, '.'.join(path + (k,)))}")
        for k, v in subs.items():
            table(v, path + (k,))

    table(data, ())
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def nominal_files(design_path: str | Path) -> tuple[dict[str, Any], Path]:
    """The controller design mapping and the path of its arm file (``[design] plant``)."""
    design_path = Path(design_path)
    data = load_toml(design_path)
    plant = data.get("design", {}).get("plant") if isinstance(data.get("design"), Mapping) else None
    if not isinstance(plant, str):
        raise DesignError(str(design_path), "design.plant", plant, "must name the arm file (a string)")
    return data, (design_path.parent / plant)


def write_sample_files(design_path: str | Path, arm: ArmParams, sample: SweepSample, folder: str | Path,
                       *, sweep_file: str = "") -> tuple[Path, Path]:
    """Write ``design.toml`` and ``arm.toml`` of one sample into ``folder``.

    The design file is the nominal one with the sample's design parameters applied and
    ``[design] plant`` pointing to ``arm.toml``: the nominal arm with the sample's arm
    parameters applied.

    Returns
    -------
    (design_file, arm_file) : paths
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data, _ = nominal_files(design_path)
    design = apply_to_design_mapping(data, sample.values)
    design["design"]["plant"] = "arm.toml"
    values = ", ".join(f"{k} = {v!r}" for k, v in sample.values.items())
    note = (f"sample {sample.id} of sweep {sweep_file}\nnominal design: {design_path}\n{values}")
    arm_file, design_file = folder / "arm.toml", folder / "design.toml"
    _atomic_write(arm_file, dump_toml(arm_to_mapping(apply_to_arm(arm, sample.values)), note))
    _atomic_write(design_file, dump_toml(design, note))
    return design_file, arm_file
