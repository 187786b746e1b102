"""LMI H-infinity synthesis: closed-form optimal gammas, published problems, Riccati cross-checks."""
import control
import numpy as np
import pytest

from flexctl.exceptions import SynthesisError
from flexctl.lti.norms import hinf_norm
from flexctl.synthesis.hinf_lmi import hinf_state_feedback, hinfsyn_lmi
from flexctl.synthesis import hinf_scaling as S
from flexctl.synthesis.hinf_scaling import balance_plant, balanced_system
from flexctl.synthesis.weights import mixed_sensitivity_plant
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()


def scalar_plant(a: float) -> control.StateSpace:
    """x' = a x + w1 + u, z = [x; u], y = x + w2 (Zhou, Doyle & Glover's scalar problem).

    Riccati solution: X(g) = Y(g) = 1 / (sqrt(a^2 + 1 - g^-2) - a); the coupling
    condition X < g gives the optimal gamma in closed form, g_opt = a + sqrt(a^2 + 2).
    """
    return control.ss([[a]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
                      [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def skogestad_plant() -> control.StateSpace:
    """S/KS mixed sensitivity of Skogestad & Postlethwaite (2005), Sec. 2.8 (gamma_opt = 1.37):
    G = 200/((10s+1)(0.05s+1)^2), W1 = (s/M + wb)/(s + wb A), M=1.5, wb=10, A=1e-4, W2 = 1."""
    G = control.ss(control.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1]))))
    W1 = control.ss(control.tf([1 / 1.5, 10], [1, 10 * 1e-4]))
    W2 = control.ss([], [], [], [[1.0]])
    P, _, _ = mixed_sensitivity_plant(G, W1, W2)
    return P


@pytest.mark.parametrize("a", [1.0, -1.0, 2.0])
def test_scalar_problem_closed_form_gamma(a):
    g_opt = a + np.sqrt(a * a + 2.0)
    r = hinfsyn_lmi(scalar_plant(a), 1, 1, backoff=0.01)
    assert r.gamma_lmi == pytest.approx(g_opt, rel=1e-4)
    # the controller is built at the backed-off level and checked independently
    assert r.gamma_design == pytest.approx(1.01 * r.gamma_lmi, rel=1e-12)
    assert g_opt * (1 - 1e-6) <= r.gamma <= r.gamma_design * (1 + 1e-6)
    assert r.gamma == pytest.approx(hinf_norm(r.closed_loop)[0], rel=1e-6)
    assert r.method == "direct" and r.status == "optimal" and r.controller.nstates == 1


def test_bisection_agrees_with_direct_minimization():
    a = 1.0
    r = hinfsyn_lmi(scalar_plant(a), 1, 1, method="bisection", gamma_tol=1e-4)
    assert r.method == "bisection" and r.n_sdp > 5
    assert r.gamma_lmi == pytest.approx(a + np.sqrt(3.0), rel=2e-4)


def test_skogestad_published_gamma():
    r = hinfsyn_lmi(skogestad_plant(), 1, 1)
    assert r.gamma_lmi == pytest.approx(1.37, abs=0.006)
    assert r.gamma <= r.gamma_design * (1 + 1e-6)
    assert np.max(np.linalg.eigvals(r.closed_loop.A).real) < 0
    assert r.cond_X >= 1 and r.cond_Y >= 1 and r.cond_IXY >= 1


@pytest.mark.parametrize("make", [lambda: scalar_plant(1.0), lambda: scalar_plant(-1.0), skogestad_plant])
def test_cross_check_riccati_sb10ad(make):
    pytest.importorskip("slycot")
    P = make()
    _, cl, gam, _ = control.hinfsyn(P, 1, 1)
    r = hinfsyn_lmi(P, 1, 1)
    assert abs(r.gamma_lmi - gam) / gam < 0.02
    assert abs(r.gamma - gam) / gam < 0.02


@pytest.mark.parametrize("a", [-1.0, -2.0])
def test_state_feedback_closed_form(a):
    # x' = a x + w + u, z = [x; u], u = k x: ||T|| = sqrt(1+k^2)/|a+k|, minimized at k = 1/a
    P = control.ss([[a]], [[1.0, 1.0]], [[1.0], [0.0]], [[0.0, 0.0], [0.0, 1.0]])
    r = hinf_state_feedback(P, 1)
    assert r.gamma_lmi == pytest.approx(1.0 / np.sqrt(1 + a * a), rel=1e-4)
    k = r.K[0, 0]
    assert r.gamma == pytest.approx(np.sqrt(1 + k * k) / abs(a + k), rel=1e-6)
    assert r.gamma <= r.gamma_design * (1 + 1e-6)


