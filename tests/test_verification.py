"""Verification harness: exact ZOH, agreement with an independent interconnection, closed-loop
modes and their attribution, metrics with known answers, clean stop at divergence."""
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.design import load_design
from flexctl.pipeline import modal_for, reduce_for, synthesize
from flexctl.plant import full_plant
from flexctl.synthesis.controller import Controller
from flexctl.verification import build_reference, closed_loop_modes, verify, verify_all
from flexctl.lti.modal import is_modal
from flexctl.lti.zoh import zoh_discretize
from flexctl.verification.linear import LinearPlant
from flexctl.verification.metrics import settling_time
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def spec():
    return load_design(ROOT / "designs" / "lqg.toml")


@pytest.fixture(scope="module")
def reduced(spec):
    return reduce_for(spec, CACHE)


@pytest.fixture(scope="module")
def controller(spec, reduced):
    return synthesize(spec, reduced, CACHE)


def _zero_controller(spec, reduced):
    p = len(spec.measurements.outputs)
    return Controller("lqg", spec.sample_time, spec.measurements.outputs, reduced.system,
                      lti=control.ss([], [], [], np.zeros((2, p)), spec.sample_time))


def test_blockwise_zoh_is_exact_on_the_full_plant(spec):
    G = full_plant(modal_for(spec.arm, CACHE), ("theta1", "tip"))
    assert is_modal(np.asarray(G.A))
    dt = 1e-3
    zm = zoh_discretize(G, dt)
    assert zm.blocks and zm.Ad.shape == (202, 2, 2)
    # against python-control's zoh on the low modes (dense expm is accurate there)
    low = full_plant(modal_for(spec.arm, CACHE), ("theta1", "tip"), modes=range(10))
    ref = control.sample_system(low, dt, "zoh")
    zl = zoh_discretize(low, dt)
    np.testing.assert_allclose(zl.dense(), ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(zl.Bd, ref.B, rtol=1e-9, atol=1e-15)
    # a rigid mode held at torque u for dt: z = f u dt^2 / 2, z' = f u dt (closed form)
    f = modal_for(spec.arm, CACHE).f[0]
    np.testing.assert_allclose(zm.Bd[0], f * dt**2 / 2, rtol=1e-12)
    np.testing.assert_allclose(zm.Bd[1], f * dt, rtol=1e-12)


def test_linear_plant_matches_forced_response(spec, reduced):
    G = reduced.system
    dt = 1e-3
    plant = LinearPlant(G, dt, ("tip", "theta1"))
    rng = np.random.default_rng(3)
    U = rng.standard_normal((300, 2)) * 0.01
    Y = []
    for u in U:
        Y.append(plant.read())
        plant.step(u)
    Gd = control.sample_system(G, dt, "zoh")
    resp = control.forced_response(Gd, T=np.arange(300) * dt, U=U.T)
    labels = list(G.output_labels)
    yref = resp.outputs[[labels.index("tip"), labels.index("theta1")]].T
    np.testing.assert_allclose(np.array(Y), yref, rtol=1e-9, atol=1e-12)


def test_reference_known_answers(spec):
    ref = build_reference(spec)
    L1, L2 = ref.lengths
    assert ref.tip_travel == pytest.approx((L1 + L2) * np.pi / 2, rel=1e-6)   # quarter circle
    np.testing.assert_allclose(ref.outputs(("tip",), "linear")[:, 0], (L1 + L2) * ref.q[:, 0], rtol=1e-14)
    np.testing.assert_allclose(ref.outputs(("tip",), "nonlinear")[:, 0], 0.0, atol=1e-15)   # alpha = 0
    np.testing.assert_allclose(ref.tip_xy[-1], [0.0, L1 + L2], atol=1e-12)
    # feed-forward of the straight arm turning as one body: tau1 = I theta'' at mid-sample
    from flexctl.dynamics import RigidArm

    I = RigidArm.from_params(spec.arm).inertia_straight
    T = spec.maneuver.duration
    tm = np.clip((ref.t + 0.5 * ref.dt) / T, 0, 1)
    acc = (np.pi / 2) * (60 * tm - 180 * tm**2 + 120 * tm**3) / T**2
    acc[ref.t + 0.5 * ref.dt > T] = 0.0
    np.testing.assert_allclose(ref.tau_ff[:, 0], I * acc, atol=1e-12)


def test_harness_equals_an_independent_interconnection(spec, reduced, controller):
    """The sampled loop on the reduced plant equals a python-control discrete interconnection
    with the feed-forward and the reference as inputs (no noise, no saturation reached)."""
    s = replace(spec, measurements=replace(spec.measurements, noise_std=(0.0,) * 3))
    r = verify(s, controller, "reduced", reduced=reduced)
    assert not r.diverged and r.metrics["saturation_time_s"].max() == 0.0
    ref = build_reference(s)
    dt = s.sample_time
    G = reduced.system
    labels = list(G.output_labels)
    Gd = control.sample_system(G, dt, "zoh")
    Gd.input_labels = ["tau1", "tau2"]
    Kd = controller.discrete()
    mi = [labels.index(o) for o in controller.measurements]
    Ap, Bp, Cp = Gd.A, Gd.B, Gd.C[mi]
    Ak, Bk, Ck, Dk = Kd.A, Kd.B, Kd.C, Kd.D
    nk = Ak.shape[0]
    A = np.block([[Ap - Bp @ Dk @ Cp, Bp @ Ck], [-Bk @ Cp, Ak]])
    B = np.block([[Bp, Bp @ Dk], [np.zeros((nk, 2)), Bk]])
    C = np.hstack([Gd.C, np.zeros((len(labels), nk))])
    cl = control.ss(A, B, C, 0, dt)
    U = np.hstack([ref.tau_ff, ref.outputs(tuple(controller.measurements), "linear")]).T
    y = control.forced_response(cl, T=ref.t, U=U).outputs
    np.testing.assert_allclose(r.tip_deflection, y[labels.index("tip_deflection")], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.tip, y[labels.index("tip")], rtol=1e-9, atol=1e-12)


def test_closed_loop_modes_without_feedback_are_the_plant_modes(spec, reduced, monkeypatch):
    """Zero controller: the closed-loop eigenvalues are the plant's own, each attributed to its
    mode with its frequency and damping, also above the Nyquist frequency (branch choice); the
    structured eigen-analysis (no dense fallback) gives each ZOH block's own pair and eigenvectors
    (share 1, the equal-frequency modes of the two links too), as the dense one does."""
    import flexctl.verification.modes as modes_mod

    modal = modal_for(spec.arm, CACHE)
    G = full_plant(modal, spec.measurements.outputs)
    K0 = _zero_controller(spec, reduced)
    dense = closed_loop_modes(K0, G, method="dense")

    def no_fallback(*args):
        raise AssertionError("the structured eigen-analysis fell back to the dense one")

    monkeypatch.setattr(modes_mod, "_dense_loop_eig", no_fallback)
    cl = closed_loop_modes(K0, G)
    flex = (cl.plant_mode >= modal.n_rigid) & (cl.s.imag > 0)
    f = modal.frequencies_hz[cl.plant_mode[flex]]
    np.testing.assert_allclose(cl.frequency_hz[flex] / np.sqrt(1 - modal.zeta**2), f, rtol=1e-6)
    np.testing.assert_allclose(cl.damping[flex], modal.zeta, rtol=1e-6)
    assert sorted(set(cl.plant_mode[flex])) == list(range(modal.n_rigid, modal.n_modes))
    assert f.max() > 10 * 0.5 / spec.sample_time       # far above Nyquist, still exact
    assert cl.spectral_radius == 1.0                    # rigid modes: z = 1 exactly
    np.testing.assert_allclose(cl.share, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dense.share, 1.0, rtol=0, atol=1e-12)
    blocks = zoh_discretize(G, spec.sample_time).Ad
    for mode in range(modal.n_modes):
        own = np.sort_complex(cl.z[cl.plant_mode == mode])
        np.testing.assert_allclose(own, np.sort_complex(np.linalg.eigvals(blocks[mode])), rtol=1e-15, atol=0)
    np.testing.assert_allclose(np.sort(cl.damping), np.sort(dense.damping), rtol=1e-9)


def test_closed_loop_modes_match_python_control_feedback(spec, reduced, controller):
    G = reduced.system
    labels = list(G.output_labels)
    Gm = G[[labels.index(o) for o in controller.measurements], :]
    cl = closed_loop_modes(controller, Gm)
    Gd = control.sample_system(Gm, controller.dt, "zoh")
    loop = control.feedback(Gd, controller.discrete(), sign=-1)
    z_ref = np.linalg.eigvals(loop.A)
    d = np.abs(np.sort_complex(cl.z)[:, None] - z_ref[None, :]).min(axis=1)
    assert d.max() < 1e-8


@pytest.mark.parametrize("err, t0, band, expected", [
    (np.r_[np.ones(5), 0.5 * np.ones(5), np.zeros(10)], 0.4, 0.6, 0.1),   # leaves band at sample 4
    (np.r_[np.ones(5), np.zeros(15)], 1.0, 0.5, 0.0),                     # settled before t0
    (np.r_[np.zeros(10), np.ones(10)], 0.0, 0.5, None),                   # never settles
])
def test_settling_time_known_answers(err, t0, band, expected):
    t = np.arange(20) * 0.1
    got = settling_time(t, err, t0, band)
    assert got == (pytest.approx(expected) if expected is not None else None)


def _rigid_settling(ref):
    """2 % settling time of the rigid reference tip itself (s)."""
    return settling_time(ref.t, np.linalg.norm(ref.tip_xy - ref.tip_xy[-1], axis=1), 0.0, 0.02 * ref.tip_travel)


def test_settling_of_the_rigid_arm_is_the_quintic_closed_form(spec):
    """A rigid arm following the reference: the tip (radius R, pure joint-1 move by Theta) is within
    2 % of its travel R Theta of the target once the chord 2 R sin(d/2) <= 0.02 R Theta, d = Theta (1 - s),
    s = 10 u^3 - 15 u^4 + 6 u^5 the quintic: the settling time is the root u* of that equation."""
    from scipy.optimize import brentq

    ref = build_reference(spec)
    Theta = ref.q[-1, 0] - ref.q[0, 0]
    assert np.allclose(ref.q[:, 1], 0.0)
    d = 2 * np.arcsin(0.02 * Theta / 2)                      # angle to go when settled
    T = ref.t_motion_end
    u = brentq(lambda u: Theta * (1 - (10 * u**3 - 15 * u**4 + 6 * u**5)) - d, 0.5, 1.0)
    got = _rigid_settling(ref)
    assert u * T == pytest.approx(0.8645, abs=5e-4)          # the seed maneuver's figure
    assert got == pytest.approx(u * T, abs=ref.dt)           # first sample inside the band


def test_default_design_on_reduced_and_full_linear(spec, reduced, controller):
    """The default LQG design is stable and meets the vibration, damping and torque requirements on
    both plants, but not the positioning ones: its tip stays about 1 mm (design model) and 2.3 mm
    (full linear plant) from the target at the end of the run, so it fails as the report says."""
    res = verify_all(spec, controller, ("reduced", "linear"), reduced=reduced, modal=modal_for(spec.arm, CACHE))
    for plant, r in res.items():
        assert not r.diverged and r.t[-1] == pytest.approx(spec.maneuver.t_final)
        checks = {c["name"]: c for c in r.checks}
        for name in ("closed_loop_stable", "residual_vibration_mm", "min_damping", "max_torque_fraction"):
            assert checks[name]["passed"], (plant, checks[name])
        assert not checks["final_tip_error_mm"]["passed"] and not r.passed, (plant, checks["final_tip_error_mm"])
    final = {p: {c["name"]: c for c in r.checks}["final_tip_error_mm"]["value"] for p, r in res.items()}
    assert 1.0 < final["reduced"] < 1.01 and 2.0 < final["linear"] < 2.5, final
    lin = res["linear"].metrics
    # the truncated modes are visible but small: reduced-vs-full tip deflection differs
    assert 0.0 < lin["discrepancy_tip_deflection_m"] < 0.05
    assert lin["closed_loop"]["plant_states"] == 404
    # the arm lags the rigid reference: on the design model it settles into the band after the
    # rigid arm (0.865 s) and within the limit; on the full plant it never settles into the 2 mm band
    rigid = _rigid_settling(build_reference(spec))
    assert rigid < res["reduced"].metrics["settling_time_s"] <= spec.requirements.settling_time
    assert {c["name"]: c for c in res["linear"].checks}["settling_time"]["value"] is None


def test_closed_loop_modes_with_a_plant_feedthrough_hold_the_torque(spec, reduced, controller):
    """A design model with a static correction (D != 0): the harness reads y_k = C x_k + D tau_(k-1),
    so the loop is python-control's feedback of the ZOH plant augmented with the held torque."""
    from dataclasses import replace as dc_replace

    from flexctl.reduction import reduce_model

    r = spec.reduction
    sc = reduce_model(modal_for(spec.arm, CACHE), method="modal", outputs=list(reduced.system.output_labels), measure=False,
                      n_modes=r.modes, ranking=r.ranking, band_hz=r.band_hz, static_correction=True)
    labels = list(sc.system.output_labels)
    rows = [labels.index(o) for o in controller.measurements]
    G = sc.system
    Gm = control.ss(G.A, G.B, np.asarray(G.C)[rows], np.asarray(G.D)[rows])
    assert np.abs(np.asarray(Gm.D)).max() > 0.1
    cl = closed_loop_modes(controller, G, sc.kept_modes)
    Gd = control.sample_system(control.ss(Gm.A, Gm.B, Gm.C, 0 * np.asarray(Gm.D)), controller.dt, "zoh")
    n, m = Gd.nstates, Gd.ninputs
    Ah = np.block([[np.asarray(Gd.A), np.zeros((n, m))], [np.zeros((m, n + m))]])
    Bh = np.vstack([np.asarray(Gd.B), np.eye(m)])
    Ch = np.hstack([np.asarray(Gd.C), np.asarray(Gm.D)])
    held = control.ss(Ah, Bh, Ch, np.zeros((len(rows), m)), controller.dt)
    z_ref = np.linalg.eigvals(control.feedback(held, controller.discrete(), sign=-1).A)
    d = np.abs(np.sort_complex(cl.z)[:, None] - z_ref[None, :]).min(axis=1)
    assert cl.z.shape == z_ref.shape and d.max() < 1e-8
    # and it is not the loop that ignores D
    no_d = closed_loop_modes(controller, control.ss(G.A, G.B, G.C, 0 * np.asarray(G.D), outputs=labels,
                                                    inputs=list(G.input_labels)), sc.kept_modes)
    assert np.abs(no_d.z[:, None] - cl.z[None, :]).min(axis=1).max() > 1e-3
