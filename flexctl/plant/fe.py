"""Linear finite-element model of the two-link arm (paper eqs. 21-28; docs/overview.md).

Coordinates are absolute small displacements about the straight reference line.
The *full* coordinate vector has 4N entries (N = n_e + 1 nodes per link)::

    [u_{1,1}, phi_{1,1}, ..., u_{N,1}, phi_{N,1}, u_{1,2}, phi_{1,2}, ..., u_{N,2}, phi_{N,2}]

(link 1 nodes, then link 2 nodes).  Boundary conditions keep a subset of these
(the *generalized* coordinates ``q``) through a sparse map ``q_full = T q``:

``free``
    the manipulator: u(joint 1) = 0, link 2's root shares link 1's tip
    displacement; 4N - 2 coordinates and two rigid-body modes.
``ccc``
    joint 1, joint 2 and the tip clamped: two clamped-clamped beams.
``ccf``
    joint 1 and joint 2 clamped, tip free: clamped-clamped link 1, clamped-free link 2.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .._validate import count_argument
from ..params import BOUNDARY_CONDITIONS, MASS_MODELS, ArmParams, LinkParams

__all__ = ["FEModel", "build_fe_model", "elements_per_link", "element_stiffness", "element_mass", "OUTPUT_NAMES",
           "BOUNDARY_CONDITIONS", "MASS_MODELS"]

#: Every output the FE model can provide, with units.
OUTPUT_NAMES = {
    "theta1": "rad, absolute angle of link 1 at joint 1",
    "theta2": "rad, absolute angle of link 2's root (motor-2 rotor)",
    "tip": "m, transverse tip displacement from the reference line (paper's u_{N,2})",
    "alpha": "rad, relative joint-2 angle theta2 - (link 1 tip slope)",
    "tip_deflection": "m, elastic tip deflection of link 2 in its root-clamped frame",
    "strain1": "1, surface bending strain at link 1's root (curvature * thickness/2)",
    "strain2": "1, surface bending strain at link 2's root (curvature * thickness/2)",
}


def element_stiffness(EI: float, le: float) -> np.ndarray:
    """Hermite cubic Euler-Bernoulli element stiffness (4x4), dofs (u1, phi1, u2, phi2)."""
    L = le
    return EI / L**3 * np.array([
        [12.0, 6 * L, -12.0, 6 * L],
        [6 * L, 4 * L**2, -6 * L, 2 * L**2],
        [-12.0, -6 * L, 12.0, -6 * L],
        [6 * L, 2 * L**2, -6 * L, 4 * L**2],
    ])


def element_mass(rhoA: float, le: float, kind: str = "lumped", rotary_inertia: float = 1.0) -> np.ndarray:
    """Element mass matrix (4x4).

    ``lumped``: diag(rhoA*le/2, r*rhoA*le^3/24, rhoA*le/2, r*rhoA*le^3/24), r the
    rotary-inertia factor (the inertia of each half element about its end node when r = 1).
    ``consistent``: the Hermite cubic mass matrix rhoA*le/420 [156 22L 54 -13L; ...].
    """
    L = le
    if kind == "lumped":
        m, j = rhoA * L / 2.0, rotary_inertia * rhoA * L**3 / 24.0
        return np.diag([m, j, m, j])
    if kind == "consistent":
        return rhoA * L / 420.0 * np.array([
            [156.0, 22 * L, 54.0, -13 * L],
            [22 * L, 4 * L**2, 13 * L, -3 * L**2],
            [54.0, 13 * L, 156.0, -22 * L],
            [-13 * L, -3 * L**2, -22 * L, 4 * L**2],
        ])
    raise ValueError(f"mass kind {kind!r}: must be one of {MASS_MODELS}")


def _link_matrices(link: LinkParams, n_e: int, kind: str, rotary: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Assemble one link's (2N x 2N) banded stiffness and mass matrices in COO form."""
    le = link.length / n_e
    ke = element_stiffness(link.EI, le)
    me = element_mass(link.mass_per_length, le, kind, rotary)
    starts = 2 * np.arange(n_e)
    idx = starts[:, None] + np.arange(4)[None, :]          # (n_e, 4)
    rows = np.repeat(idx, 4, axis=1).ravel()
    cols = np.tile(idx, (1, 4)).ravel()
    n = 2 * (n_e + 1)
    K = sp.coo_matrix((np.tile(ke.ravel(), n_e), (rows, cols)), shape=(n, n)).tocsr()
    M = sp.coo_matrix((np.tile(me.ravel(), n_e), (rows, cols)), shape=(n, n)).tocsr()
    return K, M


