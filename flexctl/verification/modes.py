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
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..synthesis.controller import Controller
from .linear import zoh_discretize

__all__ = ["ClosedLoopModes", "closed_loop_modes"]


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
                      mode_index: np.ndarray | None = None) -> ClosedLoopModes:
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
    """
    dt = controller.dt
    Kd = controller.discrete()
    labels = list(plant.output_labels)
    zm = zoh_discretize(plant, dt)
    Ap, Bp = zm.dense(), zm.Bd
    rows = [labels.index(o) for o in controller.measurements]
    Cp, Dp = zm.C[rows], zm.D[rows]
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in (Kd.A, Kd.B, Kd.C, Kd.D))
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
    n_p, n_k = Ap.shape[0], Ak.shape[0] + m
    Ac = np.asarray(plant.A, float)
    modal = zm.blocks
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
