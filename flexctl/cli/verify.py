"""``flexctl verify``: closed-loop verification; exit 0 all requirements pass, 1 any fails, 2 bad input."""
from __future__ import annotations

import argparse

from ..exceptions import DesignError
from ..verification import PLANTS
from ._common import add_design_argument, check_out_folder, dump_json, path_text, whole_number_in


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p, default=None, takes="design")
    p.add_argument("--plant", choices=PLANTS + ("all",), default="all", help="plant(s) to verify on (default all)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=path_text, metavar="DIR", default=None,
                   help="write verification.json and <plant>_series.csv into DIR")
    p.add_argument("--scenario", metavar="K", type=whole_number_in(0), default=None,
                   help="verify scenario K of the design's [uncertainty] set instead of the nominal arm "
                        "(the report lists each scenario's K); --plant all = linear and nonlinear")
    p.add_argument("--stress-scenario", metavar="K", type=whole_number_in(0), default=None,
                   help="verify scenario K of the design's [stress] set (the harder, reported one) instead "
                        "of the nominal arm; as --scenario")


def _series_csv(r) -> str:
    import numpy as np

    cols = {"t_s": r.t, "tip_deflection_m": r.tip_deflection, "tip_m": r.tip, "tip_ref_m": r.tip_ref,
            "tip_error_m": r.tip_error, "tip_x_m": r.tip_xy[:, 0], "tip_y_m": r.tip_xy[:, 1],
            "theta1_rad": r.theta[:, 0], "alpha_rad": r.theta[:, 1], "theta1_ref_rad": r.theta_ref[:, 0],
            "alpha_ref_rad": r.theta_ref[:, 1], "tau1_ff_Nm": r.tau_ff[:, 0], "tau2_ff_Nm": r.tau_ff[:, 1],
            "tau1_fb_Nm": r.tau_fb[:, 0], "tau2_fb_Nm": r.tau_fb[:, 1], "tau1_Nm": r.tau[:, 0],
            "tau2_Nm": r.tau[:, 1]}
    data = np.column_stack(list(cols.values()))
    lines = [",".join(cols)] + [",".join(f"{v:.9g}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def _print_text(spec, results) -> None:
    import numpy as np

    from ..verification.metrics import value_text

    print(f"{spec.name} ({spec.file}): {spec.controller}, maneuver {spec.maneuver.kind} "
          f"theta1 {np.degrees(spec.maneuver.theta1[0]):.4g} -> {np.degrees(spec.maneuver.theta1[-1]):.4g} deg "
          f"in {spec.maneuver.duration:g} s")
    for plant, r in results.items():
        m = r.metrics
        status = "PASS" if r.passed else "FAIL"
        print(f"[{plant}] {status}" + (f"  (stopped: {r.reason})" if r.diverged else ""))
        print(f"  tip error rms/max {1e3 * m['tip_error_rms_m']:.3f} / {1e3 * m['tip_error_max_m']:.3f} mm; "
              f"peak tip deflection {1e3 * m['tip_deflection_max_m']:.3f} mm")
        tq = m["torque_command_peak_Nm"]
        print(f"  peak torque (commanded) {tq[0]:.4f}, {tq[1]:.4f} N m; saturated "
              f"{m['saturation_time_s'][0]:.3f}, {m['saturation_time_s'][1]:.3f} s")
        if "discrepancy_tip_deflection_m" in m:
            print(f"  reduced-vs-{plant} max tip-deflection difference {1e3 * m['discrepancy_tip_deflection_m']:.4f} mm")
        sc = r.info.get("step_check")
        if sc and "tip_deflection_error_m" in sc:
            win = sc["tip_deflection_error_window_m"]
            print(f"  integrator step {1e6 * sc['step_s']:.4g} us; estimated step error (the run at "
                  f"{1e6 * sc['check_step_s']:.4g} us): tip deflection {1e3 * sc['tip_deflection_error_m']:.3g} mm"
                  + (f", {1e3 * win:.3g} mm in the residual window" if win is not None else ""))
        cl = m.get("closed_loop")
        if cl:
            least = cl["least_damped"][0] if cl["least_damped"] else None
            print(f"  closed loop ({cl['plant_states']} + {cl['controller_states']} states): spectral radius "
                  f"{cl['spectral_radius']:.6f}, min damping {cl['min_damping']:.5f}"
                  + (f" ({least['origin']})" if least else ""))
        for c in r.checks:
            v = "n/a" if c["value"] is None else value_text(c["value"], float(c["limit"]), 5)
            note = f"  [{c['note']}]" if c.get("note") else ""
            err = f" +- {c['step_error']:.2g}" if "step_error" in c else ""
            print(f"  {'ok  ' if c['passed'] else 'FAIL'} {c['name']}: {v}{err} {c['unit']} (limit {c['limit']}){note}")


def run(args: argparse.Namespace) -> int:
    from ..design import load_design
    from ..pipeline import ModelCache, reduce_for, synthesize, verify_design

    spec = load_design(args.design)
    if args.scenario is not None and args.stress_scenario is not None:
        raise DesignError("<cli>", "--stress-scenario", args.stress_scenario,
                          "not with --scenario: one scenario of one set")
    which = "stress" if args.stress_scenario is not None else "uncertainty"
    k = args.stress_scenario if which == "stress" else args.scenario
    scenario = None if k is None else _scenario(spec, k, which)
    out_dir = None if args.out is None else check_out_folder(args.out)
    models = ModelCache()
    reduced = reduce_for(spec, models)
    controller = synthesize(spec, reduced, models)
    plants = PLANTS if args.plant == "all" else (args.plant,)
    if scenario is None:
        results = verify_design(spec, controller, plants, reduced=reduced, cache=models)
    else:
        from ..verification.scenarios import set_spec, verify_scenario

        plants = ("linear", "nonlinear") if args.plant == "all" else plants
        run = verify_scenario(set_spec(spec, which), controller, scenario, plants, reduced=reduced,
                              modal_of=models.modal)
        results = run.series
    passed = all(r.passed for r in results.values())
    summary = {"design": spec.file, "name": spec.name, "controller": spec.controller, "passed": passed,
               "plants": {p: r.summary() for p, r in results.items()}}
    if scenario is not None:
        summary["scenario"] = {"set": which, "index": scenario.index, "kind": scenario.kind,
                               "values": dict(scenario.values),
                               "spectral_radius": run.spectral_radius, "unstable": run.unstable}
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "verification.json").write_text(dump_json(summary) + "\n")
        for p, r in results.items():
            (out_dir / f"{p}_series.csv").write_text(_series_csv(r))
    if args.json:
        print(dump_json(summary))
    else:
        if scenario is not None:
            known = [p.name for p in getattr(spec, which).parameters if p.known]
            print(f"scenario {scenario.index} ({scenario.kind}) of the [{which}] set of {spec.file}: "
                  f"{scenario.label()}; feed-forward "
                  f"given {', '.join(known) if known else 'no scenario value'} (nominal controller)")
        _print_text(spec, results)
        print("ALL REQUIREMENTS PASS" if passed else "SOME REQUIREMENTS FAIL")
    return 0 if passed else 1


def _scenario(spec, k: int, which: str = "uncertainty"):
    """Scenario ``k`` of the design's set ``which`` (``uncertainty`` or ``stress``; bad input: a DesignError)."""
    from ..uncertainty import scenario_set
    from ..verification.scenarios import SET_OPTION

    option, unc = SET_OPTION[which], getattr(spec, which)
    if unc is None:
        raise DesignError("<cli>", option, k, f"needs {'an' if which == 'uncertainty' else 'a'} [{which}] table in {spec.file}")
    scen = scenario_set(unc)
    if k >= len(scen):
        raise DesignError("<cli>", option, k,
                          f"a scenario number 0 to {len(scen) - 1} of the [{which}] set of {spec.file}")
    return scen[k]
