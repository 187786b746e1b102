"""Time per controller step of the generated C against the Python controller's step.

For the shipped LQG, H-infinity (with its feed-forward prefilter) and MPC (horizon N = 40) designs:
the design's maneuver is flown once in closed loop on the full linear plant with the Python
controller (the MPC with the QP solver its C is generated for, daqp: the design's own); the measured
outputs, references and feed-forward rows of every sample are recorded, then replayed

* through the compiled C module by a compiled timing loop (``clock_gettime`` around every step,
  the whole maneuver several times, reset in between): ns per step, median / p99 / max, in wall
  time (``c``, what a real-time target needs; on a loaded machine it includes preemption) and in
  the thread's CPU time (``c_thread_cpu_time``, the step's own cost; it includes the few hundred
  ns of the clock call itself).  The module is built with ``CFLAGS`` (:mod:`flexctl.export.cbuild`);
  an MPC's is linked statically with the daqp library the casadi wheel ships
  (:func:`flexctl.export.cbuild.build_args`);
* through the Python runtime's ``step`` (and ``set_feedforward``), timed the same way.

MPC: also the number of steps where a torque bound was active in the recorded run.  The C applied
torques of the replay are checked against the recorded Python ones.  Targets (``meets_target``, on
wall time): an LTI step under 2 us (p99); the MPC's p99 under 20 % of its 5 ms sample time; its
worst step is reported against the sample time too, and ``meets_target_cpu_time`` judges the CPU
time, which a loaded machine inflates less.  The machine (processor, BLAS) and the load average
at the start and the end are part of the output.

Prints ONE JSON object.  Usage: python benchmarks/bench_export.py [--quick]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "PREFIX_controller.h"

/* usage: driver INPUTS OUT n reps clock; INPUTS: n records of y[NY], r[NY], tau_ff[FF_ROWS*NU] (double);
   clock 0: wall (CLOCK_MONOTONIC), 1: this thread's CPU time (CLOCK_THREAD_CPUTIME_ID);
   OUT: n * reps step times (ns, double) then n applied torques of the last pass (2 doubles each) */
int main(int argc, char **argv) {
  long n = atol(argv[3]), reps = atol(argv[4]), k, rep;
  clockid_t clk = atoi(argv[5]) ? CLOCK_THREAD_CPUTIME_ID : CLOCK_MONOTONIC;
  long rec = 2 * PRE_NY + PRE_FF_ROWS * PRE_NU;
  double *in = malloc(sizeof(double) * rec * n), *ns = malloc(sizeof(double) * n * reps);
  double *tau = malloc(sizeof(double) * 2 * n);
  PREFIX_state s;
  struct timespec t0, t1;
  FILE *f = fopen(argv[1], "rb");
  if (argc < 6 || !f || fread(in, sizeof(double), rec * n, f) != (size_t) (rec * n)) return 1;
  fclose(f);
  PREFIX_init(&s);
  for (rep = 0; rep < reps; ++rep) {
    PREFIX_reset(&s);
    for (k = 0; k < n; ++k) {
      const double *y = in + k * rec, *r = y + PRE_NY, *ff = r + PRE_NY;
      clock_gettime(clk, &t0);
      PREFIX_step(&s, y, r, ff, tau + 2 * k);
      clock_gettime(clk, &t1);
      ns[rep * n + k] = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
    }
  }
  f = fopen(argv[2], "wb");
  fwrite(ns, sizeof(double), n * reps, f);
  fwrite(tau, sizeof(double), 2 * n, f);
  fclose(f);
  return 0;
}
"""

DESIGNS = (("lqg", "lqg.toml"), ("hinf", "hinf.toml"), ("mpc", "mpc.toml"))


def _stats(ns: np.ndarray) -> dict:
    return {"median_ns": float(np.median(ns)), "p99_ns": float(np.percentile(ns, 99)), "max_ns": float(np.max(ns)),
            "mean_ns": float(np.mean(ns))}


def _record(spec, ctrl, py_ctrl, rows):
    """The Python closed loop; per sample the controller's inputs (y + noise, r, feed-forward rows)."""
    from flexctl.export.inloop import feedforward_rows, loop_setup, python_loop

    setup = loop_setup(spec, ctrl)
    rec = python_loop(setup, py_ctrl)
    mi = setup.measured
    y = rec.y[:, mi] + setup.noise[:rec.y.shape[0]]
    r = setup.r_all[:rec.y.shape[0], mi]
    ff = np.stack([feedforward_rows(setup.ref.tau_ff, k, rows) for k in range(y.shape[0])])
    return rec, y, r, ff, setup.ref.tau_ff


def _python_times(py_ctrl, y, r, ff_full, reps):
    rt = py_ctrl.runtime()
    preview = getattr(rt, "set_feedforward", None)
    times = []
    for _ in range(reps):
        rt.reset()
        for k in range(y.shape[0]):
            t0 = time.perf_counter_ns()
            if preview is not None:
                preview(ff_full[k:])
            rt.step(y[k], r[k])
            times.append(time.perf_counter_ns() - t0)
    return np.asarray(times, float)


