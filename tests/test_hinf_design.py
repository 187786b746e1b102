"""The arm's H-infinity design: [hinf] table, generalized plant, measured W3, default design file."""
import dataclasses
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.design import design_from_mapping, load_design
from flexctl.pipeline import modal_for, reduce_for
from flexctl.exceptions import DesignError
from flexctl.plant import full_plant
from flexctl.synthesis.hinf import SCHEMA, design_generalized_plant, measured_w3
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
HINF = ROOT / "designs" / "hinf.toml"
#: the shipped H-infinity designs: W3 on the output multiplicative error (the default) and on the additive error
SHIPPED = ("hinf.toml", "hinf_additive.toml")
OUTS = ("theta1", "theta2", "tip_deflection")


def settings(**over):
    s = {k: f.default for k, f in SCHEMA.items()}
    s.update(over)
    return s


def mapping(**hinf):
    return {"design": {"name": "t", "plant": "seed_arm.toml", "controller": "hinf"}, "hinf": hinf}


def test_schema_rejects_bad_values():
    with pytest.raises(DesignError, match="hinf.solver"):
        design_from_mapping(mapping(solver="MOSEK"), file="x.toml", base=ROOT / "designs")
    with pytest.raises(DesignError, match="hinf.bogus"):
        design_from_mapping(mapping(bogus=1), file="x.toml", base=ROOT / "designs")
    with pytest.raises(DesignError, match="hinf.w1_dc_gain"):          # 2 values for the 3 measured outputs
        design_from_mapping(mapping(w1_dc_gain=[1.0, 2.0]), file="x.toml", base=ROOT / "designs")
    G = full_plant(modal_for(load_design(HINF).arm, CACHE), OUTS, modes=range(6))
    with pytest.raises(DesignError, match="hinf.w1_dc_gain"):
        design_generalized_plant(G, OUTS, settings(w1_dc_gain=(1.0, 2.0)), file="x.toml")


def test_default_design_file_loads():
    spec = load_design(HINF)
    assert spec.controller == "hinf"
    assert set(spec.controller_settings) == set(SCHEMA)


def test_generalized_plant_dimensions_and_scaling(seed_modal):
    G = full_plant(seed_modal, OUTS, modes=range(6))
    hd = design_generalized_plant(G, OUTS, settings(w3="none"))
    # 12 plant states + W1 (two dynamic, one static) + W2 (two)
    assert hd.plant.nstates == 12 + 2 + 2
    assert (hd.nmeas, hd.ncon) == (3, 2)
    assert hd.plant.ninputs == 3 + 2 + 2 and hd.plant.noutputs == 3 + 2 + 3
    assert np.allclose(np.asarray(hd.design_model.C) * hd.output_scale[:, None], np.asarray(G.C))


def test_measured_w3_bounds_the_multiplicative_error(seed_modal):
    from flexctl.plant import frequency_response as modal_response
    from flexctl.synthesis.weights import frequency_response, multiplicative_error

    G = full_plant(seed_modal, OUTS, modes=range(6))
    scale = np.full(3, 1e-3)
    fit = measured_w3(seed_modal, G, OUTS, scale, from_hz=45.0, to_hz=500.0, n_freq=800)
    assert np.all(fit.bound >= 1.1 * fit.error * (1 - 1e-12))
    # the error curve is the full-vs-reduced one, recomputed here at a truncated-mode resonance
    f0 = seed_modal.frequencies_hz[6]                     # first discarded mode (~66.7 Hz)
    Gf = modal_response(seed_modal, np.array([f0]), OUTS)
    Gr = frequency_response(G, np.array([2 * np.pi * f0]))
    e0 = multiplicative_error(Gf, Gr)[0]
    assert e0 > 10.0                                      # lightly damped truncated mode: a sharp peak
    assert abs(fit.system(2j * np.pi * f0)) >= 1.1 * e0 * 0.99


