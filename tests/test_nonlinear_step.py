"""Step convergence of the exact plant's integrator under the verification's inputs.

The harness holds every torque over a controller sample (zero-order hold) and the integrator
takes ``verification.substeps`` steps per sample.  Generalized-alpha is second order for a
continuous input; at a torque that jumps at fixed instants its acceleration-like variable carries
the pre-jump acceleration into the step, an O(h) velocity error per jump, and the jumps (one per
sample) do not become fewer as the step shrinks: the response converges at first order.  A coarse
mesh (4 elements per link) has far fewer and lower modes than the 50-element one, so the
asymptotic ratios show at the steps compared (on the 50-element mesh the held input's differences
stall instead: docs/theory/corotational.md, the verification's step).
"""
from pathlib import Path

import numpy as np
import pytest

from flexctl.design import load_design
from flexctl.dynamics.corotational import CorotationalAlpha, build_corotational_arm
from flexctl.verification.harness import NEWTON_ATOL
from flexctl.verification.reference import build_reference

ROOT = Path(__file__).resolve().parents[1]
SUBSTEPS = (1, 2, 4, 8, 16, 32)


@pytest.fixture(scope="module")
def responses():
    """Tip deflection (m) at the sample instants of the first 0.3 s of the hinf design's
    feed-forward, held over each 1 ms sample and interpolated linearly between the mid-sample
    instants where it is tabulated, at 1, 2, ... 32 steps per sample."""
    spec = load_design(ROOT / "designs" / "hinf.toml")
    ref = build_reference(spec)
    arm = build_corotational_arm(spec.arm, 4)
    n, tab = int(round(0.3 / ref.dt)), ref.tau_ff
    out = {}
    for mode in ("held", "interpolated"):
        ys = []
        for s in SUBSTEPS:
            sim = CorotationalAlpha(arm, ref.dt / s, spec.verification.rho_inf, atol=NEWTON_ATOL * 0.1)
            sim.reset(arm.configuration(0.0, 0.0), np.zeros(arm.ndof))
            y = np.empty(n)
            for k in range(n):
                for j in range(s):
                    if mode == "held":
                        tau = tab[k]
                    else:
                        x = k + (j + 1) / s - 0.5
                        m = min(int(np.floor(x)), n - 2)
                        tau = tab[0] if m < 0 else (1 - (x - m)) * tab[m] + (x - m) * tab[m + 1]
                    assert sim.step(tau)
                y[k] = arm.outputs(sim.q, sim.v)["tip_deflection"]
            ys.append(y)
        out[mode] = ys
    return out


def _differences(ys):
    return np.array([np.max(np.abs(a - b)) for a, b in zip(ys[:-1], ys[1:])])


def test_continuous_input_converges_at_second_order(responses):
    d = _differences(responses["interpolated"])
    ratios = d[:-1] / d[1:]
    assert np.all((ratios[-2:] > 3.6) & (ratios[-2:] < 4.4)), ratios      # 2^2
    # Richardson with the observed order 2 from the steps dt/8 and dt/16 brackets the error of
    # dt/8 against the finest run: |y8 - y32| = |y8 - y16| (1 + 1/4) for an exact order 2
    ys = responses["interpolated"]
    e8 = np.max(np.abs(ys[3] - ys[5]))
    assert e8 == pytest.approx(d[3] * 1.25, rel=0.1)


def test_held_input_converges_at_first_order(responses):
    d = _differences(responses["held"])
    ratios = d[:-1] / d[1:]
    assert np.all((ratios[-2:] > 1.8) & (ratios[-2:] < 2.4)), ratios      # 2^1
    # a step error taken as the difference to the half step underestimates it by 2x at first order
    ys = responses["held"]
    e8 = np.max(np.abs(ys[3] - ys[5]))
    assert e8 > 1.4 * d[3]
