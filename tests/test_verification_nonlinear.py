"""Full-pipeline checks on the 202-DOF nonlinear plant (slow) and the verify CLI exit codes."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexctl.design import load_design
from flexctl.pipeline import modal_for, reduce_for, synthesize
from flexctl.verification import verify
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_spillover_design_diverges_on_nonlinear_plant_and_stops_cleanly():
    spec = load_design(ROOT / "designs" / "_lqg_spillover.toml")
    red = reduce_for(spec, CACHE)
    r = verify(spec, synthesize(spec, red, CACHE), "nonlinear", reduced=red, modal=modal_for(spec.arm, CACHE))
    assert r.diverged and not r.passed
    assert r.t[-1] < 0.5                                   # stopped early, not after 2 s of garbage
    for a in (r.tip_deflection, r.tip_error, r.theta, r.tau, r.tip_xy):
        assert np.all(np.isfinite(a))
    from flexctl.cli._common import dump_json

    assert "NaN" not in dump_json(r.summary())              # JSON-ready, no NaN leaked


@pytest.mark.slow
def test_default_design_on_nonlinear_plant():
    """On the exact nonlinear plant the default LQG design runs to the end, stays stable and within
    its torque limits, but its tip is still centimetres off target at the end of the run: it fails
    the final tip error requirement, as the report says.  The encoders see the joint-angle error
    (the rigid tip of the measured joint angles is the true tip to the elastic deflection); the
    filter's slow rigid-mode estimate hardly answers it (docs/theory/corotational.md)."""
    spec = load_design(ROOT / "designs" / "lqg.toml")
    red = reduce_for(spec, CACHE)
    # the step check's verdicts are the golden entry's (tests/test_golden.py); this run reads the motion
    r = verify(spec, synthesize(spec, red, CACHE), "nonlinear", reduced=red, modal=modal_for(spec.arm, CACHE),
               step_check=False)
    assert not r.diverged and r.t[-1] == pytest.approx(spec.maneuver.t_final)
    checks = {c["name"]: c for c in r.checks}
    assert checks["max_torque_fraction"]["passed"], checks
    assert not checks["final_tip_error_mm"]["passed"] and not r.passed
    assert checks["final_tip_error_mm"]["value"] > 10.0, checks["final_tip_error_mm"]
    # the measured joint angles account for the tip error: not a motion the encoders miss
    L1, L2 = spec.arm.link1.length, spec.arm.link2.length
    th = r.theta[-100:]
    rigid = np.column_stack([L1 * np.cos(th[:, 0]) + L2 * np.cos(th.sum(axis=1)),
                             L1 * np.sin(th[:, 0]) + L2 * np.sin(th.sum(axis=1))])
    assert np.linalg.norm(rigid - r.tip_xy[-100:], axis=1).max() < 2e-3