def test_rigid_shift_moves_only_the_double_integrators(seed_modal):
    G = full_plant(seed_modal, OUTS, modes=range(6))
    hd = design_generalized_plant(G, OUTS, settings(w3="none", rigid_shift=0.5))
    ev = np.sort_complex(np.linalg.eigvals(np.asarray(hd.design_model.A)))
    assert np.sum(np.isclose(ev, -0.5, atol=1e-6)) == 4
    ev0 = np.linalg.eigvals(np.asarray(G.A))
    flex = np.sort_complex(ev0[np.abs(ev0) > 1e-9])
    assert np.allclose(np.sort_complex(ev[~np.isclose(ev, -0.5, atol=1e-6)]), flex)


@pytest.fixture(scope="module", params=SHIPPED)
def default_design(request):
    from flexctl.pipeline import synthesize

    spec = load_design(ROOT / "designs" / request.param)
    red = reduce_for(spec, CACHE)
    return spec, red, synthesize(spec, red, CACHE)


@pytest.mark.slow
def test_default_design_is_stable_on_the_full_plant(default_design):
    from flexctl.verification import closed_loop_modes

    spec, red, ctrl = default_design
    info = ctrl.info
    assert ctrl.kind == "hinf" and ctrl.factory.linear_equivalent.nstates == info["generalized_plant_states"]
    assert info["gamma"] <= info["gamma_design"] * (1 + 1e-6)
    for key in ("gamma_lmi", "solve_time_s", "cond_X", "cond_Y", "cond_I_minus_XY", "order", "w3T_hinf"):
        assert np.isfinite(info[key])
    assert np.all(np.asarray(info["w3_curve"]["bound"]) >= np.asarray(info["w3_curve"]["error"]))
    # the sampled-data loop (Tustin controller, ZOH plant at dt) with the FULL 404-state plant
    # (the feedback loop is the factory's linear equivalent: the feed-forward prefilter is outside it)
    lin = dataclasses.replace(ctrl, lti=ctrl.factory.linear_equivalent, factory=None)
    modes = closed_loop_modes(lin, full_plant(modal_for(spec.arm, CACHE), ctrl.measurements))
    assert np.max(np.abs(modes.z)) < 1.0
    assert np.min(modes.damping) > spec.requirements.min_damping


@pytest.mark.slow
def test_default_design_gamma_matches_riccati(default_design):
    """SB10AD on the same generalized plant, Osborne-balanced first (the transfer function is
    unchanged; on the raw coordinates its X-Riccati rcond is ~5e-14 and its reported gamma is not
    the norm its controller achieves)."""
    from flexctl.lti.norms import hinf_norm
    from flexctl.synthesis.hinf_scaling import balanced_system

    spec, red, ctrl = default_design
    pytest.importorskip("slycot")
    hd = design_generalized_plant(red.system, spec.measurements.outputs, spec.controller_settings,
                                  modal=modal_for(spec.arm, CACHE), kept=red.kept_modes)
    Pb = balanced_system(hd.plant)
    _, cl, gam, _ = control.hinfsyn(Pb, hd.nmeas, hd.ncon)
    assert hinf_norm(cl)[0] == pytest.approx(gam, rel=1e-3)      # the Riccati controller achieves it
    assert abs(ctrl.info["gamma_lmi"] - gam) / gam < 0.02
    assert abs(ctrl.info["gamma"] - gam) / gam < 0.02


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["reduced", "linear", "nonlinear"])
def test_default_design_on_every_plant(default_design, plant, golden_designs):
    """Every requirement on the reduced, full linear and nonlinear plants, except one: on the exact
    nonlinear plant the output-multiplicative design (hinf.toml) leaves 0.494 mm of residual
    vibration against the 0.5 mm limit, a pass by less than the step check's estimated error, and
    fails that requirement alone (not verified at the verification's step).  The harness's 'reduced'
    plant is the design model itself: the six modes plus the truncated modes' static compliance
    ([reduction] static_correction), read on the held torque (ignoring the feedthrough in the
    eigen-analysis once made the additive design look unstable, |z| = 1.0006, while its simulation
    was not)."""
    from flexctl.verification import verify

    spec, red, ctrl = default_design
    if plant == "nonlinear":
        # the exact plant's run (with its step check) is the design's golden entry, recomputed by
        # tests/test_golden.py: not run a second time here
        res = golden_designs[Path(spec.file).name]["nonlinear"]
    else:
        res = verify(spec, ctrl, plant, reduced=red, modal=modal_for(spec.arm, CACHE)).summary()
    failed = [c for c in res["checks"] if not c["passed"]]
    if spec.name == "hinf" and plant == "nonlinear":
        assert [c["name"] for c in failed] == ["residual_vibration_mm"]
        check = failed[0]
        assert 0.49e-3 < res["metrics"]["residual_vibration_m"] < 0.5e-3
        assert 0.5 - check["value"] < check["step_error"] < 0.1 and "not verified" in check["note"]
        assert res["step_check"]["within_step_error"] == ["residual_vibration_mm"]
        return
    assert res["passed"] and not failed, failed
    assert res["metrics"]["residual_vibration_m"] < 0.5e-3
    if plant == "reduced":
        assert spec.reduction.static_correction and red.static_correction is not None
        assert not spec.controller_settings["static_correction"]      # not added twice
        assert res["metrics"]["closed_loop"]["stable"]


