"""Proof in the loop: the generated C controller, compiled by the system C compiler and loaded with
ctypes, flies the design's maneuver on the full 404-state linear plant; its applied torques match the
Python controller's at every sample (LTI: 1e-12 N m; MPC: 1e-7 N m against the Python MPC with the
same QP solver and options)."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


def _design(name):
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize

    spec = load_design(ROOT / "designs" / name)
    red = reduce_for(spec, CACHE)
    return spec, red, synthesize(spec, red, CACHE)


def _compiled(spec, ctrl, red, tmp_path, flags=()):
    from flexctl.export import c_prefix, export_design
    from flexctl.export.cbuild import CController, compile_shared, module_sources

    files = export_design(spec, "c", tmp_path, ctrl, red, replay_check=False)
    lib = compile_shared(module_sources(files), tmp_path / "controller.so", flags)
    rows = ctrl.factory.problem.N if ctrl.kind == "mpc" else 1
    return CController(lib, c_prefix(spec), len(ctrl.measurements), rows)


def _both_loops(spec, ctrl, python_ctrl, red, tmp_path, flags=()):
    from flexctl.export.inloop import c_loop, loop_setup, python_loop

    cc = _compiled(spec, ctrl, red, tmp_path, flags)
    setup = loop_setup(spec, ctrl)
    rec = python_loop(setup, python_ctrl)
    out = c_loop(setup, cc)
    assert not rec.diverged and rec.tau.shape == out["tau"].shape == (setup.ref.n, 2)
    # the C loop read the same plant outputs (closed loop, not a replay)
    mi = setup.measured
    assert np.max(np.abs(out["y"] - (rec.y[:, mi] + setup.noise))) < 1e-9
    return rec, out


@pytest.fixture(scope="module")
def lqg():
    return _design("lqg.toml")


def test_lqg_c_matches_python_to_1e12_every_sample(lqg, tmp_path):
    spec, red, ctrl = lqg
    rec, out = _both_loops(spec, ctrl, ctrl, red, tmp_path)
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-12
    assert np.max(np.abs(rec.u)) > 1e-3          # the feedback acts: the comparison is not of zeros
    sat = rec.saturated[:, 0] | (rec.saturated[:, 1] << 1)
    assert np.array_equal(out["flags"], sat)


def test_lqg_c_saturates_the_total_torque_as_the_harness(lqg, tmp_path):
    # a limit the feed-forward alone exceeds: the clamp of tau_ff + u is exercised on both joints
    spec, red, ctrl = lqg
    tight = dataclasses.replace(spec, torque_limit=(0.12, 0.04))
    rec, out = _both_loops(tight, ctrl, ctrl, red, tmp_path)
    assert rec.saturated[:, 0].any() and rec.saturated[:, 1].any()
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-12
    assert np.max(np.abs(out["tau"]), axis=0).tolist() == [0.12, 0.04]


def test_prefilter_c_matches_python_to_1e12_every_sample(lqg, tmp_path):
    # the H-infinity runtime (quasi-static prefilter e = r + C_ff tau_ff - y) around a known stable
    # controller (the LQG's): the prefilter's C path, fast; the shipped H-infinity design is the slow test
    from flexctl.pipeline import modal_for
    from flexctl.synthesis.controller import Controller
    from flexctl.synthesis.hinf import HinfFactory, quasi_static_compliance

    spec, red, lqg_ctrl = lqg
    C_ff = quasi_static_compliance(modal_for(spec.arm, CACHE), lqg_ctrl.measurements)
    assert np.max(np.abs(C_ff)) > 1e-4
    ctrl = Controller(kind="hinf", dt=lqg_ctrl.dt, measurements=lqg_ctrl.measurements,
                      design_model=lqg_ctrl.design_model, factory=HinfFactory(lqg_ctrl.lti, lqg_ctrl.dt, C_ff))
    rec, out = _both_loops(spec, ctrl, ctrl, red, tmp_path)
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-12
    # the prefilter changes the torques: the C really applies it
    plain, _ = _both_loops(spec, lqg_ctrl, lqg_ctrl, red, tmp_path / "plain")
    assert np.max(np.abs(plain.tau - rec.tau)) > 1e-4


@pytest.fixture(scope="module")
def mpc():
    return _design("mpc.toml")


def _mpc_flags():
    from flexctl.export.cbuild import MPC_FAST_FLAGS

    return {"strict": (), "fast": MPC_FAST_FLAGS}


@pytest.mark.parametrize("build", ["strict", "fast"])
def test_mpc_c_matches_python_with_the_same_qp_solver_to_1e7_every_sample(mpc, tmp_path, build):
    # strict: CFLAGS (IEEE order); fast: the deployment build with reassociated sums (MPC_FAST_FLAGS)
    from flexctl.export import CODEGEN_SOLVER
    from flexctl.export._systems import codegen_controller

    spec, red, ctrl = mpc
    ref_ctrl = codegen_controller(ctrl)
    assert ref_ctrl.factory.solver == CODEGEN_SOLVER and ctrl.factory.solver == "daqp"
    rec, out = _both_loops(spec, ctrl, ref_ctrl, red, tmp_path, _mpc_flags()[build])
    stats = rec.controller_stats
    assert stats["solver"] == CODEGEN_SOLVER and stats["failures"] == 0
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-7
    assert np.max(np.abs(rec.u)) > 1e-3
    assert not np.any(out["flags"] & 12)           # no fallback: every QP solved in C too


@pytest.mark.slow
@pytest.mark.parametrize("build", ["strict", "fast"])
def test_mpc_c_with_active_torque_bounds_matches_python_to_1e7(mpc, tmp_path, build):
    # limits below the feed-forward's peaks (0.225, 0.070 N m): the QP's bounds are active over parts
    # of the horizon (tighter ones, 0.14 / 0.05 N m, lose the arm)
    from flexctl.export._systems import codegen_controller
    from flexctl.pipeline import synthesize

    spec, red, _ = mpc
    tight = dataclasses.replace(spec, torque_limit=(0.2, 0.06))
    ctrl = synthesize(tight, red, CACHE)
    rec, out = _both_loops(tight, ctrl, codegen_controller(ctrl), red, tmp_path, _mpc_flags()[build])
    assert rec.controller_stats["bound_active_steps"] > 50
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-7


@pytest.mark.slow
def test_hinf_design_c_matches_python_to_1e12_every_sample(tmp_path):
    spec, red, ctrl = _design("hinf.toml")
    assert ctrl.factory is not None and ctrl.info["feedforward_prefilter"] == "quasi_static"
    rec, out = _both_loops(spec, ctrl, ctrl, red, tmp_path)
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-12


def test_generated_replay_check_program_passes_on_this_machine(lqg, tmp_path):
    # the on-target check shipped with the module: built and run as a program, it exits 0
    import subprocess

    from flexctl.export import c_prefix, export_design
    from flexctl.export.cbuild import CFLAGS, c_compiler, module_sources

    spec, red, ctrl = lqg
    files = export_design(spec, "c", tmp_path, ctrl, red)
    p = c_prefix(spec)
    exe = tmp_path / "check"
    subprocess.run([c_compiler(), *CFLAGS, "-o", str(exe), str(tmp_path / f"{p}_controller_check.c"),
                    *map(str, module_sources(files)), "-lm"], check=True, capture_output=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and "2001 samples" in res.stdout and "OK" in res.stdout, res.stdout
    # a controller that differs (one gain changed by 1e-9) fails the check
    src = (tmp_path / f"{p}_controller.c").read_text()
    i = src.index("K_D[")
    j = src.index("{", i) + 1
    k = src.index(",", j)
    value = float(src[j:k])
    (tmp_path / f"{p}_controller.c").write_text(src[:j] + repr(value * (1 + 1e-9) + 1e-9) + src[k:])
    subprocess.run([c_compiler(), *CFLAGS, "-o", str(exe), str(tmp_path / f"{p}_controller_check.c"),
                    *map(str, module_sources(files)), "-lm"], check=True, capture_output=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 1 and "FAIL" in res.stdout


@pytest.mark.slow
def test_mpc_c_of_the_sparse_formulation_matches_python_to_1e7(mpc, tmp_path):
    # states as QP variables, the initial state pinned by equal bounds (the C's IZ0 path)
    from flexctl.pipeline import synthesize

    spec, red, _ = mpc
    settings = spec.controller_settings.replace(formulation="sparse", solver="qrqp")
    sparse = dataclasses.replace(spec, controller_settings=settings)
    ctrl = synthesize(sparse, red, CACHE)
    assert ctrl.factory().qp.data().iz0 is not None
    rec, out = _both_loops(sparse, ctrl, ctrl, red, tmp_path)
    assert rec.controller_stats["failures"] == 0
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-7


@pytest.mark.slow
def test_mpc_c_warm_start_does_not_change_the_torques_with_active_bounds(mpc, tmp_path):
    # the QP is strictly convex: its unique optimum does not depend on the start; the warm start only
    # shortens the active-set search (the bounds are active over parts of the horizon here); qrqp's
    # answers outside its tolerances are rejected and solved again, so both reach the optimum the
    # design's own solver (daqp, a different active-set method) finds
    from flexctl.export._systems import codegen_controller
    from flexctl.export.inloop import c_loop, loop_setup, python_loop
    from flexctl.pipeline import synthesize

    spec, red, _ = mpc
    tight = dataclasses.replace(spec, torque_limit=(0.2, 0.06))
    design = synthesize(tight, red, CACHE)
    assert design.factory.solver == "daqp"
    ctrl = codegen_controller(design)
    cold = codegen_controller(ctrl, warm_start=False)
    assert ctrl.factory.warm_start and not cold.factory.warm_start
    setup = loop_setup(tight, ctrl)
    (tmp_path / "warm").mkdir()
    (tmp_path / "cold").mkdir()
    warm_out = c_loop(setup, _compiled(tight, ctrl, red, tmp_path / "warm"))
    cold_out = c_loop(setup, _compiled(tight, cold, red, tmp_path / "cold"))
    at_bound = np.abs(np.abs(warm_out["tau"]) - np.asarray(tight.torque_limit)) < 1e-9
    assert np.count_nonzero(at_bound) > 10         # the total torque rides its bound: the bounds matter
    assert not np.any((warm_out["flags"] | cold_out["flags"]) & 12)
    assert np.max(np.abs(warm_out["tau"] - cold_out["tau"])) <= 1e-9
    assert np.max(np.abs(warm_out["tau"] - python_loop(setup, design).tau)) <= 1e-7
