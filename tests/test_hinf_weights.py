"""Mixed-sensitivity weights, the generalized plant and the measured multiplicative error."""
import control
import numpy as np
import pytest

from flexctl.synthesis.weights import (fit_uncertainty_weight, frequency_response, makeweight,
                                       mixed_sensitivity_plant, multiplicative_error, tf_weight)


def mag(sys, w):
    return np.abs(frequency_response(sys, np.atleast_1d(w)))[0, 0]


@pytest.mark.parametrize("dc, wc, hf", [(100.0, 10.0, 0.5), (0.1, 50.0, 10.0)])
def test_makeweight_gains(dc, wc, hf):
    W = makeweight(dc, wc, hf)
    assert mag(W, 0.0)[0] == pytest.approx(dc, rel=1e-12)
    assert mag(W, wc)[0] == pytest.approx(1.0, rel=1e-12)
    assert mag(W, 1e9)[0] == pytest.approx(hf, rel=1e-6)


def test_makeweight_rejects_gains_on_one_side_of_one():
    with pytest.raises(ValueError, match="one gain above 1"):
        makeweight(2.0, 1.0, 3.0)
    with pytest.raises(ValueError, match="not stable"):
        tf_weight([1.0], [1.0, -1.0])


def test_generalized_plant_closes_to_the_sensitivities():
    # 2x2 plant, static K: T_zr = [W1 S; W2 K S; W3 T], T_zd = [-W1 S G Wd; -W2 T_i Wd; W3 S G Wd]
    G = control.ss(control.tf([[[1.0], [0.5]], [[0.2], [2.0]]], [[[1, 1], [1, 3]], [[1, 2], [1, 1]]]))
    W1 = control.append(makeweight(50, 1, 0.5), makeweight(20, 2, 0.5))
    W2 = control.append(makeweight(0.1, 10, 5), makeweight(0.2, 10, 5))
    W3 = control.append(makeweight(0.2, 5, 10), makeweight(0.3, 5, 10))
    Wd = np.diag([0.3, 0.7])
    P, nmeas, ncon = mixed_sensitivity_plant(G, W1, W2, W3, Wd)
    assert (nmeas, ncon) == (2, 2) and P.ninputs == 6 and P.noutputs == 8
    K = np.array([[2.0, 0.1], [-0.3, 1.5]])
    cl = P.lft(control.ss([], [], [], K))
    w = np.array([0.3, 4.0])
    H = frequency_response(cl, w)
    for k, wk in enumerate(w):
        g = frequency_response(G, np.array([wk]))[:, :, 0]
        w1, w2, w3 = (frequency_response(W, np.array([wk]))[:, :, 0] for W in (W1, W2, W3))
        S = np.linalg.inv(np.eye(2) + g @ K)
        T = g @ K @ S
        expect_r = np.vstack([w1 @ S, w2 @ K @ S, w3 @ T])
        expect_d = np.vstack([-w1 @ S @ g @ Wd, -w2 @ K @ S @ g @ Wd, w3 @ S @ g @ Wd])
        assert np.allclose(H[:, :2, k], expect_r, rtol=1e-10, atol=1e-12)
        assert np.allclose(H[:, 2:, k], expect_d, rtol=1e-10, atol=1e-12)


def test_multiplicative_error_is_exact_and_least_norm():
    rng = np.random.default_rng(0)
    Gr = rng.standard_normal((3, 2, 5)) + 1j * rng.standard_normal((3, 2, 5))
    Gf = Gr + 0.1 * (rng.standard_normal((3, 2, 5)) + 1j * rng.standard_normal((3, 2, 5)))
    s = multiplicative_error(Gf, Gr)
    for k in range(5):
        Delta = (Gf[:, :, k] - Gr[:, :, k]) @ np.linalg.pinv(Gr[:, :, k])
        assert np.allclose((np.eye(3) + Delta) @ Gr[:, :, k], Gf[:, :, k])
        assert s[k] == pytest.approx(np.linalg.norm(Delta, 2), rel=1e-12)


def test_fitted_weight_bounds_the_error():
    w = np.geomspace(1.0, 1e3, 400)
    err = 0.05 * (w / 30.0) ** 2 / np.abs(1 + 1j * w / 300.0) + 2.0 * np.exp(-((np.log(w / 200.0)) ** 2) * 200)
    fit = fit_uncertainty_weight(w, err, order=2, margin=1.1)
    assert np.all(fit.bound >= 1.1 * err * (1 - 1e-12))
    assert np.allclose(mag(fit.system, w), fit.bound, rtol=1e-9)
    # tight somewhere: the least gain that bounds the data
    assert np.min(fit.bound / (1.1 * err)) == pytest.approx(1.0, rel=1e-9)


