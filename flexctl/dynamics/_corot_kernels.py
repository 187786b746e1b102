"""Compiled kernels of the co-rotational beam model (:mod:`flexctl.dynamics.corotational`).

Every kernel loops over the elements of a :class:`~flexctl.dynamics.corotational.BeamSystem`
described by flat arrays:

``dofs`` (ne, 6) int
    Global index of (x1, y1, theta1, x2, y2, theta2) of each element, -1 for a slot that is
    not a coordinate (a support or a prescribed motion).
``fixed`` (ne, 6) float
    Value taken by the slots with ``dofs == -1`` (m, rad).
``l0, EA, EI`` (ne,) float
    Stress-free length, axial and bending stiffness.

The element is Crisfield's co-rotational Euler-Bernoulli beam: the chord from node 1 to
node 2 carries a frame in which the deformation is (stretch, theta1 - beta, theta2 - beta)
with beta the chord angle, and the local response is linear (small strain).  Symmetric
banded matrices are stored lower: ``ab[i - j, j] = S[i, j]`` for ``0 <= i - j <= p``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["forces", "forces_work", "deformations", "deformation_rates", "add_bt", "ldl_factor", "ldl_solve", "envelope",
           "alpha_step", "step_work", "alpha_steps", "matvec", "inertia", "kinetics", "all_finite",
           "supports_at_rest"]

#: widest band (``p``) for which :func:`ldl_factor` and :func:`ldl_solve` run their loops over
#: the band to a constant; wider bands take the same loops to ``p``
_BAND = 8


@njit(cache=True)
def all_finite(x):
    """True when every entry of the 1-D array ``x`` is finite."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def supports_at_rest(fixed, fixed_last, fixed_rate):
    """True when the support slots keep their values ``fixed == fixed_last`` and do not move
    (``fixed_rate == 0``); 2-D arrays of one shape."""
    for e in range(fixed.shape[0]):
        for a in range(fixed.shape[1]):
            if fixed[e, a] != fixed_last[e, a] or fixed_rate[e, a] != 0.0:
                return False
    return True


@njit(cache=True)
def _nodes(q, dofs, fixed, e, u):
    for a in range(6):
        d = dofs[e, a]
        u[a] = q[d] if d >= 0 else fixed[e, a]


