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
numbers of the reconstruction.

``--stage`` times instead the H-infinity design stage as the report runs it (its synthesis
stage: :func:`flexctl.pipeline.synthesize` and
:func:`flexctl.verification.robustness.compare_robustness`, single-threaded BLAS), per design,
split into the W3 measurement with the generalized plant, the LMI synthesis, the certificate,
the closed-loop norms and the margins; each run is a fresh process of a tree's flexctl (imports
included, the modal model and the design model made before the clock starts).  With
``--baseline DIR`` (a checkout of another commit, e.g. ``git worktree add /tmp/base <commit>``)
that tree's stage is run alternately with this one (``--repeat`` times each) and the ratios are
added, with the relative differences of the closed-loop norms and the certificate between the
trees.  Each closed-loop norm's own time and value is listed, and (with slycot, unless
``--no-peer``) the full-plant loop's norm is computed once more by SLICOT AB13DD
(``control.linfnorm``) outside the timed stage, for its value and its time.  Target: the whole
stage under 15 s on a quiet machine.  Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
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


#: the report's H-infinity synthesis stage in a child process of a tree's flexctl: the parts are
#: timed by wrapping the module functions the stage calls (the same names in every tree)
_STAGE_CHILD = r"""
import json, os, sys, time
from collections import defaultdict
from flexctl._blas import single_threaded_blas
from flexctl.design import load_design
from flexctl.pipeline import modal_for, reduce_for, synthesize
import flexctl.synthesis.hinf as hinf
import flexctl.verification.robustness as rob

parts = defaultdict(float)
def timed(mod, name, part):
    f = getattr(mod, name)
    def g(*a, **k):
        t0 = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            parts[part] += time.perf_counter() - t0
    setattr(mod, name, g)
timed(hinf, "design_generalized_plant", "w3_and_generalized_plant_s")
timed(hinf, "hinfsyn_lmi", "lmi_s")
timed(hinf, "robust_stability_index", "certificate_s")
timed(rob, "closed_loop_norm", "closed_loop_norms_s")
timed(rob, "loop_margins", "margins_s")
norms = []
_cln = rob.closed_loop_norm
def cln(P, K, *a, **k):
    t0 = time.perf_counter()
    r = _cln(P, K, *a, **k)
    norms.append({"states": r.closed_loop_states, "gamma": r.gamma, "peak_hz": r.peak_hz,
                  "s": time.perf_counter() - t0})
    return r
rob.closed_loop_norm = cln
spec = load_design(sys.argv[1])
with single_threaded_blas():
    modal = modal_for(spec.arm)
    red = reduce_for(spec)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    ctrl = synthesize(spec, red)
    t1 = time.perf_counter()
    rc = rob.compare_robustness(spec, ctrl, red, modal)
    t2 = time.perf_counter()
    peer = {}
    if sys.argv[2:] == ["peer"]:
        # the full-plant loop's norm by SLICOT AB13DD (control.linfnorm), outside the timed stage
        import control
        from flexctl.lti.loops import lower_lft
        gp = rob.hinf_generalized_plants(ctrl, modal)
        cl = lower_lft(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
        t3 = time.perf_counter()
        g_ref, w_ref = control.linfnorm(cl, tol=1e-10)
        peer = {"slicot_norm_full": float(g_ref), "slicot_peak_hz": float(w_ref) / (2 * 3.141592653589793),
                "slicot_norm_full_s": time.perf_counter() - t3}
print(json.dumps({"stage_s": t2 - t0, "synthesis_s": t1 - t0, "robustness_s": t2 - t1, **parts,
                  "gamma": float(ctrl.info["gamma"]), "w3T_hinf": ctrl.info.get("w3T_hinf"),
                  "norm_full": rc.norm_full.gamma if rc.norm_full else None,
                  "norm_reduced": rc.norm_reduced.gamma if rc.norm_reduced else None,
                  "closed_loop_norms": norms, **peer,
                  "mimo_margin_full": rc.full.mimo_margin, "load_before": load0,
                  "load_after": os.getloadavg()[0]}))
"""

#: the whole H-infinity design stage on a quiet machine (s)
TARGET_STAGE_S = 15.0


def _stage_run(tree: Path, design: str, peer: bool = False) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-c", _STAGE_CHILD, str(ROOT / "designs" / design)] + (["peer"] if peer else [])
    p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode:
        return {"error": (p.stderr.strip().splitlines() or [""])[-1][:300]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def stage_benchmark(baseline: str | None, repeat: int, peer: bool = True) -> dict:
    """The report's H-infinity stage per design, this tree and (alternately) ``baseline``; with
    ``peer``, the first run of this tree also computes the full-plant loop's norm by SLICOT AB13DD."""
    from flexctl.cli.bench import machine_description

    trees = {"this_tree": ROOT} | ({"baseline": Path(baseline).resolve()} if baseline else {})
    cases = []
    for design in ("hinf.toml", "hinf_additive.toml"):
        runs: dict[str, list[dict]] = {k: [] for k in trees}
        for i in range(max(1, repeat)):
            for k, tree in trees.items():
                runs[k].append(_stage_run(tree, design, peer=peer and i == 0 and k == "this_tree"))
        case: dict = {"design": f"designs/{design}"}
        for k, rs in runs.items():
            ok = [r for r in rs if "error" not in r]
            best = min(ok, key=lambda r: r["stage_s"]) if ok else rs[0]
            case[k] = {"runs": rs, "fastest": best}
        mine = case["this_tree"]["fastest"]
        case["stage_s"] = mine.get("stage_s")
        case["under_target"] = bool(mine.get("stage_s", np.inf) < TARGET_STAGE_S)
        if baseline and "stage_s" in mine and "stage_s" in case["baseline"]["fastest"]:
            base = case["baseline"]["fastest"]
            case["speedup"] = {k: base[k] / mine[k] for k in mine
                               if k.endswith("_s") and k in base and mine[k] > 0}
            case["gamma_rel_diff"] = abs(mine["gamma"] - base["gamma"]) / base["gamma"]
            for k in ("norm_full", "norm_reduced", "w3T_hinf"):
                if mine.get(k) is not None and base.get(k) is not None:
                    case[f"{k}_rel_diff"] = abs(mine[k] - base[k]) / base[k]
        first = case["this_tree"]["runs"][0]
        if "slicot_norm_full" in first and first.get("norm_full") is not None:
            ref = first["slicot_norm_full"]
            case["norm_full_rel_diff_vs_slicot"] = abs(first["norm_full"] - ref) / ref
        cases.append(case)
    return {"benchmark": "hinf_stage", "target_stage_s": TARGET_STAGE_S, "machine": machine_description(),
            "repeat": repeat, "cases": cases}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small published problem only (smoke run)")
    ap.add_argument("--repeat", type=int, default=3, help="seed-design LMI runs (the median is reported); "
                    "with --stage, runs of each tree (the fastest is reported)")
    ap.add_argument("--stage", action="store_true", help="time the report's H-infinity design stage instead")
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="with --stage: a checkout of another flexctl commit, run alternately for the ratios")
    ap.add_argument("--no-peer", action="store_true",
                    help="with --stage: skip the SLICOT AB13DD norm of the full-plant loop")
    args = ap.parse_args(argv)
    if args.stage:
        try:
            import slycot  # noqa: F401
            peer = not args.no_peer
        except ImportError:
            peer = False
        print(json.dumps(stage_benchmark(args.baseline, args.repeat, peer), indent=2, default=str))
        return 0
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