def test_plateau_fit_levels_off_and_bounds_a_peaked_error():
    # an error that rises to a sharp peak at 400 rad/s and decays above it (truncated modes)
    w = np.geomspace(1.0, 1e4, 3000)
    err = 1e-3 * (w / 10.0) ** 2 / (1 + (w / 300.0) ** 2) + 50.0 / np.abs(1 - (w / 400.0) ** 2 + 0.004j * w / 400.0) * (w / 400.0) ** 2 / (1 + (w / 400.0) ** 2)
    rising = fit_uncertainty_weight(w, err, order=2, margin=1.1, wp=2e4)
    flat = fit_uncertainty_weight(w, err, order=2, margin=1.1, fit_wp=True)
    for fit in (rising, flat):       # (repeated poles: python-control's own evaluation, not eig)
        assert np.all(fit.bound >= 1.1 * err * (1 - 1e-12))
        assert np.allclose(np.abs(control.frequency_response(fit.system, w).magnitude), fit.bound, rtol=1e-6)
    assert flat.wp < 1e4                                   # the upper corner was fitted inside the grid
    # the plateau k (wp/wz)^q is the high-frequency gain of the state-space weight
    assert mag(flat.system, 1e9)[0] == pytest.approx(flat.k * (flat.wp / flat.wz) ** 2, rel=1e-6)
    # far tighter than the rising weight at the top of the grid, never above it where the error peaks
    assert flat.bound[-1] < 0.1 * rising.bound[-1]


def test_disturbance_without_feedthrough_and_masked_states():
    G = control.ss(control.tf([[[1.0], [0.5]], [[0.2], [2.0]]], [[[1, 1], [1, 3]], [[1, 2], [1, 1]]]))
    G = control.ss(G.A, G.B, G.C, np.array([[0.3, 0.1], [0.0, 0.2]]))
    W1 = control.append(makeweight(50, 1, 0.5), makeweight(20, 2, 0.5))
    W2 = control.append(makeweight(0.1, 10, 5), makeweight(0.2, 10, 5))
    Wd = np.diag([0.3, 0.7])
    P1, _, _ = mixed_sensitivity_plant(G, W1, W2, None, Wd)
    P0, _, _ = mixed_sensitivity_plant(G, W1, W2, None, Wd, disturbance_feedthrough=False)
    ng = G.nstates
    # d -> e (last two outputs, inputs 2..3): -G Wd with the feedthrough, -(G - D) Wd without
    assert np.allclose(np.asarray(P1.D)[-2:, 2:4], -np.asarray(G.D) @ Wd)
    assert np.allclose(np.asarray(P0.D)[-2:, 2:4], 0.0)
    # r -> z and u -> (z, e) are unchanged
    for M1, M0 in ((P1.A, P0.A), (P1.C, P0.C)):
        assert np.allclose(M1, M0)
    assert np.allclose(np.asarray(P1.B)[:, [0, 1, 4, 5]], np.asarray(P0.B)[:, [0, 1, 4, 5]])
    mask = np.zeros(ng, bool)
    mask[:2] = True
    Pm, _, _ = mixed_sensitivity_plant(G, W1, W2, None, Wd, disturbance_states=mask)
    Bd, Bd1 = np.asarray(Pm.B)[:ng, 2:4], np.asarray(P1.B)[:ng, 2:4]
    assert np.allclose(Bd[:2], Bd1[:2]) and np.allclose(Bd[2:], 0.0)


def test_additive_error_and_w3_on_the_controls():
    from flexctl.synthesis.weights import additive_error, diag_weight

    G = control.ss(control.tf([[[1.0], [0.5]], [[0.2], [2.0]], [[1.0], [1.0]]],
                              [[[1, 1], [1, 3]], [[1, 2], [1, 1]], [[1, 4], [1, 5]]]))
    Gf = frequency_response(G, np.array([0.0, 1.0]))
    E = np.zeros_like(Gf)
    E[0, 1] = 3.0                                     # a rank-one additive error of norm 3
    assert np.allclose(additive_error(Gf + E, Gf), 3.0)
    W1 = diag_weight([makeweight(50, 1, 0.5)] * 3)
    W2 = diag_weight([makeweight(0.1, 10, 5)] * 2)
    w3 = makeweight(0.1, 10, 10)
    Py, _, _ = mixed_sensitivity_plant(G, W1, W2, diag_weight([w3] * 3))
    Pu, nmeas, ncon = mixed_sensitivity_plant(G, W1, W2, diag_weight([w3] * 2), w3_input="u")
    assert (nmeas, ncon) == (3, 2)
    assert Pu.nstates == Py.nstates - 1 and Pu.noutputs == Py.noutputs - 1
    # z3 = W3 u: u -> z3 is w3 I_2 exactly, r -> z3 is zero
    for s0 in (0.3j, 2.0j, 40.0j):
        H = np.asarray(Pu(s0))
        assert np.allclose(H[5:7, 3:5], np.asarray(w3(s0)) * np.eye(2))     # inputs [r (3); u (2)]
        assert np.allclose(H[5:7, :3], 0.0)
    with pytest.raises(ValueError, match="W3 must be 2x2"):
        mixed_sensitivity_plant(G, W1, W2, diag_weight([w3] * 3), w3_input="u")
    with pytest.raises(ValueError, match="'y' or 'u'"):
        mixed_sensitivity_plant(G, W1, W2, None, w3_input="x")


