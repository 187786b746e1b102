"""Robustness figures: sampled-data plant-input margins, MIMO return-difference margin, closed-loop
H-infinity norm of the weighted loop on the reduced model and on the full plant."""
from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from flexctl.lti.loops import closed_loop_norm, disk_margins, lower_lft
from flexctl.verification.robustness import loop_margins
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

DT = 1e-3


def _named(G: control.StateSpace) -> control.StateSpace:
    return control.ss(G.A, G.B, G.C, G.D, inputs=[f"tau{j + 1}" for j in range(G.ninputs)],
                      outputs=[f"y{i + 1}" for i in range(G.noutputs)])


def _pc_margins(Ld: control.StateSpace):
    """python-control's margins of a discrete SISO loop (the independent reference)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.stability_margins(control.tf(Ld))


@pytest.mark.parametrize("num,den,K", [
    ([1.0], [1.0, 3.0, 3.0, 1.0], control.ss([], [], [], [[2.0]])),            # 2/(s+1)^3
    ([4.0], [1.0, 1.0, 0.0], control.ss(control.tf([1.0, 1.0], [0.1, 1.0]))),  # lead on 4/(s(s+1))
    ([1.0], [1.0, 0.4, 1.0], control.ss(control.tf([0.2], [1.0, 0.0]))),       # integral on a resonance
])
def test_siso_margins_match_python_control(num, den, K):
    """The SISO sampled-data margins (ZOH plant, Tustin controller at 1 ms) equal
    control.stability_margins on the same discrete loop (which falls back to an interpolated
    FRD for discrete loops: ~1e-6 accurate, hence 2e-5), and are exact where they are defined:
    |L| = 1 at the gain crossover, L real negative at the phase crossover (residuals 1e-9)."""
    g = _named(control.ss(control.tf(num, den)))
    rep = loop_margins(K, g, ["y1"], DT)
    Ld = control.sample_system(K, DT, "tustin") * control.c2d(control.ss(control.tf(num, den)), DT, "zoh")
    gm, pm, sm, wpc, wgc, wms = _pc_margins(Ld)
    m = rep.loops[0]
    assert m.gain_margin == pytest.approx(gm, rel=2e-5)
    assert m.phase_margin_deg == pytest.approx(pm, rel=2e-5, abs=1e-9)
    assert m.stability_margin == pytest.approx(sm, rel=2e-5)
    if np.isfinite(gm):
        assert m.phase_crossover_hz == pytest.approx(wpc / (2 * np.pi), rel=2e-5)
        Lp = complex(Ld(np.exp(2j * np.pi * m.phase_crossover_hz * DT)))
        assert abs(Lp.imag) < 1e-9 * abs(Lp) and Lp.real < 0 and 1 / abs(Lp) == pytest.approx(m.gain_margin, rel=1e-9)
    assert m.gain_crossover_hz == pytest.approx(wgc / (2 * np.pi), rel=2e-5)
    Lg = complex(Ld(np.exp(2j * np.pi * m.gain_crossover_hz * DT)))
    assert abs(Lg) == pytest.approx(1.0, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(np.degrees(np.angle(Lg)) % 360 - 180, rel=1e-9)
    # SISO: the MIMO return-difference margin is the stability margin
    assert rep.mimo_margin == pytest.approx(m.stability_margin, rel=1e-9)
    assert rep.closed_loop_stable


def test_siso_closed_form():
    """K = 2 on 1/(s+1)^3: GM -> 4 at sqrt(3) rad/s, PM = 180 - 3 atan(sqrt(2^(2/3) - 1)) deg; the
    ZOH at 1 ms moves them < 0.2 %; |1 + L| is least where d|1+L|^2/dw = 0 (closed form below)."""
    g = _named(control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0])))
    m = loop_margins(control.ss([], [], [], [[2.0]]), g, ["y1"], DT).loops[0]
    wgc = np.sqrt(2 ** (2 / 3) - 1)
    assert m.gain_margin == pytest.approx(4.0, rel=2e-3)
    assert m.phase_crossover_hz == pytest.approx(np.sqrt(3) / (2 * np.pi), rel=2e-3)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * np.degrees(np.arctan(wgc)), rel=2e-3)
    assert m.gain_crossover_hz == pytest.approx(wgc / (2 * np.pi), rel=2e-3)
    w = np.linspace(0.01, 10, 200001)                 # continuous |1 + 2/(jw+1)^3|, dense
    assert m.stability_margin == pytest.approx(np.min(np.abs(1 + 2 / (1j * w + 1) ** 3)), rel=3e-3)


def test_mimo_margin_of_diagonal_loop_is_worst_siso():
    """diag(L1, L2): min sigma_min(I + L) = min over the loops of min |1 + L_j|; loop-at-a-time
    margins are the SISO ones (the other loop does not couple)."""
    g1 = control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0]))
    g2 = control.ss(control.tf([4.0], [1.0, 1.0, 0.0]))
    G = _named(control.append(g1, g2))
    K = control.append(control.ss([], [], [], [[2.0]]), control.ss(control.tf([1.0, 1.0], [0.1, 1.0])))
    rep = loop_margins(K, G, ["y1", "y2"], DT)
    s1 = loop_margins(control.ss([], [], [], [[2.0]]), _named(g1), ["y1"], DT).loops[0]
    s2 = loop_margins(control.ss(control.tf([1.0, 1.0], [0.1, 1.0])), _named(g2), ["y1"], DT).loops[0]
    assert rep.mimo_margin == pytest.approx(min(s1.stability_margin, s2.stability_margin), rel=1e-9)
    for a, b in zip(rep.loops, (s1, s2)):
        assert a.gain_margin == pytest.approx(b.gain_margin, rel=1e-9)
        assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, rel=1e-9)
    lo, hi = rep.disk_gain_margin
    a = rep.mimo_margin
    assert lo == pytest.approx(1 / (1 + a)) and hi == pytest.approx(1 / (1 - a))
    assert rep.disk_phase_margin_deg == pytest.approx(np.degrees(2 * np.arcsin(a / 2)))


def test_loop_at_a_time_on_coupled_plant_matches_feedback_route():
    """A coupled 2x2 loop: loop j broken with the other closed, formed independently by
    python-control (feedback of the discrete loop, evaluated on the unit circle): |L_j| = 1 at the
    reported gain crossover, L_j real negative with 1/|L_j| = GM at the phase crossover,
    |1 + L_j| = SM at its frequency and no smaller on a dense grid."""
    G = control.ss(control.tf([[[1.0], [0.5]], [[0.3], [2.0]]],
                              [[[1.0, 2.0, 1.0], [1.0, 1.5]], [[1.0, 1.0], [1.0, 3.0, 2.0]]]))
    G = _named(control.ss(control.minreal(G, verbose=False)))
    K = control.append(control.ss([], [], [], [[1.5]]), control.ss(control.tf([2.0, 1.0], [0.05, 1.0])))
    rep = loop_margins(K, G, ["y1", "y2"], DT)
    L = control.sample_system(K, DT, "tustin") * control.c2d(G, DT, "zoh")
    wgrid = np.geomspace(1e-2, np.pi / DT, 20001)
    for j in range(2):
        o = 1 - j
        Dk = np.zeros((2, 2))
        Dk[o, o] = 1.0
        Lj = control.feedback(L, control.ss([], [], [], Dk, DT), sign=-1)[j, j]

        def at(hz):
            return complex(Lj(np.exp(2j * np.pi * hz * DT)))
        m = rep.loops[j]
        assert abs(at(m.gain_crossover_hz)) == pytest.approx(1.0, rel=1e-8)
        assert m.phase_margin_deg == pytest.approx(np.degrees(np.angle(at(m.gain_crossover_hz))) % 360 - 180,
                                                   rel=1e-8)
        Lp = at(m.phase_crossover_hz)
        assert abs(Lp.imag) < 1e-8 * abs(Lp) and Lp.real < 0
        assert m.gain_margin == pytest.approx(1 / abs(Lp), rel=1e-8)
        assert abs(1 + at(m.stability_margin_hz)) == pytest.approx(m.stability_margin, rel=1e-10)
        dense = np.min(np.abs(1 + Lj(np.exp(1j * wgrid * DT))))
        assert m.stability_margin <= dense * (1 + 1e-12) and m.stability_margin == pytest.approx(dense, rel=1e-4)
    # the discrete closed loop agrees with python-control's
    cl = control.feedback(L, np.eye(2))
    assert rep.spectral_radius == pytest.approx(np.max(np.abs(np.linalg.eigvals(cl.A))), rel=1e-9)
    # MIMO margin: sigma_min(I + L) on the same dense grid
    Lw = np.moveaxis(L(np.exp(1j * wgrid * DT)), -1, 0)
    dense = np.min(np.linalg.svd(np.eye(2)[None] + Lw, compute_uv=False)[:, -1])
    assert rep.mimo_margin <= dense * (1 + 1e-12) and rep.mimo_margin == pytest.approx(dense, rel=1e-4)


def test_unstable_loop_flagged():
    """K = 10 on 1/(s+1)^3 (beyond the gain margin of 8): reported unstable, spectral radius > 1."""
    g = _named(control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0])))
    rep = loop_margins(control.ss([], [], [], [[10.0]]), g, ["y1"], DT)
    assert not rep.closed_loop_stable and rep.spectral_radius > 1
    assert rep.loops[0].gain_margin < 1


def test_disk_margins_formula():
    (lo, hi), pm = disk_margins(0.5)
    assert (lo, hi) == pytest.approx((2 / 3, 2.0)) and pm == pytest.approx(2 * np.degrees(np.arcsin(0.25)))
    (lo, hi), pm = disk_margins(1.2)
    assert hi == np.inf and lo == pytest.approx(1 / 2.2)


def _response(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(1j * x * np.eye(n) - A, B) + D for x in w])


def test_lower_lft_pointwise_with_D22():
    """F_l(P, K)(jw) = P11 + P12 K (I - P22 K)^-1 P21 at several frequencies, with D22 and D_K nonzero."""
    rng = np.random.default_rng(3)
    P = control.rss(5, 4, 4)
    P = control.ss(P.A, P.B, P.C, rng.normal(size=(4, 4)) * 0.3)
    K = control.rss(3, 2, 2)
    K = control.ss(K.A, K.B, K.C, rng.normal(size=(2, 2)) * 0.3)
    cl = lower_lft(P, K, 2, 2)
    with pytest.raises(ValueError, match="K must be 2x2"):
        lower_lft(P, control.rss(2, 1, 2), 2, 2)
    w = np.array([0.1, 1.0, 7.0])
    Pw, Kw, Tw = _response(P, w), _response(K, w), _response(cl, w)
    for k in range(w.size):
        P11, P12, P21, P22 = Pw[k, :2, :2], Pw[k, :2, 2:], Pw[k, 2:, :2], Pw[k, 2:, 2:]
        ref = P11 + P12 @ Kw[k] @ np.linalg.solve(np.eye(2) - P22 @ Kw[k], P21)
        assert np.allclose(Tw[k], ref, rtol=1e-10, atol=1e-12)


def test_closed_loop_norm_scalar():
    """x' = -x + w + u, z = y = x, u = -k y: T = 1/(s + 1 + k), norm 1/(1 + k) at w = 0."""
    P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    r = closed_loop_norm(P, control.ss([], [], [], [[-3.0]]), 1, 1)
    assert r.stable and r.gamma == pytest.approx(0.25, rel=1e-6) and r.peak_hz == pytest.approx(0.0, abs=1e-6)
    r = closed_loop_norm(P, control.ss([], [], [], [[2.0]]), 1, 1)        # positive feedback: unstable
    assert not r.stable and r.gamma == np.inf


