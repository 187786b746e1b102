"""Benchmark: the robustness stage of one design, 50 linear scenarios and 8 nonlinear runs.

The default LQG design (designs/lqg.toml) with an uncertainty set of payload 0-50 g (known to
the feed-forward) and both links' E +-15 %: 8 vertices (each also on the nonlinear plant) and 42
seeded interior points, 50 scenarios on the full linear plant, the smallest heat-map grid (2 x 2).

Timed:

1. the whole stage (:func:`flexctl.verification.scenarios.verify_scenarios`) on ``--workers``
   processes (default: every core; 1: in this process): 50 linear scenarios (each: its arm's
   modal analysis, the 404-state plant, the structured eigen-analysis of controller + full plant,
   the lifted closed loop, metrics; the reduced baselines, one per payload), then 8 nonlinear
   runs, then the 4 heat-map runs; wall time of the linear pass (from the start of the stage to
   the last linear scenario's result), linear scenarios per second, and the time from there to
   the last nonlinear run's result (``nonlinear_pass_s``);
2. the 50 linear closed loops alone (each scenario's plant, exact ZOH and the sampled loop with
   feed-forward, noise and saturation, as :func:`run_loop` runs it) against the same 50 loops
   through python-control (``sample_system`` + ``interconnect`` with a saturation ``nlsys`` +
   ``input_output_response``, the route of ``benchmarks/bench_verification.py``): the ratio;
3. the eigen-analysis of each scenario's loop: how many the structured solver certifies
   (:func:`flexctl.verification.modes.structured_loop_eig`; the others take the dense one), and
   on the first scenarios the structured and the dense one (``numpy.linalg.eig`` of the 426 x 426
   loop matrix) timed side by side, with their largest eigenvalue difference.

4. against a baseline revision of this repository (``--baseline REV``, default :data:`BASELINE`;
   ``none`` skips it): the report's workload, the scenario stage of each of ``--designs`` (default
   the LQG, H-infinity and MPC designs, each with its own ``[uncertainty]`` set) one after the other
   in one process sharing one :class:`~flexctl.pipeline.ModelCache`, after each design's synthesis
   and nominal verification (untimed, as the report runs them before this stage), on
   ``--workers`` processes.  That revision's ``flexctl/`` (``git archive`` into a temporary
   folder) and this tree run it each in its own process, alternated ``--repeats`` times: the
   least wall and CPU time (this process and its workers) of each design and of all, their
   ratio, and whether every scenario's records, spectral radius, unstable modes, eigenvalues,
   kept time series and heat map are identical (``identical``, with the first differences, their
   count and the largest numeric one relative to the values' scale; the keys that time the machine,
   such as the MPC's solve times, left out as tests/golden does).

Target: the 50 linear scenarios of the stage in under 5 s on the 2-core machine
(``meets_target``).  BLAS runs with one thread (set before numpy loads: the machine is shared).
The repository's own package is imported (its folder first on ``sys.path``).  Prints ONE JSON
object (with the load average before and after).  ``--quick``: 6 scenarios (4 vertices), 2
nonlinear runs, python-control on 2 scenarios, the baseline comparison on the LQG design alone.
``--stage-only``: the stage alone (1.) and the baseline comparison (4.).
"""
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import pickle  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from _baseline import extract_revision  # noqa: E402  (benchmarks/, the script's folder)

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "designs" / "lqg.toml"
sys.path.insert(0, str(Path(__file__).resolve().parent))
if "--worker" not in sys.argv:      # a worker imports the flexctl of the tree on its PYTHONPATH
    sys.path.insert(0, str(ROOT))

TARGET_LINEAR_S = 5.0

#: the revision whose scenario stage the comparison runs
BASELINE = "b1593f6"

#: the designs of the comparison (designs/NAME.toml)
DESIGNS = ("lqg", "hinf", "mpc")