def test_d12_rank_is_reported():
    P = control.ss([[1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [1.0, 0.0]])  # D12 = 0
    with pytest.raises(SynthesisError, match="D12"):
        hinfsyn_lmi(P, 1, 1)


def test_unstabilizable_is_reported():
    # unstable mode x2 (pole +1) not reached by u
    A = np.diag([-1.0, 1.0])
    B = np.array([[1.0, 1.0], [1.0, 0.0]])
    C = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    D = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    with pytest.raises(SynthesisError, match="not stabilizable"):
        hinfsyn_lmi(control.ss(A, B, C, D), 1, 1)


def test_infeasible_gamma_range_is_reported():
    with pytest.raises(SynthesisError, match=r"gamma.*\[0, 2\.0\]"):
        hinfsyn_lmi(scalar_plant(1.0), 1, 1, gamma_max=2.0)   # optimum 2.732


def test_unknown_method_lists_valid_ones():
    with pytest.raises(ValueError, match="'direct', 'bisection'"):
        hinfsyn_lmi(scalar_plant(1.0), 1, 1, method="newton")
    with pytest.raises(ValueError, match="CLARABEL"):
        hinfsyn_lmi(scalar_plant(1.0), 1, 1, solver="MOSEK")


def test_balance_plant_keeps_the_transfer_function():
    rng = np.random.default_rng(3)
    T = np.diag([1e-3, 1.0, 1e3])
    A0 = rng.standard_normal((3, 3)) - 3 * np.eye(3)
    A, B, C = np.linalg.solve(T, A0 @ T), np.linalg.solve(T, rng.standard_normal((3, 2))), rng.standard_normal((2, 3)) @ T
    d = balance_plant(A, B, C)
    assert np.allclose(np.log2(d), np.round(np.log2(d)))
    Ab, Bb, Cb = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    s = 2.0j
    G0 = C @ np.linalg.solve(s * np.eye(3) - A, B)
    G1 = Cb @ np.linalg.solve(s * np.eye(3) - Ab, Bb)
    assert np.allclose(G0, G1, rtol=1e-12)
    spread = lambda M: np.max(np.abs(M)) / np.min(np.abs(M[np.abs(M) > 0]))
    assert spread(Ab) < spread(A) / 1e3


# ----------------------------------------------------------------------------- numerics of the synthesis
def _scaled(P, nmeas=1, ncon=1):
    return S.scale_plant(S.partition(P, nmeas, ncon))[0]


def test_riccati_coordinates_balance_the_two_h2_solutions():
    import scipy.linalg as la

    g = _scaled(skogestad_plant())
    T, Ti = S.riccati_coordinates(g)
    assert np.allclose(T @ Ti, np.eye(4), atol=1e-10)
    A, B1, B2, C1, C2, D12, D21 = (g[k] for k in ("A", "B1", "B2", "C1", "C2", "D12", "D21"))
    X2 = la.solve_continuous_are(A, B2, C1.T @ C1, D12.T @ D12, s=C1.T @ D12)
    Y2 = la.solve_continuous_are(A.T, C2.T, B1 @ B1.T, D21 @ D21.T, s=B1 @ D21.T)
    e = S.RIC_REG * max(np.linalg.eigvalsh(X2)[-1], np.linalg.eigvalsh(Y2)[-1])
    Sx = T.T @ (X2 + e * np.eye(4)) @ T
    Sy = Ti @ (Y2 + e * np.eye(4)) @ Ti.T
    sig = np.diag(Sx)
    assert np.allclose(Sx, np.diag(sig), atol=1e-9 * sig.max())
    assert np.allclose(Sy, np.diag(sig), atol=1e-9 * sig.max())
    # the transfer function is unchanged
    gb = S.transform_states(g, T, Ti)
    s = 3.0j
    G0 = C1 @ np.linalg.solve(s * np.eye(4) - A, B1)
    G1 = gb["C1"] @ np.linalg.solve(s * np.eye(4) - gb["A"], gb["B1"])
    assert np.allclose(G0, G1, rtol=1e-9)
    # no measurement: no filter Riccati equation, the caller keeps the diagonal scaling
    assert S.riccati_coordinates({**g, "C2": np.zeros((0, 4)), "D21": np.zeros((0, 1))}) is None


@pytest.mark.parametrize("strictly_proper", [False, True])
def test_explicit_ahat_satisfies_the_full_change_of_variables_lmi(strictly_proper):
    """With Ahat from _ahat, the full (2n+m1+p1) LMI is negative wherever L_X and L_Y are (Schur argument)."""
    import cvxpy as cp

    from flexctl.synthesis import hinf_lmi as H

    g = _scaled(skogestad_plant())
    g = S.transform_states(g, *S.riccati_coordinates(g))
    lmi = H._OutputFeedbackLMI(g, strictly_proper)
    gd = 1.45                                   # above the optimum 1.37: strictly feasible
    sm = cp.Variable()
    cp.Problem(cp.Maximize(sm), lmi.constraints(gd, 1.0, sm) + [lmi.X << 1e5 * np.eye(4), lmi.Y << 1e5 * np.eye(4)]
               ).solve(solver="CLARABEL")
    assert sm.value > 0
    v = lmi.values(gd)
    A, B1, B2, C1, C2, D11, D12, D21 = (g[k] for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21"))
    X, Y, Ah, Bh, Ch, Dh = (v[k] for k in ("X", "Y", "Ah", "Bh", "Ch", "Dh"))
    if strictly_proper:
        assert np.all(Dh == 0)
    M11 = A @ X + X @ A.T + B2 @ Ch + (B2 @ Ch).T
    M21 = Ah + (A + B2 @ Dh @ C2).T
    M22 = A.T @ Y + Y @ A + Bh @ C2 + (Bh @ C2).T
    M31, M32 = (B1 + B2 @ Dh @ D21).T, (Y @ B1 + Bh @ D21).T
    M41, M42, M43 = C1 @ X + D12 @ Ch, C1 + D12 @ Dh @ C2, D11 + D12 @ Dh @ D21
    I1, I2 = np.eye(B1.shape[1]), np.eye(C1.shape[0])
    L = np.block([[M11, M21.T, M31.T, M41.T], [M21, M22, M32.T, M42.T],
                  [M31, M32, -gd * I1, M43.T], [M41, M42, M43, -gd * I2]])
    LX = np.block([[M11, M31.T, M41.T], [M31, -gd * I1, M43.T], [M41, M43, -gd * I2]])
    LY = np.block([[M22, M32.T, M42.T], [M32, -gd * I1, M43.T], [M42, M43, -gd * I2]])
    worst = max(np.linalg.eigvalsh(LX)[-1], np.linalg.eigvalsh(LY)[-1])
    assert worst < 0
    assert np.linalg.eigvalsh(0.5 * (L + L.T))[-1] < 0
    # and the rebuilt controller meets the level it was built for
    AK, BK, CK, DK = H._reconstruct(g, v)
    parts = {**g}
    cl = H._closed_loop(parts, control.ss(AK, BK, CK, DK))
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert hinf_norm(cl)[0] < gd


def test_two_sdps_and_their_timings_are_reported():
    r = hinfsyn_lmi(skogestad_plant(), 1, 1, rebuild="always")
    assert r.n_sdp == 2 and r.backoff == 0.01 and r.scaling["coordinates"] == "riccati_balanced"
    assert r.scaling["rebuilt_from"] == "max_margin" and r.lmi_margin > 0
    rows = r.timings["sdp"]
    assert [x["sdp"].split(" at")[0] for x in rows] == ["minimize gamma", "max margin"]
    assert r.timings["sdp_wall_s"] == pytest.approx(sum(x["wall_s"] for x in rows))
    assert all(0 <= x["solver_s"] <= x["wall_s"] and x["iterations"] > 0 for x in rows)
    s = r.summary()
    assert s["n_sdp"] == 2 and s["lmi_coordinates"] == "riccati_balanced" and s["rebuilt_from"] == "max_margin"
    assert s["sdp_solver_time_s"] + s["sdp_compile_time_s"] == pytest.approx(r.timings["sdp_wall_s"])


def test_minimizing_solution_is_kept_when_it_meets_the_backed_off_level():
    # one SDP: the controller rebuilt from the minimum meets (1 + backoff) gamma_lmi, checked independently
    P = skogestad_plant()
    r = hinfsyn_lmi(P, 1, 1)
    assert r.n_sdp == 1 and r.scaling["rebuilt_from"] == "minimum" and r.lmi_margin == 0.0
    assert r.gamma_design == pytest.approx(1.01 * r.gamma_lmi, rel=1e-12)
    assert r.gamma <= r.gamma_design * (1 + 1e-6)
    assert r.gamma == pytest.approx(hinf_norm(r.closed_loop)[0], rel=1e-6)
    # with no tolerance above the minimum (backoff 0) the same solution is kept only if it meets gamma_lmi
    r0 = hinfsyn_lmi(P, 1, 1, backoff=0.0)
    assert r0.gamma <= r0.gamma_design * (1 + 1e-6)
    with pytest.raises(ValueError, match="'if_needed', 'always'"):
        hinfsyn_lmi(P, 1, 1, rebuild="sometimes")


def test_backoff_grows_by_four_while_the_reconstruction_is_rejected():
    # cond(I - XY) >= 1 always, so cond_limit = 0.5 rejects every attempt: 1 %, 4 %, 16 %, 64 %
    r = hinfsyn_lmi(skogestad_plant(), 1, 1, cond_limit=0.5)
    assert r.backoff == pytest.approx(0.64)
    assert r.n_sdp == 2 + 4        # the ill-conditioned minimum is also re-minimized in its balanced coordinates
    assert r.gamma_design == pytest.approx(1.64 * r.gamma_lmi, rel=1e-12)
    assert r.gamma <= r.gamma_design * (1 + 1e-6)


def test_solution_balanced_fallback_when_the_riccati_coordinates_are_unavailable(monkeypatch):
    from flexctl.synthesis import hinf_lmi as H

    monkeypatch.setattr(H, "riccati_coordinates", lambda g: None)
    r = hinfsyn_lmi(skogestad_plant(), 1, 1)
    assert r.scaling["coordinates"].startswith("diagonal")
    assert r.gamma_lmi == pytest.approx(1.37, abs=0.006)
    assert r.gamma <= r.gamma_design * (1 + 1e-6)


@pytest.mark.parametrize("strictly_proper", [False, True])
def test_skogestad_strictly_proper_within_2pct_of_riccati(strictly_proper):
    pytest.importorskip("slycot")
    P = skogestad_plant()
    _, _, gam, _ = control.hinfsyn(P, 1, 1)
    r = hinfsyn_lmi(P, 1, 1, strictly_proper=strictly_proper)
    assert abs(r.gamma_lmi - gam) / gam < 0.02 and abs(r.gamma - gam) / gam < 0.02
    if strictly_proper:
        assert np.count_nonzero(np.asarray(r.controller.D)) == 0


@pytest.mark.slow
def test_seed_design_synthesis_is_deterministic_and_matches_riccati():
    """The seed design's generalized plant (designs/hinf.toml, 28 states): repeated syntheses give the
    same gamma (single-threaded solver), one SDP (the minimizing solution's controller meets the
    backed-off level), the controller stabilizes, LMI gamma within 2 % of SB10AD.

    SB10AD runs on the Osborne-balanced plant (:func:`balance_plant`, same transfer function): on the
    raw coordinates its X-Riccati is so badly conditioned that the gamma it reports (5.36 on the
    30-state plant) is not the norm its own controller achieves (6.48); balanced it reports 4.6326
    and its controller achieves it."""
    from pathlib import Path

    from flexctl.design import load_design
    from flexctl.pipeline import modal_for, reduce_for
    from flexctl.synthesis.hinf import design_generalized_plant

    spec = load_design(Path(__file__).resolve().parents[1] / "designs" / "hinf.toml")
    s = spec.controller_settings
    hd = design_generalized_plant(reduce_for(spec, CACHE).system, spec.measurements.outputs, s,
                                  modal=modal_for(spec.arm, CACHE), file=spec.file)
    assert hd.plant.nstates == 28
    kw = dict(backoff=s["backoff"], gamma_tol=s["gamma_tol"], strictly_proper=s["strictly_proper"],
              rebuild=s["rebuild"])
    runs = [hinfsyn_lmi(hd.plant, hd.nmeas, hd.ncon, **kw) for _ in range(2)]
    g0 = runs[0].gamma_lmi
    for r in runs:
        assert r.gamma_lmi == pytest.approx(g0, rel=1e-6) and r.gamma == pytest.approx(runs[0].gamma, rel=1e-6)
        assert r.n_sdp == 1 and r.scaling["rebuilt_from"] == "minimum" and r.backoff == s["backoff"]
        assert np.max(np.linalg.eigvals(r.closed_loop.A).real) < 0
        assert r.gamma <= r.gamma_design * (1 + 1e-6)
    pytest.importorskip("slycot", reason="Riccati cross-check needs slycot")
    Pb = balanced_system(hd.plant)
    _, _, gam, _ = control.hinfsyn(Pb, hd.nmeas, hd.ncon)
    assert abs(g0 - gam) / gam < 0.02 and abs(runs[0].gamma - gam) / gam < 0.02