# ----------------------------------------------------------------------------- the seed arm (slow)
def _grid_peak(cl: control.StateSpace, n_check: int = 20) -> tuple[float, float]:
    """max sigma_max(T(jw)) on a dense grid: 20000 log points (1e-3 .. 1e7 rad/s) plus 401 points
    across +-10 |Re p| around every closed-loop pole (independent of hinf_norm).  The grid is
    scanned through the eigendecomposition of A, whose eigenvectors can be ill-conditioned
    (cond(V) ~ 1e12 for the 422-state seed loop: the scan is then off by ~1e-4 relative); the
    ``n_check`` largest grid values are evaluated again by a dense solve of (jw I - A) X = B,
    and the largest of those is returned."""
    A, B, C, D = (np.asarray(M, float) for M in (cl.A, cl.B, cl.C, cl.D))
    lam, V = np.linalg.eig(A)
    Bv, Cv = np.linalg.solve(V, B.astype(complex)), C @ V
    w = [np.geomspace(1e-3, 1e7, 20000)]
    w += [a + np.linspace(-10 * b, 10 * b, 401) for a, b in zip(np.abs(lam.imag), np.abs(lam.real)) if a > 0]
    w = np.unique(np.concatenate(w))
    w = w[w > 0]
    s = np.concatenate([np.linalg.svd(np.einsum("pn,fn,nm->fpm", Cv, 1.0 / (1j * ch[:, None] - lam[None, :]), Bv)
                                      + D[None], compute_uv=False)[:, 0] for ch in np.array_split(w, 50)])
    best, wbest = 0.0, 0.0
    n = A.shape[0]
    for x in w[np.argsort(s)[-n_check:]]:
        v = float(np.linalg.svd(C @ np.linalg.solve(1j * x * np.eye(n) - A, B) + D, compute_uv=False)[0])
        if v > best:
            best, wbest = v, float(x)
    return best, wbest


