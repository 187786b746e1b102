"""Sampled-data simulation of the full linear plant with an exact zero-order hold.

In modal coordinates the plant is a set of decoupled 2x2 blocks (one per mode,
states ``z_p, z_p'``), so the exact ZOH discretization is a closed form per mode and
a step costs O(m) operations.  The discretization is :func:`flexctl.lti.zoh.block_zoh`
(a :class:`~flexctl.plant.modal.ModalModel`) or :func:`flexctl.lti.zoh.zoh_discretize`
(a :class:`control.StateSpace`: block by block when ``A`` is modal, one matrix exponential
otherwise).

Conventions (those of ``control.forced_response`` on the ZOH-sampled system)::

    x[k+1] = Ad x[k] + Bd u[k],   y[k] = C x[k] + D u[k]
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from ..lti.modal import BlockClasses
from ..lti.zoh import block_zoh, zoh_discretize
from ..plant.modal import DEFAULT_OUTPUTS, ModalModel

__all__ = ["LinearModalSimulator", "LinearSimResult"]


@dataclass(frozen=True, eq=False)
class LinearSimResult:
    """Output of :meth:`LinearModalSimulator.simulate`.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample times (s), ``t[k] = k dt``.
    y : ndarray, shape (K, p)
        Outputs ``C x[k] + D u[k]`` (units of the outputs).
    u : ndarray, shape (K, 2)
        The inputs (N m).
    x_final : ndarray, shape (n,)
        State after the last sample, ``x[K]``.
    outputs : tuple of str
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x_final: np.ndarray
    outputs: tuple[str, ...]