@dataclass(frozen=True, eq=False)
class FEModel:
    """Assembled linear FE model ``M q'' + K q = F tau`` (undamped).

    Attributes
    ----------
    params : ArmParams
    n_elements : int
        Elements per link.
    mass_kind : str
        ``"lumped"`` or ``"consistent"``.
    bc : str
        ``"free"``, ``"ccc"`` or ``"ccf"``.
    M, K : scipy.sparse.csr_matrix, shape (n, n)
        Global mass (kg, kg m, kg m^2) and stiffness matrices in generalized coordinates.
    F : ndarray, shape (n, 2)
        Input matrix of the torques (tau1, tau2) in N m.
    T : scipy.sparse.csr_matrix, shape (4N, n)
        Map from generalized to full nodal coordinates.
    M_full, K_full : scipy.sparse.csr_matrix, shape (4N, 4N)
        The unconstrained matrices of the open linkage before boundary conditions
        (paper eq. 26), on which the paper's energy checks are made.
    x_nodes : ndarray, shape (2, N)
        Abscissa of each node from joint 1 along the straight arm (m).
    kept : ndarray, shape (n,)
        Index into the full 4N vector of each generalized coordinate.
    """

    params: ArmParams
    n_elements: int
    mass_kind: str
    bc: str
    M: sp.csr_matrix
    K: sp.csr_matrix
    F: np.ndarray
    T: sp.csr_matrix
    x_nodes: np.ndarray
    kept: np.ndarray
    M_full: sp.csr_matrix
    K_full: sp.csr_matrix

    @property
    def n_nodes(self) -> int:
        """Nodes per link N."""
        return self.n_elements + 1

    @property
    def dof(self) -> int:
        """Number of generalized coordinates n."""
        return self.M.shape[0]

    @property
    def n_states(self) -> int:
        """First-order states 2n."""
        return 2 * self.dof

    def full_index(self, link: int, node: int, dof: str) -> int:
        """Index in the full 4N vector of ``dof`` ('u' or 'phi') at ``node`` (0..N-1,
        negative counts from the tip) of ``link`` (1 or 2)."""
        N = self.n_nodes
        node = node % N
        return (link - 1) * 2 * N + 2 * node + (0 if dof == "u" else 1)

    @cached_property
    def output_rows_full(self) -> dict[str, np.ndarray]:
        """Each output of :data:`OUTPUT_NAMES` as a row over the full 4N coordinates."""
        N, p = self.n_nodes, self.params
        fi = self.full_index
        rows: dict[str, np.ndarray] = {}

        def row(entries: dict[int, float]) -> np.ndarray:
            r = np.zeros(4 * N)
            for i, v in entries.items():
                r[i] += v
            return r

        rows["theta1"] = row({fi(1, 0, "phi"): 1.0})
        rows["theta2"] = row({fi(2, 0, "phi"): 1.0})
        rows["tip"] = row({fi(2, -1, "u"): 1.0})
        rows["alpha"] = row({fi(2, 0, "phi"): 1.0, fi(1, -1, "phi"): -1.0})
        rows["tip_deflection"] = row({fi(2, -1, "u"): 1.0, fi(2, 0, "u"): -1.0,
                                      fi(2, 0, "phi"): -p.link2.length})
        for j, link in ((1, p.link1), (2, p.link2)):
            le = link.length / self.n_elements
            c = link.thickness / 2.0 / le**2     # strain = t/2 * w''(0)
            rows[f"strain{j}"] = row({fi(j, 0, "u"): -6 * c, fi(j, 0, "phi"): -4 * le * c,
                                      fi(j, 1, "u"): 6 * c, fi(j, 1, "phi"): -2 * le * c})
        return rows

    def output_matrix(self, outputs: tuple[str, ...] | list[str] = ("theta1", "theta2", "tip")) -> np.ndarray:
        """Output matrix C (len(outputs) x n) in generalized coordinates."""
        unknown = [o for o in outputs if o not in OUTPUT_NAMES]
        if unknown:
            raise ValueError(f"unknown output {unknown[0]!r}: must be one of {list(OUTPUT_NAMES)}")
        full = np.vstack([self.output_rows_full[o] for o in outputs])
        return (sp.csr_matrix(full) @ self.T).toarray()     # y = C_full T q

    @cached_property
    def rigid_basis(self) -> np.ndarray:
        """Exact rigid-body fields (n x n_rigid): for ``free``, rotation of the whole
        straight arm about joint 1 (unit rate), and of link 2 about joint 2."""
        if self.bc != "free":
            return np.zeros((self.dof, 0))
        N = self.n_nodes
        x = self.x_nodes
        full = np.zeros((4 * N, 2))
        full[0:2 * N:2, 0] = x[0]
        full[1:2 * N:2, 0] = 1.0
        full[2 * N::2, 0] = x[1]
        full[2 * N + 1::2, 0] = 1.0
        full[2 * N::2, 1] = x[1] - self.params.link1.length
        full[2 * N + 1::2, 1] = 1.0
        return full[self.kept, :]

    def energies(self, v: np.ndarray) -> tuple[float, float]:
        """Kinetic and strain energy 1/2 v'Mv, 1/2 v'Kv of a field ``v``: shape (n,) in
        generalized coordinates, or (4N,) on the open linkage (the paper's checks)."""
        M, K = (self.M_full, self.K_full) if v.shape[0] == self.M_full.shape[0] and \
            v.shape[0] != self.dof else (self.M, self.K)
        return 0.5 * float(v @ (M @ v)), 0.5 * float(v @ (K @ v))

    def translation_field(self) -> np.ndarray:
        """Unit transverse translation of the open linkage (4N,): every u = 1, phi = 0."""
        v = np.zeros(4 * self.n_nodes)
        v[0::2] = 1.0
        return v

    def rotation_field(self) -> np.ndarray:
        """Unit rotation of the straight open linkage about joint 1 (4N,): u = x, phi = 1."""
        v = np.zeros(4 * self.n_nodes)
        v[0::2] = self.x_nodes.ravel()
        v[1::2] = 1.0
        return v


