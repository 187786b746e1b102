"""``flexctl report``: the main job, from design files to design reports."""
from __future__ import annotations

import argparse
from pathlib import Path

from ._common import path_text


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("designs", metavar="DESIGN", nargs="*",
                   help="controller design files (default: every controller design in designs/)")
    p.add_argument("--out", type=path_text, default="reports", help="reports folder (default reports/)")
    p.add_argument("--quiet", action="store_true", help="no progress or summary output")
    p.add_argument("--no-cache", dest="cache", action="store_false",
                   help="recompute every stage; neither read nor write the cache")
    p.add_argument("--cache-dir", type=path_text, default=".flexctl-cache", help="cache folder (default .flexctl-cache/)")
    p.add_argument("--designs-dir", default="designs", help="where designs are found when none is given")


def run(args: argparse.Namespace) -> int:
    from ..report import run_report

    def done(rep, folder: Path) -> None:
        if not args.quiet:
            print(f"{rep.inp.name}: {rep.status.upper()}: {rep.verdict} ({folder / 'index.html'})", flush=True)

    code = run_report(args.designs, args.out, cache=args.cache, quiet=args.quiet, cache_dir=args.cache_dir,
                      designs_dir=args.designs_dir, on_done=done)
    if not args.quiet:
        print(f"summary: {Path(args.out) / 'index.html'}")
    return code
