"""Proof in the loop: the generated C controller, compiled by the system C compiler and loaded with
ctypes, flies the design's maneuver on the full 404-state linear plant; its applied torques match the
Python controller's at every sample (LTI: 1e-12 N m; MPC: 1e-7 N m against the Python MPC, whose QP
solver, daqp, is the one the generated C calls)."""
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


def _compiled(spec, ctrl, red, tmp_path):
    from flexctl.export import c_prefix, export_design
    from flexctl.export.cbuild import CController, compile_shared, module_sources

    files = export_design(spec, "c", tmp_path, ctrl, red, replay_check=False)
    lib = compile_shared(module_sources(files), tmp_path / "controller.so")
    rows = ctrl.factory.problem.N if ctrl.kind == "mpc" else 1
    return CController(lib, c_prefix(spec), len(ctrl.measurements), rows)


def _both_loops(spec, ctrl, python_ctrl, red, tmp_path):
    from flexctl.export.inloop import c_loop, loop_setup, python_loop

    cc = _compiled(spec, ctrl, red, tmp_path)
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


def _needed_libraries(lib):
    import subprocess

    out = subprocess.run(["readelf", "-d", str(lib)], capture_output=True, text=True, check=True).stdout
    return sorted(line.split("[")[1].split("]")[0] for line in out.splitlines() if "(NEEDED)" in line)


def test_mpc_c_matches_python_with_the_same_qp_solver_to_1e7_every_sample(mpc, tmp_path):
    from flexctl.export import CODEGEN_SOLVER
    from flexctl.export._systems import codegen_controller

    spec, red, ctrl = mpc
    assert ctrl.factory.solver == CODEGEN_SOLVER == "daqp" and codegen_controller(ctrl) is ctrl
    rec, out = _both_loops(spec, ctrl, ctrl, red, tmp_path)
    stats = rec.controller_stats
    assert stats["solver"] == "daqp" and stats["failures"] == 0
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-7
    assert np.max(np.abs(rec.u)) > 1e-3
    assert not np.any(out["flags"] & 12)           # no fallback: every QP solved in C too
    # daqp linked statically: the module needs the C library and libm only
    assert _needed_libraries(tmp_path / "controller.so") == ["libc.so.6", "libm.so.6"]


@pytest.mark.parametrize("kind", ["rigid", "input"])
def test_offset_free_mpc_c_with_its_steady_target_matches_python_to_1e7(mpc, tmp_path, kind):
    # the disturbance estimate's steady target (x_s = Tx d, u_s = Tu d) is part of the C step: with
    # a rigid-body torque disturbance x_s holds the static deflection of u_s (Tx != 0)
    from flexctl.pipeline import synthesize

    spec, red, _ = mpc
    est = dataclasses.replace(spec, controller_settings=spec.controller_settings.replace(
        offset_free=True, disturbance=kind, disturbance_noise=[1e-9]))
    ctrl = synthesize(est, red, CACHE)
    dm = ctrl.factory.disturbance
    assert dm.kind == kind and dm.nd == 2 and (np.abs(dm.Tx).max() > 1e-3) == (kind == "rigid")
    rec, out = _both_loops(est, ctrl, ctrl, red, tmp_path)
    assert rec.controller_stats["failures"] == 0 and not np.any(out["flags"] & 12)
    assert np.max(np.abs(out["tau"] - rec.tau)) <= 1e-7
    assert np.max(np.abs(rec.u)) > 1e-3


@pytest.mark.slow
def test_mpc_c_with_active_torque_bounds_matches_python_to_1e7(mpc, tmp_path):
    # limits below the feed-forward's peaks (0.225, 0.070 N m): the QP's bounds are active over parts
    # of the horizon (tighter ones, 0.14 / 0.05 N m, lose the arm)
    from flexctl.pipeline import synthesize

    spec, red, _ = mpc
    tight = dataclasses.replace(spec, torque_limit=(0.2, 0.06))
    ctrl = synthesize(tight, red, CACHE)
    rec, out = _both_loops(tight, ctrl, ctrl, red, tmp_path)
    assert rec.controller_stats["bound_active_steps"] > 50
    at_bound = np.abs(np.abs(out["tau"]) - np.asarray(tight.torque_limit)) < 1e-9
    assert np.count_nonzero(at_bound) > 10         # the total torque rides its bound: the bounds matter
    assert not np.any(out["flags"] & 12)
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
    from flexctl.export.cbuild import CFLAGS, build_args, c_compiler, module_sources

    spec, red, ctrl = lqg
    files = export_design(spec, "c", tmp_path, ctrl, red)
    p = c_prefix(spec)
    exe = tmp_path / "check"
    build = [c_compiler(), *CFLAGS, "-o", str(exe),
             *build_args([tmp_path / f"{p}_controller_check.c", *module_sources(files)])]
    subprocess.run(build, check=True, capture_output=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and "2001 samples" in res.stdout and "OK" in res.stdout, res.stdout
    # a controller that differs (one gain changed by 1e-9) fails the check
    src = (tmp_path / f"{p}_controller.c").read_text()
    i = src.index("K_D[")
    j = src.index("{", i) + 1
    k = src.index(",", j)
    value = float(src[j:k])
    (tmp_path / f"{p}_controller.c").write_text(src[:j] + repr(value * (1 + 1e-9) + 1e-9) + src[k:])
    subprocess.run(build, check=True, capture_output=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 1 and "FAIL" in res.stdout


def test_mpc_replay_check_program_built_with_the_wheels_daqp_passes(mpc, tmp_path):
    # the MPC's on-target check, built as its README says (daqp's headers and static library of the
    # casadi wheel): it replays the Python closed loop and exits 0 within 1e-7 N m
    import subprocess

    from flexctl.export import export_design
    from flexctl.export.cbuild import CFLAGS, c_compiler, daqp_library

    spec, red, ctrl = mpc
    files = {p.name: p for p in export_design(spec, "c", tmp_path, ctrl, red)}
    assert sorted(files) == ["mpc_README.md", "mpc_controller.c", "mpc_controller.h", "mpc_controller_check.c",
                             "mpc_qp.c", "mpc_qp.h"]
    inc, lib = daqp_library()
    exe = tmp_path / "check"
    subprocess.run([c_compiler(), *CFLAGS, f"-I{inc}", "-o", str(exe), str(files["mpc_controller_check.c"]),
                    str(files["mpc_controller.c"]), str(files["mpc_qp.c"]), str(lib), "-lm"],
                   check=True, capture_output=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0 and "401 samples" in res.stdout and "OK" in res.stdout, res.stdout
    worst = float(res.stdout.split("= ")[1].split(" N m")[0])
    assert worst <= 1e-7