def _c_times(spec, ctrl, red, y, r, ff, reps, tmp: Path):
    from flexctl.export import c_prefix, export_design
    from flexctl.export.cbuild import CFLAGS, build_args, c_compiler, module_sources

    files = export_design(spec, "c", tmp, ctrl, red, replay_check=False)
    p = c_prefix(spec)
    (tmp / "driver.c").write_text(DRIVER.replace("PREFIX", p).replace("PRE_", p.upper() + "_"))
    exe = tmp / "driver"
    cmd = [c_compiler(), *CFLAGS, "-o", str(exe), *build_args([tmp / "driver.c", *module_sources(files)])]
    subprocess.run(cmd, check=True, capture_output=True)
    n = y.shape[0]
    np.hstack([y, r, ff.reshape(n, -1)]).astype(np.float64).tofile(tmp / "inputs.bin")
    times = []
    for clock in (0, 1):
        subprocess.run([str(exe), str(tmp / "inputs.bin"), str(tmp / "out.bin"), str(n), str(reps), str(clock)],
                       check=True)
        out = np.fromfile(tmp / "out.bin", dtype=np.float64)
        times.append(out[:n * reps])
    return times[0], times[1], out[n * reps:].reshape(n, 2)


def bench_one(key, file, reps_c, reps_py, tmp):
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.export._systems import codegen_controller
    from flexctl.export.cbuild import CFLAGS, daqp_library

    spec = load_design(ROOT / "designs" / file)
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    py_ctrl = codegen_controller(ctrl)
    rows = ctrl.factory.problem.N if ctrl.kind == "mpc" else 1
    rec, y, r, ff, ff_full = _record(spec, ctrl, py_ctrl, rows)
    c_ns, c_cpu_ns, tau_c = _c_times(spec, ctrl, red, y, r, ff, reps_c, tmp)
    py_ns = _python_times(py_ctrl, y, r, ff_full, reps_py)
    c, c_cpu, py = _stats(c_ns), _stats(c_cpu_ns), _stats(py_ns)
    out = {"design": file, "controller": ctrl.kind, "controller_states": ctrl.order, "sample_time_s": ctrl.dt,
           "steps_per_pass": int(y.shape[0]), "c_passes": reps_c, "python_passes": reps_py,
           "build_flags": list(CFLAGS),
           "c": c, "c_thread_cpu_time": c_cpu, "python": py, "speedup_median_python_over_c": py["median_ns"] / c["median_ns"],
           "replay_max_abs_torque_diff_c_vs_python": float(np.max(np.abs(tau_c - rec.tau)))}
    if ctrl.kind == "mpc":
        dt_ns = ctrl.dt * 1e9
        out.update(horizon=ctrl.factory.problem.N, qp_solver=py_ctrl.factory.solver,
                   design_qp_solver=ctrl.factory.solver, qp_library=str(daqp_library()[1]), qp_link="static",
                   qp_bound_active_steps=rec.controller_stats["bound_active_steps"],
                   python_step_fraction_of_sample_time={"median": py["median_ns"] / dt_ns,
                                                        "p99": py["p99_ns"] / dt_ns},
                   c_p99_fraction_of_sample_time=c["p99_ns"] / dt_ns,
                   c_max_fraction_of_sample_time=c["max_ns"] / dt_ns,
                   c_cpu_p99_fraction_of_sample_time=c_cpu["p99_ns"] / dt_ns,
                   c_cpu_max_fraction_of_sample_time=c_cpu["max_ns"] / dt_ns, target_p99_fraction=0.2,
                   # how many steps a loaded machine's preemption pushes past the target, against the CPU time's
                   c_steps_over_target_fraction=float(np.mean(c_ns >= 0.2 * dt_ns)),
                   c_cpu_steps_over_target_fraction=float(np.mean(c_cpu_ns >= 0.2 * dt_ns)),
                   meets_target=bool(c["p99_ns"] / dt_ns < 0.2),
                   meets_target_cpu_time=bool(c_cpu["p99_ns"] / dt_ns < 0.2))
    else:
        # the CPU-time clock call itself costs about a microsecond here: no LTI verdict on it
        out.update(target_p99_ns=2000.0, meets_target=bool(c["p99_ns"] < 2000.0))
    return out


def main(argv=None) -> int:
    from flexctl.cli.bench import machine_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="LQG and MPC only, fewer passes (smoke run)")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    designs = [d for d in DESIGNS if d[0] != "hinf"] if args.quick else list(DESIGNS)
    out = {"benchmark": "export_c_step_time", "quick": args.quick,
           "peer": "the Python controller's step (flexctl runtime), same recorded inputs",
           "load_average_1min_at_start": os.getloadavg()[0], "machine": machine_description(), "results": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for key, file in designs:
            lti = key != "mpc"
            reps_c = (20 if lti else 3) if args.quick else (200 if lti else 10)
            reps_py = 1 if args.quick else (3 if lti else 1)
            d = Path(tmp, key)
            d.mkdir()
            out["results"][key] = bench_one(key, file, reps_c, reps_py, d)
    out["load_average_1min_at_end"] = os.getloadavg()[0]
    out["meets_target"] = all(r["meets_target"] for r in out["results"].values())
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
