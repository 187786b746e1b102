"""``flexctl reduce``: reduce the full plant (modal or balanced truncation) and report the errors."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..exceptions import DesignError
from ._common import (add_design_argument, check_out_folder, dump_json, elements_per_link, path_text,
                      whole_number_in)

METHODS = ("modal", "balanced", "balanced-band")
#: reduce_model keyword -> the option that sets it
_OPTION = {"n_modes": "--modes", "order": "--order", "tol": "--tol", "band_hz": "--band-hz", "ranking": "--ranking",
           "outputs": "--outputs"}


def _float_pair(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be two numbers 'lo,hi' (Hz)") from None
    if not 0 <= lo < hi:
        raise argparse.ArgumentTypeError(f"{text!r}: must satisfy 0 <= lo < hi (Hz)")
    return lo, hi


def _names(text: str) -> tuple[str, ...]:
    from ..plant.fe import OUTPUT_NAMES     # here: the FE module loads scipy.sparse, not needed for --help

    names = tuple(t for t in text.replace(" ", "").split(",") if t)
    bad = [n for n in names if n not in OUTPUT_NAMES]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a comma-separated list of {', '.join(OUTPUT_NAMES)}")
    return names


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = -1.0
    if not v > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number > 0")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p, takes="arm or design")
    p.add_argument("--method", choices=METHODS, default=None,
                   help="reducer (default: the design file's [reduction], else modal)")
    size = p.add_mutually_exclusive_group()
    # the same lower limits as [reduction] modes / order in a design file
    size.add_argument("--modes", type=whole_number_in(3), default=None,
                      help="modal: modes kept including the rigid ones (>= 3, default 6)")
    size.add_argument("--order", type=whole_number_in(4), default=None,
                      help="balanced: states kept including the 4 rigid ones (default 12)")
    size.add_argument("--tol", type=_positive_float, default=None,
                      help="balanced: keep the Hankel singular values above this threshold")
    p.add_argument("--ranking", choices=("band", "hinf"), default=None, help="modal ranking (default band)")
    p.add_argument("--band-hz", type=_float_pair, default=None, metavar="LO,HI",
                   help="frequency band in Hz (default 0,50)")
    p.add_argument("--outputs", type=_names, default=None, metavar="NAMES",
                   help="comma-separated outputs (default theta1,theta2,tip)")
    p.add_argument("--static-correction", action="store_true",
                   help="add the feedthrough that matches the flexible part's DC gain")
    p.add_argument("--elements", type=elements_per_link, default=None, help="elements per link (default: the arm file's)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=path_text, default=None, metavar="DIR", help="folder for the figures and reduction.json")


def _defaults(path: str) -> tuple[Any, dict[str, Any]]:
    """The arm and the reduction defaults of an arm file or a controller design file."""
    from .._validate import FILE_KINDS, file_kind, load_toml
    from ..params import load_arm

    kind = file_kind(load_toml(path))           # one reading path: encoding, empty file, kind
    if kind == "sweep":                         # either of the other two kinds is taken
        raise DesignError(path, "[sweep]", "<table>",
                          f"this is a sweep file; flexctl reduce takes {FILE_KINDS['arm'][0]} "
                          f"({FILE_KINDS['arm'][1]}) or {FILE_KINDS['design'][0]} ({FILE_KINDS['design'][1]})")
    if kind != "design":
        return load_arm(path), {}
    from ..design import load_design
    from ..pipeline import check_design
    from ..spec import design_outputs

    spec = load_design(path)
    check_design(spec)
    r = spec.reduction
    return spec.arm, {"method": r.method, "modes": r.modes, "order": r.order, "ranking": r.ranking,
                      "band_hz": tuple(r.band_hz), "outputs": design_outputs(spec)}


def run(args: argparse.Namespace) -> int:
    from .._blas import single_threaded_blas

    with single_threaded_blas():        # a few dense 800x800 eigenproblems: threads only contend
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from ..plant import build_fe_model, modal_analysis
    from ..reduction import reduce_model
    from ..reduction.curves import reduction_curves
    from .._progress import Progress

    progress = Progress()               # stage bars on stderr when it is a terminal
    arm, dflt = _defaults(args.design)
    method = args.method or dflt.get("method", "modal")
    if method == "modal" and (args.order is not None or args.tol is not None):
        raise DesignError("<cli>", "--order" if args.order is not None else "--tol",
                          args.order if args.order is not None else args.tol, "only with a balanced --method")
    if method != "modal" and args.modes is not None:
        raise DesignError("<cli>", "--modes", args.modes, "only with --method modal (use --order or --tol)")
    if method != "modal" and args.ranking is not None:
        raise DesignError("<cli>", "--ranking", args.ranking, "only with --method modal")
    if args.out:
        check_out_folder(args.out)
    band = args.band_hz or dflt.get("band_hz", (0.0, 50.0))
    outputs = args.outputs or dflt.get("outputs", ("theta1", "theta2", "tip"))
    with progress.stage("reduce: modal analysis"):
        modal = modal_analysis(build_fe_model(arm, args.elements))
    kw: dict[str, Any] = dict(outputs=outputs, band_hz=band, static_correction=args.static_correction)
    if method == "modal":
        kw.update(n_modes=args.modes or dflt.get("modes", 6), ranking=args.ranking or dflt.get("ranking", "band"))
    elif args.tol is not None:
        kw.update(tol=args.tol)
    else:
        kw.update(order=args.order or dflt.get("order", 12))
    try:
        with progress.stage(f"reduce: {method}, certified errors"):
            res = reduce_model(modal, method, **kw)
    except DesignError as exc:                       # name the CLI option, not the keyword
        option = _OPTION.get(exc.key, f"--{exc.key.replace('_', '-')}")
        raise DesignError("<cli>", option, exc.value, exc.allowed) from None
    out = {"design": args.design, "name": arm.name, "full_states": 2 * modal.n_modes, **res.summary()}
    compared = []
    if method == "balanced-band":                    # the same order by plain balanced truncation
        with progress.stage("reduce: plain balanced, same order"):
            plain = reduce_model(modal, "balanced", outputs=outputs, band_hz=band, order=res.order)
        compared.append(plain)
        out["plain_balanced"] = {k: plain.summary()[k] for k in
                                 ("order", "hinf_bound", "hinf_error", "hinf_error_rel", "band_error", "band_error_rel")}
    figures: list[str] = []
    if args.out:
        from ..reduction.figures import reduction_figures

        channel = ("tip", "tau1") if "tip" in res.outputs else (res.outputs[0], "tau1")
        with progress.stage("reduce: figures"):
            curves = reduction_curves(modal, [res, *compared], output=channel[0], input=channel[1])
            figures = [str(p) for p in reduction_figures(curves, args.out)]
        out["figures"] = figures
        Path(args.out, "reduction.json").write_text(dump_json(out) + "\n")
    if args.json:
        print(dump_json(out))
        return 0
    _print_text(out, res)
    return 0


def _print_text(out: dict[str, Any], res: Any) -> None:
    lo, hi = out["band_hz"]
    print(f"{out['name']} ({out['design']}): {out['method']} reduction, {out['full_states']} -> {out['order']} states "
          f"({2 * out['n_rigid']} rigid-body states exact)")
    print(f"  channels: {', '.join(out['inputs'])} -> {', '.join(out['outputs'])}")
    if res.kept_modes is not None:
        print(f"  ranking {out['ranking_method']!r}; kept modes: " + ", ".join(
            f"{r.index} ({r.frequency_hz:.3f} Hz)" for r in sorted(res.ranking, key=lambda r: r.index) if r.kept))
        print("  rank  mode  freq (Hz)   H-inf norm  in band")
        for r in res.ranking[:8]:
            print(f"  {r.rank:4d}  {r.index:4d}  {r.frequency_hz:9.3f}  {r.hinf_norm:11.4g}  {'yes' if r.in_band else 'no'}"
                  f"{'  kept' if r.kept else ''}")
    if res.hsv is not None:
        k = out["order"] - 2 * out["n_rigid"]
        print("  Hankel singular values (flexible part): " + ", ".join(f"{h:.4g}" for h in res.hsv[:k + 4]) + ", ...")
        if out["hinf_bound"] is not None:
            print(f"  a priori bound 2 x sum(discarded HSV) = {out['hinf_bound']:.6g}")
    print("  reduced-model vibration poles: " + ", ".join(
        f"{f:.4f} Hz (zeta {z:.5f})" for f, z in zip(out["frequencies_hz"], out["damping"])))
    if out.get("hinf_error") is not None:
        print(f"  H-inf error (flexible parts) {out['hinf_error']:.6g} at {out['hinf_error_hz']:.3f} Hz = "
              f"{100 * out['hinf_error_rel']:.3f} % of |G_flex| = {out['flexible_norm']:.6g} "
              f"(certified to rtol {out['rtol']:g})")
        print(f"  in-band ({lo:g}-{hi:g} Hz) error {out['band_error']:.6g} at {out['band_error_hz']:.3f} Hz = "
              f"{100 * out['band_error_rel']:.3f} %;  DC error {out['dc_error']:.3g}")
    if "static_correction" in out:
        sc = out["static_correction"]
        print(f"  static correction: without it, H-inf error {sc['uncorrected_hinf_error']:.6g}, "
              f"in-band {sc['uncorrected_band_error']:.6g}, DC {sc['uncorrected_dc_error']:.3g}")
    if "plain_balanced" in out:
        pb = out["plain_balanced"]
        print(f"  plain balanced truncation, same order: in-band error {pb['band_error']:.6g} "
              f"({100 * pb['band_error_rel']:.3f} %), H-inf error {pb['hinf_error']:.6g}")
    for f in out.get("figures", []):
        print(f"  figure: {f}")
