"""``flexctl tune``: tune a design's ``[tune]`` keys until every requirement holds on every scenario.

Exit 0: a candidate meets every requirement on every scenario's full linear plant and is
confirmed on the nonlinear plant; the tuned design file is written.  Exit 1: no such
candidate within the budget; one line names the binding requirement, its best value and the
scenario, and the best candidate is still written, marked ``expected = "fail"``.  Exit 2:
bad input.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import (add_design_argument, check_out_file, check_out_folder, path_text, positive_int, probe_scheduler,
                      worker_processes)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p, default=None, takes="design")
    p.add_argument("--out", type=path_text, metavar="FILE", default=None,
                   help="tuned design file, ending in .toml (default: DESIGN's name with _tuned, next to it)")
    p.add_argument("--budget", metavar="N", type=positive_int, default=None,
                   help="candidate evaluations (default: [tune] budget)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", metavar="N", type=worker_processes(1), default=2,
                       help="worker processes evaluating candidates (default 2; 1 = in this process; at most 4 per usable CPU)")
    group.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="evaluate on the workers of this Dask scheduler (as flexctl sweep)")
    p.add_argument("--report", type=path_text, metavar="DIR", default=None,
                   help="tuning report folder (default: reports/tune-<name of the tuned design>)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _default_out(design: str) -> Path:
    p = Path(design)
    stem = p.stem[:-len("_start")] if p.stem.endswith("_start") else p.stem + "_tuned"
    return p.with_name(stem + ".toml")


def _fmt_value(b: dict) -> str:
    from ..verification.metrics import value_text

    v = b.get("value")
    unit = b.get("unit") or ""
    val = "not measured" if v is None else f"{value_text(v, b['limit'])}{(' ' + unit) if unit and unit != '1' else ''}"
    return f"{b['check']} = {val} (limit {b['limit']:g})"


def binding_line(res) -> str:
    """One line: why the best candidate does not meet the requirements."""
    from ..verification.metrics import value_text

    c = res.confirmation
    if c is not None and c.evaluation.feasible and not c.passed:
        sc, plant, name, value, limit = c.failures[0]
        label = next((r["label"] for r in c.runs if r["scenario"] == sc), "")
        val = "not measured" if value is None else value_text(value, limit)
        return (f"best candidate meets every requirement on the full linear plants but fails on the {plant} "
                f"plant: {name} = {val} (limit {limit:g}) on {_where(sc, label)}")
    b = res.best.binding
    if res.best.status == "failed":
        return f"every candidate's synthesis failed: {res.best.reason}"
    if res.best.status == "unstable":
        ev = res.best
        first = next(i for i, _, r in ev.per_scenario if r is not None and r >= 1.0)
        label = next(s.label() or "nominal arm" for s in res.problem.scenarios if s.index == first)
        return (f"unstable loop on {ev.unstable_count} of {len(ev.per_scenario)} scenarios (full linear plants), "
                f"the first on {_where(first, label)}; spectral radius up to {value_text(ev.rho_max, 1.0, 7)}")
    what = "binding requirement"
    if b is None:
        return what
    note = f" ({b['note']})" if b.get("note") and (b.get("value") is None or b["check"] == "no_divergence") else ""
    return f"{what} {_fmt_value(b)} on {_where(b['scenario'], b['label'])}{note}"


def _where(index: int, label: str) -> str:
    return "the nominal arm" if index < 0 else f"scenario {index} ({label})"


def _check_replaced(out: Path) -> None:
    """An existing ``--out`` is replaced only when it is a controller design (an earlier tuned design):
    an arm file, a sweep file or another file is refused."""
    from .._validate import FILE_KINDS, file_kind, load_toml
    from ..exceptions import DesignError

    if not out.is_file():
        return
    try:
        found = file_kind(load_toml(out))
    except DesignError:
        found, what = None, "not a design file"
    else:
        what = FILE_KINDS[found][0] if found else "a file with none of a design file's tables"
    if found != "design":
        raise DesignError("<cli>", "--out", str(out), f"a new file or a controller design to replace ({out} is {what})")


def run(args: argparse.Namespace) -> int:
    from .._validate import read_table
    from ..design import TUNE_SCHEMA, check_tune_start, load_design
    from ..exceptions import DesignError
    from ..pipeline import ModelCache, check_design
    from ..tune.output import write_tuned_design
    from ..tune.problem import build_problem
    from ..tune.report import write_tune_report
    from ..tune.run import Executor, run_tune
    from ._common import dump_json

    if args.budget is not None:         # the [tune] budget key's range
        read_table({"--budget": args.budget}, {"--budget": TUNE_SCHEMA["budget"]}, file="<cli>", prefix="")
    spec = load_design(args.design)
    check_tune_start(spec)                  # the search starts from the design's settings
    out = Path(args.out) if args.out else _default_out(args.design)     # before the arm's modes are computed
    if out.resolve() in (Path(args.design).resolve(), Path(spec.plant_file).resolve()):
        raise DesignError("<cli>", "--out", str(out), "a file other than the start design and its arm file "
                          f"({Path(spec.plant_file).name}, which the tuned design names)")
    if not out.parent.is_dir():
        raise DesignError("<cli>", "--out", str(out), "a file in an existing folder")
    check_out_file(out)
    _check_replaced(out)
    if out.suffix != ".toml":
        raise DesignError("<cli>", "--out", str(out), "a design file name: a design file ends in .toml")
    models = ModelCache()
    check_design(spec, models)
    if spec.tune is None:
        raise DesignError(args.design, "tune", "<missing>",
                          "a [tune] table naming the controller keys to tune (designs/README.md)")
    if spec.uncertainty is None:
        raise DesignError(args.design, "uncertainty", "<missing>",
                          "an [uncertainty] table: the scenarios the requirements must hold on")
    report_dir = check_out_folder(Path(args.report) if args.report else Path("reports") / f"tune-{out.stem}",
                                  "--report")
    if out.resolve() == report_dir.resolve() or out.resolve() in report_dir.resolve().parents:
        raise DesignError("<cli>", "--report", args.report, f"a folder that is not, and is not inside, the tuned "
                          f"design file --out {out}")
    if args.scheduler is not None:
        probe_scheduler(args.scheduler)
    problem = build_problem(spec, models)
    budget = args.budget if args.budget is not None else spec.tune.budget
    progress = sys.stderr.isatty() and not args.json
    with Executor(problem, workers=args.workers, scheduler=args.scheduler) as ex:
        res = run_tune(problem, executor=ex, budget=budget, progress=progress)
        command = f"flexctl tune {args.design} --out {out}" + (f" --budget {budget}" if args.budget else "")
        failure = None if res.confirmed else binding_line(res)
        settings = spec.tune.settings_of(res.best.values, spec.controller_settings)
        write_tuned_design(spec, settings, out, command=command,
                           failure=None if failure is None else f"tuned: {failure}")
        summary = write_tune_report(res, report_dir, ex, out_file=out)
    summary["design"] = str(out)
    if args.json:
        print(dump_json(summary))
    else:
        b = res.best
        print(f"{spec.name}: {len(res.history)} evaluations in {res.seconds:.1f} s "
              f"({res.evaluations_per_second:.3f} /s, {res.workers} worker(s)); start {res.start.status} "
              f"(worst {res.start.worst:.3g}), best {b.status} (worst {b.worst:.3g})")
        print("  " + ", ".join(f"{k} = {v:g}" for k, v in b.values.items()))
        print(f"  tuned design: {out} ({'confirmed' if res.confirmed else 'NOT meeting the requirements'}); "
              f"report: {report_dir / 'index.html'}")
    if failure is not None:
        print(f"flexctl tune: infeasible within {budget} evaluations: {failure}", file=sys.stderr)
        return 1
    return 0
