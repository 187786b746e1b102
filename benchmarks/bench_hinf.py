"""Benchmark: LMI H-infinity synthesis (cvxpy + Clarabel) vs ``control.hinfsyn`` (SLICOT SB10AD).

Same generalized plant for both, in the same run: the seed design
(``designs/hinf.toml``: six-mode model, W1/W2/measured output-multiplicative W3,
input disturbance; 28 states), its additive-uncertainty variant
(``designs/hinf_additive.toml``, 24 states; SB10AD on their Osborne-balanced
coordinates, see ``case``)
and, with ``--quick``, only the small published problem (Skogestad &
Postlethwaite's S/KS design, gamma_opt = 1.37).  Targets: LMI gamma
within 2 % of the Riccati gamma, LMI synthesis under 10 s for the seed design
(the median of ``--repeat`` runs, 3 by default; the spread of their gammas
shows the synthesis is deterministic).  Per case: number of SDPs, their
solver / compile (cvxpy canonicalization) split, iterations, and the condition
numbers of the reconstruction.  Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from pathlib import Path

import control
import numpy as np

from flexctl.exceptions import SynthesisError
from flexctl.lti.norms import hinf_norm
from flexctl.synthesis.hinf_lmi import hinfsyn_lmi
from flexctl.synthesis.hinf_scaling import balanced_system
from flexctl.synthesis.weights import mixed_sensitivity_plant
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


def skogestad_plant():
    G = control.ss(control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1]))))
    W1 = control.ss(control.tf([1 / 1.5, 10], [1, 10 * 1e-4]))
    P, nmeas, ncon = mixed_sensitivity_plant(G, W1, control.ss([], [], [], [[1.0]]))
    return P, nmeas, ncon


def seed_plant(design: str = "hinf.toml"):
    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for
    from flexctl.synthesis.hinf import design_generalized_plant

    spec = load_design(ROOT / "designs" / design)
    red = reduce_for(spec, CACHE)
    hd = design_generalized_plant(red.system, spec.measurements.outputs, spec.controller_settings,
                                  modal=modal_for(spec.arm, CACHE), file=spec.file)
    return hd.plant, hd.nmeas, hd.ncon, spec.controller_settings


def case(name: str, P, nmeas: int, ncon: int, repeat: int = 1, **kw) -> dict:
    times, results = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            results.append(hinfsyn_lmi(P, nmeas, ncon, **kw))
        except SynthesisError as exc:
            return {"case": name, "states": int(P.nstates), "lmi_time_s": time.perf_counter() - t0,
                    "lmi_error": str(exc)}
        times.append(time.perf_counter() - t0)
    r = results[int(np.argsort(times)[len(times) // 2])]
    t_lmi = float(np.median(times))
    tm = r.timings
    gammas = [x.gamma_lmi for x in results]
    out = {"case": name, "states": int(P.nstates), "lmi_time_s": t_lmi, "lmi_times_s": times,
           "gamma_lmi": r.gamma_lmi, "gamma_closed_loop": r.gamma, "gamma_design": r.gamma_design,
           "backoff": r.backoff, "cond_X": r.cond_X, "cond_Y": r.cond_Y, "cond_I_minus_XY": r.cond_IXY,
           "lmi_coordinates": r.scaling.get("coordinates"), "rebuilt_from": r.scaling.get("rebuilt_from"),
           "n_sdp": r.n_sdp,
           "sdp_solver_s": tm["sdp_solver_s"], "sdp_compile_s": tm["sdp_compile_s"],
           "time_per_sdp_s": tm["sdp_wall_s"] / max(r.n_sdp, 1),
           "sdp": [{k: x[k] for k in ("sdp", "status", "wall_s", "solver_s", "iterations", "solves")}
                   for x in tm["sdp"]],
           "gamma_lmi_spread_over_repeats": float(max(gammas) - min(gammas)) / max(gammas)}
    try:
        import slycot  # noqa: F401
    except ImportError:
        out["riccati"] = "slycot not installed"
        return out
    # SB10AD on the Osborne-balanced plant (same transfer function): on the seed design's raw
    # coordinates its X-Riccati is so badly conditioned that the gamma it reports (5.36) is not the
    # norm its own controller achieves (6.48); balanced, it is (4.6326)
    t0 = time.perf_counter()
    Pb = balanced_system(P)
    _, cl, gam, _ = control.hinfsyn(Pb, nmeas, ncon)
    t_ric = time.perf_counter() - t0
    with warnings.catch_warnings():    # the rigid-body integrators make (jw I - A) singular near w = 0
        warnings.simplefilter("ignore")
        out["riccati_closed_loop"] = float(hinf_norm(cl)[0])
    out.update({"riccati_time_s": t_ric, "gamma_riccati": float(gam),
                "gamma_rel_diff": abs(r.gamma_lmi - gam) / gam,
                "closed_loop_rel_diff": abs(r.gamma - gam) / gam, "time_ratio_lmi_over_riccati": t_lmi / t_ric,
                "gamma_within_2pct": bool(abs(r.gamma_lmi - gam) / gam < 0.02)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small published problem only (smoke run)")
    ap.add_argument("--repeat", type=int, default=3, help="seed-design LMI runs (the median is reported)")
    args = ap.parse_args(argv)
    cases = [case("skogestad_S_KS", *skogestad_plant())]
    if not args.quick:
        for name, design in (("seed_design", "hinf.toml"), ("seed_design_additive", "hinf_additive.toml")):
            P, nmeas, ncon, s = seed_plant(design)
            c = case(name, P, nmeas, ncon, repeat=max(1, args.repeat), backoff=s["backoff"],
                     gamma_tol=s["gamma_tol"], solver=s["solver"], method=s["method"],
                     strictly_proper=s["strictly_proper"], rebuild=s["rebuild"])
            c["design"] = f"designs/{design}"
            c["lmi_under_10s"] = bool(c["lmi_time_s"] < 10.0)
            cases.append(c)
    print(json.dumps({"benchmark": "hinf", "peer": "control.hinfsyn (SLICOT SB10AD)", "quick": args.quick,
                      "load_average_1min": os.getloadavg()[0], "cases": cases}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