@pytest.mark.slow
def test_default_design_without_the_prefilter_fights_the_feedforward(default_design):
    """The same loop fed r - y (no quasi-static prefilter): residual vibration > 5 mm (0.29 mm with it)."""
    from flexctl.synthesis.hinf import hinf_controller
    from flexctl.verification import verify

    spec, red, ctrl = default_design
    plain = hinf_controller(ctrl.factory.linear_equivalent, spec, ctrl.design_model,
                            {**ctrl.settings, "feedforward_prefilter": "none"}, ctrl.info, modal_for(spec.arm, CACHE))
    assert plain.lti is not None
    res = verify(spec, plain, "linear", reduced=red, modal=modal_for(spec.arm, CACHE))
    assert res.metrics["residual_vibration_m"] > 5e-3


@pytest.mark.slow
def test_additive_certificate_of_an_unstable_controller():
    """designs/hinf_robust_start.toml with a 0.1 mm unit of tip error, disturbance_gain 4.261e-4 N m and
    w3_scale 2.995 has a controller
    with an unstable pole pair near its first flexible mode (~8.2 Hz) that stabilizes the design model:
    ``K S = K (I + G K)^-1`` is stable, and its certificate ``||W3 K S||`` is computed (a realization of K
    in series with S would carry K's unstable poles and have no H-infinity norm); cross-checked on a
    dense grid of the frequency response of K times S."""
    from flexctl.pipeline import synthesize
    from flexctl.synthesis.weights import frequency_response

    start = load_design(ROOT / "designs" / "hinf_robust_start.toml")
    spec = dataclasses.replace(start, controller_settings=start.controller_settings.replace(
        output_scale=(3e-3, 3e-3, 1e-4), disturbance_gain=(4.261e-4,), w3_scale=2.995))
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    K = ctrl.factory.linear_equivalent
    pk = np.linalg.eigvals(np.asarray(K.A))
    unstable = pk[pk.real > 0]
    assert unstable.size == 2 and np.abs(unstable.imag / (2 * np.pi)) == pytest.approx([8.2, 8.2], abs=0.1)
    info = ctrl.info
    assert info["certificate"] == "||W3 K S||" and info["w3T_hinf"] is not None
    hd = design_generalized_plant(red.system, spec.measurements.outputs, spec.controller_settings,
                                  modal=modal_for(spec.arm, CACHE), kept=red.kept_modes)
    Ks = control.ss(K.A, np.asarray(K.B) * hd.output_scale[None, :], K.C, np.asarray(K.D) * hd.output_scale[None, :])
    S = control.feedback(control.ss([], [], [], np.eye(3)), hd.design_model * Ks)
    w = np.geomspace(2 * np.pi * hd.w3_fit.w[0] / (2 * np.pi), hd.w3_fit.w[-1], 4000)
    Mw = np.moveaxis(frequency_response(Ks * S, w), -1, 0)
    grid = np.max(np.abs(frequency_response(hd.w3_fit.system, w))[0, 0] * np.linalg.svd(Mw, compute_uv=False)[:, 0])
    assert grid <= info["w3T_hinf"] * (1 + 1e-6) and grid >= 0.95 * info["w3T_hinf"]
    assert info["w3T_hinf"] < 1.0 and info["robust_stability_certified"] is True


