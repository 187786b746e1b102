import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_mpc_benchmark_quick_prints_one_json_object():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_mpc.py"), "--quick"],
                       capture_output=True, text=True, check=True, timeout=600)
    out = json.loads(r.stdout)                       # stdout is exactly one JSON object
    rows = out["results"]
    assert {r["horizon"] for r in rows} == {20, 40}
    for row in rows:
        assert row["failures"] == 0
        assert row["bound_active_steps"] > 0          # the torque bounds bind in this scenario
        assert 0 < row["median_s"] <= row["p99_s"] <= row["max_s"]
        assert row["peer_median_over_ours"] > 0
    assert out["best_at_horizon_40"]["solver"] in {r["solver"] for r in rows}
    step = out["python_step"]                         # the runtime's step against the baseline revision's
    assert step["horizon"] == 40 and step["solver"] == "daqp" and step["steps_per_pass"] > 300
    for tree in ("baseline", "this_tree"):
        for clock in ("wall", "thread_cpu"):
            s = step[tree][clock]
            assert 0 < s["median_s"] <= s["p99_s"] <= s["max_s"]
            assert s["p99_fraction"] == pytest.approx(s["p99_s"] / step["sample_time_s"])
            assert 0.0 <= s["steps_over_target_fraction"] <= 1.0
    assert step["max_abs_torque_difference_vs_baseline_Nm"] == 0.0      # the same arithmetic
    assert step["speedup_median_wall"] > 0
