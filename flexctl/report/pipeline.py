"""The main job: design files -> pipeline stages -> one report folder per design.

:func:`run_report` validates every input first (exit 2 on bad input, nothing
written), then for each design runs the stages in order through their public
functions, turns each result into a :class:`~flexctl.report.Section`, and writes
``<out>/<design>/index.html`` and ``metrics.json`` atomically.  Finally the
side-by-side ``<out>/index.html`` and ``summary.json`` are rebuilt from every
report in ``<out>``.

A stage that raises is shown as *error* with its message; the stages that need
its result are *skipped*.  Nothing is faked: a design passes only when every
requirement was measured and met.  The designs' models are computed once, in the one
:class:`~flexctl.pipeline.ModelCache` of the run (given to :func:`build_report`), which the
export bundle's plant records read too; it keeps them in the on-disk cache as well
(:class:`~flexctl.report.stages.StoredModels`), where the next run's input checks find them.
"""
from __future__ import annotations

import json
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .._interrupt import check as check_interrupt
from .._json import json_default, to_jsonable
from .._progress import Progress
from ..pipeline import ModelCache
from ._section import Section, error_section, skipped_section
from .atomic import atomic_directory, folder_lock, remove_stale
from .cache import DEFAULT_CACHE_DIR, Cache, input_hash, source_fingerprint
from .designs import DEFAULT_DESIGNS_DIR, ReportInput, resolve_inputs
from .html import render_page
from .sections import section_inputs, section_run, section_versions
from .stages import STAGES, Context, Stage, StoredModels, run_stage  # noqa: F401  (Stage re-exported)
from .summary import write_summary
from .._versions import git_commit, versions

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["run_report", "build_report", "DesignReport", "Stage", "STAGES", "EXIT_PASS", "EXIT_FAIL",
           "EXIT_BAD_INPUT"]

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2



# ----------------------------------------------------------------------------- one design
@dataclass(frozen=True)
class DesignReport:
    """The sections of one design's report and its verdict."""

    inp: ReportInput
    sections: tuple[Section, ...]
    status: str             # pass | fail | incomplete | error
    verdict: str
    metrics: dict
    series: dict | None = None      # time series of the index page's overlay (series.json)


def _verdict(inp: ReportInput, sections: Sequence[Section]) -> tuple[str, str]:
    body = [s for s in sections if s.key not in ("versions", "run")]
    errors = [s.title for s in body if s.status == "error"]
    fails = [s.title for s in body if s.status == "fail"]
    unverified = [s.title for s in body if s.status in ("missing", "skipped")]
    if errors:
        return "error", "Stages failed with an error: " + ", ".join(errors) + "."
    if fails:
        failed: list[str] = []
        req = next((s for s in sections if s.key == "requirements"), None)
        from .sections.requirements import failed_text

        for c in (req.metrics.get("checks", []) if req is not None else []):
            if any(not ok for ok in c["passed"].values()):
                failed.append(failed_text(c))
        others = [s.title for s in body if s.status == "fail" and s.key not in ("verification", "requirements")]
        parts = (["requirements not met: " + "; ".join(failed)] if failed else []) + \
            ([", ".join(others) + " (see those sections)"] if others else [])
        return "fail", "Fails: " + ("; ".join(parts) if parts else ", ".join(fails)) + "."
    if unverified:
        return "incomplete", "Not verified: " + ", ".join(unverified) + "."
    if inp.spec is None:
        return "pass", "Plant-only report: every plant check passes (no controller design)."
    return "pass", "Every requirement is met on every plant."


