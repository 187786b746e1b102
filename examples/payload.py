"""A payload variant: the LQG of ``designs/lqg.toml`` on the arm carrying 20 g at the tip.

The payload lowers every natural frequency.  For each arm, nominal and loaded, the same
settings give a controller designed on that arm's six-mode model, the feed-forward is that
arm's rigid-body inverse dynamics, and the loop runs on that arm's full linear plant
(``designs/hinf_payload.toml`` is the shipped design for the loaded arm).

Run:  python examples/payload.py
Set FLEXCTL_EXAMPLES_FAST=1 for a coarse mesh and a shorter hold.
"""
import dataclasses
import os
from pathlib import Path

import flexctl

FAST = os.environ.get("FLEXCTL_EXAMPLES_FAST") == "1"
DESIGN = Path(__file__).resolve().parents[1] / "designs" / "lqg.toml"

spec = flexctl.load_design(DESIGN)                 # the nominal design: settings, maneuver, requirements
arm, move, req = spec.arm, spec.maneuver, spec.requirements
if FAST:
    arm = arm.with_(elements_per_link=16)
    move = dataclasses.replace(move, hold=0.5)
    req = dataclasses.replace(req, residual_window=(0.25, 0.5))
meas, noise = spec.measurements.outputs, spec.measurements.noise_std


def fmt(value, unit=""):
    return "n/a" if value is None else f"{value:.3g}{unit}"


for name, a in (("nominal arm", arm), ("20 g payload", arm.with_(payload_mass=0.020))):
    modal = flexctl.modal_analysis(flexctl.build_fe_model(a))
    red = flexctl.reduce_model(modal, n_modes=spec.reduction.modes, measure=False)
    K = flexctl.lqg(red.system, meas, spec.controller_settings, spec.sample_time, noise_std=noise)
    ref = flexctl.reference(a, move, spec.sample_time)                 # feed-forward for this arm
    res = flexctl.verify(K, flexctl.full_plant(modal), ref, spec.torque_limit, requirements=req,
                         noise_std=noise, seed=spec.measurements.seed)
    print(f"{name}: vibration modes (Hz) " + ", ".join(f"{f:.3f}" for f in modal.frequencies_hz[2:6]))
    print(f"  residual vibration {fmt(res.residual_vibration_mm, ' mm')}, final tip error "
          f"{fmt(res.final_tip_error_mm, ' mm')}, min damping {fmt(res.min_damping)}: "
          f"{'pass' if res.passed else 'FAIL ' + res.reason}")