@pytest.mark.slow
@pytest.mark.parametrize("design, code", [("hinf_additive.toml", 0), ("lqg.toml", 1)])
def test_verify_cli_exit_codes(tmp_path, design, code):
    proc = subprocess.run([sys.executable, "-m", "flexctl", "verify", str(ROOT / "designs" / design),
                           "--plant", "linear", "--json", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == code, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    assert out["passed"] is (code == 0)
    assert set(out["plants"]) == {"linear"}
    saved = json.loads((tmp_path / "verification.json").read_text())
    assert saved["plants"]["linear"]["checks"] == out["plants"]["linear"]["checks"]
    header = (tmp_path / "linear_series.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,tip_deflection_m")


def test_design_cli_summary_json():
    proc = subprocess.run([sys.executable, "-m", "flexctl", "design", str(ROOT / "designs" / "lqg.toml"), "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    assert out["controller"] == "lqg" and out["design_model_states"] == 12
    assert out["order"] == out["design_model_states"] + 2 + 2 * 4   # + disturbance + 2 filter copies
    pairs = np.asarray(out["closed_loop_poles"], float)             # one [real, imag] pair per pole
    assert pairs.ndim == 2 and pairs.shape[1] == 2 and len(pairs) == out["order"] + out["design_model_states"]
    z = pairs[:, 0] + 1j * pairs[:, 1]
    assert np.all(np.abs(z) < 1.0)


def _short_lqg_run():
    """``(spec, reduced, controller, reference)`` of the default LQG design on a shorter run:
    0.3 rad in 0.5 s, no hold."""
    from dataclasses import replace

    from flexctl.verification import build_reference

    spec = load_design(ROOT / "designs" / "lqg.toml")
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    spec = replace(spec, maneuver=replace(spec.maneuver, theta1=(0.0, 0.3), times=(0.0, 0.5), duration=0.5, hold=0.0))
    return spec, red, ctrl, build_reference(spec)


def test_cached_nonlinear_plant_runs_as_fresh_builds():
    """A plant kept by ModelCache.nonlinear is shared by every run on its arm: two closed loops on
    the one cached plant give bit for bit the results of two loops on plants built afresh, and no
    run writes into the plant's matrices (the integrator holds the state)."""
    from dataclasses import replace

    from flexctl.plant import full_plant
    from flexctl.verification import closed_loop_modes

    spec, red, ctrl, ref = _short_lqg_run()
    modal = modal_for(spec.arm, CACHE)
    modes = closed_loop_modes(ctrl, full_plant(modal, ctrl.measurements))
    base = verify(spec, ctrl, "reduced", reduced=red, reference=ref)

    cache = ModelCache()
    plant = cache.nonlinear(spec.arm)
    assert cache.nonlinear(replace(spec.arm)) is plant and plant.params == spec.arm
    fields = ("dofs", "fixed", "l0", "EA", "EI", "mass", "F", "Cd", "rhoA")
    before = [getattr(plant.beams, f).copy() for f in fields] + [plant.modal_omega.copy(), plant.axial_omega.copy()]

    def run(model):
        return verify(spec, ctrl, "nonlinear", reduced=red, modal=modal, baseline=base, modes=modes, reference=ref,
                      model=model, step_check=False)

    cached = [run(plant), run(plant)]
    fresh = [run(None), run(None)]
    after = [getattr(plant.beams, f) for f in fields] + [plant.modal_omega, plant.axial_omega]
    assert all(np.array_equal(a, b) for a, b in zip(before, after))
    assert cached[0].t.size == ref.n and not cached[0].diverged
    for c, f in zip(cached, fresh):
        for name in ("t", "tip_deflection", "tip", "tip_error", "tip_xy", "theta", "tau_fb", "tau", "node_sample",
                     "nodes", "nodes_rigid"):
            assert np.array_equal(getattr(c, name), getattr(f, name)), name
        assert c.info == f.info and c.checks == f.checks
    assert np.abs(cached[0].tip_deflection).max() > 0.0        # the run moved the arm
    with pytest.raises(ValueError, match="build_nonlinear_plant"):
        run(cache.nonlinear(spec.arm.with_(elements_per_link=4)))


@pytest.mark.parametrize("model", ["corotational", "floating-frame-chord"])
def test_nonlinear_run_keeps_node_snapshots_of_what_it_read(model):
    """A closed loop on either nonlinear plant model keeps the node positions at every
    ``snapshot_every``-th sample and the last: the plant's last ones end at the tip position the
    run read there, the rigid ones are the straight arm at the reference angles of those samples."""
    from dataclasses import replace

    from flexctl.dynamics.corotational import build_plant
    from flexctl.verification.harness import NODE_SNAPSHOTS, run_verification

    spec, _, ctrl, ref = _short_lqg_run()
    plant = build_plant(spec.arm, model)
    m = spec.measurements
    r = run_verification(ctrl, plant, ref, plant="nonlinear", torque_limit=spec.torque_limit, noise_std=m.noise_std,
                         seed=m.seed, requirements=spec.requirements,
                         settings=replace(spec.verification, max_step=5e-4, step_check=False))
    every = max(1, ref.n // NODE_SNAPSHOTS)
    assert r.t.size == ref.n and not r.diverged
    np.testing.assert_array_equal(r.node_sample, np.r_[np.arange(0, ref.n - 1, every), ref.n - 1])
    assert r.nodes.shape == r.nodes_rigid.shape == (r.node_sample.size, 2, spec.arm.elements_per_link + 1, 2)
    np.testing.assert_array_equal(r.nodes[-1, 1, -1], r.tip_xy[-1])
    for i in (0, r.node_sample.size // 2, -1):
        k = r.node_sample[i]
        rigid = plant.node_positions(plant.configuration(float(ref.q[k, 0]), float(ref.q[k, 1])))
        np.testing.assert_array_equal(r.nodes_rigid[i], rigid)
    assert np.abs(r.nodes[-1] - r.nodes_rigid[-1]).max() > 0.0         # the plant's nodes are its own
