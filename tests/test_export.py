"""flexctl export: JSON / .mat bundles rebuild every system exactly, the CLI refuses what it cannot
export with one line and exit 2, and the generated C is exact C99 text of the controller data."""
import json
import math
import subprocess
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
LQG = ROOT / "designs" / "lqg.toml"


@pytest.fixture(scope="module")
def lqg():
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize

    spec = load_design(LQG)
    red = reduce_for(spec, CACHE)
    return spec, red, synthesize(spec, red, CACHE)


@pytest.fixture(scope="module")
def bundle(lqg, tmp_path_factory):
    from flexctl.export import export_design
    from flexctl.export.bundle import build_bundle

    spec, red, ctrl = lqg
    out = tmp_path_factory.mktemp("bundle")
    files = {p.suffix: p for fmt in ("json", "mat") for p in export_design(spec, fmt, out, ctrl, red)}
    return build_bundle(spec, ctrl), files


def _response(sys, w):
    return control.frequency_response(sys, w).complex


def test_bundle_holds_the_controller_run_by_the_harness_and_the_404_state_plant(lqg, bundle):
    spec, red, ctrl = lqg
    b, _ = bundle
    Kd = ctrl.discrete()
    for m in "ABCD":
        assert np.array_equal(b["controller"][m], np.asarray(getattr(Kd, m)))
    assert b["controller"]["Ts"] == spec.sample_time == 0.001
    assert b["controller"]["InputName"] == ["e_theta1", "e_alpha", "e_tip_deflection"]
    assert b["controller"]["InputUnit"] == ["rad", "rad", "m"]
    assert b["controller"]["OutputName"] == ["u_tau1", "u_tau2"]
    assert list(b["controller"]["TorqueLimit"]) == [1.0, 0.5]
    assert b["plant_c"]["A"].shape == (404, 404) and b["plant_c"]["Ts"] == 0.0
    assert b["design_model_c"]["A"].shape == (12, 12)
    n = int(round((spec.maneuver.duration + spec.maneuver.hold) / spec.sample_time)) + 1
    assert b["maneuver"]["tau_ff"].shape == (n, 2) and b["maneuver"]["r"].shape == (n, 3)
    import hashlib

    assert b["provenance"]["design_sha256"] == hashlib.sha256(LQG.read_bytes()).hexdigest()
    assert b["provenance"]["arm_sha256"] == hashlib.sha256((ROOT / "designs" / "seed_arm.toml").read_bytes()).hexdigest()


def test_discrete_plant_is_the_zoh_of_the_continuous_one(bundle):
    # independent of flexctl's block-wise ZOH: scipy's matrix exponential of the augmented matrix
    from scipy.linalg import expm

    b, _ = bundle
    for name in ("design_model", "plant"):
        c, d = b[f"{name}_c"], b[f"{name}_d"]
        n, m = c["B"].shape
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = c["A"], c["B"]
        E = expm(aug * d["Ts"])
        # relative to the largest entry (the 404-state plant's top modes reach 4e4 1/s in Ad)
        assert np.max(np.abs(d["A"] - E[:n, :n])) < 1e-10 * np.max(np.abs(E[:n, :n])), name
        assert np.max(np.abs(d["B"] - E[:n, n:])) < 1e-10 * np.max(np.abs(E[:n, n:])), name
        assert np.array_equal(d["C"], c["C"]) and np.array_equal(d["D"], c["D"])


def test_mat_round_trip_rebuilds_every_system_with_identical_matrices(bundle):
    from scipy.io import loadmat

    from flexctl.export.bundle import SYSTEMS, systems_from_mat

    b, files = bundle
    m = loadmat(str(files[".mat"]))
    for k in SYSTEMS:
        s = m[k][0, 0]
        for f in "ABCD":
            assert s[f].dtype == np.float64 and np.array_equal(s[f], b[k][f]), (k, f)
        assert float(s["Ts"][0, 0]) == b[k]["Ts"]
    sys = systems_from_mat(files[".mat"])
    assert list(sys["controller"].input_labels) == b["controller"]["InputName"]
    assert sys["plant_d"].dt == b["plant_d"]["Ts"] and sys["plant_c"].dt == 0
    assert np.array_equal(m["maneuver"][0, 0]["tau_ff"], b["maneuver"]["tau_ff"])


