"""Benchmark: the geometrically exact (co-rotational) plant against the floating-frame chord
plant and scipy's solve_ivp (Radau) on the exact plant's own equations.

Prints ONE JSON object.  ``--quick`` runs a short window on a coarse mesh (a smoke test).

The standard maneuver: joint 1 from 0 to 90 degrees in 1 s on a minimum-jerk quintic,
joint 2 straight, open-loop rigid-body feed-forward, 2 s simulated, dt = 5e-4 s,
rho_inf = 0.9 (the verification harness's step).  Reported:

* wall time of the 2 s for the exact plant (after one warm-up run that loads the compiled
  kernels) and for the floating-frame chord plant, the same run; ``target_wall_s`` = 0.3.
  The feed-forward torques are tabulated on the step grid before the runs, as the
  verification harness does (its reference holds them); the table's own cost is reported;
* the exact plant with the consistent mass (the option), the same run: wall time and its tip
  deflection's difference from the lumped exact plant's;
* solve_ivp (Radau, exact Jacobian: tangent plus the damping matrix) on
  ``M q'' = F tau - f_int(q) - B' Cd B q'`` of the same arm over a short window, as wall time
  per simulated second, and its tip difference from ours; when it does not finish within its
  wall-time budget, the time it reached gives a lower bound of its cost;
* the maximum tip-deflection difference between the exact and the floating-frame plant in
  the standard maneuver, absolute and relative to the exact plant's peak;
* the compiled kernels one call at a time (``kernels``, :func:`kernel_breakdown`): the element
  pass with and without tangent and damping, the damping's products, the factorization and
  the solve, us per call;
* the compile cost (``compile``): the first use of the exact plant (both mass models) in a
  fresh process with an empty numba cache, as after a fresh install, wall and CPU time and per
  kernel the compilations and their CPU time; then the same in a second process with that
  cache (it should compile nothing) and the cache's index files;
* closed loop against a baseline revision (full run only; ``--closed-baseline REV``, default
  :data:`CLOSED_LOOP_BASELINE`): the closed loop of `designs/lqg.toml` through the harness at each
  step of :data:`BASELINE_STEPS` (:func:`closed_run`), alternated processes as for the open loop;
  ``target_wall_s`` = 0.3 at the 0.5 ms step;
* closed loop (full run only): the default LQG design verified on both nonlinear plants
  through the harness, wall times and tip-deflection difference;
* against a baseline revision of this repository (``--baseline REV``, default
  :data:`BASELINE`; ``none`` skips it): the exact plant's open-loop run of that revision and of
  this tree, each in its own process (``git archive`` of the revision's ``flexctl/`` in a
  temporary folder), alternated ``--repeats`` times, at each step of :data:`BASELINE_STEPS`
  (0.5 ms and 62.5 us, the feed-forward held over each 0.5 ms): the minimum wall time of each
  and their ratio, the same for the step loop alone in the main thread's CPU time (less
  sensitive to the other jobs on a shared machine) and per step, the Newton work per step and
  the largest difference of the tip deflections relative to the baseline's peak (the agreement
  target: 1e-8; ``bitwise_identical`` when they are the same numbers).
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

import numpy as np

from _baseline import extract_revision  # noqa: E402  (benchmarks/, the script's folder)

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
DT, RHO = 5e-4, 0.9

#: the integrator steps of the comparison with the baseline: the harness's step and the fine one of
#: the step-convergence study (8 steps per 0.5 ms), each on 2 s of the standard maneuver
BASELINE_STEPS = (5e-4, 6.25e-5)

#: the revision whose exact plant the comparison runs (the README's figures compare with it)
BASELINE = "43ee3b4"

#: the revision whose closed loop through the harness the closed-loop comparison runs
CLOSED_LOOP_BASELINE = "a843411"


def _maneuver(params, n_e):
    from flexctl.dynamics import RigidArm, feedforward_torque, minimum_jerk

    traj = minimum_jerk([0.0, 0.0], [np.pi / 2, 0.0], 1.0)
    return feedforward_torque(RigidArm.from_params(params, n_e), traj)


def open_loop(quick: bool) -> dict:
    from flexctl.dynamics import build_nonlinear_arm, simulate_nonlinear
    from flexctl.dynamics.corotational import build_corotational_arm, simulate_exact
    from flexctl.params import load_arm

    params = load_arm(ROOT / "designs" / "seed_arm.toml")
    n_e = 10 if quick else params.elements_per_link
    T = 0.2 if quick else 2.0
    ff = _maneuver(params, n_e)
    t0 = time.perf_counter()
    table = np.array([ff(k * DT, None, None) for k in range(int(round(T / DT)) + 2)])
    table_s = time.perf_counter() - t0

    def fn(t, q, qd):
        return table[min(int(round(t / DT)), table.shape[0] - 1)]

    t0 = time.perf_counter()
    exact = build_corotational_arm(params, n_e)
    build_exact = time.perf_counter() - t0
    simulate_exact(exact, exact.configuration(), np.zeros(exact.ndof), fn, 0.01, DT, rho_inf=RHO)   # warm-up
    r_ex = simulate_exact(exact, exact.configuration(), np.zeros(exact.ndof), fn, T, DT, rho_inf=RHO)
    t0 = time.perf_counter()
    chord = build_nonlinear_arm(params, n_e, frame="chord")
    build_chord = time.perf_counter() - t0
    r_ch = simulate_nonlinear(chord, chord.configuration(), np.zeros(chord.ndof), fn, T, DT, rho_inf=RHO)
    t0 = time.perf_counter()
    cons = build_corotational_arm(params, n_e, mass="consistent")
    build_cons = time.perf_counter() - t0
    simulate_exact(cons, cons.configuration(), np.zeros(cons.ndof), fn, 0.01, DT, rho_inf=RHO)      # warm-up
    r_co = simulate_exact(cons, cons.configuration(), np.zeros(cons.ndof), fn, T, DT, rho_inf=RHO)
    kc = min(len(r_ex.t), len(r_co.t))
    diff_c = np.abs(r_ex.tip_deflection[:kc] - r_co.tip_deflection[:kc])
    k = min(len(r_ex.t), len(r_ch.t))
    diff = np.abs(r_ex.tip_deflection[:k] - r_ch.tip_deflection[:k])
    peak = float(np.abs(r_ex.tip_deflection).max())
    steps = len(r_ex.t) - 1
    return {
        "problem": f"seed arm, {n_e} elements per link, theta1 0 -> 90 deg in 1 s (minimum jerk), open-loop "
                   f"feed-forward, {T} s at dt {DT} s, rho_inf {RHO}",
        "exact": {"dof": exact.ndof, "build_s": build_exact, "wall_s": r_ex.wall_time, "completed": r_ex.completed,
                  "newton_iterations_per_step": r_ex.newton_iterations / steps,
                  "factorizations_per_step": r_ex.factorizations / steps,
                  "peak_tip_deflection_mm": 1e3 * peak},
        "exact_consistent_mass": {"dof": cons.ndof, "build_s": build_cons, "wall_s": r_co.wall_time,
                                  "completed": r_co.completed,
                                  "newton_iterations_per_step": r_co.newton_iterations / max(len(r_co.t) - 1, 1),
                                  "peak_tip_deflection_mm": 1e3 * float(np.abs(r_co.tip_deflection).max()),
                                  "max_tip_deflection_difference_to_lumped_mm": 1e3 * float(diff_c.max()),
                                  "wall_ratio_to_lumped": r_co.wall_time / r_ex.wall_time},
        "feedforward_table_s": table_s,
        "floating_frame_chord": {"dof": chord.ndof, "build_s": build_chord, "wall_s": r_ch.wall_time,
                                 "completed": r_ch.completed,
                                 "peak_tip_deflection_mm": 1e3 * float(np.abs(r_ch.tip_deflection).max())},
        "speedup_vs_floating_frame": r_ch.wall_time / r_ex.wall_time,
        "max_tip_deflection_difference_mm": 1e3 * float(diff.max()),
        "max_tip_deflection_difference_rel_peak": float(diff.max()) / peak,
        "max_tip_xy_difference_mm": 1e3 * float(np.linalg.norm(r_ex.tip_xy[:k] - r_ch.tip_xy[:k], axis=1).max()),
        "simulated_s": T,
        "target_wall_s": 0.3 if not quick else None,
        "meets_target": bool(r_ex.wall_time <= 0.3) if not quick else None,
        "_arm": exact, "_fn": fn, "_ours": r_ex,
    }


def exact_run(quick: bool, runs: int, dt: float = DT) -> dict:
    """The exact plant's open-loop run at the step ``dt`` (warm-up, then ``runs`` timed runs) of
    whatever ``flexctl`` this process imports: the best wall and CPU time, Newton work and the
    tip deflection (the runs are deterministic).  The feed-forward is tabulated every ``DT`` and
    held over the steps in between, as the harness holds each sample's torque."""
    from flexctl.dynamics.corotational import CorotationalAlpha, build_corotational_arm, simulate_exact
    from flexctl.params import load_arm

    params = load_arm(ROOT / "designs" / "seed_arm.toml")
    n_e = 10 if quick else params.elements_per_link
    T = 0.2 if quick else 2.0
    ff = _maneuver(params, n_e)
    table = np.array([ff(k * DT, None, None) for k in range(int(round(T / DT)) + 2)])

    sub = int(round(DT / dt))

    def fn(t, q, qd):
        return table[min(int(t / DT + 1e-9), table.shape[0] - 1)]

    arm = build_corotational_arm(params, n_e)
    simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), fn, 0.01, dt, rho_inf=RHO)   # warm-up
    walls, cpus = [], []
    for _ in range(runs):
        r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), fn, T, dt, rho_inf=RHO)
        walls.append(r.wall_time)
        # the same steps again, in the thread's CPU time (on a loaded machine, less the others' share)
        integ = CorotationalAlpha(arm, dt, RHO)
        integ.reset(arm.configuration(), np.zeros(arm.ndof))
        c0 = time.thread_time()
        for k in range(len(r.t) - 1):
            integ.step(table[k // sub])
        cpus.append(time.thread_time() - c0)
    steps = len(r.t) - 1
    return {"wall_s": min(walls), "cpu_s": min(cpus), "completed": r.completed,
            "newton_iterations_per_step": r.newton_iterations / steps,
            "factorizations_per_step": r.factorizations / steps, "tip_deflection": r.tip_deflection}


def _worker(tree: Path, quick: bool, runs: int, out: Path, dt: float = DT, closed: bool = False) -> dict:
    """:func:`exact_run` (``closed``: :func:`closed_run`) in a fresh process importing the
    ``flexctl`` of ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--closed-worker" if closed else "--worker", str(out),
           "--runs", str(runs), "--dt", repr(dt)]
    subprocess.run(cmd + (["--quick"] if quick else []), env=env, check=True, cwd=str(ROOT),
                   stdout=subprocess.DEVNULL)
    with np.load(out) as z:
        d = {k: z[k] for k in z.files}
    return {k: (v if k == "tip_deflection" else v.item()) for k, v in d.items()}


def compile_run() -> dict:
    """The first use of the exact plant in this process: build the seed arm with each mass
    model and run 0.01 s of the maneuver, wall and CPU time; the kernels numba compiled
    (``numba:compile`` events: none for a kernel loaded from its cache), per kernel the count
    and the CPU time including the kernels it calls."""
    from numba.core import event

    compiled: dict[str, list] = {}
    stack: list[float] = []

    class _Count(event.Listener):
        def on_start(self, ev):
            stack.append(time.process_time())

        def on_end(self, ev):
            f = ev.data["dispatcher"].py_func
            cpu = time.process_time() - stack.pop()
            if f.__module__.startswith("flexctl."):
                c = compiled.setdefault(f.__name__, [0, 0.0])
                c[0] += 1
                c[1] += cpu

    event.register("numba:compile", _Count())
    w0, c0 = time.perf_counter(), time.process_time()
    from flexctl.dynamics.corotational import build_corotational_arm, simulate_exact
    from flexctl.params import load_arm

    params = load_arm(ROOT / "designs" / "seed_arm.toml")
    ff = _maneuver(params, params.elements_per_link)
    for mass in ("lumped", "consistent"):
        arm = build_corotational_arm(params, params.elements_per_link, mass=mass)
        simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), ff, 0.01, DT, rho_inf=RHO)
    return {"wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0,
            "compiled": {k: {"count": n, "cpu_s": t} for k, (n, t) in sorted(compiled.items())}}


def cold_compile() -> dict:
    """:func:`compile_run` in a fresh process with an empty numba cache (``NUMBA_CACHE_DIR``), as
    after a fresh install, then in a second process with that cache: the cold and warm cost of
    the exact plant's first run, the kernels compiled more than once (each should compile for
    one type signature), and the index files the cache holds."""
    with tempfile.TemporaryDirectory(prefix="flexctl-numba-") as tmp:
        runs = {}
        for name in ("cold", "warm"):
            out = Path(tmp) / f"{name}.json"
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"), PYTHONPATH=str(ROOT))
            subprocess.run([sys.executable, str(Path(__file__).resolve()), "--compile-worker", str(out)], env=env,
                           check=True, cwd=str(ROOT), stdout=subprocess.DEVNULL)
            runs[name] = json.loads(out.read_text())
        indexes = sorted(p.name for p in (Path(tmp) / "cache").rglob("*.nbi"))
    cold, warm = runs["cold"], runs["warm"]
    return {"problem": "build the seed arm (lumped and consistent mass) and run 0.01 s of the maneuver, first use "
                       "in a process",
            "cold": cold, "warm": warm,
            "compiled_more_than_once": sorted(k for k, v in cold["compiled"].items() if v["count"] > 1),
            "warm_recompiled": sorted(warm["compiled"]), "cache_index_files": len(indexes)}


def against_baseline(rev: str, quick: bool, repeats: int, closed: bool = False) -> dict:
    """This tree's exact plant against revision ``rev``'s, same problem, alternated processes, at
    each step of :data:`BASELINE_STEPS` (``steps``, keyed by the step in microseconds): the open
    loop (:func:`exact_run`), or with ``closed`` the closed loop through the harness
    (:func:`closed_run`, whose target, 0.3 s for the 2 s maneuver, is on the harness's 0.5 ms step)."""
    out = {"baseline_revision": rev, "repeats": repeats, "load_average_1_5_15": list(os.getloadavg()), "steps": {}}
    with tempfile.TemporaryDirectory(prefix="flexctl-baseline-") as tmp:
        tmp = Path(tmp)
        extract_revision(rev, tmp)
        for dt in BASELINE_STEPS:
            runs = {"baseline": [], "this_tree": []}
            for _ in range(repeats):
                for name, tree in (("baseline", tmp / "tree"), ("this_tree", ROOT)):
                    runs[name].append(_worker(tree, quick, 1, tmp / f"{name}.npz", dt, closed=closed))
            c = _compare(runs, dt, 0.2 if quick else 2.0)
            if closed and dt == DT:
                c["target_wall_s"] = 0.3
                c["meets_target"] = bool(c["this_tree"]["wall_s_min"] <= 0.3)
            out["steps"][f"{dt * 1e6:g}us"] = c
    out["load_average_1_5_15_end"] = list(os.getloadavg())
    return out


def _compare(runs: dict, dt: float, T: float) -> dict:
    """Best (minimum) times of the alternated runs of both trees at one step, their ratios, the
    cost per step and the largest tip-deflection difference relative to the baseline's peak."""
    best = {k: min(v, key=lambda d: d["wall_s"]) for k, v in runs.items()}
    old, new = best["baseline"]["tip_deflection"], best["this_tree"]["tip_deflection"]
    k = min(old.size, new.size)
    diff = float(np.abs(new[:k] - old[:k]).max())
    peak = float(np.abs(old).max())
    steps = int(round(T / dt))
    out = {"dt_s": dt, "steps": steps}
    for name, runs_ in runs.items():
        b = best[name]
        cpu = min(r["cpu_s"] for r in runs_)
        out[name] = {"wall_s_min": b["wall_s"], "wall_s_all": [r["wall_s"] for r in runs_],
                     "cpu_s_min": cpu, "cpu_us_per_step": 1e6 * cpu / steps,
                     "completed": bool(b["completed"]),
                     "newton_iterations_per_step": b["newton_iterations_per_step"],
                     "factorizations_per_step": b["factorizations_per_step"]}
    out["speedup_vs_baseline"] = out["baseline"]["wall_s_min"] / out["this_tree"]["wall_s_min"]
    out["speedup_vs_baseline_cpu_time"] = out["baseline"]["cpu_s_min"] / out["this_tree"]["cpu_s_min"]
    out["max_tip_deflection_difference_m"] = diff
    out["max_tip_deflection_difference_rel_peak"] = diff / peak
    out["bitwise_identical"] = bool(old.size == new.size and np.array_equal(old, new))
    out["agreement_target_rel_peak"] = 1e-8
    out["meets_agreement_target"] = bool(diff / peak <= 1e-8)
    return out


def kernel_breakdown(rounds: int = 15, calls: int = 200) -> dict:
    """The exact plant's compiled kernels one call at a time (the best of ``rounds`` rounds of
    ``calls`` calls, thread CPU time, the call from Python included), on the seed arm at a
    configuration of the maneuver (joint 1 at 0.6 rad, the links slightly bent and moving), as
    a time step uses them: the element pass (:func:`~flexctl.dynamics._corot_kernels.forces`)
    without damping, with and without the tangent, and with the damping, the damping's two
    products alone (:func:`~flexctl.dynamics._corot_kernels.matvec`), the factorization and
    the solve of the iteration matrix within its envelope (the solve with copying its
    right-hand side in), in us per call."""
    from flexctl.dynamics import _corot_kernels as k
    from flexctl.dynamics.corotational import build_corotational_arm
    from flexctl.params import load_arm

    arm = build_corotational_arm(load_arm(ROOT / "designs" / "seed_arm.toml"))
    b = arm.beams
    n, p = b.ndof, b.bandwidth
    rng = np.random.default_rng(0)
    q = arm.configuration(0.6, 0.1) + 1e-4 * rng.standard_normal(n)
    v = 1e-2 * rng.standard_normal(n)
    Cs, Cr = b.damping_blocks
    none = np.zeros((0, 0))
    f = np.zeros(n)
    ab = np.zeros((p + 1, n))
    ab[0] = b.mass
    k.forces(q, v, b.dofs, b.fixed, b.fixed, b.l0, b.EA, b.EI, none, none, 1e-7, f, ab, True)
    L = np.empty((n, p + 1))
    rhs, x = rng.standard_normal(n), np.empty(n)
    es, er = rng.standard_normal(Cs.shape[0]), rng.standard_normal(Cr.shape[0])
    gs, gr = np.empty_like(es), np.empty_like(er)
    band = ab.copy()

    def solve():                            # a fresh right-hand side each time: no growth to overflow
        x[:] = rhs
        k.ldl_solve(L, x, b.envelope)

    def element_pass(damping, tangent):
        return lambda: k.forces(q, v, b.dofs, b.fixed, b.fixed, b.l0, b.EA, b.EI, *damping, 1e-7, f, band, tangent)

    cases = {"element_pass_us": element_pass((none, none), False),
             "element_pass_tangent_us": element_pass((none, none), True),
             "element_pass_damping_us": element_pass((Cs, Cr), False),
             "element_pass_damping_tangent_us": element_pass((Cs, Cr), True),
             "damping_products_us": lambda: (k.matvec(Cs, es, gs), k.matvec(Cr, er, gr)),
             "factorization_us": lambda: k.ldl_factor(ab, L, b.envelope),
             "solve_us": solve}
    out = {}
    for name, fn in cases.items():
        fn()
        best = np.inf
        for _ in range(rounds):
            c0 = time.thread_time()
            for _ in range(calls):
                fn()
            best = min(best, (time.thread_time() - c0) / calls)
        out[name] = 1e6 * best
    return out


class _OverBudget(Exception):
    pass


def radau(arm, fn, ours, window: float, budget_s: float) -> dict:
    """solve_ivp (Radau) on the exact plant's equations over ``window`` seconds, stopped after
    ``budget_s`` of wall time (then the time it reached gives a lower bound of its cost)."""
    from scipy.integrate import solve_ivp

    n = arm.ndof
    b = arm.beams

    # the same torque convention as generalized-alpha: the torque held over [t_k, t_k+1) acts
    # at the step end, i.e. the continuous input ramps from tau_{k-1} to tau_k over the step
    def tau_of(t):
        k = int(np.floor(t / DT + 1e-9))
        a, c = fn(max(k - 1, 0) * DT, None, None), fn(k * DT, None, None)
        s = t / DT - k
        return (1 - s) * np.asarray(a) + s * np.asarray(c) if k > 0 else s * np.asarray(c)

    reached = [0.0]
    t0 = time.perf_counter()

    def f(t, y):
        if time.perf_counter() - t0 > budget_s:
            raise _OverBudget
        reached[0] = max(reached[0], t)
        return np.concatenate([y[n:], arm.acceleration(y[:n], y[n:], tau_of(t))])

    def jac(t, y):
        q = y[:n]
        Bq = b.deformation_matrix(q)
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -arm.tangent(q) / b.mass[:, None]
        J[n:, n:] = -(Bq.T @ b.Cd @ Bq) / b.mass[:, None]
        return J

    t_eval = ours.t[ours.t <= window + 1e-12]
    y0 = np.concatenate([ours.q[0], ours.qd[0]])
    out = {"method": "Radau", "rtol": 1e-4, "atol": 1e-10, "dof": n, "window_s": float(t_eval[-1]),
           "budget_s": budget_s}
    try:
        sol = solve_ivp(f, (0.0, float(t_eval[-1])), y0, method="Radau", jac=jac, rtol=1e-4, atol=1e-10,
                        t_eval=t_eval)
    except _OverBudget:
        wall = time.perf_counter() - t0
        out.update(finished=False, reached_s=reached[0], wall_s=wall,
                   wall_per_sim_s_lower_bound=wall / max(reached[0], 1e-12))
        return out
    wall = time.perf_counter() - t0
    out.update(finished=True, success=bool(sol.success), nfev=int(sol.nfev), njev=int(sol.njev), wall_s=wall,
               wall_per_sim_s=wall / float(t_eval[-1]))
    if sol.success:
        tip = arm.outputs(sol.y[:n].T)["tip_deflection"]
        out["tip_deflection_difference_mm"] = 1e3 * float(np.abs(tip - ours.tip_deflection[:len(t_eval)]).max())
    return out


def closed_run(runs: int, dt: float = DT) -> dict:
    """The closed loop of ``designs/lqg.toml`` on the exact plant through the harness
    (:func:`flexctl.verification.verify` on the nonlinear plant at the integrator step ``dt``,
    without the step check) of whatever ``flexctl`` this process imports: the plant, the
    reference, the design model's baseline and the loop's eigen-analysis built beforehand, one
    warm-up run, then ``runs`` timed runs: the best wall and CPU time, the Newton work and the
    tip deflection (the runs are deterministic).  The eigen-analysis's own cost is reported
    beside it."""
    from dataclasses import replace

    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for, synthesize
    from flexctl.verification import closed_loop_modes, verify
    from flexctl.plant.modal import full_plant
    from flexctl.verification.harness import build_nonlinear_plant, linear_form
    from flexctl.verification.reference import build_reference

    spec = load_design(ROOT / "designs" / "lqg.toml")
    spec = replace(spec, verification=replace(spec.verification, max_step=dt, step_check=False))
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    ref = build_reference(spec)
    base = verify(spec, ctrl, "reduced", reduced=red, reference=ref)
    modal = modal_for(spec.arm, CACHE)
    t0 = time.perf_counter()
    modes = closed_loop_modes(linear_form(ctrl), full_plant(modal, ctrl.measurements))
    modes_s = time.perf_counter() - t0
    plant = build_nonlinear_plant(spec.arm)
    kw = dict(reduced=red, modal=modal, baseline=base, modes=modes, reference=ref, model=plant)
    verify(spec, ctrl, "nonlinear", **kw)                                   # warm-up
    walls, cpus = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.thread_time()
        r = verify(spec, ctrl, "nonlinear", **kw)
        cpus.append(time.thread_time() - c0)
        walls.append(time.perf_counter() - w0)
    it = r.info["integrator"]
    return {"wall_s": min(walls), "cpu_s": min(cpus), "completed": not r.diverged, "eigen_analysis_s": modes_s,
            "newton_iterations_per_step": it["newton_iterations"] / it["steps"],
            "factorizations_per_step": it["factorizations"] / it["steps"], "tip_deflection": r.tip_deflection}


def closed_loop() -> dict:
    import flexctl.verification.harness as harness
    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for, synthesize
    from flexctl.verification import verify

    spec = load_design(ROOT / "designs" / "lqg.toml")
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    base = verify(spec, ctrl, "reduced", reduced=red)
    out, series = {}, {}
    saved = harness.NONLINEAR_MODEL
    try:
        for model in ("corotational", "floating-frame-chord"):
            harness.NONLINEAR_MODEL = model
            t0 = time.perf_counter()
            r = verify(spec, ctrl, "nonlinear", reduced=red, modal=modal_for(spec.arm, CACHE), baseline=base)
            out[model] = {"wall_s": time.perf_counter() - t0, "passed": r.passed, "diverged": r.diverged,
                          "checks": {c["name"]: c["value"] for c in r.checks}}
            series[model] = r.tip_deflection
    finally:
        harness.NONLINEAR_MODEL = saved
    a, c = series["corotational"], series["floating-frame-chord"]
    k = min(a.size, c.size)
    out["max_tip_deflection_difference_mm"] = 1e3 * float(np.abs(a[:k] - c[:k]).max())
    out["speedup_vs_floating_frame"] = out["floating-frame-chord"]["wall_s"] / out["corotational"]["wall_s"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="short smoke run")
    p.add_argument("--baseline", default=BASELINE, metavar="REV",
                   help=f"git revision whose exact plant to compare with (default {BASELINE}; 'none': skip)")
    p.add_argument("--repeats", type=int, default=3, help="alternated runs of baseline and this tree (default 3)")
    p.add_argument("--closed-baseline", default=CLOSED_LOOP_BASELINE, metavar="REV",
                   help=f"git revision whose closed loop to compare with (default {CLOSED_LOOP_BASELINE}; 'none': "
                        "skip)")
    p.add_argument("--worker", metavar="NPZ", help=argparse.SUPPRESS)
    p.add_argument("--closed-worker", metavar="NPZ", help=argparse.SUPPRESS)
    p.add_argument("--compile-worker", metavar="JSON", help=argparse.SUPPRESS)
    p.add_argument("--runs", type=int, default=1, help=argparse.SUPPRESS)
    p.add_argument("--dt", type=float, default=DT, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        np.savez(args.worker, **exact_run(args.quick, args.runs, args.dt))
        return 0
    if args.closed_worker:
        np.savez(args.closed_worker, **closed_run(args.runs, args.dt))
        return 0
    if args.compile_worker:
        Path(args.compile_worker).write_text(json.dumps(compile_run()))
        return 0
    load = os.getloadavg()
    compile_cost = cold_compile()
    ol = open_loop(args.quick)
    arm, fn, ours = ol.pop("_arm"), ol.pop("_fn"), ol.pop("_ours")
    ivp = radau(arm, fn, ours, 0.002 if args.quick else 0.01, 20.0 if args.quick else 120.0)
    ex_per_s = ol["exact"]["wall_s"] / ol["simulated_s"]
    peer = ivp.get("wall_per_sim_s", ivp.get("wall_per_sim_s_lower_bound"))
    out = {"benchmark": "exact_plant", "quick": args.quick, "load_average_1_5_15": list(load),
           "compile": compile_cost, "open_loop": ol, "kernels": kernel_breakdown(), "solve_ivp": ivp,
           ("speedup_vs_solve_ivp" if ivp["finished"] else "speedup_vs_solve_ivp_lower_bound"): peer / ex_per_s}
    if args.baseline != "none":
        try:
            out["against_baseline"] = against_baseline(args.baseline, args.quick, max(1, args.repeats))
        except (OSError, subprocess.CalledProcessError) as exc:   # no git, or not a checkout holding REV
            out["against_baseline"] = {"baseline_revision": args.baseline, "error": f"{type(exc).__name__}: {exc}"}
    if not args.quick:
        if args.closed_baseline != "none":
            try:
                out["closed_loop_against_baseline"] = against_baseline(args.closed_baseline, False,
                                                                       max(1, args.repeats), closed=True)
            except (OSError, subprocess.CalledProcessError) as exc:
                out["closed_loop_against_baseline"] = {"baseline_revision": args.closed_baseline,
                                                       "error": f"{type(exc).__name__}: {exc}"}
        try:
            out["closed_loop_lqg"] = closed_loop()
        except Exception as exc:            # the open-loop figures stand on their own
            out["closed_loop_lqg"] = {"error": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