def expected_outcome(spec: DesignSpec, status: str, verdict: str) -> tuple[bool, str, str]:
    """``(as expected, outcome, verdict)`` of a design whose report has ``status``.

    A design passes as expected when its status is ``pass``; one that declares
    ``[design] expected = "fail"`` (a deliberate failure) is as expected only when it fails:
    the verdict then says "Fails as expected" with the declared reason, and a pass (or a run
    that could not be judged) is an unexpected outcome.
    """
    if getattr(spec, "expected", "pass") != "fail":
        return status == "pass", "as expected" if status == "pass" else f"{status} (expected to pass)", verdict
    reason = spec.expected_reason
    if status == "fail":
        return True, "fails as expected", f"Fails as expected ({reason}). {verdict}"
    return False, f"unexpected: {status} (expected to fail)", \
        f"UNEXPECTED: declared expected = 'fail' ({reason}) but the outcome is {status}. {verdict}"


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _input_files(inp: ReportInput) -> list[tuple[str, str, str]]:
    files = [("design file" if inp.spec is not None else "arm file", str(inp.path),
              _sha256(inp.path))]
    plant = getattr(inp.spec, "plant_file", None) if inp.spec is not None else None
    if plant:
        files.append(("arm file", plant, _sha256(Path(plant))))
    return files


def _warning_counts(caught: list) -> list[tuple[str, int]]:
    """``(text, count)`` of the warnings raised while a stage ran, most frequent first."""
    import re

    counts: dict[str, int] = {}
    example: dict[str, str] = {}
    for w in caught:
        text = f"{w.category.__name__}: {str(w.message).splitlines()[0] if str(w.message) else ''}"
        text = text if len(text) < 200 else text[:197] + "..."
        kind = re.sub(r"[-+]?\d[\d.]*(e[-+]?\d+)?", "#", text)       # group by message, numbers aside
        counts[kind] = counts.get(kind, 0) + 1
        example.setdefault(kind, text)
    return sorted(((example[k] + (" (first of these)" if n > 1 else ""), n) for k, n in counts.items()),
                  key=lambda kv: (-kv[1], kv[0]))


def _derived(inp: ReportInput, results: dict[str, Any], body: Sequence[Section]) -> dict[str, Any]:
    """What a report takes from its stages' results besides their sections: the wall times the
    stages measured themselves, the design's row of the summary, the index page's series."""
    from .sections.verification import design_summary, overlay_series, solve_times

    ctrl = results.get("synthesis")
    measured = {"synthesis time (controller info)": ctrl.info.get("synthesis_time_s") if ctrl is not None else None}
    for plant, t in solve_times(results.get("verification")).items():
        measured[f"controller solve time per sample, max, {plant} plant"] = t
    req = next((s for s in body if s.key == "requirements"), None)
    summary = design_summary(inp.spec, ctrl, results.get("verification"), req) if inp.spec is not None else {}
    return {"measured": measured, "summary": summary, "series": overlay_series(results.get("verification"))}


def _run_stages(ctx: Context, stages: Sequence[Stage], progress: Progress) -> tuple[list, list, list]:
    """Run ``stages`` in order: ``(sections, timings, warnings)``."""
    sections: list[Section] = []
    timings: list[tuple[str, str, float, bool]] = []
    stage_warnings: list[tuple[str, str, int]] = []
    for st in stages:
        check_interrupt()
        t0 = time.perf_counter()
        with progress.stage(f"{ctx.inp.name}: {st.key}", st.steps) as bar:
            ctx.bar = bar
            lacking = [n for n in st.needs if ctx.results.get(n) is None]
            if lacking:
                new = [skipped_section(st.key, st.title, lacking)]
                bar.note = "skipped"
            else:
                try:
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always")
                        result, new = run_stage(ctx, st)
                    # shown in the run section: what warns depends on the process's own caches
                    stage_warnings += [(st.key, t, n) for t, n in _warning_counts(caught)[:5]]
                    ctx.results[st.key] = result
                    if st.key in ctx.results.get("_hits", set()):
                        bar.note = "cached"
                except KeyboardInterrupt:
                    raise
                except Exception as exc:     # a stage's failure is a finding of the report
                    check_interrupt()        # unless it is the wreck of a Ctrl-C a library caught
                    new = [error_section(st.key, st.title, exc)]
            bar.advance(bar.total)
        sections += new
        timings.append((st.key, new[0].status, time.perf_counter() - t0,
                        st.key in ctx.results.get("_hits", set())))
    return sections, timings, stage_warnings


