"""Benchmark: nonlinear 202-DOF arm (generalized-alpha) vs scipy solve_ivp (Radau), and the
exact-ZOH modal linear simulator vs control.forced_response.

Prints ONE JSON object.  ``--quick`` runs short windows (a smoke test).

Nonlinear: the paper's pulse (0.01 N m on tau1 for 0.1 s) on the seed arm.  Both integrators
solve the same equations (``NonlinearArm.acceleration`` for solve_ivp, with the exact Jacobian
from ``NonlinearArm.tangent``) over the same window; their errors in the tip displacement are
measured against generalized-alpha at a 4x smaller step and reported with the timings
(wall time per simulated second; --quick uses a 10-element arm for that comparison).
The absolute target is 2 s of simulated time in under 3 s.

Linear: 2 s at 1 kHz of the 404-state plant under a random ZOH input, ours against
``control.forced_response`` on the same continuous plant and on its ZOH sampling.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _tip(arm, Q):
    return arm.outputs(Q)["tip"]


def bench_nonlinear(quick: bool) -> dict:
    from scipy.integrate import solve_ivp

    from flexctl.dynamics import build_nonlinear_arm, pulse_torque, simulate_nonlinear
    from flexctl._blas import single_threaded_blas
    from flexctl.params import load_arm

    params = load_arm(ROOT / "designs" / "seed_arm.toml")
    # the chord frame: the one the verification harness runs (flexctl.verification.harness.NONLINEAR_FRAME)
    peer_arm = build_nonlinear_arm(params, 10 if quick else None, frame="chord")   # quick: 42 DOF for the peer run
    arm_full = build_nonlinear_arm(params, frame="chord")
    arm = peer_arm
    n = arm.ndof
    dt = 5e-4
    window = 0.02 if quick else 0.05             # solve_ivp comparison window (s)
    full = 0.1 if quick else 2.0                 # our absolute run on 202 DOF (s)
    fn = pulse_torque((0.01, 0.0), 0.1)
    z = np.zeros(n)

    ours = simulate_nonlinear(arm, arm.configuration(), z, fn, window, dt)
    ref = simulate_nonlinear(arm, arm.configuration(), z, fn, window, dt / 4)
    t_eval = ours.t
    tip_ref = _tip(arm, ref.q[::4]) if ref.completed else np.full(len(t_eval), np.nan)
    scale = np.abs(tip_ref).max()
    err_ours = float(np.abs(ours.tip - tip_ref).max() / scale)

    # same equations, same torque convention (held value acts over the step, delayed half a step)
    def tau_of(t):
        k = int(np.floor(t / dt + 1e-9))
        a, b = fn(max(k - 1, 0) * dt, None, None), fn(k * dt, None, None)
        s = t / dt - k
        return (1 - s) * np.asarray(a) + s * np.asarray(b) if k > 0 else s * np.asarray(b)

    def f(t, y):
        return np.concatenate([y[n:], arm.acceleration(y[:n], y[n:], tau_of(t))])

    def jac(t, y):
        q, v = y[:n], y[n:]
        a = arm.acceleration(q, v, tau_of(t))
        Kt, Ct = arm.tangent(q, v, a)
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -arm.solve_mass(q, Kt)
        J[n:, n:] = -arm.solve_mass(q, Ct)
        return J

    peer = {}
    with single_threaded_blas():
        for method, rtol in (("Radau", 1e-4),):
            t0 = time.perf_counter()
            sol = solve_ivp(f, (0.0, window), np.zeros(2 * n), method=method, jac=jac, rtol=rtol, atol=1e-10,
                            t_eval=t_eval)
            wall = time.perf_counter() - t0
            tip = _tip(arm, sol.y[:n].T) if sol.success else np.full_like(tip_ref, np.nan)
            peer = {"method": method, "rtol": rtol, "success": bool(sol.success), "nfev": int(sol.nfev),
                    "njev": int(sol.njev), "wall_s": wall, "wall_per_sim_s": wall / window,
                    "tip_error_rel": float(np.abs(tip - tip_ref).max() / scale)}
    run = simulate_nonlinear(arm_full, arm_full.configuration(), np.zeros(arm_full.ndof), fn, full, dt)
    ours_ps = ours.wall_time / window
    return {
        "problem": "seed arm, pulse 0.01 N m on tau1 for 0.1 s, dt 5e-4 s",
        "peer_comparison_dof": n,
        "window_s": window,
        "reference": "generalized-alpha at dt/4" + ("" if ref.completed else " (failed: errors are nan)"),
        "ours": {"wall_s": ours.wall_time, "wall_per_sim_s": ours_ps, "tip_error_rel": err_ours,
                 "newton_iterations_per_step": ours.newton_iterations / (len(ours.t) - 1)},
        "solve_ivp": peer,
        "speedup_vs_solve_ivp": peer["wall_per_sim_s"] / ours_ps,
        "target_speedup": 10.0,
        "full_run": {"dof": arm_full.ndof, "simulated_s": full, "wall_s": run.wall_time, "completed": run.completed,
                     "wall_per_sim_s": run.wall_time / full, "target_wall_per_sim_s": 1.5},
    }


def bench_linear(quick: bool) -> dict:
    import control

    from flexctl.dynamics import LinearModalSimulator
    from flexctl.params import load_arm
    from flexctl.plant import build_fe_model, full_plant, modal_analysis

    params = load_arm(ROOT / "designs" / "seed_arm.toml")
    modal = modal_analysis(build_fe_model(params))
    sys_c = full_plant(modal)
    dt = 1e-3
    K = 200 if quick else 2000
    T = np.arange(K) * dt
    U = np.random.default_rng(0).normal(size=(K, 2)) * 1e-2
    sim = LinearModalSimulator(modal, dt)
    sim.simulate(U)                                       # first call builds the chunk tables
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        y = sim.simulate(U).y
    ours = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    yc = control.forced_response(sys_c, T, U.T).outputs.T
    peer_c = time.perf_counter() - t0
    t0 = time.perf_counter()
    sys_d = control.sample_system(sys_c, dt, "zoh")
    yd = control.forced_response(sys_d, T, U.T).outputs.T
    peer_d = time.perf_counter() - t0
    return {
        "problem": f"404-state plant, {K} samples at 1 kHz, random ZOH input",
        "ours_s": ours,
        "forced_response_continuous_s": peer_c,
        "forced_response_zoh_sampled_s": peer_d,
        "speedup_vs_forced_response": peer_c / ours,
        "speedup_vs_forced_response_zoh": peer_d / ours,
        "target_speedup": 20.0,
        "max_rel_difference_vs_zoh_sampled": float(np.abs(y - yd).max() / np.abs(yd).max()),
        "max_rel_difference_vs_continuous_foh": float(np.abs(y - yc).max() / np.abs(yc).max()),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="short smoke run")
    args = p.parse_args(argv)
    out = {"benchmark": "simulation", "quick": args.quick, "linear": bench_linear(args.quick),
           "nonlinear": bench_nonlinear(args.quick)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