class LinearModalSimulator:
    """Exact-ZOH sampled-data simulator of a linear plant.

    Parameters
    ----------
    plant : ModalModel or control.StateSpace
        A modal model (states ``z_p, z_p'`` per mode, as :func:`~flexctl.plant.modal.full_plant`)
        or any continuous ``StateSpace``.
    dt : float
        Sample time (s); the input is held over each sample.
    outputs : sequence of str
        For a ``ModalModel`` only: the output names (default theta1, theta2, tip).
    modes : sequence of int, optional
        For a ``ModalModel`` only: modes kept (default all).

    Attributes
    ----------
    x : ndarray, shape (n,)
        Current state, ordered (z_1, z_1', z_2, z_2', ...) in the modal case.
    modal : bool
        The plant is stepped as decoupled 2x2 blocks (a ``ModalModel``, or a ``StateSpace`` whose
        ``A`` is block diagonal); otherwise as one dense ``Ad, Bd``.
    classes : BlockClasses
        In the modal case: the rigid and under-damped blocks (closed-form ZOH, and the fast
        paths of :meth:`simulate`); every other block is stepped by its own ``Phi_k, Gamma_k``.
    """

    def __init__(self, plant: ModalModel | control.StateSpace, dt: float, *,
                 outputs: Sequence[str] = DEFAULT_OUTPUTS, modes: Sequence[int] | None = None):
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt={dt!r}: must be a finite number > 0 (s)")
        self.dt = dt
        if isinstance(plant, ModalModel):
            sel = np.arange(plant.n_modes) if modes is None else np.asarray(modes, int)
            w = plant.omega[sel]
            zeta = np.where(w > 0, plant.zeta, 0.0)
            f = plant.f[sel]
            Om = plant.Omega(tuple(outputs))[:, sel]
            self.outputs = tuple(outputs)
            blocks = np.zeros((w.shape[0], 2, 2))
            blocks[:, 0, 1] = 1.0
            blocks[:, 1, 0] = -w**2
            blocks[:, 1, 1] = -2.0 * zeta * w
            B_blocks = np.zeros((w.shape[0], 2, f.shape[1]))
            B_blocks[:, 1, :] = f
            Phi, Gam, cls = block_zoh(blocks, B_blocks, dt)
            self._set_modal(Phi, Gam, cls, Om, np.zeros_like(Om), np.zeros((Om.shape[0], f.shape[1])))
        elif isinstance(plant, control.StateSpace):
            if plant.dt not in (0, None):
                raise ValueError("plant must be a continuous-time StateSpace (dt = 0)")
            self.outputs = tuple(plant.output_labels)
            zm = zoh_discretize(plant, dt)
            if zm.blocks:
                n, m = zm.Bd.shape
                self._set_modal(zm.Ad, zm.Bd.reshape(n // 2, 2, m), zm.classes, zm.C[:, 0::2], zm.C[:, 1::2], zm.D)
            else:
                self.modal = False
                self.Ad, self.Bd, self.C, self.D = zm.Ad, zm.Bd, zm.C, zm.D
                self.n_states = zm.Bd.shape[0]
        else:
            raise TypeError("plant must be a ModalModel or a control.StateSpace")
        self.reset()

    def _set_modal(self, Phi: np.ndarray, Gam: np.ndarray, classes: BlockClasses, Cz: np.ndarray,
                   Cdz: np.ndarray, D: np.ndarray) -> None:
        """Blocks ``Phi`` (k, 2, 2), ``Gam`` (k, 2, m); outputs ``Cz z + Cdz z' + D u``."""
        self.modal = True
        self.classes = classes
        self._p00, self._p01, self._p10, self._p11 = Phi[:, 0, 0], Phi[:, 0, 1], Phi[:, 1, 0], Phi[:, 1, 1]
        self._gz = np.ascontiguousarray(Gam[:, 0, :])       # (k, m): z response to a held unit input
        self._gd = np.ascontiguousarray(Gam[:, 1, :])
        self._Om, self._Omd, self.D = np.asarray(Cz, float), np.asarray(Cdz, float), np.asarray(D, float)
        self._rates = bool(np.any(self._Omd))               # some output reads a z'
        self.n_states = 2 * Phi.shape[0]

    # -- state ------------------------------------------------------------------------------
    def reset(self, x0: np.ndarray | None = None) -> None:
        """Set the state (default zero); ``x0`` of shape (n,)."""
        x = np.zeros(self.n_states) if x0 is None else np.array(x0, float).ravel()
        if x.shape[0] != self.n_states:
            raise ValueError(f"x0: {x.shape[0]} entries, expected {self.n_states}")
        if self.modal:
            self._z, self._zd = x[0::2].copy(), x[1::2].copy()
        else:
            self._x = x

    @property
    def x(self) -> np.ndarray:
        if self.modal:
            x = np.empty(self.n_states)
            x[0::2], x[1::2] = self._z, self._zd
            return x
        return self._x.copy()

    def _y(self, z: np.ndarray, zd: np.ndarray) -> np.ndarray:
        """``Cz z + Cdz z'`` for the modal states."""
        y = self._Om @ z
        return y + self._Omd @ zd if self._rates else y

    def output(self, u: np.ndarray | None = None) -> np.ndarray:
        """Outputs at the current sample, ``C x + D u`` (``u`` default 0), shape (p,)."""
        du = 0.0 if u is None else self.D @ np.asarray(u, float)
        if self.modal:
            return self._y(self._z, self._zd) + du
        return self.C @ self._x + du

    def step(self, u: np.ndarray) -> np.ndarray:
        """Advance one sample with ``u`` (m,) held; returns ``C x`` at the new sample."""
        u = np.asarray(u, float)
        if self.modal:
            z, zd = self._z, self._zd
            self._z = self._p00 * z + self._p01 * zd + self._gz @ u
            self._zd = self._p10 * z + self._p11 * zd + self._gd @ u
            return self._y(self._z, self._zd)
        self._x = self.Ad @ self._x + self.Bd @ u
        return self.C @ self._x

    _CHUNK = 64

    def _flex_setup(self) -> None:
        """Eigen-decomposition of the under-damped 2x2 blocks and the powers lam^i, i < chunk."""
        f = self.classes.underdamped
        w, sig = self.classes.omega[f], self.classes.sigma[f]
        s_ = -sig + 1j * np.sqrt(w**2 - sig**2)              # continuous eigenvalue of each block
        d = np.conj(s_) - s_
        self._fl = dict(mask=f, s=s_, w0=np.conj(s_) / d, w1=-1.0 / d,
                        P=np.exp(np.outer(np.arange(self._CHUNK + 1) * self.dt, s_)))
        w0, w1 = self._fl["w0"], self._fl["w1"]
        self._fl["g"] = w0[:, None] * self._gz[f] + w1[:, None] * self._gd[f]      # (mf, m)
        Om, Omd = self._Om[:, f], self._Omd[:, f]
        P = self._fl["P"]
        # Markov parameters of these modes: y[k] += sum_{j<k} H[k-1-j] u[j], l < chunk
        # (z = 2 Re xi, z' = 2 Re s xi)
        H = 2.0 * np.einsum("lm,mc,pm->lpc", P[:-1], self._fl["g"], Om).real
        if self._rates:
            H += 2.0 * np.einsum("lm,mc,pm->lpc", P[:-1] * s_, self._fl["g"], Omd).real
        T, nu = self._CHUNK, self._gz.shape[1]
        W = np.zeros((T, Om.shape[0], T, nu))
        for i in range(1, T):
            W[i, :, :i, :] = np.transpose(H[i - 1::-1], (1, 0, 2))
        self._fl["W"] = W.reshape(T * Om.shape[0], T * nu)
        self._fl["Om"], self._fl["Omd"] = Om, Omd

    def _modal_outputs(self, U: np.ndarray) -> np.ndarray:
        """Outputs C x[k], k = 0..K-1 (shape (K, p)) for held inputs ``U``; updates the state.

        Rigid modes in closed form (cumulative sums).  Under-damped modes on the eigenvectors of
        each 2x2 block, xi[k+1] = lam xi[k] + g u[k], advanced a chunk of samples at a time:
        free response and state update by matrix products with the precomputed powers
        lam^i, forced response by the block-Toeplitz matrix of the Markov parameters.  Any other
        block (over- or critically damped) by its own recursion ``Phi_k, Gamma_k``."""
        K, h = U.shape[0], self.dt
        Y = np.zeros((K, self._Om.shape[0]))
        rig = self.classes.rigid
        if np.any(rig):
            v = U @ self._gd[rig].T / h                         # modal forces of the rigid modes
            z0, zd0 = self._z[rig], self._zd[rig]
            cv = np.vstack([np.zeros((1, v.shape[1])), np.cumsum(v, axis=0)])     # sum_{j<k} v_j
            zd = zd0 + h * cv
            ccv = np.vstack([np.zeros((1, v.shape[1])), np.cumsum(cv[:-1], axis=0)])
            z = z0 + h * np.arange(K + 1)[:, None] * zd0 + h * h * (ccv + 0.5 * cv)
            Y += z[:-1] @ self._Om[:, rig].T
            if self._rates:
                Y += zd[:-1] @ self._Omd[:, rig].T
            self._z[rig], self._zd[rig] = z[-1], zd[-1]
        oth = ~self.classes.closed
        if np.any(oth):
            p00, p01, p10, p11 = self._p00[oth], self._p01[oth], self._p10[oth], self._p11[oth]
            gz, gd = self._gz[oth], self._gd[oth]
            z, zd = self._z[oth], self._zd[oth]
            Z, Zd = np.empty((K, z.shape[0])), np.empty((K, z.shape[0]))
            for k in range(K):
                Z[k], Zd[k] = z, zd
                z, zd = p00 * z + p01 * zd + gz @ U[k], p10 * z + p11 * zd + gd @ U[k]
            Y += Z @ self._Om[:, oth].T + Zd @ self._Omd[:, oth].T
            self._z[oth], self._zd[oth] = z, zd
        if not np.any(self.classes.underdamped):
            return Y
        if not hasattr(self, "_fl"):
            self._flex_setup()
        fl = self._fl
        f, P, g, W, Om, Omd, T = fl["mask"], fl["P"], fl["g"], fl["W"], fl["Om"], fl["Omd"], self._CHUNK
        p, nu = Om.shape[0], U.shape[1]
        xi = fl["w0"] * self._z[f] + fl["w1"] * self._zd[f]
        PrT = P[T - 1::-1].T                                  # (mf, T): lam^(T-1-j)
        for k0 in range(0, K, T):
            n = min(T, K - k0)
            Uc = U[k0:k0 + n]
            Xi = P[:n] * xi
            Y[k0:k0 + n] += 2.0 * (Xi.real @ Om.T)
            if self._rates:
                Y[k0:k0 + n] += 2.0 * ((Xi * fl["s"]).real @ Omd.T)
            Up = np.zeros((T, nu))
            Up[:n] = Uc
            Y[k0:k0 + n] += (W @ Up.ravel()).reshape(T, p)[:n]
            Pr = PrT if n == T else P[n - 1::-1].T
            xi = P[n] * xi + np.sum(g * (Pr @ Uc), axis=1)
        self._z[f], self._zd[f] = 2.0 * xi.real, 2.0 * (fl["s"] * xi).real
        return Y

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None) -> LinearSimResult:
        """Run an input sequence ``u`` of shape (K, 2) (held over each sample) from ``x0``."""
        U = np.atleast_2d(np.asarray(u, float))
        self.reset(x0)
        K = U.shape[0]
        if self.modal:
            Y = self._modal_outputs(U) + U @ self.D.T
        else:
            X = np.empty((K, self.n_states))
            x = self._x
            for k in range(K):
                X[k] = x
                x = self.Ad @ x + self.Bd @ U[k]
            self._x = x
            Y = X @ self.C.T + U @ self.D.T
        return LinearSimResult(t=np.arange(K) * self.dt, y=Y, u=U, x_final=self.x, outputs=self.outputs)