@pytest.mark.slow
def test_default_design_certifies_robust_stability_with_the_measured_w3(default_design):
    """W3 = the measured error bound is imposed and the small-gain certificate holds: ||W3 T||_inf < 1
    for the output multiplicative error Delta (hinf.toml, W3 on the three outputs), ||W3 K S||_inf < 1
    for the additive error E = G_full - G_red (hinf_additive.toml, W3 on the two torques; Delta T = E K S)."""
    from flexctl.synthesis.weights import frequency_response

    spec, red, ctrl = default_design
    info, s = ctrl.info, spec.controller_settings
    additive = s["uncertainty"] == "additive"
    assert s["w3"] == "measured" and s["w3_shape"] == "plateau"
    assert s["uncertainty"] == ("additive" if spec.name == "hinf_additive" else "output")
    assert info["robust_stability_certified"] is True
    assert info["certificate"] == ("||W3 K S||" if additive else "||W3 T||")
    assert info["w3T_hinf"] < 1.0 and info["error_T_outside"] < 1.0
    curve = info["w3_curve"]
    assert np.all(np.asarray(curve["bound"]) >= 1.1 * np.asarray(curve["error"]) * (1 - 1e-9))
    # the grid has the first truncated mode (66.7 Hz) on it, where the error peaks (additive: 4.1e4 scaled
    # units per N m; output multiplicative: 96)
    hd = design_generalized_plant(red.system, spec.measurements.outputs, s, modal=modal_for(spec.arm, CACHE),
                                  kept=red.kept_modes)
    # G, W1 (2 dynamic), W2 (first order), 4th-order W3 on 2 torques or on 3 outputs
    assert hd.plant.nstates == 12 + 2 + 2 + (2 if additive else 3) * 4
    f6 = modal_for(spec.arm, CACHE).frequencies_hz[6]
    i6 = int(np.argmin(np.abs(hd.w3_fit.w - 2 * np.pi * f6)))
    assert hd.w3_fit.w[i6] == pytest.approx(2 * np.pi * f6) and hd.w3_fit.error[i6] > (1e4 if additive else 50.0)
    assert hd.w3_fit.bound[i6] >= 1.1 * hd.w3_fit.error[i6] * (1 - 1e-9)
    # ||W3 K S|| cross-checked on a dense grid (Hamiltonian value >= grid max, and close to it)
    K = ctrl.factory.linear_equivalent
    Ks = control.ss(K.A, np.asarray(K.B) * hd.output_scale[None, :], K.C, np.asarray(K.D) * hd.output_scale[None, :])
    L = hd.design_model * Ks
    S = control.feedback(control.ss([], [], [], np.eye(3)), L)
    M = Ks * S if additive else L * S                     # K S, or T = L S
    w = np.geomspace(2 * np.pi * 1.0, 2 * np.pi * 2000.0, 4000)
    Mw = np.moveaxis(frequency_response(M, w), -1, 0)
    grid = np.max(np.abs(frequency_response(hd.w3_fit.system, w))[0, 0] * np.linalg.svd(Mw, compute_uv=False)[:, 0])
    assert grid <= info["w3T_hinf"] * (1 + 1e-6) and grid >= 0.95 * info["w3T_hinf"]
    # the design W3 is the fitted bound itself (w3_scale = 1): gamma bounds ||W3 K S|| too
    assert info["w3T_hinf"] <= info["gamma"] * (1 + 1e-6)


