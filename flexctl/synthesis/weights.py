"""Mixed-sensitivity weights and the generalized plant of the H-infinity design.

The loop (controller ``K`` maps the error ``e = r - y`` to the torque correction ``u``)::

    w = [r; d]        r: references of the measured outputs, d: input (torque) disturbance
    y = G (u + Wd d)
    e = r - y                                      (the controller's input)
    z = [W1 e; W2 u; W3 y]

so that ``T_{z r} = [W1 S; W2 K S; W3 T]`` with ``S = (I + G K)^-1``,
``T = G K S`` (output sensitivities).  The disturbance channel makes the plant's
lightly damped modes controllable from ``w``: without it the optimal controller
cancels them instead of damping them.  ``|W3(jw)| >= sigma_max(Delta(jw))``
with ``G_full = (I + Delta) G_red`` turns ``||T_zw|| < 1`` into robust stability
against the truncated modes (small-gain theorem, unstructured output
multiplicative uncertainty).

The weights, the disturbance channel and the choice of performance outputs are one
:class:`MixedSensitivityWeights`, independent of the plant: :func:`generalized_plant` puts
them around any plant with the same inputs and outputs, the design model the controller is
synthesized on and the full plant it is checked on alike.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from ..lti.modal import state_frequencies_hz
from ..lti.resolvent import resolvent_solve

__all__ = ["makeweight", "realization", "tf_weight", "diag_weight", "multiplicative_error", "additive_error", "UncertaintyWeight",
           "fit_uncertainty_weight", "mixed_sensitivity_plant", "MixedSensitivityWeights", "generalized_plant",
           "frequency_response", "JOINT_OUTPUTS"]

#: measured outputs whose rigid-body part alone is the performance variable of a mixed-sensitivity
#: design with ``performance = "rigid"`` (joint angles, and the tip, a rigid motion plus deflection)
JOINT_OUTPUTS = ("theta1", "theta2", "alpha", "tip")

def makeweight(dc_gain: float, crossover: float, hf_gain: float) -> control.StateSpace:
    """First-order weight ``W(s) = (hf s + dc p) / (s + p)`` with ``|W(j crossover)| = 1``.

    Parameters
    ----------
    dc_gain, hf_gain : float
        ``|W(0)|`` and ``|W(inf)|`` (> 0); one must be above 1 and the other below.
    crossover : float
        Frequency (rad/s) where ``|W| = 1``.

    Returns
    -------
    control.StateSpace
        SISO, one state (pole at ``-p``, ``p = crossover sqrt((1 - hf^2) / (dc^2 - 1))``).
    """
    dc, hf, wc = float(dc_gain), float(hf_gain), float(crossover)
    if min(dc, hf, wc) <= 0 or (dc - 1.0) * (hf - 1.0) >= 0:
        raise ValueError(f"makeweight(dc_gain={dc}, crossover={wc}, hf_gain={hf}): need positive values "
                         "with one gain above 1 and the other below 1")
    p = wc * np.sqrt((1.0 - hf**2) / (dc**2 - 1.0))
    return control.ss([[-p]], [[1.0]], [[dc * p - hf * p]], [[hf]])


def realization(num: Sequence[float], den: Sequence[float]) -> control.StateSpace:
    """The controller-canonical state-space realization of the SISO ``num(s) / den(s)``.

    Coefficients in descending powers of ``s``.  With ``d(s) = s^n + a_1 s^(n-1) + ... + a_n`` (``den``
    divided by its leading coefficient), ``D = num_0 / den_0`` and ``num/den - D = (b_1 s^(n-1) + ... +
    b_n) / d(s)``, the realization is ``A`` = companion matrix with first row ``[-a_1 ... -a_n]`` and
    ones on the subdiagonal, ``B = e_1``, ``C = [b_1 ... b_n]`` (``scipy.signal.tf2ss``, through
    python-control's ``method="scipy"``).  It is polynomial arithmetic only, the same on every
    installation: ``control.ss(control.tf(...))`` takes SLICOT's TD04AD when slycot is importable,
    another state basis, and the generalized plant built from the weights, hence the controller
    its LMI yields, would then depend on what is installed.

    Examples
    --------
    >>> W = realization([1.0, 3.0], [1.0, 2.0, 5.0])
    >>> W.A.tolist(), W.B.tolist(), W.C.tolist(), W.D.tolist()
    ([[-2.0, -5.0], [1.0, 0.0]], [[1.0], [0.0]], [[1.0, 3.0]], [[0.0]])
    """
    return control.tf2ss(control.tf(np.asarray(num, float), np.asarray(den, float)), method="scipy")


def tf_weight(num: Sequence[float], den: Sequence[float]) -> control.StateSpace:
    """A weight given as a transfer function (descending powers of s); must be proper and stable
    (realized by :func:`realization`)."""
    if len(num) > len(den):
        raise ValueError(f"weight num={list(num)}, den={list(den)} is improper")
    sys = realization(num, den)
    if sys.nstates and np.max(np.linalg.eigvals(sys.A).real) >= 0:
        raise ValueError(f"weight num={list(num)}, den={list(den)} is not stable")
    return sys


def diag_weight(weights: Sequence[control.StateSpace]) -> control.StateSpace:
    """Block-diagonal weight from SISO (or MIMO) blocks."""
    return control.append(*weights)


def frequency_response(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """``G(jw)`` of a state-space system, shape (p, m, len(w)); ``w`` in rad/s."""
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    lam, V = np.linalg.eig(A)
    if A.shape[0] and np.linalg.cond(V) < 1e5:
        Bv, Cv = np.linalg.solve(V, B.astype(complex)), C @ V
        H = np.einsum("pk,kf,km->pmf", Cv, 1.0 / (1j * w[None, :] - lam[:, None]), Bv)
        return H + D[:, :, None]
    # dense solves (ill-conditioned eigenvectors: repeated or rigid-body poles)
    return np.moveaxis(C @ resolvent_solve(1j * np.asarray(w, float), A, B) + D, 0, -1)


def multiplicative_error(G_full: np.ndarray, G_red: np.ndarray) -> np.ndarray:
    """``sigma_max(Delta(jw))`` of the output multiplicative error ``G_full = (I + Delta) G_red``.

    Parameters
    ----------
    G_full, G_red : ndarray, complex, shape (p, m, nf)
        Frequency responses of the full and reduced plants (p >= m, ``G_red``
        of full column rank).  ``Delta = (G_full - G_red) G_red^+`` reproduces
        ``G_full`` exactly (``G_red^+ G_red = I``) and is the least-norm such
        ``Delta``.

    Returns
    -------
    ndarray, shape (nf,)
    """
    E = np.moveaxis(G_full - G_red, -1, 0)
    Gp = np.linalg.pinv(np.moveaxis(G_red, -1, 0))
    return np.linalg.svd(E @ Gp, compute_uv=False)[:, 0]


def additive_error(G_full: np.ndarray, G_red: np.ndarray) -> np.ndarray:
    """``sigma_max(E(jw))`` of the additive error ``G_full = G_red + E``.

    Parameters
    ----------
    G_full, G_red : ndarray, complex, shape (p, m, nf)

    Returns
    -------
    ndarray, shape (nf,)
    """
    return np.linalg.svd(np.moveaxis(G_full - G_red, -1, 0), compute_uv=False)[:, 0]


@dataclass(frozen=True, eq=False)
class UncertaintyWeight:
    """A scalar weight ``w3(s) = k ((s/wz + 1) / (s/wp + 1))^q`` bounding a measured error.

    Attributes
    ----------
    system : control.StateSpace
        ``w3`` (SISO, ``q`` states).
    w : ndarray, shape (nf,)
        Frequency grid (rad/s).
    error : ndarray, shape (nf,)
        The measured ``sigma_max(Delta(jw))``.
    bound : ndarray, shape (nf,)
        ``|w3(jw)|`` on the grid (>= ``error`` everywhere on it).
    k, wz, wp : float
        Gain and corner frequencies (rad/s).
    order : int
    zeta : float
        Damping ratio of the upper poles: 1 = ``(s/wp + 1)^q``; below 1
        ``(s^2/wp^2 + 2 zeta s/wp + 1)^(q // 2) (s/wp + 1)^(q % 2)``.
    """

    system: control.StateSpace
    w: np.ndarray
    error: np.ndarray
    bound: np.ndarray
    k: float
    wz: float
    wp: float
    order: int
    zeta: float = 1.0


def _numerator(w: np.ndarray, wz: np.ndarray, q: int) -> np.ndarray:
    """``|1 + jw/wz|^q``, shape (len(wz), len(w))."""
    return np.abs(1 + 1j * w[None, :] / wz[:, None]) ** q


def _denominator(w: np.ndarray, wp: float, q: int, zeta: float = 1.0) -> np.ndarray:
    """``|den(jw)|`` with ``den = (1 + jw/wp)^q`` (``zeta = 1``) or
    ``(1 - (w/wp)^2 + 2 j zeta w/wp)^(q // 2) (1 + jw/wp)^(q % 2)`` (complex upper poles, plus one real
    pole for an odd ``q``: a sharper knee), shape (len(w),)."""
    if zeta == 1.0:
        return np.abs(1 + 1j * w / wp) ** q
    x = w / wp
    return np.abs(1 - x**2 + 2j * zeta * x) ** (q // 2) * np.abs(1 + 1j * x) ** (q % 2)


def _shape(w: np.ndarray, wz: np.ndarray, wp: float, q: int, zeta: float = 1.0,
           num: np.ndarray | None = None) -> np.ndarray:
    """``|(1 + jw/wz)^q / den(jw)|`` (:func:`_denominator`), shape (len(wz), len(w)).
    ``num``: :func:`_numerator` of ``wz``, when known."""
    num = _numerator(w, wz, q) if num is None else num
    return num / _denominator(w, wp, q, zeta)


#: damping ratios of the upper (plateau) poles tried by the plateau fit (1 = real double poles)
PLATEAU_ZETAS = (1.0, 0.7, 0.5)


def fit_uncertainty_weight(w: np.ndarray, error: np.ndarray, *, order: int = 2, margin: float = 1.1,
                           band: float | None = None, wp: float | None = None,
                           fit_wp: bool = False) -> UncertaintyWeight:
    """Fit ``w3(s) = k ((s/wz + 1)/(s/wp + 1))^q`` with ``|w3| >= margin * error`` on the grid.

    For each trial corner ``wz`` (log grid over the data; with ``fit_wp`` each
    pair ``wz < wp``) the least ``k`` that bounds the data is taken; the corners
    that make ``log|w3|`` smallest on average over ``w <= band`` win, so the
    weight is as small as the data allow where the loop needs gain.

    Parameters
    ----------
    w : ndarray, shape (nf,)
        Frequencies (rad/s), ascending.
    error : ndarray, shape (nf,)
        Error magnitude to bound (e.g. :func:`multiplicative_error`).
    order : int
        ``q``, the roll-up order.
    margin : float
        Factor (> 1) over the data.
    band : float, optional
        Upper end (rad/s) of the band where the weight should be small (default:
        the geometric middle of the grid; the whole grid with ``fit_wp``).
    wp : float, optional
        Upper corner (rad/s); default ten times the top of the grid.  Ignored
        with ``fit_wp``.
    fit_wp : bool
        Also choose ``wp`` (log grid over the data): the weight then levels off at
        ``k (wp/wz)^q`` above ``wp``, which bounds an error that peaks at the first
        truncated modes and decays above them far more tightly than a weight that
        keeps rising; for an order >= 2 the upper poles may also be complex
        (damping ratios :data:`PLATEAU_ZETAS`; an odd order keeps one real pole), a sharper knee.  The score is then the average of ``log|w3|`` over ``w <=
        band`` plus its average over the whole grid, so the plateau is kept as
        low as the data allow too.
    """
    w = np.asarray(w, float)
    err = np.asarray(error, float) * margin
    wz = np.geomspace(w[0], w[-1], 200)
    if fit_wp:
        band = w[-1] if band is None else float(band)
        wps = np.geomspace(w[0], 10.0 * w[-1], 120)
    else:
        band = np.sqrt(w[0] * w[-1]) if band is None else float(band)
        wps = np.array([10.0 * w[-1] if wp is None else float(wp)])
    inband = w <= band
    zetas = PLATEAU_ZETAS if fit_wp and order >= 2 else (1.0,)
    best = (np.inf, -1, 0.0, 1.0)
    # the numerator is the same for every upper corner: its reciprocal and the means of its log
    # are computed once; per corner, log|w3| = log k + log num - log den splits the same way
    num = _numerator(w, wz, order)
    inv_num = 1.0 / num
    lognum = np.log(num)
    num_band, num_all = np.mean(lognum[:, inband], axis=1), np.mean(lognum, axis=1)
    for zeta in zetas:
        for wpi in wps:
            ok = np.flatnonzero(wz < wpi)
            if not ok.size:
                continue
            den = _denominator(w, wpi, order, zeta)
            logk = np.log(np.max(inv_num[ok] * (err * den)[None, :], axis=1))   # least k: k |S| >= err
            logden = np.log(den)
            score = logk + num_band[ok] - np.mean(logden[inband])
            if fit_wp:          # and as small as the data allow over the whole grid (the plateau)
                score = score + logk + num_all[ok] - np.mean(logden)
            i = int(np.argmin(score))
            if score[i] < best[0]:
                best = (float(score[i]), int(ok[i]), float(wpi), zeta)
    _, j, wp, zeta = best
    wzi = float(wz[j])
    kz = float(np.max(err / _shape(w, wz[j:j + 1], wp, order, zeta, num=num[j:j + 1])[0]))
    num = np.poly1d([1.0 / wzi, 1.0]) ** order
    if zeta == 1.0:
        den = np.poly1d([1.0 / wp, 1.0]) ** order
    else:
        den = np.poly1d([1.0 / wp**2, 2.0 * zeta / wp, 1.0]) ** (order // 2) * np.poly1d([1.0 / wp, 1.0]) ** (order % 2)
    sys = realization(kz * num.coeffs, den.coeffs)
    bound = kz * _shape(w, np.array([wzi]), wp, order, zeta)[0]
    return UncertaintyWeight(system=sys, w=w, error=np.asarray(error, float), bound=bound, k=kz, wz=wzi,
                             wp=wp, order=order, zeta=zeta)


def mixed_sensitivity_plant(G: control.StateSpace, W1: control.StateSpace, W2: control.StateSpace,
                            W3: control.StateSpace | None = None, Wd: np.ndarray | None = None,
                            perf: tuple[np.ndarray, np.ndarray] | None = None,
                            disturbance_feedthrough: bool = True,
                            disturbance_states: np.ndarray | None = None,
                            w3_input: str = "y") -> tuple[control.StateSpace, int, int]:
    """Generalized plant of the mixed-sensitivity problem (see the module notes).

    Parameters
    ----------
    G : control.StateSpace
        Design model, ``m`` inputs (torques), ``p`` outputs (the measured ones).
    W1 : control.StateSpace
        ``p x p`` weight on the error ``e``.
    W2 : control.StateSpace
        ``m x m`` weight on ``u`` (biproper: its high-frequency gain makes ``D12`` full rank).
    W3 : control.StateSpace, optional
        ``p x p`` weight on ``y`` (omitted: no ``z3``), or ``m x m`` on ``u`` (``w3_input = "u"``).
    Wd : ndarray, shape (m, m), optional
        Input-disturbance scaling (omitted: no ``d`` channel).
    perf : (Cz, Dz), optional
        Performance outputs ``y_z = Cz x + Dz (u + Wd d)`` (``p`` rows, same order
        as the measurements) for ``z1 = W1 (r - y_z)``; default ``y_z = y``
        (``z1 = W1 e``).  Used to weigh the rigid-body part of the joint angles
        rather than the measured ones, which include the elastic root slope.
    disturbance_feedthrough : bool
        ``False``: the disturbance drives the states of ``G`` only, ``y = Cg x +
        Dg u`` (``Dg`` does not act on ``Wd d``).  With a static correction in
        ``Dg`` (the truncated modes' compliance) the disturbance would otherwise
        reach ``W3 y`` through ``W3 Dg Wd`` at every frequency, a term no
        controller can reduce (``S -> I`` above the bandwidth) that would dominate
        gamma; ``T_{z r}`` (``W3 T`` included) is the same either way.
    disturbance_states : ndarray of bool, shape (n_G,), optional
        States of ``G`` the disturbance drives (default all): ``B_d = mask * Bg Wd``.
        Leaving out the upper kept modes lets the controller gain-stabilize them
        (keep ``|T|`` small at their resonances, as a steep ``W3`` demands) instead
        of being pushed to damp them actively.

    w3_input : {'y', 'u'}
        ``z3 = W3 y`` (output multiplicative uncertainty: ``T_{z3 r} = W3 T``) or
        ``z3 = W3 u`` (additive uncertainty: ``T_{z3 r} = W3 K S``; ``m`` weight
        channels instead of ``p``).

    Returns
    -------
    P : control.StateSpace
        Inputs ``[r (p); d (m); u (m)]``, outputs ``[z1 (p); z2 (m); z3 (p or m); e (p)]``.
    nmeas, ncon : int
        ``p`` and ``m``.
    """
    p, m = G.noutputs, G.ninputs
    Ag, Bg, Cg, Dg = (np.asarray(M, float) for M in (G.A, G.B, G.C, G.D))
    blocks = [W1, W2] + ([W3] if W3 is not None else [])
    mats = [[np.asarray(M, float) for M in (W.A, W.B, W.C, W.D)] for W in blocks]
    if W1.ninputs != p or W1.noutputs != p or W2.ninputs != m or W2.noutputs != m:
        raise ValueError(f"W1 must be {p}x{p} and W2 {m}x{m} (got {W1.noutputs}x{W1.ninputs}, "
                         f"{W2.noutputs}x{W2.ninputs})")
    if w3_input not in ("y", "u"):
        raise ValueError(f"w3_input={w3_input!r}: must be 'y' or 'u'")
    n3 = p if w3_input == "y" else m
    if W3 is not None and (W3.ninputs != n3 or W3.noutputs != n3):
        raise ValueError(f"W3 must be {n3}x{n3} (got {W3.noutputs}x{W3.ninputs})")
    Wd = np.zeros((m, 0)) if Wd is None else np.atleast_2d(np.asarray(Wd, float))
    md = Wd.shape[1]
    ng = Ag.shape[0]
    nw = [M[0].shape[0] for M in mats]
    n = ng + sum(nw)
    nz = p + m + (n3 if W3 is not None else 0)
    nin = p + md + m
    A = np.zeros((n, n))
    B = np.zeros((n, nin))
    C = np.zeros((nz + p, n))
    D = np.zeros((nz + p, nin))
    # signals as linear maps of [x; r; d; u]: y = Cg xg + Dg (u + Wd d)
    y_x = np.hstack([Cg, np.zeros((p, n - ng))])
    Dd = Dg @ Wd if disturbance_feedthrough else np.zeros((p, md))
    y_w = np.hstack([np.zeros((p, p)), Dd, Dg])
    e_x, e_w = -y_x, np.hstack([np.eye(p), np.zeros((p, md + m))]) - y_w
    u_x, u_w = np.zeros((m, n)), np.hstack([np.zeros((m, p + md)), np.eye(m)])
    if perf is not None:
        Cz, Dz = (np.atleast_2d(np.asarray(M, float)) for M in perf)
        yz_x = np.hstack([Cz, np.zeros((p, n - ng))])
        yz_w = np.hstack([np.zeros((p, p)), Dz @ Wd if disturbance_feedthrough else np.zeros((p, md)), Dz])
        ez_x, ez_w = -yz_x, np.hstack([np.eye(p), np.zeros((p, md + m))]) - yz_w
    else:
        ez_x, ez_w = e_x, e_w
    A[:ng, :ng] = Ag
    mask = np.ones(ng) if disturbance_states is None else np.asarray(disturbance_states, float)
    B[:ng, p:p + md] = mask[:, None] * (Bg @ Wd)
    B[:ng, p + md:] = Bg
    inputs = [(ez_x, ez_w), (u_x, u_w), (y_x, y_w) if w3_input == "y" else (u_x, u_w)]
    off, row = ng, 0
    for (Aw, Bw, Cw, Dw), (sx, sw), k in zip(mats, inputs, nw):
        A[off:off + k, off:off + k] = Aw
        A[off:off + k] += Bw @ sx
        B[off:off + k] += Bw @ sw
        q = Cw.shape[0]
        C[row:row + q, off:off + k] = Cw
        C[row:row + q] += Dw @ sx
        D[row:row + q] += Dw @ sw
        off += k
        row += q
    C[nz:], D[nz:] = e_x, e_w
    names_in = [f"r{i}" for i in range(p)] + [f"d{i}" for i in range(md)] + [f"u{i}" for i in range(m)]
    names_out = ([f"z1_{i}" for i in range(p)] + [f"z2_{i}" for i in range(m)]
                 + ([f"z3_{i}" for i in range(n3)] if W3 is not None else []) + [f"e{i}" for i in range(p)])
    return control.ss(A, B, C, D, inputs=names_in, outputs=names_out), p, m


@dataclass(frozen=True, eq=False)
class MixedSensitivityWeights:
    """What a mixed-sensitivity design puts around its plant (:func:`generalized_plant`).

    Attributes
    ----------
    W1 : control.StateSpace
        ``p x p`` weight on the (performance) error.
    W2 : control.StateSpace
        ``m x m`` weight on the controls.
    W3 : control.StateSpace or None
        Uncertainty weight on ``y`` (``p x p``) or on ``u`` (``m x m``), see ``w3_input``.
    Wd : ndarray, shape (m, m), or None
        Input-disturbance scaling (None: no ``d`` channel).
    w3_input : {'y', 'u'}
        ``z3 = W3 y`` (output multiplicative uncertainty) or ``z3 = W3 u`` (additive).
    disturbance_feedthrough : bool
        The disturbance also reaches ``y`` through the plant's ``D``
        (:func:`mixed_sensitivity_plant`).
    disturbance_below_hz : float
        ``> 0``: the disturbance drives only the states of the modes below this
        frequency (Hz); the plant must then be in modal form (2x2 blocks,
        :func:`flexctl.lti.modal.state_frequencies_hz`).
    rigid_rows : tuple of bool
        Per measured output: ``z1`` weighs the rigid-body part of that output (the
        plant's first ``rigid_states`` states, no feedthrough) instead of the
        output itself.  Empty: every output as measured.
    rigid_states : int
        Number of leading rigid-body states of the plants this is put around.
    """

    W1: control.StateSpace
    W2: control.StateSpace
    W3: control.StateSpace | None
    Wd: np.ndarray | None
    w3_input: str = "y"
    disturbance_feedthrough: bool = True
    disturbance_below_hz: float = 0.0
    rigid_rows: tuple[bool, ...] = ()
    rigid_states: int = 0


def generalized_plant(G: control.StateSpace, weights: MixedSensitivityWeights
                      ) -> tuple[control.StateSpace, int, int]:
    """The mixed-sensitivity generalized plant of ``weights`` around ``G``.

    Parameters
    ----------
    G : control.StateSpace
        ``m`` inputs (torques), ``p`` outputs (the measured ones, in the units the
        weights were made for); its first ``weights.rigid_states`` states are the
        rigid-body ones when ``weights.rigid_rows`` selects any output.
    weights : MixedSensitivityWeights

    Returns
    -------
    P : control.StateSpace
        As :func:`mixed_sensitivity_plant`: inputs ``[r; d; u]``, outputs ``[z1; z2; z3; e]``.
    nmeas, ncon : int

    Raises
    ------
    ValueError
        ``disturbance_below_hz > 0`` and ``G`` not in modal form, or a weight of the
        wrong size.

    Examples
    --------
    >>> import control, numpy as np
    >>> G = control.ss([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    >>> ws = MixedSensitivityWeights(W1=makeweight(100.0, 1.0, 0.5), W2=makeweight(0.1, 20.0, 10.0),
    ...                              W3=None, Wd=np.eye(1))
    >>> P, nmeas, ncon = generalized_plant(G, ws)
    >>> P.nstates, nmeas, ncon
    (4, 1, 1)
    """
    perf = None
    if any(weights.rigid_rows):
        Cz, Dz = np.asarray(G.C, float).copy(), np.asarray(G.D, float).copy()
        for i, rigid in enumerate(weights.rigid_rows):
            if rigid:
                Cz[i, weights.rigid_states:] = 0.0
                Dz[i] = 0.0
        perf = (Cz, Dz)
    mask = None
    if weights.disturbance_below_hz > 0:
        f = state_frequencies_hz(np.asarray(G.A, float))
        if f is None:
            raise ValueError("disturbance_below_hz > 0 needs a plant in modal form (2x2 blocks per mode)")
        mask = f < weights.disturbance_below_hz
    return mixed_sensitivity_plant(G, weights.W1, weights.W2, weights.W3, weights.Wd, perf,
                                   disturbance_feedthrough=weights.disturbance_feedthrough,
                                   disturbance_states=mask, w3_input=weights.w3_input)
