"""``flexctl sweep``: robustness sweep of a controller over plant variations, on Dask."""
from __future__ import annotations

import argparse
import importlib
import shlex
from pathlib import Path
from typing import Any, Callable

from ..exceptions import DesignError
from ._common import check_out_folder, dump_json, path_text, probe_scheduler, worker_processes

DEFAULT_EVALUATE = "flexctl.sweep.evaluate:evaluate_verification"
MANIFEST = "sweep.json"


_workers = worker_processes(0)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = ("Writes DIR/results.jsonl (one row per sample, streamed; resumed when DIR exists), "
                "results.parquet, summary.json, report.html and samples/<id>/ design files of the worst "
                "samples. Exit 0 when every sample ran and none failed or missed a requirement, 1 otherwise, "
                "2 for bad input.")
    p.add_argument("sweep", metavar="SWEEP", help="sweep file (TOML), e.g. designs/sweep_payload.toml")
    group = p.add_mutually_exclusive_group()        # the workers are the scheduler's, or local ones
    group.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="address of an existing Dask scheduler (default: a LocalCluster on this machine)")
    group.add_argument("--workers", type=_workers, default=2,
                       help="LocalCluster worker processes (default 2; 0 = plain serial loop, no Dask; at most 4 per "
                            "usable CPU)")
    p.add_argument("--out", type=path_text, metavar="DIR", default=None, help="results folder (default sweeps/<name>)")
    p.add_argument("--retry-failed", action="store_true", help="run again the samples recorded as failed")
    p.add_argument("--restart", action="store_true", help="discard the results in DIR and start over")
    p.add_argument("--only", metavar="ID", default=None,
                   help="verify one sample alone (nominal controller on its plant) on one Dask worker "
                        "(in this process with --workers 0), print its row")
    p.add_argument("--report-only", action="store_true", help="rebuild the report from the results on disk")
    p.add_argument("--evaluate", metavar="MODULE:FUNCTION", default=DEFAULT_EVALUATE,
                   help="per-sample evaluation evaluate(sample, context) -> metrics (default: the "
                        "verification harness); the module may define make_context(sweep)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def _load_evaluate(text: str) -> tuple[Callable, Any]:
    mod_name, _, fn_name = text.partition(":")
    allowed = "MODULE:FUNCTION naming an importable function"
    try:
        module = importlib.import_module(mod_name)
    except Exception as exc:            # the user's module: not found, a relative name, or an error inside it
        raise DesignError("<cli>", "--evaluate", text, f"{allowed} ({mod_name!r} cannot be imported: "
                          f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    fn = getattr(module, fn_name, None) if fn_name else None
    if not callable(fn):
        raise DesignError("<cli>", "--evaluate", text, allowed)
    return fn, getattr(module, "make_context", None)


#: options that contradict each other: (option, other option, what the first one does)
_EXCLUSIVE = (
    ("--report-only", "--restart", "rebuilds the report from the results on disk, discarding none"),
    ("--report-only", "--retry-failed", "rebuilds the report from the results on disk, running no sample"),
    ("--only", "--restart", "verifies one sample and leaves the results folder as it is"),
    ("--only", "--retry-failed", "verifies one sample and leaves the results folder as it is"),
    ("--only", "--report-only", "verifies one sample and writes no report"),
    ("--report-only", "--scheduler", "rebuilds the report from the results on disk, running no sample"),
)


def _check_exclusive(args: argparse.Namespace) -> None:
    given = {"--report-only": args.report_only, "--restart": args.restart, "--retry-failed": args.retry_failed,
             "--only": args.only is not None, "--scheduler": args.scheduler is not None}
    for first, second, does in _EXCLUSIVE:
        if given[first] and given[second]:
            raise DesignError("<cli>", second, f"with {first}", f"not with {first}, which {does}")


def _context(args: argparse.Namespace, sweep: Any, make_context: Callable | None) -> Any:
    if args.evaluate == DEFAULT_EVALUATE:
        from ..sweep.evaluate import build_contexts

        return build_contexts(sweep.designs, sweep.plants, sweep.feedforward)
    return make_context(sweep) if make_context is not None else sweep


def _check_same_sweep(out: Path, sweep: Any, args: argparse.Namespace) -> dict[str, Any]:
    """The manifest of the results folder ``out`` (``{}`` when it has none), refused when it is
    another sweep's (seed, distributions, plants, evaluation or design files differ)."""
    import json

    path = out / MANIFEST
    if not path.exists():
        return {}
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError):
        old = None
    if not isinstance(old, dict):
        raise DesignError(str(path), "<file>", str(path), "the manifest flexctl sweep writes (a JSON object); this "
                          "one is not: use another --out" + ("" if args.report_only else " or --restart"))
    fp = sweep.fingerprint()
    if old.get("fingerprint") != fp or old.get("evaluate") != args.evaluate:
        raise DesignError(str(path), "fingerprint", old.get("fingerprint"),
                          f"{fp} (this folder holds the results of another sweep: seed, distributions, "
                          "plants, evaluation or design files differ); use another --out"
                          + ("" if args.report_only else " or --restart"))
    return old


def _check_manifest(out: Path, sweep: Any, args: argparse.Namespace, evaluate: Callable) -> None:
    import inspect
    import json

    from ..sweep.spec import code_fingerprint
    from ..sweep.store import RESULTS, TIMING

    path = out / MANIFEST
    fp = sweep.fingerprint()
    try:                                # a function of a built-in or frozen module has no source file
        source = inspect.getsourcefile(evaluate)
    except TypeError:
        source = None
    own = source is not None and Path(source).is_file() and args.evaluate != DEFAULT_EVALUATE
    code = code_fingerprint((source,) if own else ())
    if args.restart:
        for name in (RESULTS, TIMING):
            (out / name).unlink(missing_ok=True)
    elif path.exists():
        old = _check_same_sweep(out, sweep, args)
        if old.get("code") != code and (out / RESULTS).exists():
            raise DesignError(str(path), "code", old.get("code"),
                              f"{code} (the rows in this folder were computed by other flexctl code; resuming "
                              "would mix them); use another --out or --restart")
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"fingerprint": fp, "code": code, "sweep": str(sweep.file), "designs": [str(d) for d in sweep.designs],
                                "evaluate": args.evaluate, "seed": sweep.seed}, indent=2) + "\n",
                    encoding="utf-8")