@njit(cache=True, inline="always")
def _rates(r, b2, b3, w):
    """The element's deformation rates ``B_e w``: (r.w, b2.w, b3.w)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    for a in range(6):
        s0 += r[a] * w[a]
        s1 += b2[a] * w[a]
        s2 += b3[a] * w[a]
    return s0, s1, s2


@njit(cache=True, inline="always")
def _scatter(f, dofs, e, r, b2, b3, g0, g1, g2):
    """``f += B_e' (g0, g1, g2)`` on the element's coordinates."""
    for a in range(6):
        d = dofs[e, a]
        if d >= 0:
            f[d] += g0 * r[a] + g1 * b2[a] + g2 * b3[a]


@njit(cache=True)
def _geometry(u, l0e, r, b2, b3):
    """Chord length and the rows r = d(stretch)/du, b2, b3 = d(theta_bar_1,2)/du; returns
    (l, c, s, stretch, theta_bar_1, theta_bar_2).  Only the chord's angle relative to the mean
    section rotation is taken modulo 2 pi: the end rotations' difference theta_2 - theta_1
    enters as it is, so a node cannot turn a full revolution against its neighbour for free."""
    dx = u[3] - u[0]
    dy = u[4] - u[1]
    l2 = dx * dx + dy * dy
    ln = math.sqrt(l2)
    c = dx / ln
    s = dy / ln
    stretch = (l2 - l0e * l0e) / (ln + l0e)
    tm = 0.5 * (u[2] + u[5])
    sm, cm = math.sin(tm), math.cos(tm)
    phi = math.atan2(s * cm - c * sm, c * cm + s * sm)     # chord angle less the mean rotation, wrapped
    half = 0.5 * (u[2] - u[5])
    tb1 = half - phi
    tb2 = -half - phi
    r[0], r[1], r[2], r[3], r[4], r[5] = -c, -s, 0.0, c, s, 0.0
    zl0, zl1 = s / ln, -c / ln            # z / l with z = (s, -c, 0, -s, c, 0)
    b2[0], b2[1], b2[2], b2[3], b2[4], b2[5] = -zl0, -zl1, 1.0, zl0, zl1, 0.0
    b3[0], b3[1], b3[2], b3[3], b3[4], b3[5] = -zl0, -zl1, 0.0, zl0, zl1, 1.0
    return ln, c, s, stretch, tb1, tb2


@njit(cache=True)
def _element_kinematics(u, w6, l0e, r, b2, b3, g):
    """Per-element part of :func:`_section`: ``g`` = (l, c, s, theta_bar_1, theta_bar_2,
    beta', l', b2.u', b3.u')."""
    ln, c, s, _, tb1, tb2 = _geometry(u, l0e, r, b2, b3)
    zl0, zl1 = s / ln, -c / ln                          # d beta / d(x1, y1); minus that for (x2, y2)
    g[0], g[1], g[2], g[3], g[4] = ln, c, s, tb1, tb2
    g[5] = zl0 * (w6[0] - w6[3]) + zl1 * (w6[1] - w6[4])
    g[6], g[7], g[8] = _rates(r, b2, b3, w6)


@njit(cache=True)
def _section(u, w6, l0e, xi, J, b2, b3, g):
    """Kinematics of the section at ``xi`` (0..1) of an element in the co-rotated frame with the
    cubic (Hermite) transverse and linear axial interpolation: ``r = (1 - xi) p1 + xi p2 + w n``,
    ``w = l0 (h2 theta_bar_1 + h4 theta_bar_2)``, ``n`` the chord's normal (``b2, b3, g`` from
    :func:`_element_kinematics`).  Fills ``J = dr/du`` (2, 6) and returns (rx, ry, vx, vy, ax,
    ay): the position, the velocity ``J u'`` and the velocity-dependent part of the
    acceleration ``r'' - J u''`` for the nodal rates ``w6``."""
    ln, c, s, tb1, tb2, bd, ld = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    h2 = xi * (1.0 - xi) * (1.0 - xi)
    h4 = -xi * xi * (1.0 - xi)
    w = l0e * (h2 * tb1 + h4 * tb2)
    wd = l0e * (h2 * g[7] + h4 * g[8])
    nx, ny = -s, c
    zl0, zl1 = s / ln, -c / ln
    for a in range(6):
        dwa = l0e * (h2 * b2[a] + h4 * b3[a])
        J[0, a] = nx * dwa
        J[1, a] = ny * dwa
    J[0, 0] += 1.0 - xi - w * c * zl0
    J[1, 0] += -w * s * zl0
    J[0, 1] += -w * c * zl1
    J[1, 1] += 1.0 - xi - w * s * zl1
    J[0, 3] += xi + w * c * zl0
    J[1, 3] += w * s * zl0
    J[0, 4] += w * c * zl1
    J[1, 4] += xi + w * s * zl1
    vx = 0.0
    vy = 0.0
    for a in range(6):
        vx += J[0, a] * w6[a]
        vy += J[1, a] * w6[a]
    an = 2.0 * l0e * (h2 + h4) * bd * ld / ln - w * bd * bd
    ae = -2.0 * wd * bd + 2.0 * w * bd * ld / ln
    rx = (1.0 - xi) * u[0] + xi * u[3] + w * nx
    ry = (1.0 - xi) * u[1] + xi * u[4] + w * ny
    return rx, ry, vx, vy, an * nx + ae * c, an * ny + ae * s


@njit(cache=True)
def inertia(q, v, acc, dofs, fixed, fixed_rate, l0, rhoA, xg, wg, f, ab, band):
    """Consistent-mass inertial force of the elements with ``rhoA[e] > 0``:
    ``f += sum_e rhoA l0 int_0^1 J' (J u_e'' + a_v) dxi`` (Gauss points ``xg`` on [0, 1], weights
    ``wg``), the generalized force of the exact kinetic energy of the interpolated field (mass
    matrix ``M_e(q) = rhoA l0 int J' J dxi`` and its velocity terms); and, when ``band``,
    ``ab += M_e(q)`` (banded lower).  The slots with ``dofs == -1`` move with ``fixed_rate``
    and no acceleration."""
    ne = dofs.shape[0]
    u = np.empty(6)
    w6 = np.empty(6)
    a6 = np.empty(6)
    J = np.empty((2, 6))
    r = np.empty(6)
    b2 = np.empty(6)
    b3 = np.empty(6)
    gk = np.empty(9)
    for e in range(ne):
        m = rhoA[e] * l0[e]
        if m == 0.0:
            continue
        _nodes(q, dofs, fixed, e, u)
        _nodes(v, dofs, fixed_rate, e, w6)
        _element_kinematics(u, w6, l0[e], r, b2, b3, gk)
        for a in range(6):
            d = dofs[e, a]
            a6[a] = acc[d] if d >= 0 else 0.0
        for g in range(xg.shape[0]):
            _, _, _, _, avx, avy = _section(u, w6, l0[e], xg[g], J, b2, b3, gk)
            mw = m * wg[g]
            ax = avx
            ay = avy
            for a in range(6):
                ax += J[0, a] * a6[a]
                ay += J[1, a] * a6[a]
            for a in range(6):
                i = dofs[e, a]
                if i < 0:
                    continue
                f[i] += mw * (J[0, a] * ax + J[1, a] * ay)
                if band:
                    for b in range(6):
                        j = dofs[e, b]
                        if j < 0 or j > i:
                            continue
                        ab[i - j, j] += mw * (J[0, a] * J[0, b] + J[1, a] * J[1, b])


@njit(cache=True)
def kinetics(q, v, dofs, fixed, fixed_rate, l0, rhoA, xg, wg):
    """Kinetic energy (J) and angular momentum about the origin (kg m^2/s) of the consistent-mass
    elements (``rhoA[e] > 0``), by the quadrature of :func:`inertia`."""
    u = np.empty(6)
    w6 = np.empty(6)
    J = np.empty((2, 6))
    r = np.empty(6)
    b2 = np.empty(6)
    b3 = np.empty(6)
    gk = np.empty(9)
    T = 0.0
    H = 0.0
    for e in range(dofs.shape[0]):
        m = rhoA[e] * l0[e]
        if m == 0.0:
            continue
        _nodes(q, dofs, fixed, e, u)
        _nodes(v, dofs, fixed_rate, e, w6)
        _element_kinematics(u, w6, l0[e], r, b2, b3, gk)
        for g in range(xg.shape[0]):
            rx, ry, vx, vy, _, _ = _section(u, w6, l0[e], xg[g], J, b2, b3, gk)
            T += 0.5 * m * wg[g] * (vx * vx + vy * vy)
            H += m * wg[g] * (rx * vy - ry * vx)
    return T, H


@njit(cache=True, fastmath=True)
def matvec(A, x, out):
    """``out = A x`` (dense, no BLAS: no thread start-up inside a time step), four rows per pass
    over ``x``; returns ``out``."""
    n, m = A.shape
    i = 0
    while i + 4 <= n:
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for j in range(m):
            xj = x[j]
            s0 += A[i, j] * xj
            s1 += A[i + 1, j] * xj
            s2 += A[i + 2, j] * xj
            s3 += A[i + 3, j] * xj
        out[i], out[i + 1], out[i + 2], out[i + 3] = s0, s1, s2, s3
        i += 4
    while i < n:
        s = 0.0
        for j in range(m):
            s += A[i, j] * x[j]
        out[i] = s
        i += 1
    return out


@njit(cache=True)
def forces(q, v, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, cq, f, ab, tangent):
    """``f += f_int(q) + B(q)' Cd B(q) v`` and, when ``tangent``, ``ab += cq K_t(q)`` (banded lower);
    one pass over the elements.  ``Cd`` is given by its two blocks, on the stretches ``Cs``
    (ne, ne) and on the end rotations ``Cr`` (2 ne, 2 ne, element-major), which is the form of
    the arm's damping (no coupling); empty blocks: no damping.  Returns the strain energy (J).
    :func:`_forces` with its scratch (:func:`forces_work`)."""
    work = forces_work(dofs.shape[0], Cs.shape[0] == dofs.shape[0])
    return _forces(q, v, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, cq, f, ab, tangent, work)


@njit(cache=True)
def forces_work(ne, damped):
    """The scratch of :func:`_forces` for ``ne`` elements: the element's vectors (14, 6), and
    with ``damped`` the elements' rows of ``B`` (ne, 3, 6) and the damping's rates and
    stresses (6 ne,)."""
    nd = ne if damped else 0
    return np.empty((14, 6)), np.empty((nd, 3, 6)), np.empty(6 * nd)


@njit(cache=True)
def _forces(q, v, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, cq, f, ab, tangent, work):
    """:func:`forces` with its scratch ``work`` from :func:`forces_work` (a time step reuses
    one for all its iterations).  An element whose slots are six consecutive coordinates
    (:func:`_consecutive`: every element but those at a support or a joint) adds its tangent
    to fixed band positions."""
    ne = dofs.shape[0]
    small, rows, rates = work
    damped = Cs.shape[0] == ne
    u, w, r, b2, b3, z, m2, m3 = small[0], small[1], small[2], small[3], small[4], small[5], small[6], small[7]
    kt = small[8:]
    nd = ne if damped else 0
    es = rates[:nd]                         # B v: stretches, end rotations; then Cd B v, the same
    er = rates[nd:3 * nd]
    energy = 0.0
    for e in range(ne):
        _nodes(q, dofs, fixed, e, u)
        ln, c, s, ub, tb1, tb2 = _geometry(u, l0[e], r, b2, b3)
        ka = EA[e] / l0[e]
        kb = EI[e] / l0[e]
        N = ka * ub
        M1 = kb * (4.0 * tb1 + 2.0 * tb2)
        M2 = kb * (2.0 * tb1 + 4.0 * tb2)
        energy += 0.5 * N * ub + 0.5 * (M1 * tb1 + M2 * tb2)
        _scatter(f, dofs, e, r, b2, b3, N, M1, M2)
        if damped:
            _nodes(v, dofs, fixed_rate, e, w)
            es[e], er[2 * e], er[2 * e + 1] = _rates(r, b2, b3, w)
            for a in range(6):
                rows[e, 0, a], rows[e, 1, a], rows[e, 2, a] = r[a], b2[a], b3[a]
        if tangent:
            z[0], z[1], z[2], z[3], z[4], z[5] = s, -c, 0.0, -s, c, 0.0
            _element_tangent(ka, kb, N / ln, (M1 + M2) / (ln * ln), r, b2, b3, z, m2, m3, kt)
            if _consecutive(dofs, e):
                d0 = dofs[e, 0]
                for a in range(6):
                    for b in range(a + 1):              # entry (d0 + a, d0 + b)
                        ab[a - b, d0 + b] += cq * kt[a, b]
            else:
                for a in range(6):
                    i = dofs[e, a]
                    if i < 0:
                        continue
                    for b in range(a + 1):
                        j = dofs[e, b]
                        if j >= 0:
                            if j <= i:
                                ab[i - j, j] += cq * kt[a, b]
                            else:
                                ab[j - i, i] += cq * kt[b, a]
    if damped:
        gs = matvec(Cs, es, rates[3 * nd:4 * nd])
        gr = matvec(Cr, er, rates[4 * nd:])
        for e in range(ne):
            _scatter(f, dofs, e, rows[e, 0], rows[e, 1], rows[e, 2], gs[e], gr[2 * e], gr[2 * e + 1])
    return energy


@njit(cache=True, inline="always")
def _tangent_entry(ka, r, b2, b3, z, m2, m3, gN, gM, a, b):
    """Entry (a, b) of the element's tangent: material ``ka r r' + m2 b2' + m3 b3'``, geometric
    ``gN z z' + gM (r z' + z r')``."""
    return (ka * r[a] * r[b] + m2[a] * b2[b] + m3[a] * b3[b] + gN * z[a] * z[b]
            + gM * (r[a] * z[b] + z[a] * r[b]))


@njit(cache=True)
def _element_tangent(ka, kb, gN, gM, r, b2, b3, z, m2, m3, kt):
    """The element's tangent (6, 6) into ``kt``, both triangles, with ``r, b2, b3`` from
    :func:`_geometry` and ``z`` the chord's normal over the slots (s, -c, 0, -s, c, 0); ``gN
    = N / l``, ``gM = (M1 + M2) / l^2``.

    Written out on the rows' exact structure, each entry the same sum of the same products
    as :func:`_tangent_entry` without its terms that are exact zeros: ``r`` and ``z`` vanish
    on the rotations, ``b2`` and ``b3`` are 1 on their own rotation and 0 on the other, and
    on the translations node 2's entries of ``r, z, b2, b3`` are node 1's negated, so the
    translation blocks are ``+-`` the node-1 block (rounding is symmetric in sign).  Only the
    node-1 translation block takes the whole sum; a rotation's entries are bending terms
    alone."""
    for a in range(6):
        m2[a] = kb * (4.0 * b2[a] + 2.0 * b3[a])
        m3[a] = kb * (2.0 * b2[a] + 4.0 * b3[a])
    for a in range(2):
        for b in range(2):
            k = _tangent_entry(ka, r, b2, b3, z, m2, m3, gN, gM, a, b)
            kt[a, b] = k
            kt[a + 3, b + 3] = k
            kt[a + 3, b] = -k
            kt[a, b + 3] = -k
    for a in range(6):
        if a == 2 or a == 5:
            continue
        # translation a against the rotations: b2 = b3 on the translations, (0, 1) / (1, 0) on them
        k2 = m2[2] * b2[a] + m3[2] * b3[a]
        k5 = m2[5] * b2[a] + m3[5] * b3[a]
        kt[2, a] = k2
        kt[5, a] = k5
        kt[a, 2] = m2[a]
        kt[a, 5] = m3[a]
    kt[2, 2] = m2[2]
    kt[5, 5] = m3[5]
    kt[5, 2] = m2[5]
    kt[2, 5] = m3[2]


@njit(cache=True, inline="always")
def _consecutive(dofs, e):
    """True when the element's six slots are the coordinates ``dofs[e, 0] + (0, ..., 5)``."""
    d0 = dofs[e, 0]
    return (d0 >= 0 and dofs[e, 1] == d0 + 1 and dofs[e, 2] == d0 + 2 and dofs[e, 3] == d0 + 3
            and dofs[e, 4] == d0 + 4 and dofs[e, 5] == d0 + 5)


@njit(cache=True)
def deformations(q, dofs, fixed, l0, out):
    """Element deformations (stretch, theta_bar_1, theta_bar_2) into ``out`` (ne, 3)."""
    u = np.empty(6)
    r = np.empty(6)
    b2 = np.empty(6)
    b3 = np.empty(6)
    for e in range(dofs.shape[0]):
        _nodes(q, dofs, fixed, e, u)
        _, _, _, ub, tb1, tb2 = _geometry(u, l0[e], r, b2, b3)
        out[e, 0], out[e, 1], out[e, 2] = ub, tb1, tb2


@njit(cache=True)
def deformation_rates(q, v, dofs, fixed, fixed_rate, l0, out):
    """Deformation rates B(q) v into ``out`` (3 ne,), element-major."""
    u = np.empty(6)
    w = np.empty(6)
    r = np.empty(6)
    b2 = np.empty(6)
    b3 = np.empty(6)
    for e in range(dofs.shape[0]):
        _nodes(q, dofs, fixed, e, u)
        _nodes(v, dofs, fixed_rate, e, w)
        _geometry(u, l0[e], r, b2, b3)
        out[3 * e], out[3 * e + 1], out[3 * e + 2] = _rates(r, b2, b3, w)


@njit(cache=True)
def add_bt(q, dofs, fixed, l0, g, f):
    """``f += B(q)' g`` for element-major generalized stresses ``g`` (3 ne,)."""
    u = np.empty(6)
    r = np.empty(6)
    b2 = np.empty(6)
    b3 = np.empty(6)
    for e in range(dofs.shape[0]):
        _nodes(q, dofs, fixed, e, u)
        _geometry(u, l0[e], r, b2, b3)
        _scatter(f, dofs, e, r, b2, b3, g[3 * e], g[3 * e + 1], g[3 * e + 2])


@njit(cache=True)
def ldl_factor(ab, L, heights):
    """L D L' of the symmetric banded matrix ``ab`` (lower storage, left as it is) into ``L``
    (n, p + 1), column by column: ``L[j, 0] = d_j`` and ``L[j, m] = l_{j+m, j}`` (unit lower
    factor); False on a zero or non-finite pivot.  ``heights`` (n,) is the envelope of the
    factor (:func:`envelope`): column j of ``L`` has no nonzero below ``L[j, heights[j]]``,
    and the loops skip the entries below it, which are exact zeros.

    Right-looking: column j, once final, updates the trailing (p, p) triangle.  Each entry
    receives its updates ``- l_ik l_jk d_k`` in ascending k, the order of the left-looking
    (dot-product) form, so both give the same numbers; this one keeps the p updates of a
    column independent of each other instead of chaining them through one sum.  ``ab`` is
    copied into ``L`` one diagonal at a time (contiguous reads).  For a band of at most
    :data:`_BAND` the loops over the band run to that constant, with the entries beyond the
    column's envelope skipped: the compiler unrolls them completely."""
    p = ab.shape[0] - 1
    n = ab.shape[1]
    for m in range(p + 1):
        for j in range(max(n - m, 0)):
            L[j, m] = ab[m, j]
        for j in range(max(n - m, 0), n):
            L[j, m] = 0.0
    for j in range(n):
        dj = L[j, 0]
        if dj == 0.0 or not math.isfinite(dj):
            return False
        top = heights[j]
        if top <= _BAND:
            for m1 in range(1, _BAND + 1):
                if m1 <= top:
                    L[j, m1] = L[j, m1] / dj
            for m1 in range(1, _BAND + 1):
                if m1 <= top:
                    li = L[j, m1]
                    c = j + m1
                    for o in range(_BAND + 1 - m1):
                        if o <= top - m1:               # entry (j + m1 + o, j + m1); o = 0: the pivot
                            L[c, o] -= L[j, m1 + o] * li * dj
        else:
            for m1 in range(1, top + 1):
                L[j, m1] = L[j, m1] / dj
            for m1 in range(1, top + 1):
                li = L[j, m1]
                c = j + m1
                for o in range(top - m1 + 1):
                    L[c, o] -= L[j, m1 + o] * li * dj
    return True


@njit(cache=True)
def ldl_solve(L, x, heights):
    """Solve in place with the factor of :func:`ldl_factor` and its envelope ``heights``:
    ``L y = x`` by columns (``x_i`` gets its terms in ascending k; ``x_k`` is final, and
    divided by ``d_k``, once column k is reached), then ``L' x = y`` by rows.  A band of at
    most :data:`_BAND` runs the loops over the band to that constant, as :func:`ldl_factor`
    does."""
    n = L.shape[0]
    for k in range(n):
        xk = x[k]
        top = heights[k]
        if top <= _BAND:
            for m in range(1, _BAND + 1):
                if m <= top:
                    x[k + m] -= L[k, m] * xk
        else:
            for m in range(1, top + 1):
                x[k + m] -= L[k, m] * xk
        x[k] = xk / L[k, 0]
    for i in range(n - 1, -1, -1):
        s = x[i]
        top = heights[i]
        if top <= _BAND:
            for m in range(1, _BAND + 1):
                if m <= top:
                    s -= L[i, m] * x[i + m]
        else:
            for m in range(1, top + 1):
                s -= L[i, m] * x[i + m]
        x[i] = s


def envelope(first: np.ndarray, p: int) -> np.ndarray:
    """The envelope of the L D L' factor of a symmetric banded matrix (half bandwidth ``p``)
    whose row i has its leftmost nonzero in column ``first[i]`` (n,): ``heights[j]``, the
    largest m <= p with ``first[j + m] <= j`` (0 if none), for :func:`ldl_factor` and
    :func:`ldl_solve`.  Entry (i, j) of the factor is zero whenever ``first[i] > j``: every
    update it could receive involves an entry (i, k) with k < j, zero as well, so the fill-in
    stays inside the envelope.  ``first = arange(n) - p`` (clipped at 0) gives the full band."""
    first = np.asarray(first)
    n = first.shape[0]
    heights = np.zeros(n, np.int64)
    cols = np.arange(n)
    for m in range(1, min(p, n - 1) + 1):          # ascending: the last m that reaches j stays
        heights[:n - m][first[m:] <= cols[:n - m]] = m
    return heights


@njit(cache=True)
def alpha_step(state, tau, F, mass, dofs, fixed, fixed_last, fixed_rate, l0, EA, EI, Cs, Cr, heights,
               h, am, af, gm, bt, tol, atol, max_iter, out, counts, rhoA, xg, wg, energy):
    """One generalized-alpha step of ``M(q) q'' + g(q, q') + f_int(q) + B' Cd B q' = ftau`` by
    Newton's method: ``M = diag(mass)`` plus, for the elements with ``rhoA > 0``, their
    consistent mass with its velocity terms ``g`` (:func:`inertia`; empty ``rhoA``: diagonal
    mass only).

    The iteration matrix ``M(q) + cq K_t(q)`` (exact tangent, banded, its factor's envelope
    ``heights`` from :func:`envelope`) is assembled and factored at the first iterate, and
    again at every iterate while the correction exceeds a tenth of the step's displacement or
    after an iteration that contracted by less than a factor 10; the damping's tangent ``cv B'
    Cd B`` (dense, of relative size zeta) and the derivatives of the consistent mass's
    inertial force with respect to q and q' are left out of it.  The iterations stop when the
    position correction ``cq |dx|`` is below ``tol |q_{n+1} - q_n| + atol``, or when the error
    left after it, estimated from the contraction rate ``theta`` as ``theta / (1 - theta) cq
    |dx|``, is (Hairer and Wanner's test for simplified Newton iterations).  ``state`` (4, n)
    holds q, v, q'' and the acceleration-like variable a at the step start, ``out`` (4, n)
    receives them at the step end; the input is ``ftau = F tau`` (:func:`matvec`), held over
    the step.  ``energy[0]`` receives the mechanical energy ``T + U`` at the step end (``U``
    from the last residual's element pass, at the last iterate: the final correction, below
    the tolerance, moves it by ``f_int' dq``) and ``energy[1]`` the work ``ftau' (q_{n+1} -
    q_n)`` of the held input over the step; ``counts[0] += iterations``, ``counts[1] +=
    factorizations``.  Returns 1 + 2 s when the iterations converge, 2 s when they fail (no
    convergence, zero pivot, non-finite numbers), with ``s`` = 1 when the supports are at rest
    over the step (:func:`supports_at_rest` of ``fixed``, ``fixed_last``, ``fixed_rate``),
    else 0."""
    work = step_work(mass.shape[0], heights, dofs.shape[0], Cs.shape[0] == dofs.shape[0])
    matvec(F, tau, work[0][7])
    rest = 2 if supports_at_rest(fixed, fixed_last, fixed_rate) else 0
    return _alpha_step(state, mass, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, heights, h, am, af, gm, bt, tol,
                       atol, max_iter, out, counts, rhoA, xg, wg, energy, rest, work)


@njit(cache=True)
def step_work(n, heights, ne, damped):
    """The scratch of :func:`_alpha_step` for ``n`` coordinates and ``ne`` elements: the
    vectors (8, n) (x, R, q, v at the iterate, the base a, q, v of the step, and ``F tau``),
    the band (p + 1, n) and its factor (n, p + 1) with p = max(``heights``), and
    :func:`forces_work`."""
    p = 0
    for j in range(heights.shape[0]):
        p = max(p, heights[j])
    return np.empty((8, n)), np.empty((p + 1, n)), np.empty((n, p + 1)), forces_work(ne, damped)


@njit(cache=True)
def _alpha_step(state, mass, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, heights, h, am, af, gm, bt, tol, atol,
                max_iter, out, counts, rhoA, xg, wg, energy, rest, work):
    """:func:`alpha_step` in the scratch ``work`` of :func:`step_work`, whose row 7 of the
    vectors holds ``F tau``; ``rest`` is 2 when the supports are at rest, else 0 (the
    returned code's bit 1)."""
    q = state[0]
    v = state[1]
    qdd = state[2]
    a = state[3]
    n = q.shape[0]
    vec, ab, L, fwork = work
    x, R, qn, vn, abase, qb, vb, ftau = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6], vec[7]
    consistent = rhoA.shape[0] > 0
    r = (1.0 - af) / (1.0 - am)
    cq = h * h * bt * r
    cv = h * gm * r
    hh = h * h
    for i in range(n):
        abase[i] = (af * qdd[i] - am * a[i]) / (1.0 - am)
        qb[i] = q[i] + h * v[i] + hh * ((0.5 - bt) * a[i] + bt * abase[i])
        vb[i] = v[i] + h * ((1.0 - gm) * a[i] + gm * abase[i])
        # predictor: no acceleration beyond the alpha-weighted base (q = qb).  The Taylor
        # predictor q + h v + h^2/2 q'' extrapolates the unresolved ringing of the stiff
        # end-node rotations (rotary inertia ~1e-9 kg m^2) and starts Newton up to a radian
        # away at large steps.
        x[i] = 0.0
    prev = np.inf
    U = 0.0
    k = 0
    # a computed flag, not the literal True: a literal first value makes numba type the calls
    # below with Literal[bool] as well as bool and compile forces and inertia twice
    refactor = k == 0
    while True:
        for i in range(n):
            qn[i] = qb[i] + cq * x[i]
            vn[i] = vb[i] + cv * x[i]
            R[i] = mass[i] * x[i] - ftau[i]
        if refactor:
            ab[:, :] = 0.0
            for i in range(n):
                ab[0, i] = mass[i]
        if consistent:
            inertia(qn, vn, x, dofs, fixed, fixed_rate, l0, rhoA, xg, wg, R, ab, refactor)
        U = _forces(qn, vn, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, cq, R, ab, refactor, fwork)
        if refactor:
            counts[1] += 1
            if not ldl_factor(ab, L, heights):
                counts[0] += k
                return rest
            refactor = False
        ldl_solve(L, R, heights)
        err = 0.0
        step = 0.0
        size = 0.0
        for i in range(n):
            x[i] -= R[i]
            err = max(err, abs(R[i]))
            step = max(step, abs(qn[i] - q[i]))
            size = max(size, abs(qn[i]))
        k += 1
        if not math.isfinite(err):
            counts[0] += k
            return rest
        ratio = err / prev if prev > 0.0 and math.isfinite(prev) else 0.0
        prev = err
        dq = cq * err
        bound = tol * step + atol
        if dq <= bound or err == 0.0:
            break
        if k >= 2 and ratio < 0.5 and ratio / (1.0 - ratio) * dq <= bound:
            break                                   # the remaining error, estimated from the contraction
        if k >= 2 and ratio > 0.5 and dq <= 1e-13 * (size + 1.0):
            break                                   # stalled at the round-off floor
        if k >= max_iter or (k >= 8 and ratio > 0.9):
            counts[0] += k
            return rest
        if dq > 0.1 * step or (k >= 2 and ratio > 0.1):
            refactor = True                         # far from the solution, or slow: exact tangent here
    counts[0] += k
    T = 0.0
    W = 0.0
    for i in range(n):
        out[0, i] = qb[i] + cq * x[i]
        out[1, i] = vb[i] + cv * x[i]
        out[2, i] = x[i]
        out[3, i] = abase[i] + r * x[i]
        T += 0.5 * mass[i] * out[1, i] * out[1, i]
        W += ftau[i] * (out[0, i] - q[i])
    energy[1] = W
    q1 = out[0]
    v1 = out[1]
    if consistent:
        T += kinetics(q1, v1, dofs, fixed, fixed_rate, l0, rhoA, xg, wg)[0]
    energy[0] = T + U
    return rest + 1


