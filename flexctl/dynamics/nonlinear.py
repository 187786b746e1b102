"""The floating-frame nonlinear 202-DOF arm: exact rigid-body kinematics, small elastic deformation in each link's frame.

The verification default is the geometrically exact co-rotational plant
(:mod:`flexctl.dynamics.corotational`, ``docs/theory/corotational.md``); this model is the
cheaper option, exact only while the elastic displacements stay small in the link frame.
Its coordinates in the two frames (``frame="root"``: clamped at each link's root;
``frame="chord"``: through both end nodes), the equations of motion
``M(q) q'' + h(q, q') + K q + C q' = F tau`` (lumped masses, exact kinematics, Hermite
strain energy in the link frame, the linear model's modal damping, complex-step tangents)
and the reason for two frames are derived in ``docs/theory/floating_frame.md``.

The model is always lumped-mass whatever ``params.mass`` says; its linearization at
alpha = 0 equals ``build_fe_model(params, mass="lumped")``.

Code layout: :class:`NonlinearArm` holds what both frames share (stiffness, damping, input
matrix, mass solves, tangents, energies, linearization); what depends on the frame (the
coordinate layout, the inertial force, the arrowhead mass, the integrator's iteration matrix,
the outputs) is one :class:`~flexctl.dynamics.floating_frames.FloatingFrame` of
:mod:`.floating_frames` (:attr:`NonlinearArm.floating_frame`).  One build,
:func:`build_nonlinear_arm`, makes either arm: the frame supplies the link coordinates the
stiffness keeps, the input matrix and the map to the FE model's coordinates; the modal
damping is then built once, on the frame's mass matrix at the straight arm.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
import scipy.linalg as la

from ..params import ArmParams
from ..plant.fe import FEModel, _link_matrices, build_fe_model
from ..plant.modal import modal_analysis
from ._masses import LinkMasses, mass_distribution
from .floating_frames import FRAME_MODELS, FloatingFrame

__all__ = ["NonlinearArm", "LinearizedArm", "build_nonlinear_arm", "AlphaFrequencies", "linear_frequencies", "NL_OUTPUT_NAMES",
           "FRAMES"]

#: Outputs of :meth:`NonlinearArm.outputs` with units.
NL_OUTPUT_NAMES = {
    "theta1": "rad, absolute angle of link 1 at joint 1",
    "theta2": "rad, absolute angle of link 2's root (motor-2 rotor)",
    "alpha": "rad, relative joint-2 angle theta2 - theta1 - psi_N,1",
    "tip_deflection": "m, elastic tip deflection w_N of link 2 in its root-clamped frame",
    "strain1": "1, surface bending strain at link 1's root (curvature * thickness/2)",
    "strain2": "1, surface bending strain at link 2's root (curvature * thickness/2)",
    "tip": "m, tip displacement across the reference line (the ground x axis turned by "
           "reference_angle); linearizes to the FE output 'tip' (u_N,2)",
    "tip_transverse": "m, tip distance from the line of the straight arm at angle theta1 "
                      "(everything but the rigid rotation about joint 1)",
    "tip_x": "m, Cartesian tip position, ground frame",
    "tip_y": "m, Cartesian tip position, ground frame",
}


def _free_link_stiffness(link, n_e: int) -> np.ndarray:
    """Free-free stiffness of one link in (w_1, psi_1, ..., w_N, psi_N), dense (2N)^2: the FE
    model's own assembly (:func:`flexctl.plant.fe._link_matrices`)."""
    return _link_matrices(link, n_e, "lumped", 1.0)[0].toarray()


