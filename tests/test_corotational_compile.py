"""The exact plant's compiled kernels: one compilation per kernel, and a second process that
loads them all from numba's on-disk cache instead of compiling them again.

Each run is a fresh process with ``NUMBA_CACHE_DIR`` set to an empty folder, as on a fresh
install; the compilations are counted by numba's ``numba:compile`` events (a kernel loaded from
the cache raises none)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: both mass models, a run through simulate_exact and steps driven with torques held in a
#: non-contiguous view and in a list (what a controller may hand over); prints the kernels
#: compiled (name: count) and the tip deflections
SCRIPT = r"""
import json
from collections import Counter

import numpy as np
from numba.core import event

compiled = Counter()


class Count(event.Listener):
    def on_start(self, ev):
        pass

    def on_end(self, ev):
        f = ev.data["dispatcher"].py_func
        if f.__module__ == "flexctl.dynamics._corot_kernels":
            compiled[f.__name__] += 1


event.register("numba:compile", Count())

from flexctl.dynamics import RigidArm, feedforward_torque, minimum_jerk
from flexctl.dynamics.corotational import CorotationalAlpha, build_corotational_arm, simulate_exact
from flexctl.params import load_arm

params = load_arm("designs/seed_arm.toml")
n_e = 4
ff = feedforward_torque(RigidArm.from_params(params, n_e), minimum_jerk([0.0, 0.0], [1.0, 0.0], 0.05))
tips = {}
for mass in ("lumped", "consistent"):
    arm = build_corotational_arm(params, n_e, mass=mass)
    r = simulate_exact(arm, arm.configuration(), np.zeros(arm.ndof), ff, 0.02, 1e-3, rho_inf=0.9)
    assert r.completed
    integ = CorotationalAlpha(arm, 1e-3, 0.9)
    integ.reset(arm.configuration(0.1, 0.0), np.zeros(arm.ndof))
    table = np.tile(np.array([[0.5], [-0.2]]), (1, 10))          # rows: joints; a column is strided
    for k in range(10):
        assert integ.step(table[:, k] if k % 2 else list(table[:, k]))
    _, q, qd = integ.state
    out = arm.outputs(q, qd, reference_angle=0.1)
    tips[mass] = r.tip_deflection.tolist() + [float(out["tip_deflection"])]
print(json.dumps({"compiled": dict(compiled), "tips": tips}))
"""


def _run(cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", SCRIPT], env=env, cwd=str(ROOT), capture_output=True, text=True,
                       check=True, timeout=1800)
    return json.loads(r.stdout.splitlines()[-1])


@pytest.mark.slow
def test_each_kernel_compiles_once_and_the_next_process_loads_the_cache(tmp_path):
    cold = _run(tmp_path)
    # the step kernel and what it calls were compiled, each for exactly one type signature
    assert {"alpha_step", "forces", "inertia", "kinetics", "ldl_factor", "ldl_solve", "matvec"} <= set(cold["compiled"])
    assert all(n == 1 for n in cold["compiled"].values()), cold["compiled"]
    # an index per kernel in the cache folder
    indexed = {p.name.split(".")[1].rsplit("-", 1)[0] for p in tmp_path.rglob("_corot_kernels.*.nbi")}
    assert set(cold["compiled"]) <= indexed
    warm = _run(tmp_path)
    assert warm["compiled"] == {}
    assert warm["tips"] == cold["tips"]             # the cached machine code computes the same numbers