def test_static_correction_is_not_added_twice():
    from flexctl.pipeline import synthesize

    spec = load_design(HINF)
    on = dataclasses.replace(spec, controller_settings=spec.controller_settings.replace(static_correction=True))
    with pytest.raises(DesignError, match="already"):
        synthesize(on, reduce_for(spec, CACHE), CACHE)


def test_static_residual_is_the_low_frequency_truncation_error(seed_modal):
    from flexctl.plant import frequency_response as modal_response
    from flexctl.synthesis.hinf import static_residual

    f = np.array([0.05])                                   # Hz, far below the 66.7 Hz first discarded mode
    E = (modal_response(seed_modal, f, OUTS) - modal_response(seed_modal, f, OUTS, modes=range(6)))[:, :, 0]
    R = static_residual(seed_modal, OUTS, range(6))
    assert np.allclose(E.real, R, rtol=1e-5, atol=1e-12)
    assert np.max(np.abs(E.imag)) < 1e-4 * np.max(np.abs(R))
    # it is large for the joint angles of this very flexible arm (a quarter of theta1's compliance)
    assert R[0, 0] > 0.2 * static_residual(seed_modal, OUTS, range(2))[0, 0]


def test_quasi_static_compliance_is_the_flexible_static_response(seed_modal):
    from flexctl.plant import frequency_response as modal_response
    from flexctl.synthesis.hinf import quasi_static_compliance

    f = np.array([0.05])                                   # Hz, far below the 8.2 Hz first vibration mode
    E = (modal_response(seed_modal, f, OUTS) - modal_response(seed_modal, f, OUTS, modes=range(2)))[:, :, 0]
    C = quasi_static_compliance(seed_modal, OUTS)
    assert C.shape == (3, 2)
    assert np.allclose(E.real, C, rtol=1e-3, atol=1e-12)


def test_feedforward_prefilter_runtime_feeds_back_the_deviation_from_the_quasi_static_shape():
    from flexctl.synthesis.controller import LTIRuntime, discretize_controller
    from flexctl.synthesis.hinf import HinfFactory

    rng = np.random.default_rng(0)
    K = control.rss(4, 2, 3, strictly_proper=True)
    C_ff = rng.standard_normal((3, 2))
    fac = HinfFactory(K, 1e-3, C_ff)
    assert fac.linear_equivalent is K
    rt, ref = fac(), LTIRuntime(discretize_controller(K, 1e-3))
    rt.reset()
    r = rng.standard_normal(3)
    for k in range(20):
        tau = rng.standard_normal((5, 2))
        d = rng.standard_normal(3)                       # the deviation from the quasi-static shape
        rt.set_feedforward(tau)
        u = rt.step(r + C_ff @ tau[0] - d, r)            # y = r + C_ff tau_ff - d
        assert np.allclose(u, ref.step(-d, np.zeros(3)), rtol=1e-12, atol=1e-14)
    rt.reset()
    ref.reset()
    assert np.allclose(rt.step(np.ones(3), r), ref.step(np.ones(3), r))   # no preview: plain r - y


