import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_export_benchmark_quick_prints_one_json_object():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_export.py"), "--quick"],
                       capture_output=True, text=True, check=True, timeout=900)
    out = json.loads(r.stdout)                       # stdout is exactly one JSON object
    res = out["results"]
    assert set(res) == {"lqg", "mpc"}
    for key, row in res.items():
        c = row["c"]
        assert 0 < c["median_ns"] <= c["p99_ns"] <= c["max_ns"]
        assert row["python"]["median_ns"] > 0 and row["speedup_median_python_over_c"] > 0
        assert isinstance(row["meets_target"], bool)
        cpu = row["c_thread_cpu_time"]
        assert 0 < cpu["median_ns"] <= cpu["p99_ns"] <= cpu["max_ns"]
    # the replayed C reproduces the recorded Python torques (same inputs, same controller)
    assert res["lqg"]["replay_max_abs_torque_diff_c_vs_python"] <= 1e-12
    assert res["mpc"]["replay_max_abs_torque_diff_c_vs_python"] <= 1e-7
    assert res["mpc"]["horizon"] == 40 and res["mpc"]["qp_solver"] == "qrqp"
    # the MPC's verdict is on its deployment build (strict CFLAGS plus MPC_FAST_FLAGS)
    fast = res["mpc"]["c_fast"]
    assert res["mpc"]["c_p99_fraction_of_sample_time"] == pytest.approx(fast["c"]["p99_ns"] / 5e6)
    assert res["mpc"]["meets_target"] == (fast["c"]["p99_ns"] < 1e6)
    assert res["mpc"]["meets_target_strict_build"] == (res["mpc"]["c"]["p99_ns"] < 1e6)
    assert res["mpc"]["target_build_flags"][-len(fast["flags"]):] == fast["flags"]
    assert fast["replay_max_abs_torque_diff_fast_vs_python"] <= 1e-7
    # the shipped design's bounds are never active: warm and cold starts reach the same unconstrained
    # optimum, one qrqp iteration per step
    mpc = res["mpc"]
    assert mpc["qp_warm_start"] is True and mpc["qp_bound_active_steps"] == 0
    assert mpc["qp_iterations_per_step"]["max"] == 1
    assert mpc["replay_max_abs_torque_diff_warm_vs_cold_start"] <= 1e-9
    cold = mpc["c_cold_start"]["c_thread_cpu_time"]
    assert 0 < cold["median_ns"] <= cold["p99_ns"] <= cold["max_ns"]
    assert fast["cpu_median_ratio_fast_over_strict"] > 0
    cpu = fast["c_thread_cpu_time"]
    assert 0 < cpu["median_ns"] <= cpu["p99_ns"] <= cpu["max_ns"]
