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
    mpc = res["mpc"]
    assert mpc["horizon"] == 40 and mpc["qp_solver"] == mpc["design_qp_solver"] == "daqp"
    assert mpc["qp_link"] == "static" and mpc["qp_library"].endswith("libdaqpstat.a")
    # the verdicts: p99 of the wall and of the CPU time per step against 20 % of the 5 ms sample time
    assert mpc["c_p99_fraction_of_sample_time"] == pytest.approx(mpc["c"]["p99_ns"] / 5e6)
    assert mpc["meets_target"] == (mpc["c"]["p99_ns"] < 1e6)
    assert mpc["meets_target_cpu_time"] == (mpc["c_thread_cpu_time"]["p99_ns"] < 1e6)
    for key in ("c_steps_over_target_fraction", "c_cpu_steps_over_target_fraction"):
        assert 0.0 <= mpc[key] <= 1.0
    assert (mpc["c_steps_over_target_fraction"] == 0.0) == (mpc["c"]["max_ns"] < 1e6)
    assert mpc["python_step_fraction_of_sample_time"]["median"] == pytest.approx(mpc["python"]["median_ns"] / 5e6)
    # the shipped design's bounds are never active over its maneuver
    assert mpc["qp_bound_active_steps"] == 0
    assert out["machine"]["cpu"] and isinstance(out["machine"]["blas"], list)
