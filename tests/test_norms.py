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


@pytest.mark.parametrize("zeta", [0.1, 0.01, 0.002])
def test_defective_system_by_the_schur_route(zeta):
    """Three equal lightly damped pairs in series (``A`` defective: its eigenvectors are not a basis,
    as with a weight's repeated poles): the eigenvector route is refused, the gains come from the
    complex Schur form and equal the closed form ``(wn^2 / (wn^2 - w^2 + 2 j zeta wn w))^3`` to 1e-9
    of the peak (far inside the ``cond(V) < 1e8`` the eigenvector route is allowed), and the norm, its
    value from a dense solve at the peak, is ``(1 / (2 zeta sqrt(1 - zeta^2)))^3`` at
    ``wn sqrt(1 - 2 zeta^2)`` to the norm's tolerance and never above it (1e-12)."""
    from flexctl.lti.norms import _Evaluator

    wn = 37.0
    g2 = _second_order(wn, zeta)
    sys = control.ss(control.series(g2, g2, g2))
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    ev = _Evaluator.build(A, B, C, D)
    assert ev.lam is None and ev.T is not None
    wpk = wn * np.sqrt(1 - 2 * zeta**2)
    w = np.concatenate([np.geomspace(0.1, 1e4, 60), wpk * (1 + zeta * np.linspace(-2, 2, 9))])
    exact = (wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w)) ** 3
    assert np.max(np.abs(ev.response(w)[:, 0, 0] - exact)) < 1e-9 * np.max(np.abs(exact))
    g, wp = hinf_norm(sys, rtol=1e-7)
    peak = (1.0 / (2 * zeta * np.sqrt(1 - zeta**2))) ** 3
    assert g == pytest.approx(peak, rel=2e-7) and g <= peak * (1 + 1e-12)
    assert wp == pytest.approx(wpk, rel=1e-5)
