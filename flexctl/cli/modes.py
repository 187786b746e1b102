"""``flexctl modes``: natural frequencies of an arm design."""
from __future__ import annotations

import argparse

from .._validate import BOUNDARY_CONDITIONS, MASS_MODELS
from ._common import add_design_argument, dump_json, elements_per_link


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p)
    p.add_argument("--elements", type=elements_per_link, default=None, help="elements per link (default: the arm file's)")
    p.add_argument("--mass", choices=MASS_MODELS, default=None, help="mass model (default: design file)")
    p.add_argument("--bc", choices=BOUNDARY_CONDITIONS, default="free", help="boundary conditions")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..params import load_arm
    from ..plant.fe import build_fe_model
    from ..plant.modal import modal_analysis

    arm = load_arm(args.design)
    fe = build_fe_model(arm, args.elements, mass=args.mass, bc=args.bc)
    modal = modal_analysis(fe)
    f = modal.frequencies_hz
    out = {
        "design": args.design, "name": arm.name, "dof": fe.dof, "states": fe.n_states,
        "elements_per_link": fe.n_elements, "mass": fe.mass_kind, "bc": fe.bc,
        "rigid_modes": modal.n_rigid, "frequencies_hz": f,
    }
    if args.json:
        print(dump_json(out))
        return 0
    print(f"{arm.name} ({args.design}): {fe.n_elements} elements/link, {fe.mass_kind} mass, bc={fe.bc}")
    print(f"  {fe.dof} generalized coordinates, {fe.n_states} states, {modal.n_rigid} rigid-body modes")
    print("  mode  frequency (Hz)")
    for i, fi in enumerate(f[:12], 1):
        print(f"  {i:4d}  {fi:12.4f}")
    if len(f) > 12:
        print(f"  ... ({len(f) - 12} more; --json for all)")
    return 0
