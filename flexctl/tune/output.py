"""The tuned design file: the start design's text with the tuned settings written in.

The file keeps every table, key and comment of the start design; it changes only
``[design] name`` (the output file's name, so that both report side by side), ``[design]
plant`` (the arm file, relative to the output's folder), the tuned keys of the controller's
table, and, for a candidate that does not meet its requirements, ``[design] expected =
"fail"`` with the reason.  A first comment line names the command that produced it.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["tuned_design_text", "write_tuned_design"]

#: a table header; a quoted key in it may hold brackets (``[tune."output_scale[1]"]``)
_HEADER = re.compile(r"""^\s*\[((?:[^\[\]"']|"[^"]*"|'[^']*')+)\]\s*(#.*)?$""")
_KEY = re.compile(r"^(\s*)([A-Za-z0-9_\-]+)(\s*=\s*)([^#]*?)(\s*#.*)?$")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v).replace("\\", "\\\\").replace('"', '\\"')
    return f'"{s}"'


def _set_keys(lines: list[str], table: str, values: Mapping[str, Any]) -> list[str]:
    """Set ``values`` in ``[table]`` (replacing the keys there, appending the others at its end)."""
    out: list[str] = []
    left = dict(values)
    current = None
    seen_table = False
    end_of_table = None
    for line in lines:
        h = _HEADER.match(line)
        if h:
            if current == table:
                end_of_table = len(out)
            current = h.group(1).strip()
            seen_table |= current == table
            out.append(line)
            continue
        m = _KEY.match(line)
        if current == table and m and m.group(2) in left:
            out.append(f"{m.group(1)}{m.group(2)}{m.group(3)}{_toml_value(left.pop(m.group(2)))}{m.group(5) or ''}")
            continue
        out.append(line)
    if current == table:
        end_of_table = len(out)
    if not seen_table:
        out += ["", f"[{table}]"]
        end_of_table = len(out)
    if left:
        # after the table's last non-blank line
        k = end_of_table
        while k > 0 and not out[k - 1].strip():
            k -= 1
        out[k:k] = [f"{key} = {_toml_value(v)}" for key, v in left.items()]
    return out


def tuned_design_text(spec: DesignSpec, settings: Mapping[str, Any], out: str | Path, *, command: str,
                      failure: str | None = None) -> str:
    """The tuned design file's text (module docstring)."""
    text = Path(spec.file).read_text(encoding="utf-8")
    lines = text.splitlines()
    while lines and not _HEADER.match(lines[0]):     # the start design's own heading comment
        lines.pop(0)
    out = Path(out)
    plant = os.path.relpath(Path(spec.plant_file).resolve(), out.resolve().parent)
    design: dict[str, Any] = {"name": out.stem, "plant": Path(plant).as_posix()}
    if failure is not None:
        design.update(expected="fail", reason=failure)
    lines = _set_keys(lines, "design", design)
    if failure is None:
        lines = _strip_expected(lines)
    lines = _set_keys(lines, spec.controller, settings)
    head = [f"# produced by `{command}`", f"# from the start design {Path(spec.file).name}; schema: designs/README.md"]
    return "\n".join(head + lines) + "\n"


def _strip_expected(lines: list[str]) -> list[str]:
    """Drop ``expected``/``reason`` from ``[design]`` (a confirmed tuned design is expected to pass)."""
    out, current = [], None
    for line in lines:
        h = _HEADER.match(line)
        if h:
            current = h.group(1).strip()
        m = _KEY.match(line)
        if current == "design" and m and m.group(2) in ("expected", "reason"):
            continue
        out.append(line)
    return out


def write_tuned_design(spec: DesignSpec, settings: Mapping[str, Any], out: str | Path, *, command: str,
                       failure: str | None = None) -> Path:
    """Write :func:`tuned_design_text` to ``out`` (atomically)."""
    from ..report.atomic import atomic_write_text

    out = Path(out)
    atomic_write_text(out, tuned_design_text(spec, settings, out, command=command, failure=failure))
    return out
