"""Smoke run of benchmarks/bench_hinf.py (--quick: the published S/KS problem only)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_bench_hinf_quick_prints_one_json_object():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_hinf.py"), "--quick"],
                         capture_output=True, text=True, check=True, timeout=300).stdout
    data = json.loads(out)
    (case,) = data["cases"]
    assert case["case"] == "skogestad_S_KS" and case["gamma_lmi"] > 0
    if "gamma_riccati" in case:
        assert case["gamma_rel_diff"] < 0.02


def test_stage_benchmark_times_the_functions_the_stage_calls():
    """``bench_hinf.py --stage`` times the parts by wrapping module functions: each wrapped name is
    the one the report's stage calls through its module (a renamed function would time nothing)."""
    import importlib.util
    import re

    import flexctl.synthesis.hinf as hinf
    import flexctl.verification.robustness as rob

    spec = importlib.util.spec_from_file_location("bench_hinf", ROOT / "benchmarks" / "bench_hinf.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    wrapped = re.findall(r'timed\((\w+), "(\w+)", "(\w+)"\)', bench._STAGE_CHILD)
    assert {p for _, _, p in wrapped} == {"w3_and_generalized_plant_s", "lmi_s", "certificate_s",
                                          "closed_loop_norms_s", "margins_s"}
    for mod, name, _ in wrapped:
        module = {"hinf": hinf, "rob": rob}[mod]
        assert callable(getattr(module, name))
        caller = hinf.hinf_design_controller if mod == "hinf" else rob.compare_robustness
        assert name in caller.__code__.co_names          # looked up in the module at call time
