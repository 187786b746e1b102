"""Benchmark: the main job, ``flexctl report`` of every shipped design, cold and warm.

Cold: an empty cache folder; warm: the same command again with nothing changed.  Each run
is a separate ``python -m flexctl report --quiet`` process (what a user waits for,
imports included).  Reported: wall time of both runs, the per-stage breakdown summed
over the designs (from each report's ``metrics.json``, run section) and per design,
the peak resident memory of the cold run (``ru_maxrss`` of the child), the CPU time of the
report and its workers over the wall time (the cores kept busy), the processor
and the BLAS kernel in use.  ``--baseline DIR`` (a checkout of another commit, e.g.
``git worktree add /tmp/base <commit>``) runs that tree's report in the same way in the
same run and adds the ratios.

Targets: cold <= 60 s and warm <= 5 s on a quiet machine, peak memory <= 2 GiB.
``--quick`` reports one design (``designs/lqg.toml``) only.  Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_COLD_S, TARGET_WARM_S, TARGET_PEAK_GIB = 60.0, 5.0, 2.0


def _load() -> float:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def _run(tree: Path, designs: list[str], out: Path, cache: Path, timeout: float) -> dict:
    """One ``flexctl report`` process of ``tree``'s flexctl: wall time, peak RSS, exit code, and the
    CPU time (user + system) of it and the worker processes it waited for, over the wall time: the
    cores it kept busy on average (``wait4``'s resource usage)."""
    cmd = [sys.executable, "-m", "flexctl", "report", *designs, "--out", str(out), "--cache-dir", str(cache),
           "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(tree))
    load0 = _load()
    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=err)
        while True:                     # wait4: the child's own peak RSS
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - t0 > timeout:
                p.kill()
            time.sleep(0.05)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        tail = (err.read().strip().splitlines() or [""])[-1][:300]
    cpu = usage.ru_utime + usage.ru_stime
    return {"wall_s": wall, "exit_code": p.returncode, "peak_rss_bytes": usage.ru_maxrss * 1024,
            "cpu_s": cpu, "cores_busy": cpu / wall,
            "load_before": load0, "load_after": _load(), "stderr_tail": tail}


def _stages(out: Path) -> dict:
    """Per-stage wall time summed over the designs, and per design, from the reports' metrics."""
    total: dict[str, float] = {}
    per_design: dict[str, dict[str, float]] = {}
    for m in sorted(out.glob("*/metrics.json")):
        data = json.loads(m.read_text())
        rows = data.get("sections", {}).get("run", {}).get("metrics", {}).get("stages", [])
        per_design[data.get("design", m.parent.name)] = {r["stage"]: r["wall_time_s"] for r in rows}
        for r in rows:
            total[r["stage"]] = total.get(r["stage"], 0.0) + float(r["wall_time_s"])
    return {"total_s": total, "per_design_s": per_design}


def measure(tree: Path, designs: list[str], timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
        out, cache = Path(tmp) / "reports", Path(tmp) / "cache"
        cold = _run(tree, designs, out, cache, timeout)
        cold_stages = _stages(out)
        warm = _run(tree, designs, out, cache, timeout)
        warm_stages = _stages(out)
    return {"tree": str(tree), "cold": {**cold, "stages": cold_stages}, "warm": {**warm, "stages": warm_stages}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one design (designs/lqg.toml) only")
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="a checkout of another flexctl commit, run the same way for the ratios")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds allowed per report run")
    args = ap.parse_args(argv)
    from flexctl.cli.bench import machine_description

    designs = ["designs/lqg.toml"] if args.quick else []          # [] = every shipped controller design
    ours = measure(ROOT, designs, args.timeout)
    out = {"benchmark": "report", "designs": designs or "every controller design in designs/",
           "machine": machine_description(), "this_tree": ours}
    cold, warm = ours["cold"], ours["warm"]
    peak_gib = cold["peak_rss_bytes"] / 2**30 if cold["peak_rss_bytes"] else None
    out.update({
        "cold_wall_s": cold["wall_s"], "warm_wall_s": warm["wall_s"], "peak_rss_gib": peak_gib,
        "target_cold_s": TARGET_COLD_S, "target_warm_s": TARGET_WARM_S, "target_peak_gib": TARGET_PEAK_GIB,
        "meets_target_cold": cold["wall_s"] <= TARGET_COLD_S and cold["exit_code"] in (0, 1),
        "meets_target_warm": warm["wall_s"] <= TARGET_WARM_S and warm["exit_code"] in (0, 1),
        "meets_target_peak": peak_gib is not None and peak_gib <= TARGET_PEAK_GIB,
    })
    if args.baseline:
        base = measure(Path(args.baseline).resolve(), designs, args.timeout)
        out["baseline"] = base
        out["speedup_cold"] = base["cold"]["wall_s"] / cold["wall_s"]
        out["speedup_warm"] = base["warm"]["wall_s"] / warm["wall_s"]
    out["meets_target"] = bool(out["meets_target_cold"] and out["meets_target_warm"] and out["meets_target_peak"])
    print(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
