"""Benchmark: closed-loop verification of the default LQG design.

1. Cold start (fresh interpreter): load the design, reduce, synthesize and verify on the
   reduced, full linear and full nonlinear plants (2 s maneuver); wall time.
2. The full linear (404-state) sampled-data closed loop -- feed-forward, noise, saturation --
   by flexctl and by the python-control route (``sample_system`` + ``interconnect`` with a
   saturation ``nlsys`` + ``input_output_response``): wall-time ratio and agreement of the tip
   trajectory.  flexctl's time covers building the 404-state plant, its exact block ZOH and
   the loop, which ``run_loop`` runs lifted (:mod:`flexctl.verification.lifted`: 16 samples
   per matrix product, sample by sample only in blocks where a torque saturates); the
   sample-by-sample loop (``method="stepwise"``) is timed too, for reference.

Both routes run with one BLAS thread (set here before numpy loads; the machine is shared and
threaded BLAS on these small products only adds contention).  Best of 3 repetitions each.

Three full runs (2 s maneuver, 2001 samples; 2-core machine shared with other jobs, load 3-4):
flexctl loop 12.7 / 7.3 / 11.4 ms, python-control 0.76 / 0.50 / 0.52 s, ratio 59 / 68 / 46x
(median 59x, target 20x); the stepwise loop 73 / 36 / 65 ms (10 / 14 / 8x); tip trajectory
agreement with python-control 9e-15 relative (tip deflection 4e-14).

Prints ONE JSON object.  ``--quick``: shorter hold, no nonlinear plant, one repetition.
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402

from flexctl.pipeline import ModelCache  # noqa: E402

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "designs" / "lqg.toml"

COLD = """
import time, sys
t0 = time.perf_counter()
from flexctl.design import load_design
from flexctl.pipeline import ModelCache, reduce_for, synthesize, verify_design
CACHE = ModelCache()
spec = load_design(sys.argv[1])
red = reduce_for(spec, CACHE)
ctl = synthesize(spec, red, CACHE)
res = verify_design(spec, ctl, tuple(sys.argv[2].split(',')), reduced=red, cache=CACHE)
print(time.perf_counter() - t0, int(all(r.passed for r in res.values())))
"""


def python_control_loop(spec, controller, ref, noise, outputs):
    """The same closed loop with python-control; returns (tip_deflection, tip) and the wall time."""
    from flexctl.pipeline import modal_for
    from flexctl.plant import full_plant

    t0 = time.perf_counter()
    dt = spec.sample_time
    meas = list(controller.measurements)
    G = full_plant(modal_for(spec.arm, CACHE), outputs)
    Gd = control.sample_system(G, dt, method="zoh")
    plant = control.ss(Gd.A, Gd.B, Gd.C, Gd.D, dt, inputs=["tau1", "tau2"], outputs=list(outputs), name="plant")
    Kd = controller.discrete()
    ctrl = control.ss(Kd.A, Kd.B, Kd.C, Kd.D, dt, inputs=[f"e{i}" for i in range(len(meas))],
                      outputs=["u1", "u2"], name="ctrl")
    lim = np.asarray(spec.torque_limit)
    sat = control.nlsys(None, lambda t, x, u, params: np.clip(u[:2] + u[2:], -lim, lim),
                        inputs=["ff1", "ff2", "u1", "u2"], outputs=["tau1", "tau2"], dt=dt, name="sat")
    err = control.nlsys(None, lambda t, x, u, params: u[:len(meas)] - u[len(meas):2 * len(meas)]
                        - u[2 * len(meas):], inputs=[f"r{i}" for i in range(len(meas))]
                        + [f"y{i}" for i in range(len(meas))] + [f"n{i}" for i in range(len(meas))],
                        outputs=[f"e{i}" for i in range(len(meas))], dt=dt, name="err")
    sys_ = control.interconnect(
        [plant, ctrl, sat, err],
        connections=[[f"err.y{i}", f"plant.{o}"] for i, o in enumerate(meas)]
        + [[f"ctrl.e{i}", f"err.e{i}"] for i in range(len(meas))]
        + [["sat.u1", "ctrl.u1"], ["sat.u2", "ctrl.u2"], ["plant.tau1", "sat.tau1"], ["plant.tau2", "sat.tau2"]],
        inplist=["sat.ff1", "sat.ff2"] + [f"err.r{i}" for i in range(len(meas))]
        + [f"err.n{i}" for i in range(len(meas))],
        outlist=["plant.tip_deflection", "plant.tip"], dt=dt)
    r = ref.outputs(tuple(meas), "linear")
    U = np.hstack([ref.tau_ff, r, noise]).T
    resp = control.input_output_response(sys_, T=ref.t, U=U)
    return resp.outputs[0], resp.outputs[1], time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short smoke run")
    args = ap.parse_args(argv)

    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.verification import build_reference, verify
    from flexctl.verification.loop import measurement_noise

    plants = "reduced,linear" if args.quick else "reduced,linear,nonlinear"
    proc = subprocess.run([sys.executable, "-c", COLD, str(DESIGN), plants], capture_output=True, text=True,
                          cwd=ROOT, timeout=1800)
    cold_s, cold_pass = (float(proc.stdout.split()[0]), bool(int(proc.stdout.split()[1]))) \
        if proc.returncode == 0 else (None, None)

    spec = load_design(DESIGN)
    if args.quick:
        spec = replace(spec, maneuver=replace(spec.maneuver, hold=0.5),
                       requirements=replace(spec.requirements, residual_window=(0.25, 0.5)))
    red = reduce_for(spec, CACHE)
    ctl = synthesize(spec, red, CACHE)
    ref = build_reference(spec)
    reps = 1 if args.quick else 3
    from flexctl.spec import design_outputs
    from flexctl.pipeline import modal_for
    from flexctl.plant import full_plant
    from flexctl.verification.linear import LinearPlant
    from flexctl.verification.loop import run_loop

    outputs = tuple(dict.fromkeys(design_outputs(spec) + tuple(ctl.measurements)))
    noise = measurement_noise(spec.measurements.noise_std, ref.n, spec.measurements.seed)
    r_all = ref.outputs(outputs, "linear")
    ours, loops, steps = [], [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        res = verify(spec, ctl, "linear", reduced=red, modal=modal_for(spec.arm, CACHE), baseline=None, modes=None,
                     reference=ref)
        ours.append(time.perf_counter() - t0)
        # the part the python-control route does: 404-state ZOH + the sampled closed loop
        t0 = time.perf_counter()
        plant = LinearPlant(full_plant(modal_for(spec.arm, CACHE), outputs), spec.sample_time, outputs)
        run_loop(plant, ctl, ref, r_all, torque_limit=spec.torque_limit, noise=noise,
                 divergence_tip=spec.verification.divergence_tip, divergence_joint=spec.verification.divergence_joint)
        loops.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plant = LinearPlant(full_plant(modal_for(spec.arm, CACHE), outputs), spec.sample_time, outputs)
        rec_s = run_loop(plant, ctl, ref, r_all, torque_limit=spec.torque_limit, noise=noise,
                         divergence_tip=spec.verification.divergence_tip,
                         divergence_joint=spec.verification.divergence_joint, method="stepwise")
        steps.append(time.perf_counter() - t0)
    peer = []
    for _ in range(reps):
        d_pc, tip_pc, tpc = python_control_loop(spec, ctl, ref, noise, outputs)
        peer.append(tpc)
    n = res.t.shape[0]
    scale = float(np.max(np.abs(tip_pc[:n])))
    rel_tip = float(np.max(np.abs(res.tip - tip_pc[:n])) / scale)
    rel_def = float(np.max(np.abs(res.tip_deflection - d_pc[:n])) / np.max(np.abs(d_pc[:n])))
    i_tip = outputs.index("tip")
    rel_steps = float(np.max(np.abs(res.tip - rec_s.y[:n, i_tip])) / scale)
    out = {
        "benchmark": "verification", "quick": args.quick, "design": str(DESIGN.relative_to(ROOT)),
        "maneuver_s": spec.maneuver.t_final, "samples": int(ref.n),
        "cold_start_verify_s": cold_s, "cold_start_plants": plants, "cold_start_all_passed": cold_pass,
        "linear_loop_s": min(loops),
        "linear_loop_includes": "404-state plant build + exact ZOH + sampled closed loop (noise, saturation)",
        "linear_loop_method": "lifted", "linear_loop_all_s": loops,
        "linear_loop_stepwise_s": min(steps), "lifted_vs_stepwise_tip_max_rel_diff": rel_steps,
        "linear_verify_s": min(ours),
        "linear_verify_includes": "404-state ZOH, closed loop, reduced baseline, 416x416 eigen-analysis, metrics",
        "python_control_loop_s": min(peer), "python_control_loop_all_s": peer,
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "python_control_route": "sample_system(zoh) + interconnect(+ saturation nlsys) + input_output_response",
        "speedup_vs_python_control": min(peer) / min(loops),
        "speedup_stepwise_vs_python_control": min(peer) / min(steps),
        "speedup_vs_python_control_whole_verify": min(peer) / min(ours),
        "target_speedup": 20.0,
        "tip_max_rel_diff": rel_tip, "tip_deflection_max_rel_diff": rel_def, "target_rel_diff": 1e-6,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