def test_json_loads_back_into_statespace_with_the_same_frequency_response(lqg, bundle):
    from flexctl.export.bundle import SYSTEMS, systems_from_json

    spec, red, ctrl = lqg
    b, files = bundle
    sys = systems_from_json(files[".json"])
    assert set(sys) == set(SYSTEMS)
    w = np.logspace(-1, np.log10(0.9 * np.pi / spec.sample_time), 40)      # rad/s, below Nyquist
    originals = {"controller": ctrl.discrete(), "design_model_c": red.system}
    for k, orig in originals.items():
        G0, G1 = _response(orig, w), _response(sys[k], w)
        assert np.max(np.abs(G1 - G0) / np.maximum(np.abs(G0), 1e-300)) < 1e-12, k
    # the JSON text itself: plain numbers, exact
    data = json.loads(files[".json"].read_text())
    assert np.array_equal(np.array(data["plant_c"]["A"]), b["plant_c"]["A"])


def test_json_writes_infinite_qp_bounds_as_null():
    from flexctl.export.bundle import bundle_json

    assert json.loads(bundle_json({"lba": np.array([1.5, -np.inf])})) == {"lba": [1.5, None]}


def test_c_number_literals_are_exact_and_identifiers_valid():
    from flexctl.export._ctext import c_identifier, c_number

    for x in (0.1, -1.0 / 3.0, 5e-324, 1.7976931348623157e308, 1e-5, 3.0):
        assert float(c_number(x)) == x
    assert c_number(math.inf) == "INFINITY" and c_number(-math.inf) == "-INFINITY"
    assert c_identifier("lqg") == "lqg"
    assert c_identifier("seed arm + 20 g") == "seed_arm___20_g"
    assert c_identifier("2dof") == "d2dof"


