import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_exact_plant_benchmark_quick_runs():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_exact_plant.py"), "--quick", "--repeats", "1"],
                       capture_output=True, text=True, check=True, timeout=1800)
    out = json.loads(r.stdout)
    ol = out["open_loop"]
    assert ol["exact"]["completed"] and ol["floating_frame_chord"]["completed"]
    assert ol["exact"]["dof"] == 6 * 10 + 2 and ol["floating_frame_chord"]["dof"] == 4 * 10 + 2
    # the same arm, the same torques: the two plants agree on the peak to within the gap they measure
    peaks = ol["exact"]["peak_tip_deflection_mm"], ol["floating_frame_chord"]["peak_tip_deflection_mm"]
    assert abs(peaks[0] - peaks[1]) <= ol["max_tip_deflection_difference_mm"] + 1e-9
    assert 0.0 < ol["max_tip_deflection_difference_rel_peak"] < 1.0
    # the consistent-mass option runs the same maneuver to the end; the two mass models differ by
    # their discretization only, less than the exact and floating-frame plants do
    co = ol["exact_consistent_mass"]
    assert co["completed"] and co["dof"] == ol["exact"]["dof"]
    assert 0.0 < co["max_tip_deflection_difference_to_lumped_mm"] < ol["max_tip_deflection_difference_mm"]
    # the kernels compile once each in a fresh process; the next process loads them all
    comp = out["compile"]
    assert comp["cold"]["compiled"] and comp["compiled_more_than_once"] == [] and comp["warm_recompiled"] == []
    assert comp["cache_index_files"] >= len(comp["cold"]["compiled"])
    kern = out["kernels"]
    assert sorted(kern) == sorted(["element_pass_us", "element_pass_tangent_us", "element_pass_damping_us",
                                   "element_pass_damping_tangent_us", "damping_products_us", "factorization_us",
                                   "solve_us"])
    assert all(t > 0.0 for t in kern.values())
    ivp = out["solve_ivp"]
    assert ivp["method"] == "Radau" and ivp["dof"] == ol["exact"]["dof"]
    assert ("speedup_vs_solve_ivp" in out) is ivp["finished"]
    # the baseline revision's plant, same problem in its own process: the same Newton work and the
    # same tip deflection to the agreement target
    base = out["against_baseline"]["steps"]
    assert sorted(base) == ["500us", "62.5us"]
    for dt, b in zip((5e-4, 6.25e-5), (base["500us"], base["62.5us"])):
        assert b["dt_s"] == dt and b["steps"] == round(0.2 / dt)
        assert b["baseline"]["completed"] and b["this_tree"]["completed"]
        assert b["speedup_vs_baseline"] > 0.0 and b["speedup_vs_baseline_cpu_time"] > 0.0
        assert b["max_tip_deflection_difference_rel_peak"] <= 1e-8 and b["meets_agreement_target"]