def _dense_mass(parts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """The dense mass matrix from its arrowhead parts ``(b, M_bb, M_br, d)``
    (:meth:`~flexctl.dynamics.floating_frames.FloatingFrame.mass_parts`)."""
    b, Mbb, Mbr, d = parts
    M = np.diag(d)
    M[b, :] += Mbr
    M[:, b] += Mbr.T
    M[np.ix_(b, b)] = Mbb
    return M


@dataclass(frozen=True, eq=False)
class NonlinearArm:
    """The nonlinear flexible two-link arm (build with :func:`build_nonlinear_arm`).

    Attributes
    ----------
    params : ArmParams
    n_elements : int
        Elements per link; ``ndof = 4 n_elements + 2``.
    links : tuple of LinkMasses
        Node abscissae, masses and inertias of both links.
    K : ndarray, shape (n, n)
        Stiffness (N/m, N, N m per rad) on the elastic coordinates; zero on theta1, theta2.
    C : ndarray, shape (n, n)
        Modal damping matrix.
    F : ndarray, shape (n, 2)
        Generalized forces per unit motor torque (tau1, tau2).
    zeta : float
        Modal damping ratio used for ``C``.
    T_fe : ndarray, shape (n, n)
        Map of these coordinates to the linear FE model's about the straight arm at
        theta = 0: ``q_fe = T_fe q`` (lumped FE model with ``n_elements``).
    modal_omega : ndarray, shape (n,)
        Natural frequencies (rad/s) of the linearization at alpha = 0.
    floating_frame : FloatingFrame
        The frame-dependent half of the model (:mod:`.floating_frames`), built for these links.
    """

    params: ArmParams
    n_elements: int
    links: tuple[LinkMasses, LinkMasses]
    K: np.ndarray
    C: np.ndarray
    F: np.ndarray
    zeta: float
    T_fe: np.ndarray
    modal_omega: np.ndarray
    floating_frame: FloatingFrame

    @property
    def frame(self) -> str:
        """Floating frame of each link, ``'root'`` or ``'chord'`` (see the module docstring)."""
        return self.floating_frame.name

    # -- layout ---------------------------------------------------------------------------
    @property
    def ndof(self) -> int:
        """Number of generalized coordinates n = 4 N - 2."""
        return 4 * self.n_elements + 2

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    def elastic_parts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elastic displacements w (m) and rotations psi (rad) in the link frames, each (..., k)."""
        return self.floating_frame.elastic_parts(q)

    @cached_property
    def _KC(self) -> np.ndarray:
        return np.hstack([self.K, self.C])

    # -- configuration ------------------------------------------------------------------
    def configuration(self, theta1: float = 0.0, alpha: float = 0.0) -> np.ndarray:
        """Undeformed configuration q with joint angle theta1 and relative angle alpha (rad)."""
        q = np.zeros(self.ndof)
        q[0], q[1] = theta1, theta1 + alpha
        return q

    # -- inertia ----------------------------------------------------------------------------
    def inertial_force(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Generalized inertial force ``M(q) q'' + h(q, q')``, exact.

        Parameters
        ----------
        q, qd, qdd : ndarray, shape (..., n)
            Coordinates, rates and accelerations (real or complex; leading dimensions are batched).

        Returns
        -------
        ndarray, shape (..., n)
        """
        return self.floating_frame.inertial_force(q, qd, qdd)

    def _inertial_1d(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """:meth:`inertial_force` for one real configuration (the integrator's hot path)."""
        return self.floating_frame.inertial_1d(q, qd, qdd)

    def _mass_parts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Arrowhead parts of M(q): border indices b (k,), M_bb (k, k), M_br (k, n), diag d (n,), with
        k = 3 in the root frame, 2 in the chord frame.

        ``M = M_bb on (b, b) + M_br on (b, :) and its transpose + diag(d)`` where ``M_br`` and
        ``d`` are zero on the border columns."""
        return self.floating_frame.mass_parts(q)

    def mass_border_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The only configuration-dependent part of M(q): border indices b (k,) and the rows
        ``M(q)[b, :]`` (k, n); the rest of M is the constant diagonal of node masses/inertias."""
        return self.floating_frame.mass_border_rows(q)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix M(q), dense (n, n), symmetric positive definite (kg, kg m, kg m^2)."""
        return _dense_mass(self._mass_parts(np.asarray(q, float)))

    def solve_mass(self, q: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """``M(q)^{-1} rhs`` in O(n) by the arrowhead structure; ``rhs`` of shape (n,) or (n, k)."""
        b, Mbb, Mbr, d = self._mass_parts(np.asarray(q, float))
        rhs = np.asarray(rhs, float)
        dd = d.copy()
        dd[b] = 1.0
        Y = (Mbr.T / dd[:, None])                    # (n, 3), zero rows on b
        schur = Mbb - Mbr @ Y
        rb = rhs[b] - Y.T @ rhs if rhs.ndim == 1 else rhs[b] - Y.T @ rhs
        xb = np.linalg.solve(schur, rb)
        x = (rhs.T / dd).T - Y @ xb
        x[b] = xb
        return x

    # -- equations of motion ---------------------------------------------------------------
    def rhs(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Generalized force ``F tau - h(q, q') - K q - C q'`` with ``M(q) q'' = rhs`` (shape (..., n))."""
        z = np.zeros_like(q)
        return np.asarray(tau) @ self.F.T - self.inertial_force(q, qd, z) - q @ self.K.T - qd @ self.C.T

    def acceleration(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics ``q'' = M(q)^{-1} rhs(q, q', tau)``, shape (n,)."""
        return self.solve_mass(q, self.rhs(q, qd, tau))

    def residual(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``M(q) q'' + h(q, q') + K q + C q' - F tau`` (zero on a solution), shape (..., n)."""
        return (self.inertial_force(q, qd, qdd) + np.concatenate([q, qd], axis=-1) @ self._KC.T
                - np.asarray(tau) @ self.F.T)

    def tangent(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact tangent matrices of the residual: ``(dR/dq, dR/dq')``, each (n, n).

        ``dR/dq = K + d(M q'' + h)/dq`` (geometric and centrifugal stiffness),
        ``dR/dq' = C + dh/dq'`` (gyroscopic); by complex-step differentiation of
        :meth:`inertial_force`, batched over all n directions (exact to rounding)."""
        n = self.ndof
        hstep = 1e-30
        E = 1j * hstep * np.eye(n)
        q, qd, qdd = (np.asarray(v, float) for v in (q, qd, qdd))
        Kq = self.inertial_force(q[None, :] + E, qd[None, :], qdd[None, :]).imag.T / hstep
        Kv = self.inertial_force(q[None, :], qd[None, :] + E, qdd[None, :]).imag.T / hstep
        return self.K + Kq, self.C + Kv

    def iteration_parts(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, cq: float, cv: float
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Structured exact Jacobian of ``R(q* + cq x, v* + cv x, x)`` in x, less ``cq K + cv C``.

        ``J = M + cq dQ/dq + cv dQ/dq'`` (Q = M q'' + h) is diagonal except for the border
        rows and columns b = (theta1, theta2, w_N,1) (root frame; (theta1, theta2) in the chord
        frame): off the border, dQ/dq is the centrifugal term ``-m omega_j^2`` on each w and
        dQ/dq' vanishes.

        Returns
        -------
        b : ndarray, shape (k,)
        rows : ndarray, shape (k, n)
            ``J[b, :]`` (analytic off the border columns).
        cols : ndarray, shape (n, k)
            ``J[:, b]`` with the rows b set to zero (complex-step, 2 k directions).
        diag : ndarray, shape (n,)
            Diagonal of J off the border (zero on b).
        """
        return self.floating_frame.iteration_parts(q, qd, qdd, cq, cv)

    # -- energy, momentum, outputs --------------------------------------------------------
    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """1/2 q'^T M(q) q' (J)."""
        return 0.5 * float(qd @ (self.mass_matrix(q) @ qd))

    def strain_energy(self, q: np.ndarray) -> float:
        """1/2 q^T K q (J)."""
        return 0.5 * float(q @ (self.K @ q))

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Total mechanical energy T + U (J)."""
        return self.kinetic_energy(q, qd) + self.strain_energy(q)

    def angular_momentum(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Total angular momentum about joint 1 (kg m^2/s): the momentum conjugate to a rigid
        rotation of the whole arm, ``e' M(q) q'`` with ``e = d q / d(rotation) = [1, 1, 0...]``."""
        p = self.mass_matrix(q) @ qd
        return float(p[0] + p[1])

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Cartesian tip position (m), shape (..., 2)."""
        return self.floating_frame.tip_position(q)

    def node_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of every node (m), shape (2, N, 2): link, node, (x, y)."""
        return self.floating_frame.node_positions(q)

    def outputs(self, q: np.ndarray, qd: np.ndarray | None = None, *, reference_angle: float = 0.0, names=None
                ) -> dict[str, np.ndarray]:
        """Every output of :data:`NL_OUTPUT_NAMES` plus ``tip_xy`` (shape (..., 2)).

        ``q`` of shape (n,) or (K, n); ``qd`` and ``names`` (the outputs the caller reads) are
        accepted for interface symmetry (no output needs ``qd``; all are cheap here).
        ``reference_angle`` (rad) turns the reference line of ``tip``."""
        return self.floating_frame.outputs(q, reference_angle)

    # -- linearization ----------------------------------------------------------------------
    def linearize(self, theta1: float = 0.0, alpha: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                              np.ndarray]:
        """Linear model ``M dq'' + C dq' + K dq = F dtau`` about the undeformed arm at rest with
        joint angle ``theta1`` and relative angle ``alpha`` (rad), in these coordinates.

        At rest the velocity terms and their derivatives vanish, so the linearization is
        ``(M(q0), C, K, F)``; at alpha = 0 it equals ``T_fe' (M_fe, C_fe, K_fe, F_fe) T_fe``."""
        q0 = self.configuration(theta1, alpha)
        return self.mass_matrix(q0), self.C.copy(), self.K.copy(), self.F.copy()

    def linearized(self, theta1: float = 0.0, alpha: float = 0.0) -> "LinearizedArm":
        """:meth:`linearize` packaged for :class:`~flexctl.dynamics.integrator.GeneralizedAlpha`."""
        M, C, K, F = self.linearize(theta1, alpha)
        return LinearizedArm(self, self.configuration(theta1, alpha), M, C, K, F)


@dataclass(frozen=True, eq=False)
class LinearizedArm:
    """The linearization ``M dq'' + C dq' + K dq = F tau`` of a :class:`NonlinearArm` as an object
    the :class:`~flexctl.dynamics.integrator.GeneralizedAlpha` integrator can run (same
    coordinates, constant arrowhead M), so that linear and nonlinear models can be compared
    with identical time discretization.  ``q`` here is the deviation from ``q0``.

    Attributes
    ----------
    arm : NonlinearArm
    q0 : ndarray, shape (n,)
        Linearization point.
    M, C, K, F : ndarray
        From :meth:`NonlinearArm.linearize`.
    """

    arm: NonlinearArm
    q0: np.ndarray
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F: np.ndarray

    @property
    def ndof(self) -> int:
        return self.arm.ndof

    @cached_property
    def _lu(self):
        return la.lu_factor(self.M)

    def inertial_force(self, q, qd, qdd):
        return np.asarray(qdd) @ self.M.T

    def _inertial_1d(self, q, qd, qdd):
        return self.M @ qdd

    def solve_mass(self, q, rhs):
        return la.lu_solve(self._lu, rhs)

    def acceleration(self, q, qd, tau):
        return self.solve_mass(q, self.F @ np.asarray(tau, float) - self.K @ q - self.C @ qd)

    def iteration_parts(self, q, qd, qdd, cq, cv):
        b = self.arm.floating_frame.border
        rows = self.M[b, :].copy()
        cols = self.M[:, b].copy()
        cols[b, :] = 0.0
        diag = np.diag(self.M).copy()
        diag[b] = 0.0
        return b, rows, cols, diag


def _fe_map(links: tuple[LinkMasses, LinkMasses], fe: FEModel, frame: FloatingFrame) -> np.ndarray:
    """q_fe = T q about the straight arm at theta = 0: the rigid columns (u = x theta, phi = theta,
    link 2 also u = L1 theta1) and the frame's elastic unit entries
    (:meth:`~flexctl.dynamics.floating_frames.FloatingFrame.fe_entries`)."""
    Tfull = _rigid_fe_map(links, fe.n_nodes, fe.dof)
    rows, cols = frame.fe_entries()
    Tfull[rows, cols] = 1.0
    return Tfull[fe.kept, :]


def _rigid_fe_map(links: tuple[LinkMasses, LinkMasses], N: int, n: int) -> np.ndarray:
    """The theta columns of q_fe_full = T q (both frames): u = x theta1 on link 1,
    u = L1 theta1 + x theta2 on link 2, phi = theta; shape (4N, n), elastic columns zero."""
    Tfull = np.zeros((4 * N, n))
    i = np.arange(N)
    Tfull[2 * i, 0] = links[0].x
    Tfull[2 * i + 1, 0] = 1.0
    Tfull[2 * N + 2 * i, 0] = links[0].length
    Tfull[2 * N + 2 * i, 1] = links[1].x
    Tfull[2 * N + 2 * i + 1, 1] = 1.0
    return Tfull


def _modal_damping(M0: np.ndarray, Phi: np.ndarray, omega: np.ndarray, zeta: float) -> np.ndarray:
    """``C = (M0 Phi) diag(2 zeta omega) (M0 Phi)'`` for M0-orthonormal modes ``Phi``, symmetrized:
    every mode of the linearization damped at the ratio ``zeta``."""
    MPhi = M0 @ Phi
    C = (MPhi * (2.0 * zeta * omega)) @ MPhi.T
    return 0.5 * (C + C.T)


FRAMES = tuple(FRAME_MODELS)


def build_nonlinear_arm(params: ArmParams, n_elements: int | None = None, zeta: float | None = None,
                        frame: str = "root") -> NonlinearArm:
    """Build the nonlinear arm.

    The frame (:data:`~flexctl.dynamics.floating_frames.FRAME_MODELS`) supplies what differs
    between the frames: the link coordinates the free-free stiffness keeps, the input matrix
    and the map ``T_fe`` to the FE model's coordinates.  The modal damping is that of the lumped
    FE model's modes mapped into these coordinates, on the mass matrix at the straight arm.

    Parameters
    ----------
    params : ArmParams
    n_elements : int, optional
        Elements per link (default ``params.elements_per_link``).
    zeta : float, optional
        Modal damping ratio of every vibration mode (default ``params.zeta``; 0 = undamped).
    frame : {'root', 'chord'}
        Floating frame of each link (module docstring): clamped to the root tangent, or
        through both link ends (pinned-pinned).

    Returns
    -------
    NonlinearArm
    """
    n_e = params.elements_per_link if n_elements is None else int(n_elements)
    zeta = params.zeta if zeta is None else float(zeta)
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"zeta={zeta!r}: must lie in [0, 1)")
    if frame not in FRAMES:
        raise ValueError(f"frame={frame!r}: must be one of {FRAMES}")
    links = mass_distribution(params, n_e)
    ff = FRAME_MODELS[frame](n_e, links)
    n, m = ff.n, 2 * n_e
    keep = np.ix_(ff.link_dofs, ff.link_dofs)
    K = np.zeros((n, n))
    K[2:2 + m, 2:2 + m] = _free_link_stiffness(params.link1, n_e)[keep]
    K[2 + m:, 2 + m:] = _free_link_stiffness(params.link2, n_e)[keep]
    fe = build_fe_model(params, n_e, mass="lumped", bc="free")
    T = _fe_map(links, fe, ff)
    modal = modal_analysis(fe, zeta=zeta)
    Phi = np.linalg.solve(T, modal.Phi)                 # modes in these coordinates (M0-orthonormal)
    M0 = _dense_mass(ff.mass_parts(np.zeros(n)))        # the straight arm at theta = 0
    C = _modal_damping(M0, Phi, modal.omega, zeta)
    return NonlinearArm(params, n_e, links, K, C, ff.input_matrix(), zeta, T, modal.omega, ff)


@dataclass(frozen=True)
class AlphaFrequencies:
    """First vibration frequencies of the linearization about a bent arm.

    Attributes
    ----------
    alpha : ndarray, shape (k,)
        Relative joint-2 angles (rad).
    frequencies_hz : ndarray, shape (k, n_modes)
        Undamped natural frequencies (Hz), rigid-body modes excluded.
    change : ndarray, shape (k, n_modes)
        Relative change from the first entry of ``alpha`` with ``alpha = 0`` if present.
    """

    alpha: np.ndarray
    frequencies_hz: np.ndarray
    change: np.ndarray


def linear_frequencies(arm: NonlinearArm, alphas: Sequence[float], n_modes: int = 4) -> AlphaFrequencies:
    """Vibration frequencies of ``arm.linearize(0, alpha)`` for each alpha (rad)."""
    alphas = np.asarray(alphas, float).ravel()
    out = np.empty((alphas.shape[0], n_modes))
    for j, a in enumerate(alphas):
        M, _, K, _ = arm.linearize(0.0, a)
        lam = la.eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes + 1])
        out[j] = np.sqrt(np.maximum(lam[2:], 0.0)) / (2 * np.pi)
    i0 = int(np.argmin(np.abs(alphas)))
    return AlphaFrequencies(alphas, out, out / out[i0] - 1.0)
