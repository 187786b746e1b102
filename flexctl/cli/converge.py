"""``flexctl converge``: the mesh convergence study and its figures."""
from __future__ import annotations

import argparse

from ._common import add_design_argument, check_out_folder, dump_json, elements_list, path_text


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p)
    p.add_argument("--elements", type=elements_list, default=None,
                   help="comma-separated element counts per link (default 2-10,20,...,100)")
    p.add_argument("--out", type=path_text, default=None, help="folder for the PNG figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from .._blas import single_threaded_blas
    from ..plant.convergence import DEFAULT_ELEMENTS, convergence_study
    from .._progress import Progress
    from ..params import load_arm

    arm = load_arm(args.design)
    if args.out:
        check_out_folder(args.out)
    elements = args.elements or DEFAULT_ELEMENTS
    progress = Progress()               # a bar on stderr when it is a terminal
    with single_threaded_blas():        # many small dense eigenproblems: threads only contend
        with progress.stage("converge: meshes", len(elements)) as bar:
            def on_mesh(done: int, total: int) -> None:
                bar.total = total
                bar.advance(done - bar.done)

            study = convergence_study(arm, elements, on_mesh=on_mesh)
    figures = []
    if args.out:
        from ..plant.figures import convergence_figures

        with progress.stage("converge: figures"):
            figures = [str(p) for p in convergence_figures(study, args.out)]
    if args.json:
        print(dump_json({"design": args.design, "criterion": study.criterion, "recommended": study.recommended,
                         "reason": study.reason, "table": study.table(), "figures": figures}))
        return 0
    print(f"{arm.name}: convergence study over {len(study.elements)} meshes")
    print(f"  criterion: {study.criterion}")
    print(" elements   dof   " + "  ".join(f"f{k + 1} (Hz)" for k in range(study.frequencies_hz.shape[1]))
          + "   max df (%)  dG31 (dB)")
    for row in study.table():
        fs = "  ".join(f"{f:8.4f}" for f in row["frequencies_hz"])
        df = "" if row["max_freq_change_to_next"] is None else f"{100 * row['max_freq_change_to_next']:10.4f}"
        dg = "" if row["g31_change_db_to_next"] is None else f"{row['g31_change_db_to_next']:10.3f}"
        print(f" {row['elements_per_link']:8d} {row['dof']:5d}   {fs} {df} {dg}")
    print(f"  recommended: {study.recommended} elements per link: {study.reason}")
    for f in figures:
        print(f"  figure: {f}")
    return 0
