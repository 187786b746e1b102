"""Closed-loop eigenvalues of the controller with the full linear plant.

Stated choice: the DISCRETE loop at the controller's sample time, the loop that is
simulated: the full plant discretized exactly (ZOH, block by block in modal
coordinates) and the controller as run (Tustin of a continuous design, or the
discrete design).  Each eigenvalue ``z`` is mapped to a continuous equivalent
``s = log(z)/dt``; among the branches ``log|z| + i(arg z + 2 pi k)`` the one nearest
the frequency of the plant mode that dominates the eigenvector is taken, so that
plant modes above the Nyquist frequency keep their true frequency and damping
(the principal branch would alias them and overstate their damping).

Attribution: the eigenvector's plant part is split into the modal energies
``omega_p^2 |z_p|^2 + |z_p'|^2`` (``|z_p'|^2`` for rigid modes); the largest share
names the plant mode.  Eigenvectors whose plant part is negligible against the
controller part are reported as controller modes.

Eigenpairs: :func:`structured_loop_eig` (the modal plant's 2x2 blocks and the feedback's low
rank; certified, else one dense :func:`numpy.linalg.eig` of the loop matrix), the one computation
of the nominal verification and of every scenario; ``method="dense"`` is the cross-check.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg as la

from ..synthesis.controller import Controller
from ..lti.zoh import ZOHModel, zoh_discretize

__all__ = ["ClosedLoopModes", "closed_loop_modes", "structured_loop_eig", "EIG_METHODS"]

#: valid ``method=`` values of :func:`closed_loop_modes`
EIG_METHODS = ("dense", "structured")


@dataclass(frozen=True, eq=False)
class ClosedLoopModes:
    """Eigen-analysis of controller + full linear plant (discrete loop at ``dt``).

    Attributes
    ----------
    z : ndarray, shape (N,)
        Closed-loop eigenvalues (discrete).
    s : ndarray, shape (N,)
        Continuous equivalents (1/s), branch chosen as in the module docstring.
    damping : ndarray, shape (N,)
        ``-Re(s)/|s|`` (1 for real stable, < 0 unstable).
    frequency_hz : ndarray, shape (N,)
        ``|Im(s)| / 2 pi``.
    plant_mode : ndarray of int, shape (N,)
        Index of the dominating plant mode (-1: controller mode).
    share : ndarray, shape (N,)
        That mode's share of the eigenvector's modal energy.
    plant_frequency_hz : ndarray, shape (n_modes,)
        Open-loop frequencies of the plant modes.
    dt : float
    n_plant_states, n_controller_states : int
    """

    z: np.ndarray
    s: np.ndarray
    damping: np.ndarray
    frequency_hz: np.ndarray
    plant_mode: np.ndarray
    share: np.ndarray
    plant_frequency_hz: np.ndarray
    dt: float
    n_plant_states: int
    n_controller_states: int

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.z)))

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def max_real(self) -> float:
        """Largest real part of the continuous equivalents (1/s)."""
        return float(np.max(self.s.real))

    @property
    def min_damping(self) -> float:
        return float(np.min(self.damping))

    def least_damped(self, count: int = 5) -> list[dict]:
        """The ``count`` least-damped modes (one per conjugate pair), JSON-ready."""
        keep = np.flatnonzero(self.s.imag >= 0)
        order = keep[np.argsort(self.damping[keep], kind="stable")][:count]
        return [self._describe(i) for i in order]

    def unstable(self) -> list[dict]:
        """Every unstable mode (|z| >= 1), one per conjugate pair."""
        idx = np.flatnonzero((np.abs(self.z) >= 1.0) & (self.s.imag >= 0))
        return [self._describe(i) for i in idx[np.argsort(-np.abs(self.z[idx]))]]

    def _describe(self, i: int) -> dict:
        p = int(self.plant_mode[i])
        return {
            "s_real": float(self.s[i].real), "s_imag": float(self.s[i].imag), "abs_z": float(abs(self.z[i])),
            "damping": float(self.damping[i]), "frequency_hz": float(self.frequency_hz[i]),
            "plant_mode": p,
            "plant_mode_frequency_hz": float(self.plant_frequency_hz[p]) if p >= 0 else None,
            "share": float(self.share[i]),
            "origin": (f"plant mode {p} ({self.plant_frequency_hz[p]:.2f} Hz)" if p >= 0 else "controller"),
        }

    def summary(self, count: int = 5) -> dict:
        """JSON-ready summary."""
        return {
            "domain": f"discrete loop at dt = {self.dt} s; s = log(z)/dt on the branch of the attributed mode",
            "n_eigenvalues": int(self.z.shape[0]), "plant_states": self.n_plant_states,
            "controller_states": self.n_controller_states,
            "spectral_radius": self.spectral_radius, "stable": self.stable, "max_real_s": self.max_real,
            "min_damping": self.min_damping, "least_damped": self.least_damped(count),
            "unstable": self.unstable(),
        }


def closed_loop_modes(controller: Controller, plant: control.StateSpace,
                      mode_index: np.ndarray | None = None, *, method: str = "structured",
                      zoh: ZOHModel | None = None) -> ClosedLoopModes:
    """Eigenvalues and their origin for ``controller`` in the loop with ``plant``.

    Parameters
    ----------
    controller : Controller
        LTI controller (``controller.lti``); stateful controllers raise ``TypeError``.
    plant : control.StateSpace
        Continuous plant with outputs including ``controller.measurements``: the full
        linear plant (:func:`flexctl.plant.full_plant`, 404 states for the seed arm) or
        the design model.  Modal plants (2x2 blocks) get the attribution; others report
        every eigenvalue with ``plant_mode = -1``.
    mode_index : array of int, optional
        Plant-mode number of each 2x2 block (default 0, 1, ...), e.g. the kept modes of
        a modal truncation.
    method : {'structured', 'dense'}
        ``structured`` (every verification and scenario): :func:`structured_loop_eig`
        (block-diagonal plant, low-rank feedback), the eigenvalues and eigenvectors of the dense
        one to rounding; the dense one is used instead for a plant that is not modal, a plant
        feedthrough, or when its checks do not certify every eigenpair.  ``dense``: one dense
        eigen-decomposition of the loop matrix (:func:`numpy.linalg.eig`), the cross-check.
    zoh : ZOHModel, optional
        ``plant`` discretized at the controller's sample time (:func:`zoh_discretize`), when already
        done (the ``model`` of the :class:`~flexctl.verification.linear.LinearPlant` that runs it).
    """
    if method not in EIG_METHODS:
        raise ValueError(f"method={method!r}: must be one of {EIG_METHODS}")
    dt = controller.dt
    Kd = controller.discrete()
    labels = list(plant.output_labels)
    if zoh is not None and (zoh.dt != dt or zoh.Bd.shape != np.shape(plant.B) or zoh.C.shape != np.shape(plant.C)):
        raise ValueError(f"zoh: a discretization at dt = {zoh.dt} s of another plant shape; the loop runs at "
                         f"dt = {dt} s with a plant of {np.shape(plant.B)[0]} states")
    zm = zoh_discretize(plant, dt) if zoh is None else zoh
    Bp = zm.Bd
    rows = [labels.index(o) for o in controller.measurements]
    Cp, Dp = zm.C[rows], zm.D[rows]
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in (Kd.A, Kd.B, Kd.C, Kd.D))
    Ac = np.asarray(plant.A, float)
    n_p = Bp.shape[0]
    pairs = None
    if method == "structured" and zm.blocks and not np.any(Dp):
        i2 = 2 * np.arange(n_p // 2)
        pairs = structured_loop_eig(zm.Ad, Bp, Cp, Ak, Bk, Ck, Dk, np.sqrt(np.maximum(-Ac[i2 + 1, i2], 0.0)), dt)
    if pairs is None:
        z, V, n_k = _dense_loop_eig(zm.dense(), Bp, Cp, Dp, Ak, Bk, Ck, Dk)
    else:
        (z, V), n_k = pairs, Ak.shape[0]
    return _attributed(z, V, Ac, n_p, n_k, zm.blocks, mode_index, dt)


def _dense_loop_eig(Ap, Bp, Cp, Dp, Ak, Bk, Ck, Dk):
    """(z, V, controller-side states) of the discrete loop matrix: one dense eigen-decomposition."""
    if np.any(Dp):
        # a plant feedthrough (e.g. a static correction) is read as the harness reads it: y_k = C x_k
        # + D tau_(k-1), the torque held over the last sample; that torque is a state of the loop
        m = Bp.shape[1]
        A = np.block([[Ap - Bp @ Dk @ Cp, Bp @ Ck, -Bp @ Dk @ Dp],
                      [-Bk @ Cp, Ak, -Bk @ Dp],
                      [-Dk @ Cp, Ck, -Dk @ Dp]])
    else:
        m = 0
        A = np.block([[Ap - Bp @ Dk @ Cp, Bp @ Ck], [-Bk @ Cp, Ak]])
    z, V = np.linalg.eig(A)
    return z, V, Ak.shape[0] + m


def _attributed(z, V, Ac, n_p, n_k, modal, mode_index, dt) -> ClosedLoopModes:
    """The loop's eigenpairs ``(z, V)`` (plant states first) with their plant modes and branches."""
    m = n_p // 2
    if modal:
        w = np.sqrt(np.maximum(-Ac[2 * np.arange(m) + 1, 2 * np.arange(m)], 0.0))
        index = np.arange(m) if mode_index is None else np.asarray(mode_index, int)
    else:
        w, index = np.zeros(0), np.zeros(0, int)
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.maximum(np.abs(np.log(z.astype(complex)) / dt), 1e-12)
    N = z.shape[0]
    if modal:
        Vp = V[:n_p]
        zz, dz = Vp[0::2], Vp[1::2]                         # (m, N)
        # modal energy; rigid modes (omega = 0) weigh |s z|^2 + |z'|^2
        wz = np.where(w[:, None] > 0, w[:, None], speed[None, :])
        E = (wz ** 2) * np.abs(zz) ** 2 + np.abs(dz) ** 2
        tot = E.sum(axis=0)
        block = np.argmax(E, axis=0)
        share = E[block, np.arange(N)] / np.where(tot > 0, tot, 1.0)
        kpart = np.linalg.norm(V[n_p:], axis=0)
        ppart = np.linalg.norm(Vp, axis=0)
        ctrl = ppart < 1e-6 * np.maximum(kpart, 1e-300)
        block = np.where(ctrl, -1, block)
        wd = np.where(block >= 0, w[np.maximum(block, 0)], 0.0)
        mode = np.where(block >= 0, index[np.maximum(block, 0)], -1)
        freqs = np.zeros(int(index.max()) + 1 if index.size else 0)
        freqs[index] = w / (2 * np.pi)
    else:
        share = np.zeros(N)
        mode = np.full(N, -1)
        wd = np.zeros(N)
        freqs = np.zeros(0)
    # branch nearest the attributed mode's frequency
    arg = np.angle(z)
    # the conjugate pair aliases to +-arg; pick, per eigenvalue, the branch nearest +w dt or -w dt
    kp = np.round((wd * dt - arg) / (2 * np.pi))
    km = np.round((-wd * dt - arg) / (2 * np.pi))
    dp = np.abs(arg + 2 * np.pi * kp - wd * dt)
    dm = np.abs(arg + 2 * np.pi * km + wd * dt)
    k = np.where(dp <= dm, kp, km)
    s = (np.log(np.maximum(np.abs(z), 1e-300)) + 1j * (arg + 2 * np.pi * k)) / dt
    mag = np.abs(s)
    damping = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    return ClosedLoopModes(z=z, s=s, damping=damping, frequency_hz=np.abs(s.imag) / (2 * np.pi),
                           plant_mode=mode, share=share, plant_frequency_hz=freqs, dt=dt,
                           n_plant_states=n_p, n_controller_states=n_k)