def test_plateau_w3_covers_every_truncated_resonance(seed_modal):
    """The grid holds every modal frequency in the band, so the zeta = 0.002 peaks are bounded."""
    from flexctl.synthesis.hinf import static_residual

    G = full_plant(seed_modal, OUTS, modes=range(6))
    Gc = control.ss(G.A, G.B, G.C, np.asarray(G.D) + static_residual(seed_modal, OUTS, range(6)))
    fit = measured_w3(seed_modal, Gc, OUTS, np.full(3, 1e-3), from_hz=1.0, to_hz=2000.0, order=4,
                      n_freq=600, shape="plateau", band_hz=20.0)
    fm = seed_modal.frequencies_hz[(seed_modal.frequencies_hz > 1.0) & (seed_modal.frequencies_hz < 2000.0)]
    assert np.all(np.isin(2 * np.pi * fm, fit.w))
    assert np.all(fit.bound >= 1.1 * fit.error * (1 - 1e-12))
    i66 = int(np.argmin(np.abs(fit.w - 2 * np.pi * seed_modal.frequencies_hz[6])))
    assert fit.error[i66] > 50.0                       # first truncated mode: the worst error (~96)
    assert fit.wp < 2 * np.pi * 2000.0                  # levels off inside the band
    with pytest.raises(ValueError, match="plateau"):
        measured_w3(seed_modal, Gc, OUTS, np.full(3, 1e-3), from_hz=1.0, to_hz=10.0, shape="flat")


def test_disturbance_band_needs_a_modal_design_model(seed_modal):
    G = full_plant(seed_modal, OUTS, modes=range(6))
    hd = design_generalized_plant(G, OUTS, settings(w3="none", disturbance_below_hz=20.0))
    ng = G.nstates
    Bd = np.asarray(hd.plant.B)[:ng, 3:5]
    f = np.repeat(seed_modal.frequencies_hz[:6], 2)
    assert np.all(Bd[f >= 20.0] == 0.0) and np.any(Bd[f < 20.0] != 0.0)
    T = np.linalg.qr(np.random.default_rng(0).standard_normal((ng, ng)))[0]   # not in modal form
    Gb = control.ss(T @ np.asarray(G.A) @ T.T, T @ np.asarray(G.B), np.asarray(G.C) @ T.T, G.D,
                    outputs=list(G.output_labels))
    with pytest.raises(DesignError, match="disturbance_below_hz"):
        design_generalized_plant(Gb, OUTS, settings(w3="none", disturbance_below_hz=20.0), file="x.toml")
    with pytest.raises(DesignError, match="hinf.w3_band_hz"):
        design_generalized_plant(G, OUTS, settings(w3_shape="plateau", w3_from_hz=45.0, w3_band_hz=20.0),
                                 modal=seed_modal, file="x.toml")
    with pytest.raises(DesignError, match="hinf.w3_shape"):
        design_from_mapping(mapping(w3_shape="flat"), file="x.toml", base=ROOT / "designs")


@pytest.mark.slow
def test_rigid_shift_certificate_is_on_the_unshifted_model():
    """With rigid_shift > 0 the LMI sees shifted rigid poles, but the certificate is computed on the
    model the controller runs on (W3 was fitted to it), and the out-of-band check is kept.

    The shift puts the double rigid pole at the lower edge of the certificate's band, ``a = 2 pi
    w3_from_hz`` (1 Hz, also W1's crossover): there the shifted rigid response ``1 / (j w + a)^2`` has
    half the magnitude of ``1 / (j w)^2`` (``|1 / (1 - j)^2| = 1/2``), so the shifted and the unshifted
    models differ by a factor of two inside the band and their certificates by far more than rounding
    (a shift well below the band changes the loop there only by about ``2 a / w``)."""
    from flexctl.pipeline import synthesize
    from flexctl.synthesis.hinf import robust_stability_index

    spec = load_design(HINF)
    red = reduce_for(spec, CACHE)
    shift = 2 * np.pi * spec.controller_settings["w3_from_hz"]
    sp = dataclasses.replace(spec, controller_settings=spec.controller_settings.replace(rigid_shift=shift))
    ctrl = synthesize(sp, red, CACHE)
    info = ctrl.info
    assert info["error_T_outside"] is not None and info["robust_stability_certified"] is True
    hd = design_generalized_plant(red.system, sp.measurements.outputs, sp.controller_settings,
                                  modal=modal_for(sp.arm, CACHE), kept=red.kept_modes)
    K = ctrl.factory.linear_equivalent
    Ks = control.ss(K.A, np.asarray(K.B) * hd.output_scale[None, :], K.C, np.asarray(K.D) * hd.output_scale[None, :])
    shifted = robust_stability_index(hd, Ks)["w3T_hinf"]
    run = dataclasses.replace(hd, design_model=control.ss(red.system.A, hd.design_model.B, hd.design_model.C,
                                                          hd.design_model.D))
    assert info["w3T_hinf"] == pytest.approx(robust_stability_index(run, Ks)["w3T_hinf"], rel=1e-6)
    assert abs(shifted - info["w3T_hinf"]) > 1e-6 * info["w3T_hinf"]