def _commands(args: argparse.Namespace, sweep: Any, out: Path, rows: Any,
              links: dict[str, list[str]]) -> dict[str, list[str]]:
    from ..design import load_design
    from ..sweep import draw_samples
    from ..sweep.evaluate import design_labels
    from ..sweep.files import write_sample_files

    specs = [load_design(d) for d in sweep.designs]
    labels = design_labels(specs, sweep.designs) if len(specs) > 1 else ("",)
    samples = {s.id: s for s in draw_samples(sweep)}
    q = shlex.quote
    cmds: dict[str, list[str]] = {}
    for r in rows:
        s = samples[r["id"]]
        cmds[s.id] = [f"flexctl sweep {q(args.sweep)} --only {s.id}" + (f" --out {q(args.out)}" if args.out else "")
                      + "   # exact: the nominal controller(s) on this sample's plant"]
        for label, d, spec in zip(labels, sweep.designs, specs):
            folder = out / "samples" / s.id / label if label else out / "samples" / s.id
            design_file, arm_file = write_sample_files(d, spec.arm, s, folder, sweep_file=str(sweep.file))
            links.setdefault(s.id, []).extend(p.relative_to(out).as_posix() for p in (design_file, arm_file))
            cmds[s.id].append(f"flexctl verify {q(str(design_file))} --plant all   # the perturbed design file "
                              "(re-synthesizes on its own model)")
    return cmds


