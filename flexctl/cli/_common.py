"""Argument helpers shared by the sub-commands."""
from __future__ import annotations

import argparse

from .._json import dump_json  # noqa: F401  (the commands' JSON output)
from ..exceptions import DesignError

DEFAULT_ARM = "designs/seed_arm.toml"


def add_design_argument(p: argparse.ArgumentParser, default: str | None = DEFAULT_ARM) -> None:
    if default is None:
        p.add_argument("design", metavar="DESIGN", help="design file (TOML)")
    else:
        p.add_argument("design", metavar="DESIGN", nargs="?", default=default,
                       help=f"design file (TOML), default {default}")


def whole_number_at_least(low: int):
    """An argparse type: a whole number >= ``low`` (one clear message otherwise)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= {low}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= {low}")
        return v
    parse.__name__ = f"whole number >= {low}"
    return parse


positive_int = whole_number_at_least(1)


def elements_per_link(text: str) -> int:
    """An argparse type: FE elements per link, a whole number >= 1 within the FE size budget."""
    from ..params import check_fe_size

    v = positive_int(text)
    try:
        check_fe_size(v, file="<cli>", key="--elements")
    except DesignError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc.allowed}") from None
    return v


def int_list(text: str) -> list[int]:
    try:
        vals = [int(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a comma-separated list of whole numbers >= 1") from None
    if not vals or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a comma-separated list of whole numbers >= 1")
    return vals