@pytest.fixture(scope="module")
def seed_hinf():
    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for

    spec = load_design("designs/hinf.toml")
    return spec, reduce_for(spec, CACHE), modal_for(spec.arm, CACHE)


@pytest.mark.slow
def test_full_plant_weighted_norm_matches_dense_grid(seed_hinf):
    """The seed design's weighted generalized plant around the full 404-state plant, closed with a
    low-gain collocated PD (theta1 -> tau1, alpha -> tau2; stabilizes the full plant): the 412-state
    loop's hinf_norm equals a dense grid maximum to 1e-3 (the grid can only be lower)."""
    from flexctl.synthesis.controller import Controller
    from flexctl.synthesis.hinf import design_generalized_plant
    from flexctl.verification.robustness import hinf_generalized_plants

    spec, red, modal = seed_hinf
    pd = control.ss(control.tf([0.05, 0.1], [0.002, 1.0]))           # 0.1 + 0.05 s, lag at 80 Hz
    K = control.append(pd, pd, control.ss([], [], [], [[0.0]]))
    K = control.ss(K.A, K.B, np.asarray(K.C)[:2], np.asarray(K.D)[:2])
    meas = tuple(spec.measurements.outputs)
    hd = design_generalized_plant(red.system, meas, spec.controller_settings, modal=modal, kept=red.kept_modes)
    ctrl = Controller("hinf", spec.sample_time, meas, red.system, lti=K, settings=spec.controller_settings,
                      hinf_design=hd)
    gp = hinf_generalized_plants(ctrl, modal)
    assert gp["P_full"].nstates == 404 + gp["P_reduced"].nstates - red.system.nstates
    r = closed_loop_norm(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"])
    assert r.stable and r.closed_loop_states == gp["P_full"].nstates + K.nstates
    g, w = _grid_peak(lower_lft(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"]))
    assert g <= r.gamma * (1 + 1e-6) and g == pytest.approx(r.gamma, rel=1e-3)
    assert w / (2 * np.pi) == pytest.approx(r.peak_hz, rel=1e-3)


@pytest.mark.slow
def test_full_generalized_plant_is_the_designs_weights_around_the_full_plant(seed_hinf):
    """The full-plant generalized plant, from the modal sum of the full plant (independent of its
    state-space realization) and the weights: e = r - S^-1 G_full u, z2 = W2 u, z1 = W1 (r - y_rigid)
    for the joint outputs (performance = "rigid": the rigid-mode sum only), at frequencies including
    the first truncated modes; the disturbance drives only the modes below disturbance_below_hz."""
    from flexctl.plant import frequency_response as modal_response
    from flexctl.synthesis.controller import Controller
    from flexctl.synthesis.hinf import design_generalized_plant
    from flexctl.synthesis.weights import JOINT_OUTPUTS, frequency_response
    from flexctl.verification.robustness import hinf_generalized_plants

    spec, red, modal = seed_hinf
    meas = tuple(spec.measurements.outputs)
    alt = spec.controller_settings.replace(performance="rigid", disturbance_below_hz=30.0,
                                           disturbance_feedthrough=False)
    hd = design_generalized_plant(red.system, meas, alt, modal=modal, kept=red.kept_modes)
    ctrl = Controller("hinf", spec.sample_time, meas, red.system, lti=control.ss([], [], [], np.zeros((2, 3))),
                      hinf_design=hd)
    gp = hinf_generalized_plants(ctrl, modal)
    P, ws, sc = gp["P_full"], gp["design"].weights, gp["design"].output_scale
    p, m = len(meas), 2
    md = ws.Wd.shape[1]
    fhz = np.array([0.3, 4.0, modal.frequencies_hz[7] * 1.001, 150.0])
    Pw = np.moveaxis(frequency_response(P, 2 * np.pi * fhz), -1, 0)        # (nf, outputs, inputs)
    Gf = np.moveaxis(modal_response(modal, fhz, meas), -1, 0) / sc[None, :, None]
    Gr = np.moveaxis(modal_response(modal, fhz, meas, modes=range(modal.n_rigid)), -1, 0) / sc[None, :, None]
    W1 = np.moveaxis(frequency_response(ws.W1, 2 * np.pi * fhz), -1, 0)
    W2 = np.moveaxis(frequency_response(ws.W2, 2 * np.pi * fhz), -1, 0)
    rows_e, cols_u, cols_r = slice(P.noutputs - p, None), slice(p + md, None), slice(0, p)
    rel = lambda a, b: np.max(np.abs(a - b)) / np.max(np.abs(b))
    assert rel(Pw[:, rows_e, cols_u], -Gf) < 1e-9
    assert np.allclose(Pw[:, rows_e, cols_r], np.eye(p)[None])
    assert rel(Pw[:, p:p + m, cols_u], W2) < 1e-12
    joint = [o in JOINT_OUTPUTS for o in meas]
    assert any(joint) and ws.rigid_rows == tuple(joint)
    yz = np.where(np.array(joint)[None, :, None], Gr, Gf)
    assert rel(Pw[:, :p, cols_u], -W1 @ yz) < 1e-9
    Bd = np.asarray(P.B)[:404, p:p + md]                  # d columns on the full plant's states
    f = np.repeat(modal.frequencies_hz, 2)
    assert np.all(Bd[f >= 30.0] == 0) and np.any(Bd[f < 30.0] != 0)


@pytest.fixture(scope="module")
def seed_hinf_controller(seed_hinf):
    from flexctl.pipeline import synthesize

    spec, red, _ = seed_hinf
    return synthesize(spec, red, CACHE)


@pytest.mark.slow
def test_seed_hinf_design_reduced_norm_reproduces_gamma(seed_hinf, seed_hinf_controller):
    """The synthesized seed H-infinity controller: ||T_zw|| with the reduced model reproduces
    info['gamma'] to 1e-9 (the same transfer function by two routes: the LMI module closes the plant
    with D22 = 0 around K0, this one the plant with its D22 around the loop-shifted K); with the full plant, a stable loop's norm agrees with a dense grid to
    1e-3 and an unstable one is the harness's own verdict (closed_loop_modes spectral radius)."""
    import dataclasses

    from flexctl.plant import full_plant
    from flexctl.verification.modes import closed_loop_modes
    from flexctl.verification.robustness import compare_robustness, feedback_controller, hinf_generalized_plants

    spec, red, modal = seed_hinf
    ctrl = seed_hinf_controller
    rc = compare_robustness(spec, ctrl, red, modal)
    assert rc.norm_reduced.gamma == pytest.approx(ctrl.info["gamma"], rel=1e-9)
    assert rc.gamma_design == ctrl.info["gamma"]
    assert rc.reduced.plant_states == 12 and rc.full.plant_states == 404
    lin = dataclasses.replace(ctrl, lti=feedback_controller(ctrl), factory=None)
    modes = closed_loop_modes(lin, full_plant(modal, ctrl.measurements))
    assert rc.full.spectral_radius == pytest.approx(modes.spectral_radius, rel=1e-9)
    assert rc.full.closed_loop_stable == modes.stable
    # the design model carries the static correction ([reduction] static_correction): it is the
    # harness's 'reduced' plant, so there is no separate bare-model column
    assert spec.reduction.static_correction and rc.bare_reduced is None
    own = closed_loop_modes(lin, red.system, red.kept_modes)            # the harness's 'reduced' plant
    assert rc.reduced.spectral_radius == pytest.approx(own.spectral_radius, rel=1e-9)
    if rc.norm_full.stable:
        gp = hinf_generalized_plants(ctrl, modal)
        g, _ = _grid_peak(lower_lft(gp["P_full"], gp["K_scaled"], gp["nmeas"], gp["ncon"]))
        assert g <= rc.norm_full.gamma * (1 + 1e-6) and g == pytest.approx(rc.norm_full.gamma, rel=1e-3)
    else:
        assert rc.norm_full.gamma == np.inf


@pytest.mark.slow
def test_robustness_reads_the_synthesized_generalized_plant(seed_hinf, seed_hinf_controller, monkeypatch, tmp_path):
    """The comparison takes the generalized plant, weights and W3 fit the synthesis built
    (``Controller.hinf_design``) and builds none of its own (the builders are made to fail); the
    design survives the report cache's pickle with every matrix and the W3 curve bit for bit; an
    H-infinity controller without it is refused, not silently redesigned."""
    import dataclasses

    import flexctl.synthesis.hinf as hinf
    from flexctl.report.cache import Cache
    from flexctl.verification.robustness import hinf_generalized_plants

    spec, red, modal = seed_hinf
    ctrl = seed_hinf_controller
    hd = ctrl.hinf_design
    assert isinstance(hd, hinf.HinfDesign) and hd.w3_fit is not None and "hinf_design" not in ctrl.info

    def fail(*a, **k):
        raise AssertionError("the generalized plant was rebuilt")
    monkeypatch.setattr(hinf, "design_generalized_plant", fail)
    monkeypatch.setattr(hinf, "measured_w3", fail)
    gp = hinf_generalized_plants(ctrl, modal)
    assert gp["design"] is hd and gp["P_reduced"] is hd.plant
    assert (gp["nmeas"], gp["ncon"]) == (hd.nmeas, hd.ncon)

    cache = Cache(tmp_path)
    assert cache.store("synthesis", "k", ctrl)
    hit, back = cache.load("synthesis", "k")
    assert hit and isinstance(back.hinf_design, hinf.HinfDesign)
    b = back.hinf_design
    for name in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(b.plant, name), getattr(hd.plant, name))
        assert np.array_equal(getattr(b.design_model, name), getattr(hd.design_model, name))
        assert np.array_equal(getattr(b.weights.W3, name), getattr(hd.weights.W3, name))
    assert np.array_equal(b.output_scale, hd.output_scale) and (b.nmeas, b.ncon) == (hd.nmeas, hd.ncon)
    assert np.array_equal(b.w3_fit.bound, hd.w3_fit.bound) and b.w3_fit.k == hd.w3_fit.k
    assert b.weights.rigid_rows == hd.weights.rigid_rows and b.uncertainty == hd.uncertainty
    gb = hinf_generalized_plants(back, modal)
    assert np.array_equal(gb["P_full"].A, gp["P_full"].A) and np.array_equal(gb["P_full"].B, gp["P_full"].B)

    with pytest.raises(ValueError, match="hinf_design"):
        hinf_generalized_plants(dataclasses.replace(ctrl, hinf_design=None), modal)


def test_controller_section_shows_the_comparison_table():
    """The controller section draws the comparison from the result object: one row per quantity,
    reduced | full columns (plus the bare reduced model when present), values copied as stored."""
    from flexctl.report.sections.synthesis import section_controller
    from flexctl.synthesis.controller import Controller
    from flexctl.verification.robustness import ClosedLoopNorm, RobustnessComparison

    g = _named(control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0])))
    red = loop_margins(control.ss([], [], [], [[2.0]]), g, ["y1"], DT, label="reduced")
    full = loop_margins(control.ss([], [], [], [[3.0]]), g, ["y1"], DT, label="full")
    rc = RobustnessComparison("hinf", red, full, "reduced model", ClosedLoopNorm(2.5, 1.0, 4),
                              ClosedLoopNorm(3.5, 2.0, 9), 2.5, bare_reduced=full)
    ctrl = Controller("hinf", DT, ("y1",), g, lti=control.ss([], [], [], [[2.0]]))
    sec = section_controller(ctrl, None, robustness=rc)
    t = [t for t in sec.tables if t.id == "controller-robustness"][0]
    assert t.columns == ("quantity", "reduced model", "reduced model (bare)", "full plant")
    rows = {r[0]: r[1:] for r in t.rows}
    assert rows["closed-loop ||T_zw||_inf (weighted, scaled)"] == (2.5, None, 3.5)
    assert rows["tau1: gain margin (factor)"] == (red.loops[0].gain_margin, full.loops[0].gain_margin,
                                                  full.loops[0].gain_margin)
    assert rows["MIMO margin min sigma_min(I+L)"][0] == red.mimo_margin
    assert sec.metrics["robustness"]["norm_full"]["gamma"] == 3.5
    assert "sigma_min" not in sec.metrics["robustness"]["full"]          # curves only in the figure
    fig = [f for f in sec.figures if f.name == "return_difference"][0]
    assert fig.data()[:8] == b"\x89PNG\r\n\x1a\n"
    assert section_controller(ctrl, None, robustness=rc).figures[-1].data() == fig.data()   # deterministic