def test_generated_lti_module_is_warning_free_c99(lqg, tmp_path):
    from flexctl.export import export_design
    from flexctl.export.cbuild import c_compiler

    spec, red, ctrl = lqg
    files = export_design(spec, "c", tmp_path, ctrl, red)
    assert sorted(p.name for p in files) == ["lqg_controller.c", "lqg_controller.h", "lqg_controller_check.c"]
    cc = c_compiler()
    assert cc is not None, "tests need a C compiler (.ci/run installs gcc)"
    res = subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-c",
                          str(tmp_path / "lqg_controller.c"), "-o", str(tmp_path / "k.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "lqg_controller.c").read_text()
    assert "malloc" not in text and "#include <" not in text      # no library, no allocation


def _write_mpc_with(tmp_path, solver):
    text = (ROOT / "designs" / "mpc.toml").read_text()
    text = text.replace('solver = "daqp"', f'solver = "{solver}"').replace('plant = "seed_arm.toml"',
                                                                           f'plant = "{ROOT / "designs" / "seed_arm.toml"}"')
    p = tmp_path / "mpc_x.toml"
    p.write_text(text)
    return p


def test_cli_refuses_c_of_an_mpc_with_an_approximate_qp_solver(tmp_path, capsys):
    from flexctl.cli import main

    design = _write_mpc_with(tmp_path, "osqp")
    rc = main(["export", str(design), "--format", "c", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "mpc.solver" in err[0] and "'osqp'" in err[0] and "--format c" in err[0] and "'daqp'" in err[0]
    assert not (tmp_path / "out").exists()


def test_cli_refuses_c_of_an_mpc_with_the_sparse_formulation(tmp_path, capsys):
    # daqp needs the condensed QP's positive definite Hessian
    from flexctl.cli import main

    design = _write_mpc_with(tmp_path, "qrqp")
    design.write_text(design.read_text().replace('formulation = "condensed"', 'formulation = "sparse"'))
    rc = main(["export", str(design), "--format", "c", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "mpc.formulation" in err[0] and "'sparse'" in err[0] and "'condensed'" in err[0] and "daqp" in err[0]
    assert not (tmp_path / "out").exists()


def test_generated_mpc_module_calls_daqp_and_says_so(tmp_path):
    # the QP solve is CasADi's daqp wrapper: it includes daqp's header, calls the functions the build
    # notes name (setup and free of daqp's workspace in every solve) and never reads the initial guess
    from flexctl.design import load_design
    from flexctl.export import export_files
    from flexctl.export.c_mpc import DAQP_CALLS
    from flexctl.pipeline import reduce_for, synthesize

    spec = load_design(ROOT / "designs" / "mpc.toml")
    ctrl = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    files = export_files(spec, "c", ctrl, replay_check=False)
    assert sorted(files) == ["mpc_README.md", "mpc_controller.c", "mpc_controller.h", "mpc_qp.c", "mpc_qp.h"]
    qp = files["mpc_qp.c"].decode()
    assert "#include <daqp/api.h>" in qp
    for name in DAQP_CALLS:
        assert f"{name}(" in qp, name
    solve = qp[qp.index("int casadi_daqp_solve("):qp.index("return 0;", qp.index("int casadi_daqp_solve("))]
    assert "setup_daqp(" in solve and "free_daqp_workspace(" in solve and "x0" not in solve
    readme = files["mpc_README.md"].decode()
    for text in ("https://github.com/darnstrom/daqp", "MIT", "libdaqpstat.a", "malloc", "empty active set",
                 *DAQP_CALLS):
        assert text in readme, text
    for name in ("mpc_controller.c", "mpc_controller.h"):
        assert "calls the daqp C library" in files[name].decode() and "malloc" not in files[name].decode()


def test_cli_rejects_unknown_format_and_unwritable_out(tmp_path, capsys):
    from flexctl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["export", str(LQG), "--format", "xml"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc = main(["export", str(LQG), "--format", "json", "--out", str(blocker / "sub")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--out" in err[0]


def test_report_stage_ships_the_bundle_in_the_design_folder(lqg, tmp_path):
    import types

    from flexctl.export import export_files
    from flexctl.report.pipeline import DesignReport, write_design_report
    from flexctl.report.sections.export import run_export

    spec, red, ctrl = lqg

    class Ctx:                                   # what the stage reads of the pipeline's context
        results = {"synthesis": ctrl}

        def __init__(self):
            self.spec = spec
            self.models = CACHE

        def spec_key(self):
            return {}

        def cached(self, stage, inputs, compute, code):
            return compute()

    _, (sec,) = run_export(Ctx())
    assert sec.key == "export" and sec.status == "ok" and sec.metrics["refused"] == {}
    rep = DesignReport(types.SimpleNamespace(name="lqg", spec=spec, arm=spec.arm), (sec,), "pass", "", {})
    folder = write_design_report(rep, tmp_path)
    assert sorted(sec.files) == ["export/lqg.json", "export/lqg.mat", "export/lqg_controller.c",
                                 "export/lqg_controller.h", "export/lqg_controller_check.c"]
    for name, data in sec.files.items():
        assert (folder / name).read_bytes() == data
    # the same files as flexctl export writes (the .mat too: no creation time in its header)
    assert sec.files["export/lqg.mat"] == export_files(spec, "mat", ctrl)["lqg.mat"]
    assert (folder / "export" / "lqg.json").stat().st_size > 1e6          # the 404-state plant is in it
    assert '<a href="export/lqg_controller.c">' in (folder / "index.html").read_text()     # linked


def test_mpc_bundle_holds_its_linear_equivalent_and_qp_data():
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.export.bundle import build_bundle

    spec = load_design(ROOT / "designs" / "mpc.toml")
    ctrl = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    b = build_bundle(spec, ctrl)
    lin = ctrl.factory.linear_equivalent
    assert b["controller"]["form"] == "mpc_linear_equivalent" and b["controller"]["Ts"] == 0.005
    for m in "ABCD":
        assert np.array_equal(b["controller"][m], np.asarray(getattr(lin, m)))
    q = b["mpc"]
    N, nx, nu = 40, q["Ad"].shape[0], 2
    assert q["N"] == N and q["qp_H"].shape == (N * nu, N * nu) and np.allclose(q["qp_H"], q["qp_H"].T)
    assert np.all(np.linalg.eigvalsh(q["qp_H"]) > 0)            # condensed: strictly convex
    assert q["qp_Gz"].shape == (N * nu, nx + nu + N * nx)
    assert q["M"].shape == (nx + q["nd"], 3) and q["K_lqr"].shape == (nu, nx + nu)


def _small_qrqp():
    from flexctl.synthesis.mpc_qp import MPCProblem, build_qp

    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.005], [0.1]])
    p = MPCProblem(A, B, np.eye(2), np.eye(2), 0.01 * np.eye(1), np.zeros((1, 1)), N=8)
    return build_qp(p, "condensed", "qrqp")


def test_qrqp_answer_outside_its_tolerances_is_solved_again_then_a_failure():
    # a design verified with qrqp exports to the daqp C because qrqp's answers are exact: a
    # "successful" one outside the check's tolerances is rejected, solved again cold, then cold with
    # the cost scaled by RETRY_COST_SCALE, then reported as failed
    from flexctl.synthesis.mpc_qp import QRQP_CHECK_FACTOR, RETRY_COST_SCALE

    qp = _small_qrqp()
    d = qp.data()
    assert d.check_tolerances == (QRQP_CHECK_FACTOR * 1e-8, QRQP_CHECK_FACTOR * 1e-6)
    assert d.retry_cost_scale == RETRY_COST_SCALE == 2.0 ** -7
    x0 = np.array([1.0, 0.0])
    good = qp.solve(x0, np.zeros(1), -0.5, 0.5, warm_start=False)
    assert good.success and np.max(np.abs(good.u)) == pytest.approx(0.5)     # the bound is active
    real, calls = qp._evaluate, []

    def outside():                    # qrqp's answer 5e-5 N m past the active bound, "success"
        calls.append({k: v.copy() for k, v in qp._in.items()})     # the conic's inputs of this attempt
        real()
        qp._out["x"] *= 1.0 + 1e-4

    qp._evaluate = outside
    bad = qp.solve(x0, np.zeros(1), -0.5, 0.5, warm_start=False)
    assert not bad.success and bad.status.endswith("outside tolerances") and len(calls) == 2
    assert not calls[0]["x0"].any() and not calls[0]["lam_x0"].any()              # the cold start
    np.testing.assert_array_equal(calls[1]["h"], RETRY_COST_SCALE * calls[0]["h"])
    np.testing.assert_array_equal(calls[1]["g"], RETRY_COST_SCALE * calls[0]["g"])
    qp._evaluate = real
    qp.solve(x0, np.zeros(1), -0.5, 0.5)                          # a warm start for the next solve
    qp._evaluate, calls[:] = outside, []
    assert not qp.solve(x0, np.zeros(1), -0.5, 0.5).success and len(calls) == 3
    assert calls[0]["x0"].any() and not calls[1]["x0"].any() and not calls[2]["x0"].any()
    np.testing.assert_array_equal(calls[1]["h"], calls[0]["h"])
    np.testing.assert_array_equal(calls[2]["h"], RETRY_COST_SCALE * calls[0]["h"])
    # daqp (the exported C's solver) finds the same optimum as the accepted qrqp answer
    from flexctl.synthesis.mpc_qp import build_qp

    ref = build_qp(qp.problem, "condensed", "daqp").solve(x0, np.zeros(1), -0.5, 0.5, warm_start=False)
    assert np.max(np.abs(ref.u - good.u)) <= 1e-9
