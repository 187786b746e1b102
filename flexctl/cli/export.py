"""``flexctl export DESIGN --format json|mat|c [--out DIR]``: the design's controller and plants for
deployment (layout in docs/export.md); prints the files written."""
from __future__ import annotations

import argparse
from pathlib import Path

from ._common import add_design_argument, check_out_folder, path_text


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..export import FORMATS

    add_design_argument(p, default=None, takes="design")
    p.add_argument("--format", required=True, choices=FORMATS,
                   help="json / mat: controller, design model, full plant, maneuver tables, provenance; "
                        "c: C99 controller module")
    p.add_argument("--out", type=path_text, default=None, metavar="DIR", help="output folder (default export/<design name>)")


def run(args: argparse.Namespace) -> int:
    from .._validate import folder_name_check
    from ..design import load_design
    from ..exceptions import DesignError
    from ..export import check_exportable, export_design

    spec = load_design(args.design)
    check_exportable(spec, args.format)          # before the synthesis: bad input costs nothing
    if args.out is None and (bad := folder_name_check(spec.name)) is not None:    # export/<name> is one folder
        raise DesignError(spec.file, "design.name", spec.name, f"{bad}; or give --out DIR")
    out = check_out_folder(Path(args.out) if args.out is not None else Path("export") / spec.name)
    paths = export_design(spec, args.format, out)   # the folder is made when the files are written
    for path in paths:
        print(path)
    return 0
