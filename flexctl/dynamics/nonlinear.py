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
inertial force, the arrowhead mass, the integrator's iteration matrix, the outputs) is one
:class:`~flexctl.dynamics.floating_frames.FloatingFrame` of :mod:`.floating_frames`
(:attr:`NonlinearArm.floating_frame`).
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


def _link_stiffness(link, n_e: int) -> np.ndarray:
    """Clamped-root stiffness of one link in (w_2, psi_2, ..., w_N, psi_N), dense (2N-2)^2."""
    return _free_link_stiffness(link, n_e)[2:, 2:]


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
    frame : {'root', 'chord'}
        Floating frame of each link (see the module docstring).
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
    frame: str = "root"

    # -- layout ---------------------------------------------------------------------------
    @property
    def ndof(self) -> int:
        """Number of generalized coordinates n = 4 N - 2."""
        return 4 * self.n_elements + 2

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    def index(self, link: int, node: int, dof: str) -> int:
        """Position in ``q`` of ``dof`` ('w' or 'psi') at ``node`` (1..N-1 counted from 0 at the
        root, negative from the tip) of ``link`` (1 or 2); the root node has no coordinate."""
        node = node % self.n_nodes
        if node == 0:
            raise ValueError("the root node is clamped in the link frame: no elastic coordinate")
        return 2 + (link - 1) * 2 * self.n_elements + 2 * (node - 1) + (0 if dof == "w" else 1)

    @cached_property
    def _slices(self):
        ne = self.n_elements
        return (slice(2, 2 + 2 * ne, 2), slice(3, 2 + 2 * ne, 2), slice(2 + 2 * ne, None, 2),
                slice(3 + 2 * ne, None, 2))

    @cached_property
    def _cidx(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Chord frame: positions in q of w (interior nodes, N-2) and psi (all N nodes) of each link."""
        N = self.n_nodes
        out = []
        for j in (1, 2):
            o = 2 + (j - 1) * (2 * N - 2)
            iw = o + 1 + 2 * np.arange(N - 2)
            ip = np.concatenate([[o], o + 2 + 2 * np.arange(N - 2), [o + 2 * N - 3]]) if N > 2 else np.array([o, o + 1])
            out += [iw, ip]
        return tuple(out)

    def elastic_parts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elastic displacements w (m) and rotations psi (rad) in the link frames, each (..., k)."""
        return self.floating_frame.elastic_parts(q)

    @cached_property
    def floating_frame(self) -> FloatingFrame:
        """The frame-dependent half of the model (:mod:`.floating_frames`), by ``frame``."""
        return FRAME_MODELS[self.frame](self)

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
        b, Mbb, Mbr, d = self._mass_parts(np.asarray(q, float))
        M = np.diag(d)
        M[b, :] += Mbr
        M[:, b] += Mbr.T
        M[np.ix_(b, b)] = Mbb
        return M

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

    def outputs(self, q: np.ndarray, qd: np.ndarray | None = None, *, reference_angle: float = 0.0
                ) -> dict[str, np.ndarray]:
        """Every output of :data:`NL_OUTPUT_NAMES` plus ``tip_xy`` (shape (..., 2)).

        ``q`` of shape (n,) or (K, n); ``qd`` is accepted for interface symmetry (no output
        needs it).  ``reference_angle`` (rad) turns the reference line of ``tip``."""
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


def _fe_map(links: tuple[LinkMasses, LinkMasses], fe: FEModel) -> np.ndarray:
    """q_fe = T q about the straight arm at theta = 0: u = x theta + w (+ joint-2 translation),
    phi = theta + psi."""
    N = fe.n_nodes
    n = fe.dof
    ne = N - 1
    Tfull = _rigid_fe_map(links, N, n)
    for i in range(N):
        u1, p1 = 2 * i, 2 * i + 1
        u2, p2 = 2 * N + 2 * i, 2 * N + 2 * i + 1
        Tfull[u2, 2 + 2 * (ne - 1)] = 1.0          # link 2 rides on w_N of link 1
        if i > 0:
            Tfull[u1, 2 + 2 * (i - 1)] = 1.0
            Tfull[p1, 3 + 2 * (i - 1)] = 1.0
            Tfull[u2, 2 + 2 * ne + 2 * (i - 1)] = 1.0
            Tfull[p2, 3 + 2 * ne + 2 * (i - 1)] = 1.0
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


def _link_stiffness_chord(link, n_e: int) -> np.ndarray:
    """Pinned-pinned stiffness of one link in (psi_1, w_2, psi_2, ..., w_{N-1}, psi_{N-1}, psi_N)."""
    K = _free_link_stiffness(link, n_e)
    keep = np.setdiff1d(np.arange(K.shape[0]), [0, K.shape[0] - 2])
    return K[np.ix_(keep, keep)]


def _fe_map_chord(links: tuple[LinkMasses, LinkMasses], fe: FEModel, cidx) -> np.ndarray:
    """q_fe = T q about the straight arm at theta = 0, chord frames: u = x theta + w,
    phi = theta + psi (link 2: u = L1 theta1 + x theta2 + w)."""
    N = fe.n_nodes
    iw1, ip1, iw2, ip2 = cidx
    Tfull = _rigid_fe_map(links, N, fe.dof)
    for i in range(N):
        u1, p1 = 2 * i, 2 * i + 1
        u2, p2 = 2 * N + 2 * i, 2 * N + 2 * i + 1
        Tfull[p1, ip1[i]] = 1.0
        Tfull[p2, ip2[i]] = 1.0
        if 0 < i < N - 1:
            Tfull[u1, iw1[i - 1]] = 1.0
            Tfull[u2, iw2[i - 1]] = 1.0
    return Tfull[fe.kept, :]


FRAMES = tuple(FRAME_MODELS)


def build_nonlinear_arm(params: ArmParams, n_elements: int | None = None, zeta: float | None = None,
                        frame: str = "root") -> NonlinearArm:
    """Build the nonlinear arm.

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
    n = 4 * n_e + 2
    if frame == "chord":
        return _build_chord(params, n_e, zeta, links)
    K = np.zeros((n, n))
    K[2:2 + 2 * n_e, 2:2 + 2 * n_e] = _link_stiffness(params.link1, n_e)
    K[2 + 2 * n_e:, 2 + 2 * n_e:] = _link_stiffness(params.link2, n_e)
    F = np.zeros((n, 2))
    F[0, 0] = 1.0
    F[1, 1] = 1.0
    F[0, 1] = -1.0
    F[3 + 2 * (n_e - 1), 1] = -1.0                      # stator reaction on link 1's tip rotation
    fe = build_fe_model(params, n_e, mass="lumped", bc="free")
    T = _fe_map(links, fe)
    modal = modal_analysis(fe, zeta=zeta)
    Phi = np.linalg.solve(T, modal.Phi)                 # modes in these coordinates (M0-orthonormal)
    arm0 = NonlinearArm(params, n_e, links, K, np.zeros((n, n)), F, zeta, T, modal.omega)
    M0 = arm0.mass_matrix(arm0.configuration())
    MPhi = M0 @ Phi
    C = (MPhi * (2.0 * zeta * modal.omega)) @ MPhi.T
    C = 0.5 * (C + C.T)
    return NonlinearArm(params, n_e, links, K, C, F, zeta, T, modal.omega)


def _build_chord(params: ArmParams, n_e: int, zeta: float, links) -> NonlinearArm:
    n = 4 * n_e + 2
    m = 2 * n_e
    K = np.zeros((n, n))
    K[2:2 + m, 2:2 + m] = _link_stiffness_chord(params.link1, n_e)
    K[2 + m:, 2 + m:] = _link_stiffness_chord(params.link2, n_e)
    dummy = NonlinearArm(params, n_e, links, K, np.zeros((n, n)), np.zeros((n, 2)), zeta, np.eye(n),
                         np.zeros(n), "chord")
    iw1, ip1, iw2, ip2 = dummy._cidx
    F = np.zeros((n, 2))
    F[0, 0] = F[ip1[0], 0] = 1.0                        # tau1 d(theta1 + psi_1,1)
    F[1, 1] = F[ip2[0], 1] = 1.0                        # tau2 d(theta2 + psi_1,2 - theta1 - psi_N,1)
    F[0, 1] = F[ip1[-1], 1] = -1.0
    fe = build_fe_model(params, n_e, mass="lumped", bc="free")
    T = _fe_map_chord(links, fe, dummy._cidx)
    modal = modal_analysis(fe, zeta=zeta)
    Phi = np.linalg.solve(T, modal.Phi)
    M0 = dummy.mass_matrix(dummy.configuration())
    MPhi = M0 @ Phi
    C = (MPhi * (2.0 * zeta * modal.omega)) @ MPhi.T
    C = 0.5 * (C + C.T)
    return NonlinearArm(params, n_e, links, K, C, F, zeta, T, modal.omega, "chord")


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