def test_odd_order_plateau_uses_complex_upper_poles_and_bounds_the_data():
    w = np.geomspace(1.0, 1e4, 3000)
    err = 1e-3 * (w / 10.0) ** 3 / (1 + (w / 300.0) ** 3) + 50.0 / np.abs(1 - (w / 400.0) ** 2 + 0.004j * w / 400.0) * (w / 400.0) ** 2 / (1 + (w / 400.0) ** 2)
    fit = fit_uncertainty_weight(w, err, order=3, margin=1.1, fit_wp=True)
    assert np.all(fit.bound >= 1.1 * err * (1 - 1e-12))
    assert np.allclose(np.abs(control.frequency_response(fit.system, w).magnitude), fit.bound, rtol=1e-6)
    assert fit.system.nstates == 3
    poles = np.linalg.eigvals(np.asarray(fit.system.A))
    if fit.zeta < 1.0:        # one complex pair with that damping ratio and one real pole, all at |wp|
        assert np.sum(np.abs(poles.imag) > 0) == 2
        assert np.allclose(np.abs(poles), fit.wp, rtol=1e-6)
        assert np.min(-poles.real / np.abs(poles)) == pytest.approx(fit.zeta, rel=1e-6)


_REALIZE = """
import json, sys
if sys.argv[1] == "hidden":
    sys.modules["slycot"] = None        # import slycot now raises ImportError: python-control works without it
import numpy as np
from flexctl.synthesis.weights import fit_uncertainty_weight, tf_weight
w = np.geomspace(1.0, 100.0, 60)
fit = fit_uncertainty_weight(w, 0.01 * (1 + (w / 10.0) ** 2), order=4, fit_wp=True, band=20.0)
W2 = tf_weight([0.31831, 10.0], [1.061e-4, 1.0])
out = {name: [np.asarray(getattr(W, k), float).tolist() for k in "ABCD"] for name, W in (("w3", fit.system), ("w2", W2))}
out["w3_parameters"] = [fit.k, fit.wz, fit.wp, fit.zeta]
print(json.dumps(out))
"""


def _companion(num, den):
    """The controller-canonical realization of num/den written out: A's first row -a_1 .. -a_n, ones on its
    subdiagonal, B = e_1, D = num_0 / den_0, C the coefficients of num/den - D over the monic den."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    num = np.concatenate([np.zeros(len(den) - len(num)), num]) / den[0]
    a = den / den[0]
    n = len(a) - 1
    A = np.vstack([-a[1:], np.eye(n - 1, n)])
    D = num[0]
    return A, np.eye(n, 1), (num[1:] - D * a[1:])[None, :], np.array([[D]])


def test_weight_realization_is_the_controller_canonical_form_with_or_without_slycot():
    """The fitted W3 and a transfer-function W2, realized in a process where slycot is importable and in one
    where it is hidden: the same matrices to the last bit, equal to the companion form written out (TD04AD,
    which python-control takes when it finds slycot, gives another basis: B of W2 = 1e4 instead of 1)."""
    import json
    import subprocess
    import sys

    def run(mode):
        done = subprocess.run([sys.executable, "-c", _REALIZE, mode], capture_output=True, text=True, check=True)
        return json.loads(done.stdout)

    seen, hidden = run("importable"), run("hidden")
    assert seen == hidden
    k, wz, wp, zeta = hidden["w3_parameters"]
    num = k * np.poly1d([1.0 / wz, 1.0]) ** 4
    den = (np.poly1d([1.0 / wp**2, 2.0 * zeta / wp, 1.0]) ** 2 if zeta != 1.0 else np.poly1d([1.0 / wp, 1.0]) ** 4)
    for name, (n, d) in (("w3", (num.coeffs, den.coeffs)), ("w2", ([0.31831, 10.0], [1.061e-4, 1.0]))):
        for got, want in zip(hidden[name], _companion(n, d)):
            np.testing.assert_allclose(np.asarray(got), want, rtol=1e-13, atol=0.0, err_msg=name)