#: relative Aberth step at which a root counts as converged
_STEP_TOL = 4.0 * np.finfo(float).eps
#: relative step below which a step that no longer shrinks is rounding noise (converged)
_NOISE_TOL = 1e-12
#: relative step that, with the previous one at most 1, leaves an error at rounding (cubic convergence)
_CUBIC_TOL = 1e-14
#: the next relative step that cubic convergence predicts from the last two, ``rel (rel / last)^3``,
#: below which a root counts as converged: eight orders under rounding, so that a root not yet in
#: the cubic regime (whose steps do not shrink that fast) is not taken
_PREDICTED_TOL = 1e-24
#: relative tolerance of the eigenvalues' power sums against the traces of A, A^2, A^3
_TRACE_TOL = 1e-12
#: coupling (relative to the largest possible) at which the loop counts as not driving or not reading a mode
_UNCOUPLED = 1e-13
#: eigenvector residual |A x - z x| / (|A| |x|) accepted
_RESIDUAL_TOL = 1e-12


def structured_loop_eig(Phi: np.ndarray, Bp: np.ndarray, Cp: np.ndarray, Ak: np.ndarray, Bk: np.ndarray,
                        Ck: np.ndarray, Dk: np.ndarray, omega: np.ndarray, dt: float,
                        max_iter: int = 40) -> tuple[np.ndarray, np.ndarray] | None:
    """Eigenpairs of the discrete loop ``A = [[Phi - Bp Dk Cp, Bp Ck], [-Bk Cp, Ak]]`` from its structure.

    ``Phi`` is block diagonal (the modal plant's 2x2 ZOH blocks, shape ``(b, 2, 2)``) and the
    feedback has rank ``r = m + p`` (plant inputs + measurements): ``A = A0 + U V^T`` with ``A0``
    block diagonal, so ``det(zI - A) = det(zI - A0) det(G(z))``, ``G(z) = I + V^T (A0 - zI)^-1 U``
    (``r x r``), and its logarithmic derivative costs ``O(n)`` per ``z``.  Plant states are scaled
    by each mode's ``omega`` (``omega z, z'``), the controller taken in its eigenbasis.

    Fixed modes: a plant block whose rows of ``U V^T`` vanish (the loop does not drive it:
    ``B_k [-Dk Cp, Ck] = 0``) or whose columns do (the loop does not read it: ``[Bp Dk; Bk] C_k = 0``),
    and a controller mode the loop neither drives nor reads, keep their eigenvalues; they are
    taken as they are (a zero controller leaves every plant mode fixed), left out of the search
    (``A`` is block triangular with them apart), and each one's eigenvector is its own mode plus
    what it drives in the rest of the loop.  The products are compared, not ``U`` and ``V`` alone:
    with ``Dk = 0`` and no controller states ``V^T`` reads every mode while ``U V^T = 0``.

    The other roots are found at once by the Aberth-Ehrlich iteration from the eigenvalues of the
    loop closed around the plant modes below the Nyquist frequency (the higher modes' static
    response as a feedthrough) and the higher modes' open-loop poles; a root stops when its step is
    at rounding, or when the step after it is (cubic convergence: predicted from its last two steps,
    far under rounding, so that the step it would add is below the root's last digit).  Each eigenvector is the
    null vector of a bordered system that keeps the two plant blocks and the controller mode nearest
    the root as states and the others through their resolvent (:func:`_bordered_vectors`): exact
    for any choice, and no division by ``z - pole`` where a root sits on a plant pole (two equal
    modes of which the loop reads one combination, a mode it hardly moves).

    Returns ``(z, V)`` as :func:`numpy.linalg.eig` does (unit columns, original coordinates), or
    None when the result is not certified: a root that did not converge, a spectrum that is not
    closed under conjugation, power sums ``sum z^k`` that differ from ``trace(A^k)``
    (``k = 1, 2, 3``) by more than ``_TRACE_TOL`` (relative: a root found twice and one missed), or
    an eigenpair whose residual ``|A x - z x|`` exceeds ``_RESIDUAL_TOL |A| |x|``.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        try:
            return _structured_loop_eig(Phi, Bp, Cp, Ak, Bk, Ck, Dk, omega, dt, max_iter)
        except np.linalg.LinAlgError:
            return None


def _structured_loop_eig(Phi, Bp, Cp, Ak, Bk, Ck, Dk, omega, dt, max_iter):
    b = Phi.shape[0]
    n_p, nc = 2 * b, Ak.shape[0]
    n = n_p + nc
    mi, p = Bp.shape[1], Cp.shape[0]
    sc = np.where(omega > 0, omega, 1.0)
    Ps = np.array(Phi, float)                                   # scaled blocks: state (omega z, z')
    Ps[:, 0, 1] *= sc
    Ps[:, 1, 0] /= sc
    P00, P01, P10, P11 = (np.ascontiguousarray(Ps[:, i, j]) for i, j in ((0, 0), (0, 1), (1, 0), (1, 1)))
    B3 = np.array(Bp, float).reshape(b, 2, mi)
    B3[:, 0, :] *= sc[:, None]
    C3 = np.array(Cp, float).reshape(p, b, 2)
    C3[:, :, 0] /= sc[None, :]
    B0, B1 = np.ascontiguousarray(B3[:, 0]), np.ascontiguousarray(B3[:, 1])          # (b, mi)
    C0, C1 = np.ascontiguousarray(C3[:, :, 0]), np.ascontiguousarray(C3[:, :, 1])    # (p, b)
    Cs = C3.reshape(p, n_p)
    lam, W = np.linalg.eig(Ak)                                  # controller eigenbasis
    if nc and np.linalg.cond(W) > 1e8:
        return None
    Wi = np.linalg.inv(W)
    Bkd, Ckd = Wi @ Bk, Ck @ W
    nb = np.linalg.norm(Bkd, axis=1) * np.linalg.norm(Ckd, axis=0)
    fixed = nb <= _UNCOUPLED * max(float(np.max(nb, initial=0.0)), 1e-300)
    # controller modes the loop drives (row Bkd_j Cs of U V^T): their part of a fixed mode's eigenvector
    kdrive = np.sqrt(np.einsum("jp,pq,jq->j", Bkd, Cs @ Cs.T, Bkd.conj()).real)
    kdriven = kdrive > _UNCOUPLED * float(np.max(np.linalg.norm(Bkd, axis=1), initial=0.0)) * np.linalg.norm(Cs)
    # plant blocks the loop does not drive (rows B_k [-Dk Cs, Ckd] of U V^T zero) or does not read
    # (columns [B Dk; Bkd] C_k zero): each is an eigenvalue pair of the loop as it is
    R = np.hstack([-Dk @ Cs, Ckd])                              # input per unit loop state
    Q = np.vstack([B3.reshape(n_p, mi) @ Dk, Bkd])              # loop state rate per unit measurement
    drive = np.sqrt(np.maximum(np.einsum("kim,mn,kin->k", B3, (R @ R.conj().T).real, B3), 0.0))
    read = np.sqrt(np.maximum(np.einsum("pkj,pq,qkj->k", C3, (Q.conj().T @ Q).real, C3), 0.0))
    undriven = drive <= _UNCOUPLED * float(np.max(np.linalg.norm(B3, axis=(1, 2)), initial=0.0)) * np.linalg.norm(R)
    unread = read <= _UNCOUPLED * np.linalg.norm(Q) * float(np.max(np.linalg.norm(C3, axis=(0, 2)), initial=0.0))
    live = ~(undriven | unread)                                 # the blocks the search sees
    pf = np.flatnonzero(~live)
    pd = np.flatnonzero(unread & ~undriven)                     # fixed, driven: in other modes' eigenvectors
    L00, L01, L10, L11 = P00[live], P01[live], P10[live], P11[live]
    B0L, B1L, C0L, C1L = B0[live], B1[live], C0[:, live], C1[:, live]
    # C (A0 - z)^-1 B from the four entries of each block's inverse; the controller's part
    M = [np.einsum("pk,km->kpm", Ci, Bj).reshape(-1, p * mi).astype(complex)
         for Ci in (C0L, C1L) for Bj in (B0L, B1L)]
    MK = (Ckd.T[:, :, None] * Bkd[:, None, :]).reshape(nc, mi * p)
    eye = np.eye(mi + p)

    # the real operands of the complex arithmetic below (and M above) in complex form once: numpy would
    # cast them on each use
    L00c, L11c, L01L10, nL01, nL10 = (v.astype(complex) for v in (L00, L11, L01 * L10, -L01, -L10))
    lamc = lam.astype(complex)

    def inverse(s, work=None):
        """Entries of (Phi_k - s)^-1 of the live blocks, (q, b_live) each, and (lam - s)^-1, (q, nc).

        ``work``: five arrays of at least (q, b_live) (stacked) the entries are computed in, and views
        of; fresh ones when omitted."""
        q = s.size
        w = np.empty((5, q, L00.size), complex) if work is None else work[:, :q]
        pa, pd_ = np.subtract(L00c, s[:, None], out=w[0]), np.subtract(L11c, s[:, None], out=w[1])
        r = np.multiply(pa, pd_, out=w[2])
        np.divide(1.0, np.subtract(r, L01L10, out=r), out=r)
        return ((np.multiply(pd_, r, out=w[1]), np.multiply(nL01, r, out=w[3]), np.multiply(nL10, r, out=w[4]),
                 np.multiply(pa, r, out=w[0])), 1.0 / (lamc - s[:, None]))

    def block_inverse(s, k):
        """Entries of (Phi_k - s)^-1 of the blocks ``k``, (q, k.size) each."""
        pa, pd_ = P00[k] - s[:, None], P11[k] - s[:, None]
        r = 1.0 / (pa * pd_ - P01[k] * P10[k])
        return pd_ * r, -P01[k] * r, -P10[k] * r, pa * r

    def g_matrix(t, dk):
        q = dk.shape[0]
        CTB = (t[0] @ M[0] + t[1] @ M[1] + t[2] @ M[2] + t[3] @ M[3]).reshape(q, p, mi)
        G = np.zeros((q, mi + p, mi + p), complex)
        G[:, :mi, :mi] = -Dk @ CTB
        G[:, :mi, mi:] = (dk @ MK).reshape(q, mi, p)
        G[:, mi:, :mi] = -CTB
        return G

    def log_derivative(s, work):
        """d/ds log det(s I - A) at the shifts s, the fixed plant blocks and controller modes left out;
        computed in ``work`` (nine stacked arrays of at least (q, b_live))."""
        t, dk = inverse(s, work[:5])
        G = g_matrix(t, dk) + eye
        ia, ib, ic, id_ = t
        w, tmp = work[5:, :s.size], work[2, :s.size]            # (the inverse's denominator is spent)
        t2 = tuple(np.add(np.multiply(x1, y1, out=o), np.multiply(x2, y2, out=tmp), out=o)
                   for o, (x1, y1, x2, y2) in zip(w, ((ia, ia, ib, ic), (ia, ib, ib, id_), (ic, ia, id_, ic),
                                                      (ic, ib, id_, id_))))
        dG = g_matrix(t2, dk * dk)                              # d/ds (A0 - s)^-1 = (A0 - s)^-2
        tr = np.trace(np.linalg.solve(G, dG), axis1=1, axis2=2)
        return -np.add(ia, id_, out=tmp).sum(axis=1) - dk[:, ~fixed].sum(axis=1) + tr

    # starting values (a) the loop closed around the live plant modes below the Nyquist frequency with
    # the higher ones' static response C_h (I - Phi_h)^-1 B_h as a feedthrough; (b) the higher poles
    low = omega < np.pi / dt
    kl, hb = np.flatnonzero(low & live), np.flatnonzero(~low & live)
    nl = 2 * kl.size
    li = np.arange(nl)
    Pl = np.zeros((nl, nl))
    Pl[li, li] = np.column_stack([P00[kl], P11[kl]]).ravel()
    Pl[li[0::2], li[1::2]] = P01[kl]
    Pl[li[1::2], li[0::2]] = P10[kl]
    a, bb, c, d = P00[hb], P01[hb], P10[hb], P11[hb]
    det1 = (1.0 - a) * (1.0 - d) - bb * c
    xb0 = ((1.0 - d)[:, None] * B0[hb] + bb[:, None] * B1[hb]) / det1[:, None]
    xb1 = (c[:, None] * B0[hb] + (1.0 - a)[:, None] * B1[hb]) / det1[:, None]
    D0 = C0[:, hb] @ xb0 + C1[:, hb] @ xb1
    Bl = np.column_stack([B0[kl], B1[kl]]).reshape(nl, mi)
    Cl = np.stack([C0[:, kl], C1[:, kl]], axis=2).reshape(p, nl)
    E = np.linalg.inv(np.eye(mi) + Dk @ D0)                    # u = E (Ck xc - Dk Cl xl)
    F = np.eye(p) - D0 @ E @ Dk                                # y = F Cl xl + D0 E Ck xc
    Al = np.block([[Pl - Bl @ E @ Dk @ Cl, Bl @ E @ Ck], [-Bk @ F @ Cl, Ak - Bk @ D0 @ E @ Ck]])
    zl = list(la.eigvals(Al, check_finite=False)) if Al.size else []
    for lf in lam[fixed]:                                       # known exactly: not searched
        zl.pop(int(np.argmin(np.abs(np.asarray(zl) - lf))))
    root = np.sqrt(((0.5 * (a - d)) ** 2 + bb * c).astype(complex))
    z = np.concatenate([np.asarray(zl, complex), 0.5 * (a + d) + root, 0.5 * (a + d) - root])
    # distinct starting values (equal poles of identical modes would stay equal), off the poles
    z = z * (1.0 + 1e-9 * np.exp(2j * np.pi * 0.6180339887498949 * np.arange(z.size)))
    act = np.arange(z.size)
    last = np.full(z.size, np.inf)
    # the iteration's (roots x blocks) and (roots x roots) arrays, reused: fresh ones of that size would be
    # mapped in page by page on every iteration, which costs more than the arithmetic on them
    work, dwork = np.empty((9, z.size, L00.size), complex), np.empty((z.size, z.size), complex)
    for _ in range(max_iter):
        if act.size == 0:
            break
        w = 1.0 / log_derivative(z[act], work)
        diff = np.subtract(z[act][:, None], z[None, :], out=dwork[:act.size])
        diff[np.arange(act.size), act] = np.inf
        step = w / (1.0 - w * np.divide(1.0, diff, out=diff).sum(axis=1))
        zn = z[act] - step
        if not np.all(np.isfinite(zn)):
            return None
        rel = np.abs(step) / np.abs(zn)
        z[act] = zn
        done = (rel <= _STEP_TOL) | ((rel <= _NOISE_TOL) & (rel >= 0.5 * last[act]))
        done |= rel <= _CUBIC_TOL * np.minimum(1.0, last[act])    # the step after it is at rounding
        lp = last[act]                                          # (inf at the first step: not taken by this test)
        done |= (lp < np.inf) & (rel <= 0.1 * lp) & (rel * rel * rel * rel <= _PREDICTED_TOL * lp * lp * lp)
        last[act] = rel
        act = act[~done]
    if act.size:
        return None
    # reals on the axis (an imaginary part at rounding of the spectrum's scale: a root near 0 is known
    # to that absolute precision only), the upper half and its conjugates; the fixed modes as they are
    real = np.abs(z.imag) <= 1e-12 * np.maximum(np.abs(z), np.max(np.abs(z), initial=0.0))
    up = ~real & (z.imag > 0)
    if up.sum() != (~real & (z.imag < 0)).sum():
        return None
    zk = np.concatenate([z[real].real + 0j, z[up]])
    jf = np.flatnonzero(fixed)
    hf = 0.5 * (P00[pf] + P11[pf])
    rf = np.sqrt(((0.5 * (P00[pf] - P11[pf])) ** 2 + P01[pf] * P10[pf]).astype(complex))
    zp = np.concatenate([hf + rf, hf - rf])                     # each fixed block's pair
    kp = np.concatenate([pf, pf])
    zf = np.concatenate([lam[jf], zp])
    zz = np.concatenate([zk, zk[zk.imag != 0].conj(), zf])
    if zz.size != n:
        return None
    # completeness: sum z^k = trace(A^k), A = A0 + U V^T, k = 1, 2, 3
    U = np.zeros((n, mi + p), complex)
    U[:n_p, :mi], U[n_p:, mi:] = B3.reshape(n_p, mi), Bkd
    Vt = np.zeros((mi + p, n), complex)
    Vt[:mi, :n_p], Vt[:mi, n_p:], Vt[mi:, :n_p] = -Dk @ Cs, Ckd, -Cs
    if not _power_sums_match(zz, _loop_traces(Ps, lam, U, Vt)):
        return None
    # eigenvectors (scaled plant, controller eigenbasis), each from the bordered system of the loop with
    # the live blocks and the controller mode nearest z kept as states (no division by a small z - pole)
    # and the others through their resolvent: the searched roots its null vector, the fixed modes a solve
    ctx = (L00, L01, L10, L11, B0L, B1L, C0L, C1L, lam, Bkd, Ckd, Dk, inverse, g_matrix, eye)
    X0L, X1L, Xc, c = _bordered_vectors(zk, None, ~np.zeros(nc, bool), ctx, work)
    X0, X1 = np.zeros((zk.size, b), complex), np.zeros((zk.size, b), complex)
    X0[:, live], X1[:, live] = X0L, X1L
    if pd.size:                                                 # fixed, driven: (A_k - z) x_k = -B_k u
        ta = block_inverse(zk, pd)
        ua, ub = c[:, :mi] @ B0[pd].T, c[:, :mi] @ B1[pd].T
        X0[:, pd], X1[:, pd] = -(ta[0] * ua + ta[1] * ub), -(ta[2] * ua + ta[3] * ub)
    if zf.size:
        F0, F1, Fc = _fixed_vectors(zf, jf, kp, P00, P01, P10, P11, B0, B1, C0, C1, live, pd, fixed, kdriven,
                                    block_inverse, ctx)
        X0, X1, Xc = np.vstack([X0, F0]), np.vstack([X1, F1]), np.vstack([Xc, Fc])
    # every eigenpair checked: |A x - z x| against |A| |x| (the loop applied through its structure)
    zc = np.concatenate([zk, zf])
    y = X0 @ C0.T + X1 @ C1.T
    u = -y @ Dk.T + Xc @ Ckd.T
    res = np.sqrt((np.abs(P00 * X0 + P01 * X1 + u @ B0.T - zc[:, None] * X0) ** 2).sum(axis=1)
                  + (np.abs(P10 * X0 + P11 * X1 + u @ B1.T - zc[:, None] * X1) ** 2).sum(axis=1)
                  + (np.abs(lam * Xc - y @ Bkd.T - zc[:, None] * Xc) ** 2).sum(axis=1))
    size = np.sqrt((np.abs(X0) ** 2 + np.abs(X1) ** 2).sum(axis=1) + (np.abs(Xc) ** 2).sum(axis=1))
    anorm = max(float(np.max(np.linalg.norm(Ps, axis=(1, 2)))), float(np.max(np.abs(lam), initial=0.0))) \
        + np.linalg.norm(U) * np.linalg.norm(Vt)
    if not np.all(res <= _RESIDUAL_TOL * anorm * size):
        return None
    V = np.empty((n, X0.shape[0]), complex)
    V[0:n_p:2], V[1:n_p:2], V[n_p:] = (X0 / sc).T, X1.T, W @ Xc.T
    V /= np.linalg.norm(V, axis=0)[None, :]
    nk = zk.size
    cpx = np.flatnonzero(zk.imag != 0)
    out = np.empty((n, zz.size), complex)                      # the columns in the order of zz
    out[:, :nk], out[:, nk + cpx.size:] = V[:, :nk], V[:, nk:]
    np.conjugate(V[:, cpx], out=out[:, nk:nk + cpx.size])
    return zz, out


def _loop_traces(Ps: np.ndarray, lam: np.ndarray, U: np.ndarray, Vt: np.ndarray) -> tuple[complex, complex, complex]:
    """``trace(A^k)``, ``k = 1, 2, 3``, of ``A = A0 + U V^T``, ``A0`` = the 2x2 blocks ``Ps`` then
    ``diag(lam)``, from the structure: ``O(n r^2)``, ``A`` never formed."""
    n_p = 2 * Ps.shape[0]
    P2 = Ps @ Ps
    tr0 = [np.trace(Q, axis1=1, axis2=2).sum() + np.sum(lam ** j) for j, Q in ((1, Ps), (2, P2), (3, P2 @ Ps))]
    AU, A2U = np.empty_like(U), np.empty_like(U)
    U3 = U[:n_p].reshape(Ps.shape[0], 2, -1)
    AU[:n_p], A2U[:n_p] = (Ps @ U3).reshape(n_p, -1), (P2 @ U3).reshape(n_p, -1)
    AU[n_p:], A2U[n_p:] = lam[:, None] * U[n_p:], lam[:, None] ** 2 * U[n_p:]
    VU, VAU = Vt @ U, Vt @ AU
    return (tr0[0] + np.trace(VU), tr0[1] + 2 * np.trace(VAU) + np.trace(VU @ VU),
            tr0[2] + 3 * np.trace(Vt @ A2U) + 3 * np.trace(VAU @ VU) + np.trace(VU @ VU @ VU))


def _power_sums_match(z: np.ndarray, traces) -> bool:
    """Whether ``sum z^k`` equals ``traces[k - 1]`` to ``_TRACE_TOL`` (relative to ``sum |z|^k``)."""
    return all(abs(np.sum(z ** j) - t) <= _TRACE_TOL * np.sum(np.abs(z) ** j) for j, t in enumerate(traces, start=1))


def _start_vector(size: int) -> np.ndarray:
    """Unit right-hand side of the inverse iteration: spread over every direction, the same each run."""
    v = np.exp(2j * np.pi * 0.6180339887498949 * np.arange(1, size + 1) ** 2)
    return v / np.linalg.norm(v)


def _bordered_vectors(z, rhs_q, ctrl_ok, ctx, work=None):
    """Solutions ``x`` of ``(A' - z) x = -U q`` per ``z`` (``rhs_q`` the ``q``, rows), or with ``rhs_q``
    None null vectors of ``A' - z``; ``A'`` the loop on the live blocks and the controller modes
    (those with ``ctrl_ok`` False left out).

    Unknowns: the two live blocks nearest ``z`` (``x_N``), the controller mode nearest ``z`` (``x_j``) and
    ``c = V^T x``; the others are ``x_F = T_F (f_F - U_F c)``, ``T_F = (A0_F - z)^-1``, ``f = -U q``::

        [ Phi_N - z        0        B_N | 0     ] [x_N]   [ f_N           ]
        [     0         lam_j - z    0  | Bkd_j ] [x_j] = [ f_j           ]
        [ -V_N^T       -V_j^T        G_F        ] [ c ]   [ V_F^T T_F f_F ]

    with ``G_F = I + V_F^T T_F U_F``.  Returns ``(X0, X1, Xc, c)``: the live blocks' two states,
    the controller modes (rows per ``z``) and ``c``.  ``work``: the arrays the resolvent's entries are
    computed in (``inverse``'s; fresh ones when omitted).
    """
    L00, L01, L10, L11, B0L, B1L, C0L, C1L, lam, Bkd, Ckd, Dk, inverse, g_matrix, eye = ctx
    q, bl, nc = z.size, L00.size, lam.size
    mi, r = Dk.shape[0], eye.shape[0]
    rows = np.arange(q)[:, None]
    tF, dkF = inverse(z, work)
    dkF[:, ~ctrl_ok] = 0.0
    kn = min(2, bl)
    kc = min(1, int(ctrl_ok.sum()))
    # nearest live blocks (by their eigenvalues) and controller mode
    hl = 0.5 * (L00 + L11)
    rl = np.sqrt(((0.5 * (L00 - L11)) ** 2 + L01 * L10).astype(complex))
    dist = np.minimum(np.abs(hl + rl - z[:, None]), np.abs(hl - rl - z[:, None]))
    Nb = np.argpartition(dist, kn - 1, axis=1)[:, :kn] if bl > kn else np.broadcast_to(np.arange(kn), (q, kn))
    Nc = (np.argmin(np.where(ctrl_ok, np.abs(lam - z[:, None]), np.inf), axis=1)[:, None] if kc
          else np.zeros((q, 0), int))
    for ti in tF:
        ti[rows, Nb] = 0.0
    dkF[rows, Nc] = 0.0
    o = 2 * kn + kc
    H = np.zeros((q, o + r, o + r), complex)
    for a in range(kn):
        k = Nb[:, a]
        i0, i1 = 2 * a, 2 * a + 1
        H[:, i0, i0], H[:, i0, i1] = L00[k] - z, L01[k]
        H[:, i1, i0], H[:, i1, i1] = L10[k], L11[k] - z
        H[:, i0, o:o + mi], H[:, i1, o:o + mi] = B0L[k], B1L[k]
        H[:, o:o + mi, i0], H[:, o + mi:, i0] = (Dk @ C0L[:, k]).T, C0L[:, k].T
        H[:, o:o + mi, i1], H[:, o + mi:, i1] = (Dk @ C1L[:, k]).T, C1L[:, k].T
    for a in range(kc):
        j = Nc[:, a]
        i = 2 * kn + a
        H[:, i, i] = lam[j] - z
        H[:, i, o + mi:] = Bkd[j]
        H[:, o:o + mi, i] = -Ckd[:, j].T
    H[:, o:, o:] = g_matrix(tF, dkF) + eye
    if rhs_q is None:
        f0 = f1 = np.zeros((q, bl), complex)
        fc = np.zeros((q, nc), complex)
        s = np.linalg.norm(H, axis=1)                           # column equilibration
        s = np.where(s > 0, s, 1.0)
        Hs = H / s[:, None, :]
        try:                                                    # inverse iteration: H^-1 b is the null vector
            y = np.linalg.solve(Hs, np.broadcast_to(_start_vector(o + r), (q, o + r))[..., None].copy())[..., 0]
            ok = np.all(np.isfinite(y), axis=1)
        except np.linalg.LinAlgError:                          # an exactly singular H
            y, ok = np.zeros((q, o + r), complex), np.zeros(q, bool)
        if not ok.all():
            y[~ok] = np.linalg.svd(Hs[~ok])[2][:, -1, :].conj()
        y = y / s
    else:
        f0, f1 = -(rhs_q[:, :mi] @ B0L.T), -(rhs_q[:, :mi] @ B1L.T)
        fc = -(rhs_q[:, mi:] @ Bkd.T)
        fc[:, ~ctrl_ok] = 0.0
        r0, r1, rc = tF[0] * f0 + tF[1] * f1, tF[2] * f0 + tF[3] * f1, dkF * fc
        cy = r0 @ C0L.T + r1 @ C1L.T
        b_ = np.zeros((q, o + r), complex)
        for a in range(kn):
            b_[:, 2 * a], b_[:, 2 * a + 1] = f0[rows[:, 0], Nb[:, a]], f1[rows[:, 0], Nb[:, a]]
        for a in range(kc):
            b_[:, 2 * kn + a] = fc[rows[:, 0], Nc[:, a]]
        b_[:, o:o + mi], b_[:, o + mi:] = -(cy @ Dk.T) + rc @ Ckd.T, -cy
        y = np.linalg.solve(H, b_[..., None])[..., 0]
    c = y[:, o:]
    g0, g1 = f0 - c[:, :mi] @ B0L.T, f1 - c[:, :mi] @ B1L.T  # f_F - U_F c
    X0, X1 = tF[0] * g0 + tF[1] * g1, tF[2] * g0 + tF[3] * g1
    Xc = dkF * (fc - c[:, mi:] @ Bkd.T)
    for a in range(kn):
        X0[rows[:, 0], Nb[:, a]], X1[rows[:, 0], Nb[:, a]] = y[:, 2 * a], y[:, 2 * a + 1]
    for a in range(kc):
        Xc[rows[:, 0], Nc[:, a]] = y[:, 2 * kn + a]
    return X0, X1, Xc, c


def _fixed_vectors(zf, jf, kp, P00, P01, P10, P11, B0, B1, C0, C1, live, pd, fixed, kdriven, block_inverse, ctx):
    """Eigenvectors ``(X0, X1, Xc)`` (one row each) of the fixed eigenvalues ``zf``: the controller modes
    ``jf`` (``e_j``), then the plant blocks ``kp`` (the block's own null vector ``v``).

    With ``x_o`` that own part and ``q = V^T x_o`` the loop's input and measurement it causes, the rest
    solves ``(A' - z) x' = -U q`` on the loop ``A'`` without the fixed blocks and modes
    (:func:`_bordered_vectors`); the fixed blocks and modes the loop drives then follow from the input
    and measurement ``q + V^T x'`` of the whole vector, the undriven ones are 0.
    """
    lam, Bkd, Ckd, Dk = ctx[8:12]
    mi = Dk.shape[0]
    nf, b, nc = zf.size, P00.size, lam.size
    q = np.zeros((nf, ctx[-1].shape[0]), complex)
    ic = np.arange(jf.size)
    q[ic, :mi] = Ckd[:, jf].T                                  # a controller mode's own output
    ip = np.arange(jf.size, nf)
    z = zf[ip]
    m00, m01, m10, m11 = P00[kp] - z, P01[kp] + 0j, P10[kp] + 0j, P11[kp] - z
    # null vector of the block minus z: from the row of the larger norm (a rigid block is defective)
    first = np.abs(m00) ** 2 + np.abs(m01) ** 2 >= np.abs(m10) ** 2 + np.abs(m11) ** 2
    v0, v1 = np.where(first, m01, m11), np.where(first, -m00, -m10)
    v = np.hypot(np.abs(v0), np.abs(v1))
    v0, v1 = v0 / v, v1 / v
    yk = C0[:, kp].T * v0[:, None] + C1[:, kp].T * v1[:, None]  # its measurement
    q[ip, :mi], q[ip, mi:] = -yk @ Dk.T, -yk
    X0, X1 = np.zeros((nf, b), complex), np.zeros((nf, b), complex)
    if live.any() or nc > jf.size:
        X0L, X1L, Xc, c = _bordered_vectors(zf, q, ~fixed, ctx)
        X0[:, live], X1[:, live] = X0L, X1L
    else:
        Xc, c = np.zeros((nf, nc), complex), np.zeros_like(q)
    qt = q + c                                                  # input and measurement of the whole vector
    if pd.size:
        ta = block_inverse(zf, pd)
        ua, ub = qt[:, :mi] @ B0[pd].T, qt[:, :mi] @ B1[pd].T
        X0[:, pd], X1[:, pd] = -(ta[0] * ua + ta[1] * ub), -(ta[2] * ua + ta[3] * ub)
    jd = np.flatnonzero(fixed & kdriven)
    if jd.size:
        Xc[:, jd] = -(qt[:, mi:] @ Bkd[jd].T) / (lam[jd][None, :] - zf[:, None])
    X0[ip, kp], X1[ip, kp] = v0, v1                             # the own parts (overwriting the fills)
    Xc[ic, jf] = 1.0
    return X0, X1, Xc