def test_seed_lqg_full_plant_margins_independent_check():
    """The seed LQG design (discrete controller): the full-plant figures agree with the harness's
    eigen-analysis (spectral radius) and, at the reported frequency, with python-control's own ZOH
    of the full plant: sigma_min(I + K(z) G(z)) = the MIMO margin, and no lower value nearby."""
    import dataclasses

    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for, synthesize
    from flexctl.plant import full_plant
    from flexctl.verification.modes import closed_loop_modes
    from flexctl.verification.robustness import compare_robustness

    spec = load_design("designs/lqg.toml")
    red = reduce_for(spec, CACHE)
    ctrl = synthesize(spec, red, CACHE)
    modal = modal_for(spec.arm, CACHE)
    rc = compare_robustness(spec, ctrl, red, modal)
    assert rc.norm_reduced is None and rc.bare_reduced is None and rc.full.plant_states == 404
    Gf = full_plant(modal, ctrl.measurements)
    modes = closed_loop_modes(ctrl, Gf)
    assert rc.full.spectral_radius == pytest.approx(modes.spectral_radius, rel=1e-9)
    assert rc.full.closed_loop_stable == modes.stable
    Gd = control.c2d(Gf, ctrl.dt, "zoh")
    Kd = ctrl.discrete()

    def smin(hz):
        z = np.exp(2j * np.pi * hz * ctrl.dt)
        return np.linalg.svd(np.eye(2) + Kd(z) @ Gd(z), compute_uv=False)[-1]
    f0 = rc.full.mimo_margin_hz
    assert smin(f0) == pytest.approx(rc.full.mimo_margin, rel=1e-7)
    near = min(smin(f) for f in np.linspace(0.98 * f0, 1.02 * f0, 401))
    assert rc.full.mimo_margin <= near * (1 + 1e-9)
    assert dataclasses.asdict(rc)["full"]["plant"] == "full"


