"""The damping a sampled-data loop gives or takes from a lightly damped mode, against the closed form
of first-order perturbation theory; above the Nyquist frequency too, where the eigen-analysis must
keep the mode's true frequency (flexctl.verification.modes' branch choice).

One mode ``q'' + 2 zeta w q' + w^2 q = b u``, the collocated output ``y = b q`` sampled at ``T`` with
a zero-order hold on ``u``, and a small discrete derivative feedback ``u_k = -k (y_k - y_(k-1)) / T``.
The ZOH model of the undamped mode has the pole ``z_p = exp(i w T)`` with residue
``sin(wT/2) exp(i wT/2) / (i w^2)``; the feedback moves it by ``-b^2 K(z_p) residue``, so that the
continuous equivalent moves by ``Delta s = -2 b^2 k sin^2(wT/2) exp(-i wT) / (w^2 T^2)`` and the
damping ratio by

    Delta zeta = 2 b^2 k sin^2(wT/2) cos(wT) / (w^3 T^2).

Its sign is that of ``cos(wT)``: derivative feedback, which damps every mode in continuous time,
takes damping from each mode whose frequency lies between a quarter and three quarters of the
sample rate away from a multiple of it.  On an arm whose modes all have the same structural damping
``zeta``, a requirement ``min_damping = zeta`` therefore asks the sampled loop to take damping from
none of them (docs/theory/sampled_damping.md).
"""
import control
import numpy as np
import pytest

from flexctl.plant.modal import modal_state_matrices
from flexctl.synthesis.controller import Controller
from flexctl.verification import closed_loop_modes

T = 1e-3
ZETA = 1e-3
B = 0.7


def _damping_change(f_hz: float) -> tuple[float, float, float]:
    """(closed-loop damping - ZETA, the closed form's change, closed-loop frequency in Hz) of the
    mode at ``f_hz`` with a derivative gain that moves its damping by about 1e-6."""
    w = 2 * np.pi * f_hz
    k = 1e-6 * w**3 * T**2 / B**2
    A, Bm, C, D = modal_state_matrices(np.array([w]), ZETA, np.array([[B]]), np.array([[B]]))
    G = control.ss(A, Bm, C, D, outputs=["y"], inputs=["u"])
    K = control.ss([[0.0]], [[1.0]], [[-k / T]], [[k / T]], T)        # u = (k/T) (e_k - e_(k-1)), e = -y
    modes = closed_loop_modes(Controller("lqg", T, ("y",), G, lti=K), G)
    pair = np.flatnonzero((modes.s.imag > 0) & (np.abs(modes.z.imag) > 0))
    i = pair[np.argmin(np.abs(modes.frequency_hz[pair] - f_hz))]
    theta = w * T
    closed_form = 2 * B**2 * k * np.sin(theta / 2) ** 2 * np.cos(theta) / (w**3 * T**2)
    return float(modes.damping[i] - ZETA), float(closed_form), float(modes.frequency_hz[i])


@pytest.mark.parametrize("f_hz, sign", [
    (100.0, 1),     # below a quarter of the 1 kHz sample rate: damped
    (400.0, -1),    # between a quarter and the Nyquist frequency: damping taken
    (600.0, -1),    # above the Nyquist frequency, aliased to 400 Hz
    (1100.0, 1),    # within a quarter of the sample rate of 1 kHz: damped
    (1400.0, -1),
])
def test_sampled_derivative_feedback_moves_the_damping_by_the_closed_form(f_hz, sign):
    change, closed_form, f_closed = _damping_change(f_hz)
    assert np.sign(change) == sign == np.sign(closed_form)
    assert change == pytest.approx(closed_form, rel=3e-2)        # first order in k and in zeta
    assert f_closed == pytest.approx(f_hz, rel=1e-5)             # the true frequency, not its alias