def _cpu_s() -> float:
    """CPU time of this process and of its children that ended (the pool's workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _run_data(r) -> list:
    """Everything a scenario run holds, for an exact comparison."""
    modes = None if r.modes is None else [r.modes.z, r.modes.s, r.modes.plant_mode, r.modes.share]
    return [r.scenario.index, r.scenario.kind, dict(r.scenario.values), r.records, r.spectral_radius, r.unstable,
            modes, {p: [v.t, v.tip, v.tau, v.tip_deflection, v.tip_error] for p, v in r.series.items()}]


def stage_worker(designs: list[str], workers: int, out: Path) -> None:
    """The comparison's workload (module docstring, 4.) with the ``flexctl`` this process imports:
    per design the stage's wall and CPU time; every run's data pickled into ``out``."""
    from flexctl.design import load_design
    from flexctl.pipeline import ModelCache, reduce_for, synthesize, verify_design
    from flexctl.verification.scenarios import verify_scenarios

    cache = ModelCache(maxsize=256)
    shares_models = "models" in inspect.signature(verify_scenarios).parameters
    times, data = {}, {}
    for name in designs:
        spec = load_design(ROOT / "designs" / f"{name}.toml")
        red = reduce_for(spec, cache)
        ctl = synthesize(spec, red, cache)
        verify_design(spec, ctl, reduced=red, cache=cache)
        kw = {"models": cache} if shares_models else {}
        w0, c0 = time.perf_counter(), _cpu_s()
        study = verify_scenarios(spec, ctl, reduced=red, workers=workers, **kw)
        times[name] = {"wall_s": time.perf_counter() - w0, "cpu_s": _cpu_s() - c0}
        data[name] = {"runs": [_run_data(r) for r in study.runs], "map": [_run_data(r) for r in study.map_runs],
                      "summary": study.summary(), "commands": list(study.commands)}
    out.write_bytes(pickle.dumps({"times": times, "data": data}))


def _is_timing(key) -> bool:
    """A key that times the machine (a solver's or a run's wall time), as tests/golden leaves out."""
    return isinstance(key, str) and ("wall" in key or key in ("solver_s", "elapsed_s")
                                     or key.startswith(("solve_time", "synthesis_time", "sdp_")))


def _rel(a, b) -> float:
    """Largest difference of two finite numeric values or arrays relative to their largest magnitude
    (NaN equal to NaN); inf where they differ otherwise (a NaN against a number, unequal infinities)."""
    a, b = np.asarray(a), np.asarray(b)
    nan = np.isnan(a) | np.isnan(b) if a.dtype.kind in "fc" or b.dtype.kind in "fc" else np.zeros(a.shape, bool)
    if np.any(np.isnan(a) != np.isnan(b)) or np.any(np.isinf(a[~nan]) != np.isinf(b[~nan])) \
            or np.any(a[np.isinf(a) & ~nan] != b[np.isinf(a) & ~nan]):
        return np.inf
    fin = np.isfinite(a) & np.isfinite(b)
    scale = max(float(np.max(np.abs(a[fin]), initial=0.0)), float(np.max(np.abs(b[fin]), initial=0.0)), 1e-300)
    return float(np.max(np.abs(a[fin] - b[fin]), initial=0.0)) / scale


def _differences(a, b, path: str = "", sizes: list | None = None) -> list[str]:
    """Where ``a`` and ``b`` differ (nothing: identical, NaN equal to NaN), the keys that time the
    machine left out; ``sizes`` gets the relative size (:func:`_rel`) of each numeric difference
    (inf for a difference of shape, type, string or flag)."""
    sizes = [] if sizes is None else sizes
    if isinstance(a, dict) and isinstance(b, dict):
        ka, kb = [k for k in a if not _is_timing(k)], [k for k in b if not _is_timing(k)]
        if ka != kb:
            sizes.append(np.inf)
            return [f"{path}: keys {ka} != {kb}"]
        return [d for k in ka for d in _differences(a[k], b[k], f"{path}.{k}", sizes)]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            sizes.append(np.inf)
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]", sizes)]
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if np.shape(a) == np.shape(b) and np.array_equal(a, b, equal_nan=np.asarray(a).dtype.kind in "fc"):
            return []
        numeric = np.shape(a) == np.shape(b) and np.asarray(a).dtype.kind in "fciu" \
            and np.asarray(b).dtype.kind in "fciu" and np.asarray(a).dtype.kind != "b"
        size = _rel(a, b) if numeric else np.inf
        sizes.append(size)
        return [f"{path}: arrays differ (largest difference {size:.1e} of the largest value)"]
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return []
    if type(a) is type(b) and a == b:
        return []
    size = _rel(a, b) if isinstance(a, float) and isinstance(b, float) else np.inf
    sizes.append(size)
    return [f"{path}: {a!r} != {b!r}" + (f" (relative {size:.1e})" if np.isfinite(size) else "")]


def against_baseline(rev: str, designs: list[str], workers: int, repeats: int) -> dict:
    """This tree's scenario stages against revision ``rev``'s (module docstring, 4.)."""
    with tempfile.TemporaryDirectory(prefix="flexctl-baseline-") as tmp:
        tmp = Path(tmp)
        extract_revision(rev, tmp)
        runs: dict[str, list] = {"baseline": [], "this_tree": []}
        for _ in range(repeats):
            for name, tree in (("baseline", tmp / "tree"), ("this_tree", ROOT)):
                out = tmp / f"{name}.pkl"
                cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(out), "--workers", str(workers),
                       "--designs", ",".join(designs)]
                subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=str(tree)), check=True, cwd=str(ROOT),
                               stdout=subprocess.DEVNULL)
                runs[name].append(pickle.loads(out.read_bytes()))
    res: dict = {"baseline_revision": rev, "designs": designs, "workers": workers, "repeats": repeats}
    for name, rs in runs.items():
        per = {d: {"wall_s_min": min(r["times"][d]["wall_s"] for r in rs),
                   "cpu_s_min": min(r["times"][d]["cpu_s"] for r in rs),
                   "wall_s_all": [r["times"][d]["wall_s"] for r in rs]} for d in designs}
        res[name] = {"designs": per,
                     "wall_s_min": min(sum(r["times"][d]["wall_s"] for d in designs) for r in rs),
                     "cpu_s_min": min(sum(r["times"][d]["cpu_s"] for d in designs) for r in rs)}
    res["speedup_vs_baseline"] = res["baseline"]["wall_s_min"] / res["this_tree"]["wall_s_min"]
    res["speedup_vs_baseline_cpu_time"] = res["baseline"]["cpu_s_min"] / res["this_tree"]["cpu_s_min"]
    res["speedup_vs_baseline_by_design"] = {
        d: res["baseline"]["designs"][d]["wall_s_min"] / res["this_tree"]["designs"][d]["wall_s_min"] for d in designs}
    sizes: list = []
    diffs = [d for a in runs["baseline"] for b in runs["this_tree"] for d in _differences(a["data"], b["data"], "", sizes)]
    res["identical"] = not diffs
    res["differences_count"] = len(diffs)
    # the largest numeric difference relative to the values' scale (inf: a difference of shape, type,
    # string or flag; None: identical)
    res["largest_relative_difference"] = max(sizes) if sizes else None
    by_design = {}
    for d in designs:
        ds: list = []
        for a in runs["baseline"]:
            for b in runs["this_tree"]:
                _differences(a["data"][d], b["data"][d], "", ds)
        by_design[d] = {"differences": len(ds), "largest_relative": max(ds) if ds else None}
    res["differences_by_design"] = by_design
    res["differences"] = diffs[:20]
    return res


def _uncertainty(quick: bool):
    from flexctl.uncertainty import UncertainParameter, UncertaintySpec

    params = [UncertainParameter("payload_mass", 0.0, 0.05, True), UncertainParameter("link1_E_pct", -15.0, 15.0)]
    if not quick:
        params.append(UncertainParameter("link2_E_pct", -15.0, 15.0))
    return UncertaintySpec(tuple(params), samples=2 if quick else 42, seed=1, nonlinear_worst=0, map_points=(2, 2))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short smoke run")
    ap.add_argument("--workers", type=int, default=None, help="worker processes of the stage (default: every core)")
    ap.add_argument("--stage-only", action="store_true", help="time the stage alone")
    ap.add_argument("--baseline", default=BASELINE, metavar="REV",
                    help=f"git revision whose scenario stage to compare with (default {BASELINE}; 'none': skip)")
    ap.add_argument("--designs", default=None, help=f"comma-separated designs of the comparison "
                                                    f"(default {','.join(DESIGNS)}; --quick: lqg)")
    ap.add_argument("--repeats", type=int, default=1, help="alternated runs of baseline and this tree (default 1)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    designs = (args.designs.split(",") if args.designs else ["lqg"] if args.quick else list(DESIGNS))
    if args.worker is not None:
        from flexctl.verification.scenarios import default_workers

        stage_worker(designs, default_workers() if args.workers is None else args.workers, Path(args.worker))
        return 0
    load0 = os.getloadavg()

    from bench_verification import python_control_loop

    from flexctl.design import load_design
    from flexctl.pipeline import ModelCache
    from flexctl.spec import design_outputs
    from flexctl.pipeline import modal_for, reduce_for, synthesize
    from flexctl.plant import full_plant
    from flexctl.uncertainty import feedforward_arm, scenario_arm, scenario_set
    from flexctl.verification import build_reference
    from flexctl.verification.linear import LinearPlant
    from flexctl.verification.loop import measurement_noise, run_loop
    from flexctl.verification.scenarios import default_workers, verify_scenarios

    CACHE = ModelCache()                    # the modal models of the arms met here, computed once
    spec = load_design(DESIGN)
    spec = replace(spec, uncertainty=_uncertainty(args.quick))
    red = reduce_for(spec, CACHE)
    ctl = synthesize(spec, red, CACHE)
    scen = scenario_set(spec.uncertainty)

    workers = default_workers() if args.workers is None else args.workers
    marks: list[tuple[str, float]] = []
    t0 = time.perf_counter()
    study = verify_scenarios(spec, ctl, reduced=red, progress=lambda m: marks.append((m, time.perf_counter())),
                             workers=workers, models=CACHE)
    stage_s = time.perf_counter() - t0
    linear_s = max(t for m, t in marks if m.endswith(" linear")) - t0
    nl = [t for m, t in marks if m.endswith(" nonlinear")]
    nonlinear_s = max(max(nl) - t0 - linear_s, 0.0) if nl else 0.0
    s = study.summary()
    head = {
        "benchmark": "robust", "quick": args.quick, "design": str(DESIGN.relative_to(ROOT)), "workers": workers,
        "linear_scenarios": len(scen), "nonlinear_runs": s["nonlinear_runs"], "map_runs": len(study.map_runs),
        "stage_s": stage_s, "linear_pass_s": linear_s, "nonlinear_pass_s": nonlinear_s,
        "linear_scenarios_per_s": len(scen) / linear_s,
        "linear_pass_includes": "per scenario: modal analysis, 404-state plant, structured eigen-analysis of "
                                "controller + full plant, lifted closed loop, metrics; one reduced baseline "
                                "per payload",
    }
    tail = {
        "pass_fraction": s["pass_fraction"], "stable_fraction": s["stable_fraction"],
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "load_average_before": load0[0], "load_average_after": os.getloadavg()[0],
        "target_linear_s": TARGET_LINEAR_S,
        "meets_target": bool(linear_s < TARGET_LINEAR_S) if not args.quick else None,
    }
    if args.baseline != "none":
        try:
            tail["against_baseline"] = against_baseline(args.baseline, designs, workers, max(1, args.repeats))
        except (OSError, subprocess.CalledProcessError) as exc:    # no git, or not a checkout holding REV
            tail["against_baseline"] = {"baseline_revision": args.baseline, "error": f"{type(exc).__name__}: {exc}"}
        tail["load_average_after"] = os.getloadavg()[0]
    if args.stage_only:
        print(json.dumps({**head, **tail}))
        return 0

    # the closed loops alone: flexctl's lifted loop vs python-control on the same scenarios
    outputs = tuple(dict.fromkeys(design_outputs(spec) + tuple(ctl.measurements)))
    noise = measurement_noise(spec.measurements.noise_std, int(round(spec.maneuver.t_final / spec.sample_time)) + 1,
                              spec.measurements.seed)
    ours, peer, diffs = [], [], []
    n_peer = 2 if args.quick else len(scen)
    for k, sc in enumerate(scen):
        sspec = replace(spec, arm=scenario_arm(spec.arm, sc))
        ref = build_reference(replace(spec, arm=feedforward_arm(spec.arm, spec.uncertainty, sc)))
        modal_for(sspec.arm, CACHE)                       # the modal analysis is not part of either loop
        t1 = time.perf_counter()
        plant = LinearPlant(full_plant(modal_for(sspec.arm, CACHE), outputs), spec.sample_time, outputs)
        rec = run_loop(plant, ctl, ref, ref.outputs(outputs, "linear"), torque_limit=spec.torque_limit, noise=noise,
                       divergence_tip=np.inf, divergence_joint=np.inf)
        ours.append(time.perf_counter() - t1)
        if k < n_peer:
            _, tip_pc, tpc = python_control_loop(sspec, ctl, ref, noise, outputs)
            peer.append(tpc)
            tip = rec.y[:, outputs.index("tip")]
            diffs.append(float(np.max(np.abs(tip - tip_pc[:tip.shape[0]])) / max(np.max(np.abs(tip_pc)), 1e-300)))
    # the eigen-analysis: certified by the structured solver, and structured vs dense side by side
    from flexctl.verification.modes import closed_loop_modes, structured_loop_eig
    from flexctl.verification.linear import zoh_discretize

    Kd = ctl.discrete()
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in (Kd.A, Kd.B, Kd.C, Kd.D))
    certified, t_struct, t_dense, eig_diff = 0, [], [], []
    n_side = 2 if args.quick else 5
    for k, sc in enumerate(scen):
        G = full_plant(modal_for(scenario_arm(spec.arm, sc), CACHE), tuple(ctl.measurements))
        zm = zoh_discretize(G, ctl.dt)
        i2 = 2 * np.arange(zm.Ad.shape[0])
        w = np.sqrt(np.maximum(-np.asarray(G.A)[i2 + 1, i2], 0.0))
        certified += structured_loop_eig(zm.Ad, zm.Bd, zm.C, Ak, Bk, Ck, Dk, w, ctl.dt) is not None
        if k < n_side:
            t1 = time.perf_counter()
            fast = closed_loop_modes(ctl, G, method="structured")
            t_struct.append(time.perf_counter() - t1)
            t1 = time.perf_counter()
            dense = closed_loop_modes(ctl, G, method="dense")
            t_dense.append(time.perf_counter() - t1)
            d = np.abs(dense.z[:, None] - fast.z[None, :]).min(axis=1) / np.abs(dense.z)
            eig_diff.append(float(d.max()))
    out = {
        **head,
        "loop_only_s": float(np.sum(ours)), "loop_only_per_scenario_s": float(np.mean(ours)),
        "python_control_per_scenario_s": float(np.mean(peer)), "python_control_scenarios": len(peer),
        "python_control_route": "sample_system(zoh) + interconnect(+ saturation nlsys) + input_output_response",
        "speedup_loop_vs_python_control": float(np.mean(peer) / np.mean(ours)),
        "speedup_scenario_vs_python_control_loop": float(np.mean(peer) / (linear_s / len(scen))),
        "tip_max_rel_diff_vs_python_control": max(diffs),
        "eigen_analysis_certified": certified, "eigen_analysis_scenarios": len(scen),
        "eigen_structured_per_scenario_s": float(np.mean(t_struct)),
        "eigen_dense_per_scenario_s": float(np.mean(t_dense)),
        "speedup_eigen_structured_vs_dense": float(np.mean(t_dense) / np.mean(t_struct)),
        "eigen_max_rel_diff_structured_vs_dense": max(eig_diff),
        **tail,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