_DESIGN_PATH = """
import json, sys
design, what, slycot, out = sys.argv[1:5]
if slycot == "hidden":
    sys.modules["slycot"] = None        # import slycot now raises ImportError: python-control works without it
import numpy as np
from threadpoolctl import threadpool_info
from flexctl.design import load_design
from flexctl.pipeline import ModelCache, reduce_for, synthesize

cache = ModelCache()
spec = load_design(design)
red = reduce_for(spec, cache)
arrays = {"frequencies_hz": np.asarray(cache.modal(spec.arm).frequencies_hz)}
arrays.update({f"reduced_{k}": np.asarray(getattr(red.system, k), float) for k in "ABCD"})
if what == "controller":
    K = synthesize(spec, red, cache).factory.linear_equivalent
    arrays.update({f"K_{k}": np.asarray(getattr(K, k), float) for k in "ABCD"})
np.savez(out, **arrays)
print(json.dumps(sorted({d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"})))
"""


def _design_path(tmp_path, design, what, threads, slycot):
    """The arrays of ``_DESIGN_PATH`` run in a fresh process with ``threads`` OpenBLAS threads, and the BLAS
    thread counts of that process outside the pipeline's single-threaded blocks."""
    import json
    import os
    import subprocess
    import sys

    out = tmp_path / f"{what}_{threads}_{slycot}.npz"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    done = subprocess.run([sys.executable, "-c", _DESIGN_PATH, str(design), what, slycot, str(out)],
                          capture_output=True, text=True, env=env, check=True)
    with np.load(out) as data:
        return dict(data), json.loads(done.stdout.splitlines()[-1])


def _assert_same_bits(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_design_model_is_independent_of_the_blas_thread_count(tmp_path):
    """The arm's modal frequencies and the six-mode design model of hinf_additive, computed with one and with
    two OpenBLAS threads: the same bits (a two-thread eigen-solve sums in another order: frequencies and
    design model then differ by up to ~1e-9 relative, which the LMI turns into another controller)."""
    one, threads1 = _design_path(tmp_path, ROOT / "designs" / "hinf_additive.toml", "model", 1, "importable")
    two, threads2 = _design_path(tmp_path, ROOT / "designs" / "hinf_additive.toml", "model", 2, "importable")
    assert threads1 == [1] and max(threads2) == 2
    assert one["reduced_A"].shape == (12, 12) and one["frequencies_hz"].shape == (202,)
    _assert_same_bits(one, two)


@pytest.mark.slow
@pytest.mark.parametrize("design", SHIPPED)
def test_controller_is_independent_of_the_blas_threads_and_of_slycot(tmp_path, design):
    """The shipped H-infinity controllers synthesized through the pipeline with one BLAS thread and slycot
    importable, and with two threads and slycot hidden: the same bits, and the controller of the design
    file (as many states as the generalized plant, strictly proper)."""
    one, threads1 = _design_path(tmp_path, ROOT / "designs" / design, "controller", 1, "importable")
    two, threads2 = _design_path(tmp_path, ROOT / "designs" / design, "controller", 2, "hidden")
    assert threads1 == [1] and max(threads2) == 2
    n = {"hinf.toml": 28, "hinf_additive.toml": 24}[design]
    assert one["K_A"].shape == (n, n) and one["K_B"].shape == (n, 3) and not np.any(one["K_D"])
    _assert_same_bits(one, two)