def _replay(inp: ReportInput, stages: Sequence[Stage], statuses: Sequence[str], progress: Progress) -> list:
    """The timings of stages whose whole output came from the cache (each bar shown as cached)."""
    timings = []
    for st, status in zip(stages, statuses):
        t0 = time.perf_counter()
        with progress.stage(f"{inp.name}: {st.key}", st.steps) as bar:
            bar.note = "cached"
            bar.advance(bar.total)
        timings.append((st.key, status, time.perf_counter() - t0, True))
    return timings


def build_report(inp: ReportInput, cache: Cache, progress: Progress, models: ModelCache, *,
                 provenance: tuple[dict[str, str], str | None] | None = None) -> DesignReport:
    """Run the stages of one design and collect its sections (nothing written); ``models``
    holds the modal models (shared by the designs of one run); ``provenance`` is
    ``(versions(), git_commit())`` when the caller read them once for its designs.

    When every stage's output is in the cache (each :func:`~flexctl.report.stages.stage_key`
    unchanged), the report's sections and what it takes from the results (:func:`_derived`) are
    read as one entry, keyed by those stage keys and the code that derives them from the stages
    (:func:`_derived`, ``with_robust_fractions``), without loading the results themselves; the
    inputs, versions and run sections are always new.
    """
    from .sections.requirements import with_robust_fractions
    from .stages import _complete, stage_key

    ctx = Context(inp, cache, models)
    stages = [st for st in STAGES if not (st.controller and inp.spec is None)]
    key = input_hash("design", tuple(stage_key(ctx, st) for st in stages), (_derived, with_robust_fractions))
    hit, record = cache.load("design", key)
    if hit:
        body, derived, stage_warnings = record["sections"], record["derived"], []
        timings = _replay(inp, stages, record["statuses"], progress)
    else:
        body, timings, stage_warnings = _run_stages(ctx, stages, progress)
        body = with_robust_fractions(body)      # the scenarios' pass fractions on the opening screen
        derived = _derived(inp, ctx.results, body)
        if _complete((None, body)):
            cache.store("design", key, {"sections": body, "derived": derived,
                                        "statuses": [status for _, status, _, _ in timings]})
    software, commit = (versions(), git_commit()) if provenance is None else provenance
    sections = list(body)
    sections.insert(0, section_inputs(_input_files(inp), source_fingerprint(), commit))
    sections.append(section_versions(software))
    sections.append(section_run(timings, derived["measured"], stage_warnings))
    status, verdict = _verdict(inp, sections)
    as_expected, outcome, verdict = expected_outcome(inp.spec, status, verdict)
    summary = {"plant": inp.arm.name, **derived["summary"]}
    summary["outcome"] = outcome
    scen = next((s for s in sections if s.key == "scenarios"), None)
    if scen is not None and scen.metrics.get("robust"):
        summary["robust"] = {k: scen.metrics["robust"][k] for k in ("pass_fraction", "stable_fraction", "worst")}
    stress = next((s for s in sections if s.key == "stress"), None)
    if stress is not None and stress.metrics.get("stress"):
        summary["stress"] = {k: stress.metrics["stress"][k] for k in ("pass_fraction", "stable_fraction")}
    metrics = {
        "design": inp.name, "file": str(inp.path), "status": status, "verdict": verdict, "summary": summary,
        "expected": getattr(inp.spec, "expected", "pass"), "outcome": outcome, "as_expected": as_expected,
        "robust": summary.get("robust"),
        "stress": None if stress is None else stress.metrics.get("stress"),
        "sections": {s.key: {"title": s.title, "status": s.status, "metrics": s.metrics,
                             "tables": {t.id: {"columns": list(t.columns), "rows": t.export_rows()}
                                        for t in s.tables if t.id}}
                     for s in sections},
    }
    return DesignReport(inp, tuple(sections), status, verdict, metrics, derived["series"])


