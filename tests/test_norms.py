"""H-infinity norm: closed forms, a refined dense grid, and SLICOT AB13DD."""
import control
import numpy as np
import pytest

from flexctl.lti import hinf_norm, sigma_max


def _second_order(w: float, zeta: float) -> control.StateSpace:
    return control.ss(control.tf([w**2], [1.0, 2 * zeta * w, w**2]))


def _lightly_damped_mimo(seed: int = 3, n_modes: int = 6, p: int = 3, m: int = 2) -> control.StateSpace:
    """A modal MIMO system with close, lightly damped modes (hard for a coarse grid)."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(5.0, 200.0, n_modes))
    w[1] = w[0] * 1.01                                  # two close modes
    zeta = rng.uniform(0.001, 0.02, n_modes)
    A = np.zeros((2 * n_modes, 2 * n_modes))
    for k in range(n_modes):
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[0.0, w[k]], [-w[k], -2 * zeta[k] * w[k]]]
    B = rng.standard_normal((2 * n_modes, m))
    C = rng.standard_normal((p, 2 * n_modes))
    return control.ss(A, B, C, np.zeros((p, m)))


def _refined_grid_peak(sys: control.StateSpace) -> float:
    """Dense log grid, then golden-section refinement around every local maximum."""
    w = np.logspace(-1, 3.5, 20001)
    s = sigma_max(sys, w)
    best = s.max()
    for i in np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1:
        a, b = w[i - 1], w[i + 1]
        g = (np.sqrt(5) - 1) / 2
        for _ in range(80):
            c, d = b - g * (b - a), a + g * (b - a)
            if sigma_max(sys, [c])[0] > sigma_max(sys, [d])[0]:
                b = d
            else:
                a = c
        best = max(best, sigma_max(sys, [0.5 * (a + b)])[0])
    return float(best)


def test_first_order_lag():
    g, w = hinf_norm(control.tf([1.0], [1.0, 1.0]))
    assert g == pytest.approx(1.0, rel=1e-12)
    assert w == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("zeta", [0.5, 0.1, 0.02, 0.002])
def test_second_order_closed_form(zeta):
    wn = 37.0
    g, w = hinf_norm(_second_order(wn, zeta), rtol=1e-7)
    exact = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2))
    assert g == pytest.approx(exact, rel=2e-7)
    assert g <= exact * (1 + 1e-12)                      # a lower bound, certified to rtol
    assert w == pytest.approx(wn * np.sqrt(1 - 2 * zeta**2), rel=1e-5)


def test_rtol_is_honoured():
    exact = 1.0 / (2 * 0.002 * np.sqrt(1 - 0.002**2))
    for rtol in (1e-3, 1e-5, 1e-8):
        g = hinf_norm(_second_order(5.0, 0.002), rtol=rtol, return_frequency=False)
        assert exact * (1 - 2 * rtol) <= g <= exact * (1 + 1e-12)


def test_feedthrough_and_peak_at_infinity():
    g, w = hinf_norm(control.tf([1.0, 2.0], [1.0, 1.0]))      # (s+2)/(s+1): 2 at DC
    assert g == pytest.approx(2.0, rel=1e-10) and w == pytest.approx(0.0, abs=1e-9)
    g, w = hinf_norm(control.tf([2.0, 1.0], [1.0, 1.0]))      # (2s+1)/(s+1): 2 at infinity
    assert g == pytest.approx(2.0, rel=1e-10) and np.isinf(w)


def test_band_limited_peak_is_band_edge():
    wn, zeta = 100.0, 0.01
    g, w = hinf_norm(_second_order(wn, zeta), band=(0.0, 50.0))
    exact = wn**2 / abs(wn**2 - 50.0**2 + 2j * zeta * wn * 50.0)
    assert g == pytest.approx(exact, rel=1e-9) and w == pytest.approx(50.0)


def test_mimo_against_refined_grid():
    sys = _lightly_damped_mimo()
    g, w = hinf_norm(sys, rtol=1e-8)
    grid = _refined_grid_peak(sys)
    assert g >= grid * (1 - 1e-9)                         # never below a point evaluation
    assert g == pytest.approx(grid, rel=1e-7)
    assert sigma_max(sys, [w])[0] == pytest.approx(g, rel=1e-12)


def test_mimo_band_norm_against_grid():
    sys = _lightly_damped_mimo(seed=11)
    poles = np.sort(np.abs(np.linalg.eigvals(sys.A).imag))[::2]
    band = (0.0, 0.5 * (poles[2] + poles[3]))               # the first three resonances only
    g, w = hinf_norm(sys, rtol=1e-8, band=band)
    grid = np.linspace(*band, 400001)
    s = sigma_max(sys, grid)
    assert band[0] <= w <= band[1]
    assert g >= s.max() * (1 - 1e-12)
    assert g == pytest.approx(s.max(), rel=1e-5)              # grid spacing limits the grid value
    assert g <= hinf_norm(sys, rtol=1e-8)[0] * (1 + 1e-12)


@pytest.mark.parametrize("bad, match", [
    (control.tf([1.0], [1.0, -1.0]), "not stable"),
    (control.tf([1.0], [1.0, 0.0]), "not stable"),             # integrator: pole at 0
    (control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), "improper"),
    (control.ss(control.tf([1.0], [1.0, -0.5], 0.1)), "continuous-time"),
])
def test_rejects_infinite_or_unsupported(bad, match):
    with pytest.raises(ValueError, match=match):
        hinf_norm(bad)


@pytest.mark.slycot
def test_against_slicot_ab13dd():
    pytest.importorskip("slycot")
    np.random.seed(7)                                     # control.rss draws from numpy's global RNG
    for sys in (_lightly_damped_mimo(seed=5, n_modes=10), control.rss(25, 3, 2, strictly_proper=False)):
        if np.any(np.linalg.eigvals(sys.A).real >= -1e-9):
            continue
        g, w = hinf_norm(sys, rtol=1e-9)
        g_ref, w_ref = control.linfnorm(sys, tol=1e-12)
        assert g == pytest.approx(float(g_ref), rel=1e-8)
        assert sigma_max(sys, [w])[0] == pytest.approx(g, rel=1e-8)


@pytest.mark.parametrize("route", ["dense", "schur"])
@pytest.mark.parametrize("zeta", [0.1, 0.01, 0.002])
def test_defective_system_by_the_dense_and_schur_routes(zeta, route, monkeypatch):
    """Three equal lightly damped pairs in series (``A`` defective: its eigenvectors are not a basis,
    as with a weight's repeated poles): the eigenvector route is refused, the gains come from dense
    solves (6 states: the default) or, above the dense route's size, from the complex Schur form,
    and equal the closed form ``(wn^2 / (wn^2 - w^2 + 2 j zeta wn w))^3`` to 1e-9 of the peak (far
    inside the ``cond(V) < 1e8`` the eigenvector route is allowed), and the norm, its value from a
    dense solve at the peak, is ``(1 / (2 zeta sqrt(1 - zeta^2)))^3`` at ``wn sqrt(1 - 2 zeta^2)``
    to the norm's tolerance and never above it (1e-12)."""
    import flexctl.lti.norms as norms
    from flexctl.lti.norms import _Evaluator

    if route == "schur":
        monkeypatch.setattr(norms, "_DENSE_MAX_STATES", 0)
    wn = 37.0
    g2 = _second_order(wn, zeta)
    sys = control.ss(control.series(g2, g2, g2))
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    ev = _Evaluator.build(A, B, C, D)
    assert ev.lam is None and ev.bd is None and (ev.T is not None) == (route == "schur") and ev.dense == (route == "dense")
    wpk = wn * np.sqrt(1 - 2 * zeta**2)
    w = np.concatenate([np.geomspace(0.1, 1e4, 60), wpk * (1 + zeta * np.linspace(-2, 2, 9))])
    exact = (wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w)) ** 3
    assert np.max(np.abs(ev.response(w)[:, 0, 0] - exact)) < 1e-9 * np.max(np.abs(exact))
    g, wp = hinf_norm(sys, rtol=1e-7)
    peak = (1.0 / (2 * zeta * np.sqrt(1 - zeta**2))) ** 3
    assert g == pytest.approx(peak, rel=2e-7) and g <= peak * (1 + 1e-12)
    assert wp == pytest.approx(wpk, rel=1e-5)