def run(args: argparse.Namespace) -> int:
    from ..sweep import draw_samples, load_sweep, run_serial, run_sweep, write_parquet
    from ..sweep.runner import evaluate_row
    from ..sweep.store import RESULTS, read_rows
    from ..sweep.summary import summarize

    _check_exclusive(args)
    sweep = load_sweep(args.sweep)
    out = check_out_folder(Path(args.out) if args.out else Path("sweeps") / sweep.name)
    samples = draw_samples(sweep)
    evaluate, make_context = _load_evaluate(args.evaluate)

    if args.scheduler is not None:
        probe_scheduler(args.scheduler)
    if args.only is not None:
        match = [s for s in samples if s.id == args.only]
        if not match:
            raise DesignError("<cli>", "--only", args.only,
                              f"the id of a sample of this sweep (e.g. {samples[0].id}; see {out / RESULTS})")
        context = _context(args, sweep, make_context)
        if args.workers == 0 and args.scheduler is None:
            row, seconds, _ = evaluate_row(match[0], evaluate, context)
        else:  # on a Dask worker, like the sweep: the same environment (one BLAS thread), the same numbers
            from ..sweep import make_client

            client = make_client(args.scheduler, 1)
            try:
                row, seconds, _ = client.submit(evaluate_row, match[0], evaluate, context, pure=False).result()
            finally:
                cluster = getattr(client, "cluster", None)
                client.close()
                if cluster is not None:
                    cluster.close()
        print(dump_json({**row, "seconds": seconds}))
        return 1 if row["status"] == "failed" or row["passed"] is False else 0

    if not args.report_only:
        created = not out.exists()
        _check_manifest(out, sweep, args, evaluate)
        done = {r["id"] for r in read_rows(out / RESULTS) if not (args.retry_failed and r["status"] == "failed")}
        # the controller is synthesized only when some sample is left to run
        try:
            context = _context(args, sweep, make_context) if any(s.id not in done for s in samples) else None
        except BaseException:
            if created:                 # the folder this run made holds only its manifest
                import shutil

                shutil.rmtree(out, ignore_errors=True)
            raise
        try:
            if args.workers == 0 and args.scheduler is None:
                res = run_serial(samples, evaluate, context, out, retry_failed=args.retry_failed,
                                 progress=not args.no_progress)
            else:
                res = run_sweep(samples, evaluate, context, out, scheduler=args.scheduler, workers=args.workers,
                                retry_failed=args.retry_failed, progress=not args.no_progress)
        except (OSError, TimeoutError) as exc:
            if args.scheduler is None:
                raise
            raise DesignError("<cli>", "--scheduler", args.scheduler,
                              f"a reachable Dask scheduler address such as tcp://host:8786 ({exc})") from None
        ran, skipped, rate = res.ran, res.skipped, res.samples_per_second
    else:
        _check_same_sweep(out, sweep, args)
        ids = {s.id for s in samples}
        if not any(r["id"] in ids for r in read_rows(out / RESULTS)):     # nothing to report: write nothing
            raise DesignError("<cli>", "--report-only", str(out),
                              f"a results folder holding rows of this sweep ({out / RESULTS} has none; run "
                              f"the sweep first, without --report-only)")
        ran, skipped, rate = 0, 0, float("nan")

    ids = {s.id for s in samples}
    rows = [r for r in read_rows(out / RESULTS) if r["id"] in ids]
    summary = summarize(rows, parameters=sweep.parameters, name=sweep.name, design=", ".join(map(str, sweep.designs)),
                        worst=sweep.worst)
    links: dict[str, list[str]] = {}
    cmds = _commands(args, sweep, out, summary.worst, links) if args.evaluate == DEFAULT_EVALUATE else {
        r["id"]: [f"flexctl sweep {shlex.quote(args.sweep)} --only {r['id']} --evaluate {args.evaluate}"
                  + (f" --out {shlex.quote(args.out)}" if args.out else "")]
        for r in summary.worst}
    header = {"sweep file": sweep.file, "controller design": ", ".join(map(str, sweep.designs)), "seed": sweep.seed,
              "samples": f"{len(samples)} ({sweep.samples} per grid point x {sweep.n_grid_points} grid points)",
              "plants": ", ".join(sweep.plants), "feed-forward from": f"{sweep.feedforward} arm",
              "evaluation": args.evaluate, "fingerprint": sweep.fingerprint()}
    from ..sweep.report import write_sweep_report    # matplotlib

    report = write_sweep_report(summary, out / "report.html", header=header, commands=cmds, links=links)
    write_parquet(rows, out / "results.parquet")
    info = summary.to_dict() | {"ran": ran, "skipped": skipped, "samples_per_second": rate,
                                "missing": len(samples) - len(rows), "report": str(report),
                                "results": str(out / RESULTS)}
    (out / "summary.json").write_text(dump_json(info) + "\n", encoding="utf-8")
    if args.json:
        print(dump_json(info))
    else:
        print(f"sweep {sweep.name}: {summary.n_passed}/{summary.n_samples} samples pass every requirement, "
              f"{summary.n_failed} failed, {len(samples) - len(rows)} not run; ran {ran}, skipped {skipped} "
              f"finished earlier")
        for r in summary.requirements:
            print(f"  {r.name:28s} {r.passed:5d}/{r.evaluated:<5d} pass ({100 * r.rate:.1f} %)")
        for b in summary.boundaries:
            print(f"  boundary {b.parameter}: passes up to {b.pass_up_to}, first failure at {b.first_failure_above}")
        for label, bs in summary.design_boundaries.items():
            for b in bs:
                print(f"  boundary {b.parameter} ({label}): passes up to {b.pass_up_to}, first failure at "
                      f"{b.first_failure_above}")
        print(f"  report: {report}")
    bad = [r for r in rows if r["status"] == "failed" or r["passed"] is False]
    return 0 if len(rows) == len(samples) and not bad else 1
