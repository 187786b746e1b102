"""The plant validation checks shown in the report (paper section III.B; docs/overview.md).

Each check compares a number of the FE model with its known answer:

* kinetic energy of a unit translation of the open linkage = 1/2 m_total, strain
  energy 0; kinetic energy of a unit rotation about joint 1 (arm straight) =
  1/2 I_joint1, strain energy 0 (m_total and I_joint1 from the parameters in closed form);
* exactly two rigid-body modes for the free arm, at 0 Hz (below 1e-6 Hz);
* ``ccc`` / ``ccf`` frequencies against the closed-form clamped-clamped / clamped-free
  beams, and the free arm against the exact continuous arm when it carries no
  concentrated masses (:mod:`flexctl.plant.exact`).

This module only calls the plant's public functions; it is the report's adapter to
them, and computes no new physics.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import ArmParams
from ..plant.exact import reference_frequencies_hz
from ..plant.fe import FEModel, build_fe_model
from ..plant.modal import ModalModel, modal_analysis

__all__ = ["PlantCheck", "FrequencyComparison", "PlantResult", "plant_stage", "closed_form_inertias",
           "FREQ_TOL"]

#: Relative tolerance on the first four frequencies at 50 elements per link.
FREQ_TOL = {"lumped": 5e-3, "consistent": 1e-4}
N_COMPARE = 4


@dataclass(frozen=True)
class PlantCheck:
    """One validation check of the FE model: a measured number against its known answer, with its
    tolerance (not a requirement of a design: those are :class:`flexctl.results.Check`)."""

    name: str
    measured: float
    expected: float
    unit: str
    error: float          # relative error (or absolute, for expected 0)
    tolerance: float
    passed: bool


@dataclass(frozen=True)
class FrequencyComparison:
    """FE vibration frequencies against their exact reference for one boundary condition."""

    bc: str
    fe_hz: np.ndarray            # (k,)
    exact_hz: np.ndarray | None  # (k,) or None when no reference exists
    note: str

    @property
    def rel_error(self) -> np.ndarray | None:
        return None if self.exact_hz is None else (self.fe_hz - self.exact_hz) / self.exact_hz


@dataclass(frozen=True, eq=False)
class PlantResult:
    """Everything the plant section shows.

    Attributes
    ----------
    arm : ArmParams
    fe : FEModel
        The free arm at the design's mesh.
    modal : ModalModel
    checks : tuple of PlantCheck
    comparisons : tuple of FrequencyComparison
        ``free``, ``ccc``, ``ccf``.
    mode_x : ndarray, shape (2N,)
        Abscissa (m) of the nodes of both links along the straight arm.
    mode_u : ndarray, shape (k, 2N)
        Transverse displacement of the first k vibration modes at those nodes (mass-normalized).
    """

    arm: ArmParams
    fe: FEModel
    modal: ModalModel
    checks: tuple[PlantCheck, ...]
    comparisons: tuple[FrequencyComparison, ...]
    mode_x: np.ndarray
    mode_u: np.ndarray

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def closed_form_inertias(arm: ArmParams) -> tuple[float, float]:
    """``(m_total, I_joint1)`` of the straight arm (kg, kg m^2), links as uniform rods
    plus every concentrated mass and inertia."""
    l1, l2 = arm.link1, arm.link2
    L1, L12 = l1.length, l1.length + l2.length
    m = l1.mass + l2.mass + arm.joint2_mass + arm.payload_mass
    inertia = (l1.mass_per_length * L1**3 / 3 + l2.mass_per_length * (L12**3 - L1**3) / 3
               + arm.hub_inertia + arm.joint2_mass * L1**2 + arm.joint2_stator_inertia
               + arm.joint2_rotor_inertia + arm.payload_mass * L12**2 + arm.payload_inertia)
    return m, inertia


def _rel(measured: float, expected: float) -> float:
    return abs(measured - expected) / abs(expected)


def _energy_checks(fe: FEModel) -> list[PlantCheck]:
    m, inertia = closed_form_inertias(fe.params)
    tol_T = 1e-9 if fe.mass_kind == "consistent" else 1e-3
    out = []
    for label, v, expected, unit, tol in (
            ("translation", fe.translation_field(), 0.5 * m, "J (= kg at unit speed)", 1e-9),
            ("rotation about joint 1", fe.rotation_field(), 0.5 * inertia, "J (= kg m^2 at unit rate)", tol_T)):
        T, U = fe.energies(v)
        e = _rel(T, expected)
        out.append(PlantCheck(f"kinetic energy, unit {label}", T, expected, unit, e, tol, e <= tol))
        scale = 0.5 * float(np.abs(v) @ (abs(fe.K_full) @ np.abs(v)))
        eu = abs(U) / scale if scale > 0 else abs(U)
        out.append(PlantCheck(f"strain energy, unit {label} (relative to |v|'|K||v|/2)", U, 0.0, "J", eu, 1e-10,
                         eu <= 1e-10))
    return out


def _compare(arm: ArmParams, fe: FEModel, modal: ModalModel) -> FrequencyComparison:
    fe_hz = modal.frequencies_hz[modal.n_rigid:modal.n_rigid + N_COMPARE]
    if fe.bc == "ccf" and (arm.payload_mass or arm.payload_inertia):
        return FrequencyComparison(fe.bc, np.asarray(fe_hz), None,
                                   "no exact reference: the clamped-free closed form has no tip payload")
    try:
        exact = reference_frequencies_hz(arm, fe.bc, N_COMPARE)
        note = {"free": "exact continuous arm (8x8 characteristic determinant)",
                "ccc": "closed-form clamped-clamped beams",
                "ccf": "closed-form clamped-clamped link 1, clamped-free link 2"}[fe.bc]
    except ValueError as exc:
        exact, note = None, f"no exact reference: {exc}"
    return FrequencyComparison(fe.bc, np.asarray(fe_hz), None if exact is None else np.asarray(exact), note)


def plant_stage(arm: ArmParams) -> PlantResult:
    """Build the free FE model and its modes at the design's mesh, and run every check.

    Returns
    -------
    PlantResult
    """
    fe = build_fe_model(arm)
    modal = modal_analysis(fe)
    checks = _energy_checks(fe)
    rigid = modal.frequencies_hz[:modal.n_rigid]
    rigid_max = float(np.max(np.abs(rigid))) if rigid.size else float("nan")
    checks.append(PlantCheck("rigid-body modes of the free arm (count)", float(modal.n_rigid), 2.0, "modes",
                        abs(modal.n_rigid - 2.0), 0.0, modal.n_rigid == 2))
    checks.append(PlantCheck("largest rigid-body frequency", rigid_max, 0.0, "Hz", rigid_max, 1e-6,
                        bool(rigid.size) and rigid_max <= 1e-6))
    comparisons = [_compare(arm, fe, modal)]
    for bc in ("ccc", "ccf"):
        fe_bc = build_fe_model(arm, bc=bc)
        comparisons.append(_compare(arm, fe_bc, modal_analysis(fe_bc)))
    tol = FREQ_TOL[fe.mass_kind]
    for c in comparisons:
        if c.exact_hz is None:
            continue
        err = float(np.max(np.abs(c.rel_error)))
        checks.append(PlantCheck(f"first {N_COMPARE} frequencies, bc={c.bc}: max relative error vs {c.note}",
                            err, 0.0, "1", err, tol, err <= tol))
    N = fe.n_nodes
    k = min(N_COMPARE, modal.n_modes - modal.n_rigid)
    u_full = fe.T @ modal.Phi[:, modal.n_rigid:modal.n_rigid + k]        # (4N, k)
    mode_u = np.vstack([np.concatenate([u_full[0:2 * N:2, j], u_full[2 * N::2, j]]) for j in range(k)])
    mode_x = fe.x_nodes.ravel()
    return PlantResult(arm, fe, modal, tuple(checks), tuple(comparisons), mode_x, mode_u)