# ------------------------------------------------------------------ loops of a modal plant: the border route
def _modal_loop(seed: int = 2, n_modes: int = 40) -> control.StateSpace:
    """A collocated modal plant (one rigid-body mode, ``n_modes`` lightly damped ones; 2 inputs,
    2 outputs) closed with a strictly proper PD controller with a double lag (4 states): the
    loop ``w -> y`` with ``w`` added to the torques.  Its state matrix is one connected block of
    ``2 n_modes + 6`` states: the modes are coupled only through the controller's states and the
    rigid-body mode, the border."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(3.0, 400.0, n_modes))
    zeta = rng.uniform(0.002, 0.02, n_modes)
    n = 2 * (n_modes + 1)
    A = np.zeros((n, n))
    A[0, 1] = 1.0                                          # rigid-body mode
    for k in range(n_modes):
        i = 2 * (k + 1)
        A[i:i + 2, i:i + 2] = [[0.0, 1.0], [-w[k] ** 2, -2 * zeta[k] * w[k]]]
    phi = np.vstack([[1.0, 0.6], 0.3 * rng.standard_normal((n_modes, 2))])   # mode shapes at the 2 actuators
    B = np.zeros((n, 2))
    B[1::2] = phi
    C = np.zeros((2, n))
    C[:, 0::2] = phi.T                                     # collocated positions
    G = control.ss(A, B, C, np.zeros((2, 2)))
    lag = control.tf([1.0], [0.01, 1.0])
    K = control.ss(control.append(*(control.tf([3.0, 20.0], [1.0]) * lag * lag for _ in range(2))))
    return control.feedback(G, K)                          # u = w - K y


def _loop_arrays(sys):
    return tuple(np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))


def test_border_split_of_a_modal_loop():
    """The loop's states split into the 40 damped modes (2x2 blocks) and a border of the 4 controller
    states and the rigid-body mode (its block is singular at w = 0, so it is not eliminated)."""
    from flexctl.lti.norms import _border_split

    cl = _modal_loop()
    A = _loop_arrays(cl)[0]
    assert np.max(np.linalg.eigvals(A).real) < 0
    pairs, singles, border = _border_split(A, A.shape[0] // 4)
    # states [x_G; x_K]: the rigid-body mode first, the controller's 4 states last
    assert border.tolist() == [0, 1, 82, 83, 84, 85]
    assert pairs.shape == (40, 2) and singles.size == 0
    assert sorted(pairs.ravel().tolist()) == list(range(2, 82))
    # every kept pair is one mode (z, z') and not coupled to any other kept state
    kept = pairs.ravel()
    sub = A[np.ix_(kept, kept)].copy()
    for i, j in pairs:
        sub[np.ix_(np.searchsorted(kept, [i, j]), np.searchsorted(kept, [i, j]))] = 0.0
    assert not np.any(sub)
    poles = np.concatenate([np.linalg.eigvals(A[np.ix_(p, p)]) for p in pairs])
    assert np.all(-poles.real >= 1e-4 * np.abs(poles))
    # a state matrix that needs more border than allowed is refused
    assert _border_split(np.ones((10, 10)), 3) is None


def test_border_route_matches_a_dense_solve():
    """The border route's G(jw) (blocks eliminated in closed form, the border's 6 x 6 solve) equals
    the dense LU solve of (jw I - A) X = B to 1e-11 of the response's size, on a log grid and at
    every pole's frequency, where the modes' blocks are nearly singular."""
    from flexctl.lti.norms import _Evaluator

    A, B, C, D = _loop_arrays(_modal_loop())
    ev = _Evaluator.build(A, B, C, D)
    assert ev.bd is not None and ev.bd.nb == 6
    poles = np.linalg.eigvals(A)
    assert np.allclose(np.sort_complex(ev.poles), np.sort_complex(poles), rtol=1e-10, atol=1e-12)
    w = np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 200), np.abs(poles.imag)])
    fast, dense = ev.response(w), ev.response(w, exact=True)
    scale = np.abs(dense).max(axis=(1, 2))
    assert np.max(np.abs(fast - dense).max(axis=(1, 2)) / scale) < 1e-11


def _eig_grid_peak(sys: control.StateSpace) -> float:
    """max sigma_max on a log grid plus 201 points across +-10 |Re p| of every pole, through the
    eigen-decomposition of A (independent of hinf_norm's evaluators), refined by golden sections
    around the 5 largest grid values."""
    A, B, C, D = _loop_arrays(sys)
    lam, V = np.linalg.eig(A)
    Bv, Cv = np.linalg.solve(V, B.astype(complex)), C @ V

    def smax(x):
        x = np.atleast_1d(x)
        G = np.einsum("pn,fn,nm->fpm", Cv, 1.0 / (1j * x[:, None] - lam[None, :]), Bv) + D[None]
        return np.linalg.svd(G, compute_uv=False)[:, 0]
    w = [np.geomspace(1e-3, 1e4, 20000)] + [a + np.linspace(-10 * b, 10 * b, 201)
                                            for a, b in zip(np.abs(lam.imag), np.abs(lam.real)) if a > 0]
    w = np.unique(np.concatenate(w))
    w = w[w > 0]
    s = smax(w)
    best = s.max()
    for i in np.argsort(s)[-5:]:
        a, b = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
        r = (np.sqrt(5) - 1) / 2
        for _ in range(60):
            c, d = b - r * (b - a), a + r * (b - a)
            if smax(c)[0] > smax(d)[0]:
                b = d
            else:
                a = c
        best = max(best, smax(0.5 * (a + b))[0])
    return float(best)


def test_modal_loop_norm_against_an_eigen_grid():
    """The loop's norm (border route) equals an independent refined grid maximum to 1e-7, the grid
    never above (1 + rtol) gamma, and the gain at the returned frequency (dense solve) is gamma."""
    cl = _modal_loop()
    rtol = 1e-8
    g, w = hinf_norm(cl, rtol=rtol)
    grid = _eig_grid_peak(cl)
    assert grid <= g * (1 + rtol)
    assert g == pytest.approx(grid, rel=1e-7)
    A, B, C, D = _loop_arrays(cl)
    direct = np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D, compute_uv=False)[0]
    assert direct == pytest.approx(g, rel=1e-12)


@pytest.mark.slycot
def test_modal_loop_norm_against_slicot_ab13dd():
    pytest.importorskip("slycot")
    for seed, n_modes in ((2, 40), (5, 60)):
        cl = _modal_loop(seed, n_modes)
        g, w = hinf_norm(cl, rtol=1e-9)
        g_ref, w_ref = control.linfnorm(cl, tol=1e-12)
        assert g == pytest.approx(float(g_ref), rel=1e-8)


def _scaled_modes(t: float):
    """Two modes in the balanced block form [[-s, w], [-w, -s]] (A already balanced), each driving its
    own output; the first mode's states scaled by ``t``, the second's by ``1/t``: the same transfer
    matrix diag(g1, g2), ``B`` and ``C`` entries spread over ``t^2``."""
    wn, zeta, k = np.array([10.0, 40.0]), np.array([0.005, 0.01]), np.array([1.0, 2.0])
    A = np.zeros((4, 4))
    B, C = np.zeros((4, 2)), np.zeros((2, 4))
    for i, (w, z, kk, s) in enumerate(zip(wn, zeta, k, (t, 1.0 / t))):
        sig, wd = z * w, w * np.sqrt(1 - z**2)
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[-sig, wd], [-wd, -sig]]
        # g(s) = kk w^2 / (s^2 + 2 z w s + w^2) = c (sI - A_i)^-1 b with b = [0, kk w^2 / wd], c = [1, 0]
        B[2 * i + 1, i] = kk * w**2 / wd / s
        C[i, 2 * i] = s
    return A, B, C, np.zeros((2, 2)), wn, zeta, k


@pytest.mark.parametrize("t", [1.0, 1e4, 1e8])
def test_hamiltonian_crossings_of_a_badly_scaled_realization(t):
    """The frequencies where gamma is a singular value, from the Hamiltonian's imaginary
    eigenvalues, against the closed form (|g_i(jw)| = gamma: a quadratic in w^2), whatever the
    spread of the realization's state scales (A already balanced, B and C spread by t^2): none just
    above the peak, the exact four at half the peak of the first mode.  (A tolerance scaled by the
    unbalanced Hamiltonian's norm counts all eight eigenvalues as imaginary from t = 1e4 on.)"""
    from flexctl.lti.norms import _axis_frequencies

    A, B, C, D, wn, zeta, k = _scaled_modes(t)
    peaks = k / (2 * zeta * np.sqrt(1 - zeta**2))
    assert _axis_frequencies(A, B, C, D, peaks.max() * (1 + 1e-6)).size == 0
    g = 0.5 * peaks[0]                                    # below both peaks: two crossings per mode
    exact = []
    for w, z, kk in zip(wn, zeta, k):
        # g^2 ((w^2 - x)^2 + 4 z^2 w^2 x) = kk^2 w^4, x = frequency^2
        x = np.roots([g**2, g**2 * (4 * z**2 * w**2 - 2 * w**2), g**2 * w**4 - kk**2 * w**4])
        exact += list(np.sqrt(x.real))
    got = _axis_frequencies(A, B, C, D, g)
    assert got.size == 4
    assert np.allclose(got, np.sort(exact), rtol=1e-9)
    gam, wp = hinf_norm(control.ss(A, B, C, D), rtol=1e-9)
    assert gam == pytest.approx(peaks.max(), rel=1e-9) and gam <= peaks.max() * (1 + 1e-12)


@pytest.mark.parametrize("bracket", [(900.0, 1100.0), (999.0, 1001.0), (0.0, 2000.0)])
def test_refinement_reaches_a_sharp_peak_to_rounding(bracket):
    """A resonance with zeta = 1e-3 at 1000 rad/s: the gain falls by (dw / (zeta w))^2 off its peak, so
    a frequency off by Brent's resolution in the frequency itself (sqrt(eps) |w| ~ 1.5e-5) costs up
    to ~1e-12; searched in the bracket's own coordinate (and again around the first maximum) the
    bounded search reaches the closed-form peak to 1e-14, from any bracket around it."""
    from flexctl.lti.norms import _Evaluator, _refine

    zeta, wn = 1e-3, 1e3
    A, B, C, D = _loop_arrays(_second_order(wn, zeta))
    ev = _Evaluator.build(A, B, C, D)
    lo, hi = bracket
    w, g = _refine(ev, lo, hi, lo, float(ev.sigma(np.array([lo]))[0]))
    exact = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2))
    assert g == pytest.approx(exact, rel=1e-14)
    assert w == pytest.approx(wn * np.sqrt(1 - 2 * zeta**2), rel=1e-11)
