"""The two floating frames of the small-deformation nonlinear arm (:mod:`.nonlinear`).

A frame turns with each link; inside it the node displacements ``w`` and rotations ``psi``
are the elastic coordinates (their layout in ``q`` is described in :mod:`.nonlinear`).

``RootFrame``
    clamped at the link's root tangent: ``theta_j`` is the motor angle, ``w_1 = psi_1 = 0``.
``ChordFrame``
    through both link ends (pinned-pinned): ``theta_j`` is the chord angle, ``w_1 = w_N = 0``.

Both implement :class:`FloatingFrame`, the frame-dependent half of
:class:`~flexctl.dynamics.nonlinear.NonlinearArm`: the layout of the elastic coordinates, the
pieces the one build (:func:`~flexctl.dynamics.nonlinear.build_nonlinear_arm`) takes from the
frame (which link coordinates the stiffness keeps, the input matrix, the map to the FE
model's coordinates), the exact inertial force (the node accelerations in the frames,
Newton-Euler form of Lagrange's equations), the arrowhead mass matrix, the structured
iteration matrix of the generalized-alpha integrator, and the outputs.  A frame is built
from the number of elements per link and the links' node masses alone.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from ._masses import LinkMasses

__all__ = ["FloatingFrame", "RootFrame", "ChordFrame", "FRAME_MODELS"]


class FloatingFrame(Protocol):
    """The frame-dependent part of the floating-frame arm, as the arm and its integrator use it.

    Attributes
    ----------
    name : str
        The frame's name (``"root"``, ``"chord"``: :data:`FRAME_MODELS`).
    n : int
        Number of coordinates, ``4 n_elements + 2``.
    border : ndarray of int
        Border rows/columns of the arrowhead mass matrix (the coordinates whose rows of
        ``M(q)`` depend on the configuration).
    link_dofs : ndarray of int
        The coordinates of one link's free-free stiffness, ordered (w_1, psi_1, ..., w_N, psi_N),
        that are this frame's elastic coordinates of the link, in their order in ``q``.
    """

    name: str
    n: int
    border: np.ndarray
    link_dofs: np.ndarray

    def input_matrix(self) -> np.ndarray:
        """Generalized forces per unit motor torque (tau1, tau2), shape (n, 2)."""

    def fe_entries(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the unit entries of the elastic part of ``q_fe_full = T q`` about the
        straight arm at theta = 0; rows index the FE model's full vector (u, phi of link 1's N
        nodes, then link 2's)."""

    def elastic_parts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elastic displacements w (m) and rotations psi (rad) in the link frames, each (..., k)."""

    def inertial_force(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``M(q) q'' + h(q, q')``, exact; arrays (..., n), real or complex, batched."""

    def inertial_1d(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """:meth:`inertial_force` for one real configuration (the integrator's hot path)."""

    def mass_parts(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Arrowhead parts of M(q): border b, M_bb, M_br (zero on the border columns), diagonal d."""

    def mass_border_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Border indices b and the rows ``M(q)[b, :]``."""

    def iteration_parts(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, cq: float, cv: float
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(b, rows, cols, diag) of ``M + cq dQ/dq + cv dQ/dq'``
        (:meth:`~flexctl.dynamics.nonlinear.NonlinearArm.iteration_parts`)."""

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Cartesian tip position (m), shape (..., 2)."""

    def node_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of every node (m), shape (2, N, 2)."""

    def outputs(self, q: np.ndarray, reference_angle: float) -> dict[str, np.ndarray]:
        """Every output of :data:`~flexctl.dynamics.nonlinear.NL_OUTPUT_NAMES` plus ``tip_xy``."""


class _Layout:
    """What both frames are built from: the number of elements per link and both links' node
    masses (:func:`~flexctl.dynamics._masses.mass_distribution`, which carry the link properties)."""

    def __init__(self, n_elements: int, links: tuple[LinkMasses, LinkMasses]):
        self.n_elements = int(n_elements)
        self.n_nodes = self.n_elements + 1
        self.n = 4 * self.n_elements + 2
        self.links = links
        self.link1, self.link2 = links[0].link, links[1].link

    def mass_border_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b, Mbb, Mbr, _ = self.mass_parts(np.asarray(q, float))
        rows = Mbr.copy()
        rows[:, b] = Mbb
        return b, rows


class RootFrame(_Layout):
    """Each link's frame clamped at its root tangent (``frame="root"``); border rows
    (theta1, theta2, w_N,1).

    ``q = (theta1, theta2, w_2, psi_2, ..., w_N, psi_N of link 1, the same of link 2)``;
    :attr:`slices` picks (w of link 1, psi of link 1, w of link 2, psi of link 2).
    """

    name = "root"

    def __init__(self, n_elements: int, links: tuple[LinkMasses, LinkMasses]):
        super().__init__(n_elements, links)
        ne = self.n_elements
        l1, l2 = links
        self.slices = (slice(2, 2 + 2 * ne, 2), slice(3, 2 + 2 * ne, 2), slice(2 + 2 * ne, None, 2),
                       slice(3 + 2 * ne, None, 2))
        self.x1, self.m1, self.J1, self.J10, self.L1 = l1.x[1:], l1.m[1:], l1.J[1:], l1.J[0], l1.length
        self.x2, self.m2, self.J2, self.J20 = l2.x[1:], l2.m[1:], l2.J[1:], l2.J[0]
        self.m2t = float(np.sum(l2.m))
        self.iwN = 2 + 2 * (ne - 1)
        self.iwN2 = self.n - 2
        self.border = np.array([0, 1, self.iwN])
        self.link_dofs = np.arange(2, 2 * self.n_nodes)         # clamped root: w_1 = psi_1 = 0

    def input_matrix(self):
        F = np.zeros((self.n, 2))
        F[0, 0] = 1.0
        F[1, 1] = 1.0
        F[0, 1] = -1.0
        F[self.iwN + 1, 1] = -1.0                       # stator reaction on link 1's tip rotation
        return F

    def fe_entries(self):
        N, ne = self.n_nodes, self.n_elements
        rows, cols = [], []
        for i in range(N):
            u1, p1 = 2 * i, 2 * i + 1
            u2, p2 = 2 * N + 2 * i, 2 * N + 2 * i + 1
            rows.append(u2)
            cols.append(self.iwN)                       # link 2 rides on w_N of link 1
            if i > 0:
                rows += [u1, p1, u2, p2]
                cols += [2 + 2 * (i - 1), 3 + 2 * (i - 1), 2 + 2 * ne + 2 * (i - 1), 3 + 2 * ne + 2 * (i - 1)]
        return np.array(rows), np.array(cols)

    def elastic_parts(self, q):
        q = np.asarray(q)
        return q[..., 2::2], q[..., 3::2]

    def inertial_force(self, q, qd, qdd):
        sw1, sp1, sw2, sp2 = self.slices
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        w1, wd1, wdd1, pdd1 = q[..., sw1], qd[..., sw1], qdd[..., sw1], qdd[..., sp1]
        w2, wd2, wdd2, pdd2 = q[..., sw2], qd[..., sw2], qdd[..., sw2], qdd[..., sp2]
        om1, ep1, om2, ep2 = qd[..., 0:1], qdd[..., 0:1], qd[..., 1:2], qdd[..., 1:2]
        # link 1 nodes, accelerations in link 1's frame
        a1x = -ep1 * w1 - om1**2 * x1 - 2.0 * om1 * wd1
        a1y = ep1 * x1 - om1**2 * w1 + wdd1
        # joint 2 (= link 1's tip node) in link 2's frame
        beta = q[..., 1:2] - q[..., 0:1]
        c, s = np.cos(beta), np.sin(beta)
        aBx, aBy = a1x[..., -1:], a1y[..., -1:]
        a2x = c * aBx + s * aBy - ep2 * w2 - om2**2 * x2 - 2.0 * om2 * wd2
        a2y = -s * aBx + c * aBy + ep2 * x2 - om2**2 * w2 + wdd2
        Sx, Sy = np.sum(m2 * a2x, axis=-1), np.sum(m2 * a2y, axis=-1)
        S1x, S1y = c[..., 0] * Sx - s[..., 0] * Sy, s[..., 0] * Sx + c[..., 0] * Sy
        r1 = J1 * (ep1 + pdd1)
        r2 = J2 * (ep2 + pdd2)
        out = np.empty(np.broadcast_shapes(q.shape, qd.shape, qdd.shape), dtype=np.result_type(q, qd, qdd))
        out[..., 0] = (np.sum(m1 * (x1 * a1y - w1 * a1x), axis=-1) + np.sum(r1, axis=-1) + self.J10 * ep1[..., 0]
                       - w1[..., -1] * S1x + L1 * S1y)
        out[..., 1] = np.sum(m2 * (x2 * a2y - w2 * a2x), axis=-1) + np.sum(r2, axis=-1) + self.J20 * ep2[..., 0]
        out[..., sw1] = m1 * a1y
        out[..., sp1] = r1
        out[..., sw2] = m2 * a2y
        out[..., sp2] = r2
        out[..., self.iwN] += S1y
        return out

    def inertial_1d(self, q, qd, qdd):
        sw1, sp1, sw2, sp2 = self.slices
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        w1, wd1 = q[sw1], qd[sw1]
        w2, wd2 = q[sw2], qd[sw2]
        om1, ep1, om2, ep2 = float(qd[0]), float(qdd[0]), float(qd[1]), float(qdd[1])
        a1x = (-ep1) * w1 - (om1 * om1) * x1 - (2.0 * om1) * wd1
        a1y = ep1 * x1 - (om1 * om1) * w1 + qdd[sw1]
        beta = float(q[1] - q[0])
        c, s = np.cos(beta), np.sin(beta)
        aBx, aBy = float(a1x[-1]), float(a1y[-1])
        a2x = (c * aBx + s * aBy) - ep2 * w2 - (om2 * om2) * x2 - (2.0 * om2) * wd2
        a2y = (c * aBy - s * aBx) + ep2 * x2 - (om2 * om2) * w2 + qdd[sw2]
        m2a2x, m2a2y = m2 * a2x, m2 * a2y
        Sx, Sy = float(np.sum(m2a2x)), float(np.sum(m2a2y))
        S1x, S1y = c * Sx - s * Sy, s * Sx + c * Sy
        r1 = J1 * (ep1 + qdd[sp1])
        r2 = J2 * (ep2 + qdd[sp2])
        m1a1y = m1 * a1y
        out = np.empty(q.shape[0])
        out[0] = (x1 @ m1a1y - w1 @ (m1 * a1x) + np.sum(r1) + self.J10 * ep1 - float(w1[-1]) * S1x + L1 * S1y)
        out[1] = x2 @ m2a2y - w2 @ m2a2x + np.sum(r2) + self.J20 * ep2
        out[sw1] = m1a1y
        out[sp1] = r1
        out[sw2] = m2a2y
        out[sp2] = r2
        out[self.iwN] += S1y
        return out

    def mass_parts(self, q):
        sw1, sp1, sw2, sp2 = self.slices
        n, iwN = self.n, self.iwN
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        w1, w2 = q[sw1], q[sw2]
        wN = w1[-1]
        beta = q[1] - q[0]
        c, s = np.cos(beta), np.sin(beta)
        ut = np.array([-c * wN + s * L1, s * wN + c * L1])       # d a_2 / d theta1'' (link-2 frame)
        uw = np.array([s, c])                                     # d a_2 / d w_N,1''
        b = np.array([0, 1, iwN])
        m2t = self.m2t
        Mbb = np.empty((3, 3))
        Mbb[0, 0] = np.sum(m1 * (x1**2 + w1**2)) + np.sum(J1) + self.J10 + m2t * (wN**2 + L1**2)
        Mbb[0, 1] = np.sum(m2 * (-ut[0] * w2 + ut[1] * x2))
        Mbb[0, 2] = m1[-1] * x1[-1] + m2t * L1
        Mbb[1, 1] = np.sum(m2 * (x2**2 + w2**2)) + np.sum(J2) + self.J20
        Mbb[1, 2] = np.sum(m2 * (-uw[0] * w2 + uw[1] * x2))
        Mbb[2, 2] = m1[-1] + m2t
        Mbb[1, 0], Mbb[2, 0], Mbb[2, 1] = Mbb[0, 1], Mbb[0, 2], Mbb[1, 2]
        Mbr = np.zeros((3, n))
        Mbr[0, sw1], Mbr[0, sp1] = m1 * x1, J1
        Mbr[0, sw2] = m2 * ut[1]
        Mbr[1, sw2], Mbr[1, sp2] = m2 * x2, J2
        Mbr[2, sw2] = m2 * uw[1]
        Mbr[:, b] = 0.0
        d = np.zeros(n)
        d[sw1], d[sp1], d[sw2], d[sp2] = m1, J1, m2, J2
        d[b] = 0.0
        return b, Mbb, Mbr, d

    def iteration_parts(self, q, qd, qdd, cq, cv):
        sw1, sp1, sw2, sp2 = self.slices
        n, iwN = self.n, self.iwN
        b = np.array([0, 1, iwN])
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        q, qd, qdd = (np.asarray(v, float) for v in (q, qd, qdd))
        # border columns by complex step (exact): dQ/dq_b, dQ/dv_b
        hs = 1e-30
        E = np.zeros((6, n), complex)
        E[np.arange(3), b] = 1j * hs
        E[3 + np.arange(3), b] = 1j * hs
        Qc = self.inertial_force(q + E * np.array([1, 1, 1, 0, 0, 0])[:, None],
                                 qd + E * np.array([0, 0, 0, 1, 1, 1])[:, None], qdd + 0j).imag / hs
        _, Mrows = self.mass_border_rows(q)
        cols = Mrows.T + cq * Qc[:3].T + cv * Qc[3:].T                         # (n, 3)
        # border rows, analytic off the border columns
        w1, wd1, w2, wd2 = q[sw1], qd[sw1], q[sw2], qd[sw2]
        om1, ep1, om2, ep2 = qd[0], qdd[0], qd[1], qdd[1]
        beta = q[1] - q[0]
        c, s = np.cos(beta), np.sin(beta)
        wN = w1[-1]
        a1x = -ep1 * w1 - om1**2 * x1 - 2.0 * om1 * wd1
        a1y = ep1 * x1 - om1**2 * w1 + qdd[sw1]
        aBx, aBy = a1x[-1], a1y[-1]
        a2x = c * aBx + s * aBy - ep2 * w2 - om2**2 * x2 - 2.0 * om2 * wd2
        rows = Mrows.copy()
        dSx, dSy = -m2 * ep2, -m2 * om2**2                                     # d S / d w2_i
        dS1x, dS1y = c * dSx - s * dSy, s * dSx + c * dSy
        rows[0, sw1] += cq * m1 * (2.0 * ep1 * w1 + 2.0 * om1 * wd1) + cv * 2.0 * m1 * om1 * w1
        dSxv = -2.0 * m2 * om2                                                  # d S_x / d w2_i'
        rows[0, sw2] += cq * (-wN * dS1x + L1 * dS1y) + cv * (-wN * c * dSxv + L1 * s * dSxv)
        rows[1, sw2] += cq * m2 * (-x2 * om2**2 - a2x + w2 * ep2) + cv * 2.0 * m2 * om2 * w2
        rows[2, sw2] += cq * dS1y + cv * s * dSxv
        rows[:, b] = cols[b, :]
        cols[b, :] = 0.0
        diag = np.zeros(n)
        diag[sw1], diag[sp1] = m1 * (1.0 - cq * om1**2), J1
        diag[sw2], diag[sp2] = m2 * (1.0 - cq * om2**2), J2
        diag[b] = 0.0
        return b, rows, cols, diag

    def tip_position(self, q):
        q = np.asarray(q, float)
        L1, L2 = self.L1, float(self.x2[-1])
        t1, t2 = q[..., 0], q[..., 1]
        wN1, wN2 = q[..., self.iwN], q[..., self.iwN2]
        x = L1 * np.cos(t1) - wN1 * np.sin(t1) + L2 * np.cos(t2) - wN2 * np.sin(t2)
        y = L1 * np.sin(t1) + wN1 * np.cos(t1) + L2 * np.sin(t2) + wN2 * np.cos(t2)
        return np.stack([x, y], axis=-1)

    def node_positions(self, q):
        q = np.asarray(q, float)
        sw1, _, sw2, _ = self.slices
        l1, l2 = self.links
        w1 = np.concatenate([[0.0], q[sw1]])
        w2 = np.concatenate([[0.0], q[sw2]])
        R = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
        p1 = (R(q[0]) @ np.vstack([l1.x, w1])).T
        p2 = p1[-1] + (R(q[1]) @ np.vstack([l2.x, w2])).T
        return np.stack([p1, p2])

    def outputs(self, q, reference_angle):
        q = np.asarray(q, float)
        ip1 = self.iwN + 1
        xy = self.tip_position(q)
        t1 = q[..., 0]
        out = {"theta1": t1, "theta2": q[..., 1], "alpha": q[..., 1] - t1 - q[..., ip1],
               "tip_deflection": q[..., self.iwN2]}
        for j, link in ((1, self.link1), (2, self.link2)):
            le = link.length / self.n_elements
            i0 = 2 + (j - 1) * 2 * self.n_elements
            out[f"strain{j}"] = link.thickness / 2.0 / le**2 * (6.0 * q[..., i0] - 2.0 * le * q[..., i0 + 1])
        out["tip"] = -np.sin(reference_angle) * xy[..., 0] + np.cos(reference_angle) * xy[..., 1]
        out["tip_transverse"] = -np.sin(t1) * xy[..., 0] + np.cos(t1) * xy[..., 1]
        out["tip_x"], out["tip_y"] = xy[..., 0], xy[..., 1]
        out["tip_xy"] = xy
        return out


class ChordFrame(_Layout):
    """Each link's frame through both of its ends (``frame="chord"``, pinned-pinned); border
    rows (theta1, theta2).

    ``q = (theta1, theta2, psi_1, w_2, psi_2, ..., w_{N-1}, psi_{N-1}, psi_N of link 1, the same
    of link 2)``; :attr:`cidx` holds the positions in ``q`` of (w of link 1's interior nodes,
    psi of all of link 1's nodes, the same of link 2).
    """

    name = "chord"

    def __init__(self, n_elements: int, links: tuple[LinkMasses, LinkMasses]):
        super().__init__(n_elements, links)
        l1, l2 = links
        N = self.n_nodes
        cidx = []
        for j in (1, 2):
            o = 2 + (j - 1) * (2 * N - 2)
            iw = o + 1 + 2 * np.arange(N - 2)
            ip = np.concatenate([[o], o + 2 + 2 * np.arange(N - 2), [o + 2 * N - 3]]) if N > 2 else np.array([o, o + 1])
            cidx += [iw, ip]
        self.cidx = tuple(cidx)
        self.x1, self.m1, self.J1, self.L1 = l1.x, l1.m, l1.J, l1.length
        self.x2, self.m2, self.J2, self.L2 = l2.x, l2.m, l2.J, l2.length
        self.m2t = float(np.sum(l2.m))
        self.border = np.array([0, 1])
        self.link_dofs = np.setdiff1d(np.arange(2 * N), [0, 2 * N - 2])     # pinned ends: w_1 = w_N = 0

    def input_matrix(self):
        _, ip1, _, ip2 = self.cidx
        F = np.zeros((self.n, 2))
        F[0, 0] = F[ip1[0], 0] = 1.0                        # tau1 d(theta1 + psi_1,1)
        F[1, 1] = F[ip2[0], 1] = 1.0                        # tau2 d(theta2 + psi_1,2 - theta1 - psi_N,1)
        F[0, 1] = F[ip1[-1], 1] = -1.0
        return F

    def fe_entries(self):
        N = self.n_nodes
        iw1, ip1, iw2, ip2 = self.cidx
        rows, cols = [], []
        for i in range(N):
            u1, p1 = 2 * i, 2 * i + 1
            u2, p2 = 2 * N + 2 * i, 2 * N + 2 * i + 1
            rows += [p1, p2]
            cols += [ip1[i], ip2[i]]
            if 0 < i < N - 1:
                rows += [u1, u2]
                cols += [iw1[i - 1], iw2[i - 1]]
        return np.array(rows), np.array(cols)

    def elastic_parts(self, q):
        q = np.asarray(q)
        iw1, ip1, iw2, ip2 = self.cidx
        return q[..., np.concatenate([iw1, iw2])], q[..., np.concatenate([ip1, ip2])]

    def _nodes(self, v: np.ndarray, iw: np.ndarray) -> np.ndarray:
        """Node vector (..., N) of the transverse w of one link with w_1 = w_N = 0."""
        W = np.zeros(v.shape[:-1] + (self.n_nodes,), dtype=v.dtype)
        W[..., 1:-1] = v[..., iw]
        return W

    def inertial_force(self, q, qd, qdd):
        q, qd, qdd = np.asarray(q), np.asarray(qd), np.asarray(qdd)
        iw1, ip1, iw2, ip2 = self.cidx
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        W1, Wd1, Wdd1 = self._nodes(q, iw1), self._nodes(qd, iw1), self._nodes(qdd, iw1)
        W2, Wd2, Wdd2 = self._nodes(q, iw2), self._nodes(qd, iw2), self._nodes(qdd, iw2)
        om1, ep1, om2, ep2 = qd[..., 0:1], qdd[..., 0:1], qd[..., 1:2], qdd[..., 1:2]
        a1x = -ep1 * W1 - om1**2 * x1 - 2.0 * om1 * Wd1
        a1y = ep1 * x1 - om1**2 * W1 + Wdd1
        beta = q[..., 1:2] - q[..., 0:1]
        c, s = np.cos(beta), np.sin(beta)
        aBx, aBy = a1x[..., -1:], a1y[..., -1:]               # joint 2 = link 1's chord end
        a2x = c * aBx + s * aBy - ep2 * W2 - om2**2 * x2 - 2.0 * om2 * Wd2
        a2y = -s * aBx + c * aBy + ep2 * x2 - om2**2 * W2 + Wdd2
        Sx, Sy = np.sum(m2 * a2x, axis=-1), np.sum(m2 * a2y, axis=-1)
        S1y = s[..., 0] * Sx + c[..., 0] * Sy
        r1 = J1 * (ep1 + qdd[..., ip1])
        r2 = J2 * (ep2 + qdd[..., ip2])
        out = np.empty(np.broadcast_shapes(q.shape, qd.shape, qdd.shape), dtype=np.result_type(q, qd, qdd))
        out[..., 0] = np.sum(m1 * (x1 * a1y - W1 * a1x), axis=-1) + np.sum(r1, axis=-1) + L1 * S1y
        out[..., 1] = np.sum(m2 * (x2 * a2y - W2 * a2x), axis=-1) + np.sum(r2, axis=-1)
        out[..., iw1] = (m1 * a1y)[..., 1:-1]
        out[..., ip1] = r1
        out[..., iw2] = (m2 * a2y)[..., 1:-1]
        out[..., ip2] = r2
        return out

    def inertial_1d(self, q, qd, qdd):
        return self.inertial_force(q, qd, qdd)

    def mass_parts(self, q):
        iw1, ip1, iw2, ip2 = self.cidx
        x1, m1, J1, x2, m2, J2, L1 = self.x1, self.m1, self.J1, self.x2, self.m2, self.J2, self.L1
        W1, W2 = self._nodes(q, iw1), self._nodes(q, iw2)
        beta = q[1] - q[0]
        c, s = np.cos(beta), np.sin(beta)
        ut = np.array([s * L1, c * L1])                       # d a_2 / d theta1'' (link-2 frame)
        b = self.border
        Mbb = np.empty((2, 2))
        Mbb[0, 0] = np.sum(m1 * (x1**2 + W1**2)) + np.sum(J1) + self.m2t * L1**2
        Mbb[0, 1] = Mbb[1, 0] = np.sum(m2 * (-ut[0] * W2 + ut[1] * x2))
        Mbb[1, 1] = np.sum(m2 * (x2**2 + W2**2)) + np.sum(J2)
        Mbr = np.zeros((2, self.n))
        Mbr[0, iw1], Mbr[0, ip1] = (m1 * x1)[1:-1], J1
        Mbr[0, iw2] = (m2 * ut[1])[1:-1]
        Mbr[1, iw2], Mbr[1, ip2] = (m2 * x2)[1:-1], J2
        d = np.zeros(self.n)
        d[iw1], d[ip1], d[iw2], d[ip2] = m1[1:-1], J1, m2[1:-1], J2
        return b, Mbb, Mbr, d

    def iteration_parts(self, q, qd, qdd, cq, cv):
        iw1, ip1, iw2, ip2 = self.cidx
        n, b = self.n, self.border
        m1, x2, m2 = self.m1, self.x2, self.m2
        q, qd, qdd = (np.asarray(v, float) for v in (q, qd, qdd))
        hs = 1e-30
        E = np.zeros((4, n), complex)
        E[np.arange(2), b] = 1j * hs
        E[2 + np.arange(2), b] = 1j * hs
        Qc = self.inertial_force(q + E * np.array([1, 1, 0, 0])[:, None],
                                  qd + E * np.array([0, 0, 1, 1])[:, None], qdd + 0j).imag / hs
        _, Mrows = self.mass_border_rows(q)
        cols = Mrows.T + cq * Qc[:2].T + cv * Qc[2:].T                         # (n, 2)
        W1, Wd1, W2, Wd2 = (self._nodes(v, i)[1:-1] for v, i in ((q, iw1), (qd, iw1), (q, iw2), (qd, iw2)))
        om1, ep1, om2, ep2 = qd[0], qdd[0], qd[1], qdd[1]
        beta = q[1] - q[0]
        c, s = np.cos(beta), np.sin(beta)
        L1 = self.L1
        aBx, aBy = -om1**2 * L1, ep1 * L1
        x2i, m2i, m1i = x2[1:-1], m2[1:-1], m1[1:-1]
        a2x = c * aBx + s * aBy - ep2 * W2 - om2**2 * x2i - 2.0 * om2 * Wd2
        rows = Mrows.copy()
        dSx, dSy = -m2i * ep2, -m2i * om2**2                                   # d S / d w2_i
        dSxv = -2.0 * m2i * om2                                                 # d S_x / d w2_i'
        rows[0, iw1] += cq * m1i * (2.0 * ep1 * W1 + 2.0 * om1 * Wd1) + cv * 2.0 * m1i * om1 * W1
        rows[0, iw2] += cq * L1 * (s * dSx + c * dSy) + cv * L1 * s * dSxv
        rows[1, iw2] += cq * m2i * (-x2i * om2**2 - a2x + W2 * ep2) + cv * 2.0 * m2i * om2 * W2
        rows[:, b] = cols[b, :]
        cols[b, :] = 0.0
        diag = np.zeros(n)
        diag[iw1], diag[ip1] = m1i * (1.0 - cq * om1**2), self.J1
        diag[iw2], diag[ip2] = m2i * (1.0 - cq * om2**2), self.J2
        diag[b] = 0.0
        return b, rows, cols, diag

    def tip_position(self, q):
        q = np.asarray(q, float)
        L1, L2 = self.L1, self.L2
        t1, t2 = q[..., 0], q[..., 1]
        return np.stack([L1 * np.cos(t1) + L2 * np.cos(t2), L1 * np.sin(t1) + L2 * np.sin(t2)], axis=-1)

    def node_positions(self, q):
        q = np.asarray(q, float)
        iw1, _, iw2, _ = self.cidx
        l1, l2 = self.links
        R = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
        p1 = (R(q[0]) @ np.vstack([l1.x, self._nodes(q, iw1)])).T
        p2 = p1[-1] + (R(q[1]) @ np.vstack([l2.x, self._nodes(q, iw2)])).T
        return np.stack([p1, p2])

    def outputs(self, q, reference_angle):
        q = np.asarray(q, float)
        iw1, ip1, iw2, ip2 = self.cidx
        xy = self.tip_position(q)
        t1 = q[..., 0] + q[..., ip1[0]]                      # motor 1: link 1's root tangent
        t2 = q[..., 1] + q[..., ip2[0]]                      # motor-2 rotor: link 2's root tangent
        out = {"theta1": t1, "theta2": t2, "alpha": t2 - q[..., 0] - q[..., ip1[-1]],
               # the tip across link 2's root tangent (the root-clamped frame's w_N)
               "tip_deflection": -self.L2 * np.sin(q[..., ip2[0]])}
        for j, link, iw, ip in ((1, self.link1, iw1, ip1), (2, self.link2, iw2, ip2)):
            le = link.length / self.n_elements
            w2 = q[..., iw[0]] if iw.size else 0.0 * q[..., 0]
            out[f"strain{j}"] = link.thickness / 2.0 / le**2 * (6.0 * w2 - 4.0 * le * q[..., ip[0]]
                                                                 - 2.0 * le * q[..., ip[1]])
        out["tip"] = -np.sin(reference_angle) * xy[..., 0] + np.cos(reference_angle) * xy[..., 1]
        out["tip_transverse"] = -np.sin(t1) * xy[..., 0] + np.cos(t1) * xy[..., 1]
        out["tip_x"], out["tip_y"] = xy[..., 0], xy[..., 1]
        out["tip_xy"] = xy
        return out


#: the floating frames by the name :func:`~flexctl.dynamics.nonlinear.build_nonlinear_arm` takes, each
#: built as ``FRAME_MODELS[name](n_elements, links)`` (``links``: both links' node masses)
FRAME_MODELS = {"root": RootFrame, "chord": ChordFrame}