def elements_per_link(params: ArmParams, n_elements: int | None) -> int:
    """The elements per link of a model builder: ``n_elements``, or the arm's own when None.

    Parameters
    ----------
    params : ArmParams
        The arm (its ``elements_per_link`` is the default).
    n_elements : int or None
        Elements per link asked for.

    Returns
    -------
    int

    Raises
    ------
    DesignError
        When it is not a whole number >= 1 (numpy integers are; ``bool`` and fractions are not),
        naming ``n_elements`` or ``arm.elements_per_link``.

    Examples
    --------
    >>> import flexctl
    >>> from flexctl.plant.fe import elements_per_link
    >>> arm = flexctl.load_arm("designs/seed_arm.toml")
    >>> elements_per_link(arm, None), elements_per_link(arm, 10)
    (50, 10)
    """
    if n_elements is None:
        return count_argument("arm.elements_per_link", params.elements_per_link)
    return count_argument("n_elements", n_elements)


def build_fe_model(params: ArmParams, n_elements: int | None = None, *, mass: str | None = None,
                   bc: str = "free") -> FEModel:
    """Assemble the global sparse M, K and the input matrix F of the arm.

    Parameters
    ----------
    params : ArmParams
    n_elements : int, optional
        Elements per link (default ``params.elements_per_link``).
    mass : {'lumped', 'consistent'}, optional
        Default ``params.mass``.
    bc : {'free', 'ccc', 'ccf'}

    Returns
    -------
    FEModel
        With 4N - 2 generalized coordinates for ``free`` (202 at 50 elements per link).

    Raises
    ------
    DesignError
        For an element count that is not a whole number >= 1 (:func:`elements_per_link`).
    ValueError
        For an unknown ``mass`` or ``bc``.

    Cost and memory grow linearly with ``n_elements`` (banded sparse assembly).
    """
    n_e = elements_per_link(params, n_elements)
    kind = params.mass if mass is None else mass
    if kind not in MASS_MODELS:
        raise ValueError(f"mass={kind!r}: must be one of {MASS_MODELS}")
    if bc not in BOUNDARY_CONDITIONS:
        raise ValueError(f"bc={bc!r}: must be one of {BOUNDARY_CONDITIONS}")
    N = n_e + 1
    K1, M1 = _link_matrices(params.link1, n_e, kind, params.rotary_inertia)
    K2, M2 = _link_matrices(params.link2, n_e, kind, params.rotary_inertia)
    Kf = sp.block_diag((K1, K2), format="lil")
    Mf = sp.block_diag((M1, M2), format="lil")

    def fi(link: int, node: int, dof: int) -> int:
        return (link - 1) * 2 * N + 2 * (node % N) + dof

    # concentrated masses and inertias
    Mf[fi(1, 0, 1), fi(1, 0, 1)] += params.hub_inertia
    Mf[fi(1, -1, 0), fi(1, -1, 0)] += params.joint2_mass
    Mf[fi(1, -1, 1), fi(1, -1, 1)] += params.joint2_stator_inertia
    Mf[fi(2, 0, 1), fi(2, 0, 1)] += params.joint2_rotor_inertia
    Mf[fi(2, -1, 0), fi(2, -1, 0)] += params.payload_mass
    Mf[fi(2, -1, 1), fi(2, -1, 1)] += params.payload_inertia

    Ff = np.zeros((4 * N, 2))
    Ff[fi(1, 0, 1), 0] = 1.0           # tau1 on link 1 root rotation
    Ff[fi(2, 0, 1), 1] = 1.0           # tau2 on link 2 root rotation
    Ff[fi(1, -1, 1), 1] = -1.0         # stator reaction on link 1 tip

    # boundary conditions: which full coordinates are kept, and ties
    removed: set[int]
    ties: dict[int, int] = {}
    if bc == "free":
        removed = {fi(1, 0, 0), fi(2, 0, 0)}
        ties[fi(2, 0, 0)] = fi(1, -1, 0)      # link 2 root shares link 1 tip displacement
    elif bc == "ccc":
        removed = {fi(1, 0, 0), fi(1, 0, 1), fi(1, -1, 0), fi(1, -1, 1), fi(2, 0, 0), fi(2, 0, 1),
                   fi(2, -1, 0), fi(2, -1, 1)}
    else:  # ccf
        removed = {fi(1, 0, 0), fi(1, 0, 1), fi(1, -1, 0), fi(1, -1, 1), fi(2, 0, 0), fi(2, 0, 1)}
    kept = np.array([i for i in range(4 * N) if i not in removed])
    col_of = {full: k for k, full in enumerate(kept)}
    rows, cols = [int(i) for i in kept], list(range(len(kept)))
    for dst, src in ties.items():
        rows.append(dst)
        cols.append(col_of[src])
    T = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(4 * N, len(kept)))

    Kf, Mf = Kf.tocsr(), Mf.tocsr()
    K = (T.T @ Kf @ T).tocsr()
    M = (T.T @ Mf @ T).tocsr()
    F = np.asarray(T.T @ Ff)
    x_nodes = np.vstack([np.linspace(0.0, params.link1.length, N),
                         params.link1.length + np.linspace(0.0, params.link2.length, N)])
    return FEModel(params=params, n_elements=n_e, mass_kind=kind, bc=bc, M=M, K=K, F=F, T=T,
                   x_nodes=x_nodes, kept=kept, M_full=Mf, K_full=Kf)