@njit(cache=True)
def alpha_steps(state, m, tau, F, mass, dofs, fixed, fixed_last, fixed_rate, l0, EA, EI, Cs, Cr, heights, h, am,
                af, gm, bt, tol, atol, max_iter, out, counts, rhoA, xg, wg, energy, E, check, energy_tol,
                energy_floor):
    """Up to ``m`` steps of :func:`alpha_step` from ``state`` with ``tau`` held, each accepted as
    :class:`~flexctl.dynamics.corotational.CorotationalAlpha` accepts a full step: it converged
    and, when the supports are at rest and ``check`` is set, it created no energy (``E1 - E0 -
    work > energy_tol max(E0, E1) + energy_floor``, ``E0`` the energy at its start).  ``E[0]``
    holds the energy at the start (NaN: not known) and receives the energy at the end of the
    last accepted step (NaN when it was not measured); ``fixed_last`` follows ``fixed`` after a
    step whose supports moved.  ``out`` receives the state after the accepted steps.  The
    steps share one scratch (:func:`step_work`) and one ``F tau``.

    Stops at the first step that is not accepted as it is: one that does not converge, creates
    energy, or needs the energy at its start while it is not known; that step's iterations are
    taken back out of ``counts`` (the caller redoes it with step reduction).  Returns the number
    of steps accepted."""
    n = state.shape[1]
    cur = state.copy()
    nxt = np.empty_like(state)
    work = step_work(n, heights, dofs.shape[0], Cs.shape[0] == dofs.shape[0])
    matvec(F, tau, work[0][7])
    rest = 2 if supports_at_rest(fixed, fixed_last, fixed_rate) else 0
    E0 = E[0]
    done = 0
    while done < m:
        it, fa = counts[0], counts[1]
        code = _alpha_step(cur, mass, dofs, fixed, fixed_rate, l0, EA, EI, Cs, Cr, heights, h, am, af, gm, bt, tol,
                           atol, max_iter, nxt, counts, rhoA, xg, wg, energy, rest, work)
        at_rest = (code & 2) != 0
        checked = at_rest and check
        accept = (code & 1) != 0 and not (checked and math.isnan(E0))
        if accept and checked:
            E1 = energy[0]
            accept = not (E1 - E0 - energy[1] > energy_tol * max(E0, E1) + energy_floor)
        if not accept:
            counts[0], counts[1] = it, fa
            break
        E0 = energy[0] if checked else math.nan
        if not at_rest:
            for e in range(fixed.shape[0]):
                for a in range(fixed.shape[1]):
                    fixed_last[e, a] = fixed[e, a]
            rest = 2 if supports_at_rest(fixed, fixed_last, fixed_rate) else 0
        cur, nxt = nxt, cur
        done += 1
    for k in range(4):
        for i in range(n):
            out[k, i] = cur[k, i]
    E[0] = E0
    return done