def test_feedthrough_acts_on_the_held_torque_as_in_the_harness():
    """y = 1.5 u (pure feedthrough) with a summing integrator: the harness reads D on the torque held
    over the previous sample, so the loop is x+ = x - 1.5 h, h+ = x (eigenvalues of [[1, -1.5],
    [1, 0]]: |z| = sqrt(1.5) = 1.2247, unstable).  With D on the current torque it would be
    x+ = x - 1.5 x, |z| = 0.5, stable: the margins must see the harness's loop."""
    from flexctl.verification.lifted import lift_loop, run_lifted
    from flexctl.verification.linear import LinearPlant

    w = 2 * np.pi * 5
    A = np.kron(np.eye(2), np.array([[0, 1.0], [-w**2, -2 * 2.0 * w]]))   # over-damped, unreached blocks
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    G = control.ss(A, B, np.zeros((2, 4)), 1.5 * np.eye(2), outputs=["a", "b"], inputs=["tau1", "tau2"])
    Kd = control.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), DT)
    rep = loop_margins(Kd, G, ["a", "b"], DT)
    assert not rep.closed_loop_stable and rep.spectral_radius == pytest.approx(np.sqrt(1.5), rel=1e-9)
    n = 120
    rv = np.zeros((n, 2))
    rv[:, 0] = 1e-3
    _, u, _ = run_lifted(lift_loop(LinearPlant(G, DT, ("a", "b")), Kd, (0, 1), 16), np.zeros((n, 2)), rv,
                         np.array([1e30, 1e30]))           # no saturation reached
    env = lambda k: np.max(np.abs(u[k - 20:k, 0]))           # envelope (the poles are complex)
    growth = (env(n) / env(n - 100)) ** (1 / 100)
    assert growth == pytest.approx(np.sqrt(1.5), rel=1e-2)


@pytest.mark.parametrize("module", ["flexctl.lti.loops", "flexctl.synthesis.weights", "flexctl.lti.modal"])
def test_docstring_examples_run(module):
    """The Examples blocks of the LTI loop helpers and of the mixed-sensitivity weights are doctests."""
    import doctest
    import importlib

    res = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted > 0
