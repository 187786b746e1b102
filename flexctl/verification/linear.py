"""Exact zero-order-hold simulation of a linear plant, one controller sample at a time.

The plant is discretized by :func:`flexctl.lti.zoh.zoh_discretize`: a modal plant (``A`` block
diagonal with 2x2 blocks, as built by :func:`flexctl.plant.full_plant`) block by block, so that
the stiff high modes of the 404-state plant cost nothing and stay exact; any other ``StateSpace``
(a balanced reduction) with one matrix exponential.
"""
from __future__ import annotations

import control
import numpy as np

from ..lti.zoh import zoh_discretize

__all__ = ["LinearPlant"]


class LinearPlant:
    """A linear plant stepped exactly under a torque held over each sample.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous plant, inputs (tau1, tau2) in N m.
    dt : float
        Hold interval (s).
    outputs : sequence of str
        Output names to read, in this order (must be among ``sys.output_labels``).
    """

    def __init__(self, sys: control.StateSpace, dt: float, outputs: tuple[str, ...]):
        labels = list(sys.output_labels)
        self.model = zoh_discretize(sys, dt)
        sel = [labels.index(o) for o in outputs]
        self.C = self.model.C[sel]
        self.D = self.model.D[sel]
        self.outputs = tuple(outputs)
        self.n = self.model.Bd.shape[0]
        if self.model.blocks:
            # modal blocks: positions z and rates dz kept as two contiguous arrays (fast steps)
            Ad = self.model.Ad
            self._a, self._b, self._c, self._d = (np.ascontiguousarray(Ad[:, i, j]) for i, j in
                                                  ((0, 0), (0, 1), (1, 0), (1, 1)))
            self._g0 = np.ascontiguousarray(self.model.Bd[0::2])
            self._g1 = np.ascontiguousarray(self.model.Bd[1::2])
            self._cz = np.ascontiguousarray(self.C[:, 0::2])
            self._cdz = np.ascontiguousarray(self.C[:, 1::2])
        self.reset()

    @property
    def x(self) -> np.ndarray:
        """The state (n,), ordered as the plant's states."""
        if self.model.blocks:
            x = np.empty(self.n)
            x[0::2], x[1::2] = self._z, self._dz
            return x
        return self._x

    def reset(self) -> None:
        """Back to rest at the linearization point."""
        if self.model.blocks:
            self._z = np.zeros(self.n // 2)
            self._dz = np.zeros(self.n // 2)
        else:
            self._x = np.zeros(self.n)
        self._u = np.zeros(self.model.Bd.shape[1])

    def step(self, tau: np.ndarray) -> None:
        """Advance one sample with ``tau`` (N m, shape (2,)) held."""
        tau = np.asarray(tau, float)
        if self.model.blocks:
            z, dz = self._z, self._dz
            self._z = self._a * z + self._b * dz + self._g0 @ tau
            self._dz = self._c * z + self._d * dz + self._g1 @ tau
        else:
            self._x = self.model.Ad @ self._x + self.model.Bd @ tau
        self._u = tau

    def read(self) -> np.ndarray:
        """The outputs (in ``outputs`` order) at the current sample; D acts on the held torque."""
        if self.model.blocks:
            return self._cz @ self._z + self._cdz @ self._dz + self.D @ self._u
        return self.C @ self._x + self.D @ self._u

    def failure(self) -> str:
        """'': an exact discretization steps on from any state (non-finite outputs are the
        loop's to report)."""
        return ""
