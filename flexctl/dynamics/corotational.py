"""Geometrically exact nonlinear plant: co-rotational Euler-Bernoulli beams in absolute
nodal coordinates (theory: ``docs/theory/corotational.md``).

Coordinates
-----------
Every node carries its absolute position (x, y) in the ground frame and the absolute
rotation theta of its cross-section.  Joint 1 is a pin at the origin (link 1's root node has
only its rotation); joint 2 is a pin: link 1's tip node and link 2's root node share one
position and keep separate rotations.  With N = n_e + 1 nodes per link::

    q = [theta_1,0, (x, y, theta)_1,1 ... (x, y, theta)_1,N, theta_2,0, (x, y, theta)_2,1 ... (x, y, theta)_2,N]

``n = 6 n_e + 2`` (302 for 50 elements per link); (x, y)_1,N is joint 2.  The motor
torques do virtual work ``tau1 d theta_1,0 + tau2 (d theta_2,0 - d theta_1,N)`` (rotor on
link 2's root, stator on link 1's tip): the input matrix ``F`` is constant.

Model
-----
Each element is Crisfield's co-rotational beam: a frame follows the element's chord, in
which the deformation is the stretch ``l - l0`` and the end rotations relative to the chord
``theta_i - beta``; the local response is the linear Euler-Bernoulli one (axial EA/l0,
bending EI/l0 [[4, 2], [2, 4]]).  Rigid motions of an element, however large, cost no
strain energy; large elastic rotations and displacements inside a link are exact as the
mesh is refined, the strains are small.  The default mass is the paper's lumped one
(:func:`flexctl.plant.fe.element_mass` and the concentrated masses of :mod:`._masses`): in
absolute coordinates it is constant and diagonal (node masses on x and y, rotary inertias on
theta), so the equations of motion have no velocity terms::

    M q'' + f_int(q) + B(q)' Cd B(q) q' = F tau

With ``mass="consistent"`` each element carries instead the exact kinetic energy of its own
interpolation in the co-rotated frame (linear axial, Hermite transverse), a configuration
dependent banded mass ``M(q)`` with velocity terms ``g(q, q')`` added to the left-hand side.

Axial coordinates.  The linear FE model has no axial coordinate; here the x of every node is
one.  About the straight arm at rest, the axial block (the x's) decouples from the bending
and rigid coordinates (y's and rotations) in M, K and C, and the latter block equals
``build_fe_model(params, mass=...)`` of the same mass model (the selection
:attr:`CorotationalArm.fe_selection`).

Damping is the modal damping of the linearization about the straight arm (the FE modes and
the axial modes, each ``2 zeta omega``, rigid modes undamped) written on the element
deformation rates ``e' = B(q) q'``: ``Cd`` is the unique matrix with ``B0' Cd B0 = C0`` that
vanishes off the deformation space, so the damping force is objective (a rigid motion of
the arm, at any angle, is not damped).
"""
from __future__ import annotations

import math
import operator
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np
import scipy.linalg as la

from ..params import MASS_MODELS, ArmParams
from .._validate import count_argument
from ..plant.fe import build_fe_model, element_mass, elements_per_link
from ..plant.modal import modal_analysis
from . import _corot_kernels as _k
from ._masses import LinkMasses, mass_distribution
from .integrator import generalized_alpha_parameters

__all__ = ["BeamSystem", "CorotationalArm", "CorotationalAlpha", "build_corotational_arm", "cantilever",
           "simulate_exact", "PLANT_MODELS", "build_plant", "integrator_for"]

#: nonlinear plant models by name
PLANT_MODELS = {
    "corotational": "geometrically exact: co-rotational beam elements (large elastic rotations inside each "
                    "link, small strain)",
    "floating-frame-chord": "small elastic deformation in each link's chord frame (linear strain, no axial "
                            "shortening; flexctl.dynamics.nonlinear, frame='chord')",
    "floating-frame-root": "small elastic deformation in each link's root-clamped frame "
                           "(flexctl.dynamics.nonlinear, frame='root')",
}

_NO_DAMPING = np.zeros((0, 0))
_NO_ELEMENTS = np.zeros(0)

# 4-point Gauss-Legendre rule on [0, 1]: exact for the consistent mass (J' J is of degree 6 in xi)
_GX, _GW = np.polynomial.legendre.leggauss(4)
GAUSS_POINTS, GAUSS_WEIGHTS = 0.5 * (_GX + 1.0), 0.5 * _GW


