"""``flexctl simulate``: open-loop runs of the full linear and nonlinear plants.

Inputs: the paper's pulse (0.01 N m on torque 1 for 0.1 s) or the feed-forward-only
maneuver (joint 1 from 0 to 90 degrees in 1 s on a minimum-jerk quintic, joint 2 held
straight: alpha = 0), with the rigid-body feed-forward torques of the equivalent rigid arm.
"""
from __future__ import annotations

import argparse
import math
import time

from ..exceptions import DesignError
from ._common import add_design_argument, check_out_folder, dump_json, elements_per_link, path_text

INPUTS = ("pulse", "maneuver")
PLANTS = ("linear", "nonlinear", "both")
MODELS = ("corotational", "floating-frame")
#: time step (s) without --dt
DEFAULT_DT = 5e-4
#: generalized-alpha spectral radius at infinity without --rho-inf
DEFAULT_RHO_INF = 0.9
#: link frames of the floating-frame model (the last one is the default)
FRAMES = ("root", "chord")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number > 0") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number > 0")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p)
    p.add_argument("--input", choices=INPUTS, default="pulse", help="pulse (0.01 N m, 0.1 s) or feed-forward maneuver")
    p.add_argument("--plant", choices=PLANTS, default="both", help="which full plant to run")
    p.add_argument("--duration", type=_positive_float, default=None, help="simulated time (s); default 2")
    p.add_argument("--dt", type=_positive_float, default=None, help=f"time step (s), default {DEFAULT_DT:g}")
    p.add_argument("--rho-inf", type=float, default=None,
                   help=f"generalized-alpha spectral radius in [0, 1] (nonlinear plant), default {DEFAULT_RHO_INF:g}")
    p.add_argument("--model", choices=MODELS, default=None,
                   help="nonlinear plant: corotational (geometrically exact, default) or floating-frame "
                        "(small elastic deformation in the link frame, flexctl.dynamics.nonlinear)")
    p.add_argument("--frame", choices=FRAMES, default=None,
                   help=f"link frame of the floating-frame model, default {FRAMES[-1]}")
    p.add_argument("--elements", type=elements_per_link, default=None, help="elements per link (default: the arm file's)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=path_text, default=None, metavar="DIR", help="write figures (PNG) and summary.json here")


def _summary(t, tip_defl, end_of_input, wall, **extra) -> dict:
    import numpy as np

    after = t >= end_of_input
    return {"peak_tip_deflection_mm": 1e3 * float(np.max(np.abs(tip_defl))),
            "residual_tip_deflection_mm": 1e3 * float(np.max(np.abs(tip_defl[after]))) if np.any(after) else None,
            "wall_time_s": float(wall), **extra}


def _check_steps(args: argparse.Namespace, duration: float, dt: float, n_steps: float) -> None:
    """The run's length against the budgets (before any array is allocated): the nonlinear plant's
    integrator steps, the linear plant's samples.  The message names the option that makes it
    long: ``--duration`` when it alone, at the default step, would exceed the budget."""
    from .._validate import SAMPLE_BUDGET, STEP_BUDGET, check_budget

    nonlinear, linear = args.plant in ("nonlinear", "both"), args.plant in ("linear", "both")
    budget = min(b for b, used in ((STEP_BUDGET, nonlinear), (SAMPLE_BUDGET, linear)) if used)
    long_duration = args.duration is not None and duration / DEFAULT_DT > budget
    key, value = ("--duration", duration) if long_duration else ("--dt", dt)
    check_budget("<cli>", key, value, f"{duration:g} s at steps of {dt:g} s",
                 steps=n_steps if nonlinear else None, samples=n_steps if linear else None,
                 allowed=f"a longer --dt or a shorter --duration (default {DEFAULT_DT:g} s and 2 s)")


def _check_nonlinear_options(args: argparse.Namespace) -> None:
    """The options of the nonlinear plant: each only where it is used (else it would be ignored),
    filled in with its default."""
    given = {"--rho-inf": args.rho_inf, "--model": args.model, "--frame": args.frame}
    if args.plant == "linear":
        for option, value in given.items():
            if value is not None:
                raise DesignError("<cli>", option, value, "only with --plant nonlinear or both (the linear plant "
                                  "has no integrator, model or frame)")
    if args.frame is not None and args.model != "floating-frame":
        raise DesignError("<cli>", "--frame", args.frame, "only with --model floating-frame (the corotational "
                          "model follows each element, not a link frame)")
    if args.rho_inf is not None and not 0.0 <= args.rho_inf <= 1.0:
        raise DesignError("<cli>", "--rho-inf", args.rho_inf, "a number in [0, 1]")
    args.rho_inf = DEFAULT_RHO_INF if args.rho_inf is None else args.rho_inf
    args.model = MODELS[0] if args.model is None else args.model
    args.frame = FRAMES[-1] if args.frame is None else args.frame


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..dynamics import (LinearModalSimulator, RigidArm, build_nonlinear_arm, feedforward_torque,
                            minimum_jerk, pulse_torque, simulate_nonlinear)
    from ..dynamics.plots import SimulationSeries, plot_simulation
    from ..plant import build_fe_model, modal_analysis

    _check_nonlinear_options(args)
    from ..params import load_arm

    params = load_arm(args.design)
    if args.out:
        check_out_folder(args.out)
    n_e = args.elements
    duration = 2.0 if args.duration is None else args.duration
    dt = DEFAULT_DT if args.dt is None else args.dt
    if dt >= duration:
        if args.dt is None:
            raise DesignError("<cli>", "--duration", duration, f"longer than one step of {dt:g} s (the default --dt)")
        raise DesignError("<cli>", "--dt", dt, f"a step shorter than the duration {duration} s")
    _check_steps(args, duration, dt, duration / dt)     # before the count is an integer (it may be inf)
    n_steps = int(round(duration / dt))
    if not math.isclose(duration / dt, n_steps, rel_tol=1e-9):    # both plants run n_steps whole steps
        key, value, allowed = ("--dt", dt, f"a step that divides --duration {duration:g} s into whole steps") \
            if args.dt is not None else ("--duration", duration, f"a whole number of steps of {dt:g} s (the "
                                         "default --dt)")
        raise DesignError("<cli>", key, value, f"{allowed} ({duration:g} s / {dt:g} s = {duration / dt:.6g}; the "
                          f"run would end at {n_steps * dt:g} s)")
    t = np.arange(n_steps + 1) * dt
    if args.input == "pulse":
        torque_fn = pulse_torque((0.01, 0.0), 0.1)
        end_of_input, label = 0.1, "pulse 0.01 N m on tau1 for 0.1 s"
    else:
        rigid = RigidArm.from_params(params, n_e)
        traj = minimum_jerk([0.0, 0.0], [np.pi / 2, 0.0], 1.0)        # (theta1, alpha), rad
        torque_fn = feedforward_torque(rigid, traj)
        end_of_input, label = 1.0, "feed-forward: theta1 0 -> 90 deg in 1 s, alpha = 0"
    U = np.array([torque_fn(tk, None, None) for tk in t])

    result: dict = {"design": args.design, "input": args.input, "description": label, "duration_s": duration,
                    "dt_s": dt, "plants": {}}
    series = []
    if args.plant in ("linear", "both"):
        t0 = time.perf_counter()
        modal = modal_analysis(build_fe_model(params, n_e, mass="lumped"))
        sim = LinearModalSimulator(modal, dt, outputs=("theta1", "alpha", "tip", "tip_deflection"))
        lin = sim.simulate(U)
        x = sim.x
        energy = 0.5 * float(np.sum(x[1::2] ** 2 + (modal.omega * x[0::2]) ** 2))
        wall = time.perf_counter() - t0
        y = lin.y
        result["plants"]["linear"] = _summary(t, y[:, 3], end_of_input, wall, states=sim.n_states,
                                              final_energy_J=energy, final_theta1_deg=float(np.degrees(y[-1, 0])),
                                              max_abs_alpha_deg=float(np.degrees(np.abs(y[:, 1]).max())))
        series.append(SimulationSeries("linear (exact ZOH)", t, np.degrees(y[:, 0]), np.degrees(y[:, 1]),
                                       1e3 * y[:, 3], U))
    if args.plant in ("nonlinear", "both"):
        t0 = time.perf_counter()
        if args.model == "corotational":
            from ..dynamics.corotational import build_corotational_arm, simulate_exact

            arm = build_corotational_arm(params, n_e)
            run_sim = simulate_exact
        else:
            arm = build_nonlinear_arm(params, n_e, frame=args.frame)
            run_sim = simulate_nonlinear
        build = time.perf_counter() - t0
        r = run_sim(arm, arm.configuration(), np.zeros(arm.ndof), torque_fn, duration, dt, rho_inf=args.rho_inf)
        result["plants"]["nonlinear"] = _summary(
            r.t, r.tip_deflection, end_of_input, r.wall_time, dof=arm.ndof, build_time_s=build,
            completed=r.completed, message=r.message, simulated_s=float(r.t[-1]),
            final_energy_J=float(r.energy[-1]), final_theta1_deg=float(np.degrees(r.theta[-1, 0])),
            max_abs_alpha_deg=float(np.degrees(np.abs(r.alpha).max())),
            newton_iterations_per_step=r.newton_iterations / max(len(r.t) - 1, 1), rho_inf=args.rho_inf,
            model=args.model, frame=arm.frame, full_newton_retries=r.full_retries, halved_steps=r.halved_steps)
        series.append(SimulationSeries("nonlinear", r.t, np.degrees(r.theta[:, 0]), np.degrees(r.alpha),
                                       1e3 * r.tip_deflection, r.tau))
    if args.out:
        from pathlib import Path
        paths = plot_simulation(series, args.out, title=label)
        result["figures"] = [str(p) for p in paths]
        Path(args.out, "summary.json").write_text(dump_json(result) + "\n")
    if args.json:
        print(dump_json(result))
        return 0
    print(f"{params.name} ({args.design}): {label}, {duration} s at dt = {dt} s")
    for name, s in result["plants"].items():
        extra = "" if s.get("completed", True) else f"  STOPPED: {s['message']}"
        resid = s["residual_tip_deflection_mm"]
        residual = "n/a (the run ends before the input does)" if resid is None else f"{resid:.4g} mm"
        print(f"  {name:9s}: peak tip deflection {s['peak_tip_deflection_mm']:.4g} mm, residual "
              f"{residual}, final energy {s['final_energy_J']:.4g} J, "
              f"wall {s['wall_time_s']:.3g} s{extra}")
    for p in result.get("figures", []):
        print(f"  wrote {p}")
    return 0
