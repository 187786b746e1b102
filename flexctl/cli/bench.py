"""``flexctl bench``: run every ``benchmarks/bench_*.py`` and collect their JSON in one file.

Each script prints one JSON object (timings and ratios against its named peer) on
stdout.  The collected file holds, per benchmark, that object (or the failure: exit
code and the last line of stderr), its wall time, and a description of the
machine.  A Markdown table of every ratio (``speedup``, ``*ratio*``, targets) is
written next to it for the README.

``--help`` needs none of what a run does (the package versions through importlib.metadata, the
subprocesses, the atomic writes of the report package): each is imported where it is used.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..exceptions import DesignError
from ._common import check_out_file, dump_json, path_text, whole_number_in

__all__ = ["add_arguments", "run", "machine_description", "parse_output", "ratio_rows", "markdown_table"]

#: longest --timeout of one benchmark (s)
MAX_TIMEOUT_S = 7 * 24 * 3600


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=path_text, default="reports/benchmarks.json", help="collected JSON (default reports/benchmarks.json)")
    p.add_argument("--quick", action="store_true", help="pass --quick to every benchmark (a fast smoke run)")
    p.add_argument("--dir", type=path_text, default="benchmarks", help="folder of the bench_*.py scripts (default benchmarks/)")
    p.add_argument("--only", action="append", default=[], metavar="NAME",
                   help="run only bench_NAME.py (repeatable)")
    p.add_argument("--timeout", type=whole_number_in(1, MAX_TIMEOUT_S, "seconds: at most one week"), default=3600,
                   help="seconds allowed per benchmark (default 3600, at most one week)")


def _read(path: str, key: str) -> str | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.lower().startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        return None
    return None


def machine_description() -> dict[str, Any]:
    """CPU, cores, memory, OS, the BLAS libraries in use (kernel, threads; threadpoolctl), whether
    numpy advises transparent huge pages (``numpy_huge_pages``: ``NUMPY_MADVISE_HUGEPAGE``, which
    the ``flexctl`` command turns off, and the kernel's ``transparent_hugepage`` mode) and the
    software versions of this machine."""
    import platform

    from .._blas import blas_info
    from .._versions import versions

    mem = _read("/proc/meminfo", "memtotal")
    if mem and mem.endswith("kB") and mem[:-2].strip().isdigit():
        mem = f"{int(mem[:-2]) / 2**20:.1f} GiB"
    from .._validate import usable_cpus

    usable = usable_cpus()
    return {"cpu": _read("/proc/cpuinfo", "model name") or platform.processor() or platform.machine(),
            "logical_cpus": os.cpu_count(), "usable_cpus": usable, "memory": mem,
            "os": platform.platform(), "blas": blas_info(), "numpy_huge_pages": _huge_pages(),
            "load_average": _read_load(), "software": versions()}


def _huge_pages() -> dict[str, Any]:
    """numpy's huge-page advice in this process and the kernel's transparent-huge-page mode."""
    try:
        from numpy._core import multiarray
    except ImportError:                 # numpy 1
        from numpy.core import multiarray

    try:
        mode = Path("/sys/kernel/mm/transparent_hugepage/enabled").read_text().strip()
    except OSError:
        mode = None
    return {"numpy_advises": bool(multiarray._get_madvise_hugepage()),
            "NUMPY_MADVISE_HUGEPAGE": os.environ.get("NUMPY_MADVISE_HUGEPAGE"), "kernel": mode}


def _read_load() -> list[float] | None:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except (OSError, ValueError):
        return None


def parse_output(stdout: str) -> Any:
    """The JSON object a benchmark printed (the whole output, else the last object in it)."""
    import json

    text = stdout.strip()
    try:
        return json.loads(text)
    except ValueError:
        pass
    dec = json.JSONDecoder()
    starts = [i for i, c in enumerate(text) if c == "{" and (i == 0 or text[i - 1] == "\n")]
    for i in reversed(starts):
        try:
            obj, end = dec.raw_decode(text, i)
        except ValueError:
            continue
        if not text[end:].strip():
            return obj
    raise ValueError("no JSON object at the end of the output")


def _leaves(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(obj, dict):
        return [x for k, v in obj.items() for x in _leaves(v, f"{prefix}{k}.")]
    return [(prefix[:-1], obj)]


def ratio_rows(results: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """``(benchmark, key, value)`` of every ratio, speed-up, target and verdict."""
    words = ("speedup", "ratio", "ratios", "target", "meets", "x")
    rows = []
    for name, r in results.items():
        if not r.get("ok"):
            rows.append((name, "failed", r.get("error")))
            continue
        for key, v in _leaves(r["result"]):
            tokens = key.rsplit(".", 1)[-1].lower().split("_")
            if any(t in words or t.startswith("speedup") for t in tokens) and isinstance(v, (int, float, bool)):
                rows.append((name, key, v))
    return rows


def markdown_table(collected: dict[str, Any]) -> str:
    """The README's benchmark table."""
    m = collected["machine"]
    lines = [f"Machine: {m['cpu']}, {m['usable_cpus']} usable CPUs, {m['memory']}; "
             f"{'quick' if collected['quick'] else 'full'} run.", "",
             "| benchmark | quantity | value |", "|---|---|---|"]
    for name, key, v in ratio_rows(collected["benchmarks"]):
        text = f"{v:.3g}" if isinstance(v, float) else str(v)
        lines.append(f"| {name} | {key} | {text} |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    import subprocess

    from ..report.atomic import atomic_write_text

    folder = Path(args.dir)
    scripts = sorted(folder.glob("bench_*.py"))
    if not scripts:                     # before --only: its list of choices would be empty
        raise DesignError("<cli>", "--dir", str(folder), "a folder holding benchmarks/bench_*.py scripts")
    if args.only:
        wanted = {n: f"bench_{n.removeprefix('bench_').removesuffix('.py')}.py" for n in args.only}
        unknown = [n for n, f in wanted.items() if f not in {s.name for s in scripts}]
        if unknown:                     # named as the user wrote it
            raise DesignError("<cli>", "--only", unknown[0], "one of " + ", ".join(s.stem[6:] for s in scripts))
        scripts = [s for s in scripts if s.name in wanted.values()]
    out = check_out_file(args.out)      # before the benchmarks run, not after
    if out.suffix == ".md":             # the table is written next to it as <name>.md
        raise DesignError("<cli>", "--out", args.out, "a JSON file name not ending in .md (the Markdown table "
                          f"is written next to it as {out.with_suffix('.md').name})")
    check_out_file(out.with_suffix(".md"), "--out")
    results: dict[str, Any] = {}
    failed = 0
    for s in scripts:
        name = s.stem.removeprefix("bench_")
        cmd = [sys.executable, str(s.resolve())] + (["--quick"] if args.quick else [])
        print(f"bench {name}: running {'--quick' if args.quick else 'full'} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout,
                                  cwd=s.resolve().parent.parent)
        except subprocess.TimeoutExpired:
            results[name] = {"ok": False, "error": f"timed out after {args.timeout} s",
                             "wall_time_s": time.perf_counter() - t0}
            failed += 1
            continue
        wall = time.perf_counter() - t0
        entry: dict[str, Any] = {"script": str(s), "wall_time_s": wall, "exit_code": proc.returncode}
        try:
            if proc.returncode != 0:
                raise ValueError(f"exit code {proc.returncode}")
            entry.update(ok=True, result=parse_output(proc.stdout))
        except ValueError as exc:
            tail = (proc.stderr.strip().splitlines() or [""])[-1]
            entry.update(ok=False, error=f"{exc}; {tail}".strip("; "))
            failed += 1
        results[name] = entry
        print(f"bench {name}: {'ok' if entry['ok'] else 'FAILED: ' + entry['error']} ({wall:.1f} s)",
              file=sys.stderr, flush=True)
    collected = {"quick": bool(args.quick), "machine": machine_description(), "benchmarks": results}
    atomic_write_text(out, dump_json(collected) + "\n")
    table = markdown_table(collected)
    atomic_write_text(out.with_suffix(".md"), table)
    print(table, end="")
    print(f"written: {out} and {out.with_suffix('.md')}")
    return 1 if failed else 0