@dataclass(frozen=True, eq=False)
class BeamSystem:
    """An assembly of co-rotational beam elements: a constant diagonal mass, plus optionally
    each element's consistent mass in its co-rotated frame.

    Attributes
    ----------
    dofs : ndarray of int, shape (ne, 6)
        Coordinate index of (x1, y1, theta1, x2, y2, theta2) of each element; -1 where the
        slot is a support or a prescribed motion.
    fixed : ndarray, shape (ne, 6)
        Values of the slots with ``dofs == -1`` (m, rad).
    l0, EA, EI : ndarray, shape (ne,)
        Stress-free element length (m), axial (N) and bending (N m^2) stiffness.
    mass : ndarray, shape (n,)
        Diagonal mass: node masses on x, y (kg) and rotary inertias on theta (kg m^2).
    F : ndarray, shape (n, k)
        Generalized force per unit input.
    Cd : ndarray, shape (3 ne, 3 ne) or (0, 0)
        Damping on the element deformation rates (element-major: stretch, theta_bar_1,
        theta_bar_2); empty: undamped.
    rhoA : ndarray, shape (ne,) or (0,)
        Mass per unit length (kg/m) of each element's consistent mass (the kinetic energy of
        the co-rotated Hermite/linear interpolation, :func:`._corot_kernels.inertia`), added
        to ``mass``; empty: ``mass`` is the whole mass (lumped).
    """

    dofs: np.ndarray
    fixed: np.ndarray
    l0: np.ndarray
    EA: np.ndarray
    EI: np.ndarray
    mass: np.ndarray
    F: np.ndarray
    Cd: np.ndarray = field(default_factory=lambda: _NO_DAMPING)
    rhoA: np.ndarray = field(default_factory=lambda: _NO_ELEMENTS)

    def __post_init__(self):
        # the kernels add each element's tangent entry (a, b) once, at its coordinates' position:
        # two slots of one element on one coordinate would need both (a, b) and (b, a) there
        d = np.sort(np.asarray(self.dofs), axis=1)
        shared = np.flatnonzero(np.any((d[:, 1:] == d[:, :-1]) & (d[:, 1:] >= 0), axis=1))
        if shared.size:
            e = int(shared[0])
            raise ValueError(f"dofs: element {e} has slots {np.asarray(self.dofs)[e].tolist()} of which two are one "
                             "coordinate; an element's six slots are distinct coordinates or -1")

    @property
    def ndof(self) -> int:
        return self.mass.shape[0]

    @property
    def n_elements(self) -> int:
        return self.dofs.shape[0]

    @cached_property
    def bandwidth(self) -> int:
        """Half bandwidth p of the tangent: |i - j| <= p for coupled coordinates."""
        d = self.dofs
        p = 0
        for row in d:
            idx = row[row >= 0]
            if idx.size:
                p = max(p, int(idx.max() - idx.min()))
        return p

    @cached_property
    def envelope(self) -> np.ndarray:
        """The envelope of the L D L' factor of the banded matrices (tangent, mass, iteration
        matrix), (n,) int: column j of the factor has no nonzero more than ``envelope[j]``
        rows below the diagonal (:func:`._corot_kernels.envelope`; a row's leftmost nonzero
        is the lowest coordinate of the elements it belongs to)."""
        first = np.arange(self.ndof)
        for row in self.dofs:
            idx = row[row >= 0]
            if idx.size:
                first[idx] = np.minimum(first[idx], idx.min())
        return _k.envelope(first, self.bandwidth)

    @property
    def damped(self) -> bool:
        return self.Cd.shape[0] > 0

    @property
    def consistent(self) -> bool:
        """True when the elements carry a consistent mass (``rhoA``)."""
        return self.rhoA.shape[0] > 0

    def with_damping(self, Cd: np.ndarray) -> "BeamSystem":
        """A copy damped by ``Cd`` (3 ne, 3 ne), which must not couple stretches and end rotations."""
        Cd = np.ascontiguousarray(Cd, float)
        s = np.arange(Cd.shape[0]) % 3 == 0
        if np.abs(Cd[np.ix_(s, ~s)]).max() > 1e-12 * np.abs(Cd).max():
            raise ValueError("Cd couples element stretches and end rotations")
        return BeamSystem(self.dofs, self.fixed, self.l0, self.EA, self.EI, self.mass, self.F, Cd, self.rhoA)

    @cached_property
    def damping_blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """``Cd`` on the stretches (ne, ne) and on the end rotations (2 ne, 2 ne); empty if undamped."""
        if not self.damped:
            return _NO_DAMPING, _NO_DAMPING
        s = np.arange(self.Cd.shape[0]) % 3 == 0
        return (np.ascontiguousarray(self.Cd[np.ix_(s, s)]), np.ascontiguousarray(self.Cd[np.ix_(~s, ~s)]))

    # -- forces ---------------------------------------------------------------------------
    def _band(self, q: np.ndarray, fixed: np.ndarray | None = None, tangent: bool = True
              ) -> tuple[np.ndarray, np.ndarray, float]:
        n = self.ndof
        f = np.zeros(n)
        ab = np.zeros((self.bandwidth + 1, n) if tangent else (1, 1))
        q = np.ascontiguousarray(q, float)
        fx = self.fixed if fixed is None else fixed
        U = _k.forces(q, q, self.dofs, fx, fx, self.l0, self.EA, self.EI, _NO_DAMPING, _NO_DAMPING, 1.0, f, ab,
                      tangent)
        return f, ab, U

    def internal_force(self, q: np.ndarray, fixed: np.ndarray | None = None) -> np.ndarray:
        """Elastic force f_int(q) = dU/dq, shape (n,)."""
        return self._band(q, fixed, False)[0]

    def strain_energy(self, q: np.ndarray) -> float:
        """U(q) (J)."""
        return float(self._band(q, tangent=False)[2])

    def tangent(self, q: np.ndarray, fixed: np.ndarray | None = None) -> np.ndarray:
        """Exact tangent stiffness d f_int / dq (material plus geometric), dense (n, n)."""
        return _band_to_dense(self._band(q, fixed)[1], self.bandwidth)

    def deformations(self, q: np.ndarray) -> np.ndarray:
        """Element deformations (stretch (m), theta_bar_1, theta_bar_2 (rad)), shape (ne, 3)."""
        out = np.empty((self.n_elements, 3))
        _k.deformations(np.ascontiguousarray(q, float), self.dofs, self.fixed, self.l0, out)
        return out

    def deformation_rates(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """B(q) v (element-major, (3 ne,))."""
        out = np.empty(3 * self.n_elements)
        _k.deformation_rates(np.ascontiguousarray(q, float), np.ascontiguousarray(v, float), self.dofs, self.fixed,
                             np.zeros_like(self.fixed), self.l0, out)
        return out

    def damping_force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """B(q)' Cd B(q) v, shape (n,)."""
        f = np.zeros(self.ndof)
        if self.damped:
            _k.add_bt(np.ascontiguousarray(q, float), self.dofs, self.fixed, self.l0,
                      self.Cd @ self.deformation_rates(q, v), f)
        return f

    def deformation_matrix(self, q: np.ndarray) -> np.ndarray:
        """B(q), dense (3 ne, n)."""
        n = self.ndof
        return np.column_stack([self.deformation_rates(q, e) for e in np.eye(n)])

    # -- dynamics -------------------------------------------------------------------------
    def _inertia(self, q, v, qdd, band: bool):
        """(M(q) q'' + g(q, q'), banded M(q) or None): the inertial force, ``g`` the consistent
        mass's velocity terms."""
        q, v, qdd = (np.ascontiguousarray(a, float) for a in (q, v, qdd))
        f = self.mass * qdd
        ab = np.zeros((self.bandwidth + 1, self.ndof)) if band else np.zeros((1, 1))
        if band:
            ab[0] = self.mass
        if self.consistent:
            _k.inertia(q, v, qdd, self.dofs, self.fixed, np.zeros_like(self.fixed), self.l0, self.rhoA,
                       GAUSS_POINTS, GAUSS_WEIGHTS, f, ab, band)
        return f, ab if band else None

    def inertial_force(self, q, v, qdd) -> np.ndarray:
        """``M(q) q'' + g(q, q')``, shape (n,) (``g`` = 0 for a diagonal mass)."""
        return self._inertia(q, v, qdd, False)[0]

    def mass_matrix(self, q=None) -> np.ndarray:
        """M(q), dense (n, n) (constant and diagonal without consistent mass; ``q`` is then
        not needed)."""
        if not self.consistent:
            return np.diag(self.mass)
        if q is None:
            raise ValueError("the consistent mass depends on the configuration: give q")
        return _band_to_dense(self._inertia(q, np.zeros(self.ndof), np.zeros(self.ndof), True)[1], self.bandwidth)

    def residual(self, q, v, qdd, tau) -> np.ndarray:
        """``M(q) q'' + g(q, q') + f_int + B' Cd B q' - F tau`` (zero on a solution)."""
        return (self.inertial_force(q, v, qdd) + self.internal_force(q) + self.damping_force(q, v)
                - self.F @ np.asarray(tau, float))

    def acceleration(self, q, v, tau) -> np.ndarray:
        """Forward dynamics q''."""
        rhs = self.F @ np.asarray(tau, float) - self.internal_force(q) - self.damping_force(q, v)
        if not self.consistent:
            return rhs / self.mass
        g, ab = self._inertia(q, v, np.zeros(self.ndof), True)
        rhs = rhs - g
        return _mass_solve(ab, rhs, self.envelope)

    def kinetic_energy(self, v: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """1/2 q'' M(q) q' (J); ``v`` (and ``q``, needed with consistent mass) of shape (n,) or (K, n)."""
        v = np.asarray(v, float)
        T = 0.5 * np.sum(self.mass * v * v, axis=-1)
        if self.consistent:
            if q is None:
                raise ValueError("the consistent mass depends on the configuration: give q")
            T = T + self._kinetics(q, v)[0]
        return T

    def _kinetics(self, q, v):
        """Consistent elements' (T, H about the origin), per sample for (K, n) arrays."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        Q, V = np.atleast_2d(q), np.atleast_2d(v)
        out = np.array([_k.kinetics(np.ascontiguousarray(a), np.ascontiguousarray(b), self.dofs, self.fixed,
                                    np.zeros_like(self.fixed), self.l0, self.rhoA, GAUSS_POINTS, GAUSS_WEIGHTS)
                        for a, b in zip(Q, V)]).reshape(-1, 2)
        if q.ndim == 1:
            return float(out[0, 0]), float(out[0, 1])
        return out[:, 0], out[:, 1]

    def static_equilibrium(self, load: np.ndarray, q0: np.ndarray, *, increments: int = 10, tol: float = 1e-12,
                           max_iter: int = 50) -> np.ndarray:
        """Equilibrium ``f_int(q) = load`` by Newton's method on ``increments`` equal load steps
        from ``q0``; raises RuntimeError when an increment does not converge."""
        q = np.array(q0, float)
        load = np.asarray(load, float)
        for j in range(1, increments + 1):
            target = load * (j / increments)
            for _ in range(max_iter):
                r = self.internal_force(q) - target
                dq = np.linalg.solve(self.tangent(q), r)
                q -= dq
                if np.max(np.abs(dq)) <= tol * (1.0 + np.max(np.abs(q))):
                    break
            else:
                raise RuntimeError(f"static equilibrium: increment {j}/{increments} did not converge")
        return q


def _mass_solve(ab: np.ndarray, rhs: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """``M^-1 rhs`` (in place in ``rhs``) for the banded mass ``ab`` (lower storage) whose
    factor has the envelope ``heights`` (:attr:`BeamSystem.envelope`)."""
    L = np.empty((ab.shape[1], ab.shape[0]))
    if not _k.ldl_factor(ab, L, heights):
        raise np.linalg.LinAlgError("mass matrix is singular")
    _k.ldl_solve(L, rhs, heights)
    return rhs


def _band_to_dense(ab: np.ndarray, p: int) -> np.ndarray:
    n = ab.shape[1]
    A = np.zeros((n, n))
    for k in range(p + 1):
        i = np.arange(k, n)
        A[i, i - k] = ab[k, :n - k]
        A[i - k, i] = ab[k, :n - k]
    return A


def cantilever(length: float, EA: float, EI: float, rhoA: float, n_elements: int, *,
               rotary_inertia: float = 1.0) -> BeamSystem:
    """A straight beam along x from the origin, its root node a support (clamped at x = y =
    theta = 0; change ``fixed[0, 2]`` of a copy to prescribe the root rotation), lumped mass.

    Coordinates: ``(x, y, theta)`` of nodes 1..n_elements; ``F`` is the identity (one input per
    coordinate)."""
    ne = count_argument("n_elements", n_elements)
    le = length / ne
    me = np.diag(element_mass(rhoA, le, "lumped", rotary_inertia))
    n = 3 * ne
    dofs = np.empty((ne, 6), np.int64)
    for e in range(ne):
        dofs[e, :3] = [-1, -1, -1] if e == 0 else 3 * (e - 1) + np.arange(3)
        dofs[e, 3:] = 3 * e + np.arange(3)
    fixed = np.zeros((ne, 6))
    mass = np.zeros(n)
    mass[0::3] = mass[1::3] = 2 * me[0]
    mass[2::3] = 2 * me[1]
    mass[-3:-1] = me[0]
    mass[-1] = me[1]
    return BeamSystem(dofs, fixed, np.full(ne, le), np.full(ne, float(EA)), np.full(ne, float(EI)), mass, np.eye(n))


def straight_configuration(n_elements: int, length: float, angle: float = 0.0) -> np.ndarray:
    """Coordinates of :func:`cantilever` for the straight beam at ``angle`` (rad)."""
    n_elements = count_argument("n_elements", n_elements)
    s = np.linspace(0.0, length, n_elements + 1)[1:]
    q = np.empty(3 * n_elements)
    q[0::3], q[1::3], q[2::3] = s * np.cos(angle), s * np.sin(angle), angle
    return q


@dataclass(frozen=True, eq=False)
class CorotationalArm:
    """The two-link arm of co-rotational beams (build with :func:`build_corotational_arm`).

    Attributes
    ----------
    params : ArmParams
    n_elements : int
        Elements per link; ``ndof = 6 n_elements + 2``.
    links : tuple of LinkMasses
    beams : BeamSystem
        Elements, mass, input matrix and damping.
    zeta : float
    modal_omega : ndarray
        Natural frequencies (rad/s) of the FE model of the same mass model (rigid modes
        first), those of the bending block of the linearization.
    axial_omega : ndarray
        Natural frequencies (rad/s) of the axial block of the linearization.
    frame : str
        ``"corotational"``.
    mass_model : str
        ``"lumped"`` (the paper's, a constant diagonal mass) or ``"consistent"`` (each
        element's consistent mass in its co-rotated frame, configuration dependent).
    """

    params: ArmParams
    n_elements: int
    links: tuple[LinkMasses, LinkMasses]
    beams: BeamSystem
    zeta: float
    modal_omega: np.ndarray
    axial_omega: np.ndarray
    frame: str = "corotational"
    mass_model: str = "lumped"

    # -- layout -----------------------------------------------------------------------------
    @property
    def ndof(self) -> int:
        return 6 * self.n_elements + 2

    @property
    def F(self) -> np.ndarray:
        return self.beams.F

    @property
    def mass(self) -> np.ndarray:
        return self.beams.mass

    def index(self, link: int, node: int, dof: str) -> int:
        """Position in q of ``dof`` ('x', 'y' or 'theta') of ``node`` (0..N-1, negative from the
        tip) of ``link`` (1 or 2); joint 2's x, y belong to link 1's tip node."""
        ne = self.n_elements
        node = node % (ne + 1)
        off = {"x": -2, "y": -1, "theta": 0}[dof]
        if link == 1:
            if node == 0:
                if dof != "theta":
                    raise ValueError("joint 1 is pinned at the origin: no x, y coordinate")
                return 0
            return 3 * node + off
        if node == 0:
            return 3 * ne + 1 if dof == "theta" else 3 * ne + off
        return 3 * ne + 1 + 3 * node + off

    @cached_property
    def _idx(self) -> dict:
        ne = self.n_elements
        x1 = 3 * np.arange(1, ne + 1) - 2
        x2 = 3 * ne + 2 + 3 * np.arange(ne)
        ax = np.concatenate([x1, x2])
        bend = np.setdiff1d(np.arange(self.ndof), ax)
        return dict(t10=0, t1N=3 * ne, t20=3 * ne + 1, jx=3 * ne - 2, tipx=self.ndof - 3,
                    x1=x1, x2=x2, axial=ax, bending=bend, e2=ne)

    @property
    def axial_index(self) -> np.ndarray:
        """Positions of the axial coordinates (every node's x), link 1 then link 2."""
        return self._idx["axial"]

    @cached_property
    def fe_selection(self) -> np.ndarray:
        """Selection P (n_fe, n) with ``q_fe = P (q - q_straight)`` for the straight arm at theta = 0:
        the y's and rotations in the order of ``build_fe_model``'s coordinates."""
        b = self._idx["bending"]
        P = np.zeros((b.size, self.ndof))
        P[np.arange(b.size), b] = 1.0
        return P

    # -- configuration ----------------------------------------------------------------------
    @cached_property
    def _stations(self) -> tuple[np.ndarray, np.ndarray]:
        """Arc length of nodes 1..N of each link from its root (m)."""
        ne = self.n_elements
        return tuple(np.linspace(0.0, lk.length, ne + 1)[1:] for lk in self.links)

    def configuration(self, theta1=0.0, alpha=0.0) -> np.ndarray:
        """The undeformed arm with joint angle ``theta1`` and relative angle ``alpha`` (rad):
        shape (ndof,) for two angles, (..., ndof) for arrays of them (broadcast together)."""
        ne = self.n_elements
        L1 = self.links[0].length
        theta1, alpha = np.broadcast_arrays(np.asarray(theta1, float)[..., None], np.asarray(alpha, float)[..., None])
        t2 = theta1 + alpha
        s1, s2 = self._stations
        q = np.empty(theta1.shape[:-1] + (self.ndof,))
        q[..., :1] = theta1
        q[..., 1:3 * ne + 1:3], q[..., 2:3 * ne + 1:3] = s1 * np.cos(theta1), s1 * np.sin(theta1)
        q[..., 3:3 * ne + 1:3] = theta1
        q[..., 3 * ne + 1:3 * ne + 2] = t2
        o = 3 * ne + 2
        q[..., o::3] = L1 * np.cos(theta1) + s2 * np.cos(t2)
        q[..., o + 1::3] = L1 * np.sin(theta1) + s2 * np.sin(t2)
        q[..., o + 2::3] = t2
        return q

    # -- equations of motion ------------------------------------------------------------------
    def internal_force(self, q):
        return self.beams.internal_force(q)

    def tangent(self, q):
        return self.beams.tangent(q)

    def damping_force(self, q, v):
        return self.beams.damping_force(q, v)

    def residual(self, q, v, qdd, tau):
        return self.beams.residual(q, v, qdd, tau)

    def acceleration(self, q, v, tau):
        return self.beams.acceleration(q, v, tau)

    def kinetic_energy(self, q, v):
        """1/2 q' M(q) q' (J)."""
        return float(self.beams.kinetic_energy(v, q))

    def strain_energy(self, q):
        return self.beams.strain_energy(q)

    def energy(self, q, v):
        """Total mechanical energy T + U (J)."""
        return self.kinetic_energy(q, v) + self.strain_energy(q)

    def angular_momentum(self, q, v) -> np.ndarray:
        """Angular momentum about joint 1 (kg m^2/s), q and v of shape (n,) or (K, n)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        ax = self.axial_index
        m = self.mass
        h = np.sum(m[ax] * (q[..., ax] * v[..., ax + 1] - q[..., ax + 1] * v[..., ax]), axis=-1)
        th = np.setdiff1d(self._idx["bending"], ax + 1)
        h = h + np.sum(m[th] * v[..., th], axis=-1)
        if self.beams.consistent:
            h = h + self.beams._kinetics(q, v)[1]
        return h

    def linearize(self, theta1: float = 0.0, alpha: float = 0.0):
        """``(M, C, K, F)`` of the linearization about the undeformed arm at rest with joint angle
        ``theta1`` and relative angle ``alpha`` (rad), in these coordinates (the deviation
        from :meth:`configuration`)."""
        q0 = self.configuration(theta1, alpha)
        B = self.beams.deformation_matrix(q0)
        C = B.T @ self.beams.Cd @ B if self.beams.damped else np.zeros((self.ndof, self.ndof))
        return self.beams.mass_matrix(q0), C, self.tangent(q0), self.F.copy()

    # -- outputs ------------------------------------------------------------------------------
    def tip_position(self, q) -> np.ndarray:
        """Cartesian tip position (m), shape (..., 2)."""
        q = np.asarray(q, float)
        i = self._idx["tipx"]
        return q[..., i:i + 2]

    def node_positions(self, q) -> np.ndarray:
        """Positions of every node (m), shape (..., 2, N, 2): link, node, (x, y), for ``q`` of
        shape (..., ndof)."""
        q = np.asarray(q, float)
        ne = self.n_elements
        o = 3 * ne + 2                      # link 2's node 1; link 1's node i has x at 3 i - 2
        p = np.empty(q.shape[:-1] + (2, ne + 1, 2))
        p[..., 0, 0, :] = 0.0
        p[..., 0, 1:, 0], p[..., 0, 1:, 1] = q[..., 1:o - 1:3], q[..., 2:o - 1:3]
        p[..., 1, 0, :] = p[..., 0, ne, :]
        p[..., 1, 1:, 0], p[..., 1, 1:, 1] = q[..., o::3], q[..., o + 1::3]
        return p

    def _root_strain(self, q, link: int):
        """Surface bending strain at a link's root (t/2 times the Hermite root curvature of the
        first element in its co-rotated frame)."""
        ne = self.n_elements
        lk = self.params.link1 if link == 1 else self.params.link2
        le = lk.length / ne
        if link == 1:
            xa, ya = 0.0 * q[..., 0], 0.0 * q[..., 0]
            xb, yb = q[..., 1], q[..., 2]
            ta, tb = q[..., 0], q[..., 3]
        else:
            j = self._idx["jx"]
            o = 3 * ne + 2
            xa, ya, xb, yb = q[..., j], q[..., j + 1], q[..., o], q[..., o + 1]
            ta, tb = q[..., 3 * ne + 1], q[..., o + 2]
        beta = np.arctan2(yb - ya, xb - xa)
        tb1 = np.arctan2(np.sin(ta - beta), np.cos(ta - beta))
        tb2 = np.arctan2(np.sin(tb - beta), np.cos(tb - beta))
        return lk.thickness / 2.0 / le * (-4.0 * tb1 - 2.0 * tb2)

    def outputs(self, q, qd=None, *, reference_angle: float = 0.0, names=None) -> dict[str, np.ndarray]:
        """Every output of :data:`flexctl.dynamics.nonlinear.NL_OUTPUT_NAMES` plus ``tip_xy``,
        same meaning as in the floating-frame model: ``theta1``, ``theta2`` are the motor
        angles (link 1's and link 2's root rotations), ``alpha = theta2 - theta_1,N``,
        ``tip_deflection`` the tip's offset from joint 2 across link 2's root tangent,
        ``strain1/2`` the root strains, ``tip`` the tip across the reference line turned by
        ``reference_angle`` (rad).  ``names`` (optional): the outputs the caller reads; the root
        strains, the only costly ones, are left out unless named."""
        q = np.asarray(q, float)
        i = self._idx
        xy = self.tip_position(q)
        t1, t2 = q[..., 0], q[..., i["t20"]]
        jx = i["jx"]
        d = xy - q[..., jx:jx + 2]
        out = {"theta1": t1, "theta2": t2, "alpha": t2 - q[..., i["t1N"]],
               "tip_deflection": -np.sin(t2) * d[..., 0] + np.cos(t2) * d[..., 1]}
        for link in (1, 2):
            if names is None or f"strain{link}" in names:
                out[f"strain{link}"] = self._root_strain(q, link)
        out["tip"] = -np.sin(reference_angle) * xy[..., 0] + np.cos(reference_angle) * xy[..., 1]
        out["tip_transverse"] = -np.sin(t1) * xy[..., 0] + np.cos(t1) * xy[..., 1]
        out["tip_x"], out["tip_y"] = xy[..., 0], xy[..., 1]
        out["tip_xy"] = xy
        return out

    def output_reader(self, names) -> Callable[[np.ndarray, float], tuple]:
        """``read(q, reference_angle) -> tuple of float``: the outputs ``names`` of :meth:`outputs`
        (scalar ones) at one configuration ``q`` (shape (ndof,)), then the tip's x and y (m).

        The same formulas as :meth:`outputs` on the few coordinates they read, as Python floats:
        what a sampled loop reads every sample, without :meth:`outputs`' dictionary of arrays (the
        root strains, the only costly outputs, are computed only when named).  The sines and
        cosines are ``math``'s, the C library's: the values are those of :meth:`outputs` to the
        last bit where numpy's float64 sine and cosine are the C library's too (the test of this
        method checks it).

        Raises
        ------
        ValueError
            For a name that is not a scalar output of :meth:`outputs`.
        """
        names = tuple(names)
        bad = [nm for nm in names if nm not in _READER_OUTPUTS]
        if bad:
            raise ValueError(f"names: {bad[0]!r} is not one of {_READER_OUTPUTS}")
        i = self._idx
        jx, tipx = i["jx"], i["tipx"]
        # theta1, theta2, theta_1N, joint 2's x and y, the tip's x and y
        coords = np.array([0, i["t20"], i["t1N"], jx, jx + 1, tipx, tipx + 1])
        pick = operator.itemgetter(*[_READER_OUTPUTS.index(nm) for nm in names + ("tip_x", "tip_y")])
        strain1, strain2 = "strain1" in names, "strain2" in names
        sin, cos, root_strain = math.sin, math.cos, self._root_strain

        def read(q: np.ndarray, reference_angle: float) -> tuple:
            t1, t2, t1N, x2, y2, x, y = q[coords].tolist()
            return pick((t1, t2, t2 - t1N, -sin(t2) * (x - x2) + cos(t2) * (y - y2),
                         float(root_strain(q, 1)) if strain1 else 0.0, float(root_strain(q, 2)) if strain2 else 0.0,
                         -sin(reference_angle) * x + cos(reference_angle) * y, -sin(t1) * x + cos(t1) * y, x, y))

        return read


#: the outputs :meth:`CorotationalArm.output_reader` reads (the scalar ones of its :meth:`~CorotationalArm.outputs`),
#: in the order of its values (``tip_x``, ``tip_y`` last)
_READER_OUTPUTS = ("theta1", "theta2", "alpha", "tip_deflection", "strain1", "strain2", "tip", "tip_transverse",
                   "tip_x", "tip_y")


def _arm_system(params: ArmParams, ne: int, links, mass_model: str = "lumped") -> BeamSystem:
    n = 6 * ne + 2
    dofs = np.empty((2 * ne, 6), np.int64)
    node1 = lambda i: [3 * i - 2, 3 * i - 1, 3 * i] if i > 0 else [-1, -1, 0]            # noqa: E731
    node2 = lambda i: [3 * ne + 3 * i - 1, 3 * ne + 3 * i, 3 * ne + 3 * i + 1] if i > 0 \
        else [3 * ne - 2, 3 * ne - 1, 3 * ne + 1]                                          # noqa: E731
    for e in range(ne):
        dofs[e] = node1(e) + node1(e + 1)
        dofs[ne + e] = node2(e) + node2(e + 1)
    mass = np.empty(n)
    l1, l2 = links
    mass[0] = l1.J[0]
    mass[1:3 * ne + 1:3] = mass[2:3 * ne + 1:3] = l1.m[1:]
    mass[3:3 * ne + 1:3] = l1.J[1:]
    mass[3 * ne + 1] = l2.J[0]
    o = 3 * ne + 2
    mass[o::3] = mass[o + 1::3] = l2.m[1:]
    mass[o + 2::3] = l2.J[1:]
    rhoA = _NO_ELEMENTS
    if mass_model == "consistent":
        # the elements' mass is their consistent mass; the diagonal keeps the concentrated masses
        # where build_fe_model puts them (joint-2 and payload masses on both translations)
        mass = np.zeros(n)
        mass[0] = params.hub_inertia
        mass[3 * ne - 2] = mass[3 * ne - 1] = params.joint2_mass
        mass[3 * ne] = params.joint2_stator_inertia
        mass[3 * ne + 1] = params.joint2_rotor_inertia
        mass[n - 3] = mass[n - 2] = params.payload_mass
        mass[n - 1] = params.payload_inertia
        rhoA = np.concatenate([np.full(ne, p.mass_per_length) for p in (params.link1, params.link2)])
    F = np.zeros((n, 2))
    F[0, 0] = 1.0
    F[3 * ne + 1, 1] = 1.0
    F[3 * ne, 1] = -1.0
    pl = (params.link1, params.link2)
    l0 = np.concatenate([np.full(ne, p.length / ne) for p in pl])
    EA = np.concatenate([np.full(ne, p.youngs_modulus * p.area) for p in pl])
    EI = np.concatenate([np.full(ne, p.EI) for p in pl])
    return BeamSystem(dofs, np.zeros((2 * ne, 6)), l0, EA, EI, mass, F, rhoA=rhoA)


def _modal_damping(M: np.ndarray, Phi: np.ndarray, omega: np.ndarray, zeta: float) -> np.ndarray:
    MPhi = M @ Phi
    C = (MPhi * (2.0 * zeta * omega)) @ MPhi.T
    return 0.5 * (C + C.T)


def build_corotational_arm(params: ArmParams, n_elements: int | None = None, zeta: float | None = None,
                           mass: str | None = None) -> CorotationalArm:
    """Build the co-rotational arm.

    Parameters
    ----------
    params : ArmParams
    n_elements : int, optional
        Elements per link (default ``params.elements_per_link``).
    zeta : float, optional
        Modal damping ratio of every vibration mode, bending and axial (default
        ``params.zeta``; 0 = undamped).
    mass : {'lumped', 'consistent'}, optional
        Mass model (default ``params.mass``, the arm file's ``[arm] mass``, which the linear FE
        model follows too): ``lumped`` is the paper's (constant diagonal mass), ``consistent``
        each element's consistent mass in its co-rotated frame; the linearization about the
        straight arm is ``build_fe_model(params, mass=mass)`` either way.
    """
    ne = elements_per_link(params, n_elements)
    zeta = params.zeta if zeta is None else float(zeta)
    mass = params.mass if mass is None else mass
    if not (0.0 <= zeta < 1.0):
        raise ValueError(f"zeta={zeta!r}: must lie in [0, 1)")
    if mass not in MASS_MODELS:
        raise ValueError(f"mass={mass!r}: must be one of {MASS_MODELS}")
    links = mass_distribution(params, ne)
    beams = _arm_system(params, ne, links, mass)
    arm = CorotationalArm(params, ne, links, beams, zeta, np.zeros(0), np.zeros(0), mass_model=mass)
    n = arm.ndof
    fe = build_fe_model(params, ne, mass=mass, bc="free")
    modal = modal_analysis(fe, zeta=zeta)
    ax, bend = arm.axial_index, arm._idx["bending"]
    q0 = arm.configuration()
    K0 = beams.tangent(q0)
    Ka = K0[np.ix_(ax, ax)]
    Ma = beams.mass_matrix(q0)[np.ix_(ax, ax)]
    lam, Phia = la.eigh(Ka, Ma)
    omega_a = np.sqrt(np.maximum(lam, 0.0))
    if zeta > 0.0:
        C0 = np.zeros((n, n))
        C0[np.ix_(bend, bend)] = _modal_damping(fe.M.toarray(), modal.Phi, modal.omega, zeta)
        C0[np.ix_(ax, ax)] = _modal_damping(Ma, Phia, omega_a, zeta)
        B0 = beams.deformation_matrix(q0)                      # (3 ne, n), full row rank
        Bp = la.solve(B0 @ B0.T, B0, assume_a="pos")            # (B0 B0')^-1 B0 = pinv(B0)'
        Cd = Bp @ C0 @ Bp.T
        beams = beams.with_damping(0.5 * (Cd + Cd.T))
    return CorotationalArm(params, ne, links, beams, zeta, modal.omega, omega_a, mass_model=mass)


# -- time integration ---------------------------------------------------------------------------

class CorotationalAlpha:
    """Generalized-alpha integrator (the scheme of :mod:`flexctl.dynamics.integrator`, same
    parameters and torque convention) of a :class:`CorotationalArm` or :class:`BeamSystem`.

    Newton iterations use the exact banded iteration matrix ``M + c_q K_t(q)`` (O(n) work),
    factored at the first iterate of every step and again after any slowly contracting
    iteration; the damping force is evaluated exactly, its small tangent ``c_v B' Cd B``
    (dense) is left out of the iteration matrix, which only slows the contraction by a
    factor of the order of zeta.

    Step reduction.  A step is retried with 2, 4, ... ``2**max_halvings`` sub-steps under the
    same held torque when its iterations fail, and also when it creates energy: while the
    supports are at rest, damping and the scheme's dissipation can only lose energy, so a
    converged step whose energy ``E = T + U`` rises by more than the work of the held input,
    ``E_{n+1} - E_n - (F tau)'(q_{n+1} - q_n) > energy_tol max(E_n, E_{n+1})`` (plus the
    energy the positions do not resolve, ``sum(EA/l0) (atol + eps L)^2 / 2`` with ``L`` the
    elements' total length and ``eps`` the machine epsilon), is the
    nonlinear instability of generalized-alpha on the unresolved stiff modes (the tiny
    rotary inertias of the end nodes), not the motion.  Every sub-step is checked the same
    way except on the finest level, where a converged sub-step is accepted: only Newton
    failure on ``2**max_halvings`` sub-steps stops a run.  While a support moves (``fixed``
    changed since the last step, or ``fixed_rate`` not zero) its work is not known and the
    energy is not checked; ``energy_tol = inf`` never checks it.

    ``fixed`` and ``fixed_rate`` (copies of the system's) hold the support slots' values at the
    end of the next step: set them before :meth:`step` to prescribe a motion.

    Attributes (as :class:`~flexctl.dynamics.integrator.GeneralizedAlpha`): ``iterations``,
    ``factorizations``, ``halved_steps``, ``substeps``, ``steps``;
    ``full_retries`` and ``updates`` stay 0.  ``energy_rejections``: steps whose full-size
    solution converged but created energy.
    """

    def __init__(self, arm, dt: float = 5e-4, rho_inf: float = 1.0, *, tol: float = 1e-8, atol: float = 1e-15,
                 max_iter: int = 25, max_halvings: int = 4, energy_tol: float = 1e-2):
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt={dt!r}: must be a finite number > 0 (s)")
        if int(max_halvings) < 0:
            raise ValueError(f"max_halvings={max_halvings!r}: must be an integer >= 0")
        energy_tol = float(energy_tol)
        if not energy_tol >= 0.0:
            raise ValueError(f"energy_tol={energy_tol!r}: must be >= 0 (relative energy gain per step; inf: off)")
        self.arm = arm
        self.beams: BeamSystem = arm.beams if isinstance(arm, CorotationalArm) else arm
        self.rho_inf = float(rho_inf)
        self.am, self.af, self.gamma, self.beta = generalized_alpha_parameters(rho_inf)
        self.dt = dt
        self.tol, self.atol, self.max_iter, self.max_halvings = float(tol), float(atol), int(max_iter), int(max_halvings)
        self.fixed = self.beams.fixed.copy()
        self.fixed_rate = np.zeros_like(self.fixed)
        self.energy_tol = energy_tol
        self.halved_steps = self.substeps = 0
        self.full_retries = self.updates = self.energy_rejections = 0
        self.steps = 0
        self._counts = np.zeros(2, np.int64)        # Newton iterations, factorizations (the kernel adds to them)
        self._scratch = np.empty(self.beams.ndof)
        self._energy_out = np.zeros(2)              # T + U at the end of the last converged step, input work
        self._E_box = np.empty(1)                   # the energy handed to and from the compiled step loop
        # energies below what the positions resolve (atol, or round-off over the arm's length) are noise
        b = self.beams
        resolution = self.atol + np.finfo(float).eps * float(np.sum(b.l0))
        self._energy_floor = 0.5 * float(np.sum(b.EA / b.l0)) * resolution ** 2
        self._fixed_last = self.fixed.copy()
        self._E: float | None = None

    def reset(self, q0, qd0, t0: float = 0.0, tau0=None) -> None:
        """Start at (q0, qd0) at time ``t0`` with the consistent acceleration under ``tau0``
        (default zero torque)."""
        n = self.beams.ndof
        q0, qd0 = np.array(q0, float).ravel(), np.array(qd0, float).ravel()
        if q0.shape != (n,) or qd0.shape != (n,):
            raise ValueError(f"q0, qd0: shapes {q0.shape}, {qd0.shape}; expected ({n},)")
        k = self.beams.F.shape[1]
        tau = np.zeros(k) if tau0 is None else np.array(tau0, float).ravel()
        b = self.beams
        f = np.zeros(n)
        _k.forces(q0, qd0, b.dofs, self.fixed, self.fixed_rate, b.l0, b.EA, b.EI, *b.damping_blocks, 0.0, f,
                  np.zeros((1, n)), False)
        self.t = float(t0)
        x = np.empty((4, n))
        x[0], x[1] = q0, qd0
        if b.consistent:
            ab = np.zeros((b.bandwidth + 1, n))
            ab[0] = b.mass
            _k.inertia(q0, qd0, np.zeros(n), b.dofs, self.fixed, self.fixed_rate, b.l0, b.rhoA, GAUSS_POINTS,
                       GAUSS_WEIGHTS, f, ab, True)
            x[2] = _mass_solve(ab, b.F @ tau - f, b.envelope)
        else:
            x[2] = (b.F @ tau - f) / b.mass
        x[3] = x[2]
        self._x = x
        self.steps = 0
        self._fixed_last = self.fixed.copy()
        self._E = None

    @property
    def state(self):
        """(t, q, qd): time (s), coordinates and rates (copies)."""
        x = self._x
        return self.t, x[0].copy(), x[1].copy()

    # the state (q, q', q'', a) is one (4, n) array, a new one per step: views of it stay valid
    q = property(lambda self: self._x[0], doc="Coordinates at the last step (a view, not to be written).")
    v = property(lambda self: self._x[1], doc="Rates at the last step (a view).")
    qdd = property(lambda self: self._x[2], doc="Accelerations at the last step (a view).")
    a = property(lambda self: self._x[3], doc="The scheme's acceleration-like variable (a view).")
    iterations = property(lambda self: int(self._counts[0]), doc="Newton iterations so far.")
    factorizations = property(lambda self: int(self._counts[1]), doc="Factorizations of the iteration matrix so far.")

    def energy(self, q, v) -> float:
        """Mechanical energy ``T + U`` (J) at (q, v) with the supports at ``fixed``."""
        b = self.beams
        f = self._scratch
        U = _k.forces(q, q, b.dofs, self.fixed, self.fixed_rate, b.l0, b.EA, b.EI, _NO_DAMPING, _NO_DAMPING, 1.0,
                      f, np.zeros((1, 1)), False)
        T = 0.5 * float(np.dot(b.mass * v, v))
        if b.consistent:
            T += _k.kinetics(q, v, b.dofs, self.fixed, self.fixed_rate, b.l0, b.rhoA, GAUSS_POINTS, GAUSS_WEIGHTS)[0]
        return T + U

    def _creates_energy(self, E0: float, E1: float, work: float) -> bool:
        return E1 - E0 - work > self.energy_tol * max(E0, E1) + self._energy_floor

    def _advance(self, tau: np.ndarray, h: float, measure: bool, enforce: bool) -> bool:
        """One step of ``h``; with ``measure`` the energy at its end is kept, with ``enforce`` a
        step that creates energy is refused (False; the caller restores the state)."""
        E0 = self._E
        if not self._step(tau, h) & 1:
            return False
        if not measure:
            self._E = None
            return True
        E1, work = self._energy_out.tolist()
        if enforce and self._creates_energy(E0, E1, work):
            return False
        self._E = E1
        return True

    @cached_property
    def _system_args(self) -> tuple:
        """The kernel's arguments that describe the system, in :func:`._corot_kernels.alpha_step`'s
        order: ``F, mass, dofs``; those after ``fixed_rate`` up to the step size; those after
        ``h``; and those after ``out`` (``fixed``, ``fixed_last`` and ``fixed_rate`` are read at
        every step: the caller sets them)."""
        b = self.beams
        return ((b.F, b.mass, b.dofs), (b.l0, b.EA, b.EI, *b.damping_blocks, b.envelope),
                (self.am, self.af, self.gamma, self.beta, self.tol, self.atol, self.max_iter),
                (self._counts, b.rhoA, GAUSS_POINTS, GAUSS_WEIGHTS, self._energy_out))

    def _step(self, tau: np.ndarray, h: float) -> int:
        """One kernel step of ``h`` from the current state: the kernel's code (bit 0: converged,
        bit 1: supports at rest); on convergence the state is the step's end."""
        # a fresh (4, n) array per step: the state's views are never overwritten later, so the
        # state saved for step reduction needs no copy
        x = self._x
        out = np.empty(x.shape)
        head, system, scheme, tail = self._system_args
        code = _k.alpha_step(x, tau, *head, self.fixed, self._fixed_last, self.fixed_rate, *system, h, *scheme, out,
                             *tail)
        if code & 1:
            self._x = out
        return code

    def _torque(self, tau) -> np.ndarray:
        """``tau`` as the kernels take it: a contiguous float64 vector, one entry per input."""
        if type(tau) is not np.ndarray or tau.dtype != np.float64 or tau.ndim != 1 or not tau.flags.c_contiguous:
            tau = np.ascontiguousarray(tau, float).ravel()
        if tau.shape[0] != self.beams.F.shape[1]:
            raise ValueError(f"tau: {tau.shape[0]} inputs; expected {self.beams.F.shape[1]}")
        return tau

    def step(self, tau) -> bool:
        """Advance one step ``dt`` with ``tau`` held (reduced as the class describes).  True on
        convergence; on failure the state stays at the last converged step."""
        tau = self._torque(tau)
        saved, E0 = self._x, self._E
        code = self._step(tau, self.dt)
        at_rest = code & 2
        check = at_rest and self.max_halvings > 0 and self.energy_tol < math.inf
        if check and E0 is None:
            E0 = self._E = self.energy(saved[0], saved[1])
        if code & 1:
            ok = self._advance_checked((saved, E0), tau) if check else True
            if not check:
                self._E = None
        elif self.max_halvings:
            ok = self._reduce((saved, E0), tau, bool(check))
        else:
            ok = False
        if ok:
            self.t += self.dt
            self.steps += 1
            if not at_rest:
                self._fixed_last[:] = self.fixed
        return ok

    def advance(self, tau, m: int) -> bool:
        """``m`` steps with ``tau`` held, the numbers of ``m`` calls of :meth:`step`: the steps
        accepted as they are run in one compiled loop (:func:`._corot_kernels.alpha_steps`, no
        Python between steps), the others (step reduction) through :meth:`step`.  True when every
        step converged; on failure the state stays at the last converged step."""
        tau = self._torque(tau)
        check = self.max_halvings > 0 and self.energy_tol < math.inf
        head, system, scheme, tail = self._system_args
        E = self._E_box
        left = int(m)
        while left > 0:
            if (check and self._E is None
                    and _k.supports_at_rest(self.fixed, self._fixed_last, self.fixed_rate)):
                self._E = self.energy(self._x[0], self._x[1])     # as step() measures it
            E[0] = math.nan if self._E is None else self._E
            out = np.empty(self._x.shape)
            done = _k.alpha_steps(self._x, left, tau, *head, self.fixed, self._fixed_last, self.fixed_rate, *system,
                                  self.dt, *scheme, out, *tail, E, check, self.energy_tol, self._energy_floor)
            if done:
                self._x = out
                self._E = None if math.isnan(E[0]) else float(E[0])
                for _ in range(done):
                    self.t += self.dt                                  # the sum step() forms
                self.steps += done
                left -= done
            if left:                                                   # the step the loop handed back
                if not self.step(tau):
                    return False
                left -= 1
        return True

    def _advance_checked(self, saved, tau) -> bool:
        """Accept the converged full step at the current state unless it created energy."""
        E1, work = self._energy_out.tolist()
        if not self._creates_energy(saved[1], E1, work):
            self._E = E1
            return True
        self.energy_rejections += 1
        return self._reduce(saved, tau, True)

    def _reduce(self, saved, tau, check: bool) -> bool:
        """The step from ``saved`` (state, energy) on 2, 4, ... ``2**max_halvings`` sub-steps."""
        for level in range(1, self.max_halvings + 1):
            m = 2 ** level
            self._x, self._E = saved
            ok = True
            for _ in range(m):
                self.substeps += 1
                if not self._advance(tau, self.dt / m, check, check and level < self.max_halvings):
                    ok = False
                    break
            if ok:
                self.halved_steps += 1
                return True
        self._x, self._E = saved
        return False


def simulate_exact(arm: CorotationalArm, q0, qd0, torque_fn: Callable, t_final: float, dt: float = 5e-4, *,
                   rho_inf: float = 1.0, tol: float = 1e-8):
    """Integrate the co-rotational arm with torques from ``torque_fn(t, q, qd)`` held over each
    step; same result type as :func:`flexctl.dynamics.simulation.simulate_nonlinear`.  Only a
    non-finite state or a Newton failure after step reduction stops the run (reported in
    ``message``, never raised)."""
    from .simulation import SimulationResult

    n_steps = int(round(float(t_final) / dt))
    if n_steps < 1:
        raise ValueError(f"t_final={t_final!r}: must be at least one step dt={dt}")
    integ = CorotationalAlpha(arm, dt, rho_inf, tol=tol)
    n = arm.ndof
    Q, V, TAU = np.empty((n_steps + 1, n)), np.empty((n_steps + 1, n)), np.empty((n_steps + 1, 2))
    Q[0], V[0] = q0, qd0
    integ.reset(Q[0], V[0], 0.0)
    last, message, tau = 0, "", np.zeros(2)
    t_start = time.perf_counter()
    for k in range(n_steps):
        tau = np.asarray(torque_fn(k * dt, Q[k], V[k]), float).ravel()
        TAU[k] = tau
        if not _k.all_finite(tau):
            message = f"torque not finite at t={k * dt:.6g} s"
            break
        if not integ.step(tau):
            message = f"Newton iterations failed to converge after step reduction at t={(k + 1) * dt:.6g} s"
            break
        if not (_k.all_finite(integ.q) and _k.all_finite(integ.v)):
            message = f"state not finite at t={(k + 1) * dt:.6g} s"
            break
        Q[k + 1], V[k + 1] = integ.q, integ.v
        last = k + 1
    wall = time.perf_counter() - t_start
    K = last + 1
    Q, V, TAU = Q[:K], V[:K], TAU[:K]
    TAU[-1] = TAU[max(K - 2, 0)] if K > 1 else tau
    out = arm.outputs(Q)
    U = np.array([arm.strain_energy(q) for q in Q])
    return SimulationResult(
        t=np.arange(K) * dt, q=Q, qd=V, tau=TAU, theta=np.column_stack([out["theta1"], out["theta2"]]),
        alpha=out["alpha"], tip_xy=out["tip_xy"], tip=out["tip"], tip_transverse=out["tip_transverse"],
        tip_deflection=out["tip_deflection"], energy=arm.beams.kinetic_energy(V, Q) + U,
        angular_momentum=arm.angular_momentum(Q, V), completed=last == n_steps, diverged=bool(message),
        message=message, wall_time=float(wall), newton_iterations=int(integ.iterations),
        factorizations=int(integ.factorizations), dt=float(dt), rho_inf=float(rho_inf),
        full_retries=0, halved_steps=int(integ.halved_steps))


# -- model choice ---------------------------------------------------------------------------------

def build_plant(params: ArmParams, model: str = "corotational", n_elements: int | None = None,
                zeta: float | None = None):
    """The nonlinear plant ``model`` of :data:`PLANT_MODELS` (the exact plant's mass model is
    ``params.mass``; the floating-frame models are lumped)."""
    if model not in PLANT_MODELS:
        raise ValueError(f"model={model!r}: must be one of {tuple(PLANT_MODELS)}")
    elements_per_link(params, n_elements)
    if model == "corotational":
        return build_corotational_arm(params, n_elements, zeta)
    from .nonlinear import build_nonlinear_arm

    return build_nonlinear_arm(params, n_elements, zeta, frame=model.rsplit("-", 1)[1])


def integrator_for(arm, dt: float, rho_inf: float = 1.0, **kw):
    """The generalized-alpha integrator of a plant from :func:`build_plant` (``tol``, ``atol``
    and ``max_halvings`` are passed on)."""
    if isinstance(arm, (CorotationalArm, BeamSystem)):
        return CorotationalAlpha(arm, dt, rho_inf, **kw)
    from .integrator import GeneralizedAlpha

    return GeneralizedAlpha(arm, dt, rho_inf, **kw)