def write_design_report(rep: DesignReport, out_dir: Path) -> Path:
    """Write ``out_dir/<design>/`` (index.html, metrics.json, figures/*.png) atomically."""
    target = out_dir / rep.inp.name
    with atomic_directory(target) as tmp:
        title = rep.inp.spec.name if rep.inp.spec is not None else rep.inp.arm.name
        (tmp / "index.html").write_text(render_page(title, rep.status, rep.verdict, rep.sections),
                                        encoding="utf-8")
        (tmp / "metrics.json").write_text(dump_metrics(rep.metrics), encoding="utf-8")
        figs = tmp / "figures"          # the page's figures as files too (for slides, the README)
        for sec in rep.sections:
            for name, data in getattr(sec, "files", {}).items():    # files a section ships (export bundle)
                (tmp / name).parent.mkdir(parents=True, exist_ok=True)
                (tmp / name).write_bytes(data)
            for f in sec.figures:
                figs.mkdir(exist_ok=True)
                (figs / f"{sec.key}-{f.name}.{f.extension}").write_bytes(f.data())
        if rep.series:                  # the index page overlays every design's nonlinear-plant response
            (tmp / "series.json").write_text(dump_metrics(rep.series), encoding="utf-8")
    return target


def _check_writable(out: Path, option: str = "--out") -> None:
    """A bad ``--out`` or ``--cache-dir`` is bad input: found before any stage runs."""
    from ..exceptions import DesignError

    if out.exists() and not out.is_dir():
        raise DesignError("<cli>", option, str(out), "a writable folder (this is a file)")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise DesignError("<cli>", option, str(out), f"a writable folder ({exc.strerror or exc})") from None


def dump_metrics(metrics: Any) -> str:
    """JSON text of a metrics mapping: numpy converted, non-finite numbers as null, complex
    numbers as [real, imag], any other object by its text."""
    return json.dumps(to_jsonable(metrics), indent=2, default=json_default, allow_nan=False) + "\n"


# ----------------------------------------------------------------------------- driver
def run_report(design_paths: Sequence[str | Path] | None = None, out_dir: str | Path = "reports", *,
               cache: bool = True, quiet: bool = False, cache_dir: str | Path = DEFAULT_CACHE_DIR,
               designs_dir: str | Path = DEFAULT_DESIGNS_DIR, progress: Progress | None = None,
               on_done: Callable[[DesignReport, Path], None] | None = None) -> int:
    """Run the pipeline on each design and write its report.

    Parameters
    ----------
    design_paths : sequence of path, optional
        Design files; default every controller design in ``designs_dir``.
    out_dir : path
        Reports folder: ``<out>/<design>/index.html``, ``metrics.json``, and
        ``<out>/index.html``, ``<out>/summary.json``.
    cache : bool
        Use the on-disk cache in ``cache_dir`` (False: recompute everything, write nothing).
    quiet : bool
        No progress output.
    on_done : callable, optional
        Called as ``on_done(report, folder)`` after each design's report is written.

    Returns
    -------
    int
        0 when every design's outcome is the expected one (it passes, or it fails and declares
        ``[design] expected = "fail"``), 1 otherwise (a design that fails, could not be verified,
        or passes although it declares an expected failure).

    Raises
    ------
    DesignError
        Bad input (the CLI turns it into one line and exit 2); nothing is written.
    """
    if cache:
        _check_writable(Path(cache_dir), "--cache-dir")
    store = Cache(cache_dir, enabled=cache)
    models = StoredModels(store)        # the designs of the run share their arms' modal models
    inputs = resolve_inputs(design_paths, designs_dir, models)
    out = Path(out_dir)
    _check_writable(out)
    remove_stale(out)                   # what a killed run left behind
    prog = progress if progress is not None else Progress(quiet=quiet)
    statuses = []
    provenance = (versions(), git_commit())         # one run, one set of versions and one commit
    from .._blas import single_threaded_blas

    for inp in inputs:
        with single_threaded_blas():    # dense eigenproblems and SDPs: on shared cores threads only contend
            rep = build_report(inp, store, prog, models, provenance=provenance)
        path = write_design_report(rep, out)
        statuses.append(rep.metrics["as_expected"])
        if on_done is not None:
            on_done(rep, path)
    with folder_lock(out):              # a concurrent run's summary is not interleaved with this one
        write_summary(out, store)
    return EXIT_PASS if all(statuses) else EXIT_FAIL
